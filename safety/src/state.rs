//! The safety core's state and its step: [`Core::step`] takes one [`Event`] and the clock
//! reading `now`, and returns the [`Output`]. The rules themselves are in `rules`.

mod rules;
mod waits;
mod welds;

use weldcell_model::Cell;
use weldcell_model::clearance::{RobotPair, WorkpieceParts, robot_robot, robot_workpiece};
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::PosedRobot;

use crate::config::*;
use crate::event::{Event, Motion, Pose};
use crate::gates::Gate;
use crate::output::*;

/// The clock-rate check's window: when it started (our clock), the previous window's least
/// offset, and this one's so far.
#[derive(Clone, Copy, Debug)]
struct ClockWindow {
    start: f64,
    prev: Option<f64>,
    min: f64,
    bad: bool,
}

#[derive(Clone, Debug, Default)]
struct RobotState {
    session: Option<u64>,
    last: Option<(f64, Pose)>,
    prev: Option<(f64, Pose)>,
    speed: f64,
    waiting_for: Option<usize>,
    lost: bool,
    stalled_since: Option<(f64, f64)>,
    stopped: bool,
    /// Basis and speed fraction of the last `Go` sent.
    last_go: Option<(f64, f64)>,
    /// The fastest `Go` that may still be in force (basis, speed fraction): a slower `Go`
    /// still in flight does not slow the robot yet.
    fast_go: Option<(f64, f64)>,
    last_lease: Option<Lease>,
    welds: u32,
    clock: Option<ClockWindow>,
    untrusted: bool,
    workpiece: Option<f64>,
    /// The gate holding this robot now (index into the core's gates).
    gated: Option<usize>,
    /// Out of the cell (lost or retired) and frozen where it was last seen: an obstacle to
    /// every other robot, never sent a `Go` again ([`Core::freeze`]).
    frozen: bool,
    /// An operator retired it: stopped for good, to be frozen where it stands.
    retired: bool,
}

/// The core's state: per robot, its session, last poses, wait and loss status; counters.
#[derive(Clone, Debug)]
pub struct Core {
    cfg: Config,
    robots: Vec<RobotState>,
    posed: Vec<PosedRobot>,
    /// Each robot's capsules at its previous pose, to tell who is closing in.
    prev_posed: Vec<PosedRobot>,
    links: Vec<nalgebra::Isometry3<f64>>,
    /// The joint angles `posed` was computed from, per robot: a robot that stands still
    /// (welding, held, waiting; two thirds of a cell's poses) reports the same angles again,
    /// and its geometry is not computed twice.
    posed_q: Vec<Option<Joints>>,
    /// Per robot, its last arm-and-gun–workpiece clearance in an air move and the angles it
    /// was computed for.
    workpiece_memo: Vec<Option<(Joints, f64)>>,
    /// Per robot pair `a * n + b` (`a < b`), its last clearances and the angles of both.
    pair_memo: Vec<Option<(Joints, Joints, RobotPair)>>,
    /// The accepted pose whose workpiece judgement is still to be made (robot, angles,
    /// motion, the time it was accepted at): see [`Core::step_leases`].
    deferred: Option<(usize, Joints, Motion, f64)>,
    /// Rejected poses, by reason.
    pub rejected: Rejected,
    /// Violations raised.
    pub violations: u64,
    /// Waits started.
    pub waits: u64,
    /// Robots declared lost (`agent_lost` events).
    pub losses: u64,
    /// The longest time between two accepted poses of one robot, on our clock (s): the
    /// silence the run came closest to the loss timeout with.
    pub longest_gap: f64,
    /// Waits still open (robot, start) and the time of the ended ones (s): [`Core::wait_time`].
    open_waits: Vec<(usize, f64)>,
    waited: f64,
    /// Smallest robot–robot clearance seen (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance seen (m).
    pub min_gun_clearance: f64,
    /// Smallest gun–workpiece clearance in air moves seen (m).
    pub min_workpiece_clearance: f64,
    /// Role swaps in the current conflict, per robot pair `a * n + b` (reset when the pair
    /// separates).
    swaps: Vec<u32>,
    /// Open violation episodes: smallest distance so far, per robot pair `(a, Some(b))` with
    /// `a < b`, or robot and workpiece `(a, None)`.
    open: Vec<((usize, Option<usize>), f64)>,
    deadlocked: bool,
    /// The latest step's time, and the end of the core's last gap between steps (see
    /// `judge_silence`).
    last_step: Option<f64>,
    resumed_at: f64,
    now: Now,
    /// Per robot, the agent sessions it had before its current one.
    left: Vec<Vec<u64>>,
    /// An operator paused the cell: every robot holds.
    paused: bool,
    /// An operator stopped the cell.
    operator_stop: bool,
    /// The plan's gates, and which are behind us (opened, or passed).
    gates: Vec<Gate>,
    gate_done: Vec<bool>,
    /// Per robot, its weld dwells in planned work time, and its last accepted progress and
    /// welds count (kept across agent sessions): a progress past a started dwell without a
    /// new weld is an interrupted weld.
    dwells: Vec<Vec<(f64, f64)>>,
    last_progress: Vec<Option<(f64, u32, u64)>>,
    /// Welds reported interrupted.
    pub interrupted: u64,
    /// Per robot, its plan's timeline, if set: with three robots and more, a robot the speed
    /// and separation rule would hold still goes where its next lease's path stays clear.
    paths: Vec<Option<crate::timeline::Timeline>>,
    /// Version of the plan in force ([`Core::new_plan`]).
    plan_version: u32,
}

