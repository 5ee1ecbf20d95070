//! Offline programming output: `weldcell export rapid | csv` on a real plan of the default
//! cell, checked against the plan and the model's kinematics computed here, and bad input
//! refused before anything is written; and `weldcell bench core`, which replays the same plan
//! through the coordinator's safety core.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use nalgebra::{Isometry3, UnitQuaternion};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_proto::plan::Plan;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

/// One plan of the default cell, made once for every test of this file (the cost model is
/// cached under the target directory, as `tests/monitor.rs` does).
struct Fixture {
    plan_bytes: Vec<u8>,
    cell: Cell,
    plan: Plan,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let plan_file = dir.path().join("plan.json");
        let o = Command::new(BIN)
            .args(["plan", "--out"])
            .arg(&plan_file)
            .arg("--cache")
            .arg(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache"))
            .output()
            .unwrap();
        assert!(o.status.success(), "plan: {}", String::from_utf8_lossy(&o.stderr));
        let plan_bytes = std::fs::read(&plan_file).unwrap();
        let cell = Cell::load_default().unwrap();
        let plan = Plan::decode(&plan_bytes, &cell.hash).unwrap();
        assert!(plan.robots.iter().map(|r| r.tasks.len()).sum::<usize>() > 0);
        Fixture { plan_bytes, cell, plan }
    })
}

/// A private directory holding the fixture's plan as `plan.json`.
fn workdir(fx: &Fixture) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    std::fs::write(&plan, &fx.plan_bytes).unwrap();
    (dir, plan)
}

fn export(args: &[&str], plan: &Path, out: &Path) -> Output {
    Command::new(BIN).arg("export").args(args).arg(plan).arg("--out").arg(out).output().unwrap()
}

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// Names of the files in `dir`, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn robot_index(cell: &Cell, id: &str) -> usize {
    cell.robots.iter().position(|r| r.id == id).unwrap()
}

/// A parsed `CONST robtarget NAME := [[x,y,z],[q1..q4],[cf1,cf4,cf6,cfx],[extax]];`.
struct Target {
    name: String,
    pos: [f64; 3],
    quat: [f64; 4],
    conf: [i32; 4],
    extax: Vec<String>,
}

fn parse_targets(text: &str) -> Vec<Target> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("CONST robtarget "))
        .map(|rest| {
            let (name, value) = rest.split_once(" := ").unwrap();
            let value = value.strip_suffix(';').unwrap();
            let fields: Vec<&str> =
                value.split(['[', ']', ',']).filter(|s| !s.is_empty()).collect();
            assert_eq!(fields.len(), 17, "{rest}");
            let f = |i: usize| fields[i].parse::<f64>().unwrap();
            let c = |i: usize| fields[i].parse::<i32>().unwrap();
            Target {
                name: name.to_string(),
                pos: [f(0), f(1), f(2)],
                quat: [f(3), f(4), f(5), f(6)],
                conf: [c(7), c(8), c(9), c(10)],
                extax: fields[11..].iter().map(|s| s.to_string()).collect(),
            }
        })
        .collect()
}

fn quadrant(a: f64) -> i32 {
    (a.to_degrees() / 90.0).floor() as i32
}

