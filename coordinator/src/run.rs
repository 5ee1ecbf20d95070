//! The coordinator process over iceoryx2: poses in, the safety core, leases out, every event to
//! an append-only JSON-lines log (flushed before anything else happens).
//!
//! The loop waits on the wake event the agents notify after each pose, with a 1 ms timeout
//! that is the deadline tick (with `--busy-poll` it spins on that event instead, the same
//! tick): each pass drains every robot's pose service, verifies each sample (version,
//! padding, CRC-32), feeds the core, and publishes the leases it returns.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use weldcell_model::Cell;
use weldcell_proto::ice;
use weldcell_proto::plan::Plan;
use weldcell_proto::status::{
    ENDED, EventKind, EventSample, INTERRUPTED, MAX_ROBOTS, NONE, RobotState, RobotStatus,
    StatusSample, wall_ns,
};
use weldcell_proto::wire::{LeaseSample, MotionState, OperatorSample, PoseSample};

use weldcell_robot_agents::{SpeedBound, Timeline};

use crate::core::{CellEvent, Config, Core, Event, Lease, Motion, Pose};

/// Sampling step (s of planned work) of the planned speed bound.
pub const SPEED_STEP: f64 = 0.002;
/// Look-ahead (s of planned work) of the planned speed bound: a robot moves at most one lease
/// past the pose the core judged and then stops within the stopping time (30 + 50 ms by
/// default), so 100 ms of its plan ahead bound what it can do before it stands.
pub const SPEED_HORIZON: f64 = 0.1;

/// The deadline tick: the loop's longest wait for a pose before it judges silence.
pub const TICK: Duration = Duration::from_millis(1);

/// Most pose samples taken from one source (a robot's iceoryx2 service, or per robot from
/// the Zenoh subscriber) in one pass of the loop (~1 ms): 64 000 per second, over 100 × what
/// an agent at 500 Hz sends, so it binds only on a flood — which then cannot keep the loop
/// from its 1 kHz deadline tick.
pub const MAX_SAMPLES_PER_PASS: usize = 64;

/// Coordinator settings.
#[derive(Clone, Debug)]
pub struct CoordArgs {
    /// iceoryx2 prefix shared by the cell's processes.
    pub prefix: String,
    /// Cell-time speed-up (same as the agents').
    pub time_scale: f64,
    /// The event log (JSON lines, appended).
    pub log: PathBuf,
    /// Give up when no robot makes progress for this long (s, wall).
    pub stall_timeout: f64,
    /// Session id of this coordinator.
    pub session: u64,
    /// Zenoh endpoints to listen on for remote agents (empty: iceoryx2 only).
    pub listen: Vec<String>,
    /// TLS material (`weldcell certs`): with it, Zenoh runs TLS with mutual authentication and
    /// the coordinator routes under access control ([`weldcell_proto::zen::access_control`]).
    pub tls: Option<PathBuf>,
    /// Spin on the wake-up event instead of blocking in the WaitSet: a pose is taken the moment
    /// it lands and the loop's caches stay warm, at the price of one core kept busy the whole
    /// run. The deadline tick stays 1 ms. An option for a machine with a core to spare, never
    /// the default.
    pub busy_poll: bool,
}

/// What the run did.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Welds reported done, per robot of the plan.
    pub welds: Vec<u32>,
    /// Cell time when every robot was done (s).
    pub cell_time: f64,
    /// The limits the run was judged against (m): robot–robot, and arm and gun to the
    /// workpiece in air moves.
    pub d_safe: f64,
    /// See `d_safe`.
    pub d_ws: f64,
    /// Waits started.
    pub waits: u64,
    /// Time spent waiting, both robots' added (s, cell time).
    pub wait_s: f64,
    /// Welds reported interrupted (cut off mid-dwell).
    pub welds_interrupted: u64,
    /// Violations.
    pub violations: u64,
    /// Smallest robot–robot clearance (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance (m).
    pub min_gun_clearance: f64,
    /// Smallest gun/arm–workpiece clearance in air moves (m).
    pub min_workpiece_clearance: f64,
    /// Samples rejected by CRC/version checks.
    pub corrupt: u64,
    /// Poses rejected by the core (session, order).
    pub rejected: u64,
    /// Poses processed.
    pub poses: u64,
    /// Leases sent.
    pub leases: u64,
    /// The run was interrupted (SIGINT/SIGTERM): every robot was sent Stop.
    pub interrupted: bool,
    /// The loop spun on its wake-up event (`--busy-poll`) instead of blocking.
    pub busy_poll: bool,
    /// An operator stopped the cell (`weldcell stop`): every robot was sent Stop, then End.
    pub stopped_by_operator: bool,
    /// The core's time per pose decision (ns): median and 99th percentile.
    pub step_ns: (u64, u64),
    /// The same over the poses whose joint angles changed since the robot's previous pose
    /// (the decisions that compute geometry; a robot standing still reuses its last).
    pub step_moved_ns: (u64, u64),
    /// Of those, the part before the leases are sent ([`crate::core::Core::step_leases`]; the
    /// workpiece judgement follows them).
    pub lease_moved_ns: (u64, u64),
    /// CPU time of the coordinator process (s, user + system, every thread).
    pub cpu_s: f64,
}

