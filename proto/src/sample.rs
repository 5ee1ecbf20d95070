//! One codec for every fixed-layout sample of [`crate::wire`] and [`crate::status`].
//!
//! A sample type states its layout once — [`Sample::write`] and [`Sample::read`], its fields in
//! order, little-endian, and [`Sample::PADDING`], where its padding bytes are — and sealing,
//! checking, encoding and strict decoding follow from that, the same for every sample. Every
//! layout starts with the version u16 (= [`WIRE_VERSION`]) at 0 and the kind u16 at 2, and ends
//! with the CRC-32 (IEEE) of all bytes before it, u32 at `BYTES - 8`, and a zero u32 at
//! `BYTES - 4`.
//!
//! Each sample type also has `sealed`, `verify`, `encode` and `decode` as inherent methods
//! that call the trait's, so callers need not import the trait.

use std::ops::Range;

use crate::wire::{WIRE_VERSION, WireError};

/// A fixed-layout sample: what a type states of its layout, and the codec every sample shares.
pub trait Sample: Sized + Copy {
    /// Encoded size in bytes (= the `#[repr(C)]` size).
    const BYTES: usize;
    /// The kind at offset 2.
    const KIND: u16;
    /// Where the encoding has padding before the CRC (zero in a valid sample): (offset,
    /// length) of each run. The u32 after the CRC is padding in every sample.
    const PADDING: &'static [(usize, usize)];

    /// Writes every field in layout order, little-endian: [`Sample::BYTES`] bytes, the CRC and
    /// the padding as they are.
    fn write(&self, w: &mut Writer);

    /// Reads every field back from [`Sample::BYTES`] bytes, in the order [`Sample::write`]
    /// writes them.
    fn read(r: &mut Reader<'_>) -> Self;

    /// Whether the fields other than version, kind, padding and CRC hold values in range
    /// (enumerations, counts, fractions).
    fn fields_valid(&self) -> bool;

    /// The sample ready to send: version, kind, zero padding and the CRC set.
    #[must_use]
    fn sealed(self) -> Self {
        let mut b = self.encode();
        b[0..2].copy_from_slice(&WIRE_VERSION.to_le_bytes());
        b[2..4].copy_from_slice(&Self::KIND.to_le_bytes());
        for r in padding::<Self>() {
            b[r].fill(0);
        }
        let at = Self::BYTES - 8;
        let crc = crc32fast::hash(&b[..at]);
        b[at..at + 4].copy_from_slice(&crc.to_le_bytes());
        Self::read(&mut Reader::new(&b))
    }

    /// Checks version, kind, padding, field ranges and CRC (of a sample read from shared
    /// memory, say).
    fn verify(&self) -> Result<(), WireError> {
        check::<Self>(&self.encode(), self.fields_valid())
    }

    /// The encoding (the Zenoh payload): [`Sample::BYTES`] bytes.
    fn encode(&self) -> Vec<u8> {
        let mut w = Writer(Vec::with_capacity(Self::BYTES));
        self.write(&mut w);
        debug_assert_eq!(w.0.len(), Self::BYTES);
        w.0
    }

    /// Strict decoding: a wrong length, version, kind, CRC, a non-zero padding byte or a field
    /// out of range is an error.
    fn decode(b: &[u8]) -> Result<Self, WireError> {
        if b.len() != Self::BYTES {
            return Err(WireError::Length(b.len()));
        }
        let s = Self::read(&mut Reader::new(b));
        check::<Self>(b, s.fields_valid())?;
        Ok(s)
    }
}

/// The checks of [`Sample::verify`] on an encoding of the right length, in this order:
/// version, kind, padding and field ranges, CRC.
fn check<S: Sample>(b: &[u8], fields_valid: bool) -> Result<(), WireError> {
    let mut r = Reader::new(b);
    let version = r.u16();
    if version != WIRE_VERSION {
        return Err(WireError::Version(version));
    }
    let kind = r.u16();
    if kind != S::KIND {
        return Err(WireError::Kind(kind));
    }
    if !fields_valid || padding::<S>().any(|p| b[p].iter().any(|&x| x != 0)) {
        return Err(WireError::Malformed);
    }
    let at = S::BYTES - 8;
    if crc32fast::hash(&b[..at]) != (Reader { b, at }).u32() {
        return Err(WireError::Crc);
    }
    Ok(())
}

/// Every padding byte range of `S`'s encoding: [`Sample::PADDING`] and the u32 after the CRC.
fn padding<S: Sample>() -> impl Iterator<Item = Range<usize>> {
    let trailing = std::iter::once(S::BYTES - 4..S::BYTES);
    S::PADDING.iter().map(|&(at, n)| at..at + n).chain(trailing)
}

/// Little-endian writer of a sample's fields ([`Sample::write`]).
#[derive(Debug)]
pub struct Writer(Vec<u8>);

impl Writer {
    /// Appends a byte.
    pub fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    /// Appends bytes as they are.
    pub fn bytes(&mut self, v: &[u8]) {
        self.0.extend_from_slice(v);
    }
    /// Appends a u16.
    pub fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    /// Appends a u32.
    pub fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    /// Appends a u64.
    pub fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    /// Appends an f64 (its bits, NaN payloads included).
    pub fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
}

/// Little-endian reader of a sample's fields ([`Sample::read`]); reading past the end panics,
/// which [`Sample::decode`]'s length check rules out.
#[derive(Debug)]
pub struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `b`.
    pub fn new(b: &'a [u8]) -> Self {
        Reader { b, at: 0 }
    }
    /// The next `N` bytes as they are.
    pub fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.at..self.at + N]);
        self.at += N;
        a
    }
    /// The next byte.
    pub fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    /// The next u16.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    /// The next u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    /// The next u64.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    /// The next f64.
    pub fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
}

