//! The safety core on the default cell: the distance rules — the wait rule, speed and
//! separation monitoring, violations, the deadlock escape and the workpiece judgement. Pure:
//! events in, commands out, time given.

mod common;

use common::{cell, clearance_at, joined, lease_of, lerp, pose, t_with_clearance, weld_q};
use weldcell_model::kinematics::Joints;
use weldcell_safety::{CellEvent, Config, Core, Event, Lease, Motion, Pose};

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
    let mut out: weldcell_safety::Output = Default::default();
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
    assert_eq!(starts.len() as u32, weldcell_safety::MAX_SWAPS + 1, "{starts:?}");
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
