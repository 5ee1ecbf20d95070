//! A cell made from a vendor's URDF as published: the KUKA KR 16-2 of ROS-Industrial's
//! `kuka_experimental` (its joint origins, axes — A1, A4 and A6 along −z and −x — limits and
//! `tool0`, made here) with its collision geometry as STL meshes under
//! `kuka_kr16_support/meshes/…`, named `package://kuka_kr16_support/…` as ROS packages do, on
//! the default cell's workpiece and joints. `check` loads it (closed-form OPW from the URDF,
//! a capsule fitted to each mesh, its overshoot printed); `plan` plans it and `run` runs it
//! with 0 violations and every weld done. The same for Universal Robots' UR10 as its
//! description expands (an offset wrist, so the numerical IK), on the default workpiece's
//! floor joints.

// The published URDFs' own decimals (6.2832, 1.570796325), not approximations of ours.
#![allow(clippy::approx_constant)]

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

/// (joint, origin xyz, axis, lower, upper, velocity) of the KR 16-2, then its link boxes.
type UrdfJoint = (&'static str, [f64; 3], [f64; 3], f64, f64, f64);

const JOINTS: [UrdfJoint; 6] = [
    ("joint_a1", [0.0, 0.0, 0.675], [0.0, 0.0, -1.0], -3.22885911619, 3.22885911619, 2.72271363311),
    ("joint_a2", [0.26, 0.0, 0.0], [0.0, 1.0, 0.0], -2.70526034059, 0.610865238198, 2.72271363311),
    ("joint_a3", [0.68, 0.0, 0.0], [0.0, 1.0, 0.0], -2.26892802759, 2.68780704807, 2.72271363311),
    (
        "joint_a4",
        [0.67, 0.0, -0.035],
        [-1.0, 0.0, 0.0],
        -6.10865238198,
        6.10865238198,
        5.75958653158,
    ),
    ("joint_a5", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], -2.26892802759, 2.26892802759, 5.75958653158),
    ("joint_a6", [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0], -6.10865238198, 6.10865238198, 10.7337748998),
];

/// Each link's collision box (lo, hi) in its own frame (m): base, A1 column, rocker, arm,
/// forearm, wrist, flange.
const BOXES: [(&str, [f64; 3], [f64; 3]); 7] = [
    ("base_link", [-0.18, -0.18, 0.0], [0.18, 0.18, 0.35]),
    ("link_1", [-0.08, -0.1, -0.25], [0.3, 0.1, 0.08]),
    ("link_2", [-0.07, -0.07, -0.07], [0.74, 0.07, 0.07]),
    ("link_3", [-0.07, -0.06, -0.09], [0.42, 0.06, 0.05]),
    ("link_4", [-0.25, -0.045, -0.045], [0.04, 0.045, 0.045]),
    ("link_5", [-0.04, -0.035, -0.035], [0.09, 0.035, 0.035]),
    ("link_6", [0.1, -0.03, -0.03], [0.158, 0.03, 0.03]),
];

