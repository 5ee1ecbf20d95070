//! Serial-chain forward kinematics from a URDF, and the closed-form inverse kinematics of
//! ortho-parallel-wrist (OPW) arms such as the ABB IRB 2400, the KUKA KR 16 or the FANUC
//! M-10iA, as their vendors publish them (any axis signs, rotated joint origins, any zero).
//!
//! Joint convention: the URDF's (ROS-Industrial) one, in which joints 2 and 3 are independent
//! serial joints. ABB's controller reports `j3_abb = j3 + j2` for the parallelogram arm; weldcell
//! never uses ABB's convention.
//!
//! The IK is our own implementation of the OPW closed form (Brandstötter, Angerer, Hofbaur,
//! *An analytical solution of the inverse kinematics problem of industrial serial manipulators
//! with an ortho-parallel basis and a spherical wrist*, 2014) in nalgebra. We do not use the
//! `rs-opw-kinematics` crate: version 3 is built on glam 0.32, which duplicates the glam 0.33
//! under parry3d 0.31 and adds rand 0.10 to the tree.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

/// Number of actuated joints of the arms weldcell supports.
pub const DOF: usize = 6;
/// A joint vector in radians.
pub type Joints = [f64; DOF];

/// One joint of the chain from the base link to the flange.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    /// Joint name in the URDF.
    pub name: String,
    /// Name of the link this joint moves (its child).
    pub child: String,
    /// Fixed transform from the parent link to the joint frame.
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame; `None` for a fixed joint.
    pub axis: Option<Unit<Vector3<f64>>>,
    /// Index into the joint vector, for actuated joints.
    pub index: Option<usize>,
}

/// Limits of one actuated joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// Maximum speed (rad/s).
    pub velocity: f64,
}

/// The kinematic chain from the base link to the flange link.
#[derive(Clone, Debug)]
pub struct Chain {
    /// Name of the root (base) link.
    pub base_link: String,
    /// The joints in order from base to flange.
    pub joints: Vec<ChainJoint>,
    /// Limits of the six actuated joints, in order.
    pub limits: [JointLimit; DOF],
}

impl Chain {
    /// Pose of every link of the chain in the base frame, in chain order (the base link first,
    /// then each joint's child). `out` is cleared and refilled.
    pub fn link_poses(&self, q: &Joints, out: &mut Vec<Isometry3<f64>>) {
        out.clear();
        let mut t = Isometry3::identity();
        out.push(t);
        for j in &self.joints {
            t *= j.origin;
            if let (Some(axis), Some(i)) = (j.axis, j.index) {
                t *= UnitQuaternion::from_axis_angle(&axis, q[i]);
            }
            out.push(t);
        }
    }

    /// Pose of the flange (the last link) in the base frame.
    pub fn flange(&self, q: &Joints) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for j in &self.joints {
            t *= j.origin;
            if let (Some(axis), Some(i)) = (j.axis, j.index) {
                t *= UnitQuaternion::from_axis_angle(&axis, q[i]);
            }
        }
        t
    }

    /// Whether `q` is inside every joint's position limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        q.iter().zip(&self.limits).all(|(v, l)| *v >= l.lower - 1e-12 && *v <= l.upper + 1e-12)
    }
}

/// OPW parameters (Brandstötter et al.), in metres and radians, in the OPW model's base frame
/// (z along joint 1, the arm's plane at joint 1's zero spanned by x and z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpwParams {
    /// Shoulder offset along x.
    pub a1: f64,
    /// Elbow offset (forearm height above the elbow axis, negative upwards for the IRB 2400).
    pub a2: f64,
    /// Lateral shoulder offset.
    pub b: f64,
    /// Shoulder height.
    pub c1: f64,
    /// Upper-arm length.
    pub c2: f64,
    /// Forearm length (elbow to wrist centre).
    pub c3: f64,
    /// Wrist centre to flange.
    pub c4: f64,
    /// Joint offsets: the model's angle is `signs[i] * q[i] - offsets[i]`.
    pub offsets: Joints,
    /// Joint directions: +1 where the URDF's axis turns as the model's, −1 where it is reversed
    /// (ROS-Industrial's KUKA and FANUC arms publish −z and −x axes).
    pub signs: Joints,
}

