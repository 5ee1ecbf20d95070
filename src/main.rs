//! `weldcell`: one binary for every role. `main` parses the arguments and dispatches to the
//! role's library; nothing else lives here.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

/// Planner and runtime for multi-robot welding cells.
#[derive(Parser)]
#[command(name = "weldcell", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which running cell an operator command goes to.
#[derive(clap::Args)]
struct OperatorTarget {
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    cell: Option<PathBuf>,
    /// iceoryx2 prefix of the cell (default: `wc_<cell name>_`, as `weldcell run` uses).
    #[arg(long)]
    prefix: Option<String>,
    /// Go over Zenoh to the coordinator at this endpoint instead of iceoryx2.
    #[arg(long)]
    connect: Vec<String>,
    /// TLS material (`weldcell certs`): present the `operator` identity.
    #[arg(long, value_name = "DIR")]
    tls: Option<PathBuf>,
    /// Give up after this many seconds without the coordinator's answer.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
}

#[derive(Subcommand)]
enum Command {
    /// Load and validate a cell and print a summary (the embedded default cell without CELL).
    Check {
        /// A cell.toml, or a directory holding one.
        cell: Option<PathBuf>,
    },
    /// Plan the cell: the grid, the gun paths and the cost model, the split and the order of
    /// the welds (GC-PSO), the simulated run; writes the plan file (`--paths-only`: the paths
    /// and the cost model only).
    Plan {
        /// A cell.toml, or a directory holding one (default: the embedded cell).
        cell: Option<PathBuf>,
        /// Report the grid, the blocked pairs (ant colony vs A*) and the cost model.
        #[arg(long)]
        paths_only: bool,
        /// With --paths-only: write every move's TCP path as OBJ polylines to this file.
        #[arg(long)]
        export: Option<PathBuf>,
        /// Seed of GC-PSO's sequencing and of the ant colony (`--avoidance aco`).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Search for blocked gun moves: `astar` (default) or the paper's `aco`.
        #[arg(long, default_value = "astar")]
        avoidance: Avoidance,
        /// Where to write the plan file.
        #[arg(long, default_value = "plan.json")]
        out: PathBuf,
        /// How moves are timed: `limits` (TCP speed, joint-speed limits, acceleration) or the
        /// paper's plain `paper` (L / v: for study and export; coordinator and agents refuse it).
        #[arg(long, default_value = "limits")]
        time_model: TimeModelArg,
        /// Print the summary as JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Cost-model cache directory (default: $WELDCELL_CACHE, $XDG_CACHE_HOME/weldcell or ~/.cache/weldcell).
        #[arg(long)]
        cache: Option<PathBuf>,
        /// Fault injection (weldcell-rogue only): `crash` aborts the process before it writes a
        /// plan.
        #[arg(long, hide = true)]
        fault: Option<String>,
    },
    /// Plan and run the whole cell as separate processes over iceoryx2.
    Run {
        /// A cell.toml, or a directory holding one (default: the embedded cell).
        cell: Option<PathBuf>,
        /// Cell-time speed-up (leases, deadlines and the plan run in cell time).
        #[arg(long, default_value_t = 1.0)]
        time_scale: f64,
        /// Run directory for the plan, the event log and the summary.
        #[arg(long, default_value = "weldcell-run")]
        dir: PathBuf,
        /// iceoryx2 prefix (default: `wc_<cell name>_`, where `weldcell monitor` looks).
        #[arg(long)]
        prefix: Option<String>,
        /// Run these robots' agents as remote agents over Zenoh on loopback (each under its own
        /// iceoryx2 prefix, so it cannot fall back to shared memory).
        #[arg(long)]
        remote: Vec<String>,
        /// The coordinator also serves Zenoh at this endpoint (e.g. tcp/127.0.0.1:7447): for
        /// `monitor --connect`, the Python client and remote agents.
        #[arg(long)]
        listen: Option<String>,
        /// Record the run to this MCAP file (a recorder process attached before any robot moves).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Serve the run live to Foxglove on HOST:PORT (without a value: 127.0.0.1:8765,
        /// Foxglove's default).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = FOXGLOVE_ADDR)]
        foxglove: Option<String>,
        /// Fault injection (weldcell-rogue only): ROBOT=FAULT, passed to that robot's agent (or
        /// `planner=crash` to the planner) as `--fault`.
        #[arg(long, hide = true)]
        inject: Vec<String>,
        /// Benchmark: every agent writes its pose → lease latencies to `DIR/latency-<robot>.txt`.
        #[arg(long, hide = true)]
        latency_dir: Option<PathBuf>,
        /// Run the coordinator's and the agents' loops on the real-time FIFO scheduler (needs
        /// root or CAP_SYS_NICE; without, each warns and runs at normal priority).
        #[arg(long)]
        realtime: bool,
        /// The coordinator spins on its wake-up event instead of blocking: lower latency and
        /// warm caches for one core kept busy the whole run (not for a 2-core machine that
        /// runs anything else). Not with --realtime: a loop at real-time priority that never
        /// blocks would keep the agents off its core.
        #[arg(long, conflicts_with = "realtime")]
        busy_poll: bool,
        /// Zenoh over TLS with mutual authentication and access control, with the
        /// certificates `weldcell certs DIR` made (endpoints must then be quic/HOST:PORT).
        #[arg(long, value_name = "DIR")]
        tls: Option<PathBuf>,
    },
    /// The far side of `bench runtime`'s floor measurement.
    #[command(hide = true)]
    BenchEcho {
        /// `ice`, `ice-spin` (spinning on the listener) or `zenoh`.
        transport: String,
        /// The iceoryx2 prefix, or the Zenoh endpoint to listen on.
        at: String,
    },
    /// Pause a running cell: every robot holds where it is until `weldcell resume`.
    Pause(OperatorTarget),
    /// Resume a paused cell.
    Resume(OperatorTarget),
    /// Stop a running cell: every robot stops, the cell ends, every process exits.
    Stop(OperatorTarget),
    /// Make a demo CA and per-role certificates (coordinator, one per robot's agent, monitor,
    /// operator) for Zenoh TLS into DIR, which must not exist yet.
    Certs {
        /// Directory to create.
        dir: PathBuf,
        /// The cell whose robots get agent certificates (default: the embedded cell).
        #[arg(long)]
        cell: Option<PathBuf>,
        /// Host names or IP addresses the coordinator is reached at (its certificate's names).
        #[arg(long = "host", default_values_t = ["localhost".to_string(), "127.0.0.1".to_string()])]
        hosts: Vec<String>,
    },
    /// Watch a running cell: terminal dashboard, one snapshot, Foxglove, MCAP.
    Monitor {
        /// A cell.toml, or a directory holding one (default: the embedded cell).
        cell: Option<PathBuf>,
        /// iceoryx2 prefix of the cell (default: `wc_<cell name>_`, as `weldcell run` uses).
        #[arg(long)]
        prefix: Option<String>,
        /// Attach over Zenoh at this endpoint instead of iceoryx2.
        #[arg(long)]
        connect: Vec<String>,
        /// Print one snapshot as plain text and exit.
        #[arg(long)]
        once: bool,
        /// With --once: the snapshot as JSON.
        #[arg(long)]
        json: bool,
        /// With --once: stay attached until the first event of this kind (as named in the
        /// event log: violation, wait_start, weld_done, agent_lost, …), then print the
        /// snapshot; exit 1 if the cell ends first. For scripts that wait for a near-miss.
        #[arg(long, value_name = "EVENT", requires = "once", value_parser = parse_event_kind)]
        until: Option<weldcell_proto::status::EventKind>,
        /// Record to this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Serve Foxglove's WebSocket on HOST:PORT (without a value: 127.0.0.1:8765).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = FOXGLOVE_ADDR)]
        foxglove: Option<String>,
        /// No dashboard: record/serve until the cell ends.
        #[arg(long)]
        headless: bool,
        /// The plan file, for the planned paths in the 3-D scene.
        #[arg(long)]
        plan: Option<PathBuf>,
        /// TLS material (`weldcell certs`): attach over Zenoh TLS as the `monitor` role.
        #[arg(long, value_name = "DIR")]
        tls: Option<PathBuf>,
        /// Give up after this many seconds without a sample.
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
    },
    /// Report on a finished run from its event log or MCAP: summary, clearance plot, Gantt chart.
    Report {
        /// events.jsonl or a .mcap recording.
        input: PathBuf,
        /// Directory for the SVG plots (default: next to the input).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The cell (for d_safe and the weld time; default: the embedded cell).
        #[arg(long)]
        cell: Option<PathBuf>,
    },
    /// The coordinator role (started by `run`).
    Coordinator {
        /// A cell.toml, or a directory holding one (default: the embedded cell).
        cell: Option<PathBuf>,
        /// The plan file.
        #[arg(long)]
        plan: PathBuf,
        /// The event log (JSON lines).
        #[arg(long)]
        log: PathBuf,
        /// Where to write the run summary (JSON).
        #[arg(long)]
        summary: Option<PathBuf>,
        /// iceoryx2 prefix of the cell.
        #[arg(long, default_value = "")]
        prefix: String,
        /// Cell-time speed-up.
        #[arg(long, default_value_t = 1.0)]
        time_scale: f64,
        /// Also listen for remote agents over Zenoh at this endpoint (e.g. tcp/0.0.0.0:7447).
        #[arg(long)]
        listen: Vec<String>,
        /// TLS material (`weldcell certs`): TLS with mutual authentication and access control.
        #[arg(long, value_name = "DIR")]
        tls: Option<PathBuf>,
        /// Run the decision loop on the real-time FIFO scheduler (root or CAP_SYS_NICE).
        #[arg(long)]
        realtime: bool,
        /// Spin on the wake-up event instead of blocking (one core kept busy the whole run).
        /// Not with --realtime (a real-time loop that never blocks).
        #[arg(long, conflicts_with = "realtime")]
        busy_poll: bool,
    },
    /// A simulated robot agent (started by `run`).
    Agent {
        /// A cell.toml, or a directory holding one (default: the embedded cell).
        cell: Option<PathBuf>,
        /// Robot id.
        #[arg(long)]
        robot: String,
        /// The plan file (with --connect and without it: the plan is fetched from the
        /// coordinator over Zenoh and checked against the cell like a file).
        #[arg(long)]
        plan: Option<PathBuf>,
        /// iceoryx2 prefix of the cell.
        #[arg(long, default_value = "")]
        prefix: String,
        /// Cell-time speed-up.
        #[arg(long, default_value_t = 1.0)]
        time_scale: f64,
        /// Pose rate (Hz, wall clock).
        #[arg(long, default_value_t = 500.0)]
        rate: f64,
        /// Connect to a coordinator over Zenoh at this endpoint (e.g. tcp/127.0.0.1:7447)
        /// instead of using iceoryx2; may be given more than once.
        #[arg(long)]
        connect: Vec<String>,
        /// Fault injection (weldcell-rogue only): `ignore-leases` (moves on whatever the coordinator says),
        /// `report-jump` (reports an impossible pose), `claim-other-id` (sends poses as the
        /// other robot too), `crash` (aborts in an air move), `clock-skew=K` (its clock runs K
        /// times as fast), `clock-jump=S` (mid-dwell of its fourth weld its clock jumps S s).
        #[arg(long, hide = true)]
        fault: Option<String>,
        /// Write the true simulated trajectory to this file (one line per tick).
        #[arg(long)]
        trace: Option<PathBuf>,
        /// TLS material (`weldcell certs`): connect over Zenoh TLS as `agent-<robot>`.
        #[arg(long, value_name = "DIR")]
        tls: Option<PathBuf>,
        /// Benchmark: measure each pose's round trip to its lease, write them (ns) here.
        #[arg(long, hide = true)]
        latency: Option<PathBuf>,
        /// The simulated arm's physical state, rewritten every tick; an agent started with an
        /// existing file resumes from it (the arm stands where the last agent left it).
        #[arg(long, value_name = "FILE")]
        state: Option<PathBuf>,
        /// Run the agent's loop on the real-time FIFO scheduler (root or CAP_SYS_NICE).
        #[arg(long)]
        realtime: bool,
    },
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

/// What `export` takes besides the format.
#[derive(clap::Args)]
struct ExportArgs {
    /// The plan file.
    plan: PathBuf,
    /// A cell.toml, or a directory holding one (default: the embedded cell).
    #[arg(long)]
    cell: Option<PathBuf>,
    /// Directory for the files (created if missing).
    #[arg(long, default_value = ".")]
    out: PathBuf,
}

#[derive(Subcommand)]
enum Export {
    /// One ABB RAPID module per robot (`<robot>.mod`).
    Rapid(ExportArgs),
    /// The planned joint trajectory per robot (`<robot>.csv`), without runtime waits.
    Csv {
        #[command(flatten)]
        args: ExportArgs,
        /// Samples per second of planned time.
        #[arg(long, default_value_t = weldcell_planner::export::DEFAULT_RATE_HZ)]
        rate: f64,
    },
}

#[derive(Subcommand)]
enum Bench {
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
    /// The paper's algorithm comparison (Fig. 6) on TSPLIB instances, and two salesmen.
    Planner {
        /// Independent runs per algorithm and instance.
        #[arg(long, default_value_t = 30)]
        runs: usize,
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
        /// TSPLIB files (default: eil51, berlin52, eil76 in ../shared/benchmarks/tsplib/).
        files: Vec<PathBuf>,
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

/// The gun's obstacle-avoidance search.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Avoidance {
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

/// How the planner times moves.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum TimeModelArg {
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

/// Exit code for bad input (a cell, plan or argument that does not validate).
const EXIT_BAD_INPUT: u8 = 2;

/// Where `--foxglove` without an address serves: Foxglove's default WebSocket port, loopback.
const FOXGLOVE_ADDR: &str = "127.0.0.1:8765";

/// An event kind by its event-log name (`--until`).
fn parse_event_kind(s: &str) -> Result<weldcell_proto::status::EventKind, String> {
    weldcell_proto::status::EventKind::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = (1..=12)
            .filter_map(weldcell_proto::status::EventKind::from_u8)
            .map(|k| k.name())
            .collect();
        format!("unknown event kind '{s}' (one of: {})", names.join(", "))
    })
}

fn load(cell: Option<PathBuf>) -> Result<weldcell_model::Cell, weldcell_model::CellError> {
    match cell {
        Some(p) => weldcell_model::Cell::load(&p),
        None => weldcell_model::Cell::load_default(),
    }
}

/// A session id that differs between process starts.
fn session_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    t ^ (u64::from(std::process::id()) << 32)
}