/// Poses sampled along a path's next lease and stopping time ([`Core::set_path`]).
const PATH_SAMPLES: usize = 4;

impl Core {
    /// A core for `n` robots.
    pub fn new(cfg: Config, n: usize) -> Core {
        Core {
            cfg,
            robots: vec![RobotState::default(); n],
            left: vec![Vec::new(); n],
            paused: false,
            operator_stop: false,
            gates: Vec::new(),
            gate_done: Vec::new(),
            dwells: vec![Vec::new(); n],
            last_progress: vec![None; n],
            interrupted: 0,
            paths: vec![None; n],
            plan_version: 1,
            posed: vec![PosedRobot::default(); n],
            prev_posed: vec![PosedRobot::default(); n],
            links: Vec::new(),
            posed_q: vec![None; n],
            workpiece_memo: vec![None; n],
            pair_memo: vec![None; n * n],
            deferred: None,
            rejected: Rejected::default(),
            violations: 0,
            waits: 0,
            losses: 0,
            longest_gap: 0.0,
            open_waits: Vec::new(),
            waited: 0.0,
            min_robot_clearance: f64::INFINITY,
            min_gun_clearance: f64::INFINITY,
            min_workpiece_clearance: f64::INFINITY,
            swaps: vec![0; n * n],
            open: Vec::new(),
            deadlocked: false,
            last_step: None,
            resumed_at: f64::NEG_INFINITY,
            now: Now {
                robot_clearance: f64::INFINITY,
                gun_clearance: f64::INFINITY,
                margin: f64::NAN,
            },
        }
    }

    /// Sets the plan's gates ([`Gate`]); gates of robots or times the core does not know are
    /// kept and simply never close.
    pub fn set_gates(&mut self, gates: Vec<Gate>) {
        self.gate_done = vec![false; gates.len()];
        self.gates = gates;
    }

    /// Sets robot `r`'s weld dwells as intervals `[start, end)` of planned work time (s), so
    /// that the core can tell an interrupted weld ([`CellEvent::WeldInterrupted`]).
    pub fn set_weld_dwells(&mut self, r: usize, dwells: Vec<(f64, f64)>) {
        if let Some(d) = self.dwells.get_mut(r) {
            *d = dwells;
        }
    }

    /// Sets robot `r`'s plan timeline (the one its agent follows). With three robots and
    /// more, a robot that speed and separation monitoring would hold still gets its `Go` when
    /// every pose of its path over the next lease and stopping time keeps d_safe, the
    /// uncertainties and the other robot's residual reach from that robot's last pose: a
    /// robot standing close to another may still move away from it.
    pub fn set_path(&mut self, r: usize, line: crate::timeline::Timeline) {
        if let Some(p) = self.paths.get_mut(r) {
            *p = Some(line);
        }
    }

    /// A plan of version `version` is in force from now on (a replan): its gates replace the
    /// old ones, and the weld accounting starts afresh on the new timelines (set each robot's
    /// with [`Core::set_weld_dwells`] and [`Core::set_path`] next). A robot whose agent still
    /// reports an older version is held until it reports this one: no robot moves on a plan
    /// that is no longer in force. Welds done, violations and every counter carry on.
    pub fn new_plan(&mut self, version: u32, gates: Vec<Gate>) {
        self.plan_version = version;
        self.set_gates(gates);
        for (r, s) in self.robots.iter_mut().enumerate() {
            self.last_progress[r] = None;
            self.paths[r] = None;
            self.dwells[r].clear();
            s.gated = None;
            s.stalled_since = None;
        }
        self.swaps.iter_mut().for_each(|x| *x = 0);
    }

