//! Cells of one robot, or of three and more: allocation over every robot, each robot
//! sequenced on its own, the candidates checked under the coordinator's safety core.
//!
//! # Model
//! As for two robots ([`super`]): each robot's work is a closed tour from its home through
//! its joints; the cell time is the longest robot's time, waits included; the balance rule is
//! max − min < Tc.
//!
//! # Allocation
//! A joint goes only to the robots that reach it with a feasible move from home. Its pose
//! group goes, as the paper's split does, to the robot nearest in time from home for most of
//! the group's joints (each joint that robot cannot do goes to its own nearest). Then a
//! min-max descent: move one joint off the robot that finishes last to any other robot that
//! can do it, the move that lowers the longest tour most (tours re-sequenced by 2-opt +
//! Or-opt; ties by the sum of all tours), until no move helps. A second variant keeps every
//! pair of joints whose approach points lie within d_safe + 0.1 m on one robot (the guns
//! cannot be at both at once), taken from the descent's allocation in joint order.
//!
//! # Sequencing and the check
//! Each robot of each variant is sequenced by GC-PSO on its travel time (seeded; the job
//! list runs on the cores and is reduced in a fixed order), and by the local search alone;
//! both candidates are simulated under the coordinator's core and the fastest safe one wins.
//! With three robots and more every candidate carries the planned waits of its zones
//! ([`crate::zones`]: every conflict of every pair passed one robot at a time, in one order
//! for the whole cell, so no interleaving of the robots' progress holds them all), and is
//! simulated with them. A variant whose candidates all deadlock or violate is sequenced again
//! with another seed, up to [`MANY_TRIES`] times. When no variant is safe, the error names the
//! two robots and the joints where the last candidate failed, or the robots whose conflicts no
//! order passes.
//!
//! # Rebalancing with the waits
//! The descent sees travel, not the zones' waits. [`rebalance`] then moves one joint at a time
//! from the robot that finishes last (simulated) to one that finishes first, each move
//! simulated with its own zones, while the simulated cell time falls.

use weldcell_model::Cell;
use weldcell_proto::plan::TimeModel;

use super::sequencing::{quick, sequence};
use super::{CellPlan, PlanError, PlanParams, RobotTour, SEEDS_PER_SPLIT};
use super::{plan_file, tour_stats};
use crate::costs::{CostModel, Node};
use crate::simulate::Prediction;
use crate::tsp::Params;

/// The most robots a cell may plan: FANUC's eight motion groups per controller; the status
/// sample carries as many.
pub const MAX_PLANNED_ROBOTS: usize = weldcell_proto::status::MAX_ROBOTS;

/// Which robots can do each joint (`can[j][r]`), or the first joint no robot can do, with
/// every robot's reason.
pub(super) fn reachable(cell: &Cell, costs: &CostModel) -> Result<Vec<Vec<bool>>, PlanError> {
    let n = cell.robots.len().min(costs.robots.len());
    let mut can = Vec::with_capacity(cell.joints.len());
    for j in 0..cell.joints.len() {
        let row: Vec<bool> =
            (0..n).map(|r| costs.robots[r].edge(Node::Home, Node::Joint(j)).is_some()).collect();
        if !row.iter().any(|&c| c) {
            let reasons: Vec<String> = (0..n)
                .map(|r| {
                    let why = match &cell.reach[j][r] {
                        Err(e) => e.to_string(),
                        Ok(_) => costs.robots[r]
                            .infeasible
                            .iter()
                            .find(|e| e.to == Node::Joint(j))
                            .map_or("no collision-free move from home".to_string(), |e| {
                                e.reason.clone()
                            }),
                    };
                    format!("{}: {why}", cell.robots[r].id)
                })
                .collect();
            return Err(PlanError::NoRobot {
                joint: cell.joints[j].id.clone(),
                reasons: reasons.join("; "),
            });
        }
        can.push(row);
    }
    Ok(can)
}

/// Each robot's joints in `side` (`side[j]` is joint `j`'s robot), in joint order.
fn assigned(side: &[usize], n: usize) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); n];
    for (j, &r) in side.iter().enumerate() {
        out[r].push(j);
    }
    out
}

/// A relocation in the descent: its (makespan, sum) key, the joint, the robot it goes to, and
/// the two robots' new times.
type Relocation = ((f64, f64), usize, usize, f64, f64);

