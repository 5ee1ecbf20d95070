//! Collision-free gun moves for a robot (the paper's §3 and §4 together): the gun's point
//! path from the ant colony, the gun orientation along it, IK along the path, and the whole
//! arm and gun checked against the workpiece, with a via point by the geometric method where
//! the arm would collide.
//!
//! # Two-level collision detection (§4.1–4.2)
//! The paper divides the workpiece into regions, picks the one nearest each link (rough), then
//! measures sphere-centre-to-edge and capsule-axis-to-edge distances (accurate). Picking only
//! the nearest region is not conservative, so here the rough level is the distance field and
//! the AABB regions of [`weldcell_model::workpiece`]: **every** region within the clearance
//! bound of a capsule goes on to the accurate level, the exact distance from the capsule's
//! axis (a sphere is a capsule of length 0) to the triangles' faces and edges. Capsules the
//! rough level proves clear cost a few lookups.
//!
//! # Sampling
//! Between two checked configurations the robot moves linearly in joint space. Samples are
//! subdivided until no capsule end moves more than [`MAX_STEP`] between them; a capsule's
//! points move no more than its ends do, so between samples the clearance can dip by at most
//! `MAX_STEP / 2`, and every sample is required to clear `d_ws + MAX_STEP / 2`. No capsule can
//! pass a 6 mm wall between samples.
//!
//! # Via points (§4.3)
//! Where the arm (or the gun body) comes too close, the first offending sample gives the
//! capsule's closest point and the part's closest point; the via point is the gun's point at
//! that sample pushed along the separating direction (and, failing that, along the mean
//! approach direction, then straight up) by 30, 60, 100, 160 or 250 mm. Each candidate splits
//! the move in two legs, each planned again (gun path and arm), up to [`MAX_VIA_DEPTH`] level.
//!
//! # Retract
//! When the direct try collides, the move leaves the start along the torch axis (50, then
//! 100 mm), searches from there to the matching point before the goal, and arrives along the
//! goal's torch axis, holding the orientation on both straight legs — how a welder would move.
//!
//! # Orientation and IK
//! The torch orientation is interpolated (slerp) from the start pose to the goal pose, held
//! for the first and last quarter of the path and turned in the middle
//! ([`orientation_fraction`]); IK at each sample takes the solution nearest the previous one and refuses wrist flips
//! ([`weldcell_model::robot::Robot::ik_path`]). If no continuous Cartesian IK exists, the move
//! falls back to a joint-space move between the two end configurations, checked the same way.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use weldcell_model::Cell;
use weldcell_model::clearance::{WorkpieceParts, robot_workpiece};
use weldcell_model::geometry::P3;
use weldcell_model::kinematics::{DOF, Joints};
use weldcell_model::robot::{PosedRobot, Robot};

use crate::grid::VoxelGrid;
use crate::search::{AcoParams, SearchError, SegmentCheck, aco, astar};

/// Largest displacement of any capsule end between two checked samples (m).
pub const MAX_STEP: f64 = 0.004;
/// Levels of via points tried before a move is declared infeasible.
pub const MAX_VIA_DEPTH: usize = 1;
/// How far a via point is pushed from the offending sample (m), in the order tried.
const VIA_DISTANCES: [f64; 5] = [0.03, 0.06, 0.1, 0.16, 0.25];
/// Retract distances tried, in order: none, then leaving and arriving along the torch axis
/// by 50 mm and 100 mm before and after the free move (m).
const RETRACTS: [f64; 3] = [0.0, 0.05, 0.1];
/// Largest change of any joint between two samples of a move (rad): under the plan check's
/// [`weldcell_safety::plan_check::MAX_PLAN_STEP`].
pub const JOINT_STEP: f64 = 0.2;

/// Largest joint change between path samples before IK counts it as a flip (rad).
const FLIP_STEP: f64 = 0.25;

