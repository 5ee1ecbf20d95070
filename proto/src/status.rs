//! What the coordinator tells monitors: a status sample (counters, clearances, every robot's
//! state) and one event sample per cell event. Same rules as [`crate::wire`]: fixed
//! `#[repr(C)]` layouts through iceoryx2 as they are, the same bytes little-endian over Zenoh,
//! a CRC-32 over everything before the `crc` field, strict decoding.
//!
//! Monitors are lossy in what they draw and exact in what they count: the status carries the
//! coordinator's cumulative counters, so a monitor that missed samples still shows the right
//! numbers, and events carry a sequence number (1, 2, …), so a gap is visible.
//!
//! # Byte layout (little-endian, offsets in bytes)
//! `StatusSample`, 536 bytes:
//! | off | field | type |
//! |---:|---|---|
//! | 0 | version (= [`WIRE_VERSION`]) | u16 |
//! | 2 | kind (= 3) | u16 |
//! | 4 | robots in the cell (≤ [`MAX_ROBOTS`]) | u16 |
//! | 6 | flags: bit 0 the run ended, bit 1 it was interrupted | u16 |
//! | 8 | coordinator session | u64 |
//! | 16 | seq | u64 |
//! | 24 | t_ns (coordinator's clock, cell time) | u64 |
//! | 32 | wall_ns (Unix time of publishing) | u64 |
//! | 40 | violations (episodes) | u64 |
//! | 48 | waits | u64 |
//! | 56 | events published (= last event seq) | u64 |
//! | 64 | poses rejected (session, order) | u64 |
//! | 72 | samples rejected (CRC, version, size) | u64 |
//! | 80 | poses processed | u64 |
//! | 88 | robot–robot clearance now (m; NaN unknown) | f64 |
//! | 96 | gun–gun clearance now (m; NaN unknown) | f64 |
//! | 104 | smallest robot–robot clearance so far (m) | f64 |
//! | 112 | smallest gun–gun clearance so far (m) | f64 |
//! | 120 | d_safe (m) | f64 |
//! | 128 | hold margin now (m) | f64 |
//! | 136 | Zenoh messages refused by the access control (cumulative) | u64 |
//! | 144 | robot\[8\], 48 bytes each: state u8 ([`RobotState`]) @0, lease u8 (0 Go, 1 Hold, 2 Stop, 255 none) @1, waiting for u8 (255 none) @2, padding u8 @3, welds done u32 @4, tasks u32 @8, padding u32 @12, speed fraction f64 @16, workpiece clearance now f64 @24 (m; NaN unknown), progress f64 @32 (s), remaining f64 @40 (s) | |
//! | 528 | crc32 of bytes 0..528 | u32 |
//! | 532 | padding | u32 (zero) |
//!
//! `EventSample`, 72 bytes: version u16 @0, kind (= 4) u16 @2, event u8 @4 ([`EventKind`]),
//! robot u8 @5, other u8 @6 (255: the workpiece or none), padding u8 @7, session u64 @8, seq u64
//! @16 (1, 2, … per coordinator session), t_ns u64 @24 (cell time), wall_ns u64 @32, value f64
//! @40 (distance, clearance or smallest distance, m; a `replanned` event's time, s; NaN none),
//! limit f64 @48 (m; a `replanned` event's planner time, s; NaN none), count u64 @56 (welds
//! done for `weld_done`, the episode number for `violation`, the plan version for `robot_out`,
//! `replanned` and `replan_failed`), crc32 of bytes 0..64 u32 @64, padding u32 @68. Each
//! kind's use of the fields: [`EventKind`].
//!
//! [`WIRE_VERSION`]: crate::wire::WIRE_VERSION

#[cfg(feature = "shm")]
use iceoryx2::prelude::ZeroCopySend;

use crate::sample::{Reader, Sample, Writer, inherent_sample_methods};

pub use crate::event_kind::{EventKind, OutReason, ReplanFailure};

/// Robots a status sample has room for.
pub const MAX_ROBOTS: usize = 8;
/// Encoded size of a [`StatusSample`].
pub const STATUS_BYTES: usize = 536;
/// Encoded size of an [`EventSample`].
pub const EVENT_BYTES: usize = 72;
/// "None" in a robot index byte.
pub const NONE: u8 = 255;

