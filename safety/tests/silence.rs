//! Silence, on the core's clock: a robot silent past the deadline is stale (no `Go` for it; the
//! others judged against its last pose), past the loss timeout lost (`Stop`, the others hold);
//! and the core's own gap between steps is no robot's silence. Pure: events in, commands out,
//! time given.

mod common;

use common::{cell, clearance_at, joined, lease_of, lerp, pose, t_with_clearance, weld_q};
use weldcell_safety::{CellEvent, Config, Core, Event, Lease, Output};

/// Robot 0 reports at `q0` every 2 ms from `from` on (agent and core clock alike, the core's
/// 1 ms later), robot 1 stays silent; returns each step's time and output.
fn only_robot_0_reports(
    core: &mut Core,
    q0: weldcell_model::kinematics::Joints,
    from: u64,
    until: f64,
) -> Vec<(f64, Output)> {
    let c = cell();
    let mut outs = Vec::new();
    let mut seq = from;
    loop {
        let now = seq as f64 * 0.002 + 0.001;
        if now > until {
            return outs;
        }
        let out = core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, q0, 10.0, 0.0) }, now);
        outs.push((now, out));
        seq += 1;
    }
}

fn lost_at(outs: &[(f64, Output)], robot: usize) -> Option<f64> {
    outs.iter()
        .find(|(_, o)| {
            o.events
                .iter()
                .any(|e| matches!(e, CellEvent::AgentLost { robot: r, .. } if *r == robot))
        })
        .map(|(t, _)| *t)
}

/// Far from the silent robot, the other one goes on through the stale window and is held
/// only once the silent robot is lost, one loss timeout after its last pose.
#[test]
fn a_silent_robot_is_stale_after_the_deadline_and_lost_after_the_loss_timeout() {
    let c = cell();
    let cfg = Config::for_cell(c);
    assert!(cfg.loss_timeout > cfg.deadline);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let (h0, h1) = (c.robots[0].home, c.robots[1].home);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, h0, 10.0, 0.0) }, 0.003);
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, h1, 10.0, 0.0) }, 0.003);
    let outs = only_robot_0_reports(&mut core, h0, 2, 0.003 + cfg.loss_timeout + 0.01);
    let lost = lost_at(&outs, 1).expect("robot 1 lost");
    assert!(
        lost > 0.003 + cfg.loss_timeout - 1e-9 && lost <= 0.003 + cfg.loss_timeout + 0.002,
        "{lost}"
    );
    for (now, out) in &outs {
        let (l0, l1) = (lease_of(&core, out, 0), lease_of(&core, out, 1));
        if *now - 0.003 <= cfg.deadline {
            assert!(matches!(l0, Some(Lease::Go { .. })), "{now}: {l0:?}");
        } else if *now < lost {
            // Stale: no Go for robot 1; robot 0, far away, goes on.
            assert!(!matches!(l1, Some(Lease::Go { .. })), "{now}: a Go for a stale robot");
            assert!(matches!(l0, Some(Lease::Go { .. })), "{now}: held for a far robot: {l0:?}");
        } else {
            assert_eq!(l1, Some(Lease::Stop), "{now}");
            assert_eq!(l0, Some(Lease::Hold), "{now}: the other one holds beside a lost robot");
        }
    }
}

/// Within the margin of the silent robot's last pose the other one holds one deadline after
/// that pose, not one loss timeout.
#[test]
fn near_a_stale_robot_the_other_one_holds_at_the_deadline() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    // Robot 1 stands just outside d_safe of robot 0 (inside any margin for moving robots).
    let t = t_with_clearance(c.process.d_safe + 0.02);
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t);
    let q0 = weld_q(2, 0);
    assert!(clearance_at(t) < cfg.margin(0.5, 0.5) + cfg.hysteresis);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, q0, 10.0, 0.0) }, 0.003);
    let mut p1 = pose(20, 1, q1, 10.0, 0.0);
    p1.v_plan = 0.5;
    core.step(c, Event::Pose { robot: 1, pose: p1 }, 0.003);
    let outs = only_robot_0_reports(&mut core, q0, 2, 0.003 + 2.0 * cfg.deadline);
    for (now, out) in &outs {
        if *now - 0.003 > cfg.deadline {
            let l0 = lease_of(&core, out, 0);
            assert!(!matches!(l0, Some(Lease::Go { .. })), "{now}: a Go beside a stale robot");
        }
    }
    assert!(lost_at(&outs, 1).is_none(), "not lost before the loss timeout");
}

/// A gap in the core's own steps (its process descheduled or frozen, every pose queued) is no
/// robot's silence: the queued poses that follow find no robot lost; a robot that is really
/// silent is lost one loss timeout after the core resumed.
#[test]
fn the_cores_own_stall_is_no_robots_silence() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let (h0, h1) = (c.robots[0].home, c.robots[1].home);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, h0, 10.0, 0.0) }, 0.003);
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, h1, 10.0, 0.0) }, 0.003);
    // Frozen for ten loss timeouts; on the thaw, robot 0's queued pose is judged first.
    let thaw = 0.003 + 10.0 * cfg.loss_timeout;
    let out = core.step(c, Event::Pose { robot: 0, pose: pose(10, 2, h0, 10.0, 0.0) }, thaw);
    assert!(
        !out.events.iter().any(|e| matches!(e, CellEvent::AgentLost { .. })),
        "{:?}",
        out.events
    );
    let out = core.step(c, Event::Pose { robot: 1, pose: pose(20, 2, h1, 10.0, 0.0) }, thaw);
    assert!(out.events.is_empty(), "no lost/joined pair at the thaw: {:?}", out.events);
    // Robot 1 silent from here on: lost one loss timeout after the thaw.
    let first = (thaw / 0.002) as u64 + 1;
    let outs = only_robot_0_reports(&mut core, h0, first, thaw + cfg.loss_timeout + 0.01);
    let lost = lost_at(&outs, 1).expect("robot 1 lost after the thaw");
    assert!(
        lost > thaw + cfg.loss_timeout - 1e-9 && lost <= thaw + cfg.loss_timeout + 0.003,
        "{lost}"
    );
}

/// At a time scale, the floors are wall time: the lease outlasts the agents' pose period
/// (2 ms of wall time at 500 Hz) at any scale, and at scale 1 nothing changes.
#[test]
fn time_scale_floors_are_wall_time() {
    let c = cell();
    let base = Config::for_cell(c);
    assert_eq!(base.at_time_scale(1.0), base);
    for s in [2.0, 4.0, 20.0, 100.0] {
        let cfg = base.at_time_scale(s);
        assert!(cfg.lease / s >= 3.0 * 0.002, "scale {s}: lease {} s of wall time", cfg.lease / s);
        assert!(cfg.loss_timeout >= cfg.deadline && cfg.deadline >= base.deadline);
        assert!(cfg.lease >= base.lease && cfg.latency >= base.latency);
    }
}
