//! `weldcell bench`: benchmarks that print tables.

use std::process::ExitCode;

use anyhow::Context;

use super::{load_cell, load_with_plan};
use crate::cli::Bench;
use crate::exit::{Outcome, bad};

/// `weldcell bench WHAT`.
pub fn bench(what: Bench) -> Outcome {
    match what {
        Bench::Paths { cell, rounds, seed } => {
            let c = load_cell(cell).context("loading the cell")?;
            let mut p = weldcell_planner::costs::CostParams::default();
            p.aco.seed = seed;
            print!("{}", weldcell_planner::report::bench_paths(&c, &p, rounds)?);
        }
        Bench::PlanScaling { sizes, cost_model, seed, timeout, dir } => {
            if let Some(m) =
                cost_model.iter().find(|m| !["lazy", "exhaustive"].contains(&m.as_str()))
            {
                return Err(bad(format!("--cost-model: '{m}' is not lazy or exhaustive")));
            }
            let exe = std::env::current_exe()?;
            print!(
                "{}",
                crate::bench_scaling::plan_scaling(&exe, &sizes, &cost_model, seed, timeout, &dir)?
            );
        }
        Bench::Load { time_scale, hogs, runs } => {
            if let Some(s) = time_scale.iter().find(|s| !(s.is_finite() && **s >= 1.0)) {
                return Err(bad(format!("--time-scale: {s} is not a number ≥ 1")));
            }
            if runs == 0 {
                return Err(bad("--runs: at least one run per row"));
            }
            let exe = std::env::current_exe()?;
            print!("{}", crate::bench_load::load(&exe, &time_scale, &hogs, runs)?);
        }
        Bench::Replan { cell, at, runs, dir } => {
            if let Some(f) = at.iter().find(|f| !(f.is_finite() && **f > 0.0 && **f < 1.0)) {
                return Err(bad(format!("--at: {f} is not a fraction between 0 and 1")));
            }
            if runs == 0 {
                return Err(bad("--runs: at least one run per row"));
            }
            let exe = std::env::current_exe()?;
            print!("{}", crate::bench_replan::replan(&exe, cell, &at, runs, &dir)?);
        }
        Bench::Runtime { seconds, rate } => {
            let exe = std::env::current_exe()?;
            print!("{}", crate::bench_runtime::runtime(&exe, seconds, rate)?);
        }
        Bench::Core { plan, cell, rate, rounds, evict_kib, idle_us } => {
            let (c, p) = load_with_plan(cell, &plan, true)?;
            let between = weldcell_planner::bench_core::Between {
                evict: evict_kib * 1024,
                idle: idle_us.iter().map(|&us| std::time::Duration::from_micros(us)).collect(),
            };
            let s = weldcell_planner::bench_core::bench_core(&c, &p, rate, rounds, &between)
                .map_err(|e| bad(format!("{}: {e}", plan.display())))?;
            print!("{s}");
        }
        Bench::Clearance { cell, samples, rounds } => {
            let c = load_cell(cell).context("loading the cell")?;
            print!("{}", weldcell_model::bench::clearance(&c, samples, rounds));
        }
        Bench::Planner { runs, pop, iters, seed, local_search, out, threads, salesmen, files } => {
            let default_runs = if salesmen.is_empty() { 30 } else { 10 };
            let opts = weldcell_planner::tsp::bench::Options {
                runs: runs.unwrap_or(default_runs),
                pop,
                iters,
                seed,
                local_search,
                out,
                files,
                threads,
                progress: true,
                salesmen,
            };
            let text = weldcell_planner::tsp::bench::run(&opts).map_err(|e| {
                if e.is_bad_input() { bad(&e) } else { anyhow::anyhow!("{e}").into() }
            })?;
            print!("{text}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
