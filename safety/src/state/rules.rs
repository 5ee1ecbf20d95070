//! The rules of one decision: leases from poses, the margin and the wait rule, gates,
//! silence, violations and deadlock resolution.

use weldcell_model::Cell;
use weldcell_model::clearance::robot_robot;

use weldcell_proto::wire::OperatorCommand;

use super::{ClockWindow, Core, RobotState};
use crate::config::*;
use crate::event::Event;
use crate::gates::Gate;
use crate::output::*;

impl Core {
    /// [`Core::step_leases`] without the wait accounting.
    pub(crate) fn step_rules(&mut self, cell: &Cell, event: Event, now: f64) -> Output {
        let mut out = self.judge_deferred(cell);
        match event {
            Event::Joined { robot, session } => {
                let live = self.robots[robot].session.is_some()
                    && !self.robots[robot].lost
                    && self.robots[robot].last.is_some_and(|(t, _)| now - t <= self.cfg.deadline);
                if self.robots[robot].session == Some(session)
                    || live
                    || self.left[robot].contains(&session)
                {
                    return out;
                }
                if let Some(old) = self.robots[robot].session {
                    self.left[robot].push(old);
                }
                let s = &mut self.robots[robot];
                // Weld progress survives a new session (a restarted agent, a recovered log).
                *s = RobotState {
                    session: Some(session),
                    welds: s.welds,
                    frozen: s.frozen,
                    retired: s.retired,
                    ..RobotState::default()
                };
                out.events.push(CellEvent::AgentJoined { robot, t: now });
            }
            Event::Pose { robot, pose } => {
                let s = &mut self.robots[robot];
                if s.session != Some(pose.session) {
                    self.rejected.session += 1;
                    return out;
                }
                if s.last.is_some_and(|(_, p)| pose.seq <= p.seq) {
                    self.rejected.sequence += 1;
                    return out;
                }
                // Plausibility, on the agent's own clock: no joint faster than its limit.
                let limits = &cell.robots[robot].chain.limits;
                let impossible = s.last.is_some_and(|(_, p)| {
                    let dt = pose.t - p.t;
                    (0..6).any(|i| {
                        let dq = (pose.q[i] - p.q[i]).abs();
                        dq > 1e-6 && dq > limits[i].velocity * SPEED_TOLERANCE * dt.max(0.0) + 1e-4
                    })
                });
                // Clock rate: the agent's time must advance with ours. The offset (our time − its
                // time) of the least delayed pose of each window is delay-free up to jitter;
                // from one window to the next it may drift by at most the tolerance.
                let window = CLOCK_WINDOW.max(50.0 * self.cfg.deadline);
                let off = now - pose.t;
                let c = s.clock.get_or_insert(ClockWindow {
                    start: now,
                    prev: None,
                    min: off,
                    bad: false,
                });
                c.min = c.min.min(off);
                if now - c.start >= window {
                    // The verdict holds until the next window's: a skewed clock stays untrusted.
                    if let Some(prev) = c.prev {
                        c.bad = ((c.min - prev) / (now - c.start)).abs() > CLOCK_TOLERANCE;
                    }
                    *c = ClockWindow {
                        start: now,
                        prev: Some(c.min),
                        min: f64::INFINITY,
                        bad: c.bad,
                    };
                }
                let clock_off = c.bad;
                if impossible || clock_off {
                    let reason = if impossible {
                        self.rejected.impossible += 1;
                        "impossible_motion"
                    } else {
                        self.rejected.clock += 1;
                        "clock"
                    };
                    if !s.untrusted {
                        s.untrusted = true;
                        out.events.push(CellEvent::Untrusted { robot, reason, t: now });
                    }
                    // Judged as silence: the deadline makes it lost and the others hold.
                    self.judge_silence(now, &mut out);
                    self.decide(cell, now, Some(robot), &mut out);
                    return out;
                }
                s.untrusted = false;
                if s.lost && !s.retired {
                    // Fresh poses after a silence: the robot is back (the silence stopped it by
                    // lease expiry; from now on it is judged by its new poses).
                    s.lost = false;
                    s.prev = None;
                    out.events.push(CellEvent::AgentJoined { robot, t: now });
                }
                if let Some((t, _)) = s.last {
                    self.longest_gap = self.longest_gap.max(now - t);
                }
                s.prev = s.last;
                s.last = Some((now, pose));
                Self::account_welds(
                    s,
                    &mut self.last_progress[robot],
                    &self.dwells[robot],
                    &mut self.interrupted,
                    robot,
                    &pose,
                    now,
                    false,
                    self.plan_version,
                    &mut out,
                );
                let robot_ref = &cell.robots[robot];
                if self.posed_q[robot] == Some(pose.q) {
                    // Standing still: the same capsules, now also the previous pose's.
                    self.prev_posed[robot].clone_from(&self.posed[robot]);
                } else {
                    std::mem::swap(&mut self.posed[robot], &mut self.prev_posed[robot]);
                    robot_ref.pose_capsules(&pose.q, &mut self.links, &mut self.posed[robot]);
                    self.posed_q[robot] = Some(pose.q);
                }
                // Speed: the fastest capsule end between the last two poses, on the agent's
                // clock, held at its peak and decaying with a 1 s time constant, so that a
                // robot that has just stopped (held) still counts at the speed it will resume.
                if let Some((_, pp)) = s.prev {
                    let dt = pose.t - pp.t;
                    if dt > 1e-6 && !self.prev_posed[robot].caps.is_empty() {
                        // The previous pose's capsules are the ones swapped out above.
                        let d = self.prev_posed[robot]
                            .caps
                            .iter()
                            .zip(&self.posed[robot].caps)
                            .map(|(a, b)| (a.a - b.a).norm().max((a.b - b.b).norm()))
                            .fold(0.0, f64::max);
                        s.speed = (d / dt).max(s.speed * (-dt / SPEED_MEMORY).exp());
                    }
                }
                s.speed = s.speed.max(pose.v_plan);
                // Judged after the leases (`step_leases` + `judge_deferred`): no lease depends
                // on it.
                self.deferred = Some((robot, pose.q, pose.motion, now));
            }
            Event::Tick => {}
            Event::Operator { command, seq } => {
                match command {
                    OperatorCommand::Pause => self.paused = true,
                    OperatorCommand::Resume => self.paused = false,
                    OperatorCommand::Stop => {
                        self.operator_stop = true;
                        for s in &mut self.robots {
                            s.stopped = true;
                        }
                    }
                    OperatorCommand::Retire(r) => match self.robots.get_mut(r) {
                        Some(s) => {
                            s.retired = true;
                            // It will not pass what others wait for: those gates open (the
                            // margin from where it stands still holds them off it).
                            for (g, gate) in self.gates.iter().enumerate() {
                                if gate.other == r {
                                    self.gate_done[g] = true;
                                }
                            }
                        }
                        // No such robot: nothing to apply, nothing to acknowledge.
                        None => return out,
                    },
                }
                out.events.push(CellEvent::Operator { command, seq, t: now });
            }
            Event::Lost { robot } => {
                if !self.robots[robot].lost {
                    self.robots[robot].lost = true;
                    self.losses += 1;
                    out.events.push(CellEvent::AgentLost { robot, t: now });
                }
            }
        }
        self.judge_silence(now, &mut out);
        let trigger = match event {
            Event::Pose { robot, .. } => Some(robot),
            _ => None,
        };
        self.decide(cell, now, trigger, &mut out);
        out
    }

