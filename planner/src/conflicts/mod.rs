//! The conflict table of two robots' path segments, and the timeline walk that turns it into
//! waits: the cheap wait model inside the planner's fitness (GC-PSO and the split search).
//!
//! # Segments
//! A robot's tour is a chain of **segments**: the pieces of the air move from one node to the
//! next (each about [`PIECE_SECS`] of travel; the reversal dwell before the move with the
//! first), then the work at the joint (approach, weld, retract). Between two segments the
//! robot stands — at a node (home or a joint's approach point), or between two pieces — and
//! that is where it waits. Every piece of every move the cost model knows, every joint's work
//! and every node's stand is an *item*; its volume is the robot's capsules at its
//! configurations, sampled at joint steps of about [`DQ`] rad (as the agents interpolate in
//! joint space). A robot standing between two pieces is counted in the piece it finished.
//!
//! # Table
//! Two items of the two robots *conflict* when some pose of one and some pose of the other
//! come closer than the coordinator's hold margin at the items' speeds
//! ([`Config::margin`] plus its hysteresis; a stand counts as still). The test is exact on the
//! samples, pruned in three levels: per-capsule boxes of the whole item, per-chunk boxes, and
//! capsule–capsule distances only where the boxes come within the margin.
//!
//! The table is judged **on demand**: a pair is tested the first time a walk asks for it
//! (an item's volume is built then, from the samples it keeps), and the answer is kept (one byte per pair, shared by
//! every thread; two threads asking at once both test and store the same answer). On the
//! default cell the planner's walks ask for about a tenth of the pairs, so most of the
//! expensive proofs that two far pieces never meet are never needed. The answers are the
//! eager table's, so plans do not change.
//!
//! # Walk
//! [`Conflicts::walk`] times two tours against each other: a robot enters its next segment
//! only if it does not conflict with what the other occupies now (its segment in progress, or
//! the node it stands at); otherwise it stands and waits until the other finishes that
//! segment. Two segments in progress never conflict, so the walk is a coordination diagram at
//! segment granularity — coarser than [`crate::coordination`]'s (a segment is held whole),
//! hence an upper estimate of the waits, but O(segments) per evaluation. When both robots
//! stand and each one's next segment conflicts with the other's stand, the walk is
//! deadlocked. Ties go to the robot with more work left (the paper's rule: the one with less
//! remaining work waits).
//!
//! The walk is a fitness, not a safety check: the chosen plans are still simulated exactly
//! under the coordinator's core ([`crate::simulate`]).

mod volume;
mod walk;

use std::sync::atomic::{AtomicU8, Ordering};

use weldcell_model::Cell;
use weldcell_model::motion::profiled_duration;
use weldcell_safety::Config;
use weldcell_safety::timeline::{approach_time, planned_ramp, step_times};

use crate::costs::CostModel;
use volume::{LazyVolume, thin};
use weldcell_model::robot::Robot;

pub use volume::DQ;
pub use walk::Walk;

/// One segment of a tour, as the walk sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// The segment's item.
    pub item: u32,
    /// The item of the node the robot stands at before it.
    pub stand: u32,
    /// Duration (s).
    pub secs: f64,
}

/// The conflict table of two robots and the items' durations.
#[derive(Debug)]
pub struct Conflicts {
    joints: usize,
    /// Items per robot: stands (`joints + 1`), works (`joints`), then the moves' pieces.
    items: [usize; 2],
    /// Per robot, per item: its sampled volume, built when first judged.
    vols: [Vec<LazyVolume>; 2],
    /// The two robots (their capsules build the volumes).
    robots: Vec<Robot>,
    /// The coordinator's tunables: the hold margin a pair is judged against.
    cfg: Config,
    /// Row-major per pair (item of robot 0 × item of robot 1): [`UNJUDGED`], [`CLEAR`] or
    /// [`CONFLICT`].
    memo: Vec<AtomicU8>,
    /// Per robot, per joint: the work's duration (approach, weld, retract) (s).
    work: [Vec<f64>; 2],
    /// Per robot, per (from, to) node pair: the move's travel time, without the work at its
    /// end and without a reversal dwell (s); `NaN` where the cost model has no move.
    moves: [Vec<f64>; 2],
    /// Per (from, to) node pair: the reversal dwell before the move (s).
    reversal: Vec<f64>,
    /// Per robot, per unordered node pair: its pieces (first item, count), from the lower node
    /// to the higher.
    pieces: [Vec<(u32, u32)>; 2],
    /// Per robot, per item: a piece's share of its move's travel time (0 for other items).
    share: [Vec<f64>; 2],
    /// Items of each robot with a volume.
    pub live: [usize; 2],
}

