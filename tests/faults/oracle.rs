//! The oracle of the fault tests: the invariant checks I1 (against the event log), I2 (where a
//! robot's own trace says it stood) and I3 (welds, by the counter and by the joint angles).
//!
//! The oracle does not see what the coordinator saw: it reads the agents' traces (joint
//! angles on each agent's own tick, with Unix timestamps), computes link poses with its own
//! forward kinematics straight from the URDF (urdf-rs + nalgebra, not `model::kinematics`),
//! and distances with parry3d-f64 (not `model::clearance`). It takes only static data from
//! the cell: base poses and the capsules' link-frame geometry.

#![allow(dead_code)]

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use weldcell_proto::event_log::{LogEvent, LogRecord};

use crate::harness::{HELD, HOLD_STOP_WALL_NS, LEASE_WALL_NS, TICK_NS, TRACE_SLACK_NS, Tick, cell};

/// One joint of the oracle's chain: its child link, origin, and axis with joint index if
/// actuated.
type FkJoint = (String, Isometry3<f64>, Option<(Unit<Vector3<f64>>, usize)>);

/// The oracle's own forward kinematics, from the URDF text.
pub struct Fk {
    /// Per chain joint from the base.
    joints: Vec<FkJoint>,
}

impl Fk {
    pub fn from_urdf(text: &str, base_link: &str, flange: &str) -> Fk {
        let robot = urdf_rs::read_from_string(text).unwrap();
        // Walk parent → child from the flange back to the base, then reverse.
        let mut chain = Vec::new();
        let mut link = flange.to_string();
        while link != base_link {
            let j =
                robot.joints.iter().find(|j| j.child.link == link).expect("a chain to the base");
            chain.push(j.clone());
            link = j.parent.link.clone();
        }
        chain.reverse();
        let mut k = 0;
        let joints = chain
            .iter()
            .map(|j| {
                let o = &j.origin;
                let iso = Isometry3::from_parts(
                    Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                );
                let axis = match j.joint_type {
                    urdf_rs::JointType::Fixed => None,
                    _ => {
                        let a = Unit::new_normalize(Vector3::new(
                            j.axis.xyz[0],
                            j.axis.xyz[1],
                            j.axis.xyz[2],
                        ));
                        k += 1;
                        Some((a, k - 1))
                    }
                };
                (j.child.link.clone(), iso, axis)
            })
            .collect();
        Fk { joints }
    }

    /// Every link's pose in the base frame, by link name.
    pub fn links(&self, base_link: &str, q: &[f64; 6]) -> HashMap<String, Isometry3<f64>> {
        let mut out = HashMap::new();
        let mut t = Isometry3::identity();
        out.insert(base_link.to_string(), t);
        for (child, origin, axis) in &self.joints {
            t *= origin;
            if let Some((a, i)) = axis {
                t *= UnitQuaternion::from_axis_angle(a, q[*i]);
            }
            out.insert(child.clone(), t);
        }
        out
    }
}

/// The oracle: robot capsules from the true trajectories, distance by parry3d-f64.
pub struct Oracle {
    fk: Vec<Fk>,
    cell: &'static weldcell_model::Cell,
}

impl Oracle {
    pub fn new() -> Oracle {
        Oracle::of(cell())
    }

    /// The oracle of a cell whose robots are all IRB 2400 (the default cell's URDF).
    pub fn of(c: &'static weldcell_model::Cell) -> Oracle {
        let text = include_str!("../../cells/default/irb2400.urdf");
        let fk = c
            .robots
            .iter()
            .map(|r| {
                let flange = r.chain.joints.last().unwrap().child.clone();
                Fk::from_urdf(text, &r.chain.base_link, &flange)
            })
            .collect();
        Oracle { fk, cell: c }
    }

    fn capsules(&self, r: usize, q: &[f64; 6]) -> Vec<parry3d_f64::shape::Capsule> {
        use parry3d_f64::math::Vector;
        let robot = &self.cell.robots[r];
        let links = self.fk[r].links(&robot.chain.base_link, q);
        // Link index → link name: the chain's static structure (index 0 = base link).
        let name = |i: usize| {
            if i == 0 {
                robot.chain.base_link.clone()
            } else {
                robot.chain.joints[i - 1].child.clone()
            }
        };
        robot
            .capsules
            .iter()
            .map(|c| {
                let t = robot.base * links[&name(c.link)];
                let (a, b): (Point3<f64>, Point3<f64>) = (t * c.a, t * c.b);
                parry3d_f64::shape::Capsule::new(
                    Vector::new(a.x, a.y, a.z),
                    Vector::new(b.x, b.y, b.z),
                    c.radius,
                )
            })
            .collect()
    }