impl RunSummary {
    /// The summary as JSON (`summary.json`); non-finite numbers (nothing measured) are null.
    pub fn to_json(&self, predicted_cell_time: f64) -> String {
        let v = serde_json::json!({
            "cell_time_s": self.cell_time,
            "d_safe_m": self.d_safe,
            "d_ws_m": self.d_ws,
            "predicted_cell_time_s": predicted_cell_time,
            "welds": self.welds,
            "waits": self.waits,
            "wait_s": self.wait_s,
            "welds_interrupted": self.welds_interrupted,
            "violations": self.violations,
            "min_robot_clearance_m": self.min_robot_clearance,
            "min_gun_clearance_m": self.min_gun_clearance,
            "min_workpiece_clearance_m": self.min_workpiece_clearance,
            "corrupt": self.corrupt,
            "rejected": self.rejected,
            "poses": self.poses,
            "leases": self.leases,
            "interrupted": self.interrupted,
            "busy_poll": self.busy_poll,
            "stopped_by_operator": self.stopped_by_operator,
            "step_ns_p50": self.step_ns.0,
            "step_ns_p99": self.step_ns.1,
            "step_moved_ns_p50": self.step_moved_ns.0,
            "step_moved_ns_p99": self.step_moved_ns.1,
            "lease_moved_ns_p50": self.lease_moved_ns.0,
            "lease_moved_ns_p99": self.lease_moved_ns.1,
            "coordinator_cpu_s": self.cpu_s,
        });
        v.to_string()
    }
}

fn event_json(cell: &Cell, seq: u64, wall: u64, e: &CellEvent) -> serde_json::Value {
    let id = |r: usize| cell.robots[r].id.clone();
    let mut v = match e {
        CellEvent::Violation { a, b, distance, limit, t } => serde_json::json!({
            "event": "violation", "t": t, "robot": id(*a), "other": b.map(id).unwrap_or_else(|| "workpiece".into()),
            "distance_m": distance, "limit_m": limit
        }),
        CellEvent::ViolationEnd { a, b, min_distance, t } => serde_json::json!({
            "event": "violation_end", "t": t, "robot": id(*a), "other": b.map(id).unwrap_or_else(|| "workpiece".into()),
            "min_distance_m": min_distance
        }),
        CellEvent::WaitStart { robot, for_robot, clearance, reason, remaining, t } => {
            serde_json::json!({"event": "wait_start", "t": t, "robot": id(*robot), "for": id(*for_robot), "clearance_m": clearance,
                "reason": reason.name(), "remaining_s": remaining.0, "other_remaining_s": remaining.1})
        }
        CellEvent::WaitEnd { robot, t } => {
            serde_json::json!({"event": "wait_end", "t": t, "robot": id(*robot)})
        }
        CellEvent::AgentLost { robot, t } => {
            serde_json::json!({"event": "agent_lost", "t": t, "robot": id(*robot)})
        }
        CellEvent::AgentJoined { robot, t } => {
            serde_json::json!({"event": "agent_joined", "t": t, "robot": id(*robot)})
        }
        CellEvent::Deadlock { t } => serde_json::json!({"event": "deadlock", "t": t}),
        CellEvent::WeldDone { robot, welds, t } => {
            serde_json::json!({"event": "weld_done", "t": t, "robot": id(*robot), "welds": welds})
        }
        CellEvent::WeldInterrupted { robot, weld, t } => {
            serde_json::json!({"event": "weld_interrupted", "t": t, "robot": id(*robot), "weld": weld})
        }
        CellEvent::Untrusted { robot, reason, t } => {
            serde_json::json!({"event": "untrusted", "t": t, "robot": id(*robot), "reason": reason})
        }
        CellEvent::Operator { command, seq, t } => {
            serde_json::json!({"event": "operator", "t": t, "command": command.name(), "command_seq": seq})
        }
    };
    v["seq"] = seq.into();
    v["wall_ns"] = wall.into();
    v
}

/// The event's wire sample.
fn event_sample(session: u64, seq: u64, wall: u64, violations: u64, e: &CellEvent) -> EventSample {
    let idx = |r: usize| r.min(254) as u8;
    let other = |b: &Option<usize>| b.map_or(NONE, idx);
    let (kind, robot, oth, t, value, limit, count) = match e {
        CellEvent::Violation { a, b, distance, limit, t } => {
            (EventKind::Violation, idx(*a), other(b), *t, *distance, *limit, violations)
        }
        CellEvent::ViolationEnd { a, b, min_distance, t } => {
            (EventKind::ViolationEnd, idx(*a), other(b), *t, *min_distance, f64::NAN, 0)
        }
        CellEvent::WaitStart { robot, for_robot, clearance, t, .. } => {
            (EventKind::WaitStart, idx(*robot), idx(*for_robot), *t, *clearance, f64::NAN, 0)
        }
        CellEvent::WaitEnd { robot, t } => {
            (EventKind::WaitEnd, idx(*robot), NONE, *t, f64::NAN, f64::NAN, 0)
        }
        CellEvent::AgentLost { robot, t } => {
            (EventKind::AgentLost, idx(*robot), NONE, *t, f64::NAN, f64::NAN, 0)
        }
        CellEvent::AgentJoined { robot, t } => {
            (EventKind::AgentJoined, idx(*robot), NONE, *t, f64::NAN, f64::NAN, 0)
        }
        CellEvent::Deadlock { t } => (EventKind::Deadlock, NONE, NONE, *t, f64::NAN, f64::NAN, 0),
        CellEvent::WeldDone { robot, welds, t } => {
            (EventKind::WeldDone, idx(*robot), NONE, *t, f64::NAN, f64::NAN, u64::from(*welds))
        }
        CellEvent::WeldInterrupted { robot, weld, t } => (
            EventKind::WeldInterrupted,
            idx(*robot),
            NONE,
            *t,
            f64::NAN,
            f64::NAN,
            u64::from(*weld),
        ),
        CellEvent::Untrusted { robot, reason, t } => (
            EventKind::Untrusted,
            idx(*robot),
            NONE,
            *t,
            f64::NAN,
            f64::NAN,
            u64::from(*reason == "clock"),
        ),
        CellEvent::Operator { command, seq, t } => {
            (EventKind::Operator, NONE, command.wire() as u8, *t, f64::NAN, f64::NAN, *seq)
        }
    };
    EventSample {
        event: kind as u8,
        robot,
        other: oth,
        session,
        seq,
        t_ns: (t.max(0.0) * 1e9) as u64,
        wall_ns: wall,
        value,
        limit,
        count,
        ..Default::default()
    }
    .sealed()
}

