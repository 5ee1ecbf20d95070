//! A robot of the cell: its kinematic chain from the URDF, its capsule collision model, its
//! welding gun, and IK for gun poses.
//!
//! # The torch's free roll
//! A weld fixes the torch axis (TCP z = −approach) but not the roll about it. weldcell tries
//! [`ROLL_STEPS`] rolls evenly spaced over 360° and keeps the one whose nearest IK solution is
//! fastest to reach from the reference configuration (max over joints of |Δq| / joint speed);
//! ties go to the smaller roll. The reference is the robot's previous configuration (its home
//! pose for the first joint).

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Isometry3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::config::{RawRobot, RawTool, check_pose, finite3, positive};
use crate::error::CellError;
use crate::files::Files;
use crate::geometry::{Capsule, P3, V3};
use crate::ik::Ik;
use crate::kinematics::{Chain, DOF, Joints, joint_time, solutions_near};

/// Number of torch rolls tried when placing the gun on a joint.
pub const ROLL_STEPS: usize = 24;

/// A capsule fixed to a link, in the link frame.
#[derive(Clone, Debug)]
pub struct LinkCapsule {
    /// Index of the link in [`Chain::link_poses`] order.
    pub link: usize,
    /// Name for reports (`link_2`, `gun:nozzle`).
    pub name: String,
    /// Axis end in the link frame.
    pub a: P3,
    /// Axis end in the link frame.
    pub b: P3,
    /// Radius (m).
    pub radius: f64,
    /// Half the axis plus the radius: every point of the capsule lies within this of the
    /// axis's midpoint, in every pose (the capsule is rigid).
    pub reach: f64,
    /// Part of the gun rather than the arm.
    pub gun: bool,
    /// The torch tip, exempt from `d_ws` inside the standoff.
    pub tip: bool,
    /// Fitted to the link's collision mesh ([`crate::capsule_fit`]): the fit's worst
    /// overshoot of the mesh (m).
    pub fitted: Option<f64>,
}

/// The welding gun.
#[derive(Clone, Debug)]
pub struct Tool {
    /// Name.
    pub name: String,
    /// Flange → TCP.
    pub tcp: Isometry3<f64>,
}

/// A robot ready for kinematics and clearance queries.
#[derive(Clone, Debug)]
pub struct Robot {
    /// Id.
    pub id: String,
    /// World ← base link.
    pub base: Isometry3<f64>,
    /// Base link → flange.
    pub chain: Chain,
    /// Its IK: closed-form OPW verified against `chain`, else numerical on `chain`.
    pub ik: Ik,
    /// The gun.
    pub tool: Tool,
    /// Home configuration (rad).
    pub home: Joints,
    /// Arm and gun capsules (gun capsules are on the last link, the flange).
    pub capsules: Vec<LinkCapsule>,
    /// The robot's maker (`[[robots]] vendor`, else from the URDF's robot name), if known.
    pub vendor: Option<Vendor>,
}

/// A robot maker, for the program format its controller loads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Vendor {
    /// ABB: RAPID.
    Abb,
    /// KUKA: KRL.
    Kuka,
    /// FANUC: TP.
    Fanuc,
    /// Universal Robots: URScript.
    Ur,
}

impl Vendor {
    /// The vendor a `vendor` field names (`abb`, `kuka`, `fanuc`, `ur`; any case).
    pub fn parse(s: &str) -> Option<Vendor> {
        match s.to_ascii_lowercase().as_str() {
            "abb" => Some(Vendor::Abb),
            "kuka" => Some(Vendor::Kuka),
            "fanuc" => Some(Vendor::Fanuc),
            "ur" | "universal_robots" | "universal-robots" => Some(Vendor::Ur),
            _ => None,
        }
    }

