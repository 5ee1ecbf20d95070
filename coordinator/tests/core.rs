//! The safety core on the default cell: leases, freshness, the black channel, the wait rule,
//! violations and the deadlock escape. Pure: events in, commands out, time given.

use std::sync::OnceLock;

use weldcell_coordinator::core::{CellEvent, Config, Core, Event, Lease, Motion, Pose};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;

fn cell() -> &'static Cell {
    static C: OnceLock<Cell> = OnceLock::new();
    C.get_or_init(|| Cell::load_default().unwrap())
}

fn pose(session: u64, seq: u64, q: Joints, remaining: f64, progress: f64) -> Pose {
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
    }
}

/// The lease decided for `r` in this step — sent in `out`, or, when unchanged and not the
/// judged pose's robot, not re-sent and taken from the core's view — with a `Go`'s basis
/// checked and then cleared, so tests compare the command and its duration.
fn lease_of(core: &Core, out: &weldcell_coordinator::core::Output, r: usize) -> Option<Lease> {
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

fn joined(core: &mut Core) {
    let c = cell();
    core.step(c, Event::Joined { robot: 0, session: 10 }, 0.0);
    core.step(c, Event::Joined { robot: 1, session: 20 }, 0.0);
}

fn weld_q(j: usize, r: usize) -> Joints {
    cell().reach[j][r].as_ref().unwrap().weld.q
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

#[test]
fn far_apart_both_go() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, c.robots[0].home, 10.0, 0.0) }, 0.001);
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) },
        0.002,
    );
    assert_eq!(
        lease_of(&core, &out, 0),
        Some(Lease::Go { duration: core.config().lease, basis: 0.0, speed: 1.0 })
    );
    assert_eq!(
        lease_of(&core, &out, 1),
        Some(Lease::Go { duration: core.config().lease, basis: 0.0, speed: 1.0 })
    );
    assert!(core.min_robot_clearance > 0.5);
}

#[test]
fn no_pose_no_go_and_silence_stops() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    // Joined but no pose yet: default deny.
    let out = core.step(c, Event::Tick, 0.001);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Hold));
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, c.robots[0].home, 10.0, 0.0) }, 0.002);
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) }, 0.003);
    // Robot 1 falls silent: after the deadline it is lost and stopped, robot 0 is held.
    let d = core.config().deadline;
    let before = core.step(
        c,
        Event::Pose { robot: 0, pose: pose(10, 2, c.robots[0].home, 10.0, 0.0) },
        0.003 + 0.5 * d,
    );
    assert!(before.events.is_empty(), "not lost within the deadline: {:?}", before.events);
    let out = core.step(c, Event::Tick, 0.004 + d);
    assert!(
        out.events.iter().any(|e| matches!(e, CellEvent::AgentLost { robot: 1, .. })),
        "{:?}",
        out.events
    );
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Stop));
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Hold));
}

#[test]
fn other_sessions_and_old_sequence_numbers_are_rejected() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 5, c.robots[0].home, 10.0, 0.0) }, 0.001);
    core.step(c, Event::Pose { robot: 0, pose: pose(99, 6, c.robots[0].home, 10.0, 0.0) }, 0.002);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 5, c.robots[0].home, 10.0, 0.0) }, 0.003);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 4, c.robots[0].home, 10.0, 0.0) }, 0.004);
    assert_eq!(core.rejected.session, 1);
    assert_eq!(core.rejected.sequence, 2);
}

/// Robot 1 at a configuration `t` of the way from home to its weld on joint 19 (index 18),
/// robot 0 welding joint 3 (index 2): their clearance as a function of t.
fn clearance_at(t: f64) -> f64 {
    let c = cell();
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t);
    c.robot_clearance(0, &weld_q(2, 0), 1, &q1).robot.distance
}