type IcePub<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;

/// Where the coordinator's output goes: the event log first (flushed), then the event service
/// on iceoryx2 and Zenoh, the leases, and the status for monitors.
struct Outbox<'a> {
    cell: &'a Cell,
    session: u64,
    robots: Vec<usize>,
    log: std::fs::File,
    events: IcePub<EventSample>,
    status: IcePub<StatusSample>,
    leases: Vec<IcePub<LeaseSample>>,
    /// Notified after each lease to the robot (its agent may wait on it).
    leased: Vec<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    zen: Option<ZenOut>,
    event_seq: u64,
    lease_seq: Vec<u64>,
    sessions: Vec<Option<u64>>,
    /// Per robot, whether its agent's accepted poses come over Zenoh (`Some(true)`) or
    /// iceoryx2 (`Some(false)`); its leases go out on that transport only (both until known),
    /// so a local robot's leases cost no Zenoh put and its wake-up competes with no Zenoh
    /// thread.
    remote: Vec<Option<bool>>,
    leases_sent: u64,
    status_seq: u64,
    last_status: Option<Instant>,
}

struct ZenOut {
    leases: Vec<zenoh::pubsub::Publisher<'static>>,
    events: zenoh::pubsub::Publisher<'static>,
    status: zenoh::pubsub::Publisher<'static>,
}

impl Outbox<'_> {
    /// Writes `out` down and sends it. `decided_on`: the robot and pose time (`t_ns`) this
    /// step judged, if it judged a pose; that robot's lease carries the pose's time as its
    /// basis, a Go's as its expiry basis and a Hold's or Stop's as the decision's reference
    /// (the agent matches its round trips on it).
    fn apply(
        &mut self,
        out: crate::core::Output,
        violations: u64,
        decided_on: Option<(usize, u64)>,
    ) -> anyhow::Result<()> {
        if !out.events.is_empty() {
            let wall = wall_ns();
            let mut samples = Vec::with_capacity(out.events.len());
            for e in &out.events {
                self.event_seq += 1;
                writeln!(self.log, "{}", event_json(self.cell, self.event_seq, wall, e))?;
                samples.push(event_sample(self.session, self.event_seq, wall, violations, e));
            }
            // Written down before anyone is told.
            self.log.flush()?;
            for s in samples {
                self.publish_event(s)?;
            }
        }
        for (r, l) in out.leases {
            let Some(k) = self.robots.iter().position(|&x| x == r) else { continue };
            self.lease_seq[k] += 1;
            let (command, duration_ns, basis_t_ns, speed) = match l {
                Lease::Go { duration, basis, speed } => {
                    (0u8, (duration * 1e9) as u64, (basis * 1e9).round() as u64, speed)
                }
                Lease::Hold => (1, 0, pose_basis(decided_on, r), 0.0),
                Lease::Stop => (2, 0, pose_basis(decided_on, r), 0.0),
                Lease::End => (3, 0, 0, 0.0),
            };
            let s = LeaseSample {
                robot: r as u32,
                session: self.session,
                seq: self.lease_seq[k],
                command,
                duration_ns,
                basis_t_ns,
                agent_session: self.sessions[k].unwrap_or(0),
                speed,
                ..Default::default()
            }
            .sealed();
            let zen = self.zen.as_ref().filter(|_| self.remote[k] != Some(false));
            publish(
                &self.leases[k],
                Some(&self.leased[k]),
                zen.map(|z| &z.leases[k]),
                s,
                s.encode(),
            )?;
            self.leases_sent += 1;
        }
        Ok(())
    }

    fn publish_event(&mut self, s: EventSample) -> anyhow::Result<()> {
        publish(&self.events, None, self.zen.as_ref().map(|z| &z.events), s, s.encode())
    }

    /// Publishes the status at most every `period` (always when `force`).
    fn status(
        &mut self,
        core: &Core,
        c: &Counters,
        tasks: &[u32],
        now: f64,
        flags: u16,
        force: bool,
    ) -> anyhow::Result<()> {
        if !force && self.last_status.is_some_and(|t| t.elapsed() < STATUS_PERIOD) {
            return Ok(());
        }
        self.last_status = Some(Instant::now());
        self.status_seq += 1;
        // A monitor that attached since the last event gets the event history now, not at the
        // next event.
        {
            use iceoryx2::port::update_connections::UpdateConnections;
            let _ = self.events.update_connections();
        }
        let n = core.now();
        let fin = |v: f64| if v.is_finite() { v } else { f64::NAN };
        let mut s = StatusSample {
            n_robots: self.cell.robots.len().min(MAX_ROBOTS) as u16,
            flags,
            session: self.session,
            seq: self.status_seq,
            t_ns: (now * 1e9) as u64,
            wall_ns: wall_ns(),
            violations: core.violations,
            waits: core.waits,
            events: self.event_seq,
            rejected: core.rejected.session
                + core.rejected.sequence
                + core.rejected.impossible
                + core.rejected.clock,
            corrupt: c.corrupt,
            poses: c.poses,
            robot_clearance: fin(n.robot_clearance),
            gun_clearance: fin(n.gun_clearance),
            min_robot_clearance: fin(core.min_robot_clearance),
            min_gun_clearance: fin(core.min_gun_clearance),
            d_safe: core.config().d_safe,
            margin: n.margin,
            ..Default::default()
        };
        for r in 0..self.cell.robots.len().min(MAX_ROBOTS) {
            let v = core.view(r);
            let k = self.robots.iter().position(|&x| x == r);
            let state = if !v.joined {
                RobotState::Idle
            } else if v.lost {
                RobotState::Lost
            } else if k.is_some_and(|k| c.done[k]) {
                RobotState::Done
            } else if v.stopped || matches!(v.lease, Some(Lease::Stop | Lease::End)) {
                RobotState::Stopped
            } else if v.waiting_for.is_some() {
                RobotState::Waiting
            } else if matches!(v.lease, Some(Lease::Hold) | None) {
                RobotState::Held
            } else {
                match v.motion {
                    Some(Motion::Air) => RobotState::Moving,
                    Some(Motion::AtJoint) => RobotState::AtJoint,
                    _ => RobotState::Idle,
                }
            };
            s.robots[r] = RobotStatus {
                state: state as u8,
                lease: match v.lease {
                    Some(Lease::Go { .. }) => 0,
                    Some(Lease::Hold) => 1,
                    Some(Lease::Stop | Lease::End) => 2,
                    None => NONE,
                },
                waiting_for: v.waiting_for.map_or(NONE, |w| w.min(254) as u8),
                welds: v.welds,
                tasks: k.map_or(0, |k| tasks[k]),
                speed: match v.lease {
                    Some(Lease::Go { speed, .. }) => speed,
                    _ => 0.0,
                },
                workpiece_clearance: fin(v.workpiece_clearance),
                progress: v.progress,
                remaining: v.remaining,
                ..Default::default()
            };
        }
        let s = s.sealed();
        publish(&self.status, None, self.zen.as_ref().map(|z| &z.status), s, s.encode())
    }
}

