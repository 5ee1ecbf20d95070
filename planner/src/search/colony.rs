//! The paper's ant colony on the voxel grid: the local search between the obstacle's ends,
//! the colony's threads and lazily evaporated pheromone table, and one ant's walk.

use rand::Rng;
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use weldcell_model::geometry::P3;

use super::shortcut::finish;
use super::{AcoParams, GunPath, SearchBox, SearchError, SegmentCheck, endpoints};
use crate::grid::{Idx, VoxelGrid};

/// The paper's ant colony from `start` to `goal` (see the module doc of [`crate::search`] for
/// the details).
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