const UNJUDGED: u8 = 0;
const CLEAR: u8 = 1;
const CONFLICT: u8 = 2;

impl Clone for Conflicts {
    fn clone(&self) -> Self {
        Conflicts {
            joints: self.joints,
            items: self.items,
            vols: self.vols.clone(),
            robots: self.robots.clone(),
            cfg: self.cfg,
            memo: self.memo.iter().map(|m| AtomicU8::new(m.load(Ordering::Relaxed))).collect(),
            work: self.work.clone(),
            moves: self.moves.clone(),
            reversal: self.reversal.clone(),
            pieces: self.pieces.clone(),
            share: self.share.clone(),
            live: self.live,
        }
    }
}

/// A move is cut into pieces of about this much travel time (s), each an item: a robot holds
/// a piece, not a whole move, so the walk sees where along a move two robots meet.
pub const PIECE_SECS: f64 = 0.25;

impl Conflicts {
    fn stand_item(&self, node: usize) -> u32 {
        node as u32
    }

    fn work_item(&self, j: usize) -> u32 {
        (self.joints + 1 + j) as u32
    }

    /// Index of the unordered node pair `{a, b}` (a ≠ b): the upper triangle, row-major.
    fn pair(&self, a: usize, b: usize) -> usize {
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        let n = self.joints + 1;
        a * n - a * (a + 1) / 2 + (b - a - 1)
    }

