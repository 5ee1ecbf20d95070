//! The coordinator's safety core: a pure function of events and time.
//!
//! [`Core::step`] takes one [`Event`] and the coordinator's own clock reading `now` (seconds,
//! cell time) and returns the [`Output`]: leases and events to send. It does no IO, reads no clock and never
//! sleeps, so it can be tested exhaustively, and the planner runs the very same rules to predict
//! waits.
//!
//! # Rules
//! - **Default deny.** A robot gets `Go` only while it is joined, its last pose is fresh (at most
//!   [`Config::deadline`] old on our clock) and in sequence, and nothing asks it to yield.
//! - **Predict, don't react** (ISO/TS 15066 separation, robot to robot): robots are held when
//!   their clearance falls under `margin = d_safe + (v_a + v_b)(T_react + T_stop) + Z_a + Z_b`,
//!   with T_react = max(latency, lease) (late decisions cannot move a robot past its lease),
//!   with v the larger of the fastest capsule-point speed seen from the last two poses (held at
//!   its peak) and the plan's bound ahead ([`Pose::v_plan`]: a held robot starts again at full
//!   speed, so what it did in the last poses is no bound); a held robot resumes only above
//!   `margin + hysteresis`.
//! - **The paper's wait rule**, made safe: of two robots under the margin, the one whose own
//!   last move closed the gap waits (holding the other would not separate them); when both or
//!   neither did, the one with less remaining work waits, as the paper says (ties: the higher
//!   robot index). The other keeps its `Go`.
//! - **Speed and separation monitoring** (ISO/TS 15066 §5.5.4): inside the margin the mover
//!   goes on at a reduced speed, the fraction `f` of its planned speed that still lets it stop
//!   short of d_safe: `f v_mover (T_react + T_stop) ≤ d − d_safe − 2Z − R_waiter`, where
//!   `R_waiter` is how far the held robot can still go under the last `Go` it got. Under
//!   [`MIN_SPEED`] the mover is held as well. Every `Go` carries its speed fraction.
//! - **Planned order first** ([`Gate`]): the plan carries the waits of its coordination
//!   diagram (the fastest monotone schedule of both robots' planned paths); a gate holds its
//!   robot once its progress reaches the gate, until the other robot's progress has passed the
//!   conflict, and the robot a gate holds is the waiter wherever the two meet. So the robots
//!   pass each conflict in the order the plan found to be fastest, and a robot never waits
//!   inside the other's path. Gates only ever hold: safety stays with the rules here.
//! - **No deadlock** in what the plan did not foresee: when the robot allowed to move makes no
//!   progress for [`Config::stall_timeout`] (held, or blocked) while the other waits, the roles
//!   swap; after [`MAX_SWAPS`] swaps without the robots separating, both are stopped and a
//!   `Deadlock` event is raised — never an endless wait.
//! - **Violations** are episodes: the first pose that puts two robots under `d_safe` (or a robot
//!   under `d_ws` from the workpiece during an air move) raises a `Violation` event with both
//!   robots, the distance and the time; the episode ends with `ViolationEnd` (and its smallest
//!   distance) when they are back above the limit. [`Core::violations`] counts episodes, so
//!   the log, the monitors and an offline recount from poses can agree on one number.
//! - **Leases are tied to poses**: a `Go` carries the agent-clock time of the pose it was
//!   decided on; the agent lets it run out `lease` after that pose (and after receipt, whichever
//!   is first), so a robot moves at most one lease past the pose the core judged, however late
//!   the decision arrives.
//! - **Black channel**: a pose of another session, repeated or out of order is rejected and
//!   counted, never used. A new agent session takes a robot over ([`Event::Joined`]) only when
//!   the robot has none yet or its session has fallen silent past the deadline, and never a
//!   session the robot had before: a replay of an earlier run's poses, or a second sender, does
//!   not displace a live agent.

use weldcell_model::Cell;
use weldcell_model::clearance::{RobotPair, WorkpieceParts, robot_robot, robot_workpiece};
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::PosedRobot;

/// Role swaps allowed in one conflict before both robots are stopped as deadlocked.
pub const MAX_SWAPS: u32 = 6;