/// The thread that turns Zenoh arrivals into iceoryx2 wake-ups; stopped and joined on drop,
/// so its node is gone before the process ends (no stale node left behind).
struct Waker {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Waker {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The pose time a Hold or Stop for robot `r` was decided on (0: none, as the wire says).
fn pose_basis(decided_on: Option<(usize, u64)>, r: usize) -> u64 {
    decided_on.filter(|&(x, _)| x == r).map_or(0, |(_, t)| t)
}

/// One sample out on iceoryx2 (its listeners woken through `notify`, before anything else
/// goes out) and, when the cell serves Zenoh, in its encoding there.
fn publish<T: std::fmt::Debug + ZeroCopySend + Copy>(
    ice: &IcePub<T>,
    notify: Option<&iceoryx2::port::notifier::Notifier<ipc::Service>>,
    zen: Option<&zenoh::pubsub::Publisher<'static>>,
    s: T,
    encoded: Vec<u8>,
) -> anyhow::Result<()> {
    use zenoh::Wait;
    ice.loan_uninit()
        .map_err(|e| anyhow::anyhow!("loan: {e:?}"))?
        .write_payload(s)
        .send()
        .map_err(|e| anyhow::anyhow!("send: {e:?}"))?;
    if let Some(n) = notify {
        let _ = n.notify();
    }
    if let Some(z) = zen {
        z.put(encoded).wait().map_err(|e| anyhow::anyhow!("zenoh put: {e}"))?;
    }
    Ok(())
}

/// This process's CPU time (user + system, all threads) from /proc/self/stat, in seconds
/// (clock ticks of 10 ms, Linux's USER_HZ); NaN where that cannot be read.
fn own_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            let ut: f64 = f.get(11)?.parse().ok()?;
            let st: f64 = f.get(12)?.parse().ok()?;
            Some((ut + st) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// What an earlier coordinator of this run left in the log.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recovered {
    /// The last event number.
    pub last_seq: u64,
    /// Welds logged done, per robot of the cell.
    pub welds: Vec<u32>,
}

/// Reads the event log of an earlier coordinator of this run, if any: its last sequence
/// number and each robot's welds done. A line that is not a JSON event is an error naming the
/// line (the log is ours, append-only: corruption must be seen, not skipped); a torn last line
/// (a crash mid-write) is ignored.
pub fn recover(cell: &Cell, log: &std::path::Path) -> anyhow::Result<Recovered> {
    let mut out = Recovered { last_seq: 0, welds: vec![0; cell.robots.len()] };
    let Ok(text) = std::fs::read_to_string(log) else { return Ok(out) };
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let v: serde_json::Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => break,
            Err(e) => anyhow::bail!("{}: line {}: not an event ({e})", log.display(), i + 1),
        };
        out.last_seq = out.last_seq.max(v["seq"].as_u64().unwrap_or(0));
        if v["event"] == "weld_done"
            && let (Some(id), Some(w)) = (v["robot"].as_str(), v["welds"].as_u64())
            && let Some(r) = cell.robots.iter().position(|x| x.id == id)
        {
            out.welds[r] = out.welds[r].max(w as u32);
        }
    }
    Ok(out)
}

/// Counters of the adapter.
struct Counters {
    corrupt: u64,
    poses: u64,
    done: Vec<bool>,
}

