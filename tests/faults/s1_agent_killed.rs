//! **S1 — an agent killed (SIGKILL) mid-move, then restarted.** r2's agent runs with
//! `--state`: the simulated arm's physical state is rewritten every tick, as a real arm would
//! stand where its controller died. It is killed during an air move and a new agent process
//! (a new session) is started on the same state file.
//!
//! Proves: the coordinator declares r2 lost and holds r1 (I2: r1 stands within 250 ms wall of
//! the kill, on r1's own trace; detection ≤ 200 ms; measured: `agent_lost` 99.6 ms, r1
//! standing 118.4 ms after the SIGKILL — the loss timeout, 100 ms wall at time scale 3, plus
//! r1's 16.7 ms Hold braking and ticks; until the loss r1, clear of r2's last pose, goes on);
//! the restarted agent starts exactly where
//! the killed one left the arm (its first tick is the persisted pose, within one tick of the
//! last one before the kill) and on the planned path — the path the planner checked — so it
//! rejoins by a checked path (its new session takes over only after the old one's silence)
//! and resumes after its last completed weld: no weld lost or done twice across the restart
//! (I3 on the two processes' joined trace: the count steps up by one to the plan's); I1 over
//! the whole run; I4 (the killed agent is reported by its signal, every other process exits 0;
//! the audit finds nothing of the prefix in /dev/shm or under /tmp/iceoryx2 — the dead node's
//! files were removed by iceoryx2's stale-node cleanup — but its node counter).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s1_a_killed_agent_restarts_where_the_arm_stands_and_resumes_after_its_last_weld() {
    let _serial = serial();
    let mut c = Cell::plan("s1");
    let state = c.path("r2.state");
    let state_arg = state.to_str().unwrap().to_string();
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--state", &state_arg]);
    c.wait_for("r2's second weld", |e| {
        e.iter()
            .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
            .count()
            >= 2
    });
    // Kill it in an air move (its own trace says it is moving).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let t = trace(&c.path("trace-r2.csv"));
        if t.len() > 2 && t[t.len() - 1].state == 1 && t[t.len() - 1].q != t[t.len() - 2].q {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "r2 never moved");
        std::thread::yield_now();
    }
    let mut killed = c.agents.remove("r2").unwrap();
    let t_kill = now_ns();
    killed.kill().unwrap(); // SIGKILL
    let status = killed.wait().unwrap();
    assert_eq!(status.code(), None, "killed by a signal");
    let before = trace(&c.path("trace-r2.csv"));
    let last = *before.last().unwrap();
    let persisted = std::fs::read_to_string(&state).unwrap();
    let st = weldcell_robot_agents::ArmState::decode(&persisted).unwrap();
    assert_eq!(st.welds, last.welds);
    let off = (0..6).map(|i| (st.q[i] - last.q[i]).abs()).fold(0.0, f64::max);
    assert!(off < 0.05, "the persisted pose is {off} rad from the last traced one");
    c.wait_for("r2 lost", |e| {
        e.iter().any(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_kill
        })
    });
    // Restart once r1 has stood still for 0.3 s.
    c.wait_standing(&["r1"], t_kill, 300_000_000, "r1 never stood still after the kill");
    let t_restart = now_ns();
    c.start_agent("r2", &["--state", &state_arg]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    let lost = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_kill
        })
        .unwrap()
        .wall_ns;
    let stood = stopped_at(&r1, t_kill, t_restart).unwrap();
    let detect_ms = (lost - t_kill) as f64 * 1e-6;
    let stand_ms = stood.saturating_sub(t_kill) as f64 * 1e-6;
    // The restarted agent's first tick: the persisted pose, the persisted weld count.
    let first = r2.iter().find(|t| t.wall_ns >= t_restart).expect("the new agent traced");
    let jump = (0..6).map(|i| (first.q[i] - st.q[i]).abs()).fold(0.0, f64::max);
    println!(
        "S1: lost after {detect_ms:.1} ms, r1 standing {stand_ms:.1} ms after the kill; restarted at {} welds, {jump:.2e} rad from the persisted pose",
        first.welds
    );
    assert!(detect_ms <= 200.0, "detection took {detect_ms} ms");
    assert!(stand_ms <= 250.0, "I2: r1 stood only {stand_ms} ms after the kill");
    assert!(jump < 1e-6, "the restarted arm did not start where the old one stood");
    assert_eq!(first.welds, st.welds);
    let rejoined = events.iter().any(|x| {
        matches!(&x.event, LogEvent::AgentJoined { robot, .. } if robot == "r2")
            && x.wall_ns >= t_restart
    });
    assert!(rejoined, "the new session took r2 over");
    let tasks = tasks(&plan);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    let done: Vec<_> = events
        .iter()
        .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
        .collect();
    assert_eq!(done.len() as u32, tasks["r2"], "every r2 weld logged done once: {done:?}");
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S1: oracle's smallest distance {min:.4} m");
    // The coordinator and r1 exit 0 (the killed r2 was reported above); the new r2 too.
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    audit.assert_clean(1);
}