    /// Version of the plan in force.
    pub fn plan_version(&self) -> u32 {
        self.plan_version
    }

    /// Robot `r` is out of the cell from now on, frozen at `q` (its last known
    /// configuration), where its capsules were moving at up to `speed` (m/s): every other
    /// robot keeps the margin for that speed plus the hysteresis from it, as from a robot
    /// that fell silent, for the rest of the run; it gets `Stop`. A core that never heard
    /// from the robot (the planner's simulation of a replan) takes `q` as its pose at `now`.
    pub fn freeze(&mut self, cell: &Cell, r: usize, q: Joints, speed: f64, now: f64) {
        let s = &mut self.robots[r];
        s.frozen = true;
        s.lost = true;
        s.speed = s.speed.max(speed);
        if s.last.is_none() {
            s.last = Some((
                now,
                Pose {
                    session: 0,
                    seq: 0,
                    t: now,
                    q,
                    remaining: 0.0,
                    progress: 0.0,
                    motion: Motion::Idle,
                    v_plan: 0.0,
                    welds: 0,
                    plan_version: self.plan_version,
                },
            ));
        }
        if self.posed_q[r] != Some(q) {
            cell.robots[r].pose_capsules(&q, &mut self.links, &mut self.posed[r]);
            self.prev_posed[r].clone_from(&self.posed[r]);
            self.posed_q[r] = Some(q);
        }
    }

    /// Robot `r`'s last accepted pose and when it was accepted (our clock), if any.
    pub fn last_pose(&self, r: usize) -> Option<(f64, Pose)> {
        self.robots[r].last
    }

    /// The speed the core counts for robot `r` (m/s): the fastest capsule end seen, decaying.
    pub fn speed(&self, r: usize) -> f64 {
        self.robots[r].speed
    }

    /// Whether robot `r` is out of the cell ([`Core::freeze`]).
    pub fn is_frozen(&self, r: usize) -> bool {
        self.robots[r].frozen
    }

    /// Whether robot `r`'s last pose is on the plan in force.
    fn on_plan(&self, r: usize) -> bool {
        self.robots[r].last.is_some_and(|(_, p)| p.plan_version == self.plan_version)
    }

    /// Whether `mover`'s path over the next lease and stopping time stays clear of `other`
    /// as it stands (see [`Core::set_path`]).
    fn path_clear(&self, cell: &Cell, mover: usize, other: usize) -> bool {
        let (Some(line), Some((_, p))) = (self.paths[mover].as_ref(), self.robots[mover].last)
        else {
            return false;
        };
        if !self.on_plan(mover) {
            return false;
        }
        if self.posed[other].caps.is_empty() {
            return false;
        }
        let need = self.cfg.d_safe + 2.0 * self.cfg.uncertainty + self.residual(other);
        let horizon = self.cfg.latency.max(self.cfg.lease) + self.cfg.stop_time;
        let (mut links, mut posed) = (Vec::new(), PosedRobot::default());
        (0..=PATH_SAMPLES).all(|k| {
            let t = (p.progress + horizon * k as f64 / PATH_SAMPLES as f64).min(line.total());
            let (q, _) = line.at(t);
            cell.robots[mover].pose_capsules(&q, &mut links, &mut posed);
            let d =
                robot_robot(&cell.robots[mover], &posed, &cell.robots[other], &self.posed[other]);
            d.robot.distance >= need
        })
    }

    /// The plan's gates.
    pub fn gates(&self) -> &[Gate] {
        &self.gates
    }

    /// Whether an operator paused the cell (and has not resumed it).
    pub fn paused(&self) -> bool {
        self.paused
    }

    /// Whether an operator stopped the cell.
    pub fn operator_stopped(&self) -> bool {
        self.operator_stop
    }

    /// The agent session robot `r` follows.
    pub fn session(&self, r: usize) -> Option<u64> {
        self.robots[r].session
    }

