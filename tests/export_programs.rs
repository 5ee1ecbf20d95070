//! Programs for the robot you own: `weldcell export krl | tp | urscript` on a real plan of the
//! default cell. Each is checked for what a controller's loader needs: its structure (KRL
//! `DEF … END` and `DEFDAT … ENDDAT`, TP `/PROG /MN /POS /END` with numbered lines, URScript
//! `def … end` and a call), every point referenced defined exactly once (and none unused),
//! every joint value within the robot's limits and equal to the plan's configurations in
//! order, one weld-on and weld-off call per weld, and a header naming the cell and its hash.
//! Bad routine names are refused before anything is written.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

fn plan() -> (tempfile::TempDir, PathBuf, Cell, Plan) {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("plan.json");
    let o = Command::new(BIN)
        .args(["plan", "--out"])
        .arg(&f)
        .arg("--cache")
        .arg(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache"))
        .output()
        .unwrap();
    assert!(o.status.success(), "plan: {}", String::from_utf8_lossy(&o.stderr));
    let cell = Cell::load_default().unwrap();
    let plan = Plan::decode(&std::fs::read(&f).unwrap(), &cell.hash).unwrap();
    (dir, f, cell, plan)
}

fn export(args: &[&str], plan: &Path, out: &Path) -> Output {
    Command::new(BIN).arg("export").args(args).arg(plan).arg("--out").arg(out).output().unwrap()
}

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// The plan's configurations of robot `rp` in program order: start, air samples, approach,
/// weld, approach, end (as `export::steps` walks it), via the library.
fn planned(rp: &weldcell_proto::plan::RobotPlan) -> Vec<[f64; 6]> {
    weldcell_planner::export::steps(rp)
        .into_iter()
        .filter_map(|s| match s {
            weldcell_planner::export::Step::Move { q, .. } => Some(q),
            _ => None,
        })
        .collect()
}

fn within(cell: &Cell, robot: &str, q: &[f64; 6]) {
    let r = cell.robots.iter().find(|r| r.id == robot).unwrap();
    for (i, (v, l)) in q.iter().zip(&r.chain.limits).enumerate() {
        assert!(
            *v >= l.lower - 1e-6 && *v <= l.upper + 1e-6,
            "{robot} q{} = {v} outside its limits",
            i + 1
        );
    }
}

fn close(a: &[f64; 6], b: &[f64; 6], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn krl_programs_define_every_point_once_and_follow_the_plan() {
    let (dir, f, cell, plan) = plan();
    let out = dir.path().join("krl");
    ok(&export(&["krl", "--weld-on", "ArcOn", "--weld-off", "ArcOff"], &f, &out));
    for rp in &plan.robots {
        let src = std::fs::read_to_string(out.join(format!("{}_weld.src", rp.robot))).unwrap();
        let dat = std::fs::read_to_string(out.join(format!("{}_weld.dat", rp.robot))).unwrap();
        let module = format!("{}_weld", rp.robot);
        assert!(
            src.contains(&format!("DEF {module}( )")) && src.trim_end().ends_with("END"),
            "{src}"
        );
        assert!(
            dat.contains(&format!("DEFDAT {module} PUBLIC")) && dat.trim_end().ends_with("ENDDAT")
        );
        assert!(src.contains(&cell.hash) && src.contains("cell 'default'"));
        assert!(src.contains("EXT ArcOn( )") && src.contains("EXT ArcOff( )"));
        assert_eq!(src.matches("\n  ArcOn( )").count(), rp.tasks.len());
        assert_eq!(src.matches("\n  ArcOff( )").count(), rp.tasks.len());
        // Points: declared once each, referenced in order, values the plan's (degrees).
        let mut decl: HashMap<String, [f64; 6]> = HashMap::new();
        for l in dat.lines().filter(|l| l.starts_with("DECL E6AXIS ")) {
            let (name, body) = l["DECL E6AXIS ".len()..].split_once('=').unwrap();
            let v: Vec<f64> = body
                .trim_matches(|c| c == '{' || c == '}')
                .split(',')
                .take(6)
                .map(|kv| {
                    kv.split_whitespace().nth(1).unwrap().parse::<f64>().unwrap().to_radians()
                })
                .collect();
            assert!(
                decl.insert(name.to_string(), v.try_into().unwrap()).is_none(),
                "{name} declared twice"
            );
        }
        let used: Vec<&str> = src
            .lines()
            .filter_map(|l| l.trim().strip_prefix("PTP "))
            .map(|l| l.split_whitespace().next().unwrap())
            .collect();
        assert_eq!(used.len(), decl.len(), "every point used once");
        let want = planned(rp);
        assert_eq!(used.len(), want.len());
        for (name, q) in used.iter().zip(&want) {
            let got = decl.get(*name).unwrap_or_else(|| panic!("{name} used, not declared"));
            assert!(close(got, q, 1e-7), "{name}: {got:?} vs the plan's {q:?}");
            within(&cell, &rp.robot, got);
        }
    }
}

#[test]
fn tp_programs_number_their_lines_define_every_position_and_couple_j3_on_request() {
    let (dir, f, cell, plan) = plan();
    for coupled in [false, true] {
        let out = dir.path().join(format!("tp{coupled}"));
        let mut args = vec!["tp"];
        if coupled {
            args.push("--j23-coupled");
        }
        ok(&export(&args, &f, &out));
        for rp in &plan.robots {
            let prog = format!("{}_WELD", rp.robot.to_ascii_uppercase());
            let ls = std::fs::read_to_string(out.join(format!("{prog}.ls"))).unwrap();
            assert!(ls.starts_with(&format!("/PROG  {prog}\n/ATTR\n")), "{}", &ls[..80]);
            let (mn, rest) = ls.split_once("/MN\n").unwrap().1.split_once("/POS\n").unwrap();
            assert!(rest.trim_end().ends_with("/END"));
            assert!(mn.contains(&cell.hash));
            for (i, l) in mn.lines().enumerate() {
                let (n, body) = l.split_once(':').unwrap();
                assert_eq!(n.trim().parse::<usize>().unwrap(), i + 1, "line numbers run 1, 2, …");
                assert!(body.trim_end().ends_with(';'), "{l}");
            }
            assert_eq!(mn.matches("CALL WELD_ON ;").count(), rp.tasks.len());
            assert_eq!(mn.matches("CALL WELD_OFF ;").count(), rp.tasks.len());
            let used: Vec<usize> = mn
                .lines()
                .filter_map(|l| {
                    l.split_once("J P[").map(|(_, r)| r.split(']').next().unwrap().parse().unwrap())
                })
                .collect();
            let mut defined: HashMap<usize, [f64; 6]> = HashMap::new();
            for block in rest.split("P[").skip(1) {
                let n: usize = block.split(']').next().unwrap().parse().unwrap();
                let v: Vec<f64> = block
                    .split("deg")
                    .filter_map(|s| s.rsplit('=').next().and_then(|x| x.trim().parse::<f64>().ok()))
                    .map(f64::to_radians)
                    .collect();
                assert!(defined.insert(n, v.try_into().unwrap()).is_none(), "P[{n}] defined twice");
            }
            assert_eq!(
                used,
                (1..=defined.len()).collect::<Vec<_>>(),
                "each P[n] used once, in order"
            );
            for (n, q) in (1..).zip(planned(rp)) {
                let mut got = defined[&n];
                if coupled {
                    got[2] -= got[1];
                }
                assert!(close(&got, &q, 2e-5), "P[{n}]: {got:?} vs the plan's {q:?}");
                within(&cell, &rp.robot, &got);
            }
        }
    }
}

#[test]
fn urscript_programs_define_and_call_their_weld_routines_and_follow_the_plan() {
    let (dir, f, cell, plan) = plan();
    let out = dir.path().join("ur");
    ok(&export(&["urscript"], &f, &out));
    for rp in &plan.robots {
        let s = std::fs::read_to_string(out.join(format!("{}.script", rp.robot))).unwrap();
        let prog = format!("{}_weld", rp.robot);
        assert!(
            s.contains(&format!("def {prog}():"))
                && s.trim_end().ends_with(&format!("end\n{prog}()").to_string())
        );
        assert_eq!(
            s.matches("def ").count(),
            s.lines().filter(|l| l.trim() == "end").count(),
            "def/end balance"
        );
        assert!(s.contains(&cell.hash));
        assert_eq!(s.matches("\n  weld_on()").count(), rp.tasks.len());
        assert_eq!(s.matches("\n  weld_off()").count(), rp.tasks.len());
        let moves: Vec<[f64; 6]> = s
            .lines()
            .filter_map(|l| l.trim().strip_prefix("movej(["))
            .map(|l| {
                let v: Vec<f64> = l
                    .split(']')
                    .next()
                    .unwrap()
                    .split(',')
                    .map(|x| x.trim().parse().unwrap())
                    .collect();
                v.try_into().unwrap()
            })
            .collect();
        let want = planned(rp);
        assert_eq!(moves.len(), want.len());
        for (got, q) in moves.iter().zip(&want) {
            assert!(close(got, q, 1e-6), "{got:?} vs the plan's {q:?}");
            within(&cell, &rp.robot, got);
        }
    }
}

#[test]
fn a_bad_routine_name_is_refused_and_nothing_is_written() {
    let (dir, f, _, _) = plan();
    for (fmt, flag, v) in [
        ("krl", "--weld-on", "1arc"),
        ("tp", "--weld-off", "ARC OFF"),
        ("urscript", "--weld-on", "a;b"),
    ] {
        let out = dir.path().join(format!("bad-{fmt}"));
        let o = export(&[fmt, flag, v], &f, &out);
        assert_eq!(o.status.code(), Some(2), "{fmt}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag) && err.contains(v), "{err}");
        assert!(!out.exists(), "{fmt}: nothing written");
    }
}

/// `export program` writes each robot in its vendor's format: ABB (the default cell's URDF is
/// `abb_irb2400`) gets RAPID; a `vendor` field overrides the URDF's name (r2 as `ur` gets
/// URScript); a robot of unknown vendor is refused naming the field, with nothing written.
#[test]
fn export_program_picks_each_robots_vendor_format() {
    let (dir, f, _, _) = plan();
    let out = dir.path().join("prog");
    ok(&export(&["program"], &f, &out));
    assert!(out.join("r1.mod").is_file() && out.join("r2.mod").is_file());
    // A copy of the default cell: r2 declared a UR, and a URDF that names no vendor.
    let cell_dir = dir.path().join("cell");
    std::fs::create_dir_all(&cell_dir).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    for x in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
        std::fs::copy(src.join(x), cell_dir.join(x)).unwrap();
    }
    let toml = std::fs::read_to_string(cell_dir.join("cell.toml")).unwrap();
    let i = toml.rfind("[[robots]]").unwrap();
    let (a, b) = toml.split_at(i);
    let b = b.replacen("tool = \"gtaw\"", "tool = \"gtaw\"\nvendor = \"ur\"", 1);
    std::fs::write(cell_dir.join("cell.toml"), format!("{a}{b}")).unwrap();
    let plan2 = dir.path().join("plan2.json");
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg(&cell_dir)
        .arg("--out")
        .arg(&plan2)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap());
    let out2 = dir.path().join("prog2");
    ok(&export(&["program"], &plan2, &out2));
    assert!(out2.join("r1.mod").is_file() && out2.join("r2.script").is_file());
    // The URDF renamed: r1's vendor is unknown (the plan for the renamed cell made again).
    let urdf = std::fs::read_to_string(cell_dir.join("irb2400.urdf")).unwrap();
    std::fs::write(
        cell_dir.join("irb2400.urdf"),
        urdf.replace("<robot name=\"abb_irb2400\">", "<robot name=\"arm\">"),
    )
    .unwrap();
    let plan3 = dir.path().join("plan3.json");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg(&cell_dir)
        .arg("--out")
        .arg(&plan3)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap());
    let out3 = dir.path().join("prog3");
    let o = export(&["program"], &plan3, &out3);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("robot 'r1'") && err.contains("vendor"), "{err}");
    assert!(!out3.exists(), "nothing written");
}
