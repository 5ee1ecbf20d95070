//! `weldcell check`, `plan` and `export`: the cell and its plan, offline.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_planner::cellplan::{PlanParams, Prior, plan_file, summary};
use weldcell_planner::costs::CostParams;

use super::{load, load_with_plan, refuse_fault};
use crate::cli::{CheckArgs, Export, PlanArgs};
use crate::exit::{BadInput, Failure, Outcome};

/// `weldcell check`.
pub fn check(a: CheckArgs) -> Outcome {
    let c = load(a.cell)?;
    print!("{}", weldcell_model::summary::summary(&c));
    Ok(ExitCode::SUCCESS)
}

/// `weldcell plan`.
pub fn plan(a: PlanArgs) -> Outcome {
    let PlanArgs {
        cell,
        paths_only,
        export,
        seed,
        avoidance,
        out,
        time_model,
        cost_model,
        from,
        json,
        cache,
        fault,
    } = a;
    if fault.is_some() {
        refuse_fault("--fault")?;
    }
    if fault.as_deref() == Some("crash") {
        tracing::warn!("[plan] fault injected: crashing before answering");
        std::process::abort();
    }
    if from.is_some() && paths_only {
        return Err(crate::exit::bad("--from plans the cell; --paths-only plans no sequence"));
    }
    if from.is_some() && matches!(time_model, crate::cli::TimeModelArg::Paper) {
        return Err(crate::exit::bad(
            "--from checks its plan under the coordinator's core, which needs --time-model limits",
        ));
    }
    let prior = match &from {
        Some(f) => Some((f.clone(), read_prior(f)?)),
        None => None,
    };
    let c = load(cell)?;
    let mut p = weldcell_planner::costs::CostParams::default();
    p.aco.seed = seed;
    p.avoidance = avoidance.into();
    p.time_model = time_model.into();
    p.mode = cost_model.into();
    if !paths_only {
        let dir = cache.unwrap_or_else(weldcell_planner::costs::default_cache_dir);
        return plan_cell(&c, &p, seed, &dir, &out, json, prior.as_ref());
    }
    let s = weldcell_planner::report::paths_only(&c, &p, export.as_deref()).bad_input()?;
    print!("{s}");
    Ok(ExitCode::SUCCESS)
}

/// `weldcell export program | rapid | krl | tp | urscript | csv`.
pub fn export(what: Export) -> Outcome {
    use weldcell_planner::export::{Format, Routines, export};
    let routines = |r: crate::cli::RoutineArgs| -> Result<Routines, Failure> {
        for (flag, v) in [("--weld-on", &r.weld_on), ("--weld-off", &r.weld_off)] {
            let ok = v.starts_with(|c: char| c.is_ascii_alphabetic())
                && v.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            if !ok {
                return Err(crate::exit::bad(format!(
                    "{flag} '{v}': a routine name is a letter followed by letters, digits and _"
                )));
            }
        }
        Ok(Routines { weld_on: r.weld_on, weld_off: r.weld_off })
    };
    let (a, format) = match what {
        Export::Rapid(a) => (a, Format::Rapid),
        Export::Krl { args, routines: r } => (args, Format::Krl(routines(r)?)),
        Export::Tp { args, routines: r, j23_coupled } => {
            (args, Format::Tp(routines(r)?, j23_coupled))
        }
        Export::Urscript { args, routines: r } => (args, Format::UrScript(routines(r)?)),
        Export::Program { args, routines: r, j23_coupled } => {
            (args, Format::Program(routines(r)?, j23_coupled))
        }
        Export::Csv { args, rate } => (args, Format::Csv { rate_hz: rate }),
    };
    let (c, p) = load_with_plan(a.cell, &a.plan, false)?;
    match export(&c, &p, format, &a.out) {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) if e.is_bad_input() => Err(crate::exit::bad(e)),
        Err(e) => Err(Failure::Failed(anyhow::anyhow!("{e}"))),
    }
}

