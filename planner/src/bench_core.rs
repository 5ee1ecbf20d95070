//! `weldcell bench core PLAN`: the coordinator's safety core, timed per decision on a plan's
//! real poses, in one process.
//!
//! Both robots follow the plan file through the agents' own timelines at the agents' pose rate
//! (default 500 Hz), every pose goes through [`weldcell_safety::Core::step`] as the
//! coordinator would hand it over (the same gates, the same rules: [`crate::simulate::replay`]),
//! and each step is timed, over all poses and over the poses that moved (a robot standing
//! still — welding, held, waiting, two thirds of the default cell's poses — reports the same
//! angles again, and the core reuses the geometry of its last pose). A second replay writes a
//! buffer between two decisions (`--evict-kib`), as the cell's other processes empty the
//! caches between the coordinator's poses, and further replays sleep between two decisions
//! (`--idle-us`), as the coordinator blocks between its poses: on a shared machine the time
//! that passes cools the caches too, and a sleep of one pose period reproduces the running
//! cell's step. `bench runtime` measures the same step inside the running coordinator, with
//! the transports, the agents and the monitor sharing the two cores. The table also
//! times the step's parts on the same poses — forward kinematics, the robot–robot pair check,
//! the arm-and-gun–workpiece check of an air move — each over all poses in a batch (the mean
//! per call, the median of `rounds` batches).

use std::fmt::Write;
use std::hint::black_box;
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_model::clearance::{WorkpieceParts, robot_robot, robot_workpiece};
use weldcell_model::robot::PosedRobot;
use weldcell_model::stats::{median, percentile};
use weldcell_proto::Plan;
use weldcell_safety::gates::{gates_of_plan, robot_indices};
use weldcell_safety::{Config, Motion};

use crate::simulate::{Decision, replay};
use crate::speed_bounds::SpeedBounds;

/// Errors of `bench core`.
#[derive(Debug, thiserror::Error)]
pub enum BenchCoreError {
    /// The plan names a robot the cell does not have.
    #[error(transparent)]
    UnknownRobot(#[from] weldcell_safety::PlanCheckError),
    /// The benchmark needs two robots or more.
    #[error("the plan has {0} robot part(s); the benchmark needs two or more")]
    Robots(usize),
}

/// A table row of `sorted` (ns): p50, p99, p99.9, max.
fn timing_row(s: &mut String, label: &str, sorted: &[u64]) {
    let _ = writeln!(
        s,
        "| {label} | {} | {} | {} | {} |",
        percentile(sorted, 0.5).unwrap_or(0),
        percentile(sorted, 0.99).unwrap_or(0),
        percentile(sorted, 0.999).unwrap_or(0),
        sorted.last().copied().unwrap_or(0)
    );
}

/// Writes one byte per cache line of a buffer of `bytes`, so that the caches hold the buffer
/// afterwards instead of what ran before.
struct Evictor {
    buf: Vec<u8>,
    round: u8,
}

impl Evictor {
    fn new(bytes: usize) -> Self {
        Evictor { buf: vec![0u8; bytes], round: 0 }
    }

