//! The cost model for the global planner: the checked moves between the weld joints a robot
//! reaches and its home pose, their lengths and their times.
//!
//! Time of a move from joint i to joint j: TCP path length / v, plus the reversal time when
//! the gun pose group changes (a transition point), plus the approach and retract at j
//! (2 × standoff / v) and the weld dwell at j; each of the three moves starts and ends at rest,
//! one ramp time `v / a` longer ([`weldcell_model::motion`]). Moves are planned once per
//! unordered pair and reversed for the other direction (the path is the same; the gun turns
//! the other way), in parallel on the available cores, and kept in the [`store`] keyed by the
//! cell's geometry and the two configurations.
//!
//! # Which moves
//! [`CostMode::Exhaustive`] plans every pair: n² moves per robot. [`CostMode::Lazy`] (the
//! default) plans a candidate set, as routing solvers at scale do: every home move, and for
//! each joint its [`CostParams::candidates`] nearest joints by a lower bound on the move time
//! (the straight move: TCP distance over v, and each joint's travel over its speed limit,
//! from rest to rest), once among all the joints the robot reaches and once among those that
//! start on its side ([`CostEngine::model`]). The sequencing then runs on the moves that are
//! known; a move it would need and that is not known is planned on demand
//! ([`CostEngine::extend`]) and the sequencing runs again, so a plan only ever uses checked
//! moves ([`crate::cellplan::plan_lazily`]).

mod engine;
pub mod store;

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::{Mutex, OnceLock};

use serde::{Deserialize, Serialize};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::profiled_duration;
use weldcell_proto::plan::TimeModel;
use weldcell_safety::timeline::{approach_time, planned_ramp, step_time, step_times};

use crate::grid::{DEFAULT_MAX_CELLS, GridParams};
use crate::moves::{Avoidance, gun_clearance_radius};
use crate::search::AcoParams;

pub use engine::{CostEngine, CostError, Timing, compute, engine};
pub use store::{MoveStore, STORE_VERSION, StoredMove, store_key};

/// A node of a robot's cost graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Node {
    /// The robot's home pose.
    Home,
    /// Weld joint index in the cell.
    Joint(usize),
}

impl Node {
    /// Its index in a table over a cell's nodes: 0 is home, `1 + j` is joint `j`.
    pub fn index(self) -> usize {
        match self {
            Node::Home => 0,
            Node::Joint(j) => 1 + j,
        }
    }
}

/// One planned move in the table.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Edge {
    /// From.
    pub from: Node,
    /// To.
    pub to: Node,
    /// Joint samples (rad), start to end, dense enough for the arm check.
    pub samples: Vec<Joints>,
    /// TCP path length (m).
    pub length: f64,
    /// Obstacle-avoidance detour over the straight move (m).
    pub detour: f64,
    /// The straight gun move was blocked.
    pub avoided: bool,
    /// Via points for the arm.
    pub via_points: usize,
    /// Joint-space fallback used.
    pub joint_space: bool,
    /// Smallest clearance to the workpiece over the move (m, capped at 0.05).
    pub min_clearance: f64,
    /// Move time (s): length / v, plus reversal, approach, retract and weld at the target joint.
    pub time: f64,
}

/// A move that could not be planned.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Infeasible {
    /// From.
    pub from: Node,
    /// To.
    pub to: Node,
    /// Why.
    pub reason: String,
}

/// One robot's cost table.
#[derive(Clone, Debug, Default)]
pub struct RobotCosts {
    /// Robot id.
    pub robot: String,
    /// Joints this robot reaches (cell indices).
    pub joints: Vec<usize>,
    /// Every planned move, both directions.
    pub edges: Vec<Edge>,
    /// Moves that could not be planned.
    pub infeasible: Vec<Infeasible>,
    /// A lower bound on every move's time (s), [`Self::nodes`] × [`Self::nodes`] row-major
    /// (node 0 is home, node 1 + j joint j): the straight move ([`travel_bound`]) and the
    /// work at its end. Empty where it was not computed.
    pub bounds: Vec<f64>,
    index: OnceLock<Index>,
}

