//! The event log, `events.jsonl`: one JSON object per line, append-only, flushed before the
//! event goes anywhere else. Each line is a [`LogRecord`]: the event's fields, tagged by its
//! kind in the `"event"` field (the names of [`crate::status::EventKind::name`]), then `seq`
//! (the coordinator's event number, increasing by one) and `wall_ns` (Unix time of writing).
//! Robots are named by their cell id; `other` is a robot id or `"workpiece"`; times `t` are
//! seconds of cell time; distances are metres.
//!
//! The coordinator writes these, and everything that reads a log (its own recovery, the
//! monitors, `weldcell report`, the tests) reads them back as these types; a stock JSON reader
//! (the Python client) reads the same fields by name.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One event of a cell, by kind.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum LogEvent {
    /// Two robots (or a robot and the workpiece) came under their limit: an episode starts.
    Violation {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// The other robot, or `"workpiece"`.
        other: String,
        /// Their clearance (m).
        distance_m: f64,
        /// The limit it broke: d_safe, or d_ws for the workpiece (m).
        limit_m: f64,
    },
    /// The episode ended: they are back above the limit.
    ViolationEnd {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// The other robot, or `"workpiece"`.
        other: String,
        /// The smallest clearance of the episode (m).
        min_distance_m: f64,
    },
    /// A robot is held to let another pass.
    WaitStart {
        /// Cell time (s).
        t: f64,
        /// The robot that waits.
        robot: String,
        /// The robot it waits for.
        #[serde(rename = "for")]
        for_robot: String,
        /// Their clearance when the wait began (m); `null` where no clearance was known yet
        /// (a planned wait before both robots reported).
        clearance_m: Option<f64>,
        /// Why this robot yields: `closing`, `less_remaining`, `swap`, `planned` or `cycle`.
        reason: String,
        /// Its remaining planned work (s).
        remaining_s: f64,
        /// The other's remaining planned work (s).
        other_remaining_s: f64,
    },
    /// The wait ended.
    WaitEnd {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
    },
    /// A robot's agent fell silent past its deadline: the robot is held.
    AgentLost {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
    },
    /// An agent session took a robot over.
    AgentJoined {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
    },
    /// The robots could not be separated: both are stopped.
    Deadlock {
        /// Cell time (s).
        t: f64,
    },
    /// A robot finished a weld.
    WeldDone {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// Its welds done so far.
        welds: u32,
    },
    /// A weld was cut off mid-dwell: neither counted nor redone.
    WeldInterrupted {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// Which of its welds (1-based).
        weld: u32,
    },
    /// A robot's poses are not trusted (its clock, an impossible speed): it is held.
    Untrusted {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// Why: `clock` (its clock runs off ours) or `impossible_motion`.
        reason: String,
    },
    /// An operator command was applied.
    Operator {
        /// Cell time (s).
        t: f64,
        /// `pause`, `resume`, `stop` or `retire`.
        command: String,
        /// The robot a `retire` takes out of the cell.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        robot: Option<String>,
        /// The command's sequence number.
        command_seq: u64,
    },
    /// A coordinator restarted within the run and took over from the log.
    Recovered {
        /// Cell time (s).
        t: f64,
        /// Events the log held before.
        prior_events: u64,
        /// Welds done, by robot id, as the log had them.
        welds: BTreeMap<String, u32>,
    },
    /// A robot is out of the cell: frozen where it was last seen, every robot held, a plan
    /// of the next version asked for.
    RobotOut {
        /// Cell time (s).
        t: f64,
        /// The robot.
        robot: String,
        /// `lost` or `retired`.
        why: String,
        /// Its last known configuration (rad).
        q: [f64; 6],
        /// The plan version asked for.
        version: u32,
    },
    /// A plan of a new version is in force (handed to the agents).
    Replanned {
        /// Cell time (s).
        t: f64,
        /// The new version.
        version: u32,
        /// Why it was asked for.
        reason: String,
        /// From the robot going out to the plan in force (s of cell time).
        took_s: f64,
        /// Welds per robot id in the new plan.
        welds: BTreeMap<String, u32>,
        /// Joints the new plan leaves out, with the reasons.
        left_out: Vec<(String, String)>,
    },
    /// No plan of the asked version came: every robot stays held and the cell ends.
    ReplanFailed {
        /// Cell time (s).
        t: f64,
        /// The version asked for.
        version: u32,
        /// Why.
        why: String,
    },
    /// The cell ended.
    End {
        /// Cell time (s).
        t: f64,
        /// Ended by Ctrl-C.
        interrupted: bool,
        /// Ended by a failure.
        failed: bool,
    },
}