    /// Builds the table of robots `robots` from the cost model.
    pub fn new(cell: &Cell, costs: &CostModel, robots: [usize; 2]) -> Conflicts {
        let cfg = Config::for_cell(cell);
        let joints = cell.joints.len();
        let n = joints + 1;
        let pairs = n * (n - 1) / 2;
        let p = &cell.process;
        let mut reversal = vec![0.0; n * n];
        for i in 0..joints {
            for j in 0..joints {
                if cell.joints[i].group != cell.joints[j].group {
                    reversal[(1 + i) * n + 1 + j] = p.reversal_time;
                }
            }
        }
        let mut me = Conflicts {
            joints,
            items: [0, 0],
            vols: [Vec::new(), Vec::new()],
            robots: robots.iter().map(|&r| cell.robots[r].clone()).collect(),
            cfg,
            memo: Vec::new(),
            work: [vec![f64::NAN; joints], vec![f64::NAN; joints]],
            moves: [vec![f64::NAN; n * n], vec![f64::NAN; n * n]],
            reversal,
            pieces: [vec![(0, 0); pairs], vec![(0, 0); pairs]],
            share: [Vec::new(), Vec::new()],
            live: [0, 0],
        };
        let v = p.travel_speed;
        let tm = costs.time_model;
        let mut vols: [Vec<LazyVolume>; 2] = [Vec::new(), Vec::new()];
        for k in 0..2 {
            let r = robots[k];
            let robot = &cell.robots[r];
            let rc = &costs.robots[r];
            let mut vol = vec![LazyVolume::default(); n + joints];
            let node_q = |u: usize| {
                if u == 0 {
                    Some(robot.home)
                } else {
                    cell.reach[u - 1][r].as_ref().ok().map(|x| x.approach)
                }
            };
            for u in 0..n {
                if let Some(q) = node_q(u) {
                    vol[me.stand_item(u) as usize] = LazyVolume::new(&[q], 0.0);
                }
            }
            for j in 0..joints {
                if let Ok(x) = &cell.reach[j][r] {
                    vol[me.work_item(j) as usize] =
                        LazyVolume::new(&thin(&[x.approach, x.weld.q]), v);
                    let nominal = approach_time(cell, r, &x.approach, &x.weld.q, tm);
                    me.work[k][j] =
                        p.weld_time + 2.0 * profiled_duration(nominal, planned_ramp(cell, tm));
                }
            }
            let mut share = vec![0.0; vol.len()];
            for e in &rc.edges {
                let (a, b) = (e.from.index(), e.to.index());
                let work = if b > 0 { me.work[k][b - 1] } else { 0.0 };
                me.moves[k][a * n + b] = e.time - work - me.reversal[a * n + b];
                let pi = me.pair(a, b);
                if me.pieces[k][pi].1 > 0 {
                    continue;
                }
                // The move from the lower node to the higher, cut by travel time.
                let mut samples = e.samples.clone();
                if a > b {
                    samples.reverse();
                }
                let dense = thin(&samples);
                let steps: Vec<f64> = step_times(cell, r, &dense, tm);
                let total: f64 = steps.iter().sum();
                let first = vol.len() as u32;
                let mut start = 0;
                let mut acc = 0.0;
                for (i, dt) in steps.iter().enumerate() {
                    acc += dt;
                    let last = i + 2 == dense.len();
                    if acc >= PIECE_SECS || last {
                        vol.push(LazyVolume::new(&dense[start..=i + 1], v));
                        share.push(if total > 0.0 { acc / total } else { 1.0 });
                        start = i + 1;
                        acc = 0.0;
                    }
                }
                if vol.len() as u32 == first {
                    // A move of one sample: one piece that does not move.
                    vol.push(LazyVolume::new(&dense, v));
                    share.push(1.0);
                }
                me.pieces[k][pi] = (first, vol.len() as u32 - first);
            }
            me.live[k] = vol.iter().filter(|x| !x.is_empty()).count();
            me.items[k] = vol.len();
            me.share[k] = share;
            vols[k] = vol;
        }
        let [n0, n1] = me.items;
        me.memo = (0..n0 * n1).map(|_| AtomicU8::new(UNJUDGED)).collect();
        me.vols = vols;
        me
    }

    /// Whether item `a` of robot 0 and item `b` of robot 1 conflict: judged the first time it
    /// is asked, then remembered.
    pub fn conflict(&self, a: u32, b: u32) -> bool {
        let i = a as usize * self.items[1] + b as usize;
        match self.memo[i].load(Ordering::Relaxed) {
            CLEAR => false,
            CONFLICT => true,
            _ => {
                let va = self.vols[0][a as usize].get(&self.robots[0]);
                let vb = self.vols[1][b as usize].get(&self.robots[1]);
                let th = self.cfg.margin(va.speed, vb.speed) + self.cfg.hysteresis;
                let near = va.near(vb, th);
                self.memo[i].store(if near { CONFLICT } else { CLEAR }, Ordering::Relaxed);
                near
            }
        }
    }

    /// The pairs judged so far that conflict, the pairs judged so far, and the pairs of items
    /// with a volume (what an eager table would judge).
    pub fn judged(&self) -> (usize, usize, usize) {
        let (mut conflicting, mut judged) = (0, 0);
        for m in &self.memo {
            match m.load(Ordering::Relaxed) {
                CONFLICT => {
                    conflicting += 1;
                    judged += 1;
                }
                CLEAR => judged += 1,
                _ => {}
            }
        }
        (conflicting, judged, self.live[0] * self.live[1])
    }

