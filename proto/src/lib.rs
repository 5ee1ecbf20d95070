//! Every type that crosses a weldcell process boundary.
//!
//! The plan file ([`plan`]); the runtime's wire samples: poses, leases and operator commands
//! ([`wire`]), the coordinator's status and cell events for monitors ([`status`], the events'
//! kinds in [`event_kind`]), with the one codec they share ([`sample`]); the event log ([`event_log`]). Pure data and
//! codecs: the transports that carry them are `weldcell-transport`'s.

pub mod event_kind;
pub mod event_log;
pub mod plan;
pub mod replan;
pub mod sample;
pub mod status;
pub mod wire;

pub use plan::{PLAN_FORMAT, Plan, PlanError, RobotPlan, Task, Waypoint};
pub use sample::Sample;
