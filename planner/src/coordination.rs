//! The coordination diagram of two robots' planned paths, and the schedule it gives.
//!
//! Each robot follows its timeline ([`weldcell_safety::Timeline`]) parametrised by
//! planned work time `p`. The diagram is the plane of both robots' work times `(p1, p2)`,
//! sampled every [`STEP`] seconds of work: a state is *blocked* when the two robots, posed at
//! `p1` and `p2`, would come within the coordinator's hold margin of each other
//! ([`Config::margin`] at both robots' planned speeds there, plus its hysteresis) — the
//! distance at which the runtime's safety core would hold one of them. A schedule is a
//! monotone path from `(0, 0)` to `(T1, T2)` through free states; each step advances one
//! robot, or both, by one sample, and takes the time the core would let it take: one step at
//! full speed where the robots are farther apart than the hold margin; under the margin only
//! one robot moves (the core holds the other), at its speed-and-separation fraction; under
//! d_safe (plus uncertainty and one sample's travel) the state is blocked. The fastest such
//! path (dynamic programming backwards over the grid: every state has at most three moves) is
//! the time-optimal order of the robots through every conflict, and it never deadlocks by
//! construction — where the coordinator's reactive rule holds whichever robot is nearer when
//! they meet, and can hold it *inside* the other's path.
//!
//! The path's waits become **gates**: "robot A holds at work time `at` until robot B's work
//! time reaches `until`". The plan file carries them, the coordinator's core enforces them
//! ([`weldcell_safety::Gate`]) before its reactive rules, and the planner's
//! simulation runs the same core with the same gates, so the predicted cell time counts them.
//! Gates taken from one monotone path cannot wait on each other (a later gate of B waits for
//! A beyond the point where A's earlier gate held A), so they add no deadlock; the reactive
//! rules stay in force underneath as the safety layer.
//!
//! Ties between equally short paths go to moving both robots, then to the paper's rule: the
//! robot with less remaining work waits.

use weldcell_model::Cell;
use weldcell_model::clearance::{robot_distance_from, robot_robot};
use weldcell_model::robot::PosedRobot;
use weldcell_safety::Timeline;
use weldcell_safety::{Config, Gate, MIN_SPEED, SPEED_MEMORY};

use crate::speed_bounds::SpeedBounds;

/// Sampling step of the diagram (s of planned work).
pub const STEP: f64 = 0.02;

/// The diagram of two robots' timelines.
#[derive(Clone, Debug)]
pub struct Diagram {
    /// Samples per robot (the last one is the end of the timeline).
    pub n: [usize; 2],
    /// Row-major robot–robot clearance (m) of every state, `n[0] × n[1]`.
    dist: Vec<f32>,
    /// Each robot's speed estimate per sample (m/s), as the core's: the plan's bound ahead,
    /// held at its peak.
    speed: [Vec<f64>; 2],
    /// Work-time totals.
    pub total: [f64; 2],
    cfg: Config,
}

/// What the core does in a state of the diagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Zone {
    /// Both robots move at full speed.
    Free,
    /// Under the hold margin: one robot waits, the other moves at these speed fractions (its
    /// speed-and-separation limit; 0 where it would be held too).
    Margin([f64; 2]),
    /// Too close to be in at all (d_safe, the position uncertainty, and the distance both
    /// cover in one sample).
    Blocked,
}

impl Diagram {
    /// Builds the diagram of robots `robots` (cell indices) following `lines`.
    pub fn new(cell: &Cell, robots: [usize; 2], lines: [&Timeline; 2]) -> Diagram {
        Self::build(cell, robots, lines, false, &SpeedBounds::default())
    }

    /// [`Diagram::new`], the timelines' speed bounds taken from (and added to) `bounds`.
    pub fn with_bounds(
        cell: &Cell,
        robots: [usize; 2],
        lines: [&Timeline; 2],
        bounds: &SpeedBounds,
    ) -> Diagram {
        Self::build(cell, robots, lines, false, bounds)
    }

    /// The same diagram with every state's clearance computed exactly: the reference that
    /// [`Diagram::new`]'s bounds must match zone for zone (a test checks it).
    pub fn exhaustive(cell: &Cell, robots: [usize; 2], lines: [&Timeline; 2]) -> Diagram {
        Self::build(cell, robots, lines, true, &SpeedBounds::default())
    }