/// A robot's state as monitors show it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum RobotState {
    /// Not joined yet, or standing before its first lease.
    Idle = 0,
    /// Air move.
    Moving = 1,
    /// Approach, weld or retract.
    AtJoint = 2,
    /// Held, waiting for another robot.
    Waiting = 3,
    /// Held for another reason (stale, slowed to a stop).
    Held = 4,
    /// Stopped (deadlock, end, or by Stop).
    Stopped = 5,
    /// Its poses stopped arriving.
    Lost = 6,
    /// All its tasks done.
    Done = 7,
}

impl RobotState {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Option<RobotState> {
        use RobotState::*;
        [Idle, Moving, AtJoint, Waiting, Held, Stopped, Lost, Done].get(v as usize).copied()
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            RobotState::Idle => "idle",
            RobotState::Moving => "moving",
            RobotState::AtJoint => "at joint",
            RobotState::Waiting => "waiting",
            RobotState::Held => "held",
            RobotState::Stopped => "stopped",
            RobotState::Lost => "lost",
            RobotState::Done => "done",
        }
    }
}

/// One robot in a [`StatusSample`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::RobotStatus"))]
#[repr(C)]
pub struct RobotStatus {
    /// [`RobotState`] as u8.
    pub state: u8,
    /// Last lease: 0 Go, 1 Hold, 2 Stop, 255 none.
    pub lease: u8,
    /// Robot index it waits for, or [`NONE`].
    pub waiting_for: u8,
    /// Zero.
    pub pad0: u8,
    /// Welds done.
    pub welds: u32,
    /// Tasks in its plan.
    pub tasks: u32,
    /// Zero.
    pub pad1: u32,
    /// Speed fraction of its last `Go`.
    pub speed: f64,
    /// Its clearance to the workpiece now (m; NaN unknown).
    pub workpiece_clearance: f64,
    /// Planned work done (s).
    pub progress: f64,
    /// Planned work left (s).
    pub remaining: f64,
}

/// The coordinator's status.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::StatusSample"))]
#[repr(C)]
pub struct StatusSample {
    /// [`WIRE_VERSION`](crate::wire::WIRE_VERSION).
    pub version: u16,
    /// 3.
    pub kind: u16,
    /// Robots in the cell.
    pub n_robots: u16,
    /// Bit 0: the run ended; bit 1: interrupted.
    pub flags: u16,
    /// Coordinator session.
    pub session: u64,
    /// Sequence number.
    pub seq: u64,
    /// Coordinator clock (ns, cell time).
    pub t_ns: u64,
    /// Unix time of publishing (ns).
    pub wall_ns: u64,
    /// Violation episodes.
    pub violations: u64,
    /// Waits started.
    pub waits: u64,
    /// Events published.
    pub events: u64,
    /// Poses rejected by the core.
    pub rejected: u64,
    /// Samples rejected by their checks.
    pub corrupt: u64,
    /// Poses processed.
    pub poses: u64,
    /// Robot–robot clearance now (m).
    pub robot_clearance: f64,
    /// Gun–gun clearance now (m).
    pub gun_clearance: f64,
    /// Smallest robot–robot clearance so far (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance so far (m).
    pub min_gun_clearance: f64,
    /// d_safe (m).
    pub d_safe: f64,
    /// Hold margin now (m).
    pub margin: f64,
    /// Zenoh messages the access control refused so far.
    pub acl_denied: u64,
    /// The robots.
    pub robots: [RobotStatus; MAX_ROBOTS],
    /// CRC-32 of the encoding before this field.
    pub crc: u32,
    /// Zero.
    pub pad: u32,
}

/// Flag: the run ended.
pub const ENDED: u16 = 1;
/// Flag: the run was interrupted.
pub const INTERRUPTED: u16 = 2;