fn stl_box(lo: [f64; 3], hi: [f64; 3]) -> String {
    let c = |i: usize| [0, 1, 2].map(|k| if i >> k & 1 == 1 { hi[k] } else { lo[k] });
    let quads =
        [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
    let mut s = String::from("solid box\n");
    for q in quads {
        for t in [[q[0], q[1], q[2]], [q[0], q[2], q[3]]] {
            s.push_str(" facet normal 0 0 0\n  outer loop\n");
            for v in t {
                let p = c(v);
                writeln!(s, "   vertex {} {} {}", p[0], p[1], p[2]).unwrap();
            }
            s.push_str("  endloop\n endfacet\n");
        }
    }
    s.push_str("endsolid box\n");
    s
}

fn kr16_urdf() -> String {
    let mut s = String::from("<?xml version=\"1.0\" ?>\n<robot name=\"kuka_kr16_2\">\n");
    for (l, _, _) in BOXES {
        writeln!(s, "<link name=\"{l}\"><collision><origin rpy=\"0 0 0\" xyz=\"0 0 0\"/><geometry><mesh filename=\"package://kuka_kr16_support/meshes/kr16_2/collision/{l}.stl\"/></geometry></collision></link>").unwrap();
    }
    s.push_str("<link name=\"tool0\"/>\n<link name=\"base\"/>\n");
    for (i, (name, xyz, axis, lo, hi, v)) in JOINTS.iter().enumerate() {
        writeln!(s, "<joint name=\"{name}\" type=\"revolute\"><origin rpy=\"0 0 0\" xyz=\"{} {} {}\"/><parent link=\"{}\"/><child link=\"{}\"/><axis xyz=\"{} {} {}\"/><limit effort=\"0\" lower=\"{lo}\" upper=\"{hi}\" velocity=\"{v}\"/></joint>",
            xyz[0], xyz[1], xyz[2], BOXES[i].0, BOXES[i + 1].0, axis[0], axis[1], axis[2]).unwrap();
    }
    s.push_str("<joint name=\"joint_a6-tool0\" type=\"fixed\"><parent link=\"link_6\"/><child link=\"tool0\"/><origin rpy=\"0 1.57079632679 0\" xyz=\"0.158 0 0\"/></joint>\n");
    s.push_str("<joint name=\"base_link-base\" type=\"fixed\"><origin rpy=\"0 0 0\" xyz=\"0 0 0\"/><parent link=\"base_link\"/><child link=\"base\"/></joint>\n</robot>\n");
    s
}

/// The default cell with both robots a KR 16-2, its URDF in a ROS package layout.
fn kr16_cell(dir: &Path) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    for f in ["workpiece.stl", "joints.csv"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let pkg = dir.join("kuka_kr16_support");
    std::fs::create_dir_all(pkg.join("urdf")).unwrap();
    std::fs::create_dir_all(pkg.join("meshes/kr16_2/collision")).unwrap();
    std::fs::write(pkg.join("urdf/kr16_2.urdf"), kr16_urdf()).unwrap();
    for (l, lo, hi) in BOXES {
        std::fs::write(pkg.join(format!("meshes/kr16_2/collision/{l}.stl")), stl_box(lo, hi))
            .unwrap();
    }
    // KUKA's A2 zero is the arm stretched out forward and A3's the forearm in line with it:
    // a home above the part with the gun pointing down, in that convention.
    let toml = std::fs::read_to_string(src.join("cell.toml"))
        .unwrap()
        .replace("urdf = \"irb2400.urdf\"", "urdf = \"kuka_kr16_support/urdf/kr16_2.urdf\"")
        .replace(
            "home_deg = [0.0, -20.0, 10.0, 0.0, 80.0, 0.0]",
            "home_deg = [0.0, -100.0, 80.0, 0.0, 90.0, 0.0]",
        );
    assert!(toml.contains("kr16_2.urdf") && toml.contains("-100.0"));
    std::fs::write(dir.join("cell.toml"), toml).unwrap();
}

fn ok(o: &Output) -> String {
    assert_eq!(
        o.status.code(),
        Some(0),
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).to_string()
}

#[test]
fn a_cell_of_stock_kuka_kr16_urdfs_checks_plans_and_runs() {
    let dir = tempfile::tempdir().unwrap();
    kr16_cell(dir.path());
    let check = ok(&Command::new(BIN).arg("check").arg(dir.path()).output().unwrap());
    assert!(check.contains("IK: closed-form OPW (a1 0.2600"), "{check}");
    assert_eq!(
        check.matches("capsule fitted to its collision mesh").count(),
        14,
        "7 links × 2 robots: {check}"
    );
    assert!(check.contains("worst overshoot"), "{check}");
    plan_export_run(dir.path(), "k", &["r1_weld.src", "r1_weld.dat", "r2_weld.src", "r2_weld.dat"]);
}

/// `plan` of the cell in `dir`, `export program` (the vendor's format, from the URDF's robot
/// name: the `programs` files), and `run` of the plan under its own prefix (`tag`: the tests
/// of this file run at once): 0 violations, every weld done.
fn plan_export_run(dir: &Path, tag: &str, programs: &[&str]) {
    let plan = dir.join("plan.json");
    ok(&Command::new(BIN)
        .arg("plan")
        .arg(dir)
        .arg("--out")
        .arg(&plan)
        .arg("--cache")
        .arg(dir.join("cache"))
        .output()
        .unwrap());
    // The vendor from the URDF's robot name picks the format; the plan names its own cell.
    let progs = dir.join("programs");
    let o = ok(&Command::new(BIN)
        .args(["export", "program"])
        .arg(&plan)
        .arg("--out")
        .arg(&progs)
        .output()
        .unwrap());
    for f in programs {
        assert!(progs.join(f).is_file() && o.contains(f), "{f}: {o}");
    }
    let run_dir = dir.join("run");
    ok(&Command::new(BIN)
        .arg("run")
        .arg(dir)
        .arg("--plan")
        .arg(&plan)
        .args([
            "--time-scale",
            "4",
            "--prefix",
            &format!("wc{tag}{}_", std::process::id()),
            "--dir",
        ])
        .arg(&run_dir)
        .output()
        .unwrap());
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run_dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["violations"], 0, "{s}");
    let joints = std::fs::read_to_string(dir.join("joints.csv")).unwrap();
    let n = joints
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#') && !l.starts_with("id"))
        .count();
    let welds: u64 = s["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert_eq!(welds as usize, n, "every weld done: {s}");
}

/// UR10 joints as `universal_robot`'s `ur10.urdf.xacro` expands: (name, origin xyz, origin
/// rpy, axis, lower, upper, velocity).
type UrJoint = (&'static str, [f64; 3], [f64; 3], [f64; 3], f64, f64, f64);
const UR10: [UrJoint; 6] = [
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
/// A link's collision cylinder: link, origin xyz, rpy, radius, length (m).
type Cylinder = (&'static str, [f64; 3], [f64; 3], f64, f64);
/// Each UR10 link's collision cylinder.
const UR10_CYLINDERS: [Cylinder; 7] = [
    ("base_link", [0.0, 0.0, 0.04], [0.0; 3], 0.075, 0.08),
    ("shoulder_link", [0.0; 3], [0.0; 3], 0.075, 0.15),
    ("upper_arm_link", [0.0, 0.0, 0.306], [0.0; 3], 0.07, 0.5),
    ("forearm_link", [0.0, 0.0, 0.286], [0.0; 3], 0.055, 0.46),
    ("wrist_1_link", [0.0, 0.06, 0.0], [1.570796325, 0.0, 0.0], 0.045, 0.08),
    ("wrist_2_link", [0.0, 0.0, 0.06], [0.0; 3], 0.045, 0.08),
    ("wrist_3_link", [0.0, 0.06, 0.0], [1.570796325, 0.0, 0.0], 0.04, 0.03),
];

fn ur10_urdf() -> String {
    let v = |a: &[f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
    let mut s = String::from("<?xml version=\"1.0\" ?>\n<robot name=\"ur10\">\n");
    for (l, xyz, rpy, r, len) in UR10_CYLINDERS {
        writeln!(s, "<link name=\"{l}\"><collision><origin xyz=\"{}\" rpy=\"{}\"/><geometry><cylinder radius=\"{r}\" length=\"{len}\"/></geometry></collision></link>", v(&xyz), v(&rpy)).unwrap();
    }
    s.push_str("<link name=\"tool0\"/>\n");
    for (i, (name, xyz, rpy, axis, lo, hi, vel)) in UR10.iter().enumerate() {
        writeln!(s, "<joint name=\"{name}\" type=\"revolute\"><origin xyz=\"{}\" rpy=\"{}\"/><parent link=\"{}\"/><child link=\"{}\"/><axis xyz=\"{}\"/><limit effort=\"0\" lower=\"{lo}\" upper=\"{hi}\" velocity=\"{vel}\"/></joint>",
            v(xyz), v(rpy), UR10_CYLINDERS[i].0, UR10_CYLINDERS[i + 1].0, v(axis)).unwrap();
    }
    s.push_str("<joint name=\"wrist_3_link-tool0_fixed_joint\" type=\"fixed\"><origin xyz=\"0 0.0922 0\" rpy=\"-1.570796325 0 0\"/><parent link=\"wrist_3_link\"/><child link=\"tool0\"/></joint>\n</robot>\n");
    s
}

/// The default cell's workpiece and its floor joints (the top plate's), welded by two UR10s on
/// pedestals 0.7 m high, 0.7 m either side of the part (a UR10 reaches 1.3 m).
#[test]
fn a_cell_of_ur10_arms_gets_the_numerical_ik_checks_plans_and_runs() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    std::fs::copy(src.join("workpiece.stl"), dir.path().join("workpiece.stl")).unwrap();
    let joints = std::fs::read_to_string(src.join("joints.csv")).unwrap();
    let floor: String = joints
        .lines()
        .filter(|l| l.starts_with('#') || l.starts_with("id") || l.ends_with(",floor"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(floor.lines().filter(|l| l.ends_with(",floor")).count() >= 10, "{floor}");
    std::fs::write(dir.path().join("joints.csv"), floor).unwrap();
    std::fs::write(dir.path().join("ur10.urdf"), ur10_urdf()).unwrap();
    // UR's zero is the arm stretched out level: a home folded back over the base, the gun
    // pointing down.
    let toml = std::fs::read_to_string(src.join("cell.toml"))
        .unwrap()
        .replace("urdf = \"irb2400.urdf\"", "urdf = \"ur10.urdf\"")
        .replace("xyz = [0.0, -1.2, 0.0]", "xyz = [0.0, -0.7, 0.7]")
        .replace("xyz = [0.0, 1.2, 0.0]", "xyz = [0.0, 0.7, 0.7]")
        .replace(
            "home_deg = [0.0, -20.0, 10.0, 0.0, 80.0, 0.0]",
            "home_deg = [0.0, -150.0, 120.0, -60.0, -90.0, 0.0]",
        );
    assert!(toml.contains("ur10.urdf") && toml.contains("-0.7, 0.7") && toml.contains("-150.0"));
    std::fs::write(dir.path().join("cell.toml"), toml).unwrap();
    let check = ok(&Command::new(BIN).arg("check").arg(dir.path()).output().unwrap());
    assert_eq!(check.matches("IK: numerical").count(), 2, "{check}");
    assert!(check.contains("not OPW: joint 'wrist_2_joint'"), "{check}");
    plan_export_run(dir.path(), "u", &["r1.script", "r2.script"]);
}
