//! The safety of a weldcell cell, as pure functions: no IO, no clock, no transport.
//!
//! - [`Core`]: the coordinator's safety core, `step(state, event, now) -> commands` — its
//!   [`Config`], the margin and wait rules, gates, violations and deadlock resolution; the
//!   planner runs the very same core to predict waits.
//! - [`timeline`]: the motion timeline every role shares — step and approach times, the
//!   planned ramp, a robot's plan as a function of planned work time, its speed bound.
//! - [`gates`]: the planned waits of a plan's coordination diagram, as the core applies them.
//! - [`plan_check`]: the check every role makes before a robot moves on a plan.
//!
//! # The core
//!
//! [`Core::step`] takes one [`Event`] and the coordinator's own clock reading `now` (seconds,
//! cell time) and returns the [`Output`]: leases and events to send. It does no IO, reads no clock and never
//! sleeps, so it can be tested exhaustively, and the planner runs the very same rules to predict
//! waits.
//!
//! # Rules
//! - **Default deny.** A robot gets `Go` only while it is joined, its last pose is fresh (at most
//!   [`Config::deadline`] old on our clock) and in sequence, and nothing asks it to yield.
//! - **Predict, don't react** (ISO/TS 15066 separation, robot to robot): robots are held when
//!   their clearance falls under `margin = d_safe + (v_a + v_b)(T_react + T_stop) + Z_a + Z_b`,
//!   with T_react = max(latency, lease) (late decisions cannot move a robot past its lease),
//!   with v the larger of the fastest capsule-point speed seen from the last two poses (held at
//!   its peak) and the plan's bound ahead ([`Pose::v_plan`]: a held robot starts again at full
//!   speed, so what it did in the last poses is no bound); a held robot resumes only above
//!   `margin + hysteresis`.
//! - **The paper's wait rule**, made safe: of two robots under the margin, the one whose own
//!   last move closed the gap waits (holding the other would not separate them); when both or
//!   neither did, the one with less remaining work waits, as the paper says (ties: the higher
//!   robot index). The other keeps its `Go`.
//! - **Speed and separation monitoring** (ISO/TS 15066 §5.5.4): inside the margin the mover
//!   goes on at a reduced speed, the fraction `f` of its planned speed that still lets it stop
//!   short of d_safe: `f v_mover (T_react + T_stop) ≤ d − d_safe − 2Z − R_waiter`, where
//!   `R_waiter` is how far the held robot can still go under the last `Go` it got. Under
//!   [`MIN_SPEED`] the mover is held as well. Every `Go` carries its speed fraction.
//! - **Planned order first** ([`Gate`]): the plan carries the waits of its coordination
//!   diagram (the fastest monotone schedule of both robots' planned paths); a gate holds its
//!   robot once its progress reaches the gate, until the other robot's progress has passed the
//!   conflict, and the robot a gate holds is the waiter wherever the two meet. So the robots
//!   pass each conflict in the order the plan found to be fastest, and a robot never waits
//!   inside the other's path. Gates only ever hold: safety stays with the rules here. With two
//!   robots a gated waiter that blocks a stalled mover is let go after the stall timeout; with
//!   three and more the gates are the plan's one order through every zone of every pair
//!   ([`gates::check_order`]) and open only when the robot waited for has passed.
//! - **No deadlock** in what the plan did not foresee: when the robot allowed to move makes no
//!   progress for [`Config::stall_timeout`] (held, or blocked) while the other waits, the roles
//!   swap; after [`MAX_SWAPS`] swaps without the robots separating, both are stopped and a
//!   `Deadlock` event is raised — never an endless wait.
//! - **Violations** are episodes: the first pose that puts two robots under `d_safe` (or a robot
//!   under `d_ws` from the workpiece during an air move) raises a `Violation` event with both
//!   robots, the distance and the time; the episode ends with `ViolationEnd` (and its smallest
//!   distance) when they are back above the limit. [`Core::violations`] counts episodes, so
//!   the log, the monitors and an offline recount from poses can agree on one number.
//! - **Leases are tied to poses**: a `Go` carries the agent-clock time of the pose it was
//!   decided on; the agent lets it run out `lease` after that pose (and after receipt, whichever
//!   is first), so a robot moves at most one lease past the pose the core judged, however late
//!   the decision arrives.
//! - **Black channel**: a pose of another session, repeated or out of order is rejected and
//!   counted, never used. A new agent session takes a robot over ([`Event::Joined`]) only when
//!   the robot has none yet or its session has fallen silent past the deadline, and never a
//!   session the robot had before: a replay of an earlier run's poses, or a second sender, does
//!   not displace a live agent.

pub mod config;
pub mod event;
pub mod gates;
pub mod output;
pub mod plan_check;
mod state;
pub mod timeline;

pub use config::*;
pub use event::{Event, Motion, Pose};
pub use gates::Gate;
pub use output::*;
pub use plan_check::{MAX_PLAN_STEP, PlanCheckError, check_plan};
pub use state::Core;
pub use timeline::{SpeedBound, Timeline};
pub use weldcell_proto::wire::OperatorCommand;
