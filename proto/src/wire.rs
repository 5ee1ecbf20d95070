//! The runtime's wire samples: poses (agent → coordinator) and leases (coordinator → agent).
//!
//! Each is a fixed-layout `#[repr(C)]` struct that goes through iceoryx2's shared memory as is
//! (`ZeroCopySend`, with a `type_name` so other languages can open the service), and the same
//! fields in the same order, little-endian, without padding surprises, are the Zenoh encoding.
//! Every sample carries a CRC-32 (IEEE, `crc32fast`) over all of its encoded bytes before the
//! `crc` field, shared memory included: corruption is seen, not trusted.
//!
//! # Byte layout (little-endian, offsets in bytes)
//! `PoseSample`, 152 bytes:
//! | off | field | type |
//! |---:|---|---|
//! | 0 | version (= [`WIRE_VERSION`]) | u16 |
//! | 2 | kind (= 1) | u16 |
//! | 4 | robot index | u32 |
//! | 8 | session | u64 |
//! | 16 | seq | u64 |
//! | 24 | t_ns (agent's monotonic clock, cell time) | u64 |
//! | 32 | lease_seq (last lease obeyed) | u64 |
//! | 40 | q\[6\] (rad) | f64 × 6 |
//! | 88 | tcp\[3\] (m, world) | f64 × 3 |
//! | 112 | progress (s of planned work done) | f64 |
//! | 120 | remaining (s of planned work left) | f64 |
//! | 128 | task index | u32 |
//! | 132 | welds done | u32 |
//! | 136 | state ([`MotionState`]) | u8 |
//! | 137 | padding | u8 × 3 (zero) |
//! | 140 | plan_version (the plan the agent follows; 1 before any replan) | u32 |
//! | 144 | crc32 of bytes 0..144 | u32 |
//! | 148 | padding | u32 (zero) |
//!
//! `LeaseSample`, 72 bytes: version u16 @0, kind (= 2) u16 @2, robot u32 @4, session u64 @8
//! (the coordinator's), seq u64 @16, command u8 @24 (0 Go, 1 Hold, 2 Stop, 3 End), padding u8 × 3 @25,
//! plan_version u32 @28 (the plan in force: an agent on an older one fetches it before it moves),
//! duration_ns u64 @32, basis_t_ns u64 @40 (the `t_ns` of the agent's pose the decision was
//! based on — a Go, or a Hold or Stop decided on that robot's own pose; 0: none), agent_session u64 @48 (the agent session addressed), speed f64 @56
//! (fraction of the planned speed a `Go` allows, 0..=1), crc32 of bytes 0..64 u32 @64,
//! padding u32 @68.
//!
//! A `Go` runs out at `min(receipt + duration, basis_t + duration)` on the agent's own clock:
//! the agent's own timestamp comes back, so no two clocks need to agree, and however late the
//! decision arrives the robot moves at most `duration` past the pose the coordinator judged.
//!
//! `OperatorSample`, 32 bytes (`weldcell pause | resume | stop | retire` → coordinator):
//! version u16 @0, kind (= 5) u16 @2, command u32 @4 (1 pause, 2 resume, 3 stop,
//! 16 + r retire robot index r, for r in 0..[`MAX_ROBOTS`]), session u64 @8 (the operator
//! tool's), seq u64 @16, crc32 of bytes 0..24 u32 @24, padding u32 @28.
//!
//! Decoding is strict: a wrong length, version, kind, CRC or a non-zero padding byte is an error.
//! The codec is the one every sample shares, [`Sample`]'s ([`crate::sample`]).

#[cfg(feature = "shm")]
use iceoryx2::prelude::ZeroCopySend;

pub use crate::sample::Sample;
use crate::sample::{Reader, Writer, inherent_sample_methods};
use crate::status::MAX_ROBOTS;

/// Version of the wire samples.
pub const WIRE_VERSION: u16 = 4;
/// Encoded size of a [`PoseSample`].
pub const POSE_BYTES: usize = 152;
/// Encoded size of a [`LeaseSample`].
pub const LEASE_BYTES: usize = 72;
/// Encoded size of an [`OperatorSample`].
pub const OPERATOR_BYTES: usize = 32;