/// The smallest speed fraction worth a `Go`; below it the mover is held (and the stall rule
/// decides who moves next).
pub const MIN_SPEED: f64 = 0.05;

/// Time constant (s) of the peak-hold speed estimate.
pub const SPEED_MEMORY: f64 = 1.0;

/// Tunables of the safety core (seconds in cell time, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Robot-to-robot (and gun-to-gun) safe distance.
    pub d_safe: f64,
    /// Gun-to-workpiece clearance during air moves.
    pub d_ws: f64,
    /// Lease length granted with each `Go`.
    pub lease: f64,
    /// A pose older than this (our clock) makes its robot stale: it gets no `Go`.
    pub deadline: f64,
    /// Detection + communication + decision latency assumed in the margin.
    pub latency: f64,
    /// Stopping time from full speed, in the margin.
    pub stop_time: f64,
    /// Position uncertainty per robot, in the margin.
    pub uncertainty: f64,
    /// Extra clearance over the margin before a held robot resumes.
    pub hysteresis: f64,
    /// How long the moving robot may make no progress while the other waits before the roles
    /// swap.
    pub stall_timeout: f64,
    /// Whether each robot's clearance to the workpiece is judged (`d_ws` in air moves). The
    /// runtime always judges it. The planner's simulation of a plan does not: the rule raises
    /// violation events and never changes a lease, and a hold only re-times a path, never
    /// moves it — the clearance of every path to the part is the cost model's check, done once.
    pub judge_workpiece: bool,
}

impl Config {
    /// Defaults for a cell: its d_safe and d_ws, 30 ms leases, a 30 ms deadline, 5 ms latency,
    /// 50 ms stopping time, 2 mm uncertainty, 20 mm hysteresis, 1 s stall timeout.
    pub fn for_cell(cell: &Cell) -> Config {
        Config {
            d_safe: cell.process.d_safe,
            d_ws: cell.process.d_ws,
            lease: 0.03,
            deadline: 0.03,
            latency: 0.005,
            stop_time: weldcell_robot_agents::HOLD_STOP_TIME,
            uncertainty: 0.002,
            hysteresis: 0.02,
            stall_timeout: 1.0,
            judge_workpiece: true,
        }
    }

    /// The hold margin for two robots moving at `va` and `vb` (m/s): d_safe plus the distance
    /// both can cover before they stand still — the reaction time, which is at most one lease
    /// (a robot that hears nothing more stops when its lease runs out, so however late the
    /// next decision, it moves at most one lease beyond the last one), plus the stopping time
    /// — plus both robots' position uncertainty.
    pub fn margin(&self, va: f64, vb: f64) -> f64 {
        self.d_safe
            + (va + vb) * (self.latency.max(self.lease) + self.stop_time)
            + 2.0 * self.uncertainty
    }
}

/// What a robot is doing, as its agent reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// Air move between approach points: every capsule must keep d_ws.
    Air,
    /// Approaching, welding or retracting: the torch tip is exempt.
    AtJoint,
    /// Not moving.
    Idle,
}

/// A pose as the core sees it (already decoded and CRC-checked by an adapter).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Session of the agent.
    pub session: u64,
    /// Sequence number, increasing by at least one per pose.
    pub seq: u64,
    /// The agent's own clock at the pose (s); speeds are estimated on it, so bursts in
    /// delivery do not look like fast motion.
    pub t: f64,
    /// Joint angles (rad).
    pub q: Joints,
    /// Remaining planned work (s), for the wait rule.
    pub remaining: f64,
    /// Progress along the plan (monotone, any unit), for stall detection.
    pub progress: f64,
    /// What the robot is doing.
    pub motion: Motion,
    /// The fastest capsule speed its plan has from here over the next moments (m/s; 0 when
    /// unknown): the margin counts the larger of this and the speed seen.
    pub v_plan: f64,
    /// Welds the agent reports done.
    pub welds: u32,
}

