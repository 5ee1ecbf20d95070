//! The weldcell coordinator.
//!
//! - [`core`]: the pure safety core `step(state, event, now) -> commands` — predictive
//!   margin, the paper's wait rule with hysteresis, stall/deadlock resolution, violations,
//!   freshness and sequence checks. The planner runs the same core to predict waits.
//! - [`run`]: the `weldcell coordinator` process around it — iceoryx2 and (with `--listen`)
//!   Zenoh in and out, the event log and recovery from it, the plan queryable.
//! - [`launch`]: `weldcell run`, the launcher; [`operator`]: `weldcell pause | resume | stop`;
//!   [`bench`](mod@bench): `weldcell bench runtime`; [`certs`]: `weldcell certs`.

pub mod bench;
pub mod certs;
pub mod core;
pub mod launch;
pub mod operator;
pub mod run;