    /// The vendor a URDF's robot name suggests, as ROS-Industrial and Universal Robots name
    /// theirs (`abb_irb2400`, `kuka_kr16_2`, `fanuc_m10ia`, `ur10`).
    pub fn from_robot_name(name: &str) -> Option<Vendor> {
        let n = name.to_ascii_lowercase();
        if n.starts_with("abb") || n.starts_with("irb") {
            Some(Vendor::Abb)
        } else if n.starts_with("kuka") || n.starts_with("kr") {
            Some(Vendor::Kuka)
        } else if n.starts_with("fanuc") {
            Some(Vendor::Fanuc)
        } else if n.starts_with("ur") && n[2..].starts_with(|c: char| c.is_ascii_digit()) {
            Some(Vendor::Ur)
        } else {
            None
        }
    }
}

/// World-frame capsules of a posed robot, in the order of [`Robot::capsules`].
#[derive(Clone, Debug, Default)]
pub struct PosedRobot {
    /// The capsules.
    pub caps: Vec<Capsule>,
}

/// Why a gun pose has no IK solution.
#[derive(Clone, Debug, PartialEq)]
pub enum Unreachable {
    /// No IK solution at any roll: the pose is outside the arm's workspace.
    OutOfReach {
        /// Distance from the shoulder axis to the wrist centre (m) at roll 0.
        wrist_distance: f64,
    },
    /// Every IK solution brings the arm or the gun body too close to the workpiece (at the
    /// weld, or at the approach point).
    Collides {
        /// The capsule that comes closest, in the best solution.
        part: String,
        /// Its clearance (m).
        clearance: f64,
        /// The clearance the reach rule needs (m).
        need: f64,
    },
    /// Solutions exist, but each breaks a joint limit.
    JointLimits {
        /// The joint most often out of its limits.
        joint: usize,
    },
}

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Unreachable::OutOfReach { wrist_distance } => {
                write!(f, "out of reach (wrist centre {wrist_distance:.3} m from the shoulder)")
            }
            Unreachable::JointLimits { joint } => {
                write!(f, "every IK solution breaks the limits of joint {}", joint + 1)
            }
            Unreachable::Collides { part, clearance, need } => {
                let (at, needs) = distinct_mm(*clearance, *need);
                write!(
                    f,
                    "every IK solution brings the arm too close to the part ({part} at {at} mm, needs {needs} mm)"
                )
            }
        }
    }
}

/// Two lengths (m) as millimetres with as many decimals (1 to 4) as it takes for a smaller
/// `a` not to print as `b`: a clearance just short of its limit never reads as a pass.
pub fn distinct_mm(a: f64, b: f64) -> (String, String) {
    let (a, b) = (a * 1e3, b * 1e3);
    for d in 1..4 {
        let (x, y) = (format!("{a:.d$}"), format!("{b:.d$}"));
        if x != y || a == b {
            return (x, y);
        }
    }
    (format!("{a:.4}"), format!("{b:.4}"))
}

/// Why a Cartesian path has no continuous IK.
#[derive(Clone, Debug, PartialEq)]
pub enum PathIkError {
    /// Sample `index` has no IK solution within the limits.
    Unreachable {
        /// Sample index.
        index: usize,
    },
    /// At sample `index`, joint `joint` would jump by `jump` rad (a flip or branch change).
    Flip {
        /// Sample index.
        index: usize,
        /// Joint index (0-based).
        joint: usize,
        /// The jump (rad).
        jump: f64,
    },
}

/// A gun pose the robot can take.
#[derive(Clone, Debug, PartialEq)]
pub struct GunPose {
    /// Torch roll about the approach axis (rad).
    pub roll: f64,
    /// The configuration.
    pub q: Joints,
}

fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

pub use crate::urdf::{load_urdf, resolve_mesh};