impl Sample for StatusSample {
    const BYTES: usize = STATUS_BYTES;
    const KIND: u16 = 3;
    /// Robot `k`'s padding, at 144 + 48k + 3 and + 12..16.
    const PADDING: &'static [(usize, usize)] = &[
        (147, 1),
        (156, 4),
        (195, 1),
        (204, 4),
        (243, 1),
        (252, 4),
        (291, 1),
        (300, 4),
        (339, 1),
        (348, 4),
        (387, 1),
        (396, 4),
        (435, 1),
        (444, 4),
        (483, 1),
        (492, 4),
    ];

    fn write(&self, w: &mut Writer) {
        w.u16(self.version);
        w.u16(self.kind);
        w.u16(self.n_robots);
        w.u16(self.flags);
        for v in [
            self.session,
            self.seq,
            self.t_ns,
            self.wall_ns,
            self.violations,
            self.waits,
            self.events,
            self.rejected,
            self.corrupt,
            self.poses,
        ] {
            w.u64(v);
        }
        for v in [
            self.robot_clearance,
            self.gun_clearance,
            self.min_robot_clearance,
            self.min_gun_clearance,
            self.d_safe,
            self.margin,
        ] {
            w.f64(v);
        }
        w.u64(self.acl_denied);
        for r in &self.robots {
            w.u8(r.state);
            w.u8(r.lease);
            w.u8(r.waiting_for);
            w.u8(r.pad0);
            w.u32(r.welds);
            w.u32(r.tasks);
            w.u32(r.pad1);
            for v in [r.speed, r.workpiece_clearance, r.progress, r.remaining] {
                w.f64(v);
            }
        }
        w.u32(self.crc);
        w.u32(self.pad);
    }

    fn read(r: &mut Reader<'_>) -> Self {
        StatusSample {
            version: r.u16(),
            kind: r.u16(),
            n_robots: r.u16(),
            flags: r.u16(),
            session: r.u64(),
            seq: r.u64(),
            t_ns: r.u64(),
            wall_ns: r.u64(),
            violations: r.u64(),
            waits: r.u64(),
            events: r.u64(),
            rejected: r.u64(),
            corrupt: r.u64(),
            poses: r.u64(),
            robot_clearance: r.f64(),
            gun_clearance: r.f64(),
            min_robot_clearance: r.f64(),
            min_gun_clearance: r.f64(),
            d_safe: r.f64(),
            margin: r.f64(),
            acl_denied: r.u64(),
            robots: std::array::from_fn(|_| RobotStatus {
                state: r.u8(),
                lease: r.u8(),
                waiting_for: r.u8(),
                pad0: r.u8(),
                welds: r.u32(),
                tasks: r.u32(),
                pad1: r.u32(),
                speed: r.f64(),
                workpiece_clearance: r.f64(),
                progress: r.f64(),
                remaining: r.f64(),
            }),
            crc: r.u32(),
            pad: r.u32(),
        }
    }

    fn fields_valid(&self) -> bool {
        self.n_robots as usize <= MAX_ROBOTS
            && self.flags <= 3
            && self.robots.iter().all(|r| {
                RobotState::from_u8(r.state).is_some() && (r.lease <= 2 || r.lease == NONE)
            })
    }
}

inherent_sample_methods!(StatusSample);

/// One cell event.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::EventSample"))]
#[repr(C)]
pub struct EventSample {
    /// [`WIRE_VERSION`](crate::wire::WIRE_VERSION).
    pub version: u16,
    /// 4.
    pub kind: u16,
    /// [`EventKind`] as u8.
    pub event: u8,
    /// Robot index.
    pub robot: u8,
    /// Other robot index, or [`NONE`] (the workpiece, or none); a code in `operator`
    /// (the command), `robot_out` ([`OutReason`]), `replan_failed` ([`ReplanFailure`]), the
    /// welds moved in `replanned`.
    pub other: u8,
    /// Zero.
    pub pad0: u8,
    /// Coordinator session.
    pub session: u64,
    /// Event number, 1, 2, … per coordinator session.
    pub seq: u64,
    /// Coordinator clock (ns, cell time).
    pub t_ns: u64,
    /// Unix time (ns) the coordinator logged it.
    pub wall_ns: u64,
    /// Distance, clearance or smallest distance (m); in `replanned`, robot out → plan in
    /// force (s); NaN none.
    pub value: f64,
    /// The limit (m); in `replanned`, the planner process's time (s); NaN none.
    pub limit: f64,
    /// Welds done (`weld_done`), the episode number (`violation`), the plan version
    /// (`robot_out`, `replanned`, `replan_failed`), else 0 (see [`EventKind`]).
    pub count: u64,
    /// CRC-32 of the encoding before this field.
    pub crc: u32,
    /// Zero.
    pub pad1: u32,
}

