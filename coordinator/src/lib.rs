//! The weldcell coordinator.
//!
//! Built: [`core`], the pure safety core `step(state, event, now) -> commands` — predictive
//! margin, the paper's wait rule with hysteresis, stall/deadlock resolution, violations,
//! freshness and sequence checks. The planner runs the same core to predict waits.
//!
//! Not built yet (runtime issue): the iceoryx2 and Zenoh adapters, the event log, weld
//! progress across restarts, and the `weldcell coordinator` process.

pub mod bench;
pub mod certs;
pub mod core;
pub mod launch;
pub mod operator;
pub mod run;