/// **S1b — an agent killed mid-weld, then restarted.** r2's agent is killed (one SIGKILL, no
/// retry) while its gun dwells on a joint: the test reads r2's persisted arm state, rewritten
/// every tick, and kills once the work done lies more than three ticks into a weld dwell and
/// short of its middle (at least 83 ms wall of the 167 ms dwell left); the state the killed
/// agent left is then asserted to lie inside that dwell (measured: 21 ms of cell time into
/// weld 1's 500 ms dwell).
///
/// Proves the weld-interrupted rule across a restart (I3 for a weld cut off): the restarted
/// agent does not redo the interrupted weld and does not count it; the coordinator logs
/// exactly one `weld_interrupted` for r2, naming that weld; every other weld of r2 is logged
/// done once, and r2's joined trace counts one by one up to the plan's tasks less the one
/// interrupted; r1 finishes all of its welds; I1 over the whole run; I4 (every process but the
/// killed one exits 0; nothing of the prefix left but its node counter). No timing bound: the
/// invariant is the count (I2 after a kill is S1's).
#[test]
fn s1b_a_weld_cut_off_by_a_kill_is_reported_interrupted_neither_counted_nor_redone() {
    let _serial = serial();
    let mut c = Cell::plan("s1b");
    let state = c.path("r2.state");
    let state_arg = state.to_str().unwrap().to_string();
    let bytes = std::fs::read(&c.plan).unwrap();
    let plan = weldcell_proto::Plan::decode(&bytes, &cell().hash).unwrap();
    let k = plan.robots.iter().position(|r| r.robot == "r2").unwrap();
    let r = cell().robots.iter().position(|x| x.id == "r2").unwrap();
    let dwells =
        weldcell_safety::Timeline::new(cell(), r, &plan.robots[k], plan.time_model).weld_dwells();
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--state", &state_arg]);
    // Kill r2 inside a weld dwell, by its persisted arm state (its place on the timeline,
    // rewritten every tick): past three ticks of work into the dwell (6 ms of cell time each),
    // so the coordinator has poses from inside it, and short of its middle, so that at least
    // half of the dwell (0.5 s of cell time, 83 ms wall) is left when the SIGKILL is sent.
    let half = cell().process.weld_time / 2.0;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let inside = |done: f64, early: f64, late: f64| {
        dwells.iter().position(|&(a, e)| done > a + early && done < e - late)
    };
    let mut killed = c.agents.remove("r2").unwrap();
    let t_kill = loop {
        let st = std::fs::read_to_string(&state)
            .ok()
            .and_then(|t| weldcell_robot_agents::ArmState::decode(&t).ok());
        if st.is_some_and(|st| inside(st.done, 0.02, half).is_some()) {
            let t = now_ns();
            killed.kill().unwrap(); // SIGKILL
            break t;
        }
        assert!(std::time::Instant::now() < deadline, "r2 never dwelt at a joint");
        std::thread::yield_now();
    };
    killed.wait().unwrap();
    // Where the killed agent left the arm: inside that dwell (asserted, not retried).
    let st =
        weldcell_robot_agents::ArmState::decode(&std::fs::read_to_string(&state).unwrap()).unwrap();
    let k = inside(st.done, 1e-6, 1e-6).unwrap_or_else(|| {
        panic!("the kill did not land inside a weld dwell: {st:?}, dwells {dwells:?}")
    });
    let cut = st.welds + 1;
    println!(
        "S1b: killed {:.0} ms of cell time into weld {cut}'s dwell ({:.0} ms long)",
        (st.done - dwells[k].0) * 1e3,
        (dwells[k].1 - dwells[k].0) * 1e3
    );
    c.wait_for("r2 lost", |e| {
        e.iter().any(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_kill
        })
    });
    c.start_agent("r2", &["--state", &state_arg]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan_path = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    let tasks = tasks(&plan_path);
    let interrupted: Vec<_> = events
        .iter()
        .filter_map(|x| match &x.event {
            LogEvent::WeldInterrupted { robot, weld, .. } => Some((robot.as_str(), *weld)),
            _ => None,
        })
        .collect();
    println!("S1b: weld {cut} of r2 cut off: {interrupted:?}");
    assert_eq!(interrupted.len(), 1, "one weld interrupted: {interrupted:?}");
    assert_eq!(interrupted[0].0, "r2");
    assert_eq!(interrupted[0].1, cut);
    // r2: counted one by one, never the interrupted weld; every other weld logged done once;
    // by the joint angles every other weld pose dwelt on once, the cut one short, once.
    let short = check_i3(&r2, &plan_path, "r2", tasks["r2"] - 1);
    assert_eq!(short, 1, "I3: r2's cut weld is the one short dwell");
    check_i3(&r1, &plan_path, "r1", tasks["r1"]);
    let done = events
        .iter()
        .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
        .count();
    assert_eq!(done as u32, tasks["r2"] - 1, "every other r2 weld logged done once");
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S1b: oracle's smallest distance {min:.4} m");
    assert!(codes.iter().all(|c| *c == Some(0)), "{codes:?}");
    audit.assert_clean(1);
}
