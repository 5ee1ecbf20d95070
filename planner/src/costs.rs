//! The cost model for the global planner: for every ordered pair of weld joints a robot
//! reaches, and from and to its home pose, the checked move, its length and its time.
//!
//! Time of a move from joint i to joint j: TCP path length / v, plus the reversal time when
//! the gun pose group changes (a transition point), plus the approach and retract at j
//! (2 × standoff / v) and the weld dwell at j; each of the three moves starts and ends at rest,
//! one ramp time `v / a` longer ([`weldcell_model::motion`]). Moves are planned once per unordered pair and
//! reversed for the other direction (the path is the same; the gun turns the other way), in
//! parallel on the available cores, and cached on disk keyed by the cell hash and every
//! planner parameter.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::profiled_duration;
use weldcell_proto::plan::TimeModel;
use weldcell_safety::timeline::{approach_time, planned_ramp, step_time};

use crate::grid::{DEFAULT_MAX_CELLS, GridError, GridParams, VoxelGrid};
use crate::moves::{Avoidance, MovePlanner, gun_clearance_radius};
use crate::search::AcoParams;

/// Bumped whenever planning changes what a cached cost table would contain.
pub const COST_MODEL_VERSION: u32 = 5;

/// A node of a robot's cost graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Node {
    /// The robot's home pose.
    Home,
    /// Weld joint index in the cell.
    Joint(usize),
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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RobotCosts {
    /// Robot id.
    pub robot: String,
    /// Joints this robot reaches (cell indices).
    pub joints: Vec<usize>,
    /// Every planned move, both directions.
    pub edges: Vec<Edge>,
    /// Moves that could not be planned.
    pub infeasible: Vec<Infeasible>,
}

impl RobotCosts {
    /// The move from `a` to `b`, if feasible.
    pub fn edge(&self, a: Node, b: Node) -> Option<&Edge> {
        self.edges.iter().find(|e| e.from == a && e.to == b)
    }
}

/// The whole cost model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CostModel {
    /// Cache key (hex).
    pub key: String,
    /// Per robot.
    pub robots: Vec<RobotCosts>,
    /// Wall time to compute (s), 0 when loaded from cache.
    pub seconds: f64,
    /// How the moves are timed.
    pub time_model: TimeModel,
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

/// The cache key: the cell's hash, the model version and every parameter.
pub fn cache_key(cell: &Cell, p: &CostParams) -> String {
    let mut h = Sha256::new();
    h.update(format!(
        "costs-v{COST_MODEL_VERSION}|{}|{:?}|{}|{}|{:?}|{:?}",
        cell.hash, p.aco, p.grid_margin, p.max_cells, p.avoidance, p.time_model
    ));
    h.finalize().iter().take(16).map(|b| format!("{b:02x}")).collect()
}

/// Where cost tables are cached: `$WELDCELL_CACHE`, else `$XDG_CACHE_HOME/weldcell`, else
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

fn node_q(cell: &Cell, r: usize, n: Node) -> Joints {
    match n {
        Node::Home => cell.robots[r].home,
        Node::Joint(j) => {
            cell.reach[j][r].as_ref().map(|x| x.approach).unwrap_or(cell.robots[r].home)
        }
    }
}