/// What an operator can tell the cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OperatorCommand {
    /// Every robot holds until resumed.
    Pause,
    /// The pause ends.
    Resume,
    /// Every robot stops; the cell ends.
    Stop,
    /// The robot of this index stops where it stands and is out of the cell for good; its
    /// remaining welds go to the others (a replan) or stay undone.
    Retire(usize),
}

/// The wire value of [`OperatorCommand::Retire`] for robot 0; robot `r` is this plus `r`.
pub const RETIRE_WIRE: u32 = 16;

impl OperatorCommand {
    /// From the wire (1 pause, 2 resume, 3 stop, 16 + r retire robot r).
    pub fn from_wire(v: u32) -> Option<OperatorCommand> {
        match v {
            1 => Some(OperatorCommand::Pause),
            2 => Some(OperatorCommand::Resume),
            3 => Some(OperatorCommand::Stop),
            v if (RETIRE_WIRE..RETIRE_WIRE + MAX_ROBOTS as u32).contains(&v) => {
                Some(OperatorCommand::Retire((v - RETIRE_WIRE) as usize))
            }
            _ => None,
        }
    }
    /// The wire value.
    pub fn wire(self) -> u32 {
        match self {
            OperatorCommand::Pause => 1,
            OperatorCommand::Resume => 2,
            OperatorCommand::Stop => 3,
            OperatorCommand::Retire(r) => RETIRE_WIRE + r as u32,
        }
    }
    /// The robot it names (a retire), if one.
    pub fn robot(self) -> Option<usize> {
        match self {
            OperatorCommand::Retire(r) => Some(r),
            _ => None,
        }
    }
    /// Its name in the event log.
    pub fn name(self) -> &'static str {
        match self {
            OperatorCommand::Pause => "pause",
            OperatorCommand::Resume => "resume",
            OperatorCommand::Stop => "stop",
            OperatorCommand::Retire(_) => "retire",
        }
    }
}

/// An operator's command to the cell, through the coordinator.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::OperatorSample"))]
#[repr(C)]
pub struct OperatorSample {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// 5.
    pub kind: u16,
    /// 1 pause, 2 resume, 3 stop, 16 + r retire robot r.
    pub command: u32,
    /// The operator tool's session.
    pub session: u64,
    /// Sequence number (unique per command).
    pub seq: u64,
    /// CRC-32 of the encoding before this field.
    pub crc: u32,
    /// Zero.
    pub pad: u32,
}

impl Sample for OperatorSample {
    const BYTES: usize = OPERATOR_BYTES;
    const KIND: u16 = 5;
    const PADDING: &'static [(usize, usize)] = &[];

    fn write(&self, w: &mut Writer) {
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.command);
        w.u64(self.session);
        w.u64(self.seq);
        w.u32(self.crc);
        w.u32(self.pad);
    }

    fn read(r: &mut Reader<'_>) -> Self {
        OperatorSample {
            version: r.u16(),
            kind: r.u16(),
            command: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            crc: r.u32(),
            pad: r.u32(),
        }
    }

    fn fields_valid(&self) -> bool {
        OperatorCommand::from_wire(self.command).is_some()
    }
}

inherent_sample_methods!(OperatorSample);

/// What a robot is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum MotionState {
    /// Standing, waiting for its first lease.
    Idle = 0,
    /// Air move.
    Moving = 1,
    /// Approach, weld dwell or retract.
    AtJoint = 2,
    /// Held by the coordinator.
    Held = 3,
    /// Stopped (lease expired or Stop).
    Stopped = 4,
    /// All tasks done.
    Done = 5,
}

impl MotionState {
    /// From the wire byte.
    pub fn from_u8(v: u8) -> Option<MotionState> {
        Some(match v {
            0 => MotionState::Idle,
            1 => MotionState::Moving,
            2 => MotionState::AtJoint,
            3 => MotionState::Held,
            4 => MotionState::Stopped,
            5 => MotionState::Done,
            _ => return None,
        })
    }
}