/// A checked move of one robot between two configurations.
#[derive(Clone, Debug)]
pub struct Move {
    /// Joint configurations along the move, start and end included; consecutive samples move
    /// no capsule end more than [`MAX_STEP`].
    pub samples: Vec<Joints>,
    /// The TCP polyline length (m).
    pub tcp_length: f64,
    /// Length added by obstacle avoidance over the straight TCP move (m).
    pub detour: f64,
    /// The straight gun move was blocked and the ant colony found the way.
    pub avoided: bool,
    /// Via points inserted for the arm.
    pub via_points: usize,
    /// The move fell back to joint interpolation (no continuous Cartesian IK).
    pub joint_space: bool,
    /// Smallest clearance of any capsule to the workpiece over the samples (m).
    pub min_clearance: f64,
    /// The gun point path from the search, for display.
    pub gun_points: Vec<P3>,
}

/// Why a move could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MoveError {
    /// The gun's point search failed.
    #[error("gun path: {0}")]
    Search(#[from] SearchError),
    /// Arm or gun collide and no via point helped.
    #[error(
        "the arm collides with the workpiece ({part}, clearance {clearance:.4} m) and no via point clears it"
    )]
    ArmCollision {
        /// The capsule that comes too close.
        part: String,
        /// Its clearance (m).
        clearance: f64,
    },
}

/// Which search finds the gun's way around obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Avoidance {
    /// The paper's ant colony (50 ants × 50 iterations) + shortcutting.
    #[default]
    Aco,
    /// A* on the same grid + the same shortcutting (the reference; much faster).
    AStar,
}

/// What a planner needs to plan moves in one cell.
pub struct MovePlanner<'a> {
    /// The cell.
    pub cell: &'a Cell,
    /// The voxel grid.
    pub grid: &'a VoxelGrid,
    /// Ant-colony parameters.
    pub aco: AcoParams,
    /// The search used for blocked gun moves.
    pub avoidance: Avoidance,
}

/// Extra clearance of the point search beyond the arm check's need, for the orientation
/// interpolation between the search's segments and the IK samples (m).
pub const POINT_SEARCH_SLACK: f64 = 0.001;

/// The radius the gun's tip point keeps from the workpiece in the point search: tip radius +
/// `d_ws` + the sampling margin [`MAX_STEP`] / 2 + [`POINT_SEARCH_SLACK`], so that a path the
/// search finds passes the arm check for the tip.
pub fn gun_clearance_radius(cell: &Cell, r: usize) -> f64 {
    tip_point_local(&cell.robots[r]).1 + cell.process.d_ws + 0.5 * MAX_STEP + POINT_SEARCH_SLACK
}

/// The gun's tip point in the flange frame for robot `r`: the end of the `tip` capsule nearer
/// the TCP, the centre of the sphere that the point search keeps `tip radius + d_ws` away.
pub fn tip_point_local(r: &Robot) -> (P3, f64) {
    let tcp = P3::from(r.tool.tcp.translation.vector);
    r.capsules
        .iter()
        .find(|c| c.tip)
        .map(|c| (if (c.a - tcp).norm() < (c.b - tcp).norm() { c.a } else { c.b }, c.radius))
        .unwrap_or((tcp, 0.0))
}

