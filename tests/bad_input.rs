//! Bad input: every broken cell ends with a clear message naming the file, the field or line
//! and what is wrong, exit code 2, and nothing started. Each test breaks one thing in a copy of
//! the default cell and runs the real binary.

mod common;

use common::{BIN, CellCopy};
use std::process::Command;

#[test]
fn the_default_cell_is_accepted() {
    let c = CellCopy::new();
    let (code, stdout, stderr) = c.run("check");
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("r1 reaches") && stdout.contains("r2 reaches"), "{stdout}");
    // The embedded cell and the copy on disk are the same files: the same hash.
    let embedded = Command::new(BIN).arg("check").output().unwrap();
    let hash = |s: &str| s.lines().find(|l| l.starts_with("hash ")).map(str::to_string);
    assert_eq!(hash(&String::from_utf8_lossy(&embedded.stdout)), hash(&stdout));
}

#[test]
fn missing_cell_file() {
    let c = CellCopy::new();
    std::fs::remove_file(c.path("cell.toml")).unwrap();
    c.rejects(&["cell.toml", "cannot read"]);
}

#[test]
fn missing_mesh_file() {
    let c = CellCopy::new();
    std::fs::remove_file(c.path("workpiece.stl")).unwrap();
    c.rejects(&["workpiece.stl", "cannot read"]);
}

#[test]
fn missing_urdf_names_every_robot_that_needs_it() {
    let c = CellCopy::new();
    std::fs::remove_file(c.path("irb2400.urdf")).unwrap();
    c.rejects(&[
        "2 problems with robots",
        "robots[0].urdf (robot 'r1')",
        "robots[1].urdf (robot 'r2')",
    ]);
}

#[test]
fn unreadable_joint_file() {
    // CI runs as root, which reads any file: a directory in the file's place is unreadable to all.
    let c = CellCopy::new();
    std::fs::remove_file(c.path("joints.csv")).unwrap();
    std::fs::create_dir(c.path("joints.csv")).unwrap();
    c.rejects(&["joints.csv", "cannot read"]);
}

#[test]
fn malformed_toml() {
    let c = CellCopy::new();
    c.edit("cell.toml", "d_safe = 0.15", "d_safe = = 0.15");
    c.rejects(&["cell.toml", "line 13"]);
}

#[test]
fn unknown_field() {
    let c = CellCopy::new();
    c.edit("cell.toml", "d_safe = 0.15", "d_safe = 0.15\nd_saef = 0.2");
    c.rejects(&["cell.toml", "line 14", "unknown field `d_saef`"]);
}

#[test]
fn missing_field() {
    let c = CellCopy::new();
    c.edit("cell.toml", "standoff = 0.03             # m, approach point distance along the approach direction (ours)\n", "");
    c.rejects(&["cell.toml", "missing field `standoff`"]);
}

#[test]
fn nan_number() {
    let c = CellCopy::new();
    c.edit("cell.toml", "d_safe = 0.15", "d_safe = nan");
    c.rejects(&["cell.toml", "process.d_safe", "not a finite number"]);
}

/// An approach that points into the material (joint 5's flipped: down into the plate it sits
/// on) is named with the depth at which its line enters the part.
#[test]
fn approach_into_the_material() {
    let c = CellCopy::new();
    c.edit(
        "joints.csv",
        "5,0.00,-180.00,700.00,0.0000000,0.0000000,1.0000000,floor",
        "5,0.00,-180.00,700.00,0.0000000,0.0000000,-1.0000000,floor",
    );
    c.rejects(&[
        "joints.csv",
        "joint '5': its approach (0.000, 0.000, -1.000) runs through the part's material",
        "toward the gun",
    ]);
}

