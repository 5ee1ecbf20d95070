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
/// The fault-injection build of the same CLI (`src/bin/weldcell-rogue.rs`): the only one that
/// accepts `--fault` and `--inject`.
pub const ROGUE: &str = env!("CARGO_BIN_EXE_weldcell-rogue");
/// Time scale of every scenario.
pub const SCALE: f64 = 3.0;
/// Lease (cell time, s) — `coordinator::core::Config::for_cell`.
pub const LEASE: f64 = 0.03;
/// The lease in wall time (ns): 10 ms at time scale 3.
pub const LEASE_WALL_NS: u64 = (LEASE / SCALE * 1e9) as u64;
/// The coordinator's deadline for a robot's poses (cell time, s; `Config::for_cell`), and in
/// wall time (ns): 10 ms at time scale 3.
pub const DEADLINE: f64 = 0.03;
pub const DEADLINE_WALL_NS: u64 = (DEADLINE / SCALE * 1e9) as u64;
/// An agent's tick (ns, wall): its default pose rate, 500 Hz.
pub const TICK_NS: u64 = 2_000_000;
/// A tick's trace line carries the wall time of its writing, a little after the tick read its
/// clock and judged its lease (tens of µs: recorded tick intervals jitter by ±0.05 ms). A
/// lease is exactly five ticks long, so the tick at its end often finds it a hair from
/// running out; this allowance (a quarter tick) keeps that recording latency from deciding
/// a bound.
pub const TRACE_SLACK_NS: u64 = 500_000;
/// How long a robot brakes on a `Hold` (ns, wall): `HOLD_STOP_TIME` (50 ms of cell time) at
/// time scale 3, 16.7 ms.
pub const HOLD_STOP_WALL_NS: u64 = (weldcell_safety::timeline::HOLD_STOP_TIME / SCALE * 1e9) as u64;
/// Trace states (`MotionState`).
pub const MOVING: u8 = 1;
pub const AT_JOINT: u8 = 2;
pub const HELD: u8 = 3;
pub const STOPPED: u8 = 4;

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
        let a = Command::new(if extra.contains(&"--fault") { ROGUE } else { BIN })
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

/// What iceoryx2 left of a prefix (I4), removed. iceoryx2 0.10 names every file of a prefix
/// `<prefix><name><suffix>` (its `global.prefix` is prepended to each resource's file name;
/// directories carry no prefix): in /dev/shm the services' dynamic configs, data segments and
/// connections and the prefix's node counter; under /tmp/iceoryx2 the events' sockets
/// (`<prefix><hash>.event`), the `services/` static configs (`<prefix><hash>.service`), the
/// `nodes/<prefix><id>.node_monitor…` tokens and, in each
/// node's own directory `nodes/<id>/`, its `<prefix>node.details` and tags. A prefix that
/// starts with this one (a remote agent's `<prefix>remote_`) counts as this one's.
#[derive(Debug, Default)]
pub struct Audit {
    /// Files in /dev/shm of the prefix, the node counters not included.
    pub shm: usize,
    /// Files anywhere under /tmp/iceoryx2 (recursively) named with the prefix.
    pub tmp: usize,
    /// Node counters `<prefix><hash>_node.0_10_0.global_mgmt` in /dev/shm: iceoryx2 creates one per
    /// prefix without an owner (`GlobalManagementSegment`, `has_ownership(false)`), so no node
    /// removes it when it ends; only `ice::cleanup` does, which `weldcell run` calls at its end
    /// and a cell started process by process (this harness) never does. A cleanly ended
    /// harness cell leaves exactly one per prefix that had a node; a `weldcell run` cell none.
    pub node_counters: usize,
    /// Every path found (and removed).
    pub found: Vec<String>,
}

impl Audit {
    /// I4 for a cell started process by process: nothing left but one node counter per prefix
    /// that had a node (`counters`).
    #[track_caller]
    pub fn assert_clean(&self, counters: usize) {
        assert_eq!(
            (self.shm, self.tmp, self.node_counters),
            (0, 0, counters),
            "I4: iceoryx2 left (shm, tmp, node counters) = ({}, {}, {}), expected (0, 0, {counters}): {:?}",
            self.shm,
            self.tmp,
            self.node_counters,
            self.found
        );
    }
}

/// Files under `dir` (recursively) whose name starts with `prefix`; with `remove`, removes
/// them and any directory they leave empty (a node's `nodes/<id>/`), never `dir` itself.
fn sweep(dir: &Path, prefix: &str, remove: bool, found: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let path = e.path();
        let named = e.file_name().to_string_lossy().starts_with(prefix);
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && !named {
            let before = found.len();
            sweep(&path, prefix, remove, found);
            if remove && found.len() > before {
                // Only empties what this prefix's files were in: `remove_dir` fails otherwise.
                let _ = std::fs::remove_dir(&path);
            }
        } else if named {
            found.push(path.clone());
            if remove {
                let _ = std::fs::remove_file(&path).or_else(|_| std::fs::remove_dir_all(&path));
            }
        }
    }
}