/// The allocation variants of `cell`'s joints over all its robots (see the module doc).
pub(super) fn allocate(cell: &Cell, costs: &CostModel) -> Result<Vec<Vec<usize>>, PlanError> {
    let mut can = reachable(cell, costs)?;
    let n = cell.robots.len().min(costs.robots.len());
    // A joint whose approach or weld pose comes within the hold margin of another robot
    // standing at its home goes to a robot that welds it clear of every home, where one does:
    // the others stand at home before and after their work, and one robot parked in another's
    // path at both ends of its work leaves no order through the zone.
    let cfg = weldcell_safety::Config::for_cell(cell);
    let clear_of_homes = |j: usize, r: usize| {
        let Ok(reach) = &cell.reach[j][r] else { return false };
        (0..n).filter(|&o| o != r).all(|o| {
            let home = cell.robots[o].home;
            [reach.approach, reach.weld.q].iter().all(|q| {
                cell.robot_clearance(r, q, o, &home).robot.distance
                    >= cfg.margin(0.0, 0.0) + cfg.hysteresis
            })
        })
    };
    for (j, row) in can.iter_mut().enumerate() {
        let clear: Vec<bool> = (0..n).map(|r| row[r] && clear_of_homes(j, r)).collect();
        if clear.iter().any(|&c| c) {
            *row = clear;
        }
    }
    let home_time = |r: usize, j: usize| {
        costs.robots[r].edge(Node::Home, Node::Joint(j)).map_or(f64::INFINITY, |e| e.time)
    };
    let nearest = |j: usize| -> usize {
        (0..n)
            .filter(|&r| can[j][r])
            .min_by(|&a, &b| home_time(a, j).total_cmp(&home_time(b, j)))
            .expect("every joint has a robot: checked above")
    };
    // By pose group: the robot nearest for most of the group's joints.
    let mut side: Vec<usize> = (0..cell.joints.len()).map(nearest).collect();
    let mut groups: Vec<Option<String>> = cell.joints.iter().map(|j| j.group.clone()).collect();
    groups.sort();
    groups.dedup();
    for g in &groups {
        let members: Vec<usize> =
            (0..cell.joints.len()).filter(|&j| &cell.joints[j].group == g).collect();
        let mut votes = vec![0usize; n];
        for &j in &members {
            votes[nearest(j)] += 1;
        }
        let owner = (0..n).max_by_key(|&r| (votes[r], std::cmp::Reverse(r))).unwrap_or(0);
        for &j in &members {
            side[j] = if can[j][owner] { owner } else { nearest(j) };
        }
    }
    // The min-max descent.
    let time = |r: usize, joints: &[usize]| quick(&costs.robots[r], joints).1;
    let mut tours = assigned(&side, n);
    let mut t: Vec<f64> = (0..n).map(|r| time(r, &tours[r])).collect();
    let key = |t: &[f64]| (t.iter().copied().fold(0.0, f64::max), t.iter().sum::<f64>());
    loop {
        let slow = (0..n).max_by(|&a, &b| t[a].total_cmp(&t[b]).then(b.cmp(&a))).unwrap_or(0);
        let now = key(&t);
        // (key, joint, receiving robot, the two new times)
        let mut best: Option<Relocation> = None;
        for (i, &j) in tours[slow].iter().enumerate() {
            let mut rest = tours[slow].clone();
            rest.remove(i);
            let t_rest = time(slow, &rest);
            for r in (0..n).filter(|&r| r != slow && can[j][r]) {
                let mut more = tours[r].clone();
                more.push(j);
                more.sort_unstable();
                let t_more = time(r, &more);
                let mut t2 = t.clone();
                t2[slow] = t_rest;
                t2[r] = t_more;
                let k = key(&t2);
                let better = k.0 < now.0 - 1e-9 || (k.0 <= now.0 + 1e-9 && k.1 < now.1 - 1e-9);
                if better && best.as_ref().is_none_or(|b| k < b.0) {
                    best = Some((k, j, r, t_rest, t_more));
                }
            }
        }
        let Some((_, j, r, t_rest, t_more)) = best else { break };
        side[j] = r;
        tours = assigned(&side, n);
        t[slow] = t_rest;
        t[r] = t_more;
    }
    // The variants with close joints on one robot: within d_safe + 0.1 m, then twice and
    // three times that.
    let mut variants = vec![side.clone()];
    for k in 1..=3 {
        let reach = k as f64 * (cell.process.d_safe + 0.1);
        let mut close = side.clone();
        for i in 0..close.len() {
            for j in i + 1..close.len() {
                let d = (cell.approach_point(i) - cell.approach_point(j)).norm();
                if close[j] != close[i] && can[j][close[i]] && d < reach {
                    close[j] = close[i];
                }
            }
        }
        if !variants.contains(&close) {
            variants.push(close);
        }
    }
    // Note the moves the variants' tours use and the model does not know (a lazy model plans
    // them before the sequencing).
    for v in &variants {
        for (r, joints) in assigned(v, n).iter().enumerate() {
            costs.complete(r, &quick(&costs.robots[r], joints).0);
        }
    }
    Ok(variants)
}

