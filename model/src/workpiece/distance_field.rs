//! The distance field: per cell of a regular grid around the part, the exact distance from
//! the cell's centre to the mesh and its nearest triangle.

use super::bounds::f32_down;
use super::bvh::Bvh;
use super::mesh::Mesh;
use crate::geometry::{P3, segment_triangle};

/// A regular grid around the workpiece storing, per cell centre, the exact distance to the
/// mesh and the nearest triangle.
#[derive(Clone, Debug)]
pub struct DistanceField {
    origin: P3,
    pub(super) cell: f64,
    /// 1 / `cell`: lookups multiply, they do not divide.
    inv_cell: f64,
    dims: [usize; 3],
    /// The mesh's bounds: outside the grid, the distance to them bounds the mesh's from below.
    mesh_lo: P3,
    mesh_hi: P3,
    /// Per cell: the centre's distance (rounded down) and its nearest triangle (in the tree's
    /// leaf order), side by side (one cache line per lookup, not two).
    pub(super) cells: Vec<(f32, u32)>,
}

impl DistanceField {
    /// Builds the field over the mesh bounds grown by `margin`, with cubic cells of `cell`.
    pub fn build(mesh: &Mesh, bvh: &Bvh, cell: f64, margin: f64) -> Self {
        let (lo, hi) = mesh.bounds();
        let origin = P3::new(lo.x - margin, lo.y - margin, lo.z - margin);
        let dims =
            [0, 1, 2].map(|k| (((hi[k] - lo[k]) + 2.0 * margin) / cell).ceil().max(1.0) as usize);
        // One job per layer of cells (z), on the machine's cores, each filling its own layer:
        // each cell's entry is its centre's exact distance, whichever core computed it.
        let mut cells = vec![(0f32, 0u32); dims[0] * dims[1] * dims[2]];
        let layer_len = dims[0] * dims[1];
        crate::parallel::for_chunks_mut(
            &mut cells,
            layer_len,
            "a distance-field layer",
            |iz, layer| {
                let mut hint: Option<u32> = None;
                for (k, entry) in layer.iter_mut().enumerate() {
                    let (ix, iy) = (k % dims[0], k / dims[0]);
                    let c = origin
                        + nalgebra::Vector3::new(ix as f64 + 0.5, iy as f64 + 0.5, iz as f64 + 0.5)
                            * cell;
                    // The previous cell's nearest triangle is a good first bound.
                    let bound = hint
                        .map(|t| segment_triangle(&c, &c, &bvh.corners[t as usize]).distance)
                        .unwrap_or(f64::INFINITY);
                    let (d, t) = match bvh.nearest(&c, &c, bound) {
                        Some((s, t)) => (s.distance, t),
                        None => (bound, hint.unwrap_or(0)),
                    };
                    hint = Some(t);
                    // Rounded down so that the stored value stays a lower bound in f32.
                    *entry = (f32_down(d), t);
                }
            },
        );
        DistanceField { origin, cell, inv_cell: 1.0 / cell, dims, mesh_lo: lo, mesh_hi: hi, cells }
    }

    /// The cell containing `p` and its centre, if `p` is inside the grid (the hot path of
    /// [`Workpiece::scan`](super::Workpiece::scan): no division).
    #[inline]
    pub(super) fn locate(&self, p: &P3) -> Option<(usize, P3)> {
        let mut idx = [0usize; 3];
        for k in 0..3 {
            let f = (p[k] - self.origin[k]) * self.inv_cell;
            if f.is_nan() || f < 0.0 || f >= self.dims[k] as f64 {
                return None;
            }
            idx[k] = f as usize;
        }
        let centre = self.origin
            + nalgebra::Vector3::new(idx[0] as f64 + 0.5, idx[1] as f64 + 0.5, idx[2] as f64 + 0.5)
                * self.cell;
        Some((idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2]), centre))
    }

    /// A lower bound on the distance from `p` to the mesh: inside the grid the cell's exact
    /// centre distance less `p`'s offset from the centre (the distance is 1-Lipschitz),
    /// outside it the distance to the mesh's bounding box.
    #[inline]
    pub(super) fn point_lower(&self, p: &P3) -> f64 {
        match self.locate(p) {
            Some((ci, c)) => f64::from(self.cells[ci].0) - (p - c).norm(),
            None => {
                let mut d2 = 0.0;
                for k in 0..3 {
                    let e = (self.mesh_lo[k] - p[k]).max(p[k] - self.mesh_hi[k]).max(0.0);
                    d2 += e * e;
                }
                d2.sqrt()
            }
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}
