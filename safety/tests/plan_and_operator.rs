//! The safety core on the default cell: the plan's gates (planned waits) and weld dwells, and
//! the operator's pause, resume and stop. Pure: events in, commands out, time given.

mod common;

use common::{cell, go, joined, lease_of, lerp, pose, t_with_clearance, weld_q};
use weldcell_safety::{CellEvent, Config, Core, Event, Lease};

/// Operator commands: a pause holds every robot (and says so in an event), a resume lets them
/// go again, a stop stops them all for good.
#[test]
fn pause_holds_everyone_resume_releases_and_stop_stops_for_good() {
    use weldcell_safety::OperatorCommand;
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let home = [c.robots[0].home, c.robots[1].home];
    let mut seq = 1;
    let mut step = |core: &mut Core, t: f64| {
        seq += 1;
        core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, home[0], 10.0, 0.0) }, t);
        core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, home[1], 10.0, 0.0) }, t)
    };
    let out = step(&mut core, 0.001);
    assert!(matches!(lease_of(&core, &out, 1), Some(Lease::Go { .. })));
    let out = core.step(c, Event::Operator { command: OperatorCommand::Pause, seq: 7 }, 0.002);
    assert!(
        out.events.iter().any(|e| matches!(
            e,
            CellEvent::Operator { command: OperatorCommand::Pause, seq: 7, .. }
        ))
    );
    assert!(core.paused());
    let out = step(&mut core, 0.003);
    assert_eq!(
        (lease_of(&core, &out, 0), lease_of(&core, &out, 1)),
        (Some(Lease::Hold), Some(Lease::Hold))
    );
    core.step(c, Event::Operator { command: OperatorCommand::Resume, seq: 8 }, 0.004);
    let out = step(&mut core, 0.005);
    assert!(matches!(lease_of(&core, &out, 0), Some(Lease::Go { .. })), "{out:?}");
    core.step(c, Event::Operator { command: OperatorCommand::Stop, seq: 9 }, 0.006);
    assert!(core.operator_stopped());
    let out = step(&mut core, 0.007);
    assert_eq!(
        (lease_of(&core, &out, 0), lease_of(&core, &out, 1)),
        (Some(Lease::Stop), Some(Lease::Stop))
    );
}

/// Both robots at home (far apart) report `progress`; returns the last step's output.
fn report(core: &mut Core, seq: u64, p0: f64, p1: f64, now: f64) -> weldcell_safety::Output {
    let c = cell();
    let mut out = core.step(
        c,
        Event::Pose { robot: 0, pose: pose(10, seq, c.robots[0].home, 10.0 - p0, p0) },
        now,
    );
    let second = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, seq, c.robots[1].home, 10.0 - p1, p1) },
        now,
    );
    out.leases.extend(second.leases);
    out.events.extend(second.events);
    out
}

/// A planned wait (gate) closes on its robot when its progress reaches `at`, whatever the
/// distance, and opens for good once the other robot's progress reaches `until`; the wait is
/// an event with the reason `planned`.
#[test]
fn a_gate_holds_its_robot_until_the_other_has_passed() {
    use weldcell_safety::{Gate, WaitReason};
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    core.set_gates(vec![Gate { robot: 1, at: 2.0, other: 0, until: 3.0 }]);
    joined(&mut core);
    let out = report(&mut core, 1, 1.0, 1.9, 0.002);
    assert!(
        go(lease_of(&core, &out, 0)) && go(lease_of(&core, &out, 1)),
        "before the gate both go"
    );
    let out = report(&mut core, 2, 1.5, 2.0, 0.004);
    assert!(go(lease_of(&core, &out, 0)));
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold), "at the gate robot 1 holds");
    assert!(out.events.iter().any(|e| matches!(
        e,
        CellEvent::WaitStart { robot: 1, for_robot: 0, reason: WaitReason::Planned, .. }
    )));
    let out = report(&mut core, 3, 2.99, 2.0, 0.006);
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold), "robot 0 not yet at `until`");
    let out = report(&mut core, 4, 3.0, 2.0, 0.008);
    assert!(go(lease_of(&core, &out, 1)), "robot 0 passed: the gate opens");
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::WaitEnd { robot: 1, .. })));
    // Open for good: robot 0 standing still later does not close it again.
    let out = report(&mut core, 5, 3.0, 2.5, 0.010);
    assert!(go(lease_of(&core, &out, 0)) && go(lease_of(&core, &out, 1)));
    assert_eq!(core.waits, 1);
}

