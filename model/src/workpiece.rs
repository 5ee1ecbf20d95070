//! The workpiece: a triangle mesh in the world frame, an AABB tree over its triangles and a
//! precomputed distance field, for exact capsule-to-workpiece distances on the hot path.
//!
//! # How a query works
//! The distance field stores, for the centre of every cell of a regular grid around the part,
//! the exact distance to the mesh and the index of the nearest triangle. A capsule query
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

use crate::geometry::{P3, SegSeg, segment_triangle};

/// A triangle mesh in the world frame, in metres.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<P3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// The three corners of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [P3; 3] {
        let [a, b, c] = self.triangles[i];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Axis-aligned bounds `(min, max)` of all vertices.
    pub fn bounds(&self) -> (P3, P3) {
        let mut lo = P3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = P3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        (lo, hi)
    }

    /// Brute-force closest points of a segment and the mesh: the reference for tests.
    pub fn segment_distance_brute(&self, a: &P3, b: &P3) -> Option<(SegSeg, usize)> {
        (0..self.triangles.len())
            .map(|i| (segment_triangle(a, b, &self.triangle(i)), i))
            .min_by(|x, y| x.0.distance.total_cmp(&y.0.distance))
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first of its triangles in `Bvh::triangles`; inner: index of the left child
    /// (right = left + 1).
    start: u32,
    /// Leaf: number of triangles; inner: 0.
    count: u32,
}

/// A triangle as a leaf holds it: its corners, its bounding sphere (a cheap test before the
/// exact one) and its index in the mesh, side by side.
#[derive(Clone, Copy, Debug)]
struct LeafTriangle {
    corners: [P3; 3],
    centre: P3,
    radius: f64,
    /// A direction of norm at most 1: the triangle's normal as well as rounding computes it
    /// (zero for a degenerate triangle).
    normal: nalgebra::Vector3<f64>,
    /// The range `[lo, hi]` of the corners' projections on `normal`: the triangle lies inside
    /// this slab whatever the normal's accuracy, so the distance to the slab bounds the
    /// distance to the triangle from below rigorously (a sliver's rounded normal only makes
    /// the slab thicker).
    slab: (f64, f64),
    index: u32,
}

impl LeafTriangle {
    /// Whether a lower bound on the segment's distance to the triangle is at least `bound`
    /// (the triangle cannot come nearer). The slab first (two dot products: it prunes the
    /// many flat triangles beneath a gun that leans over a plate, whose spheres all pass),
    /// the bounding sphere only when the slab does not decide.
    #[inline]
    fn no_nearer(&self, seg: &Segment, bound: f64) -> bool {
        let sa = self.normal.dot(&seg.a.coords);
        let sb = self.normal.dot(&seg.b.coords);
        // The segment's projection is [min, max] of its ends'; the gap to the slab, less what
        // the dot products may have rounded, bounds every point pair's distance from below.
        let gap = (self.slab.0 - sa.max(sb)).max(sa.min(sb) - self.slab.1);
        if gap - SLAB_ROUNDING >= bound {
            return true;
        }
        seg.point_distance(&self.centre) - self.radius >= bound
    }
}

/// What the plane bound's dot products may round (m): far above their error for
/// coordinates within kilometres, far below anything the bound decides.
const SLAB_ROUNDING: f64 = 1e-9;

/// An AABB tree over the triangles of a [`Mesh`], built by median splits.
///
/// The leaves' triangles are copied out of the mesh in leaf order, so that a leaf's few
/// triangles are one contiguous run of memory instead of an index, a sphere, three vertex
/// indices and three vertices each, all apart: the coordinator's queries run with caches
/// that the cell's other processes have emptied, and there every separate line is a miss.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    triangles: Vec<LeafTriangle>,
}

const LEAF_SIZE: usize = 4;

