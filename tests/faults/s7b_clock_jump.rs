//! **S7b — an agent clock that jumps**: in the dwell of its fourth weld, r2's agent clock (its
//! pose timestamps and its lease counting) jumps once, 5 s of cell time forward or back, as a
//! wall clock stepped by NTP would; its physics (motion, the torch's dwell) is unchanged. The
//! weld under way is still dwelt in full (I3 by the joint angles: with the dwell counted on
//! the agent's clock, as before session 14, the forward jump cut joint 28's weld to 24 ms and
//! counted it — this test failed so).
//!
//! Proves: the coordinator does not trust r2 across the jump (`untrusted`: a step back makes
//! its next moving pose impossible motion — time went backwards while it moved; a step forward
//! shows as the clock window's step, reason `clock`); from the first untrusted pose r2 gets no
//! Go and r1 holds, so both stand (I2, bound 250 ms wall after the `untrusted` event, measured
//! on both traces: lease, Hold braking 16.7 ms, ticks; measured 2026-12-18: forward, verdict
//! `clock`, r1 1.0 ms and r2 2.1 ms (both were already standing at the joint), trusted again
//! 668 ms later; back, verdict `impossible_motion`, r1 19.0 ms and r2 10.0 ms, trusted again
//! 118 ms later);
//! a step back cannot stretch a lease (the coordinator answers with Hold at once, so the stale
//! Go whose expiry now lies 5 s ahead on r2's clock is overridden); once r2's clock runs even
//! again it is trusted (`agent_joined`) and the cell finishes; I1; I3 (every weld once);
//! I4 (every process exits 0, nothing left but the node counter).

use crate::harness::*;

fn jump(secs: f64, name: &str) {
    let _serial = serial();
    let mut c = Cell::plan(name);
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--fault", &format!("clock-jump={secs}")]);
    c.wait_for("the end", |e| e.iter().any(|x| x["event"] == "end"));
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
            x["event"] == "untrusted"
                && x["robot"] == "r2"
                && x["wall_ns"].as_u64().unwrap_or(0) >= third
        })
        .unwrap_or_else(|| panic!("{name}: the jump was not caught: {events:#?}"));
    let t_bad = bad["wall_ns"].as_u64().unwrap();
    let back = event_at(&events, "agent_joined", "r2", t_bad)
        .unwrap_or_else(|| panic!("{name}: r2 was never trusted again: {events:#?}"));
    for (robot, t) in [("r1", &r1), ("r2", &r2)] {
        let stood = stopped_at(t, t_bad, back).unwrap();
        let ms = stood.saturating_sub(t_bad) as f64 * 1e-6;
        println!(
            "{name}: {robot} stood {ms:.1} ms after the verdict ({}), until r2 was trusted again {:.0} ms later",
            bad["reason"],
            (back - t_bad) as f64 * 1e-6
        );
        assert!(ms <= 250.0, "I2: {robot} moved {ms} ms after r2's clock jump was caught");
    }
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("{name}: oracle's smallest distance {min:.4} m");
    let tasks = tasks(&plan);
    check_i3(&r1, tasks["r1"], "r1");

    check_dwells(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, tasks["r2"], "r2");

    check_dwells(&r2, &plan, "r2", tasks["r2"]);
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "I4: every process exits cleanly");
    audit.assert_clean(1);
}

#[test]
fn s7b_a_clock_that_jumps_forward_is_not_trusted_across_the_jump() {
    jump(5.0, "s7b_fwd");
}

#[test]
fn s7b_a_clock_that_jumps_back_is_not_trusted_across_the_jump_and_stretches_no_lease() {
    jump(-5.0, "s7b_back");
}
