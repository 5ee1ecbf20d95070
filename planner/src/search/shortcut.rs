//! The paper's second optimisation: a voxel path turned into a polyline, shortcut and pulled
//! taut while every segment stays exactly clear.

use weldcell_model::geometry::P3;

use super::{GunPath, SegmentCheck};
use crate::grid::{Idx, VoxelGrid};

fn polyline_length(pts: &[P3]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Turns a voxel path into the shortcut polyline from `start` to `goal`.
pub(super) fn finish(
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
