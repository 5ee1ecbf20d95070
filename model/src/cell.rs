//! The loaded cell: everything in `cell.toml` validated and built once.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::clearance::{self, Clearance, RobotPair, WorkpieceParts};
use crate::config::{self, CELL_FORMAT, Process};
use crate::error::{CellError, ErrorKind};
use crate::files::Files;
use crate::geometry::P3;
use crate::joints::{WeldJoint, load_joints};
use crate::kinematics::Joints;
use crate::mesh_io::{MeshStats, load_mesh};
use crate::robot::{GunPose, PosedRobot, Robot, Unreachable};
use crate::workpiece::Workpiece;

/// How a robot reaches a weld joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// The configuration with the torch tip on the joint.
    pub weld: GunPose,
    /// The configuration at the approach point (same roll), nearest `weld`.
    pub approach: Joints,
}

/// A validated cell.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Name.
    pub name: String,
    /// Where `cell.toml` was read from (for messages).
    pub file: PathBuf,
    /// Process parameters.
    pub process: Process,
    /// Robots, in file order.
    pub robots: Vec<Robot>,
    /// The workpiece in the world frame.
    pub workpiece: Workpiece,
    /// What mesh loading found.
    pub mesh_stats: MeshStats,
    /// Weld joints, in file order.
    pub joints: Vec<WeldJoint>,
    /// `reach[j][r]`: how robot `r` reaches joint `j`, or why it cannot.
    pub reach: Vec<Vec<Result<Reach, Unreachable>>>,
    /// SHA-256 (hex) of the cell format and every file the cell reads: plans are tied to it.
    pub hash: String,
    /// SHA-256 (hex) of every input but the joint list (the cell file, the URDFs, the mesh):
    /// a planned move between two configurations depends on these only, so moves are cached
    /// under it and survive an edit of the joints.
    pub geometry_hash: String,
    /// The cell's TLS certificate directory (`[zenoh] tls`, resolved against the cell file's
    /// directory), if it names one.
    pub zenoh_tls: Option<PathBuf>,
}

impl Cell {
    /// Loads the cell whose `cell.toml` is at `path` (or the `cell.toml` inside a directory).
    pub fn load(path: &Path) -> Result<Cell, CellError> {
        let file = if path.is_dir() { path.join("cell.toml") } else { path.to_path_buf() };
        let dir = file.parent().map(Path::to_path_buf).unwrap_or_default();
        let name = file.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        Self::load_from(
            Files::Disk(if dir.as_os_str().is_empty() { PathBuf::from(".") } else { dir }),
            &name,
        )
    }

    /// Loads the embedded default cell.
    pub fn load_default() -> Result<Cell, CellError> {
        Self::load_from(Files::default_cell(), "cell.toml")
    }