/// One line of the event log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogRecord {
    /// The event.
    #[serde(flatten)]
    pub event: LogEvent,
    /// The coordinator's event number.
    pub seq: u64,
    /// Unix time of writing (ns).
    pub wall_ns: u64,
}

impl LogEvent {
    /// Its kind's name (the `"event"` field).
    pub fn name(&self) -> &'static str {
        match self {
            LogEvent::Violation { .. } => "violation",
            LogEvent::ViolationEnd { .. } => "violation_end",
            LogEvent::WaitStart { .. } => "wait_start",
            LogEvent::WaitEnd { .. } => "wait_end",
            LogEvent::AgentLost { .. } => "agent_lost",
            LogEvent::AgentJoined { .. } => "agent_joined",
            LogEvent::Deadlock { .. } => "deadlock",
            LogEvent::WeldDone { .. } => "weld_done",
            LogEvent::WeldInterrupted { .. } => "weld_interrupted",
            LogEvent::Untrusted { .. } => "untrusted",
            LogEvent::Operator { .. } => "operator",
            LogEvent::Recovered { .. } => "recovered",
            LogEvent::RobotOut { .. } => "robot_out",
            LogEvent::Replanned { .. } => "replanned",
            LogEvent::ReplanFailed { .. } => "replan_failed",
            LogEvent::End { .. } => "end",
        }
    }

    /// Cell time of the event (s).
    pub fn t(&self) -> f64 {
        match self {
            LogEvent::Violation { t, .. }
            | LogEvent::ViolationEnd { t, .. }
            | LogEvent::WaitStart { t, .. }
            | LogEvent::WaitEnd { t, .. }
            | LogEvent::AgentLost { t, .. }
            | LogEvent::AgentJoined { t, .. }
            | LogEvent::Deadlock { t }
            | LogEvent::WeldDone { t, .. }
            | LogEvent::WeldInterrupted { t, .. }
            | LogEvent::Untrusted { t, .. }
            | LogEvent::Operator { t, .. }
            | LogEvent::Recovered { t, .. }
            | LogEvent::RobotOut { t, .. }
            | LogEvent::Replanned { t, .. }
            | LogEvent::ReplanFailed { t, .. }
            | LogEvent::End { t, .. } => *t,
        }
    }

    /// The robot the event is about, if one.
    pub fn robot(&self) -> Option<&str> {
        match self {
            LogEvent::Violation { robot, .. }
            | LogEvent::ViolationEnd { robot, .. }
            | LogEvent::WaitStart { robot, .. }
            | LogEvent::WaitEnd { robot, .. }
            | LogEvent::AgentLost { robot, .. }
            | LogEvent::AgentJoined { robot, .. }
            | LogEvent::WeldDone { robot, .. }
            | LogEvent::WeldInterrupted { robot, .. }
            | LogEvent::Untrusted { robot, .. }
            | LogEvent::RobotOut { robot, .. } => Some(robot),
            LogEvent::Operator { robot, .. } => robot.as_deref(),
            _ => None,
        }
    }
}

/// Why an event log cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("line {line}: not an event ({source})")]
pub struct LogError {
    /// The line (1-based).
    pub line: usize,
    /// What the JSON reader said.
    pub source: serde_json::Error,
}

