//! **S4 — the planner crashes (SIGABRT) before it answers.**
//!
//! Proves: no robot moves (no coordinator or agent is started, no event log, no plan file),
//! the error is clear (the launcher names the planner and its signal) with a non-zero exit,
//! nothing of the prefix is in /dev/shm or under /tmp/iceoryx2 (I4: not even a node counter,
//! no node was made); a retry without the fault runs the cell to the end with every weld once
//! (I3), and `weldcell run` removes what its cell left, the node counter included (I4: the
//! audit finds nothing). I1/I2 hold trivially: nothing moved, so there is no timing bound.

use std::process::Command;

use crate::harness::*;

#[test]
fn s4_a_planner_crash_starts_no_robot_and_a_retry_works() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcf{}s4_", std::process::id());
    let run = |extra: &[&str]| {
        Command::new(if extra.contains(&"--inject") { ROGUE } else { BIN })
            .args(["run", "--time-scale", "4", "--prefix", &prefix, "--dir"])
            .arg(dir.path())
            .args(extra)
            .env("WELDCELL_CACHE", cache())
            .output()
            .unwrap()
    };
    let out = run(&["--inject", "planner=crash"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("the planner failed") && err.contains("no robot was started"), "{err}");
    assert!(err.contains("signal: 6") || err.contains("SIGABRT"), "the crash is named: {err}");
    for f in ["plan.json", "events.jsonl", "summary.json"] {
        assert!(!dir.path().join(f).exists(), "{f} exists after the crash");
    }
    audit(&prefix).assert_clean(0);
    // The retry.
    let out = run(&[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert_eq!(welds, 31);
    assert_eq!(summary["violations"], 0);
    audit(&prefix).assert_clean(0);
}
