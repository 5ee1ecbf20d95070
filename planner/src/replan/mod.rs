//! Replanning when a robot is out: a new plan of the remaining welds for the robots still
//! working, each from where it stands, the robots out of the cell frozen where they were last
//! seen as obstacles (`weldcell replan`, asked by the coordinator with a
//! [`ReplanRequest`]).
//!
//! # What is kept
//! A robot's weld whose dwell ended by its reported progress (1 µs of slack) is done; a
//! working robot held mid-dwell finishes its weld in place (the agents burn a started weld
//! on), so that weld is done too. A lost or retired robot's weld cut mid-dwell is left out as
//! `interrupted` (not redone). The plan in force's own left-out joints carry over; the joints
//! welded under it are left out as `welded`.
//!
//! # Where each robot starts
//! A working robot starts exactly at its reported configuration and reaches a node of the cost
//! model along geometry the plan in force already checked (`start::lead`): the rest of its
//! air move (that joint stays its first task), back out of its approach (that joint first),
//! out of its retract to the approach point, the rest of its move home; a straight step to a
//! node it stands at is cut to at most `start::LEAD_STEP` rad.
//!
//! # Frozen robots
//! Each robot out of the cell is in the new plan with its frozen configuration as start and
//! an empty part, and in [`Plan::frozen`]. A joint whose approach or weld configuration for a
//! robot comes within the core's `margin(0, v_frozen) + hysteresis` of a frozen robot's
//! capsules is not given to that robot, and a move whose samples come that close is not used
//! (other orders are tried; a joint that cannot be connected is left out with the reason).
//!
//! # The version
//! The coordinator raises its plan version once for each robot it declares out, also for a
//! robot lost while the planner runs (it then asks anew, for the version after): the new plan
//! is `in_force.version` plus the robots out now that were not out under the plan in force
//! (at least one).
//!
//! # Allocation and the check
//! Working robots keep their own remaining welds; the others' go to the working robots that
//! reach them, min-max on the robots' finishing times (`order::allocate`). Each robot's
//! remaining joints are sequenced from its node to home on the cost model's moves (the move
//! store makes the moves of the plan in force cheap; moves not known are planned). The plan is
//! simulated under the coordinator's core with the frozen robots frozen: with two or more
//! working robots that fails under the reactive rules alone, again with the working robots'
//! planned waits ([`crate::cellplan::planned_gates`]). Only if
//! that plan is not safe are other candidates made and simulated the same way, in batches
//! until one holds a safe plan (`candidates`): other orders per robot and another
//! allocation; head starts (one working robot goes first, the others held at their starts
//! until its first or second weld has ended); every mix of two robots' orders. The fastest
//! safe candidate of the first batch with one wins; with none, the error names the two
//! robots, their joints and the time where the last candidate failed.

mod candidates;
mod frozen;
mod order;
pub mod start;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_proto::plan::{FrozenRobot, LeftOut, Plan, RobotPlan, Task, Waypoint};
use weldcell_proto::replan::{ReplanRequest, Standing};
use weldcell_safety::Timeline;

use crate::costs::{CostModel, CostParams, Node};
use crate::simulate::Prediction;
use frozen::Obstacles;
use order::Checked;
pub use start::{Lead, ON_PATH_TOLERANCE};

/// Why no replan was made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplanError {
    /// The request does not fit the plan in force or the cell.
    #[error("replan request: {0}")]
    Request(String),
    /// Moves could not be planned.
    #[error("cost model: {0}")]
    Costs(String),
    /// No safe plan of the remaining welds.
    #[error("no safe replan: {0}")]
    Unsafe(String),
}

/// A weld given to another robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Moved {
    /// Joint id.
    pub joint: String,
    /// The robot out of the cell (or whose robot may no longer weld it) it was planned for.
    pub from: String,
    /// The working robot that welds it now.
    pub to: String,
}

/// Where the replan's time went (s, wall).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReplanTiming {
    /// The cost model: the store read, moves planned on demand.
    pub cost_model_s: f64,
    /// Allocation and sequencing (the frozen-robot checks included): the step's wall time
    /// less the moves planned on demand (counted in the cost model's time; summed over the
    /// threads that planned them, so never below 0 here).
    pub sequencing_s: f64,
    /// The simulation under the core (and the gates, if needed).
    pub simulation_s: f64,
    /// All of it.
    pub total_s: f64,
    /// Moves (unordered pairs) planned now.
    pub moves_planned: usize,
    /// Moves read from the store.
    pub moves_reused: usize,
}