/// The records of an event log's text, in order. A torn last line (a crash mid-write, no
/// newline after it) is skipped; any other line that is not an event is an error naming it.
pub fn parse_log(text: &str) -> Result<Vec<LogRecord>, LogError> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str(line) {
            Ok(r) => out.push(r),
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => break,
            Err(source) => return Err(LogError { line: i + 1, source }),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::EventKind;

    /// One event of every kind.
    fn every_kind() -> Vec<LogEvent> {
        let r = || "r1".to_string();
        vec![
            LogEvent::Violation {
                t: 1.0,
                robot: r(),
                other: "r2".into(),
                distance_m: 0.1,
                limit_m: 0.15,
            },
            LogEvent::ViolationEnd {
                t: 1.0,
                robot: r(),
                other: "workpiece".into(),
                min_distance_m: 0.01,
            },
            LogEvent::WaitStart {
                t: 1.0,
                robot: r(),
                for_robot: "r2".into(),
                clearance_m: Some(0.3),
                reason: "closing".into(),
                remaining_s: 3.0,
                other_remaining_s: 4.0,
            },
            LogEvent::WaitEnd { t: 1.0, robot: r() },
            LogEvent::AgentLost { t: 1.0, robot: r() },
            LogEvent::AgentJoined { t: 1.0, robot: r() },
            LogEvent::Deadlock { t: 1.0 },
            LogEvent::WeldDone { t: 1.0, robot: r(), welds: 3 },
            LogEvent::WeldInterrupted { t: 1.0, robot: r(), weld: 4 },
            LogEvent::Untrusted { t: 1.0, robot: r(), reason: "clock".into() },
            LogEvent::Operator { t: 1.0, command: "pause".into(), robot: None, command_seq: 7 },
            LogEvent::Operator {
                t: 1.0,
                command: "retire".into(),
                robot: Some(r()),
                command_seq: 8,
            },
            LogEvent::Recovered { t: 0.0, prior_events: 9, welds: BTreeMap::from([(r(), 2)]) },
            LogEvent::RobotOut {
                t: 1.5,
                robot: r(),
                why: "retired".into(),
                q: [0.1, -0.2, 0.3, 0.0, 1.0, -1.0],
                version: 2,
            },
            LogEvent::Replanned {
                t: 1.9,
                version: 2,
                reason: "r1 retired at 1.50 s".into(),
                took_s: 0.6,
                welds: BTreeMap::from([(r(), 0), ("r2".into(), 9)]),
                left_out: vec![("j7".into(), "unreachable".into())],
            },
            LogEvent::ReplanFailed { t: 2.0, version: 3, why: "the planner failed".into() },
            LogEvent::End { t: 2.0, interrupted: false, failed: false },
        ]
    }

    #[test]
    fn every_kind_round_trips_under_its_name_the_samples_share() {
        for (i, event) in every_kind().into_iter().enumerate() {
            let rec = LogRecord { event, seq: i as u64 + 1, wall_ns: 42 };
            let line = serde_json::to_string(&rec).unwrap();
            let v: serde_json::Value = serde_json::from_str(&line).unwrap();
            // The tag serde writes is the name the code reads, and the event samples' name.
            assert_eq!(v["event"], rec.event.name(), "{line}");
            assert_eq!(v["seq"], i as u64 + 1);
            if rec.event.name() != "recovered" {
                assert!(EventKind::from_name(rec.event.name()).is_some(), "{line}");
            }
            assert_eq!(parse_log(&format!("{line}\n")).unwrap(), vec![rec]);
        }
        // A torn last line is skipped; a bad line before the end is named.
        assert_eq!(parse_log("{\"event\":\"deadl").unwrap(), vec![]);
        assert_eq!(parse_log("nope\n{}\n").unwrap_err().line, 1);
    }
}
