//! Local obstacle avoidance for the gun (the paper's §3.2): ant-colony search on the dilated
//! voxel grid, then the "second optimisation" (shortcutting), plus an A* reference on the
//! same grid with the same shortcutting.
//!
//! # Where the paper leaves gaps
//! - Heuristic η = 1 / (Euclidean distance to the goal in voxels); a neighbour that *is* the
//!   goal is taken at once.
//! - Pheromone lives on nodes (the paper initialises "the pheromones for all points" to 0.5).
//!   ρ = 0.9 is the **retained** share: after each iteration τ ← ρ·τ + Σ Q / L over the nodes
//!   of every ant that arrived, with L its length in voxels. (Read as the evaporated share,
//!   90 % of the memory would vanish every iteration and the colony would not learn.)
//! - Dead ends: an ant with no free, unvisited neighbour steps back (the dead end stays in its
//!   taboo list) and chooses again; an ant that backs out of the start, or walks more than its
//!   iteration's walk limit, is not recorded.
//! - *Local* search, as the paper puts it: the colony starts from the straight move and
//!   searches only between the last free cube before the obstacle's first blocked cube on the
//!   straight line and the first free cube after its last one (each used only where the
//!   straight move to it is exactly clear); the straight stretches are kept.
//! - Walk limits (ours; the paper has none): the first iteration's ants walk at most
//!   [`AcoParams::walk_factor`] × the Manhattan distance, doubled after an iteration in which
//!   no ant arrived (up to [`AcoParams::max_steps`]); once an ant has arrived, at most twice
//!   the best path — an ant that walks farther cannot shorten it. This is what makes the
//!   colony fast: with η = 1/d and β = 11, η barely changes between neighbours 50–150 cubes
//!   from the goal, so the early ants wander thousands of steps.
//! - Answer: the colony's [`AcoParams::finalists`] shortest distinct paths (by cube count) are
//!   each shortcut, and the shortest result is the answer — the path shortest in cubes can
//!   lie on the far side of a rib, where shortcutting cannot cross back.
//! - An ant stops as soon as its steps plus its Manhattan distance to the goal exceed the
//!   walk limit (it could not arrive within it; exact, since no other ant depends on it).
//! - The table the ants read is one bfloat16 weight τ^α·η^β per cube (0 where blocked) and
//!   a byte of taboo stamps per cube and thread, read without branching on the neighbours;
//!   the threads live as long as the colony (2.2–2.5 × faster per query than a table of
//!   `f32` pairs and `u32` stamps with a spawn per iteration; the same lengths up to the
//!   roulette's rounding).
//! - Evaporation is applied lazily (the table holds τ over a common scale; the roulette does
//!   not see a common factor), so an iteration costs its ants' steps, not the box's size.
//! - The search runs inside the bounding box of start and goal plus `margin` voxels (20),
//!   doubled up to the whole grid while no ant arrives.
//! - The ants are not seeded with the A* path. Every ant has its own RNG seeded from the seed,
//!   the search round, the iteration and its number: a run is reproducible, and the same on
//!   any number of threads ([`AcoParams::threads`]).
//! - Shortcutting: greedy farthest-visible string pulling, then nodes are pulled toward the
//!   midpoint of their neighbours while both segments stay clear; "clear" is exact
//!   (capsule to mesh, [`SegmentCheck`]), never the grid.

mod astar;
mod colony;
mod shortcut;

use weldcell_model::geometry::P3;
use weldcell_model::workpiece::Workpiece;

use crate::grid::{Idx, VoxelGrid};

pub use astar::astar;
pub use colony::aco;
pub use shortcut::{polyline_clear, shortcut};

/// The paper's ant-colony parameters (defaults) and our fills.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AcoParams {
    /// Weight of the pheromone, α = 1.
    pub alpha: f64,
    /// Weight of the heuristic, β = 11.
    pub beta: f64,
    /// Retained pheromone share per iteration, ρ = 0.9.
    pub rho: f64,
    /// Pheromone quantity, Q = 5.
    pub q: f64,
    /// Iterations, N = 50.
    pub iterations: usize,
    /// Ants per iteration, M = 50.
    pub ants: usize,
    /// Initial pheromone, 0.5.
    pub tau0: f64,
    /// Search-box margin around start and goal (voxels), 20.
    pub margin: i32,
    /// An ant walking more steps than this is not recorded.
    pub max_steps: usize,
    /// The first iteration's walk limit, in multiples of the Manhattan distance (8).
    pub walk_factor: usize,
    /// The colony's best paths (by voxel count, distinct) that are shortcut; the shortest
    /// result is the answer (4).
    pub finalists: usize,
    /// Threads an iteration's ants walk on (2; the cost model, which runs moves in parallel,
    /// uses 1). The result does not depend on it: every ant has its own seeded RNG.
    pub threads: usize,
    /// RNG seed.
    pub seed: u64,
}

impl Default for AcoParams {
    fn default() -> Self {
        AcoParams {
            alpha: 1.0,
            beta: 11.0,
            rho: 0.9,
            q: 5.0,
            iterations: 50,
            ants: 50,
            tau0: 0.5,
            margin: 20,
            max_steps: 4000,
            walk_factor: 8,
            finalists: 4,
            threads: 2,
            seed: 1,
        }
    }
}

