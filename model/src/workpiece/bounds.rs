//! The conservative f32 bounds the tree prunes with: rounding to f32 outward, each
//! triangle's slab and bounding sphere, and the query segment they are tested against.

use crate::geometry::P3;

/// What prunes a leaf's triangle before the exact test, in f32 rounded so that every bound it
/// gives stays a lower bound: 36 bytes, a leaf's (at most four) in two or three cache lines
/// instead of six (the corners, in f64 for the exact test, are apart and read only for the
/// triangles that pass).
#[derive(Clone, Copy, Debug)]
pub(super) struct TriBound {
    /// A direction of norm below 1: the triangle's normal as well as rounding computes it
    /// (zero for a degenerate triangle).
    pub(super) normal: [f32; 3],
    /// `[lo, hi]` holding the corners' projections on `normal`: the triangle lies inside this
    /// slab whatever the normal's accuracy, so the distance to the slab bounds the distance to
    /// the triangle from below rigorously (a sliver's rounded normal only makes it thicker).
    pub(super) slab: [f32; 2],
    /// A sphere holding the triangle: centre and radius (rounded up).
    pub(super) centre: [f32; 3],
    pub(super) radius: f32,
}

/// `x` rounded to an f32 no greater than it (NaN stays NaN).
pub(super) fn f32_down(x: f64) -> f32 {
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
pub(super) fn f32_up(x: f64) -> f32 {
    -f32_down(-x)
}

pub(super) fn widen(v: [f32; 3]) -> [f64; 3] {
    v.map(f64::from)
}

impl TriBound {
    pub(super) fn new(corners: &[P3; 3]) -> Self {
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
    pub(super) fn no_nearer(&self, seg: &Segment, bound: f64) -> bool {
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

/// A query segment with what every point distance to it needs, computed once per query.
pub(super) struct Segment {
    a: P3,
    b: P3,
    ab: nalgebra::Vector3<f64>,
    /// 1 / |ab|², or 0 for a point.
    inv_l2: f64,
}

impl Segment {
    pub(super) fn new(a: &P3, b: &P3) -> Self {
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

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
}