/// A planned wait from the coordination diagram of the plan's paths
/// (`weldcell_planner::coordination`): `robot` holds before its planned work time reaches
/// `at` until robot `other`'s reaches `until`. Gates order the robots through their
/// conflicts before the reactive rules see them, so the robots never meet where one would
/// block the other's path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    /// The waiting robot (cell index).
    pub robot: usize,
    /// Its planned work time (s) it must not pass while the gate is closed.
    pub at: f64,
    /// The robot it waits for.
    pub other: usize,
    /// The other's planned work time (s) that opens the gate.
    pub until: f64,
}

/// Why a robot yields in a conflict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitReason {
    /// Its own last move closed the gap (holding the other would not help).
    Closing,
    /// The paper's rule: it has less work left (ties: the second robot of the pair).
    LessRemaining,
    /// The robot it yielded to made no progress: roles swapped.
    Swap,
    /// A gate of the plan ([`Gate`]): the planned order through a conflict.
    Planned,
}

impl WaitReason {
    /// Its name in the event log.
    pub fn name(self) -> &'static str {
        match self {
            WaitReason::Closing => "closing",
            WaitReason::LessRemaining => "less_remaining",
            WaitReason::Swap => "swap",
            WaitReason::Planned => "planned",
        }
    }
}

/// What an operator can tell the cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorCommand {
    /// Every robot holds until resumed.
    Pause,
    /// The pause ends.
    Resume,
    /// Every robot stops; the cell ends.
    Stop,
}

impl OperatorCommand {
    /// From the wire (1 pause, 2 resume, 3 stop).
    pub fn from_wire(v: u32) -> Option<OperatorCommand> {
        match v {
            1 => Some(OperatorCommand::Pause),
            2 => Some(OperatorCommand::Resume),
            3 => Some(OperatorCommand::Stop),
            _ => None,
        }
    }
    /// The wire value.
    pub fn wire(self) -> u32 {
        match self {
            OperatorCommand::Pause => 1,
            OperatorCommand::Resume => 2,
            OperatorCommand::Stop => 3,
        }
    }
    /// Its name in the event log.
    pub fn name(self) -> &'static str {
        match self {
            OperatorCommand::Pause => "pause",
            OperatorCommand::Resume => "resume",
            OperatorCommand::Stop => "stop",
        }
    }
}

/// Input of the core.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// A pose of a new agent session arrived: it takes the robot over if the robot has no
    /// session, or its session has been silent past the deadline, and the new one is not a
    /// session the robot had before; otherwise nothing changes (the pose that follows is then
    /// rejected as of another session).
    Joined {
        /// Robot index in the cell.
        robot: usize,
        /// Its session id.
        session: u64,
    },
    /// A pose arrived.
    Pose {
        /// Robot index.
        robot: usize,
        /// The pose.
        pose: Pose,
    },
    /// The deadline tick (1 kHz in the runtime): judges silence.
    Tick,
    /// An operator command (`weldcell pause | resume | stop`).
    Operator {
        /// Which.
        command: OperatorCommand,
        /// Its sequence number (echoed in the event, so the sender sees it applied).
        seq: u64,
    },
    /// The transport says the agent is gone (liveliness, dead node).
    Lost {
        /// Robot index.
        robot: usize,
    },
}

/// What the coordinator tells an agent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lease {
    /// Move at `speed` × the planned speed for `duration` seconds past the pose at `basis`
    /// (agent's clock), and at most `duration` past receipt.
    Go {
        /// Lease length (s).
        duration: f64,
        /// The agent's clock at the pose this decision was based on (s).
        basis: f64,
        /// Fraction of the planned speed, in `[MIN_SPEED, 1]`.
        speed: f64,
    },
    /// Decelerate to a stop on the path and wait.
    Hold,
    /// Stop as fast as the limits allow.
    Stop,
    /// The cell is over: stop and end. Never decided by the core (the adapter sends it when
    /// the run ends); distinct from `Stop`, which a robot gets whenever it is lost or
    /// deadlocked and must survive.
    End,
}