/// A pose report.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::PoseSample"))]
#[repr(C)]
pub struct PoseSample {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// 1.
    pub kind: u16,
    /// Robot index in the cell.
    pub robot: u32,
    /// Agent session.
    pub session: u64,
    /// Sequence number.
    pub seq: u64,
    /// Agent's clock (ns, cell time).
    pub t_ns: u64,
    /// Last lease sequence obeyed.
    pub lease_seq: u64,
    /// Joint angles (rad).
    pub q: [f64; 6],
    /// TCP position (m).
    pub tcp: [f64; 3],
    /// Planned work done (s).
    pub progress: f64,
    /// Planned work left (s).
    pub remaining: f64,
    /// Current task index.
    pub task: u32,
    /// Welds completed.
    pub welds_done: u32,
    /// [`MotionState`] as u8.
    pub state: u8,
    /// Zero.
    pub pad0: [u8; 3],
    /// Version of the plan the agent follows (1 before any replan).
    pub plan_version: u32,
    /// CRC-32 of the encoding before this field.
    pub crc: u32,
    /// Zero.
    pub pad1: u32,
}

/// A lease command.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "shm", derive(ZeroCopySend), type_name("weldcell::LeaseSample"))]
#[repr(C)]
pub struct LeaseSample {
    /// [`WIRE_VERSION`].
    pub version: u16,
    /// 2.
    pub kind: u16,
    /// Robot index.
    pub robot: u32,
    /// Coordinator session.
    pub session: u64,
    /// Sequence number.
    pub seq: u64,
    /// 0 Go, 1 Hold, 2 Stop, 3 End (the cell is over: stop and exit).
    pub command: u8,
    /// Zero.
    pub pad0: [u8; 3],
    /// Version of the plan in force; an agent on an older plan holds until it has this one.
    pub plan_version: u32,
    /// Go duration (ns, agent's clock).
    pub duration_ns: u64,
    /// `t_ns` of the pose this decision was based on (agent's clock); 0: none.
    pub basis_t_ns: u64,
    /// The agent session this lease is for.
    pub agent_session: u64,
    /// Fraction of the planned speed a `Go` allows (0..=1).
    pub speed: f64,
    /// CRC-32 of the encoding before this field.
    pub crc: u32,
    /// Zero.
    pub pad1: u32,
}

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Wrong length.
    #[error("wrong length {0}")]
    Length(usize),
    /// Another wire version.
    #[error("wire version {0}, this build speaks {WIRE_VERSION}")]
    Version(u16),
    /// Another sample kind.
    #[error("sample kind {0}")]
    Kind(u16),
    /// CRC mismatch.
    #[error("CRC mismatch")]
    Crc,
    /// A padding byte or an enum value out of range.
    #[error("malformed field")]
    Malformed,
}

impl Sample for PoseSample {
    const BYTES: usize = POSE_BYTES;
    const KIND: u16 = 1;
    const PADDING: &'static [(usize, usize)] = &[(137, 3)];

    fn write(&self, w: &mut Writer) {
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.robot);
        for v in [self.session, self.seq, self.t_ns, self.lease_seq] {
            w.u64(v);
        }
        for v in self.q.into_iter().chain(self.tcp) {
            w.f64(v);
        }
        w.f64(self.progress);
        w.f64(self.remaining);
        w.u32(self.task);
        w.u32(self.welds_done);
        w.u8(self.state);
        w.bytes(&self.pad0);
        w.u32(self.plan_version);
        w.u32(self.crc);
        w.u32(self.pad1);
    }

    fn read(r: &mut Reader<'_>) -> Self {
        PoseSample {
            version: r.u16(),
            kind: r.u16(),
            robot: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            t_ns: r.u64(),
            lease_seq: r.u64(),
            q: std::array::from_fn(|_| r.f64()),
            tcp: std::array::from_fn(|_| r.f64()),
            progress: r.f64(),
            remaining: r.f64(),
            task: r.u32(),
            welds_done: r.u32(),
            state: r.u8(),
            pad0: r.take(),
            plan_version: r.u32(),
            crc: r.u32(),
            pad1: r.u32(),
        }
    }

    fn fields_valid(&self) -> bool {
        MotionState::from_u8(self.state).is_some()
    }
}

inherent_sample_methods!(PoseSample);

impl Sample for LeaseSample {
    const BYTES: usize = LEASE_BYTES;
    const KIND: u16 = 2;
    const PADDING: &'static [(usize, usize)] = &[(25, 3)];

