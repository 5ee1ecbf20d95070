//! **S3b — the coordinator frozen (SIGSTOP) for longer than the loss timeout, then thawed
//! (SIGCONT).** Once both robots have stood 0.3 s of wall time the coordinator is continued.
//!
//! Proves: while the coordinator is frozen every robot stops by its lease (I2, as S3: on each
//! agent's own trace, from its last tick before the freeze was certain — the kernel reports
//! the coordinator stopped — bound one lease plus the tick that saw the stop and the trace
//! allowance); at the thaw the coordinator's own stall is no agent's silence: no `agent_lost`
//! in the whole run (no false lost/joined pair judged on the poses queued meanwhile); the cell
//! then finishes with every weld once (I3), the oracle agrees (I1), and every process exits 0
//! with nothing of the prefix left but its node counter (I4).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

/// Whether the kernel reports process `pid` stopped (state `T` in /proc/PID/stat).
fn stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit_once(')').map(|(_, rest)| rest.trim_start().starts_with('T')))
        .unwrap_or(false)
}

#[test]
fn s3b_a_frozen_coordinator_stops_every_robot_by_its_lease_and_its_thaw_loses_no_agent() {
    let _serial = serial();
    let mut c = Cell::plan("s3b");
    c.start();
    c.wait_for("a few welds", |e| {
        e.iter().filter(|x| matches!(x.event, LogEvent::WeldDone { .. })).count() >= 5
    });
    let pid = c.coordinator.as_ref().unwrap().id();
    let t_freeze = now_ns();
    signal(pid, "STOP");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while !stopped(pid) {
        assert!(std::time::Instant::now() < deadline, "the coordinator never stopped");
        std::thread::yield_now();
    }
    // Frozen for certain: no lease is decided from here until the thaw.
    let t_frozen = now_ns();
    c.wait_standing(
        &["r1", "r2"],
        t_freeze,
        300_000_000,
        "a robot kept moving, coordinator frozen",
    );
    let t_thaw = now_ns();
    signal(pid, "CONT");
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    for (name, t) in [("r1", &r1), ("r2", &r2)] {
        let s = lease_stop(t, t_frozen, t_thaw);
        println!(
            "S3b: {name} stood {:.2} ms after its last pose before the freeze (bound {:.2} ms: state {}, tick {:.2} ms)",
            s.ms(),
            s.bound_ns() as f64 * 1e-6,
            s.state,
            s.tick_ns as f64 * 1e-6
        );
        s.assert_within(name);
    }
    println!("S3b: frozen {:.0} ms", (t_thaw - t_frozen) as f64 * 1e-6);
    let lost: Vec<_> =
        events.iter().filter(|x| matches!(x.event, LogEvent::AgentLost { .. })).collect();
    assert!(lost.is_empty(), "the coordinator's own stall judged as an agent's silence: {lost:?}");
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    assert_eq!(summary["agents_lost"], 0);
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S3b: oracle's smallest distance {min:.4} m");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "I4: every process exits cleanly");
    audit.assert_clean(1);
}
