//! The dual-robot plan (the paper's §5.4): split the weld joints between the robots, sequence
//! each robot with GC-PSO (on swap sequences, [`Algorithm::GcPso`]) on the cost
//! model, balance the robots' times, and write the plan.
//!
//! # Model
//! Each robot's work is a closed tour from its home pose through its joints and back. Its time
//! T is the sum of the cost model's move times (travel at v, the 2 s reversal where the gun
//! pose group changes, approach, retract and the 0.5 s weld at each joint). The cell time is
//! max(T1, T2); the balance rule is |T1 − T2| < Tc.
//!
//! # Split
//! A joint only one robot reaches goes to it. The others start with the robot whose home is
//! nearer in time, taken by pose group as the paper does (a group goes where most of its joints
//! are nearer), so that pose changes stay few. Then a descent on the split: move one shared
//! joint off the robot that finishes last when that lowers the cell time *with waits* (tours
//! re-sequenced by 2-opt + Or-opt, then walked against each other through the conflict table,
//! [`crate::conflicts`]), until no move helps. Two more split variants give every pair of
//! joints whose approach points lie within d_safe + 0.1 m to one robot (r1, then r2).
//!
//! # Sequencing with waits
//! Per split, `coordinate` sequences the robots in turn with GC-PSO (local search on,
//! population 100, 500 iterations, seeded) whose fitness is the conflict walk's cell time
//! against the other robot's current order — the waits come from the precomputed conflict
//! table of the two robots' segments, O(segments) per evaluation — for
//! [`COORDINATION_ROUNDS`] rounds. Its elites, and the travel-only sequencing for comparison,
//! are the candidates.
//!
//! # Exact check
//! Every candidate is simulated under the coordinator's own safety core without gates (the
//! reactive rules alone; ~0.1 s each) and ranked; the best gets the coordination diagram's
//! gates ([`crate::coordination`], ~1.5 s) and is simulated again, and keeps its gates only if
//! they make it faster. A candidate that deadlocks or violates is never chosen; if no candidate
//! of a split is safe, it is re-sequenced with another seed (up to [`SEQUENCE_TRIES`]). Of the
//! splits' safe plans the fastest wins: its cell time is the simulated one, waits included.
//!
//! # Seeds and threads
//! Each split variant is sequenced with [`SEEDS_PER_SPLIT`] GC-PSO seeds (one run of the
//! swarm on one split lands within about ±10 % of the others, depending on its seed), and
//! its best safe plan stands for it. The (variant, seed) jobs are independent and run on
//! the cores (a worker per core takes the next job); they are reduced in a fixed order, so the plan is the same on any
//! number of cores.
//!
//! [`Algorithm::GcPso`]: crate::tsp::Algorithm::GcPso

mod checks;
mod lazy;
mod many;
pub(crate) use many::sweep;
mod output;
mod sequencing;
mod warm;

use weldcell_model::Cell;
use weldcell_proto::plan::TimeModel;

use crate::conflicts::{Conflicts, Walk};
use crate::costs::{CostModel, Node, RobotCosts};
use crate::tsp::Params;
use checks::{Checks, check_two, unsimulated_two};
use sequencing::{coordinate, quick, score, sequence};

pub use lazy::{LAZY_ROUNDS, SPLIT_ROUNDS, plan_lazily};
pub use many::{MAX_PLANNED_ROBOTS, planned_gates};
pub use output::{plan_file, summary};
pub use warm::{FromPrior, Prior, plan_from};

/// Why a cell cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// Every sequencing tried ends, under the coordinator's safety core, in a deadlock or a
    /// violation.
    #[error(
        "no safe plan: all {tries} sequencings tried end in a {why} under the coordinator's safety rules"
    )]
    Unsafe {
        /// Sequencings tried.
        tries: usize,
        /// What went wrong in the last one.
        why: String,
    },
    /// The cell has no robot, or more than [`MAX_PLANNED_ROBOTS`].
    #[error("the cell has {0} robots; weldcell plans 1 to {MAX_PLANNED_ROBOTS} robots per cell")]
    Robots(usize),
    /// No robot reaches a joint with a feasible move from home.
    #[error("joint '{joint}': no robot can weld it ({reasons})")]
    NoRobot {
        /// Joint id.
        joint: String,
        /// Each robot's reason, `id: reason`, separated by `; `.
        reasons: String,
    },
    /// Moves the sequencing asked for could not be planned.
    #[error("cost model: {0}")]
    Costs(String),
    /// A joint has no feasible move from or to some robot's other nodes.
    #[error(
        "joint '{joint}': robot {robot} reaches it but no collision-free move connects it ({reason})"
    )]
    Disconnected {
        /// Joint id.
        joint: String,
        /// Robot id.
        robot: String,
        /// Why.
        reason: String,
    },
}

