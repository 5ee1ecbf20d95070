//! Reading a URDF: the chain from its root link to the flange, with every link's collision
//! geometry as capsules (capsules, cylinders and spheres as they are, STL or OBJ meshes fitted).

use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};

use crate::error::{CellError, ErrorKind};
use crate::geometry::{P3, V3};
use crate::kinematics::{Chain, ChainJoint, DOF, JointLimit};
use crate::robot::LinkCapsule;

fn v3(a: [f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

/// A URDF `<origin>` with finite `xyz` and `rpy`, or what is wrong with it.
fn finite_origin(o: &urdf_rs::Pose) -> Result<(), String> {
    if o.xyz.iter().chain(o.rpy.iter()).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(format!("non-finite origin: xyz {:?}, rpy {:?}", *o.xyz, *o.rpy))
    }
}

fn urdf_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// The `name` of a URDF's `<robot>`, if it parses.
pub fn robot_name(text: &str) -> Option<String> {
    urdf_rs::read_from_string(text).ok().map(|r| r.name)
}

/// Where a URDF's mesh `filename` is on disk: `package://PKG/REST` is looked up as
/// `DIR/PKG/REST` (or `DIR/REST` where DIR is named PKG) for the URDF's directory and each
/// of its ancestors, as a ROS workspace lays packages out; `file://` is an absolute path; any
/// other name is relative to the URDF's directory.
pub fn resolve_mesh(urdf: &Path, filename: &str) -> Result<PathBuf, String> {
    let dir = urdf.parent().unwrap_or(Path::new("."));
    if let Some(rest) = filename.strip_prefix("file://") {
        return Ok(PathBuf::from(rest));
    }
    let Some(rest) = filename.strip_prefix("package://") else {
        return Ok(dir.join(filename));
    };
    let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
    let mut tried = Vec::new();
    for a in dir.ancestors() {
        let mut cands = vec![a.join(pkg).join(rel)];
        if a.file_name().is_some_and(|n| n == pkg) {
            cands.push(a.join(rel));
        }
        for c in cands {
            if c.is_file() {
                return Ok(c);
            }
            if !tried.contains(&c) {
                tried.push(c);
            }
        }
    }
    Err(format!(
        "mesh '{filename}' not found: looked for package '{pkg}' beside the URDF and in its parent directories ({})",
        tried.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    ))
}

/// A capsule fitted to a link's collision mesh, in the link frame (`origin` applied).
fn fit_link_mesh(
    urdf: &Path,
    filename: &str,
    scale: [f64; 3],
    origin: &Isometry3<f64>,
) -> Result<crate::capsule_fit::CapsuleFit, String> {
    let ext = Path::new(filename).extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("stl" | "obj")) {
        return Err(format!(
            "collision mesh '{filename}': only STL and OBJ meshes are read (export this link's collision mesh as STL, or give the link capsules, cylinders or spheres)"
        ));
    }
    let file = resolve_mesh(urdf, filename)?;
    if !scale.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(format!("mesh scale {scale:?} must be positive"));
    }
    let bytes = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let (mut mesh, _) = crate::mesh_io::load_mesh(&file, bytes, 1.0, &Isometry3::identity())
        .map_err(|e| e.to_string())?;
    for v in &mut mesh.vertices {
        *v = origin * P3::new(v.x * scale[0], v.y * scale[1], v.z * scale[2]);
    }
    crate::capsule_fit::fit_capsule(&mesh).ok_or_else(|| format!("{}: no vertices", file.display()))
}

