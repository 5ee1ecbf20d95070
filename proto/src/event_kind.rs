//! The kinds of cell event an [`EventSample`](crate::status::EventSample) carries, and the
//! codes some kinds put in its `other` byte: why a robot is out ([`OutReason`]) and why a
//! replan failed ([`ReplanFailure`]). Numbers are part of the wire: new kinds and codes are
//! appended, existing ones never renumbered.

/// A cell event's kind.
///
/// Each variant's doc names the sample fields it uses (docs/protocol.md has the full
/// table). For the kinds of a robot out and a replan (a field not named: `robot` and `other`
/// 255, `value` and `limit` NaN):
/// - `robot_out`: `robot` the robot, `other` why ([`OutReason`]), `count` the plan version
///   in force from then on (one up under a replan, the same under `--on-loss hold`).
/// - `replanned`: `other` the welds the new plan moved from a robot out to one still
///   working (at most 254), `value` robot out → plan in force (s, wall), `limit` of which
///   the planner process (s, wall), `count` the new plan version.
/// - `replan_failed`: `other` why ([`ReplanFailure`]), `count` the plan version asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum EventKind {
    /// A violation episode started.
    Violation = 1,
    /// A violation episode ended.
    ViolationEnd = 2,
    /// A robot started waiting for another.
    WaitStart = 3,
    /// A robot resumed.
    WaitEnd = 4,
    /// An agent was lost.
    AgentLost = 5,
    /// An agent joined (or came back).
    AgentJoined = 6,
    /// The robots deadlocked; both stopped.
    Deadlock = 7,
    /// A weld was completed.
    WeldDone = 8,
    /// A weld was cut off mid-dwell.
    WeldInterrupted = 9,
    /// The run ended (every robot got Stop).
    End = 10,
    /// A robot's poses are rejected as untrustworthy (count: 0 impossible motion, 1 clock).
    Untrusted = 11,
    /// An operator command was applied (other: 1 pause, 2 resume, 3 stop; count: its seq).
    Operator = 12,
    /// A robot is out of the cell, frozen where it was last seen (robot: the robot; other:
    /// why, [`OutReason`]; count: the plan version it leads to).
    RobotOut = 13,
    /// A plan of a new version is in force (other: welds moved, at most 254; value: robot
    /// out → plan in force, s; limit: the planner process, s; count: the new version).
    Replanned = 14,
    /// No plan of the version asked for came; the cell ends (other: why,
    /// [`ReplanFailure`]; count: the version asked for).
    ReplanFailed = 15,
}

impl EventKind {
    /// Every kind, in wire order.
    pub const ALL: [EventKind; 15] = [
        EventKind::Violation,
        EventKind::ViolationEnd,
        EventKind::WaitStart,
        EventKind::WaitEnd,
        EventKind::AgentLost,
        EventKind::AgentJoined,
        EventKind::Deadlock,
        EventKind::WeldDone,
        EventKind::WeldInterrupted,
        EventKind::End,
        EventKind::Untrusted,
        EventKind::Operator,
        EventKind::RobotOut,
        EventKind::Replanned,
        EventKind::ReplanFailed,
    ];

    /// From the wire byte.
    pub fn from_u8(v: u8) -> Option<EventKind> {
        EventKind::ALL.get((v as usize).wrapping_sub(1)).copied()
    }

    /// The kind named `name` in the event log, if any.
    pub fn from_name(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name used in the event log (`"event"` field).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Violation => "violation",
            EventKind::ViolationEnd => "violation_end",
            EventKind::WaitStart => "wait_start",
            EventKind::WaitEnd => "wait_end",
            EventKind::AgentLost => "agent_lost",
            EventKind::AgentJoined => "agent_joined",
            EventKind::Deadlock => "deadlock",
            EventKind::WeldDone => "weld_done",
            EventKind::WeldInterrupted => "weld_interrupted",
            EventKind::End => "end",
            EventKind::Untrusted => "untrusted",
            EventKind::Operator => "operator",
            EventKind::RobotOut => "robot_out",
            EventKind::Replanned => "replanned",
            EventKind::ReplanFailed => "replan_failed",
        }
    }
}

/// Why a robot is out of the cell: a `robot_out` event's `other`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum OutReason {
    /// A reason this version does not name.
    Other = 0,
    /// Its agent fell silent (or untrustworthy) past the loss timeout.
    Lost = 1,
    /// An operator retired it.
    Retired = 2,
}

impl OutReason {
    /// From the wire byte; a code this version does not know reads as [`OutReason::Other`].
    pub fn from_u8(v: u8) -> OutReason {
        match v {
            1 => OutReason::Lost,
            2 => OutReason::Retired,
            _ => OutReason::Other,
        }
    }

    /// The reason by its event-log name (`why` of a `robot_out` line).
    pub fn from_name(name: &str) -> OutReason {
        [OutReason::Lost, OutReason::Retired]
            .into_iter()
            .find(|r| r.name() == name)
            .unwrap_or(OutReason::Other)
    }