/// The audit: what iceoryx2 left of `prefix`, counted and removed.
pub fn audit(prefix: &str) -> Audit {
    look(prefix, true)
}

/// What iceoryx2 has of `prefix` now, counted, nothing removed (of a running cell).
pub fn survey(prefix: &str) -> Audit {
    look(prefix, false)
}

fn look(prefix: &str, remove: bool) -> Audit {
    let mut a = Audit::default();
    let mut shm = Vec::new();
    sweep(Path::new("/dev/shm"), prefix, remove, &mut shm);
    let mut tmp = Vec::new();
    sweep(Path::new("/tmp/iceoryx2"), prefix, remove, &mut tmp);
    for p in &shm {
        if p.to_string_lossy().ends_with(".global_mgmt") {
            a.node_counters += 1;
        } else {
            a.shm += 1;
        }
    }
    a.tmp = tmp.len();
    a.found = shm.iter().chain(&tmp).map(|p| p.display().to_string()).collect();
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

/// I3 for `robot`'s true trace against the plan file: its weld count only ever steps up by
/// one and ends at `done`, and, from the joint angles alone ([`check_dwells`]), no weld pose
/// was visited twice and exactly `done` were dwelt in full. Returns the visits cut short.
pub fn check_i3(ticks: &[Tick], plan: &Path, robot: &str, done: u32) -> u32 {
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
        Some(done),
        "I3: {robot} ends with every weld done once"
    );
    check_dwells(ticks, plan, robot, done)
}

