//! `weldcell bench planner`: the paper's Fig. 6 experiment on TSPLIB instances.
//!
//! For each instance and each local-search mode, every algorithm runs `runs` times (seeds `seed,
//! seed + 1, …`; run `r` of every algorithm uses seed `seed + r`) with the same population and
//! iteration count. The text returned holds one Markdown table per mode (best, mean, worst,
//! standard deviation, gap of the mean to the known optimum, mean time per run), a
//! GC-PSO-versus-baselines table per mode with a row for each of GC-PSO's two readings, and, with
//! local search, the two-salesmen min-max table (both readings with local search on the
//! real-distance matrix, depot = node 1). The mean convergence curves of both GC-PSO readings, PSO,
//! GA and GAPSO are written as one SVG per instance and mode into the output directory.
//!
//! Runs are spread over threads (`std::thread::scope`); a run's time is its thread's CPU time
//! (Linux `/proc/thread-self/schedstat`), what it costs on one core whatever runs beside it. Where
//! that file is missing, wall-clock time is used and the tables say so.
//!
//! With [`Options::salesmen`] set, the benchmark is the min-max multiple TSP instead
//! ([`mod@mtsp`]): the hybrid genetic search of [`super::mtsp`] for each instance and number of
//! salesmen, against mTSPLib's best known values.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::instance::{Instance, InstanceError};
use super::minmax::MinMax2;
use super::{Algorithm, Matrix, Params, Problem, TourProblem, is_permutation};

pub mod mtsp;
mod plot;

/// GC-PSO's rows in the comparison and min-max tables: swap reading and edge-set variant.
const READINGS: [(&str, Algorithm); 2] =
    [("swap sequences", Algorithm::GcPso), ("edge sets (variant)", Algorithm::GcPsoEdges)];

/// Where the default instances are looked for, relative to the current directory.
pub const DEFAULT_DIR: &str = "../shared/benchmarks/tsplib";

/// The default instances (file stems in [`DEFAULT_DIR`]).
pub const DEFAULT_INSTANCES: [&str; 3] = ["eil51", "berlin52", "eil76"];

/// Known values by instance `NAME`: (TSPLIB optimum, two-salesmen min-max best known). Optima:
/// TSPLIB95. Two salesmen (mTSPLib convention: real distances, depot = node 1): eil51 222.73 and
/// eil76 280.85 proven optimal (CPLEX), berlin52 4110.21 (LKH-3); see
/// `shared/benchmarks/README.md`.
pub fn known(name: &str) -> (Option<f64>, Option<f64>) {
    match name {
        "eil51" => (Some(426.0), Some(222.73)),
        "berlin52" => (Some(7542.0), Some(4110.21)),
        "eil76" => (Some(538.0), Some(280.85)),
        "att48" => (Some(10628.0), None),
        "st70" => (Some(675.0), None),
        "pr76" => (Some(108159.0), None),
        "rat99" => (Some(1211.0), None),
        "kroA100" => (Some(21282.0), None),
        "eil101" => (Some(629.0), None),
        "lin105" => (Some(14379.0), None),
        "ch130" => (Some(6110.0), None),
        "ch150" => (Some(6528.0), None),
        "a280" => (Some(2579.0), None),
        _ => (None, None),
    }
}

/// Which local-search modes to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LsMode {
    /// Local search on (the product default).
    On,
    /// Local search off (the paper).
    Off,
    /// Both, off first.
    Both,
}

impl LsMode {
    fn modes(self) -> &'static [bool] {
        match self {
            LsMode::On => &[true],
            LsMode::Off => &[false],
            LsMode::Both => &[false, true],
        }
    }
}

impl FromStr for LsMode {
    type Err = String;

    fn from_str(s: &str) -> Result<LsMode, String> {
        match s {
            "on" => Ok(LsMode::On),
            "off" => Ok(LsMode::Off),
            "both" => Ok(LsMode::Both),
            _ => Err(format!("'{s}' is not one of on, off, both")),
        }
    }
}

impl std::fmt::Display for LsMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LsMode::On => "on",
            LsMode::Off => "off",
            LsMode::Both => "both",
        })
    }
}

