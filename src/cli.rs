//! The command line of `weldcell`: every subcommand, flag and default, as clap derive types.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

mod bench;
pub use bench::Bench;

/// Planner and runtime for multi-robot welding cells.
#[derive(Parser)]
#[command(name = "weldcell", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// Diagnostics on stderr from this level up: error, warn, info (default), debug, trace or
    /// off (default: `RUST_LOG`, else info). The processes `run` starts inherit it.
    #[arg(long, global = true, value_name = "LEVEL")]
    pub log_level: Option<String>,
}

/// Which running cell an operator command goes to.
#[derive(clap::Args)]
pub struct OperatorTarget {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// iceoryx2 prefix of the cell (default: `wc_<cell name>_`, as `weldcell run` uses).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Go over Zenoh to the coordinator at this endpoint instead of iceoryx2.
    #[arg(long)]
    pub connect: Vec<String>,
    /// TLS material (`weldcell certs`): present the `operator` identity.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Give up after this many seconds without the coordinator's answer.
    #[arg(long, default_value_t = 5.0)]
    pub timeout: f64,
}

/// `weldcell retire`: which robot, of which running cell.
#[derive(clap::Args)]
pub struct RetireArgs {
    /// The robot's id in the cell (e.g. r1).
    pub robot: String,
    #[command(flatten)]
    pub target: OperatorTarget,
}

#[derive(Subcommand)]
pub enum Command {
    /// Load and validate a cell and print a summary (the embedded default cell without CELL).
    Check(CheckArgs),
    /// Plan the cell: the grid, the gun paths and the cost model, the split and the order of
    /// the welds (GC-PSO), the simulated run; writes the plan file (`--paths-only`: the paths
    /// and the cost model only).
    Plan(PlanArgs),
    /// Replan the rest of a run when a robot is out: the remaining welds for the robots still
    /// working, each from where it stands, the robots out frozen where last seen.
    Replan(ReplanArgs),
    /// Plan and run the whole cell as separate processes over iceoryx2.
    Run(RunArgs),
    /// The far side of `bench runtime`'s floor measurement.
    #[command(hide = true)]
    BenchEcho(BenchEchoArgs),
    /// Pause a running cell: every robot holds where it is until `weldcell resume`.
    Pause(OperatorTarget),
    /// Resume a paused cell.
    Resume(OperatorTarget),
    /// Stop a running cell: every robot stops, the cell ends, every process exits.
    Stop(OperatorTarget),
    /// Retire one robot of a running cell: it stops where it stands, out of the cell for the
    /// rest of the run, and its remaining welds are replanned onto the others (`--on-loss
    /// replan`; under `hold` they stay undone while the others go on).
    Retire(RetireArgs),
    /// Make a demo CA and per-role certificates (coordinator, one per robot's agent, monitor,
    /// operator) for Zenoh TLS into DIR, which must not exist yet.
    Certs(CertsArgs),
    /// Watch a running cell: terminal dashboard, one snapshot, Foxglove, MCAP.
    Monitor(MonitorArgs),
    /// Report on a finished run from its event log or MCAP: summary, clearance plot, Gantt chart.
    Report(ReportArgs),
    /// The coordinator role (started by `run`).
    Coordinator(CoordinatorArgs),
    /// A simulated robot agent (started by `run`).
    Agent(AgentArgs),
    /// Benchmarks that print tables.
    Bench {
        #[command(subcommand)]
        what: Bench,
    },
    /// Offline programming output from a plan: ABB RAPID modules or joint trajectories.
    Export {
        #[command(subcommand)]
        what: Export,
    },
}

/// Arguments of `weldcell check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// A cell.toml, or a directory holding one.
    pub cell: Option<PathBuf>,
}

