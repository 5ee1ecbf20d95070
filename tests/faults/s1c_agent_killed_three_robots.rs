//! **S1c — an agent of the three-robot cell killed (SIGKILL) mid-move, then restarted.** The
//! scenario of S1 on `cells/three-robot`: r2's agent runs with `--state`, is killed during an
//! air move after its second weld, and a new agent process is started on the same state file.
//!
//! Proves, with every pair of the three robots: the coordinator declares r2 lost (≤ 200 ms) and
//! the other two stand on their own traces within 250 ms wall of the kill (I2); the restarted
//! agent resumes where the arm stands and after its last completed weld, and the cell finishes
//! every weld of the plan, none done twice (I3 on each robot's trace); the independent oracle
//! (parry3d-f64 on the true trajectories) finds no moment of any pair under d_safe outside a
//! logged violation, and the log has none (I1, every pair); the processes exit as S1's (I4).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s1c_in_a_three_robot_cell_a_killed_agent_holds_the_others_and_a_restart_finishes_every_weld() {
    let _serial = serial();
    let (path, model) = three_robot_cell();
    let mut c = Cell::plan_cell("s1c", Some(path));
    let state = c.path("r2.state");
    let state_arg = state.to_str().unwrap().to_string();
    c.start_coordinator(&[]);
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--state", &state_arg]);
    c.start_agent("r3", &[]);
    c.wait_for("r2's second weld", |e| {
        e.iter()
            .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
            .count()
            >= 2
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let t = trace(&c.path("trace-r2.csv"));
        if t.len() > 2 && t[t.len() - 1].state == MOVING && t[t.len() - 1].q != t[t.len() - 2].q {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "r2 never moved");
        std::thread::yield_now();
    }
    let mut killed = c.agents.remove("r2").unwrap();
    let t_kill = now_ns();
    killed.kill().unwrap(); // SIGKILL
    assert_eq!(killed.wait().unwrap().code(), None, "killed by a signal");
    c.wait_for("r2 lost", |e| {
        e.iter().any(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_kill
        })
    });
    c.wait_standing(&["r1", "r3"], t_kill, 300_000_000, "r1 and r3 never stood after the kill");
    let t_restart = now_ns();
    c.start_agent("r2", &["--state", &state_arg]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let traces: Vec<Vec<Tick>> = ["r1", "r2", "r3"]
        .iter()
        .map(|r| trace(&dir.path().join(format!("trace-{r}.csv"))))
        .collect();
    let lost = events
        .iter()
        .find(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_kill
        })
        .unwrap()
        .wall_ns;
    let detect_ms = (lost - t_kill) as f64 * 1e-6;
    assert!(detect_ms <= 200.0, "detection took {detect_ms} ms");
    for (k, r) in [(0usize, "r1"), (2, "r3")] {
        let stood = stopped_at(&traces[k], t_kill, t_restart).unwrap();
        let ms = stood.saturating_sub(t_kill) as f64 * 1e-6;
        println!("S1c: {r} standing {ms:.1} ms after the kill (r2 lost after {detect_ms:.1} ms)");
        assert!(ms <= 250.0, "I2: {r} stood only {ms} ms after the kill");
    }
    let tasks = tasks(&plan);
    for (k, r) in ["r1", "r2", "r3"].iter().enumerate() {
        check_i3(&traces[k], &plan, r, tasks[*r]);
    }
    let oracle = Oracle::of(model);
    let mut min = f64::INFINITY;
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        let timeline = oracle.pair_timeline((a, &traces[a]), (b, &traces[b]));
        min = min.min(check_i1(&timeline, &events, 100_000_000));
    }
    println!("S1c: smallest distance of any pair {min:.3} m");
    let violations =
        events.iter().filter(|x| matches!(x.event, LogEvent::Violation { .. })).count();
    assert_eq!(violations, 0, "violations logged");
    // The coordinator and every agent that ended by itself exit 0.
    assert!(codes.iter().all(|c| *c == Some(0)), "exit codes {codes:?}");
    audit.assert_clean(1);
}
