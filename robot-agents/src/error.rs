//! What can go wrong in an agent.
//!
//! Each message is whole in its `Display`: a cause's text (the OS's, iceoryx2's, Zenoh's, the
//! plan reader's) is part of it, and not repeated as a `source()`, so that `{e:#}` and `{e}`
//! print every part once.

use std::path::PathBuf;

use weldcell_transport::ZenohError;

/// An error of the agent ([`crate::run()`], [`crate::fetch_plan`]); each names what failed and
/// where.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The robot is not in the cell.
    #[error("no robot '{robot}' in cell '{cell}'")]
    NoRobot {
        /// The robot id asked for.
        robot: String,
        /// The cell's name.
        cell: String,
    },
    /// The plan has nothing for the robot.
    #[error("the plan has no part for robot '{robot}'")]
    NoPart {
        /// The robot id.
        robot: String,
    },
    /// The plan cannot be run (a plan timed by the paper's model).
    #[error(transparent)]
    PlanFile(#[from] weldcell_proto::PlanError),
    /// The plan is not one the planner could have made for the cell.
    #[error(transparent)]
    Plan(#[from] weldcell_safety::PlanCheckError),
    /// The persisted arm state cannot be read, written or resumed from.
    #[error(transparent)]
    ArmState(#[from] StateError),
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ice(#[from] weldcell_transport::IceError),
    /// A Zenoh failure.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The Zenoh settings (endpoints, TLS material) are not usable.
    #[error("{0}")]
    Config(String),
    /// The coordinator answered the plan query with an error.
    #[error("{key}: the coordinator answered with an error: {detail}")]
    PlanRefused {
        /// The plan's key.
        key: String,
        /// The coordinator's answer.
        detail: String,
    },
    /// The plan the coordinator sent does not decode or is not for this cell.
    #[error("the plan from {from}: {error}")]
    FetchedPlan {
        /// The endpoints it came from.
        from: String,
        /// What is wrong with it.
        error: weldcell_proto::PlanError,
    },
    /// No coordinator answered for the plan in time.
    #[error("no coordinator of cell '{cell}' answered for its plan at {at} within {seconds:.0} s")]
    NoPlan {
        /// The cell.
        cell: String,
        /// The endpoints asked.
        at: String,
        /// How long the agent asked (s).
        seconds: f64,
    },
    /// The trace or the latency file could not be written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's report.
        error: std::io::Error,
    },
    /// Ctrl-C or SIGTERM: the robot stands.
    #[error(
        "interrupted (SIGINT or SIGTERM) at {at:.2} s of cell time, {welds} welds done: the robot stands"
    )]
    Interrupted {
        /// The agent's cell time (s).
        at: f64,
        /// Welds done.
        welds: u32,
    },
}

/// Why the arm state file ([`crate::ArmState`]) was refused or could not be kept; each names
/// the file.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// The file could not be read, opened or written.
    #[error("arm state {}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's report.
        error: std::io::Error,
    },
    /// The file holds no arm state record.
    #[error("arm state {}: {why}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong with the record.
        why: String,
    },
    /// The record does not fit the plan: the arm is not where the plan could have left it.
    #[error("arm state {}: {why}; the agent does not move the arm", path.display())]
    OffPlan {
        /// The file.
        path: PathBuf,
        /// Where the record and the plan disagree.
        why: String,
    },
}

impl AgentError {
    /// A failure to write the file at `path`.
    pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |error| Self::Io { path: path.to_path_buf(), error }
    }
}

impl StateError {
    /// A failure to read, open or write the arm state file at `path`.
    pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |error| Self::Io { path: path.to_path_buf(), error }
    }
}