/// The benchmark's options (the CLI's flags).
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Independent runs per algorithm and instance (≥ 1).
    pub runs: usize,
    /// Population size (≥ 2).
    pub pop: usize,
    /// Iterations (≥ 1).
    pub iters: usize,
    /// Seed of run 0; run `r` uses `seed + r`.
    pub seed: u64,
    /// Local-search modes.
    pub local_search: LsMode,
    /// Where the SVG plots go (created if missing).
    pub out: PathBuf,
    /// TSPLIB files; empty: [`DEFAULT_INSTANCES`] in [`DEFAULT_DIR`].
    pub files: Vec<PathBuf>,
    /// Worker threads (≥ 1).
    pub threads: usize,
    /// Show a progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Numbers of salesmen for the min-max multiple TSP ([`mod@mtsp`]); empty: the TSP
    /// benchmark. When set, `pop`, `iters`, `local_search` and `out` are not used.
    pub salesmen: Vec<usize>,
}

impl Default for Options {
    /// The paper's setting: 30 runs, population 100, 500 iterations, both modes.
    fn default() -> Options {
        Options {
            runs: 30,
            pop: 100,
            iters: 500,
            seed: 1,
            local_search: LsMode::Both,
            out: PathBuf::from("target/bench-planner"),
            files: Vec::new(),
            threads: 2,
            progress: true,
            salesmen: Vec::new(),
        }
    }
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// No files were given and the default directory does not exist.
    #[error(
        "no TSPLIB files given and {dir} does not exist (relative to {cwd}); pass files, or run from a directory beside shared/"
    )]
    NoInstances {
        /// The default directory as looked up.
        dir: String,
        /// The current directory.
        cwd: String,
    },
    /// An instance file is unreadable or malformed.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// An option is out of range.
    #[error("{0}")]
    BadOption(String),
    /// The plots cannot be written.
    #[error("{path}: cannot write: {source}")]
    Output {
        /// The file or directory.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Plotting failed.
    #[error("{path}: cannot draw the plot: {message}")]
    Plot {
        /// The file.
        path: String,
        /// What the plotting library said.
        message: String,
    },
}

impl BenchError {
    /// Whether the error is the user's input (exit code 2) rather than the environment.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            BenchError::NoInstances { .. } | BenchError::Instance(_) | BenchError::BadOption(_)
        )
    }
}

/// CPU time of the calling thread in ns, if the OS tells (Linux).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Task {
    Tsp { ls: bool, alg: Algorithm },
    MinMax { alg: Algorithm },
}

#[derive(Clone, Copy, Debug)]
struct Job {
    inst: usize,
    task: Task,
    run: usize,
}

#[derive(Clone, Debug)]
struct JobResult {
    fitness: f64,
    ms: f64,
    curve: Vec<f64>,
    valid: bool,
}

struct Loaded {
    inst: Instance,
    tsp: TourProblem<Matrix>,
    minmax: MinMax2<Matrix>,
}

fn resolve_files(opts: &Options) -> Result<Vec<PathBuf>, BenchError> {
    if !opts.files.is_empty() {
        return Ok(opts.files.clone());
    }
    let dir = Path::new(DEFAULT_DIR);
    if !dir.is_dir() {
        let cwd = std::env::current_dir().map(|p| p.display().to_string()).unwrap_or_default();
        return Err(BenchError::NoInstances { dir: DEFAULT_DIR.to_string(), cwd });
    }
    Ok(DEFAULT_INSTANCES.iter().map(|s| dir.join(format!("{s}.tsp"))).collect())
}

fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    let n = v.len().max(1) as f64;
    let best = v.iter().copied().fold(f64::INFINITY, f64::min);
    let worst = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (best, mean, worst, var.sqrt())
}

fn fmt_len(x: f64, real: bool) -> String {
    if real { format!("{x:.2}") } else { format!("{x:.1}") }
}