    fn build(
        cell: &Cell,
        robots: [usize; 2],
        lines: [&Timeline; 2],
        exact: bool,
        bounds: &SpeedBounds,
    ) -> Diagram {
        let cfg = Config::for_cell(cell);
        let total = [lines[0].total(), lines[1].total()];
        let n = [(total[0] / STEP).ceil() as usize + 1, (total[1] / STEP).ceil() as usize + 1];
        let mut posed: [Vec<PosedRobot>; 2] = [Vec::new(), Vec::new()];
        let mut speed: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        let mut links = Vec::new();
        for k in 0..2 {
            let r = robots[k];
            // Sampled as the core's (every 2 ms, 0.1 s of look-ahead): the simulation's bound.
            let bound = bounds.get(cell, r, lines[k]);
            let mut held = 0.0f64;
            let mut last_q = None;
            for i in 0..n[k] {
                let p = (i as f64 * STEP).min(total[k]);
                let (q, _) = lines[k].at(p);
                let pr = match posed[k].last() {
                    // Standing (a weld, a pause): the same pose.
                    Some(same) if last_q == Some(q) => same.clone(),
                    _ => {
                        let mut pr = PosedRobot::default();
                        cell.robots[r].pose_capsules(&q, &mut links, &mut pr);
                        pr
                    }
                };
                last_q = Some(q);
                posed[k].push(pr);
                // The core's speed estimate holds its peak with a 1 s time constant: so here.
                held = bound.at(p).max(held * (-STEP / SPEED_MEMORY).exp());
                speed[k].push(held);
            }
        }
        // How far each robot's capsules move along its samples: `travel[k][i]` is the sum,
        // over the steps before sample `i`, of the largest move of a capsule's axis end in
        // that step. Every point of a capsule's axis is a convex combination of its ends, so
        // it moves no farther than the farther end; the robots' clearance therefore changes
        // by at most `|travel[0][i] − travel[0][i']| + |travel[1][j] − travel[1][j']|`
        // between two states (triangle inequality along the samples). Tighter than the speed
        // bound times the time (the core's held speed estimate stays up while a robot stands
        // or welds), and exact on the samples the diagram judges.
        let travel: [Vec<f64>; 2] = std::array::from_fn(|k| {
            let mut acc = 0.0;
            let mut t = Vec::with_capacity(n[k]);
            t.push(0.0);
            for w in posed[k].windows(2) {
                let step = w[0]
                    .caps
                    .iter()
                    .zip(&w[1].caps)
                    .map(|(x, y)| (x.a - y.a).norm().max((x.b - y.b).norm()))
                    .fold(0.0, f64::max);
                acc += step;
                t.push(acc);
            }
            t
        });
        let moved = |k: usize, a: usize, b: usize| (travel[k][a] - travel[k][b]).abs();
        // Exact clearances only where they matter. A clearance changes at most by what both
        // robots move (`travel`), so the clearance at a block's centre less (more) the most
        // both robots move within the block is a lower (upper) bound for every state of it.
        // Blocks from TOP × TOP states down to BLOCK × BLOCK: a block whose lower bound clears
        // the largest margin it could need is free and stores that bound; any other block is
        // split in four. In a BLOCK × BLOCK
        // block each state is bounded from the centre by its own offset: free where the lower
        // bound clears the state's own margin, blocked where the upper bound is under its own
        // blocked distance, in the margin zone with both speed fractions 1 where both bounds
        // lie between that zone's full-speed distance and its upper end (the bound is stored,
        // checked as stored: `zone` sees the zone and fractions of the exact value), and
        // computed exactly only elsewhere, where they depend on the exact value.
        const BLOCK: usize = 5;
        const TOP: usize = BLOCK * 8;
        // `nearest`: the nearest capsule pair of the last state computed, the first guess of
        // the next.
        let pair = |nearest: &std::cell::Cell<(usize, usize)>, i: usize, j: usize| {
            let (d, at) = robot_distance_from(
                &cell.robots[robots[0]],
                &posed[0][i],
                &cell.robots[robots[1]],
                &posed[1][j],
                nearest.get(),
            );
            nearest.set(at);
            d
        };
        let vmax =
            |k: usize, a: usize, e: usize| speed[k][a..e].iter().copied().fold(0.0, f64::max);
        let mut dist = vec![0f32; n[0] * n[1]];
        if exact {
            // The reference: every state by the plain query.
            for i in 0..n[0] {
                for j in 0..n[1] {
                    let (r0, r1) = (&cell.robots[robots[0]], &cell.robots[robots[1]]);
                    let d = robot_robot(r0, &posed[0][i], r1, &posed[1][j]).robot.distance;
                    dist[i * n[1] + j] = d as f32;
                }
            }
            return Diagram { n, dist, speed, total, cfg };
        }
        // A band of TOP rows at a time, on the cores: a band's states depend on the band alone.
        let band_len = TOP * n[1];
        weldcell_model::parallel::for_chunks_mut(
            &mut dist,
            band_len,
            "a diagram band",
            |band_k, band| {
                let row0 = band_k * TOP;
                let nearest = std::cell::Cell::new((0, 0));
                let pair = |i: usize, j: usize| pair(&nearest, i, j);
                let mut todo: Vec<(usize, usize, usize, usize)> = Vec::new();
                for bj in (0..n[1]).step_by(TOP) {
                    todo.push((row0, (row0 + TOP).min(n[0]), bj, (bj + TOP).min(n[1])));
                }
                while let Some((bi, ie, bj, je)) = todo.pop() {
                    let (ic, jc) = ((bi + ie - 1) / 2, (bj + je - 1) / 2);
                    let (v0, v1) = (vmax(0, bi, ie), vmax(1, bj, je));
                    let dc = pair(ic, jc);
                    let spread = moved(0, ic, bi).max(moved(0, ic, ie - 1))
                        + moved(1, jc, bj).max(moved(1, jc, je - 1));
                    let free_at = cfg.margin(v0, v1) + cfg.hysteresis;
                    // Checked as stored: rounding to f32 is monotone, so a stored bound in a
                    // zone puts the stored exact value there too.
                    if f64::from((dc - spread) as f32) >= free_at {
                        let lb = (dc - spread) as f32;
                        for i in bi..ie {
                            band[(i - row0) * n[1] + bj..(i - row0) * n[1] + je].fill(lb);
                        }
                        continue;
                    }
                    if ie - bi > BLOCK || je - bj > BLOCK {
                        // Split in four (halves of at least BLOCK states where the block is
                        // larger).
                        let split = |a: usize, e: usize| {
                            if e - a > BLOCK {
                                a + ((e - a) / 2).div_ceil(BLOCK) * BLOCK
                            } else {
                                e
                            }
                        };
                        let (im, jm) = (split(bi, ie), split(bj, je));
                        for (a, e) in [(bi, im), (im, ie)] {
                            for (c, f) in [(bj, jm), (jm, je)] {
                                if a < e && c < f {
                                    todo.push((a, e, c, f));
                                }
                            }
                        }
                        continue;
                    }
                    // Whether bound `x`, as stored (f32), lies in [lo, hi).
                    let within = |x: f64, lo: f64, hi: f64| {
                        let stored = f64::from(x as f32);
                        stored >= lo && stored < hi
                    };
                    let reach = cfg.latency.max(cfg.lease) + cfg.stop_time;
                    for i in bi..ie {
                        for j in bj..je {
                            let off = moved(0, i, ic) + moved(1, j, jc);
                            let (vi, vj) = (speed[0][i], speed[1][j]);
                            let (lo, hi) = (dc - off, dc + off);
                            let free_at = cfg.margin(vi, vj) + cfg.hysteresis;
                            let blocked_under =
                                cfg.d_safe + 2.0 * cfg.uncertainty + (vi + vj) * STEP;
                            // In the margin zone at full speed for both (`zone`'s fractions are 1;
                            // 1 µm above the limit, so that rounding cannot make one 1 − ε).
                            let full_at =
                                cfg.d_safe + 2.0 * cfg.uncertainty + vi.max(vj) * reach + 1e-6;
                            let d = if (i, j) == (ic, jc) {
                                dc
                            } else if within(lo, free_at, f64::INFINITY) {
                                lo
                            } else if within(hi, f64::NEG_INFINITY, blocked_under) {
                                hi
                            } else if full_at >= blocked_under
                                && within(lo, full_at, free_at)
                                && within(hi, full_at, free_at)
                            {
                                lo
                            } else {
                                pair(i, j)
                            };
                            band[(i - row0) * n[1] + j] = d as f32;
                        }
                    }
                }
            },
        );
        Diagram { n, dist, speed, total, cfg }
    }