/// One candidate's plan before simulation.
pub(super) fn unsimulated(cell: &Cell, costs: &CostModel, orders: &[Vec<usize>]) -> CellPlan {
    let tours: Vec<RobotTour> =
        orders.iter().enumerate().map(|(r, o)| tour_stats(cell, &costs.robots[r], r, o)).collect();
    let times: Vec<f64> = tours.iter().map(|t| t.time).collect();
    CellPlan {
        cell_time: times.iter().copied().fold(0.0, f64::max),
        balanced: spread(&times) < cell.process.balance_tolerance,
        tours,
        waits_modelled: false,
        prediction: None,
        note: None,
        gates: Vec::new(),
        coordination: None,
        estimate: None,
        conflicts: (0, 0, 0),
        simulated: 0,
    }
}

/// max − min.
pub(super) fn spread(t: &[f64]) -> f64 {
    let max = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = t.iter().copied().fold(f64::INFINITY, f64::min);
    if t.is_empty() { 0.0 } else { max - min }
}

/// An unsafe candidate: its prediction and its orders, or why its robots have no order
/// through their conflicts.
enum Failed {
    Simulated(Box<Prediction>, Vec<Vec<usize>>),
    NoOrder(String),
}

/// A variant's best safe plan, its last unsafe candidate, and the simulations it ran.
type Outcome = (Option<CellPlan>, Option<Failed>, usize);

fn run_variant(
    cell: &Cell,
    costs: &CostModel,
    side: &[usize],
    p: &PlanParams,
    seed: u64,
) -> Outcome {
    let n = cell.robots.len().min(costs.robots.len());
    let joints = assigned(side, n);
    let (mut best, mut last, mut simulated): Outcome = (None, None, 0);
    for attempt in 0..MANY_TRIES {
        let pso = Params { seed: seed.wrapping_add(attempt as u64 * 7919), ..p.pso };
        let gcpso: Vec<Vec<usize>> =
            (0..n).map(|r| sequence(&costs.robots[r], &joints[r], &pso).0).collect();
        let local: Vec<Vec<usize>> =
            (0..n).map(|r| quick(&costs.robots[r], &joints[r]).0).collect();
        let mut cands = vec![gcpso];
        if !cands.contains(&local) {
            cands.push(local);
        }
        // Every robot sweeping the part the same way along its longer side (robots that
        // work side by side keep apart), each sweep in slices of d_safe + 0.1 m along the
        // way, in both directions.
        for dir in [1.0, -1.0] {
            let sweep: Vec<Vec<usize>> = (0..n).map(|r| sweep(cell, &joints[r], dir)).collect();
            if !cands.contains(&sweep) {
                cands.push(sweep);
            }
        }
        cands.retain(|orders| (0..n).all(|r| costs.complete(r, &orders[r])));
        for orders in &cands {
            if costs.time_model == TimeModel::Paper {
                // Not executable (see the two-robot planner): travel only.
                let cp = unsimulated(cell, costs, orders);
                if best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time) {
                    best = Some(cp);
                }
                continue;
            }
            match checked(cell, costs, orders) {
                Ok(cp) => {
                    simulated += 1;
                    if best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time) {
                        best = Some(cp);
                    }
                }
                Err(f) => {
                    simulated += usize::from(matches!(f, Failed::Simulated(..)));
                    last = Some(f);
                }
            }
        }
        if best.is_some() {
            break;
        }
    }
    (best, last, simulated)
}

/// The plan of `orders` simulated under the coordinator's core (with three robots and more,
/// with its zones' planned waits), or why it is not safe.
fn checked(cell: &Cell, costs: &CostModel, orders: &[Vec<usize>]) -> Result<CellPlan, Failed> {
    let mut cp = unsimulated(cell, costs, orders);
    // Three robots and more: every conflict a zone passed in one order (no ring of waits in
    // any interleaving), simulated with those gates.
    if orders.len() >= 3 {
        cp.gates = planned_gates(cell, &plan_file(cell, costs, &cp)).map_err(|e| {
            Failed::NoOrder(format!("state with no order through the conflicts: {e}"))
        })?;
    }
    let pred = crate::simulate::simulate(cell, costs, &cp);
    if pred.deadlock || pred.violations > 0 || !pred.cell_time.is_finite() {
        return Err(Failed::Simulated(Box::new(pred), orders.to_vec()));
    }
    cp.cell_time = pred.cell_time;
    cp.balanced = spread(&pred.finish) < cell.process.balance_tolerance;
    cp.waits_modelled = true;
    cp.prediction = Some(pred);
    Ok(cp)
}

