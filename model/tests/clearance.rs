//! Clearance queries against two independent references: parry3d-f64's generic
//! `query::distance`, and brute force (numeric minimisation for capsule pairs, every triangle
//! for the workpiece). Tolerance 2e-5 m.

use std::path::Path;
use std::sync::OnceLock;

use proptest::prelude::*;
use weldcell_model::Cell;
use weldcell_model::clearance::{
    WorkpieceParts, robot_distance_from, robot_robot, robot_workpiece,
};
use weldcell_model::geometry::{Capsule, P3};
use weldcell_model::kinematics::Joints;
use weldcell_model::parry;

const TOL: f64 = 2e-5;

fn cell() -> &'static Cell {
    static C: OnceLock<Cell> = OnceLock::new();
    C.get_or_init(|| {
        Cell::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells/default")).unwrap()
    })
}

fn parry_trimesh() -> &'static parry3d_f64::shape::TriMesh {
    static M: OnceLock<parry3d_f64::shape::TriMesh> = OnceLock::new();
    M.get_or_init(|| parry::trimesh(&cell().workpiece.mesh).unwrap())
}

/// Brute force: the squared distance between points of two segments is convex in (s, t), so
/// a nested ternary search finds its minimum to machine precision without any closed form.
fn brute_segments(c1: &Capsule, c2: &Capsule) -> f64 {
    let at = |c: &Capsule, s: f64| c.a + (c.b - c.a) * s;
    let inner = |s: f64| {
        let p = at(c1, s);
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let m1 = lo + (hi - lo) / 3.0;
            let m2 = hi - (hi - lo) / 3.0;
            if (p - at(c2, m1)).norm_squared() < (p - at(c2, m2)).norm_squared() {
                hi = m2
            } else {
                lo = m1
            }
        }
        (p - at(c2, 0.5 * (lo + hi))).norm()
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if inner(m1) < inner(m2) { hi = m2 } else { lo = m1 }
    }
    inner(0.5 * (lo + hi)) - c1.radius - c2.radius
}

fn parry_capsules(c1: &Capsule, c2: &Capsule) -> f64 {
    let (p1, s1) = parry::capsule(c1);
    let (p2, s2) = parry::capsule(c2);
    parry3d_f64::query::distance(&p1, &s1, &p2, &s2).unwrap().distance
}

fn q_strategy(r: usize) -> impl Strategy<Value = Joints> {
    let l = cell().robots[r].chain.limits;
    proptest::array::uniform6(0.0f64..1.0)
        .prop_map(move |u| std::array::from_fn(|i| l[i].lower + u[i] * (l[i].upper - l[i].lower)))
}

/// Configurations near the weld poses (the arm close to the part), or uniform.
fn near_or_random(r: usize) -> impl Strategy<Value = Joints> {
    let poses: Vec<Joints> =
        cell().reach.iter().filter_map(|x| x[r].as_ref().ok().map(|g| g.weld.q)).collect();
    let near =
        (0..poses.len(), proptest::array::uniform6(-0.15f64..0.15)).prop_map(move |(i, d)| {
            let l = cell().robots[r].chain.limits;
            std::array::from_fn(|k| (poses[i][k] + d[k]).clamp(l[k].lower, l[k].upper))
        });
    prop_oneof![near, q_strategy(r)]
}

