//! The motion timeline every role shares: how long each step of a plan takes (speed limits,
//! approach and ramp), a robot's part of the plan as a function of planned work time, and the
//! bound of how fast its capsules move along it. The agents move by it, the planner predicts
//! with it, the coordinator counts its speed bound in the margin.

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::{profiled_duration, profiled_progress};
use weldcell_proto::plan::{RobotPlan, TimeModel};
use weldcell_proto::wire::MotionState;

/// How long a robot takes to decelerate to a stop on its path after a `Hold` (s of cell time;
/// the speed falls linearly, so it covers half its speed times this). The coordinator's
/// margin counts it as the stopping time ([`HOLD_STOP_TIME`] is its `stop_time`); the
/// default cell's acceleration (40 m/s² at 2 m/s) brakes a planned move in the same time. A
/// `Stop`, or a lease running out, stops the simulated robot at once (an emergency stop).
pub const HOLD_STOP_TIME: f64 = 0.05;

/// Step (s of planned work) at which the coordinator samples each robot's [`SpeedBound`].
pub const SPEED_STEP: f64 = 0.002;
/// Look-ahead (s of planned work) of each robot's [`SpeedBound`]: a robot moves at most one
/// lease past the pose the core judged and then stops within the stopping time (30 + 50 ms by
/// default), so 100 ms of its plan ahead bound what it can do before it stands.
pub const SPEED_HORIZON: f64 = 0.1;

/// One piece of a robot's timeline: a dwell in place or a path from rest to rest.
#[derive(Clone, Debug, PartialEq)]
pub enum Piece {
    /// Standing at `q` for `secs`: a weld (`weld`) or a reversal pause.
    Dwell {
        /// The configuration.
        q: Joints,
        /// How long (s of planned work).
        secs: f64,
        /// The motion state reported meanwhile.
        state: MotionState,
        /// Whether this dwell is a weld.
        weld: bool,
    },
    /// A path through joint samples `q`.
    Path {
        /// The joint samples.
        q: Vec<Joints>,
        /// Cumulative time at full speed per sample (s).
        s: Vec<f64>,
        /// The time to full speed from rest and back to rest ([`weldcell_model::motion`]).
        ramp: f64,
        /// The motion state reported meanwhile.
        state: MotionState,
    },
}

impl Piece {
    /// Its duration (s of planned work).
    pub fn duration(&self) -> f64 {
        match self {
            Piece::Dwell { secs, .. } => *secs,
            Piece::Path { s, ramp, .. } => {
                profiled_duration(s.last().copied().unwrap_or(0.0), *ramp)
            }
        }
    }
    /// The configuration `t` seconds into the piece.
    pub fn at(&self, t: f64) -> Joints {
        match self {
            Piece::Dwell { q, .. } => *q,
            Piece::Path { q, s, ramp, .. } => {
                if q.len() < 2 {
                    return q[0];
                }
                let d = profiled_progress(t, *s.last().unwrap_or(&0.0), *ramp);
                let k = s.partition_point(|x| *x < d).clamp(1, q.len() - 1);
                let (s0, s1) = (s[k - 1], s[k]);
                let f = if s1 > s0 { (d - s0) / (s1 - s0) } else { 1.0 };
                std::array::from_fn(|i| q[k - 1][i] + (q[k][i] - q[k - 1][i]) * f)
            }
        }
    }
    /// The motion state reported during the piece.
    pub fn state(&self) -> MotionState {
        match self {
            Piece::Dwell { state, .. } | Piece::Path { state, .. } => *state,
        }
    }
}

/// Time at full speed (s) of the straight joint-space step `a → b` of robot `r` under `tm`:
/// the TCP at the travel speed and, for [`TimeModel::Limits`], every joint within its speed
/// limit ([`weldcell_model::robot::Robot::move_time`]); for [`TimeModel::Paper`] the TCP
/// distance over the travel speed alone. Planner and agents time steps with this only.
pub fn step_time(cell: &Cell, r: usize, a: &Joints, b: &Joints, tm: TimeModel) -> f64 {
    let robot = &cell.robots[r];
    let v = cell.process.travel_speed;
    match tm {
        TimeModel::Limits => robot.move_time(a, b, v),
        TimeModel::Paper => {
            (robot.tcp(b).translation.vector - robot.tcp(a).translation.vector).norm() / v
        }
    }
}