/// Where each known move is, built on first use (and again if the lists grew): a dense
/// table over node pairs (node 0 home, node 1 + j joint j), so that a lookup is an index,
/// not a hash (the split's local search asks for every pair of its joints, many times).
#[derive(Clone, Debug, Default)]
struct Index {
    lens: (usize, usize),
    /// Nodes per side of the tables.
    dim: usize,
    /// Per (from, to): the index of its move in `edges`, [`NONE`] if none.
    edges: Vec<u32>,
    /// Per (from, to): the index in `infeasible`, [`NONE`] if none.
    infeasible: Vec<u32>,
}

/// No entry in an [`Index`] table.
const NONE: u32 = u32::MAX;

impl Index {
    fn new(edges: &[Edge], infeasible: &[Infeasible]) -> Index {
        let ends =
            edges.iter().map(|e| (e.from, e.to)).chain(infeasible.iter().map(|e| (e.from, e.to)));
        let dim = ends.map(|(a, b)| 1 + a.index().max(b.index())).max().unwrap_or(0);
        let table = |pairs: &mut dyn Iterator<Item = (Node, Node)>| {
            let mut t = vec![NONE; dim * dim];
            // Of two entries for one pair, the later one (as a map built from the list).
            for (i, (a, b)) in pairs.enumerate() {
                t[a.index() * dim + b.index()] = i as u32;
            }
            t
        };
        Index {
            lens: (edges.len(), infeasible.len()),
            dim,
            edges: table(&mut edges.iter().map(|e| (e.from, e.to))),
            infeasible: table(&mut infeasible.iter().map(|e| (e.from, e.to))),
        }
    }

    /// The entry of (a, b) in `table` (one of this index's).
    fn get(&self, table: &[u32], a: Node, b: Node) -> Option<usize> {
        let (a, b) = (a.index(), b.index());
        if a >= self.dim || b >= self.dim {
            return None;
        }
        let i = table[a * self.dim + b];
        (i != NONE).then_some(i as usize)
    }
}

impl RobotCosts {
    /// A table of these moves.
    pub fn new(
        robot: String,
        joints: Vec<usize>,
        edges: Vec<Edge>,
        infeasible: Vec<Infeasible>,
    ) -> Self {
        RobotCosts { robot, joints, edges, infeasible, bounds: Vec::new(), index: OnceLock::new() }
    }

    /// Nodes of the bound matrix: home and every joint of the cell.
    pub fn nodes(&self) -> usize {
        (self.bounds.len() as f64).sqrt().round() as usize
    }

    /// The time of the move from `a` to `b` for sequencing: its time if planned; if it cannot
    /// be made, or is not known and no bound is, `unreachable`; if only its bound is known,
    /// the bound when `optimistic`, else `unreachable`.
    pub fn estimate(&self, a: Node, b: Node, optimistic: bool, unreachable: f64) -> f64 {
        if let Some(e) = self.edge(a, b) {
            return e.time;
        }
        if !optimistic || self.bounds.is_empty() || self.infeasible(a, b).is_some() {
            return unreachable;
        }
        self.bounds.get(a.index() * self.nodes() + b.index()).copied().unwrap_or(unreachable)
    }

    fn index(&self) -> Option<&Index> {
        let ix = self.index.get_or_init(|| Index::new(&self.edges, &self.infeasible));
        (ix.lens == (self.edges.len(), self.infeasible.len())).then_some(ix)
    }

    /// The move from `a` to `b`, if planned and feasible.
    pub fn edge(&self, a: Node, b: Node) -> Option<&Edge> {
        match self.index() {
            Some(ix) => ix.get(&ix.edges, a, b).map(|i| &self.edges[i]),
            None => self.edges.iter().find(|e| e.from == a && e.to == b),
        }
    }

    /// Why the move from `a` to `b` cannot be made, if it was planned and failed.
    pub fn infeasible(&self, a: Node, b: Node) -> Option<&Infeasible> {
        match self.index() {
            Some(ix) => ix.get(&ix.infeasible, a, b).map(|i| &self.infeasible[i]),
            None => self.infeasible.iter().find(|e| e.from == a && e.to == b),
        }
    }

