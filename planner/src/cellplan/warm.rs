//! Planning from an earlier plan of the same cell (`weldcell plan --from`): after an edit of a
//! few joints, the earlier plan's split and orders are the start, not a search from scratch.
//!
//! Each robot keeps the joints the earlier plan gave it (matched by id), in that order, where
//! it still reaches them with a move from home and the joint is where it was (the earlier
//! weld configuration puts the torch on it, along its approach, within 1 mm and 1 mrad).
//! Every other joint (new, moved, or no longer reached by its robot) goes where it costs least: into the tour of the robot that finishes earliest
//! with it, at the place that adds the least time (unknown moves at their lower bounds). Two
//! candidates are checked as the full search checks its own: those orders, and the same
//! improved by local search on travel time. Their moves that are not known are planned first.
//! No GC-PSO runs: the earlier plan's orders stand in for it, so the result is only as good as
//! they were for the cell before the edit. A cell with no safe plan from them is an error, and
//! the caller plans in full.

use std::collections::HashMap;

use weldcell_model::Cell;

use super::sequencing::UNREACHABLE;
use super::{CellPlan, PlanError, quick};
use crate::conflicts::Conflicts;
use crate::costs::{CostEngine, CostModel, Node};
use weldcell_model::Joints;

/// Rounds at most of planning the candidates' unknown moves.
const ROUNDS: usize = 4;

/// Each robot's joints in order, by id, as a plan of an earlier version of the cell has them.
#[derive(Clone, Debug, Default)]
pub struct Prior {
    /// (robot id, joint ids in order).
    pub orders: Vec<(String, Vec<String>)>,
    /// Each joint's weld configuration in that plan, by joint id: a joint whose configuration
    /// no longer puts the torch on it, along its approach, has been moved, and is placed anew.
    pub weld_q: HashMap<String, Joints>,
}

/// What a plan made from a [`Prior`] kept and changed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FromPrior {
    /// Joints left with the robot and in the order the prior gave them.
    pub kept: usize,
    /// Joints placed anew (ids): not in the prior, moved, or no longer reached there by its
    /// robot.
    pub placed: Vec<String>,
    /// Joints of the prior the cell no longer has (ids).
    pub gone: Vec<String>,
}

/// Plans `cell` on `model` (which `engine` built and extends) from `prior` (see the module
/// doc): of the two candidates, the plan the full search's check would take (two robots:
/// ranked by the simulated cell time under the core's reactive rules, the first safe one, with
/// the coordination diagram's gates where they help; three and more: the faster safe one with
/// its zones' gates).
pub fn plan_from(
    cell: &Cell,
    engine: &mut CostEngine<'_>,
    model: &mut CostModel,
    prior: &Prior,
) -> Result<(CellPlan, FromPrior), PlanError> {
    let n = cell.robots.len();
    if n == 0 || n > super::MAX_PLANNED_ROBOTS || model.robots.len() != n {
        return Err(PlanError::Robots(n));
    }
    let (orders, report) = seed(cell, model, prior)?;
    let mut cands: Vec<Vec<Vec<usize>>>;
    let mut round = 0;
    loop {
        round += 1;
        let improved: Vec<Vec<usize>> =
            (0..n).map(|r| quick(&model.robots[r], &orders[r]).0).collect();
        cands = vec![orders.clone()];
        if improved != orders {
            cands.push(improved);
        }
        // Every candidate's moves known (each unknown one noted missing, so all are checked).
        let complete: Vec<bool> = cands
            .iter()
            .map(|c| (0..n).map(|r| model.complete(r, &c[r])).fold(true, |a, b| a & b))
            .collect();
        let missing = model.take_missing();
        if missing.is_empty() || round >= ROUNDS {
            cands = cands.into_iter().zip(complete).filter(|(_, ok)| *ok).map(|(c, _)| c).collect();
            break;
        }
        engine.extend(model, &missing).map_err(|e| PlanError::Costs(e.to_string()))?;
    }
    if cands.is_empty() {
        return Err(PlanError::Costs(format!(
            "the moves of the orders from the earlier plan are not all planned after {ROUNDS} rounds"
        )));
    }
    let tries = cands.len();
    let best = if n == 2 {
        let conf = Conflicts::new(cell, model, [0, 1]);
        let two: Vec<[Vec<usize>; 2]> =
            cands.iter().map(|c| [c[0].clone(), c[1].clone()]).collect();
        let (best, last, simulated) =
            super::check_two(cell, model, &conf, &two, &Default::default());
        match best {
            Some(mut cp) => {
                cp.simulated = simulated;
                cp.conflicts = conf.judged();
                Ok(cp)
            }
            None => Err(last.and_then(|c| c.prediction).map_or(
                "deadlock (in the conflict walk)".into(),
                |p| {
                    if p.deadlock {
                        "deadlock".to_string()
                    } else {
                        format!("{} violations", p.violations)
                    }
                },
            )),
        }
    } else {
        let mut best: Option<CellPlan> = None;
        let mut why = String::new();
        for c in &cands {
            match super::many::check(cell, model, c) {
                Ok(cp) if best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time) => {
                    best = Some(cp)
                }
                Ok(_) => {}
                Err(e) => why = e,
            }
        }
        best.map(|cp| CellPlan { simulated: tries, ..cp }).ok_or(why)
    };
    match best {
        Ok(cp) => Ok((cp, report)),
        Err(why) => Err(PlanError::Unsafe { tries: tries.max(1), why }),
    }
}

