//! The weldcell coordinator: the runtime around the pure safety core (`weldcell-safety`).
//!
//! - [`run`]: the `weldcell coordinator` process — iceoryx2 and (with `--listen`) Zenoh in
//!   and out, the event log and recovery from it, the plan queryable, the run summary.
//! - [`operator`]: `weldcell pause | resume | stop`, the operator's client.

pub mod operator;
pub mod replan;
pub mod run;

mod adapt;
mod error;
mod event_log;
mod outbox;
pub mod summary;
mod zen_side;

pub use error::{CoordinatorError, OperatorError};
pub use event_log::{Recovered, recover};
pub use summary::RunSummary;