    /// Whether the move from `a` to `b` was planned (feasible or not).
    pub fn known(&self, a: Node, b: Node) -> bool {
        self.edge(a, b).is_some() || self.infeasible(a, b).is_some()
    }

    fn add(&mut self, edges: Vec<Edge>, infeasible: Vec<Infeasible>) {
        self.edges.extend(edges);
        self.infeasible.extend(infeasible);
        self.index = OnceLock::new();
    }
}

/// The whole cost model.
#[derive(Debug, Default)]
pub struct CostModel {
    /// The move store's key ([`store_key`]).
    pub key: String,
    /// Per robot.
    pub robots: Vec<RobotCosts>,
    /// Wall time to compute (s).
    pub seconds: f64,
    /// How the moves are timed.
    pub time_model: TimeModel,
    /// Moves that the sequencing asked for and that are not known: (robot, from, to).
    missing: Mutex<BTreeSet<(usize, Node, Node)>>,
}

impl Clone for CostModel {
    fn clone(&self) -> Self {
        CostModel {
            key: self.key.clone(),
            robots: self.robots.clone(),
            seconds: self.seconds,
            time_model: self.time_model,
            missing: Mutex::new(self.missing.lock().map(|m| m.clone()).unwrap_or_default()),
        }
    }
}

impl CostModel {
    /// A model of these tables.
    pub fn new(key: String, robots: Vec<RobotCosts>, time_model: TimeModel) -> Self {
        CostModel { key, robots, seconds: 0.0, time_model, missing: Mutex::default() }
    }

    /// Notes that a tour wanted robot `r`'s move from `a` to `b`, which is not known.
    pub fn note_missing(&self, r: usize, a: Node, b: Node) {
        if let Ok(mut m) = self.missing.lock() {
            m.insert((r, a, b));
        }
    }

    /// The moves noted missing since the last call, in a fixed order.
    pub fn take_missing(&self) -> Vec<(usize, Node, Node)> {
        self.missing
            .lock()
            .map(|mut m| std::mem::take(&mut *m).into_iter().collect())
            .unwrap_or_default()
    }

    /// Whether every move of robot `r`'s tour home → `order` → home is known and feasible (an
    /// empty order has none); the unknown ones are noted missing.
    pub fn complete(&self, r: usize, order: &[usize]) -> bool {
        if order.is_empty() {
            // No welds: the robot stays home, no move.
            return true;
        }
        let rc = &self.robots[r];
        let mut nodes = vec![Node::Home];
        nodes.extend(order.iter().map(|&j| Node::Joint(j)));
        nodes.push(Node::Home);
        let mut ok = true;
        for w in nodes.windows(2) {
            if rc.edge(w[0], w[1]).is_none() {
                ok = false;
                if rc.infeasible(w[0], w[1]).is_none() {
                    self.note_missing(r, w[0], w[1]);
                }
            }
        }
        ok
    }

    /// Moves known per robot (both directions, feasible or not).
    pub fn known(&self) -> usize {
        self.robots.iter().map(|r| r.edges.len() + r.infeasible.len()).sum()
    }
}

/// Which moves the cost model plans before sequencing (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CostMode {
    /// Every pair of nodes a robot reaches: n² moves per robot, the reference.
    Exhaustive,
    /// Candidate moves first, the rest on demand.
    #[default]
    Lazy,
}

/// Planner parameters that shape the cost model.
#[derive(Clone, Copy, Debug)]
pub struct CostParams {
    /// Ant colony.
    pub aco: AcoParams,
    /// Space kept around the mesh in the grid (m).
    pub grid_margin: f64,
    /// Grid budget (cubes).
    pub max_cells: usize,
    /// Worker threads.
    pub threads: usize,
    /// The search for blocked gun moves. Default: A* + shortcutting, which `weldcell bench
    /// paths` measures as long as the paper's ant colony + shortcutting (ratio ≈ 1.00) at a
    /// fraction of the time; the ant colony is one switch away.
    pub avoidance: Avoidance,
    /// How moves are timed: the product's limits (default) or the paper's plain L / v.
    pub time_model: TimeModel,
    /// Which moves are planned before sequencing.
    pub mode: CostMode,
    /// Under [`CostMode::Lazy`]: nearest joints per joint whose moves are planned up front,
    /// among all the robot's joints and again among those on its side.
    pub candidates: usize,
}