    /// The segments of robot `k` (0 or 1) welding `order` (cell joint indices) from home and
    /// back, appended to `out` (cleared first): each move's pieces in the direction it runs
    /// (the reversal dwell with the first, where the robot stands), then the work at the
    /// joint. `None` if the cost model lacks a move.
    pub fn segments(&self, k: usize, order: &[usize], out: &mut Vec<Segment>) -> Option<()> {
        out.clear();
        if order.is_empty() {
            // No welds: the robot stays home.
            return Some(());
        }
        let n = self.joints + 1;
        let mut prev = 0usize;
        for &j in order.iter().chain(std::iter::once(&usize::MAX)) {
            let to = if j == usize::MAX { 0 } else { 1 + j };
            let secs = self.moves[k][prev * n + to];
            if secs.is_nan() {
                return None;
            }
            let (first, count) = self.pieces[k][self.pair(prev, to)];
            let mut stand = self.stand_item(prev);
            for c in 0..count {
                let item = if prev < to { first + c } else { first + count - 1 - c };
                let mut t = secs * self.share[k][item as usize];
                if c == 0 {
                    t += self.reversal[prev * n + to];
                }
                out.push(Segment { item, stand, secs: t });
                stand = item;
            }
            if to > 0 {
                out.push(Segment {
                    item: self.work_item(j),
                    stand: self.stand_item(to),
                    secs: self.work[k][j],
                });
            }
            prev = to;
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use crate::costs::Node;
    use weldcell_model::kinematics::Joints;

    use super::*;

    #[test]
    fn a_move_is_cut_into_pieces_walked_backwards_on_the_way_back() {
        // A cost model of one joint per robot, home → joint → home, joint-space lines.
        let cell = Cell::load_default().expect("default cell");
        let robots = (0..2)
            .map(|r| {
                let j = (0..cell.joints.len()).find(|&j| cell.reach[j][r].is_ok()).unwrap();
                let (h, a) = (cell.robots[r].home, cell.reach[j][r].as_ref().unwrap().approach);
                let line: Vec<Joints> = (0..=20)
                    .map(|i| std::array::from_fn(|k| h[k] + (a[k] - h[k]) * i as f64 / 20.0))
                    .collect();
                let edge = |from, to, samples: Vec<Joints>, time| crate::costs::Edge {
                    from,
                    to,
                    samples,
                    length: 1.0,
                    detour: 0.0,
                    avoided: false,
                    via_points: 0,
                    joint_space: true,
                    min_clearance: 1.0,
                    time,
                };
                let mut back = line.clone();
                back.reverse();
                crate::costs::RobotCosts::new(
                    cell.robots[r].id.clone(),
                    vec![j],
                    vec![
                        edge(Node::Home, Node::Joint(j), line, 3.0),
                        edge(Node::Joint(j), Node::Home, back, 1.5),
                    ],
                    vec![],
                )
            })
            .collect();
        let costs = CostModel::new("test".into(), robots, weldcell_proto::plan::TimeModel::Limits);
        let c = Conflicts::new(&cell, &costs, [0, 1]);
        for k in 0..2 {
            let j = costs.robots[k].joints[0];
            let mut segs = Vec::new();
            c.segments(k, &[j], &mut segs).unwrap();
            let work = segs.iter().position(|s| s.item == c.work_item(j)).unwrap();
            let (out, back) = (&segs[..work], &segs[work + 1..]);
            assert!(out.len() > 1, "robot {k}: the move is one piece");
            // The same pieces back, in reverse order; the first stands at home, each next one
            // at the piece before.
            let ids = |v: &[Segment]| v.iter().map(|s| s.item).collect::<Vec<_>>();
            let mut rev = ids(back);
            rev.reverse();
            assert_eq!(ids(out), rev);
            assert_eq!(out[0].stand, c.stand_item(0));
            assert!(out.windows(2).all(|w| w[1].stand == w[0].item));
            // Durations add up to the cost model's: move + work out, move back.
            let t = |v: &[Segment]| v.iter().map(|s| s.secs).sum::<f64>();
            assert!((t(out) + segs[work].secs - 3.0).abs() < 1e-9, "{}", t(out));
            assert!((t(back) - 1.5).abs() < 1e-9, "{}", t(back));
        }
    }
}
