//! The workpiece's triangle mesh in the world frame, with the brute-force distance the
//! tree and the field are tested against.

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

    /// Whether the mesh is a closed, consistently oriented surface: every edge (corners matched
    /// by position, to 1 µm) is run as often one way as the other. Touching solids whose
    /// faces coincide (a union of plates) still are; an open sheet or a flipped triangle is
    /// not. Only then does [`Mesh::winding_number`] tell inside from outside.
    pub fn is_closed(&self) -> bool {
        use std::collections::HashMap;
        let key = |p: &P3| [p.x, p.y, p.z].map(|c| (c * 1e6).round() as i64);
        let mut runs: HashMap<([i64; 3], [i64; 3]), i64> = HashMap::new();
        for i in 0..self.triangles.len() {
            let t = self.triangle(i);
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                let (ka, kb) = (key(&a), key(&b));
                if ka < kb {
                    *runs.entry((ka, kb)).or_default() += 1;
                } else {
                    *runs.entry((kb, ka)).or_default() -= 1;
                }
            }
        }
        !self.triangles.is_empty() && runs.values().all(|&n| n == 0)
    }

    /// The generalized winding number of `p` (the triangles' solid angles at `p` over 4π):
    /// about 1 inside a closed, outward-oriented solid (2 where two overlap), 0 outside.
    pub fn winding_number(&self, p: &P3) -> f64 {
        let mut sum = 0.0;
        for i in 0..self.triangles.len() {
            let [a, b, c] = self.triangle(i).map(|v| v - p);
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let num = a.dot(&b.cross(&c));
            let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
            sum += 2.0 * num.atan2(den);
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Brute-force closest points of a segment and the mesh: the reference for tests.
    pub fn segment_distance_brute(&self, a: &P3, b: &P3) -> Option<(SegSeg, usize)> {
        (0..self.triangles.len())
            .map(|i| (segment_triangle(a, b, &self.triangle(i)), i))
            .min_by(|x, y| x.0.distance.total_cmp(&y.0.distance))
    }
}

/// A small soup of triangles, slivers included.
#[cfg(test)]
pub(super) fn soup() -> Mesh {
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
