//! The engine that fills a [`CostModel`]: which moves, planned in parallel or read from the
//! [`MoveStore`], and more on demand.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_proto::plan::TimeModel;

use super::store::{self, MoveStore, StoredMove, store_key};
use super::{
    CostMode, CostModel, CostParams, Edge, Infeasible, Node, RobotCosts, grid_params, move_time,
    node_q, timed_move, travel_bound,
};
use crate::grid::{GridError, VoxelGrid};
use crate::moves::MovePlanner;
use crate::search::AcoParams;
use weldcell_safety::timeline::step_times;

/// Builds the cost model: the candidate or every move ([`CostMode`]), planned or read from a
/// [`MoveStore`], and more moves on demand.
pub struct CostEngine<'a> {
    cell: &'a Cell,
    p: CostParams,
    grid: GridSlot<'a>,
    store: MoveStore,
    timing: Timing,
}

enum GridSlot<'a> {
    None,
    Borrowed(&'a VoxelGrid),
    Owned(VoxelGrid),
}

/// An unordered move to make: robot, and its two nodes.
type Job = (usize, Node, Node);

impl<'a> CostEngine<'a> {
    /// An engine on `store`; the grid is built when a move must be planned.
    pub fn new(cell: &'a Cell, p: &CostParams, store: MoveStore) -> Self {
        CostEngine { cell, p: *p, grid: GridSlot::None, store, timing: Timing::default() }
    }

    /// An engine on an empty in-memory store and a grid already built.
    pub fn with_grid(cell: &'a Cell, grid: &'a VoxelGrid, p: &CostParams) -> Self {
        CostEngine {
            grid: GridSlot::Borrowed(grid),
            ..CostEngine::new(cell, p, MoveStore::in_memory(cell, p))
        }
    }

    /// Where the time went so far, and how many moves were planned and reused.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// The store.
    pub fn store(&self) -> &MoveStore {
        &self.store
    }

    fn grid(&mut self) -> Result<&VoxelGrid, CostError> {
        if matches!(self.grid, GridSlot::None) {
            let t0 = Instant::now();
            let g = VoxelGrid::build(&self.cell.workpiece.mesh, &grid_params(self.cell, &self.p))?;
            self.timing.grid_s += t0.elapsed().as_secs_f64();
            self.grid = GridSlot::Owned(g);
        }
        Ok(match &self.grid {
            GridSlot::Borrowed(g) => g,
            GridSlot::Owned(g) => g,
            GridSlot::None => unreachable!("built above"),
        })
    }

    /// The first cost model: under [`CostMode::Exhaustive`] every move, under
    /// [`CostMode::Lazy`] the candidate moves (see the module doc).
    pub fn model(&mut self) -> Result<CostModel, CostError> {
        let t0 = Instant::now();
        let cell = self.cell;
        let mut jobs: Vec<Job> = Vec::new();
        let reached: Vec<Vec<usize>> = (0..cell.robots.len())
            .map(|r| (0..cell.joints.len()).filter(|&j| cell.reach[j][r].is_ok()).collect())
            .collect();
        for (r, joints) in reached.iter().enumerate() {
            jobs.extend(joints.iter().map(|&j| (r, Node::Home, Node::Joint(j))));
            match self.p.mode {
                CostMode::Exhaustive => {
                    for (k, &a) in joints.iter().enumerate() {
                        for &b in &joints[k + 1..] {
                            jobs.push((r, Node::Joint(a), Node::Joint(b)));
                        }
                    }
                }
                CostMode::Lazy => jobs.extend(
                    candidates(cell, r, joints, self.p.candidates, self.p.time_model)
                        .into_iter()
                        .map(|(a, b)| (r, Node::Joint(a), Node::Joint(b))),
                ),
            }
        }
        let tm = self.p.time_model;
        let mut model = CostModel::new(
            self.store_key(),
            reached
                .iter()
                .enumerate()
                .map(|(r, j)| {
                    let mut rc = RobotCosts::new(
                        cell.robots[r].id.clone(),
                        j.clone(),
                        Vec::new(),
                        Vec::new(),
                    );
                    rc.bounds = bounds(cell, r, j, tm);
                    rc
                })
                .collect(),
            tm,
        );
        self.add(&mut model, jobs)?;
        model.seconds = t0.elapsed().as_secs_f64();
        Ok(model)
    }

    fn store_key(&self) -> String {
        store_key(self.cell, &self.p)
    }