    /// Loads a cell from `files`, starting at `cell_name` (usually `cell.toml`).
    pub fn load_from(files: Files, cell_name: &str) -> Result<Cell, CellError> {
        let cell_file = files.display(cell_name);
        let mut hasher = Sha256::new();
        hasher.update(format!("weldcell-cell-format-{CELL_FORMAT}\n"));
        // Everything but the joint list: what a planned move between two configurations
        // depends on (the robots, the tools, the workpiece, the process).
        let mut geometry = hasher.clone();
        let mut hash_into = |name: &str, bytes: &[u8], with_geometry: bool| {
            let update = |h: &mut Sha256| {
                h.update((name.len() as u64).to_le_bytes());
                h.update(name.as_bytes());
                h.update((bytes.len() as u64).to_le_bytes());
                h.update(bytes);
            };
            update(&mut hasher);
            if with_geometry {
                update(&mut geometry);
            }
        };
        let text = files.read_text(cell_name)?;
        hash_into(cell_name, text.as_bytes(), true);
        let raw = config::parse(&cell_file, &text)?;
        if raw.format != CELL_FORMAT {
            return Err(CellError::invalid(
                &cell_file,
                "format",
                format!(
                    "this weldcell reads cell format {CELL_FORMAT}, the file says {}",
                    raw.format
                ),
            ));
        }
        raw.process.validate(&cell_file)?;
        if raw.robots.is_empty() {
            return Err(CellError::invalid(&cell_file, "robots", "no [[robots]] entry"));
        }
        // Every bad robot in one pass: each entry is loaded, and what fails is reported together.
        let mut robots = Vec::new();
        let mut robot_errors: Vec<CellError> = Vec::new();
        for (i, r) in raw.robots.iter().enumerate() {
            if raw.robots[..i].iter().any(|o| o.id == r.id) {
                robot_errors.push(CellError::invalid(
                    &cell_file,
                    format!("robots[{i}].id"),
                    format!("duplicate robot id '{}'", r.id),
                ));
                continue;
            }
            // A file that cannot be read names the robot that needs it (robots may share one).
            let urdf = files.read(&r.urdf).map_err(|mut e| {
                e.location.get_or_insert_with(|| format!("robots[{i}].urdf (robot '{}')", r.id));
                e
            });
            let loaded = urdf.and_then(|urdf| {
                hash_into(&r.urdf, &urdf, true);
                Robot::from_raw(&cell_file, &files, i, r, &raw.tools)
            });
            match loaded {
                Ok(robot) => robots.push(robot),
                Err(e) => robot_errors.push(e),
            }
        }
        match robot_errors.len() {
            0 => {}
            1 => return Err(robot_errors.remove(0)),
            n => {
                let all: Vec<String> = robot_errors.iter().map(ToString::to_string).collect();
                return Err(CellError::new(
                    robot_errors[0].kind.clone(),
                    &cell_file,
                    Some(format!("{n} problems with robots")),
                    format!("\n  {}", all.join("\n  ")),
                ));
            }
        }
        for (ti, t) in raw.tools.iter().enumerate() {
            if raw.tools[..ti].iter().any(|o| o.name == t.name) {
                return Err(CellError::invalid(
                    &cell_file,
                    format!("tools[{ti}].name"),
                    format!("duplicate tool name '{}'", t.name),
                ));
            }
        }
        config::check_pose(&cell_file, "workpiece.pose", &raw.workpiece.pose)?;
        let mesh_bytes = files.read(&raw.workpiece.mesh)?;
        hash_into(&raw.workpiece.mesh, &mesh_bytes, true);
        let (mesh, mesh_stats) = load_mesh(
            &files.display(&raw.workpiece.mesh),
            mesh_bytes,
            raw.workpiece.unit.scale(),
            &raw.workpiece.pose.iso(),
        )?;
        let joints_text = files.read_text(&raw.joints.file)?;
        hash_into(&raw.joints.file, joints_text.as_bytes(), false);
        let joints = load_joints(&files.display(&raw.joints.file), &joints_text)?;
        check_mesh_size(
            &files.display(&raw.workpiece.mesh),
            &cell_file,
            &mesh,
            raw.workpiece.unit,
            &robots,
        )?;
        let workpiece = Workpiece::new(mesh);

        // Overlapping robots: any two robots whose capsules intersect at their home poses.
        let posed: Vec<PosedRobot> = robots.iter().map(|r| r.posed(&r.home)).collect();
        for i in 0..robots.len() {
            for j in i + 1..robots.len() {
                let c = clearance::robot_robot(&robots[i], &posed[i], &robots[j], &posed[j]).robot;
                if c.distance <= 0.0 {
                    return Err(CellError::new(
                        ErrorKind::Cell,
                        &cell_file,
                        Some(format!("robots[{i}] and robots[{j}]")),
                        format!(
                            "robots '{}' and '{}' overlap at their home poses ({} touches {}, {:.3} m): move their bases apart",
                            robots[i].id,
                            robots[j].id,
                            robots[i].capsules[c.part1].name,
                            robots[j].capsules[c.part2].name,
                            c.distance
                        ),
                    ));
                }
            }
        }

        let standoff = raw.process.standoff;
        let reach: Vec<Vec<Result<Reach, Unreachable>>> = joints
            .iter()
            .map(|j| {
                robots
                    .iter()
                    .map(|r| reach_joint(r, j, standoff, &workpiece, raw.process.d_ws))
                    .collect()
            })
            .collect();
        // Every bad joint in one pass: off the part (or inside it), its approach into the
        // material, and reached by no robot.
        let tol = raw.process.joint_tolerance;
        let closed = workpiece.mesh.is_closed();
        let mut bad: Vec<String> = Vec::new();
        for (j, rs) in joints.iter().zip(&reach) {
            if closed && let Some(depth) = approach_into_material(&workpiece, j, standoff) {
                let (ax, ay, az) = (j.approach.x, j.approach.y, j.approach.z);
                bad.push(format!(
                    "joint '{}': its approach ({ax:.3}, {ay:.3}, {az:.3}) runs through the part's material {:.1} mm from the surface: the approach points from the joint out of the material toward the gun",
                    j.id,
                    depth * 1e3
                ));
            }
            let d = workpiece.point_distance(&j.position).map_or(f64::INFINITY, |h| h.distance);
            if d > tol {
                let (at, limit) = crate::robot::distinct_mm(d, tol);
                bad.push(format!(
                    "joint '{}': {at} mm from the workpiece's surface (process.joint_tolerance {limit} mm): off the part, or inside its material",
                    j.id
                ));
            }
            if rs.iter().all(Result::is_err) {
                let why: Vec<String> = robots
                    .iter()
                    .zip(rs)
                    .filter_map(|(r, x)| x.as_ref().err().map(|e| format!("{}: {e}", r.id)))
                    .collect();
                bad.push(format!(
                    "joint '{}': no robot reaches this joint ({})",
                    j.id,
                    why.join("; ")
                ));
            }
        }
        if !bad.is_empty() {
            let location = if bad.len() == 1 {
                None
            } else {
                Some(format!("{} problems with weld joints", bad.len()))
            };
            return Err(CellError::new(
                ErrorKind::Cell,
                &files.display(&raw.joints.file),
                location,
                if bad.len() == 1 { bad.remove(0) } else { format!("\n  {}", bad.join("\n  ")) },
            ));
        }
        let hash = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
        let geometry_hash = geometry.finalize().iter().map(|b| format!("{b:02x}")).collect();
        let zenoh_tls = match (&raw.zenoh, &files) {
            (None, _) => None,
            (Some(z), _) if z.tls.trim().is_empty() => {
                return Err(CellError::new(
                    ErrorKind::Invalid,
                    &cell_file,
                    Some("zenoh.tls".into()),
                    "an empty directory name",
                ));
            }
            (Some(z), Files::Disk(dir)) => Some(dir.join(&z.tls)),
            (Some(z), Files::Embedded { .. }) => Some(PathBuf::from(&z.tls)),
        };
        Ok(Cell {
            name: raw.name,
            file: cell_file,
            process: raw.process,
            robots,
            workpiece,
            mesh_stats,
            joints,
            reach,
            hash,
            geometry_hash,
            zenoh_tls,
        })
    }

