//! Robots as their vendors publish them: URDFs with the kinematics of ROS-Industrial's KUKA
//! KR 16-2 (`kuka_experimental`, axes −z and −x) and FANUC M-10iA (`fanuc`, axes −y and −x,
//! a flange frame rotated by rpy (π, −π/2, 0)) and ABB IRB 4600-60/2.05
//! (`abb_irb4600_support`), made here from their published joint origins,
//! axes and limits, and the same arms with every link frame turned arbitrarily (rotated joint
//! origins). Each loads, its OPW model reproduces the URDF's own forward kinematics, and the
//! closed-form IK finds every configuration again. An arm whose wrist axes do not meet is
//! refused by the OPW model with a reason; Universal Robots' UR10 (an offset wrist) gets the
//! numerical solver, whose solutions round-trip too.

// The published URDFs' own decimals (3.14, 1.57079632679), not approximations of ours.
#![allow(clippy::approx_constant)]

use std::f64::consts::PI;
use std::fmt::Write;
use std::path::Path;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use weldcell_model::ik::{Ik, NUMERIC_TOLERANCE};
use weldcell_model::kinematics::{Chain, DOF, Joints, Opw, wrap};
use weldcell_model::robot::load_urdf;

/// One joint: name, origin xyz, origin rpy, axis, lower, upper, velocity.
type J = (&'static str, [f64; 3], [f64; 3], [f64; 3], f64, f64, f64);
/// The same, with its name owned (a joint made here).
type Owned = (String, [f64; 3], [f64; 3], [f64; 3], f64, f64, f64);
/// A flange frame: xyz, rpy.
type Frame = ([f64; 3], [f64; 3]);

const KR16_2: [J; 6] = [
    (
        "joint_a1",
        [0.0, 0.0, 0.675],
        [0.0; 3],
        [0.0, 0.0, -1.0],
        -3.22885911619,
        3.22885911619,
        2.72271363311,
    ),
    (
        "joint_a2",
        [0.26, 0.0, 0.0],
        [0.0; 3],
        [0.0, 1.0, 0.0],
        -2.70526034059,
        0.610865238198,
        2.72271363311,
    ),
    (
        "joint_a3",
        [0.68, 0.0, 0.0],
        [0.0; 3],
        [0.0, 1.0, 0.0],
        -2.26892802759,
        2.68780704807,
        2.72271363311,
    ),
    (
        "joint_a4",
        [0.67, 0.0, -0.035],
        [0.0; 3],
        [-1.0, 0.0, 0.0],
        -6.10865238198,
        6.10865238198,
        5.75958653158,
    ),
    (
        "joint_a5",
        [0.0, 0.0, 0.0],
        [0.0; 3],
        [0.0, 1.0, 0.0],
        -2.26892802759,
        2.26892802759,
        5.75958653158,
    ),
    (
        "joint_a6",
        [0.0, 0.0, 0.0],
        [0.0; 3],
        [-1.0, 0.0, 0.0],
        -6.10865238198,
        6.10865238198,
        10.7337748998,
    ),
];
const KR16_2_TOOL0: ([f64; 3], [f64; 3]) = ([0.158, 0.0, 0.0], [0.0, 1.57079632679, 0.0]);

const M10IA: [J; 6] = [
    ("joint_1", [0.0, 0.0, 0.450], [0.0; 3], [0.0, 0.0, 1.0], -3.14, 3.14, 3.67),
    ("joint_2", [0.150, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], -1.57, 2.79, 3.32),
    ("joint_3", [0.0, 0.0, 0.600], [0.0; 3], [0.0, -1.0, 0.0], -3.14, 4.61, 3.67),
    ("joint_4", [0.0, 0.0, 0.200], [0.0; 3], [-1.0, 0.0, 0.0], -3.31, 3.31, 6.98),
    ("joint_5", [0.640, 0.0, 0.0], [0.0; 3], [0.0, -1.0, 0.0], -3.31, 3.31, 6.98),
    ("joint_6", [0.100, 0.0, 0.0], [0.0; 3], [-1.0, 0.0, 0.0], -6.28, 6.28, 10.47),
];
const M10IA_TOOL0: ([f64; 3], [f64; 3]) = ([0.0; 3], [3.1415926535, -1.570796327, 0.0]);

/// ABB IRB 4600-60/2.05 as ROS-Industrial's `abb_irb4600_support` publishes it (axes z, y, y, x,
/// y, x; `tool0` turned by rpy (0, π/2, 0)).
const IRB4600: [J; 6] = [
    ("joint_1", [0.0, 0.0, 0.0], [0.0; 3], [0.0, 0.0, 1.0], -3.14159, 3.14159, 3.1416),
    ("joint_2", [0.175, 0.0, 0.495], [0.0; 3], [0.0, 1.0, 0.0], -1.5708, 2.61799, 3.1416),
    ("joint_3", [0.0, 0.0, 0.9], [0.0; 3], [0.0, 1.0, 0.0], -3.14159, 1.309, 3.1416),
    ("joint_4", [0.0, 0.0, 0.175], [0.0; 3], [1.0, 0.0, 0.0], -6.98132, 6.98132, 6.2832),
    ("joint_5", [0.96, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], -2.18166, 2.0944, 6.2832),
    ("joint_6", [0.135, 0.0, 0.0], [0.0; 3], [1.0, 0.0, 0.0], -6.98132, 6.98132, 7.854),
];
const IRB4600_TOOL0: ([f64; 3], [f64; 3]) = ([0.0; 3], [0.0, 1.5708, 0.0]);

/// Universal Robots' UR10 as `universal_robot`'s `ur10.urdf.xacro` expands (shoulder height
/// 0.1273, shoulder offset 0.220941, elbow offset −0.1719, upper arm 0.612, forearm 0.5723,
/// wrist lengths 0.1149, 0.1157, 0.0922 m): an offset wrist, no closed-form OPW model.
const UR10: [J; 6] = [
    ("shoulder_pan_joint", [0.0, 0.0, 0.1273], [0.0; 3], [0.0, 0.0, 1.0], -6.2832, 6.2832, 2.16),
    (
        "shoulder_lift_joint",
        [0.0, 0.220941, 0.0],
        [0.0, 1.570796325, 0.0],
        [0.0, 1.0, 0.0],
        -6.2832,
        6.2832,
        2.16,
    ),
    ("elbow_joint", [0.0, -0.1719, 0.612], [0.0; 3], [0.0, 1.0, 0.0], -3.1416, 3.1416, 3.15),
    (
        "wrist_1_joint",
        [0.0, 0.0, 0.5723],
        [0.0, 1.570796325, 0.0],
        [0.0, 1.0, 0.0],
        -6.2832,
        6.2832,
        3.2,
    ),
    ("wrist_2_joint", [0.0, 0.1149, 0.0], [0.0; 3], [0.0, 0.0, 1.0], -6.2832, 6.2832, 3.2),
    ("wrist_3_joint", [0.0, 0.0, 0.1157], [0.0; 3], [0.0, 1.0, 0.0], -6.2832, 6.2832, 3.2),
];
const UR10_TOOL0: ([f64; 3], [f64; 3]) = ([0.0, 0.0922, 0.0], [-1.570796325, 0.0, 0.0]);

/// A URDF of the chain base_link → link_1 … link_6 → tool0, each link with a small capsule.
fn urdf(joints: &[Owned], tool0: ([f64; 3], [f64; 3])) -> String {
    let v = |a: &[f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"vendor\">\n");
    for l in ["base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6"] {
        writeln!(s, "<link name=\"{l}\"><collision><origin xyz=\"0 0 0\" rpy=\"0 0 0\"/><geometry><cylinder radius=\"0.05\" length=\"0.1\"/></geometry></collision></link>").unwrap();
    }
    s.push_str("<link name=\"tool0\"/>\n");
    let links = ["base_link", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6"];
    for (i, (name, xyz, rpy, axis, lo, hi, vel)) in joints.iter().enumerate() {
        writeln!(
            s,
            "<joint name=\"{name}\" type=\"revolute\"><origin xyz=\"{}\" rpy=\"{}\"/><parent link=\"{}\"/><child link=\"{}\"/><axis xyz=\"{}\"/><limit effort=\"0\" lower=\"{lo}\" upper=\"{hi}\" velocity=\"{vel}\"/></joint>",
            v(xyz),
            v(rpy),
            links[i],
            links[i + 1],
            v(axis)
        )
        .unwrap();
    }
    writeln!(s, "<joint name=\"link_6-tool0\" type=\"fixed\"><origin xyz=\"{}\" rpy=\"{}\"/><parent link=\"link_6\"/><child link=\"tool0\"/></joint>", v(&tool0.0), v(&tool0.1)).unwrap();
    s.push_str("</robot>\n");
    s
}

fn owned(js: &[J]) -> Vec<Owned> {
    js.iter().map(|j| (j.0.to_string(), j.1, j.2, j.3, j.4, j.5, j.6)).collect()
}

fn chain_of(text: &str) -> Chain {
    load_urdf(Path::new("vendor.urdf"), text, "tool0").unwrap().0
}

/// The same arm with each link's frame turned by an arbitrary rotation R_k: the joint into
/// link k gets origin rotation R_k (its axis re-expressed as R_k⁻¹ a), and the joint out of
/// link k its origin re-expressed in the turned frame — rotated joint origins and odd axes,
/// the same kinematics.
fn turned(js: &[J], tool0: ([f64; 3], [f64; 3])) -> (Vec<Owned>, Frame) {
    let rots: Vec<UnitQuaternion<f64>> = (0..=DOF)
        .map(|k| {
            let k = k as f64;
            if k == 0.0 {
                UnitQuaternion::identity()
            } else {
                UnitQuaternion::from_euler_angles(0.3 * k - 0.7, 1.1 - 0.25 * k, 0.45 * k)
            }
        })
        .collect();
    let iso = |xyz: &[f64; 3], rpy: &[f64; 3]| {
        Isometry3::from_parts(
            Vector3::new(xyz[0], xyz[1], xyz[2]).into(),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    };
    let parts = |t: &Isometry3<f64>| {
        let (r, p, y) = t.rotation.euler_angles();
        ([t.translation.x, t.translation.y, t.translation.z], [r, p, y])
    };
    let mut out = Vec::new();
    for (k, j) in js.iter().enumerate() {
        // Parent frame turned by rots[k], child by rots[k + 1]: T' = R_k⁻¹ T R_{k+1}.
        let t = rots[k].inverse() * iso(&j.1, &j.2) * rots[k + 1];
        let axis = rots[k + 1].inverse() * Vector3::new(j.3[0], j.3[1], j.3[2]);
        let (xyz, rpy) = parts(&t);
        out.push((j.0.to_string(), xyz, rpy, [axis.x, axis.y, axis.z], j.4, j.5, j.6));
    }
    let t = rots[DOF].inverse() * iso(&tool0.0, &tool0.1);
    (out, parts(&t))
}

/// Deterministic configurations inside the limits (a fixed linear congruential sequence).
fn configurations(c: &Chain, n: usize) -> Vec<Joints> {
    let mut x: u64 = 0x5EED_2026;
    let mut next = || {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            std::array::from_fn(|i| {
                let l = c.limits[i];
                // Joint limits over ±π are folded into one turn: the IK's solutions are mod 2π.
                let (lo, hi) = (l.lower.max(-PI + 1e-3), l.upper.min(PI - 1e-3));
                lo + (hi - lo) * next()
            })
        })
        .collect()
}

fn assert_ik_round_trips(name: &str, c: &Chain, opw: &Opw) {
    for q in configurations(c, 2000) {
        let pose = c.flange(&q);
        let model = opw.forward(&q);
        let dp = (model.translation.vector - pose.translation.vector).norm();
        assert!(
            dp < 1e-9 && model.rotation.angle_to(&pose.rotation) < 1e-9,
            "{name}: FK off at {q:?}"
        );
        let sols = opw.inverse(&pose);
        for s in &sols {
            let back = c.flange(s);
            let d = (back.translation.vector - pose.translation.vector).norm();
            let r = back.rotation.angle_to(&pose.rotation);
            assert!(d < 1e-6 && r < 1e-6, "{name}: solution {s:?} of {q:?} off by {d} m / {r} rad");
        }
        let wrist = (opw.p.signs[4] * q[4] - opw.p.offsets[4]).sin().abs();
        if wrist > 1e-3 {
            assert!(
                sols.iter().any(|s| s.iter().zip(&q).all(|(a, b)| wrap(a - b).abs() < 1e-6)),
                "{name}: {q:?} not among {sols:?}"
            );
        }
    }
}

#[test]
fn kuka_kr16_2_as_published_loads_and_its_ik_round_trips() {
    let c = chain_of(&urdf(&owned(&KR16_2), KR16_2_TOOL0));
    let opw = Opw::from_chain(&c).unwrap();
    let p = opw.p;
    for (got, want) in [
        (p.a1, 0.26),
        (p.a2.abs(), 0.035),
        (p.b, 0.0),
        (p.c1, 0.675),
        (p.c2, 0.68),
        (p.c3, 0.67),
        (p.c4, 0.158),
    ] {
        assert!((got - want).abs() < 1e-9, "{p:?}");
    }
    // A1, A4 and A6 turn against the model's axes (−z, −x, −x as published).
    assert_eq!(p.signs, [-1.0, 1.0, 1.0, -1.0, 1.0, -1.0], "{p:?}");
    assert_ik_round_trips("KR 16-2", &c, &opw);
}

#[test]
fn fanuc_m10ia_as_published_loads_and_its_ik_round_trips() {
    let c = chain_of(&urdf(&owned(&M10IA), M10IA_TOOL0));
    let opw = Opw::from_chain(&c).unwrap();
    let p = opw.p;
    for (got, want) in [
        (p.a1, 0.15),
        (p.a2.abs(), 0.2),
        (p.b, 0.0),
        (p.c1, 0.45),
        (p.c2, 0.6),
        (p.c3, 0.64),
        (p.c4, 0.1),
    ] {
        assert!((got - want).abs() < 1e-9, "{p:?}");
    }
    assert_ik_round_trips("M-10iA", &c, &opw);
}

#[test]
fn the_same_arms_with_rotated_joint_origins_load_with_the_same_model() {
    for (name, js, tool0) in [("KR 16-2", &KR16_2, KR16_2_TOOL0), ("M-10iA", &M10IA, M10IA_TOOL0)] {
        let plain = chain_of(&urdf(&owned(js), tool0));
        let (tj, tt) = turned(js, tool0);
        assert!(tj.iter().all(|j| j.2.iter().any(|a| a.abs() > 0.1)), "every origin rotated");
        let c = chain_of(&urdf(&tj, tt));
        for q in configurations(&plain, 50) {
            let (a, b) = (plain.flange(&q), c.flange(&q));
            assert!(
                (a.translation.vector - b.translation.vector).norm() < 1e-9,
                "{name}: the turned URDF is another arm"
            );
        }
        let (p0, p1) = (Opw::from_chain(&plain).unwrap().p, Opw::from_chain(&c).unwrap().p);
        for (x, y) in [
            (p0.a1, p1.a1),
            (p0.a2, p1.a2),
            (p0.b, p1.b),
            (p0.c1, p1.c1),
            (p0.c2, p1.c2),
            (p0.c3, p1.c3),
            (p0.c4, p1.c4),
        ] {
            assert!((x - y).abs() < 1e-9, "{name}: {p0:?} vs {p1:?}");
        }
        assert_ik_round_trips(name, &c, &Opw::from_chain(&c).unwrap());
    }
}

#[test]
fn an_arm_whose_wrist_axes_do_not_meet_is_refused_naming_the_joint() {
    // The KR 16-2 with joint 5 moved 40 mm off joint 4's axis (an offset wrist, as a UR arm has).
    let mut js = owned(&KR16_2);
    js[4].1 = [0.0, 0.0, 0.04];
    let c = chain_of(&urdf(&js, KR16_2_TOOL0));
    let e = Opw::from_chain(&c).unwrap_err().0;
    assert!(e.contains("joint_a5") && e.contains("ortho-parallel-wrist"), "{e}");
}

/// The UR10 loads with the numerical solver (its wrist axes do not meet) and, over
/// configurations across its range: every solution it returns puts the flange on the pose
/// (within the solver's tolerance), the configuration itself is found again from a start near
/// it, and the solver finds several branches of one pose (a UR arm has up to eight).
#[test]
fn ur10_as_published_loads_with_the_numerical_solver_and_its_ik_round_trips() {
    let c = chain_of(&urdf(&owned(&UR10), UR10_TOOL0));
    let (ik, why) = Ik::for_chain(&c);
    assert!(matches!(ik, Ik::Numeric(_)), "the UR10 is no OPW arm");
    assert!(why.is_some_and(|w| w.contains("ortho-parallel-wrist")));
    assert!(ik.describe().starts_with("numerical"), "{}", ik.describe());
    let (mut found, mut branches) = (0, 0);
    let qs = configurations(&c, 200);
    for q in &qs {
        let pose = c.flange(q);
        let sols = ik.inverse(&pose);
        for s in &sols {
            let back = c.flange(s);
            let d = (back.translation.vector - pose.translation.vector).norm();
            let r = back.rotation.angle_to(&pose.rotation);
            assert!(
                d < 2.0 * NUMERIC_TOLERANCE && r < 2.0 * NUMERIC_TOLERANCE,
                "{s:?} off by {d} m / {r} rad"
            );
        }
        assert!(sols.len() <= 8, "at most 8 distinct solutions: {sols:?}");
        branches += usize::from(sols.len() >= 4);
        let near: Joints = std::array::from_fn(|i| q[i] + 0.05);
        let back = ik.nearest_within(&pose, &c.limits, &near).expect("a solution near the start");
        if back.iter().zip(q).all(|(a, b)| wrap(a - b).abs() < 1e-4) {
            found += 1;
        }
    }
    assert!(found >= qs.len() * 95 / 100, "found again from nearby: {found} of {}", qs.len());
    assert!(branches >= qs.len() * 9 / 10, "four branches or more: {branches} of {}", qs.len());
}

#[test]
fn abb_irb4600_as_published_loads_and_its_ik_round_trips() {
    let c = chain_of(&urdf(&owned(&IRB4600), IRB4600_TOOL0));
    let opw = Opw::from_chain(&c).unwrap();
    let p = opw.p;
    for (got, want) in [
        (p.a1, 0.175),
        (p.a2.abs(), 0.175),
        (p.b, 0.0),
        (p.c1, 0.495),
        (p.c2, 0.9),
        (p.c3, 0.96),
        (p.c4, 0.135),
    ] {
        assert!((got - want).abs() < 1e-9, "{p:?}");
    }
    assert!(matches!(Ik::for_chain(&c).0, Ik::Opw(_)), "an OPW arm gets the closed form");
    assert_ik_round_trips("IRB 4600", &c, &opw);
}
