//! The 3-D grid model of the workpiece (the paper's §3.1).
//!
//! The space around the workpiece is divided into cubes of `grid_cell` (5 mm). A cube is an
//! **obstacle** when its centre's projection onto a triangle's plane falls inside the triangle
//! and the perpendicular is shorter than `obstacle_threshold` (6 mm) — the paper's rule. Each
//! triangle is rasterised into the cubes of its own bounding box; no cube is tested against
//! every triangle.
//!
//! A second grid, **dilated** by the torch tip's radius plus `d_ws`, lets a gun path be
//! searched as a point: a cube is blocked there when its centre is closer than
//! `obstacle_threshold + tip radius + d_ws` to the mesh (exact point–triangle distance), i.e.
//! the paper's obstacle set grown by a ball of the gun's clearance radius.
//!
//! The mesh may have holes or inverted normals: both rules use unsigned distances, so the
//! grids do not depend on triangle orientation or on the mesh being closed.

use std::time::Instant;

use nalgebra::Vector3;
use weldcell_model::geometry::{P3, closest_point_triangle};
use weldcell_model::workpiece::Mesh;

/// Refuse grids with more cubes than this unless the caller raises the budget.
pub const DEFAULT_MAX_CELLS: usize = 64_000_000;

/// A voxel index `(x, y, z)`.
pub type Idx = [i32; 3];

/// Why a grid was not built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// The grid would need more cubes than the budget allows.
    #[error(
        "the grid would have {cells} cubes of {cell_mm} mm ({dims:?}, {mib} MiB for the two grids), over the budget of {budget} cubes: use a larger grid cell or a smaller margin"
    )]
    TooLarge {
        /// Cubes needed.
        cells: usize,
        /// Dimensions needed.
        dims: [usize; 3],
        /// Edge length (mm).
        cell_mm: f64,
        /// Memory the two bit grids would take (MiB).
        mib: usize,
        /// The budget.
        budget: usize,
    },
    /// A parameter is not a positive finite number.
    #[error("grid parameter {0} must be a positive finite number")]
    BadParameter(&'static str),
}

/// A dense bit grid.
#[derive(Clone, Debug)]
pub struct BitGrid {
    bits: Vec<u64>,
}

impl BitGrid {
    fn new(n: usize) -> Self {
        BitGrid { bits: vec![0; n.div_ceil(64)] }
    }
    #[inline]
    fn get(&self, i: usize) -> bool {
        (self.bits[i >> 6] >> (i & 63)) & 1 == 1
    }
    #[inline]
    fn set(&mut self, i: usize) {
        self.bits[i >> 6] |= 1 << (i & 63);
    }
    fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }
}

/// The voxel model of a workpiece.
#[derive(Clone, Debug)]
pub struct VoxelGrid {
    /// Corner of cube (0, 0, 0) (m, world).
    pub origin: P3,
    /// Cube edge (m).
    pub cell: f64,
    /// Number of cubes along x, y, z.
    pub dims: [usize; 3],
    /// The paper's obstacle cubes.
    obstacle: BitGrid,
    /// Cubes blocked for the gun searched as a point.
    dilated: BitGrid,
    /// Dilation radius used (m): tip radius + d_ws.
    pub dilation: f64,
    /// Time to build both grids (s).
    pub build_seconds: f64,
}

/// Grid parameters.
#[derive(Clone, Copy, Debug)]
pub struct GridParams {
    /// Cube edge (m).
    pub cell: f64,
    /// The paper's obstacle threshold (m).
    pub threshold: f64,
    /// Extra dilation for the gun: tip radius + d_ws (m).
    pub dilation: f64,
    /// Free space kept around the mesh bounds (m).
    pub margin: f64,
    /// Maximum number of cubes.
    pub max_cells: usize,
}