/// The cell and a plan made for it, or `None` after printing why (bad input).
/// With `execute`, the plan must be one robots may follow
/// ([`weldcell_proto::Plan::check_executable`]).
fn load_with_plan(
    cell: Option<PathBuf>,
    plan: &std::path::Path,
    execute: bool,
) -> Option<(weldcell_model::Cell, weldcell_proto::Plan)> {
    let c = match load(cell) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return None;
        }
    };
    let bytes = match std::fs::read(plan) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {}: cannot read: {e}", plan.display());
            return None;
        }
    };
    match weldcell_proto::Plan::decode(&bytes, &c.hash)
        .and_then(|p| if execute { p.check_executable().map(|()| p) } else { Ok(p) })
        .map_err(|e| e.to_string())
        .and_then(|p| match weldcell_robot_agents::check_plan(&c, &p) {
            Ok(()) => Ok(p),
            Err(e) => Err(format!("{e:#}")),
        }) {
        Ok(p) => Some((c, p)),
        Err(e) => {
            eprintln!("error: {}: {e}", plan.display());
            None
        }
    }
}

/// `weldcell pause | resume | stop`.
fn operator(
    t: OperatorTarget,
    command: weldcell_coordinator::core::OperatorCommand,
) -> anyhow::Result<ExitCode> {
    let c = match load(t.cell) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(EXIT_BAD_INPUT));
        }
    };
    let args = weldcell_coordinator::operator::OperatorArgs {
        prefix: t.prefix.unwrap_or_else(|| weldcell_proto::ice::default_prefix(&c.name)),
        cell: c.name,
        connect: t.connect,
        tls: t.tls.or_else(|| c.zenoh_tls.clone()),
        timeout: t.timeout,
    };
    match weldcell_coordinator::operator::send(&args, command) {
        Ok(at) => {
            println!("{}: applied by the coordinator at {at:.3} s of cell time", command.name());
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            Ok(ExitCode::FAILURE)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Check { cell } => match load(cell) {
            Ok(c) => {
                print!("{}", weldcell_model::summary::summary(&c));
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => {
                eprintln!("error: {e}");
                Ok(ExitCode::from(EXIT_BAD_INPUT))
            }
        },
        Command::Run {
            cell,
            time_scale,
            dir,
            prefix,
            remote,
            listen,
            record,
            foxglove,
            inject,
            latency_dir,
            realtime,
            busy_poll,
            tls,
        } => {
            let c = match load(cell.clone()) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            if !(time_scale.is_finite() && time_scale > 0.0) {
                eprintln!("error: --time-scale must be a positive number, got {time_scale}");
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            }
            if let Some(r) = remote.iter().find(|r| !c.robots.iter().any(|x| &x.id == *r)) {
                eprintln!("error: --remote {r}: no such robot in cell '{}'", c.name);
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            }
            if !inject.is_empty()
                && let Some(code) = refuse_fault("--inject")
            {
                return Ok(code);
            }
            let mut faults = Vec::new();
            for i in &inject {
                match i.split_once('=') {
                    Some((r, f)) if r == "planner" || c.robots.iter().any(|x| x.id == r) => {
                        faults.push((r.to_string(), f.to_string()))
                    }
                    _ => {
                        eprintln!(
                            "error: --inject {i}: expected ROBOT=FAULT with a robot of cell '{}'",
                            c.name
                        );
                        return Ok(ExitCode::from(EXIT_BAD_INPUT));
                    }
                }
            }
            let robots = c.robots.iter().map(|r| r.id.clone()).collect();
            weldcell_coordinator::launch::run(&weldcell_coordinator::launch::LaunchArgs {
                cell,
                cell_name: c.name.clone(),
                dir,
                time_scale,
                prefix,
                robots,
                remote,
                listen,
                record,
                foxglove,
                faults,
                tls: tls.or_else(|| c.zenoh_tls.clone()),
                latency_dir,
                realtime,
                busy_poll,
            })
        }
        Command::Pause(t) => operator(t, weldcell_coordinator::core::OperatorCommand::Pause),
        Command::Resume(t) => operator(t, weldcell_coordinator::core::OperatorCommand::Resume),
        Command::Stop(t) => operator(t, weldcell_coordinator::core::OperatorCommand::Stop),
        Command::Certs { dir, cell, hosts } => {
            let c = match load(cell) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            let robots: Vec<String> = c.robots.iter().map(|r| r.id.clone()).collect();
            match weldcell_coordinator::certs::make(&dir, &robots, &hosts) {
                Ok(files) => {
                    for f in files {
                        println!("{}", f.display());
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    Ok(ExitCode::from(EXIT_BAD_INPUT))
                }
            }
        }
        Command::Monitor {
            cell,
            prefix,
            connect,
            once,
            json,
            until,
            record,
            foxglove,
            headless,
            plan,
            tls,
            timeout,
        } => {
            let c = match load(cell) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            let plan = match plan {
                Some(p) => match std::fs::read(&p).map_err(|e| e.to_string()).and_then(|b| {
                    weldcell_proto::Plan::decode(&b, &c.hash).map_err(|e| e.to_string())
                }) {
                    Ok(p) => Some(p),
                    Err(e) => {
                        eprintln!("error: {}: {e}", p.display());
                        return Ok(ExitCode::from(EXIT_BAD_INPUT));
                    }
                },
                None => None,
            };
            let args = weldcell_monitor::MonitorArgs {
                prefix: prefix.unwrap_or_else(|| weldcell_proto::ice::default_prefix(&c.name)),
                connect,
                once,
                json,
                until,
                record,
                foxglove,
                headless,
                plan,
                timeout,
                tls: tls.or_else(|| c.zenoh_tls.clone()),
            };
            match weldcell_monitor::run(&c, &args) {
                Ok(()) => Ok(ExitCode::SUCCESS),
                Err(e) => {
                    eprintln!("error: {e:#}");
                    Ok(ExitCode::FAILURE)
                }
            }
        }
        Command::Report { input, out, cell } => {
            let c = match load(cell) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            match weldcell_monitor::report::report(
                &input,
                out.as_deref(),
                c.process.d_safe,
                c.process.weld_time,
            ) {
                Ok(s) => {
                    println!("{}", serde_json::to_string_pretty(&s)?);
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    Ok(ExitCode::from(EXIT_BAD_INPUT))
                }
            }
        }
        Command::Coordinator {
            cell,
            plan,
            log,
            summary,
            prefix,
            time_scale,
            listen,
            tls,
            realtime,
            busy_poll,
        } => {
            if realtime {
                set_realtime("coordinator", weldcell_proto::ice::PRIORITY_COORDINATOR);
            }
            let Some((c, p)) = load_with_plan(cell, &plan, true) else {
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            };
            let args = weldcell_coordinator::run::CoordArgs {
                prefix,
                time_scale,
                log,
                stall_timeout: 30.0,
                session: session_id(),
                listen,
                tls: tls.or_else(|| c.zenoh_tls.clone()),
                busy_poll,
            };
            let s = weldcell_coordinator::run::run(&c, &p, &args)?;
            let code = if s.interrupted { ExitCode::from(130) } else { ExitCode::SUCCESS };
            let json = s.to_json(p.predicted_cell_time);
            if let Some(f) = summary {
                std::fs::write(f, &json)?;
            } else {
                println!("{json}");
            }
            Ok(code)
        }
        Command::Agent {
            cell,
            robot,
            plan,
            prefix,
            time_scale,
            rate,
            connect,
            fault,
            trace,
            tls,
            state,
            latency,
            realtime,
        } => {
            if realtime {
                set_realtime(&format!("agent {robot}"), weldcell_proto::ice::PRIORITY_AGENT);
            }
            if fault.is_some()
                && let Some(code) = refuse_fault("--fault")
            {
                return Ok(code);
            }
            let fault = match fault.as_deref().map(|f| (f, f.split_once('='))) {
                None => None,
                Some(("ignore-leases", _)) => Some(weldcell_robot_agents::Fault::IgnoreLeases),
                Some(("report-jump", _)) => Some(weldcell_robot_agents::Fault::ReportJump),
                Some(("claim-other-id", _)) => Some(weldcell_robot_agents::Fault::ClaimOtherId),
                Some(("crash", _)) => Some(weldcell_robot_agents::Fault::Crash),
                Some((_, Some(("clock-skew", k)))) if k.parse::<f64>().is_ok_and(|k| k > 0.0) => {
                    Some(weldcell_robot_agents::Fault::ClockSkew(k.parse().unwrap_or(1.0)))
                }
                Some((_, Some(("clock-jump", k))))
                    if k.parse::<f64>().is_ok_and(|k| k.is_finite() && k != 0.0) =>
                {
                    Some(weldcell_robot_agents::Fault::ClockJump(k.parse().unwrap_or(1.0)))
                }
                Some((f, _)) => {
                    eprintln!(
                        "error: --fault {f}: expected ignore-leases, report-jump, claim-other-id, crash, clock-skew=K (K > 0) or clock-jump=S (S ≠ 0 s)"
                    );
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            let (c, p) = match &plan {
                Some(plan) => match load_with_plan(cell, plan, true) {
                    Some(x) => x,
                    None => return Ok(ExitCode::from(EXIT_BAD_INPUT)),
                },
                None if !connect.is_empty() => {
                    let c = match load(cell) {
                        Ok(c) => c,
                        Err(e) => {
                            eprintln!("error: {e}");
                            return Ok(ExitCode::from(EXIT_BAD_INPUT));
                        }
                    };
                    let tls = tls.clone().or_else(|| c.zenoh_tls.clone());
                    match weldcell_robot_agents::fetch_plan(
                        &c,
                        &robot,
                        &connect,
                        tls.as_deref(),
                        30.0,
                    ) {
                        Ok(p) => (c, p),
                        Err(e) => {
                            eprintln!("error: {e:#}");
                            return Ok(ExitCode::from(EXIT_BAD_INPUT));
                        }
                    }
                }
                None => {
                    eprintln!(
                        "error: --plan FILE is needed (or --connect, to get the plan from the coordinator)"
                    );
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            let args = weldcell_robot_agents::AgentArgs {
                robot,
                prefix,
                time_scale,
                rate_hz: rate,
                session: session_id(),
                connect,
                tls: tls.or_else(|| c.zenoh_tls.clone()),
                fault,
                trace,
                state,
                latency,
            };
            let rep = weldcell_robot_agents::run(&c, &p, &args)?;
            stderr_line(format_args!(
                "[agent {}] {} welds, {} poses, {} leases rejected (malformed {}, addressee {}, session {}, order {}), stopped {:.2} s of cell time",
                args.robot,
                rep.welds,
                rep.poses,
                rep.rejected.total(),
                rep.rejected.malformed,
                rep.rejected.addressee,
                rep.rejected.session,
                rep.rejected.order,
                rep.stopped_time
            ));
            if rep.interrupted > 0 {
                stderr_line(format_args!(
                    "[agent {}] {} weld(s) interrupted mid-dwell: not counted, not redone",
                    args.robot, rep.interrupted
                ));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan {
            cell,
            paths_only,
            export,
            seed,
            avoidance,
            out,
            time_model,
            json,
            cache,
            fault,
        } => {
            if fault.is_some()
                && let Some(code) = refuse_fault("--fault")
            {
                return Ok(code);
            }
            if fault.as_deref() == Some("crash") {
                eprintln!("[plan] fault injected: crashing before answering");
                std::process::abort();
            }
            let c = match load(cell) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Ok(ExitCode::from(EXIT_BAD_INPUT));
                }
            };
            let mut p = weldcell_planner::costs::CostParams::default();
            p.aco.seed = seed;
            p.avoidance = avoidance.into();
            p.time_model = time_model.into();
            if !paths_only {
                let dir = cache.unwrap_or_else(weldcell_planner::costs::default_cache_dir);
                return weldcell_planner::cli::plan_cmd(&c, &p, seed, &dir, &out, json);
            }
            match weldcell_planner::report::paths_only(&c, &p, export.as_deref()) {
                Ok(s) => {
                    print!("{s}");
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    Ok(ExitCode::from(EXIT_BAD_INPUT))
                }
            }
        }
        Command::Export { what } => {
            use weldcell_planner::export::{Format, export};
            let (a, format) = match what {
                Export::Rapid(a) => (a, Format::Rapid),
                Export::Csv { args, rate } => (args, Format::Csv { rate_hz: rate }),
            };
            let Some((c, p)) = load_with_plan(a.cell, &a.plan, false) else {
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            };
            match export(&c, &p, format, &a.out) {
                Ok(files) => {
                    for f in files {
                        println!("{}", f.display());
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    Ok(if e.is_bad_input() {
                        ExitCode::from(EXIT_BAD_INPUT)
                    } else {
                        ExitCode::FAILURE
                    })
                }
            }
        }
        Command::Bench { what: Bench::Paths { cell, rounds, seed } } => {
            let c = load(cell).context("loading the cell")?;
            let mut p = weldcell_planner::costs::CostParams::default();
            p.aco.seed = seed;
            print!("{}", weldcell_planner::report::bench_paths(&c, &p, rounds)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench { what: Bench::Runtime { seconds, rate } } => {
            let exe = std::env::current_exe()?;
            print!("{}", weldcell_coordinator::bench::runtime(&exe, seconds, rate)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::BenchEcho { transport, at } => {
            weldcell_coordinator::bench::echo(&transport, &at)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench { what: Bench::Core { plan, cell, rate, rounds, evict_kib, idle_us } } => {
            let Some((c, p)) = load_with_plan(cell, &plan, true) else {
                return Ok(ExitCode::from(EXIT_BAD_INPUT));
            };
            let between = weldcell_planner::bench_core::Between {
                evict: evict_kib * 1024,
                idle: idle_us.iter().map(|&us| std::time::Duration::from_micros(us)).collect(),
            };
            match weldcell_planner::bench_core::bench_core(&c, &p, rate, rounds, &between) {
                Ok(s) => {
                    print!("{s}");
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {}: {e}", plan.display());
                    Ok(ExitCode::from(EXIT_BAD_INPUT))
                }
            }
        }
        Command::Bench { what: Bench::Clearance { cell, samples, rounds } } => {
            let c = load(cell).context("loading the cell")?;
            print!("{}", weldcell_model::bench::clearance(&c, samples, rounds));
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            what: Bench::Planner { runs, pop, iters, seed, local_search, out, threads, files },
        } => {
            let opts = weldcell_planner::tsp::bench::Options {
                runs,
                pop,
                iters,
                seed,
                local_search,
                out,
                files,
                threads,
                progress: true,
            };
            match weldcell_planner::tsp::bench::run(&opts) {
                Ok(text) => {
                    print!("{text}");
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    Ok(ExitCode::from(if e.is_bad_input() { EXIT_BAD_INPUT } else { 1 }))
                }
            }
        }
    }
}

/// The real-time scheduler for this role's loop, or a warning that it runs without.
fn set_realtime(role: &str, priority: u8) {
    if let Err(e) = weldcell_proto::ice::realtime(priority) {
        eprintln!("[{role}] warning: --realtime not applied ({e}); running at normal priority");
    }
}

/// Set in `weldcell-rogue`, the fault-injection build of this CLI (`src/bin/weldcell-rogue.rs`):
/// only it accepts `--fault` and `--inject`. The `weldcell` binary refuses them, so a
/// production agent or planner can never be told to misbehave.
static ROGUE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Refuses fault injection outside `weldcell-rogue` (exit 2), naming the option.
fn refuse_fault(option: &str) -> Option<ExitCode> {
    if ROGUE.load(std::sync::atomic::Ordering::Relaxed) {
        return None;
    }
    eprintln!(
        "error: {option} is fault injection for the fault tests: only the test binary weldcell-rogue accepts it"
    );
    Some(ExitCode::from(EXIT_BAD_INPUT))
}

fn main() -> ExitCode {
    entry(false)
}

/// The CLI; `rogue`: the fault-injection build (see [`ROGUE`]).
pub fn entry(rogue: bool) -> ExitCode {
    ROGUE.store(rogue, std::sync::atomic::Ordering::Relaxed);
    weldcell_proto::ice::quiet_logs();
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Writes one line to stderr in a single write. `eprintln!` writes each formatted piece on
/// its own, and the agents of a cell share the supervisor's stderr: their report lines
/// interleaved mid-line (found by `tests/monitor.rs`, which reads them).
fn stderr_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let line = format!("{args}\n");
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}
