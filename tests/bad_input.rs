//! Bad input: every broken cell ends with a clear message naming the file, the field or line
//! and what is wrong, exit code 2, and nothing started. Each test breaks one thing in a copy of
//! the default cell and runs the real binary.

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

fn default_cell_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default")
}

/// A private copy of the default cell.
struct CellCopy {
    dir: tempfile::TempDir,
}

impl CellCopy {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
            std::fs::copy(default_cell_dir().join(f), dir.path().join(f)).unwrap();
        }
        CellCopy { dir }
    }
    fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }
    fn read(&self, f: &str) -> String {
        std::fs::read_to_string(self.path(f)).unwrap()
    }
    fn write(&self, f: &str, text: &str) {
        std::fs::write(self.path(f), text).unwrap();
    }
    /// Replaces exactly one occurrence of `from` in file `f`.
    fn edit(&self, f: &str, from: &str, to: &str) {
        let t = self.read(f);
        assert_eq!(t.matches(from).count(), 1, "'{from}' must occur once in {f}");
        self.write(f, &t.replacen(from, to, 1));
    }
    /// Runs `weldcell <cmd> <dir>` and returns (exit code, stdout, stderr).
    fn run(&self, cmd: &str) -> (i32, String, String) {
        let out = Command::new(BIN).arg(cmd).arg(self.dir.path()).output().unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into(),
            String::from_utf8_lossy(&out.stderr).into(),
        )
    }
    /// Asserts `check` and `run` both fail with exit 2 and a message holding every `needle`.
    fn rejects(&self, needles: &[&str]) {
        for cmd in ["check", "run"] {
            let (code, stdout, stderr) = self.run(cmd);
            assert_eq!(code, 2, "{cmd}: exit code {code}, stderr: {stderr}");
            assert!(
                stdout.is_empty(),
                "{cmd}: nothing may be printed on stdout (no summary, nothing started): {stdout}"
            );
            for n in needles {
                assert!(stderr.contains(n), "{cmd}: stderr lacks '{n}': {stderr}");
            }
        }
    }
}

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
/// not hold, and loading says so rather than planning with wrong kinematics.
#[test]
fn urdf_that_is_not_an_ortho_parallel_wrist_arm() {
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
    c.rejects(&[
        "irb2400.urdf",
        "joint_6",
        "does not pass through the wrist centre",
        "ortho-parallel-wrist",
    ]);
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

/// A copy of the default cell with only joint 1, and the joint list's kept lines (comments,
/// header, joint 1) — quick to plan.
fn one_joint_cell() -> (CellCopy, Vec<String>) {
    let c = CellCopy::new();
    let keep: Vec<String> = c
        .read("joints.csv")
        .lines()
        .filter(|l| l.starts_with('#') || l.starts_with("id,") || l.starts_with("1,"))
        .map(str::to_string)
        .collect();
    c.write("joints.csv", &(keep.join("\n") + "\n"));
    (c, keep)
}

/// `weldcell plan` on a one-joint cell plans it (one robot idle); the plan file is written
/// whole, and bad cells leave no plan file behind.
#[test]
fn plan_one_joint_cell_and_refuse_bad_ones() {
    let (c, keep) = one_joint_cell();
    let out = c.path("plan.json");
    let cache = c.path("cache");
    let run = |dir: &Path| {
        Command::new(BIN)
            .args(["plan", "--out"])
            .arg(&out)
            .arg("--cache")
            .arg(&cache)
            .arg(dir)
            .output()
            .unwrap()
    };
    let o = run(c.dir.path());
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let plan = std::fs::read_to_string(&out).unwrap();
    assert!(plan.contains("\"joint\": \"1\""), "{plan}");
    std::fs::remove_file(&out).unwrap();
    // An empty joint list: exit 2, no plan written.
    c.write("joints.csv", &(keep[..keep.len() - 1].join("\n") + "\n"));
    let o = run(c.dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("the joint list is empty"));
    assert!(!out.exists());
}

/// A plan timed by the paper's plain L / v (joint-speed limits ignored) is written by
/// `plan --time-model paper` for study and export, but coordinator and agent refuse it:
/// exit 2, the file and the reason named, no event log begun.
#[test]
fn a_paper_timed_plan_is_planned_but_no_robot_runs_it() {
    let (c, _) = one_joint_cell();
    let plan = c.path("paper.json");
    let o = Command::new(BIN)
        .args(["plan", "--time-model", "paper", "--out"])
        .arg(&plan)
        .arg("--cache")
        .arg(c.path("cache"))
        .arg(c.dir.path())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&plan).unwrap();
    assert!(text.contains("\"time_model\": \"paper\""), "{text}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("robots will not run it"));
    let log = c.path("events.jsonl");
    let prefix = format!("wcpaper{}_", std::process::id());
    for role in [&["agent", "--robot", "r1"][..], &["coordinator", "--log"][..]] {
        let mut cmd = Command::new(BIN);
        cmd.args(role);
        if role[0] == "coordinator" {
            cmd.arg(&log);
        }
        let out =
            cmd.arg("--plan").arg(&plan).args(["--prefix", &prefix]).arg(c.dir.path()).output();
        let out = out.unwrap();
        assert_eq!(out.status.code(), Some(2), "{role:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("paper.json") && e.contains("not for running"), "{e}");
    }
    assert!(!log.exists(), "the refused coordinator began an event log");
}

/// An agent with neither a plan file nor a coordinator to get one from does not start.
#[test]
fn an_agent_without_a_plan_or_a_coordinator_to_ask_is_refused() {
    let out = Command::new(BIN).args(["agent", "--robot", "r1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--plan FILE is needed"), "{stderr}");
}

/// `weldcell certs` never overwrites: an existing directory is refused and left as it was.
#[test]
fn certs_refuses_an_existing_directory_and_leaves_it_alone() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ca.pem"), "mine").unwrap();
    let out = Command::new(BIN).arg("certs").arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already exists"));
    assert_eq!(std::fs::read_to_string(dir.path().join("ca.pem")).unwrap(), "mine");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// A corrupted arm state: the agent refuses to start (naming the file), the robot does not
/// move, and the file is left as it was.
#[test]
fn a_corrupted_arm_state_is_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    let st = Command::new(BIN)
        .args(["plan", "--out"])
        .arg(&plan)
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let state = dir.path().join("r1.state");
    for bad in [
        "weldcell-arm-state-v1 3 0.1 0.2 1 nan 0 0 0 0 0\n",
        "weldcell-arm-state-v1 99999 0 0 0 0 0 0 0 0 0\n",
        "weldcell-arm-state-v1 0 0 0 0 3 3 3 3 3 3\n",
        "garbage\n",
    ] {
        std::fs::write(&state, bad).unwrap();
        let out = Command::new(BIN)
            .args(["agent", "--robot", "r1", "--prefix", &format!("wcbad{}_", std::process::id())])
            .arg("--plan")
            .arg(&plan)
            .arg("--state")
            .arg(&state)
            .arg("--trace")
            .arg(dir.path().join("trace.csv"))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad}: the agent started");
        assert!(stderr.contains("r1.state"), "{bad}: {stderr}");
        assert_eq!(std::fs::read_to_string(&state).unwrap(), bad, "the state file was changed");
        assert!(
            !dir.path().join("trace.csv").exists()
                || std::fs::read_to_string(dir.path().join("trace.csv")).unwrap().is_empty(),
            "{bad}: the agent ticked"
        );
        // Refused before any transport resource was made: nothing of its prefix in /dev/shm.
        let prefix = format!("wcbad{}_", std::process::id());
        let left: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        assert!(left.is_empty(), "{bad}: left in /dev/shm: {left:?}");
    }
}