impl Default for CostParams {
    fn default() -> Self {
        CostParams {
            aco: AcoParams::default(),
            grid_margin: 0.15,
            max_cells: DEFAULT_MAX_CELLS,
            threads: 2,
            avoidance: Avoidance::AStar,
            time_model: TimeModel::Limits,
            mode: CostMode::Lazy,
            candidates: 8,
        }
    }
}

/// The grid parameters for `cell`: the cell's grid cell and threshold, dilated by the largest
/// gun clearance radius (torch-tip radius + d_ws + sampling margin).
pub fn grid_params(cell: &Cell, p: &CostParams) -> GridParams {
    let dilation =
        (0..cell.robots.len()).map(|r| gun_clearance_radius(cell, r)).fold(0.0, f64::max);
    GridParams {
        cell: cell.process.grid_cell,
        threshold: cell.process.obstacle_threshold,
        dilation,
        margin: p.grid_margin,
        max_cells: p.max_cells,
    }
}

/// Where moves are cached: `$WELDCELL_CACHE`, else `$XDG_CACHE_HOME/weldcell`, else
/// `~/.cache/weldcell`, else the system temp dir.
pub fn default_cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("WELDCELL_CACHE") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("weldcell");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache/weldcell");
    }
    std::env::temp_dir().join("weldcell")
}

pub(crate) fn node_q(cell: &Cell, r: usize, n: Node) -> Joints {
    match n {
        Node::Home => cell.robots[r].home,
        Node::Joint(j) => {
            cell.reach[j][r].as_ref().map(|x| x.approach).unwrap_or(cell.robots[r].home)
        }
    }
}

/// The time of robot `r`'s move `from` → `to` through `samples` (in that direction).
pub(crate) fn move_time(
    cell: &Cell,
    r: usize,
    from: Node,
    to: Node,
    samples: &[Joints],
    tm: TimeModel,
) -> f64 {
    let travel = step_times(cell, r, samples, tm).iter().sum();
    timed_move(cell, r, from, to, travel, tm)
}

/// [`move_time`] of a move whose steps take `travel` (s at full speed, summed in the move's
/// direction).
pub(crate) fn timed_move(
    cell: &Cell,
    r: usize,
    from: Node,
    to: Node,
    travel: f64,
    tm: TimeModel,
) -> f64 {
    let p = &cell.process;
    // The one time model of planner and agents (weldcell_safety::timeline::step_time,
    // planned_ramp, approach_time): under `Limits` each sample step at the TCP speed and
    // within every joint's speed limit, each move from rest to rest; under `Paper` L / v.
    let ramp = planned_ramp(cell, tm);
    let mut t = profiled_duration(travel, ramp);
    if let Node::Joint(j) = to {
        let nominal = cell.reach[j][r].as_ref().map_or(p.standoff / p.travel_speed, |x| {
            approach_time(cell, r, &x.approach, &x.weld.q, tm)
        });
        let approach = profiled_duration(nominal, ramp);
        t += p.weld_time + 2.0 * approach;
        if let Node::Joint(i) = from
            && cell.joints[i].group != cell.joints[j].group
        {
            t += p.reversal_time;
        }
    }
    t
}