impl Robot {
    /// Builds a robot from its `[[robots]]` entry.
    pub fn from_raw(
        cell_file: &Path,
        files: &Files,
        idx: usize,
        raw: &RawRobot,
        tools: &[RawTool],
    ) -> Result<Robot, CellError> {
        let f = |n: &str| format!("robots[{idx}].{n}");
        if raw.id.trim().is_empty() {
            return Err(CellError::invalid(cell_file, f("id"), "empty robot id"));
        }
        check_pose(cell_file, &f("base"), &raw.base)?;
        for (i, v) in raw.home_deg.iter().enumerate() {
            crate::config::finite(cell_file, &format!("{}[{i}]", f("home_deg")), *v)?;
        }
        let tool = tools.iter().find(|t| t.name == raw.tool).ok_or_else(|| {
            CellError::invalid(
                cell_file,
                f("tool"),
                format!("no [[tools]] entry named '{}'", raw.tool),
            )
        })?;
        let urdf_path = files.display(&raw.urdf);
        let text = files.read_text(&raw.urdf)?;
        let (chain, mut capsules) = load_urdf(&urdf_path, &text, &raw.flange)?;
        let (ik, _) = Ik::for_chain(&chain);
        let home: Joints = std::array::from_fn(|i| raw.home_deg[i].to_radians());
        if !chain.within_limits(&home) {
            return Err(CellError::invalid(
                cell_file,
                f("home_deg"),
                "the home pose is outside the joint limits",
            ));
        }
        let flange_link = chain.joints.len();
        for (ci, c) in tool.capsules.iter().enumerate() {
            let tf = format!("tools[{}].capsules[{ci}]", tool.name);
            finite3(cell_file, &format!("{tf}.a"), &c.a)?;
            finite3(cell_file, &format!("{tf}.b"), &c.b)?;
            positive(cell_file, &format!("{tf}.radius"), c.radius)?;
            capsules.push(LinkCapsule {
                link: flange_link,
                name: format!("gun:{}", c.name),
                a: P3::from(v3(c.a)),
                b: P3::from(v3(c.b)),
                radius: c.radius,
                reach: 0.5 * (v3(c.b) - v3(c.a)).norm() + c.radius,
                gun: true,
                tip: c.tip,
                fitted: None,
            });
        }
        if !tool.capsules.iter().any(|c| c.tip) {
            return Err(CellError::invalid(
                cell_file,
                format!("tools[{}].capsules", tool.name),
                "no capsule is marked tip = true",
            ));
        }
        check_pose(cell_file, &format!("tools[{}].tcp", tool.name), &tool.tcp)?;
        let vendor = match &raw.vendor {
            Some(v) => Some(Vendor::parse(v).ok_or_else(|| {
                CellError::invalid(
                    cell_file,
                    f("vendor"),
                    format!(
                        "'{v}' is not a vendor weldcell writes programs for: abb, kuka, fanuc or ur"
                    ),
                )
            })?),
            None => crate::urdf::robot_name(&text).as_deref().and_then(Vendor::from_robot_name),
        };
        Ok(Robot {
            id: raw.id.clone(),
            base: raw.base.iso(),
            chain,
            ik,
            tool: Tool { name: tool.name.clone(), tcp: tool.tcp.iso() },
            home,
            capsules,
            vendor,
        })
    }

    /// World-frame capsules at configuration `q`, written into `out` (buffers reused).
    pub fn pose_capsules(&self, q: &Joints, links: &mut Vec<Isometry3<f64>>, out: &mut PosedRobot) {
        self.chain.link_poses(q, links);
        out.caps.clear();
        for c in &self.capsules {
            let t = self.base * links[c.link];
            out.caps.push(Capsule { a: t * c.a, b: t * c.b, radius: c.radius });
        }
    }

    /// World-frame capsules at `q` (allocating; see [`Robot::pose_capsules`] for the hot path).
    pub fn posed(&self, q: &Joints) -> PosedRobot {
        let mut links = Vec::with_capacity(self.chain.joints.len() + 1);
        let mut out = PosedRobot { caps: Vec::with_capacity(self.capsules.len()) };
        self.pose_capsules(q, &mut links, &mut out);
        out
    }