/// [`step_time`] of every step of `path` (one fewer than its configurations), each TCP pose
/// computed once: the same times, bit for bit.
pub fn step_times(cell: &Cell, r: usize, path: &[Joints], tm: TimeModel) -> Vec<f64> {
    let robot = &cell.robots[r];
    let v = cell.process.travel_speed;
    match tm {
        TimeModel::Limits => robot.step_times(path, v),
        TimeModel::Paper => {
            let tcps: Vec<_> = path.iter().map(|q| robot.tcp(q).translation.vector).collect();
            tcps.windows(2).map(|t| (t[1] - t[0]).norm() / v).collect()
        }
    }
}

/// The ramp time of planned moves under `tm` (s): the cell's `v / a`
/// ([`weldcell_model::motion`]), or 0 for the paper's plain L / v.
pub fn planned_ramp(cell: &Cell, tm: TimeModel) -> f64 {
    match tm {
        TimeModel::Limits => cell.process.ramp_time(),
        TimeModel::Paper => 0.0,
    }
}

/// Time at full speed (s) of the approach from joint `approach` to `weld` (and of the retract):
/// [`step_time`], and never faster than the standoff at the travel speed.
pub fn approach_time(
    cell: &Cell,
    r: usize,
    approach: &Joints,
    weld: &Joints,
    tm: TimeModel,
) -> f64 {
    let p = &cell.process;
    step_time(cell, r, approach, weld, tm).max(p.standoff / p.travel_speed)
}

/// A path timed by [`step_time`], from rest to rest at [`planned_ramp`]; `s` holds the
/// cumulative time at full speed.
fn path(cell: &Cell, r: usize, q: Vec<Joints>, state: MotionState, tm: TimeModel) -> Piece {
    let mut s = Vec::with_capacity(q.len());
    s.push(0.0);
    for dt in step_times(cell, r, &q, tm) {
        s.push(s.last().copied().unwrap_or(0.0) + dt);
    }
    Piece::Path { q, s, ramp: planned_ramp(cell, tm), state }
}

/// The pieces of robot `r`'s part of the plan `rp`, in order, timed by `tm`.
pub fn pieces(cell: &Cell, r: usize, rp: &RobotPlan, tm: TimeModel) -> Vec<Piece> {
    let p = &cell.process;
    let mut out = Vec::new();
    // A replan's way back out of a joint (`lead_in`): the first move's leading configurations,
    // a piece at the joint of its own.
    let lead = rp.first_lead_in();
    let first_move = |qs: Vec<Joints>, out: &mut Vec<Piece>| {
        if let Some(lead) = lead {
            out.push(path(cell, r, qs[..lead].to_vec(), MotionState::AtJoint, tm));
            if qs.len() > lead {
                out.push(path(cell, r, qs[lead - 1..].to_vec(), MotionState::Moving, tm));
            }
        } else {
            out.push(path(cell, r, qs, MotionState::Moving, tm));
        }
    };
    for (k, t) in rp.tasks.iter().enumerate() {
        let first = t.path.first().map_or(rp.start, |w| w.q);
        if t.reversal_before {
            // Before a lead-in the robot stands on a joint's approach line, its torch at the
            // part: the dwell there is at the joint, as the lead-in that follows it is.
            let at_joint = k == 0 && lead.is_some();
            out.push(Piece::Dwell {
                q: first,
                secs: p.reversal_time,
                state: if at_joint { MotionState::AtJoint } else { MotionState::Moving },
                weld: false,
            });
        }
        let qs: Vec<Joints> = t.path.iter().map(|w| w.q).collect();
        if k == 0 {
            first_move(qs, &mut out);
        } else {
            out.push(path(cell, r, qs, MotionState::Moving, tm));
        }
        let two = |a: Joints, b: Joints| Piece::Path {
            q: vec![a, b],
            s: vec![0.0, approach_time(cell, r, &a, &b, tm)],
            ramp: planned_ramp(cell, tm),
            state: MotionState::AtJoint,
        };
        out.push(two(t.approach_q, t.weld_q));
        out.push(Piece::Dwell {
            q: t.weld_q,
            secs: p.weld_time,
            state: MotionState::AtJoint,
            weld: true,
        });
        out.push(two(t.weld_q, t.approach_q));
    }
    if !rp.end.is_empty() {
        let qs: Vec<Joints> = rp.end.iter().map(|w| w.q).collect();
        if rp.tasks.is_empty() {
            first_move(qs, &mut out);
        } else {
            out.push(path(cell, r, qs, MotionState::Moving, tm));
        }
    }
    out
}