/// [`checked`], its failure in words: for a plan from an earlier one (`warm`).
pub(super) fn check(
    cell: &Cell,
    costs: &CostModel,
    orders: &[Vec<usize>],
) -> Result<CellPlan, String> {
    checked(cell, costs, orders).map_err(|e| match e {
        Failed::Simulated(p, _) if p.deadlock => "deadlock".to_string(),
        Failed::Simulated(p, _) => format!("{} violations", p.violations),
        Failed::NoOrder(why) => why,
    })
}

/// Rounds of [`rebalance`] at most, and joint moves simulated per round.
const REBALANCE_ROUNDS: usize = 12;
const REBALANCE_TRIES: usize = 6;

/// Waits included: while it shortens the simulated cell time, one joint of the robot that
/// finishes last moves to one of the robots that finish first (both robots re-sequenced by
/// the local search), tried in the order of the receiver's finish with the joint added;
/// each try is simulated with its own zones. The tours' travel alone (the allocation's
/// descent) does not see the waits the zones add. Moves a try needs and `costs` does not
/// know are planned by `extend` (a lazy model's engine) first.
pub(super) fn rebalance(
    cell: &Cell,
    costs: &mut CostModel,
    mut best: CellPlan,
    extend: &mut Extend<'_>,
) -> Result<CellPlan, PlanError> {
    if best.prediction.is_none() || best.tours.len() < 2 {
        return Ok(best);
    }
    let can = reachable(cell, costs)?;
    let n = best.tours.len();
    for _ in 0..REBALANCE_ROUNDS {
        let Some(pred) = &best.prediction else { break };
        let finish = pred.finish.clone();
        let Some(late) = (0..n).max_by(|&a, &b| finish[a].total_cmp(&finish[b])) else { break };
        let mut early: Vec<usize> = (0..n).filter(|&r| r != late).collect();
        early.sort_by(|&a, &b| finish[a].total_cmp(&finish[b]).then(a.cmp(&b)));
        let mut tries: Vec<(f64, usize, usize)> = Vec::new();
        for &j in &best.tours[late].order {
            for &r in early.iter().take(3).filter(|&&r| can[j][r]) {
                let mut more = best.tours[r].order.clone();
                more.push(j);
                let added = quick(&costs.robots[r], &more).1 - best.tours[r].time;
                tries.push((finish[r] + added, j, r));
            }
        }
        tries.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let mut better = None;
        for &(_, j, r) in tries.iter().take(REBALANCE_TRIES) {
            let mut orders: Vec<Vec<usize>> = best.tours.iter().map(|t| t.order.clone()).collect();
            orders[late].retain(|&x| x != j);
            orders[r].push(j);
            for k in [late, r] {
                orders[k] = quick(&costs.robots[k], &orders[k]).0;
            }
            if !(0..n).all(|k| costs.complete(k, &orders[k])) {
                let missing = costs.take_missing();
                if missing.is_empty() {
                    continue;
                }
                extend(costs, &missing)?;
                for k in [late, r] {
                    orders[k] = quick(&costs.robots[k], &orders[k]).0;
                }
                if !(0..n).all(|k| costs.complete(k, &orders[k])) {
                    costs.take_missing();
                    continue;
                }
            }
            best.simulated += 1;
            if let Ok(cp) = checked(cell, costs, &orders)
                && cp.cell_time < best.cell_time - 1e-6
            {
                better = Some(cp);
                break;
            }
        }
        let Some(mut cp) = better else { break };
        cp.simulated = best.simulated;
        cp.note = best.note.take();
        best = cp;
    }
    Ok(best)
}

/// Plans moves a cost model does not know (a lazy model's engine), or nothing.
pub(super) type Extend<'a> = dyn FnMut(
        &mut CostModel,
        &[(usize, crate::costs::Node, crate::costs::Node)],
    ) -> Result<(), PlanError>
    + 'a;

