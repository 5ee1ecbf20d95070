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
//! The table is judged **on demand**: the items' volumes are built up front, a pair is tested
//! the first time a walk asks for it, and the answer is kept (one byte per pair, shared by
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

use std::sync::atomic::{AtomicU8, Ordering};

use weldcell_coordinator::core::Config;
use weldcell_model::Cell;
use weldcell_model::geometry::{Capsule, P3, capsule_capsule};
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::profiled_duration;
use weldcell_model::robot::PosedRobot;

use weldcell_robot_agents::{approach_time, planned_ramp, step_time};

use crate::costs::{CostModel, Node};

/// Largest joint step between two samples of an item's volume (rad).
pub const DQ: f64 = 0.05;

/// Samples per chunk of an item's volume.
const CHUNK: usize = 4;

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Default for Aabb {
    fn default() -> Self {
        Aabb::EMPTY
    }
}

impl Aabb {
    const EMPTY: Aabb = Aabb { lo: [f64::INFINITY; 3], hi: [f64::NEG_INFINITY; 3] };

    fn add_capsule(&mut self, c: &Capsule) {
        for p in [&c.a, &c.b] {
            for i in 0..3 {
                self.lo[i] = self.lo[i].min(p[i] - c.radius);
                self.hi[i] = self.hi[i].max(p[i] + c.radius);
            }
        }
    }

    fn merge(&mut self, o: &Aabb) {
        for i in 0..3 {
            self.lo[i] = self.lo[i].min(o.lo[i]);
            self.hi[i] = self.hi[i].max(o.hi[i]);
        }
    }

    /// Squared distance between two boxes (0 when they overlap): its root is a lower bound
    /// of the distance of anything inside them.
    fn distance2(&self, o: &Aabb) -> f64 {
        let mut s = 0.0;
        for i in 0..3 {
            let g = (self.lo[i] - o.hi[i]).max(o.lo[i] - self.hi[i]).max(0.0);
            s += g * g;
        }
        s
    }
}

/// One item's sampled volume.
#[derive(Clone, Debug, Default)]
struct Volume {
    /// Capsules per sample.
    caps: usize,
    /// Every sample's capsules, `samples × caps`.
    poses: Vec<Capsule>,
    /// Per capsule of `poses`: its axis's midpoint and its reach from there (half the axis
    /// plus the radius), for a cheap lower bound on a pair's distance.
    reach: Vec<(P3, f64)>,
    /// Per capsule of `poses`: its box (tighter than the sphere for a long capsule).
    boxes: Vec<Aabb>,
    /// Per chunk: per capsule box (`caps` of them), then the chunk's box.
    chunks: Vec<Aabb>,
    /// Per capsule box of the whole item.
    whole: Vec<Aabb>,
    /// The whole item's box.
    bbox: Aabb,
    /// Planned speed for the margin (m/s).
    speed: f64,
}

impl Volume {
    /// The volume of `dense` (already at [`DQ`] steps: see [`thin`]).
    fn new(cell: &Cell, r: usize, dense: &[Joints], speed: f64) -> Volume {
        let robot = &cell.robots[r];
        let caps = robot.capsules.len();
        let mut links = Vec::new();
        let mut pr = PosedRobot::default();
        let mut poses = Vec::with_capacity(dense.len() * caps);
        for q in dense {
            robot.pose_capsules(q, &mut links, &mut pr);
            poses.extend_from_slice(&pr.caps);
        }
        let n = dense.len();
        let mut chunks = Vec::new();
        let mut whole = vec![Aabb::EMPTY; caps];
        for c0 in (0..n).step_by(CHUNK) {
            let mut per = vec![Aabb::EMPTY; caps];
            for s in c0..(c0 + CHUNK).min(n) {
                for (c, b) in per.iter_mut().enumerate() {
                    b.add_capsule(&poses[s * caps + c]);
                }
            }
            let mut all = Aabb::EMPTY;
            for (c, b) in per.iter().enumerate() {
                all.merge(b);
                whole[c].merge(b);
            }
            chunks.extend(per);
            chunks.push(all);
        }
        let reach = poses.iter().map(Capsule::bounding_sphere).collect();
        let mut bbox = Aabb::EMPTY;
        for b in &whole {
            bbox.merge(b);
        }
        let boxes = poses
            .iter()
            .map(|c| {
                let mut b = Aabb::EMPTY;
                b.add_capsule(c);
                b
            })
            .collect();
        Volume { caps, poses, reach, boxes, chunks, whole, bbox, speed }
    }

