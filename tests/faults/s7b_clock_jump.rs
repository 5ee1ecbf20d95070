//! **S7b — an agent clock that jumps**: in the dwell of its fourth weld, r2's agent clock (its
//! pose timestamps and its lease counting) jumps once, 5 s of cell time forward or 2 s back, as a
//! wall clock stepped by NTP would; its physics (motion, the torch's dwell) is unchanged. The
//! weld under way is still dwelt in full (I3 by the joint angles: the dwell is timed by the
//! agent's physics, not its clock; timed by the clock, the forward jump would cut joint 28's
//! weld to 24 ms and still count it, and this test fails).
//!
//! Proves: the coordinator does not trust r2 across the jump (`untrusted`, reason `clock` from
//! the clock window's step, or `impossible_motion` where a pose moved while its time went
//! back); from the first untrusted pose r2 gets no Go and r1 holds, so both stand (I2, bound
//! one lease + Hold braking + two ticks + 10 ms = 40.7 ms wall after the `untrusted` event,
//! the window until r2 is trusted again asserted longer than it, so the check can fail;
//! measured on both traces 2026-12-18: both directions verdict `clock` at the window's end,
//! r1 1.0 ms and r2 2.0 ms after it (both already standing, r2 at the joint), trusted again
//! 668 ms later). A step back cannot stretch a lease: from the verdict the coordinator sends
//! no Go, so a Go whose expiry the step put further ahead on r2's clock is overridden at the
//! next lease. Once r2's clock runs even again it is trusted (`agent_joined`) and the cell
//! finishes; I1; I3 (every weld once, by counter and by joint angles);
//! I4 (every process exits 0, nothing left but the node counter).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

fn jump(secs: f64, name: &str) {
    let _serial = serial();
    let mut c = Cell::plan(name);
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--fault", &format!("clock-jump={secs}")]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    // The jump comes in r2's fourth weld: the first `untrusted` of r2 after its third.
    let third = r2.iter().find(|t| t.welds >= 3).expect("r2 welded three times").wall_ns;
    let bad = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::Untrusted { robot, .. } if robot == "r2")
                && x.wall_ns >= third
        })
        .unwrap_or_else(|| panic!("{name}: the jump was not caught: {events:#?}"));
    let t_bad = bad.wall_ns;
    let LogEvent::Untrusted { reason, .. } = &bad.event else { unreachable!() };
    let back = event_at(&events, "agent_joined", "r2", t_bad)
        .unwrap_or_else(|| panic!("{name}: r2 was never trusted again: {events:#?}"));
    // The bound: one lease, the Hold's braking, two ticks and 10 ms of scheduling; the window
    // until r2 is trusted again must be longer, or the check could not fail.
    let bound_ns = LEASE_WALL_NS + HOLD_STOP_WALL_NS + 2 * TICK_NS + 10_000_000;
    assert!(back - t_bad > bound_ns, "{name}: r2 trusted again too soon to judge I2");
    for (robot, t) in [("r1", &r1), ("r2", &r2)] {
        let stood = stopped_at(t, t_bad, back).unwrap();
        let ms = stood.saturating_sub(t_bad) as f64 * 1e-6;
        println!(
            "{name}: {robot} stood {ms:.1} ms after the verdict ({}), until r2 was trusted again {:.0} ms later",
            reason,
            (back - t_bad) as f64 * 1e-6
        );
        assert!(
            stood.saturating_sub(t_bad) <= bound_ns,
            "I2: {robot} moved {ms} ms after r2's clock jump was caught (bound {} ms)",
            bound_ns as f64 * 1e-6
        );
    }
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("{name}: oracle's smallest distance {min:.4} m");
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "I4: every process exits cleanly");
    audit.assert_clean(1);
}

#[test]
fn s7b_a_clock_that_jumps_forward_is_not_trusted_across_the_jump() {
    jump(5.0, "s7b_fwd");
}

#[test]
fn s7b_a_clock_that_jumps_back_is_not_trusted_across_the_jump_and_stretches_no_lease() {
    // Back by less than the cell time elapsed at the fourth weld (about 4.4 s), so that the
    // stamps really run backwards (a clock stamped below zero would read as 0: frozen).
    jump(-2.0, "s7b_back");
}