/// One robot's part of the plan.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotTour {
    /// Robot index.
    pub robot: usize,
    /// Joint indices in welding order.
    pub order: Vec<usize>,
    /// Tour time home → joints → home (s).
    pub time: f64,
    /// TCP travel (m).
    pub length: f64,
    /// Of which obstacle-avoidance detours (m).
    pub detour: f64,
    /// Gun reversals (pose-group changes).
    pub reversals: usize,
}

/// The dual-robot plan.
#[derive(Clone, Debug, PartialEq)]
pub struct CellPlan {
    /// Both tours.
    pub tours: Vec<RobotTour>,
    /// max over robots of the tour time (s).
    pub cell_time: f64,
    /// Whether the balance rule |T1 − T2| < Tc holds.
    pub balanced: bool,
    /// Whether `cell_time` includes predicted waits (see the module doc).
    pub waits_modelled: bool,
    /// The simulation under the coordinator's safety core, if run.
    pub prediction: Option<crate::simulate::Prediction>,
    /// Why the chosen split is not the balanced one, if it is not.
    pub note: Option<String>,
    /// The planned waits from the coordination diagram ([`crate::coordination`]), which the
    /// plan file carries and the coordinator enforces.
    pub gates: Vec<weldcell_safety::Gate>,
    /// The diagram's share of blocked states and its schedule's cell time (s), if one passed.
    pub coordination: Option<(f64, f64)>,
    /// The conflict walk's estimate for this plan ([`crate::conflicts`]): cell time with
    /// waits (s) and waits; `None` where a move is missing.
    pub estimate: Option<(f64, u32)>,
    /// The conflict table when the plan was chosen: pairs judged conflicting, pairs judged
    /// (on demand), and item pairs in the table ([`Conflicts::judged`]).
    pub conflicts: (usize, usize, usize),
    /// Candidate plans simulated exactly to choose this one.
    pub simulated: usize,
}

/// The planner's settings.
#[derive(Clone, Copy, Debug)]
pub struct PlanParams {
    /// GC-PSO run for the final tours.
    pub pso: Params,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams { pso: Params { pop: 100, iters: 500, seed: 1, local_search: true } }
    }
}

/// Candidates of a split that get gates and the exact simulation, best by the reactive
/// simulation first, until one is safe.
pub const GATED_TRIES: usize = 3;

/// GC-PSO seeds per split variant (the plan's seed, then seed + k · 1 000 003); the best safe
/// plan of them is the variant's.
pub const SEEDS_PER_SPLIT: usize = 2;

/// Rounds of the robot-by-robot coordinated sequencing (see the module doc).
pub const COORDINATION_ROUNDS: usize = 2;

fn tour_stats(cell: &Cell, rc: &RobotCosts, r: usize, order: &[usize]) -> RobotTour {
    let mut nodes = vec![Node::Home];
    nodes.extend(order.iter().map(|&j| Node::Joint(j)));
    nodes.push(Node::Home);
    let (mut time, mut length, mut detour, mut reversals) = (0.0, 0.0, 0.0, 0);
    for w in nodes.windows(2) {
        if let Some(e) = rc.edge(w[0], w[1]) {
            time += e.time;
            length += e.length;
            detour += e.detour;
        }
        if let (Node::Joint(a), Node::Joint(b)) = (w[0], w[1])
            && cell.joints[a].group != cell.joints[b].group
        {
            reversals += 1;
        }
    }
    RobotTour { robot: r, order: order.to_vec(), time, length, detour, reversals }
}

/// Plans `cell` on `costs`: two robots by the dual-robot split (the module doc), one or
/// three and more robots by the allocation over all of them (`many`).
pub fn plan(cell: &Cell, costs: &mut CostModel, p: &PlanParams) -> Result<CellPlan, PlanError> {
    let n = cell.robots.len();
    if n == 0 || n > MAX_PLANNED_ROBOTS || costs.robots.len() != n {
        return Err(PlanError::Robots(n));
    }
    if n != 2 {
        let variants = many::allocate(cell, costs)?;
        let cp = many::plan_variants(cell, costs, &variants, p)?;
        return many::rebalance(cell, costs, cp, &mut |_, _| Ok(()));
    }
    // The conflict table of the two robots' segments: the waits inside every fitness below.
    let conf = Conflicts::new(cell, costs, [0, 1]);
    let variants = split(cell, costs, &conf)?;
    plan_split(cell, costs, &conf, &variants, p)
}

