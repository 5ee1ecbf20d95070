//! The safety core when a robot is out of the cell and the plan is replaced at run time: a
//! frozen robot is an obstacle the others keep the margin from, and no robot moves on a plan
//! that is no longer in force. Pure: events in, commands out, time given.

mod common;

use common::{both_at_home, cell, joined, lease_of, lerp, pose, t_with_clearance, weld_q};
use weldcell_safety::{Config, Core, Event, Lease};

/// Robot 1 stands `t` of the way from home to its weld on joint 19, robot 0 welds joint 3:
/// robot 0 is frozen there; robot 1 gets a Go only where it keeps the margin from it.
fn robot_1_next_to_frozen_robot_0(t: f64) -> (Option<Lease>, Core) {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let q0 = weld_q(2, 0);
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t);
    let mut now = 0.0;
    for seq in 1..=5 {
        now += 0.002;
        core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, q0, 20.0, 1.0) }, now);
        core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, q1, 10.0, 1.0) }, now);
    }
    core.freeze(c, 0, q0, 0.0, now);
    now += 0.002;
    let out = core.step(c, Event::Pose { robot: 1, pose: pose(20, 6, q1, 10.0, 1.0) }, now);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop), "a frozen robot never moves");
    (lease_of(&core, &out, 1), core)
}

#[test]
fn a_robot_clear_of_the_frozen_one_goes_and_one_within_the_margin_is_held() {
    let cfg = Config::for_cell(cell());
    // Far: 2 × the margin and hysteresis away.
    let far = t_with_clearance(2.0 * (cfg.margin(0.0, 0.0) + cfg.hysteresis));
    let (lease, core) = robot_1_next_to_frozen_robot_0(far);
    assert!(matches!(lease, Some(Lease::Go { .. })), "far from the frozen robot: {lease:?}");
    assert!(core.is_frozen(0) && !core.is_frozen(1));
    assert!(core.view(0).frozen && core.view(0).lost);
    // Near: inside d_safe + 10 mm, with no path to leave by (no timeline set): held.
    let near = t_with_clearance(cfg.d_safe + 0.01);
    let (lease, _) = robot_1_next_to_frozen_robot_0(near);
    assert_eq!(lease, Some(Lease::Hold), "within the margin of the frozen robot");
}

#[test]
fn a_frozen_robot_stays_frozen_when_an_agent_joins_for_it_again() {
    let c = cell();
    let far = t_with_clearance(0.5);
    let (_, mut core) = robot_1_next_to_frozen_robot_0(far);
    core.step(c, Event::Joined { robot: 0, session: 11 }, 1.0);
    let out =
        core.step(c, Event::Pose { robot: 0, pose: pose(11, 1, weld_q(2, 0), 20.0, 1.0) }, 1.002);
    assert!(core.is_frozen(0), "out of the cell for the rest of the run");
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
}

#[test]
fn no_robot_moves_on_a_plan_that_is_no_longer_in_force() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let (q0, q1) = (c.robots[0].home, c.robots[1].home);
    let mut now = 0.0;
    let step = |core: &mut Core, r: usize, seq: u64, version: u32, now: f64| {
        let mut p = pose(10 * (r as u64 + 1), seq, if r == 0 { q0 } else { q1 }, 5.0, 0.0);
        p.plan_version = version;
        let out = core.step(c, Event::Pose { robot: r, pose: p }, now);
        lease_of(core, &out, r)
    };
    for seq in 1..=3 {
        now += 0.002;
        step(&mut core, 0, seq, 1, now);
        assert!(matches!(step(&mut core, 1, seq, 1, now), Some(Lease::Go { .. })));
    }
    core.new_plan(2, Vec::new());
    assert_eq!(core.plan_version(), 2);
    now += 0.002;
    assert_eq!(step(&mut core, 0, 4, 1, now), Some(Lease::Hold), "still on version 1");
    assert_eq!(step(&mut core, 1, 4, 1, now), Some(Lease::Hold), "still on version 1");
    now += 0.002;
    assert!(
        matches!(step(&mut core, 1, 5, 2, now), Some(Lease::Go { .. })),
        "on the plan in force again"
    );
    assert_eq!(step(&mut core, 0, 5, 1, now), Some(Lease::Hold));
}

/// An operator's retire stops its robot at once and marks it for the coordinator to freeze;
/// the other robot goes on. Frozen, the retired robot's live agent goes on reporting: it stays
/// out (no `agent_joined`, `Stop`), and the other keeps going where it is clear of it. A
/// retire naming no robot of the cell is not applied.
#[test]
fn a_retired_robot_is_stopped_at_once_and_stays_out_once_frozen() {
    use weldcell_safety::{CellEvent, OperatorCommand};
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    let mut seq = 0;
    let mut step = |core: &mut Core, t: f64| {
        seq += 1;
        both_at_home(core, seq, t)
    };
    let out = step(&mut core, 0.002);
    assert!(matches!(lease_of(&core, &out, 0), Some(Lease::Go { .. })), "{out:?}");
    let none = core.step(c, Event::Operator { command: OperatorCommand::Retire(5), seq: 3 }, 0.003);
    assert!(none.events.is_empty(), "no robot 5: {none:?}");
    let out = core.step(c, Event::Operator { command: OperatorCommand::Retire(0), seq: 4 }, 0.004);
    assert!(out.events.iter().any(|e| matches!(
        e,
        CellEvent::Operator { command: OperatorCommand::Retire(0), seq: 4, .. }
    )));
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop), "stopped at once: {out:?}");
    let v = core.view(0);
    assert!(v.retired && !v.frozen && !core.view(1).retired);
    let out = step(&mut core, 0.006);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
    assert!(matches!(lease_of(&core, &out, 1), Some(Lease::Go { .. })), "{out:?}");
    core.freeze(c, 0, c.robots[0].home, core.speed(0), 0.007);
    for k in 0..3 {
        let out = step(&mut core, 0.008 + 0.002 * k as f64);
        assert!(!out.events.iter().any(|e| matches!(e, CellEvent::AgentJoined { .. })), "{out:?}");
        assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
        assert!(matches!(lease_of(&core, &out, 1), Some(Lease::Go { .. })), "{out:?}");
    }
    assert!(core.is_frozen(0) && core.view(0).retired);
}

/// A retired robot never passes what others wait for: the gates waiting for it open at once
/// (under `--on-loss hold` no replan replaces them), while the margin from where it stands
/// still holds the others off it.
#[test]
fn gates_waiting_for_a_retired_robot_open() {
    use weldcell_safety::{Gate, OperatorCommand};
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    core.set_gates(vec![Gate { robot: 1, at: 0.0, other: 0, until: 5.0 }]);
    joined(&mut core);
    let mut seq = 0;
    let mut step = |core: &mut Core, t: f64| {
        seq += 1;
        both_at_home(core, seq, t)
    };
    let out = step(&mut core, 0.002);
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold), "robot 1 waits for robot 0");
    core.step(c, Event::Operator { command: OperatorCommand::Retire(0), seq: 3 }, 0.003);
    let out = step(&mut core, 0.004);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
    assert!(matches!(lease_of(&core, &out, 1), Some(Lease::Go { .. })), "{out:?}");
}