/// Every bad robot in one pass: r1's base is not a number and r2's tool does not exist; both
/// are named in one run.
#[test]
fn two_bad_robots_are_both_named() {
    let c = CellCopy::new();
    c.edit("cell.toml", "base = { xyz = [0.0, 1.2, 0.0]", "base = { xyz = [0.0, inf, 0.0]");
    let t = c.read("cell.toml");
    let first = t.find("tool = \"gtaw\"\nhome_deg").unwrap();
    let edited = format!("{}tool = \"nope\"{}", &t[..first], &t[first + "tool = \"gtaw\"".len()..]);
    c.write("cell.toml", &edited);
    c.rejects(&["2 problems with robots", "robots[1].base.xyz[1]", "robots[0].tool", "'nope'"]);
}

#[test]
fn infinite_number() {
    let c = CellCopy::new();
    c.edit("cell.toml", "base = { xyz = [0.0, 1.2, 0.0]", "base = { xyz = [0.0, inf, 0.0]");
    c.rejects(&["cell.toml", "robots[1].base.xyz[1]", "not a finite number"]);
}

#[test]
fn nan_in_joint_file() {
    let c = CellCopy::new();
    let t = c.read("joints.csv");
    let line5 = t.lines().nth(4).unwrap().to_string();
    let broken: Vec<&str> = line5.split(',').collect();
    let new = format!("{},{},NaN,{}", broken[0], broken[1], broken[3..].join(","));
    c.edit("joints.csv", &line5, &new);
    c.rejects(&["joints.csv", "line 5, y", "not a finite number"]);
}

#[test]
fn negative_speed() {
    let c = CellCopy::new();
    c.edit("cell.toml", "travel_speed = 2.0", "travel_speed = -2.0");
    c.rejects(&["cell.toml", "process.travel_speed", "must be > 0"]);
    // A robot that cannot accelerate never moves: refused, as is a cell that does not say.
    let c = CellCopy::new();
    c.edit("cell.toml", "acceleration = 40.0", "acceleration = 0.0");
    c.rejects(&["cell.toml", "process.acceleration", "must be > 0"]);
    let c = CellCopy::new();
    c.edit("cell.toml", "acceleration = 40.0", "");
    c.rejects(&["cell.toml", "missing field `acceleration`"]);
}

#[test]
fn negative_size() {
    let c = CellCopy::new();
    c.edit("cell.toml", "radius = 0.025", "radius = -0.025");
    c.rejects(&["cell.toml", "tools[gtaw].capsules[1].radius", "must be > 0"]);
    let c = CellCopy::new();
    c.edit("cell.toml", "grid_cell = 0.005", "grid_cell = -0.005");
    c.rejects(&["cell.toml", "process.grid_cell", "must be > 0"]);
}

#[test]
fn urdf_without_a_chain_to_the_flange() {
    let c = CellCopy::new();
    let t = c.read("irb2400.urdf");
    let start = t.find("  <joint name=\"joint_6-tool0\"").unwrap();
    let end = t[start..].find("</joint>").unwrap() + start + "</joint>\n".len();
    c.write("irb2400.urdf", &format!("{}{}", &t[..start], &t[end..]));
    c.rejects(&["irb2400.urdf", "no chain of joints", "tool0"]);
}

/// A wrist whose last axis is offset from the others' crossing point: the closed-form IK does
/// not hold, so the robot gets the numerical IK (never the closed form on kinematics it does
/// not fit), and `check` says so, naming where the OPW structure breaks.
#[test]
fn urdf_that_is_not_an_ortho_parallel_wrist_arm_gets_the_numerical_ik() {
    let c = CellCopy::new();
    let t = c.read("irb2400.urdf");
    let j6 = t.find("<joint name=\"joint_6\" type=\"revolute\">").unwrap();
    let origin = "<origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>";
    let at = t[j6..].find(origin).unwrap() + j6;
    let edited = format!(
        "{}<origin xyz=\"0 0.02 0.01\" rpy=\"0 0 0\"/>{}",
        &t[..at],
        &t[at + origin.len()..]
    );
    c.write("irb2400.urdf", &edited);
    let (code, stdout, stderr) = c.run("check");
    assert_eq!(code, 0, "check: {stderr}");
    assert_eq!(stdout.matches("IK: numerical").count(), 2, "{stdout}");
    assert!(
        stdout.contains("not OPW: joint 'joint_6' does not pass through the wrist centre"),
        "{stdout}"
    );
    assert!(!stdout.contains("closed-form OPW"), "{stdout}");
}

