//! The core's tunables and constants.

use weldcell_model::Cell;

/// Role swaps allowed in one conflict before both robots are stopped as deadlocked.
pub const MAX_SWAPS: u32 = 6;

/// The smallest speed fraction worth a `Go`; below it the mover is held (and the stall rule
/// decides who moves next).
pub const MIN_SPEED: f64 = 0.05;

/// Time constant (s) of the peak-hold speed estimate.
pub const SPEED_MEMORY: f64 = 1.0;

/// Tunables of the safety core (seconds in cell time, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Robot-to-robot (and gun-to-gun) safe distance.
    pub d_safe: f64,
    /// Gun-to-workpiece clearance during air moves.
    pub d_ws: f64,
    /// Lease length granted with each `Go`.
    pub lease: f64,
    /// A pose older than this (our clock) makes its robot stale: it gets no `Go`, and another
    /// robot goes on only while it is clear of the stale robot's last pose by the margin plus
    /// the hysteresis (the margin counts the stale robot's reach: one lease past that pose,
    /// then the stopping time).
    pub deadline: f64,
    /// A robot silent for longer than this (our clock, not counting time in which the core
    /// itself was not stepped) is lost: `agent_lost`, a `Stop`, and whoever could meet it
    /// holds until fresh poses bring it back. It only decides when the loss is reported and
    /// the others hold unconditionally; the silent robot itself stops when its lease runs out,
    /// however long this is. An untrusted robot (impossible motion, a clock off ours) is lost
    /// one deadline after its last accepted pose.
    pub loss_timeout: f64,
    /// Detection + communication + decision latency assumed in the margin.
    pub latency: f64,
    /// Stopping time from full speed, in the margin.
    pub stop_time: f64,
    /// Position uncertainty per robot, in the margin.
    pub uncertainty: f64,
    /// Extra clearance over the margin before a held robot resumes.
    pub hysteresis: f64,
    /// How long the moving robot may make no progress while the other waits before the roles
    /// swap.
    pub stall_timeout: f64,
    /// Whether each robot's clearance to the workpiece is judged (`d_ws` in air moves). The
    /// runtime always judges it. The planner's simulation of a plan does not: the rule raises
    /// violation events and never changes a lease, and a hold only re-times a path, never
    /// moves it — the clearance of every path to the part is the cost model's check, done once.
    pub judge_workpiece: bool,
}

impl Config {
    /// Defaults for a cell: its d_safe and d_ws, 30 ms leases, a 30 ms deadline, a 100 ms
    /// loss timeout, 5 ms latency, 50 ms stopping time, 2 mm uncertainty, 20 mm hysteresis,
    /// 1 s stall timeout.
    pub fn for_cell(cell: &Cell) -> Config {
        Config {
            d_safe: cell.process.d_safe,
            d_ws: cell.process.d_ws,
            lease: 0.03,
            deadline: 0.03,
            loss_timeout: 0.1,
            latency: 0.005,
            stop_time: crate::timeline::HOLD_STOP_TIME,
            uncertainty: 0.002,
            hysteresis: 0.02,
            stall_timeout: 1.0,
            judge_workpiece: true,
        }
    }

    /// This configuration for a run at `time_scale` (cell seconds per wall second). The
    /// scheduling delays a loaded machine imposes are wall time, so at a time scale `s` they
    /// are `s` times longer in cell time: the lease, the deadline, the loss timeout and the
    /// latency term get floors of [`LEASE_FLOOR_WALL`], [`DEADLINE_FLOOR_WALL`],
    /// [`LOSS_FLOOR_WALL`] and [`LATENCY_FLOOR_WALL`] of wall time. Each floor trades
    /// availability for reaction time: a longer lease and latency widen the margin (more holds,
    /// never less safety), a longer deadline and loss timeout report a dead robot later (it
    /// stops within its lease all the same). At time scale 1 the floors change nothing.
    pub fn at_time_scale(mut self, time_scale: f64) -> Config {
        let s = time_scale.max(1.0);
        self.lease = self.lease.max(LEASE_FLOOR_WALL * s);
        self.deadline = self.deadline.max(DEADLINE_FLOOR_WALL * s);
        self.loss_timeout = self.loss_timeout.max(LOSS_FLOOR_WALL * s).max(self.deadline);
        self.latency = self.latency.max(LATENCY_FLOOR_WALL * s);
        self
    }

    /// The hold margin for two robots moving at `va` and `vb` (m/s): d_safe plus the distance
    /// both can cover before they stand still — the reaction time, which is at most one lease
    /// (a robot that hears nothing more stops when its lease runs out, so however late the
    /// next decision, it moves at most one lease beyond the last one), plus the stopping time
    /// — plus both robots' position uncertainty.
    pub fn margin(&self, va: f64, vb: f64) -> f64 {
        self.d_safe
            + (va + vb) * (self.latency.max(self.lease) + self.stop_time)
            + 2.0 * self.uncertainty
    }
}

/// Wall-time floor of the lease (s): 3.75 pose periods of an agent at its default 500 Hz, so
/// that a `Go` outlasts the pose period, the round trip and a few milliseconds of scheduling
/// delay at any time scale (a lease shorter than the pose period never lets a robot move).
pub const LEASE_FLOOR_WALL: f64 = 0.0075;
/// Wall-time floor of the deadline (s).
pub const DEADLINE_FLOOR_WALL: f64 = 0.01;
/// Wall-time floor of the loss timeout (s): a process on a machine loaded to twice its cores
/// is descheduled for tens of milliseconds, not a tenth of a second (`weldcell bench load`).
pub const LOSS_FLOOR_WALL: f64 = 0.1;
/// Wall-time floor of the latency term of the margin (s).
pub const LATENCY_FLOOR_WALL: f64 = 0.002;

/// Relative clock-rate error tolerated between an agent's pose times and our clock: the
/// least offset (our time − the agent's) per window of at least [`CLOCK_WINDOW`] (or 50
/// deadlines, if longer) may drift by at most this share of the window from one window to the
/// next. A skewed clock drifts steadily; a jump shows as one window's step.
pub const CLOCK_TOLERANCE: f64 = 0.25;
/// Shortest window of the clock-rate check (s).
pub const CLOCK_WINDOW: f64 = 2.0;
/// Joint speed over its limit tolerated between poses (numerical slack of the timeline).
pub const SPEED_TOLERANCE: f64 = 1.2;