/// Arguments of `weldcell plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// Report the grid, the blocked pairs (ant colony vs A*) and the cost model.
    #[arg(long)]
    pub paths_only: bool,
    /// With --paths-only: write every move's TCP path as OBJ polylines to this file.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Seed of GC-PSO's sequencing and of the ant colony (`--avoidance aco`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Search for blocked gun moves: `astar` (default) or the paper's `aco`.
    #[arg(long, default_value = "astar")]
    pub avoidance: Avoidance,
    /// Where to write the plan file.
    #[arg(long, default_value = "plan.json")]
    pub out: PathBuf,
    /// How moves are timed: `limits` (TCP speed, joint-speed limits, acceleration) or the
    /// paper's plain `paper` (L / v: for study and export; coordinator and agents refuse it).
    #[arg(long, default_value = "limits")]
    pub time_model: TimeModelArg,
    /// Which moves are planned before sequencing: `lazy` (each joint's nearest candidates,
    /// the rest on demand) or `exhaustive` (every pair: n² moves, the reference).
    #[arg(long, default_value = "lazy")]
    pub cost_model: CostModeArg,
    /// Start from this plan of an earlier version of the cell, after an edit of a few joints:
    /// each robot keeps its joints (by id) in their order, every other joint goes where it
    /// costs least, then local search and the safety simulation as always, but no GC-PSO.
    /// The plan cache is not used. Where no safe plan comes of it, the cell is planned in full.
    #[arg(long, value_name = "FILE")]
    pub from: Option<PathBuf>,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Move-store directory (default: $WELDCELL_CACHE, $XDG_CACHE_HOME/weldcell or ~/.cache/weldcell).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Fault injection (weldcell-rogue only): `crash` aborts the process before it writes a
    /// plan.
    #[arg(long, hide = true)]
    pub fault: Option<String>,
}

