//! `cell.toml`: the raw schema as written by users, and its validation.
//!
//! Every table denies unknown fields and every field is required unless documented otherwise,
//! so a typo is an error, never a silent default. Units: metres, seconds, radians unless the
//! field name says otherwise (`home_deg`).

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use serde::Deserialize;

use crate::error::CellError;

/// The version of the `cell.toml` schema this build reads.
pub const CELL_FORMAT: u32 = 1;

/// The whole `cell.toml`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCell {
    /// Schema version; must be [`CELL_FORMAT`].
    pub format: u32,
    /// Cell name (used in transport names later).
    pub name: String,
    /// Process parameters.
    pub process: Process,
    /// The workpiece.
    pub workpiece: RawWorkpiece,
    /// The weld-joint list.
    pub joints: RawJoints,
    /// Tools (welding guns) that robots reference by name.
    pub tools: Vec<RawTool>,
    /// The robots.
    pub robots: Vec<RawRobot>,
    /// Zenoh settings for a cell across hosts (optional table).
    #[serde(default)]
    pub zenoh: Option<RawZenoh>,
}

/// `[zenoh]`: where the cell's TLS certificates are.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawZenoh {
    /// Directory of the cell's certificates (as `weldcell certs DIR` writes them), relative to
    /// the `cell.toml`: every role that loads the cell then talks Zenoh over TLS with mutual
    /// authentication, as with `--tls DIR` (which, given, wins).
    pub tls: String,
}

/// Process parameters, as in the paper where it gives them.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Process {
    /// Gun travel speed v (m/s); the paper: 2.
    pub travel_speed: f64,
    /// Acceleration and braking of the TCP along a planned move (m/s²); ours: 40 — full speed
    /// in `travel_speed / acceleration` = 50 ms, the agents' stopping time on a Hold. Every
    /// move starts and ends at rest ([`crate::motion`]).
    pub acceleration: f64,
    /// Dwell per weld joint (s); the paper: 0.5.
    pub weld_time: f64,
    /// Gun reversal at a transition point, where the gun orientation changes (s); the paper: 2.
    pub reversal_time: f64,
    /// Voxel edge of the grid model (m); the paper: 0.005.
    pub grid_cell: f64,
    /// A voxel is an obstacle when its centre is this close to a triangle (m); the paper: 0.006.
    pub obstacle_threshold: f64,
    /// Gun-to-gun and robot-to-robot safe distance (m); ours: 0.15.
    pub d_safe: f64,
    /// Clearance of gun and arm to the workpiece during air moves (m); ours: 0.01.
    pub d_ws: f64,
    /// Balance tolerance Tc on |T1 − T2| (s); ours: 2.
    pub balance_tolerance: f64,
    /// Distance of a joint's approach point along its approach direction (m); ours: 0.03.
    pub standoff: f64,
    /// How far a weld joint may lie from the workpiece's surface (m); default 0.002. A joint
    /// farther away is off the part, or inside its material.
    #[serde(default = "default_joint_tolerance")]
    pub joint_tolerance: f64,
}

/// [`Process::joint_tolerance`]'s default (m).
pub const DEFAULT_JOINT_TOLERANCE: f64 = 0.002;

fn default_joint_tolerance() -> f64 {
    DEFAULT_JOINT_TOLERANCE
}

/// A pose as position plus roll-pitch-yaw (URDF convention: fixed axes x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPose {
    /// Position (m).
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad).
    pub rpy: [f64; 3],
}

impl RawPose {
    /// The pose as an isometry.
    pub fn iso(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
}

/// Length unit of a mesh or joint file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum LengthUnit {
    /// Metres.
    #[serde(rename = "m")]
    Metre,
    /// Millimetres.
    #[serde(rename = "mm")]
    Millimetre,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn scale(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Millimetre => 1e-3,
        }
    }
}

/// `[workpiece]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorkpiece {
    /// Mesh file (binary or ASCII STL, or OBJ), relative to `cell.toml`.
    pub mesh: String,
    /// Unit of the mesh's coordinates.
    pub unit: LengthUnit,
    /// Pose of the mesh frame in the world.
    pub pose: RawPose,
}

/// `[joints]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJoints {
    /// A `.csv` or `.toml` joint list, relative to `cell.toml`; it states its own unit.
    pub file: String,
}