/// The prior's orders on `cell`, every joint placed (see the module doc).
fn seed(
    cell: &Cell,
    model: &CostModel,
    prior: &Prior,
) -> Result<(Vec<Vec<usize>>, FromPrior), PlanError> {
    let n = cell.robots.len();
    let can = |r: usize, j: usize| model.robots[r].edge(Node::Home, Node::Joint(j)).is_some();
    let index: HashMap<&str, usize> =
        cell.joints.iter().enumerate().map(|(j, x)| (x.id.as_str(), j)).collect();
    let mut orders: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut placed = vec![false; cell.joints.len()];
    let mut report = FromPrior::default();
    // Whether joint `k` (id `id`) is where the prior welded it by robot `r`.
    let unmoved = |r: usize, k: usize, id: &str| {
        prior.weld_q.get(id).is_some_and(|q| {
            let tcp = cell.robots[r].tcp(q);
            let joint = &cell.joints[k];
            let along = (tcp.rotation * nalgebra::Vector3::z()).dot(&-joint.approach.into_inner());
            (tcp.translation.vector - joint.position.coords).norm() <= 1e-3 && along >= 1.0 - 5e-7
        })
    };
    for (id, ids) in &prior.orders {
        let robot = cell.robots.iter().position(|x| &x.id == id);
        for j in ids {
            match (index.get(j.as_str()), robot) {
                (None, _) => report.gone.push(j.clone()),
                (Some(&k), Some(r)) if !placed[k] && can(r, k) && unmoved(r, k, j) => {
                    orders[r].push(k);
                    placed[k] = true;
                    report.kept += 1;
                }
                _ => {}
            }
        }
    }
    let weld = cell.process.weld_time;
    let todo: Vec<usize> = (0..cell.joints.len()).filter(|&j| !placed[j]).collect();
    for j in todo {
        // (the robot's tour time with it, the time it adds, robot, place)
        let mut best: Option<(f64, f64, usize, usize)> = None;
        for (r, order) in orders.iter().enumerate() {
            if !can(r, j) {
                continue;
            }
            let rc = &model.robots[r];
            let est = |a: Node, b: Node| rc.estimate(a, b, true, UNREACHABLE);
            let mut nodes = vec![Node::Home];
            nodes.extend(order.iter().map(|&k| Node::Joint(k)));
            nodes.push(Node::Home);
            let tour: f64 =
                nodes.windows(2).map(|w| est(w[0], w[1])).sum::<f64>() + weld * order.len() as f64;
            for pos in 0..nodes.len() - 1 {
                let (a, b) = (nodes[pos], nodes[pos + 1]);
                let add = est(a, Node::Joint(j)) + est(Node::Joint(j), b) - est(a, b) + weld;
                let key = (tour + add, add);
                if best.is_none_or(|x| key.0 < x.0 - 1e-9 || (key.0 <= x.0 + 1e-9 && key.1 < x.1)) {
                    best = Some((key.0, key.1, r, pos));
                }
            }
        }
        let Some((_, _, r, pos)) = best else {
            return Err(super::disconnected(cell, model, j));
        };
        orders[r].insert(pos, j);
        report.placed.push(cell.joints[j].id.clone());
    }
    Ok((orders, report))
}