/// How often the status goes out (wall clock), besides after every event.
pub const STATUS_PERIOD: Duration = Duration::from_millis(10);

/// The cell indices of the plan's robot parts, in the plan's order, or the first id the cell
/// does not have.
pub fn plan_robots(cell: &Cell, plan: &Plan) -> Result<Vec<usize>, String> {
    plan.robots
        .iter()
        .map(|rp| cell.robots.iter().position(|r| r.id == rp.robot).ok_or_else(|| rp.robot.clone()))
        .collect()
}

/// The plan's gates (its coordination diagram's waits) for the core, by cell index; `robots`
/// from [`plan_robots`].
pub fn plan_gates(cell: &Cell, plan: &Plan, robots: &[usize]) -> Vec<crate::core::Gate> {
    let index = |id: &str| cell.robots.iter().position(|r| r.id == id);
    plan.robots
        .iter()
        .zip(robots)
        .flat_map(|(rp, &r)| {
            rp.gates.iter().filter_map(move |g| {
                Some(crate::core::Gate {
                    robot: r,
                    at: g.at,
                    other: index(&g.other)?,
                    until: g.until,
                })
            })
        })
        .collect()
}

/// Runs the coordinator until every robot of the plan reports done.
pub fn run(cell: &Cell, plan: &Plan, args: &CoordArgs) -> anyhow::Result<RunSummary> {
    // Before anything is opened or logged: robots never follow a plan they cannot follow.
    plan.check_executable()?;
    let robots = plan_robots(cell, plan)
        .map_err(|id| anyhow::anyhow!("plan robot '{id}' is not in the cell"))?;
    let node = ice::node("coordinator", &args.prefix)
        .map_err(|e| anyhow::anyhow!("iceoryx2 node: {e}"))?;
    let mut subs = Vec::new();
    let mut pubs = Vec::new();
    for &r in &robots {
        subs.push(
            ice::pose_subscriber(&node, &cell.name, r)
                .map_err(|e| anyhow::anyhow!("pose subscriber: {e}"))?,
        );
        pubs.push(
            ice::command_publisher(&node, &cell.name, r)
                .map_err(|e| anyhow::anyhow!("command publisher: {e}"))?,
        );
    }
    let wake =
        ice::wake_service(&node, &cell.name).map_err(|e| anyhow::anyhow!("wake service: {e}"))?;
    let listener =
        wake.listener_builder().create().map_err(|e| anyhow::anyhow!("listener: {e:?}"))?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("waitset: {e:?}"))?;
    let _guard =
        waitset.attach_notification(&listener).map_err(|e| anyhow::anyhow!("attach: {e:?}"))?;
    // Zenoh, for remote agents and monitors: the same samples in their documented encoding.
    let (zen_in, zen_out) = if args.listen.is_empty() {
        (None, None)
    } else {
        use zenoh::Wait;
        let cfg = match &args.tls {
            None => weldcell_proto::zen::config(&args.listen, &[]),
            Some(dir) => weldcell_proto::zen::Tls::new(dir, "coordinator").and_then(|t| {
                let ids: Vec<(usize, String)> =
                    robots.iter().map(|&r| (r, cell.robots[r].id.clone())).collect();
                let acl = weldcell_proto::zen::access_control(&cell.name, &ids);
                weldcell_proto::zen::secure_config(&args.listen, &[], Some(&t), Some(acl))
            }),
        }
        .map_err(|e| anyhow::anyhow!(e))?;
        let session = zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("zenoh session: {e}"))?;
        // A remote pose wakes the pass as a local one does: the subscriber's callback hands the
        // sample over and pokes the waker, a thread whose own iceoryx2 node notifies the
        // coordinator's wake-up event (iceoryx2 ports stay in the thread that made them), so
        // the pass runs on arrival instead of at the next 1 ms tick.
        // Bounded: a flood of remote samples is dropped here (the robot then goes stale and
        // holds), never an unbounded queue in the coordinator.
        let (pose_tx, pose_rx) = std::sync::mpsc::sync_channel::<zenoh::sample::Sample>(1 << 14);
        let (poke, poked) = std::sync::mpsc::sync_channel::<()>(1);
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stop_w = stop.clone();
        let waker = {
            let (prefix, name) = (args.prefix.clone(), cell.name.clone());
            let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
            let h = std::thread::Builder::new().name("zenoh-waker".into()).spawn(move || {
                let made = ice::node("coordinator-waker", &prefix)
                    .map_err(|e| e.to_string())
                    .and_then(|n| {
                        let f = ice::wake_service(&n, &name).map_err(|e| e.to_string())?;
                        let notifier =
                            f.notifier_builder().create().map_err(|e| format!("{e:?}"))?;
                        Ok((n, f, notifier))
                    });
                let (_node, _factory, notifier) = match made {
                    Ok(x) => {
                        let _ = ready_tx.send(Ok(()));
                        x
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                // Ends when told (or when the subscriber's callback is gone).
                while !stop_w.load(std::sync::atomic::Ordering::Relaxed) {
                    match poked.recv_timeout(Duration::from_millis(50)) {
                        Ok(()) => {
                            let _ = notifier.notify();
                        }
                        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    }
                }
            })?;
            ready_rx
                .recv()
                .map_err(|_| anyhow::anyhow!("zenoh waker: thread ended"))?
                .map_err(|e| anyhow::anyhow!("zenoh waker: {e}"))?;
            h
        };
        let poses = session
            .declare_subscriber(format!("weldcell/{}/robot/*/pose", cell.name))
            .callback(move |s| {
                if pose_tx.try_send(s).is_ok() {
                    let _ = poke.try_send(());
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh subscriber: {e}"))?;
        let poses = (poses, pose_rx, Waker { stop, thread: Some(waker) });
        let publisher = |key: String| {
            session
                .declare_publisher(key)
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh publisher: {e}"))
        };
        let mut leases = Vec::new();
        for &r in &robots {
            leases.push(publisher(weldcell_proto::zen::command_key(&cell.name, r))?);
        }
        let out = ZenOut {
            leases,
            events: publisher(weldcell_proto::zen::event_key(&cell.name))?,
            status: publisher(weldcell_proto::zen::status_key(&cell.name))?,
        };
        let token = session
            .liveliness()
            .declare_token(weldcell_proto::zen::alive_key(&cell.name, "coordinator", "0"))
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh liveliness: {e}"))?;
        let ops = session
            .declare_subscriber(weldcell_proto::zen::operator_key(&cell.name))
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh subscriber: {e}"))?;
        // The plan, for remote agents started without a plan file.
        let plan_bytes = plan.encode();
        let plan_queryable = session
            .declare_queryable(weldcell_proto::zen::plan_key(&cell.name))
            .callback(move |q| {
                let _ = q.reply(q.key_expr().clone(), plan_bytes.clone()).wait();
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh queryable: {e}"))?;
        (Some((session, poses, (token, plan_queryable), ops)), Some(out))
    };
    // A restarted coordinator recovers from its log: the event numbering goes on, and welds
    // logged done stay done.
    let recovered = recover(cell, &args.log)?;
    let log = std::fs::OpenOptions::new().create(true).append(true).open(&args.log)?;
    let events = ice::event_service(&node, &cell.name)
        .map_err(|e| anyhow::anyhow!("event service: {e}"))?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("event publisher: {e:?}"))?;
    let status = ice::status_service(&node, &cell.name)
        .map_err(|e| anyhow::anyhow!("status service: {e}"))?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("status publisher: {e:?}"))?;
    let mut outbox = Outbox {
        cell,
        session: args.session,
        robots: robots.clone(),
        log,
        events,
        status,
        leases: pubs,
        leased: robots
            .iter()
            .map(|&r| {
                ice::lease_event_service(&node, &cell.name, r)
                    .map_err(|e| anyhow::anyhow!("lease event service: {e}"))?
                    .notifier_builder()
                    .create()
                    .map_err(|e| anyhow::anyhow!("lease notifier: {e:?}"))
            })
            .collect::<anyhow::Result<_>>()?,
        zen: zen_out,
        event_seq: recovered.last_seq,
        lease_seq: vec![0; robots.len()],
        sessions: vec![None; robots.len()],
        remote: vec![None; robots.len()],
        leases_sent: 0,
        status_seq: 0,
        last_status: None,
    };
    // Deadlines, leases and the latency term are in cell time; the VM's scheduling delays are in
    // wall time, so at a time scale s they grow s-fold in cell time: scale the floors with it.
    let mut cfg = Config::for_cell(cell);
    // The lease is not scaled: it bounds how far a robot moves without a fresh decision, and
    // the margin counts it. Under load at a high time scale leases expire and robots stutter,
    // which costs time, never safety. Silence is judged a little more leniently.
    cfg.deadline = cfg.deadline.max(0.01 * args.time_scale);
    cfg.latency = cfg.latency.max(0.002 * args.time_scale);
    let mut core = Core::new(cfg, cell.robots.len());
    for (r, w) in recovered.welds.iter().enumerate() {
        core.recover_welds(r, *w);
    }
    core.set_gates(plan_gates(cell, plan, &robots));
    for (rp, &r) in plan.robots.iter().zip(&robots) {
        core.set_weld_dwells(r, Timeline::new(cell, r, rp, plan.time_model).weld_dwells());
    }
    // Each robot's planned speed ahead, looked up by the progress it reports.
    let bounds: Vec<SpeedBound> = plan
        .robots
        .iter()
        .zip(&robots)
        .map(|(rp, &r)| {
            let line = Timeline::new(cell, r, rp, plan.time_model);
            SpeedBound::new(cell, r, &line, SPEED_STEP, SPEED_HORIZON)
        })
        .collect();
    let tasks: Vec<u32> = plan.robots.iter().map(|rp| rp.tasks.len() as u32).collect();
    let start = Instant::now();
    let clock = || start.elapsed().as_secs_f64() * args.time_scale;
    let mut last_state = vec![MotionState::Idle; robots.len()];
    let mut welds = vec![0u32; robots.len()];
    let mut last_progress = (Instant::now(), -1.0f64);
    let mut counters = Counters { corrupt: 0, poses: 0, done: vec![false; robots.len()] };
    let mut finished_at: Option<f64> = None;
    let mut interrupted = false;
    let mut failure = None;
    let mut applied_ops: Vec<(u64, u64)> = Vec::new();
    // The safety core's cost per pose decision (ns), for the summary.
    let mut step_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let mut step_moved_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let mut lease_moved_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let op_sub = ice::operator_service(&node, &cell.name)
        .map_err(|e| anyhow::anyhow!("operator service: {e}"))?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("operator subscriber: {e:?}"))?;
    if recovered.last_seq > 0 {
        outbox.event_seq += 1;
        let line = serde_json::json!({
            "event": "recovered", "t": 0.0, "seq": outbox.event_seq, "wall_ns": wall_ns(),
            "prior_events": recovered.last_seq,
            "welds": cell.robots.iter().zip(&recovered.welds).map(|(r, w)| (r.id.clone(), serde_json::json!(w))).collect::<serde_json::Map<_, _>>(),
        });
        writeln!(outbox.log, "{line}")?;
        outbox.log.flush()?;
        eprintln!("[coordinator] recovered from {}: {line}", args.log.display());
    }
    // The key prefix of remote poses, formatted once.
    let pose_prefix = weldcell_proto::zen::robot_prefix(&cell.name);
    let mut last_pass = Instant::now();
    loop {
        let terminated = if args.busy_poll {
            // Until a wake-up (an agent's pose, the Zenoh waker's poke) or the tick is due. A
            // failed or interrupted try is no reason to stop, as a failed wait is not below;
            // Ctrl-C and SIGTERM are read once, after the spin (reading clears them), so the
            // tick bounds how long they wait.
            while listener.try_wait(|_| {}).unwrap_or(0) == 0 && last_pass.elapsed() < TICK {
                std::hint::spin_loop();
            }
            false
        } else {
            let woke = waitset.wait_and_process_once_with_timeout(
                |_| {
                    let _ = listener.try_wait(|_| {});
                    CallbackProgression::Continue
                },
                TICK,
            );
            matches!(woke, Ok(WaitSetRunResult::TerminationRequest))
        };
        last_pass = Instant::now();
        // An interrupted wait alone (SIGSTOP/SIGCONT) is no reason to stop: Ctrl-C and SIGTERM are.
        if terminated || iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            interrupted = true;
            break;
        }
        let now = clock();
        let mut any = false;
        // Every pose of this pass, from both transports, in arrival order per transport.
        let mut batch: Vec<(usize, bool, Result<PoseSample, ()>)> = Vec::new();
        // At most MAX_SAMPLES_PER_PASS per source and pass: a flooding peer cannot keep the
        // loop from its deadline tick; the rest waits in the transport's queue.
        for (k, sub) in subs.iter().enumerate() {
            for _ in 0..MAX_SAMPLES_PER_PASS {
                let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("receive: {e:?}"))? else {
                    break;
                };
                let p: PoseSample = *s;
                batch.push((k, false, p.verify().map(|_| p).map_err(|_| ())));
            }
        }
        if let Some((_, (_, zsub, _), _, _)) = &zen_in {
            for _ in 0..MAX_SAMPLES_PER_PASS * robots.len() {
                let Ok(s) = zsub.try_recv() else {
                    break;
                };
                // The key names the robot; a sample claiming another robot's id is rejected.
                let keyed =
                    weldcell_proto::zen::robot_of_pose_key(&pose_prefix, s.key_expr().as_str());
                match (PoseSample::decode(&s.payload().to_bytes()), keyed) {
                    (Ok(p), Some(kr)) if p.robot as usize == kr => {
                        match robots.iter().position(|&r| r == kr) {
                            Some(k) => batch.push((k, true, Ok(p))),
                            None => counters.corrupt += 1,
                        }
                    }
                    _ => counters.corrupt += 1,
                }
            }
        }
        let mut events = false;
        for (k, via_zenoh, p) in batch {
            let Ok(p) = p else {
                counters.corrupt += 1;
                continue;
            };
            if p.robot as usize != robots[k] {
                counters.corrupt += 1;
                continue;
            }
            any = true;
            counters.poses += 1;
            if core.session(robots[k]) != Some(p.session) {
                // The core decides whether this session may take the robot over.
                let out =
                    core.step(cell, Event::Joined { robot: robots[k], session: p.session }, now);
                // Addressed to the session the core follows now, this step's leases included.
                if outbox.sessions[k] != core.session(robots[k]) {
                    // A new agent session may listen on either transport: both, until its
                    // first accepted pose says which.
                    outbox.remote[k] = None;
                }
                outbox.sessions[k] = core.session(robots[k]);
                events |= !out.events.is_empty();
                outbox.apply(out, core.violations, None)?;
            }
            let state = MotionState::from_u8(p.state).unwrap_or(MotionState::Idle);
            last_state[k] = state;
            counters.done[k] = state == MotionState::Done;
            welds[k] = p.welds_done;
            let motion = match state {
                MotionState::Moving => Motion::Air,
                MotionState::AtJoint => Motion::AtJoint,
                _ => Motion::Idle,
            };
            let pose = Pose {
                session: p.session,
                seq: p.seq,
                t: p.t_ns as f64 * 1e-9,
                q: p.q,
                remaining: p.remaining,
                progress: p.progress,
                motion,
                v_plan: bounds[k].at(p.progress),
                welds: p.welds_done,
            };
            // A pose that moved: the core computes its geometry (else it reuses the last).
            let moved = !core.has_angles(robots[k], &p.q);
            let t_step = Instant::now();
            let before = core.rejected;
            let out = core.step_leases(cell, Event::Pose { robot: robots[k], pose }, now);
            let lease_ns = t_step.elapsed();
            if core.rejected == before && core.session(robots[k]) == Some(p.session) {
                // An accepted pose of the followed session: its agent listens there.
                outbox.remote[k] = Some(via_zenoh);
            }
            events |= !out.events.is_empty();
            // The leases go out first; the workpiece judgement (events only) follows.
            outbox.apply(out, core.violations, Some((robots[k], p.t_ns)))?;
            let t_judge = Instant::now();
            let judged = core.judge_deferred(cell);
            let ns = |d: Duration| d.as_nanos().min(u128::from(u32::MAX)) as u32;
            let step = ns(lease_ns + t_judge.elapsed());
            step_ns.push(step);
            if moved {
                step_moved_ns.push(step);
                lease_moved_ns.push(ns(lease_ns));
            }
            events |= !judged.events.is_empty();
            outbox.apply(judged, core.violations, None)?;
            if p.progress > last_progress.1 + 1e-9 {
                last_progress = (Instant::now(), p.progress);
            }
        }
        // Operator commands, from either transport, each applied once.
        let mut ops = Vec::new();
        while let Some(s) = op_sub.receive().map_err(|e| anyhow::anyhow!("receive: {e:?}"))? {
            let o: OperatorSample = *s;
            match o.verify() {
                Ok(()) => ops.push(o),
                Err(_) => counters.corrupt += 1,
            }
        }
        if let Some((_, _, _, zops)) = &zen_in {
            while let Ok(Some(s)) = zops.try_recv() {
                match OperatorSample::decode(&s.payload().to_bytes()) {
                    Ok(o) => ops.push(o),
                    Err(_) => counters.corrupt += 1,
                }
            }
        }
        for o in ops {
            let Some(command) = crate::core::OperatorCommand::from_wire(o.command) else {
                continue;
            };
            if applied_ops.contains(&(o.session, o.seq)) {
                continue;
            }
            applied_ops.push((o.session, o.seq));
            eprintln!("[coordinator] operator: {} at {now:.3} s", command.name());
            let out = core.step(cell, Event::Operator { command, seq: o.seq }, now);
            events |= !out.events.is_empty();
            outbox.apply(out, core.violations, None)?;
        }
        if core.paused() {
            // A paused cell makes no progress by design: not a stall.
            last_progress.0 = Instant::now();
        }
        if !any {
            let out = core.step(cell, Event::Tick, now);
            events |= !out.events.is_empty();
            outbox.apply(out, core.violations, None)?;
        }
        outbox.status(&core, &counters, &tasks, now, 0, events)?;
        if core.operator_stopped() {
            // Every robot got Stop in this pass; the cell ends below (End to every agent).
            break;
        }
        if last_state.iter().all(|s| *s == MotionState::Done) {
            finished_at = Some(now);
            break;
        }
        if last_progress.0.elapsed().as_secs_f64() > args.stall_timeout {
            let views: Vec<String> = robots
                .iter()
                .map(|&r| {
                    let v = core.view(r);
                    format!(
                        "{}: lease {:?}, waiting for {:?}, lost {}, stopped {}, motion {:?}, progress {:.3} s",
                        cell.robots[r].id, v.lease, v.waiting_for, v.lost, v.stopped, v.motion, v.progress
                    )
                })
                .collect();
            failure = Some(format!(
                "no robot made progress for {:.1} s (welds so far: {welds:?}; {}; rejected {:?}; clearance {:?})",
                args.stall_timeout,
                views.join("; "),
                core.rejected,
                core.now()
            ));
            break;
        }
    }
    // Tell every agent to stop: the cell is done (or interrupted, or failed).
    let now = clock();
    let stop = crate::core::Output {
        leases: robots.iter().map(|&r| (r, Lease::End)).collect(),
        events: Vec::new(),
    };
    let _ = outbox.apply(stop, core.violations, None);
    outbox.event_seq += 1;
    let wall = wall_ns();
    let end = serde_json::json!({
        "event": "end", "t": now, "seq": outbox.event_seq, "wall_ns": wall,
        "interrupted": interrupted, "failed": failure.is_some(),
    });
    let _ = writeln!(outbox.log, "{end}").and_then(|_| outbox.log.flush());
    let end = EventSample {
        event: EventKind::End as u8,
        robot: NONE,
        other: NONE,
        session: args.session,
        seq: outbox.event_seq,
        t_ns: (now * 1e9) as u64,
        wall_ns: wall,
        value: f64::NAN,
        limit: f64::NAN,
        count: u64::from(interrupted),
        ..Default::default()
    }
    .sealed();
    let _ = outbox.publish_event(end);
    let flags = ENDED | if interrupted { INTERRUPTED } else { 0 };
    let _ = outbox.status(&core, &counters, &tasks, now, flags, true);
    if let Some(f) = failure {
        anyhow::bail!(f);
    }
    Ok(RunSummary {
        welds,
        cell_time: finished_at.unwrap_or(now),
        d_safe: cell.process.d_safe,
        d_ws: cell.process.d_ws,
        waits: core.waits,
        wait_s: core.wait_time(finished_at.unwrap_or(now)),
        welds_interrupted: core.interrupted,
        violations: core.violations,
        min_robot_clearance: core.min_robot_clearance,
        min_gun_clearance: core.min_gun_clearance,
        min_workpiece_clearance: core.min_workpiece_clearance,
        corrupt: counters.corrupt,
        rejected: core.rejected.session
            + core.rejected.sequence
            + core.rejected.impossible
            + core.rejected.clock,
        poses: counters.poses,
        leases: outbox.leases_sent,
        interrupted,
        busy_poll: args.busy_poll,
        stopped_by_operator: core.operator_stopped(),
        step_ns: p50_p99(&mut step_ns),
        step_moved_ns: p50_p99(&mut step_moved_ns),
        lease_moved_ns: p50_p99(&mut lease_moved_ns),
        cpu_s: own_cpu_seconds(),
    })
}

/// Median and 99th percentile of `v` (0 for none).
fn p50_p99(v: &mut [u32]) -> (u64, u64) {
    v.sort_unstable();
    let q = |p: f64| v.get(((v.len() as f64 * p) as usize).min(v.len().saturating_sub(1)));
    (q(0.5).map_or(0, |&x| u64::from(x)), q(0.99).map_or(0, |&x| u64::from(x)))
}