/// A gate its robot passed without being held (the run left the plan's timing) is dropped,
/// and two gates that would hold two robots for each other release the one with more work
/// left, as the paper's rule would: gates never deadlock the cell.
#[test]
fn gates_never_hold_both_robots_for_each_other() {
    use weldcell_safety::Gate;
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    core.set_gates(vec![
        Gate { robot: 0, at: 1.0, other: 1, until: 5.0 },
        Gate { robot: 1, at: 1.0, other: 0, until: 5.0 },
        Gate { robot: 0, at: 0.5, other: 1, until: 9.0 },
    ]);
    joined(&mut core);
    // Robot 0 first reports well past its gate at 0.5: dropped. Both reach their gates at 1.0
    // together: robot 0 has more left (10 − 1.0 vs 10 − 1.05), so robot 0 goes.
    let out = report(&mut core, 1, 1.0, 1.05, 0.002);
    assert!(go(lease_of(&core, &out, 0)), "{:?} {:?}", lease_of(&core, &out, 0), out.events);
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold));
    let out = report(&mut core, 2, 4.0, 1.05, 0.004);
    assert!(go(lease_of(&core, &out, 0)), "the released gate stays open");
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold));
    let out = report(&mut core, 3, 5.0, 1.05, 0.006);
    assert!(go(lease_of(&core, &out, 0)) && go(lease_of(&core, &out, 1)));
}

/// A gated robot standing in the way of the robot it waits for (the run left the plan's
/// timing): the mover stalls under the margin, and after the stall timeout the gate is
/// released to the reactive rules — a gate never makes an endless wait.
#[test]
fn a_gate_whose_waiter_blocks_the_mover_is_released_after_the_stall_timeout() {
    use weldcell_safety::Gate;
    let c = cell();
    let cfg = Config { stall_timeout: 0.05, ..Config::for_cell(c) };
    let mut core = Core::new(cfg, 2);
    core.set_gates(vec![Gate { robot: 1, at: 1.0, other: 0, until: 9.0 }]);
    joined(&mut core);
    let t_in = t_with_clearance(cfg.margin(0.0, 0.0) - 0.002);
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t_in);
    let q0 = weld_q(2, 0);
    let mut now = 0.0;
    let mut held_by_gate = 0;
    let mut released = false;
    for seq in 1..=200 {
        now += 0.002;
        let first = core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, q0, 20.0, 1.0) }, now);
        let out =
            core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, q1, 5.0, 1.0) }, now + 0.0005);
        if core.view(1).waiting_for.is_none() && lease_of(&core, &out, 1) == Some(Lease::Hold) {
            held_by_gate += 1;
        }
        released |= first
            .events
            .iter()
            .chain(&out.events)
            .any(|e| matches!(e, CellEvent::WaitEnd { robot: 1, .. }));
    }
    assert!(held_by_gate > 0, "the gate held robot 1 first");
    assert!(released, "the gate was released after the mover stalled");
    assert!(!core.gates().is_empty());
}

