//! Every network and file decoder of `proto` (pose, lease, status, event and operator samples,
//! the plan file), fuzzed by property tests: arbitrary bytes and
//! mutated valid encodings never panic, and a mutated encoding is never accepted as a
//! different sample than the one sent (the CRC and the strict checks see it).

use proptest::prelude::*;
use weldcell_proto::Plan;
use weldcell_proto::status::{EVENT_BYTES, EventKind, EventSample, STATUS_BYTES, StatusSample};
use weldcell_proto::wire::{
    LEASE_BYTES, LeaseSample, OPERATOR_BYTES, OperatorSample, POSE_BYTES, PoseSample,
};

fn pose() -> PoseSample {
    PoseSample {
        robot: 1,
        session: 7,
        seq: 42,
        t_ns: 5,
        q: [0.1; 6],
        state: 1,
        ..Default::default()
    }
    .sealed()
}

fn lease() -> LeaseSample {
    LeaseSample {
        robot: 1,
        session: 3,
        seq: 9,
        command: 0,
        duration_ns: 30_000_000,
        basis_t_ns: 1,
        agent_session: 7,
        speed: 0.5,
        ..Default::default()
    }
    .sealed()
}

fn status() -> StatusSample {
    StatusSample { n_robots: 2, session: 1, seq: 2, d_safe: 0.15, ..Default::default() }.sealed()
}

fn event() -> EventSample {
    EventSample {
        event: EventKind::WaitStart as u8,
        robot: 1,
        other: 0,
        session: 1,
        seq: 3,
        value: 0.3,
        limit: f64::NAN,
        ..Default::default()
    }
    .sealed()
}

fn operator() -> OperatorSample {
    OperatorSample { command: 2, session: 11, seq: 4, ..Default::default() }.sealed()
}

/// Arbitrary bytes, biased to the interesting lengths.
fn bytes() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..400),
        proptest::collection::vec(any::<u8>(), POSE_BYTES..=POSE_BYTES),
        proptest::collection::vec(any::<u8>(), LEASE_BYTES..=LEASE_BYTES),
        proptest::collection::vec(any::<u8>(), STATUS_BYTES..=STATUS_BYTES),
        proptest::collection::vec(any::<u8>(), EVENT_BYTES..=EVENT_BYTES),
        proptest::collection::vec(any::<u8>(), OPERATOR_BYTES..=OPERATOR_BYTES),
    ]
}

/// Up to 8 random byte changes, truncation or extension of a valid encoding.
fn mutate(mut b: Vec<u8>, edits: &[(usize, u8)], cut: Option<usize>, extra: &[u8]) -> Vec<u8> {
    for &(i, x) in edits {
        let n = b.len();
        b[i % n] ^= x.max(1);
    }
    if let Some(c) = cut {
        b.truncate(c % (b.len() + 1));
    }
    b.extend_from_slice(extra);
    b
}

/// A fixed seed: the same cases every run (a failure reproduces; CI is deterministic).
const SEED: u64 = 0x5EED_2026;

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(b in bytes()) {
        let _ = PoseSample::decode(&b);
        let _ = LeaseSample::decode(&b);
        let _ = StatusSample::decode(&b);
        let _ = EventSample::decode(&b);
        let _ = OperatorSample::decode(&b);
        let _ = Plan::decode(&b, "0");
    }

    #[test]
    fn mutated_samples_are_rejected_or_unchanged(
        edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        cut in proptest::option::of(any::<usize>()),
        extra in proptest::collection::vec(any::<u8>(), 0..3),
    ) {
        let p = pose();
        let b = mutate(p.encode(), &edits, cut, &extra);
        if let Ok(d) = PoseSample::decode(&b) { prop_assert_eq!(d.encode(), p.encode()); }
        let l = lease();
        let b = mutate(l.encode(), &edits, cut, &extra);
        if let Ok(d) = LeaseSample::decode(&b) { prop_assert_eq!(d, l); }
        let s = status();
        let b = mutate(s.encode(), &edits, cut, &extra);
        if let Ok(d) = StatusSample::decode(&b) { prop_assert_eq!(d.encode(), s.encode()); }
        let e = event();
        let b = mutate(e.encode(), &edits, cut, &extra);
        if let Ok(d) = EventSample::decode(&b) { prop_assert_eq!(d.encode(), e.encode()); }
        let o = operator();
        let b = mutate(o.encode(), &edits, cut, &extra);
        if let Ok(d) = OperatorSample::decode(&b) { prop_assert_eq!(d, o); }
    }

    #[test]
    fn mutated_plan_json_never_panics(
        text in "[ -~]{0,300}",
        pos in any::<usize>(),
    ) {
        // Splices random printable text into a plan-shaped document.
        let base = r#"{"format": 3, "cell_name": "default", "cell_hash": "0", "robots": [], "predicted_cell_time": 1.0, "time_model": "limits"}"#;
        let k = pos % (base.len() + 1);
        let doc = format!("{}{}{}", &base[..k], text, &base[k..]);
        let _ = Plan::decode(doc.as_bytes(), "0");
    }
}