fn t_with_clearance(target: f64) -> f64 {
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

#[test]
fn the_robot_closing_in_with_less_remaining_work_waits_and_resumes_when_clear() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let q0 = weld_q(2, 0);
    let home1 = c.robots[1].home;
    let goal1 = weld_q(18, 1);
    // Robot 1 (less remaining work) approaches at a realistic pace while robot 0 stands at its
    // weld; it stops 30 mm outside d_safe.
    let t_in = t_with_clearance(cfg.d_safe + 0.03);
    let mut now = 0.0;
    let mut seq = 0;
    let mut out: weldcell_coordinator::core::Output = Default::default();
    // Every event, for the wait time's independent count.
    let mut seen: Vec<CellEvent> = Vec::new();
    // Poses 10 ms apart on the agents' clocks.
    let paced = |session, seq: u64, q, remaining, progress| Pose {
        t: seq as f64 * 0.01,
        ..pose(session, seq, q, remaining, progress)
    };
    for k in 0..=20 {
        now += 0.002;
        seq += 1;
        let t = t_in * k as f64 / 20.0;
        seen.extend(
            core.step(c, Event::Pose { robot: 0, pose: paced(10, seq, q0, 20.0, 1.0) }, now).events,
        );
        out = core.step(
            c,
            Event::Pose { robot: 1, pose: paced(20, seq, lerp(&home1, &goal1, t), 5.0, t) },
            now + 0.0005,
        );
        seen.extend(out.events.iter().cloned());
    }
    assert!(core.is_waiting(1) && !core.is_waiting(0));
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold));
    assert_eq!(
        lease_of(&core, &out, 0),
        Some(Lease::Go { duration: cfg.lease, basis: 0.0, speed: 1.0 }),
        "the standing robot is not the one to hold"
    );
    assert_eq!(core.waits, 1);
    let started = seen
        .iter()
        .find_map(|e| match e {
            CellEvent::WaitStart { robot: 1, t, .. } => Some(*t),
            _ => None,
        })
        .expect("a wait started");
    assert_eq!(core.wait_time(now + 0.0005), now + 0.0005 - started, "an open wait counts to now");
    assert_eq!(core.violations, 0, "held before d_safe");
    // Robot 1 backs off to its home at a walking pace and stays there: far beyond margin +
    // hysteresis (the peak-held speed has decayed), it resumes.
    let paced = |session, seq: u64, q, remaining, progress| Pose {
        t: seq as f64 * 0.1,
        ..pose(session, seq, q, remaining, progress)
    };
    for k in 0..=30 {
        now += 0.002;
        seq += 1;
        let t = t_in * (1.0 - (k as f64 / 10.0).min(1.0));
        seen.extend(
            core.step(c, Event::Pose { robot: 0, pose: paced(10, seq, q0, 20.0, 1.0) }, now).events,
        );
        out = core.step(
            c,
            Event::Pose {
                robot: 1,
                pose: paced(20, seq, lerp(&home1, &goal1, t), 5.0, 2.0 + k as f64),
            },
            now + 0.0005,
        );
        seen.extend(out.events.iter().cloned());
    }
    assert!(!core.is_waiting(1));
    assert_eq!(
        lease_of(&core, &out, 1),
        Some(Lease::Go { duration: cfg.lease, basis: 0.0, speed: 1.0 })
    );
    let ended = seen
        .iter()
        .find_map(|e| match e {
            CellEvent::WaitEnd { robot: 1, t } => Some(*t),
            _ => None,
        })
        .expect("the wait ended");
    assert!(ended > started);
    assert_eq!(core.wait_time(now + 10.0), ended - started, "an ended wait stops counting");
}