impl MovePlanner<'_> {
    /// The exact gun-point check for robot `r`: radius [`gun_clearance_radius`].
    pub fn segment_check(&self, r: usize) -> SegmentCheck<'_> {
        SegmentCheck { workpiece: &self.cell.workpiece, radius: gun_clearance_radius(self.cell, r) }
    }

    /// Plans robot `r`'s move from configuration `from` to `to` (both collision-free air-move
    /// configurations, e.g. approach points or home).
    pub fn plan(&self, r: usize, from: &Joints, to: &Joints) -> Result<Move, MoveError> {
        self.plan_depth(r, from, to, 0)
    }

    fn plan_depth(
        &self,
        r: usize,
        from: &Joints,
        to: &Joints,
        depth: usize,
    ) -> Result<Move, MoveError> {
        let mut last_hit = None;
        let mut last_gun = Vec::new();
        let mut search_error = None;
        for retract in RETRACTS {
            match self.attempt(r, from, to, retract) {
                Ok(Ok(m)) => return Ok(m),
                Ok(Err((hit, gun))) => {
                    if hit.is_some() || last_hit.is_none() {
                        last_hit = hit;
                    }
                    if !gun.is_empty() {
                        last_gun = gun;
                    }
                }
                Err(e) => search_error = Some(e),
            }
        }
        if last_gun.is_empty() {
            return Err(search_error
                .unwrap_or(MoveError::ArmCollision { part: "IK".into(), clearance: 0.0 }));
        }
        self.via(r, from, to, depth, last_hit, &last_gun)
    }

    /// One try: leave the start along the torch axis by `retract` (0: not at all), find the
    /// gun's way to the point `retract` before the goal, arrive along the goal's torch axis;
    /// IK along it and the arm check. `Ok(Err(..))` carries the first collision (or none, if
    /// the IK failed) and the gun path tried.
    #[allow(clippy::type_complexity)]
    fn attempt(
        &self,
        r: usize,
        from: &Joints,
        to: &Joints,
        retract: f64,
    ) -> Result<Result<Move, (Option<Hit>, Vec<P3>)>, MoveError> {
        let robot = &self.cell.robots[r];
        let check = self.segment_check(r);
        let (tip_l, _) = tip_point_local(robot);
        let (f_from, f_to) = (flange_world(robot, from), flange_world(robot, to));
        let (a, b) = (f_from * tip_l, f_to * tip_l);
        let straight =
            (robot.tcp(to).translation.vector - robot.tcp(from).translation.vector).norm();
        let (a2, b2) = if retract > 0.0 {
            let za = robot.tcp(from).rotation * nalgebra::Vector3::z();
            let zb = robot.tcp(to).rotation * nalgebra::Vector3::z();
            let (a2, b2) = (a - za * retract, b - zb * retract);
            if !check.clear(&a, &a2) || !check.clear(&b2, &b) {
                return Ok(Err((None, Vec::new())));
            }
            (a2, b2)
        } else {
            (a, b)
        };
        let (middle, avoided) = if check.clear(&a2, &b2) {
            (vec![a2, b2], false)
        } else {
            let found = match self.avoidance {
                Avoidance::Aco => aco(self.grid, &check, &a2, &b2, &self.aco)?,
                Avoidance::AStar => astar(self.grid, &check, &a2, &b2)?,
            };
            (found.points, true)
        };
        let mut gun = Vec::with_capacity(middle.len() + 2);
        if retract > 0.0 {
            gun.push(a);
        }
        gun.extend_from_slice(&middle);
        if retract > 0.0 {
            gun.push(b);
        }
        let total: f64 = gun.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let hold = if retract > 0.0 { retract } else { 0.25 * total };
        let result =
            self.cartesian(r, from, to, &gun, hold).or_else(|| self.joint_space(r, from, to));
        let Some((samples, tcp_length, joint_space)) = result else { return Ok(Err((None, gun))) };
        match self.first_collision(r, &samples) {
            None => {
                let min_clearance = self.min_clearance(r, &samples);
                Ok(Ok(Move {
                    samples,
                    tcp_length,
                    detour: (tcp_length - straight).max(0.0),
                    avoided: avoided || retract > 0.0,
                    via_points: 0,
                    joint_space,
                    min_clearance,
                    gun_points: gun,
                }))
            }
            Some(hit) => Ok(Err((Some(hit), gun))),
        }
    }

    /// Tries via points for a move that collides (or has no IK); see the module doc.
    fn via(
        &self,
        r: usize,
        from: &Joints,
        to: &Joints,
        depth: usize,
        hit: Option<Hit>,
        gun: &[P3],
    ) -> Result<Move, MoveError> {
        let robot = &self.cell.robots[r];
        let (part, clearance) = hit
            .as_ref()
            .map(|h| (robot.capsules[h.part].name.clone(), h.clearance))
            .unwrap_or(("IK".into(), 0.0));
        if depth >= MAX_VIA_DEPTH {
            return Err(MoveError::ArmCollision { part, clearance });
        }
        let (tip_l, _) = tip_point_local(robot);
        let base_point = hit.as_ref().map(|h| h.tip).unwrap_or_else(|| gun[gun.len() / 2]);
        let up_from = flange_world(robot, from).rotation * nalgebra::Vector3::z();
        let up_to = flange_world(robot, to).rotation * nalgebra::Vector3::z();
        // The mean approach direction: against the torch axis.
        let mean_up = -(up_from + up_to);
        let mut dirs = Vec::new();
        if let Some(h) = &hit {
            dirs.push(h.away);
        }
        if mean_up.norm() > 1e-6 {
            dirs.push(mean_up.normalize());
        }
        dirs.push(nalgebra::Vector3::z());
        let check = self.segment_check(r);
        let rot = slerp_at(robot, from, to, 0.5);
        for dir in dirs {
            for dist in VIA_DISTANCES {
                let v = base_point + dir * dist;
                if !check.clear(&v, &v) {
                    continue;
                }
                // The via configuration: the tip at v, the orientation halfway.
                let flange_rot = rot * robot.tool.tcp.rotation.inverse();
                let flange = Isometry3::from_parts(
                    Translation3::from(v.coords - (flange_rot * tip_l.coords)),
                    flange_rot,
                );
                let tcp = flange * robot.tool.tcp;
                let mid_ref: Joints = std::array::from_fn(|i| 0.5 * (from[i] + to[i]));
                let Some(qv) = robot.ik_tcp(&tcp, &mid_ref).first().copied() else { continue };
                if self.first_collision(r, &[qv]).is_some() {
                    continue;
                }
                let (Ok(m1), Ok(m2)) = (
                    self.plan_depth(r, from, &qv, depth + 1),
                    self.plan_depth(r, &qv, to, depth + 1),
                ) else {
                    continue;
                };
                let straight =
                    (robot.tcp(to).translation.vector - robot.tcp(from).translation.vector).norm();
                let mut samples = m1.samples;
                samples.extend_from_slice(&m2.samples[1..]);
                let mut gun_points = m1.gun_points;
                gun_points.extend_from_slice(&m2.gun_points[1..]);
                let tcp_length = m1.tcp_length + m2.tcp_length;
                return Ok(Move {
                    samples,
                    tcp_length,
                    detour: (tcp_length - straight).max(0.0),
                    avoided: true,
                    via_points: 1 + m1.via_points + m2.via_points,
                    joint_space: m1.joint_space || m2.joint_space,
                    min_clearance: m1.min_clearance.min(m2.min_clearance),
                    gun_points,
                });
            }
        }
        Err(MoveError::ArmCollision { part, clearance })
    }

    /// Cartesian move along the gun points: IK at samples dense enough for [`MAX_STEP`].
    fn cartesian(
        &self,
        r: usize,
        from: &Joints,
        to: &Joints,
        gun: &[P3],
        hold: f64,
    ) -> Option<(Vec<Joints>, f64, bool)> {
        let robot = &self.cell.robots[r];
        let (tip_l, _) = tip_point_local(robot);
        let total: f64 = gun.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        // TCP poses every 2 mm of gun travel (fine enough that IK stays continuous); then
        // refine in joint space for MAX_STEP.
        let n = ((total / 0.002).ceil() as usize).max(1);
        let mut poses = Vec::with_capacity(n + 1);
        let mut seg = 0usize;
        let mut seg_start = 0.0;
        for k in 0..=n {
            let s = total * k as f64 / n as f64;
            while seg + 1 < gun.len() - 1 && s > seg_start + (gun[seg + 1] - gun[seg]).norm() {
                seg_start += (gun[seg + 1] - gun[seg]).norm();
                seg += 1;
            }
            let l = (gun[seg + 1] - gun[seg]).norm();
            let t = if l > 0.0 { ((s - seg_start) / l).clamp(0.0, 1.0) } else { 0.0 };
            let p = gun[seg] + (gun[seg + 1] - gun[seg]) * t;
            let rot = slerp_at(robot, from, to, orientation_fraction(s, total, hold));
            let flange_rot = rot * robot.tool.tcp.rotation.inverse();
            let flange = Isometry3::from_parts(
                Translation3::from(p.coords - flange_rot * tip_l.coords),
                flange_rot,
            );
            poses.push(flange * robot.tool.tcp);
        }
        // IK along the path: first each sample's solution nearest the previous one; if that
        // ends on another branch than the goal's, each sample's solution nearest the joint
        // interpolation of start and goal. Either way no joint may jump (a flip).
        let axisym = robot.gun_is_axisymmetric();
        // The last joint may end a whole number of turns away from the goal's: the torch is
        // axisymmetric, so the robot spins it in place at the end (see `Move::spin`).
        let ends_on_goal = |qs: &[Joints]| {
            qs.last().is_some_and(|l| {
                (0..DOF - 1).all(|i| (l[i] - to[i]).abs() <= 1e-4)
                    && if axisym {
                        weldcell_model::kinematics::wrap(l[5] - to[5]).abs() <= 1e-4
                    } else {
                        (l[5] - to[5]).abs() <= 1e-4
                    }
            })
        };
        let first = robot.ik_path(&poses, from, FLIP_STEP);
        let qs = match first {
            Ok(qs) if ends_on_goal(&qs) => qs,
            _ => {
                let mut qs = Vec::with_capacity(poses.len());
                let mut prev = *from;
                for (k, pose) in poses.iter().enumerate() {
                    let f = k as f64 / (poses.len() - 1).max(1) as f64;
                    let reference: Joints =
                        std::array::from_fn(|i| from[i] + (to[i] - from[i]) * f);
                    let q = *robot.ik_tcp(pose, &reference).first()?;
                    if (0..DOF).any(|i| (q[i] - prev[i]).abs() > FLIP_STEP) {
                        return None;
                    }
                    qs.push(q);
                    prev = q;
                }
                if !ends_on_goal(&qs) {
                    return None;
                }
                qs
            }
        };
        let mut samples = vec![*from];
        samples.extend_from_slice(&qs[1..]);
        let end = *samples.last()?;
        *samples.last_mut()? = [to[0], to[1], to[2], to[3], to[4], end[5]];
        if (end[5] - to[5]).abs() > 1e-4 {
            // The in-place spin of the last joint onto the goal's winding.
            samples.push(*to);
        }
        let samples = self.densify(r, &samples);
        let tcp_length = tcp_length(robot, &samples);
        Some((samples, tcp_length, false))
    }

    /// Joint-space move from `from` to `to`, densified.
    fn joint_space(
        &self,
        r: usize,
        from: &Joints,
        to: &Joints,
    ) -> Option<(Vec<Joints>, f64, bool)> {
        let samples = self.densify(r, &[*from, *to]);
        let robot = &self.cell.robots[r];
        Some((samples.clone(), tcp_length(robot, &samples), true))
    }

    /// Subdivides linearly in joint space until no capsule end moves more than [`MAX_STEP`]
    /// and no joint more than [`JOINT_STEP`] (a turn of the last joint of an axisymmetric gun
    /// moves no capsule end, yet every role refuses a plan step of over
    /// [`weldcell_safety::plan_check::MAX_PLAN_STEP`] on any joint).
    pub fn densify(&self, r: usize, qs: &[Joints]) -> Vec<Joints> {
        let robot = &self.cell.robots[r];
        let mut out = vec![qs[0]];
        let mut links = Vec::new();
        let mut pa = PosedRobot::default();
        let mut pb = PosedRobot::default();
        for w in qs.windows(2) {
            robot.pose_capsules(&w[0], &mut links, &mut pa);
            robot.pose_capsules(&w[1], &mut links, &mut pb);
            let moved = pa
                .caps
                .iter()
                .zip(&pb.caps)
                .map(|(a, b)| (a.a - b.a).norm().max((a.b - b.b).norm()))
                .fold(0.0, f64::max);
            let turned = (0..DOF).map(|i| (w[1][i] - w[0][i]).abs()).fold(0.0, f64::max);
            let k = ((moved / MAX_STEP).ceil() as usize)
                .max((turned / JOINT_STEP).ceil() as usize)
                .max(1);
            for s in 1..=k {
                let t = s as f64 / k as f64;
                out.push(std::array::from_fn(|i| w[0][i] + (w[1][i] - w[0][i]) * t));
            }
        }
        out
    }

    /// The first sample whose clearance (any capsule) is under `d_ws + MAX_STEP / 2`.
    fn first_collision(&self, r: usize, samples: &[Joints]) -> Option<Hit> {
        let robot = &self.cell.robots[r];
        let need = self.cell.process.d_ws + 0.5 * MAX_STEP;
        let mut links = Vec::new();
        let mut posed = PosedRobot::default();
        let (tip_l, _) = tip_point_local(robot);
        for q in samples {
            robot.pose_capsules(q, &mut links, &mut posed);
            if let Some(c) =
                robot_workpiece(robot, &posed, &self.cell.workpiece, WorkpieceParts::All, need)
                && c.distance < need
            {
                let d = c.p1 - c.p2;
                let away = if d.norm() > 1e-9 { d.normalize() } else { nalgebra::Vector3::z() };
                return Some(Hit {
                    part: c.part1,
                    clearance: c.distance,
                    away,
                    tip: flange_world(robot, q) * tip_l,
                });
            }
        }
        None
    }

    fn min_clearance(&self, r: usize, samples: &[Joints]) -> f64 {
        let robot = &self.cell.robots[r];
        let mut links = Vec::new();
        let mut posed = PosedRobot::default();
        samples
            .iter()
            .map(|q| {
                robot.pose_capsules(q, &mut links, &mut posed);
                robot_workpiece(robot, &posed, &self.cell.workpiece, WorkpieceParts::All, 0.05)
                    .map_or(0.05, |c| c.distance)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// A collision found at a sample.
#[derive(Clone, Debug)]
struct Hit {
    part: usize,
    clearance: f64,
    away: nalgebra::Vector3<f64>,
    tip: P3,
}

fn flange_world(r: &Robot, q: &Joints) -> Isometry3<f64> {
    r.base * r.chain.flange(q)
}

/// How far the torch has turned from its start orientation toward its goal orientation after
/// `s` of a path of length `total`: it keeps the start orientation for the first `hold`
/// (leaving the joint along its approach axis), turns smoothly in between, away from the
/// part, and arrives along the goal's approach axis for the last `hold`.
pub fn orientation_fraction(s: f64, total: f64, hold: f64) -> f64 {
    let span = total - 2.0 * hold;
    if span <= 1e-12 {
        return if s < 0.5 * total { 0.0 } else { 1.0 };
    }
    let u = ((s - hold) / span).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// The TCP orientation at fraction `t` between the poses at `from` and `to`.
fn slerp_at(r: &Robot, from: &Joints, to: &Joints, t: f64) -> UnitQuaternion<f64> {
    let a = r.tcp(from).rotation;
    let b = r.tcp(to).rotation;
    a.try_slerp(&b, t, 1e-9).unwrap_or(if t < 0.5 { a } else { b })
}

/// TCP polyline length over joint samples.
pub fn tcp_length(r: &Robot, samples: &[Joints]) -> f64 {
    samples
        .windows(2)
        .map(|w| (r.tcp(&w[1]).translation.vector - r.tcp(&w[0]).translation.vector).norm())
        .sum()
}
