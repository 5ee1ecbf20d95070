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

/// A tree node: its box in f32, rounded outward (it contains the exact box, so every bound
/// taken from it stays a lower bound), 32 bytes, so that two siblings share one cache line.
#[derive(Clone, Copy, Debug, Default)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    /// Leaf: first of its triangles in leaf order; inner: index of the left child (right =
    /// left + 1).
    start: u32,
    /// Leaf: number of triangles; inner: 0.
    count: u32,
}

/// Two sibling nodes in one 64-byte line: a walk reads both children of a node to order them,
/// and on the coordinator's hot path, with caches the cell's other processes have emptied,
/// every separate line is a miss.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct NodePair([Node; 2]);

/// What prunes a leaf's triangle before the exact test, in f32 rounded so that every bound it
/// gives stays a lower bound: 36 bytes, a leaf's (at most four) in two or three cache lines
/// instead of six (the corners, in f64 for the exact test, are apart and read only for the
/// triangles that pass).
#[derive(Clone, Copy, Debug)]
struct TriBound {
    /// A direction of norm below 1: the triangle's normal as well as rounding computes it
    /// (zero for a degenerate triangle).
    normal: [f32; 3],
    /// `[lo, hi]` holding the corners' projections on `normal`: the triangle lies inside this
    /// slab whatever the normal's accuracy, so the distance to the slab bounds the distance to
    /// the triangle from below rigorously (a sliver's rounded normal only makes it thicker).
    slab: [f32; 2],
    /// A sphere holding the triangle: centre and radius (rounded up).
    centre: [f32; 3],
    radius: f32,
}

/// `x` rounded to an f32 no greater than it (NaN stays NaN).
fn f32_down(x: f64) -> f32 {
    let y = x as f32;
    if x.is_nan() || f64::from(y) <= x {
        y
    } else if y == 0.0 {
        -f32::from_bits(1)
    } else if y > 0.0 {
        f32::from_bits(y.to_bits() - 1)
    } else {
        f32::from_bits(y.to_bits() + 1)
    }
}

/// `x` rounded to an f32 no smaller than it.
fn f32_up(x: f64) -> f32 {
    -f32_down(-x)
}

fn widen(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

impl TriBound {
    fn new(corners: &[P3; 3]) -> Self {
        let [a, b, c] = corners;
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        // Scaled short of unit length by far more than f32's rounding (6e-8 per component),
        // so that the rounded direction cannot be longer than 1 (which would stretch the
        // projections).
        let normal =
            if len > 0.0 { (n * ((1.0 - 1e-6) / len)).map(|x| x as f32).into() } else { [0.0; 3] };
        let n64 = nalgebra::Vector3::from(widen(normal));
        debug_assert!(n64.norm() < 1.0);
        let p = corners.map(|x| n64.dot(&x.coords));
        let slab = [f32_down(p[0].min(p[1]).min(p[2])), f32_up(p[0].max(p[1]).max(p[2]))];
        let centroid = (a.coords + b.coords + c.coords) / 3.0;
        let centre: [f32; 3] = centroid.map(|x| x as f32).into();
        let c64 = P3::from(widen(centre));
        let radius = f32_up(corners.iter().map(|x| (x - c64).norm()).fold(0.0, f64::max));
        TriBound { normal, slab, centre, radius }
    }

    /// Whether a lower bound on the segment's distance to the triangle is at least `bound`
    /// (the triangle cannot come nearer). The slab first (two dot products: it prunes the
    /// many flat triangles beneath a gun that leans over a plate, whose spheres all pass),
    /// the bounding sphere only when the slab does not decide.
    #[inline]
    fn no_nearer(&self, seg: &Segment, bound: f64) -> bool {
        let n = nalgebra::Vector3::from(widen(self.normal));
        let sa = n.dot(&seg.a.coords);
        let sb = n.dot(&seg.b.coords);
        // The segment's projection is [min, max] of its ends'; the gap to the slab, less what
        // the dot products may have rounded, bounds every point pair's distance from below.
        let gap = (f64::from(self.slab[0]) - sa.max(sb)).max(sa.min(sb) - f64::from(self.slab[1]));
        if gap - SLAB_ROUNDING >= bound {
            return true;
        }
        seg.point_distance(&P3::from(widen(self.centre))) - f64::from(self.radius) >= bound
    }
}

/// What the plane bound's dot products may round (m): far above their error for
/// coordinates within kilometres, far below anything the bound decides.
const SLAB_ROUNDING: f64 = 1e-9;

/// An AABB tree over the triangles of a [`Mesh`], built by median splits.
///
/// Laid out for queries that run with cold caches (the coordinator's, between the cell's
/// other processes): sibling nodes share a cache line, and the leaves' triangles are copied
/// out of the mesh in leaf order — their f32 bounds in one array, their f64 corners in
/// another, their mesh indices in a third — so that a leaf's pre-tests read one contiguous
/// run of memory and only the triangles that pass them read their corners.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// Node `i` is `pairs[(i + 1) / 2].0[(i + 1) % 2]`: the root alone in the second slot of
    /// the first pair, and every left child (odd `i`) in the first slot of its pair.
    pairs: Vec<NodePair>,
    bounds: Vec<TriBound>,
    corners: Vec<[P3; 3]>,
    index: Vec<u32>,
}

