//! The fault-test harness: a cell's processes started one by one (so a scenario can kill,
//! freeze or restart any of them), each agent writing its true trajectory to its own trace
//! file; the cell's event log read back as `weldcell_proto::event_log` records; and the
//! shared-memory audit. The oracle that judges the traces and the log is `oracle.rs`.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use weldcell_proto::event_log::LogRecord;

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

/// The shipped three-robot cell: its `cell.toml` and the cell, loaded once.
pub fn three_robot_cell() -> (PathBuf, &'static weldcell_model::Cell) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("cells/three-robot/cell.toml");
    static C: std::sync::OnceLock<weldcell_model::Cell> = std::sync::OnceLock::new();
    let cell = C.get_or_init(|| weldcell_model::Cell::load(&path).unwrap());
    (path, cell)
}

/// A cell's processes under one iceoryx2 prefix and one directory.
pub struct Cell {
    pub dir: tempfile::TempDir,
    pub prefix: String,
    pub coordinator: Option<Child>,
    pub agents: HashMap<String, Child>,
    pub plan: PathBuf,
    /// The cell's `cell.toml` (`None`: the embedded default cell).
    pub cell: Option<PathBuf>,
}

impl Cell {
    /// Plans the default cell (its own process) into a fresh directory.
    pub fn plan(name: &str) -> Cell {
        Cell::plan_cell(name, None)
    }

    /// Plans `cell` (a `cell.toml`; `None`: the default cell) into a fresh directory; every
    /// role of this cell is started on it.
    pub fn plan_cell(name: &str, cell: Option<PathBuf>) -> Cell {
        let dir = tempfile::tempdir().unwrap();
        let plan = dir.path().join("plan.json");
        let st = Command::new(BIN)
            .args(["plan", "--out"])
            .arg(&plan)
            .args(cell.iter())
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
            cell,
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
            .args(self.cell.iter())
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
            .args(self.cell.iter())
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

    /// The event log so far, every line a [`LogRecord`] (a line being written, not yet ended
    /// by its newline, is left for the next read). A line that is not one fails the test.
    pub fn events(&self) -> Vec<LogRecord> {
        let path = self.path("events.jsonl");
        let text = std::fs::read_to_string(&path).unwrap_or_default();
        weldcell_proto::event_log::parse_log(&text)
            .unwrap_or_else(|e| panic!("{}: {e}\n{text}", path.display()))
    }

    /// Waits (60 s at most) until each of `robots` has stood still on its own trace for
    /// `hold_ns` of wall time since `from_ns`; fails saying `what` otherwise.
    pub fn wait_standing(&self, robots: &[&str], from_ns: u64, hold_ns: u64, what: &str) {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let now = now_ns();
            let still = robots.iter().all(|r| {
                crate::oracle::stopped_at(
                    &trace(&self.path(&format!("trace-{r}.csv"))),
                    from_ns,
                    now,
                )
                .is_some_and(|s| now - s > hold_ns)
            });
            if still {
                return;
            }
            assert!(Instant::now() < deadline, "{what}");
            std::thread::yield_now();
        }
    }

    /// Waits (deadline 120 s) until `f` holds for the event log.
    pub fn wait_for(&self, what: &str, f: impl Fn(&[LogRecord]) -> bool) {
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

/// The highest weld count `robot` reported in `events` (0 for none).
pub fn last_welds(events: &[LogRecord], robot: &str) -> u32 {
    events
        .iter()
        .filter_map(|x| match &x.event {
            weldcell_proto::event_log::LogEvent::WeldDone { robot: r, welds, .. } if r == robot => {
                Some(*welds)
            }
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

pub fn now_ns() -> u64 {
    weldcell_proto::status::wall_ns()
}

pub fn signal(pid: u32, sig: &str) {
    let st = Command::new("kill").args(["-s", sig, &pid.to_string()]).status().unwrap();
    assert!(st.success());
}