/// A replan: the new plan and what happened to the welds.
#[derive(Clone, Debug)]
pub struct Replanned {
    /// The plan of the next version.
    pub plan: Plan,
    /// Welds done before the replan (joint ids).
    pub done: Vec<String>,
    /// Welds moved from a robot out of the cell to a working one.
    pub moved: Vec<Moved>,
    /// Each working robot's lead-in: where it stood.
    pub starts: Vec<(String, String)>,
    /// The new plan's simulation under the core.
    pub prediction: Prediction,
    /// Whether the plan carries gates.
    pub gated: bool,
    /// Where the time went.
    pub timing: ReplanTiming,
}

/// One robot of the plan in force at the replan.
struct Now<'a> {
    r: usize,
    rp: &'a RobotPlan,
    status: Standing,
    q: Joints,
    progress: f64,
    speed: f64,
}

/// Replans the rest of the run of `in_force` for `cell` after `req` (see the module doc), on
/// the cost model of `p` with its move store in `cache` (as `weldcell plan` uses them). The
/// new plan's version is `in_force.version` plus one for each robot out now that was not out
/// under `in_force` (at least one): the coordinator raises its version once per robot it
/// declares out, also while a replan is under way.
pub fn replan(
    cell: &Cell,
    in_force: &Plan,
    req: &ReplanRequest,
    p: &CostParams,
    cache: &Path,
) -> Result<Replanned, ReplanError> {
    let t0 = Instant::now();
    let bad = |m: String| Err(ReplanError::Request(m));
    if req.plan_version != in_force.version {
        return bad(format!(
            "for plan version {}, but the plan in force is version {}",
            req.plan_version, in_force.version
        ));
    }
    if req.cell_hash != in_force.cell_hash || in_force.cell_hash != cell.hash {
        return bad("for another cell than the plan in force".into());
    }
    if let Some(x) =
        req.robots.iter().find(|x| !in_force.robots.iter().any(|rp| rp.robot == x.robot))
    {
        return bad(format!("unknown robot '{}': not a robot of the plan in force", x.robot));
    }
    let tm = in_force.time_model;
    let mut now: Vec<Now> = Vec::new();
    for rp in &in_force.robots {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else {
            return bad(format!("the plan's robot '{}' is not in the cell", rp.robot));
        };
        let Some(x) = req.robots.iter().find(|x| x.robot == rp.robot) else {
            return bad(format!("robot '{}' of the plan in force is missing", rp.robot));
        };
        let was_frozen = in_force.frozen.iter().any(|f| f.robot == rp.robot);
        if was_frozen && x.status == Standing::Working {
            return bad(format!(
                "robot '{}' is out of the cell under the plan in force and cannot work",
                rp.robot
            ));
        }
        now.push(Now { r, rp, status: x.status, q: x.q, progress: x.progress, speed: x.speed });
    }
    if !now.iter().any(|x| x.status == Standing::Working) {
        return bad("no robot is working: nobody to weld the rest".into());
    }
    let joint_ix = |id: &str| cell.joints.iter().position(|j| j.id == id);

    // What is done, interrupted and left to do.
    let mut left_out: Vec<LeftOut> = in_force.left_out.clone();
    let mut done: Vec<String> = Vec::new();
    let mut remaining: Vec<Vec<usize>> = Vec::new();
    for x in &now {
        let line = Timeline::new(cell, x.r, x.rp, tm);
        let dwells = line.weld_dwells();
        let mut rest = Vec::new();
        for (t, &(a, e)) in x.rp.tasks.iter().zip(&dwells) {
            let Some(j) = joint_ix(&t.joint) else {
                return bad(format!("the plan's joint '{}' is not in the cell", t.joint));
            };
            let started = x.progress > a + 1e-9;
            if e <= x.progress + 1e-6 || (started && x.status == Standing::Working) {
                done.push(t.joint.clone());
                left_out.push(LeftOut { joint: t.joint.clone(), reason: "welded".into() });
            } else if started {
                left_out.push(LeftOut { joint: t.joint.clone(), reason: "interrupted".into() });
            } else {
                rest.push(j);
            }
        }
        if x.status == Standing::Working {
            let (at, _) = line.at(x.progress);
            let off = (0..6).map(|i| (at[i] - x.q[i]).abs()).fold(0.0, f64::max);
            if off > ON_PATH_TOLERANCE {
                return bad(format!(
                    "robot '{}' is reported {off:.3} rad from where its plan puts it at progress {:.3} s (at most {ON_PATH_TOLERANCE})",
                    x.rp.robot, x.progress
                ));
            }
        }
        remaining.push(rest);
    }

    // The frozen robots: those of the plan in force, then the ones out now.
    let mut frozen_list: Vec<FrozenRobot> = in_force.frozen.clone();
    for x in now.iter().filter(|x| x.status != Standing::Working) {
        if !frozen_list.iter().any(|f| f.robot == x.rp.robot) {
            frozen_list.push(FrozenRobot {
                robot: x.rp.robot.clone(),
                q: x.q,
                speed: x.speed,
                why: x.status.name().to_string(),
            });
        }
    }
    let obstacles = Obstacles::new(cell, &frozen_list);
    let newly_out = frozen_list.len() - in_force.frozen.len();
    let version = in_force.version + (newly_out as u32).max(1);

    // Each working robot's lead-in.
    let working: Vec<usize> =
        (0..now.len()).filter(|&k| now[k].status == Standing::Working).collect();
    let mut leads: Vec<Lead> = Vec::new();
    let mut blocked_first = Vec::new();
    for &k in &working {
        let x = &now[k];
        let mut l = start::lead(cell, x.r, x.rp, tm, x.q, x.progress)
            .map_err(|e| ReplanError::Request(format!("robot '{}': {e}", x.rp.robot)))?;
        if let Some(c) = obstacles.along_lead(cell, x.r, &l.path) {
            return Err(ReplanError::Unsafe(format!(
                "robot '{}' {}: its way onto the plan's paths comes {c}",
                x.rp.robot, l.place
            )));
        }
        if let Some(j) = l.first
            && let Some(why) = obstacles.joint(cell, x.r, j)
        {
            // It goes to the approach point, but does not weld there.
            left_out.push(LeftOut {
                joint: cell.joints[j].id.clone(),
                reason: format!("unreachable: {}: {why}", x.rp.robot),
            });
            blocked_first.push(j);
            l.first = None;
        }
        leads.push(l);
    }

    // The cost model, from the store.
    let t1 = Instant::now();
    let (mut engine, _unused) = crate::costs::engine(cell, p, cache);
    let mut model = engine.model().map_err(|e| ReplanError::Costs(e.to_string()))?;
    let mut cost_model_s = t1.elapsed().as_secs_f64();

    // Who may weld what: reach, and clear of the frozen robots.
    let t2 = Instant::now();
    let mut why_not: BTreeMap<(usize, usize), String> = BTreeMap::new();
    for &j in remaining.iter().flatten() {
        for (w, &k) in working.iter().enumerate() {
            let r = now[k].r;
            let why = match &cell.reach[j][r] {
                Err(e) => e.to_string(),
                Ok(_) => obstacles.joint(cell, r, j).unwrap_or_default(),
            };
            why_not.insert((j, w), why);
        }
    }
    let can = |j: usize, w: usize| why_not.get(&(j, w)).is_some_and(|x| x.is_empty());
    let mut own: Vec<Vec<usize>> = vec![Vec::new(); working.len()];
    let mut orphans: Vec<(usize, Vec<usize>, String)> = Vec::new();
    for (k, rest) in remaining.iter().enumerate() {
        let wk = working.iter().position(|&w| w == k);
        for &j in rest {
            if blocked_first.contains(&j) {
                continue;
            }
            if let Some(wk) = wk {
                if leads[wk].first == Some(j) {
                    continue;
                }
                if can(j, wk) {
                    own[wk].push(j);
                    continue;
                }
            }
            let cands: Vec<usize> = (0..working.len()).filter(|&w| can(j, w)).collect();
            if cands.is_empty() {
                let reasons: Vec<String> = (0..working.len())
                    .map(|w| {
                        format!(
                            "{}: {}",
                            now[working[w]].rp.robot,
                            why_not.get(&(j, w)).cloned().unwrap_or_default()
                        )
                    })
                    .collect();
                left_out.push(LeftOut {
                    joint: cell.joints[j].id.clone(),
                    reason: format!("unreachable: {}", reasons.join("; ")),
                });
            } else {
                orphans.push((j, cands, now[k].rp.robot.clone()));
            }
        }
    }
    let starts: Vec<Node> = leads.iter().map(|l| l.first.map_or(l.node, Node::Joint)).collect();
    let base: Vec<f64> =
        working.iter().zip(&leads).map(|(&k, l)| start::lead_time(cell, now[k].r, l, tm)).collect();
    let mut checked = Checked::default();
    let rs: Vec<usize> = working.iter().map(|&k| now[k].r).collect();
    let orphan_sets: Vec<(usize, Vec<usize>)> =
        orphans.iter().map(|(j, c, _)| (*j, c.clone())).collect();
    let sets = order::allocate(&model, &checked, &rs, &starts, &base, &own, &orphan_sets);

    // The final orders, every move planned and clear.
    let mut orders: Vec<Vec<usize>> = Vec::new();
    let before = engine.timing().moves_s + engine.timing().grid_s;
    for (w, set) in sets.iter().enumerate() {
        let (ord, dropped) = order::finalize(
            cell,
            &mut engine,
            &mut model,
            &mut checked,
            &obstacles,
            rs[w],
            starts[w],
            set,
        )
        .map_err(ReplanError::Unsafe)?;
        for (j, why) in dropped {
            left_out.push(LeftOut {
                joint: cell.joints[j].id.clone(),
                reason: format!("unreachable: {why}"),
            });
        }
        orders.push(ord);
    }
    let on_demand = engine.timing().moves_s + engine.timing().grid_s - before;
    cost_model_s += on_demand;
    // The moves planned on demand are timed per thread and summed: on several cores their sum
    // can exceed this step's wall time, of which sequencing then had none worth counting.
    let sequencing_s = (t2.elapsed().as_secs_f64() - on_demand).max(0.0);

    // The plan file of each working robot's order.
    let build = |model: &CostModel, orders: &[Vec<usize>]| -> Result<Plan, ReplanError> {
        let mut robots = Vec::new();
        for (k, x) in now.iter().enumerate() {
            match working.iter().position(|&w| w == k) {
                Some(w) => robots.push(part(cell, model, x.r, x.q, &leads[w], &orders[w])?),
                None => {
                    let q = frozen_list.iter().find(|f| f.robot == x.rp.robot).map_or(x.q, |f| f.q);
                    robots.push(RobotPlan {
                        robot: x.rp.robot.clone(),
                        start: q,
                        tasks: Vec::new(),
                        end: Vec::new(),
                        gates: Vec::new(),
                        lead_in: 0,
                    })
                }
            }
        }
        Ok(Plan {
            robots,
            predicted_cell_time: 0.0,
            version,
            frozen: frozen_list.clone(),
            left_out: left_out.clone(),
            ..in_force.clone()
        })
    };

    // The check under the core: the first plan, then (if it is not safe) the other candidates.
    let t3 = Instant::now();
    let mut more_moves_s = 0.0;
    let first =
        candidates::check(cell, build(&model, &orders)?, &working).map_err(ReplanError::Request)?;
    let mut tries = 1;
    let (mut plan, prediction, gated) = match first {
        Ok(x) => x,
        Err(failed) => {
            let before = engine.timing().moves_s + engine.timing().grid_s;
            let batches = candidates::other_orders(
                cell,
                &mut engine,
                &mut model,
                &mut checked,
                &obstacles,
                &rs,
                &starts,
                &orders,
                &own,
                &leads,
                &orphan_sets,
            );
            more_moves_s = engine.timing().moves_s + engine.timing().grid_s - before;
            cost_model_s += more_moves_s;
            let mut best: Option<(Plan, Prediction, bool, Vec<Vec<usize>>)> = None;
            let first_plan = build(&model, &orders)?;
            let mut last = (first_plan.clone(), failed);
            let heads = candidates::head_starts(cell, &first_plan, &working);
            let mut batches: Vec<Vec<(Vec<Vec<usize>>, Plan)>> = batches
                .into_iter()
                .map(|b| {
                    b.into_iter()
                        .map(|o| build(&model, &o).map(|p| (o, p)))
                        .collect::<Result<Vec<_>, _>>()
                })
                .collect::<Result<Vec<_>, _>>()?;
            batches.insert(1, heads.into_iter().map(|p| (orders.clone(), p)).collect());
            for batch in batches {
                let (batch, plans): (Vec<_>, Vec<_>) = batch.into_iter().unzip();
                tries += plans.len();
                let checks = candidates::check_all(cell, plans.clone(), &working);
                for ((res, o), pl) in checks.into_iter().zip(batch).zip(plans) {
                    match res.map_err(ReplanError::Request)? {
                        Ok((pl, pr, g)) => {
                            if best.as_ref().is_none_or(|b| pr.cell_time < b.1.cell_time) {
                                best = Some((pl, pr, g, o));
                            }
                        }
                        Err(pr) => last = (pl, pr),
                    }
                }
                if best.is_some() {
                    break;
                }
            }
            match best {
                Some((pl, pr, g, o)) => {
                    orders = o;
                    let gated = g || pl.robots.iter().any(|rp| !rp.gates.is_empty());
                    (pl, pr, gated)
                }
                None => {
                    return Err(ReplanError::Unsafe(candidates::unsafe_error(
                        cell, &last.0, tries, &last.1,
                    )));
                }
            }
        }
    };
    let mut moved = Vec::new();
    for (j, _, from) in &orphans {
        if let Some(w) = orders.iter().position(|o| o.contains(j)) {
            moved.push(Moved {
                joint: cell.joints[*j].id.clone(),
                from: from.clone(),
                to: now[working[w]].rp.robot.clone(),
            });
        }
    }
    plan.predicted_cell_time = prediction.cell_time;
    let simulation_s = t3.elapsed().as_secs_f64() - more_moves_s;
    let t4 = Instant::now();
    let _ = engine.save();
    cost_model_s += t4.elapsed().as_secs_f64();
    let timing = engine.timing();
    let starts = working
        .iter()
        .zip(&leads)
        .map(|(&k, l)| (now[k].rp.robot.clone(), l.place.clone()))
        .collect();
    Ok(Replanned {
        plan,
        done,
        moved,
        starts,
        prediction,
        gated,
        timing: ReplanTiming {
            cost_model_s,
            sequencing_s,
            simulation_s,
            total_s: t0.elapsed().as_secs_f64(),
            moves_planned: timing.planned,
            moves_reused: timing.reused,
        },
    })
}