    /// Adds the moves `wanted` (robot, from, to; either direction) that `model` does not know
    /// yet; returns how many pairs were added.
    pub fn extend(
        &mut self,
        model: &mut CostModel,
        wanted: &[(usize, Node, Node)],
    ) -> Result<usize, CostError> {
        let t0 = Instant::now();
        let mut jobs: Vec<Job> = wanted
            .iter()
            .filter(|&&(r, a, b)| a != b && r < model.robots.len() && !model.robots[r].known(a, b))
            .map(|&(r, a, b)| (r, a.min(b), a.max(b)))
            .collect();
        jobs.sort();
        jobs.dedup();
        let n = jobs.len();
        self.add(model, jobs)?;
        model.seconds += t0.elapsed().as_secs_f64();
        Ok(n)
    }

    /// Plans (or reads from the store) the moves of `jobs` and adds both directions of each
    /// to `model`.
    fn add(&mut self, model: &mut CostModel, jobs: Vec<Job>) -> Result<(), CostError> {
        let cell = self.cell;
        let ends = |&(r, a, b): &Job| {
            let (qa, qb) = (node_q(cell, r, a), node_q(cell, r, b));
            if MoveStore::forward(&qa, &qb) { (r, qa, qb) } else { (r, qb, qa) }
        };
        let todo: Vec<(usize, Joints, Joints)> = {
            let mut t: Vec<(usize, Joints, Joints)> = jobs
                .iter()
                .map(ends)
                .filter(|(r, a, b)| self.store.get(*r, a, b).is_none())
                .collect();
            t.sort_by_key(|(r, a, b)| (*r, store::bits(a), store::bits(b)));
            t.dedup_by_key(|(r, a, b)| (*r, store::bits(a), store::bits(b)));
            t
        };
        self.timing.reused += jobs.len().saturating_sub(todo.len());
        self.timing.planned += todo.len();
        if !todo.is_empty() {
            let t0 = Instant::now();
            let threads = self.p.threads.max(1);
            // Moves run in parallel here; a colony inside one runs its ants on one thread
            // (the same result: every ant has its own seeded RNG).
            let aco = AcoParams {
                threads: if threads > 1 { 1 } else { self.p.aco.threads },
                ..self.p.aco
            };
            let avoidance = self.p.avoidance;
            let grid = self.grid()?;
            let mp = MovePlanner { cell, grid, aco, avoidance };
            // Each thread takes the next move (moves differ by orders of magnitude: a
            // straight one is checked, a blocked one searched), and the results go back in
            // the moves' order, whichever thread planned them.
            let results: Vec<store::Outcome> = weldcell_model::parallel::map_in_order(
                &todo,
                threads,
                "a move's planning",
                |(r, a, b)| mp.plan(*r, a, b).map(StoredMove::from).map_err(|e| e.to_string()),
            );
            for ((r, a, b), o) in todo.iter().zip(results) {
                self.store.insert(*r, a, b, o);
            }
            self.timing.moves_s += t0.elapsed().as_secs_f64();
        }
        let mut per_robot: Vec<(Vec<Edge>, Vec<Infeasible>)> =
            (0..model.robots.len()).map(|_| (Vec::new(), Vec::new())).collect();
        for job in &jobs {
            let (r, a, b) = *job;
            let (_, qa, qb) = ends(job);
            let Some(o) = self.store.get(r, &qa, &qb) else { continue };
            // The stored move runs from the node whose configuration sorts first.
            let a_first = MoveStore::forward(&node_q(cell, r, a), &node_q(cell, r, b));
            match o {
                Ok(m) => {
                    let mut rev = m.samples.clone();
                    rev.reverse();
                    let (ab, ba) =
                        if a_first { (m.samples.clone(), rev) } else { (rev, m.samples.clone()) };
                    // A step takes as long either way (the same distances), so the steps are
                    // timed once and summed in each direction's order.
                    let steps = step_times(cell, r, &ab, self.p.time_model);
                    let travel = [steps.iter().sum(), steps.iter().rev().sum()];
                    for (k, (from, to, samples)) in [(a, b, ab), (b, a, ba)].into_iter().enumerate()
                    {
                        let time = timed_move(cell, r, from, to, travel[k], self.p.time_model);
                        per_robot[r].0.push(Edge {
                            from,
                            to,
                            samples,
                            length: m.length,
                            detour: m.detour,
                            avoided: m.avoided,
                            via_points: m.via_points,
                            joint_space: m.joint_space,
                            min_clearance: m.min_clearance,
                            time,
                        });
                    }
                }
                Err(reason) => {
                    per_robot[r].1.push(Infeasible { from: a, to: b, reason: reason.clone() });
                    per_robot[r].1.push(Infeasible { from: b, to: a, reason: reason.clone() });
                }
            }
        }
        for (rc, (e, x)) in model.robots.iter_mut().zip(per_robot) {
            rc.add(e, x);
            rc.edges.sort_by_key(|e| (e.from, e.to));
            rc.infeasible.sort_by_key(|e| (e.from, e.to));
        }
        Ok(())
    }

