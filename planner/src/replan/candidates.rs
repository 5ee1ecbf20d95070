//! The other candidates of a replan whose first plan is not safe under the core: other orders
//! per working robot (the local search alone, sweeps along the cell's longer side both ways),
//! another allocation of the robots' out welds (each to the working robot with a kept joint
//! nearest to it), head starts (one robot first, the others held at their starts), each
//! simulated with the frozen robots frozen, under the reactive rules and
//! then with the planned waits of the working robots ([`crate::cellplan::planned_gates`]).

use weldcell_model::Cell;
use weldcell_proto::plan::{Gate, Plan};

use super::frozen::Obstacles;
use super::order;
use super::start::Lead;
use crate::costs::{CostEngine, CostModel, Node};
use crate::simulate::Prediction;

/// Why a simulated plan is not safe, if it is not.
pub(super) fn unsafe_why(p: &Prediction) -> Option<String> {
    if p.violations > 0 {
        Some(format!("{} violations", p.violations))
    } else if p.deadlock {
        Some("a deadlock".into())
    } else if !p.cell_time.is_finite() {
        Some("a robot held until the simulation's limit".into())
    } else {
        None
    }
}

/// A candidate checked: its plan (gates set if it needed them), its prediction, whether gated;
/// or its last unsafe prediction.
pub(super) type Checked = Result<(Plan, Prediction, bool), Prediction>;

/// `plan` simulated under the core (its own gates); if not safe and two or more robots
/// (`working`, indices into its parts) work, again with the gates of every pair of working
/// robots added.
pub(super) fn check(cell: &Cell, mut plan: Plan, working: &[usize]) -> Result<Checked, String> {
    let p = crate::simulate::simulate_file(cell, &plan)?;
    if unsafe_why(&p).is_none() {
        return Ok(Ok((plan, p, false)));
    }
    if working.len() < 2 {
        return Ok(Err(p));
    }
    let work = Plan {
        robots: working.iter().map(|&k| plan.robots[k].clone()).collect(),
        frozen: Vec::new(),
        ..plan.clone()
    };
    let Ok(gates) = crate::cellplan::planned_gates(cell, &work) else { return Ok(Err(p)) };
    if gates.is_empty() {
        return Ok(Err(p));
    }
    for rp in plan.robots.iter_mut() {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else { continue };
        rp.gates.extend(gates.iter().filter(|g| g.robot == r).map(|g| Gate {
            at: g.at,
            other: cell.robots[g.other].id.clone(),
            until: g.until,
        }));
    }
    let g = crate::simulate::simulate_file(cell, &plan)?;
    Ok(if unsafe_why(&g).is_none() { Ok((plan, g, true)) } else { Err(g) })
}

/// [`check`] of every plan of `plans`, on the machine's cores, in order.
pub(super) fn check_all(
    cell: &Cell,
    plans: Vec<Plan>,
    working: &[usize],
) -> Vec<Result<Checked, String>> {
    // Each plan is taken out of its slot by the worker that checks it (a plan is large).
    let plans: Vec<std::sync::Mutex<Option<Plan>>> =
        plans.into_iter().map(|p| std::sync::Mutex::new(Some(p))).collect();
    weldcell_model::parallel::map_in_order(&plans, 4, "a replan check", |slot| {
        match slot.lock().map(|mut s| s.take()).ok().flatten() {
            Some(plan) => check(cell, plan, working),
            None => Err("the plan was taken twice".into()),
        }
    })
}

/// The error of a replan with no safe candidate (`tries` of them): the two robots, the joints
/// they were at or heading to, and the time where the last one failed, in `plan`.
pub(super) fn unsafe_error(cell: &Cell, plan: &Plan, tries: usize, p: &Prediction) -> String {
    let why = unsafe_why(p).unwrap_or_else(|| "not safe".into());
    let Some(c) = &p.clash else {
        let stuck: Vec<&str> = plan
            .robots
            .iter()
            .zip(&p.finish)
            .filter(|(_, f)| !f.is_finite())
            .map(|(rp, _)| rp.robot.as_str())
            .collect();
        return format!("{why} in each of {tries} candidates (held: {})", stuck.join(", "));
    };
    let name = |r: usize, task: Option<usize>| -> String {
        let id = &cell.robots[r].id;
        let rp = plan.robots.iter().find(|rp| &rp.robot == id);
        match task.and_then(|i| rp.and_then(|rp| rp.tasks.get(i))) {
            Some(t) => format!("{id} at or heading to joint '{}'", t.joint),
            None => format!("{id} on its way home"),
        }
    };
    format!(
        "{} between {} and {} at {:.2} s after the replan, in each of {tries} candidates (the last one's, gates included)",
        if c.violation { "violation" } else { "deadlock" },
        name(c.robots.0, c.tasks.0),
        name(c.robots.1, c.tasks.1),
        c.t
    )
}