    /// The gates in force now: per robot, whether a gate holds it. A gate closes on its robot
    /// once its progress reaches `at` (it then stands within one lease and one stopping time
    /// past `at`: planned work advances at most one second per second, and a robot moves at
    /// most one lease past the pose judged); it opens for good when the other robot's progress
    /// reaches `until`. Closing at `at` itself, not before it, is what keeps gates of one
    /// monotone schedule from waiting on each other: a later gate of the other robot waits
    /// for a progress of this one that is at most this gate's `at`. A gate its robot passed
    /// without being held (the run left the plan's timing) is dropped: the reactive rules
    /// decide there. Should gates still hold robots for each other in a ring (a plan not from
    /// one schedule), the robot of the ring with most work left is released, as the paper's
    /// rule would.
    pub(crate) fn judge_gates(&mut self, now: f64, out: &mut Output) -> Vec<bool> {
        let n = self.robots.len();
        let mut held: Vec<Option<usize>> = vec![None; n];
        let ahead = self.cfg.latency.max(self.cfg.lease) + self.cfg.stop_time;
        let version = self.plan_version;
        let progress = |s: &RobotState| {
            s.last.filter(|(_, p)| p.plan_version == version).map(|(_, p)| p.progress)
        };
        for g in 0..self.gates.len() {
            let Gate { robot, at, other, until } = self.gates[g];
            if self.gate_done[g] || robot >= n || other >= n || held[robot].is_some() {
                continue;
            }
            if progress(&self.robots[other]).is_some_and(|p| p >= until - 1e-9) {
                self.gate_done[g] = true;
                continue;
            }
            let Some(mine) = progress(&self.robots[robot]) else { continue };
            if self.robots[robot].gated != Some(g) && mine > at + ahead + 1e-6 {
                self.gate_done[g] = true;
                continue;
            }
            if mine >= at {
                held[robot] = Some(g);
            }
        }
        let rem = |r: usize| self.robots[r].last.map_or(0.0, |(_, p)| p.remaining);
        for release in super::waits::gate_cycles(&held, |g| self.gates[g].other, rem) {
            if let Some(g) = held[release].take() {
                self.gate_done[g] = true;
            }
        }
        for (r, &h) in held.iter().enumerate() {
            let was = self.robots[r].gated;
            if was == h {
                continue;
            }
            if was.is_some() {
                out.events.push(CellEvent::WaitEnd { robot: r, t: now });
            }
            if let Some(g) = h {
                let other = self.gates[g].other;
                let rem = |r: usize| self.robots[r].last.map_or(0.0, |(_, p)| p.remaining);
                self.waits += 1;
                out.events.push(CellEvent::WaitStart {
                    robot: r,
                    for_robot: other,
                    clearance: self.now.robot_clearance,
                    reason: WaitReason::Planned,
                    remaining: (rem(r), rem(other)),
                    t: now,
                });
            }
            self.robots[r].gated = h;
        }
        held.iter().map(Option::is_some).collect()
    }

