//! The A* reference on the voxel grid: optimal in steps inside a growing search box, then the
//! same shortcutting as the ant colony.

use weldcell_model::geometry::P3;

use super::shortcut::finish;
use super::{AcoParams, GunPath, NEIGHBOURS, SearchBox, SearchError, SegmentCheck, add, endpoints};
use crate::grid::{Idx, VoxelGrid};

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
    SCRATCH.with_borrow_mut(|scratch| {
        let found = astar_in(grid, bx, s, g, scratch);
        if scratch.rec.len() > KEPT_RECORDS {
            // A box as large as most of the grid: not kept for the thread's next search.
            *scratch = Scratch::default();
        }
        found
    })
}

/// The most voxel records a thread keeps between searches (8 bytes each: 16 MB).
const KEPT_RECORDS: usize = 1 << 21;

/// A search's working memory, kept per thread from one search to the next: the per-voxel
/// records are reset where the last search wrote them, not cleared in full (a box may hold
/// millions of voxels; a search touches a small part of them).
#[derive(Default)]
struct Scratch {
    /// Per voxel of the box (g, parent), side by side: a relaxation reads one and writes both,
    /// so one cache line instead of two. Unvisited: (u32::MAX, u32::MAX).
    rec: Vec<(u32, u32)>,
    /// The records written since the last reset.
    touched: Vec<u32>,
    /// buckets[k]: the open nodes with f = f0 + k, as (voxel, g) pairs.
    buckets: Vec<Vec<(Idx, u32)>>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::default();
}

fn astar_in(
    grid: &VoxelGrid,
    bx: &SearchBox,
    s: Idx,
    g: Idx,
    scratch: &mut Scratch,
) -> Option<(Vec<Idx>, usize)> {
    let n = bx.len();
    let Scratch { rec, touched, buckets } = scratch;
    for &i in touched.iter() {
        rec[i as usize] = (u32::MAX, u32::MAX);
    }
    touched.clear();
    if rec.len() < n {
        rec.resize(n, (u32::MAX, u32::MAX));
    }
    for b in buckets.iter_mut() {
        b.clear();
    }
    let h = |i: Idx| ((i[0] - g[0]).abs() + (i[1] - g[1]).abs() + (i[2] - g[2]).abs()) as u32;
    let f0 = h(s);
    if buckets.is_empty() {
        buckets.push(Vec::new());
    }
    buckets[0].push((s, 0));
    let si = bx.local(s);
    rec[si].0 = 0;
    touched.push(si as u32);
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
                    if rec[ni].0 == u32::MAX {
                        touched.push(ni as u32);
                    }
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