    /// Writes the store (if it has a file and moves were added), keeping the moves between
    /// the cell's nodes now.
    pub fn save(&mut self) -> std::io::Result<()> {
        let t0 = Instant::now();
        let cell = self.cell;
        let nodes: Vec<std::collections::HashSet<store::QBits>> = (0..cell.robots.len())
            .map(|r| {
                let mut s: std::collections::HashSet<store::QBits> = (0..cell.joints.len())
                    .filter_map(|j| {
                        cell.reach[j][r].as_ref().ok().map(|x| store::bits(&x.approach))
                    })
                    .collect();
                s.insert(store::bits(&cell.robots[r].home));
                s
            })
            .collect();
        let out = self.store.save(|r, q| nodes.get(r).is_some_and(|s| s.contains(q)));
        self.timing.write_s += t0.elapsed().as_secs_f64();
        out
    }
}

/// The lower bounds of robot `r`'s moves between home and `joints` (see
/// [`RobotCosts::bounds`]); moves to or from a joint it does not reach stay infinite.
fn bounds(cell: &Cell, r: usize, joints: &[usize], tm: TimeModel) -> Vec<f64> {
    let n = cell.joints.len() + 1;
    let mut out = vec![f64::INFINITY; n * n];
    let mut nodes = vec![Node::Home];
    nodes.extend(joints.iter().map(|&j| Node::Joint(j)));
    for &a in &nodes {
        for &b in &nodes {
            if a != b {
                let (qa, qb) = (node_q(cell, r, a), node_q(cell, r, b));
                out[a.index() * n + b.index()] = move_time(cell, r, a, b, &[qa, qb], tm);
            }
        }
    }
    out
}

/// The lazy candidate pairs of robot `r` over `joints` (joint indices, lower first): each
/// joint's `k` nearest by [`travel_bound`] among all of `joints`, and its `k` nearest among
/// those that start on `r`'s side (nearer to `r`'s home than to any other robot's home that
/// reaches them, by the same bound).
fn candidates(
    cell: &Cell,
    r: usize,
    joints: &[usize],
    k: usize,
    tm: TimeModel,
) -> Vec<(usize, usize)> {
    let q = |r: usize, j: usize| node_q(cell, r, Node::Joint(j));
    let side = |j: usize| {
        (0..cell.robots.len())
            .filter(|&o| cell.reach[j][o].is_ok())
            .map(|o| (travel_bound(cell, o, &cell.robots[o].home, &q(o, j), tm), o))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
            .map(|(_, o)| o)
    };
    let mine: Vec<bool> = joints.iter().map(|&j| side(j) == Some(r)).collect();
    let n = joints.len();
    let mut bound = vec![0.0; n * n];
    for a in 0..n {
        for b in a + 1..n {
            let t = travel_bound(cell, r, &q(r, joints[a]), &q(r, joints[b]), tm);
            bound[a * n + b] = t;
            bound[b * n + a] = t;
        }
    }
    let mut pairs = BTreeSet::new();
    for a in 0..n {
        for only_mine in [false, true] {
            let mut near: Vec<usize> =
                (0..n).filter(|&b| b != a && (!only_mine || mine[b])).collect();
            near.sort_by(|&x, &y| bound[a * n + x].total_cmp(&bound[a * n + y]).then(x.cmp(&y)));
            for &b in near.iter().take(k) {
                let (x, y) = (joints[a].min(joints[b]), joints[a].max(joints[b]));
                pairs.insert((x, y));
            }
        }
    }
    pairs.into_iter().collect()
}

/// Computes the cost model of `p.mode` in memory on `grid` (no store file).
pub fn compute(cell: &Cell, grid: &VoxelGrid, p: &CostParams) -> CostModel {
    CostEngine::with_grid(cell, grid, p).model().expect("the grid is given, so nothing can fail")
}

/// Why the cost model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CostError {
    /// The grid could not be built.
    #[error("{0}")]
    Grid(#[from] GridError),
}

/// Where a cost model's time went (s, wall) and what it planned.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Building the voxel grid (0 when no move had to be planned).
    pub grid_s: f64,
    /// Planning moves: the gun's path search and the arm's checks (in parallel).
    pub moves_s: f64,
    /// Writing the move store.
    pub write_s: f64,
    /// Moves (unordered pairs) planned now.
    pub planned: usize,
    /// Moves (unordered pairs) read from the store.
    pub reused: usize,
}

/// Opens the move store of `cell` in `dir` and an engine on it; a damaged or foreign store
/// file is not used, and why is returned (it is rewritten on [`CostEngine::save`]).
pub fn engine<'a>(cell: &'a Cell, p: &CostParams, dir: &Path) -> (CostEngine<'a>, Option<String>) {
    let (store, why) = MoveStore::open(cell, p, dir);
    (CostEngine::new(cell, p, store), why)
}
