//! `weldcell replan`: the plan in force and the coordinator's replan request in, the plan of
//! the next version out (`weldcell_planner::replan`).

use std::process::ExitCode;

use weldcell_planner::replan::{ReplanError, replan as plan_rest};
use weldcell_proto::replan::ReplanRequest;

use super::load_with_plan;
use crate::cli::ReplanArgs;
use crate::exit::{BadInput, Failure, Outcome, bad};

/// `weldcell replan`.
pub fn replan(a: ReplanArgs) -> Outcome {
    let ReplanArgs { cell, plan, request, out, cache, seed, avoidance, json } = a;
    // Without CELL, the cell the plan records (as `export` finds it).
    let (c, in_force) = load_with_plan(cell, &plan, true)?;
    let bytes = std::fs::read(&request)
        .map_err(|e| bad(format!("{}: cannot read: {e}", request.display())))?;
    let req = ReplanRequest::decode(&bytes, &c.hash).bad_input_at(&request)?;
    let mut p = weldcell_planner::costs::CostParams::default();
    p.aco.seed = seed;
    p.avoidance = avoidance.into();
    p.time_model = in_force.time_model;
    let dir = cache.unwrap_or_else(weldcell_planner::costs::default_cache_dir);
    let done = match plan_rest(&c, &in_force, &req, &p, &dir) {
        Ok(d) => d,
        Err(e @ ReplanError::Request(_)) => {
            return Err(bad(format!("{}: {e} (plan {})", request.display(), plan.display())));
        }
        // A rest that cannot be planned is bad input, as a cell that cannot be planned is.
        Err(e) => return Err(bad(e)),
    };
    if let Err(e) = weldcell_safety::check_plan(&c, &done.plan) {
        return Err(Failure::Failed(anyhow::anyhow!(
            "the replan fails the plan check every role runs ({e}); nothing was written"
        )));
    }
    done.plan.write_atomic(&out)?;
    let t = done.timing;
    let tasks =
        |id: &str| done.plan.robots.iter().find(|r| r.robot == id).map_or(0, |r| r.tasks.len());
    if json {
        let v = serde_json::json!({
            "plan": out.display().to_string(),
            "version": done.plan.version,
            "reason": req.reason,
            "predicted_cell_time_s": done.plan.predicted_cell_time,
            "violations": done.prediction.violations,
            "gated": done.gated,
            "done": done.done,
            "moved": done.moved.iter().map(|m| serde_json::json!({
                "joint": m.joint, "from": m.from, "to": m.to,
            })).collect::<Vec<_>>(),
            "left_out": done.plan.left_out.iter().map(|l| serde_json::json!({
                "joint": l.joint, "reason": l.reason,
            })).collect::<Vec<_>>(),
            "frozen": done.plan.frozen.iter().map(|f| serde_json::json!({
                "robot": f.robot, "why": f.why,
            })).collect::<Vec<_>>(),
            "robots": done.starts.iter().map(|(id, place)| serde_json::json!({
                "robot": id, "from": place, "tasks": tasks(id),
            })).collect::<Vec<_>>(),
            "timing_s": {
                "cost_model": t.cost_model_s,
                "sequencing": t.sequencing_s,
                "simulation": t.simulation_s,
                "total": t.total_s,
            },
            "moves_planned": t.moves_planned,
            "moves_reused": t.moves_reused,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("replan ({}): plan version {}", req.reason, done.plan.version);
    for (id, place) in &done.starts {
        println!("  {id}: from {place}, {} welds", tasks(id));
    }
    for f in &done.plan.frozen {
        println!("  {}: frozen ({})", f.robot, f.why);
    }
    println!("  welded before: {}", done.done.len());
    for m in &done.moved {
        println!("  joint '{}' moved from {} to {}", m.joint, m.from, m.to);
    }
    for l in done.plan.left_out.iter().filter(|l| l.reason != "welded") {
        println!("  joint '{}' left out: {}", l.joint, l.reason);
    }
    println!(
        "  predicted {:.2} s from the replan on, {} violations{}",
        done.plan.predicted_cell_time,
        done.prediction.violations,
        if done.gated { ", with the pairs' gates" } else { "" }
    );
    println!(
        "plan written to {} in {:.2} s (cost model {:.2} s, sequencing {:.2} s, simulation {:.2} s; {} moves planned, {} from the store)",
        out.display(),
        t.total_s,
        t.cost_model_s,
        t.sequencing_s,
        t.simulation_s,
        t.moves_planned,
        t.moves_reused
    );
    Ok(ExitCode::SUCCESS)
}