#[test]
fn urdf_that_is_not_xml() {
    let c = CellCopy::new();
    c.write("irb2400.urdf", "<robot name=\"x\"><link name=");
    c.rejects(&["irb2400.urdf", "not a valid URDF"]);
}

#[test]
fn mesh_with_no_triangles() {
    let c = CellCopy::new();
    c.write("workpiece.stl", "solid empty\nendsolid empty\n");
    c.rejects(&["workpiece.stl", "no triangles"]);
}

#[test]
fn mesh_with_only_degenerate_triangles() {
    let c = CellCopy::new();
    let facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 700\nvertex 10 0 700\nvertex 20 0 700\nendloop\nendfacet\n";
    c.write("workpiece.stl", &format!("solid flat\n{facet}{facet}endsolid flat\n"));
    c.rejects(&["workpiece.stl", "all 2 triangles are degenerate"]);
}

#[test]
fn duplicate_joint_ids() {
    let c = CellCopy::new();
    let t = c.read("joints.csv");
    let line = t.lines().find(|l| l.starts_with("2,")).unwrap().to_string();
    c.edit("joints.csv", &line, &line.replacen("2,", "1,", 1));
    c.rejects(&["joints.csv", "joint '1'", "duplicate joint id"]);
}

#[test]
fn joint_that_no_robot_reaches() {
    let c = CellCopy::new();
    let mut t = c.read("joints.csv");
    t.push_str("far,3000.0,0.0,700.0,0.0,0.0,1.0,floor\n");
    c.write("joints.csv", &t);
    c.rejects(&["joints.csv", "joint 'far'", "no robot reaches", "r1: out of reach"]);
}

#[test]
fn overlapping_robot_bases() {
    let c = CellCopy::new();
    c.edit("cell.toml", "base = { xyz = [0.0, 1.2, 0.0]", "base = { xyz = [0.2, -1.1, 0.0]");
    c.rejects(&["cell.toml", "robots[0] and robots[1]", "overlap"]);
}

#[test]
fn approach_not_a_unit_vector() {
    let c = CellCopy::new();
    let t = c.read("joints.csv");
    let line = t.lines().find(|l| l.starts_with("1,")).unwrap().to_string();
    c.edit("joints.csv", &line, &line.replace("1.0000000,floor", "2.0000000,floor"));
    c.rejects(&["joints.csv", "line 4, approach", "not a unit vector"]);
}

#[test]
fn joint_file_without_unit() {
    let c = CellCopy::new();
    c.edit("joints.csv", "# weldcell weld joints — unit: mm\n", "");
    c.rejects(&["joints.csv", "no unit stated"]);
}

#[test]
fn wrong_cell_format_version() {
    let c = CellCopy::new();
    c.edit("cell.toml", "format = 1", "format = 7");
    c.rejects(&["cell.toml", "format", "reads cell format 1"]);
}

#[test]
fn unknown_field_in_the_zenoh_table() {
    let c = CellCopy::new();
    let t = c.read("cell.toml");
    c.write("cell.toml", &format!("{t}\n[zenoh]\ntls = \"pki\"\ncerts = \"x\"\n"));
    c.rejects(&["cell.toml", "unknown field `certs`"]);
    c.write("cell.toml", &format!("{t}\n[zenoh]\ntls = \"\"\n"));
    c.rejects(&["cell.toml", "zenoh.tls", "empty"]);
}

