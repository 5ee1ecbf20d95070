//! Bad input to the commands beyond the cell files: a plan for a one-joint cell and bad cells
//! that leave no plan behind, a plan no robot may run, a missing plan or coordinator, an
//! existing certificate directory, a corrupted arm state, refused option pairs. Each ends with a
//! clear message, a non-zero exit and nothing half-written.

mod common;

use common::{BIN, CellCopy};
use std::path::Path;
use std::process::Command;

/// A copy of the default cell with only joint 1, and the joint list's kept lines (comments,
/// header, joint 1) — quick to plan.
fn one_joint_cell() -> (CellCopy, Vec<String>) {
    let c = CellCopy::new();
    let keep: Vec<String> = c
        .read("joints.csv")
        .lines()
        .filter(|l| l.starts_with('#') || l.starts_with("id,") || l.starts_with("1,"))
        .map(str::to_string)
        .collect();
    c.write("joints.csv", &(keep.join("\n") + "\n"));
    (c, keep)
}

/// `weldcell plan` on a one-joint cell plans it (one robot idle); the plan file is written
/// whole, and bad cells leave no plan file behind.
#[test]
fn plan_one_joint_cell_and_refuse_bad_ones() {
    let (c, keep) = one_joint_cell();
    let out = c.path("plan.json");
    let cache = c.path("cache");
    let run = |dir: &Path| {
        Command::new(BIN)
            .args(["plan", "--out"])
            .arg(&out)
            .arg("--cache")
            .arg(&cache)
            .arg(dir)
            .output()
            .unwrap()
    };
    let o = run(c.dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let plan = std::fs::read_to_string(&out).unwrap();
    assert!(plan.contains("\"joint\": \"1\""), "{plan}");
    std::fs::remove_file(&out).unwrap();
    // An empty joint list: exit 2, no plan written.
    c.write("joints.csv", &(keep[..keep.len() - 1].join("\n") + "\n"));
    let o = run(c.dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the joint list is empty"));
    assert!(!out.exists());
}

/// A plan timed by the paper's plain L / v (joint-speed limits ignored) is written by
/// `plan --time-model paper` for study and export, but coordinator and agent refuse it:
/// exit 2, the file and the reason named, no event log begun.
#[test]
fn a_paper_timed_plan_is_planned_but_no_robot_runs_it() {
    let (c, _) = one_joint_cell();
    let plan = c.path("paper.json");
    let o = Command::new(BIN)
        .args(["plan", "--time-model", "paper", "--out"])
        .arg(&plan)
        .arg("--cache")
        .arg(c.path("cache"))
        .arg(c.dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&plan).unwrap();
    assert!(text.contains("\"time_model\": \"paper\""), "{text}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("robots will not run it"));
    let log = c.path("events.jsonl");
    let prefix = format!("wcpaper{}_", std::process::id());
    for role in [&["agent", "--robot", "r1"][..], &["coordinator", "--log"][..]] {
        let mut cmd = Command::new(BIN);
        cmd.args(role);
        if role[0] == "coordinator" {
            cmd.arg(&log);
        }
        let out =
            cmd.arg("--plan").arg(&plan).args(["--prefix", &prefix]).arg(c.dir.path()).output();
        let out = out.unwrap();
        assert_eq!(out.status.code(), Some(2), "{role:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("paper.json") && e.contains("not for running"), "{e}");
    }
    assert!(!log.exists(), "the refused coordinator began an event log");
}

/// An agent with neither a plan file nor a coordinator to get one from does not start.
#[test]
fn an_agent_without_a_plan_or_a_coordinator_to_ask_is_refused() {
    let out = Command::new(BIN).args(["agent", "--robot", "r1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--plan FILE is needed"), "{stderr}");
}

/// `weldcell certs` never overwrites: an existing directory is refused and left as it was.
#[test]
fn certs_refuses_an_existing_directory_and_leaves_it_alone() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ca.pem"), "mine").unwrap();
    let out = Command::new(BIN).arg("certs").arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already exists"));
    assert_eq!(std::fs::read_to_string(dir.path().join("ca.pem")).unwrap(), "mine");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// A corrupted arm state: the agent refuses to start (naming the file), the robot does not
/// move, and the file is left as it was.
#[test]
fn a_corrupted_arm_state_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    let st = Command::new(BIN)
        .args(["plan", "--out"])
        .arg(&plan)
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let state = dir.path().join("r1.state");
    for bad in [
        "weldcell-arm-state-v1 3 0.1 0.2 1 nan 0 0 0 0 0\n",
        "weldcell-arm-state-v1 99999 0 0 0 0 0 0 0 0 0\n",
        "weldcell-arm-state-v1 0 0 0 0 3 3 3 3 3 3\n",
        "garbage\n",
    ] {
        std::fs::write(&state, bad).unwrap();
        let out = Command::new(BIN)
            .args(["agent", "--robot", "r1", "--prefix", &format!("wcbad{}_", std::process::id())])
            .arg("--plan")
            .arg(&plan)
            .arg("--state")
            .arg(&state)
            .arg("--trace")
            .arg(dir.path().join("trace.csv"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad}: the agent started");
        assert!(stderr.contains("r1.state"), "{bad}: {stderr}");
        assert_eq!(std::fs::read_to_string(&state).unwrap(), bad, "the state file was changed");
        assert!(
            !dir.path().join("trace.csv").exists()
                || std::fs::read_to_string(dir.path().join("trace.csv")).unwrap().is_empty(),
            "{bad}: the agent ticked"
        );
        // Refused before any transport resource was made: nothing of its prefix in /dev/shm.
        let prefix = format!("wcbad{}_", std::process::id());
        let left: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        assert!(left.is_empty(), "{bad}: left in /dev/shm: {left:?}");
    }
}

/// `--busy-poll` with `--realtime` would spin at real-time priority: refused by the argument
/// parser before anything starts (exit 2, both flags named, no run directory, no event log),
/// for `run` and for the coordinator alone.
#[test]
fn busy_poll_with_realtime_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let log = dir.path().join("events.jsonl");
    let (run_s, log_s) = (run_dir.to_str().unwrap(), log.to_str().unwrap());
    for args in [
        vec!["run", "--busy-poll", "--realtime", "--dir", run_s],
        vec!["coordinator", "--busy-poll", "--realtime", "--plan", "none.json", "--log", log_s],
    ] {
        let out = Command::new(BIN).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("--busy-poll") && stderr.contains("--realtime"), "{stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!run_dir.exists(), "{args:?}: a run directory was made");
        assert!(!log.exists(), "{args:?}: an event log was made");
    }
}

#[test]
fn a_millimetre_mesh_declared_in_metres_names_the_unit() {
    // Once an allocation of 187 TB for the distance field; now a message naming the unit.
    let c = CellCopy::new();
    c.edit("cell.toml", "unit = \"mm\"", "unit = \"m\"");
    c.rejects(&["workpiece.stl", "across", "workpiece.unit = \"mm\""]);
}

#[test]
fn a_mesh_a_thousand_times_too_small_names_the_unit() {
    // A mesh in metres declared in millimetres: 1.3 mm across.
    let c = CellCopy::new();
    let stl = std::fs::read(c.path("workpiece.stl")).unwrap();
    // Binary STL: 80-byte header, u32 count, then 50 bytes per triangle (normal, 3 vertices).
    let mut out = stl.clone();
    let n = u32::from_le_bytes(stl[80..84].try_into().unwrap()) as usize;
    for t in 0..n {
        for v in 1..4 {
            for k in 0..3 {
                let at = 84 + t * 50 + v * 12 + k * 4;
                let x = f32::from_le_bytes(out[at..at + 4].try_into().unwrap()) / 1000.0;
                out[at..at + 4].copy_from_slice(&x.to_le_bytes());
            }
        }
    }
    std::fs::write(c.path("workpiece.stl"), out).unwrap();
    c.rejects(&["workpiece.stl", "across", "workpiece.unit = \"m\""]);
}

#[test]
fn every_joint_off_the_part_is_named_in_one_pass() {
    // Two joints floating above the floor plate (z = 700 mm) and one no robot reaches: all
    // three in one message, each by id, with its distance.
    let c = CellCopy::new();
    let mut t = c.read("joints.csv");
    t.push_str("float40,-335.0,-300.0,740.0,0.0,0.0,1.0,floor\n");
    t.push_str("float5,-335.0,-60.0,705.0,0.0,0.0,1.0,floor\n");
    t.push_str("far,3000.0,0.0,700.0,0.0,0.0,1.0,floor\n");
    c.write("joints.csv", &t);
    c.rejects(&[
        "joints.csv",
        "joint 'float40': 40.0 mm from the workpiece's surface",
        "joint 'float5': 5.0 mm from the workpiece's surface",
        "joint 'far'",
        "no robot reaches",
        "problems with weld joints",
    ]);
}

#[test]
fn a_joint_within_the_surface_tolerance_loads() {
    // 1 mm above the plate, under the default 2 mm tolerance: the cell loads.
    let c = CellCopy::new();
    let mut t = c.read("joints.csv");
    t.push_str("near,-250.0,-120.0,701.0,0.0,0.0,1.0,floor\n");
    c.write("joints.csv", &t);
    let (code, stdout, stderr) = c.run("check");
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("reach (32 weld joints"), "{stdout}");
}
