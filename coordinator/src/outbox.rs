//! Where the coordinator's output goes: the event log, the event service, the leases and the
//! status, over iceoryx2 and Zenoh.

use std::io::Write;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use weldcell_model::Cell;
use weldcell_proto::status::{
    EventSample, MAX_ROBOTS, NONE, RobotState, RobotStatus, StatusSample, wall_ns,
};
use weldcell_proto::wire::LeaseSample;

use weldcell_safety::{Core, Lease, Motion};
use weldcell_transport::{IceResult, ZenohResult};

use crate::CoordinatorError;
use crate::event_log::*;

pub(crate) type IcePub<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;

/// Where the coordinator's output goes: the event log first (flushed), then the event service
/// on iceoryx2 and Zenoh, the leases, and the status for monitors.
pub(crate) struct Outbox<'a> {
    pub(crate) cell: &'a Cell,
    pub(crate) session: u64,
    pub(crate) robots: Vec<usize>,
    pub(crate) log: std::fs::File,
    /// Where `log` is, for its errors.
    pub(crate) log_path: &'a std::path::Path,
    pub(crate) events: IcePub<EventSample>,
    pub(crate) status: IcePub<StatusSample>,
    pub(crate) leases: Vec<IcePub<LeaseSample>>,
    /// Notified after each lease to the robot (its agent may wait on it).
    pub(crate) leased: Vec<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    pub(crate) zen: Option<ZenOut>,
    pub(crate) event_seq: u64,
    pub(crate) lease_seq: Vec<u64>,
    pub(crate) sessions: Vec<Option<u64>>,
    /// Per robot, whether its agent's accepted poses come over Zenoh (`Some(true)`) or
    /// iceoryx2 (`Some(false)`); its leases go out on that transport only (both until known),
    /// so a local robot's leases cost no Zenoh put and its wake-up competes with no Zenoh
    /// thread.
    pub(crate) remote: Vec<Option<bool>>,
    pub(crate) leases_sent: u64,
    pub(crate) status_seq: u64,
    pub(crate) last_status: Option<Instant>,
    /// Version of the plan in force, named in every lease.
    pub(crate) plan_version: u32,
}

pub(crate) struct ZenOut {
    pub(crate) leases: Vec<zenoh::pubsub::Publisher<'static>>,
    pub(crate) events: zenoh::pubsub::Publisher<'static>,
    pub(crate) status: zenoh::pubsub::Publisher<'static>,
}

impl Outbox<'_> {
    /// Writes `out` down and sends it. `decided_on`: the robot and pose time (`t_ns`) this
    /// step judged, if it judged a pose; that robot's lease carries the pose's time as its
    /// basis, a Go's as its expiry basis and a Hold's or Stop's as the decision's reference
    /// (the agent matches its round trips on it).
    pub(crate) fn apply(
        &mut self,
        out: weldcell_safety::Output,
        violations: u64,
        decided_on: Option<(usize, u64)>,
    ) -> Result<(), CoordinatorError> {
        if !out.events.is_empty() {
            let wall = wall_ns();
            let mut samples = Vec::with_capacity(out.events.len());
            for e in &out.events {
                self.event_seq += 1;
                write_record(&mut self.log, &log_record(self.cell, self.event_seq, wall, e))
                    .map_err(CoordinatorError::log_io(self.log_path))?;
                samples.push(event_sample(self.session, self.event_seq, wall, violations, e));
            }
            // Written down before anyone is told.
            self.log.flush().map_err(CoordinatorError::log_io(self.log_path))?;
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
                plan_version: self.plan_version,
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

    /// Writes one record to the event log and flushes it, then publishes `sample` as its
    /// live event (events the core does not raise: a robot out, a replan). `sample` has the
    /// kind's fields; the session, event number, times and CRC are filled in here, the same
    /// as the record's.
    pub(crate) fn log(
        &mut self,
        event: weldcell_proto::event_log::LogEvent,
        sample: EventSample,
    ) -> Result<(), CoordinatorError> {
        self.event_seq += 1;
        let wall = wall_ns();
        let t = event.t();
        let record =
            weldcell_proto::event_log::LogRecord { event, seq: self.event_seq, wall_ns: wall };
        tracing::info!("[coordinator] {}", serde_json::to_string(&record).unwrap_or_default());
        write_record(&mut self.log, &record)
            .and_then(|_| self.log.flush())
            .map_err(CoordinatorError::log_io(self.log_path))?;
        // Written down before anyone is told.
        let s = EventSample {
            session: self.session,
            seq: self.event_seq,
            t_ns: (t.max(0.0) * 1e9) as u64,
            wall_ns: wall,
            ..sample
        }
        .sealed();
        self.publish_event(s)
    }

    pub(crate) fn publish_event(&mut self, s: EventSample) -> Result<(), CoordinatorError> {
        publish(&self.events, None, self.zen.as_ref().map(|z| &z.events), s, s.encode())
    }

    /// Publishes the status at most every `period` (always when `force`).
    pub(crate) fn status(
        &mut self,
        core: &Core,
        c: &Counters,
        tasks: &[u32],
        now: f64,
        flags: u16,
        force: bool,
    ) -> Result<(), CoordinatorError> {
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
            acl_denied: weldcell_transport::zen::acl_denials(),
            ..Default::default()
        };
        for r in 0..self.cell.robots.len().min(MAX_ROBOTS) {
            let v = core.view(r);
            let k = self.robots.iter().position(|&x| x == r);
            let state = if !v.joined {
                RobotState::Idle
            } else if v.lost && !v.retired {
                // A retired robot's agent is alive: stopped, not lost.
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
pub(crate) struct Waker {
    pub(crate) stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    pub(crate) thread: Option<std::thread::JoinHandle<()>>,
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
pub(crate) fn pose_basis(decided_on: Option<(usize, u64)>, r: usize) -> u64 {
    decided_on.filter(|&(x, _)| x == r).map_or(0, |(_, t)| t)
}

/// One sample out on iceoryx2 (its listeners woken through `notify`, before anything else
/// goes out) and, when the cell serves Zenoh, in its encoding there.
pub(crate) fn publish<T: std::fmt::Debug + ZeroCopySend + Copy>(
    ice: &IcePub<T>,
    notify: Option<&iceoryx2::port::notifier::Notifier<ipc::Service>>,
    zen: Option<&zenoh::pubsub::Publisher<'static>>,
    s: T,
    encoded: Vec<u8>,
) -> Result<(), CoordinatorError> {
    use zenoh::Wait;
    ice.loan_uninit().ice("loan")?.write_payload(s).send().ice("send")?;
    if let Some(n) = notify {
        let _ = n.notify();
    }
    if let Some(z) = zen {
        z.put(encoded).wait().zenoh("zenoh put")?;
    }
    Ok(())
}

/// This process's CPU time (user + system, all threads) from /proc/self/stat, in seconds
/// (clock ticks of 10 ms, Linux's USER_HZ); NaN where that cannot be read.
pub(crate) fn own_cpu_seconds() -> f64 {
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

/// Counters of the adapter.
pub(crate) struct Counters {
    pub(crate) corrupt: u64,
    pub(crate) poses: u64,
    pub(crate) done: Vec<bool>,
}

/// How often the status goes out (wall clock), besides after every event.
pub const STATUS_PERIOD: Duration = Duration::from_millis(10);
