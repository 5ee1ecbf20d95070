//! The AABB tree over the mesh's triangles: median-split build, cache-line layout, and the
//! branch-and-bound segment queries.

use super::bounds::{Segment, TriBound, f32_down, f32_up};
use super::mesh::Mesh;
use crate::geometry::{P3, SegSeg, segment_triangle};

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
    pub(super) corners: Vec<[P3; 3]>,
    pub(super) index: Vec<u32>,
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
    pub(super) fn nearest(&self, a: &P3, b: &P3, mut bound: f64) -> Option<(SegSeg, u32)> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workpiece::bounds::widen;
    use crate::workpiece::mesh::soup;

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
}