impl Bvh {
    /// Builds the tree.
    pub fn build(mesh: &Mesh) -> Self {
        let n = mesh.triangles.len();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let boxes: Vec<([f64; 3], [f64; 3])> = (0..n)
            .map(|i| {
                let t = mesh.triangle(i);
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for p in &t {
                    for k in 0..3 {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                }
                (lo, hi)
            })
            .collect();
        let mut nodes = Vec::with_capacity(2 * n / LEAF_SIZE + 1);
        nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], start: 0, count: 0 });
        let mut stack = vec![(0usize, 0usize, n)];
        while let Some((ni, s, e)) = stack.pop() {
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for &t in &order[s..e] {
                let (a, b) = boxes[t as usize];
                for k in 0..3 {
                    lo[k] = lo[k].min(a[k]);
                    hi[k] = hi[k].max(b[k]);
                }
            }
            if e - s <= LEAF_SIZE {
                nodes[ni] = Node { lo, hi, start: s as u32, count: (e - s) as u32 };
                continue;
            }
            let axis =
                (0..3).max_by(|&i, &j| (hi[i] - lo[i]).total_cmp(&(hi[j] - lo[j]))).unwrap_or(0);
            let mid = (s + e) / 2;
            order[s..e].select_nth_unstable_by(mid - s, |&x, &y| {
                let cx = boxes[x as usize].0[axis] + boxes[x as usize].1[axis];
                let cy = boxes[y as usize].0[axis] + boxes[y as usize].1[axis];
                cx.total_cmp(&cy)
            });
            let left = nodes.len();
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], start: 0, count: 0 });
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], start: 0, count: 0 });
            nodes[ni] = Node { lo, hi, start: left as u32, count: 0 };
            stack.push((left, s, mid));
            stack.push((left + 1, mid, e));
        }
        let triangles = order
            .iter()
            .map(|&i| {
                let corners = mesh.triangle(i as usize);
                let [a, b, c] = corners;
                let centre = P3::from((a.coords + b.coords + c.coords) / 3.0);
                let radius = (a - centre).norm().max((b - centre).norm()).max((c - centre).norm());
                let n = (b - a).cross(&(c - a));
                let len = n.norm();
                // Scaled a hair short of unit length, so that rounding cannot make it longer
                // (a longer direction would stretch the projections).
                let normal =
                    if len > 0.0 { n * ((1.0 - 1e-12) / len) } else { nalgebra::Vector3::zeros() };
                let p = corners.map(|x| normal.dot(&x.coords));
                let slab = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                LeafTriangle { corners, centre, radius, normal, slab, index: i }
            })
            .collect();
        Bvh { nodes, triangles }
    }

    /// Whether some triangle is closer than `bound` to the segment `a`–`b` (the search of
    /// [`Bvh::segment_distance`] with a fixed bound, stopping at the first such triangle).
    pub fn any_within(&self, a: &P3, b: &P3, bound: f64) -> bool {
        let mid = nalgebra::center(a, b);
        let half = 0.5 * (b - a).norm();
        let lower = |n: &Node| lower_bound(&mid, half, n);
        let seg = Segment::new(a, b);
        let mut stack: [u32; 64] = [0; 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let node = self.nodes[stack[sp] as usize];
            if lower(&node) >= bound {
                continue;
            }
            if half > 0.0 && !segment_hits_box(a, b, &node.lo, &node.hi, bound) {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for t in &self.triangles[s..s + node.count as usize] {
                    if t.no_nearer(&seg, bound) {
                        continue;
                    }
                    if segment_triangle(a, b, &t.corners).distance < bound {
                        return true;
                    }
                }
            } else {
                assert!(sp + 2 <= stack.len(), "AABB tree deeper than 64 levels");
                stack[sp] = node.start + 1;
                stack[sp + 1] = node.start;
                sp += 2;
            }
        }
        false
    }

    /// Exact closest points of segment `a`–`b` and the mesh, given an upper bound `bound`
    /// (pass `f64::INFINITY` for none) and, optionally, the triangle that achieves it.
    ///
    /// # Returns
    /// The closest points and the triangle index, or `None` if the mesh is empty or nothing is
    /// closer than `bound`.
    pub fn segment_distance(&self, a: &P3, b: &P3, mut bound: f64) -> Option<(SegSeg, usize)> {
        let mut best: Option<(SegSeg, usize)> = None;
        // Any point of the segment is within `half` of its midpoint, so
        // dist(segment, box) ≥ dist(midpoint, box) − half: a cheap lower bound to visit the
        // nearer child first and to prune (exact for a point).
        let mid = nalgebra::center(a, b);
        let half = 0.5 * (b - a).norm();
        let lower = |n: &Node| lower_bound(&mid, half, n);
        let seg = Segment::new(a, b);
        let mut stack: [(u32, f64); 64] = [(0, 0.0); 64];
        let mut sp = 1usize;
        stack[0] = (0, lower(&self.nodes[0]));
        while sp > 0 {
            sp -= 1;
            let (ni, lb) = stack[sp];
            if lb > bound {
                continue;
            }
            let node = self.nodes[ni as usize];
            if half > 0.0 && !segment_hits_box(a, b, &node.lo, &node.hi, bound) {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for t in &self.triangles[s..s + node.count as usize] {
                    // A triangle no nearer than the bound cannot improve on it.
                    if t.no_nearer(&seg, bound) {
                        continue;
                    }
                    let r = segment_triangle(a, b, &t.corners);
                    if r.distance < bound || best.is_none() && r.distance <= bound {
                        bound = r.distance;
                        best = Some((r, t.index as usize));
                    }
                }
            } else {
                // The tree of a median split is ~log2(n/4) deep; 64 levels is unreachable.
                assert!(sp + 2 <= stack.len(), "AABB tree deeper than 64 levels");
                let (l, r) = (node.start, node.start + 1);
                let (ll, lr) = (lower(&self.nodes[l as usize]), lower(&self.nodes[r as usize]));
                // Push the farther child first so the nearer one is visited first.
                if ll <= lr {
                    stack[sp] = (r, lr);
                    stack[sp + 1] = (l, ll);
                } else {
                    stack[sp] = (l, ll);
                    stack[sp + 1] = (r, lr);
                }
                sp += 2;
            }
        }
        best
    }
}