    /// What the core knows of robot `r` now.
    pub fn view(&self, r: usize) -> RobotView {
        let s = &self.robots[r];
        RobotView {
            joined: s.session.is_some(),
            lost: s.lost,
            frozen: s.frozen,
            retired: s.retired,
            stopped: s.stopped,
            waiting_for: s.waiting_for,
            lease: s.last_lease,
            motion: s.last.map(|(_, p)| p.motion),
            welds: s.welds,
            progress: s.last.map_or(0.0, |(_, p)| p.progress),
            remaining: s.last.map_or(0.0, |(_, p)| p.remaining),
            workpiece_clearance: s.workpiece.unwrap_or(f64::INFINITY),
        }
    }

    /// Welds robot `r` is known to have done before this core started (recovered from the
    /// event log): no `WeldDone` is raised again for them.
    pub fn recover_welds(&mut self, r: usize, welds: u32) {
        self.robots[r].welds = self.robots[r].welds.max(welds);
    }

    /// Clearances at the last decision.
    pub fn now(&self) -> Now {
        self.now
    }

    /// The workpiece judgement of the last accepted pose, if [`Core::step_leases`] left one:
    /// the arm-and-gun clearance to the part in an air move against `d_ws` (violation events
    /// only, never a lease).
    pub fn judge_deferred(&mut self, cell: &Cell) -> Output {
        let mut out = Output::default();
        // Judged at the time the pose was accepted, however late the caller asks.
        let Some((robot, q, motion, now)) = self.deferred.take() else {
            return out;
        };
        let wd = if !self.cfg.judge_workpiece {
            f64::INFINITY
        } else if motion == Motion::Air {
            match self.workpiece_memo[robot] {
                Some((m, wd)) if m == q => wd,
                _ => {
                    // `posed` is still this pose's: only an accepted pose changes it, and a
                    // new event judges what is pending first.
                    let wd = robot_workpiece(
                        &cell.robots[robot],
                        &self.posed[robot],
                        &cell.workpiece,
                        WorkpieceParts::All,
                        self.cfg.d_ws + 0.05,
                    )
                    .map_or(f64::INFINITY, |c| c.distance);
                    self.workpiece_memo[robot] = Some((q, wd));
                    wd
                }
            }
        } else {
            // At a joint the torch touches the part by design: no air-move episode.
            f64::INFINITY
        };
        self.min_workpiece_clearance = self.min_workpiece_clearance.min(wd);
        self.robots[robot].workpiece = Some(wd);
        self.judge((robot, None), wd, self.cfg.d_ws, now, &mut out);
        out
    }

    /// Records distance `d` of pair `key` against `limit`: opens an episode (a `Violation`
    /// event) when it falls under, closes it (`ViolationEnd`) when it is back above.
    fn judge(
        &mut self,
        key: (usize, Option<usize>),
        d: f64,
        limit: f64,
        now: f64,
        out: &mut Output,
    ) {
        let k = self.open.iter().position(|(x, _)| *x == key);
        match (d < limit, k) {
            (true, None) => {
                self.violations += 1;
                self.open.push((key, d));
                out.events.push(CellEvent::Violation {
                    a: key.0,
                    b: key.1,
                    distance: d,
                    limit,
                    t: now,
                });
            }
            (true, Some(k)) => self.open[k].1 = self.open[k].1.min(d),
            (false, Some(k)) => {
                let (_, min_distance) = self.open.swap_remove(k);
                out.events.push(CellEvent::ViolationEnd {
                    a: key.0,
                    b: key.1,
                    min_distance,
                    t: now,
                });
            }
            (false, None) => {}
        }
    }