impl Sample for EventSample {
    const BYTES: usize = EVENT_BYTES;
    const KIND: u16 = 4;
    const PADDING: &'static [(usize, usize)] = &[(7, 1)];

    fn write(&self, w: &mut Writer) {
        w.u16(self.version);
        w.u16(self.kind);
        w.u8(self.event);
        w.u8(self.robot);
        w.u8(self.other);
        w.u8(self.pad0);
        for v in [self.session, self.seq, self.t_ns, self.wall_ns] {
            w.u64(v);
        }
        w.f64(self.value);
        w.f64(self.limit);
        w.u64(self.count);
        w.u32(self.crc);
        w.u32(self.pad1);
    }

    fn read(r: &mut Reader<'_>) -> Self {
        EventSample {
            version: r.u16(),
            kind: r.u16(),
            event: r.u8(),
            robot: r.u8(),
            other: r.u8(),
            pad0: r.u8(),
            session: r.u64(),
            seq: r.u64(),
            t_ns: r.u64(),
            wall_ns: r.u64(),
            value: r.f64(),
            limit: r.f64(),
            count: r.u64(),
            crc: r.u32(),
            pad1: r.u32(),
        }
    }

    fn fields_valid(&self) -> bool {
        EventKind::from_u8(self.event).is_some()
    }
}

inherent_sample_methods!(EventSample);

impl EventSample {
    /// The event's kind (valid after [`EventSample::verify`]).
    pub fn event_kind(&self) -> Option<EventKind> {
        EventKind::from_u8(self.event)
    }
}

/// Unix time now (ns).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status() -> StatusSample {
        let mut s = StatusSample {
            n_robots: 2,
            flags: ENDED,
            session: 9,
            seq: 3,
            t_ns: 12,
            wall_ns: 34,
            violations: 1,
            waits: 5,
            events: 17,
            robot_clearance: 0.4,
            gun_clearance: 0.5,
            min_robot_clearance: 0.2,
            min_gun_clearance: 0.3,
            d_safe: 0.15,
            margin: 0.5,
            ..Default::default()
        };
        s.robots[1] = RobotStatus {
            state: RobotState::Waiting as u8,
            lease: 1,
            waiting_for: 0,
            welds: 3,
            tasks: 9,
            speed: 0.5,
            workpiece_clearance: f64::NAN,
            progress: 1.0,
            remaining: 2.0,
            ..Default::default()
        };
        s.sealed()
    }

    #[test]
    fn layouts_match_the_documented_sizes_and_every_bit_flip_is_caught() {
        assert_eq!(std::mem::size_of::<StatusSample>(), STATUS_BYTES);
        assert_eq!(std::mem::size_of::<EventSample>(), EVENT_BYTES);
        let s = status();
        let b = s.encode();
        assert_eq!(b.len(), STATUS_BYTES);
        let back = StatusSample::decode(&b).unwrap();
        assert_eq!(back.encode(), b);
        for i in 0..b.len() * 8 {
            let mut x = b.clone();
            x[i / 8] ^= 1 << (i % 8);
            assert!(StatusSample::decode(&x).is_err(), "status bit {i}");
        }
        let e = EventSample {
            event: EventKind::Violation as u8,
            robot: 0,
            other: 1,
            session: 9,
            seq: 4,
            t_ns: 5,
            wall_ns: 6,
            value: 0.14,
            limit: 0.15,
            count: 1,
            ..Default::default()
        }
        .sealed();
        let eb = e.encode();
        assert_eq!(eb.len(), EVENT_BYTES);
        assert_eq!(EventSample::decode(&eb).unwrap(), e);
        for i in 0..eb.len() * 8 {
            let mut x = eb.clone();
            x[i / 8] ^= 1 << (i % 8);
            assert!(EventSample::decode(&x).is_err(), "event bit {i}");
        }
        assert!(EventSample::decode(&b).is_err() && StatusSample::decode(&eb).is_err());
    }
}