/// A robot's part of the plan as a function of planned work time: the one timeline the agent
/// follows and the planner's simulation predicts with.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    pieces: Vec<Piece>,
    total: f64,
    home: Joints,
}

impl Timeline {
    /// The timeline of `rp` for robot `r` of `cell`, its moves timed by `tm` (the plan's).
    pub fn new(cell: &Cell, r: usize, rp: &RobotPlan, tm: TimeModel) -> Timeline {
        let pieces = pieces(cell, r, rp, tm);
        let total = pieces.iter().map(Piece::duration).sum();
        Timeline { pieces, total, home: rp.start }
    }

    /// Planned work time (s).
    pub fn total(&self) -> f64 {
        self.total
    }

    /// The joint samples its paths hold (its size in memory, about 56 bytes each).
    pub fn samples(&self) -> usize {
        self.pieces
            .iter()
            .map(|p| match p {
                Piece::Dwell { .. } => 1,
                Piece::Path { q, .. } => q.len(),
            })
            .sum()
    }

    /// The weld dwells as intervals of planned work time `[start, end)` (s), in order.
    pub fn weld_dwells(&self) -> Vec<(f64, f64)> {
        let mut t = 0.0;
        let mut out = Vec::new();
        for p in &self.pieces {
            let d = p.duration();
            if let Piece::Dwell { weld: true, .. } = p {
                out.push((t, t + d));
            }
            t += d;
        }
        out
    }

    /// Configuration and motion state after `t` seconds of work (clamped to the end).
    pub fn at(&self, t: f64) -> (Joints, MotionState) {
        let mut left = t.max(0.0);
        for p in &self.pieces {
            let d = p.duration();
            if left < d {
                return (p.at(left), p.state());
            }
            left -= d;
        }
        (self.pieces.last().map_or(self.home, |p| p.at(p.duration())), MotionState::Done)
    }
}

/// An upper bound of how fast any point of a robot's capsules moves while it follows its
/// timeline, looking ahead: `at(p)` is the fastest capsule-end speed over the planned work in
/// `[p − step, p + horizon]`. The coordinator counts it in the separation margin, so that a
/// robot that stands (held, or dwelling at a weld) still counts at the speed it will have when
/// it moves on — the simulation starts at full speed, so speeds seen in past poses alone are
/// not a bound.
#[derive(Clone, Debug)]
pub struct SpeedBound {
    step: f64,
    v: Vec<f64>,
}

impl SpeedBound {
    /// Samples `line` of robot `r` every `step` seconds of work; `horizon` of look-ahead.
    pub fn new(cell: &Cell, r: usize, line: &Timeline, step: f64, horizon: f64) -> SpeedBound {
        let robot = &cell.robots[r];
        let n = (line.total() / step).ceil() as usize + 1;
        let mut links = Vec::new();
        let mut prev = weldcell_model::robot::PosedRobot::default();
        let mut cur = weldcell_model::robot::PosedRobot::default();
        let mut raw = Vec::with_capacity(n);
        let mut last_q: Option<Joints> = None;
        for i in 0..n {
            // Sample at the pieces' joins too: a piece's first step is covered by the window.
            let (q, _) = line.at(i as f64 * step);
            if last_q == Some(q) {
                // Standing (a weld, a pause): the same pose, no move.
                raw.push(0.0);
                continue;
            }
            last_q = Some(q);
            robot.pose_capsules(&q, &mut links, &mut cur);
            let v = if i == 0 {
                0.0
            } else {
                prev.caps
                    .iter()
                    .zip(&cur.caps)
                    .map(|(a, b)| (a.a - b.a).norm().max((a.b - b.b).norm()))
                    .fold(0.0, f64::max)
                    / step
            };
            raw.push(v);
            std::mem::swap(&mut prev, &mut cur);
        }
        let w = (horizon / step).ceil() as usize + 1;
        let v = window_max(&raw, w);
        SpeedBound { step, v }
    }

