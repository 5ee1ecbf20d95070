//! **S11 — a second robot lost while the first one's replan is under way.** The three-robot
//! cell (`cells/three-robot`) with `--on-loss replan`; r1's agent aborts (as under SIGKILL) at
//! 30 % of its planned work, and as soon as the log holds r1's `robot_out` record (the
//! coordinator then waits for the robots to stand or runs the planner for version 2), r2's
//! agent is SIGKILLed.
//!
//! Proves: no robot moves on a plan that counts on a dead robot — the coordinator asks for
//! version 3 with both robots out (two `robot_out` records, r1's with version 2, r2's with
//! version 3; no plan of version 2 is ever in force: the planner run for it is ended), and
//! r3's trace shows no motion from r2's kill (but its braking: it stands within 250 ms wall)
//! until a plan of version 3 is in force. Then one of the two safe endings, as the planner
//! finds with both r1 and r2 frozen where the kills left them:
//! - **replanned**: version 3 gives r3 the welds it still reaches around the two frozen
//!   robots and none to r1 or r2; r3 finishes them and the cell ends (coordinator exit 0),
//!   every joint welded once or reported not done with its reason;
//! - **no safe plan**: r3's way back onto its paths comes closer to a frozen robot than the
//!   core lets a robot move, the log has a `replan_failed` record of version 3, every robot
//!   stays held to the end and the cell ends failed (coordinator exit 1).
//!
//! In both, every joint is welded at most once (I3 from the joint angles over every plan each
//! robot followed, the three robots' welds disjoint); the independent oracle finds no moment
//! of any pair under d_safe outside a logged violation, the dead robots frozen at their last
//! trace ticks, and the log has none (I1, every pair); the two killed agents are reported by
//! their signals, r3's agent exits 0, and iceoryx2 leaves nothing but the node counter (I4).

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
    let replanned: Vec<(u32, u64)> = events
        .iter()
        .filter_map(|x| match &x.event {
            LogEvent::Replanned { version, .. } => Some((*version, x.wall_ns)),
            _ => None,
        })
        .collect();
    let failed = events.iter().find_map(|x| match &x.event {
        LogEvent::ReplanFailed { version, .. } => Some((*version, x.wall_ns)),
        _ => None,
    });
    assert!(
        replanned.iter().all(|(v, _)| *v == 3),
        "a plan in force that counts on a dead robot: {replanned:?}"
    );
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Violation { .. })),
        "violations logged"
    );
    let ending = match (replanned.as_slice(), failed) {
        ([(3, t)], None) => {
            assert_eq!(codes[0], Some(0), "the coordinator finishes the cell: {codes:?}");
            assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: false, .. }));
            Ending::Replanned(*t)
        }
        ([], Some((3, t))) => {
            assert_eq!(codes[0], Some(1), "the coordinator ends the cell failed: {codes:?}");
            assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: true, .. }));
            Ending::Failed(t)
        }
        other => panic!("neither a plan of version 3 nor its failure: {other:?}"),
    };

    let traces: Vec<Vec<Tick>> = ["r1", "r2", "r3"]
        .iter()
        .map(|r| trace(&dir.path().join(format!("trace-{r}.csv"))))
        .collect();
    // r3 stands from the kill (its braking aside) until a plan of version 3 is in force, or to
    // the end of its trace.
    let until = match ending {
        Ending::Replanned(t) => t,
        Ending::Failed(_) => u64::MAX,
    };
    let stood = stopped_at(&traces[2], t_kill, until).expect("r3's trace after the kill");
    let brake_ms = stood.saturating_sub(t_kill) as f64 * 1e-6;
    assert!(brake_ms <= 250.0, "r3 moved {brake_ms} ms after r2's kill");

    // I3: each robot's welds from the joint angles, over every plan it followed.
    let v3 = dir.path().join("plan-v3.json");
    let followed: Vec<&std::path::Path> = match ending {
        Ending::Replanned(_) => vec![&plan, &v3],
        Ending::Failed(_) => vec![&plan],
    };
    let tasks = |robot: &str| tasks_over(&followed, robot);
    let (r1_full, _) = dwelt(&traces[0], &tasks("r1"), "r1");
    let (r2_full, _) = dwelt(&traces[1], &tasks("r2"), "r2");
    let (r3_full, _) = dwelt(&traces[2], &tasks("r3"), "r3");
    let sets: Vec<HashSet<&String>> =
        [&r1_full, &r2_full, &r3_full].iter().map(|v| v.iter().collect()).collect();
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        assert!(
            sets[a].is_disjoint(&sets[b]),
            "a joint welded twice: {:?}",
            sets[a].intersection(&sets[b])
        );
    }
    if let Ending::Replanned(_) = ending {
        assert!(plan_tasks(&v3, "r1").is_empty() && plan_tasks(&v3, "r2").is_empty());
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap())
                .unwrap();
        let not_done: Vec<String> = summary["welds_not_done"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| {
                assert!(!x["reason"].as_str().unwrap().is_empty(), "{x}");
                x["joint"].as_str().unwrap().to_string()
            })
            .collect();
        for j in &not_done {
            assert!(sets.iter().all(|s| !s.contains(j)), "{j} welded and reported not done");
        }
        assert_eq!(
            sets.iter().map(HashSet::len).sum::<usize>() + not_done.len(),
            model.joints.len(),
            "every joint welded once or reported not done"
        );
    }
    // I1 on every pair, the dead robots at their last true configurations.
    let oracle = Oracle::of(model);
    let mut min = f64::INFINITY;
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        let timeline = oracle.pair_timeline((a, &traces[a]), (b, &traces[b]));
        min = min.min(check_i1(&timeline, &events, 100_000_000));
    }
    let (what, t) = match ending {
        Ending::Replanned(t) => ("plan of version 3 in force", t),
        Ending::Failed(t) => ("replan_failed", t),
    };
    println!(
        "S11: r1 out → r2 killed {:.0} ms, r2 killed → {what} {:.0} ms (wall); r3 stood {brake_ms:.1} ms after the kill; welds r1 {}, r2 {}, r3 {}; smallest distance of any pair {min:.3} m",
        t_kill.saturating_sub(outs[0].2) as f64 * 1e-6,
        t.saturating_sub(t_kill) as f64 * 1e-6,
        r1_full.len(),
        r2_full.len(),
        r3_full.len(),
    );
    audit.assert_clean(1);
}

/// How S11's cell ended: a plan of version 3 in force, or its replan failed (wall ns).
#[derive(Clone, Copy)]
enum Ending {
    Replanned(u64),
    Failed(u64),
}
