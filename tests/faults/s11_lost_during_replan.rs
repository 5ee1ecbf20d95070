//! **S11 — a second robot lost while the first one's replan is under way.** The three-robot
//! cell (`cells/three-robot`) with `--on-loss replan`; r1's agent aborts (as under SIGKILL) at
//! 30 % of its planned work, and as soon as the log holds r1's `robot_out` record (the
//! coordinator then waits for the robots to stand or runs the planner for version 2), r2's
//! agent is SIGKILLed.
//!
//! Proves: no robot moves on a plan that counts on a dead robot — the coordinator asks for
//! version 3 with both robots out (two `robot_out` records, r1's with version 2, r2's with
//! version 3; no `replanned` record at all: the planner run for version 2 is ended), and r3's
//! trace shows no motion from r2's kill to its end but its braking (it stands within 250 ms
//! wall of the kill). With both r1 and r2 frozen where the kill left them (r2 mid-move), r3's
//! way back onto its paths, the rest of its air move, comes closer to the frozen r2 than the
//! core lets a robot move (d_safe + 2 · uncertainty + v_frozen · (lease + stop time)), so no
//! safe plan of version 3 exists: the planner refuses it, the log has a `replan_failed`
//! record of version 3, every robot stays held and the cell ends failed (the coordinator
//! exits 1, its `replan failed` error). Every joint is welded at most once (I3 from the joint
//! angles on the plan each robot followed, the three robots' welds disjoint); the independent
//! oracle finds no moment of any pair under d_safe outside a logged violation, the dead
//! robots frozen at their last trace ticks, and the log has none (I1, every pair); the two
//! killed agents are reported by their signals, r3's agent exits 0, and iceoryx2 leaves
//! nothing but the node counter (I4).

use std::collections::HashSet;

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s11_a_second_robot_lost_during_the_replan_ends_that_run_and_nobody_moves_on_a_stale_plan() {
    let _serial = serial();
    let (path, model) = three_robot_cell();
    let mut c = Cell::plan_cell("s11", Some(path));
    let cache = cache();
    c.start_coordinator(&["--on-loss", "replan", "--cache", cache.to_str().unwrap()]);
    c.start_agent("r1", &["--fault", "crash-at=0.3"]);
    c.start_agent("r2", &[]);
    c.start_agent("r3", &[]);
    c.wait_for("r1 out", |e| {
        e.iter().any(|x| matches!(&x.event, LogEvent::RobotOut { robot, .. } if robot == "r1"))
    });
    let mut killed = c.agents.remove("r2").unwrap();
    let t_kill = now_ns();
    killed.kill().unwrap(); // SIGKILL
    let r2_code = killed.wait().unwrap().code();
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    for x in events.iter().filter(|x| {
        matches!(
            x.event,
            LogEvent::RobotOut { .. } | LogEvent::Replanned { .. } | LogEvent::ReplanFailed { .. }
        )
    }) {
        println!("S11 log: {:?}", x.event);
    }
    // codes: the coordinator, then r1, r3 (r2 was taken out above).
    assert_eq!(codes[0], Some(1), "the coordinator ends the cell failed: {codes:?}");
    assert_eq!(codes[1], None, "r1's agent ended by its signal: {codes:?}");
    assert_eq!(r2_code, None, "r2's agent killed by its signal");
    assert_eq!(codes[2], Some(0), "r3's agent ends: {codes:?}");

    let outs: Vec<(String, u32, u64)> = events
        .iter()
        .filter_map(|x| match &x.event {
            LogEvent::RobotOut { robot, version, .. } => Some((robot.clone(), *version, x.wall_ns)),
            _ => None,
        })
        .collect();
    let outs_named: Vec<(&str, u32)> = outs.iter().map(|(r, v, _)| (r.as_str(), *v)).collect();
    assert_eq!(outs_named, [("r1", 2), ("r2", 3)], "both robots out, version 3 asked for");
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Replanned { .. })),
        "no plan in force after the plan the dead robots were in"
    );
    let failed = events
        .iter()
        .find_map(|x| match &x.event {
            LogEvent::ReplanFailed { version, .. } => Some((*version, x.wall_ns)),
            _ => None,
        })
        .expect("a replan_failed record");
    assert_eq!(failed.0, 3, "the replan of version 3 failed");
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Violation { .. })),
        "violations logged"
    );
    assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: true, .. }));

    let traces: Vec<Vec<Tick>> = ["r1", "r2", "r3"]
        .iter()
        .map(|r| trace(&dir.path().join(format!("trace-{r}.csv"))))
        .collect();
    // r3 stands from the kill (its braking aside) to the end of its trace.
    let stood = stopped_at(&traces[2], t_kill, u64::MAX).expect("r3's trace after the kill");
    let brake_ms = stood.saturating_sub(t_kill) as f64 * 1e-6;
    assert!(brake_ms <= 250.0, "r3 moved {brake_ms} ms after r2's kill");

    // I3: each robot's welds from the joint angles, on the plan it followed.
    let (r1_full, _) = dwelt(&traces[0], &plan_tasks(&plan, "r1"), "r1");
    let (r2_full, _) = dwelt(&traces[1], &plan_tasks(&plan, "r2"), "r2");
    let (r3_full, _) = dwelt(&traces[2], &plan_tasks(&plan, "r3"), "r3");
    let sets: Vec<HashSet<&String>> =
        [&r1_full, &r2_full, &r3_full].iter().map(|v| v.iter().collect()).collect();
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        assert!(
            sets[a].is_disjoint(&sets[b]),
            "a joint welded twice: {:?}",
            sets[a].intersection(&sets[b])
        );
    }
    // I1 on every pair, the dead robots at their last true configurations.
    let oracle = Oracle::of(model);
    let mut min = f64::INFINITY;
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        let timeline = oracle.pair_timeline((a, &traces[a]), (b, &traces[b]));
        min = min.min(check_i1(&timeline, &events, 100_000_000));
    }
    println!(
        "S11: r1 out → r2 killed {:.0} ms, r2 killed → replan_failed {:.0} ms (wall); r3 stood {brake_ms:.1} ms after the kill; welds r1 {}, r2 {}, r3 {}; smallest distance of any pair {min:.3} m",
        t_kill.saturating_sub(outs[0].2) as f64 * 1e-6,
        failed.1.saturating_sub(t_kill) as f64 * 1e-6,
        r1_full.len(),
        r2_full.len(),
        r3_full.len(),
    );
    audit.assert_clean(1);
}
