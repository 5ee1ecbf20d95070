//! Cells of another robot count than two, through the binary: one robot plans alone and runs
//! its plan; the three-robot cell runs end to end with one agent remote over Zenoh, the
//! four-robot cell with every agent local; more robots than the limit are refused.

use std::path::Path;
use std::process::Command;

use weldcell_model::files::DEFAULT_CELL;
use weldcell_proto::Plan;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

/// The default cell's files in `dir`, with `cell.toml` and `joints.csv` edited.
fn write_cell(dir: &Path, toml: impl Fn(&str) -> String, joints: impl Fn(&str) -> String) {
    for (name, bytes) in DEFAULT_CELL {
        let text = std::str::from_utf8(bytes).ok();
        let data = match (*name, text) {
            ("cell.toml", Some(t)) => toml(t).into_bytes(),
            ("joints.csv", Some(t)) => joints(t).into_bytes(),
            _ => bytes.to_vec(),
        };
        std::fs::write(dir.join(name), data).unwrap();
    }
}

/// One robot: the plan carries it alone, every joint in its order, and `run` welds them all
/// with no other robot to keep apart from.
#[test]
fn a_one_robot_cell_plans_and_runs_alone() {
    let dir = tempfile::tempdir().unwrap();
    write_cell(
        dir.path(),
        // Drop the second robot.
        |t| t[..t.rfind("[[robots]]").unwrap()].to_string(),
        // The joints on the first robot's side (ids 1–18).
        |t| {
            t.lines()
                .filter(|l| {
                    l.starts_with('#')
                        || l.starts_with("id")
                        || l.split(',')
                            .next()
                            .and_then(|id| id.parse::<u32>().ok())
                            .is_some_and(|id| id <= 18)
                })
                .map(|l| format!("{l}\n"))
                .collect()
        },
    );
    let cell = dir.path().join("cell.toml");
    let plan = dir.path().join("plan.json");
    let o = Command::new(BIN)
        .args(["plan", "--out"])
        .arg(&plan)
        .arg("--cache")
        .arg(dir.path().join("cache"))
        .arg(&cell)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let hash = weldcell_model::Cell::load(&cell).unwrap().hash;
    let p = Plan::decode(&std::fs::read(&plan).unwrap(), &hash).unwrap();
    assert_eq!(p.robots.len(), 1);
    let mut ids: Vec<u32> = p.robots[0].tasks.iter().map(|t| t.joint.parse().unwrap()).collect();
    ids.sort_unstable();
    assert_eq!(ids, (1..=18).collect::<Vec<_>>());
    let o = Command::new(BIN)
        .current_dir(dir.path())
        .args(["run", "--plan"])
        .arg(&plan)
        .arg(&cell)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{out}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("\"welds\":[18]") && out.contains("\"violations\":0"), "{out}");
}

/// The shipped three-robot cell, local and remote mixed: `weldcell run` plans it and runs r1's
/// and r2's agents over iceoryx2 and r3's over Zenoh (under its own iceoryx2 prefix, so Zenoh
/// is its only way to the coordinator); every weld is done, none interrupted, no violation,
/// and the coordinator's summary counts each robot's welds.
#[test]
fn the_three_robot_cell_runs_end_to_end_local_and_remote_with_every_weld_and_no_violation() {
    runs_end_to_end("three-robot", 3, 56, &["--remote", "r3"]);
}

/// The four-robot cell (two robots on each side of the part) as the three-robot one, every
/// agent local.
#[test]
fn the_four_robot_cell_runs_end_to_end_with_every_weld_and_no_violation() {
    runs_end_to_end("four-robot", 4, 72, &[]);
}

/// `weldcell run` on the shipped cell `name` with `extra` options: exit 0, every one of
/// `joints` welds done by the `robots` robots, none interrupted, no violation, no agent lost.
fn runs_end_to_end(name: &str, robots: usize, joints: u64, extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let cell = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("cells/{name}/cell.toml"));
    let o = Command::new(BIN)
        .current_dir(dir.path())
        .args(["run", "--cache"])
        .arg(dir.path().join("cache"))
        .args(extra)
        .arg(&cell)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{out}\n{err}");
    if extra.contains(&"--remote") {
        assert!(err.contains("over Zenoh"), "{err}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(out.lines().find(|l| l.starts_with('{')).expect("the summary line"))
            .unwrap();
    let welds: Vec<u64> =
        summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).collect();
    assert_eq!(welds.len(), robots, "{summary}");
    assert_eq!(welds.iter().sum::<u64>(), joints, "{summary}");
    assert_eq!(summary["violations"], 0, "{summary}");
    assert_eq!(summary["welds_interrupted"], 0, "{summary}");
    assert_eq!(summary["agents_lost"], 0, "{summary}");
    println!(
        "{name}: cell time {} s, planned {} s",
        summary["cell_time_s"], summary["predicted_cell_time_s"]
    );
}

/// More robots than the status sample has slots: `plan` names the limit, exits 2 and writes no
/// plan (the seven extra robots stand 5 m away and reach nothing; the cell itself loads).
#[test]
fn a_cell_of_nine_robots_is_refused_naming_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    write_cell(
        dir.path(),
        |t| {
            let mut t = t.to_string();
            for k in 0..7 {
                let a = std::f64::consts::TAU * k as f64 / 7.0;
                t.push_str(&format!(
                    "\n[[robots]]\nid = \"x{k}\"\nurdf = \"irb2400.urdf\"\nbase = {{ xyz = [{:.3}, {:.3}, 0.0], rpy = [0.0, 0.0, 0.0] }}\ntool = \"gtaw\"\nhome_deg = [0.0, -20.0, 10.0, 0.0, 80.0, 0.0]\n",
                    5.0 * a.cos(),
                    5.0 * a.sin()
                ));
            }
            t
        },
        str::to_string,
    );
    let plan = dir.path().join("plan.json");
    let o = Command::new(BIN)
        .args(["plan", "--out"])
        .arg(&plan)
        .arg("--cache")
        .arg(dir.path().join("cache"))
        .arg(dir.path().join("cell.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the cell has 9 robots; weldcell plans 1 to 8 robots per cell"), "{err}");
    assert!(!plan.exists(), "a plan was written");
}