#[test]
fn a_pose_under_d_safe_is_a_violation_with_both_robots_the_distance_and_the_time() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let t_bad = t_with_clearance(cfg.d_safe - 0.01);
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t_bad);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, weld_q(2, 0), 20.0, 0.0) }, 0.001);
    let out = core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, q1, 5.0, 0.0) }, 0.0015);
    let v = out.events.iter().find_map(|e| match e {
        CellEvent::Violation { a, b, distance, limit, t } => Some((*a, *b, *distance, *limit, *t)),
        _ => None,
    });
    let (a, b, d, limit, t) = v.expect("a violation event");
    assert_eq!((a, b), (0, Some(1)));
    assert!((d - clearance_at(t_bad)).abs() < 1e-12 && d < cfg.d_safe);
    assert_eq!(limit, cfg.d_safe);
    assert_eq!(t, 0.0015);
    assert_eq!(core.violations, 1);
    // The episode stays one while the robots stay under d_safe, whatever the number of poses.
    let t_worse = t_with_clearance(cfg.d_safe - 0.02);
    let q1w = lerp(&c.robots[1].home, &weld_q(18, 1), t_worse);
    let mut events = Vec::new();
    for seq in 2..20 {
        let q = if seq < 10 { q1 } else { q1w };
        let now = 0.0015 + seq as f64 * 0.001;
        events.extend(
            core.step(
                c,
                Event::Pose { robot: 0, pose: pose(10, seq, weld_q(2, 0), 20.0, 0.0) },
                now,
            )
            .events,
        );
        events.extend(
            core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, q, 5.0, 0.0) }, now).events,
        );
    }
    assert!(!events.iter().any(|e| matches!(e, CellEvent::Violation { .. })), "{events:?}");
    assert_eq!(core.violations, 1);
    assert!(core.in_violation(0, Some(1)));
    // Back above d_safe: the episode ends with its smallest distance.
    let out = core.step(
        c,
        // (seconds later on the agent's clock: a physically possible move)
        Event::Pose { robot: 1, pose: Pose { t: 5.0, ..pose(20, 20, c.robots[1].home, 5.0, 0.0) } },
        0.03,
    );
    let end = out.events.iter().find_map(|e| match e {
        CellEvent::ViolationEnd { a, b, min_distance, .. } => Some((*a, *b, *min_distance)),
        _ => None,
    });
    let (a, b, min_d) = end.expect("a violation_end event");
    assert_eq!((a, b), (0, Some(1)));
    assert!((min_d - clearance_at(t_worse)).abs() < 1e-12, "{min_d}");
    assert!(!core.in_violation(0, Some(1)));
    // A new entry is a new episode.
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: Pose { t: 10.0, ..pose(20, 21, q1, 5.0, 0.0) } },
        0.031,
    );
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::Violation { .. })));
    assert_eq!(core.violations, 2);
}

/// A `Go` names the pose it was decided on: the robot's last pose time on its own clock.
#[test]
fn a_go_carries_the_time_of_the_pose_it_was_decided_on() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 7, c.robots[0].home, 10.0, 0.0) }, 0.001);
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, 3, c.robots[1].home, 10.0, 0.0) },
        0.002,
    );
    let basis = |r: usize| {
        out.leases.iter().rev().find(|(x, _)| *x == r).and_then(|(_, l)| match l {
            Lease::Go { basis, .. } => Some(*basis),
            _ => None,
        })
    };
    assert_eq!(basis(0), Some(7.0 * 0.002));
    assert_eq!(basis(1), Some(3.0 * 0.002));
}

#[test]
fn a_stalled_mover_swaps_roles_then_both_stop() {
    let c = cell();
    let cfg = Config { stall_timeout: 0.05, ..Config::for_cell(c) };
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let t_in = t_with_clearance(cfg.margin(0.0, 0.0) - 0.002);
    let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t_in);
    let q0 = weld_q(2, 0);
    let mut now = 0.0;
    let mut events = Vec::new();
    // Neither robot makes progress.
    for seq in 1..=400 {
        now += 0.002;
        events.extend(
            core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, q0, 20.0, 1.0) }, now).events,
        );
        events.extend(
            core.step(c, Event::Pose { robot: 1, pose: pose(20, seq, q1, 5.0, 1.0) }, now + 0.0005)
                .events,
        );
    }
    let starts: Vec<usize> = events
        .iter()
        .filter_map(
            |e| if let CellEvent::WaitStart { robot, .. } = e { Some(*robot) } else { None },
        )
        .collect();
    assert_eq!(starts[0], 1, "robot 1 (less work) waits first");
    assert_eq!(starts.len() as u32, weldcell_coordinator::core::MAX_SWAPS + 1, "{starts:?}");
    assert!(starts.windows(2).all(|w| w[0] != w[1]), "the roles alternate: {starts:?}");
    assert_eq!(
        events.iter().filter(|e| matches!(e, CellEvent::Deadlock { .. })).count(),
        1,
        "one deadlock event, however long it lasts"
    );
    let out = core.step(c, Event::Tick, now + 0.001);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Stop));
}

