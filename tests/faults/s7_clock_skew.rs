//! **S7 — an agent whose clock is skewed**: r2's agent counts time 1.5 times as fast as the
//! true clock (its pose timestamps and its lease counting; its physics is unchanged).
//!
//! Proves: the coordinator's clock check (least offset per window drifting by more than 25 %)
//! marks r2 untrusted (`untrusted`, reason `clock`), r2 counts as silent, gets Stop and stands,
//! and r1 is held (I2, bound: 250 ms wall after the `untrusted` event, measured on both traces;
//! measured: r1 27.3 ms — the 16.7 ms Hold braking and ticks — and r2 5.9 ms);
//! I1; I3 (no weld counted twice: each trace's welds step by one); I4: the operator ends the
//! stalled cell with SIGINT, every process exits and reports, nothing of the prefix is left but
//! its node counter.

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s7_a_skewed_agent_clock_is_caught_and_both_robots_stand() {
    let _serial = serial();
    let mut c = Cell::plan("s7");
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--fault", "clock-skew=1.5"]);
    c.wait_for("r2 untrusted", |e| {
        e.iter().any(|x| matches!(&x.event, LogEvent::Untrusted { robot, reason, .. } if robot == "r2" && reason == "clock"))
    });
    let t_bad =
        c.events().iter().find(|x| matches!(x.event, LogEvent::Untrusted { .. })).unwrap().wall_ns;
    // Both stand for 0.3 s (their own traces), then the operator ends the cell.
    c.wait_standing(
        &["r1", "r2"],
        t_bad,
        300_000_000,
        "a robot kept moving after r2's clock was caught",
    );
    let t_end = now_ns();
    for p in std::iter::once(c.coordinator.as_ref().unwrap().id())
        .chain(c.agents.values().map(|a| a.id()))
    {
        signal(p, "INT");
    }
    let events = c.events();
    let c_plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    for (name, t) in [("r1", &r1), ("r2", &r2)] {
        let stop = stopped_at(t, t_bad, t_end).unwrap();
        let ms = stop.saturating_sub(t_bad) as f64 * 1e-6;
        println!("S7: {name} stood {ms:.1} ms after r2's clock was caught");
        assert!(ms <= 250.0, "I2: {name} moved {ms} ms after the clock fault was caught");
    }
    assert!(
        events
            .iter()
            .any(|x| matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2"))
    );
    // I3 up to where the cell stalled: every weld counted once and dwelt in full.
    for (name, t) in [("r1", &r1), ("r2", &r2)] {
        check_i3(t, &c_plan, name, t.last().map_or(0, |k| k.welds));
    }
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S7: oracle's smallest distance {min:.4} m; exit codes {codes:?}");
    // I4: the coordinator ends as interrupted (130), the agents report the interruption.
    assert_eq!(codes[0], Some(130), "coordinator: {codes:?}");
    assert!(codes[1..].iter().all(|c| c.is_some()), "every agent exited: {codes:?}");
    audit.assert_clean(1);
}