fn move_time(
    cell: &Cell,
    r: usize,
    from: Node,
    to: Node,
    samples: &[Joints],
    tm: TimeModel,
) -> f64 {
    let p = &cell.process;
    // The one time model of planner and agents (weldcell_safety::timeline::step_time,
    // planned_ramp, approach_time): under `Limits` each sample step at the TCP speed and
    // within every joint's speed limit, each move from rest to rest; under `Paper` L / v.
    let ramp = planned_ramp(cell, tm);
    let mut t = profiled_duration(
        samples.windows(2).map(|w| step_time(cell, r, &w[0], &w[1], tm)).sum(),
        ramp,
    );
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

/// Computes the cost model (no cache).
pub fn compute(cell: &Cell, grid: &VoxelGrid, p: &CostParams) -> CostModel {
    let t0 = Instant::now();
    // Moves run in parallel here; a colony inside one runs its ants on one thread (the same
    // result: every ant has its own seeded RNG).
    let aco = AcoParams { threads: if p.threads > 1 { 1 } else { p.aco.threads }, ..p.aco };
    let mp = MovePlanner { cell, grid, aco, avoidance: p.avoidance };
    let mut robots = Vec::new();
    for r in 0..cell.robots.len() {
        let joints: Vec<usize> =
            (0..cell.joints.len()).filter(|&j| cell.reach[j][r].is_ok()).collect();
        let mut pairs: Vec<(Node, Node)> =
            joints.iter().map(|&j| (Node::Home, Node::Joint(j))).collect();
        for (k, &a) in joints.iter().enumerate() {
            for &b in &joints[k + 1..] {
                pairs.push((Node::Joint(a), Node::Joint(b)));
            }
        }
        let threads = p.threads.max(1);
        let results: Vec<(Node, Node, Result<crate::moves::Move, String>)> =
            std::thread::scope(|s| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| {
                        let pairs = &pairs;
                        let mp = &mp;
                        s.spawn(move || {
                            pairs
                                .iter()
                                .enumerate()
                                .filter(|(i, _)| i % threads == t)
                                .map(|(_, &(a, b))| {
                                    let m = mp
                                        .plan(r, &node_q(cell, r, a), &node_q(cell, r, b))
                                        .map_err(|e| e.to_string());
                                    (a, b, m)
                                })
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
            });
        let mut edges = Vec::new();
        let mut infeasible = Vec::new();
        for (a, b, m) in results {
            match m {
                Ok(m) => {
                    let mut rev = m.samples.clone();
                    rev.reverse();
                    for (from, to, samples) in [(a, b, m.samples.clone()), (b, a, rev)] {
                        let time = move_time(cell, r, from, to, &samples, p.time_model);
                        edges.push(Edge {
                            from,
                            to,
                            samples,
                            length: m.tcp_length,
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
                    infeasible.push(Infeasible { from: a, to: b, reason: reason.clone() });
                    infeasible.push(Infeasible { from: b, to: a, reason });
                }
            }
        }
        edges.sort_by_key(|e| (format!("{:?}", e.from), format!("{:?}", e.to)));
        robots.push(RobotCosts { robot: cell.robots[r].id.clone(), joints, edges, infeasible });
    }
    CostModel {
        key: cache_key(cell, p),
        robots,
        seconds: t0.elapsed().as_secs_f64(),
        time_model: p.time_model,
    }
}

/// Why the cost model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CostError {
    /// The grid could not be built.
    #[error("{0}")]
    Grid(#[from] GridError),
}

/// Where a cost model came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// Computed now (and written to the cache if possible), in this time.
    Computed(Timing),
    /// Read from this cache file.
    Cache(PathBuf),
}

/// Where a cost model computed now spent its time (s, wall).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Building the voxel grid.
    pub grid_s: f64,
    /// Planning every move: the gun's path search and the arm's checks (in parallel).
    pub moves_s: f64,
    /// Encoding the model and writing the cache file.
    pub write_s: f64,
}

/// A cost model read back from cache file bytes, if it is whole and is the one for `cell`
/// under `key`: JSON of the right shape, the key, the cell's robots in order, joints that the
/// robot reaches by the cell's own reach table, moves between those joints (or home) that
/// begin and end exactly at their configurations, with
/// finite, non-negative lengths and times and finite joint samples within the joint limits,
/// each pair at most once. Anything else is an error naming what is wrong: the caller plans
/// afresh instead of trusting a damaged or foreign file.
pub fn decode_cache(bytes: &[u8], cell: &Cell, key: &str) -> Result<CostModel, String> {
    let m: CostModel = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
    if m.key != key {
        return Err(format!("key {} is not {key}", m.key));
    }
    if m.robots.len() != cell.robots.len() {
        return Err(format!("{} robots, the cell has {}", m.robots.len(), cell.robots.len()));
    }
    for (r, (rc, robot)) in m.robots.iter().zip(&cell.robots).enumerate() {
        if rc.robot != robot.id {
            return Err(format!("robot {r} is '{}', the cell's is '{}'", rc.robot, robot.id));
        }
        let reached: Vec<usize> =
            (0..cell.joints.len()).filter(|&j| cell.reach[j][r].is_ok()).collect();
        if rc.joints != reached {
            return Err(format!(
                "{}: joints {:?} are not the ones it reaches",
                rc.robot, rc.joints
            ));
        }
        let known = |n: Node| match n {
            Node::Home => true,
            Node::Joint(j) => reached.binary_search(&j).is_ok(),
        };
        // Where a move must begin and end: home, or the joint's approach configuration.
        let config = |n: Node| match n {
            Node::Home => Some(robot.home),
            Node::Joint(j) => cell.reach[j][r].as_ref().ok().map(|x| x.approach),
        };
        let at = |q: Option<&Joints>, n: Node| matches!((q, config(n)), (Some(q), Some(c)) if (0..6).all(|i| (q[i] - c[i]).abs() <= 1e-9));
        let mut pairs = std::collections::HashSet::new();
        for e in &rc.edges {
            let ok = known(e.from)
                && known(e.to)
                && e.from != e.to
                && pairs.insert((e.from, e.to))
                && [e.length, e.detour, e.time, e.min_clearance].iter().all(|x| x.is_finite())
                && e.length >= 0.0
                && e.time >= 0.0
                && e.samples.len() >= 2
                && at(e.samples.first(), e.from)
                && at(e.samples.last(), e.to)
                && e.samples
                    .iter()
                    .all(|q| q.iter().all(|x| x.is_finite()) && robot.within_limits(q));
            if !ok {
                return Err(format!("{}: move {:?} → {:?} is damaged", rc.robot, e.from, e.to));
            }
        }
        for x in &rc.infeasible {
            if !(known(x.from) && known(x.to) && x.from != x.to && pairs.insert((x.from, x.to))) {
                return Err(format!(
                    "{}: infeasible {:?} → {:?} is damaged",
                    rc.robot, x.from, x.to
                ));
            }
        }
    }
    Ok(m)
}

/// Loads the cost model from the cache in `dir`, or builds the grid, computes it and writes
/// the cache atomically. A corrupt or foreign cache file is ignored and rewritten
/// ([`decode_cache`] decides).
pub fn load_or_compute(
    cell: &Cell,
    p: &CostParams,
    dir: &Path,
) -> Result<(CostModel, Option<VoxelGrid>, Source), CostError> {
    let key = cache_key(cell, p);
    let file = dir.join(format!("costs-{key}.json"));
    if let Ok(bytes) = std::fs::read(&file)
        && let Ok(m) = decode_cache(&bytes, cell, &key)
    {
        return Ok((CostModel { seconds: 0.0, ..m }, None, Source::Cache(file)));
    }
    let t0 = Instant::now();
    let grid = VoxelGrid::build(&cell.workpiece.mesh, &grid_params(cell, p))?;
    let grid_s = t0.elapsed().as_secs_f64();
    let m = compute(cell, &grid, p);
    let t1 = Instant::now();
    let _ = write_atomic(&file, &serde_json::to_vec(&m).unwrap_or_default());
    let timing = Timing { grid_s, moves_s: m.seconds, write_s: t1.elapsed().as_secs_f64() };
    Ok((m, Some(grid), Source::Computed(timing)))
}

fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cache key changes with the cell (its hash) and with every parameter that shapes the
    /// cost model, and not with the worker count, which changes no result (a plan is the same
    /// on any core count).
    #[test]
    fn the_cache_key_follows_the_cell_and_every_shaping_parameter() {
        let cell = Cell::load_default().unwrap();
        let base = CostParams::default();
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
            (
                "time model",
                CostParams {
                    time_model: match base.time_model {
                        TimeModel::Limits => TimeModel::Paper,
                        TimeModel::Paper => TimeModel::Limits,
                    },
                    ..base
                },
            ),
        ];
        for (what, p) in variants {
            assert_ne!(cache_key(&cell, &p), key, "{what} must change the key");
        }
        let workers = CostParams { threads: base.threads + 1, ..base };
        assert_eq!(cache_key(&cell, &workers), key, "the worker count changes no result");
        let mut other = cell.clone();
        other.hash.replace_range(0..1, if other.hash.starts_with('0') { "1" } else { "0" });
        assert_ne!(cache_key(&other, &base), key, "another cell");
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
