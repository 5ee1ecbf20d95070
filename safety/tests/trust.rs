//! The safety core on the default cell: leases, freshness, sessions and sequence numbers, and
//! the poses it does not trust (impossible motion, a skewed clock). Pure: events in, commands
//! out, time given.

mod common;

use common::{cell, go, joined, lease_of, pose};
use weldcell_safety::{CellEvent, Config, Core, Event, Lease, Pose};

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
fn no_pose_no_go() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    // Joined but no pose yet: default deny.
    let out = core.step(c, Event::Tick, 0.001);
    assert_eq!(lease_of(&core, &out, 0), Some(Lease::Hold));
    assert_eq!(lease_of(&core, &out, 1), Some(Lease::Hold));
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
    // Robot 0 reports every 2 ms, robot 1 is silent past the loss timeout.
    let mut seq = 1;
    let mut lost = false;
    let mut out = None;
    while !lost {
        seq += 1;
        let now = seq as f64 * 0.002 + 0.001;
        assert!(now < 0.01 + cfg.loss_timeout, "robot 1 never lost");
        let o = core.step(
            c,
            Event::Pose { robot: 0, pose: pose(10, seq, c.robots[0].home, 10.0, 0.0) },
            now,
        );
        lost = o.events.iter().any(|e| matches!(e, CellEvent::AgentLost { robot: 1, .. }));
        out = Some(o);
    }
    assert_eq!(lease_of(&core, &out.unwrap(), 1), Some(Lease::Stop));
    let now = seq as f64 * 0.002 + 0.0015;
    let out = core.step(
        c,
        Event::Pose { robot: 1, pose: pose(20, seq, c.robots[1].home, 10.0, 0.0) },
        now,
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
    // Until past the deadline: an untrusted robot is lost one deadline after its last
    // accepted pose, not one loss timeout.
    let last = 2 + (cfg.deadline / 0.002) as u64 + 5;
    for seq in 2..last {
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
    assert_eq!(core.rejected.impossible, last - 2);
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
    // A session with id 99 while id 20 is live: refused; its pose is rejected as of another session.
    let out = core.step(c, Event::Joined { robot: 1, session: 99 }, 0.002);
    assert!(out.events.is_empty());
    assert_eq!(core.session(1), Some(20));
    let before = core.rejected.session;
    core.step(c, Event::Pose { robot: 1, pose: pose(99, 1, home, 10.0, 0.0) }, 0.002);
    assert_eq!(core.rejected.session, before + 1);
    // Silence past the deadline: a restarted agent (session id 30) takes over.
    let t = 0.001 + cfg.deadline * 1.5;
    let out = core.step(c, Event::Joined { robot: 1, session: 30 }, t);
    assert!(out.events.iter().any(|e| matches!(e, CellEvent::AgentJoined { robot: 1, .. })));
    assert_eq!(core.session(1), Some(30));
    // The old session (id 20), replayed after id 30 fell silent too: never again.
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

/// One lease per judged pose: the pose's robot always gets its lease (a `Go` is tied to that
/// pose), the other robot's only when its decision changed.
#[test]
fn each_pose_sends_its_robots_lease_and_others_only_when_changed() {
    let c = cell();
    let mut core = Core::new(Config::for_cell(c), 2);
    joined(&mut core);
    let home = [c.robots[0].home, c.robots[1].home];
    let sent = |out: &weldcell_safety::Output| -> Vec<usize> {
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
        Event::Operator { command: weldcell_safety::OperatorCommand::Pause, seq: 1 },
        0.03,
    );
    assert_eq!(sent(&out), vec![0, 1]);
    assert!(out.leases.iter().all(|(_, l)| *l == Lease::Hold));
}