#[test]
fn nan_in_a_urdf_joint_origin() {
    let c = CellCopy::new();
    c.edit(
        "irb2400.urdf",
        r#"<origin xyz="0.1 0 0.615" rpy="0 0 0"/>"#,
        r#"<origin xyz="0.1 0 0.615" rpy="0 NaN 0"/>"#,
    );
    c.rejects(&["irb2400.urdf", "joint 'joint_2'", "non-finite origin"]);
}

#[test]
fn infinite_vertex_in_an_obj_mesh() {
    let c = CellCopy::new();
    c.write("part.obj", "v 0 0 0.7\nv 1 0 0.7\nv 0 1 0.7\nv 0 inf 0.7\nf 1 2 3\nf 1 2 4\n");
    c.edit("cell.toml", "mesh = \"workpiece.stl\"", "mesh = \"part.obj\"");
    c.rejects(&["part.obj", "vertex 4", "non-finite coordinate"]);
}

/// A 12-triangle box under the joints, as ASCII STL and as OBJ: both formats load.
#[test]
fn ascii_stl_and_obj_meshes_load() {
    // A slab 1 mm under the floor joints (within the joints' 2 mm surface tolerance).
    let (x0, x1, y0, y1, z0, z1) = (-500.0, 500.0, -380.0, 380.0, 690.0, 699.0);
    let v = [
        [x0, y0, z0],
        [x1, y0, z0],
        [x1, y1, z0],
        [x0, y1, z0],
        [x0, y0, z1],
        [x1, y0, z1],
        [x1, y1, z1],
        [x0, y1, z1],
    ];
    let f: [[usize; 3]; 12] = [
        [0, 2, 1],
        [0, 3, 2],
        [4, 5, 6],
        [4, 6, 7],
        [0, 1, 5],
        [0, 5, 4],
        [1, 2, 6],
        [1, 6, 5],
        [2, 3, 7],
        [2, 7, 6],
        [3, 0, 4],
        [3, 4, 7],
    ];
    let mut stl = String::from("solid box\n");
    for t in &f {
        stl.push_str("facet normal 0 0 0\nouter loop\n");
        for &i in t {
            stl.push_str(&format!("vertex {} {} {}\n", v[i][0], v[i][1], v[i][2]));
        }
        stl.push_str("endloop\nendfacet\n");
    }
    stl.push_str("endsolid box\n");
    let mut obj = String::new();
    for p in &v {
        obj.push_str(&format!("v {} {} {}\n", p[0], p[1], p[2]));
    }
    for t in &f {
        obj.push_str(&format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1));
    }
    for (name, text) in [("box.stl", stl), ("box.obj", obj)] {
        let c = CellCopy::new();
        c.write(name, &text);
        c.edit("cell.toml", "mesh = \"workpiece.stl\"", &format!("mesh = \"{name}\""));
        // Only the floor's joints lie on the slab.
        let joints: String = c
            .read("joints.csv")
            .lines()
            .filter(|l| l.starts_with('#') || l.starts_with("id,") || l.ends_with(",floor"))
            .map(|l| format!("{l}\n"))
            .collect();
        c.write("joints.csv", &joints);
        let (code, stdout, stderr) = c.run("check");
        assert_eq!(code, 0, "{name}: {stderr}");
        assert!(stdout.contains("workpiece: 12 triangles"), "{name}: {stdout}");
    }
}

/// The joint list may also be TOML.
#[test]
fn toml_joint_list_loads() {
    let c = CellCopy::new();
    c.write(
        "joints.toml",
        "unit = \"mm\"\n[[joint]]\nid = 1\nposition = [0.0, -180.0, 700.0]\napproach = [0.0, 0.0, 1.0]\ngroup = \"floor\"\n[[joint]]\nid = \"b\"\nposition = [0.0, 180.0, 700.0]\napproach = [0.0, 0.0, 1.0]\n",
    );
    c.edit("cell.toml", "file = \"joints.csv\"", "file = \"joints.toml\"");
    let (code, stdout, stderr) = c.run("check");
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("reach (2 weld joints"), "{stdout}");
}