/// A fixed seed: the same cases every run (a failure reproduces; CI is deterministic).
const SEED: u64 = 0x5EED_2026;

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn robot_robot_matches_parry_and_brute_force(q1 in q_strategy(0), q2 in q_strategy(1)) {
        let c = cell();
        let (r1, r2) = (&c.robots[0], &c.robots[1]);
        let (p1, p2) = (r1.posed(&q1), r2.posed(&q2));
        let got = robot_robot(r1, &p1, r2, &p2);
        let mut want_all = f64::INFINITY;
        let mut want_gun = f64::INFINITY;
        let mut brute_all = f64::INFINITY;
        for (a, ma) in p1.caps.iter().zip(&r1.capsules) {
            for (b, mb) in p2.caps.iter().zip(&r2.capsules) {
                let d = parry_capsules(a, b);
                want_all = want_all.min(d);
                brute_all = brute_all.min(brute_segments(a, b));
                if ma.gun && mb.gun { want_gun = want_gun.min(d); }
            }
        }
        // parry reports 0 for overlapping shapes; compare penetration as 0.
        let g = got.robot.distance.max(0.0);
        prop_assert!((g - want_all).abs() < TOL, "ours {} parry {}", g, want_all);
        prop_assert!((got.robot.distance - brute_all).abs() < TOL, "ours {} brute {}", got.robot.distance, brute_all);
        prop_assert!((got.gun.distance.max(0.0) - want_gun).abs() < TOL, "gun ours {} parry {}", got.gun.distance, want_gun);
        // The reported points are on the named capsules' axes and realise the distance.
        let (ca, cb) = (&p1.caps[got.robot.part1], &p2.caps[got.robot.part2]);
        let span = (got.robot.p1 - got.robot.p2).norm() - ca.radius - cb.radius;
        prop_assert!((span - got.robot.distance).abs() < 1e-9);
        let on_axis = |c: &Capsule, p: &P3| weldcell_model::geometry::segment_segment(&c.a, &c.b, p, p).distance;
        prop_assert!(on_axis(ca, &got.robot.p1) < 1e-9 && on_axis(cb, &got.robot.p2) < 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    /// From any first guess (in range or not), the whole-arm clearance of `robot_robot`, at
    /// the capsule pair it names.
    #[test]
    fn robot_distance_from_any_guess_is_robot_robots(
        q1 in near_or_random(0),
        q2 in near_or_random(1),
        guess in (0usize..40, 0usize..40),
    ) {
        let c = cell();
        let (r1, r2) = (&c.robots[0], &c.robots[1]);
        let (p1, p2) = (r1.posed(&q1), r2.posed(&q2));
        let want = robot_robot(r1, &p1, r2, &p2).robot.distance;
        let (got, (i, j)) = robot_distance_from(r1, &p1, r2, &p2, guess);
        prop_assert!((got - want).abs() < 1e-12, "from {:?}: {} against {}", guess, got, want);
        let at = weldcell_model::geometry::capsule_capsule(&p1.caps[i], &p2.caps[j]).distance;
        prop_assert_eq!(at, got);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 250, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn workpiece_matches_parry_and_brute_force(q in near_or_random(0), r in 0usize..2) {
        let c = cell();
        let robot = &c.robots[r];
        let posed = robot.posed(&q);
        let got = robot_workpiece(robot, &posed, &c.workpiece, WorkpieceParts::All, f64::INFINITY).unwrap();
        let mut brute = f64::INFINITY;
        let mut via_parry = f64::INFINITY;
        for cap in &posed.caps {
            let (s, _) = c.workpiece.mesh.segment_distance_brute(&cap.a, &cap.b).unwrap();
            brute = brute.min(s.distance - cap.radius);
            let (pc, sc) = parry::capsule(cap);
            let d = parry3d_f64::query::distance(&pc, &sc, &parry3d_f64::math::Pose::IDENTITY, parry_trimesh()).unwrap().distance;
            via_parry = via_parry.min(d);
        }
        prop_assert!((got.distance - brute).abs() < TOL, "ours {} brute {}", got.distance, brute);
        prop_assert!((got.distance.max(0.0) - via_parry).abs() < TOL, "ours {} parry {}", got.distance, via_parry);
        // With the coordinator's cut-off (capsules ruled out by their bounding spheres first):
        // the exact minimum where it is within the cut-off, None exactly where it is not.
        for cut in [0.06, 0.15] {
            match robot_workpiece(robot, &posed, &c.workpiece, WorkpieceParts::All, cut) {
                Some(h) => prop_assert!((h.distance - brute).abs() < TOL && h.distance <= cut, "cut {} ours {} brute {}", cut, h.distance, brute),
                None => prop_assert!(brute > cut - 1e-12, "cut {}: None but brute {}", cut, brute),
            }
        }
        // Every capsule alone, and with a cut-off: None exactly when farther than the cut-off.
        for cap in &posed.caps {
            let (s, _) = c.workpiece.mesh.segment_distance_brute(&cap.a, &cap.b).unwrap();
            let exact = s.distance - cap.radius;
            let h = c.workpiece.capsule_distance(&cap.a, &cap.b, cap.radius, f64::INFINITY).unwrap();
            prop_assert!((h.distance - exact).abs() < 1e-9, "capsule {} vs {}", h.distance, exact);
            // The boolean query answers as the exact distance does.
            prop_assert_eq!(c.workpiece.capsule_clear(&cap.a, &cap.b, cap.radius), exact >= 0.0, "exact {}", exact);
            let cut = 0.05;
            match c.workpiece.capsule_distance(&cap.a, &cap.b, cap.radius, cut) {
                Some(h) => prop_assert!(h.distance <= cut && (h.distance - exact).abs() < 1e-9),
                None => prop_assert!(exact > cut - 1e-12, "None but exact {}", exact),
            }
        }
    }
}

#[test]
fn points_outside_the_field_are_exact_too() {
    let c = cell();
    for p in [P3::new(3.0, 0.0, 0.0), P3::new(0.0, -2.0, 3.0), P3::new(-0.6, 0.5, 0.75)] {
        let got = c.workpiece.point_distance(&p).unwrap().distance;
        let want = c.workpiece.mesh.segment_distance_brute(&p, &p).unwrap().0.distance;
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
    // A long segment crossing the whole part, in and out of the field.
    let (a, b) = (P3::new(-2.0, 0.1, 0.72), P3::new(2.0, -0.1, 0.9));
    let got = c.workpiece.capsule_distance(&a, &b, 0.0, f64::INFINITY).unwrap().distance;
    let want = c.workpiece.mesh.segment_distance_brute(&a, &b).unwrap().0.distance;
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    /// Slivers — triangles whose corners are nearly collinear, so that the cross product and
    /// the normal are mostly rounding — against every triangle: the tree's plane bound must
    /// stay a lower bound however inaccurate the normal, and the answer exact.
    #[test]
    fn slivers_are_measured_exactly(
        seed in prop::collection::vec((-0.5f64..0.5, -0.5f64..0.5, -0.5f64..0.5), 40),
        thin in prop::collection::vec(-1e-9f64..1e-9, 40),
        seg in ((-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6), (-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6)),
    ) {
        use weldcell_model::workpiece::{Mesh, Workpiece};
        // Each sliver: a segment of random direction and a third corner a hair off its middle.
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for (i, (x, y, z)) in seed.iter().enumerate() {
            let a = P3::new(*x, *y, *z);
            let d = nalgebra::Vector3::new(*y - *z, *z - *x + 0.1, *x + *y + 0.2).normalize() * 0.1;
            let off = nalgebra::Vector3::new(1.0, -2.0, 0.5) * thin[i];
            let k = vertices.len() as u32;
            vertices.extend([a, a + d, a + d * 0.5 + off]);
            triangles.push([k, k + 1, k + 2]);
        }
        let mesh = Mesh { vertices, triangles };
        let wp = Workpiece::new(mesh.clone());
        let (a, b) = (P3::new(seg.0.0, seg.0.1, seg.0.2), P3::new(seg.1.0, seg.1.1, seg.1.2));
        let want = mesh.segment_distance_brute(&a, &b).unwrap().0.distance;
        let got = wp.capsule_distance(&a, &b, 0.0, f64::INFINITY).unwrap().distance;
        prop_assert!((got - want).abs() < 1e-12, "ours {} brute {}", got, want);
    }
}