    /// Clearance between robots `a` and `b` at configurations `qa`, `qb`.
    pub fn robot_clearance(&self, a: usize, qa: &Joints, b: usize, qb: &Joints) -> RobotPair {
        let pa = self.robots[a].posed(qa);
        let pb = self.robots[b].posed(qb);
        clearance::robot_robot(&self.robots[a], &pa, &self.robots[b], &pb)
    }

    /// Clearance of robot `r` at `q` to the workpiece (exact).
    pub fn workpiece_clearance(
        &self,
        r: usize,
        q: &Joints,
        parts: WorkpieceParts,
    ) -> Option<Clearance> {
        let p = self.robots[r].posed(q);
        clearance::robot_workpiece(&self.robots[r], &p, &self.workpiece, parts, f64::INFINITY)
    }

    /// The approach point of joint `j`.
    pub fn approach_point(&self, j: usize) -> P3 {
        let jt = &self.joints[j];
        jt.position + jt.approach.into_inner() * self.process.standoff
    }
}

/// Extra clearance the reach rule asks of the approach configuration beyond `d_ws`, so that
/// air moves can leave it with margin (m).
pub const APPROACH_MARGIN: f64 = 0.003;

/// Samples per metre of the approach checks in [`reach_joint`]: one per millimetre of torch
/// travel (the approach is a short straight move, so no other point of the arm moves further).
const APPROACH_SAMPLES_PER_M: f64 = 1000.0;

