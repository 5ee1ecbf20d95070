//! The core's output: leases for the agents, cell events for the log and the monitors, and
//! what monitors see of each robot.

use crate::event::Motion;
use weldcell_proto::wire::OperatorCommand;

/// Why a robot yields in a conflict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WaitReason {
    /// Its own last move closed the gap (holding the other would not help).
    Closing,
    /// The paper's rule: it has less work left (ties: the second robot of the pair).
    LessRemaining,
    /// The robot it yielded to made no progress: roles swapped.
    Swap,
    /// A gate of the plan ([`Gate`](crate::Gate)): the planned order through a conflict.
    Planned,
    /// The other robot already waits, directly or through others, for this one: waiting
    /// the other way would close a ring of waits in which no robot moves.
    Cycle,
}

impl WaitReason {
    /// Its name in the event log.
    pub fn name(self) -> &'static str {
        match self {
            WaitReason::Closing => "closing",
            WaitReason::LessRemaining => "less_remaining",
            WaitReason::Swap => "swap",
            WaitReason::Planned => "planned",
            WaitReason::Cycle => "cycle",
        }
    }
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
    /// Out of the cell, frozen where last seen.
    pub frozen: bool,
    /// An operator retired it (stopped for good; the coordinator freezes it where it stands).
    pub retired: bool,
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
    /// The agent's clock runs off ours by more than [`CLOCK_TOLERANCE`](crate::CLOCK_TOLERANCE) (skewed or jumped).
    pub clock: u64,
}
