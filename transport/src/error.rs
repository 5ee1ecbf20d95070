//! The transports' own failures, wrapped once so that every role's error enum carries them as
//! they are: `Send + Sync`, naming the operation, keeping the library's report.

/// A Zenoh failure: which operation failed (as the message names it: `zenoh session`,
/// `zenoh put`, `zenoh get KEY`, …) and Zenoh's report of it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what}: {detail}")]
pub struct ZenohError {
    /// The operation.
    pub what: String,
    /// Zenoh's report.
    pub detail: String,
}

/// Turns any displayable Zenoh failure into a [`ZenohError`] that names the operation.
pub trait ZenohResult<T> {
    /// This result with its error as a [`ZenohError`] of operation `what`.
    fn zenoh(self, what: &str) -> Result<T, ZenohError>;
}

impl<T, E: core::fmt::Display> ZenohResult<T> for Result<T, E> {
    fn zenoh(self, what: &str) -> Result<T, ZenohError> {
        self.map_err(|e| ZenohError { what: what.to_string(), detail: e.to_string() })
    }
}