/// What [`approach_collision`] found.
enum Approach {
    Clear,
    /// The first pose too close to the part.
    Collides(Clearance),
    /// The straight line leaves the arm's reach (or its IK branch).
    NoIk,
}

/// The first pose along the approach of joint `j` (from the approach configuration
/// `q_ap` at `ap` to the weld configuration `q_weld`) whose arm or gun body — the torch tip
/// is exempt inside the standoff — comes within `d_ws` of the part: both the straight
/// Cartesian line with the torch on its axis (roll `roll`) and the joint-space move the agents
/// execute between the two configurations, sampled at ≤ 1 mm of torch travel.
#[allow(clippy::too_many_arguments)]
fn approach_collision(
    r: &Robot,
    wp: &Workpiece,
    j: &WeldJoint,
    ap: &P3,
    roll: f64,
    q_ap: &Joints,
    q_weld: &Joints,
    d_ws: f64,
) -> Approach {
    let n = ((j.position - ap).norm() * APPROACH_SAMPLES_PER_M).ceil().max(1.0) as usize;
    let too_close = |q: &Joints| {
        clearance::robot_workpiece(r, &r.posed(q), wp, WorkpieceParts::ExceptTip, d_ws)
            .filter(|c| c.distance < d_ws)
    };
    // The executed move: linear in joint space (the ends are checked by the caller).
    for k in 1..n {
        let t = k as f64 / n as f64;
        let q: Joints = std::array::from_fn(|i| q_ap[i] + (q_weld[i] - q_ap[i]) * t);
        if let Some(c) = too_close(&q) {
            return Approach::Collides(c);
        }
    }
    // The straight line, by IK from the approach configuration.
    let mut prev = *q_ap;
    for k in 1..n {
        let p = ap + (j.position - ap) * (k as f64 / n as f64);
        let Some(q) = r.ik_tcp(&Robot::gun_target(&p, &j.approach, roll), &prev).first().copied()
        else {
            return Approach::NoIk;
        };
        if let Some(c) = too_close(&q) {
            return Approach::Collides(c);
        }
        prev = q;
    }
    Approach::Clear
}

/// How robot `r` reaches joint `j`: the fastest gun pose from home (over rolls and IK
/// solutions) whose arm and gun body keep `d_ws` from the part at the weld (the torch tip is
/// exempt: it touches), whose whole gun and arm keep `d_ws` + [`APPROACH_MARGIN`] at the
/// approach point, with the same roll there, and whose arm and gun body keep `d_ws` along
/// the approach between the two (the straight line and the joint-space move the agents
/// execute, at ≤ 1 mm; the tip exempt).
pub fn reach_joint(
    r: &Robot,
    j: &WeldJoint,
    standoff: f64,
    wp: &Workpiece,
    d_ws: f64,
) -> Result<Reach, Unreachable> {
    let cands = r.gun_poses(&j.position, &j.approach, &r.home)?;
    let ap = j.position + j.approach.into_inner() * standoff;
    let need_ap = d_ws + APPROACH_MARGIN;
    let mut closest: Option<(String, f64, f64)> = None;
    for weld in cands {
        let pw = r.posed(&weld.q);
        let cw = clearance::robot_workpiece(r, &pw, wp, WorkpieceParts::ExceptTip, d_ws);
        if let Some(c) = cw.filter(|c| c.distance < d_ws) {
            if closest.as_ref().is_none_or(|x| c.distance > x.1) {
                closest = Some((r.capsules[c.part1].name.clone(), c.distance, d_ws));
            }
            continue;
        }
        let target = Robot::gun_target(&ap, &j.approach, weld.roll);
        let Some(q) = r.ik_tcp(&target, &weld.q).first().copied() else { continue };
        let pa = r.posed(&q);
        if let Some(c) = clearance::robot_workpiece(r, &pa, wp, WorkpieceParts::All, need_ap)
            .filter(|c| c.distance < need_ap)
        {
            if closest.as_ref().is_none_or(|x| c.distance > x.1) {
                closest = Some((r.capsules[c.part1].name.clone(), c.distance, need_ap));
            }
            continue;
        }
        match approach_collision(r, wp, j, &ap, weld.roll, &q, &weld.q, d_ws) {
            Approach::Clear => {}
            Approach::Collides(c) => {
                if closest.as_ref().is_none_or(|x| c.distance > x.1) {
                    closest = Some((r.capsules[c.part1].name.clone(), c.distance, d_ws));
                }
                continue;
            }
            Approach::NoIk => continue,
        }
        return Ok(Reach { weld, approach: q });
    }
    let (part, clearance, need) = closest.unwrap_or(("gun".into(), 0.0, d_ws));
    Err(Unreachable::Collides { part, clearance, need })
}