/// A cell event for the log and the monitors.
#[derive(Clone, Debug, PartialEq)]
pub enum CellEvent {
    /// Two robots (or a robot and the workpiece) came closer than allowed: an episode starts.
    Violation {
        /// First robot.
        a: usize,
        /// Second robot, `None` for the workpiece.
        b: Option<usize>,
        /// The distance (m).
        distance: f64,
        /// The limit it broke (m).
        limit: f64,
        /// When (s, coordinator clock).
        t: f64,
    },
    /// A violation episode ended: the pair is back above the limit.
    ViolationEnd {
        /// First robot.
        a: usize,
        /// Second robot, `None` for the workpiece.
        b: Option<usize>,
        /// The smallest distance during the episode (m).
        min_distance: f64,
        /// When.
        t: f64,
    },
    /// A robot started waiting for another.
    WaitStart {
        /// The waiting robot.
        robot: usize,
        /// The robot it yields to.
        for_robot: usize,
        /// Clearance at that moment (m).
        clearance: f64,
        /// Why this robot yields.
        reason: WaitReason,
        /// Planned work left (s) of the waiter and of the robot it yields to.
        remaining: (f64, f64),
        /// When.
        t: f64,
    },
    /// A robot resumed.
    WaitEnd {
        /// The robot.
        robot: usize,
        /// When.
        t: f64,
    },
    /// An agent's poses stopped arriving in time, or the transport lost it.
    AgentLost {
        /// The robot.
        robot: usize,
        /// When.
        t: f64,
    },
    /// An agent joined.
    AgentJoined {
        /// The robot.
        robot: usize,
        /// When.
        t: f64,
    },
    /// Both robots stalled while yielding to each other: both stopped.
    Deadlock {
        /// When.
        t: f64,
    },
    /// A robot's poses are rejected as untrustworthy (from this moment until one passes):
    /// `reason` is `impossible_motion` or `clock`. The robot counts as silent meanwhile.
    Untrusted {
        /// The robot.
        robot: usize,
        /// Why.
        reason: &'static str,
        /// When.
        t: f64,
    },
    /// An operator command was applied.
    Operator {
        /// Which.
        command: OperatorCommand,
        /// The command's sequence number.
        seq: u64,
        /// When.
        t: f64,
    },
    /// A robot's progress went past a weld dwell it had started without the weld counted
    /// done: the weld was cut off (its agent restarted mid-dwell, or the cell ended).
    WeldInterrupted {
        /// The robot.
        robot: usize,
        /// The number of the weld (its welds done before it, plus one).
        weld: u32,
        /// When.
        t: f64,
    },
    /// A robot reported a weld done.
    WeldDone {
        /// The robot.
        robot: usize,
        /// Its welds done so far.
        welds: u32,
        /// When.
        t: f64,
    },
}

/// What the core knows of one robot now, for monitors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotView {
    /// An agent joined.
    pub joined: bool,
    /// Its poses stopped arriving.
    pub lost: bool,
    /// Stopped for good (deadlock).
    pub stopped: bool,
    /// The robot it waits for.
    pub waiting_for: Option<usize>,
    /// The last lease decided.
    pub lease: Option<Lease>,
    /// Its last reported motion.
    pub motion: Option<Motion>,
    /// Welds reported done.
    pub welds: u32,
    /// Planned work done (s).
    pub progress: f64,
    /// Planned work left (s).
    pub remaining: f64,
    /// Its clearance to the workpiece at its last air-move pose (m; infinite when unknown).
    pub workpiece_clearance: f64,
}

/// Clearances at the last decision, for monitors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Now {
    /// Smallest robot–robot clearance over all pairs (m; infinite when unknown).
    pub robot_clearance: f64,
    /// Smallest gun–gun clearance (m).
    pub gun_clearance: f64,
    /// The hold margin of that pair (m).
    pub margin: f64,
}

/// Output of one step.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Output {
    /// Leases to send, per robot: the judged pose's robot's, and any other that changed.
    pub leases: Vec<(usize, Lease)>,
    /// Events to log and publish.
    pub events: Vec<CellEvent>,
}

/// Why a pose was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Rejected {
    /// From another (or no) session.
    pub session: u64,
    /// Repeated or older sequence number.
    pub sequence: u64,
    /// A motion no robot can make: some joint faster than its speed limit between two poses
    /// on the agent's own clock (or time standing still while the robot moved).
    pub impossible: u64,
    /// The agent's clock runs off ours by more than [`CLOCK_TOLERANCE`] (skewed or jumped).
    pub clock: u64,
}