    /// Whether a violation episode of `a` with `b` (`None`: the workpiece) is open.
    pub fn in_violation(&self, a: usize, b: Option<usize>) -> bool {
        self.open.iter().any(|(k, _)| *k == (a, b))
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// Whether robot `r` is currently waiting for another.
    pub fn is_waiting(&self, r: usize) -> bool {
        self.robots[r].waiting_for.is_some()
    }

    /// How far robot `r` can still move (m) if it is held now: the rest of its last `Go`
    /// beyond its last pose, at that `Go`'s speed, plus its stopping distance.
    fn residual(&self, r: usize) -> f64 {
        let s = &self.robots[r];
        let Some((_, p)) = s.last else { return 0.0 };
        let reach = |(basis, f): (f64, f64)| {
            s.speed * f * ((basis + self.cfg.lease - p.t).max(0.0) + self.cfg.stop_time)
        };
        let last = s.last_go.map_or(0.0, reach);
        let fast = s.fast_go.filter(|(b, _)| b + self.cfg.lease > p.t).map_or(0.0, reach);
        last.max(fast)
    }

    /// Speed and separation monitoring: the fraction of its planned speed at which `mover`
    /// still stops short of d_safe at clearance `d`, given how far `waiter` can still go;
    /// `None` under [`MIN_SPEED`] (the mover is held too).
    fn ssm_fraction(&self, d: f64, waiter: usize, mover: usize) -> Option<f64> {
        let budget = d - self.cfg.d_safe - 2.0 * self.cfg.uncertainty - self.residual(waiter);
        let reach =
            self.robots[mover].speed * (self.cfg.latency.max(self.cfg.lease) + self.cfg.stop_time);
        let f = if reach > 1e-9 { budget / reach } else { f64::INFINITY };
        (f >= MIN_SPEED).then_some(f)
    }

    /// Tracks whether `mover`'s progress advances; true (and the watch restarts) once it has
    /// stood still for [`Config::stall_timeout`].
    fn mover_stalled(&mut self, mover: usize, now: f64) -> bool {
        let mp = self.robots[mover].last.map(|(_, p)| p.progress).unwrap_or(0.0);
        let s = &mut self.robots[mover];
        match s.stalled_since {
            Some((t0, p0)) if (mp - p0).abs() < 1e-9 => {
                if now - t0 > self.cfg.stall_timeout {
                    s.stalled_since = None;
                    return true;
                }
            }
            _ => s.stalled_since = Some((now, mp)),
        }
        false
    }

    /// Silent past the deadline but not lost, and trusted: see [`Config::deadline`].
    fn late(&self, r: usize, now: f64) -> bool {
        let s = &self.robots[r];
        !s.lost
            && !s.untrusted
            && s.session.is_some()
            && s.last.is_some_and(|(t, _)| now - t > self.cfg.deadline)
    }

    fn fresh(&self, r: usize, now: f64) -> bool {
        let s = &self.robots[r];
        // An untrusted robot (impossible motion, a clock off ours) is known no better than a
        // silent one: no Go for it, and whoever could meet it holds.
        !s.lost
            && !s.untrusted
            && s.session.is_some()
            && s.last.is_some_and(|(t, _)| now - t <= self.cfg.deadline)
    }

    /// Processes one event at time `now` (coordinator clock, s) and returns the commands.
    pub fn step(&mut self, cell: &Cell, event: Event, now: f64) -> Output {
        let mut out = self.step_leases(cell, event, now);
        let judged = self.judge_deferred(cell);
        out.events.extend(judged.events);
        out
    }

    /// The part of [`Core::step`] that every lease depends on — the pose's checks, the
    /// robot–robot rules, the leases — leaving the judgement of the pose's clearance to the
    /// workpiece to [`Core::judge_deferred`]. That rule raises violation events and never
    /// changes a lease (the plan's paths are proven clear of the part; see
    /// [`Config::judge_workpiece`]), so the coordinator sends the leases first and judges the
    /// workpiece after: the largest part of a decision is off the pose → lease path. A
    /// judgement still pending when the next event comes is made first.
    pub fn step_leases(&mut self, cell: &Cell, event: Event, now: f64) -> Output {
        let out = self.step_rules(cell, event, now);
        // Wait time, from the events themselves: each start to its robot's next end.
        for e in &out.events {
            match *e {
                CellEvent::WaitStart { robot, t, .. } => self.open_waits.push((robot, t)),
                CellEvent::WaitEnd { robot, t } => {
                    if let Some(i) = self.open_waits.iter().position(|(r, _)| *r == robot) {
                        self.waited += t - self.open_waits.swap_remove(i).1;
                    }
                }
                _ => {}
            }
        }
        out
    }

    /// Whether robot `r`'s geometry was last computed for angles `q`: a pose with them reuses
    /// it (a robot standing still), any other accepted pose computes it afresh.
    pub fn has_angles(&self, r: usize, q: &Joints) -> bool {
        self.posed_q[r] == Some(*q)
    }

    /// Total time robots spent waiting up to `now` (s, cell time; the waits of both robots
    /// add up, and a wait still open counts until `now`).
    pub fn wait_time(&self, now: f64) -> f64 {
        self.waited + self.open_waits.iter().map(|(_, t)| now - t).sum::<f64>()
    }
}