/// Closed-form IK of an OPW arm, checked at load against the URDF's forward kinematics.
#[derive(Clone, Debug)]
pub struct Opw {
    /// The parameters.
    pub p: OpwParams,
    /// The OPW model's base frame in the URDF's base frame (on joint 1's axis).
    base: Isometry3<f64>,
    /// Flange orientation of the OPW model relative to the URDF flange frame.
    flange_fix: UnitQuaternion<f64>,
}

/// Why a URDF chain is not an ortho-parallel-wrist arm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NotOpw(pub String);

fn rot(axis: Vector3<f64>, angle: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle)
}

/// Geometric tolerance of the OPW structure tests (m, and cosines).
const OPW_TOL: f64 = 1e-6;

/// The closest points of two lines (point, unit direction); `None` when parallel.
fn closest_points(
    p: &Vector3<f64>,
    u: &Vector3<f64>,
    q: &Vector3<f64>,
    v: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let w = p - q;
    let (b, d, e) = (u.dot(v), u.dot(&w), v.dot(&w));
    let den = 1.0 - b * b;
    if den < 1e-12 {
        return None;
    }
    let s = (b * e - d) / den;
    let t = (e - b * d) / den;
    Some((p + u * s, q + v * t))
}

/// A derived length snapped to the URDF's decimals: URDFs state lengths in at most 12
/// decimals, and a length derived through rotations differs from their sum in its last bits.
fn snap_len(x: f64) -> f64 {
    let s = (x * 1e12).round() / 1e12;
    if (s - x).abs() < 1e-9 { s + 0.0 } else { x }
}

/// A derived angle snapped to a multiple of π/2 within 1e-9 (else as [`snap_len`]).
fn snap_angle(a: f64) -> f64 {
    let k = (a / std::f64::consts::FRAC_PI_2).round();
    if (a - k * std::f64::consts::FRAC_PI_2).abs() < 1e-9 {
        k * std::f64::consts::FRAC_PI_2 + 0.0
    } else {
        snap_len(a)
    }
}

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

impl Opw {
    /// Derives OPW parameters from a chain, whatever its axis signs, joint-origin rotations
    /// and zero pose, and verifies them: the OPW forward kinematics must reproduce the URDF's
    /// flange pose to 1e-9 m / rad on a set of test configurations.
    ///
    /// At the URDF's zero every actuated joint's axis is taken in the base frame. Joint 1's
    /// axis is the model's z; joint 2's (perpendicular to it) its y; joints 2, 3 and 5 must be
    /// parallel there, 4 perpendicular to 3, and 4, 5, 6 must meet in the wrist centre, with
    /// the flange on joint 6's axis. Link lengths, offsets, the sign of each joint and its
    /// zero follow; of the two directions left open (joint 2's and joint 5's), the first that
    /// verifies is kept.
    pub fn from_chain(chain: &Chain) -> Result<Self, NotOpw> {
        let act = chain.joints.iter().filter(|j| j.axis.is_some()).count();
        if act != DOF {
            return Err(NotOpw(format!("{act} actuated joints, need 6")));
        }
        let mut t = Isometry3::identity();
        let (mut axes, mut points, mut names) = (Vec::new(), Vec::new(), Vec::new());
        for j in &chain.joints {
            t *= j.origin;
            if let Some(a) = j.axis {
                axes.push(t.rotation * a.into_inner());
                points.push(t.translation.vector);
                names.push(j.name.as_str());
            }
        }
        let flange0 = chain.flange(&[0.0; DOF]);
        let mut last = None;
        for s2 in [1.0, -1.0] {
            for s5 in [1.0, -1.0] {
                let opw = Self::derive(&axes, &points, &names, &flange0, s2, s5)?;
                match opw.verify(chain) {
                    Ok(()) => return Ok(opw),
                    Err(e) => last = Some(e),
                }
            }
        }
        Err(last.unwrap_or_else(|| NotOpw("no OPW model fits".into())))
    }

