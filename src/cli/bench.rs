//! The `weldcell bench` subcommands and their arguments.

use std::path::PathBuf;

use clap::Subcommand;

#[derive(Subcommand)]
pub enum Bench {
    /// The runtime's pose → lease latency over iceoryx2 and Zenoh beside each transport's
    /// ping-pong floor, the safety core's time per decision, the coordinator's CPU share.
    Runtime {
        /// Seconds of each floor measurement (20 s: about as many round trips as one agent of
        /// the cell makes).
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        /// Pose rate (Hz) of the floor measurements (the cell's agents use their default).
        #[arg(long, default_value_t = 500.0)]
        rate: f64,
    },
    /// The safety core's time per decision, replaying a plan's poses in one process (run
    /// `weldcell plan` first), and the parts of a decision.
    Core {
        /// The plan file.
        #[arg(default_value = "plan.json")]
        plan: PathBuf,
        /// A cell.toml (default: the embedded cell).
        #[arg(long)]
        cell: Option<PathBuf>,
        /// Pose rate per robot (Hz), as the agents' default.
        #[arg(long, default_value_t = 500.0)]
        rate: f64,
        /// Batches of the parts' timing (the median is reported).
        #[arg(long, default_value_t = 5)]
        rounds: usize,
        /// Also replay with this many KiB written between two decisions (0: off), as the
        /// cell's other processes evict the core's data between its poses.
        #[arg(long, default_value_t = 4096)]
        evict_kib: usize,
        /// Also replay with the thread asleep this many µs between two decisions, once per
        /// value (comma-separated; none by default): the coordinator blocks between its
        /// poses, and on a shared machine the time that passes cools the caches, so this
        /// reproduces the running cell's step in one process.
        #[arg(long, value_delimiter = ',')]
        idle_us: Vec<u64>,
    },
    /// Cost of the clearance queries on the coordinator's hot path.
    Clearance {
        /// A cell.toml (default: the embedded cell).
        cell: Option<PathBuf>,
        /// Random configurations per measurement.
        #[arg(long, default_value_t = 2000)]
        samples: usize,
        /// Repeated measurements (the median is reported).
        #[arg(long, default_value_t = 11)]
        rounds: usize,
    },
    /// The paper's algorithm comparison (Fig. 6) on TSPLIB instances, and two salesmen; with
    /// --salesmen, the min-max multiple TSP on mTSPLib.
    Planner {
        /// Independent runs per algorithm and instance (default: 30; with --salesmen, 10).
        #[arg(long)]
        runs: Option<usize>,
        /// Population size.
        #[arg(long, default_value_t = 100)]
        pop: usize,
        /// Iterations per run.
        #[arg(long, default_value_t = 500)]
        iters: usize,
        /// Seed of the first run (run r uses seed + r).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Local search: on, off (the paper) or both.
        #[arg(long, default_value = "both")]
        local_search: weldcell_planner::tsp::bench::LsMode,
        /// Directory for the SVG convergence plots.
        #[arg(long, default_value = "target/bench-planner")]
        out: PathBuf,
        /// Worker threads (each run's time is its own thread's CPU time).
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// The min-max multiple TSP instead (comma-separated numbers of salesmen, 1..=16): the
        /// hybrid genetic search against mTSPLib's best known values (--pop, --iters,
        /// --local-search and --out are not used).
        #[arg(long, value_delimiter = ',')]
        salesmen: Vec<usize>,
        /// TSPLIB files (default: eil51, berlin52, eil76 in ../shared/benchmarks/tsplib/).
        files: Vec<PathBuf>,
    },
    /// How planning grows with the cell: synthetic cells of the default workpiece family
    /// planned cold, one child process each (load, cost model, sequencing, peak memory).
    PlanScaling {
        /// Joint counts (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [30, 60, 120, 240])]
        sizes: Vec<usize>,
        /// Cost models to run (comma-separated): `lazy`, `exhaustive`.
        #[arg(long, value_delimiter = ',', default_values_t = ["lazy".to_string()])]
        cost_model: Vec<String>,
        /// Seed of the synthetic cells' joint order.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Give up on a size (and the larger ones) after this many seconds.
        #[arg(long, default_value_t = 900.0)]
        timeout: f64,
        /// Scratch directory for the cells, their caches and plans.
        #[arg(long, default_value = "target/bench-plan-scaling")]
        dir: PathBuf,
    },
    /// The runtime under CPU load: the default cell run beside busy-loop processes, at each
    /// time scale and hog count; robots judged lost, the longest pose gap beside the loss
    /// timeout, the cell time against the plan.
    Load {
        /// Time scales (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [1.0, 4.0, 20.0])]
        time_scale: Vec<f64>,
        /// CPU hogs beside the cell (comma-separated counts; 4 is twice this machine's cores).
        #[arg(long, value_delimiter = ',', default_values_t = [0, 2, 4])]
        hogs: Vec<usize>,
        /// Runs per row.
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
    /// How long the cell stands when a robot is lost: its agent SIGKILLed at each fraction of
    /// its planned work, the coordinator replanning (`--on-loss replan`); detection, replan
    /// (of which the planner), hand-over and the time to the first survivor moving again.
    Replan {
        /// A cell.toml (default: the embedded cell); its first robot is the one lost.
        cell: Option<PathBuf>,
        /// Fractions of the first robot's planned work at which it is lost (comma-separated).
        #[arg(long, value_delimiter = ',', default_values_t = [0.25, 0.5, 0.75])]
        at: Vec<f64>,
        /// Runs per row.
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Scratch directory for the plan, its move store and the runs.
        #[arg(long, default_value = "target/bench-replan")]
        dir: PathBuf,
    },
    /// The voxel grid's build time, and the ant colony vs A* over every blocked gun move.
    Paths {
        /// A cell.toml (default: the embedded cell).
        cell: Option<PathBuf>,
        /// Grid builds timed (the median is reported).
        #[arg(long, default_value_t = 11)]
        rounds: usize,
        /// Seed of the ant colony.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}
