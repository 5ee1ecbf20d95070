//! **S10b — a robot lost while the other stands at a joint; the other takes over from there.**
//! The coordinator runs with `--on-loss replan`; r1's agent is killed (SIGKILL) the moment r2's
//! own trace shows it entering a joint (its approach), past its third weld.
//!
//! Proves: r2 is held at the joint (in its approach, its weld burning to its end, or its
//! retract), so the plan of version 2 gives r2 a part that begins with the way back out of
//! that joint (`lead_in` ≥ 2, reported at the joint, as are any reversal dwell before it);
//! every pose r2 then reports as an air move keeps the whole arm and gun `d_ws` from the part —
//! the log has no violation, the workpiece included, and the summary's smallest air-move
//! clearance to the part is at least `d_ws`; the independent oracle finds no moment under
//! d_safe, the frozen r1 included (I1); the coordinator and r2 exit 0, r1 is reported by its
//! signal, and iceoryx2 leaves nothing but the node counter (I4).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s10b_a_robot_lost_while_the_other_is_at_a_joint_leaves_the_joint_clear_of_the_part() {
    let _serial = serial();
    let mut c = Cell::plan("s10b");
    let cache = cache();
    c.start_coordinator(&["--on-loss", "replan", "--cache", cache.to_str().unwrap()]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &[]);
    c.wait_for("r2's third weld", |e| {
        e.iter()
            .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
            .count()
            >= 3
    });
    // Kill r1 as r2 enters a joint: its trace turns from an air move (1) to at a joint (2).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let t = trace(&c.path("trace-r2.csv"));
        if t.len() > 2 && t[t.len() - 1].state == 2 && t[t.len() - 2].state == 1 {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "r2 never entered a joint");
        std::thread::yield_now();
    }
    let mut killed = c.agents.remove("r1").unwrap();
    killed.kill().unwrap(); // SIGKILL
    assert_eq!(killed.wait().unwrap().code(), None, "killed by a signal");
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));

    let events = c.events();
    let (codes, audit, dir) = c.finish();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    println!("summary: {summary}");
    assert_eq!(codes[0], Some(0), "the coordinator finishes the cell: {codes:?}");
    assert_eq!(codes[1], Some(0), "r2's agent finishes: {codes:?}");
    assert!(events.iter().any(|x| x.event.name() == "replanned"), "a plan of version 2 in force");
    let v2: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plan-v2.json")).unwrap()).unwrap();
    let r2 = v2["robots"].as_array().unwrap().iter().find(|r| r["robot"] == "r2").unwrap();
    let lead_in = r2["lead_in"].as_u64().unwrap_or(0);
    assert!(lead_in >= 2, "r2 took over standing at a joint: lead_in {lead_in}");
    let violations: Vec<String> = events
        .iter()
        .filter(|x| matches!(x.event, LogEvent::Violation { .. }))
        .map(|x| format!("{:?}", x.event))
        .collect();
    assert!(violations.is_empty(), "violations logged: {violations:?}");
    assert_eq!(summary["violations"], 0);
    let d_ws = cell().process.d_ws;
    let wp = summary["min_workpiece_clearance_m"].as_f64().unwrap();
    assert!(wp >= d_ws, "an air move {:.1} mm from the part", wp * 1e3);
    assert!(matches!(events.last().unwrap().event, LogEvent::End { failed: false, .. }));
    let traces: Vec<Vec<Tick>> =
        ["r1", "r2"].iter().map(|r| trace(&dir.path().join(format!("trace-{r}.csv")))).collect();
    let min = check_i1(&Oracle::new().timeline(&traces[0], &traces[1]), &events, 100_000_000);
    println!(
        "S10b: r2's new part leaves its joint in {lead_in} configurations; smallest robot distance {min:.3} m, air move to the part {:.1} mm",
        wp * 1e3
    );
    audit.assert_clean(1);
}