/// Relative clock-rate error tolerated between an agent's pose times and our clock: the
/// least offset (our time − the agent's) per window of at least [`CLOCK_WINDOW`] (or 50
/// deadlines, if longer) may drift by at most this share of the window from one window to the
/// next. A skewed clock drifts steadily; a jump shows as one window's step.
pub const CLOCK_TOLERANCE: f64 = 0.25;
/// Shortest window of the clock-rate check (s).
pub const CLOCK_WINDOW: f64 = 2.0;
/// Joint speed over its limit tolerated between poses (numerical slack of the timeline).
pub const SPEED_TOLERANCE: f64 = 1.2;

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
    /// Waits still open (robot, start) and the time of the ended ones (s): [`Core::wait_time`].
    open_waits: Vec<(usize, f64)>,
    waited: f64,
    /// Smallest robot–robot clearance seen (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance seen (m).
    pub min_gun_clearance: f64,
    /// Smallest gun–workpiece clearance in air moves seen (m).
    pub min_workpiece_clearance: f64,
    /// Role swaps in the current conflict (reset when the robots separate).
    swaps: u32,
    /// Open violation episodes: smallest distance so far, per robot pair `(a, Some(b))` with
    /// `a < b`, or robot and workpiece `(a, None)`.
    open: Vec<((usize, Option<usize>), f64)>,
    deadlocked: bool,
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
}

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
            open_waits: Vec::new(),
            waited: 0.0,
            min_robot_clearance: f64::INFINITY,
            min_gun_clearance: f64::INFINITY,
            min_workpiece_clearance: f64::INFINITY,
            swaps: 0,
            open: Vec::new(),
            deadlocked: false,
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

    /// [`Core::step_leases`] without the wait accounting.
    fn step_rules(&mut self, cell: &Cell, event: Event, now: f64) -> Output {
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
                *s = RobotState { session: Some(session), welds: s.welds, ..RobotState::default() };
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
                if s.lost {
                    // Fresh poses after a silence: the robot is back (the silence stopped it by
                    // lease expiry; from now on it is judged by its new poses).
                    s.lost = false;
                    s.prev = None;
                    out.events.push(CellEvent::AgentJoined { robot, t: now });
                }
                s.prev = s.last;
                s.last = Some((now, pose));
                if pose.welds > s.welds {
                    s.welds = pose.welds;
                    out.events.push(CellEvent::WeldDone { robot, welds: pose.welds, t: now });
                }
                if let Some((p0, w0, s0)) = self.last_progress[robot] {
                    const EPS: f64 = 1e-6;
                    // A restart skips the rest of the dwell (its new session resumes at the
                    // dwell's end); within one session the progress must be clearly past the
                    // end: a pose a hair short of it has simply not counted the weld yet.
                    let past = |e: f64| {
                        if s0 == pose.session {
                            pose.progress > e + EPS
                        } else {
                            pose.progress >= e - EPS
                        }
                    };
                    let cut = self.dwells[robot]
                        .iter()
                        .any(|&(a, e)| p0 > a + EPS && p0 < e - EPS && past(e));
                    if cut && pose.welds <= w0 {
                        self.interrupted += 1;
                        out.events.push(CellEvent::WeldInterrupted { robot, weld: w0 + 1, t: now });
                    }
                }
                self.last_progress[robot] = Some((pose.progress, pose.welds, pose.session));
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
                }
                out.events.push(CellEvent::Operator { command, seq, t: now });
            }
            Event::Lost { robot } => {
                if !self.robots[robot].lost {
                    self.robots[robot].lost = true;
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
    /// decide there. Should two gates still hold two robots for each other (a plan not from
    /// one schedule), the robot with more work left is released, as the paper's rule would.
    fn judge_gates(&mut self, now: f64, out: &mut Output) -> Vec<bool> {
        let n = self.robots.len();
        let mut held: Vec<Option<usize>> = vec![None; n];
        let ahead = self.cfg.latency.max(self.cfg.lease) + self.cfg.stop_time;
        let progress = |s: &RobotState| s.last.map(|(_, p)| p.progress);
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
        for a in 0..n {
            if let Some(ga) = held[a] {
                let b = self.gates[ga].other;
                if let Some(gb) = held[b]
                    && self.gates[gb].other == a
                {
                    let rem = |r: usize| self.robots[r].last.map_or(0.0, |(_, p)| p.remaining);
                    let release = if rem(a) >= rem(b) { a } else { b };
                    let g = held[release].take();
                    if let Some(g) = g {
                        self.gate_done[g] = true;
                    }
                }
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

    /// Silence judged on our clock.
    fn judge_silence(&mut self, now: f64, out: &mut Output) {
        for r in 0..self.robots.len() {
            let s = &self.robots[r];
            if s.session.is_some()
                && !s.lost
                && s.last.is_some_and(|(t, _)| now - t > self.cfg.deadline)
            {
                self.robots[r].lost = true;
                out.events.push(CellEvent::AgentLost { robot: r, t: now });
            }
        }
    }

    /// Decides every robot's lease; `trigger` is the robot whose pose this step judged: its
    /// lease is always sent (a `Go` is tied to that pose), another robot's only when it
    /// changed, so that the lease traffic is one lease per pose, plus the changes.
    fn decide(&mut self, cell: &Cell, now: f64, trigger: Option<usize>, out: &mut Output) {
        let n = self.robots.len();
        let mut allowed: Vec<bool> =
            (0..n).map(|r| self.fresh(r, now) && !self.robots[r].stopped && !self.paused).collect();
        let gated = self.judge_gates(now, out);
        for (r, g) in gated.iter().enumerate() {
            if *g {
                allowed[r] = false;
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
                // A stale or lost robot's position is unknown: whoever could meet it holds.
                if !self.fresh(a, now) || !self.fresh(b, now) {
                    let other = if self.fresh(a, now) { a } else { b };
                    allowed[other] = false;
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
                self.min_robot_clearance = self.min_robot_clearance.min(c.robot.distance);
                self.min_gun_clearance = self.min_gun_clearance.min(c.gun.distance);
                let d = c.robot.distance;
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
                            None => allowed[mover] = false,
                        }
                        // A mover that cannot pass the gated robot (the run left the plan's
                        // timing so far that the waiter stands in its way) releases the gate
                        // after the stall timeout: the reactive rules take over, no endless
                        // wait.
                        if self.mover_stalled(mover, now)
                            && let Some(g) = self.robots[waiter].gated
                        {
                            self.gate_done[g] = true;
                        }
                        continue;
                    }
                    let (waiter, reason) = if self.robots[a].waiting_for == Some(b) {
                        (a, WaitReason::LessRemaining)
                    } else if self.robots[b].waiting_for == Some(a) {
                        (b, WaitReason::LessRemaining)
                    } else {
                        match (closing(a, b), closing(b, a)) {
                            (true, false) => (a, WaitReason::Closing),
                            (false, true) => (b, WaitReason::Closing),
                            _ if pa.remaining < pb.remaining => (a, WaitReason::LessRemaining),
                            _ => (b, WaitReason::LessRemaining),
                        }
                    };
                    let remaining_of = |r: usize| if r == a { pa.remaining } else { pb.remaining };
                    let mover = if waiter == a { b } else { a };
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
                    allowed[waiter] = false;
                    // Speed and separation monitoring: the mover goes on only as fast as still
                    // lets it stop short of d_safe, given how far the waiter can still go.
                    match self.ssm_fraction(d, waiter, mover) {
                        Some(f) => speed[mover] = speed[mover].min(f),
                        None => allowed[mover] = false,
                    }
                    // Stall detection of the mover: progress must advance.
                    if self.mover_stalled(mover, now) {
                        if self.swaps < MAX_SWAPS {
                            // Swap: the mover waits, the waiter moves.
                            self.swaps += 1;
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
                            allowed[waiter] = self.fresh(waiter, now);
                            allowed[mover] = false;
                        } else {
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
                    self.robots[a].stalled_since = None;
                    self.robots[b].stalled_since = None;
                    self.swaps = 0;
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
            let lease = if self.robots[r].stopped || self.robots[r].lost {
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