fn valid_ident(s: &str) -> bool {
    s.len() <= 32
        && s.starts_with(|c: char| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The RAPID modules: one per robot, whole, one weld dwell per task, one robtarget per
/// planned point, weld points where the model's forward kinematics puts the TCP.
#[test]
fn rapid_modules_match_the_plan_and_the_kinematics() {
    let fx = fixture();
    let (dir, plan_file) = workdir(fx);
    let out = dir.path().join("rapid");
    let o = export(&["rapid"], &plan_file, &out);
    ok(&o);
    let want: Vec<String> = {
        let mut v: Vec<String> =
            fx.plan.robots.iter().map(|r| format!("{}.mod", r.robot)).collect();
        v.sort();
        v
    };
    assert_eq!(files(&out), want, "one module per robot and nothing else (no temporary files)");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), fx.plan.robots.len(), "{stdout}");

    for rp in &fx.plan.robots {
        let robot = &fx.cell.robots[robot_index(&fx.cell, &rp.robot)];
        let text = std::fs::read_to_string(out.join(format!("{}.mod", rp.robot))).unwrap();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        assert_eq!(lines.first(), Some(&format!("MODULE {}_weld", rp.robot).as_str()));
        assert_eq!(lines.last(), Some(&"ENDMODULE"));
        assert_eq!(lines.iter().filter(|l| l.starts_with("MODULE ")).count(), 1);
        assert_eq!(lines.iter().filter(|l| **l == "ENDMODULE").count(), 1);
        assert_eq!(lines.iter().filter(|l| **l == "PROC main()").count(), 1);
        assert_eq!(lines.iter().filter(|l| **l == "ENDPROC").count(), 1);

        // One weld dwell per task, right after the move onto that task's weld point; one
        // reversal wait per reversal.
        let dwell = "WaitTime \\InPos, nWeldTime;";
        assert_eq!(lines.iter().filter(|l| **l == dwell).count(), rp.tasks.len());
        let reversals = rp.tasks.iter().filter(|t| t.reversal_before).count();
        assert_eq!(
            lines.iter().filter(|l| **l == "WaitTime \\InPos, nReversalTime;").count(),
            reversals
        );
        let moves_to_weld: Vec<&str> = lines
            .windows(3)
            .filter(|w| w[2] == dwell)
            .map(|w| {
                assert!(w[1].starts_with('!'), "a comment line before the dwell: {w:?}");
                w[0]
            })
            .collect();
        assert_eq!(moves_to_weld.len(), rp.tasks.len());
        for (k, m) in moves_to_weld.iter().enumerate() {
            assert!(m.starts_with(&format!("MoveL pWeld{}_", k + 1)), "{m}");
            assert!(m.contains(", fine, "), "the weld point is a stop point: {m}");
        }

        // One robtarget per planned point: the start, the via points between the robot's
        // place and the approach point, the approach and the weld point, the way home.
        let targets = parse_targets(&text);
        let expected = 1
            + rp.tasks.iter().map(|t| t.path.len() - 2 + 2).sum::<usize>()
            + rp.end.len().saturating_sub(1);
        assert_eq!(targets.len(), expected, "robtargets of {}", rp.robot);
        let mut names: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
        assert!(names.iter().all(|n| valid_ident(n)), "RAPID identifiers");
        names.sort_by_key(|n| n.to_ascii_lowercase());
        names.dedup_by_key(|n| n.to_ascii_lowercase());
        assert_eq!(names.len(), targets.len(), "names unique (RAPID is case-insensitive)");
        let moved: std::collections::HashSet<&str> = lines
            .iter()
            .filter_map(|l| l.strip_prefix("MoveJ ").or_else(|| l.strip_prefix("MoveL ")))
            .filter_map(|r| r.split(',').next())
            .collect();
        for t in &targets {
            assert!(moved.contains(t.name.as_str()), "{} declared but never moved to", t.name);
            assert!(t.extax.iter().all(|e| e == "9E9"), "{}: external axes", t.name);
            assert!((0..8).contains(&t.conf[3]), "{}: cfx {}", t.name, t.conf[3]);
            let n = t.quat.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-8, "{}: quaternion norm {n}", t.name);
        }

        // The weld points, against the model's FK of the plan's weld_q in the base frame.
        let welds: Vec<&Target> = targets.iter().filter(|t| t.name.starts_with("pWeld")).collect();
        assert_eq!(welds.len(), rp.tasks.len());
        for (k, (t, task)) in welds.iter().zip(&rp.tasks).enumerate() {
            assert!(t.name.starts_with(&format!("pWeld{}_", k + 1)), "{}", t.name);
            let e: Isometry3<f64> = robot.base.inverse() * robot.tcp(&task.weld_q);
            let p = e.translation.vector * 1000.0;
            for (got, want) in t.pos.iter().zip(p.iter()) {
                assert!(
                    (got - want).abs() <= 0.01,
                    "{} ({}): position {:?} vs {:?} mm",
                    t.name,
                    task.joint,
                    t.pos,
                    p
                );
            }
            let q: &UnitQuaternion<f64> = &e.rotation;
            let eq = [q.w, q.i, q.j, q.k];
            let off = |s: f64| (0..4).map(|i| (t.quat[i] - s * eq[i]).abs()).fold(0.0, f64::max);
            let d = off(1.0).min(off(-1.0));
            assert!(d <= 1e-6, "{} ({}): quaternion {:?} vs {eq:?}", t.name, task.joint, t.quat);
            let w = &task.weld_q;
            assert_eq!(
                t.conf[..3],
                [quadrant(w[0]), quadrant(w[3]), quadrant(w[5])],
                "{}: cf1, cf4, cf6 are the quadrants of axes 1, 4, 6 of {w:?}",
                t.name
            );
            // The robconf picks the planned solution and no other one.
            let same = alternatives(robot, w)
                .into_iter()
                .filter(|a| weldcell_planner::export::robconf(robot, a) == t.conf)
                .collect::<Vec<_>>();
            assert_eq!(same.len(), 1, "{}: robconf {:?} fits {same:?}", t.name, t.conf);
            assert!(
                (0..6).all(|i| (same[0][i] - w[i]).abs() < 1e-6),
                "{}: robconf names {:?}, planned {w:?}",
                t.name,
                same[0]
            );
        }
    }

    // Deterministic: a second export is byte for byte the same.
    let again = dir.path().join("rapid-again");
    ok(&export(&["rapid"], &plan_file, &again));
    for f in files(&out) {
        assert_eq!(std::fs::read(out.join(&f)).unwrap(), std::fs::read(again.join(&f)).unwrap());
    }
}

