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

use rand::Rng;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use weldcell_model::geometry::P3;
use weldcell_model::workpiece::Workpiece;

use crate::grid::{Idx, VoxelGrid};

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

/// A* (6-neighbour, unit steps, Manhattan heuristic: optimal in steps) from `start` to `goal`,
/// then the same shortcutting as the ant colony.
pub fn astar(
    grid: &VoxelGrid,
    check: &SegmentCheck<'_>,
    start: &P3,
    goal: &P3,
) -> Result<GunPath, SearchError> {
    let (s, g) = endpoints(grid, check, start, goal)?;
    let mut margin = AcoParams::default().margin;
    loop {
        let bx = SearchBox::new(grid, s, g, margin);
        if let Some((path, expanded)) = astar_box(grid, &bx, s, g) {
            return Ok(finish(grid, check, start, goal, &path, expanded));
        }
        if bx.is_whole(grid) {
            return Err(SearchError::NoPath);
        }
        margin *= 2;
    }
}

/// A* inside one box. Steps are unit and the Manhattan heuristic is consistent, so f grows
/// by 0 or 2 per step and never falls: the open list is a bucket per f (an array of stacks),
/// and among equal f the node pushed last — the deepest — is expanded first, which walks
/// straight down a tie plateau instead of widening it (the same optimal length in steps).
fn astar_box(grid: &VoxelGrid, bx: &SearchBox, s: Idx, g: Idx) -> Option<(Vec<Idx>, usize)> {
    let n = bx.len();
    // Per voxel (g, parent), side by side: a relaxation reads one and writes both, so one
    // cache line instead of two.
    let mut rec = vec![(u32::MAX, u32::MAX); n];
    let h = |i: Idx| ((i[0] - g[0]).abs() + (i[1] - g[1]).abs() + (i[2] - g[2]).abs()) as u32;
    let f0 = h(s);
    // buckets[k]: the open nodes with f = f0 + k, as (voxel, g) pairs.
    let mut buckets: Vec<Vec<(Idx, u32)>> = vec![vec![(s, 0)]];
    rec[bx.local(s)].0 = 0;
    let mut expanded = 0usize;
    let mut found = false;
    let mut k = 0usize;
    'search: while k < buckets.len() {
        while let Some((cur, gc)) = buckets[k].pop() {
            let ci = bx.local(cur);
            if gc > rec[ci].0 {
                continue;
            }
            expanded += 1;
            if cur == g {
                found = true;
                break 'search;
            }
            for d in NEIGHBOURS {
                let nb = add(cur, d);
                if !bx.contains(nb) || grid.is_blocked(nb) {
                    continue;
                }
                let ni = bx.local(nb);
                if gc + 1 < rec[ni].0 {
                    rec[ni] = (gc + 1, ci as u32);
                    let f = (gc + 1 + h(nb) - f0) as usize;
                    if f >= buckets.len() {
                        buckets.resize_with(f + 1, Vec::new);
                    }
                    buckets[f].push((nb, gc + 1));
                }
            }
        }
        k += 1;
    }
    if !found {
        return None;
    }
    let mut path = vec![g];
    let mut ci = bx.local(g);
    while rec[ci].1 != u32::MAX {
        ci = rec[ci].1 as usize;
        let x = (ci % bx.dims[0]) as i32 + bx.lo[0];
        let y = ((ci / bx.dims[0]) % bx.dims[1]) as i32 + bx.lo[1];
        let z = (ci / (bx.dims[0] * bx.dims[1])) as i32 + bx.lo[2];
        path.push([x, y, z]);
    }
    path.reverse();
    Some((path, expanded))
}

/// The paper's ant colony from `start` to `goal` (see the module doc for the details).
pub fn aco(
    grid: &VoxelGrid,
    check: &SegmentCheck<'_>,
    start: &P3,
    goal: &P3,
    p: &AcoParams,
) -> Result<GunPath, SearchError> {
    let (s, g) = endpoints(grid, check, start, goal)?;
    let (ls, lg) = local_ends(grid, check, s, g);
    let mut margin = p.margin.max(1);
    let manhattan: i32 = (0..3).map(|k| (ls[k] - lg[k]).abs()).sum();
    let limit = (p.walk_factor * manhattan.max(1) as usize).clamp(1, p.max_steps);
    for round in 0u64.. {
        let bx = SearchBox::new(grid, ls, lg, margin);
        if let Some((finalists, work)) = colony(grid, &bx, ls, lg, p, limit, round) {
            // The straight stretches s → ls and lg → g were checked exactly by `local_ends`.
            let mut answer: Option<GunPath> = None;
            for local in finalists {
                let mut path = Vec::with_capacity(local.len() + 2);
                if ls != s {
                    path.push(s);
                }
                path.extend_from_slice(&local);
                if lg != g {
                    path.push(g);
                }
                let gp = finish(grid, check, start, goal, &path, work);
                if answer.as_ref().is_none_or(|a| gp.length < a.length) {
                    answer = Some(gp);
                }
            }
            if let Some(a) = answer {
                return Ok(a);
            }
        }
        if bx.is_whole(grid) {
            break;
        }
        margin *= 2;
    }
    Err(SearchError::NoPath)
}