impl VoxelGrid {
    /// Builds both grids for `mesh`.
    ///
    /// # Errors
    /// [`GridError::TooLarge`] before allocating anything when the grid would exceed the budget.
    pub fn build(mesh: &Mesh, p: &GridParams) -> Result<VoxelGrid, GridError> {
        let t0 = Instant::now();
        for (name, v) in [("cell", p.cell), ("threshold", p.threshold), ("margin", p.margin)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(GridError::BadParameter(name));
            }
        }
        if !(p.dilation.is_finite() && p.dilation >= 0.0) {
            return Err(GridError::BadParameter("dilation"));
        }
        let (lo, hi) = mesh.bounds();
        let origin = P3::new(lo.x - p.margin, lo.y - p.margin, lo.z - p.margin);
        let dims_f = [0, 1, 2].map(|k| ((hi[k] - lo[k] + 2.0 * p.margin) / p.cell).ceil());
        let cells_f = dims_f[0] * dims_f[1] * dims_f[2];
        let dims = dims_f.map(|d| d.max(1.0) as usize);
        if cells_f.is_nan() || cells_f > p.max_cells as f64 {
            let cells = if cells_f.is_finite() { cells_f as usize } else { usize::MAX };
            return Err(GridError::TooLarge {
                cells,
                dims,
                cell_mm: p.cell * 1e3,
                mib: cells / 4 / (1 << 20),
                budget: p.max_cells,
            });
        }
        let n = dims[0] * dims[1] * dims[2];
        let mut g = VoxelGrid {
            origin,
            cell: p.cell,
            dims,
            obstacle: BitGrid::new(n),
            dilated: BitGrid::new(n),
            dilation: p.dilation,
            build_seconds: 0.0,
        };
        let grow = p.threshold + p.dilation;
        // Each triangle's plane and the cubes its grown box covers.
        let tris: Vec<([P3; 3], Vector3<f64>, Idx, Idx)> = (0..mesh.triangles.len())
            .filter_map(|t| {
                let [a, b, c] = mesh.triangle(t);
                let nrm = (b - a).cross(&(c - a));
                let area2 = nrm.norm();
                (area2 > 0.0).then(|| {
                    let (lo, hi) = g.box_of(&[a, b, c], grow);
                    ([a, b, c], nrm / area2, lo, hi)
                })
            })
            .collect();
        // A cube is an obstacle, or dilated, if any triangle makes it one: the same grid in
        // any order. One job per layer of cubes (z) on the machine's cores; each returns the
        // layer's set cubes.
        let layers: Vec<i32> = (0..dims[2] as i32).collect();
        let layer_len = dims[0] * dims[1];
        let per_layer =
            weldcell_model::parallel::map_in_order(&layers, usize::MAX, "a voxel layer", |&z| {
                let (mut obstacle, mut dilated) =
                    (BitGrid::new(layer_len), BitGrid::new(layer_len));
                for ([a, b, c], nrm, ilo, ihi) in &tris {
                    if z < ilo[2] || z > ihi[2] {
                        continue;
                    }
                    for y in ilo[1]..=ihi[1] {
                        for x in ilo[0]..=ihi[0] {
                            let i = x as usize + dims[0] * y as usize;
                            let (obst, dil) = (obstacle.get(i), dilated.get(i));
                            if obst && dil {
                                continue;
                            }
                            let pc = g.centre([x, y, z]);
                            if !obst {
                                // The paper: projection inside the triangle, perpendicular
                                // < threshold.
                                let perp = (pc - a).dot(nrm);
                                if perp.abs() < p.threshold
                                    && inside(&(pc - nrm * perp), a, b, c, nrm)
                                {
                                    obstacle.set(i);
                                    dilated.set(i);
                                    continue;
                                }
                            }
                            if !dil {
                                let q = closest_point_triangle(&pc, a, b, c);
                                if (pc - q).norm_squared() < grow * grow {
                                    dilated.set(i);
                                }
                            }
                        }
                    }
                }
                (obstacle, dilated)
            });
        for (z, (obstacle, dilated)) in per_layer.iter().enumerate() {
            for i in 0..layer_len {
                if obstacle.get(i) {
                    g.obstacle.set(z * layer_len + i);
                }
                if dilated.get(i) {
                    g.dilated.set(z * layer_len + i);
                }
            }
        }
        g.build_seconds = t0.elapsed().as_secs_f64();
        Ok(g)
    }

    /// Index range (inclusive) of the cubes whose centres lie in the bounding box of `pts`
    /// grown by `grow`, clamped to the grid.
    fn box_of(&self, pts: &[P3], grow: f64) -> (Idx, Idx) {
        let mut lo = [i32::MAX; 3];
        let mut hi = [i32::MIN; 3];
        for k in 0..3 {
            let mn = pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min) - grow;
            let mx = pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max) + grow;
            let a = ((mn - self.origin[k]) / self.cell - 0.5).ceil() as i64;
            let b = ((mx - self.origin[k]) / self.cell - 0.5).floor() as i64;
            lo[k] = a.clamp(0, self.dims[k] as i64 - 1) as i32;
            hi[k] = b.clamp(0, self.dims[k] as i64 - 1) as i32;
        }
        (lo, hi)
    }

    /// Linear index of an in-range voxel.
    #[inline]
    pub fn linear(&self, i: Idx) -> usize {
        i[0] as usize + self.dims[0] * (i[1] as usize + self.dims[1] * i[2] as usize)
    }

    /// Whether `i` is inside the grid.
    #[inline]
    pub fn contains(&self, i: Idx) -> bool {
        (0..3).all(|k| i[k] >= 0 && (i[k] as usize) < self.dims[k])
    }

    /// Centre of voxel `i` (m, world).
    #[inline]
    pub fn centre(&self, i: Idx) -> P3 {
        self.origin
            + Vector3::new(i[0] as f64 + 0.5, i[1] as f64 + 0.5, i[2] as f64 + 0.5) * self.cell
    }

    /// The voxel containing `p`, if inside the grid.
    pub fn voxel_of(&self, p: &P3) -> Option<Idx> {
        let i = [0, 1, 2].map(|k| ((p[k] - self.origin[k]) / self.cell).floor() as i32);
        self.contains(i).then_some(i)
    }

    /// Whether voxel `i` is one of the paper's obstacle cubes (outside the grid: free).
    pub fn is_obstacle(&self, i: Idx) -> bool {
        self.contains(i) && self.obstacle.get(self.linear(i))
    }

    /// Whether voxel `i` is blocked for the gun searched as a point (outside the grid: free).
    #[inline]
    pub fn is_blocked(&self, i: Idx) -> bool {
        self.contains(i) && self.dilated.get(self.linear(i))
    }

    /// Number of cubes.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Whether the grid has no cubes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of obstacle cubes (the paper's rule).
    pub fn obstacle_count(&self) -> usize {
        self.obstacle.count()
    }

    /// Number of cubes blocked in the dilated grid.
    pub fn blocked_count(&self) -> usize {
        self.dilated.count()
    }
}

/// Whether `p` (on the triangle's plane) lies inside triangle `a b c` with unit normal `n`.
#[inline]
fn inside(p: &P3, a: &P3, b: &P3, c: &P3, n: &Vector3<f64>) -> bool {
    let e = |u: &P3, v: &P3| (v - u).cross(&(p - u)).dot(n);
    e(a, b) >= 0.0 && e(b, c) >= 0.0 && e(c, a) >= 0.0
}