    /// The bound (m/s) at `progress` seconds of planned work.
    pub fn at(&self, progress: f64) -> f64 {
        let i = (progress.max(0.0) / self.step).floor() as usize;
        self.v.get(i.min(self.v.len().saturating_sub(1))).copied().unwrap_or(0.0)
    }
}

/// The largest of `raw[i − 1 ..< i + w]` (0 if smaller) for every `i` (`w` ≥ 1): a
/// sliding-window maximum (both ends only move forward) with the candidates in a deque of
/// falling values, O(n) rather than O(n·w).
fn window_max(raw: &[f64], w: usize) -> Vec<f64> {
    let n = raw.len();
    let mut v = Vec::with_capacity(n);
    let mut window = std::collections::VecDeque::new();
    let mut next = 0;
    for i in 0..n {
        let (start, end) = (i.saturating_sub(1), (i + w).min(n));
        while next < end {
            while window.back().is_some_and(|&b: &usize| raw[b] <= raw[next]) {
                window.pop_back();
            }
            window.push_back(next);
            next += 1;
        }
        while window.front().is_some_and(|&f| f < start) {
            window.pop_front();
        }
        v.push(window.front().map_or(0.0, |&f| raw[f].max(0.0)));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_maximum_is_the_largest_value_of_each_window() {
        // Against the plain fold over each window, on rising, falling, flat and jagged runs.
        let mut raw = Vec::new();
        let mut x = 0.37f64;
        for i in 0..400 {
            x = (x * 3.9 * (1.0 - x)).clamp(0.0, 1.0);
            raw.push(match i / 100 {
                0 => i as f64,
                1 => (200 - i) as f64,
                2 => 5.0,
                _ => x,
            });
        }
        for w in [1, 2, 3, 7, 51, 500] {
            let plain: Vec<f64> = (0..raw.len())
                .map(|i| {
                    raw[i.saturating_sub(1)..(i + w).min(raw.len())]
                        .iter()
                        .copied()
                        .fold(0.0, f64::max)
                })
                .collect();
            assert_eq!(window_max(&raw, w), plain, "window {w}");
        }
    }

    #[test]
    fn the_paper_times_a_step_by_tcp_distance_alone_and_the_limits_never_faster() {
        let cell = Cell::load_default().expect("default cell");
        let robot = &cell.robots[0];
        let v = cell.process.travel_speed;
        let a = robot.home;
        // A base turn: the TCP moves ~1 m per rad, the first axis is limited to 150 °/s.
        let mut b = a;
        b[0] += 1.0;
        let d = (robot.tcp(&b).translation.vector - robot.tcp(&a).translation.vector).norm();
        let paper = step_time(&cell, 0, &a, &b, TimeModel::Paper);
        let limits = step_time(&cell, 0, &a, &b, TimeModel::Limits);
        assert!((paper - d / v).abs() < 1e-12, "{paper} vs {}", d / v);
        let joint = 1.0 / robot.chain.limits[0].velocity;
        assert!((limits - (d / v).max(joint)).abs() < 1e-12);
        assert!(limits > paper, "axis 1 at 150 °/s is slower than 2 m/s at the TCP here");
        assert_eq!(planned_ramp(&cell, TimeModel::Paper), 0.0);
        assert_eq!(planned_ramp(&cell, TimeModel::Limits), cell.process.ramp_time());
    }

    #[test]
    fn a_path_piece_starts_and_ends_at_rest() {
        let (a, b) = ([0.0; 6], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let piece = Piece::Path {
            q: vec![a, b],
            s: vec![0.0, 1.0],
            ramp: 0.05,
            state: MotionState::Moving,
        };
        assert!((piece.duration() - 1.05).abs() < 1e-12);
        let speed = |t: f64| (piece.at(t + 1e-4)[0] - piece.at(t)[0]) / 1e-4;
        assert!(speed(0.0) < 0.01, "starts at rest: {}", speed(0.0));
        assert!((speed(0.5) - 1.0).abs() < 1e-6, "full speed mid-move");
        assert!(speed(1.05 - 1e-4) < 0.01, "ends at rest");
        assert_eq!(piece.at(piece.duration()), b);
    }
}