    /// Time (s) to move from `a` to `b` linearly in joint space with the TCP at most at
    /// `v_tcp` (m/s) and every joint within its speed limit: the slower of the two rules
    /// decides (2 m/s at the TCP can exceed the IRB 2400's 150 °/s on the first axes, and a
    /// wrist turn can exceed 450 °/s on joint 6).
    pub fn move_time(&self, a: &Joints, b: &Joints, v_tcp: f64) -> f64 {
        let (ta, tb) = (self.tcp(a).translation.vector, self.tcp(b).translation.vector);
        self.step_between(&ta, &tb, a, b, v_tcp)
    }

    /// [`Robot::move_time`] of the step `a` → `b`, the TCP at `ta` and `tb`.
    fn step_between(&self, ta: &V3, tb: &V3, a: &Joints, b: &Joints, v_tcp: f64) -> f64 {
        ((tb - ta).norm() / v_tcp).max(joint_time(a, b, &self.chain.limits))
    }

    /// [`Robot::move_time`] of every step of `path` (one fewer than its configurations), each
    /// TCP pose computed once rather than twice: the same times, bit for bit.
    pub fn step_times(&self, path: &[Joints], v_tcp: f64) -> Vec<f64> {
        let tcps: Vec<V3> = path.iter().map(|q| self.tcp(q).translation.vector).collect();
        path.windows(2)
            .zip(tcps.windows(2))
            .map(|(q, t)| self.step_between(&t[0], &t[1], &q[0], &q[1], v_tcp))
            .collect()
    }

    /// World pose of the TCP at `q`.
    pub fn tcp(&self, q: &Joints) -> Isometry3<f64> {
        self.base * self.chain.flange(q) * self.tool.tcp
    }