/// Every IK solution of the TCP pose at `q` within the joint limits, each joint turned by whole
/// turns wherever the limits allow (distinct solutions only).
fn alternatives(robot: &weldcell_model::robot::Robot, q: &Joints) -> Vec<Joints> {
    let flange = robot.chain.flange(q);
    let two_pi = std::f64::consts::TAU;
    let mut out: Vec<Joints> = Vec::new();
    for s in robot.ik.inverse(&flange) {
        let turns = |i: usize| -> Vec<f64> {
            (-2..=2)
                .map(|k| s[i] + k as f64 * two_pi)
                .filter(|v| {
                    let l = &robot.chain.limits[i];
                    *v >= l.lower - 1e-9 && *v <= l.upper + 1e-9
                })
                .collect()
        };
        for a in turns(0) {
            for d in turns(3) {
                for f in turns(5) {
                    let c = [a, s[1], s[2], d, s[4], f];
                    if robot.within_limits(&c)
                        && !out.iter().any(|o| (0..6).all(|i| (o[i] - c[i]).abs() < 1e-6))
                    {
                        out.push(c);
                    }
                }
            }
        }
    }
    out
}

/// ABB's cfx tells the eight IK branches of a pose apart (away from singularities).
#[test]
fn cfx_tells_the_eight_branches_apart() {
    let cell = Cell::load_default().unwrap();
    let robot = &cell.robots[0];
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut checked = 0;
    for _ in 0..2000 {
        let q: Joints = std::array::from_fn(|i| {
            let l = &robot.chain.limits[i];
            l.lower + (l.upper - l.lower) * next()
        });
        let sols = robot.ik.inverse(&robot.chain.flange(&q));
        let far_apart = sols.iter().enumerate().all(|(i, a)| {
            sols[..i].iter().all(|b| (0..6).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max) > 1e-2)
        });
        if sols.len() != 8 || !far_apart || sols.iter().any(|s| s[4].abs() < 1e-3) {
            continue;
        }
        let mut cfx: Vec<i32> =
            sols.iter().map(|s| weldcell_planner::export::robconf(robot, s)[3]).collect();
        cfx.sort();
        assert_eq!(cfx, (0..8).collect::<Vec<_>>(), "q {q:?}: solutions {sols:?}");
        checked += 1;
    }
    assert!(checked > 500, "only {checked} poses with eight solutions");
    // The home posture: wrist in front of axis 1 and of the lower arm, axis 5 positive.
    assert_eq!(weldcell_planner::export::robconf(robot, &robot.home), [0, 0, 0, 0]);
    let mut flipped = robot.home;
    flipped[4] = -flipped[4];
    assert_eq!(weldcell_planner::export::robconf(robot, &flipped)[3], 1);
}