/// The paper's *local* search: the colony starts from the straight move and searches only
/// around the stretch of it that the obstacle blocks. Walks the straight line from `s` to `g`
/// (quarter-voxel samples) and returns the last free voxel before its first blocked cube and
/// the first free voxel after its last blocked one, each only where the straight move to it
/// from `s` (to `g` from it) is exactly clear; otherwise `s` (`g`) itself.
fn local_ends(grid: &VoxelGrid, check: &SegmentCheck<'_>, s: Idx, g: Idx) -> (Idx, Idx) {
    let (a, b) = (grid.centre(s), grid.centre(g));
    let steps = (((b - a).norm() / grid.cell) * 4.0).ceil().max(1.0) as usize;
    let mut line: Vec<Idx> = Vec::with_capacity(steps / 4 + 2);
    for k in 0..=steps {
        let p = a + (b - a) * (k as f64 / steps as f64);
        if let Some(v) = grid.voxel_of(&p)
            && line.last() != Some(&v)
        {
            line.push(v);
        }
    }
    let first = line.iter().position(|&v| grid.is_blocked(v));
    let last = line.iter().rposition(|&v| grid.is_blocked(v));
    let (Some(first), Some(last)) = (first, last) else {
        return (s, g);
    };
    let ls = if first > 0 { line[first - 1] } else { s };
    let lg = line.get(last + 1).copied().unwrap_or(g);
    let ls = if ls == s || check.clear(&a, &grid.centre(ls)) { ls } else { s };
    let lg = if lg == g || check.clear(&grid.centre(lg), &b) { lg } else { g };
    (ls, lg)
}

/// An `f32` cut to its upper 16 bits (bfloat16: the full exponent, 8 bits of mantissa). The
/// ants' table holds its weights so, halving what a step reads; a roulette does not need more
/// than 0.4 % precision, and a positive normal weight stays positive.
fn to_bf16(x: f32) -> u16 {
    (x.to_bits() >> 16) as u16
}

fn from_bf16(x: u16) -> f32 {
    f32::from_bits(u32::from(x) << 16)
}

/// An ant's walk as a share reports it: arrived, steps taken, and the path if it arrived.
type Walked = (bool, usize, Vec<usize>);

/// One ant's walk from `s` to `goal` on the padded table (see [`colony`]): `weight` is
/// τ^α·η^β per cube (0 for blocked cubes and the border, positive otherwise), `taboo` the
/// thread's stamps (`stamp` where this ant has been), `togo` the Manhattan distance to the
/// goal. Returns whether the ant arrived and the steps it took; the path (padded local
/// indices) is left in `path`.
///
/// A step reads its six neighbours without branching on them — a taboo or blocked one
/// weighs 0 — and picks by roulette over the running sums: the same distribution as
/// testing one neighbour after the other, without the mispredicted branches.
#[allow(clippy::too_many_arguments)]
fn walk(
    weight: &[u16],
    togo: &[u16],
    offsets: &[isize; 6],
    s: usize,
    goal: usize,
    limit: usize,
    rng: &mut Pcg64Mcg,
    taboo: &mut [u8],
    stamp: u8,
    path: &mut Vec<usize>,
) -> (bool, usize) {
    path.clear();
    path.push(s);
    taboo[s] = stamp;
    let mut steps = 0usize;
    while let Some(&cur) = path.last() {
        if cur == goal {
            return (true, steps);
        }
        steps += 1;
        // Every step back or forth counts, and the goal is at least `togo` steps away: an
        // ant that cannot arrive within the limit any more stops now (exact: it would not
        // have arrived, and no other ant depends on it).
        if steps + usize::from(togo[cur]) > limit {
            return (false, steps);
        }
        let mut nb = [0usize; 6];
        let mut cum = [0.0f32; 6];
        let mut total = 0.0f32;
        let mut goal_next = false;
        for k in 0..6 {
            // The table has a blocked border, so a neighbour index never leaves it.
            let li = (cur as isize + offsets[k]) as usize;
            nb[k] = li;
            goal_next |= li == goal;
            let w = if taboo[li] == stamp { 0.0 } else { from_bf16(weight[li]) };
            total += w;
            cum[k] = total;
        }
        if goal_next {
            path.push(goal);
            continue;
        }
        if total <= 0.0 {
            // Dead end: step back; the dead end stays taboo.
            path.pop();
            continue;
        }
        let r = rng.r#gen::<f32>() * total;
        // The first neighbour whose running sum exceeds r (a neighbour of weight 0 never
        // is: its sum equals the one before); rounding can leave r at the total, and then
        // the last neighbour with weight is taken.
        let mut pick = cum.iter().filter(|&&c| c <= r).count();
        if pick == 6 {
            pick =
                (0..6).rev().find(|&k| cum[k] > if k == 0 { 0.0 } else { cum[k - 1] }).unwrap_or(0);
        }
        taboo[nb[pick]] = stamp;
        path.push(nb[pick]);
    }
    (false, steps)
}