/// I3 from the joint angles alone, not the agent's weld counter: in `robot`'s true trace,
/// each task's weld configuration (from the plan file) is reached in at most one visit — a
/// robot that left a weld pose never comes back to it, so no weld is done twice — and the
/// visits that dwell the cell's whole weld time are exactly `done` (the others, cut short,
/// are returned). A counted visit's dwell is bounded by the true time from the tick before its
/// first tick at the pose to the tick at which the counter rose (a tick's motion may end the
/// approach and begin the dwell): a tick is 2 ms, a weld 500 ms, so a weld counted short
/// cannot pass, and time held at the pose after the count is not taken for welding; a visit
/// never counted is a cut weld. A restarted agent's clock starting again counts no time.
fn check_dwells(ticks: &[Tick], plan: &Path, robot: &str, done: u32) -> u32 {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(plan).unwrap()).unwrap();
    let rp = v["robots"].as_array().unwrap().iter().find(|r| r["robot"] == robot).unwrap();
    let weld_time = cell().process.weld_time;
    // The interval of true time between two ticks (a restarted agent's clock starts again).
    let gap = |i: usize| {
        if i > 0 && ticks[i].t > ticks[i - 1].t { ticks[i].t - ticks[i - 1].t } else { 0.0 }
    };
    let (mut full, mut cut) = (0u32, 0u32);
    let mut short = Vec::new();
    for t in rp["tasks"].as_array().unwrap() {
        let w: Vec<f64> =
            t["weld_q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let at = |k: &Tick| (0..6).all(|i| (k.q[i] - w[i]).abs() < 1e-6);
        // Each visit: the ticks at the pose, first..=last. The dwell lies within the true time
        // from the tick before the first to the tick after the last (a tick's motion may end
        // in the approach and begin the dwell, or end the dwell and begin the retract).
        let mut visits: Vec<(usize, usize)> = Vec::new();
        for (i, k) in ticks.iter().enumerate() {
            if at(k) {
                match visits.last_mut() {
                    Some((_, last)) if *last + 1 == i => *last = i,
                    _ => visits.push((i, i)),
                }
            }
        }
        assert!(
            visits.len() <= 1,
            "I3: {robot} came back to joint {}'s weld pose ({} visits)",
            t["joint"],
            visits.len()
        );
        let Some(&(first, last)) = visits.first() else { continue };
        // Counted or not: the tick of this visit (or the one after it) at which the weld
        // counter rose. A visit the agent never counted is a cut weld, however long the robot
        // then stood there; a counted one must have dwelt the whole weld time before the count
        // (time held at the pose after it is not welding).
        let before = ticks[first.saturating_sub(1)].welds;
        let end = (last + 1).min(ticks.len() - 1);
        match (first..=end).find(|&k| ticks[k].welds > before) {
            Some(k) => {
                let upper: f64 = (first..=k).map(gap).sum();
                if upper >= weld_time - 1e-9 {
                    full += 1;
                } else {
                    short.push((t["joint"].clone(), upper));
                }
            }
            None => cut += 1,
        }
    }
    assert!(short.is_empty(), "I3: {robot} counted welds it did not dwell in full: {short:?}");
    assert_eq!(
        full, done,
        "I3 by the joint angles: {robot} dwelt the whole weld time at {full} joints"
    );
    cut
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

/// Wall time (ns) from which on the robot stood still up to `until_ns`: of the ticks recorded
/// in `[from_ns, until_ns]`, the first of the run at the end that all have the last one's
/// configuration — the tick that recorded the robot's last bit of motion (or the window's
/// first tick, if it did not move in the window). `None` if no tick lies in the window.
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

/// How a robot whose leases stopped coming stood (I2 on its own trace), [`lease_stop`].
#[derive(Clone, Copy, Debug)]
pub struct LeaseStop {
    /// Wall time of the robot's last tick recorded at or before the cut: no lease can rest on
    /// a later pose of it (a `Go` runs out one lease after the pose it was decided on, on the
    /// agent's own clock, however late it arrives).
    pub basis_ns: u64,
    /// The first tick of its standing tail ([`stopped_at`]).
    pub stop_ns: u64,
    /// The recorded interval of that tick from the one before: the tick in which the lease
    /// ran out (nominally [`TICK_NS`]); the trace sees the stop at the first tick after it.
    pub tick_ns: u64,
    /// The robot's state at that tick: `STOPPED` when its lease ran out; `HELD` when a `Hold`
    /// (or `Stop`) came first; a moving state when it stood at a joint (welding) under its Go.
    pub state: u8,
    /// The cut (ns, wall).
    pub cut_ns: u64,
}

impl LeaseStop {
    /// Stop after the last pose a lease can rest on (ms).
    pub fn ms(&self) -> f64 {
        self.stop_ns.saturating_sub(self.basis_ns) as f64 * 1e-6
    }
    /// The bound (ns after `basis_ns`): the lease plus the one tick in which it ran out (its
    /// recorded interval), plus [`TRACE_SLACK_NS`]; for a robot a `Hold` braked instead, that
    /// Hold came at the latest at the robot's tick after the cut, and the braking lasts
    /// [`HOLD_STOP_WALL_NS`], seen a tick later.
    pub fn bound_ns(&self) -> u64 {
        TRACE_SLACK_NS
            + if self.state == HELD {
                (self.cut_ns - self.basis_ns) + TICK_NS + HOLD_STOP_WALL_NS + self.tick_ns
            } else {
                LEASE_WALL_NS + self.tick_ns
            }
    }
    /// Asserts the bound.
    #[track_caller]
    pub fn assert_within(&self, robot: &str) {
        assert!(
            self.stop_ns <= self.basis_ns + self.bound_ns(),
            "I2: {robot} stood {:.2} ms after its last answerable pose, over the bound {:.2} ms: {self:?}",
            self.ms(),
            self.bound_ns() as f64 * 1e-6
        );
    }
}

/// I2 for a robot left without leases from `cut_ns` at the latest (its coordinator dead, its
/// link down, its relay stalled — `cut_ns` taken once that is certain): where its own trace
/// says it stood, up to `until_ns`. The trace records no lease receipt, so the last lease's
/// basis is bounded by the last pose the robot sent before the cut.
pub fn lease_stop(ticks: &[Tick], cut_ns: u64, until_ns: u64) -> LeaseStop {
    let basis = ticks.iter().rev().find(|t| t.wall_ns <= cut_ns).expect("a tick before the cut");
    let stop_ns = stopped_at(ticks, basis.wall_ns, until_ns).expect("ticks after the cut");
    let i = ticks.iter().position(|t| t.wall_ns == stop_ns).unwrap();
    LeaseStop {
        basis_ns: basis.wall_ns,
        stop_ns,
        tick_ns: if i > 0 { stop_ns - ticks[i - 1].wall_ns } else { 0 },
        state: ticks[i].state,
        cut_ns,
    }
}

/// The first event `ev` of `robot` logged at or after `from_ns` (its wall time).
pub fn event_at(events: &[serde_json::Value], ev: &str, robot: &str, from_ns: u64) -> Option<u64> {
    events
        .iter()
        .find(|x| {
            x["event"] == ev && x["robot"] == robot && x["wall_ns"].as_u64().unwrap_or(0) >= from_ns
        })
        .and_then(|x| x["wall_ns"].as_u64())
}

pub fn now_ns() -> u64 {
    weldcell_proto::status::wall_ns()
}

pub fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill").args(["-s", sig, &pid.to_string()]).status().unwrap();
    assert!(st.success());
}
