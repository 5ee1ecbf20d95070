//! What the monitor knows: the newest status, the recent events, a clearance history. Lossy
//! in what it keeps for drawing, exact in what it counts (the counts come from the
//! coordinator's cumulative counters; event sequence gaps are counted, not hidden).

use std::collections::VecDeque;
use std::fmt::Write;

use weldcell_proto::status::{
    ENDED, EventKind, EventSample, INTERRUPTED, NONE, OutReason, ReplanFailure, RobotState,
    StatusSample,
};

use crate::source::Msg;

/// Events kept for display.
pub const EVENTS_SHOWN: usize = 12;
/// Clearance samples kept for the sparkline.
pub const HISTORY: usize = 240;

/// The monitor's picture of the cell.
#[derive(Clone, Debug, Default)]
pub struct View {
    /// Robot ids, by index.
    pub ids: Vec<String>,
    /// The cell's name.
    pub cell: String,
    /// The newest status.
    pub status: Option<StatusSample>,
    /// The latest events (newest last), with receipt time (Unix ns).
    pub events: VecDeque<(u64, EventSample)>,
    /// Robot–robot clearance history (m), one per status received.
    pub history: VecDeque<f64>,
    /// Gun–gun clearance history (m), one per status received.
    pub gun_history: VecDeque<f64>,
    /// The cell's workpiece clearance for air moves, d_ws (m): the limit the coordinator
    /// judges each robot's workpiece clearance against.
    pub d_ws: f64,
    /// Highest event sequence number seen (per coordinator session).
    pub last_event_seq: u64,
    /// Events missed (sequence gaps).
    pub missed_events: u64,
    /// Violation events received.
    pub violation_events: u64,
    /// Largest delay (ns) from the coordinator logging a violation to its receipt here.
    pub max_violation_delay_ns: u64,
    /// Samples that failed their checks.
    pub corrupt: u64,
    /// Per robot index, why it is out of the cell, from its `robot_out` event (a robot out
    /// stays out for the rest of the run: the coordinator froze it).
    pub out: Vec<Option<OutReason>>,
    session: u64,
}

impl View {
    /// An empty view of cell `cell` with robots `ids` and workpiece clearance `d_ws` (m).
    pub fn new(cell: &str, ids: Vec<String>, d_ws: f64) -> View {
        View { cell: cell.to_string(), ids, d_ws, ..View::default() }
    }

    /// Takes one received sample.
    pub fn take(&mut self, at: u64, m: &Msg) {
        match m {
            Msg::Status(s) => {
                if self.status.is_some_and(|o| o.session == s.session && o.seq >= s.seq) {
                    return;
                }
                if s.session != self.session {
                    if self.session != 0 {
                        // Another coordinator: its robots out are its own to announce.
                        self.out.clear();
                    }
                    self.session = s.session;
                }
                self.status = Some(*s);
                for (h, d) in [
                    (&mut self.history, s.robot_clearance),
                    (&mut self.gun_history, s.gun_clearance),
                ] {
                    h.push_back(d);
                    while h.len() > HISTORY {
                        h.pop_front();
                    }
                }
            }
            Msg::Event(e) => {
                if e.session != self.session && self.status.is_none() {
                    self.session = e.session;
                }
                if e.seq <= self.last_event_seq {
                    return; // a repeat (history replay)
                }
                if self.last_event_seq > 0 && e.seq > self.last_event_seq + 1 {
                    self.missed_events += e.seq - self.last_event_seq - 1;
                }
                self.last_event_seq = e.seq;
                if e.event_kind() == Some(EventKind::RobotOut) {
                    let r = e.robot as usize;
                    if self.out.len() <= r {
                        self.out.resize(r + 1, None);
                    }
                    self.out[r] = Some(OutReason::from_u8(e.other));
                }
                if e.event_kind() == Some(EventKind::Violation) {
                    self.violation_events += 1;
                    self.max_violation_delay_ns =
                        self.max_violation_delay_ns.max(at.saturating_sub(e.wall_ns));
                }
                self.events.push_back((at, *e));
                while self.events.len() > EVENTS_SHOWN {
                    self.events.pop_front();
                }
            }
            Msg::Pose(_) => {}
        }
    }

    /// The run ended (the coordinator said so).
    pub fn ended(&self) -> bool {
        self.status.is_some_and(|s| s.flags & ENDED != 0)
    }