    /// What the core does in state `(i, j)`.
    pub fn zone(&self, i: usize, j: usize) -> Zone {
        let d = f64::from(self.dist[i * self.n[1] + j]);
        let v = [self.speed[0][i], self.speed[1][j]];
        let c = &self.cfg;
        if d < c.d_safe + 2.0 * c.uncertainty + (v[0] + v[1]) * STEP {
            return Zone::Blocked;
        }
        if d >= c.margin(v[0], v[1]) + c.hysteresis {
            return Zone::Free;
        }
        let reach = c.latency.max(c.lease) + c.stop_time;
        let f = |k: usize| {
            let f = if v[k] > 1e-9 {
                (d - c.d_safe - 2.0 * c.uncertainty) / (v[k] * reach)
            } else {
                1.0
            };
            if f < MIN_SPEED { 0.0 } else { f.min(1.0) }
        };
        Zone::Margin([f(0), f(1)])
    }

    /// Whether state `(i, j)` is blocked.
    pub fn blocked(&self, i: usize, j: usize) -> bool {
        self.zone(i, j) == Zone::Blocked
    }

    /// Share of blocked states.
    pub fn blocked_share(&self) -> f64 {
        let mut b = 0usize;
        for i in 0..self.n[0] {
            for j in 0..self.n[1] {
                b += usize::from(self.blocked(i, j));
            }
        }
        b as f64 / (self.n[0] * self.n[1]).max(1) as f64
    }

