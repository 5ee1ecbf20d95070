//! The fault-test harness: a cell's processes started one by one (so a scenario can kill,
//! freeze or restart any of them), each agent writing its true trajectory to its own trace
//! file; the oracle that reads those traces; and the shared-memory audit.
//!
//! The oracle does not see what the coordinator saw: it reads the agents' traces (joint
//! angles on each agent's own tick, with Unix timestamps), computes link poses with its own
//! forward kinematics straight from the URDF (urdf-rs + nalgebra, not `model::kinematics`),
//! and distances with parry3d-f64 (not `model::clearance`). It takes only static data from
//! the cell: base poses and the capsules' link-frame geometry.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

pub const BIN: &str = env!("CARGO_BIN_EXE_weldcell");
/// Time scale of every scenario.
pub const SCALE: f64 = 3.0;
/// Lease (cell time, s) — `coordinator::core::Config::for_cell`.
pub const LEASE: f64 = 0.03;

/// Scenarios run one at a time: each measures its bounds on a machine not shared with
/// another cell of this suite (2 cores), and a timing far from the plan's is not made by the
/// suite itself.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static L: std::sync::Mutex<()> = std::sync::Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn cache() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fault-cost-cache")
}

pub fn cell() -> &'static weldcell_model::Cell {
    static C: std::sync::OnceLock<weldcell_model::Cell> = std::sync::OnceLock::new();
    C.get_or_init(|| weldcell_model::Cell::load_default().unwrap())
}

/// A cell's processes under one iceoryx2 prefix and one directory.
pub struct Cell {
    pub dir: tempfile::TempDir,
    pub prefix: String,
    pub coordinator: Option<Child>,
    pub agents: HashMap<String, Child>,
    pub plan: PathBuf,
}

impl Cell {
    /// Plans the default cell (its own process) into a fresh directory.
    pub fn plan(name: &str) -> Cell {
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("plan.json");
        let st = Command::new(BIN)
            .args(["plan", "--out"])
            .arg(&plan)
            .env("WELDCELL_CACHE", cache())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(st.success(), "planning failed");
        Cell {
            dir,
            prefix: format!("wcf{}{name}_", std::process::id()),
            coordinator: None,
            agents: HashMap::new(),
            plan,
        }
    }

    pub fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }

    pub fn start_coordinator(&mut self, extra: &[&str]) {
        let n = std::fs::read_dir(self.dir.path()).unwrap().count();
        let c = Command::new(BIN)
            .args(["coordinator", "--plan"])
            .arg(&self.plan)
            .arg("--log")
            .arg(self.path("events.jsonl"))
            .arg("--summary")
            .arg(self.path("summary.json"))
            .args(["--prefix", &self.prefix, "--time-scale", &SCALE.to_string()])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(self.path(&format!("coordinator.{n}.err"))).unwrap())
            .spawn()
            .unwrap();
        self.coordinator = Some(c);
    }

    pub fn start_agent(&mut self, robot: &str, extra: &[&str]) {
        let n = std::fs::read_dir(self.dir.path()).unwrap().count();
        let a = Command::new(BIN)
            .args(["agent", "--robot", robot, "--plan"])
            .arg(&self.plan)
            .args(if extra.contains(&"--prefix") { vec![] } else { vec!["--prefix", &self.prefix] })
            .args(["--time-scale", &SCALE.to_string(), "--trace"])
            .arg(self.path(&format!("trace-{robot}.csv")))
            .args(extra)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(self.path(&format!("agent-{robot}.{n}.err"))).unwrap())
            .spawn()
            .unwrap();
        self.agents.insert(robot.to_string(), a);
    }

    /// Starts the coordinator and both agents over iceoryx2.
    pub fn start(&mut self) {
        self.start_coordinator(&[]);
        self.start_agent("r1", &[]);
        self.start_agent("r2", &[]);
    }

    pub fn events(&self) -> Vec<serde_json::Value> {
        std::fs::read_to_string(self.path("events.jsonl"))
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }

    /// Waits (deadline 120 s) until `f` holds for the event log.
    pub fn wait_for(&self, what: &str, f: impl Fn(&[serde_json::Value]) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(120);
        while !f(&self.events()) {
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::yield_now();
        }
    }

    /// Every process ends; returns the exit codes (coordinator first). I4: nothing is left
    /// running, and the audit removes and counts what iceoryx2 left behind.
    pub fn finish(mut self) -> (Vec<Option<i32>>, Audit, tempfile::TempDir) {
        let mut codes = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(120);
        let mut kids: Vec<Child> = self.coordinator.take().into_iter().collect();
        let mut names: Vec<String> = self.agents.keys().cloned().collect();
        names.sort();
        for n in &names {
            kids.push(self.agents.remove(n).unwrap());
        }
        for k in &mut kids {
            loop {
                if let Some(st) = k.try_wait().unwrap() {
                    codes.push(st.code());
                    break;
                }
                if Instant::now() > deadline {
                    let _ = k.kill();
                    codes.push(k.wait().unwrap().code());
                    break;
                }
                std::thread::yield_now();
            }
        }
        let audit = audit(&self.prefix);
        (codes, audit, self.dir)
    }
}