/// Arguments of `weldcell replan`.
#[derive(clap::Args)]
pub struct ReplanArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// The plan in force (`weldcell plan --out`, or an earlier replan).
    #[arg(long, value_name = "FILE")]
    pub plan: PathBuf,
    /// The replan request (JSON: each robot's standing, configuration, progress and speed).
    #[arg(long, value_name = "FILE")]
    pub request: PathBuf,
    /// Where to write the new plan.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Move-store directory (as `plan --cache`).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Seed of the ant colony the plan's moves were made with (as `plan --seed`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Search for blocked gun moves (as `plan --avoidance`).
    #[arg(long, default_value = "astar")]
    pub avoidance: Avoidance,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `weldcell run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// Run this plan file (`weldcell plan --out`) instead of planning: checked against the
    /// cell first, as every role checks a plan, and copied into the run directory.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["seed", "cache"])]
    pub plan: Option<PathBuf>,
    /// Seed of the planner's GC-PSO and ant colony (as `plan --seed`; default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The planner's cost-model cache directory (as `plan --cache`).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Cell-time speed-up (leases, deadlines and the plan run in cell time).
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Run directory for the plan, the event log and the summary.
    #[arg(long, default_value = "weldcell-run")]
    pub dir: PathBuf,
    /// iceoryx2 prefix (default: `wc_<cell name>_`, where `weldcell monitor` looks).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Run these robots' agents as remote agents over Zenoh on loopback (each under its own
    /// iceoryx2 prefix, so it cannot fall back to shared memory).
    #[arg(long)]
    pub remote: Vec<String>,
    /// The coordinator also serves Zenoh at this endpoint (e.g. tcp/127.0.0.1:7447): for
    /// `monitor --connect`, the Python client and remote agents.
    #[arg(long)]
    pub listen: Option<String>,
    /// Record the run to this MCAP file (a recorder process attached before any robot moves).
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Serve the run live to Foxglove on HOST:PORT (without a value: 127.0.0.1:8765,
    /// Foxglove's default).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = FOXGLOVE_ADDR)]
    pub foxglove: Option<String>,
    /// Fault injection (weldcell-rogue only): ROBOT=FAULT, passed to that robot's agent (or
    /// `planner=crash` to the planner) as `--fault`.
    #[arg(long, hide = true)]
    pub inject: Vec<String>,
    /// Benchmark: every agent writes its pose → lease latencies to `DIR/latency-<robot>.txt`.
    #[arg(long, hide = true)]
    pub latency_dir: Option<PathBuf>,
    /// Run the coordinator's and the agents' loops on the real-time FIFO scheduler (needs
    /// root or CAP_SYS_NICE; without, each warns and runs at normal priority).
    #[arg(long)]
    pub realtime: bool,
    /// The coordinator spins on its wake-up event instead of blocking: lower latency and
    /// warm caches for one core kept busy the whole run (not for a 2-core machine that
    /// runs anything else). Not with --realtime: a loop at real-time priority that never
    /// blocks would keep the agents off its core.
    #[arg(long, conflicts_with = "realtime")]
    pub busy_poll: bool,
    /// Zenoh over TLS with mutual authentication and access control, with the
    /// certificates `weldcell certs DIR` made (endpoints must then be quic/HOST:PORT).
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Accept pause, resume and stop from any Zenoh sender, and listen on addresses other
    /// hosts reach, without TLS. Without TLS no sender has an identity, so anyone who reaches
    /// the endpoint can then pause, resume and stop the cell. Without this flag such commands
    /// are refused (and counted), and a non-loopback --listen needs --tls.
    #[arg(long)]
    pub allow_unauthenticated_control: bool,
    /// When a robot is lost: `replan` (default: it is frozen where last seen and its
    /// remaining welds go to the robots still working) or `hold` (the robots that could meet
    /// it hold; the cell ends as a failure).
    #[arg(long, default_value = "replan")]
    pub on_loss: OnLoss,
}

/// Arguments of `weldcell bench-echo`.
#[derive(clap::Args)]
pub struct BenchEchoArgs {
    /// `ice`, `ice-spin` (spinning on the listener) or `zenoh`.
    pub transport: String,
    /// The iceoryx2 prefix, or the Zenoh endpoint to listen on.
    pub at: String,
}

/// Arguments of `weldcell certs`.
#[derive(clap::Args)]
pub struct CertsArgs {
    /// Directory to create.
    pub dir: PathBuf,
    /// The cell whose robots get agent certificates (default: the embedded cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Host names or IP addresses the coordinator is reached at (its certificate's names).
    #[arg(long = "host", default_values_t = ["localhost".to_string(), "127.0.0.1".to_string()])]
    pub hosts: Vec<String>,
}

/// Arguments of `weldcell monitor`.
#[derive(clap::Args)]
pub struct MonitorArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// iceoryx2 prefix of the cell (default: `wc_<cell name>_`, as `weldcell run` uses).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Attach over Zenoh at this endpoint instead of iceoryx2.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Print one snapshot as plain text and exit.
    #[arg(long)]
    pub once: bool,
    /// With --once: the snapshot as JSON.
    #[arg(long)]
    pub json: bool,
    /// With --once: stay attached until the first event of this kind (as named in the
    /// event log: violation, wait_start, weld_done, agent_lost, …), then print the
    /// snapshot; exit 1 if the cell ends first. For scripts that wait for a near-miss.
    #[arg(long, value_name = "EVENT", requires = "once", value_parser = parse_event_kind)]
    pub until: Option<weldcell_proto::status::EventKind>,
    /// Record to this MCAP file.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Serve Foxglove's WebSocket on HOST:PORT (without a value: 127.0.0.1:8765).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = FOXGLOVE_ADDR)]
    pub foxglove: Option<String>,
    /// No dashboard: record/serve until the cell ends.
    #[arg(long)]
    pub headless: bool,
    /// The plan file, for the planned paths in the 3-D scene.
    #[arg(long)]
    pub plan: Option<PathBuf>,
    /// TLS material (`weldcell certs`): attach over Zenoh TLS as the `monitor` role.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Give up after this many seconds without a sample.
    #[arg(long, default_value_t = 10.0)]
    pub timeout: f64,
}

/// Arguments of `weldcell report`.
#[derive(clap::Args)]
pub struct ReportArgs {
    /// events.jsonl or a .mcap recording.
    pub input: PathBuf,
    /// Directory for the SVG plots (default: next to the input).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The cell (for d_safe and the weld time; default: the embedded cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
}

/// Arguments of `weldcell coordinator`.
#[derive(clap::Args)]
pub struct CoordinatorArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// The plan file.
    #[arg(long)]
    pub plan: PathBuf,
    /// The event log (JSON lines).
    #[arg(long)]
    pub log: PathBuf,
    /// Where to write the run summary (JSON).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// iceoryx2 prefix of the cell.
    #[arg(long, default_value = "")]
    pub prefix: String,
    /// Cell-time speed-up.
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Also listen for remote agents over Zenoh at this endpoint (e.g. tcp/0.0.0.0:7447).
    #[arg(long)]
    pub listen: Vec<String>,
    /// TLS material (`weldcell certs`): TLS with mutual authentication and access control.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Accept pause, resume and stop from any Zenoh sender, and listen on addresses other
    /// hosts reach, without TLS. Without TLS no sender has an identity, so anyone who reaches
    /// the endpoint can then pause, resume and stop the cell. Without this flag such commands
    /// are refused (and counted), and a non-loopback --listen needs --tls.
    #[arg(long)]
    pub allow_unauthenticated_control: bool,
    /// Run the decision loop on the real-time FIFO scheduler (root or CAP_SYS_NICE).
    #[arg(long)]
    pub realtime: bool,
    /// Spin on the wake-up event instead of blocking (one core kept busy the whole run).
    /// Not with --realtime (a real-time loop that never blocks).
    #[arg(long, conflicts_with = "realtime")]
    pub busy_poll: bool,
    /// When a robot is lost: `hold` (the robots that could meet it hold until its agent is
    /// back) or `replan` (it is frozen where last seen and the rest of the welds are replanned
    /// onto the robots still working, by `weldcell replan` as a process of its own).
    #[arg(long, default_value = "hold")]
    pub on_loss: OnLoss,
    /// The planner's move-store directory for a replan (as `plan --cache`).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// The seed the plan's moves were made with, for a replan (as `plan --seed`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// What the coordinator does when a robot is lost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OnLoss {
    /// Hold whoever could meet the lost robot until its agent is back.
    Hold,
    /// Freeze it where last seen and replan the remaining welds onto the others.
    Replan,
}

/// Arguments of `weldcell agent`.
#[derive(clap::Args)]
pub struct AgentArgs {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    pub cell: Option<PathBuf>,
    /// Robot id.
    #[arg(long)]
    pub robot: String,
    /// The plan file (with --connect and without it: the plan is fetched from the
    /// coordinator over Zenoh and checked against the cell like a file).
    #[arg(long)]
    pub plan: Option<PathBuf>,
    /// iceoryx2 prefix of the cell.
    #[arg(long, default_value = "")]
    pub prefix: String,
    /// Cell-time speed-up.
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Pose rate (Hz, wall clock).
    #[arg(long, default_value_t = 500.0)]
    pub rate: f64,
    /// Connect to a coordinator over Zenoh at this endpoint (e.g. tcp/127.0.0.1:7447)
    /// instead of using iceoryx2; may be given more than once.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Fault injection (weldcell-rogue only): `ignore-leases` (moves on whatever the coordinator says),
    /// `report-jump` (reports an impossible pose), `claim-other-id` (sends poses as the
    /// other robot too), `crash` (aborts in an air move), `clock-skew=K` (its clock runs K
    /// times as fast), `clock-jump=S` (mid-dwell of its fourth weld its clock jumps S s).
    #[arg(long, hide = true)]
    pub fault: Option<String>,
    /// Write the true simulated trajectory to this file (one line per tick).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// TLS material (`weldcell certs`): connect over Zenoh TLS as `agent-<robot>`.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Benchmark: measure each pose's round trip to its lease, write them (ns) here.
    #[arg(long, hide = true)]
    pub latency: Option<PathBuf>,
    /// The simulated arm's physical state, rewritten every tick; an agent started with an
    /// existing file resumes from it (the arm stands where the last agent left it).
    #[arg(long, value_name = "FILE")]
    pub state: Option<PathBuf>,
    /// Run the agent's loop on the real-time FIFO scheduler (root or CAP_SYS_NICE).
    #[arg(long)]
    pub realtime: bool,
}

/// What `export` takes besides the format.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The plan file.
    pub plan: PathBuf,
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    #[arg(long)]
    pub cell: Option<PathBuf>,
    /// Directory for the files (created if missing).
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
}

/// The weld-on and weld-off routines a program calls at each weld.
#[derive(clap::Args)]
pub struct RoutineArgs {
    /// Name of the routine that switches the arc on (called with the torch on the joint).
    #[arg(long, default_value = "WELD_ON")]
    pub weld_on: String,
    /// Name of the routine that switches the arc off (called after the weld dwell).
    #[arg(long, default_value = "WELD_OFF")]
    pub weld_off: String,
}

#[derive(Subcommand)]
pub enum Export {
    /// One ABB RAPID module per robot (`<robot>.mod`).
    Rapid(ExportArgs),
    /// Each robot's program in its vendor's format (`[[robots]] vendor`, else the URDF's robot
    /// name): ABB RAPID, KUKA KRL, FANUC TP or Universal Robots URScript.
    Program {
        #[command(flatten)]
        args: ExportArgs,
        #[command(flatten)]
        routines: RoutineArgs,
        /// For FANUC robots: write J3 as q2 + q3 (see `export tp`).
        #[arg(long)]
        j23_coupled: bool,
    },
    /// One KUKA KRL program per robot (`<robot>_weld.src` and `.dat`), joint space.
    Krl {
        #[command(flatten)]
        args: ExportArgs,
        #[command(flatten)]
        routines: RoutineArgs,
    },
    /// One FANUC TP program per robot (`<ROBOT>_WELD.ls`, ASCII), joint space.
    Tp {
        #[command(flatten)]
        args: ExportArgs,
        #[command(flatten)]
        routines: RoutineArgs,
        /// Write J3 as q2 + q3: for controllers that measure J3 from the horizontal (FANUC's
        /// J2/J3 interaction); without it J3 is the URDF's serial q3.
        #[arg(long)]
        j23_coupled: bool,
    },
    /// One Universal Robots URScript program per robot (`<robot>.script`), joint space.
    Urscript {
        #[command(flatten)]
        args: ExportArgs,
        #[command(flatten)]
        routines: RoutineArgs,
    },
    /// The planned joint trajectory per robot (`<robot>.csv`), without runtime waits.
    Csv {
        #[command(flatten)]
        args: ExportArgs,
        /// Samples per second of planned time.
        #[arg(long, default_value_t = weldcell_planner::export::DEFAULT_RATE_HZ)]
        rate: f64,
    },
}

/// The gun's obstacle-avoidance search.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Avoidance {
    /// A* + shortcutting.
    Astar,
    /// The paper's ant colony + shortcutting.
    Aco,
}

impl From<Avoidance> for weldcell_planner::moves::Avoidance {
    fn from(a: Avoidance) -> Self {
        match a {
            Avoidance::Astar => weldcell_planner::moves::Avoidance::AStar,
            Avoidance::Aco => weldcell_planner::moves::Avoidance::Aco,
        }
    }
}

/// Which moves the cost model plans before sequencing.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum CostModeArg {
    /// Candidate moves first, the rest on demand.
    Lazy,
    /// Every pair of nodes.
    Exhaustive,
}

impl From<CostModeArg> for weldcell_planner::costs::CostMode {
    fn from(m: CostModeArg) -> Self {
        match m {
            CostModeArg::Lazy => weldcell_planner::costs::CostMode::Lazy,
            CostModeArg::Exhaustive => weldcell_planner::costs::CostMode::Exhaustive,
        }
    }
}

/// How the planner times moves.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum TimeModelArg {
    /// TCP speed, joint-speed limits, acceleration ramps.
    Limits,
    /// The paper's plain L / v.
    Paper,
}

impl From<TimeModelArg> for weldcell_proto::plan::TimeModel {
    fn from(t: TimeModelArg) -> Self {
        match t {
            TimeModelArg::Limits => weldcell_proto::plan::TimeModel::Limits,
            TimeModelArg::Paper => weldcell_proto::plan::TimeModel::Paper,
        }
    }
}

/// Where `--foxglove` without an address serves: Foxglove's default WebSocket port, loopback.
pub const FOXGLOVE_ADDR: &str = "127.0.0.1:8765";

/// An event kind by its event-log name (`--until`).
pub fn parse_event_kind(s: &str) -> Result<weldcell_proto::status::EventKind, String> {
    weldcell_proto::status::EventKind::from_name(s).ok_or_else(|| {
        let names: Vec<&str> =
            weldcell_proto::status::EventKind::ALL.iter().map(|k| k.name()).collect();
        format!("unknown event kind '{s}' (one of: {})", names.join(", "))
    })
}