/// `--busy-poll` with `--realtime` would spin at real-time priority: refused by the argument
/// parser before anything starts (exit 2, both flags named, no run directory, no event log),
/// for `run` and for the coordinator alone.
#[test]
fn busy_poll_with_realtime_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let log = dir.path().join("events.jsonl");
    let (run_s, log_s) = (run_dir.to_str().unwrap(), log.to_str().unwrap());
    for args in [
        vec!["run", "--busy-poll", "--realtime", "--dir", run_s],
        vec!["coordinator", "--busy-poll", "--realtime", "--plan", "none.json", "--log", log_s],
    ] {
        let out = Command::new(BIN).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("--busy-poll") && stderr.contains("--realtime"), "{stderr}");
        assert!(out.stdout.is_empty(), "{args:?}");
        assert!(!run_dir.exists(), "{args:?}: a run directory was made");
        assert!(!log.exists(), "{args:?}: an event log was made");
    }
}

#[test]
fn a_millimetre_mesh_declared_in_metres_names_the_unit() {
    // Once an allocation of 187 TB for the distance field; now a message naming the unit.
    let c = CellCopy::new();
    c.edit("cell.toml", "unit = \"mm\"", "unit = \"m\"");
    c.rejects(&["workpiece.stl", "across", "workpiece.unit = \"mm\""]);
}

#[test]
fn a_mesh_a_thousand_times_too_small_names_the_unit() {
    // A mesh in metres declared in millimetres: 1.3 mm across.
    let c = CellCopy::new();
    let stl = std::fs::read(c.path("workpiece.stl")).unwrap();
    // Binary STL: 80-byte header, u32 count, then 50 bytes per triangle (normal, 3 vertices).
    let mut out = stl.clone();
    let n = u32::from_le_bytes(stl[80..84].try_into().unwrap()) as usize;
    for t in 0..n {
        for v in 1..4 {
            for k in 0..3 {
                let at = 84 + t * 50 + v * 12 + k * 4;
                let x = f32::from_le_bytes(out[at..at + 4].try_into().unwrap()) / 1000.0;
                out[at..at + 4].copy_from_slice(&x.to_le_bytes());
            }
        }
    }
    std::fs::write(c.path("workpiece.stl"), out).unwrap();
    c.rejects(&["workpiece.stl", "across", "workpiece.unit = \"m\""]);
}

#[test]
fn every_joint_off_the_part_is_named_in_one_pass() {
    // Two joints floating above the floor plate (z = 700 mm) and one no robot reaches: all
    // three in one message, each by id, with its distance.
    let c = CellCopy::new();
    let mut t = c.read("joints.csv");
    t.push_str("float40,-335.0,-300.0,740.0,0.0,0.0,1.0,floor\n");
    t.push_str("float5,-335.0,-60.0,705.0,0.0,0.0,1.0,floor\n");
    t.push_str("far,3000.0,0.0,700.0,0.0,0.0,1.0,floor\n");
    c.write("joints.csv", &t);
    c.rejects(&[
        "joints.csv",
        "joint 'float40': 40.0 mm from the workpiece's surface",
        "joint 'float5': 5.0 mm from the workpiece's surface",
        "joint 'far'",
        "no robot reaches",
        "problems with weld joints",
    ]);
}

#[test]
fn a_joint_within_the_surface_tolerance_loads() {
    // 1 mm above the plate, under the default 2 mm tolerance: the cell loads.
    let c = CellCopy::new();
    let mut t = c.read("joints.csv");
    t.push_str("near,-250.0,-120.0,701.0,0.0,0.0,1.0,floor\n");
    c.write("joints.csv", &t);
    let (code, stdout, stderr) = c.run("check");
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("reach (32 weld joints"), "{stdout}");
}
