//! **S13 — a lost robot's agent restarted after the replan.** The default cell with
//! `--on-loss replan`; r1's agent runs with `--state` (the arm's physical state rewritten every
//! tick) and aborts past half its work; once the plan of version 2 is in force, a new agent
//! process for r1 starts on the same state file, as an operator would restart it.
//!
//! Proves: the restarted agent joins (an `agent_joined` record for r1 after `replanned`) and
//! stays idle for the rest of the cycle: r1 is frozen, so the core gives it no `Go`, its true
//! trace from the restart to its end stands at the configuration the state file kept, and its
//! weld count does not change; the plan in force gives r1 no weld, so no robot is handed welds
//! twice in the cycle. r2 finishes the welds of version 2, the cell ends not failed
//! (coordinator exit 0), the restarted r1 agent and r2's exit 0; every joint is welded once
//! or reported not done (I3 over both plans, the two robots' welds disjoint); the oracle
//! finds no moment under d_safe outside a logged violation, with r1's true trace (I1); the
//! crashed agent is reported by its signal and iceoryx2 leaves only the node counter (I4).

use std::collections::HashSet;

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s13_an_agent_restarted_for_a_robot_replanned_around_joins_idle_and_the_cell_finishes() {
    let _serial = serial();
    let mut c = Cell::plan("s13");
    let cache = cache();
    let state = c.path("r1.state");
    let state_arg = state.to_str().unwrap().to_string();
    c.start_coordinator(&["--on-loss", "replan", "--cache", cache.to_str().unwrap()]);
    c.start_agent("r1", &["--fault", "crash-at=0.5", "--state", &state_arg]);
    c.start_agent("r2", &[]);
    c.wait_for("the plan of version 2", |e| {
        e.iter().any(|x| matches!(x.event, LogEvent::Replanned { version: 2, .. }))
    });
    let mut crashed = c.agents.remove("r1").unwrap();
    assert_eq!(crashed.wait().unwrap().code(), None, "r1's agent ended by its signal");
    let t_restart = now_ns();
    c.start_agent("r1", &["--state", &state_arg]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "coordinator, r1 restarted, r2");

    let wall =
        |f: &dyn Fn(&LogEvent) -> bool| events.iter().find(|x| f(&x.event)).map(|x| x.wall_ns);
    let replanned = wall(&|e| matches!(e, LogEvent::Replanned { version: 2, .. })).unwrap();
    let joined = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::AgentJoined { robot, .. } if robot == "r1")
                && x.wall_ns > replanned
        })
        .expect("r1's restarted agent joined after the replan");
    assert!(joined.wall_ns >= t_restart);
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Violation { .. })),
        "violations logged"
    );
    assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: false, .. }));

    let traces: Vec<Vec<Tick>> =
        ["r1", "r2"].iter().map(|r| trace(&dir.path().join(format!("trace-{r}.csv")))).collect();
    // Idle from the restart to the end: one configuration, one weld count.
    let after: Vec<&Tick> = traces[0].iter().filter(|t| t.wall_ns >= t_restart).collect();
    assert!(after.len() > 10, "the restarted agent traced {} ticks", after.len());
    assert!(
        after.iter().all(|t| t.q == after[0].q && t.welds == after[0].welds),
        "r1 moved or welded after its restart"
    );
    let before = traces[0].iter().rev().find(|t| t.wall_ns < t_restart).unwrap();
    assert!(
        (0..6).all(|i| (before.q[i] - after[0].q[i]).abs() < 1e-9),
        "r1 restarted at {:?}, not where its arm stood ({:?})",
        after[0].q,
        before.q
    );

    // I3 over both plans: r1 on version 1 only (version 2 gives it nothing), r2 on both.
    let v2 = dir.path().join("plan-v2.json");
    assert!(plan_tasks(&v2, "r1").is_empty(), "the plan in force hands r1 welds");
    let (r1_full, _) = dwelt(&traces[0], &plan_tasks(&plan, "r1"), "r1");
    let (r2_full, _) = dwelt(&traces[1], &tasks_over(&[&plan, &v2], "r2"), "r2");
    let a: HashSet<&String> = r1_full.iter().collect();
    let b: HashSet<&String> = r2_full.iter().collect();
    assert!(a.is_disjoint(&b), "a joint welded twice: {:?}", a.intersection(&b));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let not_done = summary["welds_not_done"].as_array().unwrap().len();
    assert_eq!(
        a.len() + b.len() + not_done,
        cell().joints.len(),
        "every joint welded once or reported not done: {summary}"
    );
    let oracle = Oracle::new();
    let min = check_i1(&oracle.timeline(&traces[0], &traces[1]), &events, 100_000_000);
    println!(
        "S13: r1 joined {:.0} ms after its restart, idle to the end; welds r1 {}, r2 {}, {not_done} not done; smallest distance {min:.3} m",
        joined.wall_ns.saturating_sub(t_restart) as f64 * 1e-6,
        a.len(),
        b.len()
    );
    audit.assert_clean(1);
}
