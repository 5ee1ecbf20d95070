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
//! | 137 | padding | u8 × 7 (zero) |
//! | 144 | crc32 of bytes 0..144 | u32 |
//! | 148 | padding | u32 (zero) |
//!
//! `LeaseSample`, 72 bytes: version u16 @0, kind (= 2) u16 @2, robot u32 @4, session u64 @8
//! (the coordinator's), seq u64 @16, command u8 @24 (0 Go, 1 Hold, 2 Stop, 3 End), padding u8 × 7 @25,
//! duration_ns u64 @32, basis_t_ns u64 @40 (the `t_ns` of the agent's pose the decision was
//! based on — a Go, or a Hold or Stop decided on that robot's own pose; 0: none), agent_session u64 @48 (the agent session addressed), speed f64 @56
//! (fraction of the planned speed a `Go` allows, 0..=1), crc32 of bytes 0..64 u32 @64,
//! padding u32 @68.
//!
//! A `Go` runs out at `min(receipt + duration, basis_t + duration)` on the agent's own clock:
//! the agent's own timestamp comes back, so no two clocks need to agree, and however late the
//! decision arrives the robot moves at most `duration` past the pose the coordinator judged.
//!
//! `OperatorSample`, 32 bytes (`weldcell pause | resume | stop` → coordinator): version u16 @0,
//! kind (= 5) u16 @2, command u32 @4 (1 pause, 2 resume, 3 stop), session u64 @8 (the
//! operator tool's), seq u64 @16, crc32 of bytes 0..24 u32 @24, padding u32 @28.
//!
//! Decoding is strict: a wrong length, version, kind, CRC or a non-zero padding byte is an error.

#[cfg(feature = "shm")]
use iceoryx2::prelude::ZeroCopySend;

/// Version of the wire samples.
pub const WIRE_VERSION: u16 = 2;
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
}

impl OperatorCommand {
    /// From the wire (1 pause, 2 resume, 3 stop).
    pub fn from_wire(v: u32) -> Option<OperatorCommand> {
        match v {
            1 => Some(OperatorCommand::Pause),
            2 => Some(OperatorCommand::Resume),
            3 => Some(OperatorCommand::Stop),
            _ => None,
        }
    }
    /// The wire value.
    pub fn wire(self) -> u32 {
        match self {
            OperatorCommand::Pause => 1,
            OperatorCommand::Resume => 2,
            OperatorCommand::Stop => 3,
        }
    }
    /// Its name in the event log.
    pub fn name(self) -> &'static str {
        match self {
            OperatorCommand::Pause => "pause",
            OperatorCommand::Resume => "resume",
            OperatorCommand::Stop => "stop",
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
    /// 1 pause, 2 resume, 3 stop.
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

impl OperatorSample {
    fn body(&self) -> W {
        let mut w = W(Vec::with_capacity(OPERATOR_BYTES));
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.command);
        w.u64(self.session);
        w.u64(self.seq);
        w
    }

    /// Sets version, kind and the CRC.
    #[must_use]
    pub fn sealed(mut self) -> OperatorSample {
        self.version = WIRE_VERSION;
        self.kind = 5;
        self.pad = 0;
        self.crc = crc32fast::hash(&self.body().0);
        self
    }

    /// Checks version, kind, command, padding and CRC.
    pub fn verify(&self) -> Result<(), WireError> {
        if self.version != WIRE_VERSION {
            return Err(WireError::Version(self.version));
        }
        if self.kind != 5 {
            return Err(WireError::Kind(self.kind));
        }
        if self.pad != 0 || !(1..=3).contains(&self.command) {
            return Err(WireError::Malformed);
        }
        if crc32fast::hash(&self.body().0) != self.crc {
            return Err(WireError::Crc);
        }
        Ok(())
    }

    /// The Zenoh encoding.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = self.body();
        w.u32(self.crc);
        w.u32(self.pad);
        w.0
    }

    /// Strict decoding.
    pub fn decode(b: &[u8]) -> Result<OperatorSample, WireError> {
        if b.len() != OPERATOR_BYTES {
            return Err(WireError::Length(b.len()));
        }
        let mut r = R(b, 0);
        let s = OperatorSample {
            version: r.u16(),
            kind: r.u16(),
            command: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            crc: r.u32(),
            pad: r.u32(),
        };
        s.verify()?;
        Ok(s)
    }
}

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
    pub pad0: [u8; 7],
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
    pub pad0: [u8; 7],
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

pub(crate) struct W(pub(crate) Vec<u8>);
impl W {
    pub(crate) fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    pub(crate) fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
}

pub(crate) struct R<'a>(pub(crate) &'a [u8], pub(crate) usize);
impl R<'_> {
    pub(crate) fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.0[self.1..self.1 + N]);
        self.1 += N;
        a
    }
    pub(crate) fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    pub(crate) fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub(crate) fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
}