const LEAF_SIZE: usize = 4;

/// Where node `i` lives: pair and slot (see [`Bvh::pairs`]).
#[inline]
fn slot(i: usize) -> (usize, usize) {
    let j = i + 1;
    (j / 2, j % 2)
}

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
        let mut nodes: Vec<Node> = Vec::with_capacity(2 * n / LEAF_SIZE + 1);
        nodes.push(Node::default());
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
            let (lo32, hi32) = (lo.map(f32_down), hi.map(f32_up));
            if e - s <= LEAF_SIZE {
                nodes[ni] = Node { lo: lo32, hi: hi32, start: s as u32, count: (e - s) as u32 };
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
            // Children are pushed two at a time after the root, so every left child is odd.
            let left = nodes.len();
            nodes.push(Node::default());
            nodes.push(Node::default());
            nodes[ni] = Node { lo: lo32, hi: hi32, start: left as u32, count: 0 };
            stack.push((left, s, mid));
            stack.push((left + 1, mid, e));
        }
        // `nodes` is the root and whole sibling pairs: 2k + 1 nodes in k + 1 pairs.
        let mut pairs = vec![NodePair::default(); nodes.len() / 2 + 1];
        for (i, node) in nodes.into_iter().enumerate() {
            let (p, k) = slot(i);
            pairs[p].0[k] = node;
        }
        let corners: Vec<[P3; 3]> = order.iter().map(|&i| mesh.triangle(i as usize)).collect();
        Bvh { pairs, bounds: corners.iter().map(TriBound::new).collect(), corners, index: order }
    }

    #[inline]
    fn node(&self, i: u32) -> &Node {
        let (p, k) = slot(i as usize);
        &self.pairs[p].0[k]
    }

    /// Whether some triangle is closer than `bound` to the segment `a`–`b` (the search of
    /// [`Bvh::segment_distance`] with a fixed bound, stopping at the first such triangle).
    pub fn any_within(&self, a: &P3, b: &P3, bound: f64) -> bool {
        if self.index.is_empty() {
            // The root of an empty tree is a leaf without triangles, which the walk would
            // take for an inner node.
            return false;
        }
        let mid = nalgebra::center(a, b);
        let half = 0.5 * (b - a).norm();
        let lower = |n: &Node| lower_bound(&mid, half, n);
        let seg = Segment::new(a, b);
        let mut stack: [u32; 64] = [0; 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let node = *self.node(stack[sp]);
            if lower(&node) >= bound {
                continue;
            }
            if half > 0.0 && !segment_hits_box(a, b, &node, bound) {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for t in s..s + node.count as usize {
                    if self.bounds[t].no_nearer(&seg, bound) {
                        continue;
                    }
                    if segment_triangle(a, b, &self.corners[t]).distance < bound {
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
    /// (pass `f64::INFINITY` for none).
    ///
    /// # Returns
    /// The closest points and the triangle index, or `None` if the mesh is empty or nothing is
    /// closer than `bound`.
    pub fn segment_distance(&self, a: &P3, b: &P3, bound: f64) -> Option<(SegSeg, usize)> {
        self.nearest(a, b, bound).map(|(s, t)| (s, self.index[t as usize] as usize))
    }

    /// [`Bvh::segment_distance`] with the triangle named by its place in leaf order.
    fn nearest(&self, a: &P3, b: &P3, mut bound: f64) -> Option<(SegSeg, u32)> {
        if self.index.is_empty() {
            // As in `any_within`: nothing to walk.
            return None;
        }
        let mut best: Option<(SegSeg, u32)> = None;
        // Any point of the segment is within `half` of its midpoint, so
        // dist(segment, box) ≥ dist(midpoint, box) − half: a cheap lower bound to visit the
        // nearer child first and to prune (exact for a point).
        let mid = nalgebra::center(a, b);
        let half = 0.5 * (b - a).norm();
        let lower = |n: &Node| lower_bound(&mid, half, n);
        let seg = Segment::new(a, b);
        let mut stack: [(u32, f64); 64] = [(0, 0.0); 64];
        let mut sp = 1usize;
        stack[0] = (0, lower(self.node(0)));
        while sp > 0 {
            sp -= 1;
            let (ni, lb) = stack[sp];
            if lb > bound {
                continue;
            }
            let node = *self.node(ni);
            if half > 0.0 && !segment_hits_box(a, b, &node, bound) {
                continue;
            }
            if node.count > 0 {
                let s = node.start as usize;
                for t in s..s + node.count as usize {
                    // A triangle no nearer than the bound cannot improve on it.
                    if self.bounds[t].no_nearer(&seg, bound) {
                        continue;
                    }
                    let r = segment_triangle(a, b, &self.corners[t]);
                    if r.distance < bound || best.is_none() && r.distance <= bound {
                        bound = r.distance;
                        best = Some((r, t as u32));
                    }
                }
            } else {
                // The tree of a median split is ~log2(n/4) deep; 64 levels is unreachable.
                assert!(sp + 2 <= stack.len(), "AABB tree deeper than 64 levels");
                let (l, r) = (node.start, node.start + 1);
                let (ll, lr) = (lower(self.node(l)), lower(self.node(r)));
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
        let (lo, hi) = (f64::from(n.lo[k]), f64::from(n.hi[k]));
        let v = if mid[k] < lo {
            lo - mid[k]
        } else if mid[k] > hi {
            mid[k] - hi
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

/// Whether segment `a`–`b` passes through node `n`'s box grown by `grow` on every side
/// (slab test). The grown box contains every point within `grow` of the box, so `false` proves
/// that the segment is farther than `grow` from everything inside.
#[inline]
fn segment_hits_box(a: &P3, b: &P3, n: &Node, grow: f64) -> bool {
    if grow.is_infinite() {
        return true;
    }
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for k in 0..3 {
        let l = f64::from(n.lo[k]) - grow;
        let h = f64::from(n.hi[k]) + grow;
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
    /// Per cell: the centre's distance (rounded down) and its nearest triangle (in the tree's
    /// leaf order), side by side (one cache line per lookup, not two).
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
        let mut hint: Option<u32> = None;
        for iz in 0..dims[2] {
            for iy in 0..dims[1] {
                for ix in 0..dims[0] {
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
                    cells.push((f32_down(d), t));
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
    use super::*;
    use proptest::prelude::*;

    /// A small soup of triangles, slivers included.
    fn soup() -> Mesh {
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        let mut s = 12345u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..300u32 {
            let a = P3::new(r(), r(), 0.7 + r());
            let b = a + nalgebra::Vector3::new(r(), r(), r()) * 0.1;
            // Every third triangle a sliver: its third corner a hair off the first edge.
            let c = if i % 3 == 0 {
                a + (b - a) * 0.5 + nalgebra::Vector3::new(1e-9, -1e-9, 1e-9)
            } else {
                a + nalgebra::Vector3::new(r(), r(), r()) * 0.1
            };
            vertices.extend([a, b, c]);
            triangles.push([3 * i, 3 * i + 1, 3 * i + 2]);
        }
        Mesh { vertices, triangles }
    }

    /// A fixed seed: the same cases every run (a failure reproduces; CI is deterministic).
    const SEED: u64 = 0x5EED_2026;

    proptest! {
        #![proptest_config(ProptestConfig { rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]
        #[test]
        fn f32_rounding_brackets_the_value(x in -1e6f64..1e6, tiny in -1e-40f64..1e-40) {
            for v in [x, tiny, 0.0, -0.0] {
                let (lo, hi) = (f32_down(v), f32_up(v));
                prop_assert!(f64::from(lo) <= v && v <= f64::from(hi), "{v}: [{lo}, {hi}]");
                // At most one step apart: nothing looser than the rounding needs.
                let step = 2.0 * f64::from(f32::EPSILON) * v.abs() + 2e-45;
                prop_assert!(f64::from(hi) - f64::from(lo) <= step);
            }
        }
    }

    #[test]
    fn f32_rounding_at_the_edges() {
        let big = f64::from(f32::MAX);
        for v in [1e-50, -1e-50, f64::MIN_POSITIVE, -f64::MIN_POSITIVE, big * (1.0 + 1e-9), 1e39]
            .into_iter()
            .flat_map(|v| [v, -v])
            .chain([f64::INFINITY, f64::NEG_INFINITY])
        {
            let (lo, hi) = (f32_down(v), f32_up(v));
            assert!(f64::from(lo) <= v && v <= f64::from(hi), "{v}: [{lo}, {hi}]");
        }
        assert!(f32_down(f64::NAN).is_nan() && f32_up(f64::NAN).is_nan());
        assert_eq!(f32_down(1e-50), 0.0);
        assert!(f32_down(-1e-50) < 0.0 && f32_up(1e-50) > 0.0);
        assert_eq!(f32_down(1e39), f32::MAX);
    }

    #[test]
    fn every_node_box_and_every_triangle_bound_holds_its_triangles() {
        let mesh = soup();
        let bvh = Bvh::build(&mesh);
        // Walk the tree: each node's box holds every corner of every triangle below it.
        let below = |i: u32| {
            let (mut v, mut s) = (Vec::new(), vec![i]);
            while let Some(j) = s.pop() {
                let m = *bvh.node(j);
                if m.count > 0 {
                    v.extend(m.start as usize..(m.start + m.count) as usize);
                } else {
                    s.extend([m.start, m.start + 1]);
                }
            }
            v
        };
        let (mut stack, mut seen) = (vec![0u32], 0);
        while let Some(i) = stack.pop() {
            let n = *bvh.node(i);
            for t in below(i) {
                for p in &bvh.corners[t] {
                    for k in 0..3 {
                        assert!(f64::from(n.lo[k]) <= p[k] && p[k] <= f64::from(n.hi[k]));
                    }
                }
            }
            if n.count > 0 {
                seen += n.count as usize;
            } else {
                stack.extend([n.start, n.start + 1]);
            }
        }
        assert_eq!(seen, mesh.triangles.len());
        // Each triangle's f32 slab and sphere hold its f64 corners, and its leaf-order copy is
        // the mesh's triangle it names.
        for (t, b) in bvh.bounds.iter().enumerate() {
            assert_eq!(bvh.corners[t], mesh.triangle(bvh.index[t] as usize));
            let n = nalgebra::Vector3::from(widen(b.normal));
            assert!(n.norm() < 1.0);
            let c = P3::from(widen(b.centre));
            for p in &bvh.corners[t] {
                let d = n.dot(&p.coords);
                assert!(f64::from(b.slab[0]) <= d && d <= f64::from(b.slab[1]));
                assert!((p - c).norm() <= f64::from(b.radius));
            }
        }
    }

    #[test]
    fn the_tree_finds_what_brute_force_finds() {
        let mesh = soup();
        let bvh = Bvh::build(&mesh);
        let mut s = 99u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for i in 0..300 {
            let a = P3::new(r(), r(), 0.7 + r()) * 1.2;
            // Every fifth query a point.
            let b = if i % 5 == 0 { a } else { a + nalgebra::Vector3::new(r(), r(), r()) * 0.3 };
            let (want, _) = mesh.segment_distance_brute(&a, &b).unwrap();
            let (got, t) = bvh.segment_distance(&a, &b, f64::INFINITY).unwrap();
            assert!((got.distance - want.distance).abs() <= 1e-12, "{got:?} vs {want:?}");
            let again = segment_triangle(&a, &b, &mesh.triangle(t));
            assert!((again.distance - got.distance).abs() <= 1e-15);
            assert!(bvh.any_within(&a, &b, want.distance + 1e-9));
            assert!(!bvh.any_within(&a, &b, want.distance - 1e-9));
        }
    }

    #[test]
    fn an_empty_tree_finds_nothing() {
        let bvh = Bvh::build(&Mesh { vertices: Vec::new(), triangles: Vec::new() });
        let (a, b) = (P3::new(0.0, 0.0, 0.0), P3::new(1.0, 0.0, 0.0));
        assert!(bvh.segment_distance(&a, &b, f64::INFINITY).is_none());
        assert!(bvh.segment_distance(&a, &a, f64::INFINITY).is_none());
        assert!(!bvh.any_within(&a, &b, f64::INFINITY));
    }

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
