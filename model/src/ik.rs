//! Inverse kinematics of a robot: the OPW closed form where the arm is ortho-parallel with a
//! spherical wrist ([`Opw`]), else a general numerical solver ([`NumericIk`]) over the URDF's
//! own chain, for 6-axis arms such as Universal Robots' whose wrist axes do not meet.
//!
//! The numerical solver is damped least squares (Levenberg–Marquardt on the flange pose's
//! position and rotation error, the geometric Jacobian of the chain) from a fixed set of
//! starts spread over the joint ranges, plus the caller's reference configuration first, so
//! that the same pose always gives the same solutions in the same order. A solution counts
//! when the flange lies within [`NUMERIC_TOLERANCE`] of the pose (metres and radians), about
//! a thousandth of what the plan check allows a weld configuration off its joint.

use nalgebra::{Isometry3, Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::kinematics::{Chain, DOF, JointLimit, Joints, Opw, solutions_near, wrap};

/// Largest position (m) and rotation (rad) error of a numerical solution.
pub const NUMERIC_TOLERANCE: f64 = 1e-6;
/// Starts of the numerical solver besides the reference (a Halton sequence over the ranges).
pub const NUMERIC_STARTS: usize = 32;
/// Iterations of one numerical start at most.
const MAX_ITERATIONS: usize = 80;
/// Largest change of one joint in one iteration (rad).
const MAX_STEP: f64 = 0.4;

/// The inverse kinematics a robot uses.
#[derive(Clone, Debug)]
pub enum Ik {
    /// Closed-form OPW, verified against the chain at load.
    Opw(Opw),
    /// Damped least squares with restarts, on the chain itself.
    Numeric(NumericIk),
}

impl Ik {
    /// The solver for `chain`: OPW if its structure is (and verifies), else numerical, with
    /// the reason it is not OPW.
    pub fn for_chain(chain: &Chain) -> (Ik, Option<String>) {
        match Opw::from_chain(chain) {
            Ok(o) => (Ik::Opw(o), None),
            Err(e) => (Ik::Numeric(NumericIk::new(chain, e.0.clone())), Some(e.0)),
        }
    }

    /// Every solution found for a flange pose (base frame), each joint in (−π, π]; joint
    /// limits not applied.
    pub fn inverse(&self, flange: &Isometry3<f64>) -> Vec<Joints> {
        match self {
            Ik::Opw(o) => o.inverse(flange),
            Ik::Numeric(n) => n.inverse(flange, None),
        }
    }

    /// Solutions within `limits`, each joint at its representative nearest `reference`,
    /// nearest `reference` first (see [`Opw::solutions_within`]).
    pub fn solutions_within(
        &self,
        flange: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        reference: &Joints,
    ) -> Vec<Joints> {
        match self {
            Ik::Opw(o) => o.solutions_within(flange, limits, reference),
            Ik::Numeric(n) => {
                solutions_near(&n.inverse(flange, Some(reference)), limits, reference)
            }
        }
    }

    /// The solution within `limits` nearest `reference`, for tracking a path: the numerical
    /// solver starts from `reference` alone first, and tries every start only if that fails.
    pub fn nearest_within(
        &self,
        flange: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        reference: &Joints,
    ) -> Option<Joints> {
        match self {
            Ik::Opw(o) => o.solutions_within(flange, limits, reference).into_iter().next(),
            Ik::Numeric(n) => n
                .solve(flange, reference)
                .and_then(|q| solutions_near(&[q], limits, reference).into_iter().next())
                .or_else(|| self.solutions_within(flange, limits, reference).into_iter().next()),
        }
    }

    /// Distance (m) from the shoulder to the wrist for a flange pose: how far out of reach a
    /// pose without solutions is.
    pub fn shoulder_distance(&self, flange: &Isometry3<f64>) -> f64 {
        match self {
            Ik::Opw(o) => o.shoulder_distance(flange),
            Ik::Numeric(n) => (n.wrist(flange) - n.shoulder).norm(),
        }
    }

    /// The wrist point for a flange pose (base frame): the OPW wrist centre, or for a
    /// numerical arm the point on the flange axis where joint 6 sits.
    pub fn wrist_centre(&self, flange: &Isometry3<f64>) -> Vector3<f64> {
        match self {
            Ik::Opw(o) => o.wrist_centre(flange),
            Ik::Numeric(n) => n.wrist(flange),
        }
    }

    /// The solver in words, for `check`.
    pub fn describe(&self) -> String {
        match self {
            Ik::Opw(o) => {
                let p = &o.p;
                format!(
                    "closed-form OPW (a1 {:.4}, a2 {:.4}, b {:.4}, c1 {:.4}, c2 {:.4}, c3 {:.4}, c4 {:.4} m; joint signs {:?})",
                    p.a1,
                    p.a2,
                    p.b,
                    p.c1,
                    p.c2,
                    p.c3,
                    p.c4,
                    p.signs.map(|x| x as i8)
                )
            }
            Ik::Numeric(n) => format!(
                "numerical, damped least squares from the reference and {NUMERIC_STARTS} fixed starts, to {NUMERIC_TOLERANCE:.0e} m / rad (not OPW: {})",
                n.not_opw
            ),
        }
    }
}

/// Damped-least-squares IK over a 6-axis chain (see the module doc).
#[derive(Clone, Debug)]
pub struct NumericIk {
    /// Why the closed form does not apply.
    pub not_opw: String,
    chain: Chain,
    starts: Vec<Joints>,
    /// Joint 2's origin in the base frame at the zero configuration.
    shoulder: Vector3<f64>,
    /// Joint 6's origin in the flange frame (it does not move with joint 6).
    wrist_in_flange: Vector3<f64>,
}

impl NumericIk {
    /// The solver for `chain` (six actuated joints), `not_opw` saying why the closed form
    /// does not apply.
    pub fn new(chain: &Chain, not_opw: String) -> NumericIk {
        // Each joint's range for the starts: its limits, within one turn about zero.
        let range = |l: &JointLimit| {
            let (lo, hi) = (l.lower.max(-std::f64::consts::PI), l.upper.min(std::f64::consts::PI));
            if lo < hi { (lo, hi) } else { (l.lower, l.upper) }
        };
        let primes = [2u32, 3, 5, 7, 11, 13];
        let starts = (1..=NUMERIC_STARTS as u32)
            .map(|k| {
                std::array::from_fn(|i| {
                    let (lo, hi) = range(&chain.limits[i]);
                    lo + (hi - lo) * halton(k, primes[i])
                })
            })
            .collect();
        let frames = joint_frames(chain, &[0.0; DOF]);
        let flange = chain.flange(&[0.0; DOF]);
        let shoulder = frames[1].translation.vector;
        let wrist_in_flange =
            flange.inverse_transform_point(&frames[5].translation.vector.into()).coords;
        NumericIk { not_opw, chain: chain.clone(), starts, shoulder, wrist_in_flange }
    }

    /// Joint 6's origin for a flange pose (base frame).
    fn wrist(&self, flange: &Isometry3<f64>) -> Vector3<f64> {
        flange.transform_point(&self.wrist_in_flange.into()).coords
    }

    /// Distinct solutions from `reference` (first, if given) and every fixed start.
    fn inverse(&self, flange: &Isometry3<f64>, reference: Option<&Joints>) -> Vec<Joints> {
        let mut out: Vec<Joints> = Vec::new();
        for s in reference.into_iter().chain(&self.starts) {
            if let Some(q) = self.solve(flange, s)
                && !out.iter().any(|o| (0..DOF).all(|i| wrap(o[i] - q[i]).abs() < 1e-3))
            {
                out.push(q);
            }
        }
        out
    }

    /// One solution from `start`, each joint wrapped to (−π, π], if the solver converges.
    pub fn solve(&self, flange: &Isometry3<f64>, start: &Joints) -> Option<Joints> {
        let mut q = *start;
        let (mut e, mut p) = self.error(flange, &q);
        // The Jacobian of the configuration the solver stands at (a refused step keeps it).
        let mut j = self.jacobian(&q, &p);
        let mut lambda = 1e-3;
        for _ in 0..MAX_ITERATIONS {
            if e.fixed_rows::<3>(0).norm() < NUMERIC_TOLERANCE
                && e.fixed_rows::<3>(3).norm() < NUMERIC_TOLERANCE
            {
                return Some(std::array::from_fn(|i| wrap(q[i])));
            }
            let a = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
            let y = a.cholesky().map(|c| c.solve(&e))?;
            let mut dq = j.transpose() * y;
            let big = dq.amax();
            if big > MAX_STEP {
                dq *= MAX_STEP / big;
            }
            let next: Joints = std::array::from_fn(|i| q[i] + dq[i]);
            let (ne, np) = self.error(flange, &next);
            if ne.norm() < e.norm() {
                (q, e, p) = (next, ne, np);
                j = self.jacobian(&q, &p);
                lambda = (lambda * 0.5).max(1e-9);
            } else {
                lambda *= 10.0;
                if lambda > 10.0 {
                    return None;
                }
            }
        }
        None
    }

    /// Position and rotation error (base frame) of the flange at `q` from `target`, and the
    /// flange's position there.
    fn error(&self, target: &Isometry3<f64>, q: &Joints) -> (Vector6<f64>, Vector3<f64>) {
        let f = self.chain.flange(q);
        let dp = target.translation.vector - f.translation.vector;
        let dr: UnitQuaternion<f64> = target.rotation * f.rotation.inverse();
        let w = dr.scaled_axis();
        (Vector6::new(dp.x, dp.y, dp.z, w.x, w.y, w.z), f.translation.vector)
    }

    /// The geometric Jacobian of the flange at `q`, the flange at `p` (base frame; rows
    /// position then rotation).
    fn jacobian(&self, q: &Joints, p: &Vector3<f64>) -> Matrix6<f64> {
        let frames = joint_frames(&self.chain, q);
        let mut j = Matrix6::zeros();
        for (i, (f, axis)) in frames.iter().zip(joint_axes(&self.chain)).enumerate().take(DOF) {
            let z = f.rotation * axis;
            let v = z.cross(&(p - f.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        j
    }
}

/// Each actuated joint's frame (base frame) at `q`, before its own rotation, in joint order.
fn joint_frames(chain: &Chain, q: &Joints) -> [Isometry3<f64>; DOF] {
    let mut out = [Isometry3::identity(); DOF];
    let mut t = Isometry3::identity();
    for j in &chain.joints {
        t *= j.origin;
        if let (Some(axis), Some(i)) = (j.axis, j.index) {
            if i < DOF {
                out[i] = t;
            }
            t *= UnitQuaternion::from_axis_angle(&axis, q[i]);
        }
    }
    out
}

/// Each actuated joint's axis in its own frame, in joint order.
fn joint_axes(chain: &Chain) -> [Vector3<f64>; DOF] {
    let mut out = [Vector3::z(); DOF];
    for j in &chain.joints {
        if let (Some(axis), Some(i)) = (j.axis, j.index)
            && i < DOF
        {
            out[i] = axis.into_inner();
        }
    }
    out
}

/// The `k`-th element of the Halton sequence of base `b`, in (0, 1).
fn halton(mut k: u32, b: u32) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while k > 0 {
        f /= f64::from(b);
        r += f * f64::from(k % b);
        k /= b;
    }
    r
}
