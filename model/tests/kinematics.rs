//! Forward and inverse kinematics of the IRB 2400 URDF shipped with the default cell.

use std::f64::consts::PI;
use std::path::Path;

use proptest::prelude::*;
use weldcell_model::kinematics::{Chain, DOF, Joints, Opw, wrap};
use weldcell_model::robot::load_urdf;

fn chain() -> Chain {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells/default/irb2400.urdf");
    let text = std::fs::read_to_string(&p).unwrap();
    load_urdf(&p, &text, "tool0").unwrap().0
}

#[test]
fn zero_pose_matches_the_published_tool0_position() {
    let c = chain();
    let t = c.flange(&[0.0; DOF]).translation.vector;
    assert!(
        (t.x - 0.940).abs() < 1e-12 && t.y.abs() < 1e-12 && (t.z - 1.455).abs() < 1e-12,
        "tool0 at {t:?}"
    );
    // tool0's z axis points along the forearm (+x) at zero: rpy 0 π/2 0 from link 6.
    let z = c.flange(&[0.0; DOF]).rotation * nalgebra::Vector3::z();
    assert!((z - nalgebra::Vector3::x()).norm() < 1e-12);
}

#[test]
fn opw_parameters_are_derived_from_the_urdf() {
    let opw = Opw::from_chain(&chain()).unwrap();
    let p = opw.p;
    for (got, want) in [
        (p.a1, 0.1),
        (p.a2, -0.135),
        (p.b, 0.0),
        (p.c1, 0.615),
        (p.c2, 0.705),
        (p.c3, 0.755),
        (p.c4, 0.085),
    ] {
        assert!((got - want).abs() < 1e-12, "{p:?}");
    }
}

fn same_mod_2pi(a: &Joints, b: &Joints) -> bool {
    a.iter().zip(b).all(|(x, y)| wrap(x - y).abs() < 1e-6)
}

fn joints_strategy() -> impl Strategy<Value = Joints> {
    let c = chain();
    let l = c.limits;
    (
        l[0].lower..l[0].upper,
        l[1].lower..l[1].upper,
        l[2].lower..l[2].upper,
        l[3].lower..l[3].upper,
        l[4].lower..l[4].upper,
        l[5].lower..l[5].upper,
    )
        .prop_map(|(a, b, c, d, e, f)| [a, b, c, d, e, f])
        .prop_filter("away from the wrist singularity", |q| {
            q[4].abs() > 1e-3 && (q[4].abs() - PI).abs() > 1e-3
        })
}

/// A fixed seed: the same cases every run (a failure reproduces; CI is deterministic).
const SEED: u64 = 0x5EED_2026;

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    /// IK of FK(q) reproduces FK(q) to 1e-6 and contains q (mod 2π).
    #[test]
    fn ik_inverts_fk(q in joints_strategy()) {
        let c = chain();
        let opw = Opw::from_chain(&c).unwrap();
        let pose = c.flange(&q);
        let sols = opw.inverse(&pose);
        prop_assert!(!sols.is_empty(), "no solution for {:?}", q);
        for s in &sols {
            let back = c.flange(s);
            let dp = (back.translation.vector - pose.translation.vector).norm();
            let dr = back.rotation.angle_to(&pose.rotation);
            prop_assert!(dp < 1e-6 && dr < 1e-6, "solution {:?} of {:?} is off by {} m / {} rad", s, q, dp, dr);
        }
        prop_assert!(sols.iter().any(|s| same_mod_2pi(s, &q)), "{:?} not among {:?}", q, sols);
        // Within limits, the nearest solution to q itself is q.
        let within = opw.solutions_within(&pose, &c.limits, &q);
        prop_assert!(!within.is_empty());
        prop_assert!(within[0].iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-6), "nearest {:?} vs {:?}", within[0], q);
    }
}