    /// Why robot `r` is out of the cell, if it is (its `robot_out` event was received).
    pub fn out_reason(&self, r: usize) -> Option<OutReason> {
        self.out.get(r).copied().flatten()
    }

    /// Robot `r`'s state as shown: "out (lost)", "out (retired)" for a robot out of the
    /// cell, else the state of the newest status.
    pub fn state_name(&self, r: usize) -> String {
        match self.out_reason(r) {
            Some(why) => format!("out ({})", why.name()),
            None => self
                .status
                .and_then(|s| s.robots.get(r).and_then(|x| RobotState::from_u8(x.state)))
                .map_or("?", RobotState::name)
                .to_string(),
        }
    }

    /// A robot's id; 255 (none) in the `other` of a violation is the workpiece.
    fn id(&self, r: u8) -> String {
        if r == NONE {
            "workpiece".into()
        } else {
            self.ids.get(r as usize).cloned().unwrap_or_else(|| format!("#{r}"))
        }
    }

    /// One event as a line.
    pub fn event_line(&self, e: &EventSample) -> String {
        let t = e.t_ns as f64 * 1e-9;
        let name = e.event_kind().map_or("?", EventKind::name);
        let mut s = format!("{t:8.2} s  #{:<5} {name:<16}", e.seq);
        match e.event_kind() {
            Some(EventKind::Violation) => {
                let _ = write!(
                    s,
                    " {} – {}: {:.3} m < {:.3} m",
                    self.id(e.robot),
                    self.id(e.other),
                    e.value,
                    e.limit
                );
            }
            Some(EventKind::ViolationEnd) => {
                let _ = write!(
                    s,
                    " {} – {}: smallest {:.3} m",
                    self.id(e.robot),
                    self.id(e.other),
                    e.value
                );
            }
            Some(EventKind::WaitStart) => {
                let _ = write!(
                    s,
                    " {} waits for {} at {:.3} m",
                    self.id(e.robot),
                    self.id(e.other),
                    e.value
                );
            }
            Some(EventKind::WeldDone) => {
                let _ = write!(s, " {} weld {}", self.id(e.robot), e.count);
            }
            Some(EventKind::Deadlock | EventKind::End) => {}
            Some(EventKind::RobotOut) => {
                let why = OutReason::from_u8(e.other).name();
                let _ = write!(s, " {} out ({why}), plan v{}", self.id(e.robot), e.count);
            }
            Some(EventKind::Replanned) => {
                let _ = write!(
                    s,
                    " plan v{} in force: {} welds moved, {:.2} s (planner {:.2} s)",
                    e.count, e.other, e.value, e.limit
                );
            }
            Some(EventKind::ReplanFailed) => {
                let why = ReplanFailure::from_u8(e.other).name();
                let _ = write!(s, " no plan v{}: {why}", e.count);
            }
            Some(EventKind::Operator) => {
                // `other` holds the command; a retire names its robot.
                let c = weldcell_proto::wire::OperatorCommand::from_wire(u32::from(e.other));
                let _ = write!(s, " {}", c.map_or("?", |c| c.name()));
                if let Some(r) = c.and_then(|c| c.robot()) {
                    let _ = write!(s, " {}", self.id(r.min(254) as u8));
                }
            }
            _ if e.robot == NONE => {}
            _ => {
                let _ = write!(s, " {}", self.id(e.robot));
            }
        }
        s
    }