    /// The moves out of state `(i, j)` with their times: both robots (`0`), robot 0 only
    /// (`1`), robot 1 only (`2`), as the core would let them go.
    fn moves(&self, i: usize, j: usize) -> [(usize, usize, f64); 3] {
        let [n0, n1] = self.n;
        let inf = f64::INFINITY;
        let mut m = [(i + 1, j + 1, inf), (i + 1, j, inf), (i, j + 1, inf)];
        let fr = match self.zone(i, j) {
            Zone::Blocked => return m,
            Zone::Free => {
                m[0].2 = STEP;
                [1.0, 1.0]
            }
            Zone::Margin(f) => f,
        };
        for k in 0..2 {
            if fr[k] > 0.0 {
                m[k + 1].2 = STEP / fr[k];
            }
        }
        for x in &mut m {
            if x.0 >= n0 || x.1 >= n1 || self.blocked(x.0, x.1) {
                x.2 = inf;
            }
        }
        m
    }

    /// The fastest monotone path through the states the core lets the robots pass, or `None`
    /// when there is none (the start or the end is blocked, or a conflict cannot be passed in
    /// either order).
    pub fn schedule(&self) -> Option<Schedule> {
        let [n0, n1] = self.n;
        let idx = |i: usize, j: usize| i * n1 + j;
        // Time to the end from every state (dynamic programming backwards), so that the walk
        // forwards can prefer moving both robots for as long as that stays optimal: waits come
        // as late as they can, right before the conflict that needs them.
        let mut togo = vec![f64::INFINITY; n0 * n1];
        if self.blocked(0, 0) || self.blocked(n0 - 1, n1 - 1) {
            return None;
        }
        togo[idx(n0 - 1, n1 - 1)] = 0.0;
        for i in (0..n0).rev() {
            for j in (0..n1).rev() {
                if (i, j) == (n0 - 1, n1 - 1) {
                    continue;
                }
                togo[idx(i, j)] = self
                    .moves(i, j)
                    .iter()
                    .filter(|m| m.2.is_finite())
                    .map(|m| m.2 + togo[idx(m.0, m.1)])
                    .fold(f64::INFINITY, f64::min);
            }
        }
        if !togo[0].is_finite() {
            return None;
        }
        let mut path = vec![(0, 0)];
        let (mut i, mut j) = (0usize, 0usize);
        let mut last: Option<usize> = None;
        while (i, j) != (n0 - 1, n1 - 1) {
            let here = togo[idx(i, j)];
            let m = self.moves(i, j);
            let ok =
                |k: usize| m[k].2.is_finite() && m[k].2 + togo[idx(m[k].0, m[k].1)] <= here + 1e-9;
            // Both robots; else the robot that moved last (no chatter between the two); else
            // — the paper's rule — the robot with more work left moves, the other waits.
            let first = match last {
                Some(k) if k > 0 => k,
                _ if n0 - i >= n1 - j => 1,
                _ => 2,
            };
            let k = [0, first, 3 - first].into_iter().find(|&k| ok(k))?;
            (i, j) = (m[k].0, m[k].1);
            last = Some(k);
            path.push((i, j));
        }
        Some(Schedule { path, time: togo[0] })
    }
}