/// One capsule of a tool, in the flange frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawToolCapsule {
    /// Name, for reports.
    pub name: String,
    /// First end of the axis (m, flange frame).
    pub a: [f64; 3],
    /// Second end (m, flange frame).
    pub b: [f64; 3],
    /// Radius (m).
    pub radius: f64,
    /// The torch tip: exempt from `d_ws` inside the standoff (it touches the part when welding).
    #[serde(default)]
    pub tip: bool,
}

/// `[[tools]]`: a welding gun.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTool {
    /// Name robots refer to.
    pub name: String,
    /// The tool centre point in the flange frame; its z axis points along the torch into the
    /// work.
    pub tcp: RawPose,
    /// The gun's collision model.
    pub capsules: Vec<RawToolCapsule>,
}

/// `[[robots]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    /// Unique id (`r1`).
    pub id: String,
    /// URDF file, relative to `cell.toml`.
    pub urdf: String,
    /// Pose of the robot's base link in the world.
    pub base: RawPose,
    /// Name of the tool mounted on the flange.
    pub tool: String,
    /// Home configuration (degrees).
    pub home_deg: [f64; 6],
    /// Flange link name in the URDF (default `tool0`).
    #[serde(default = "default_flange")]
    pub flange: String,
    /// The robot's maker, which picks its program format in `weldcell export program`:
    /// `abb`, `kuka`, `fanuc` or `ur` (default: from the URDF's robot name).
    #[serde(default)]
    pub vendor: Option<String>,
}

fn default_flange() -> String {
    "tool0".to_string()
}

/// Parses `cell.toml` text.
pub fn parse(path: &Path, text: &str) -> Result<RawCell, CellError> {
    parse_toml_as(path, text)
}

/// Parses TOML into `T`, reporting the line of the offending key or value.
pub fn parse_toml_as<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, CellError> {
    toml::from_str::<T>(text).map_err(|e| {
        let loc = e.span().map(|s| {
            let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}")
        });
        CellError::new(crate::error::ErrorKind::Syntax, path, loc, e.message().trim().to_string())
    })
}

/// Checks that `v` is finite, naming `field` otherwise.
pub fn finite(path: &Path, field: &str, v: f64) -> Result<f64, CellError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CellError::invalid(path, field, format!("{v} is not a finite number")))
    }
}

/// Checks that `v` is finite and > 0.
pub fn positive(path: &Path, field: &str, v: f64) -> Result<f64, CellError> {
    finite(path, field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(CellError::invalid(path, field, format!("must be > 0, got {v}")))
    }
}

/// Checks every component of a vector.
pub fn finite3(path: &Path, field: &str, v: &[f64; 3]) -> Result<(), CellError> {
    for (i, x) in v.iter().enumerate() {
        finite(path, &format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// Checks a pose.
pub fn check_pose(path: &Path, field: &str, p: &RawPose) -> Result<(), CellError> {
    finite3(path, &format!("{field}.xyz"), &p.xyz)?;
    finite3(path, &format!("{field}.rpy"), &p.rpy)
}

impl Process {
    /// Time to reach the travel speed from rest, and to brake from it (s): `v / a`.
    pub fn ramp_time(&self) -> f64 {
        self.travel_speed / self.acceleration
    }

    /// Validates every parameter.
    pub fn validate(&self, path: &Path) -> Result<(), CellError> {
        let f = |n: &str| format!("process.{n}");
        positive(path, &f("travel_speed"), self.travel_speed)?;
        positive(path, &f("acceleration"), self.acceleration)?;
        positive(path, &f("grid_cell"), self.grid_cell)?;
        positive(path, &f("obstacle_threshold"), self.obstacle_threshold)?;
        positive(path, &f("d_safe"), self.d_safe)?;
        positive(path, &f("standoff"), self.standoff)?;
        positive(path, &f("balance_tolerance"), self.balance_tolerance)?;
        positive(path, &f("joint_tolerance"), self.joint_tolerance)?;
        for (n, v) in [
            ("weld_time", self.weld_time),
            ("reversal_time", self.reversal_time),
            ("d_ws", self.d_ws),
        ] {
            finite(path, &f(n), v)?;
            if v < 0.0 {
                return Err(CellError::invalid(path, f(n), format!("must be ≥ 0, got {v}")));
            }
        }
        Ok(())
    }
}