/// A robot that fell silent and comes back with fresh poses of the same session is trusted
/// again from its new poses on (it was stopped by lease expiry meanwhile).
#[test]
fn fresh_poses_after_a_silence_bring_a_robot_back() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, c.robots[0].home, 10.0, 0.0) }, 0.001);
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) }, 0.001);
    let out =
        core.step(c, Event::Pose { robot: 0, pose: pose(10, 2, c.robots[0].home, 10.0, 0.0) }, 0.1);
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::AgentLost { robot: 1, .. })));
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Stop));
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, 2, c.robots[1].home, 10.0, 0.0) },
        0.101,
    );
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::AgentJoined { robot: 1, .. })));
    assert_eq!(
        lease_of(&core, &out, 1),
        Some(Lease::Go { duration: cfg.lease, basis: 0.0, speed: 1.0 })
    );
    assert_eq!(
        lease_of(&core, &out, 0),
        Some(Lease::Go { duration: cfg.lease, basis: 0.0, speed: 1.0 })
    );
}

/// Speed and separation monitoring: inside the margin the waiter is held and the mover goes on
/// at a speed fraction that still lets it stop short of d_safe; far inside, it is held too.
/// The planned speed ahead counts even while a robot stands.
#[test]
fn inside_the_margin_the_mover_slows_so_that_it_can_stop_short_of_d_safe() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let reach = |v: f64| v * (cfg.latency.max(cfg.lease) + cfg.stop_time);
    let v = 2.0;
    // Both stand, both plan 2 m/s ahead: the margin is d_safe + 2·v·T + 2Z.
    let margin = cfg.margin(v, v);
    for (gap, expect) in [
        (margin + 0.05, None),
        (cfg.d_safe + 0.7 * reach(v), Some(0.7)),
        (cfg.d_safe + 0.01, Some(0.0)),
    ] {
        let mut core = Core::new(cfg, 2);
        joined(&mut core);
        let t = t_with_clearance(gap);
        let q1 = lerp(&c.robots[1].home, &weld_q(18, 1), t);
        let planned = |p: Pose| Pose { v_plan: v, ..p };
        core.step(
            c,
            Event::Pose { robot: 0, pose: planned(pose(10, 1, weld_q(2, 0), 20.0, 0.0)) },
            0.001,
        );
        let out = core.step(
            c,
            Event::Pose { robot: 1, pose: planned(pose(20, 1, q1, 5.0, 0.0)) },
            0.0015,
        );
        let d = clearance_at(t);
        // Robot 1's pose is judged here; robot 0's decision is the core's, sent or unchanged.
        let l0 = out
            .leases
            .iter()
            .rev()
            .find(|(r, _)| *r == 0)
            .map(|(_, l)| *l)
            .or(core.view(0).lease)
            .unwrap();
        let l1 = out.leases.iter().rev().find(|(r, _)| *r == 1).map(|(_, l)| *l).unwrap();
        match expect {
            None => {
                assert!(matches!(l0, Lease::Go { speed, .. } if speed == 1.0), "{l0:?}");
                assert!(matches!(l1, Lease::Go { speed, .. } if speed == 1.0), "{l1:?}");
            }
            Some(f) if f > 0.0 => {
                // Robot 1 (less work) waits; robot 0 goes on slowly, within its stopping budget.
                assert_eq!(l1, Lease::Hold);
                let Lease::Go { speed, .. } = l0 else { panic!("robot 0 should go on: {l0:?}") };
                assert!(speed < 1.0 && speed > 0.5, "speed fraction {speed}");
                assert!(
                    speed * reach(v) <= d - cfg.d_safe - 2.0 * cfg.uncertainty + 1e-9,
                    "f·v·T = {} exceeds the budget {}",
                    speed * reach(v),
                    d - cfg.d_safe - 2.0 * cfg.uncertainty
                );
            }
            Some(_) => {
                assert_eq!(l0, Lease::Hold, "too close to move at all");
                assert_eq!(l1, Lease::Hold);
            }
        }
    }
}