/// A monotone path through the diagram.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// States visited, from `(0, 0)` to the end.
    pub path: Vec<(usize, usize)>,
    /// Its cell time (s, up to the sampling), speed-and-separation slow-downs included.
    pub time: f64,
}

impl Schedule {
    /// The schedule's waits as gates for the robots `robots` (cell indices): robot `k` waits
    /// wherever the path advances only the other robot while `k` still has work.
    pub fn gates(&self, d: &Diagram, robots: [usize; 2]) -> Vec<Gate> {
        let mut gates = Vec::new();
        let mut open: [Option<usize>; 2] = [None, None];
        for w in self.path.windows(2) {
            let ((i0, j0), (i1, j1)) = (w[0], w[1]);
            let moved = [i1 > i0, j1 > j0];
            let pos = [i0, j0];
            for k in 0..2 {
                let unfinished = pos[k] + 1 < d.n[k];
                if !moved[k] && unfinished {
                    open[k].get_or_insert(pos[k]);
                } else if let Some(at) = open[k].take() {
                    // The wait ends at this state; it opens one sample after the other robot's
                    // index here, so that the waiter moves into free states even should the
                    // other stand still there.
                    let other = [i1, j1][1 - k];
                    gates.push(Gate {
                        robot: robots[k],
                        at: at as f64 * STEP,
                        other: robots[1 - k],
                        until: (other as f64 * STEP).min(d.total[1 - k]),
                    });
                }
            }
        }
        gates.sort_by(|a, b| {
            (a.robot, a.at).partial_cmp(&(b.robot, b.at)).unwrap_or(std::cmp::Ordering::Equal)
        });
        gates
    }
}

/// What [`coordinate`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct Coordination {
    /// The gates, for the core and the plan file.
    pub gates: Vec<Gate>,
    /// Share of blocked states in the diagram.
    pub blocked_share: f64,
    /// Cell time of the schedule (s, up to the sampling step).
    pub cell_time: f64,
}