    fn write(&self, w: &mut Writer) {
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.robot);
        w.u64(self.session);
        w.u64(self.seq);
        w.u8(self.command);
        w.bytes(&self.pad0);
        w.u32(self.plan_version);
        w.u64(self.duration_ns);
        w.u64(self.basis_t_ns);
        w.u64(self.agent_session);
        w.f64(self.speed);
        w.u32(self.crc);
        w.u32(self.pad1);
    }

    fn read(r: &mut Reader<'_>) -> Self {
        LeaseSample {
            version: r.u16(),
            kind: r.u16(),
            robot: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            command: r.u8(),
            pad0: r.take(),
            plan_version: r.u32(),
            duration_ns: r.u64(),
            basis_t_ns: r.u64(),
            agent_session: r.u64(),
            speed: r.f64(),
            crc: r.u32(),
            pad1: r.u32(),
        }
    }

    fn fields_valid(&self) -> bool {
        self.command <= 3 && (0.0..=1.0).contains(&self.speed)
    }
}

inherent_sample_methods!(LeaseSample);

#[cfg(test)]
mod tests {
    use super::*;

    fn pose() -> PoseSample {
        PoseSample {
            robot: 1,
            session: 7,
            seq: 42,
            t_ns: 123_456,
            lease_seq: 9,
            q: [0.1, -0.2, 0.3, 0.4, 0.5, -0.6],
            tcp: [0.1, 0.2, 0.7],
            progress: 3.5,
            remaining: 10.0,
            task: 4,
            welds_done: 3,
            state: MotionState::Moving as u8,
            ..Default::default()
        }
        .sealed()
    }

    #[test]
    fn layout_matches_the_documented_sizes() {
        assert_eq!(std::mem::size_of::<PoseSample>(), POSE_BYTES);
        assert_eq!(std::mem::size_of::<LeaseSample>(), LEASE_BYTES);
        assert_eq!(pose().encode().len(), POSE_BYTES);
    }

    #[test]
    fn round_trip_and_every_single_bit_flip_is_caught() {
        let p = pose();
        let bytes = p.encode();
        assert_eq!(PoseSample::decode(&bytes).unwrap(), p);
        for i in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[i / 8] ^= 1 << (i % 8);
            assert!(PoseSample::decode(&b).is_err(), "bit {i} flipped went unnoticed");
        }
        let l = LeaseSample {
            robot: 1,
            session: 3,
            seq: 5,
            command: 0,
            duration_ns: 50_000_000,
            basis_t_ns: 1_000_000,
            agent_session: 11,
            speed: 0.5,
            ..Default::default()
        }
        .sealed();
        let lb = l.encode();
        assert_eq!(LeaseSample::decode(&lb).unwrap(), l);
        for i in 0..lb.len() * 8 {
            let mut b = lb.clone();
            b[i / 8] ^= 1 << (i % 8);
            assert!(LeaseSample::decode(&b).is_err(), "bit {i}");
        }
    }

    #[test]
    fn wrong_length_version_and_trailing_bytes_are_rejected() {
        let mut b = pose().encode();
        b.push(0);
        assert_eq!(PoseSample::decode(&b), Err(WireError::Length(POSE_BYTES + 1)));
        assert_eq!(PoseSample::decode(&b[..10]), Err(WireError::Length(10)));
        let mut v = pose();
        v.version = WIRE_VERSION - 1;
        assert_eq!(v.verify(), Err(WireError::Version(WIRE_VERSION - 1)));
        assert!(LeaseSample::decode(&pose().encode()).is_err());
    }

    #[test]
    fn a_retire_carries_its_robot_index_and_only_cell_sized_ones_decode() {
        for r in 0..MAX_ROBOTS {
            let c = OperatorCommand::Retire(r);
            assert_eq!(c.wire(), 16 + r as u32);
            assert_eq!(OperatorCommand::from_wire(c.wire()), Some(c));
            assert_eq!((c.name(), c.robot()), ("retire", Some(r)));
            let o = OperatorSample { command: c.wire(), seq: 1, ..Default::default() }.sealed();
            assert_eq!(OperatorSample::decode(&o.encode()).unwrap(), o);
        }
        for v in [0, 4, 15, 16 + MAX_ROBOTS as u32, u32::MAX] {
            assert_eq!(OperatorCommand::from_wire(v), None, "{v}");
            let o = OperatorSample { command: v, seq: 1, ..Default::default() }.sealed();
            assert!(OperatorSample::decode(&o.encode()).is_err(), "{v}");
        }
        assert_eq!(OperatorCommand::Stop.robot(), None);
    }
}
