//! What can go wrong while watching a cell or reading back a run.

use std::path::PathBuf;

use weldcell_transport::ZenohError;

/// An error of the monitor, the recorder or the report; each names what failed and where.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// An iceoryx2 operation failed.
    #[error(transparent)]
    Ice(#[from] weldcell_transport::IceError),
    /// A Zenoh failure.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The Zenoh or TLS settings are not usable.
    #[error("{0}")]
    Config(String),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS's report.
        source: std::io::Error,
    },
    /// The terminal could not be drawn on or read.
    #[error("terminal: {0}")]
    Terminal(#[from] std::io::Error),
    /// A file is not what it should be (an event log, an MCAP recording).
    #[error("{}: {what}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong with it, and where in it.
        what: String,
    },
    /// A plot could not be drawn.
    #[error("plot: {0}")]
    Plot(String),
    /// The Foxglove live view or the MCAP writer failed.
    #[error("{0}")]
    Foxglove(String),
    /// The cell ended before the awaited event.
    #[error("cell '{cell}' ended without a '{kind}' event reaching the monitor")]
    EndedWithout {
        /// The cell.
        cell: String,
        /// The awaited event kind.
        kind: &'static str,
    },
    /// The cell fell silent while an event was awaited.
    #[error("nothing from cell '{cell}' for {seconds:.1} s while waiting for a '{kind}' event")]
    SilentWhileWaiting {
        /// The cell.
        cell: String,
        /// How long (s).
        seconds: f64,
        /// The awaited event kind.
        kind: &'static str,
    },
    /// No status arrived at all.
    #[error(
        "no status from cell '{cell}' for {seconds:.1} s ({from}): the cell is not running there, or its coordinator publishes nothing (stopped, frozen or overloaded)"
    )]
    NoStatus {
        /// The cell.
        cell: String,
        /// How long (s).
        seconds: f64,
        /// Where the monitor listened.
        from: String,
    },
    /// SIGINT or SIGTERM arrived.
    #[error("interrupted (SIGINT or SIGTERM) while waiting for cell '{cell}'")]
    Interrupted {
        /// The cell.
        cell: String,
    },
}

impl MonitorError {
    /// A file error of `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> MonitorError {
        let path = path.into();
        move |source| MonitorError::Io { path, source }
    }

    /// A malformed file `path`.
    pub fn malformed(path: &std::path::Path, what: impl std::fmt::Display) -> MonitorError {
        MonitorError::Malformed { path: path.to_path_buf(), what: what.to_string() }
    }
}