/// Why no gun path was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SearchError {
    /// The start lies inside an obstacle (or too close to the part to leave it).
    #[error(
        "the start ({0:.4}, {1:.4}, {2:.4}) m lies inside an obstacle or closer to the part than the gun clearance"
    )]
    StartBlocked(f64, f64, f64),
    /// The goal lies inside an obstacle.
    #[error(
        "the goal ({0:.4}, {1:.4}, {2:.4}) m lies inside an obstacle or closer to the part than the gun clearance"
    )]
    GoalBlocked(f64, f64, f64),
    /// The start or goal lies outside the grid.
    #[error("({0:.4}, {1:.4}, {2:.4}) m lies outside the grid")]
    OutsideGrid(f64, f64, f64),
    /// Start and goal are not connected through free cubes.
    #[error("no collision-free path: the goal is enclosed or unreachable within the grid")]
    NoPath,
}

/// Exact clearance checks of straight gun moves: the segment swept by a sphere of `radius`
/// (tip radius + d_ws) must not touch the mesh.
pub struct SegmentCheck<'a> {
    /// The workpiece.
    pub workpiece: &'a Workpiece,
    /// The clearance radius (m).
    pub radius: f64,
}

impl SegmentCheck<'_> {
    /// Whether the straight move `a`→`b` keeps `radius` from the mesh.
    pub fn clear(&self, a: &P3, b: &P3) -> bool {
        self.workpiece.capsule_clear(a, b, self.radius)
    }
}

/// A gun path found by a search, before and after shortcutting.
#[derive(Clone, Debug)]
pub struct GunPath {
    /// Voxel path length, start and goal points included (m).
    pub raw_length: f64,
    /// The shortcut polyline, from the start point to the goal point.
    pub points: Vec<P3>,
    /// Its length (m).
    pub length: f64,
    /// Voxels expanded (A*) or ant steps taken (ACO): the search's work.
    pub work: usize,
}

const NEIGHBOURS: [Idx; 6] = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]];

#[inline]
fn add(a: Idx, b: Idx) -> Idx {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The search box: voxel index bounds (inclusive) and a dense local indexing.
#[derive(Clone, Copy, Debug)]
struct SearchBox {
    lo: Idx,
    hi: Idx,
    dims: [usize; 3],
}

impl SearchBox {
    fn new(grid: &VoxelGrid, a: Idx, b: Idx, margin: i32) -> Self {
        let mut lo = [0; 3];
        let mut hi = [0; 3];
        for k in 0..3 {
            lo[k] = (a[k].min(b[k]) - margin).max(0);
            hi[k] = (a[k].max(b[k]) + margin).min(grid.dims[k] as i32 - 1);
        }
        let dims = [0, 1, 2].map(|k| (hi[k] - lo[k] + 1) as usize);
        SearchBox { lo, hi, dims }
    }
    fn is_whole(&self, grid: &VoxelGrid) -> bool {
        self.lo == [0; 3] && (0..3).all(|k| self.hi[k] == grid.dims[k] as i32 - 1)
    }
    #[inline]
    fn contains(&self, i: Idx) -> bool {
        (0..3).all(|k| i[k] >= self.lo[k] && i[k] <= self.hi[k])
    }
    #[inline]
    fn local(&self, i: Idx) -> usize {
        (i[0] - self.lo[0]) as usize
            + self.dims[0]
                * ((i[1] - self.lo[1]) as usize + self.dims[1] * (i[2] - self.lo[2]) as usize)
    }
    fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// Finds the free voxel nearest `p` (at most 8 voxels away) that a straight move from `p`
/// reaches with the clearance: the entry into the grid search for points that sit in a
/// blocked voxel (an approach point closer to the part than the dilation, say).
fn entry_voxel(grid: &VoxelGrid, check: &SegmentCheck<'_>, p: &P3) -> Option<Idx> {
    let v = grid.voxel_of(p)?;
    if !grid.is_blocked(v) && check.clear(p, &grid.centre(v)) {
        return Some(v);
    }
    let mut best: Option<(f64, Idx)> = None;
    for r in 1..=8i32 {
        for dz in -r..=r {
            for dy in -r..=r {
                for dx in -r..=r {
                    if dx.abs().max(dy.abs()).max(dz.abs()) != r {
                        continue;
                    }
                    let i = add(v, [dx, dy, dz]);
                    if !grid.contains(i) || grid.is_blocked(i) {
                        continue;
                    }
                    let c = grid.centre(i);
                    let d = (c - p).norm();
                    if best.is_some_and(|(bd, _)| bd <= d) {
                        continue;
                    }
                    if check.clear(p, &c) {
                        best = Some((d, i));
                    }
                }
            }
        }
        if best.is_some() {
            break;
        }
    }
    best.map(|(_, i)| i)
}

fn endpoints(
    grid: &VoxelGrid,
    check: &SegmentCheck<'_>,
    start: &P3,
    goal: &P3,
) -> Result<(Idx, Idx), SearchError> {
    for p in [start, goal] {
        if grid.voxel_of(p).is_none() {
            return Err(SearchError::OutsideGrid(p.x, p.y, p.z));
        }
    }
    let s = entry_voxel(grid, check, start)
        .ok_or(SearchError::StartBlocked(start.x, start.y, start.z))?;
    let g =
        entry_voxel(grid, check, goal).ok_or(SearchError::GoalBlocked(goal.x, goal.y, goal.z))?;
    Ok((s, g))
}