    /// The OPW model of joints at the URDF's zero (`axes`, `points` in the base frame), joint
    /// 2's axis taken as `s2` times the model's y and joint 5's as `s5` times its y.
    fn derive(
        axes: &[Vector3<f64>],
        points: &[Vector3<f64>],
        names: &[&str],
        flange0: &Isometry3<f64>,
        s2: f64,
        s5: f64,
    ) -> Result<Self, NotOpw> {
        let bad = |i: usize, what: &str| {
            NotOpw(format!(
                "joint '{}' {what}: not an ortho-parallel-wrist (OPW) arm (joint 1 vertical, 2 perpendicular to it, 2, 3 and 5 parallel at zero, 4 perpendicular to 3, 4, 5 and 6 meeting in one point)",
                names[i]
            ))
        };
        // The model's z along joint 1, pointing from the base to the shoulder (joint 2).
        let z = if axes[0].dot(&points[1]) < 0.0 { -axes[0] } else { axes[0] };
        if axes[1].dot(&z).abs() > OPW_TOL {
            return Err(bad(1, "is not perpendicular to joint 1"));
        }
        let y = axes[1] * s2;
        let x = y.cross(&z);
        let o = points[0] - z * z.dot(&points[0]);
        let base = Isometry3::from_parts(
            Translation3::from(o),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z])),
        );
        let vb = |v: &Vector3<f64>| base.inverse_transform_vector(v);
        let pb = |p: &Vector3<f64>| base.inverse_transform_point(&(*p).into()).coords;
        let u: Vec<Vector3<f64>> = axes.iter().map(vb).collect();
        let p: Vec<Vector3<f64>> = points.iter().map(pb).collect();
        let ey = Vector3::y();
        for i in [2, 4] {
            if (u[i].dot(&ey).abs() - 1.0).abs() > OPW_TOL {
                return Err(bad(i, "is not parallel to joint 2 at zero"));
            }
        }
        if u[3].dot(&ey).abs() > OPW_TOL {
            return Err(bad(3, "is not perpendicular to joint 3"));
        }
        // The wrist centre: where joints 4 and 5 meet; joint 6 must pass through it.
        let (w4, w5) =
            closest_points(&p[3], &u[3], &p[4], &u[4]).ok_or_else(|| bad(4, "is parallel to 4"))?;
        if (w4 - w5).norm() > OPW_TOL {
            return Err(bad(4, "does not meet joint 4"));
        }
        let wc = w4;
        let off6 = (wc - p[5]) - u[5] * u[5].dot(&(wc - p[5]));
        if off6.norm() > OPW_TOL {
            return Err(bad(5, "does not pass through the wrist centre"));
        }
        let (a1, c1, b) = (p[1].x, p[1].z, wc.y);
        // The upper arm: from joint 2 to joint 3 in the arm's plane.
        let (dx, dz) = (p[2].x - a1, p[2].z - c1);
        let c2 = dx.hypot(dz);
        let th2 = dx.atan2(dz);
        // The forearm: from joint 3 along joint 4 (pointing to the wrist) to the wrist centre.
        let w = wc - Vector3::new(p[2].x, b, p[2].z);
        let d4 = if u[3].dot(&w) < 0.0 { -u[3] } else { u[3] };
        let th23 = d4.x.atan2(d4.z);
        let xf3 = Vector3::new(th23.cos(), 0.0, -th23.sin());
        let (a2, c3) = (w.dot(&xf3), w.dot(&d4));
        if (w - xf3 * a2 - d4 * c3).norm() > OPW_TOL {
            return Err(bad(3, "leaves the arm's plane"));
        }
        // Joint 4's zero: joint 5's axis in the forearm frame (x xf3, y, z d4).
        let d5 = u[4] * s5;
        let th4 = (-d5.dot(&xf3)).atan2(d5.dot(&ey));
        let xf4 = xf3 * th4.cos() + ey * th4.sin();
        // The flange on joint 6's axis, c4 from the wrist centre.
        let fl = pb(&flange0.translation.vector);
        let r = fl - wc;
        let d6 = if u[5].dot(&r) < 0.0 { -u[5] } else { u[5] };
        let c4 = r.dot(&d6);
        if (r - d6 * c4).norm() > OPW_TOL {
            return Err(NotOpw(format!(
                "the flange is {:.4} m off joint '{}''s axis: an OPW arm's flange lies on its last axis",
                (r - d6 * c4).norm(),
                names[5]
            )));
        }
        let th5 = d6.dot(&xf4).atan2(d6.dot(&d4));
        let signs =
            [sign(z.dot(&axes[0])), s2, sign(u[2].y), sign(u[3].dot(&d4)), s5, sign(u[5].dot(&d6))];
        let zero = [0.0, th2, th23 - th2, th4, th5, 0.0];
        let p = OpwParams {
            a1: snap_len(a1),
            a2: snap_len(a2),
            b: snap_len(b),
            c1: snap_len(c1),
            c2: snap_len(c2),
            c3: snap_len(c3),
            c4: snap_len(c4),
            offsets: std::array::from_fn(|i| snap_angle(-zero[i])),
            signs,
        };
        let mut opw = Opw { p, base, flange_fix: UnitQuaternion::identity() };
        let model0 = opw.forward_model(&[0.0; DOF]);
        opw.flange_fix = model0.rotation.inverse() * base.rotation.inverse() * flange0.rotation;
        Ok(opw)
    }

    /// The model's flange against the chain's on fixed configurations (1e-9 m / rad).
    fn verify(&self, chain: &Chain) -> Result<(), NotOpw> {
        let zero = [0.0; DOF];
        let tests: [Joints; 5] = [
            [0.3, -0.4, 0.5, 1.0, 0.7, -0.6],
            [-1.2, 0.8, -0.3, -2.0, -1.1, 2.5],
            [2.0, 0.1, 0.9, 0.4, 1.9, 0.2],
            [0.0, 1.0, -0.9, 3.0, 0.3, -3.0],
            [-2.7, -0.9, 0.2, -0.5, -0.4, 1.3],
        ];
        for q in tests.iter().chain(std::iter::once(&zero)) {
            let a = self.forward(q);
            let b = chain.flange(q);
            let dp = (a.translation.vector - b.translation.vector).norm();
            let dr = a.rotation.angle_to(&b.rotation);
            if dp > 1e-9 || dr > 1e-9 {
                return Err(NotOpw(format!(
                    "the URDF chain is not an ortho-parallel-wrist arm: OPW and URDF forward kinematics differ by {dp:.3e} m / {dr:.3e} rad at {q:?}"
                )));
            }
            // The closed form must find q again (away from the model's wrist singularity).
            let th5 = self.p.signs[4] * q[4] - self.p.offsets[4];
            let found = self
                .inverse(&b)
                .iter()
                .any(|s| s.iter().zip(q).all(|(x, y)| wrap(x - y).abs() < 1e-6));
            if th5.sin().abs() > 1e-3 && !found {
                return Err(NotOpw(format!(
                    "the closed-form IK does not return the configuration {q:?} of its own forward kinematics"
                )));
            }
        }
        Ok(())
    }

    /// Distance of the wrist centre for `flange` (base frame) from joint 2's axis: over
    /// `c2` + √(a2² + c3²) the pose is out of reach.
    pub fn shoulder_distance(&self, flange: &Isometry3<f64>) -> f64 {
        let wc = self.base.inverse_transform_point(&self.wrist_centre(flange).into());
        let radial = wc.x.hypot(wc.y) - self.p.a1;
        radial.hypot(wc.z - self.p.c1)
    }

    /// OPW forward kinematics in the OPW model's flange frame.
    fn forward_model(&self, q: &Joints) -> Isometry3<f64> {
        let p = &self.p;
        let t: [f64; DOF] = std::array::from_fn(|i| p.signs[i] * q[i] - p.offsets[i]);
        let iso = |x: f64, y: f64, z: f64, axis: Vector3<f64>, a: f64| {
            Isometry3::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_rotation_matrix(&rot(axis, a)),
            )
        };
        iso(0.0, 0.0, p.c1, Vector3::z(), t[0])
            * iso(p.a1, p.b, 0.0, Vector3::y(), t[1])
            * iso(0.0, 0.0, p.c2, Vector3::y(), t[2])
            * iso(p.a2, 0.0, 0.0, Vector3::z(), t[3])
            * iso(0.0, 0.0, p.c3, Vector3::y(), t[4])
            * iso(0.0, 0.0, p.c4, Vector3::z(), t[5])
    }

    /// The wrist centre (intersection of the last three axes) for a flange pose, base frame.
    pub fn wrist_centre(&self, flange: &Isometry3<f64>) -> Vector3<f64> {
        let r = flange.rotation * self.flange_fix.inverse();
        flange.translation.vector - r * Vector3::z() * self.p.c4
    }

    /// Forward kinematics of the flange in the URDF's base and flange frames.
    pub fn forward(&self, q: &Joints) -> Isometry3<f64> {
        let m = self.forward_model(q);
        self.base * Isometry3::from_parts(m.translation, m.rotation * self.flange_fix)
    }

    /// All IK solutions (up to 8) for a flange pose in the base frame, in the OPW model's
    /// angle ranges (−π, π]; unreachable branches are omitted. Joint limits are not applied
    /// here: see [`Opw::solutions_within`].
    pub fn inverse(&self, flange: &Isometry3<f64>) -> Vec<Joints> {
        let p = &self.p;
        let flange = &(self.base.inverse() * flange);
        let r_model = flange.rotation * self.flange_fix.inverse();
        let m: Matrix3<f64> = r_model.to_rotation_matrix().into_inner();
        let c = flange.translation.vector - m.column(2) * p.c4;
        let radial2 = c.x * c.x + c.y * c.y - p.b * p.b;
        if radial2 < 0.0 {
            return Vec::new();
        }
        let radial = radial2.sqrt();
        let nx1 = radial - p.a1;
        let tmp1 = c.y.atan2(c.x);
        let tmp2 = p.b.atan2(radial);
        let th1_i = tmp1 - tmp2;
        let th1_ii = tmp1 + tmp2 - PI;
        let tmp3 = c.z - p.c1;
        let s1_2 = nx1 * nx1 + tmp3 * tmp3;
        let tmp4 = radial + p.a1;
        let s2_2 = tmp4 * tmp4 + tmp3 * tmp3;
        let k2 = p.a2 * p.a2 + p.c3 * p.c3;
        let c2_2 = p.c2 * p.c2;
        let s1 = s1_2.sqrt();
        let s2 = s2_2.sqrt();
        // acos with a little slack for round-off at the workspace boundary.
        let acos = |x: f64| -> Option<f64> {
            if x.is_nan() || x.abs() > 1.0 + 1e-12 { None } else { Some(x.clamp(-1.0, 1.0).acos()) }
        };
        let tmp10 = p.a2.atan2(p.c3);
        let tmp9 = 2.0 * p.c2 * k2.sqrt();
        let mut arms: Vec<(f64, f64, f64)> = Vec::with_capacity(4);
        if let (Some(t13), Some(t11)) =
            (acos((s1_2 + c2_2 - k2) / (2.0 * s1 * p.c2)), acos((s1_2 - c2_2 - k2) / tmp9))
        {
            let t14 = nx1.atan2(tmp3);
            arms.push((th1_i, -t13 + t14, t11 - tmp10));
            arms.push((th1_i, t13 + t14, -t11 - tmp10));
        }
        if let (Some(t15), Some(t12)) =
            (acos((s2_2 + c2_2 - k2) / (2.0 * s2 * p.c2)), acos((s2_2 - c2_2 - k2) / tmp9))
        {
            let t16 = tmp4.atan2(tmp3);
            arms.push((th1_ii, -t15 - t16, t12 - tmp10));
            arms.push((th1_ii, t15 - t16, -t12 - tmp10));
        }
        let mut out = Vec::with_capacity(8);
        for (q1, q2, q3) in arms {
            let (s1, c1) = q1.sin_cos();
            let (s23, c23) = (q2 + q3).sin_cos();
            let mm = m[(0, 2)] * s23 * c1 + m[(1, 2)] * s23 * s1 + m[(2, 2)] * c23;
            let q4y = m[(1, 2)] * c1 - m[(0, 2)] * s1;
            let q4x = m[(0, 2)] * c23 * c1 + m[(1, 2)] * c23 * s1 - m[(2, 2)] * s23;
            let q6y = m[(0, 1)] * s23 * c1 + m[(1, 1)] * s23 * s1 + m[(2, 1)] * c23;
            let q6x = -m[(0, 0)] * s23 * c1 - m[(1, 0)] * s23 * s1 - m[(2, 0)] * c23;
            let sin5 = q4x.hypot(q4y);
            let q5 = sin5.atan2(mm.clamp(-1.0, 1.0));
            let (q4, q6) = if sin5 < 1e-9 {
                // Wrist singularity: only q4 + q6 (or q4 − q6) is defined; put it all in q6.
                let r_0c = Rotation3::from_axis_angle(&Vector3::z_axis(), q1)
                    * Rotation3::from_axis_angle(&Vector3::y_axis(), q2 + q3);
                let r_ce = r_0c.inverse().into_inner() * m;
                let sum = r_ce[(1, 0)].atan2(r_ce[(0, 0)]);
                (0.0, if mm > 0.0 { sum } else { PI - sum })
            } else {
                (q4y.atan2(q4x), q6y.atan2(q6x))
            };
            for (w4, w5, w6) in [(q4, q5, q6), (q4 + PI, -q5, q6 - PI)] {
                let theta = [q1, q2, q3, w4, w5, w6];
                let q: Joints =
                    std::array::from_fn(|i| wrap(p.signs[i] * (theta[i] + p.offsets[i])));
                out.push(q);
            }
        }
        out
    }

    /// IK solutions within `limits`, each joint moved by multiples of 2π to the representative
    /// nearest `reference`, sorted by distance to `reference` (max over joints of |Δq| / speed,
    /// i.e. the time a synchronous move would take).
    pub fn solutions_within(
        &self,
        flange: &Isometry3<f64>,
        limits: &[JointLimit; DOF],
        reference: &Joints,
    ) -> Vec<Joints> {
        solutions_near(&self.inverse(flange), limits, reference)
    }
}

