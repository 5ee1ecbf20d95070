//! What can go wrong in the coordinator and in the operator's client.
//!
//! Each message is whole in its `Display`: a cause's text (the OS's, iceoryx2's, Zenoh's, the
//! log parser's) is part of it, and not repeated as a `source()`, so that `{e:#}` and `{e}`
//! print every part once.

use std::path::PathBuf;

use weldcell_transport::{IceError, ZenohError};

/// An error of the coordinator ([`crate::run::run`], [`crate::recover`]); each names what
/// failed and where.
#[derive(Debug, thiserror::Error)]
pub enum CoordinatorError {
    /// The plan cannot be run (a plan timed by the paper's model).
    #[error(transparent)]
    PlanFile(#[from] weldcell_proto::PlanError),
    /// The plan does not fit the cell (a robot of the plan is not in it).
    #[error(transparent)]
    Plan(#[from] weldcell_safety::PlanCheckError),
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ice(#[from] IceError),
    /// A Zenoh failure.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The Zenoh settings (endpoints, TLS material) are not usable.
    #[error("{0}")]
    Config(String),
    /// The thread that turns Zenoh arrivals into iceoryx2 wake-ups could not be started.
    #[error("zenoh waker: {0}")]
    WakerSpawn(std::io::Error),
    /// The waker thread could not make its iceoryx2 notifier.
    #[error("zenoh waker: {0}")]
    Waker(IceError),
    /// The waker thread ended before it was ready.
    #[error("zenoh waker: thread ended")]
    WakerEnded,
    /// The event log could not be opened or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's report.
        error: std::io::Error,
    },
    /// A line of an earlier coordinator's event log is not an event.
    #[error("{}: {error}", path.display())]
    Log {
        /// The event log.
        path: PathBuf,
        /// The line and what the parser said.
        error: weldcell_proto::event_log::LogError,
    },
    /// A robot went out and no plan of the next version came: every robot held, the cell ended.
    #[error("replan failed: {0}; every robot was held and the cell ended")]
    Replan(String),
    /// No robot made progress for the stall timeout.
    #[error("no robot made progress for {seconds:.1} s ({state})")]
    Stalled {
        /// The stall timeout (s, wall).
        seconds: f64,
        /// The cell as the coordinator saw it: welds, each robot's lease and motion, the
        /// rejected poses and the clearances.
        state: String,
    },
}

/// An error of the operator's client ([`crate::operator::send`]).
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ice(#[from] IceError),
    /// A Zenoh failure.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The Zenoh settings (endpoints, TLS material) are not usable.
    #[error("{0}")]
    Config(String),
    /// No coordinator applied the command in time.
    #[error(
        "no coordinator of cell '{cell}' applied `{command}` within {seconds:.1} s (is the cell running {at}?)"
    )]
    NotApplied {
        /// The cell.
        cell: String,
        /// The command's name.
        command: &'static str,
        /// How long the client waited (s).
        seconds: f64,
        /// Where it looked: `under iceoryx2 prefix '…'` or `at ENDPOINTS`.
        at: String,
    },
}

impl CoordinatorError {
    /// A failure to write or flush the event log at `path`.
    pub(crate) fn log_io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |error| Self::Io { path: path.to_path_buf(), error }
    }
}