/// A pose that needs a joint faster than its speed limit (on the agent's own clock) is not
/// trusted: rejected, counted, an `Untrusted` event once; from that pose on the robot gets no
/// Go and the other robot is held (not only once its last good pose has gone stale).
#[test]
fn an_impossible_motion_is_rejected_and_the_robot_counts_as_silent() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let home0 = c.robots[0].home;
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, home0, 10.0, 0.0) }, 0.001);
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) }, 0.001);
    // Joint 1 of robot 0 turns 1 rad in 2 ms (its limit is a few rad/s).
    let mut q = home0;
    q[0] += 1.0;
    let mut events = Vec::new();
    let mut now = 0.001;
    for seq in 2..40 {
        now += 0.002;
        let out = core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, q, 10.0, 0.0) }, now);
        // From the first untrusted pose on, no Go for it, and the other robot may not go
        // either (robot 0 is known no better than a silent robot): not one deadline later.
        assert!(!go(lease_of(&core, &out, 0)), "a Go answered an untrusted pose (seq {seq})");
        assert!(!go(lease_of(&core, &out, 1)), "robot 1 went beside an untrusted robot");
        events.extend(out.events);
        events.extend(
            core.step(
                c,
                Event::Pose { robot: 1, pose: pose(20, seq, c.robots[1].home, 10.0, 0.0) },
                now,
            )
            .events,
        );
    }
    assert_eq!(core.rejected.impossible, 38);
    let untrusted = events
        .iter()
        .filter(|e| matches!(e, CellEvent::Untrusted { robot: 0, reason: "impossible_motion", .. }))
        .count();
    assert_eq!(untrusted, 1, "{events:?}");
    assert!(events.iter().any(|e| matches!(e, CellEvent::AgentLost { robot: 0, .. })));
    let out = core.step(c, Event::Tick, now + 0.0001);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Stop));
    assert_eq!(
        lease_of(&core, &out, 1),
        Some(Lease::Hold),
        "the other robot holds while robot 0 is unknown"
    );
}

/// An agent whose clock runs 1.5 times as fast as ours is caught by the rate check once the
/// window has passed: its poses are rejected as `clock`.
#[test]
fn a_skewed_agent_clock_is_caught() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let mut events = Vec::new();
    for k in 1..=3000u64 {
        let now = k as f64 * 0.002;
        let p0 = Pose { t: now * 1.5, ..pose(10, k, c.robots[0].home, 10.0, 0.0) };
        events.extend(core.step(c, Event::Pose { robot: 0, pose: p0 }, now).events);
        let p1 = Pose { t: now, ..pose(20, k, c.robots[1].home, 10.0, 0.0) };
        events.extend(core.step(c, Event::Pose { robot: 1, pose: p1 }, now).events);
    }
    assert!(core.rejected.clock > 0);
    assert!(
        events.iter().any(|e| matches!(e, CellEvent::Untrusted { robot: 0, reason: "clock", .. }))
    );
    assert!(
        !events.iter().any(|e| matches!(e, CellEvent::Untrusted { robot: 1, .. })),
        "the true clock passes"
    );
}

/// A second agent session does not displace a live one (a replay, a second sender): it is
/// refused while the robot's session reports within the deadline; after a silence past the
/// deadline a new session takes over (a restarted agent), and an earlier session never returns.
#[test]
fn a_new_session_takes_a_robot_over_only_after_silence_and_an_old_one_never_again() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    let home = c.robots[1].home;
    core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, home, 10.0, 0.0) }, 0.001);
    // Session 99 while 20 is live: refused; its pose is rejected as of another session.
    let out = core.step(c, Event::Joined { robot: 1, session: 99 }, 0.002);
    assert!(out.events.is_empty());
    assert_eq!(core.session(1), Some(20));
    let before = core.rejected.session;
    core.step(c, Event::Pose { robot: 1, pose: pose(99, 1, home, 10.0, 0.0) }, 0.002);
    assert_eq!(core.rejected.session, before + 1);
    // Silence past the deadline: a restarted agent (session 30) takes over.
    let t = 0.001 + cfg.deadline * 1.5;
    let out = core.step(c, Event::Joined { robot: 1, session: 30 }, t);
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::AgentJoined { robot: 1, .. })));
    assert_eq!(core.session(1), Some(30));
    // The old session 20, replayed after 30 fell silent too: never again.
    let out = core.step(c, Event::Joined { robot: 1, session: 20 }, t + 10.0);
    assert!(out.events.is_empty());
    assert_eq!(core.session(1), Some(30));
}

/// A robot that has never reported stands somewhere unknown: the other one is held until it
/// does.
#[test]
fn no_robot_moves_before_every_robot_has_reported() {
    let c = cell();
    let cfg = Config::for_cell(c);
    let mut core = Core::new(cfg, 2);
    core.step(c, Event::Joined { robot: 1, session: 20 }, 0.0);
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) },
        0.001,
    );
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold));
    joined(&mut core);
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, c.robots[0].home, 10.0, 0.0) }, 0.002);
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, 2, c.robots[1].home, 10.0, 0.0) },
        0.003,
    );
    assert!(matches!(lease_of(&core, &out, 1), Some(Lease::Go { .. })), "{out:?}");
}

