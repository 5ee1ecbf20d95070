//! The workpiece: a triangle mesh in the world frame, an AABB tree over its triangles and a
//! precomputed distance field, for exact capsule-to-workpiece distances on the hot path.
//!
//! # How a query works
//! The distance field stores, for the centre of every cell of a regular grid around the part,
//! the exact distance to the mesh and the nearest triangle (its place in the tree's leaf
//! order, where its corners are). A capsule query
//!
//! 1. walks the cells along the capsule's axis; the field gives a lower bound on the axis's
//!    distance (Lipschitz: a point within `r` of a cell centre is at least `D(c) − r` from the
//!    mesh) and, from the cells' nearest triangles, a tight upper bound;
//! 2. returns early when the lower bound is above the caller's cut-off;
//! 3. otherwise refines exactly: a branch-and-bound walk of the AABB tree visits only the nodes
//!    whose boxes, grown by the current upper bound, the axis passes through, and tests their
//!    triangles exactly.
//!
//! The answer is exact (the same as a brute-force test of every triangle); the field only
//! prunes. Outside the grid the tree alone answers.

mod bounds;
mod bvh;
mod distance_field;
mod mesh;

pub use bvh::Bvh;
pub use distance_field::DistanceField;
pub use mesh::Mesh;

use crate::geometry::{P3, SegSeg, segment_triangle};

/// The workpiece ready for queries.
#[derive(Clone, Debug)]
pub struct Workpiece {
    /// The mesh in the world frame.
    pub mesh: Mesh,
    bvh: Bvh,
    field: DistanceField,
}

/// The distance field's view of a segment: a lower bound on its distance to the mesh and the
/// nearest triangles of its two closest cells.
#[derive(Clone, Copy, Debug)]
pub struct FieldScan {
    /// Lower bound on the segment's distance to the mesh (−∞ if the segment leaves the grid).
    pub lower: f64,
    /// The segment leaves the grid somewhere.
    pub outside: bool,
    /// The two nearest triangles (in the tree's leaf order) and their cells' distances.
    best: [(f32, u32); 2],
}

/// The closest points of a capsule and the workpiece.
#[derive(Clone, Copy, Debug)]
pub struct WorkpieceHit {
    /// Capsule surface to mesh distance (negative: penetration of the capsule's radius).
    pub distance: f64,
    /// Closest point on the capsule's axis.
    pub on_axis: P3,
    /// Closest point on the mesh.
    pub on_mesh: P3,
    /// Index of the triangle holding `on_mesh`.
    pub triangle: usize,
}

/// Cell size of the distance field (m). Coarser cells prune less; finer cells cost memory.
pub const FIELD_CELL: f64 = 0.02;
/// How far the field extends beyond the mesh bounds (m).
pub const FIELD_MARGIN: f64 = 0.25;

/// The most distance-field cells a workpiece may have (8 bytes each: 400 MB).
pub const MAX_FIELD_CELLS: usize = 50_000_000;

/// How many distance-field cells a mesh with bounds `lo`–`hi` needs (f64: it may be absurd).
pub fn field_cells_for(lo: &P3, hi: &P3) -> f64 {
    (0..3).map(|k| (((hi[k] - lo[k]) + 2.0 * FIELD_MARGIN) / FIELD_CELL).ceil().max(1.0)).product()
}

impl Workpiece {
    /// Builds the tree and the distance field for a mesh already in the world frame.
    pub fn new(mesh: Mesh) -> Self {
        let bvh = Bvh::build(&mesh);
        let field = DistanceField::build(&mesh, &bvh, FIELD_CELL, FIELD_MARGIN);
        Workpiece { mesh, bvh, field }
    }

    /// Number of distance-field cells.
    pub fn field_cells(&self) -> usize {
        self.field.len()
    }

    /// A lower bound on the distance from the ball of `radius` about `centre` to the mesh,
    /// from one field lookup (negative where the ball may touch it): what rules out a
    /// capsule by its bounding sphere before its axis is scanned.
    #[inline]
    pub fn ball_lower(&self, centre: &P3, radius: f64) -> f64 {
        self.field.point_lower(centre) - radius
    }

    /// What the distance field says about the axis `a`–`b`, without touching a triangle.
    pub fn scan(&self, a: &P3, b: &P3) -> FieldScan {
        let f = &self.field;
        let len = (b - a).norm();
        // Samples at most a cell apart.
        let steps = ((len / f.cell).ceil() as usize).max(1);
        let step = len / steps as f64;
        let mut scan = FieldScan {
            lower: f64::INFINITY,
            outside: false,
            best: [(f32::INFINITY, u32::MAX); 2],
        };
        for i in 0..=steps {
            let p = a + (b - a) * (i as f64 / steps as f64);
            match f.locate(&p) {
                Some((ci, centre)) => {
                    let (d, t) = f.cells[ci];
                    // The distance is 1-Lipschitz: points of the axis within step/2 of p are
                    // at least D(centre) − |p − centre| − step/2 from the mesh.
                    let off = (p - centre).norm();
                    scan.lower = scan.lower.min(f64::from(d) - off - 0.5 * step);
                    if d < scan.best[0].0 {
                        if scan.best[0].1 != t {
                            scan.best[1] = scan.best[0];
                        }
                        scan.best[0] = (d, t);
                    } else if d < scan.best[1].0 && t != scan.best[0].1 {
                        scan.best[1] = (d, t);
                    }
                }
                None => scan.outside = true,
            }
        }
        if scan.outside {
            scan.lower = f64::NEG_INFINITY;
        }
        scan
    }

