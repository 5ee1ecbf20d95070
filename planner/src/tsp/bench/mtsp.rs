//! `weldcell bench planner --salesmen 2,3,5,7`: the min-max multiple TSP on mTSPLib.
//!
//! For each instance and each number of salesmen `m`, [`MinMaxM::solve`] with its default
//! [`Config`] runs `runs` times (run `r` with seed `seed + r`) on the real-distance matrix with
//! the depot at node 1. The table gives mTSPLib's best known value, the best, mean and worst
//! longest tour, the gaps of the best and of the mean to the best known value (negative: shorter
//! than it), and the median time per run (thread CPU time, as the TSP tables).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::{BenchError, Options, fmt_len, stats, thread_cpu_ns};
use crate::tsp::instance::Instance;
use crate::tsp::mtsp::{Config, MAX_SALESMEN, MinMaxM};
use crate::tsp::{Cost, Matrix};

/// mTSPLib's best known longest tour for instance `name` with `m` salesmen: the upper bounds
/// of its CPLEX runs (real Euclidean distances, depot = node 1, every tour closed through it).
pub fn known_mtsp(name: &str, m: usize) -> Option<f64> {
    let row: [f64; 4] = match name {
        "eil51" => [222.73, 159.57, 118.13, 112.07],
        "berlin52" => [4110.21, 3244.37, 2440.92, 2440.92],
        "eil76" => [280.85, 197.34, 143.38, 139.62],
        "rat99" => [728.71, 587.17, 469.25, 443.91],
        _ => return None,
    };
    match m {
        2 => Some(row[0]),
        3 => Some(row[1]),
        5 => Some(row[2]),
        7 => Some(row[3]),
        _ => None,
    }
}

struct Job {
    inst: usize,
    m: usize,
    run: usize,
}

struct JobResult {
    makespan: f64,
    ms: f64,
    valid: bool,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// Refuses a number of salesmen outside `1..=MAX_SALESMEN`, naming the flag.
pub(super) fn check_salesmen(salesmen: &[usize]) -> Result<(), BenchError> {
    match salesmen.iter().find(|&&m| m == 0 || m > MAX_SALESMEN) {
        Some(m) => Err(BenchError::BadOption(format!(
            "--salesmen: {m} is out of range (1..={MAX_SALESMEN})"
        ))),
        None => Ok(()),
    }
}

/// Runs the min-max benchmark on `files` for every `opts.salesmen` and returns the report.
pub(super) fn run(opts: &Options, files: &[PathBuf]) -> Result<String, BenchError> {
    let mut insts: Vec<(Instance, Vec<MinMaxM<Matrix>>)> = Vec::with_capacity(files.len());
    for f in files {
        let inst = Instance::from_file(f)?;
        let mut problems = Vec::with_capacity(opts.salesmen.len());
        for &m in &opts.salesmen {
            let p = MinMaxM::new(inst.real_matrix(), m).map_err(|e| {
                BenchError::BadOption(format!("--salesmen {m} on {}: {e}", inst.name))
            })?;
            problems.push(p);
        }
        insts.push((inst, problems));
    }
    let config = Config::default();
    let mut jobs = Vec::new();
    for inst in 0..insts.len() {
        for m in 0..opts.salesmen.len() {
            for run in 0..opts.runs {
                jobs.push(Job { inst, m, run });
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
    let results: Mutex<Vec<Option<JobResult>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..opts.threads.min(jobs.len()).max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(k) else { break };
                    let (inst, problems) = &insts[job.inst];
                    let p = &problems[job.m];
                    bar.set_message(format!("{} m = {}", inst.name, p.salesmen()));
                    let seed = opts.seed.wrapping_add(job.run as u64);
                    let wall = Instant::now();
                    let cpu0 = thread_cpu_ns();
                    let s = p.solve(&Config { seed, ..config });
                    let ms = match (cpu0, thread_cpu_ns()) {
                        (Some(a), Some(b)) if cpu_clock => b.saturating_sub(a) as f64 / 1e6,
                        _ => wall.elapsed().as_secs_f64() * 1e3,
                    };
                    let recomputed = s
                        .tours
                        .tours
                        .iter()
                        .map(|t| crate::tsp::closed_length(p.cost(), t))
                        .fold(0.0, f64::max);
                    let valid = s.tours.tours.len() == p.salesmen()
                        && s.tours.is_partition(p.cost().nodes())
                        && (recomputed - s.makespan).abs() < 1e-6;
                    if let Ok(mut v) = results.lock() {
                        v[k] = Some(JobResult { makespan: s.makespan, ms, valid });
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let results = results.into_inner().unwrap_or_default();

    let mut out = String::new();
    let _ = writeln!(
        out,
        "weldcell bench planner --salesmen: min-max multiple TSP, {} runs per instance and m, seeds {}..={}, {} thread(s); hybrid genetic search, {} generations (population {} + {}, rebuilt after {} without progress)",
        opts.runs,
        opts.seed,
        opts.seed.wrapping_add(opts.runs as u64 - 1),
        opts.threads,
        config.generations,
        config.pop,
        config.offspring,
        config.restart,
    );
    let invalid = results.iter().flatten().filter(|r| !r.valid).count();
    if invalid > 0 {
        let _ = writeln!(out, "\n**{invalid} run(s) returned invalid tours or a wrong length.**");
    }
    let _ = writeln!(
        out,
        "\n### Min-max multiple TSP (real distances, depot = node 1, longest tour)\n"
    );
    let _ = writeln!(
        out,
        "| instance | m | best known¹ | best | mean | worst | gap of best % | gap of mean % | median ms per run² |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (i, (inst, problems)) in insts.iter().enumerate() {
        for (mi, p) in problems.iter().enumerate() {
            let rs: Vec<&JobResult> = jobs
                .iter()
                .zip(&results)
                .filter(|(j, _)| j.inst == i && j.m == mi)
                .filter_map(|(_, r)| r.as_ref())
                .collect();
            let f: Vec<f64> = rs.iter().map(|r| r.makespan).collect();
            let mut ms: Vec<f64> = rs.iter().map(|r| r.ms).collect();
            let (best, mean, worst, _) = stats(&f);
            let bk = known_mtsp(&inst.name, p.salesmen());
            let gap =
                |x: f64| bk.map_or("—".to_string(), |b| format!("{:.2}", (x - b) / b * 100.0));
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {:.0} |",
                inst.name,
                p.salesmen(),
                bk.map_or("—".to_string(), |b| format!("{b:.2}")),
                fmt_len(best, true),
                fmt_len(mean, true),
                fmt_len(worst, true),
                gap(best),
                gap(mean),
                median(&mut ms)
            );
        }
    }
    let clock = if cpu_clock {
        "CPU time of the thread that ran it (schedstat), i.e. one core"
    } else {
        "wall clock (no per-thread CPU clock here; parallel runs may inflate it)"
    };
    let _ = writeln!(
        out,
        "\n¹ mTSPLib's CPLEX upper bounds (m = 2, 3, 5, 7); a negative gap is a shorter longest tour.\n² {clock}."
    );
    Ok(out)
}
