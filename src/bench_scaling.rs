//! `weldcell bench plan-scaling`: how planning grows with the cell. For each size, a synthetic
//! cell of the default workpiece family (`weldcell_planner::synthetic`) is written to a
//! scratch directory and planned cold by a `weldcell plan --json` child process with a fresh
//! cost-model cache; the table shows the cell's load (reach of every joint), the cost model,
//! the sequencing (split, GC-PSO with the conflict table, the diagram, the simulation), the
//! whole command, the child's peak memory and the planned cell time. A size that runs past
//! `--timeout` is reported as such and the larger ones are skipped.

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One size's figures.
struct Row {
    joints: usize,
    wall_s: f64,
    json: Option<serde_json::Value>,
    note: String,
}

fn run_one(exe: &Path, dir: &Path, n: usize, seed: u64, timeout: Duration) -> anyhow::Result<Row> {
    let cell_dir = dir.join(format!("cell-{n}"));
    let _ = std::fs::remove_dir_all(&cell_dir);
    let cell = weldcell_planner::synthetic::write_cell(&cell_dir, n, seed)?;
    let cache = cell_dir.join("cache");
    let t0 = Instant::now();
    let child = Command::new(exe)
        .arg("plan")
        .arg(&cell)
        .arg("--json")
        .arg("--out")
        .arg(cell_dir.join("plan.json"))
        .arg("--cache")
        .arg(&cache)
        .arg("--log-level")
        .arg("warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()?;
    // The child is waited for on a thread of its own; this one waits on the answer until the
    // deadline, then stops the child by its pid and reaps it.
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let out = match rx.recv_timeout(timeout) {
        Ok(out) => out?,
        Err(_) => {
            let _ = iceoryx2_bb_posix::process::Process::from_pid(
                iceoryx2_bb_posix::process::ProcessId::new(pid as _),
            )
            .send_signal(iceoryx2_bb_posix::signal::Signal::Kill);
            let _ = rx.recv();
            return Ok(Row {
                joints: n,
                wall_s: t0.elapsed().as_secs_f64(),
                json: None,
                note: format!("stopped after {:.0} s", timeout.as_secs_f64()),
            });
        }
    };
    let wall_s = t0.elapsed().as_secs_f64();
    if !out.status.success() {
        return Ok(Row { joints: n, wall_s, json: None, note: format!("failed ({})", out.status) });
    }
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    Ok(Row { joints: n, wall_s, json: Some(json), note: String::new() })
}

/// Runs the benchmark over `sizes` (joints) with synthetic cells of seed `seed`.
pub fn plan_scaling(
    exe: &Path,
    sizes: &[usize],
    seed: u64,
    timeout_s: f64,
    dir: &Path,
) -> anyhow::Result<String> {
    let timeout = Duration::from_secs_f64(timeout_s.max(1.0));
    let mut rows = Vec::new();
    for &n in sizes {
        tracing::info!("[bench] planning a synthetic cell of {n} joints…");
        let row = run_one(exe, dir, n, seed, timeout)?;
        let stop = row.json.is_none();
        rows.push(row);
        if stop {
            break;
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "plan scaling: synthetic cells of the default workpiece family (seed {seed}), cold cache, one run each\n"
    );
    let _ = writeln!(
        s,
        "| joints | load + reach (s) | cost model (s): grid / moves / cache write | sequencing (s) | whole plan (s) | peak memory (MB) | cell time (s) | note |"
    );
    let _ = writeln!(s, "|---:|---:|---|---:|---:|---:|---:|---|");
    let f = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |x| format!("{x:.2}"));
    for r in &rows {
        let j = |k: &str| r.json.as_ref().and_then(|v| v[k].as_f64());
        let planning = j("planning_s");
        let split = |k: &str| r.json.as_ref().and_then(|v| v["cost_model_split_s"][k].as_f64());
        let cost = match j("cost_model_s") {
            Some(c) => format!(
                "{c:.2}: {} / {} / {}",
                f(split("grid")),
                f(split("moves")),
                f(split("cache_write"))
            ),
            None => "—".into(),
        };
        let load = planning.map(|p| (r.wall_s - p).max(0.0));
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} | {} | {} | {} |",
            r.joints,
            f(load),
            cost,
            f(j("sequencing_s")),
            r.wall_s,
            j("peak_rss_mb").map_or_else(|| "—".into(), |m| format!("{m:.0}")),
            f(j("cell_time_s")),
            r.note
        );
    }
    Ok(s)
}
