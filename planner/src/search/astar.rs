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