    /// Silence judged on our clock: a robot silent past the loss timeout is lost. Silence is
    /// counted from the later of its last pose and the end of the core's own last gap (a
    /// step more than a deadline after the one before: the coordinator was descheduled or
    /// frozen, and the poses sent meanwhile are still queued, not missing).
    pub(crate) fn judge_silence(&mut self, now: f64, out: &mut Output) {
        if self.last_step.is_some_and(|t| now - t > self.cfg.deadline) {
            self.resumed_at = now;
        }
        self.last_step = Some(self.last_step.map_or(now, |t| t.max(now)));
        for r in 0..self.robots.len() {
            let s = &self.robots[r];
            // An untrusted robot (its poses refused as impossible or off our clock) is no
            // scheduling delay: lost one deadline after its last accepted pose.
            let limit = if s.untrusted { self.cfg.deadline } else { self.cfg.loss_timeout };
            if s.session.is_some()
                && !s.lost
                && s.last.is_some_and(|(t, _)| now - t.max(self.resumed_at) > limit)
            {
                self.robots[r].lost = true;
                self.losses += 1;
                out.events.push(CellEvent::AgentLost { robot: r, t: now });
            }
        }
    }

    /// Decides every robot's lease; `trigger` is the robot whose pose this step judged: its
    /// lease is always sent (a `Go` is tied to that pose), another robot's only when it
    /// changed, so that the lease traffic is one lease per pose, plus the changes.
    pub(crate) fn decide(
        &mut self,
        cell: &Cell,
        now: f64,
        trigger: Option<usize>,
        out: &mut Output,
    ) {
        let n = self.robots.len();
        let mut allowed: Vec<bool> = (0..n)
            .map(|r| {
                self.fresh(r, now)
                    && !self.robots[r].stopped
                    && !self.robots[r].frozen
                    && !self.robots[r].retired
                    && !self.paused
                    && self.on_plan(r)
            })
            .collect();
        let gated = self.judge_gates(now, out);
        for (r, g) in gated.iter().enumerate() {
            if *g {
                allowed[r] = false;
            }
        }
        // Who is held for whom: the gates in force, then each conflict's wait (kept free of
        // cycles, see `waits`).
        let mut graph = super::waits::WaitGraph::new(n);
        for r in 0..n {
            if let Some(g) = self.robots[r].gated {
                graph.add(r, self.gates[g].other);
            }
        }
        let mut speed = vec![1.0f64; n];
        let mut now_c =
            Now { robot_clearance: f64::INFINITY, gun_clearance: f64::INFINITY, margin: f64::NAN };
        for a in 0..n {
            for b in a + 1..n {
                let (Some((_, pa)), Some((_, pb))) = (self.robots[a].last, self.robots[b].last)
                else {
                    // A robot not heard from yet stands somewhere unknown: whoever could meet
                    // it holds (S6 found the cell moving r2 before r1 had ever reported).
                    if self.robots[a].last.is_none() {
                        allowed[b] = false;
                    }
                    if self.robots[b].last.is_none() {
                        allowed[a] = false;
                    }
                    continue;
                };
                if self.posed[a].caps.is_empty() || self.posed[b].caps.is_empty() {
                    continue;
                }
                // Keyed by the angles the capsules were computed from.
                let (qa, qb) = (self.posed_q[a], self.posed_q[b]);
                let c = match self.pair_memo[a * n + b] {
                    Some((ma, mb, c)) if Some(ma) == qa && Some(mb) == qb => c,
                    _ => {
                        let c = robot_robot(
                            &cell.robots[a],
                            &self.posed[a],
                            &cell.robots[b],
                            &self.posed[b],
                        );
                        if let (Some(qa), Some(qb)) = (qa, qb) {
                            self.pair_memo[a * n + b] = Some((qa, qb, c));
                        }
                        c
                    }
                };
                let d = c.robot.distance;
                let (frozen_a, frozen_b) = (self.robots[a].frozen, self.robots[b].frozen);
                if frozen_a && frozen_b {
                    continue;
                }
                if frozen_a || frozen_b {
                    // Out of the cell, frozen where last seen: the other keeps the margin for
                    // the speed the frozen robot had (how far it could have gone before it
                    // stood) and its own, plus the hysteresis; measured and judged as any pair.
                    let other = if frozen_a { b } else { a };
                    let margin = self.cfg.margin(self.robots[a].speed, self.robots[b].speed);
                    if self.fresh(other, now) {
                        self.min_robot_clearance = self.min_robot_clearance.min(d);
                        self.min_gun_clearance = self.min_gun_clearance.min(c.gun.distance);
                        self.judge((a, Some(b)), d, self.cfg.d_safe, now, out);
                        if d < now_c.robot_clearance {
                            now_c =
                                Now { robot_clearance: d, gun_clearance: c.gun.distance, margin };
                        }
                    }
                    // Standing within it, a robot may still go where its path keeps clear.
                    let frozen = if frozen_a { a } else { b };
                    if d < margin + self.cfg.hysteresis && !self.path_clear(cell, other, frozen) {
                        allowed[other] = false;
                    }
                    continue;
                }
                if !self.fresh(a, now) || !self.fresh(b, now) {
                    // A lost or untrusted robot's position is unknown: whoever could meet it
                    // holds. A robot only late (silent past the deadline, not yet lost) obeys
                    // its last lease: it stands within one lease and the stopping time of its
                    // last pose, the reach the margin counts, so the other goes on while it is
                    // clear of that pose by the margin and the hysteresis (its decisions were
                    // judged when the poses came).
                    let (other, stale) = if self.fresh(a, now) { (a, b) } else { (b, a) };
                    let clear = self.late(stale, now)
                        && self.fresh(other, now)
                        && d >= self.cfg.margin(self.robots[a].speed, self.robots[b].speed)
                            + self.cfg.hysteresis;
                    if !clear {
                        allowed[other] = false;
                    }
                    continue;
                }
                self.min_robot_clearance = self.min_robot_clearance.min(c.robot.distance);
                self.min_gun_clearance = self.min_gun_clearance.min(c.gun.distance);
                self.judge((a, Some(b)), d, self.cfg.d_safe, now, out);
                if d < now_c.robot_clearance {
                    now_c = Now {
                        robot_clearance: d,
                        gun_clearance: c.gun.distance,
                        margin: self.cfg.margin(self.robots[a].speed, self.robots[b].speed),
                    };
                }
                let margin = self.cfg.margin(self.robots[a].speed, self.robots[b].speed);
                let waiting =
                    self.robots[a].waiting_for == Some(b) || self.robots[b].waiting_for == Some(a);
                let threshold = if waiting { margin + self.cfg.hysteresis } else { margin };
                if d < threshold {
                    // Who yields: keep the current waiter; else the one whose own last move
                    // closed the gap (holding the other would not help); else, the paper's
                    // rule, the one with less remaining work.
                    let closing = |me: usize, other: usize| -> bool {
                        if self.prev_posed[me].caps.is_empty()
                            || self.prev_posed[other].caps.is_empty()
                        {
                            return false;
                        }
                        let before = robot_robot(
                            &cell.robots[me],
                            &self.prev_posed[me],
                            &cell.robots[other],
                            &self.prev_posed[other],
                        )
                        .robot
                        .distance;
                        let mine = robot_robot(
                            &cell.robots[me],
                            &self.posed[me],
                            &cell.robots[other],
                            &self.prev_posed[other],
                        )
                        .robot
                        .distance;
                        mine < before - 1e-6
                    };
                    if gated[a] || gated[b] {
                        // The plan's order holds here: the gated robot is the waiter (counted
                        // as its gate's wait); the other goes on as fast as is still safe.
                        let (waiter, mover) = if gated[a] { (a, b) } else { (b, a) };
                        match self.ssm_fraction(d, waiter, mover) {
                            Some(f) => speed[mover] = speed[mover].min(f),
                            None if n > 2 && self.path_clear(cell, mover, waiter) => {}
                            None => allowed[mover] = false,
                        }
                        // With two robots, a mover that cannot pass the gated robot (the run
                        // left the plan's timing so far that the waiter stands in its way)
                        // releases the gate after the stall timeout: the reactive rules take
                        // over, no endless wait. With three and more the gates are the plan's
                        // one order through every zone (a mover may also stand for a third
                        // robot, a lost one among them): a gate opens only when its robot
                        // has passed, or the plan is replaced.
                        if n <= 2
                            && self.mover_stalled(mover, now)
                            && let Some(g) = self.robots[waiter].gated
                        {
                            self.gate_done[g] = true;
                        }
                        continue;
                    }
                    let (mut waiter, mut reason) = if self.robots[a].waiting_for == Some(b) {
                        (a, WaitReason::LessRemaining)
                    } else if self.robots[b].waiting_for == Some(a) {
                        (b, WaitReason::LessRemaining)
                    } else {
                        // With three robots and more, the less-remaining rule alone: a
                        // robot leaving home between two others closes on one of them with
                        // every step, and would never leave.
                        let closing = |me: usize, other: usize| n == 2 && closing(me, other);
                        match (closing(a, b), closing(b, a)) {
                            (true, false) => (a, WaitReason::Closing),
                            (false, true) => (b, WaitReason::Closing),
                            _ if pa.remaining < pb.remaining => (a, WaitReason::LessRemaining),
                            _ => (b, WaitReason::LessRemaining),
                        }
                    };
                    let mut mover = if waiter == a { b } else { a };
                    if graph.reaches(mover, waiter) {
                        // The mover already waits, through others, for the waiter: the other
                        // way round, or no robot of the ring would move.
                        if self.robots[waiter].waiting_for == Some(mover) {
                            self.robots[waiter].waiting_for = None;
                            out.events.push(CellEvent::WaitEnd { robot: waiter, t: now });
                        }
                        std::mem::swap(&mut waiter, &mut mover);
                        reason = WaitReason::Cycle;
                    }
                    graph.add(waiter, mover);
                    let remaining_of = |r: usize| if r == a { pa.remaining } else { pb.remaining };
                    if self.robots[waiter].waiting_for.is_none() {
                        self.robots[waiter].waiting_for = Some(mover);
                        self.waits += 1;
                        out.events.push(CellEvent::WaitStart {
                            robot: waiter,
                            for_robot: mover,
                            clearance: d,
                            reason,
                            remaining: (remaining_of(waiter), remaining_of(mover)),
                            t: now,
                        });
                    }
                    let waiter_allowed = allowed[waiter];
                    allowed[waiter] = false;
                    // Speed and separation monitoring: the mover goes on only as fast as still
                    // lets it stop short of d_safe, given how far the waiter can still go.
                    match self.ssm_fraction(d, waiter, mover) {
                        Some(f) => speed[mover] = speed[mover].min(f),
                        None if n > 2 && self.path_clear(cell, mover, waiter) => {}
                        None => allowed[mover] = false,
                    }
                    // Stall detection of the mover: progress must advance, unless the mover
                    // is held for a third robot (then this pair is not what stands still).
                    let elsewhere = self.robots[mover].waiting_for.is_some_and(|w| w != waiter)
                        || self.robots[mover].gated.is_some();
                    if elsewhere {
                        self.robots[mover].stalled_since = None;
                    } else if self.mover_stalled(mover, now) {
                        // A swap must free the waiter (it waits for no third robot) and must
                        // not close a ring of waits.
                        graph.remove(waiter, mover);
                        let swappable =
                            !graph.waits_for_any(waiter) && !graph.reaches(waiter, mover);
                        if self.swaps[a * n + b] < MAX_SWAPS && swappable {
                            // Swap: the mover waits, the waiter moves.
                            graph.add(mover, waiter);
                            self.swaps[a * n + b] += 1;
                            self.robots[waiter].waiting_for = None;
                            out.events.push(CellEvent::WaitEnd { robot: waiter, t: now });
                            self.robots[mover].waiting_for = Some(waiter);
                            self.waits += 1;
                            out.events.push(CellEvent::WaitStart {
                                robot: mover,
                                for_robot: waiter,
                                clearance: d,
                                reason: WaitReason::Swap,
                                remaining: (remaining_of(mover), remaining_of(waiter)),
                                t: now,
                            });
                            allowed[waiter] = waiter_allowed;
                            if n > 2 {
                                // The robot let go moves only as fast as still lets it stop
                                // short of d_safe (with three robots and more: a swap
                                // repeated lease by lease must not walk it into the other).
                                match self.ssm_fraction(d, mover, waiter) {
                                    Some(f) => speed[waiter] = speed[waiter].min(f),
                                    None if self.path_clear(cell, waiter, mover) => {}
                                    None => allowed[waiter] = false,
                                }
                            }
                            allowed[mover] = false;
                        } else {
                            graph.add(waiter, mover);
                            for r in [a, b] {
                                self.robots[r].stopped = true;
                                allowed[r] = false;
                            }
                            if !self.deadlocked {
                                self.deadlocked = true;
                                out.events.push(CellEvent::Deadlock { t: now });
                            }
                        }
                    }
                } else {
                    for r in [a, b] {
                        let other = if r == a { b } else { a };
                        if self.robots[r].waiting_for == Some(other) {
                            self.robots[r].waiting_for = None;
                            self.robots[r].stalled_since = None;
                            out.events.push(CellEvent::WaitEnd { robot: r, t: now });
                        }
                    }
                    // The stall watches restart (with three robots and more only on
                    // progress: either robot may still stand in a conflict with a third).
                    if n == 2 {
                        self.robots[a].stalled_since = None;
                        self.robots[b].stalled_since = None;
                    }
                    self.swaps[a * n + b] = 0;
                }
            }
        }
        if now_c.robot_clearance.is_finite() {
            self.now = now_c;
        }
        for (r, ok) in allowed.iter().enumerate() {
            if self.robots[r].session.is_none() {
                continue;
            }
            let s = &self.robots[r];
            let lease = if s.stopped || s.lost || s.frozen || s.retired {
                Lease::Stop
            } else if *ok && let Some((_, p)) = self.robots[r].last {
                let f = speed[r].clamp(MIN_SPEED, 1.0);
                self.robots[r].last_go = Some((p.t, f));
                let lease = self.cfg.lease;
                let s = &mut self.robots[r];
                if !s.fast_go.is_some_and(|(b, g)| b + lease > p.t && g >= f) {
                    s.fast_go = Some((p.t, f));
                }
                Lease::Go { duration: self.cfg.lease, basis: p.t, speed: f }
            } else {
                Lease::Hold
            };
            if trigger == Some(r) || self.robots[r].last_lease != Some(lease) {
                out.leases.push((r, lease));
            }
            self.robots[r].last_lease = Some(lease);
        }
    }
}