/// Runs the benchmark and returns the report (Markdown).
///
/// # Errors
///
/// [`BenchError`]: bad options, missing or malformed instances, unwritable output.
pub fn run(opts: &Options) -> Result<String, BenchError> {
    if opts.runs == 0 || opts.pop < 2 || opts.iters == 0 || opts.threads == 0 {
        return Err(BenchError::BadOption(format!(
            "--runs, --iters and --threads must be at least 1 and --pop at least 2 (got runs {}, pop {}, iters {}, threads {})",
            opts.runs, opts.pop, opts.iters, opts.threads
        )));
    }
    if !opts.salesmen.is_empty() {
        mtsp::check_salesmen(&opts.salesmen)?;
        return mtsp::run(opts, &resolve_files(opts)?);
    }
    let files = resolve_files(opts)?;
    let mut loaded = Vec::with_capacity(files.len());
    for f in &files {
        let inst = Instance::from_file(f)?;
        let tsp = TourProblem::new(inst.matrix());
        let minmax = MinMax2::new(inst.real_matrix(), 0);
        loaded.push(Loaded { inst, tsp, minmax });
    }

    let modes = opts.local_search.modes();
    let mut jobs = Vec::new();
    for &ls in modes {
        for inst in 0..loaded.len() {
            for alg in Algorithm::ALL {
                if alg == Algorithm::Restarts && !ls {
                    continue; // local search by definition: shown with the switch on
                }
                for run in 0..opts.runs {
                    jobs.push(Job { inst, task: Task::Tsp { ls, alg }, run });
                }
            }
        }
    }
    if modes.contains(&true) {
        for inst in 0..loaded.len() {
            for (_, alg) in READINGS {
                for run in 0..opts.runs {
                    jobs.push(Job { inst, task: Task::MinMax { alg }, run });
                }
            }
        }
    }

    let bar = if opts.progress {
        indicatif::ProgressBar::new(jobs.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs (eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let cpu_clock = thread_cpu_ns().is_some();
    let results: Mutex<Vec<Option<JobResult>>> = Mutex::new(vec![None; jobs.len()]);
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..opts.threads.min(jobs.len()).max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(k) else { break };
                    let l = &loaded[job.inst];
                    let params = Params {
                        pop: opts.pop,
                        iters: opts.iters,
                        seed: opts.seed.wrapping_add(job.run as u64),
                        local_search: !matches!(job.task, Task::Tsp { ls: false, .. }),
                    };
                    let label = match job.task {
                        Task::Tsp { ls, alg } => {
                            format!(
                                "{} {} ls {}",
                                l.inst.name,
                                alg.name(),
                                if ls { "on" } else { "off" }
                            )
                        }
                        Task::MinMax { alg } => {
                            format!("{} two salesmen {}", l.inst.name, alg.name())
                        }
                    };
                    bar.set_message(label);
                    let wall = Instant::now();
                    let cpu0 = thread_cpu_ns();
                    let (out, valid) = match job.task {
                        Task::Tsp { alg, .. } => {
                            let o = alg.run(&l.tsp, &params);
                            let ok = is_permutation(&o.tour, l.tsp.nodes())
                                && (l.tsp.fitness(&o.tour) - o.fitness).abs() < 1e-6;
                            (o, ok)
                        }
                        Task::MinMax { alg } => {
                            let o = alg.run(&l.minmax, &params);
                            let ok = is_permutation(&o.tour, l.minmax.nodes())
                                && (l.minmax.split(&o.tour).makespan() - o.fitness).abs() < 1e-6;
                            (o, ok)
                        }
                    };
                    let ms = match (cpu0, thread_cpu_ns()) {
                        (Some(a), Some(b)) if cpu_clock => (b.saturating_sub(a)) as f64 / 1e6,
                        _ => wall.elapsed().as_secs_f64() * 1e3,
                    };
                    let r = JobResult { fitness: out.fitness, ms, curve: out.curve, valid };
                    if let Ok(mut v) = results.lock() {
                        v[k] = Some(r);
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let results: Vec<Option<JobResult>> = results.into_inner().unwrap_or_default();

    let collect = |inst: usize, task: Task| -> Vec<&JobResult> {
        jobs.iter()
            .zip(&results)
            .filter(|(j, _)| j.inst == inst && j.task == task)
            .filter_map(|(_, r)| r.as_ref())
            .collect()
    };

    let mut out = String::new();
    let clock = if cpu_clock {
        "CPU time of the thread that ran it (schedstat), i.e. one core"
    } else {
        "wall clock (no per-thread CPU clock here; parallel runs may inflate it)"
    };
    let _ = writeln!(
        out,
        "weldcell bench planner: {} runs per algorithm and instance, population {}, {} iterations ({} evaluations per run), seeds {}..={}, {} thread(s)",
        opts.runs,
        opts.pop,
        opts.iters,
        opts.pop * (opts.iters + 1),
        opts.seed,
        opts.seed.wrapping_add(opts.runs as u64 - 1),
        opts.threads
    );
    let _ = writeln!(
        out,
        "\nLocal search alone (2-opt + Or-opt from a uniformly random tour, {LS_SAMPLES} tours, one thread):\n"
    );
    let _ = writeln!(out, "| instance | µs per search | mean local optimum | gap % |");
    let _ = writeln!(out, "|---|---:|---:|---:|");
    for l in &loaded {
        let (us, mean) = time_local_search(&l.tsp, opts.seed);
        let gap = known(&l.inst.name)
            .0
            .map_or("—".to_string(), |o| format!("{:.2}", (mean - o) / o * 100.0));
        let _ = writeln!(out, "| {} | {us:.1} | {mean:.1} | {gap} |", l.inst.name);
    }
    let invalid = results.iter().flatten().filter(|r| !r.valid).count();
    if invalid > 0 {
        let _ =
            writeln!(out, "\n**{invalid} run(s) returned an invalid tour or a wrong fitness.**");
    }

    let mut plots = Vec::new();
    for &ls in modes {
        let _ = writeln!(
            out,
            "\n### Local search {} ({})\n",
            if ls { "on" } else { "off" },
            if ls {
                "2-opt + Or-opt; GC-PSO searches its leaders, the baselines every new tour"
            } else {
                "the paper's algorithms, no local search"
            }
        );
        let _ = writeln!(
            out,
            "| instance | algorithm | best | mean | worst | std | gap of mean % | ms per run¹ |"
        );
        let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|---:|");
        for (i, l) in loaded.iter().enumerate() {
            let (opt, _) = known(&l.inst.name);
            for alg in Algorithm::ALL {
                let rs = collect(i, Task::Tsp { ls, alg });
                if rs.is_empty() {
                    continue;
                }
                let f: Vec<f64> = rs.iter().map(|r| r.fitness).collect();
                let ms: Vec<f64> = rs.iter().map(|r| r.ms).collect();
                let (best, mean, worst, std) = stats(&f);
                let gap =
                    opt.map_or("—".to_string(), |o| format!("{:.2}", (mean - o) / o * 100.0));
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} | {:.2} | {} | {:.0} |",
                    l.inst.name,
                    alg.name(),
                    fmt_len(best, false),
                    fmt_len(mean, false),
                    fmt_len(worst, false),
                    std,
                    gap,
                    stats(&ms).1
                );
            }
        }
        let _ = writeln!(out, "\n¹ mean per run; {clock}.\n");
        let _ = writeln!(
            out,
            "GC-PSO's mean final length against each baseline's (negative: GC-PSO shorter):\n"
        );
        let _ = writeln!(out, "| instance | GC-PSO reading | mean | vs PSO | vs GA | vs GAPSO |");
        let _ = writeln!(out, "|---|---|---:|---:|---:|---:|");
        for (i, l) in loaded.iter().enumerate() {
            let mean_of = |alg| {
                let rs = collect(i, Task::Tsp { ls, alg });
                stats(&rs.iter().map(|r| r.fitness).collect::<Vec<_>>()).1
            };
            for (reading, alg) in READINGS {
                let g = mean_of(alg);
                let cell = |alg| {
                    let b = mean_of(alg);
                    format!("{:+.2} %", (g - b) / b * 100.0)
                };
                let _ = writeln!(
                    out,
                    "| {} | {reading} | {} | {} | {} | {} |",
                    l.inst.name,
                    fmt_len(g, false),
                    cell(Algorithm::Pso),
                    cell(Algorithm::Ga),
                    cell(Algorithm::Gapso)
                );
            }
        }
        std::fs::create_dir_all(&opts.out).map_err(|source| BenchError::Output {
            path: opts.out.display().to_string(),
            source,
        })?;
        for (i, l) in loaded.iter().enumerate() {
            let series: Vec<(&str, Vec<f64>)> = [
                Algorithm::GcPso,
                Algorithm::GcPsoEdges,
                Algorithm::Pso,
                Algorithm::Ga,
                Algorithm::Gapso,
            ]
            .iter()
            .map(|&alg| (alg.name(), mean_curve(&collect(i, Task::Tsp { ls, alg }))))
            .collect();
            let path = opts.out.join(format!(
                "convergence-{}-ls-{}.svg",
                l.inst.name,
                if ls { "on" } else { "off" }
            ));
            let title = format!(
                "{}: mean best length over {} runs, local search {}",
                l.inst.name,
                opts.runs,
                if ls { "on" } else { "off" }
            );
            plot::plot(&path, &title, &series, known(&l.inst.name).0)?;
            plots.push(path);
        }
    }

    if modes.contains(&true) {
        let _ = writeln!(
            out,
            "\n### Two salesmen, min-max (GC-PSO with local search; real distances, depot = node 1)\n"
        );
        let _ = writeln!(
            out,
            "| instance | GC-PSO reading | best known | best | mean | worst | std | mean above best known % | ms per run¹ |"
        );
        let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|---:|---:|");
        for (i, l) in loaded.iter().enumerate() {
            for (reading, alg) in READINGS {
                let rs = collect(i, Task::MinMax { alg });
                let f: Vec<f64> = rs.iter().map(|r| r.fitness).collect();
                let ms: Vec<f64> = rs.iter().map(|r| r.ms).collect();
                let (best, mean, worst, std) = stats(&f);
                let bk = known(&l.inst.name).1;
                let _ = writeln!(
                    out,
                    "| {} | {reading} | {} | {} | {} | {} | {:.2} | {} | {:.0} |",
                    l.inst.name,
                    bk.map_or("—".to_string(), |b| format!("{b:.2}")),
                    fmt_len(best, true),
                    fmt_len(mean, true),
                    fmt_len(worst, true),
                    std,
                    bk.map_or("—".to_string(), |b| format!("{:.2}", (mean - b) / b * 100.0)),
                    stats(&ms).1
                );
            }
        }
        let _ = writeln!(out, "\n¹ mean per run; {clock}.");
    }
    let _ = writeln!(out, "\nConvergence plots (mean best-so-far per iteration):");
    for p in &plots {
        let _ = writeln!(out, "- {}", p.display());
    }
    Ok(out)
}

/// Local searches timed per instance for the table.
const LS_SAMPLES: usize = 2000;

/// Mean time (µs, thread CPU time where available) and length of 2-opt + Or-opt from random tours.
fn time_local_search(p: &TourProblem<Matrix>, seed: u64) -> (f64, f64) {
    let mut rng = super::rng::seeded(seed);
    let mut s = p.scratch();
    let tours: Vec<Vec<u32>> =
        (0..LS_SAMPLES).map(|_| super::rng::random_tour(&mut rng, p.nodes(), p.anchor())).collect();
    let wall = Instant::now();
    let cpu0 = thread_cpu_ns();
    let mut total = 0.0;
    for t in tours {
        let mut t = t;
        total += p.improve(&mut s, &mut t);
    }
    let ns = match (cpu0, thread_cpu_ns()) {
        (Some(a), Some(b)) => b.saturating_sub(a) as f64,
        _ => wall.elapsed().as_nanos() as f64,
    };
    (ns / LS_SAMPLES as f64 / 1e3, total / LS_SAMPLES as f64)
}

fn mean_curve(rs: &[&JobResult]) -> Vec<f64> {
    let len = rs.iter().map(|r| r.curve.len()).min().unwrap_or(0);
    (0..len).map(|k| rs.iter().map(|r| r.curve[k]).sum::<f64>() / rs.len() as f64).collect()
}