    /// Smallest robot–robot distance (m) with r1 at `qa`, r2 at `qb`; negative (the deepest
    /// penetration) where capsules overlap.
    pub fn distance(&self, qa: &[f64; 6], qb: &[f64; 6]) -> f64 {
        self.distance_of(0, qa, 1, qb)
    }

    /// Smallest distance (m) between robot `ra` at `qa` and robot `rb` at `qb` (signed as
    /// [`Oracle::distance`]).
    pub fn distance_of(&self, ra: usize, qa: &[f64; 6], rb: usize, qb: &[f64; 6]) -> f64 {
        use parry3d_f64::math::Pose;
        let (a, b) = (self.capsules(ra, qa), self.capsules(rb, qb));
        let mut d = f64::INFINITY;
        for x in &a {
            for y in &b {
                let mut e = parry3d_f64::query::distance(&Pose::IDENTITY, x, &Pose::IDENTITY, y)
                    .unwrap()
                    .distance;
                if e <= 0.0 {
                    // Overlapping: the (negative) penetration depth, as the coordinator's
                    // clearance is signed.
                    e = parry3d_f64::query::contact(&Pose::IDENTITY, x, &Pose::IDENTITY, y, 0.0)
                        .unwrap()
                        .map_or(0.0, |c| c.dist.min(0.0));
                }
                d = d.min(e);
            }
        }
        d
    }

    /// The distance over time: at every tick of either trace, each robot at its latest true
    /// configuration (wall clock, ns). Both traces must have started.
    pub fn timeline(&self, r1: &[Tick], r2: &[Tick]) -> Vec<(u64, f64)> {
        self.pair_timeline((0, r1), (1, r2))
    }

    /// [`Oracle::timeline`] for robots `a.0` and `b.0` of the cell, on their traces.
    pub fn pair_timeline(&self, a: (usize, &[Tick]), b: (usize, &[Tick])) -> Vec<(u64, f64)> {
        let mut all: Vec<(u64, usize, [f64; 6])> =
            a.1.iter()
                .map(|t| (t.wall_ns, 0, t.q))
                .chain(b.1.iter().map(|t| (t.wall_ns, 1, t.q)))
                .collect();
        all.sort_by_key(|x| x.0);
        let mut latest: [Option<[f64; 6]>; 2] = [None, None];
        let mut out = Vec::new();
        for (w, r, q) in all {
            latest[r] = Some(q);
            if let [Some(qa), Some(qb)] = latest {
                out.push((w, self.distance_of(a.0, &qa, b.0, &qb)));
            }
        }
        out
    }
}

/// I1: every moment the oracle finds under d_safe lies in a violation episode of the log
/// (from its `violation` to its `violation_end`, ± `slack_ns` for the pose's way to the
/// coordinator). Returns the smallest distance.
pub fn check_i1(timeline: &[(u64, f64)], events: &[LogRecord], slack_ns: u64) -> f64 {
    let d_safe = cell().process.d_safe;
    let mut episodes = Vec::new();
    let mut open = None;
    for e in events {
        let w = e.wall_ns;
        match &e.event {
            LogEvent::Violation { other, .. } if other != "workpiece" => open = Some(w),
            LogEvent::ViolationEnd { other, .. } if other != "workpiece" => {
                if let Some(a) = open.take() {
                    episodes.push((a, w));
                }
            }
            _ => {}
        }
    }
    if let Some(a) = open {
        episodes.push((a, u64::MAX));
    }
    let mut min = f64::INFINITY;
    for &(w, d) in timeline {
        min = min.min(d);
        if d < d_safe {
            assert!(
                episodes.iter().any(|&(a, b)| w + slack_ns >= a && w <= b.saturating_add(slack_ns)),
                "I1: the robots were {d:.4} m apart at {w} ns with no violation event for that moment (episodes {episodes:?})"
            );
        }
    }
    min
}

/// I3 for `robot`'s true trace against the plan file: its weld count only ever steps up by
/// one and ends at `done`, and, from the joint angles alone ([`check_dwells`]), no weld pose
/// was visited twice and exactly `done` were dwelt in full. Returns the visits cut short.
pub fn check_i3(ticks: &[Tick], plan: &Path, robot: &str, done: u32) -> u32 {
    for w in ticks.windows(2) {
        assert!(
            w[1].welds == w[0].welds || w[1].welds == w[0].welds + 1,
            "I3: {robot}'s welds went {} → {}",
            w[0].welds,
            w[1].welds
        );
    }
    assert_eq!(
        ticks.last().map(|t| t.welds),
        Some(done),
        "I3: {robot} ends with every weld done once"
    );
    check_dwells(ticks, plan, robot, done)
}