/// Plans `cell` and writes the plan to `out`: the cost model (cached in `cache`), the split and
/// the order, the plan file, the summary. A cell that cannot be planned is bad input; nothing
/// is written then.
fn plan_cell(
    cell: &Cell,
    p: &CostParams,
    seed: u64,
    cache: &Path,
    out: &Path,
    json: bool,
    from: Option<&(PathBuf, Prior)>,
) -> Outcome {
    let t0 = Instant::now();
    tracing::info!(
        "planning cell '{}': cost model ({:?} obstacle avoidance)…",
        cell.name,
        p.avoidance
    );
    let pp =
        PlanParams { pso: weldcell_planner::tsp::Params { seed, ..PlanParams::default().pso } };
    // A plan from an earlier one depends on that one: the plan cache, keyed by the cell, is
    // neither read nor written for it.
    let cached = if from.is_some() { None } else { crate::plan_cache::file(cell, p, &pp, cache) };
    if let Some((f, (entry, plan))) =
        cached.as_deref().and_then(|f| crate::plan_cache::read(f, cell).map(|x| (f, x)))
    {
        tracing::info!("plan from the plan cache {}", f.display());
        let plan = weldcell_proto::Plan { cell_path: cell_path(cell), ..plan };
        plan.write_atomic(out)?;
        let secs = t0.elapsed().as_secs_f64();
        if json {
            let mut v = entry.report;
            v["plan"] = out.display().to_string().into();
            v["plan_cache"] = "hit".into();
            v["planning_s"] = secs.into();
            v["peak_rss_mb"] = peak_rss_mb().into();
            for k in ["cost_model_s", "sequencing_s", "moves_planned", "moves_on_demand"] {
                v[k] = 0.into();
            }
            v["cost_model_split_s"] = serde_json::Value::Null;
            println!("{}", serde_json::to_string_pretty(&v)?);
        } else {
            print!("{}", entry.summary);
            println!("plan written to {} in {secs:.2} s (from the plan cache)", out.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (mut engine, unused) = weldcell_planner::costs::engine(cell, p, cache);
    if let Some(why) = unused {
        tracing::warn!("move store not used (it is rewritten): {why}");
    }
    let mut costs = engine.model().bad_input()?;
    let cost_model_s = t0.elapsed().as_secs_f64();
    let first = engine.timing();
    tracing::info!(
        "cost model: {} moves planned, {} from the store {}, in {cost_model_s:.2} s",
        first.planned,
        first.reused,
        cache.display()
    );
    let t1 = Instant::now();
    let (cp, from_report) = match from {
        Some((path, prior)) => {
            match weldcell_planner::cellplan::plan_from(cell, &mut engine, &mut costs, prior) {
                Ok((cp, r)) => (cp, Some((path, r))),
                Err(e) => {
                    tracing::warn!("no safe plan from {}: {e}; planning in full", path.display());
                    let cp =
                        weldcell_planner::cellplan::plan_lazily(cell, &mut engine, &mut costs, &pp)
                            .bad_input()?;
                    (cp, None)
                }
            }
        }
        None => (
            weldcell_planner::cellplan::plan_lazily(cell, &mut engine, &mut costs, &pp)
                .bad_input()?,
            None,
        ),
    };
    let sequencing_s = t1.elapsed().as_secs_f64();
    if let Err(e) = engine.save() {
        tracing::warn!("could not write the move store in {}: {e}", cache.display());
    }
    let timing = engine.timing();
    let file = weldcell_proto::Plan { cell_path: cell_path(cell), ..plan_file(cell, &costs, &cp) };
    // Every role checks a plan before a robot moves on it; the planner writes none they refuse.
    if let Err(e) = weldcell_safety::check_plan(cell, &file) {
        return Err(Failure::Failed(anyhow::anyhow!(
            "the plan made for cell '{}' fails the plan check every role runs ({e}); nothing was written",
            cell.name
        )));
    }
    file.write_atomic(out)?;
    let secs = t0.elapsed().as_secs_f64();
    let mut text = summary(cell, &cp);
    if let Some((path, r)) = &from_report {
        text.push_str(&format!(
            "from {}: {} joints kept with their robot and in their order, {} placed anew{}, {} no longer in the cell{}\n",
            path.display(),
            r.kept,
            r.placed.len(),
            if r.placed.is_empty() { String::new() } else { format!(" ({})", r.placed.join(", ")) },
            r.gone.len(),
            if r.gone.is_empty() { String::new() } else { format!(" ({})", r.gone.join(", ")) },
        ));
    }
    {
        let tours: Vec<serde_json::Value> = cp
            .tours
            .iter()
            .map(|t| {
                serde_json::json!({
                    "robot": cell.robots[t.robot].id,
                    "order": t.order.iter().map(|&j| cell.joints[j].id.clone()).collect::<Vec<_>>(),
                    "time_s": t.time,
                    "welding_path_m": t.length,
                    "avoidance_detour_m": t.detour,
                    "reversals": t.reversals,
                })
            })
            .collect();
        let v = serde_json::json!({
            "cell": cell.name,
            "plan": out.display().to_string(),
            "cell_time_s": cp.cell_time,
            "balanced": cp.balanced,
            "waits_modelled": cp.waits_modelled,
            "gates": cp.gates.len(),
            "diagram_blocked_share": cp.coordination.map(|c| c.0),
            "diagram_cell_time_s": cp.coordination.map(|c| c.1),
            "waits": cp.prediction.as_ref().map(|p| p.waits.clone()),
            "wait_time_s": cp.prediction.as_ref().map(|p| p.wait_time.clone()),
            "finish_s": cp.prediction.as_ref().map(|p| p.finish.clone()),
            "violations": cp.prediction.as_ref().map(|p| p.violations),
            "robots": tours,
            "planning_s": secs,
            "cost_model": format!("{:?}", p.mode).to_lowercase(),
            "cost_model_s": cost_model_s,
            "cost_model_split_s": serde_json::json!({
                "grid": timing.grid_s,
                "moves": timing.moves_s,
                "store_write": timing.write_s,
            }),
            "moves_planned": timing.planned,
            "moves_reused": timing.reused,
            "moves_on_demand": timing.planned + timing.reused - first.planned - first.reused,
            "sequencing_s": sequencing_s,
            "peak_rss_mb": peak_rss_mb(),
            "plan_cache": if from.is_some() { "not used" } else { "miss" },
            "from": from_report.as_ref().map(|(path, r)| serde_json::json!({
                "plan": path.display().to_string(),
                "kept": r.kept,
                "placed": r.placed,
                "gone": r.gone,
            })),
        });
        if let Some(f) = &cached {
            let plan = String::from_utf8_lossy(&file.encode()).into_owned();
            let entry = crate::plan_cache::Entry { plan, summary: text.clone(), report: v.clone() };
            crate::plan_cache::write(f, &entry);
        }
        if json {
            println!("{}", serde_json::to_string_pretty(&v)?);
        }
    }
    if !json {
        print!("{text}");
        println!("plan written to {} in {secs:.2} s", out.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Each robot's joints in order, by id, from the plan file at `path` (a plan of an earlier
/// version of the cell: its hash is not the cell's now, and is not checked).
fn read_prior(path: &Path) -> Result<Prior, Failure> {
    let bad = |what: String| crate::exit::bad(format!("{}: {what}", path.display()));
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read the plan: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| bad(format!("not a plan file: {e}")))?;
    let robots = v["robots"].as_array().ok_or_else(|| bad("not a plan file: no robots".into()))?;
    let mut orders = Vec::new();
    let mut weld_q = std::collections::HashMap::new();
    for (i, r) in robots.iter().enumerate() {
        let id = r["robot"].as_str().ok_or_else(|| bad(format!("robots[{i}]: no robot id")))?;
        let tasks = r["tasks"].as_array().ok_or_else(|| bad(format!("robots[{i}]: no tasks")))?;
        let mut joints = Vec::with_capacity(tasks.len());
        for (k, t) in tasks.iter().enumerate() {
            let j = t["joint"]
                .as_str()
                .ok_or_else(|| bad(format!("robots[{i}].tasks[{k}]: no joint id")))?;
            let q: Option<[f64; 6]> = serde_json::from_value(t["weld_q"].clone()).ok();
            if let Some(q) = q.filter(|q| q.iter().all(|x| x.is_finite())) {
                weld_q.insert(j.to_string(), q);
            }
            joints.push(j.to_string());
        }
        orders.push((id.to_string(), joints));
    }
    Ok(Prior { orders, weld_q })
}

/// The absolute path of `cell`'s `cell.toml`, when it was read from disk (the plan records it).
fn cell_path(cell: &Cell) -> Option<String> {
    std::fs::canonicalize(&cell.file).ok().map(|p| p.display().to_string())
}

/// This process's peak resident memory (MB, `VmHWM` of /proc/self/status); None where that
/// cannot be read.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
