//! The core's input: poses as an adapter decoded them, and the other events of a cell.

use weldcell_model::kinematics::Joints;
use weldcell_proto::wire::OperatorCommand;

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
    /// Version of the plan the agent follows: a robot on another plan than the core's is
    /// held ([`crate::Core::new_plan`]), and its progress means nothing to the core.
    pub plan_version: u32,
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
