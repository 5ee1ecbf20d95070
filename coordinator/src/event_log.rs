//! The append-only event log: each cell event as a JSON line and as its wire sample, and
//! recovery of an earlier coordinator's progress from the log.

use weldcell_model::Cell;
use weldcell_proto::event_log::{LogEvent, LogRecord, parse_log};
use weldcell_proto::status::{EventKind, EventSample, NONE, OutReason, ReplanFailure};

use weldcell_safety::CellEvent;

use crate::CoordinatorError;
use crate::replan::ReplanRecord;

/// The log's record of core event `e`, number `seq`, written at `wall` (Unix ns).
pub(crate) fn log_record(cell: &Cell, seq: u64, wall: u64, e: &CellEvent) -> LogRecord {
    let id = |r: usize| cell.robots[r].id.clone();
    let other = |b: Option<usize>| b.map(id).unwrap_or_else(|| "workpiece".into());
    let event = match *e {
        CellEvent::Violation { a, b, distance, limit, t } => LogEvent::Violation {
            t,
            robot: id(a),
            other: other(b),
            distance_m: distance,
            limit_m: limit,
        },
        CellEvent::ViolationEnd { a, b, min_distance, t } => LogEvent::ViolationEnd {
            t,
            robot: id(a),
            other: other(b),
            min_distance_m: min_distance,
        },
        CellEvent::WaitStart { robot, for_robot, clearance, reason, remaining, t } => {
            LogEvent::WaitStart {
                t,
                robot: id(robot),
                for_robot: id(for_robot),
                clearance_m: clearance.is_finite().then_some(clearance),
                reason: reason.name().to_string(),
                remaining_s: remaining.0,
                other_remaining_s: remaining.1,
            }
        }
        CellEvent::WaitEnd { robot, t } => LogEvent::WaitEnd { t, robot: id(robot) },
        CellEvent::AgentLost { robot, t } => LogEvent::AgentLost { t, robot: id(robot) },
        CellEvent::AgentJoined { robot, t } => LogEvent::AgentJoined { t, robot: id(robot) },
        CellEvent::Deadlock { t } => LogEvent::Deadlock { t },
        CellEvent::WeldDone { robot, welds, t } => {
            LogEvent::WeldDone { t, robot: id(robot), welds }
        }
        CellEvent::WeldInterrupted { robot, weld, t } => {
            LogEvent::WeldInterrupted { t, robot: id(robot), weld }
        }
        CellEvent::Untrusted { robot, reason, t } => {
            LogEvent::Untrusted { t, robot: id(robot), reason: reason.to_string() }
        }
        CellEvent::Operator { command, seq, t } => LogEvent::Operator {
            t,
            command: command.name().to_string(),
            robot: command.robot().filter(|&r| r < cell.robots.len()).map(id),
            command_seq: seq,
        },
    };
    LogRecord { event, seq, wall_ns: wall }
}

/// Appends `record` to the log as one JSON line (not flushed).
pub(crate) fn write_record(
    log: &mut impl std::io::Write,
    record: &LogRecord,
) -> std::io::Result<()> {
    let line = serde_json::to_string(record).map_err(std::io::Error::other)?;
    writeln!(log, "{line}")
}

/// The event's wire sample.
pub(crate) fn event_sample(
    session: u64,
    seq: u64,
    wall: u64,
    violations: u64,
    e: &CellEvent,
) -> EventSample {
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
            // A retire's robot also in `robot`; `other` is the command's wire value.
            let robot = command.robot().map_or(NONE, idx);
            (EventKind::Operator, robot, command.wire() as u8, *t, f64::NAN, f64::NAN, *seq)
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

/// The live sample of a `robot_out` record: `robot` out for `why` (`lost`, `retired`), the
/// plan `version` in force from now on. [`Outbox::log`](crate::outbox::Outbox::log) fills in
/// the session, number, times and CRC.
pub(crate) fn robot_out_sample(robot: usize, why: &str, version: u32) -> EventSample {
    EventSample {
        event: EventKind::RobotOut as u8,
        robot: robot.min(254) as u8,
        other: OutReason::from_name(why) as u8,
        value: f64::NAN,
        limit: f64::NAN,
        count: u64::from(version),
        ..Default::default()
    }
}

/// The live sample of a `replanned` record: the version in force, the welds it moved (at
/// most 254 in the byte), robot out → plan in force and the planner process (s, wall).
pub(crate) fn replanned_sample(r: &ReplanRecord) -> EventSample {
    EventSample {
        event: EventKind::Replanned as u8,
        robot: NONE,
        other: r.moved.min(254) as u8,
        value: r.took_s,
        limit: r.planner_s,
        count: u64::from(r.version),
        ..Default::default()
    }
}

/// The live sample of a `replan_failed` record: the version asked for and why.
pub(crate) fn replan_failed_sample(version: u32, why: ReplanFailure) -> EventSample {
    EventSample {
        event: EventKind::ReplanFailed as u8,
        robot: NONE,
        other: why as u8,
        value: f64::NAN,
        limit: f64::NAN,
        count: u64::from(version),
        ..Default::default()
    }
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
pub fn recover(cell: &Cell, log: &std::path::Path) -> Result<Recovered, CoordinatorError> {
    let mut out = Recovered { last_seq: 0, welds: vec![0; cell.robots.len()] };
    let Ok(text) = std::fs::read_to_string(log) else { return Ok(out) };
    let records = parse_log(&text)
        .map_err(|error| CoordinatorError::Log { path: log.to_path_buf(), error })?;
    for rec in records {
        out.last_seq = out.last_seq.max(rec.seq);
        if let LogEvent::WeldDone { robot, welds, .. } = &rec.event
            && let Some(r) = cell.robots.iter().position(|x| &x.id == robot)
        {
            out.welds[r] = out.welds[r].max(*welds);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_out_and_a_replan_go_out_in_the_fields_their_kinds_document() {
        let s = robot_out_sample(1, "lost", 2);
        assert_eq!(
            (s.event_kind(), s.robot, s.other, s.count),
            (Some(EventKind::RobotOut), 1, 1, 2)
        );
        assert_eq!(robot_out_sample(0, "retired", 3).other, OutReason::Retired as u8);
        assert_eq!(robot_out_sample(0, "melted", 3).other, OutReason::Other as u8);
        let r = ReplanRecord {
            version: 2,
            reason: "r1 lost at 3.00 s".into(),
            at: 3.0,
            took_s: 0.6,
            planner_s: 0.4,
            compute_s: 0.2,
            moved: 300,
            welds: Vec::new(),
        };
        let s = replanned_sample(&r);
        assert_eq!(
            (s.event_kind(), s.robot, s.other, s.count),
            (Some(EventKind::Replanned), NONE, 254, 2)
        );
        assert_eq!((s.value, s.limit), (0.6, 0.4));
        let s = replan_failed_sample(3, ReplanFailure::PlanRejected);
        assert_eq!(
            (s.event_kind(), s.robot, s.other, s.count),
            (Some(EventKind::ReplanFailed), NONE, 4, 3)
        );
        assert!(s.value.is_nan() && s.limit.is_nan());
    }
}