/// Another allocation: each joint of `orphans` (with the working robots that may take it) to
/// the candidate whose kept joints (`kept[k]`, its first joint included) have the approach
/// point nearest to it; a robot that keeps none counts as far. Returns each robot's joints,
/// `own` first.
pub(super) fn by_nearness(
    cell: &Cell,
    own: &[Vec<usize>],
    kept: &[Vec<usize>],
    orphans: &[(usize, Vec<usize>)],
) -> Vec<Vec<usize>> {
    let mut sets = own.to_vec();
    for (j, cands) in orphans {
        let p = cell.approach_point(*j);
        let dist = |k: usize| {
            kept[k]
                .iter()
                .map(|&i| (cell.approach_point(i) - p).norm())
                .fold(f64::INFINITY, f64::min)
        };
        if let Some(&k) = cands.iter().min_by(|&&a, &&b| dist(a).total_cmp(&dist(b))) {
            sets[k].push(*j);
        }
    }
    sets
}

/// The other candidates of a replan, in batches (each tried only if none before was safe):
/// first every working robot sequenced alike (the local search alone; sweeps both ways) on
/// the first allocation and on [`by_nearness`]'s, then with two working robots every mix of
/// their orders. An order whose moves cannot be flown is replaced by the robot's first order.
#[allow(clippy::too_many_arguments)]
pub(super) fn other_orders(
    cell: &Cell,
    engine: &mut CostEngine<'_>,
    model: &mut CostModel,
    checked: &mut order::Checked,
    obstacles: &Obstacles,
    rs: &[usize],
    starts: &[Node],
    orders: &[Vec<usize>],
    own: &[Vec<usize>],
    leads: &[Lead],
    orphans: &[(usize, Vec<usize>)],
) -> Vec<Vec<Vec<Vec<usize>>>> {
    let n = rs.len();
    let planned: Vec<usize> = orders.iter().flatten().copied().collect();
    let own: Vec<Vec<usize>> =
        own.iter().map(|o| o.iter().copied().filter(|j| planned.contains(j)).collect()).collect();
    let orphans: Vec<(usize, Vec<usize>)> =
        orphans.iter().filter(|(j, _)| planned.contains(j)).cloned().collect();
    let kept: Vec<Vec<usize>> =
        (0..n).map(|w| own[w].iter().copied().chain(leads[w].first).collect()).collect();
    let mut bases = vec![orders.to_vec()];
    let near = by_nearness(cell, &own, &kept, &orphans);
    let mut alt = Vec::new();
    for (w, set) in near.iter().enumerate() {
        match order::finalize(cell, engine, model, checked, obstacles, rs[w], starts[w], set) {
            Ok((o, dropped)) if dropped.is_empty() => alt.push(o),
            _ => break,
        }
    }
    if alt.len() == n && !bases.contains(&alt) {
        bases.push(alt);
    }
    // Each base's choices per robot: its own order, the local search's, the sweeps.
    let mut choices: Vec<Vec<Vec<Vec<usize>>>> = Vec::new();
    for base in &bases {
        let mut per: Vec<Vec<Vec<usize>>> = Vec::new();
        for (w, o) in base.iter().enumerate() {
            let mut c = vec![o.clone()];
            let local = order::order(model, checked, rs[w], starts[w], o, false).0;
            for alt in
                [local, crate::cellplan::sweep(cell, o, 1.0), crate::cellplan::sweep(cell, o, -1.0)]
            {
                let ok =
                    order::usable(cell, engine, model, checked, obstacles, rs[w], starts[w], &alt);
                c.push(if ok { alt } else { o.clone() });
            }
            per.push(c);
        }
        choices.push(per);
    }
    let mut seen: Vec<Vec<Vec<usize>>> = vec![orders.to_vec()];
    let mut first = Vec::new();
    for per in &choices {
        for kind in 0..4 {
            let cand: Vec<Vec<usize>> = per.iter().map(|c| c[kind].clone()).collect();
            if !seen.contains(&cand) {
                seen.push(cand.clone());
                first.push(cand);
            }
        }
    }
    let mut mixes = Vec::new();
    if n == 2 {
        for per in &choices {
            for a in 0..4 {
                for b in 0..4 {
                    let cand = vec![per[0][a].clone(), per[1][b].clone()];
                    if !seen.contains(&cand) {
                        seen.push(cand.clone());
                        mixes.push(cand);
                    }
                }
            }
        }
    }
    vec![first, mixes]
}

/// Head starts of `plan` (no gates of its own): for each working robot in turn, every other
/// working robot held at its start until that one has ended its first weld, or its second —
/// the robots' standings may leave room for one to go first only.
pub(super) fn head_starts(cell: &Cell, plan: &Plan, working: &[usize]) -> Vec<Plan> {
    let mut out = Vec::new();
    if working.len() < 2 {
        return out;
    }
    for &lead in working {
        let rp = &plan.robots[lead];
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else { continue };
        let dwells = weldcell_safety::Timeline::new(cell, r, rp, plan.time_model).weld_dwells();
        for &(_, until) in dwells.iter().take(2) {
            let mut p = plan.clone();
            for &k in working.iter().filter(|&&k| k != lead) {
                p.robots[k].gates = vec![Gate { at: 0.0, other: rp.robot.clone(), until }];
            }
            out.push(p);
        }
    }
    out
}