/// What iceoryx2 left of a prefix (I4), removed.
#[derive(Debug, Default)]
pub struct Audit {
    /// Files in /dev/shm of the prefix besides the per-prefix management segment.
    pub shm: usize,
    /// Entries under /tmp/iceoryx2 naming the prefix.
    pub tmp: usize,
}

pub fn audit(prefix: &str) -> Audit {
    let mut a = Audit::default();
    for (dir, count) in [("/dev/shm", &mut a.shm), ("/tmp/iceoryx2", &mut a.tmp)] {
        let Ok(rd) = std::fs::read_dir(dir) else { continue };
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            if n.starts_with(prefix) {
                // iceoryx2 keeps one 16-byte management segment per prefix by design.
                if !n.ends_with("global_mgmt") {
                    *count += 1;
                }
                let _ =
                    std::fs::remove_file(e.path()).or_else(|_| std::fs::remove_dir_all(e.path()));
            }
        }
    }
    a
}

/// One tick of an agent's true trajectory.
#[derive(Clone, Copy, Debug)]
pub struct Tick {
    pub wall_ns: u64,
    pub t: f64,
    pub q: [f64; 6],
    pub state: u8,
    pub welds: u32,
}

pub fn trace(path: &Path) -> Vec<Tick> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.len() != 10 {
                return None; // a line torn by SIGKILL
            }
            let q: Vec<f64> = f[2..8].iter().map(|x| x.parse().unwrap()).collect();
            Some(Tick {
                wall_ns: f[0].parse().ok()?,
                t: f[1].parse().ok()?,
                q: q.try_into().unwrap(),
                state: f[8].parse().ok()?,
                welds: f[9].parse().ok()?,
            })
        })
        .collect()
}

/// One joint of the oracle's chain: its child link, origin, and axis with joint index if
/// actuated.
type FkJoint = (String, Isometry3<f64>, Option<(Unit<Vector3<f64>>, usize)>);

/// The oracle's own forward kinematics, from the URDF text.
pub struct Fk {
    /// Per chain joint from the base.
    joints: Vec<FkJoint>,
}

impl Fk {
    pub fn from_urdf(text: &str, base_link: &str, flange: &str) -> Fk {
        let robot = urdf_rs::read_from_string(text).unwrap();
        // Walk parent → child from the flange back to the base, then reverse.
        let mut chain = Vec::new();
        let mut link = flange.to_string();
        while link != base_link {
            let j =
                robot.joints.iter().find(|j| j.child.link == link).expect("a chain to the base");
            chain.push(j.clone());
            link = j.parent.link.clone();
        }
        chain.reverse();
        let mut k = 0;
        let joints = chain
            .iter()
            .map(|j| {
                let o = &j.origin;
                let iso = Isometry3::from_parts(
                    Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                );
                let axis = match j.joint_type {
                    urdf_rs::JointType::Fixed => None,
                    _ => {
                        let a = Unit::new_normalize(Vector3::new(
                            j.axis.xyz[0],
                            j.axis.xyz[1],
                            j.axis.xyz[2],
                        ));
                        k += 1;
                        Some((a, k - 1))
                    }
                };
                (j.child.link.clone(), iso, axis)
            })
            .collect();
        Fk { joints }
    }

    /// Every link's pose in the base frame, by link name.
    pub fn links(&self, base_link: &str, q: &[f64; 6]) -> HashMap<String, Isometry3<f64>> {
        let mut out = HashMap::new();
        let mut t = Isometry3::identity();
        out.insert(base_link.to_string(), t);
        for (child, origin, axis) in &self.joints {
            t *= origin;
            if let Some((a, i)) = axis {
                t *= UnitQuaternion::from_axis_angle(a, q[*i]);
            }
            out.insert(child.clone(), t);
        }
        out
    }
}

/// The oracle: robot capsules from the true trajectories, distance by parry3d-f64.
pub struct Oracle {
    fk: Vec<Fk>,
}

impl Oracle {
    pub fn new() -> Oracle {
        let text = include_str!("../../cells/default/irb2400.urdf");
        let c = cell();
        let fk = c
            .robots
            .iter()
            .map(|r| {
                let flange = r.chain.joints.last().unwrap().child.clone();
                Fk::from_urdf(text, &r.chain.base_link, &flange)
            })
            .collect();
        Oracle { fk }
    }

    fn capsules(&self, r: usize, q: &[f64; 6]) -> Vec<parry3d_f64::shape::Capsule> {
        use parry3d_f64::math::Vector;
        let robot = &cell().robots[r];
        let links = self.fk[r].links(&robot.chain.base_link, q);
        // Link index → link name: the chain's static structure (index 0 = base link).
        let name = |i: usize| {
            if i == 0 {
                robot.chain.base_link.clone()
            } else {
                robot.chain.joints[i - 1].child.clone()
            }
        };
        robot
            .capsules
            .iter()
            .map(|c| {
                let t = robot.base * links[&name(c.link)];
                let (a, b): (Point3<f64>, Point3<f64>) = (t * c.a, t * c.b);
                parry3d_f64::shape::Capsule::new(
                    Vector::new(a.x, a.y, a.z),
                    Vector::new(b.x, b.y, b.z),
                    c.radius,
                )
            })
            .collect()
    }

