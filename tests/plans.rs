//! Invariants of the plans the planner writes, on real plans of the default cell.

use std::path::PathBuf;
use std::process::{Command, Output};

use weldcell_model::Cell;
use weldcell_proto::Plan;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// Invariant (ARCHITECTURE.md): the gates of one plan never hold both robots for each other.
/// A gate `(at, other, until)` keeps its robot from passing planned work time `at` until
/// `other` has reached `until`. Robot A's gate `(a, B, b')` and B's gate `(b, A, a')` would
/// hold both for each other if `a' > a` and `b' > b`: each waits for a point the other can only
/// reach by passing its own gate. Checked on real plans of the default cell: both cost
/// models, seeds 1 and 2; some of them have gates (else this test shows nothing).
#[test]
fn the_plans_gates_never_hold_both_robots_for_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let cell = Cell::load_default().unwrap();
    let mut total = 0;
    for mode in ["lazy", "exhaustive"] {
        for seed in ["1", "2"] {
            let f = dir.path().join(format!("{mode}-{seed}.json"));
            let o = Command::new(BIN)
                .args(["plan", "--cost-model", mode, "--seed", seed, "--out"])
                .arg(&f)
                .arg("--cache")
                .arg(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache"))
                .output()
                .unwrap();
            ok(&o);
            let plan = Plan::decode(&std::fs::read(&f).unwrap(), &cell.hash).unwrap();
            total += plan.robots.iter().map(|r| r.gates.len()).sum::<usize>();
            gates_never_hold_both(&plan);
        }
    }
    assert!(total > 0, "no plan has gates: this test shows nothing");
}

fn gates_never_hold_both(plan: &Plan) {
    for (i, a) in plan.robots.iter().enumerate() {
        for b in &plan.robots[i + 1..] {
            for ga in a.gates.iter().filter(|g| g.other == b.robot) {
                for gb in b.gates.iter().filter(|g| g.other == a.robot) {
                    assert!(
                        !(gb.until > ga.at && ga.until > gb.at),
                        "{} at {} waits for {} to reach {}, which waits at {} for {} to reach {}",
                        a.robot,
                        ga.at,
                        b.robot,
                        ga.until,
                        gb.at,
                        a.robot,
                        gb.until
                    );
                }
            }
        }
    }
}

/// A plan records where its cell lives: `export` and `bench core` without `--cell` use that
/// cell; once the cell is edited they refuse, naming the cell and both hashes' starts; a plan
/// of a cell that is not the embedded one and records no path names the cell it needs; and
/// `report` without `--cell` takes the run's cell from the `plan.json` beside the log, or says
/// it needs `--cell`.
#[test]
fn a_plan_finds_its_own_cell_and_says_which_one_it_needs() {
    let dir = tempfile::tempdir().unwrap();
    let cell_dir = dir.path().join("mycell");
    std::fs::create_dir_all(&cell_dir).unwrap();
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    for f in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
        std::fs::copy(src.join(f), cell_dir.join(f)).unwrap();
    }
    // Another cell: a faster weld.
    let toml = std::fs::read_to_string(cell_dir.join("cell.toml")).unwrap();
    std::fs::write(cell_dir.join("cell.toml"), toml.replace("weld_time = 0.5", "weld_time = 0.4"))
        .unwrap();
    let plan = dir.path().join("plan.json");
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg(&cell_dir)
        .arg("--out")
        .arg(&plan)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap());
    let p: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan).unwrap()).unwrap();
    let recorded = p["cell_path"].as_str().unwrap().to_string();
    assert_eq!(PathBuf::from(&recorded), cell_dir.join("cell.toml").canonicalize().unwrap());
    let export = |out: &str| {
        Command::new(BIN)
            .args(["export", "csv"])
            .arg(&plan)
            .arg("--out")
            .arg(dir.path().join(out))
            .output()
            .unwrap()
    };
    ok(&export("csv"));
    assert!(dir.path().join("csv/r1.csv").is_file());
    // Edited since: refused, nothing written.
    let toml = std::fs::read_to_string(cell_dir.join("cell.toml")).unwrap();
    std::fs::write(cell_dir.join("cell.toml"), toml.replace("weld_time = 0.4", "weld_time = 0.3"))
        .unwrap();
    let o = export("csv2");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&recorded) && err.contains("edited since") && err.contains("--cell"),
        "{err}"
    );
    assert!(!dir.path().join("csv2").exists());
    // No path recorded and not the embedded cell: the plan names the cell it needs.
    let mut p2 = p.clone();
    p2.as_object_mut().unwrap().remove("cell_path");
    let plan2 = dir.path().join("plan2.json");
    std::fs::write(&plan2, serde_json::to_vec(&p2).unwrap()).unwrap();
    let o = Command::new(BIN)
        .args(["export", "csv"])
        .arg(&plan2)
        .arg("--out")
        .arg(dir.path().join("csv3"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not the embedded default cell") && err.contains("--cell"), "{err}");
    // The embedded cell's plan records no path (the file is unchanged) and still exports.
    let plan3 = dir.path().join("plan3.json");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg("--out")
        .arg(&plan3)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap());
    let p3: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan3).unwrap()).unwrap();
    assert!(p3.get("cell_path").is_none());
    ok(&Command::new(BIN)
        .args(["export", "csv"])
        .arg(&plan3)
        .arg("--out")
        .arg(dir.path().join("csv4"))
        .output()
        .unwrap());
    // report: an event log with no plan.json beside it needs --cell.
    let log = dir.path().join("lonely").join("events.jsonl");
    std::fs::create_dir_all(log.parent().unwrap()).unwrap();
    std::fs::write(&log, "").unwrap();
    let o = Command::new(BIN).arg("report").arg(&log).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--cell"));
}