/// Working robot `r`'s part: from `q` along its lead-in, its first joint if it keeps one, then
/// `order` on the cost model's moves, then home.
fn part(
    cell: &Cell,
    model: &crate::costs::CostModel,
    r: usize,
    q: Joints,
    lead: &Lead,
    order: &[usize],
) -> Result<RobotPlan, ReplanError> {
    let robot = &cell.robots[r];
    let rc = &model.robots[r];
    let wp = |q: &Joints| {
        let p = robot.tcp(q).translation.vector;
        Waypoint { tcp: [p.x, p.y, p.z], q: *q }
    };
    let task = |j: usize, path: &[Joints], reversal_before: bool| -> Result<Task, ReplanError> {
        let x = cell.reach[j][r].as_ref().map_err(|e| {
            ReplanError::Unsafe(format!("{} cannot weld '{}': {e}", robot.id, cell.joints[j].id))
        })?;
        Ok(Task {
            joint: cell.joints[j].id.clone(),
            reversal_before,
            path: path.iter().map(wp).collect(),
            approach_q: x.approach,
            weld_q: x.weld.q,
        })
    };
    let join = |pending: &mut Vec<Joints>, samples: &[Joints]| -> Vec<Joints> {
        let mut out = std::mem::take(pending);
        if out.is_empty() {
            out.extend_from_slice(samples);
        } else {
            out.extend_from_slice(&samples[1.min(samples.len())..]);
        }
        out
    };
    let mut tasks = Vec::new();
    let mut pending = lead.path.clone();
    let mut prev = lead.node;
    if let Some(j) = lead.first {
        tasks.push(task(j, &pending, false)?);
        pending.clear();
        prev = Node::Joint(j);
    }
    for &j in order {
        let e = rc.edge(prev, Node::Joint(j)).ok_or_else(|| {
            ReplanError::Unsafe(format!("{}: no move to joint '{}'", robot.id, cell.joints[j].id))
        })?;
        let reversal =
            matches!(prev, Node::Joint(i) if cell.joints[i].group != cell.joints[j].group);
        let path = join(&mut pending, &e.samples);
        tasks.push(task(j, &path, reversal)?);
        prev = Node::Joint(j);
    }
    let end = if prev == Node::Home {
        if pending.len() > 1 { pending.clone() } else { Vec::new() }
    } else {
        let e = rc
            .edge(prev, Node::Home)
            .ok_or_else(|| ReplanError::Unsafe(format!("{}: no move home", robot.id)))?;
        join(&mut pending, &e.samples)
    };
    // The way back out of a joint, if the lead-in begins with one.
    let first_len = tasks.first().map_or(end.len(), |t: &Task| t.path.len());
    let lead_in =
        if lead.at_joint >= 2 && lead.at_joint <= first_len { lead.at_joint as u32 } else { 0 };
    Ok(RobotPlan {
        robot: robot.id.clone(),
        start: q,
        tasks,
        end: end.iter().map(wp).collect(),
        gates: Vec::new(),
        lead_in,
    })
}