    /// The TCP pose that puts the torch tip at `point` along −`approach`, rolled by `roll`.
    pub fn gun_target(point: &P3, approach: &Unit<V3>, roll: f64) -> Isometry3<f64> {
        let z = -approach.into_inner();
        // Any fixed perpendicular: world x unless nearly parallel, then world y.
        let helper = if z.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        let x0 = (helper - z * z.dot(&helper)).normalize();
        let y0 = z.cross(&x0);
        let r0 = Rotation3::from_basis_unchecked(&[x0, y0, z]);
        let r = r0 * Rotation3::from_axis_angle(&Vector3::z_axis(), roll);
        Isometry3::from_parts(
            Translation3::from(point.coords),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    }

    /// IK solutions (within limits, nearest `reference` first) for a world TCP pose.
    pub fn ik_tcp(&self, tcp_world: &Isometry3<f64>, reference: &Joints) -> Vec<Joints> {
        let flange = self.base.inverse() * tcp_world * self.tool.tcp.inverse();
        self.ik.solutions_within(&flange, &self.chain.limits, reference)
    }

    /// The gun pose on `point` along `approach` that is fastest to reach from `reference`,
    /// over the [`ROLL_STEPS`] rolls (see the module doc), or why there is none.
    pub fn gun_pose(
        &self,
        point: &P3,
        approach: &Unit<V3>,
        reference: &Joints,
    ) -> Result<GunPose, Unreachable> {
        self.gun_poses(point, approach, reference).map(|v| v[0].clone())
    }

    /// Every gun pose on `point` along `approach` (each roll, each IK solution within the
    /// limits), fastest to reach from `reference` first; or why there is none.
    pub fn gun_poses(
        &self,
        point: &P3,
        approach: &Unit<V3>,
        reference: &Joints,
    ) -> Result<Vec<GunPose>, Unreachable> {
        let mut all: Vec<(f64, GunPose)> = Vec::new();
        let mut any_solution = false;
        let mut limit_hits = [0usize; DOF];
        for k in 0..ROLL_STEPS {
            let roll = 2.0 * PI * k as f64 / ROLL_STEPS as f64;
            let target = Self::gun_target(point, approach, roll);
            let flange = self.base.inverse() * target * self.tool.tcp.inverse();
            let raw = self.ik.inverse(&flange);
            any_solution |= !raw.is_empty();
            let sols = solutions_near(&raw, &self.chain.limits, reference);
            if sols.is_empty() {
                for q in &raw {
                    for (i, l) in self.chain.limits.iter().enumerate() {
                        let ok = (-2..=2).any(|k| {
                            let v = q[i] + 2.0 * PI * f64::from(k);
                            v >= l.lower && v <= l.upper
                        });
                        if !ok {
                            limit_hits[i] += 1;
                        }
                    }
                }
                continue;
            }
            for q in sols {
                all.push((joint_time(&q, reference, &self.chain.limits), GunPose { roll, q }));
            }
        }
        if !all.is_empty() {
            // Stable: equal costs keep the smaller roll first.
            all.sort_by(|a, b| a.0.total_cmp(&b.0));
            return Ok(all.into_iter().map(|(_, g)| g).collect());
        }
        if any_solution {
            let joint = (0..DOF).max_by_key(|&i| limit_hits[i]).unwrap_or(0);
            Err(Unreachable::JointLimits { joint })
        } else {
            let target = Self::gun_target(point, approach, 0.0);
            let flange = self.base.inverse() * target * self.tool.tcp.inverse();
            Err(Unreachable::OutOfReach { wrist_distance: self.ik.shoulder_distance(&flange) })
        }
    }

    /// IK along a sampled TCP path (world poses), each sample taking the solution nearest the
    /// previous one, starting from `start`.
    ///
    /// # Errors
    /// [`PathIkError::Unreachable`] where a sample has no solution within limits;
    /// [`PathIkError::Flip`] where the nearest solution jumps by more than `max_step` rad on
    /// some joint: a wrist flip or branch change, which a straight tool move must never hide.
    pub fn ik_path(
        &self,
        tcp_poses: &[Isometry3<f64>],
        start: &Joints,
        max_step: f64,
    ) -> Result<Vec<Joints>, PathIkError> {
        let mut out = Vec::with_capacity(tcp_poses.len());
        let mut prev = *start;
        for (index, pose) in tcp_poses.iter().enumerate() {
            let flange = self.base.inverse() * pose * self.tool.tcp.inverse();
            let Some(q) = self.ik.nearest_within(&flange, &self.chain.limits, &prev) else {
                return Err(PathIkError::Unreachable { index });
            };
            if let Some((joint, jump)) = (0..DOF)
                .map(|i| (i, (q[i] - prev[i]).abs()))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|(_, j)| *j > max_step)
            {
                return Err(PathIkError::Flip { index, joint, jump });
            }
            out.push(q);
            prev = q;
        }
        Ok(out)
    }

    /// Whether the gun is axisymmetric about the flange axis, so that spinning the last joint
    /// in place moves no capsule (the planner ends moves so; plans are checked so).
    pub fn gun_is_axisymmetric(&self) -> bool {
        self.capsules
            .iter()
            .filter(|c| c.gun)
            .all(|c| c.a.x.hypot(c.a.y) < 1e-9 && c.b.x.hypot(c.b.y) < 1e-9)
    }

    /// Whether `q` is within the joint limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        self.chain.within_limits(q)
    }
}

#[cfg(test)]
mod distinct_mm_tests {
    use super::distinct_mm;

    #[test]
    fn a_clearance_short_of_its_limit_never_prints_as_the_limit() {
        assert_eq!(distinct_mm(0.0123, 0.013), ("12.3".into(), "13.0".into()));
        assert_eq!(distinct_mm(0.012_96, 0.013), ("12.96".into(), "13.00".into()));
        assert_eq!(distinct_mm(0.012_999_6, 0.013), ("12.9996".into(), "13.0000".into()));
        assert_eq!(distinct_mm(0.013, 0.013), ("13.0".into(), "13.0".into()));
    }
}