/// The colony inside one search box. The box is copied into tables padded with one blocked
/// cube on every side: τ (over the lazy evaporation's scale) and η^β per cube, and the
/// product τ^α·η^β that the ants read — two bytes per cube (bfloat16, 0 for blocked cubes
/// and the border), so that a step's six reads stay in cache — and the Manhattan distance to
/// the goal; each thread has a byte of taboo stamps per cube.
fn colony(
    grid: &VoxelGrid,
    bx: &SearchBox,
    s: Idx,
    g: Idx,
    p: &AcoParams,
    first_limit: usize,
    round: u64,
) -> Option<(Vec<Vec<Idx>>, usize)> {
    let pd = [bx.dims[0] + 2, bx.dims[1] + 2, bx.dims[2] + 2];
    let n = pd[0] * pd[1] * pd[2];
    let pl = |i: Idx| -> usize {
        (i[0] - bx.lo[0] + 1) as usize
            + pd[0] * ((i[1] - bx.lo[1] + 1) as usize + pd[1] * (i[2] - bx.lo[2] + 1) as usize)
    };
    // d^β by multiplications where β is a whole number (the paper's 11), else powf.
    let whole_beta = (p.beta.fract() == 0.0 && p.beta.abs() <= 64.0).then_some(p.beta as i32);
    let pow_beta = |d: f64| whole_beta.map_or_else(|| d.powf(p.beta), |b| d.powi(b));
    let mut tau = vec![p.tau0 as f32; n];
    let mut eta = vec![0.0f32; n];
    let mut togo = vec![u16::MAX; n];
    for z in bx.lo[2]..=bx.hi[2] {
        for y in bx.lo[1]..=bx.hi[1] {
            for x in bx.lo[0]..=bx.hi[0] {
                let i = [x, y, z];
                if grid.is_blocked(i) {
                    continue;
                }
                let li = pl(i);
                let m = (x - g[0]).abs() + (y - g[1]).abs() + (z - g[2]).abs();
                togo[li] = u16::try_from(m).unwrap_or(u16::MAX);
                let d = [(x - g[0]) as f64, (y - g[1]) as f64, (z - g[2]) as f64];
                let d = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                // f32 keeps the table small; (1/d)^11 stays normal for d < ~3000 voxels and
                // is floored at the smallest positive value beyond that.
                eta[li] = if d > 0.0 {
                    (pow_beta(d).recip() as f32).max(f32::MIN_POSITIVE)
                } else {
                    f32::MAX
                };
            }
        }
    }
    let unit_alpha = p.alpha == 1.0;
    // Free cubes weigh at least the smallest normal f32, blocked ones (η^β = 0) nothing.
    let weight_of = |t: f32, e: f32| -> f32 {
        if e == 0.0 {
            return 0.0;
        }
        let t = if unit_alpha { t } else { t.powf(p.alpha as f32) };
        (t * e).max(f32::MIN_POSITIVE)
    };
    let weight: Vec<u16> = tau.iter().zip(&eta).map(|(&t, &e)| to_bf16(weight_of(t, e))).collect();
    let (sx, sy) = (pd[0] as isize, (pd[0] * pd[1]) as isize);
    let offsets = [1, -1, sx, -sx, sy, -sy];
    let (sl, gl) = (pl(s), pl(g));
    let threads = p.threads.clamp(1, p.ants.max(1));
    let per = p.ants.div_ceil(threads);
    // The ants of one share of an iteration, on one thread's taboo table and path buffer.
    // Ant a of iteration `it` walks with its own RNG, so the iteration's result is the same
    // on any number of threads; the deposits are applied in ant order.
    let share = |t: usize,
                 it: usize,
                 limit: usize,
                 weight: &[u16],
                 (taboo, stamp, path): &mut (Vec<u8>, u8, Vec<usize>)|
     -> Vec<Walked> {
        let ants = (t * per)..((t + 1) * per).min(p.ants);
        let mut out = Vec::with_capacity(ants.len());
        for a in ants {
            // Stamps 1..=255 name the ants; when they run out, the marks are wiped.
            if *stamp == u8::MAX {
                taboo.fill(0);
                *stamp = 0;
            }
            *stamp += 1;
            let mut rng = Pcg64Mcg::seed_from_u64(ant_seed(p.seed, round, it, a));
            let (arrived, steps) =
                walk(weight, &togo, &offsets, sl, gl, limit, &mut rng, taboo, *stamp, path);
            out.push((arrived, steps, if arrived { path.clone() } else { Vec::new() }));
        }
        out
    };
    let new_worker = || (vec![0u8; n], 0u8, Vec::with_capacity(1024));
    // The colony's best paths, shortest first, distinct.
    let mut best: Vec<Vec<usize>> = Vec::new();
    let keep = p.finalists.max(1);
    let mut work = 0usize;
    let mut limit = first_limit;
    let mut scale = 1.0f64;
    // The other threads live as long as the colony (a spawn per iteration costs more than a
    // small colony's iteration on this kind of machine): each gets (iteration, limit), walks
    // its share on the table as it stands, and sends the walks back; this thread walks the
    // last share meanwhile, then applies the iteration's deposits while the others wait.
    let table = std::sync::RwLock::new(weight);
    std::thread::scope(|sc| {
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let mut jobs = Vec::with_capacity(threads - 1);
        for t in 0..threads - 1 {
            let (job_tx, job_rx) = std::sync::mpsc::channel::<(usize, usize)>();
            jobs.push(job_tx);
            let (done_tx, table, share) = (done_tx.clone(), &table, &share);
            sc.spawn(move || {
                let mut mine = new_worker();
                while let Ok((it, limit)) = job_rx.recv() {
                    // A panic is sent back as such, so that this thread cannot wait forever.
                    let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let w = table.read().unwrap_or_else(|e| e.into_inner());
                        share(t, it, limit, &w, &mut mine)
                    }));
                    let failed = out.is_err();
                    if done_tx.send((t, out.ok())).is_err() || failed {
                        break;
                    }
                }
            });
        }
        drop(done_tx);
        let mut mine = new_worker();
        for it in 0..p.iterations {
            for job in &jobs {
                // A worker that is gone has panicked; the scope reports it when it ends.
                let _ = job.send((it, limit));
            }
            let last = {
                let w = table.read().unwrap_or_else(|e| e.into_inner());
                share(threads - 1, it, limit, &w, &mut mine)
            };
            let mut walked: Vec<Option<Vec<Walked>>> = vec![None; threads];
            walked[threads - 1] = Some(last);
            for _ in 0..threads - 1 {
                let (t, out) = done_rx.recv().expect("the ants' threads are gone");
                walked[t] = Some(out.expect("an ant's walk panicked"));
            }
            let mut deposits: Vec<(Vec<usize>, f64)> = Vec::with_capacity(p.ants);
            for (arrived, steps, path) in walked.into_iter().flatten().flatten() {
                work += steps;
                if arrived {
                    let len = (path.len() - 1) as f64;
                    if !best.contains(&path)
                        && (best.len() < keep || best.last().is_some_and(|b| path.len() < b.len()))
                    {
                        let at = best.partition_point(|b| b.len() <= path.len());
                        best.insert(at, path.clone());
                        best.truncate(keep);
                    }
                    deposits.push((path, p.q / len.max(1.0)));
                }
            }
            limit = match best.first() {
                // Nobody arrived yet: give the next iteration's ants twice the walk.
                None => (limit * 2).min(p.max_steps),
                // An ant walking twice the best path cannot shorten it.
                Some(b) => (limit.max(first_limit)).min(2 * (b.len() - 1)).max(1),
            };
            // Evaporation, lazily: `tau` holds τ / scale. The roulette does not depend on a
            // common factor of every τ, so the ants read the table as it is; a deposit is
            // divided by the scale, and the table is renormalised before the scale leaves
            // f32's range.
            let mut weight = table.write().unwrap_or_else(|e| e.into_inner());
            scale *= p.rho;
            if scale < 1e-12 {
                for (t, (w, &e)) in tau.iter_mut().zip(weight.iter_mut().zip(&eta)) {
                    *t = (f64::from(*t) * scale) as f32;
                    *w = to_bf16(weight_of(*t, e));
                }
                scale = 1.0;
            }
            for (path, dt) in &deposits {
                for &i in path {
                    tau[i] += (*dt / scale) as f32;
                }
            }
            for (path, _) in &deposits {
                for &i in path {
                    weight[i] = to_bf16(weight_of(tau[i], eta[i]));
                }
            }
        }
        // Closing the job channels ends the workers.
        drop(jobs);
    });
    let to_idx = |li: usize| {
        let x = (li % pd[0]) as i32 - 1 + bx.lo[0];
        let y = ((li / pd[0]) % pd[1]) as i32 - 1 + bx.lo[1];
        let z = (li / (pd[0] * pd[1])) as i32 - 1 + bx.lo[2];
        [x, y, z]
    };
    if best.is_empty() {
        return None;
    }
    Some((best.into_iter().map(|b| b.into_iter().map(to_idx).collect()).collect(), work))
}