/// The CSV trajectories: the planned timeline sampled at the rate, from the start
/// configuration to the timeline's end, within the joint speed limits.
#[test]
fn csv_trajectories_follow_the_timeline() {
    let fx = fixture();
    let (dir, plan_file) = workdir(fx);
    for (rate, args) in [(250.0, vec!["csv"]), (100.0, vec!["csv", "--rate", "100"])] {
        let out = dir.path().join(format!("csv-{rate}"));
        ok(&export(&args, &plan_file, &out));
        let mut want: Vec<String> =
            fx.plan.robots.iter().map(|r| format!("{}.csv", r.robot)).collect();
        want.sort();
        assert_eq!(files(&out), want);
        for rp in &fx.plan.robots {
            let r = robot_index(&fx.cell, &rp.robot);
            let limits = fx.cell.robots[r].chain.limits;
            let total = weldcell_safety::Timeline::new(&fx.cell, r, rp, fx.plan.time_model).total();
            let text = std::fs::read_to_string(out.join(format!("{}.csv", rp.robot))).unwrap();
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some("t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,state"));
            let rows: Vec<(f64, [f64; 6], String)> = lines
                .map(|l| {
                    let f: Vec<&str> = l.split(',').collect();
                    assert_eq!(f.len(), 8, "{l}");
                    let v = |i: usize| f[i].parse::<f64>().unwrap();
                    (v(0), [v(1), v(2), v(3), v(4), v(5), v(6)], f[7].to_string())
                })
                .collect();
            assert!(rows.len() >= 2);
            assert_eq!(rows[0].0, 0.0);
            for (got, want) in rows[0].1.iter().zip(&rp.start) {
                assert!((got - want).abs() < 1e-8, "first row is the start");
            }
            let dt = 1.0 / rate;
            let n = rows.len();
            for (k, w) in rows.windows(2).enumerate() {
                let step = w[1].0 - w[0].0;
                assert!(step > 0.0, "{}: time not increasing at row {k}", rp.robot);
                if k + 2 < n {
                    assert!((step - dt).abs() < 2e-6, "{}: step {step} at row {k}", rp.robot);
                } else {
                    assert!(step <= dt + 2e-6, "{}: last step {step}", rp.robot);
                }
                for (i, l) in limits.iter().enumerate() {
                    let v = (w[1].1[i] - w[0].1[i]).abs() / step;
                    assert!(
                        v <= l.velocity * 1.2,
                        "{}: joint {} at {v} rad/s > 1.2 × {} between t = {} and {}",
                        rp.robot,
                        i + 1,
                        l.velocity,
                        w[0].0,
                        w[1].0
                    );
                }
            }
            let last = rows[n - 1].0;
            assert!((last - total).abs() <= dt, "{}: last t {last} vs total {total}", rp.robot);
            assert!((last - total).abs() < 1e-5, "the final sample is the end itself");
            assert!(
                rows.iter().all(|r| ["moving", "at_joint", "done"].contains(&r.2.as_str())),
                "states"
            );
            let at_joint = rows.iter().filter(|r| r.2 == "at_joint").count() as f64 / rate;
            let weld = fx.cell.process.weld_time * rp.tasks.len() as f64;
            assert!(at_joint >= weld - 2.0 * dt * rp.tasks.len() as f64, "welds sampled");
        }
    }
}