/// The lower bound on the travel of robot `r` between two configurations (s): the straight
/// move ([`step_time`]: TCP distance over v and each joint's travel over its speed limit),
/// from rest to rest. Every planned path between them is at least this long in time, since
/// it covers at least the straight distance and each joint's change.
pub fn travel_bound(cell: &Cell, r: usize, a: &Joints, b: &Joints, tm: TimeModel) -> f64 {
    profiled_duration(step_time(cell, r, a, b, tm), planned_ramp(cell, tm))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The move store's key changes with the cell's geometry and with every parameter that
    /// shapes a move, and not with the worker count (which changes no result: a plan is the
    /// same on any core count), the time model (times are computed from the samples), the
    /// cost mode or the joint list.
    #[test]
    fn the_store_key_follows_the_geometry_and_every_shaping_parameter() {
        let cell = Cell::load_default().unwrap();
        let base = CostParams::default();
        let cache_key = store_key;
        let key = cache_key(&cell, &base);
        let aco = |f: fn(&mut AcoParams)| {
            let mut a = base.aco;
            f(&mut a);
            CostParams { aco: a, ..base }
        };
        let variants = [
            ("aco seed", aco(|a| a.seed += 1)),
            ("aco beta", aco(|a| a.beta += 1.0)),
            ("aco rho", aco(|a| a.rho *= 0.5)),
            ("aco ants", aco(|a| a.ants += 1)),
            ("aco iterations", aco(|a| a.iterations += 1)),
            ("aco margin", aco(|a| a.margin += 1)),
            ("grid margin", CostParams { grid_margin: base.grid_margin + 0.01, ..base }),
            ("grid budget", CostParams { max_cells: base.max_cells + 1, ..base }),
            (
                "avoidance",
                CostParams {
                    avoidance: match base.avoidance {
                        Avoidance::Aco => Avoidance::AStar,
                        Avoidance::AStar => Avoidance::Aco,
                    },
                    ..base
                },
            ),
        ];
        for (what, p) in variants {
            assert_ne!(cache_key(&cell, &p), key, "{what} must change the key");
        }
        let same = [
            ("workers", CostParams { threads: base.threads + 1, ..base }),
            ("time model", CostParams { time_model: TimeModel::Paper, ..base }),
            ("mode", CostParams { mode: CostMode::Exhaustive, ..base }),
            ("candidates", CostParams { candidates: base.candidates + 1, ..base }),
        ];
        for (what, p) in same {
            assert_eq!(cache_key(&cell, &p), key, "{what} changes no move");
        }
        let mut joints_edited = cell.clone();
        joints_edited.hash.replace_range(0..1, if cell.hash.starts_with('0') { "1" } else { "0" });
        assert_eq!(cache_key(&joints_edited, &base), key, "the joint list changes no move");
        let mut other = cell.clone();
        other
            .geometry_hash
            .replace_range(0..1, if other.geometry_hash.starts_with('0') { "1" } else { "0" });
        assert_ne!(cache_key(&other, &base), key, "another geometry");
    }

    /// A cost model read back from the cache is the one that was computed, to the bit: a
    /// warm plan must be the cold plan (serde_json's `float_roundtrip`).
    #[test]
    fn a_cached_edge_reads_back_bit_for_bit() {
        let mut x = 0.1f64;
        let mut samples = Vec::new();
        for _ in 0..200 {
            x = (x * 3.7 + 0.123_456_789).fract() * std::f64::consts::PI - 1.1;
            samples.push([x, -x / 3.0, x * 1e-7, x.exp(), x.sin(), 1.0 / (x + 7.0)]);
        }
        let e = Edge {
            from: Node::Home,
            to: Node::Joint(3),
            samples,
            length: 0.1 + 0.2,
            detour: 1.0 / 3.0,
            avoided: true,
            via_points: 1,
            joint_space: false,
            min_clearance: 0.012_345_678_901_234_567,
            time: 2.0f64.sqrt(),
        };
        let back: Edge = serde_json::from_slice(&serde_json::to_vec(&e).unwrap()).unwrap();
        let bits = |e: &Edge| {
            let mut v: Vec<u64> = e.samples.iter().flatten().map(|x| x.to_bits()).collect();
            v.extend([e.length, e.detour, e.min_clearance, e.time].map(f64::to_bits));
            v
        };
        assert_eq!(bits(&back), bits(&e));
    }
}
