//! The simulated robot agent (`weldcell agent --robot ID`): follows its part of the plan,
//! publishes its pose over iceoryx2 at a fixed rate, and obeys its lease.
//!
//! # Motion
//! The plan's paths are joint samples checked by the planner; the agent moves through them at
//! the travel speed along the TCP path (linear in joint space between samples), approaches,
//! dwells `weld_time` on the joint, retracts, and dwells `reversal_time` before a pose change.
//! It moves only while it holds an unexpired `Go`: a `Go` runs out one lease after the pose it
//! was decided on (the lease echoes that pose's time on the agent's own clock) and at most one
//! lease after receipt, so no two clocks need to agree. Between two ticks the robot advances
//! only for the part of the interval its lease covered (a descheduled agent does not jump ahead
//! on an expired lease). On `Hold` it decelerates to a stop on its path, its speed falling
//! linearly to zero over [`HOLD_STOP_TIME`](weldcell_safety::timeline::HOLD_STOP_TIME) (the coordinator's margin budgets that stopping
//! time); on `Stop` or expiry it stops where it is (an emergency stop: the simulated arm
//! stands at once, short of where any braking would bring it). A weld once started burns to its end in place whatever the lease (the gun stands
//! still while it welds); only the end of the cell, or a restart, cuts it: interrupted,
//! reported, neither counted nor redone. Which commands it obeys is [`command_filter`]'s rule: a lease
//! for another robot or agent session, of another or an earlier coordinator session, or out
//! of sequence is refused and counted by reason.
//!
//! # Clock
//! Cell time = wall time since start × `time_scale`; leases and the plan are in cell time.
//!
//! Transport: iceoryx2 by default; Zenoh with `--connect ENDPOINT` (a remote agent), with a
//! liveliness token.
//!
//! Every planned move — air move, approach, retract — starts and ends at rest, accelerating and
//! braking at the cell's `acceleration` on its path ([`weldcell_model::motion`], the planner's
//! time model too). A Go after a stand (a Hold, an expired lease) accelerates the robot again
//! at the same rate from the speed it has; the planner's simulation does not model that rise
//! (at most half a ramp time, 25 ms by default, later per resume).

pub mod command_filter;
mod error;
mod handover;
mod link;
mod plan_fetch;
mod run;
mod state;

pub use error::{AgentError, StateError};
pub use plan_fetch::fetch_plan;
pub use run::run;
pub use state::ArmState;

/// Agent settings.
#[derive(Clone, Debug)]
pub struct AgentArgs {
    /// Robot id in the cell.
    pub robot: String,
    /// iceoryx2 prefix shared by the cell's processes.
    pub prefix: String,
    /// Cell-time speed-up.
    pub time_scale: f64,
    /// Pose rate (Hz, wall clock).
    pub rate_hz: f64,
    /// Session id (new per start).
    pub session: u64,
    /// Zenoh endpoints to connect to (e.g. `tcp/127.0.0.1:7447`); empty: iceoryx2.
    pub connect: Vec<String>,
    /// Measure each pose's round trip to its lease (wait for the lease event-driven after each
    /// pose) and write the latencies (ns, one per line) here at the end: the runtime benchmark.
    pub latency: Option<std::path::PathBuf>,
    /// TLS material (`weldcell certs`) for Zenoh; the agent presents `agent-<robot>`.
    pub tls: Option<std::path::PathBuf>,
    /// A fault to inject (tests and demos only).
    pub fault: Option<Fault>,
    /// Write the true simulated trajectory here, one line per tick (for fault-test oracles).
    pub trace: Option<std::path::PathBuf>,
    /// The simulated arm's physical state ([`ArmState`]), rewritten every tick; when the file
    /// exists at start, the agent starts from it — a restarted agent finds the arm where the
    /// killed one left it, as a real arm would stand.
    pub state: Option<std::path::PathBuf>,
}

/// Faults an agent can be told to commit, for fault-injection tests: a misbehaving robot in
/// the real process over the real transport.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// After its first `Go`, move at full speed whatever the coordinator says (a robot whose
    /// controller ignores the safety channel): the coordinator must see what follows.
    IgnoreLeases,
    /// Its clock runs this many times as fast as the true one (skew): poses carry the skewed
    /// time, leases are counted on it.
    ClockSkew(f64),
    /// After its third weld, for [`FAULT_TICKS`] ticks, it reports joint 1 a radian off its true
    /// value (an impossible jump); the robot itself does not move so.
    ReportJump,
    /// After its third weld, for [`FAULT_TICKS`] ticks, it also sends poses claiming to be the
    /// other robot, on its own service or key.
    ClaimOtherId,
    /// After its third weld, in its next air move, the process aborts (a crashed agent: no
    /// goodbye, its resources left behind, as under SIGKILL).
    Crash,
    /// In the first air move once its planned work done reaches this fraction of its part
    /// of the plan (0..1), the process aborts, as [`Fault::Crash`].
    CrashAt(f64),
    /// In the dwell of its fourth weld its clock jumps by this many seconds of cell time
    /// (forward if positive, back if negative), once: poses carry the jumped time and leases
    /// are counted on it from then on (the torch dwells on true time, as before).
    ClockJump(f64),
}

/// How many ticks the reporting faults last.
pub const FAULT_TICKS: u32 = 50;

/// What the agent did.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentReport {
    /// Welds completed.
    pub welds: u32,
    /// Poses published.
    pub poses: u64,
    /// Leases refused, by reason ([`command_filter`]).
    pub rejected: command_filter::Refusals,
    /// Cell time at the end (s).
    pub cell_time: f64,
    /// Cell time spent not moving while work was left (s).
    pub stopped_time: f64,
    /// Welds cut off mid-dwell (by a restart, or by the end of the cell): not counted in
    /// `welds`, not redone.
    pub interrupted: u32,
    /// The plan version followed at the end, and how many plans were taken over while running.
    pub plan_version: u32,
    /// Plans taken over while running (replans).
    pub plans_taken: u32,
    /// Plans offered and refused (another version than the leases name, a failed check).
    pub plans_refused: u64,
    /// Leases for an older plan than the one followed, refused.
    pub stale_leases: u64,
}