/// Bad input: a plan for another cell, a damaged plan, a bad rate: exit 2, a clear message,
/// and nothing written (the output directory is not even created).
#[test]
fn bad_input_is_refused_and_nothing_is_written() {
    let fx = fixture();
    let (dir, plan_file) = workdir(fx);
    let out = dir.path().join("out");
    let check = |o: Output, needles: &[&str]| {
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "stderr: {e}");
        for n in needles {
            assert!(e.contains(n), "stderr lacks '{n}': {e}");
        }
        assert!(o.stdout.is_empty());
        assert!(!out.exists(), "--out was created: {:?}", files(&out));
    };

    // The plan against an edited copy of the default cell: another cell hash.
    let cell_dir = dir.path().join("cell");
    std::fs::create_dir(&cell_dir).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    for f in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
        std::fs::copy(src.join(f), cell_dir.join(f)).unwrap();
    }
    let toml = std::fs::read_to_string(cell_dir.join("cell.toml")).unwrap();
    assert_eq!(toml.matches("weld_time = 0.5").count(), 1);
    std::fs::write(
        cell_dir.join("cell.toml"),
        toml.replacen("weld_time = 0.5", "weld_time = 0.6", 1),
    )
    .unwrap();
    for fmt in ["rapid", "csv"] {
        let o = Command::new(BIN)
            .args(["export", fmt])
            .arg(&plan_file)
            .arg("--cell")
            .arg(&cell_dir)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        check(o, &["plan.json", "made for cell"]);
    }

    // Plans with the right hash but not what the planner makes for this cell: an air move that
    // does not start where the robot stands (the agents interpolate within a piece only), a
    // weld configuration off its joint, a waypoint jump, a joint welded twice, a joint the
    // robot does not reach, a robot the cell does not have. No robot may move on them.
    let good: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&plan_file).unwrap()).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let tampered: [(&str, Edit, &str); 6] = [
        (
            "seam",
            Box::new(|v| {
                let q = &mut v["robots"][0]["tasks"][1]["path"][0]["q"][2];
                *q = (q.as_f64().unwrap() + 0.001).into();
            }),
            "does not start where the robot stands",
        ),
        (
            "off-joint",
            Box::new(|v| {
                // 10 mrad on the shoulder: centimetres off the joint, a step no check refuses.
                let q = &mut v["robots"][0]["tasks"][0]["weld_q"][1];
                *q = (q.as_f64().unwrap() + 0.01).into();
            }),
            "the weld configuration is not on the joint",
        ),
        (
            "jump",
            Box::new(|v| {
                let q = &mut v["robots"][0]["tasks"][1]["path"][3]["q"][0];
                *q = (q.as_f64().unwrap() + 0.5).into();
            }),
            "jumps",
        ),
        (
            "twice",
            Box::new(|v| {
                let t = v["robots"][0]["tasks"][0].clone();
                v["robots"][0]["tasks"].as_array_mut().unwrap().push(t);
            }),
            "welded twice",
        ),
        (
            "unreached",
            Box::new(|v| {
                let t = v["robots"][1]["tasks"][0].clone();
                v["robots"][0]["tasks"].as_array_mut().unwrap().insert(0, t);
            }),
            "does not reach",
        ),
        (
            "stranger",
            Box::new(|v| {
                v["robots"][1]["robot"] = "r9".into();
                v["robots"][0]["gates"] = serde_json::json!([]); // they wait for r2
            }),
            "'r9' is not in cell",
        ),
    ];
    for (name, edit, why) in &tampered {
        let mut v = good.clone();
        edit(&mut v);
        let f = dir.path().join(format!("{name}.json"));
        std::fs::write(&f, serde_json::to_vec(&v).unwrap()).unwrap();
        check(export(&["csv"], &f, &out), &[&format!("{name}.json"), why]);
    }

    // A plan file naming another cell and hash.
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&plan_file).unwrap()).unwrap();
    v["cell_name"] = "other".into();
    v["cell_hash"] = "00".repeat(32).into();
    let other = dir.path().join("other-plan.json");
    std::fs::write(&other, serde_json::to_vec(&v).unwrap()).unwrap();
    for fmt in ["rapid", "csv"] {
        check(export(&[fmt], &other, &out), &["other-plan.json", "made for cell 'other'"]);
    }

    // Half a plan, and no plan at all.
    let bytes = std::fs::read(&plan_file).unwrap();
    let half = dir.path().join("half.json");
    std::fs::write(&half, &bytes[..bytes.len() / 2]).unwrap();
    check(export(&["rapid"], &half, &out), &["half.json"]);
    check(export(&["csv"], &dir.path().join("missing.json"), &out), &["missing.json"]);

    // Rates that are not a positive number.
    for rate in ["--rate=0", "--rate=-250", "--rate=NaN", "--rate=inf"] {
        check(export(&["csv", rate], &plan_file, &out), &["--rate"]);
    }
}