    /// The snapshot as plain text (`monitor --once`).
    pub fn text(&self) -> String {
        let mut o = String::new();
        let Some(s) = &self.status else {
            let _ = writeln!(o, "cell {}: no status received", self.cell);
            return o;
        };
        let phase = if s.flags & INTERRUPTED != 0 {
            "interrupted"
        } else if s.flags & ENDED != 0 {
            "ended"
        } else {
            "running"
        };
        let _ = writeln!(
            o,
            "cell {} — coordinator session id {:016x}, t = {:.2} s, {phase}",
            self.cell,
            s.session,
            s.t_ns as f64 * 1e-9
        );
        let _ = writeln!(
            o,
            "{:<8} {:<13} {:>7} {:<5} {:>5} {:>11}",
            "robot", "state", "welds", "lease", "speed", "workpiece"
        );
        for r in 0..s.n_robots as usize {
            let x = &s.robots[r];
            let state = self.state_name(r);
            let lease = match x.lease {
                0 => "go",
                1 => "hold",
                2 => "stop",
                _ => "-",
            };
            let wp = if x.workpiece_clearance.is_finite() {
                format!("{:.4} m", x.workpiece_clearance)
            } else {
                "-".into()
            };
            let _ = writeln!(
                o,
                "{:<8} {:<13} {:>7} {:<5} {:>5.2} {:>11}",
                self.id(r as u8),
                state,
                format!("{}/{}", x.welds, x.tasks),
                lease,
                x.speed,
                wp
            );
        }
        let _ = writeln!(
            o,
            "clearance robot–robot {:.3} m, gun–gun {:.3} m (d_safe {:.3} m, margin {:.3} m); smallest {:.3} / {:.3} m",
            s.robot_clearance,
            s.gun_clearance,
            s.d_safe,
            s.margin,
            s.min_robot_clearance,
            s.min_gun_clearance
        );
        let _ = writeln!(
            o,
            "violations {}, waits {}, events {}, rejected {}, corrupt {}, poses {}, refused by access control {}",
            s.violations, s.waits, s.events, s.rejected, s.corrupt, s.poses, s.acl_denied
        );
        if !self.events.is_empty() {
            let _ = writeln!(o, "last events:");
            for (_, e) in &self.events {
                let _ = writeln!(o, "  {}", self.event_line(e));
            }
        }
        o
    }

    /// The snapshot as JSON (`monitor --once --json`).
    pub fn json(&self) -> serde_json::Value {
        let Some(s) = &self.status else {
            return serde_json::json!({"cell": self.cell, "status": null});
        };
        let num =
            |v: f64| if v.is_finite() { serde_json::json!(v) } else { serde_json::Value::Null };
        let robots: Vec<_> = (0..s.n_robots as usize)
            .map(|r| {
                let x = &s.robots[r];
                serde_json::json!({
                    "id": self.id(r as u8),
                    "state": RobotState::from_u8(x.state).map_or("?", RobotState::name),
                    "out": self.out_reason(r).map(OutReason::name),
                    "welds": x.welds, "tasks": x.tasks, "lease": x.lease, "speed": x.speed,
                    "workpiece_clearance_m": num(x.workpiece_clearance),
                    "progress_s": x.progress, "remaining_s": x.remaining,
                })
            })
            .collect();
        serde_json::json!({
            "cell": self.cell,
            "session": s.session,
            "t_s": s.t_ns as f64 * 1e-9,
            "ended": s.flags & ENDED != 0,
            "interrupted": s.flags & INTERRUPTED != 0,
            "robots": robots,
            "robot_clearance_m": num(s.robot_clearance),
            "gun_clearance_m": num(s.gun_clearance),
            "min_robot_clearance_m": num(s.min_robot_clearance),
            "min_gun_clearance_m": num(s.min_gun_clearance),
            "d_safe_m": s.d_safe,
            "violations": s.violations,
            "waits": s.waits,
            "events": s.events,
            "rejected": s.rejected,
            "corrupt": s.corrupt,
            "poses": s.poses,
            "acl_denied": s.acl_denied,
            "violation_events_seen": self.violation_events,
            "missed_events": self.missed_events,
            "max_violation_delay_ms": self.max_violation_delay_ns as f64 * 1e-6,
            "last_events": self.events.iter().map(|(_, e)| self.event_line(e)).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use weldcell_proto::wire::OperatorCommand;

    #[test]
    fn an_operator_event_names_its_command_and_a_retire_its_robot() {
        let v = View::new("cell", vec!["r1".into(), "r2".into()], 0.01);
        let line = |c: OperatorCommand| {
            let e = EventSample {
                event: EventKind::Operator as u8,
                robot: c.robot().map_or(NONE, |r| r as u8),
                other: c.wire() as u8,
                ..Default::default()
            };
            v.event_line(&e)
        };
        assert!(
            line(OperatorCommand::Retire(0)).ends_with(" retire r1"),
            "{}",
            line(OperatorCommand::Retire(0))
        );
        assert!(line(OperatorCommand::Retire(1)).ends_with(" retire r2"));
        assert!(line(OperatorCommand::Pause).ends_with(" pause"));
    }
}