/// A robot whose progress goes past a weld dwell it had started, without that weld counted
/// done (its agent restarted mid-dwell and skipped the rest), raises `WeldInterrupted` —
/// across agent sessions — while a dwell completed with its weld counted raises nothing.
#[test]
fn a_weld_cut_off_mid_dwell_is_reported_interrupted_across_sessions() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    core.set_weld_dwells(1, vec![(2.0, 2.5), (5.0, 5.5)]);
    joined(&mut core);
    let home = [c.robots[0].home, c.robots[1].home];
    let step = |core: &mut Core, r: usize, session: u64, seq: u64, p: f64, welds: u32| {
        let mut ps = pose(session, seq, home[r], 10.0 - p, p);
        ps.welds = welds;
        let now = seq as f64 * 0.002 + if session == 21 { 1.0 } else { 0.0 };
        core.step(c, Event::Pose { robot: r, pose: ps }, now)
    };
    let interrupted = |out: &weldcell_safety::Output| {
        out.events.iter().filter(|e| matches!(e, CellEvent::WeldInterrupted { .. })).count()
    };
    step(&mut core, 0, 10, 1, 0.0, 0);
    // The first dwell done properly, with a pose a hair short of its end before the weld is
    // counted: weld 1 counted as progress leaves it, nothing interrupted.
    assert_eq!(interrupted(&step(&mut core, 1, 20, 1, 2.2, 0)), 0);
    assert_eq!(interrupted(&step(&mut core, 1, 20, 2, 2.5 - 5e-7, 0)), 0);
    assert_eq!(interrupted(&step(&mut core, 1, 20, 3, 2.6, 1)), 0);
    // Mid-way through the second dwell the agent dies; the new session resumes past it.
    assert_eq!(interrupted(&step(&mut core, 1, 20, 4, 5.2, 1)), 0);
    core.step(c, Event::Joined { robot: 1, session: 21 }, 1.0);
    let out = step(&mut core, 1, 21, 1, 5.5, 1);
    assert_eq!(interrupted(&out), 1, "{:?}", out.events);
    assert!(
        out.events
            .iter()
            .any(|e| matches!(e, CellEvent::WeldInterrupted { robot: 1, weld: 2, .. }))
    );
    assert_eq!(core.interrupted, 1);
}

/// After End, an agent cuts the weld it dwells in and reports its progress at the dwell's end
/// without the weld counted: [`Core::after_end`] counts it interrupted (as the agent does),
/// and a weld counted done at its end, or a pose of another session, is not.
#[test]
fn a_weld_cut_by_the_end_of_the_cell_is_counted_interrupted() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    core.set_weld_dwells(0, vec![(2.0, 2.5)]);
    core.set_weld_dwells(1, vec![(2.0, 2.5)]);
    joined(&mut core);
    let home = [c.robots[0].home, c.robots[1].home];
    let pose_at = |r: usize, seq: u64, p: f64, welds: u32| {
        let mut ps = pose(10 + 10 * r as u64, seq, home[r], 10.0 - p, p);
        ps.welds = welds;
        ps
    };
    // Both robots mid-dwell when the cell ends.
    for r in 0..2 {
        core.step(c, Event::Pose { robot: r, pose: pose_at(r, 1, 2.2, 0) }, 0.002);
    }
    // Robot 0 was cut (progress exactly at the dwell's end, the weld not counted); robot 1
    // finished its weld in the same tick and counted it; a pose of a foreign session is not
    // looked at.
    let cut = core.after_end(0, &pose_at(0, 2, 2.5, 0), 0.004);
    assert!(cut.leases.is_empty());
    assert!(
        cut.events
            .iter()
            .any(|e| matches!(e, CellEvent::WeldInterrupted { robot: 0, weld: 1, .. }))
    );
    let done = core.after_end(1, &pose_at(1, 2, 2.5, 1), 0.004);
    assert!(
        done.events.iter().any(|e| matches!(e, CellEvent::WeldDone { robot: 1, welds: 1, .. }))
    );
    assert!(!done.events.iter().any(|e| matches!(e, CellEvent::WeldInterrupted { .. })));
    let mut foreign = pose_at(1, 3, 2.5, 0);
    foreign.session = 99;
    assert!(core.after_end(1, &foreign, 0.006).events.is_empty());
    assert_eq!(core.interrupted, 1);
}
