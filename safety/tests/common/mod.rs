//! What the safety core's tests share: the default cell, poses on an agent's clock, the
//! leases a step decided, and the clearance between the two robots along an approach.

// Each test file uses only some of these.
#![allow(dead_code)]

use std::sync::OnceLock;

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_safety::{Core, Event, Lease, Motion, Pose};

pub fn cell() -> &'static Cell {
    static C: OnceLock<Cell> = OnceLock::new();
    C.get_or_init(|| Cell::load_default().unwrap())
}

pub fn pose(session: u64, seq: u64, q: Joints, remaining: f64, progress: f64) -> Pose {
    // The agent's clock: 2 ms per sequence number.
    Pose {
        session,
        seq,
        t: seq as f64 * 0.002,
        q,
        remaining,
        progress,
        motion: Motion::Idle,
        v_plan: 0.0,
        welds: 0,
        plan_version: 1,
    }
}

/// The lease decided for `r` in this step — sent in `out`, or, when unchanged and not the
/// judged pose's robot, not re-sent and taken from the core's view — with a `Go`'s basis
/// checked and then cleared, so tests compare the command and its duration.
pub fn lease_of(core: &Core, out: &weldcell_safety::Output, r: usize) -> Option<Lease> {
    let sent = out.leases.iter().rev().find(|(x, _)| *x == r).map(|(_, l)| *l);
    let decided = sent.or(core.view(r).lease);
    decided.map(|l| match l {
        Lease::Go { duration, basis, speed } => {
            assert!(basis >= 0.0 && basis.is_finite(), "Go without a pose basis: {basis}");
            assert!((0.0..=1.0).contains(&speed), "speed fraction {speed}");
            Lease::Go { duration, basis: 0.0, speed: 1.0 }
        }
        other => other,
    })
}

/// Both robots report a pose at home with sequence number `seq` at `now`: the leases and
/// events of both steps.
pub fn both_at_home(core: &mut Core, seq: u64, now: f64) -> weldcell_safety::Output {
    let c = cell();
    let home = |r: usize| c.robots[r].home;
    let mut out =
        core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, home(0), 10.0, 0.0) }, now);
    let second =
        core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, home(1), 10.0, 0.0) }, now);
    out.leases.extend(second.leases);
    out.events.extend(second.events);
    out
}

pub fn joined(core: &mut Core) {
    let c = cell();
    core.step(c, Event::Joined { robot: 0, session: 10 }, 0.0);
    core.step(c, Event::Joined { robot: 1, session: 20 }, 0.0);
}

pub fn weld_q(j: usize, r: usize) -> Joints {
    cell().reach[j][r].as_ref().unwrap().weld.q
}

pub fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

/// Robot 1 at a configuration `t` of the way from home to its weld on joint 19 (index 18),
/// robot 0 welding joint 3 (index 2): their clearance as a function of t.
pub fn clearance_at(t: f64) -> f64 {
    let c = cell();
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t);
    c.robot_clearance(0, &weld_q(2, 0), 1, &q1).robot.distance
}

pub fn t_with_clearance(target: f64) -> f64 {
    // Bisection on the approach of robot 1 (clearance falls as t grows).
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(
        clearance_at(lo) > target && clearance_at(hi) < target,
        "{} {}",
        clearance_at(lo),
        clearance_at(hi)
    );
    for _ in 0..50 {
        let m = 0.5 * (lo + hi);
        if clearance_at(m) > target { lo = m } else { hi = m }
    }
    lo
}

pub fn go(l: Option<Lease>) -> bool {
    matches!(l, Some(Lease::Go { .. }))
}
