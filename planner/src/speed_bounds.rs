//! The speed bounds of robots' timelines, computed once per timeline in a planning run.
//!
//! The coordination diagram and the simulation both judge a robot at the speed bound of its
//! timeline ([`SpeedBound`], sampled every [`SPEED_STEP`] with [`SPEED_HORIZON`] of
//! look-ahead: thousands of posed robots per timeline). The candidates the planner checks
//! share most of their timelines (a robot's runner-up orders are tried against the other's
//! one order, a gated candidate is simulated after its diagram), so the bounds are kept here,
//! by robot and timeline, and shared by the planning threads. A bound is a pure function of
//! the two: a kept one is the one that would be computed.

use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

use weldcell_model::Cell;
use weldcell_safety::timeline::{SPEED_HORIZON, SPEED_STEP};
use weldcell_safety::{SpeedBound, Timeline};

/// Bytes of timelines and bounds kept at most (a default-cell timeline and its bound take
/// about 0.4 MB, a 120-joint cell's about 3 MB); past it the store starts again (a store only
/// saves time).
const KEPT_BYTES: usize = 16 << 20;

/// The bytes a timeline and its bound take in the store.
fn bytes(line: &Timeline) -> usize {
    let bound = (line.total() / SPEED_STEP) as usize + 1;
    8 * bound + std::mem::size_of::<weldcell_model::kinematics::Joints>() * line.samples()
}

/// The speed bounds computed so far, per robot and timeline.
#[derive(Debug, Default)]
pub struct SpeedBounds {
    /// The timelines seen and their bounds.
    seen: Mutex<Kept>,
}

/// The store's content.
#[derive(Debug, Default)]
struct Kept {
    /// By a hash of (robot, timeline): every (robot, timeline, bound) with that hash.
    by_hash: HashMap<u64, Vec<(usize, Timeline, Arc<SpeedBound>)>>,
    /// The bytes they take ([`bytes`]).
    bytes: usize,
}

impl SpeedBounds {
    /// The speed bound of robot `r` following `line` (computed on first use; two threads
    /// asking at once both compute the same bound).
    pub fn get(&self, cell: &Cell, r: usize, line: &Timeline) -> Arc<SpeedBound> {
        let key = {
            let mut h = std::collections::hash_map::DefaultHasher::new();
            r.hash(&mut h);
            line.total().to_bits().hash(&mut h);
            h.finish()
        };
        let found = |m: &Kept| {
            let same = m.by_hash.get(&key)?.iter().find(|(s, l, _)| *s == r && l == line);
            same.map(|(_, _, b)| b.clone())
        };
        if let Some(b) = self.seen.lock().ok().as_ref().and_then(|m| found(m)) {
            return b;
        }
        let b = Arc::new(SpeedBound::new(cell, r, line, SPEED_STEP, SPEED_HORIZON));
        if let Ok(mut m) = self.seen.lock() {
            if m.bytes + bytes(line) > KEPT_BYTES {
                *m = Kept::default();
            }
            if found(&m).is_none() {
                m.bytes += bytes(line);
                m.by_hash.entry(key).or_default().push((r, line.clone(), b.clone()));
            }
        }
        b
    }
}
