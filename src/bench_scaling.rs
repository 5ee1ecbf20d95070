//! `weldcell bench plan-scaling`: how planning grows with the cell. For each size and cost
//! model, a synthetic cell of the default workpiece family (`weldcell_planner::synthetic`) is
//! written to a scratch directory and planned by `weldcell plan --json` child processes:
//! cold (an empty move store), warm (the same cell again) and after one joint is edited, in
//! full and from the plan before the edit (`plan --from`), each on its own copy of the warm
//! store. The
//! table shows the cell's load (reach of every joint), the cost model, the sequencing (split,
//! GC-PSO with the conflict table, the diagram, the simulation), the whole command, the
//! child's peak memory and the planned cell time. A size that runs past `--timeout` is
//! reported as such and the larger ones are skipped.

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One plan's figures.
struct Row {
    wall_s: f64,
    json: Option<serde_json::Value>,
    note: String,
}

/// Plans `cell` with a `weldcell plan --json` child on `cache`, under `mode`.
fn plan_once(
    exe: &Path,
    cell: &Path,
    out: &Path,
    cache: &Path,
    mode: &str,
    timeout: Duration,
    from: Option<&Path>,
) -> anyhow::Result<Row> {
    let t0 = Instant::now();
    let from: Vec<&std::ffi::OsStr> =
        from.map_or_else(Vec::new, |f| vec!["--from".as_ref(), f.as_os_str()]);
    let child = Command::new(exe)
        .arg("plan")
        .arg(cell)
        .args(from)
        .arg("--json")
        .arg("--cost-model")
        .arg(mode)
        .arg("--out")
        .arg(out)
        .arg("--cache")
        .arg(cache)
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
                wall_s: t0.elapsed().as_secs_f64(),
                json: None,
                note: format!("stopped after {:.0} s", timeout.as_secs_f64()),
            });
        }
    };
    let wall_s = t0.elapsed().as_secs_f64();
    if !out.status.success() {
        return Ok(Row { wall_s, json: None, note: format!("failed ({})", out.status) });
    }
    let json: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    Ok(Row { wall_s, json: Some(json), note: String::new() })
}

/// One size under one mode: cold (an empty move store), warm (the same cell again) and
/// edited (one joint moved, on the warm store).
struct Size {
    joints: usize,
    mode: String,
    cold: Row,
    warm: Option<Row>,
    edit: Option<Row>,
    /// The edit planned from the plan before it (`--from`).
    edit_from: Option<Row>,
}

/// Copies directory `from` to `to` (files and subdirectories).
fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else {
            std::fs::copy(e.path(), target)?;
        }
    }
    Ok(())
}

fn run_size(
    exe: &Path,
    dir: &Path,
    n: usize,
    seed: u64,
    mode: &str,
    timeout: Duration,
) -> anyhow::Result<Size> {
    let base = dir.join(format!("cell-{n}-{mode}"));
    let _ = std::fs::remove_dir_all(&base);
    let cell = weldcell_planner::synthetic::write_cell(&base.join("cell"), n, seed)?;
    let edited = weldcell_planner::synthetic::write_edited_cell(&base.join("edited"), n, seed)?;
    let cache = base.join("cache");
    let out = base.join("plan.json");
    let cold = plan_once(exe, &cell, &out, &cache, mode, timeout, None)?;
    if cold.json.is_none() {
        let (warm, edit, edit_from) = (None, None, None);
        return Ok(Size { joints: n, mode: mode.into(), cold, warm, edit, edit_from });
    }
    let warm = plan_once(exe, &cell, &out, &cache, mode, timeout, None)?;
    let before = base.join("plan-before.json");
    std::fs::copy(&out, &before)?;
    let cache_from = base.join("cache-from");
    copy_dir(&cache, &cache_from)?;
    let edit = plan_once(exe, &edited, &out, &cache, mode, timeout, None)?;
    let out_from = base.join("plan-from.json");
    let edit_from =
        plan_once(exe, &edited, &out_from, &cache_from, mode, timeout, Some(before.as_path()))?;
    Ok(Size {
        joints: n,
        mode: mode.into(),
        cold,
        warm: Some(warm),
        edit: Some(edit),
        edit_from: Some(edit_from),
    })
}