    /// Exact distance from a capsule (axis `a`–`b`, radius `radius`) to the workpiece.
    ///
    /// # Arguments
    /// * `cutoff` — the caller only needs the exact answer below this distance: when the
    ///   distance field proves that the capsule is farther than `cutoff`, the query returns
    ///   `None` without touching a triangle. Pass `f64::INFINITY` for an exact answer always.
    ///
    /// # Performance
    /// Near the part: one field lookup per cell along the axis, then a tree walk bounded by the
    /// nearest triangles of the two closest cells. Far from it with a finite `cutoff`: field
    /// lookups only.
    pub fn capsule_distance(
        &self,
        a: &P3,
        b: &P3,
        radius: f64,
        cutoff: f64,
    ) -> Option<WorkpieceHit> {
        let scan = self.scan(a, b);
        self.refine(a, b, radius, cutoff, &scan)
    }

    /// The exact part of [`Workpiece::capsule_distance`], given the axis's [`FieldScan`].
    pub fn refine(
        &self,
        a: &P3,
        b: &P3,
        radius: f64,
        cutoff: f64,
        scan: &FieldScan,
    ) -> Option<WorkpieceHit> {
        if scan.lower - radius > cutoff {
            return None;
        }

        // The field's best triangles give an upper bound, and a hit at that bound.
        let mut upper = None;
        for (_, t) in scan.best {
            if t != u32::MAX {
                let r = segment_triangle(a, b, &self.bvh.corners[t as usize]);
                if upper.as_ref().is_none_or(|(u, _): &(SegSeg, usize)| r.distance < u.distance) {
                    upper = Some((r, self.bvh.index[t as usize] as usize));
                }
            }
        }
        // Exact refinement: the tree, pruned by the field's upper bound and the cut-off. The
        // tree's pruning tests may round the field's own triangle away when it is the nearest
        // (the bound is its distance exactly): then that triangle is the answer — not "nothing
        // within the cut-off", which a proptest case found (an infinite cut-off answered None).
        let bound = upper.as_ref().map_or(f64::INFINITY, |(u, _)| u.distance).min(cutoff + radius);
        let (s, t) = self
            .bvh
            .segment_distance(a, b, bound)
            .or_else(|| upper.filter(|(u, _)| u.distance <= bound))?;
        let distance = s.distance - radius;
        if distance > cutoff {
            return None;
        }
        Some(WorkpieceHit { distance, on_axis: s.p, on_mesh: s.q, triangle: t })
    }

    /// Whether the capsule `a`–`b` of `radius` keeps clear of the mesh (its axis at least
    /// `radius` from every triangle): the answer of [`Workpiece::capsule_distance`] with a
    /// zero cut-off (`None` or a distance ≥ 0), found without the nearest triangle — the
    /// field's bound proves most far segments clear, a field triangle closer than `radius`
    /// proves most blocked ones not, and the tree stops at the first triangle within
    /// `radius`.
    pub fn capsule_clear(&self, a: &P3, b: &P3, radius: f64) -> bool {
        let scan = self.scan(a, b);
        if scan.lower - radius > 0.0 {
            return true;
        }
        for (_, t) in scan.best {
            if t != u32::MAX
                && segment_triangle(a, b, &self.bvh.corners[t as usize]).distance < radius
            {
                return false;
            }
        }
        !self.bvh.any_within(a, b, radius)
    }

    /// Exact distance from a point to the workpiece.
    pub fn point_distance(&self, p: &P3) -> Option<WorkpieceHit> {
        self.capsule_distance(p, p, 0.0, f64::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::mesh::soup;
    use super::*;

    #[test]
    fn a_workpiece_hit_names_the_mesh_triangle() {
        let mesh = soup();
        let wp = Workpiece::new(mesh.clone());
        let mut s = 7u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..200 {
            let a = P3::new(r(), r(), 0.7 + r());
            let b = if i % 4 == 0 { a } else { a + nalgebra::Vector3::new(r(), r(), r()) * 0.2 };
            let radius = 0.01;
            let (want, _) = mesh.segment_distance_brute(&a, &b).unwrap();
            let hit = wp.capsule_distance(&a, &b, radius, f64::INFINITY).unwrap();
            assert!((hit.distance - (want.distance - radius)).abs() <= 1e-12);
            // The triangle it names, in the mesh's numbering, is at that distance.
            let again = segment_triangle(&a, &b, &mesh.triangle(hit.triangle));
            assert!((again.distance - radius - hit.distance).abs() <= 1e-12, "{i}");
        }
    }
}
