//! Capsules fitted to a link's collision mesh, for URDFs (as vendors publish them) whose
//! links carry meshes rather than capsules, cylinders or spheres.
//!
//! The fit is one capsule per mesh that contains every vertex: its axis is the vertices'
//! principal direction (the covariance's largest eigenvector), its radius the largest distance
//! of a vertex from that axis, and its ends pulled in as far as every vertex stays inside.
//! Containing the vertices, it contains the mesh (a capsule is convex). How far it overshoots
//! the mesh — the largest distance from a point of the capsule's surface to the mesh — is
//! measured on a fixed set of surface points and reported, so a user sees what the
//! conservative model costs in clearance.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::geometry::{P3, closest_point_triangle};
use crate::workpiece::Mesh;

/// A fitted capsule in the mesh's frame, and its worst overshoot (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CapsuleFit {
    /// One end of the axis.
    pub a: P3,
    /// The other end.
    pub b: P3,
    /// Radius (m).
    pub radius: f64,
    /// The largest distance from a sampled point of the capsule's surface to the mesh (m).
    pub overshoot: f64,
}

/// Fits one capsule around every vertex of `mesh` (see the module doc). `None` for a mesh
/// without vertices.
pub fn fit_capsule(mesh: &Mesh) -> Option<CapsuleFit> {
    let n = mesh.vertices.len();
    if n == 0 {
        return None;
    }
    let centre = mesh.vertices.iter().fold(Vector3::zeros(), |s, v| s + v.coords) / n as f64;
    let mut cov = Matrix3::zeros();
    for v in &mesh.vertices {
        let d = v.coords - centre;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov / n as f64);
    let k = (0..3).max_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]))?;
    let axis = eig.eigenvectors.column(k).into_owned().normalize();
    let along = |v: &P3| (v.coords - centre).dot(&axis);
    let off = |v: &P3| ((v.coords - centre) - axis * along(v)).norm();
    let radius = mesh.vertices.iter().map(off).fold(0.0, f64::max).max(1e-6);
    // Each vertex at (t, d) is inside for an end at most √(r² − d²) short of t.
    let slack = |v: &P3| (radius * radius - off(v).powi(2)).max(0.0).sqrt();
    let lo = mesh.vertices.iter().map(|v| along(v) + slack(v)).fold(f64::INFINITY, f64::min);
    let hi = mesh.vertices.iter().map(|v| along(v) - slack(v)).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.5 * (lo + hi), 0.5 * (lo + hi)) };
    let a = P3::from(centre + axis * lo);
    let b = P3::from(centre + axis * hi);
    let overshoot = overshoot(mesh, &a, &b, radius, &axis);
    Some(CapsuleFit { a, b, radius, overshoot })
}

/// The largest distance from the capsule's surface (sampled: 8 rings of 16 points along the
/// cylinder, and both caps at 4 latitudes) to the mesh's triangles.
fn overshoot(mesh: &Mesh, a: &P3, b: &P3, r: f64, axis: &Vector3<f64>) -> f64 {
    let u = if axis.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = axis.cross(&u).normalize();
    let e2 = axis.cross(&e1);
    let mut points = Vec::new();
    for i in 0..16 {
        let phi = std::f64::consts::TAU * i as f64 / 16.0;
        let radial = e1 * phi.cos() + e2 * phi.sin();
        for k in 0..8 {
            let t = k as f64 / 7.0;
            points.push(a + (b - a) * t + radial * r);
        }
        for lat in 1..=4 {
            let th = std::f64::consts::FRAC_PI_2 * lat as f64 / 4.0;
            points.push(a + (radial * th.cos() - axis * th.sin()) * r);
            points.push(b + (radial * th.cos() + axis * th.sin()) * r);
        }
    }
    points
        .iter()
        .map(|p| {
            (0..mesh.triangles.len())
                .map(|i| {
                    let [x, y, z] = mesh.triangle(i);
                    (p - closest_point_triangle(p, &x, &y, &z)).norm()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed box mesh of half-sizes `h`, centred at the origin.
    fn cuboid(h: [f64; 3]) -> Mesh {
        let mut vertices = Vec::new();
        for i in 0..8 {
            let s = |b: usize| if i >> b & 1 == 1 { 1.0 } else { -1.0 };
            vertices.push(P3::new(s(0) * h[0], s(1) * h[1], s(2) * h[2]));
        }
        let quads =
            [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
        let triangles =
            quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        Mesh { vertices, triangles }
    }

    #[test]
    fn a_long_box_gets_a_capsule_along_its_length_that_contains_every_corner() {
        let m = cuboid([0.3, 0.05, 0.04]);
        let f = fit_capsule(&m).unwrap();
        let axis = (f.b - f.a).normalize();
        assert!(axis.x.abs() > 0.999, "along the length: {axis:?}");
        let r = 0.05f64.hypot(0.04);
        assert!((f.radius - r).abs() < 1e-9, "{f:?}");
        for v in &m.vertices {
            let g = crate::geometry::segment_segment(&f.a, &f.b, v, v);
            assert!(g.distance <= f.radius + 1e-9, "corner {v} outside: {f:?}");
        }
        // The box's corners are on the surface; the worst overshoot is where the round
        // capsule bulges past the flat faces, at most the radius.
        assert!(f.overshoot > 0.0 && f.overshoot <= f.radius + 1e-9, "{f:?}");
        // Every corner lies at the full radius, so the ends stay at the box's end faces.
        assert!((f.b - f.a).norm() <= 0.6 + 1e-9, "{f:?}");
    }

    #[test]
    fn a_cylinder_like_mesh_gets_its_ends_pulled_in() {
        // Rings of radius 0.05 along x from 0 to 0.5, and one point on the axis at each end:
        // the hemispherical caps cover the end points without extending the axis to them.
        let mut vertices = Vec::new();
        for k in 0..=10 {
            for i in 0..12 {
                let phi = std::f64::consts::TAU * i as f64 / 12.0;
                vertices.push(P3::new(0.05 * k as f64, 0.05 * phi.cos(), 0.05 * phi.sin()));
            }
        }
        vertices.push(P3::new(-0.03, 0.0, 0.0));
        vertices.push(P3::new(0.53, 0.0, 0.0));
        let triangles = (0..vertices.len() as u32 - 2).map(|i| [i, i + 1, i + 2]).collect();
        let f = fit_capsule(&Mesh { vertices, triangles }).unwrap();
        assert!((f.radius - 0.05).abs() < 1e-9, "{f:?}");
        assert!((f.b - f.a).norm() < 0.5 + 1e-9, "{f:?}");
    }
}
