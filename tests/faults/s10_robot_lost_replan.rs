//! **S10 — a robot lost mid-cycle; the other takes over its welds.** The coordinator runs
//! with `--on-loss replan`; r1's agent aborts (as under SIGKILL) in its first air move past
//! half of its planned work.
//!
//! Proves: the coordinator declares r1 lost, freezes it where it was last seen (the
//! `robot_out` record's configuration is one of r1's last true configurations) and holds r2
//! until a plan of version 2 is in force; r2 takes that plan from where it stands and finishes
//! every weld it reaches — every joint of the cell is welded exactly once, by r1 before the
//! loss or by r2, or is listed in the summary's `welds_not_done` with its reason (I3 from the
//! joint angles: no weld pose visited twice, none counted that was not dwelt in full, the two
//! robots' welded joints disjoint); the independent oracle finds no moment under d_safe, the
//! frozen r1 included, and the log has no violation (I1); the coordinator and r2 exit 0, r1 is
//! reported by its signal, and iceoryx2 leaves nothing but the node counter (I4).

use std::collections::HashSet;

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s10_a_robot_lost_at_half_its_work_is_frozen_and_the_other_finishes_every_weld_it_reaches() {
    let _serial = serial();
    let c = start_with_r1_lost("s10");
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    check_takeover(c);
}

/// The default cell with `--on-loss replan`, r1's agent set to abort past half its work.
pub fn start_with_r1_lost(name: &str) -> Cell {
    let mut c = Cell::plan(name);
    let cache = cache();
    c.start_coordinator(&["--on-loss", "replan", "--cache", cache.to_str().unwrap()]);
    c.start_agent("r1", &["--fault", "crash-at=0.5"]);
    c.start_agent("r2", &[]);
    c
}

/// S10's invariants on a finished run of [`start_with_r1_lost`]; returns the run directory.
pub fn check_takeover(c: Cell) -> tempfile::TempDir {
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    println!("summary: {summary}");
    assert_eq!(codes[0], Some(0), "the coordinator finishes the cell: {codes:?}");
    assert_eq!(codes[1], None, "r1's agent ended by its signal: {codes:?}");
    assert_eq!(codes[2], Some(0), "r2's agent finishes: {codes:?}");

    let at = |name: &str| events.iter().find(|x| x.event.name() == name).map(|x| x.wall_ns);
    let lost = at("agent_lost").expect("r1 lost");
    let out = events
        .iter()
        .find_map(|x| match &x.event {
            LogEvent::RobotOut { robot, q, version, .. } => Some((robot.clone(), *q, *version)),
            _ => None,
        })
        .expect("a robot_out record");
    assert_eq!((out.0.as_str(), out.2), ("r1", 2), "r1 out, plan version 2 asked for");
    let replanned = at("replanned").expect("a plan of version 2 in force");
    println!(
        "S10: lost → plan in force {:.0} ms (wall)",
        (replanned.saturating_sub(lost)) as f64 * 1e-6
    );
    assert!(at("replan_failed").is_none());
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Violation { .. })),
        "violations logged"
    );
    assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: false, .. }));

    let traces: Vec<Vec<Tick>> =
        ["r1", "r2"].iter().map(|r| trace(&dir.path().join(format!("trace-{r}.csv")))).collect();
    // Frozen where it was last seen: one of r1's last true configurations.
    let tail = &traces[0][traces[0].len().saturating_sub(4)..];
    assert!(
        tail.iter().any(|t| (0..6).all(|i| (t.q[i] - out.1[i]).abs() < 1e-9)),
        "r1 frozen at {:?}, not where its trace ended",
        out.1
    );
    // I3: each robot's welds from the joint angles, over every plan it followed.
    let v2 = dir.path().join("plan-v2.json");
    let (r1_full, r1_cut) = dwelt(&traces[0], &plan_tasks(&plan, "r1"), "r1");
    let (r2_full, _) = dwelt(&traces[1], &tasks_over(&[&plan, &v2], "r2"), "r2");
    assert_eq!(r1_cut, 0, "r1 died in an air move: no weld cut");
    let welds: Vec<u64> =
        summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).collect();
    assert_eq!(welds, vec![r1_full.len() as u64, r2_full.len() as u64], "the counters agree");
    let a: HashSet<&String> = r1_full.iter().collect();
    let b: HashSet<&String> = r2_full.iter().collect();
    assert!(a.is_disjoint(&b), "a joint welded twice: {:?}", a.intersection(&b));
    assert!(!b.is_empty() && r1_full.len() < plan_tasks(&plan, "r1").len(), "r1 lost mid-cycle");
    // Every joint: welded once, or not done with a reason.
    let not_done: Vec<(String, String)> = summary["welds_not_done"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| (x["joint"].as_str().unwrap().into(), x["reason"].as_str().unwrap().into()))
        .collect();
    for (j, why) in &not_done {
        assert!(!why.is_empty() && !a.contains(j) && !b.contains(j), "{j}: {why}");
    }
    assert_eq!(
        a.len() + b.len() + not_done.len(),
        cell().joints.len(),
        "every joint welded once or reported not done: {not_done:?}"
    );
    let replans = summary["replans"].as_array().unwrap();
    assert_eq!(replans.len(), 1);
    assert_eq!(replans[0]["version"], 2);
    // I1 over the whole run, the frozen r1 at its last true configuration.
    let oracle = Oracle::new();
    let min = check_i1(&oracle.timeline(&traces[0], &traces[1]), &events, 100_000_000);
    println!(
        "S10: r1 welded {}, r2 {} ({} after the replan), {} not done; smallest distance {min:.3} m",
        a.len(),
        b.len(),
        plan_tasks(&v2, "r2").len(),
        not_done.len()
    );
    audit.assert_clean(1);
    dir
}