    fn samples(&self) -> usize {
        self.poses.len() / self.caps.max(1)
    }

    /// Whether some sample of `self` and some sample of `o` come closer than `th`.
    fn near(&self, o: &Volume, th: f64) -> bool {
        if self.poses.is_empty() || o.poses.is_empty() {
            return false;
        }
        if th <= 0.0 {
            // No box is closer than 0, so nothing is closer than th.
            return false;
        }
        let th2 = th * th;
        if self.bbox.distance2(&o.bbox) >= th2 {
            return false;
        }
        let close = self.whole.iter().any(|a| o.whole.iter().any(|b| a.distance2(b) < th2));
        if !close {
            return false;
        }
        let (ca, cb) = (self.caps, o.caps);
        let (na, nb) = (self.samples(), o.samples());
        // The capsules of a chunk of `o` near a whole chunk of `self`.
        let mut ys: Vec<usize> = Vec::with_capacity(cb);
        for (ia, ka) in self.chunks.chunks(ca + 1).enumerate() {
            for (ib, kb) in o.chunks.chunks(cb + 1).enumerate() {
                if ka[ca].distance2(&kb[cb]) >= th2 {
                    continue;
                }
                // Boxes compared squared; a capsule box of one chunk is first compared with
                // the other chunk's box, and only the survivors with each other.
                ys.clear();
                // Gun and wrist first (the last capsules): where two robots meet over a shared
                // part, those are the ones that come close.
                ys.extend((0..cb).rev().filter(|&y| kb[y].distance2(&ka[ca]) < th2));
                for (x, bx) in ka[..ca].iter().enumerate().rev() {
                    if bx.distance2(&kb[cb]) >= th2 {
                        continue;
                    }
                    for &y in &ys {
                        if bx.distance2(&kb[y]) >= th2 {
                            continue;
                        }
                        for sa in ia * CHUNK..((ia + 1) * CHUNK).min(na) {
                            let (ma, ra) = self.reach[sa * ca + x];
                            for sb in ib * CHUNK..((ib + 1) * CHUNK).min(nb) {
                                let (mb, rb) = o.reach[sb * cb + y];
                                // Far: |ma − mb| − ra − rb ≥ th, squared (th + ra + rb > 0).
                                let reach = th + ra + rb;
                                let m2 = (ma - mb).norm_squared();
                                if m2 >= reach * reach {
                                    continue;
                                }
                                // Near: the midpoints lie on the axes, so the capsules are at
                                // most |ma − mb| less both radii apart.
                                let (pa, pb) = (&self.poses[sa * ca + x], &o.poses[sb * cb + y]);
                                let radii = th + pa.radius + pb.radius;
                                if m2 < radii * radii {
                                    return true;
                                }
                                if self.boxes[sa * ca + x].distance2(&o.boxes[sb * cb + y]) >= th2 {
                                    continue;
                                }
                                let d = capsule_capsule(pa, pb).distance;
                                if d < th {
                                    return true;
                                }
                            }
                        }
                    }
                }
            }
        }
        false
    }
}

/// Joint steps of about [`DQ`]: the cost model's samples thinned where they are denser (its
/// collision checks sample finely), interpolated where they are sparser.
fn thin(samples: &[Joints]) -> Vec<Joints> {
    let step = |a: &Joints, b: &Joints| (0..6).map(|k| (b[k] - a[k]).abs()).fold(0.0, f64::max);
    let mut dense: Vec<Joints> = Vec::new();
    for (i, q) in samples.iter().enumerate() {
        let Some(a) = dense.last().copied() else {
            dense.push(*q);
            continue;
        };
        let dq = step(&a, q);
        if dq < DQ && i + 1 < samples.len() {
            continue;
        }
        let n = (dq / DQ).ceil().max(1.0) as usize;
        for s in 1..n {
            let f = s as f64 / n as f64;
            dense.push(std::array::from_fn(|k| a[k] + (q[k] - a[k]) * f));
        }
        dense.push(*q);
    }
    dense
}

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

