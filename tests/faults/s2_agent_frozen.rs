//! **S2 — an agent frozen (SIGSTOP) and thawed (SIGCONT).** r2's agent is stopped mid-run and
//! continued once r1 has stood still for a while.
//!
//! Proves: the coordinator declares r2 lost within the bound and holds r1 (I2: r1 stands within
//! the bound of the freeze, measured on r1's own trace); r2's poses are trusted again only
//! after the thaw (its `agent_joined` comes after SIGCONT) and r1 stands until then; I1, I3
//! (every weld once), I4 (every process exits 0, no shared memory left).
//!
//! Bounds asserted: detection ≤ 200 ms wall, r1 standing ≤ 250 ms wall after the freeze
//! (at time scale 3: the loss timeout 100 ms wall, r1's Hold braking 16.7 ms wall, ticks, plus
//! scheduling). Measured (2-core machine): `agent_lost` 99.8 ms after SIGSTOP, r1 standing
//! 118.6 ms after it, r2 rejoined 2.2 ms after SIGCONT.
//!
//! The audit is not blind: mid-run it finds the live cell's iceoryx2 files (three nodes'
//! `nodes/<id>/<prefix>node.details`, the services, the node counter) without touching them.

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s2_a_frozen_agent_is_lost_the_other_robot_holds_and_stale_poses_wait_for_fresh_ones() {
    let _serial = serial();
    let mut c = Cell::plan("s2");
    c.start();
    c.wait_for("a few welds", |e| {
        e.iter().filter(|x| matches!(x.event, LogEvent::WeldDone { .. })).count() >= 4
    });
    let live = survey(&c.prefix);
    let nodes = live.found.iter().filter(|p| p.ends_with("node.details")).count();
    println!("S2: mid-run: {nodes} nodes, {} shm and {} /tmp/iceoryx2 files", live.shm, live.tmp);
    assert_eq!(nodes, 3, "coordinator, r1, r2: {live:?}");
    assert!(live.shm > 0 && live.node_counters == 1, "{live:?}");
    let r2 = c.agents["r2"].id();
    let t_freeze = now_ns();
    signal(r2, "STOP");
    c.wait_for("r2 lost", |e| {
        e.iter().any(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_freeze
        })
    });
    // Thaw once r1 has stood still for 0.3 s of wall time (its own trace says so).
    c.wait_standing(&["r1"], t_freeze, 300_000_000, "r1 never stood still while r2 was frozen");
    let t_thaw = now_ns();
    signal(r2, "CONT");
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let lost = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_freeze
        })
        .unwrap()
        .wall_ns;
    let back = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::AgentJoined { robot, .. } if robot == "r2")
                && x.wall_ns >= lost
        })
        .unwrap_or_else(|| panic!("r2 rejoins after the thaw: {events:#?}"))
        .wall_ns;
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2t = trace(&dir.path().join("trace-r2.csv"));
    let stood = stopped_at(&r1, t_freeze, back).unwrap();
    let detect_ms = (lost - t_freeze) as f64 * 1e-6;
    let stand_ms = stood.saturating_sub(t_freeze) as f64 * 1e-6;
    println!(
        "S2: lost after {detect_ms:.1} ms, r1 standing {stand_ms:.1} ms after the freeze, rejoined {:.1} ms after the thaw",
        (back - t_thaw) as f64 * 1e-6
    );
    assert!(detect_ms <= 200.0, "detection took {detect_ms} ms");
    assert!(stand_ms <= 250.0, "I2: r1 stood only {stand_ms} ms after the freeze");
    assert!(back >= t_thaw, "r2 trusted again before its thaw");
    // r2 itself did not move while frozen (no trace tick inside the freeze).
    assert!(
        !r2t.iter().any(|t| t.wall_ns > t_freeze + 20_000_000 && t.wall_ns < t_thaw),
        "r2 ticked while frozen"
    );
    let oracle = Oracle::new();
    let min = check_i1(&oracle.timeline(&r1, &r2t), &events, 100_000_000);
    println!("S2: oracle's smallest distance {min:.4} m");
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2t, &plan, "r2", tasks["r2"]);
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "I4: every process exits cleanly");
    audit.assert_clean(1);
}