/// Sorts `gates` by robot and point and merges the gates of one robot at the same point for
/// the same other robot: they hold it until the last of them opens.
pub fn merge_gates(gates: &mut Vec<Gate>) {
    gates.sort_by(|a, b| {
        (a.robot, a.at, a.other, a.until)
            .partial_cmp(&(b.robot, b.at, b.other, b.until))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    gates.dedup_by(|later, kept| {
        let same = later.robot == kept.robot
            && later.other == kept.other
            && (later.at - kept.at).abs() < 1e-9;
        if same {
            kept.until = kept.until.max(later.until);
        }
        same
    });
}

/// The gates of a two-robot plan file: its diagram's shortest schedule, each gate moved off
/// weld dwells (a robot stands up to one lease and one stopping time past a gate's `at`, and
/// a hold must not cut a weld: the robot welds first and waits after the dwell — later, not
/// earlier, so that no gate of the other robot waiting for this one's progress comes to wait
/// for a progress this one now holds before). `None` when the plan has not two robots, or no
/// schedule passes its conflicts.
pub fn coordinate(cell: &Cell, plan: &weldcell_proto::Plan) -> Option<Coordination> {
    coordinate_with(cell, plan, &SpeedBounds::default())
}

/// [`coordinate`], the timelines' speed bounds taken from (and added to) `bounds`.
pub fn coordinate_with(
    cell: &Cell,
    plan: &weldcell_proto::Plan,
    bounds: &SpeedBounds,
) -> Option<Coordination> {
    if plan.robots.len() != 2 {
        return None;
    }
    let idx: Vec<usize> = plan
        .robots
        .iter()
        .map(|rp| cell.robots.iter().position(|r| r.id == rp.robot))
        .collect::<Option<Vec<usize>>>()?;
    let robots = [idx[0], idx[1]];
    let lines = [
        Timeline::new(cell, robots[0], &plan.robots[0], plan.time_model),
        Timeline::new(cell, robots[1], &plan.robots[1], plan.time_model),
    ];
    let d = Diagram::with_bounds(cell, robots, [&lines[0], &lines[1]], bounds);
    let s = d.schedule()?;
    let cfg = Config::for_cell(cell);
    let ahead = cfg.latency.max(cfg.lease) + cfg.stop_time + STEP;
    let mut gates = s.gates(&d, robots);

    for g in &mut gates {
        let k = usize::from(g.robot == robots[1]);
        for (start, end) in lines[k].weld_dwells() {
            if g.at < end && g.at + ahead > start {
                g.at = end;
            }
        }
    }
    merge_gates(&mut gates);
    Some(Coordination { gates, blocked_share: d.blocked_share(), cell_time: s.time })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> Config {
        Config {
            d_safe: 0.15,
            d_ws: 0.01,
            lease: 0.03,
            deadline: 0.03,
            loss_timeout: 0.1,
            latency: 0.005,
            stop_time: 0.05,
            uncertainty: 0.002,
            hysteresis: 0.02,
            stall_timeout: 1.0,
            judge_workpiece: true,
        }
    }

    /// A diagram of robots standing still (speed 0) at 10 m from each other, but for the
    /// states given, where they touch.
    fn diagram(n: [usize; 2], blocked: &[(usize, usize)]) -> Diagram {
        let mut dist = vec![10.0f32; n[0] * n[1]];
        for &(i, j) in blocked {
            dist[i * n[1] + j] = 0.0;
        }
        Diagram {
            n,
            dist,
            speed: [vec![0.0; n[0]], vec![0.0; n[1]]],
            total: [(n[0] - 1) as f64 * STEP, (n[1] - 1) as f64 * STEP],
            cfg: config(),
        }
    }

    #[test]
    fn gates_for_other_robots_at_one_point_are_kept_apart() {
        let g = |other: usize, until: f64| Gate { robot: 0, at: 1.0, other, until };
        let mut gates = vec![g(2, 3.0), g(1, 5.0), g(1, 4.0)];
        merge_gates(&mut gates);
        // Robot 1's two gates are one (the later opening); robot 2's progress is its own.
        assert_eq!(gates, vec![g(1, 5.0), g(2, 3.0)]);
    }

    #[test]
    fn free_diagram_moves_both_robots_at_once() {
        let d = diagram([11, 6], &[]);
        let s = d.schedule().unwrap();
        assert!((s.time - 10.0 * STEP).abs() < 1e-9, "the longer robot's time: {}", s.time);
        assert!(s.gates(&d, [0, 1]).is_empty(), "a robot that is done does not wait");
    }

    #[test]
    fn a_conflict_makes_one_robot_wait_for_the_other_to_pass() {
        // Both robots pass the same spot at samples 4..=6: one must wait.
        let mut blocked = Vec::new();
        for i in 4..=6 {
            for j in 4..=6 {
                blocked.push((i, j));
            }
        }
        let d = diagram([11, 11], &blocked);
        let s = d.schedule().unwrap();
        // Three samples of waiting by one robot: 10 + 3 steps.
        assert!((s.time - 13.0 * STEP).abs() < 1e-9, "{}", s.time);
        for &(i, j) in &s.path {
            assert!(!d.blocked(i, j), "the path crosses the blocked state ({i}, {j})");
        }
        let g = s.gates(&d, [0, 1]);
        assert_eq!(g.len(), 1, "{g:?}");
        let g = g[0];
        // The waiter holds before the conflict and goes once the other is past it.
        assert!(g.at <= 3.0 * STEP + 1e-12, "{g:?}");
        assert!(g.until >= 7.0 * STEP - 1e-12, "{g:?}");
    }

    #[test]
    fn a_wall_across_the_diagram_has_no_schedule() {
        let blocked: Vec<(usize, usize)> = (0..11).map(|j| (5, j)).collect();
        assert!(diagram([11, 11], &blocked).schedule().is_none());
    }

    #[test]
    fn the_robot_with_less_work_left_waits() {
        // Robot 1 has more work left: robot 0 (less left) waits in the conflict, at no cost.
        let mut blocked = Vec::new();
        for i in 3..=4 {
            for j in 3..=4 {
                blocked.push((i, j));
            }
        }
        let d = diagram([8, 20], &blocked);
        let s = d.schedule().unwrap();
        let g = s.gates(&d, [0, 1]);
        assert_eq!(g.len(), 1, "{g:?}");
        assert_eq!(g[0].robot, 0, "{g:?}");
    }
}