    fn sweep(&mut self) {
        self.round = self.round.wrapping_add(1);
        for line in self.buf.chunks_mut(64) {
            line[0] = self.round;
        }
        black_box(&self.buf);
    }
}

/// What runs between two decisions in the replays after the first, each one a row of moved
/// poses: the in-cell step is a replay with cold caches, not the warm one.
#[derive(Clone, Debug, Default)]
pub struct Between {
    /// Bytes written between two decisions (0: no such replay), as the other processes of a
    /// running cell push the core's data out of the caches between its poses.
    pub evict: usize,
    /// One replay per value, the thread asleep that long between two decisions, as the
    /// coordinator blocks between its poses (on a shared machine the time that passes cools
    /// the caches, whatever our own processes do).
    pub idle: Vec<std::time::Duration>,
}

/// Runs the benchmark: `plan` on `cell`, poses every `1 / rate` s, parts timed `rounds` times,
/// the moved poses replayed again with `between` between their decisions.
pub fn bench_core(
    cell: &Cell,
    plan: &Plan,
    rate: f64,
    rounds: usize,
    between: &Between,
) -> Result<String, BenchCoreError> {
    let robots = robot_indices(cell, plan)?;
    if robots.len() < 2 {
        return Err(BenchCoreError::Robots(robots.len()));
    }
    let n = robots.len();
    let slot = |r: usize| robots.iter().position(|&x| x == r).unwrap_or(0);
    let gates = gates_of_plan(cell, plan, &robots);
    let dt = 1.0 / rate.max(1.0);
    let mut decisions: Vec<Decision> = Vec::new();
    let t0 = Instant::now();
    let cfg = Config::for_cell(cell);
    let pred = replay(cell, plan, &robots, &gates, cfg, dt, &SpeedBounds::default(), &mut |d| {
        decisions.push(d)
    });
    let wall = t0.elapsed().as_secs_f64();
    // The poses whose angles changed since the robot's previous one: the decisions that
    // compute geometry (a robot standing still, welding or held, reuses its last).
    let mut moved: Vec<bool> = Vec::with_capacity(decisions.len());
    let mut last_q: Vec<Option<[f64; 6]>> = vec![None; n];
    for d in &decisions {
        let k = slot(d.robot);
        moved.push(last_q[k] != Some(d.pose.q));
        last_q[k] = Some(d.pose.q);
    }
    let mut ns: Vec<u64> = decisions.iter().map(|d| d.ns).collect();
    let mut ns_moved: Vec<u64> =
        decisions.iter().zip(&moved).filter(|(_, m)| **m).map(|(d, _)| d.ns).collect();
    ns.sort_unstable();
    ns_moved.sort_unstable();
    let air = decisions.iter().filter(|d| d.pose.motion == Motion::Air).count();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "safety core per pose decision, replayed in one process: {} decisions ({} of them in air moves) at {rate:.0} Hz per robot over {:.2} s of cell time ({:.2} s wall); {} violations, {} waits",
        decisions.len(),
        air,
        pred.cell_time,
        wall,
        pred.violations,
        pred.waits.iter().sum::<u64>(),
    );
    let _ = writeln!(s, "| decision | p50 ns | p99 ns | p99.9 ns | max ns |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    timing_row(&mut s, "Core::step on a pose", &ns);
    timing_row(
        &mut s,
        &format!("Core::step on a pose that moved ({} of {})", ns_moved.len(), ns.len()),
        &ns_moved,
    );
    // The same replay, decision for decision, with `gap` run between two decisions: only the
    // moved ones are kept.
    let cold_replay = |gap: &mut dyn FnMut()| {
        let mut cold: Vec<u64> = Vec::with_capacity(decisions.len());
        let mut i = 0usize;
        replay(cell, plan, &robots, &gates, cfg, dt, &SpeedBounds::default(), &mut |d| {
            if moved.get(i).copied().unwrap_or(true) {
                cold.push(d.ns);
            }
            i += 1;
            gap();
        });
        cold.sort_unstable();
        cold
    };
    let evict = between.evict;
    if evict > 0 {
        let mut evictor = Evictor::new(evict);
        let cold = cold_replay(&mut || evictor.sweep());
        timing_row(
            &mut s,
            &format!(
                "Core::step on a pose that moved, {} KiB written between decisions",
                evict / 1024
            ),
            &cold,
        );
    }
    for &idle in &between.idle {
        let cold = cold_replay(&mut || std::thread::sleep(idle));
        timing_row(
            &mut s,
            &format!(
                "Core::step on a pose that moved, asleep {} µs between decisions",
                idle.as_micros()
            ),
            &cold,
        );
    }
    // The parts, each over every decision's pose in a batch.
    let posed: Vec<PosedRobot> =
        decisions.iter().map(|d| cell.robots[d.robot].posed(&d.pose.q)).collect();
    // The next robot's latest pose at each decision (one of the pairs the core checks; with
    // two robots, the pair).
    let mut other: Vec<Option<usize>> = Vec::with_capacity(decisions.len());
    let mut latest: Vec<Option<usize>> = vec![None; n];
    for (i, d) in decisions.iter().enumerate() {
        let k = slot(d.robot);
        other.push(latest[(k + 1) % n]);
        latest[k] = Some(i);
    }
    let cutoff = cell.process.d_ws + 0.05;
    let mut rows: Vec<(&str, usize, Vec<f64>)> = vec![
        ("forward kinematics + capsules", 0, Vec::new()),
        ("robot–robot, every capsule pair (bounded)", 0, Vec::new()),
        ("arm + gun–workpiece below the report cut-off, air moves", 0, Vec::new()),
    ];
    let mut links = Vec::new();
    let mut out = PosedRobot::default();
    // Part `k` on decision `i`, if it applies there (the pair needs the other robot's pose,
    // the workpiece check an air move).
    let mut part = |k: usize, i: usize| -> bool {
        let d = &decisions[i];
        let r = &cell.robots[d.robot];
        match k {
            0 => {
                r.pose_capsules(&d.pose.q, &mut links, &mut out);
                black_box(&out);
            }
            1 => {
                let Some(o) = other[i] else { return false };
                let c = robot_robot(r, &posed[i], &cell.robots[decisions[o].robot], &posed[o]);
                black_box(c.robot.distance);
            }
            _ => {
                if d.pose.motion != Motion::Air {
                    return false;
                }
                let c = robot_workpiece(r, &posed[i], &cell.workpiece, WorkpieceParts::All, cutoff);
                black_box(c.map(|c| c.distance));
            }
        }
        true
    };
    for _ in 0..rounds.max(1) {
        for (k, row) in rows.iter_mut().enumerate() {
            let t = Instant::now();
            let calls = (0..decisions.len()).filter(|&i| part(k, i)).count();
            row.1 = calls;
            row.2.push(t.elapsed().as_nanos() as f64 / calls.max(1) as f64);
        }
    }
    // The same parts one call at a time on a sample of the poses, each after the eviction.
    let mut cold_parts: [Vec<u64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    if evict > 0 {
        let mut evictor = Evictor::new(evict);
        let stride = (decisions.len() / 400).max(1);
        for i in (0..decisions.len()).step_by(stride) {
            for (k, v) in cold_parts.iter_mut().enumerate() {
                evictor.sweep();
                let t = Instant::now();
                if part(k, i) {
                    v.push(t.elapsed().as_nanos() as u64);
                }
            }
        }
        for v in &mut cold_parts {
            v.sort_unstable();
        }
    }
    let _ = writeln!(
        s,
        "\n| part of a decision | calls | mean ns per call (median of {rounds} batches) |{}",
        if evict > 0 { " cold calls | median ns, cold |" } else { "" }
    );
    let _ = writeln!(s, "|---|---:|---:|{}", if evict > 0 { "---:|---:|" } else { "" });
    for ((name, calls, mut v), cold) in rows.into_iter().zip(&cold_parts) {
        let cold = if evict > 0 {
            format!(" {} | {} |", cold.len(), percentile(cold, 0.5).unwrap_or(0))
        } else {
            String::new()
        };
        let _ = writeln!(s, "| {name} | {calls} | {:.0} |{cold}", median(&mut v));
    }
    Ok(s)
}