/// The solutions `raw` within `limits`, each joint moved by multiples of 2π to the
/// representative nearest `reference`, distinct, sorted by distance to `reference` (max over
/// joints of |Δq| / speed, i.e. the time a synchronous move would take).
pub fn solutions_near(
    raw: &[Joints],
    limits: &[JointLimit; DOF],
    reference: &Joints,
) -> Vec<Joints> {
    let mut sols: Vec<(f64, Joints)> = Vec::new();
    for &q in raw {
        let mut cand = q;
        let mut ok = true;
        for i in 0..DOF {
            match nearest_in_limits(q[i], reference[i], &limits[i]) {
                Some(v) => cand[i] = v,
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            let cost = joint_time(&cand, reference, limits);
            if !sols.iter().any(|(_, s)| s.iter().zip(&cand).all(|(a, b)| (a - b).abs() < 1e-9)) {
                sols.push((cost, cand));
            }
        }
    }
    sols.sort_by(|a, b| a.0.total_cmp(&b.0));
    sols.into_iter().map(|(_, q)| q).collect()
}

/// Time (s) of a synchronous joint move from `a` to `b`: the slowest joint decides.
pub fn joint_time(a: &Joints, b: &Joints, limits: &[JointLimit; DOF]) -> f64 {
    (0..DOF).map(|i| (a[i] - b[i]).abs() / limits[i].velocity).fold(0.0, f64::max)
}

/// Wraps an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut x = a.rem_euclid(2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    }
    x
}

/// The representative `v + 2πk` inside `lim` closest to `reference`, if any.
fn nearest_in_limits(v: f64, reference: f64, lim: &JointLimit) -> Option<f64> {
    let two_pi = 2.0 * PI;
    let k0 = ((reference - v) / two_pi).round();
    let mut best: Option<f64> = None;
    for dk in -2..=2 {
        let c = v + two_pi * (k0 + dk as f64);
        if c >= lim.lower - 1e-12 && c <= lim.upper + 1e-12 {
            let c = c.clamp(lim.lower, lim.upper);
            if best.is_none_or(|b| (c - reference).abs() < (b - reference).abs()) {
                best = Some(c);
            }
        }
    }
    best
}