/// Where the approach line of joint `j`, drawn from the joint's nearest point on the surface
/// out to the standoff, lies inside the part's material (the closed mesh's winding number over
/// ½), sampled at 0.5 mm and then at doubling distances (1, 2, 4, … mm) up to the standoff:
/// the first such distance, if any. A correct approach leaves the surface into the air; one
/// pointing into the material is inside at 0.5 mm, however thin the sheet. Each sample costs
/// a pass over the mesh, so the samples grow apart away from the surface, where a wrong
/// approach would already have shown.
fn approach_into_material(wp: &Workpiece, j: &WeldJoint, standoff: f64) -> Option<f64> {
    let from = wp.point_distance(&j.position).map_or(j.position, |h| h.on_mesh);
    let samples = std::iter::successors(Some(0.0005), |s| Some(s * 2.0))
        .take_while(|&s| s < standoff)
        .chain(std::iter::once(standoff));
    samples
        .filter(|&s| s <= standoff)
        .find(|&s| wp.mesh.winding_number(&(from + j.approach.into_inner() * s)) > 0.5)
}

/// The workpiece must be of a size the robots can weld: a mesh whose size fits the robots' reach
/// only in another unit is refused naming that unit, and no mesh may need a distance field over
/// [`MAX_FIELD_CELLS`](crate::workpiece::MAX_FIELD_CELLS).
fn check_mesh_size(
    mesh_file: &Path,
    cell_file: &Path,
    mesh: &crate::workpiece::Mesh,
    unit: crate::config::LengthUnit,
    robots: &[Robot],
) -> Result<(), CellError> {
    let (lo, hi) = mesh.bounds();
    let size = (hi - lo).norm();
    // An upper bound of the arms' reach: every link's length and the tool's.
    let reach = robots
        .iter()
        .map(|r| {
            r.chain.joints.iter().map(|j| j.origin.translation.vector.norm()).sum::<f64>()
                + r.tool.tcp.translation.vector.norm()
        })
        .fold(0.0, f64::max);
    let plausible = |s: f64| s >= reach / 200.0 && s <= 20.0 * reach;
    if !plausible(size) {
        let other = match unit {
            crate::config::LengthUnit::Metre if plausible(size * 1e-3) => Some(("mm", size * 1e-3)),
            crate::config::LengthUnit::Millimetre if plausible(size * 1e3) => {
                Some(("m", size * 1e3))
            }
            _ => None,
        };
        let hint = match other {
            Some((u, s)) => format!(
                "; in {} it would be {s:.3} m: set workpiece.unit = \"{u}\"",
                if u == "mm" { "millimetres" } else { "metres" }
            ),
            None => String::new(),
        };
        return Err(CellError::new(
            ErrorKind::Mesh,
            mesh_file,
            None,
            format!(
                "the workpiece is {size:.4} m across (its bounding box's diagonal, in the unit of {}: workpiece.unit) while the robots reach at most {reach:.2} m{hint}",
                cell_file.display()
            ),
        ));
    }
    let cells = crate::workpiece::field_cells_for(&lo, &hi);
    if cells > crate::workpiece::MAX_FIELD_CELLS as f64 {
        return Err(CellError::new(
            ErrorKind::Mesh,
            mesh_file,
            None,
            format!(
                "the workpiece's distance field would need {cells:.0} cells of {} mm, over the limit of {}: the mesh is {size:.2} m across",
                crate::workpiece::FIELD_CELL * 1e3,
                crate::workpiece::MAX_FIELD_CELLS
            ),
        ));
    }
    Ok(())
}