/// Runs the benchmark over `sizes` (joints) and `modes` (`lazy`, `exhaustive`) with
/// synthetic cells of seed `seed`.
pub fn plan_scaling(
    exe: &Path,
    sizes: &[usize],
    modes: &[String],
    seed: u64,
    timeout_s: f64,
    dir: &Path,
) -> anyhow::Result<String> {
    let timeout = Duration::from_secs_f64(timeout_s.max(1.0));
    let mut rows = Vec::new();
    for mode in modes {
        for &n in sizes {
            tracing::info!("[bench] planning a synthetic cell of {n} joints ({mode})…");
            let row = run_size(exe, dir, n, seed, mode, timeout)?;
            let stop = row.cold.json.is_none();
            rows.push(row);
            if stop {
                break;
            }
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "plan scaling: synthetic cells of the default workpiece family (seed {seed}), one run each\n\
         cold: an empty move store; warm: the same cell again; edit: one joint moved, on the warm store,\n\
         in full and from the plan before (`--from`)\n"
    );
    let _ = writeln!(
        s,
        "| joints | cost model | load + reach (s) | moves planned | cost model (s): grid / moves / store write | sequencing (s) | cold plan (s) | peak memory (MB) | cell time (s) | warm plan (s) | edit: plan (s), moves planned, cell time (s) | edit --from: plan (s), moves planned, cell time (s) | note |"
    );
    let _ = writeln!(s, "|---:|---|---:|---:|---|---:|---:|---:|---:|---:|---|---|---|");
    let f = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |x| format!("{x:.2}"));
    for r in &rows {
        let j = |k: &str| r.cold.json.as_ref().and_then(|v| v[k].as_f64());
        let planning = j("planning_s");
        let split =
            |k: &str| r.cold.json.as_ref().and_then(|v| v["cost_model_split_s"][k].as_f64());
        let cost = match j("cost_model_s") {
            Some(c) => format!(
                "{c:.2}: {} / {} / {}",
                f(split("grid")),
                f(split("moves")),
                f(split("store_write"))
            ),
            None => "—".into(),
        };
        let load = planning.map(|p| (r.cold.wall_s - p).max(0.0));
        let warm = r.warm.as_ref().map(|w| w.wall_s);
        let edited = |e: &Option<Row>| {
            e.as_ref().map_or_else(
                || "—".to_string(),
                |e| {
                    let v = e.json.as_ref();
                    let planned = v.and_then(|v| v["moves_planned"].as_u64());
                    let time = v.and_then(|v| v["cell_time_s"].as_f64());
                    format!(
                        "{:.2}, {}, {}",
                        e.wall_s,
                        planned.map_or("—".into(), |p| p.to_string()),
                        f(time)
                    )
                },
            )
        };
        let (edit, edit_from) = (edited(&r.edit), edited(&r.edit_from));
        let mut note = r.cold.note.clone();
        for x in [&r.warm, &r.edit, &r.edit_from].into_iter().flatten() {
            if !x.note.is_empty() {
                note = format!("{note} {}", x.note);
            }
        }
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {} | {} |",
            r.joints,
            r.mode,
            f(load),
            j("moves_planned").map_or_else(|| "—".into(), |m| format!("{m:.0}")),
            cost,
            f(j("sequencing_s")),
            r.cold.wall_s,
            j("peak_rss_mb").map_or_else(|| "—".into(), |m| format!("{m:.0}")),
            f(j("cell_time_s")),
            f(warm),
            edit,
            edit_from,
            note.trim()
        );
    }
    Ok(s)
}