    /// Smallest robot–robot distance (m) with r1 at `qa`, r2 at `qb`; negative (the deepest
    /// penetration) where capsules overlap.
    pub fn distance(&self, qa: &[f64; 6], qb: &[f64; 6]) -> f64 {
        use parry3d_f64::math::Pose;
        let (a, b) = (self.capsules(0, qa), self.capsules(1, qb));
        let mut d = f64::INFINITY;
        for x in &a {
            for y in &b {
                let mut e = parry3d_f64::query::distance(&Pose::IDENTITY, x, &Pose::IDENTITY, y)
                    .unwrap()
                    .distance;
                if e <= 0.0 {
                    // Overlapping: the (negative) penetration depth, as the coordinator's
                    // clearance is signed.
                    e = parry3d_f64::query::contact(&Pose::IDENTITY, x, &Pose::IDENTITY, y, 0.0)
                        .unwrap()
                        .map_or(0.0, |c| c.dist.min(0.0));
                }
                d = d.min(e);
            }
        }
        d
    }

    /// The distance over time: at every tick of either trace, each robot at its latest true
    /// configuration (wall clock, ns). Both traces must have started.
    pub fn timeline(&self, r1: &[Tick], r2: &[Tick]) -> Vec<(u64, f64)> {
        let mut all: Vec<(u64, usize, [f64; 6])> = r1
            .iter()
            .map(|t| (t.wall_ns, 0, t.q))
            .chain(r2.iter().map(|t| (t.wall_ns, 1, t.q)))
            .collect();
        all.sort_by_key(|x| x.0);
        let mut latest: [Option<[f64; 6]>; 2] = [None, None];
        let mut out = Vec::new();
        for (w, r, q) in all {
            latest[r] = Some(q);
            if let [Some(a), Some(b)] = latest {
                out.push((w, self.distance(&a, &b)));
            }
        }
        out
    }
}

/// I1: every moment the oracle finds under d_safe lies in a violation episode of the log
/// (from its `violation` to its `violation_end`, ± `slack_ns` for the pose's way to the
/// coordinator). Returns the smallest distance.
pub fn check_i1(timeline: &[(u64, f64)], events: &[serde_json::Value], slack_ns: u64) -> f64 {
    let d_safe = cell().process.d_safe;
    let mut episodes = Vec::new();
    let mut open = None;
    for e in events {
        let w = e["wall_ns"].as_u64().unwrap_or(0);
        match e["event"].as_str() {
            Some("violation") if e["other"] != "workpiece" => open = Some(w),
            Some("violation_end") if e["other"] != "workpiece" => {
                if let Some(a) = open.take() {
                    episodes.push((a, w));
                }
            }
            _ => {}
        }
    }
    if let Some(a) = open {
        episodes.push((a, u64::MAX));
    }
    let mut min = f64::INFINITY;
    for &(w, d) in timeline {
        min = min.min(d);
        if d < d_safe {
            assert!(
                episodes.iter().any(|&(a, b)| w + slack_ns >= a && w <= b.saturating_add(slack_ns)),
                "I1: the robots were {d:.4} m apart at {w} ns with no violation event for that moment (episodes {episodes:?})"
            );
        }
    }
    min
}

/// I3: a trace's weld count only ever steps up by one, and ends at `tasks`.
pub fn check_i3(ticks: &[Tick], tasks: u32, robot: &str) {
    for w in ticks.windows(2) {
        assert!(
            w[1].welds == w[0].welds || w[1].welds == w[0].welds + 1,
            "I3: {robot}'s welds went {} → {}",
            w[0].welds,
            w[1].welds
        );
    }
    assert_eq!(
        ticks.last().map(|t| t.welds),
        Some(tasks),
        "I3: {robot} ends with every weld done once"
    );
}

/// Tasks per robot in the plan file.
pub fn tasks(plan: &Path) -> HashMap<String, u32> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(plan).unwrap()).unwrap();
    v["robots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (r["robot"].as_str().unwrap().to_string(), r["tasks"].as_array().unwrap().len() as u32)
        })
        .collect()
}

/// Wall time (ns) of the last tick at which the robot moved at or before... the first tick
/// after `from_ns` from which on its configuration stays the same until `until_ns`.
pub fn stopped_at(ticks: &[Tick], from_ns: u64, until_ns: u64) -> Option<u64> {
    let window: Vec<&Tick> =
        ticks.iter().filter(|t| t.wall_ns >= from_ns && t.wall_ns <= until_ns).collect();
    let last = window.last()?;
    let mut stop = last.wall_ns;
    for t in window.iter().rev() {
        if t.q.iter().zip(&last.q).any(|(a, b)| (a - b).abs() > 1e-9) {
            break;
        }
        stop = t.wall_ns;
    }
    Some(stop)
}

pub fn now_ns() -> u64 {
    weldcell_proto::status::wall_ns()
}

pub fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill").args(["-s", sig, &pid.to_string()]).status().unwrap();
    assert!(st.success());
}