/// I3 from the joint angles alone, not the agent's weld counter: in `robot`'s true trace,
/// each task's weld configuration (from the plan file) is reached in at most one visit — a
/// robot that left a weld pose never comes back to it, so no weld is done twice — and the
/// visits that dwell the cell's whole weld time are exactly `done` (the others, cut short,
/// are returned). A counted visit's dwell is bounded by the true time from the tick before its
/// first tick at the pose to the tick at which the counter rose (a tick's motion may end the
/// approach and begin the dwell): a tick is 2 ms, a weld 500 ms, so a weld counted short
/// cannot pass, and time held at the pose after the count is not taken for welding; a visit
/// never counted is a cut weld. A restarted agent's clock starting again counts no time.
fn check_dwells(ticks: &[Tick], plan: &Path, robot: &str, done: u32) -> u32 {
    let tasks = plan_tasks(plan, robot);
    let (full, cut) = dwelt(ticks, &tasks, robot);
    assert_eq!(
        full.len() as u32,
        done,
        "I3 by the joint angles: {robot} dwelt the whole weld time at {} joints",
        full.len()
    );
    cut
}

/// `robot`'s tasks in a plan file (JSON values).
pub fn plan_tasks(plan: &Path, robot: &str) -> Vec<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(plan).unwrap()).unwrap();
    let rp = v["robots"].as_array().unwrap().iter().find(|r| r["robot"] == robot).unwrap();
    rp["tasks"].as_array().unwrap().clone()
}

/// `robot`'s tasks over every plan it followed, in order (a joint of a later plan that an
/// earlier one already had is not added again).
pub fn tasks_over(plans: &[&Path], robot: &str) -> Vec<serde_json::Value> {
    let mut all: Vec<serde_json::Value> = Vec::new();
    for p in plans {
        for t in plan_tasks(p, robot) {
            if !all.iter().any(|x| x["joint"] == t["joint"]) {
                all.push(t);
            }
        }
    }
    all
}