/// A lower bound on the distance from a segment (midpoint `mid`, half-length `half`) to
/// anything in `n`'s box: the midpoint's distance to the box less `half` (exact for a point).
#[inline]
fn lower_bound(mid: &P3, half: f64, n: &Node) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let v = if mid[k] < n.lo[k] {
            n.lo[k] - mid[k]
        } else if mid[k] > n.hi[k] {
            mid[k] - n.hi[k]
        } else {
            0.0
        };
        d2 += v * v;
    }
    d2.sqrt() - half
}

/// A query segment with what every point distance to it needs, computed once per query.
struct Segment {
    a: P3,
    b: P3,
    ab: nalgebra::Vector3<f64>,
    /// 1 / |ab|², or 0 for a point.
    inv_l2: f64,
}

impl Segment {
    fn new(a: &P3, b: &P3) -> Self {
        let ab = b - a;
        let l2 = ab.norm_squared();
        Segment { a: *a, b: *b, ab, inv_l2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 } }
    }

    /// Distance from point `p` to the segment.
    #[inline]
    fn point_distance(&self, p: &P3) -> f64 {
        let t = ((p - self.a).dot(&self.ab) * self.inv_l2).clamp(0.0, 1.0);
        (self.a + self.ab * t - p).norm()
    }
}

/// Whether segment `a`–`b` passes through the box `[lo, hi]` grown by `grow` on every side
/// (slab test). The grown box contains every point within `grow` of the box, so `false` proves
/// that the segment is farther than `grow` from everything inside.
#[inline]
fn segment_hits_box(a: &P3, b: &P3, lo: &[f64; 3], hi: &[f64; 3], grow: f64) -> bool {
    if grow.is_infinite() {
        return true;
    }
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for k in 0..3 {
        let l = lo[k] - grow;
        let h = hi[k] + grow;
        let d = b[k] - a[k];
        if d.abs() < 1e-300 {
            if a[k] < l || a[k] > h {
                return false;
            }
        } else {
            let inv = 1.0 / d;
            let (mut ta, mut tb) = ((l - a[k]) * inv, (h - a[k]) * inv);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// A regular grid around the workpiece storing, per cell centre, the exact distance to the
/// mesh and the nearest triangle.
#[derive(Clone, Debug)]
pub struct DistanceField {
    origin: P3,
    cell: f64,
    /// 1 / `cell`: lookups multiply, they do not divide.
    inv_cell: f64,
    dims: [usize; 3],
    /// The mesh's bounds: outside the grid, the distance to them bounds the mesh's from below.
    mesh_lo: P3,
    mesh_hi: P3,
    /// Per cell: the centre's distance (rounded down) and its nearest triangle, side by side
    /// (one cache line per lookup, not two).
    cells: Vec<(f32, u32)>,
}

impl DistanceField {
    /// Builds the field over the mesh bounds grown by `margin`, with cubic cells of `cell`.
    pub fn build(mesh: &Mesh, bvh: &Bvh, cell: f64, margin: f64) -> Self {
        let (lo, hi) = mesh.bounds();
        let origin = P3::new(lo.x - margin, lo.y - margin, lo.z - margin);
        let dims =
            [0, 1, 2].map(|k| (((hi[k] - lo[k]) + 2.0 * margin) / cell).ceil().max(1.0) as usize);
        let n = dims[0] * dims[1] * dims[2];
        let mut cells = Vec::with_capacity(n);
        let mut hint: Option<usize> = None;
        for iz in 0..dims[2] {
            for iy in 0..dims[1] {
                for ix in 0..dims[0] {
                    let c = origin
                        + nalgebra::Vector3::new(ix as f64 + 0.5, iy as f64 + 0.5, iz as f64 + 0.5)
                            * cell;
                    // The previous cell's nearest triangle is a good first bound.
                    let bound = hint
                        .map(|t| segment_triangle(&c, &c, &mesh.triangle(t)).distance)
                        .unwrap_or(f64::INFINITY);
                    let (d, t) = match bvh.segment_distance(&c, &c, bound) {
                        Some((s, t)) => (s.distance, t),
                        None => (bound, hint.unwrap_or(0)),
                    };
                    hint = Some(t);
                    // Round down so that the stored value stays a lower bound in f32.
                    let mut df = d as f32;
                    if f64::from(df) > d {
                        df = f32::from_bits(df.to_bits().saturating_sub(1));
                    }
                    cells.push((df, t as u32));
                }
            }
        }
        DistanceField { origin, cell, inv_cell: 1.0 / cell, dims, mesh_lo: lo, mesh_hi: hi, cells }
    }

    /// The cell containing `p` and its centre, if `p` is inside the grid (the hot path of
    /// [`Workpiece::scan`]: no division).
    #[inline]
    fn locate(&self, p: &P3) -> Option<(usize, P3)> {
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
    fn point_lower(&self, p: &P3) -> f64 {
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
                let r = segment_triangle(a, b, &self.mesh.triangle(t as usize));
                if upper.as_ref().is_none_or(|(u, _): &(SegSeg, usize)| r.distance < u.distance) {
                    upper = Some((r, t as usize));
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
                && segment_triangle(a, b, &self.mesh.triangle(t as usize)).distance < radius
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
