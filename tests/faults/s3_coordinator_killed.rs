//! **S3 — the coordinator killed (SIGKILL) mid-run, then restarted.**
//!
//! Proves: with no coordinator, every robot stops when its lease runs out (I2). A `Go` runs out
//! one lease (30 ms of cell time, 10 ms wall at time scale 3) after the pose it was decided on,
//! on the agent's own clock, however late it arrives, and the agent moves only up to that
//! moment; its trace sees the stop at the tick after (one tick, 2 ms at 500 Hz). The trace does
//! not record lease receipts, so the last lease's pose is bounded by the agent's last tick
//! recorded before the coordinator was reaped (SIGKILL, then `wait`): asserted on each agent's
//! own trace, the first tick of its standing tail lies at most one lease plus that tick's
//! recorded interval after that pose, plus 0.5 ms for the trace's recording latency
//! (`TRACE_SLACK_NS`: a lease is exactly five ticks, so the tick at its end often finds it a
//! hair from running out): bound 12.5 ms; measured over three runs 7.1–12.0 ms, each time in
//! state `Stopped`, i.e. the lease ran out (a robot a `Hold` braked instead would be allowed
//! its 16.7 ms braking, `LeaseStop::bound_ns`). A restarted coordinator
//! recovers its progress from the event log (`recovered` with the welds logged so far, event
//! numbers continue) and finishes the cell; no weld is lost or done twice (I3: each trace's
//! welds step up by one to the plan's count; no `weld_done` repeats a recovered count); I1;
//! I4 (the killed coordinator is reported by its exit status, the rest exit 0; its dead node's
//! files were removed by iceoryx2's own stale-node cleanup when the new coordinator started:
//! the audit finds nothing of the prefix in /dev/shm or under /tmp/iceoryx2 but its node
//! counter).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s3_without_a_coordinator_every_robot_stops_within_its_lease_and_a_restart_finishes_the_cell() {
    let _serial = serial();
    let mut c = Cell::plan("s3");
    c.start();
    c.wait_for("a few welds", |e| {
        e.iter().filter(|x| matches!(x.event, LogEvent::WeldDone { .. })).count() >= 5
    });
    let mut coord = c.coordinator.take().unwrap();
    let t_kill = now_ns();
    coord.kill().unwrap(); // SIGKILL
    let killed = coord.wait().unwrap();
    // Reaped: from here on no lease can be decided, so none rests on a later pose.
    let t_dead = now_ns();
    // Wait until both robots have stood still for 0.3 s (their own traces).
    c.wait_standing(
        &["r1", "r2"],
        t_dead,
        300_000_000,
        "a robot kept moving without a coordinator",
    );
    let t_restart = now_ns();
    let before = c.events();
    let (w1, w2) = (last_welds(&before, "r1"), last_welds(&before, "r2"));
    c.start_coordinator(&[]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    // I2 on the agents' own traces.
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    for (name, t) in [("r1", &r1), ("r2", &r2)] {
        let s = lease_stop(t, t_dead, t_restart);
        println!(
            "S3: {name} stood {:.2} ms after its last pose before the kill (bound {:.2} ms: state {}, tick {:.2} ms; {:.2} ms after the kill was sent)",
            s.ms(),
            s.bound_ns() as f64 * 1e-6,
            s.state,
            s.tick_ns as f64 * 1e-6,
            s.stop_ns.saturating_sub(t_kill) as f64 * 1e-6
        );
        s.assert_within(name);
    }
    // Recovery from the log.
    let rec = events
        .iter()
        .find(|x| matches!(x.event, LogEvent::Recovered { .. }))
        .expect("a recovered event");
    let LogEvent::Recovered { welds, .. } = &rec.event else { unreachable!() };
    assert_eq!(welds["r1"], w1);
    assert_eq!(welds["r2"], w2);
    let seqs: Vec<u64> = events.iter().map(|x| x.seq).collect();
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "event numbers continue: {seqs:?}");
    for x in events.iter().filter(|x| x.seq > rec.seq) {
        if let LogEvent::WeldDone { robot, welds, .. } = &x.event {
            let prior = if robot == "r1" { w1 } else { w2 };
            assert!(*welds > prior, "I3: a weld counted twice: {x:?}");
        }
    }
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    let oracle = Oracle::new();
    let min = check_i1(&oracle.timeline(&r1, &r2), &events, 100_000_000);
    println!("S3: oracle's smallest distance {min:.4} m");
    // I4: the killed coordinator is reported (no exit code: a signal), the rest exit 0.
    assert_eq!(killed.code(), None);
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    // The killed coordinator's node was found dead, and its resources removed, by iceoryx2's
    // own stale-node cleanup when the new coordinator's node was made: nothing of it is left,
    // only the prefix's node counter (which no process of a cell started by hand removes).
    println!("S3: iceoryx2 left {audit:?}");
    audit.assert_clean(1);
}