/// Operator commands: a pause holds every robot (and says so in an event), a resume lets them
/// go again, a stop stops them all for good.
#[test]
fn pause_holds_everyone_resume_releases_and_stop_stops_for_good() {
    use weldcell_coordinator::core::OperatorCommand;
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
fn report(
    core: &mut Core,
    seq: u64,
    p0: f64,
    p1: f64,
    now: f64,
) -> weldcell_coordinator::core::Output {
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

fn go(l: Option<Lease>) -> bool {
    matches!(l, Some(Lease::Go { .. }))
}

/// A planned wait (gate) closes on its robot when its progress reaches `at`, whatever the
/// distance, and opens for good once the other robot's progress reaches `until`; the wait is
/// an event with the reason `planned`.
#[test]
fn a_gate_holds_its_robot_until_the_other_has_passed() {
    use weldcell_coordinator::core::{Gate, WaitReason};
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
    use weldcell_coordinator::core::Gate;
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
    use weldcell_coordinator::core::Gate;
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
    let interrupted = |out: &weldcell_coordinator::core::Output| {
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

/// One lease per judged pose: the pose's robot always gets its lease (a `Go` is tied to that
/// pose), the other robot's only when its decision changed.
#[test]
fn each_pose_sends_its_robots_lease_and_others_only_when_changed() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    let home = [c.robots[0].home, c.robots[1].home];
    let sent = |out: &weldcell_coordinator::core::Output| -> Vec<usize> {
        out.leases.iter().map(|(r, _)| *r).collect()
    };
    core.step(c, Event::Pose { robot: 0, pose: pose(10, 1, home[0], 10.0, 0.0) }, 0.001);
    // Robot 1's first pose lets robot 0 go: robot 0's lease changed (Hold → Go), both sent.
    let out = core.step(c, Event::Pose { robot: 1, pose: pose(20, 1, home[1], 10.0, 0.0) }, 0.002);
    assert_eq!(sent(&out), vec![0, 1]);
    // From now on each pose carries its own robot's renewed Go only.
    for seq in 2..10 {
        let t = seq as f64 * 0.002;
        let out =
            core.step(c, Event::Pose { robot: 0, pose: pose(10, seq, home[0], 10.0, 0.0) }, t);
        assert_eq!(sent(&out), vec![0]);
        let out = core.step(
            c,
            Event::Pose { robot: 1, pose: pose(20, seq, home[1], 10.0, 0.0) },
            t + 0.0005,
        );
        assert_eq!(sent(&out), vec![1]);
    }
    // A pause changes both: both sent, by the operator's step.
    let out = core.step(
        c,
        Event::Operator { command: weldcell_coordinator::core::OperatorCommand::Pause, seq: 1 },
        0.03,
    );
    assert_eq!(sent(&out), vec![0, 1]);
    assert!(out.leases.iter().all(|(_, l)| *l == Lease::Hold));
}

/// A robot standing still reports the same angles again and the core reuses its geometry;
/// the first pose that moves is judged afresh: the clearances always equal a direct
/// computation on the reported angles, never a stale one.
#[test]
fn a_robot_standing_still_reuses_its_geometry_and_a_moved_one_is_judged_afresh() {
    use weldcell_model::clearance::{WorkpieceParts, robot_robot, robot_workpiece};
    let c = cell();
    let cfg = Config::for_cell(c);
    let direct = |qa: &Joints, qb: &Joints| {
        let (pa, pb) = (c.robots[0].posed(qa), c.robots[1].posed(qb));
        let rr = robot_robot(&c.robots[0], &pa, &c.robots[1], &pb).robot.distance;
        let wp =
            robot_workpiece(&c.robots[0], &pa, &c.workpiece, WorkpieceParts::All, cfg.d_ws + 0.05)
                .map_or(f64::INFINITY, |h| h.distance);
        (rr, wp)
    };
    let mut core = Core::new(cfg, 2);
    joined(&mut core);
    // r1 over its approach point of joint 3 (near the part: a finite workpiece clearance),
    // r2 at its own, both in an air move.
    let qa = c.reach[2][0].as_ref().unwrap().approach;
    let qb = c.reach[2][1].as_ref().unwrap().approach;
    let air = |seq: u64, q: Joints| Pose { motion: Motion::Air, ..pose(10, seq, q, 10.0, 0.0) };
    core.step(
        c,
        Event::Pose { robot: 1, pose: Pose { motion: Motion::Air, ..pose(20, 1, qb, 10.0, 0.0) } },
        0.001,
    );
    let mut t = 0.002;
    let mut check = |core: &mut Core, seq: u64, q: Joints| {
        core.step(c, Event::Pose { robot: 0, pose: air(seq, q) }, t);
        t += 0.002;
        let (rr, wp) = direct(&q, &qb);
        assert_eq!(core.now().robot_clearance, rr, "robot–robot at pose {seq}");
        assert_eq!(core.view(0).workpiece_clearance, wp, "workpiece at pose {seq}");
        (rr, wp)
    };
    let first = check(&mut core, 1, qa);
    assert!(first.1.is_finite(), "the approach point is within the report cut-off");
    // Standing still: the same answer again.
    assert_eq!(check(&mut core, 2, qa), first);
    assert_eq!(check(&mut core, 3, qa), first);
    // A small step (within the joint speed limits over 2 ms) away from the part and back.
    let up = std::array::from_fn(|i| qa[i] + if i == 1 { -0.004 } else { 0.0 });
    let moved = check(&mut core, 4, up);
    assert_ne!(moved, first, "a moved robot is judged on its new pose");
    assert_eq!(check(&mut core, 5, up), moved);
    assert_eq!(check(&mut core, 6, qa), first);
}

/// The workpiece rule never changes a lease, so the coordinator sends the leases first
/// (`step_leases`) and judges the pose against the part after (`judge_deferred`): the
/// violation is still raised for that pose, at the same time, and a judgement the caller
/// left pending is made before the next event's rules.
#[test]
fn the_workpiece_judgement_follows_the_leases_and_is_never_lost() {
    let c = cell();
    let is_wp_violation = |e: &CellEvent| matches!(e, CellEvent::Violation { a: 0, b: None, .. });
    // r1 with its torch on joint 3 but reporting an air move: under d_ws.
    let q = weld_q(2, 0);
    let air = |seq: u64| Pose { motion: Motion::Air, ..pose(10, seq, q, 10.0, 0.0) };
    let start = || {
        let mut core = Core::new(Config::for_cell(c), 2);
        joined(&mut core);
        core.step(
            c,
            Event::Pose { robot: 1, pose: pose(20, 1, c.robots[1].home, 10.0, 0.0) },
            0.001,
        );
        core
    };
    // Split: the leases come without the workpiece event, the judgement brings it.
    let mut core = start();
    let out = core.step_leases(c, Event::Pose { robot: 0, pose: air(1) }, 0.002);
    assert!(out.leases.iter().any(|(r, _)| *r == 0), "the pose's lease is decided");
    assert!(!out.events.iter().any(is_wp_violation));
    let judged = core.judge_deferred(c);
    assert!(judged.leases.is_empty(), "the workpiece judgement sends no lease");
    let v: Vec<_> = judged.events.iter().filter(|e| is_wp_violation(e)).collect();
    assert_eq!(v.len(), 1, "{:?}", judged.events);
    assert!(matches!(v[0], CellEvent::Violation { t, .. } if *t == 0.002));
    assert!(core.in_violation(0, None));
    assert!(core.judge_deferred(c).events.is_empty(), "judged once");
    // `step` is both halves: the same event in one output.
    let mut core = start();
    let out = core.step(c, Event::Pose { robot: 0, pose: air(1) }, 0.002);
    assert_eq!(out.events.iter().filter(|e| is_wp_violation(e)).count(), 1);
    // A judgement left pending is made first at the next event.
    let mut core = start();
    let out = core.step_leases(c, Event::Pose { robot: 0, pose: air(1) }, 0.002);
    assert!(!out.events.iter().any(is_wp_violation));
    let next = core.step_leases(c, Event::Tick, 0.003);
    let v: Vec<_> = next.events.iter().filter(|e| is_wp_violation(e)).collect();
    assert_eq!(v.len(), 1);
    assert!(matches!(v[0], CellEvent::Violation { t, .. } if *t == 0.002), "the pose's time");
    assert!(core.in_violation(0, None));
}