    /// Lower-case name, as the event log writes it.
    pub fn name(self) -> &'static str {
        match self {
            OutReason::Other => "other",
            OutReason::Lost => "lost",
            OutReason::Retired => "retired",
        }
    }
}

/// Why a replan failed: a `replan_failed` event's `other` (the log line has the details).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ReplanFailure {
    /// A reason this version does not name.
    Other = 0,
    /// A working robot of the cell was never heard from: nothing to plan from.
    RobotUnheard = 1,
    /// The planner process could not be started or watched.
    PlannerNotRun = 2,
    /// The planner exited with a failure (no plan found, or it crashed).
    PlannerFailed = 3,
    /// Its plan did not pass the coordinator's checks (cell, version, safety, robots).
    PlanRejected = 4,
    /// The request or the plan could not be written or read.
    Io = 5,
}

impl ReplanFailure {
    /// From the wire byte; a code this version does not know reads as
    /// [`ReplanFailure::Other`].
    pub fn from_u8(v: u8) -> ReplanFailure {
        use ReplanFailure::*;
        [Other, RobotUnheard, PlannerNotRun, PlannerFailed, PlanRejected, Io]
            .get(v as usize)
            .copied()
            .unwrap_or(Other)
    }

    /// Lower-case name (monitors, recordings).
    pub fn name(self) -> &'static str {
        match self {
            ReplanFailure::Other => "other",
            ReplanFailure::RobotUnheard => "robot_unheard",
            ReplanFailure::PlannerNotRun => "planner_not_run",
            ReplanFailure::PlannerFailed => "planner_failed",
            ReplanFailure::PlanRejected => "plan_rejected",
            ReplanFailure::Io => "io",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::{EVENT_BYTES, EventSample, NONE};

    #[test]
    fn every_kind_reads_back_from_its_byte_and_its_name_and_nothing_else_does() {
        for (i, k) in EventKind::ALL.into_iter().enumerate() {
            assert_eq!(k as usize, i + 1, "{k:?} keeps its number");
            assert_eq!(EventKind::from_u8(k as u8), Some(k));
            assert_eq!(EventKind::from_name(k.name()), Some(k));
        }
        assert_eq!(EventKind::Operator as u8, 12);
        assert_eq!(EventKind::RobotOut as u8, 13);
        assert_eq!(EventKind::Replanned as u8, 14);
        assert_eq!(EventKind::ReplanFailed as u8, 15);
        for v in [0, 16, 254, 255] {
            assert_eq!(EventKind::from_u8(v), None, "{v}");
        }
        assert_eq!(EventKind::from_name("recovered"), None);
    }

    #[test]
    fn the_codes_read_back_and_an_unknown_code_is_other() {
        for r in [OutReason::Other, OutReason::Lost, OutReason::Retired] {
            assert_eq!(OutReason::from_u8(r as u8), r);
            assert_eq!(OutReason::from_name(r.name()), r);
        }
        assert_eq!(OutReason::from_u8(9), OutReason::Other);
        assert_eq!(OutReason::from_name("melted"), OutReason::Other);
        for v in 0..=5 {
            assert_eq!(ReplanFailure::from_u8(v) as u8, v);
        }
        assert_eq!(ReplanFailure::from_u8(6), ReplanFailure::Other);
        assert_eq!(ReplanFailure::PlanRejected.name(), "plan_rejected");
    }

    /// Each new kind's parameters survive the encoding in the fields the kind documents,
    /// in a sample of the usual size; a flipped kind byte past the last kind is refused.
    #[test]
    fn robot_out_replanned_and_replan_failed_round_trip() {
        let samples = [
            EventSample {
                event: EventKind::RobotOut as u8,
                robot: 1,
                other: OutReason::Retired as u8,
                value: f64::NAN,
                limit: f64::NAN,
                count: 2,
                ..Default::default()
            },
            EventSample {
                event: EventKind::Replanned as u8,
                robot: NONE,
                other: 7,
                value: 0.61,
                limit: 0.23,
                count: 2,
                ..Default::default()
            },
            EventSample {
                event: EventKind::ReplanFailed as u8,
                robot: NONE,
                other: ReplanFailure::PlannerFailed as u8,
                value: f64::NAN,
                limit: f64::NAN,
                count: 3,
                ..Default::default()
            },
        ];
        for s in samples {
            let s = EventSample { session: 9, seq: 5, t_ns: 7, wall_ns: 8, ..s }.sealed();
            let b = s.encode();
            assert_eq!(b.len(), EVENT_BYTES);
            let back = EventSample::decode(&b).unwrap();
            assert_eq!(back.encode(), b);
            assert_eq!(back.event_kind(), EventKind::from_u8(s.event));
            assert_eq!((back.robot, back.other, back.count), (s.robot, s.other, s.count));
            assert_eq!(back.value.to_bits(), s.value.to_bits());
            assert_eq!(back.limit.to_bits(), s.limit.to_bits());
        }
        let bad = EventSample { event: 16, ..Default::default() }.sealed();
        assert!(EventSample::decode(&bad.encode()).is_err());
    }
}