/// The planned waits of plan file `file`: with two robots the pair's coordination diagram's
/// ([`crate::coordination::coordinate`]: its fastest schedule's waits), with three and more
/// every pair's conflicts as zones in one order ([`crate::zones::zone_gates`]).
pub fn planned_gates(
    cell: &Cell,
    file: &weldcell_proto::Plan,
) -> Result<Vec<weldcell_safety::Gate>, crate::zones::ZoneError> {
    if file.robots.len() <= 2 {
        return Ok(crate::coordination::coordinate(cell, file).map_or_else(Vec::new, |c| c.gates));
    }
    crate::zones::zone_gates(cell, file)
}

/// Sequencings per variant and seed at most, each with another seed, while none is safe.
pub const MANY_TRIES: usize = 3;

/// Sequences and checks every allocation variant (see the module doc) and keeps the fastest
/// safe plan.
pub(super) fn plan_variants(
    cell: &Cell,
    costs: &CostModel,
    variants: &[Vec<usize>],
    p: &PlanParams,
) -> Result<CellPlan, PlanError> {
    let jobs: Vec<(usize, u64)> = (0..variants.len())
        .flat_map(|vi| {
            (0..SEEDS_PER_SPLIT as u64).map(move |k| (vi, p.pso.seed.wrapping_add(k * 1_000_003)))
        })
        .collect();
    let results =
        super::in_parallel(&jobs, |&(vi, seed)| run_variant(cell, costs, &variants[vi], p, seed));
    let mut best: Option<CellPlan> = None;
    let mut last: Option<Failed> = None;
    let mut simulated = 0;
    for ((vi, _), (plan, unsafe_pred, sims)) in jobs.iter().zip(results) {
        simulated += sims;
        if unsafe_pred.is_some() {
            last = unsafe_pred;
        }
        if let Some(mut cp) = plan
            && best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time)
        {
            if *vi > 0 {
                cp.note = Some(
                    "joints within d_safe + 0.1 m of each other are kept on one robot: faster under the coordinator's safety rules".into(),
                );
            }
            best = Some(cp);
        }
    }
    if let Some(b) = best.as_mut() {
        b.simulated = simulated;
    }
    best.ok_or_else(|| unsafe_error(cell, jobs.len() * MANY_TRIES, last))
}

/// The error of a cell with no safe candidate: the two robots and the joints where the last
/// candidate failed.
fn unsafe_error(cell: &Cell, tries: usize, last: Option<Failed>) -> PlanError {
    let (pred, orders) = match last {
        None => return PlanError::Unsafe { tries, why: "deadlock".into() },
        Some(Failed::NoOrder(why)) => return PlanError::Unsafe { tries, why },
        Some(Failed::Simulated(pred, orders)) => (pred, orders),
    };
    let Some(c) = pred.clash else {
        let stuck: Vec<&str> = (0..orders.len())
            .filter(|&k| !pred.finish[k].is_finite())
            .map(|k| cell.robots[k].id.as_str())
            .collect();
        let why = if pred.deadlock {
            "deadlock".into()
        } else if pred.violations > 0 {
            format!("{} violations", pred.violations)
        } else {
            format!("stand: {} held until the simulation's limit", stuck.join(", "))
        };
        return PlanError::Unsafe { tries, why };
    };
    let name = |r: usize, task: Option<usize>| -> String {
        match task.and_then(|i| orders[r].get(i)) {
            Some(&j) => {
                format!("{} at or heading to joint '{}'", cell.robots[r].id, cell.joints[j].id)
            }
            None => format!("{} on its way home", cell.robots[r].id),
        }
    };
    PlanError::Unsafe {
        tries,
        why: format!(
            "{} between {} and {} at {:.2} s",
            if c.violation { "violation" } else { "deadlock" },
            name(c.robots.0, c.tasks.0),
            name(c.robots.1, c.tasks.1),
            c.t
        ),
    }
}

/// `joints` ordered along the cell's longer horizontal side (`dir` 1: ascending), in slices of
/// d_safe + 0.1 m, each slice by pose group then across.
pub(crate) fn sweep(cell: &Cell, joints: &[usize], dir: f64) -> Vec<usize> {
    let pts: Vec<_> = (0..cell.joints.len()).map(|j| cell.approach_point(j)).collect();
    let spread = |k: usize| {
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[k]), hi.max(p[k])));
        hi - lo
    };
    let (along, across) = if spread(0) >= spread(1) { (0, 1) } else { (1, 0) };
    let slice = cell.process.d_safe + 0.1;
    let key = |j: usize| {
        let s = (dir * pts[j][along] / slice).floor() as i64;
        (s, cell.joints[j].group.clone(), (pts[j][across] * 1e6).round() as i64, j)
    };
    let mut order = joints.to_vec();
    order.sort_by_key(|&j| key(j));
    order
}