/// The [`Sample`] methods as inherent methods of `$t`, each a call of the trait's.
macro_rules! inherent_sample_methods {
    ($t:ty) => {
        impl $t {
            /// The sample ready to send: version, kind, zero padding and the CRC set
            /// ([`Sample::sealed`](crate::sample::Sample::sealed)).
            #[must_use]
            pub fn sealed(self) -> Self {
                $crate::sample::Sample::sealed(self)
            }
            /// Checks version, kind, padding, field ranges and CRC
            /// ([`Sample::verify`](crate::sample::Sample::verify)).
            pub fn verify(&self) -> Result<(), $crate::wire::WireError> {
                $crate::sample::Sample::verify(self)
            }
            /// The encoding, the Zenoh payload
            /// ([`Sample::encode`](crate::sample::Sample::encode)).
            pub fn encode(&self) -> Vec<u8> {
                $crate::sample::Sample::encode(self)
            }
            /// Strict decoding ([`Sample::decode`](crate::sample::Sample::decode)).
            pub fn decode(b: &[u8]) -> Result<Self, $crate::wire::WireError> {
                <Self as $crate::sample::Sample>::decode(b)
            }
        }
    };
}
pub(crate) use inherent_sample_methods;

#[cfg(test)]
mod tests {
    use std::fmt::Debug;

    use super::*;
    use crate::status::{EventKind, EventSample, RobotState, StatusSample};
    use crate::wire::{LeaseSample, MotionState, OperatorSample, PoseSample};

    /// Round trip, size, a flipped CRC byte, a non-zero padding byte under a good CRC, and
    /// `PADDING` matching the padding fields (`set_pad` sets every one of them), all through
    /// the trait.
    fn check_sample<S: Sample + Debug>(valid: S, set_pad: fn(&mut S, u8)) {
        let s = valid.sealed();
        let b = s.encode();
        assert_eq!(b.len(), S::BYTES);
        assert_eq!(std::mem::size_of::<S>(), S::BYTES);
        assert_eq!(s.verify(), Ok(()));
        assert_eq!(S::decode(&b).map(|d| d.encode()), Ok(b.clone()));

        let at = S::BYTES - 8;
        for i in at..at + 4 {
            let mut x = b.clone();
            x[i] ^= 0x01;
            assert_eq!(S::decode(&x).map(|_| ()), Err(WireError::Crc), "{s:?}: CRC byte {i}");
            assert_eq!(S::read(&mut Reader::new(&x)).verify(), Err(WireError::Crc));
        }

        for i in padding::<S>().flatten() {
            let mut x = b.clone();
            x[i] = 1;
            let crc = crc32fast::hash(&x[..at]);
            x[at..at + 4].copy_from_slice(&crc.to_le_bytes());
            assert_eq!(S::decode(&x).map(|_| ()), Err(WireError::Malformed), "padding byte {i}");
        }

        // Every byte non-zero: sealing keeps every byte but the header, the padding and the
        // CRC, and zeroes every padding field.
        let pattern: Vec<u8> = (0..S::BYTES).map(|i| (i % 251 + 1) as u8).collect();
        let mut p = S::read(&mut Reader::new(&pattern));
        assert_eq!(p.encode(), pattern);
        set_pad(&mut p, 0);
        let unpadded = p.encode();
        let sealed = p.sealed().encode();
        for i in (4..at).chain(at + 4..S::BYTES) {
            assert_eq!(sealed[i], unpadded[i], "byte {i}: padding or not?");
        }
        set_pad(&mut p, 0xA5);
        assert_eq!(p.sealed().encode(), sealed, "a padding field is not in PADDING");
    }

    #[test]
    fn every_sample_round_trips_and_is_checked_through_the_trait() {
        check_sample(
            PoseSample {
                robot: 1,
                seq: 3,
                q: [0.25; 6],
                state: MotionState::AtJoint as u8,
                ..Default::default()
            },
            |s, x| {
                s.pad0 = [x; 3];
                s.pad1 = x.into();
            },
        );
        check_sample(
            LeaseSample { robot: 1, command: 1, duration_ns: 7, speed: 1.0, ..Default::default() },
            |s, x| {
                s.pad0 = [x; 3];
                s.pad1 = x.into();
            },
        );
        check_sample(OperatorSample { command: 3, seq: 2, ..Default::default() }, |s, x| {
            s.pad = x.into();
        });
        let mut st = StatusSample { n_robots: 2, margin: f64::NAN, ..Default::default() };
        st.robots[1].state = RobotState::Lost as u8;
        st.robots[1].lease = crate::status::NONE;
        check_sample(st, |s, x| {
            s.pad = x.into();
            for r in &mut s.robots {
                r.pad0 = x;
                r.pad1 = x.into();
            }
        });
        check_sample(
            EventSample { event: EventKind::Operator as u8, other: 2, ..Default::default() },
            |s, x| {
                s.pad0 = x;
                s.pad1 = x.into();
            },
        );
    }
}