/// The joints of `tasks` whose weld pose `robot`'s true trace dwelt at for the whole weld
/// time, and the number of visits cut short; a weld pose visited twice fails (see
/// [`check_dwells`]).
pub fn dwelt(ticks: &[Tick], tasks: &[serde_json::Value], robot: &str) -> (Vec<String>, u32) {
    let weld_time = cell().process.weld_time;
    // The interval of true time between two ticks (a restarted agent's clock starts again).
    let gap = |i: usize| {
        if i > 0 && ticks[i].t > ticks[i - 1].t { ticks[i].t - ticks[i - 1].t } else { 0.0 }
    };
    let (mut full, mut cut) = (Vec::new(), 0u32);
    let mut short = Vec::new();
    for t in tasks {
        let w: Vec<f64> =
            t["weld_q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        let at = |k: &Tick| (0..6).all(|i| (k.q[i] - w[i]).abs() < 1e-6);
        // Each visit: the ticks at the pose, first..=last. The dwell lies within the true time
        // from the tick before the first to the tick after the last (a tick's motion may end
        // in the approach and begin the dwell, or end the dwell and begin the retract).
        let mut visits: Vec<(usize, usize)> = Vec::new();
        for (i, k) in ticks.iter().enumerate() {
            if at(k) {
                match visits.last_mut() {
                    Some((_, last)) if *last + 1 == i => *last = i,
                    _ => visits.push((i, i)),
                }
            }
        }
        assert!(
            visits.len() <= 1,
            "I3: {robot} came back to joint {}'s weld pose ({} visits)",
            t["joint"],
            visits.len()
        );
        let Some(&(first, last)) = visits.first() else { continue };
        // Counted or not: the tick of this visit (or the one after it) at which the weld
        // counter rose. A visit the agent never counted is a cut weld, however long the robot
        // then stood there; a counted one must have dwelt the whole weld time before the count
        // (time held at the pose after it is not welding).
        let before = ticks[first.saturating_sub(1)].welds;
        let end = (last + 1).min(ticks.len() - 1);
        match (first..=end).find(|&k| ticks[k].welds > before) {
            Some(k) => {
                let upper: f64 = (first..=k).map(gap).sum();
                if upper >= weld_time - 1e-9 {
                    full.push(t["joint"].as_str().unwrap_or("?").to_string());
                } else {
                    short.push((t["joint"].clone(), upper));
                }
            }
            None => cut += 1,
        }
    }
    assert!(short.is_empty(), "I3: {robot} counted welds it did not dwell in full: {short:?}");
    (full, cut)
}

/// Wall time (ns) from which on the robot stood still up to `until_ns`: of the ticks recorded
/// in `[from_ns, until_ns]`, the first of the run at the end that all have the last one's
/// configuration — the tick that recorded the robot's last bit of motion (or the window's
/// first tick, if it did not move in the window). `None` if no tick lies in the window.
pub fn stopped_at(ticks: &[Tick], from_ns: u64, until_ns: u64) -> Option<u64> {
    let window: Vec<&Tick> =
        ticks.iter().filter(|t| t.wall_ns >= from_ns && t.wall_ns <= until_ns).collect();
    let last = window.last()?;
    let mut stop = last.wall_ns;
    for t in window.iter().rev() {
        if t.q.iter().zip(&last.q).any(|(a, b)| (a - b).abs() > 1e-9) {
            break;
        }
        stop = t.wall_ns;
    }
    Some(stop)
}

/// How a robot whose leases stopped coming stood (I2 on its own trace), [`lease_stop`].
#[derive(Clone, Copy, Debug)]
pub struct LeaseStop {
    /// Wall time of the robot's last tick recorded at or before the cut: no lease can rest on
    /// a later pose of it (a `Go` runs out one lease after the pose it was decided on, on the
    /// agent's own clock, however late it arrives).
    pub basis_ns: u64,
    /// The first tick of its standing tail ([`stopped_at`]).
    pub stop_ns: u64,
    /// The recorded interval of that tick from the one before: the tick in which the lease
    /// ran out (nominally [`TICK_NS`]); the trace sees the stop at the first tick after it.
    pub tick_ns: u64,
    /// The robot's state at that tick: `STOPPED` when its lease ran out; `HELD` when a `Hold`
    /// (or `Stop`) came first; a moving state when it stood at a joint (welding) under its Go.
    pub state: u8,
    /// The cut (ns, wall).
    pub cut_ns: u64,
}

impl LeaseStop {
    /// Stop after the last pose a lease can rest on (ms).
    pub fn ms(&self) -> f64 {
        self.stop_ns.saturating_sub(self.basis_ns) as f64 * 1e-6
    }
    /// The bound (ns after `basis_ns`): the lease plus the one tick in which it ran out (its
    /// recorded interval), plus [`TRACE_SLACK_NS`]; for a robot a `Hold` braked instead, that
    /// Hold came at the latest at the robot's tick after the cut, and the braking lasts
    /// [`HOLD_STOP_WALL_NS`], seen a tick later.
    pub fn bound_ns(&self) -> u64 {
        TRACE_SLACK_NS
            + if self.state == HELD {
                (self.cut_ns - self.basis_ns) + TICK_NS + HOLD_STOP_WALL_NS + self.tick_ns
            } else {
                LEASE_WALL_NS + self.tick_ns
            }
    }
    /// Asserts the bound.
    #[track_caller]
    pub fn assert_within(&self, robot: &str) {
        assert!(
            self.stop_ns <= self.basis_ns + self.bound_ns(),
            "I2: {robot} stood {:.2} ms after its last answerable pose, over the bound {:.2} ms: {self:?}",
            self.ms(),
            self.bound_ns() as f64 * 1e-6
        );
    }
}

/// I2 for a robot left without leases from `cut_ns` at the latest (its coordinator dead, its
/// link down, its relay stalled — `cut_ns` taken once that is certain): where its own trace
/// says it stood, up to `until_ns`. The trace records no lease receipt, so the last lease's
/// basis is bounded by the last pose the robot sent before the cut.
pub fn lease_stop(ticks: &[Tick], cut_ns: u64, until_ns: u64) -> LeaseStop {
    let basis = ticks.iter().rev().find(|t| t.wall_ns <= cut_ns).expect("a tick before the cut");
    let stop_ns = stopped_at(ticks, basis.wall_ns, until_ns).expect("ticks after the cut");
    let i = ticks.iter().position(|t| t.wall_ns == stop_ns).unwrap();
    LeaseStop {
        basis_ns: basis.wall_ns,
        stop_ns,
        tick_ns: if i > 0 { stop_ns - ticks[i - 1].wall_ns } else { 0 },
        state: ticks[i].state,
        cut_ns,
    }
}

/// The first event `ev` (its kind's name, [`LogEvent::name`]) of `robot` logged at or after
/// `from_ns` (its wall time).
pub fn event_at(events: &[LogRecord], ev: &str, robot: &str, from_ns: u64) -> Option<u64> {
    events
        .iter()
        .find(|x| x.event.name() == ev && x.event.robot() == Some(robot) && x.wall_ns >= from_ns)
        .map(|x| x.wall_ns)
}