#[test]
fn bench_core_replays_the_plan_through_the_safety_core() {
    let fx = fixture();
    let (dir, plan_file) = workdir(fx);
    let o = Command::new(BIN)
        .args(["bench", "core"])
        .arg(&plan_file)
        .args(["--rounds", "1", "--rate", "200", "--idle-us", "0,50"])
        .output()
        .unwrap();
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    // "… N decisions (M of them in air moves) at 200 Hz per robot over T s of cell time …"
    let head = text.lines().next().unwrap();
    let num = |after: &str| -> f64 {
        let i = head.find(after).unwrap_or_else(|| panic!("no '{after}' in {head}"));
        head[..i].split_whitespace().last().unwrap().trim_start_matches('(').parse().unwrap()
    };
    let (decisions, air, cell_time) =
        (num(" decisions"), num(" of them in air"), num(" s of cell time"));
    // Both robots report every step until the last one finishes.
    let steps = decisions / 2.0;
    assert_eq!(decisions % 2.0, 0.0, "{head}");
    assert!(steps >= cell_time * 200.0 - 1.0 && steps <= cell_time * 200.0 + 2.0, "{head}");
    assert!(air > 0.0 && air < decisions, "{head}");
    assert!(head.contains(" 0 violations"), "{head}");
    for row in [
        "| Core::step on a pose |",
        "| Core::step on a pose that moved, 4096 KiB written between decisions |",
        "| Core::step on a pose that moved, asleep 0 µs between decisions |",
        "| Core::step on a pose that moved, asleep 50 µs between decisions |",
        "| forward kinematics + capsules |",
    ] {
        assert!(text.contains(row), "{text}");
    }
    // A missing plan is bad input, named.
    let o = Command::new(BIN)
        .args(["bench", "core"])
        .arg(dir.path().join("missing.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.json"));
}

/// `weldcell plan --paths-only --export FILE`: the grid line, the ant colony against A* over
/// every blocked pair (none failed, lengths within 1.10 of A*'s: the tolerance the ant colony
/// is held to), the cost model's summary; and the OBJ holds one polyline per move pair, every
/// vertex finite and every line index within its file.
#[test]
fn plan_paths_only_reports_aco_against_astar_and_exports_every_move() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("paths.obj");
    let o = Command::new(BIN)
        .args(["plan", "--paths-only", "--export"])
        .arg(&obj)
        .arg("--cache")
        .arg(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache"))
        .output()
        .unwrap();
    ok(&o);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("grid: ") && out.contains("obstacle cubes"), "{out}");
    let all = out.lines().find(|l| l.starts_with("| all |")).unwrap_or_else(|| panic!("{out}"));
    let f: Vec<&str> = all.split('|').map(str::trim).collect();
    let (blocked, median, worst): (usize, f64, f64) =
        (f[2].parse().unwrap(), f[4].parse().unwrap(), f[5].parse().unwrap());
    assert!(blocked > 0, "{all}");
    assert!((1.0 - 1e-9..=1.10).contains(&median) && worst <= 1.10, "{all}");
    for r in ["r1", "r2"] {
        let row = out.lines().find(|l| l.starts_with(&format!("| {r} |"))).unwrap();
        assert!(row.trim_end().ends_with("| 0 |"), "failed searches: {row}");
    }
    let moves: usize = out
        .lines()
        .filter_map(|l| l.trim().split_once(": ").filter(|(r, _)| r.starts_with('r')))
        .filter_map(|(_, rest)| rest.split_whitespace().next()?.parse::<usize>().ok())
        .sum();
    let text = std::fs::read_to_string(&obj).unwrap();
    let objects = text.lines().filter(|l| l.starts_with("o ")).count();
    assert_eq!(2 * objects, moves, "one polyline per move pair ({moves} moves)");
    let mut vertices = 0usize;
    for l in text.lines() {
        if let Some(v) = l.strip_prefix("v ") {
            let xyz: Vec<f64> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert!(xyz.len() == 3 && xyz.iter().all(|x| x.is_finite()), "{l}");
            vertices += 1;
        } else if let Some(ix) = l.strip_prefix("l ") {
            let ix: Vec<usize> = ix.split_whitespace().map(|x| x.parse().unwrap()).collect();
            assert!(ix.len() >= 2 && ix.iter().all(|&i| 1 <= i && i <= vertices), "{l}");
        }
    }
}