/// The split variants of `cell`'s joints between its first two robots (see the module doc):
/// `side[j]` is the robot of joint `j`. A split whose local-search tours use a move that is
/// not known is scored by the tours' travel, and the move is noted missing in `costs`.
fn split(cell: &Cell, costs: &CostModel, conf: &Conflicts) -> Result<Vec<Vec<usize>>, PlanError> {
    if cell.robots.len() < 2 || costs.robots.len() < 2 {
        return Err(PlanError::Robots(cell.robots.len()));
    }
    let rcs = [&costs.robots[0], &costs.robots[1]];
    // Which robots can do each joint: reach, and a feasible move from home.
    let can = |r: usize, j: usize| rcs[r].edge(Node::Home, Node::Joint(j)).is_some();
    for j in 0..cell.joints.len() {
        if !(can(0, j) || can(1, j)) {
            return Err(disconnected(cell, costs, j));
        }
    }
    // Initial split by pose group: a shared joint's group goes to the robot nearer (in time
    // from home) for most of the group's shared joints.
    let home_time = |r: usize, j: usize| {
        rcs[r].edge(Node::Home, Node::Joint(j)).map_or(f64::INFINITY, |e| e.time)
    };
    let mut side = vec![0usize; cell.joints.len()];
    let mut groups: Vec<Option<String>> = cell.joints.iter().map(|j| j.group.clone()).collect();
    groups.sort();
    groups.dedup();
    for g in &groups {
        let shared: Vec<usize> = (0..cell.joints.len())
            .filter(|&j| &cell.joints[j].group == g && can(0, j) && can(1, j))
            .collect();
        for &j in &shared {
            side[j] = usize::from(home_time(1, j) < home_time(0, j));
        }
    }
    for (j, s) in side.iter_mut().enumerate() {
        if !can(1, j) {
            *s = 0;
        } else if !can(0, j) {
            *s = 1;
        }
    }
    let assigned = |side: &[usize], r: usize| -> Vec<usize> {
        (0..side.len()).filter(|&j| side[j] == r).collect()
    };
    let walk = |orders: [&[usize]; 2]| walk(conf, orders);
    // A split's score: both robots' local-search orders, walked against each other.
    let eval = |side: &[usize]| -> (f64, [f64; 2]) {
        let (o0, t0) = quick(rcs[0], &assigned(side, 0));
        let (o1, t1) = quick(rcs[1], &assigned(side, 1));
        if !(costs.complete(0, &o0) & costs.complete(1, &o1)) {
            // A move is not known yet (noted missing): the travel alone, as without waits.
            return (t0.max(t1) + 1e-3 * (t0 + t1), [t0, t1]);
        }
        let w = walk([&o0, &o1]);
        let finish = w.filter(|w| !w.deadlock).map_or([t0, t1], |w| w.finish);
        // Deadlocked splits are compared by the slower robot's travel, as without waits.
        (score(w, t0.max(t1)), finish)
    };
    let (mut score_now, mut t) = eval(&side);
    // Descent on the split: move a shared joint off the robot that finishes last while the
    // score (cell time with the walk's waits) drops.
    loop {
        let slow = usize::from(t[1] > t[0]);
        let mut best: Option<(f64, usize, [f64; 2])> = None;
        // Each try is independent: judged on the cores, taken in joint order (the first of
        // equal scores), as one after the other would.
        let movable: Vec<usize> =
            (0..side.len()).filter(|&j| side[j] == slow && can(0, j) && can(1, j)).collect();
        let tries = in_parallel(&movable, |&j| {
            let mut s2 = side.clone();
            s2[j] = 1 - slow;
            eval(&s2)
        });
        for (&j, (m, t2)) in movable.iter().zip(tries) {
            if m < score_now - 1e-9 && best.as_ref().is_none_or(|b| m < b.0) {
                best = Some((m, j, t2));
            }
        }
        match best {
            Some((m, j, t2)) => {
                side[j] = 1 - slow;
                score_now = m;
                t = t2;
            }
            None => break,
        }
    }
    // Split variants: the descent's split first; then the same with every conflicting pair (a
    // joint of each robot whose approach points lie within d_safe + 0.1 m, so the guns cannot
    // be at both at once) given to one robot, first r1, then r2.
    let mut variants = vec![side.clone()];
    for owner in [0usize, 1] {
        let mut v = side.clone();
        for i in 0..v.len() {
            for j in 0..v.len() {
                if v[i] == owner && v[j] != owner && can(owner, j) {
                    let d = (cell.approach_point(i) - cell.approach_point(j)).norm();
                    if d < cell.process.d_safe + 0.1 {
                        v[j] = owner;
                    }
                }
            }
        }
        if !variants.contains(&v) {
            variants.push(v);
        }
    }
    Ok(variants)
}