impl PoseSample {
    fn body(&self) -> W {
        let mut w = W(Vec::with_capacity(POSE_BYTES));
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.robot);
        w.u64(self.session);
        w.u64(self.seq);
        w.u64(self.t_ns);
        w.u64(self.lease_seq);
        for v in self.q {
            w.f64(v);
        }
        for v in self.tcp {
            w.f64(v);
        }
        w.f64(self.progress);
        w.f64(self.remaining);
        w.u32(self.task);
        w.u32(self.welds_done);
        w.u8(self.state);
        for b in self.pad0 {
            w.u8(b);
        }
        w
    }

    /// Sets version, kind and the CRC; returns the sample ready to send.
    #[must_use]
    pub fn sealed(mut self) -> PoseSample {
        self.version = WIRE_VERSION;
        self.kind = 1;
        self.pad0 = [0; 7];
        self.pad1 = 0;
        self.crc = crc32fast::hash(&self.body().0);
        self
    }

    /// Checks version, kind, padding and CRC of a sample read from shared memory.
    pub fn verify(&self) -> Result<(), WireError> {
        if self.version != WIRE_VERSION {
            return Err(WireError::Version(self.version));
        }
        if self.kind != 1 {
            return Err(WireError::Kind(self.kind));
        }
        if self.pad0 != [0; 7] || self.pad1 != 0 || MotionState::from_u8(self.state).is_none() {
            return Err(WireError::Malformed);
        }
        if crc32fast::hash(&self.body().0) != self.crc {
            return Err(WireError::Crc);
        }
        Ok(())
    }

    /// The Zenoh encoding.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = self.body();
        w.u32(self.crc);
        w.u32(self.pad1);
        w.0
    }

    /// Strict decoding of the Zenoh encoding.
    pub fn decode(b: &[u8]) -> Result<PoseSample, WireError> {
        if b.len() != POSE_BYTES {
            return Err(WireError::Length(b.len()));
        }
        let mut r = R(b, 0);
        let mut s = PoseSample {
            version: r.u16(),
            kind: r.u16(),
            robot: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            t_ns: r.u64(),
            lease_seq: r.u64(),
            ..Default::default()
        };
        for v in &mut s.q {
            *v = r.f64();
        }
        for v in &mut s.tcp {
            *v = r.f64();
        }
        s.progress = r.f64();
        s.remaining = r.f64();
        s.task = r.u32();
        s.welds_done = r.u32();
        s.state = r.u8();
        s.pad0 = r.take();
        s.crc = r.u32();
        s.pad1 = r.u32();
        s.verify()?;
        Ok(s)
    }
}

impl LeaseSample {
    fn body(&self) -> W {
        let mut w = W(Vec::with_capacity(LEASE_BYTES));
        w.u16(self.version);
        w.u16(self.kind);
        w.u32(self.robot);
        w.u64(self.session);
        w.u64(self.seq);
        w.u8(self.command);
        for b in self.pad0 {
            w.u8(b);
        }
        w.u64(self.duration_ns);
        w.u64(self.basis_t_ns);
        w.u64(self.agent_session);
        w.f64(self.speed);
        w
    }

    /// Sets version, kind and the CRC.
    #[must_use]
    pub fn sealed(mut self) -> LeaseSample {
        self.version = WIRE_VERSION;
        self.kind = 2;
        self.pad0 = [0; 7];
        self.pad1 = 0;
        self.crc = crc32fast::hash(&self.body().0);
        self
    }

    /// Checks version, kind, command, padding and CRC.
    pub fn verify(&self) -> Result<(), WireError> {
        if self.version != WIRE_VERSION {
            return Err(WireError::Version(self.version));
        }
        if self.kind != 2 {
            return Err(WireError::Kind(self.kind));
        }
        if self.pad0 != [0; 7]
            || self.pad1 != 0
            || self.command > 3
            || !(0.0..=1.0).contains(&self.speed)
        {
            return Err(WireError::Malformed);
        }
        if crc32fast::hash(&self.body().0) != self.crc {
            return Err(WireError::Crc);
        }
        Ok(())
    }

    /// The Zenoh encoding.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = self.body();
        w.u32(self.crc);
        w.u32(self.pad1);
        w.0
    }

    /// Strict decoding.
    pub fn decode(b: &[u8]) -> Result<LeaseSample, WireError> {
        if b.len() != LEASE_BYTES {
            return Err(WireError::Length(b.len()));
        }
        let mut r = R(b, 0);
        let s = LeaseSample {
            version: r.u16(),
            kind: r.u16(),
            robot: r.u32(),
            session: r.u64(),
            seq: r.u64(),
            command: r.u8(),
            pad0: r.take(),
            duration_ns: r.u64(),
            basis_t_ns: r.u64(),
            agent_session: r.u64(),
            speed: r.f64(),
            crc: r.u32(),
            pad1: r.u32(),
        };
        s.verify()?;
        Ok(s)
    }
}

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
}