/// What a walk gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walk {
    /// Each robot's finish time, waits included (s).
    pub finish: [f64; 2],
    /// Each robot's time standing for the other (s).
    pub wait: [f64; 2],
    /// Waits started.
    pub waits: u32,
    /// Both robots stand, each blocked by the other.
    pub deadlock: bool,
}

impl Walk {
    /// The cell time: max of the finishes, or infinity for a deadlock.
    pub fn cell_time(&self) -> f64 {
        if self.deadlock { f64::INFINITY } else { self.finish[0].max(self.finish[1]) }
    }
}

/// The conflict table of two robots and the items' durations.
#[derive(Debug)]
pub struct Conflicts {
    joints: usize,
    /// Items per robot: stands (`joints + 1`), works (`joints`), then the moves' pieces.
    items: [usize; 2],
    /// Per robot, per item: its sampled volume.
    vols: [Vec<Volume>; 2],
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
    /// Node index: 0 is home, `1 + j` is joint `j`.
    fn node(n: Node) -> usize {
        match n {
            Node::Home => 0,
            Node::Joint(j) => 1 + j,
        }
    }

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
        let mut vols: [Vec<Volume>; 2] = [Vec::new(), Vec::new()];
        for k in 0..2 {
            let r = robots[k];
            let robot = &cell.robots[r];
            let rc = &costs.robots[r];
            let mut vol = vec![Volume::default(); n + joints];
            let node_q = |u: usize| {
                if u == 0 {
                    Some(robot.home)
                } else {
                    cell.reach[u - 1][r].as_ref().ok().map(|x| x.approach)
                }
            };
            for u in 0..n {
                if let Some(q) = node_q(u) {
                    vol[me.stand_item(u) as usize] = Volume::new(cell, r, &[q], 0.0);
                }
            }
            for j in 0..joints {
                if let Ok(x) = &cell.reach[j][r] {
                    vol[me.work_item(j) as usize] =
                        Volume::new(cell, r, &thin(&[x.approach, x.weld.q]), v);
                    let nominal = approach_time(cell, r, &x.approach, &x.weld.q, tm);
                    me.work[k][j] =
                        p.weld_time + 2.0 * profiled_duration(nominal, planned_ramp(cell, tm));
                }
            }
            let mut share = vec![0.0; vol.len()];
            for e in &rc.edges {
                let (a, b) = (Self::node(e.from), Self::node(e.to));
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
                let steps: Vec<f64> =
                    dense.windows(2).map(|w| step_time(cell, r, &w[0], &w[1], tm)).collect();
                let total: f64 = steps.iter().sum();
                let first = vol.len() as u32;
                let mut start = 0;
                let mut acc = 0.0;
                for (i, dt) in steps.iter().enumerate() {
                    acc += dt;
                    let last = i + 2 == dense.len();
                    if acc >= PIECE_SECS || last {
                        vol.push(Volume::new(cell, r, &dense[start..=i + 1], v));
                        share.push(if total > 0.0 { acc / total } else { 1.0 });
                        start = i + 1;
                        acc = 0.0;
                    }
                }
                if vol.len() as u32 == first {
                    // A move of one sample: one piece that does not move.
                    vol.push(Volume::new(cell, r, &dense, v));
                    share.push(1.0);
                }
                me.pieces[k][pi] = (first, vol.len() as u32 - first);
            }
            me.live[k] = vol.iter().filter(|x| !x.poses.is_empty()).count();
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
                let (va, vb) = (&self.vols[0][a as usize], &self.vols[1][b as usize]);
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

    fn clash(&self, k: usize, mine: u32, theirs: u32) -> bool {
        if k == 0 { self.conflict(mine, theirs) } else { self.conflict(theirs, mine) }
    }

    /// Times the two robots' segment chains against each other (see the module doc).
    pub fn walk(&self, segs: [&[Segment]; 2]) -> Walk {
        let len = [segs[0].len(), segs[1].len()];
        let total: [f64; 2] = std::array::from_fn(|k| segs[k].iter().map(|s| s.secs).sum());
        let mut done = [0.0f64; 2];
        let mut i = [0usize; 2];
        let mut free = [0.0f64; 2];
        let mut wait = [0.0f64; 2];
        let mut waiting = [false; 2];
        let mut waits = 0u32;
        let home = self.stand_item(0);
        loop {
            let fin = [i[0] >= len[0], i[1] >= len[1]];
            if fin[0] && fin[1] {
                return Walk { finish: free, wait, waits, deadlock: false };
            }
            // The robot to decide: the earlier one; on a tie, the one with more work left.
            let k = if fin[0] || fin[1] {
                usize::from(fin[0])
            } else if free[0] != free[1] {
                usize::from(free[1] < free[0])
            } else {
                usize::from(total[1] - done[1] > total[0] - done[0])
            };
            let o = 1 - k;
            let now = free[k];
            let occ = |o: usize, fin: bool| {
                if free[o] > now {
                    segs[o][i[o] - 1].item
                } else if fin {
                    home
                } else {
                    segs[o][i[o]].stand
                }
            };
            let next = segs[k][i[k]];
            if !self.clash(k, next.item, occ(o, fin[o])) {
                free[k] = now + next.secs;
                done[k] += next.secs;
                i[k] += 1;
                waiting[k] = false;
                continue;
            }
            if free[o] > now {
                // The other is in a conflicting segment: stand until it is through.
                if !waiting[k] {
                    waits += 1;
                    waiting[k] = true;
                }
                wait[k] += free[o] - now;
                free[k] = free[o];
                continue;
            }
            // The other stands too (or is home): let it go first, if it can.
            if !fin[o] && !self.clash(o, segs[o][i[o]].item, next.stand) {
                let s = segs[o][i[o]];
                free[o] = now + s.secs;
                done[o] += s.secs;
                i[o] += 1;
                waiting[o] = false;
                continue;
            }
            return Walk { finish: free, wait, waits, deadlock: true };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table judged in full: `pairs` conflict, every other pair is clear (so the volumes
    /// and the margin are never asked).
    fn table(items: usize, pairs: &[(u32, u32)]) -> Conflicts {
        let cfg = Config {
            d_safe: 0.0,
            d_ws: 0.0,
            lease: 0.0,
            deadline: 0.0,
            latency: 0.0,
            stop_time: 0.0,
            uncertainty: 0.0,
            hysteresis: 0.0,
            stall_timeout: 0.0,
            judge_workpiece: false,
        };
        let c = Conflicts {
            joints: 0,
            items: [items, items],
            vols: [vec![], vec![]],
            cfg,
            memo: (0..items * items).map(|_| AtomicU8::new(CLEAR)).collect(),
            work: [vec![], vec![]],
            moves: [vec![], vec![]],
            reversal: vec![],
            pieces: [vec![], vec![]],
            share: [vec![], vec![]],
            live: [items, items],
        };
        for &(a, b) in pairs {
            c.memo[a as usize * items + b as usize].store(CONFLICT, Ordering::Relaxed);
        }
        c
    }

    fn seg(item: u32, stand: u32, secs: f64) -> Segment {
        Segment { item, stand, secs }
    }

    #[test]
    fn without_conflicts_each_robot_finishes_at_its_own_time() {
        let c = table(10, &[]);
        let a = [seg(1, 0, 2.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 5.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [3.0, 5.0]);
        assert_eq!(w.waits, 0);
        assert!(!w.deadlock);
    }

    #[test]
    fn a_conflicting_segment_waits_for_the_others_segment_to_end() {
        // Robot 0's second segment (item 2) conflicts with robot 1's only segment (item 4),
        // which runs 0..5 s: robot 0 stands from 2 s to 5 s, then takes 1 s.
        let c = table(10, &[(2, 4)]);
        let a = [seg(1, 0, 2.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 5.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [6.0, 5.0]);
        assert_eq!(w.wait, [3.0, 0.0]);
        assert_eq!(w.waits, 1);
        assert_eq!(w.cell_time(), 6.0);
    }

    #[test]
    fn on_a_tie_the_robot_with_more_work_left_goes_first() {
        // Both first segments conflict; robot 1 has more work, so robot 0 waits.
        let c = table(10, &[(1, 4)]);
        let a = [seg(1, 0, 1.0)];
        let b = [seg(4, 0, 3.0)];
        let w = c.walk([&a, &b]);
        assert_eq!(w.finish, [4.0, 3.0]);
        assert_eq!(w.wait, [3.0, 0.0]);
    }

    #[test]
    fn a_robot_without_welds_stays_home_and_the_other_runs_through() {
        let c = table(10, &[]);
        let mut none = vec![seg(1, 0, 1.0)];
        assert_eq!(c.segments(0, &[], &mut none), Some(()));
        assert!(none.is_empty());
        let b = [seg(4, 0, 2.0), seg(5, 6, 1.5)];
        let w = c.walk([&none, &b]);
        assert_eq!(w.finish, [0.0, 3.5]);
        // Robot 1's segment 5 conflicts with robot 0's home stand (item 0): nothing to wait
        // for, so the walk is stuck — a deadlock, not an endless wait.
        let c = table(10, &[(0, 5)]);
        assert!(c.walk([&none, &b]).deadlock);
    }

    #[test]
    fn two_robots_each_standing_in_the_others_way_deadlock() {
        // Robot 0 stands at item 3 and needs item 2; robot 1 stands at item 6 and needs 5;
        // each next segment conflicts with the other's stand.
        let c = table(10, &[(2, 6), (3, 5), (1, 5), (2, 4)]);
        let a = [seg(1, 0, 1.0), seg(2, 3, 1.0)];
        let b = [seg(4, 0, 1.0), seg(5, 6, 1.0)];
        let w = c.walk([&a, &b]);
        assert!(w.deadlock);
        assert_eq!(w.cell_time(), f64::INFINITY);
    }

    #[test]
    fn the_pruned_volume_test_is_exact_on_the_samples() {
        // Paths of both robots of the default cell from near home to somewhere else; `near`
        // (boxes, then capsules) must agree with the brute-force whole-arm clearance over the
        // same sampled poses just above and just below it.
        let cell = Cell::load_default().expect("default cell");
        let caps = [cell.robots[0].capsules.len(), cell.robots[1].capsules.len()];
        let mut checked = 0;
        for trial in 0..12 {
            let t = trial as f64;
            let q = |r: usize, k: f64| -> Joints {
                let h = cell.robots[r].home;
                std::array::from_fn(|i| h[i] + 0.6 * (1.7 * t + 0.9 * i as f64 + k).sin())
            };
            let va = Volume::new(&cell, 0, &thin(&[q(0, 0.0), q(0, 2.0)]), 0.0);
            let vb = Volume::new(&cell, 1, &thin(&[q(1, 1.0), q(1, 3.5)]), 0.0);
            let posed = |v: &Volume, s: usize, c: usize| PosedRobot {
                caps: v.poses[s * c..(s + 1) * c].to_vec(),
            };
            let mut min = f64::INFINITY;
            for sa in 0..va.samples() {
                for sb in 0..vb.samples() {
                    let d = weldcell_model::clearance::robot_robot(
                        &cell.robots[0],
                        &posed(&va, sa, caps[0]),
                        &cell.robots[1],
                        &posed(&vb, sb, caps[1]),
                    )
                    .robot
                    .distance;
                    min = min.min(d);
                }
            }
            assert!(va.samples() > 2 && vb.samples() > 2, "paths are sampled");
            if min > 0.0 {
                assert!(!va.near(&vb, min - 1e-6), "trial {trial}: near below the minimum {min}");
                assert!(
                    va.near(&vb, min + 1e-6),
                    "trial {trial}: not near above the minimum {min}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 6, "only {checked} trials had separate robots");
    }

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
                crate::costs::RobotCosts {
                    robot: cell.robots[r].id.clone(),
                    joints: vec![j],
                    edges: vec![
                        edge(Node::Home, Node::Joint(j), line, 3.0),
                        edge(Node::Joint(j), Node::Home, back, 1.5),
                    ],
                    infeasible: vec![],
                }
            })
            .collect();
        let costs = CostModel {
            key: "test".into(),
            robots,
            seconds: 0.0,
            time_model: weldcell_proto::plan::TimeModel::Limits,
        };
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