/// Joint `j`, which no robot has a move from home to: the first robot that reaches it and why
/// no move connects it.
fn disconnected(cell: &Cell, costs: &CostModel, j: usize) -> PlanError {
    let r = (0..costs.robots.len()).find(|&r| cell.reach[j][r].is_ok()).unwrap_or(0);
    let reason = costs.robots[r]
        .infeasible
        .iter()
        .find(|e| e.to == Node::Joint(j))
        .map_or("not reachable".to_string(), |e| e.reason.clone());
    PlanError::Disconnected {
        joint: cell.joints[j].id.clone(),
        robot: cell.robots[r].id.clone(),
        reason,
    }
}

/// The walk of two robots' orders through `conf`, if every move of them is in it.
fn walk(conf: &Conflicts, orders: [&[usize]; 2]) -> Option<Walk> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    conf.segments(0, orders[0], &mut a)?;
    conf.segments(1, orders[1], &mut b)?;
    Some(conf.walk([&a, &b]))
}

/// Sequences and checks each split of `variants` (see the module doc) and keeps the fastest
/// safe plan.
fn plan_split(
    cell: &Cell,
    costs: &CostModel,
    conf: &Conflicts,
    variants: &[Vec<usize>],
    p: &PlanParams,
) -> Result<CellPlan, PlanError> {
    let rcs = [&costs.robots[0], &costs.robots[1]];
    let assigned = |side: &[usize], r: usize| -> Vec<usize> {
        (0..side.len()).filter(|&j| side[j] == r).collect()
    };
    let mut best: Option<CellPlan> = None;
    let mut last: Option<CellPlan> = None;
    let mut balanced_time: Option<f64> = None;
    let mut simulated = 0usize;
    let unsimulated = |orders: &[Vec<usize>; 2]| unsimulated_two(cell, costs, conf, orders);
    // The checks made (and the timelines' speed bounds), shared by the variants' threads.
    let checks = Checks::default();
    // One split variant, sequenced and checked: its best safe plan, the last unsafe one, and
    // how many simulations it ran. The variants are independent, so they run on threads of
    // their own (the machine's cores) and are reduced below in their order, exactly as one
    // after the other would be.
    let run_variant = |side: &Vec<usize>,
                       seed: u64|
     -> (Option<CellPlan>, Option<CellPlan>, usize) {
        let mut variant_best: Option<CellPlan> = None;
        let mut last: Option<CellPlan> = None;
        let mut simulated = 0usize;
        for attempt in 0..SEQUENCE_TRIES {
            let pso = Params { seed: seed.wrapping_add(attempt as u64 * 7919), ..p.pso };
            let mut cands = coordinate(rcs, conf, side, &pso);
            // The travel-only sequencing (each robot by GC-PSO on its own time) competes too.
            let plain: [Vec<usize>; 2] =
                std::array::from_fn(|r| sequence(rcs[r], &assigned(side, r), &pso).0);
            if !cands.contains(&plain) {
                cands.push(plain);
            }
            // Only tours of known moves go on (a lazy cost model notes the others missing,
            // for [`plan_lazily`] to plan).
            cands.retain(|orders| {
                let complete: Vec<bool> = (0..2).map(|r| costs.complete(r, &orders[r])).collect();
                complete.iter().all(|&c| c)
            });
            if cands.is_empty() {
                continue;
            }
            if costs.time_model == TimeModel::Paper {
                // The paper's L / v ignores the joint-speed limits, so the coordinator's core
                // (which judges reported joint motion) has nothing true to simulate: the
                // walk's waits are the model, and the plan is not executable.
                for orders in &cands {
                    let (mut cp, w) = unsimulated(orders);
                    let Some(w) = w.filter(|w| !w.deadlock) else {
                        continue;
                    };
                    cp.cell_time = w.cell_time();
                    cp.balanced =
                        (w.finish[0] - w.finish[1]).abs() < cell.process.balance_tolerance;
                    cp.waits_modelled = true;
                    if variant_best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time) {
                        variant_best = Some(cp);
                    }
                }
                if variant_best.is_none() && attempt + 1 == SEQUENCE_TRIES {
                    // The walk is coarse (a robot between two pieces holds the one it
                    // finished): where it deadlocks every candidate, keep the travel-only
                    // orders and say that waits are not modelled.
                    let (mut cp, _) =
                        unsimulated(cands.last().expect("a candidate: the list is not empty"));
                    cp.estimate = None;
                    cp.note = Some(
                        "every candidate deadlocks in the conflict walk: the cell time is without waits".into(),
                    );
                    variant_best = Some(cp);
                }
                if variant_best.is_some() {
                    break;
                }
                continue;
            }
            let (ok, unsafe_last, sims) = check_two(cell, costs, conf, &cands, &checks);
            simulated += sims;
            if unsafe_last.is_some() {
                last = unsafe_last;
            }
            if let Some(cp) = ok
                && variant_best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time)
            {
                variant_best = Some(cp);
            }
            if variant_best.is_some() {
                break;
            }
        }
        (variant_best, last, simulated)
    };
    // Every variant with SEEDS_PER_SPLIT seeds: GC-PSO's result on one split varies with its
    // seed by ±10 %, and the best of a few is robust.
    let jobs: Vec<(usize, u64)> = (0..variants.len())
        .flat_map(|vi| {
            (0..SEEDS_PER_SPLIT as u64).map(move |k| (vi, p.pso.seed.wrapping_add(k * 1_000_003)))
        })
        .collect();
    let results = in_parallel(&jobs, |&(vi, seed)| run_variant(&variants[vi], seed));
    let mut per_variant: Vec<Option<CellPlan>> = vec![None; variants.len()];
    for (&(vi, _), (plan, variant_last, sims)) in jobs.iter().zip(results) {
        simulated += sims;
        if variant_last.is_some() {
            last = variant_last;
        }
        if let Some(cp) = plan
            && per_variant[vi].as_ref().is_none_or(|b| cp.cell_time < b.cell_time)
        {
            per_variant[vi] = Some(cp);
        }
    }
    for (vi, variant_best) in per_variant.into_iter().enumerate() {
        if vi == 0 {
            balanced_time = Some(variant_best.as_ref().map_or(f64::INFINITY, |c| c.cell_time));
        }
        if let Some(mut cp) = variant_best {
            if vi > 0 {
                cp.note = Some(match balanced_time {
                    Some(t) if t.is_finite() => format!(
                        "the balanced split takes {t:.2} s under the coordinator's safety rules; the conflicting joints on one robot are faster"
                    ),
                    _ => "the balanced split deadlocks or violates under the coordinator's safety rules; the conflicting joints went to one robot".into(),
                });
            }
            if best.as_ref().is_none_or(|b| cp.cell_time < b.cell_time) {
                best = Some(cp);
            }
        }
    }
    if let Some(b) = best.as_mut() {
        b.simulated = simulated;
        b.conflicts = conf.judged();
    }
    match best {
        Some(cp) => Ok(cp),
        None => {
            let p = last.and_then(|c| c.prediction).map(|p| {
                if p.deadlock {
                    "deadlock".to_string()
                } else {
                    format!("{} violations", p.violations)
                }
            });
            Err(PlanError::Unsafe {
                tries: SEQUENCE_TRIES,
                why: p.unwrap_or_else(|| "deadlock (in the conflict walk)".into()),
            })
        }
    }
}

/// `f` of every job, in the jobs' order, on the machine's cores (each worker taking the next
/// job): a plan is the same on any number of cores, and at most one job's diagram per core is
/// in memory at once.
fn in_parallel<J: Sync, R: Send>(jobs: &[J], f: impl Fn(&J) -> R + Sync) -> Vec<R> {
    weldcell_model::parallel::map_in_order(jobs, usize::MAX, "a planning job", f)
}

/// How many GC-PSO sequencings (seeds) the planner tries before giving up on a split whose
/// simulation deadlocks or violates.
pub const SEQUENCE_TRIES: usize = 8;