/// Reads a URDF and builds the chain from its root link to `flange`, with the links'
/// collision geometry as capsules: capsules, cylinders and spheres as they are, and one
/// capsule fitted to each STL or OBJ collision mesh (found by [`resolve_mesh`]).
pub fn load_urdf(
    path: &Path,
    text: &str,
    flange: &str,
) -> Result<(Chain, Vec<LinkCapsule>), CellError> {
    let urdf = urdf_rs::read_from_string(text).map_err(|e| {
        CellError::new(ErrorKind::Syntax, path, None, format!("not a valid URDF: {e}"))
    })?;
    let rerr = |loc: Option<String>, m: String| CellError::new(ErrorKind::Robot, path, loc, m);
    let by_child: HashMap<&str, &urdf_rs::Joint> =
        urdf.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();
    if !urdf.links.iter().any(|l| l.name == flange) {
        return Err(rerr(None, format!("no link named '{flange}' (the tool flange)")));
    }
    // Walk from the flange up to the root.
    let mut path_joints = Vec::new();
    let mut cur = flange;
    while let Some(j) = by_child.get(cur) {
        if path_joints.len() > urdf.joints.len() {
            return Err(rerr(None, "the joint graph has a cycle".into()));
        }
        path_joints.push(*j);
        cur = j.parent.link.as_str();
    }
    path_joints.reverse();
    let base_link = cur.to_string();
    let roots: Vec<&str> =
        urdf.links.iter().map(|l| l.name.as_str()).filter(|n| !by_child.contains_key(n)).collect();
    if path_joints.is_empty() || roots.len() != 1 {
        return Err(rerr(
            None,
            format!(
                "no chain of joints from a single base link to the flange '{flange}' (root links: {roots:?})"
            ),
        ));
    }
    let mut joints = Vec::new();
    let mut limits = Vec::new();
    for j in &path_joints {
        let loc = Some(format!("joint '{}'", j.name));
        finite_origin(&j.origin).map_err(|e| rerr(loc.clone(), e))?;
        let origin = urdf_iso(&j.origin);
        let (axis, index) = match j.joint_type {
            urdf_rs::JointType::Fixed => (None, None),
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                let a = v3(*j.axis.xyz);
                if !a.iter().all(|x| x.is_finite()) || a.norm() <= 1e-9 {
                    return Err(rerr(loc, "zero or non-finite axis".into()));
                }
                let (lo, hi) = if matches!(j.joint_type, urdf_rs::JointType::Continuous) {
                    (-2.0 * PI, 2.0 * PI)
                } else {
                    (j.limit.lower, j.limit.upper)
                };
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(rerr(loc, format!("invalid position limits [{lo}, {hi}]")));
                }
                if !(j.limit.velocity.is_finite() && j.limit.velocity > 0.0) {
                    return Err(rerr(
                        loc,
                        format!("velocity limit must be > 0, got {}", j.limit.velocity),
                    ));
                }
                limits.push(JointLimit { lower: lo, upper: hi, velocity: j.limit.velocity });
                (Some(Unit::new_normalize(a)), Some(limits.len() - 1))
            }
            ref other => {
                return Err(rerr(
                    loc,
                    format!(
                        "joint type {other:?} is not supported (revolute, continuous or fixed)"
                    ),
                ));
            }
        };
        joints.push(ChainJoint {
            name: j.name.clone(),
            child: j.child.link.clone(),
            origin,
            axis,
            index,
        });
    }
    if limits.len() != DOF {
        return Err(rerr(
            None,
            format!(
                "the chain to '{flange}' has {} actuated joints; weldcell needs 6",
                limits.len()
            ),
        ));
    }
    let limits: [JointLimit; DOF] = std::array::from_fn(|i| limits[i]);
    let chain = Chain { base_link: base_link.clone(), joints, limits };
    // Collision capsules: link index 0 is the base link, i + 1 the child of joint i.
    let mut link_index: HashMap<&str, usize> = HashMap::new();
    link_index.insert(base_link.as_str(), 0);
    for (i, j) in chain.joints.iter().enumerate() {
        link_index.insert(j.child.as_str(), i + 1);
    }
    let mut caps = Vec::new();
    for link in &urdf.links {
        let Some(&li) = link_index.get(link.name.as_str()) else { continue };
        for (ci, c) in link.collision.iter().enumerate() {
            let loc = Some(format!("link '{}' collision {ci}", link.name));
            finite_origin(&c.origin).map_err(|e| rerr(loc.clone(), e))?;
            let o = urdf_iso(&c.origin);
            let (r, half) = match &c.geometry {
                urdf_rs::Geometry::Capsule { radius, length }
                | urdf_rs::Geometry::Cylinder { radius, length } => (*radius, 0.5 * length),
                urdf_rs::Geometry::Sphere { radius } => (*radius, 0.0),
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let scale = scale.as_ref().map_or([1.0; 3], |s| **s);
                    let f = fit_link_mesh(path, filename, scale, &o)
                        .map_err(|m| rerr(loc.clone(), m))?;
                    caps.push(LinkCapsule {
                        link: li,
                        name: link.name.clone(),
                        a: f.a,
                        b: f.b,
                        radius: f.radius,
                        reach: 0.5 * (f.b - f.a).norm() + f.radius,
                        gun: false,
                        tip: false,
                        fitted: Some(f.overshoot),
                    });
                    continue;
                }
                _ => {
                    return Err(rerr(
                        loc,
                        "unsupported collision geometry: use a capsule, cylinder, sphere or an STL/OBJ mesh".into(),
                    ));
                }
            };
            if !(r.is_finite() && r > 0.0 && half.is_finite() && half >= 0.0) {
                return Err(rerr(
                    loc,
                    format!("radius must be > 0 and length ≥ 0, got {r} / {}", 2.0 * half),
                ));
            }
            caps.push(LinkCapsule {
                link: li,
                name: link.name.clone(),
                a: o * P3::new(0.0, 0.0, -half),
                b: o * P3::new(0.0, 0.0, half),
                radius: r,
                reach: half + r,
                gun: false,
                tip: false,
                fitted: None,
            });
        }
    }
    Ok((chain, caps))
}
