//! Exact f64 distance primitives: point, segment and triangle.
//!
//! These are the analytic kernels under every clearance query. They follow Ericson,
//! *Real-Time Collision Detection* (2005), §5.1.2 (point–triangle), §5.1.9 (segment–segment),
//! with clamping that keeps degenerate (zero-length) segments exact.
//!
//! # Performance
//! A segment–segment query is a few dozen flops (≈ 20 ns); a segment–triangle query is three
//! segment–segment queries, two point–triangle queries and one intersection test (≈ 100 ns).

use nalgebra::{Point3, Vector3};

/// A 3-D point in metres.
pub type P3 = Point3<f64>;
/// A 3-D vector in metres.
pub type V3 = Vector3<f64>;

/// A capsule: the set of points within `radius` of the segment `a`–`b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// First end of the axis.
    pub a: P3,
    /// Second end of the axis.
    pub b: P3,
    /// Radius in metres (≥ 0).
    pub radius: f64,
}

impl Capsule {
    /// A bounding sphere: the axis's midpoint and the reach from it (half the axis plus the
    /// radius). |m₁ − m₂| − r₁ − r₂ is a lower bound on two capsules' distance.
    pub fn bounding_sphere(&self) -> (P3, f64) {
        (nalgebra::center(&self.a, &self.b), 0.5 * (self.b - self.a).norm() + self.radius)
    }
}

/// The closest points of two segments and their distance.
#[derive(Clone, Copy, Debug)]
pub struct SegSeg {
    /// Distance between the segments (not the capsules).
    pub distance: f64,
    /// Closest point on the first segment.
    pub p: P3,
    /// Closest point on the second segment.
    pub q: P3,
}

/// Closest points of segment `p1`–`q1` and segment `p2`–`q2` (Ericson §5.1.9).
///
/// # Returns
/// The distance and the two closest points; exact for degenerate segments too.
pub fn segment_segment(p1: &P3, q1: &P3, p2: &P3, q2: &P3) -> SegSeg {
    const EPS: f64 = 1e-18;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let (s, t);
    if a <= EPS && e <= EPS {
        s = 0.0;
        t = 0.0;
    } else if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(&r);
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s0 =
                if denom > EPS * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    let p = p1 + d1 * s;
    let q = p2 + d2 * t;
    SegSeg { distance: (p - q).norm(), p, q }
}

/// Closest point to `p` on triangle `a`, `b`, `c` (Ericson §5.1.5, Voronoi regions).
pub fn closest_point_triangle(p: &P3, a: &P3, b: &P3, c: &P3) -> P3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    a + ab * v + ac * w
}

/// Where segment `p`–`q` crosses triangle `a`, `b`, `c`, if it does (Möller–Trumbore, with the
/// segment parameter restricted to [0, 1]). Coplanar segments return `None`; their distance is
/// then found by the edge tests of [`segment_triangle`].
fn segment_triangle_intersection(p: &P3, q: &P3, a: &P3, b: &P3, c: &P3) -> Option<P3> {
    let dir = q - p;
    let e1 = b - a;
    let e2 = c - a;
    let h = dir.cross(&e2);
    let det = e1.dot(&h);
    let scale = e1.norm() * e2.norm() * dir.norm();
    if det.abs() <= 1e-14 * scale || scale == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = p - a;
    let u = inv * s.dot(&h);
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = s.cross(&e1);
    let v = inv * dir.dot(&qv);
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = inv * e2.dot(&qv);
    if !(0.0..=1.0).contains(&t) {
        return None;
    }
    Some(p + dir * t)
}

/// Closest points of segment `p`–`q` and triangle `tri`.
///
/// # Returns
/// The distance, the closest point on the segment (`p`) and on the triangle (`q`). When the
/// segment pierces the triangle, the distance is 0 and both points are the piercing point.
pub fn segment_triangle(p: &P3, q: &P3, tri: &[P3; 3]) -> SegSeg {
    let [a, b, c] = tri;
    if p == q {
        let cp = closest_point_triangle(p, a, b, c);
        return SegSeg { distance: (p - cp).norm(), p: *p, q: cp };
    }
    if let Some(x) = segment_triangle_intersection(p, q, a, b, c) {
        return SegSeg { distance: 0.0, p: x, q: x };
    }
    let mut best = {
        let cp = closest_point_triangle(p, a, b, c);
        SegSeg { distance: (p - cp).norm(), p: *p, q: cp }
    };
    let cq = closest_point_triangle(q, a, b, c);
    let dq = (q - cq).norm();
    if dq < best.distance {
        best = SegSeg { distance: dq, p: *q, q: cq };
    }
    for (e0, e1) in [(a, b), (b, c), (c, a)] {
        let s = segment_segment(p, q, e0, e1);
        if s.distance < best.distance {
            best = s;
        }
    }
    best
}

/// Distance between two capsules (negative when they overlap), with the closest points on the
/// two axes.
pub fn capsule_capsule(c1: &Capsule, c2: &Capsule) -> SegSeg {
    let s = segment_segment(&c1.a, &c1.b, &c2.a, &c2.b);
    SegSeg { distance: s.distance - c1.radius - c2.radius, ..s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_segments() {
        let s = segment_segment(
            &P3::new(0.0, 0.0, 0.0),
            &P3::new(1.0, 0.0, 0.0),
            &P3::new(0.5, 1.0, 0.0),
            &P3::new(2.0, 1.0, 0.0),
        );
        assert!((s.distance - 1.0).abs() < 1e-12);
    }

    #[test]
    fn crossing_segments_and_points() {
        let s = segment_segment(
            &P3::new(-1.0, 0.0, 0.0),
            &P3::new(1.0, 0.0, 0.0),
            &P3::new(0.0, -1.0, 0.3),
            &P3::new(0.0, 1.0, 0.3),
        );
        assert!((s.distance - 0.3).abs() < 1e-12);
        let d = segment_segment(
            &P3::new(0.0, 0.0, 0.0),
            &P3::new(0.0, 0.0, 0.0),
            &P3::new(3.0, 4.0, 0.0),
            &P3::new(3.0, 4.0, 0.0),
        );
        assert!((d.distance - 5.0).abs() < 1e-12);
    }

    #[test]
    fn segment_piercing_triangle_is_zero() {
        let tri = [P3::new(0.0, 0.0, 0.0), P3::new(1.0, 0.0, 0.0), P3::new(0.0, 1.0, 0.0)];
        let s = segment_triangle(&P3::new(0.2, 0.2, -1.0), &P3::new(0.2, 0.2, 1.0), &tri);
        assert_eq!(s.distance, 0.0);
        let above = segment_triangle(&P3::new(0.2, 0.2, 0.5), &P3::new(0.3, 0.2, 0.7), &tri);
        assert!((above.distance - 0.5).abs() < 1e-12);
        let beside = segment_triangle(&P3::new(2.0, 0.0, 0.0), &P3::new(2.0, 0.0, 1.0), &tri);
        assert!((beside.distance - 1.0).abs() < 1e-12);
    }
}