/// The seed of ant `a` in iteration `it` of search round `round` (a SplitMix64 mix).
fn ant_seed(seed: u64, round: u64, it: usize, a: usize) -> u64 {
    let mut z = seed
        ^ round.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (it as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9)
        ^ (a as u64).wrapping_mul(0x94D0_49BB_1331_11EB);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn polyline_length(pts: &[P3]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Turns a voxel path into the shortcut polyline from `start` to `goal`.
fn finish(
    grid: &VoxelGrid,
    check: &SegmentCheck<'_>,
    start: &P3,
    goal: &P3,
    path: &[Idx],
    work: usize,
) -> GunPath {
    let mut pts = Vec::with_capacity(path.len() + 2);
    pts.push(*start);
    pts.extend(path.iter().map(|i| grid.centre(*i)));
    pts.push(*goal);
    let raw_length = polyline_length(&pts);
    let points = shortcut(check, &pts);
    GunPath { raw_length, length: polyline_length(&points), points, work }
}

/// The paper's second optimisation: drop nodes and reconnect while the segment stays clear,
/// then pull the remaining nodes taut.
pub fn shortcut(check: &SegmentCheck<'_>, pts: &[P3]) -> Vec<P3> {
    if pts.len() <= 2 {
        return pts.to_vec();
    }
    // Greedy farthest-visible string pulling.
    let mut out = vec![pts[0]];
    let mut i = 0;
    while i < pts.len() - 1 {
        let mut j = pts.len() - 1;
        while j > i + 1 && !check.clear(&pts[i], &pts[j]) {
            j -= 1;
        }
        out.push(pts[j]);
        i = j;
    }
    // Pull taut: drop a node whose neighbours see each other; otherwise move it by pattern
    // search (the six axis directions and toward its neighbours' midpoint, steps halving from
    // 20 mm to 0.5 mm) while that shortens the path and both segments stay clear.
    let mut last_len = polyline_length(&out);
    for _ in 0..20 {
        let mut k = 1;
        while k + 1 < out.len() {
            let (a, b) = (out[k - 1], out[k + 1]);
            if check.clear(&a, &b) {
                out.remove(k);
                continue;
            }
            let mut p = out[k];
            let cost = |q: &P3| (q - a).norm() + (b - q).norm();
            let mut step = 0.02;
            while step > 0.0005 {
                let mid = nalgebra::center(&a, &b) - p;
                let mid = if mid.norm() > 1e-12 { mid.normalize() } else { mid };
                let dirs = [
                    mid,
                    nalgebra::Vector3::x(),
                    -nalgebra::Vector3::x(),
                    nalgebra::Vector3::y(),
                    -nalgebra::Vector3::y(),
                    nalgebra::Vector3::z(),
                    -nalgebra::Vector3::z(),
                ];
                let mut moved = false;
                for d in dirs {
                    let q = p + d * step;
                    if cost(&q) < cost(&p) - 1e-9 && check.clear(&a, &q) && check.clear(&q, &b) {
                        p = q;
                        moved = true;
                        break;
                    }
                }
                if !moved {
                    step *= 0.5;
                }
            }
            out[k] = p;
            k += 1;
        }
        let len = polyline_length(&out);
        if last_len - len < 1e-5 {
            break;
        }
        last_len = len;
    }
    out
}

/// A seed-independent helper for tests: whether every segment of `pts` is clear.
pub fn polyline_clear(check: &SegmentCheck<'_>, pts: &[P3]) -> bool {
    pts.windows(2).all(|w| check.clear(&w[0], &w[1]))
}