/// `plan --from`: the default cell with joint '1' moved 20 mm along its plate and joint '31'
/// removed, planned from the plan before the edit. Each robot keeps its joints (the split is
/// the earlier plan's), '1' is placed anew and '31' reported gone; the plan is checked as
/// every plan is (it decodes for the edited cell, passes `check_plan`, every joint once, no
/// violation predicted), and the plan cache is not used. A file that is no plan, and `--from`
/// with `--paths-only`, are refused with exit 2 and nothing written.
#[test]
fn a_plan_from_the_plan_before_an_edit_keeps_each_robots_joints_and_places_the_moved_one() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    let cell_dir = dir.path().join("cell");
    std::fs::create_dir(&cell_dir).unwrap();
    for f in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
        std::fs::copy(src.join(f), cell_dir.join(f)).unwrap();
    }
    let before = dir.path().join("before.json");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg(&cell_dir)
        .arg("--out")
        .arg(&before)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap());
    let old = Plan::decode(&std::fs::read(&before).unwrap(), &Cell::load(&cell_dir).unwrap().hash)
        .unwrap();
    let joints = std::fs::read_to_string(cell_dir.join("joints.csv")).unwrap();
    let moved = joints.lines().find(|l| l.starts_with("1,")).unwrap().to_string();
    assert!(moved.starts_with("1,-335.00,"), "{moved}");
    let edited: String = joints
        .lines()
        .filter(|l| !l.starts_with("31,"))
        .map(|l| if l == moved { l.replacen("1,-335.00,", "1,-315.00,", 1) } else { l.into() })
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(cell_dir.join("joints.csv"), edited).unwrap();
    let cell = Cell::load(&cell_dir).unwrap();
    let out = dir.path().join("after.json");
    let o = Command::new(BIN)
        .arg("plan")
        .arg(&cell_dir)
        .arg("--from")
        .arg(&before)
        .arg("--json")
        .arg("--out")
        .arg(&out)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["plan_cache"], "not used", "{v}");
    assert_eq!(v["from"]["kept"], cell.joints.len() - 1, "{v}");
    assert_eq!(v["from"]["placed"], serde_json::json!(["1"]), "{v}");
    assert_eq!(v["from"]["gone"], serde_json::json!(["31"]), "{v}");
    assert_eq!(v["violations"], 0, "{v}");
    let new = Plan::decode(&std::fs::read(&out).unwrap(), &cell.hash).unwrap();
    weldcell_safety::check_plan(&cell, &new).unwrap();
    let mut all: Vec<&str> =
        new.robots.iter().flat_map(|r| r.tasks.iter().map(|t| t.joint.as_str())).collect();
    all.sort();
    let mut want: Vec<&str> = cell.joints.iter().map(|j| j.id.as_str()).collect();
    want.sort();
    assert_eq!(all, want, "every joint once");
    for (a, b) in old.robots.iter().zip(&new.robots) {
        let set = |r: &weldcell_proto::RobotPlan| {
            let mut s: Vec<String> =
                r.tasks.iter().map(|t| t.joint.clone()).filter(|j| j != "1" && j != "31").collect();
            s.sort();
            s
        };
        assert_eq!(set(a), set(b), "{} keeps its joints", a.robot);
    }

    // Refused: no plan, and --from with --paths-only.
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "not a plan").unwrap();
    let out2 = dir.path().join("never.json");
    for extra in [vec![], vec!["--paths-only"]] {
        let from = if extra.is_empty() { &junk } else { &before };
        let o = Command::new(BIN)
            .arg("plan")
            .arg(&cell_dir)
            .arg("--from")
            .arg(from)
            .args(&extra)
            .arg("--out")
            .arg(&out2)
            .arg("--cache")
            .arg(&cache)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(if extra.is_empty() { "junk.json" } else { "--paths-only" }), "{err}");
        assert!(!out2.exists(), "nothing written");
    }
}

/// Invariant (ARCHITECTURE.md): a plan is the same on any number of cores. The default cell
/// planned cold on every core and pinned to one (`taskset -c N`: the planner's work queues see
/// one core and run every job in turn) gives the same plan file, byte for byte.
#[test]
fn the_plan_is_the_same_on_one_core_as_on_all() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert!(cores >= 2, "one core here: this test shows nothing");
    // The first processor this process may run on (not necessarily 0 in a container).
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let allowed = status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:")).unwrap();
    let first: String = allowed.trim().chars().take_while(|c| c.is_ascii_digit()).collect();
    let dir = tempfile::tempdir().unwrap();
    let plan = |pinned: bool| {
        let name = if pinned { "one-core" } else { "all-cores" };
        let out = dir.path().join(format!("{name}.json"));
        let mut c = if pinned {
            let mut c = Command::new("taskset");
            c.args(["-c", &first, BIN]);
            c
        } else {
            Command::new(BIN)
        };
        let o = c
            .args(["plan", "--out"])
            .arg(&out)
            .arg("--cache")
            .arg(dir.path().join(format!("{name}-cache")))
            .output()
            .expect("taskset (util-linux) runs");
        ok(&o);
        std::fs::read(&out).unwrap()
    };
    let (all, one) = (plan(false), plan(true));
    assert!(all == one, "the plan on one core differs from the plan on {cores}");
}
