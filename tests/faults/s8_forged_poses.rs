//! **S8 — an agent that reports an impossible pose, or claims the other robot's id**, over
//! iceoryx2: r2's agent, after its third weld, reports joint 1 a radian off for 50 ticks (its
//! true motion is unchanged: the trace records the truth); r1's agent, after its third weld,
//! also sends 50 poses claiming to be r2 on its own service. Again over Zenoh: r2 remote
//! (its own iceoryx2 prefix) claims to be r1 on its own key — the coordinator routes Zenoh
//! poses by key and rejects a sample whose id differs — while r1, local, reports the jump.
//!
//! Proves: the impossible poses are rejected (joint speed over its limit on the agent's own
//! clock), counted, raise one `untrusted` event, and do not advance r2's sequence, so its
//! genuine poses are trusted again; while untrusted r2 counts as silent and r1 is held (I2).
//! The claims are rejected by the service/id check and counted as corrupt. The cell finishes
//! with every weld once (I3), no violation, the oracle agrees (I1), every process exits 0 and
//! no shared memory is left (I4).

use crate::harness::*;

#[test]
fn s8_impossible_poses_and_claims_of_another_id_are_rejected_and_counted() {
    let _serial = serial();
    let mut c = Cell::plan("s8");
    c.start_coordinator(&[]);
    c.start_agent("r1", &["--fault", "claim-other-id"]);
    c.start_agent("r2", &["--fault", "report-jump"]);
    check(c, "r2", "r1");
}

#[test]
fn s8_over_zenoh_the_same_is_rejected_and_counted() {
    let _serial = serial();
    let mut c = Cell::plan("s8z");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let own = format!("{}remote_", c.prefix);
    c.start_coordinator(&["--listen", &ep]);
    c.start_agent("r1", &["--fault", "report-jump"]);
    c.start_agent("r2", &["--fault", "claim-other-id", "--connect", &ep, "--prefix", &own]);
    check(c, "r1", "r2");
}

/// The checks: `jumper`'s impossible poses, `claimer`'s claims.
fn check(c: Cell, jumper: &str, claimer: &str) {
    c.wait_for("the end", |e| e.iter().any(|x| x["event"] == "end"));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("summary.json")).unwrap_or_else(|e| {
            let err: Vec<String> = std::fs::read_dir(dir.path())
                .unwrap()
                .flatten()
                .filter(|f| f.file_name().to_string_lossy().ends_with(".err"))
                .map(|f| std::fs::read_to_string(f.path()).unwrap_or_default())
                .collect();
            let lines: Vec<String> = events
                .iter()
                .filter(|x| x["event"] != "weld_done")
                .map(|x| x.to_string())
                .collect();
            panic!("no summary ({e}): {err:?}\n{}", lines.join("\n"))
        }),
    )
    .unwrap();
    println!("S8: summary {summary}");
    assert!(summary["corrupt"].as_u64().unwrap() >= 50, "claims counted as corrupt: {summary}");
    assert!(summary["rejected"].as_u64().unwrap() >= 50, "impossible poses rejected: {summary}");
    let untrusted: Vec<_> = events.iter().filter(|x| x["event"] == "untrusted").collect();
    assert!(
        untrusted.iter().any(|x| x["robot"] == jumper && x["reason"] == "impossible_motion"),
        "{untrusted:?}"
    );
    assert!(
        !untrusted.iter().any(|x| x["robot"] == claimer),
        "{claimer}'s genuine poses stay trusted"
    );
    assert_eq!(summary["violations"], 0);
    let tasks = tasks(&plan);
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    check_i3(&r1, tasks["r1"], "r1");
    check_i3(&r2, tasks["r2"], "r2");
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S8: oracle's smallest distance {min:.4} m");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    assert_eq!(audit.shm, 0);
}
