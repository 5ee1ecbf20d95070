//! Offline programming output: `weldcell export rapid | krl | tp | urscript | csv`, one file
//! per robot of the plan (two for KRL). KRL, TP and URScript are in `joint_programs`.
//!
//! Both formats are made whole in memory first; nothing is written unless the whole plan
//! checks out (the cell hash is checked by [`Plan::decode`] before this module sees the plan,
//! here every robot of the plan must be in the cell and every configuration within its joint
//! limits). Each file is then written atomically (a temporary file in the same directory,
//! synced, renamed), so a reader never sees half a file.
//!
//! # RAPID (`<robot>.mod`)
//! One module `MODULE <robot>_weld … ENDMODULE` per robot, for an IRC5/OmniCore controller:
//!
//! - **Targets** are `CONST robtarget`s of the TCP in the robot's **base frame** (`wobj0`, which
//!   is the base frame while the controller's world frame is its base frame, the default):
//!   position in mm, orientation as the quaternion `[q1, q2, q3, q4] = [w, x, y, z]` (sign
//!   chosen with w ≥ 0), external axes all `9E9`. One for the start configuration, one per
//!   air-move via point, one per approach point and one per weld point, in plan order.
//! - **Configuration** `robconf = [cf1, cf4, cf6, cfx]` from the planned joint angles, as
//!   ABB's `confdata` defines it: `cfN = floor(qN / 90°)` (the quadrant of axes 1, 4, 6,
//!   negative below zero) and `cfx` ∈ 0..=7 the main-axis and wrist configuration, from ABB's
//!   table for serial six-axis robots: `cfx = 4·b1 + 2·b2 + b5` with
//!   - `b1` = 1 when the wrist centre is *behind* axis 1 (its distance along the arm's forward
//!     direction, the base x axis turned by axis 1, is negative), 0 in front of it;
//!   - `b2` = 1 when the wrist centre is *behind the lower arm*: in the arm plane (forward,
//!     up), on the far side of the line through axes 2 and 3 from the arm's front (0 in front:
//!     the ordinary elbow-up posture, forearm pointing forward);
//!   - `b5` = 1 when axis 5 is negative (0 for q5 ≥ 0).
//!
//!   The three are the boundaries of the arm's three singularities (wrist centre on axis 1,
//!   arm stretched, q5 = 0), so each of the up to eight IK solutions of a pose gets its own
//!   `cfx`. This is geometric (computed from the model's forward kinematics), so it does not
//!   depend on how a controller numbers axis 3: the model uses the URDF's serial joints,
//!   ABB's controller the parallelogram's `j3 + j2` on the IRB 2400 (see
//!   `weldcell_model::kinematics`); axes 1, 4, 5, 6 are the same in both.
//! - **Air moves: `MoveJ` through robtargets**, not `MoveAbsJ` through jointtargets. A
//!   jointtarget is exact only in the controller's own axis convention, and for the cell's
//!   IRB 2400 that differs from the model's in axis 3 (coupled `j3 + j2`); a robtarget with its
//!   robconf names the same arm configuration in either convention (`ConfJ \On` makes the
//!   controller keep it), and because the coupling is linear, joint interpolation between two
//!   targets follows the same joint-space line as the plan's. Every planned sample of the
//!   collision-checked path is a via point (none dropped: they are IK samples along a curved
//!   path, not collinear in joint space), with zone `z5` (the controller shrinks a zone to half
//!   the distance to the next point, so on the planner's few-mm samples it blends corners of
//!   well under a millimetre).
//! - **Approach and weld**: `MoveL` from the approach point (zone `z1`, `fine` before a
//!   reversal) to the weld point along the torch axis, `fine` at the weld point, then
//!   `WaitTime \InPos, nWeldTime` — the weld dwell (`cell.process.weld_time`; a real cell
//!   welds with `ArcLStart`/`ArcL`/`ArcLEnd` of the Arc option instead) — and `MoveL` back to
//!   the approach point. A gun reversal is `WaitTime \InPos, nReversalTime` at the approach
//!   point before the next air move.
//! - **Speed** `vTravel`: `cell.process.travel_speed` at the TCP, with `v2000`'s orientation
//!   and external-axis speeds (so it is `v2000` at the default 2 m/s). **Tool** `t_<tool>`:
//!   the cell's flange → TCP frame; the cell has no tool mass, so the load is a placeholder
//!   (1 kg at half the TCP distance) to replace by the torch's data or `LoadIdentify`.
//! - `PROC main()` moves to the start, does the tasks in plan order, returns home.
//! - Names are RAPID identifiers (letters, digits, `_`, a letter first, at most 32
//!   characters): `pStart`, `pVia<k>_<n>`, `pAppr<k>_<joint>`, `pWeld<k>_<joint>`, `pEnd_<n>`
//!   with `k` the task's place in the robot's order and the joint id sanitised (other
//!   characters become `_`, truncated); a comment above each task keeps the original id.
//! - Numbers are formatted deterministically: fixed decimals (mm to 1 µm, quaternions to 1e-9,
//!   times and speeds to 1e-6), trailing zeros dropped, never `-0`.
//!
//! The two modules carry **none of the coordinator's runtime waits**: the plan's dual-robot
//! safety comes from the coordinator holding one robot while the other passes. Running both
//! modules at once needs interlocks (MultiMove `WaitSyncTask`, or the coordinator) — the module
//! header says so.
//!
//! # CSV (`<robot>.csv`)
//! The planned timeline the agents follow ([`weldcell_safety::Timeline`]), sampled at `rate` Hz from t = 0 plus
//! a final sample at the timeline's end: header `t_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,state`,
//! then one row per sample: time (s, 6 decimals), the six joint angles (rad, 9 decimals, in the
//! model's serial URDF convention: an IRB 2400 controller's axis 3 would read q2 + q3), and the motion state (`moving` for air moves and reversal dwells,
//! `at_joint` for approach, weld dwell and retract, `done` past the end — the final sample, at
//! the end itself, reads as the timeline's last piece). It is the *planned* timeline: the
//! coordinator's runtime waits (holds, slow-downs) are not in it, so a run takes longer.

mod csv;
mod joint_programs;

use std::io::Write;
use std::path::{Path, PathBuf};

pub use csv::csv;
pub use joint_programs::{Routines, Step, krl, steps, tp, urscript};

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use weldcell_model::Cell;
use weldcell_model::kinematics::{DOF, Joints};
use weldcell_model::robot::Robot;
use weldcell_proto::plan::{Plan, RobotPlan};

/// Which output.
#[derive(Clone, Debug, PartialEq)]
pub enum Format {
    /// One ABB RAPID module per robot.
    Rapid,
    /// KUKA KRL `.src` + `.dat` per robot, joint space.
    Krl(Routines),
    /// FANUC TP (ASCII `.ls`) per robot, joint space; J3 as q2 + q3 when coupled.
    Tp(Routines, bool),
    /// Universal Robots URScript per robot, joint space.
    UrScript(Routines),
    /// Each robot in its vendor's format (see [`program`]).
    Program(Routines, bool),
    /// One joint trajectory per robot, sampled at `rate_hz`.
    Csv {
        /// Samples per second of planned time.
        rate_hz: f64,
    },
}

/// Default CSV sample rate (Hz).
pub const DEFAULT_RATE_HZ: f64 = 250.0;

/// Most rows a CSV file may have (a guard against absurd rates).
pub const MAX_ROWS: f64 = 10_000_000.0;

/// A file to write: its name in the output directory and its contents.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportFile {
    /// File name (no directory).
    pub name: String,
    /// The whole contents.
    pub text: String,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The plan, the cell or an option does not fit (nothing was written).
    #[error("{0}")]
    BadInput(String),
    /// Writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

impl ExportError {
    /// Whether this is bad input (exit code 2) rather than an I/O failure.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, ExportError::BadInput(_))
    }
}

/// Makes the files of `format` for every robot of `plan` and writes them into `out` (created
/// if missing). Returns the paths written, in plan order.
pub fn export(
    cell: &Cell,
    plan: &Plan,
    format: Format,
    out: &Path,
) -> Result<Vec<PathBuf>, ExportError> {
    let files = match format {
        Format::Rapid => rapid(cell, plan)?,
        Format::Krl(r) => krl(cell, plan, &r)?,
        Format::Tp(r, coupled) => tp(cell, plan, &r, coupled)?,
        Format::UrScript(r) => urscript(cell, plan, &r)?,
        Format::Program(r, coupled) => program(cell, plan, &r, coupled)?,
        Format::Csv { rate_hz } => csv(cell, plan, rate_hz)?,
    };
    write_all(out, &files)
}

/// Each robot's program in the format its vendor's controller loads (ABB RAPID, KUKA KRL,
/// FANUC TP, URScript), the vendor from the cell (`[[robots]] vendor`, else the URDF's robot
/// name); a robot of unknown vendor is refused naming the field to set.
pub fn program(
    cell: &Cell,
    plan: &Plan,
    routines: &Routines,
    j23_coupled: bool,
) -> Result<Vec<ExportFile>, ExportError> {
    use weldcell_model::robot::Vendor;
    let robots = check(cell, plan)?;
    let mut out = Vec::new();
    for (k, (&r, rp)) in robots.iter().zip(&plan.robots).enumerate() {
        let Some(v) = cell.robots[r].vendor else {
            return Err(ExportError::BadInput(format!(
                "robot '{}': its vendor is unknown (its URDF's robot name does not say): set vendor = \"abb\", \"kuka\", \"fanuc\" or \"ur\" in its [[robots]] entry, or export one format (rapid, krl, tp, urscript)",
                rp.robot
            )));
        };
        // Each format makes its files in plan order: KRL two per robot, the others one.
        let (files, per) = match v {
            Vendor::Abb => (rapid(cell, plan)?, 1),
            Vendor::Kuka => (krl(cell, plan, routines)?, 2),
            Vendor::Fanuc => (tp(cell, plan, routines, j23_coupled)?, 1),
            Vendor::Ur => (urscript(cell, plan, routines)?, 1),
        };
        out.extend(files.into_iter().skip(k * per).take(per));
    }
    Ok(out)
}

/// The RAPID modules, one per robot of the plan.
pub fn rapid(cell: &Cell, plan: &Plan) -> Result<Vec<ExportFile>, ExportError> {
    let robots = check(cell, plan)?;
    let stems = file_stems(plan);
    Ok(robots
        .iter()
        .zip(&plan.robots)
        .zip(&stems)
        .map(|((&r, rp), stem)| ExportFile {
            name: format!("{stem}.mod"),
            text: rapid_module(cell, plan, r, rp),
        })
        .collect())
}

/// Writes every file atomically into `dir` (created if missing); the paths written.
pub fn write_all(dir: &Path, files: &[ExportFile]) -> Result<Vec<PathBuf>, ExportError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| ExportError::Io { path: dir.display().to_string(), source: e })?;
    let mut written = Vec::with_capacity(files.len());
    for f in files {
        let path = dir.join(&f.name);
        write_atomic(&path, f.text.as_bytes())
            .map_err(|e| ExportError::Io { path: path.display().to_string(), source: e })?;
        written.push(path);
    }
    Ok(written)
}

/// Writes `bytes` to a temporary file next to `path`, syncs it and renames it over `path`; on
/// failure the temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
        std::process::id()
    ));
    let r = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))
        .and_then(|_| std::fs::rename(&tmp, path));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

/// The cell index of every robot of the plan; every configuration within its joint limits.
pub(crate) fn check(cell: &Cell, plan: &Plan) -> Result<Vec<usize>, ExportError> {
    let bad = |s: String| Err(ExportError::BadInput(format!("plan: {s}")));
    let mut out = Vec::with_capacity(plan.robots.len());
    for rp in &plan.robots {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else {
            return bad(format!("robot '{}' is not in cell '{}'", rp.robot, cell.name));
        };
        let robot = &cell.robots[r];
        let inside = |q: &Joints, at: String| -> Result<(), ExportError> {
            for (i, (v, l)) in q.iter().zip(&robot.chain.limits).enumerate() {
                if *v < l.lower - 1e-6 || *v > l.upper + 1e-6 {
                    return Err(ExportError::BadInput(format!(
                        "plan: robot '{}' {at}: q{} = {v} rad is outside its limits [{}, {}]",
                        rp.robot,
                        i + 1,
                        l.lower,
                        l.upper
                    )));
                }
            }
            Ok(())
        };
        inside(&rp.start, "start".into())?;
        for (k, t) in rp.tasks.iter().enumerate() {
            inside(&t.approach_q, format!("tasks[{k}].approach_q"))?;
            inside(&t.weld_q, format!("tasks[{k}].weld_q"))?;
            for (w, p) in t.path.iter().enumerate() {
                inside(&p.q, format!("tasks[{k}].path[{w}]"))?;
            }
        }
        for (w, p) in rp.end.iter().enumerate() {
            inside(&p.q, format!("end[{w}]"))?;
        }
        out.push(r);
    }
    Ok(out)
}

/// File stems per robot of the plan: the robot id with characters other than letters, digits,
/// `_` and `-` replaced by `_`, made unique by the robot's place when two collide.
pub(crate) fn file_stems(plan: &Plan) -> Vec<String> {
    let base: Vec<String> = plan
        .robots
        .iter()
        .map(|rp| {
            let s: String = rp
                .robot
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' })
                .collect();
            if s.is_empty() { "robot".to_string() } else { s }
        })
        .collect();
    base.iter()
        .enumerate()
        .map(|(i, s)| {
            if base.iter().filter(|o| o.eq_ignore_ascii_case(s)).count() > 1 {
                format!("{s}_{}", i + 1)
            } else {
                s.clone()
            }
        })
        .collect()
}

/// The plan's other robots than `rp`, quoted and comment-safe, for the programs' warning that
/// none of the coordinator's waits are in them.
pub(crate) fn others(plan: &Plan, rp: &RobotPlan) -> Vec<String> {
    plan.robots
        .iter()
        .filter(|o| o.robot != rp.robot)
        .map(|o| format!("'{}'", comment_safe(&o.robot)))
        .collect()
}

/// Longest RAPID identifier.
const IDENT_MAX: usize = 32;

/// `prefix` followed by `s` as a RAPID identifier: characters other than ASCII letters,
/// digits and `_` become `_`, cut to [`IDENT_MAX`]. `prefix` must start with a letter.
fn ident(prefix: &str, s: &str) -> String {
    let mut out = prefix.to_string();
    for c in s.chars() {
        if out.len() >= IDENT_MAX {
            break;
        }
        out.push(if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' });
    }
    out
}

/// Text safe inside a RAPID comment or string: printable ASCII kept, anything else escaped.
pub(crate) fn comment_safe(s: &str) -> String {
    s.chars()
        .flat_map(|c| {
            if (' '..='~').contains(&c) && c != '"' && c != '\\' {
                vec![c]
            } else {
                c.escape_default().collect()
            }
        })
        .collect()
}

/// `x` with `dp` decimals, trailing zeros (and a trailing point) dropped, never `-0`.
pub(crate) fn num(x: f64, dp: usize) -> String {
    let s = format!("{x:.dp$}");
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { &s };
    if s == "-0" { "0".to_string() } else { s.to_string() }
}

/// `x` with exactly `dp` decimals, never `-0.000…`.
pub(crate) fn fixed(x: f64, dp: usize) -> String {
    let s = format!("{x:.dp$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// The quaternion `[w, x, y, z]` of `r`, with w ≥ 0 (or the first non-zero part positive).
pub fn quaternion_wxyz(r: &UnitQuaternion<f64>) -> [f64; 4] {
    let q = [r.w, r.i, r.j, r.k];
    let first = q.iter().copied().find(|v| *v != 0.0).unwrap_or(1.0);
    if first < 0.0 { q.map(|v| -v) } else { q }
}

/// The TCP at `q` in `robot`'s base frame.
pub fn tcp_in_base(robot: &Robot, q: &Joints) -> Isometry3<f64> {
    robot.base.inverse() * robot.tcp(q)
}

/// ABB's `confdata` `[cf1, cf4, cf6, cfx]` of `robot` at `q` (see the module doc).
pub fn robconf(robot: &Robot, q: &Joints) -> [i32; 4] {
    let quadrant = |a: f64| (a / std::f64::consts::FRAC_PI_2).floor() as i32;
    let mut links = Vec::with_capacity(robot.chain.joints.len() + 1);
    robot.chain.link_poses(q, &mut links);
    // Pose of the frame of the actuated joint `i` (its axis passes through its origin).
    let joint_frame =
        |i: usize| robot.chain.joints.iter().position(|j| j.index == Some(i)).map(|k| links[k + 1]);
    let (Some(f1), Some(f2), Some(f3)) = (joint_frame(0), joint_frame(1), joint_frame(2)) else {
        return [quadrant(q[0]), quadrant(q[3]), quadrant(q[5]), u8::from(q[4] < 0.0).into()];
    };
    let wrist = robot.ik.wrist_centre(&robot.chain.flange(q));
    let fwd = f1.rotation * Vector3::x();
    let up = f1.rotation * Vector3::z();
    let axis1 = f1.translation.vector;
    let behind_axis1 = (wrist - axis1).dot(&fwd) < 0.0;
    let (a2, a3) = (f2.translation.vector, f3.translation.vector);
    let (u, w) = (a3 - a2, wrist - a2);
    // In the arm plane (forward, up): which side of the lower arm's line the wrist centre is.
    let side = w.dot(&fwd) * u.dot(&up) - w.dot(&up) * u.dot(&fwd);
    let behind_lower_arm = side < 0.0;
    let cfx = 4 * i32::from(behind_axis1) + 2 * i32::from(behind_lower_arm) + i32::from(q[4] < 0.0);
    [quadrant(q[0]), quadrant(q[3]), quadrant(q[5]), cfx]
}

/// A robtarget's value `[[x,y,z],[q1,q2,q3,q4],[cf1,cf4,cf6,cfx],[9E9,…]]` for `q`.
fn robtarget(robot: &Robot, q: &Joints) -> String {
    let t = tcp_in_base(robot, q);
    let p = t.translation.vector * 1000.0;
    let r = quaternion_wxyz(&t.rotation);
    let c = robconf(robot, q);
    format!(
        "[[{},{},{}],[{},{},{},{}],[{},{},{},{}],[9E9,9E9,9E9,9E9,9E9,9E9]]",
        num(p.x, 3),
        num(p.y, 3),
        num(p.z, 3),
        num(r[0], 9),
        num(r[1], 9),
        num(r[2], 9),
        num(r[3], 9),
        c[0],
        c[1],
        c[2],
        c[3]
    )
}

pub(crate) fn same(a: &Joints, b: &Joints) -> bool {
    (0..DOF).all(|i| (a[i] - b[i]).abs() <= 1e-9)
}

/// One line of `main`.
enum Line {
    /// A comment line.
    Comment(String),
    /// A move: instruction, target, zone.
    Move(&'static str, String, &'static str),
    /// The weld dwell at a joint (the joint id, comment-safe).
    WeldDwell(String),
    /// A gun reversal.
    Reversal,
}

/// The RAPID module of robot `r` (cell index) for its part of the plan.
fn rapid_module(cell: &Cell, plan: &Plan, r: usize, rp: &RobotPlan) -> String {
    let robot = &cell.robots[r];
    let p = &cell.process;
    let module = {
        let m = ident("", &rp.robot);
        let m = if m.starts_with(|c: char| c.is_ascii_alphabetic()) { m } else { format!("R{m}") };
        let mut m = format!("{m}_weld");
        m.truncate(IDENT_MAX);
        m
    };
    let tool = ident("t_", &robot.tool.name);

    // Declarations and the body of `main`, in plan order.
    let mut decl: Vec<String> = Vec::new();
    let mut body: Vec<Line> = Vec::new();
    let target = |decl: &mut Vec<String>, name: String, q: &Joints| {
        decl.push(format!("CONST robtarget {name} := {};", robtarget(robot, q)));
        name
    };
    decl.push("! start configuration".into());
    let start = target(&mut decl, "pStart".into(), &rp.start);
    body.push(Line::Comment("to the start configuration".into()));
    body.push(Line::Move("MoveJ", start, "fine"));
    let mut at = rp.start;
    let mut reversals = 0;
    for (k, t) in rp.tasks.iter().enumerate() {
        let k1 = k + 1;
        let jid = comment_safe(&t.joint);
        decl.push(format!("! task {k1}: joint '{jid}' ({} air-move samples)", t.path.len()));
        body.push(Line::Comment(format!("task {k1}: joint '{jid}'")));
        if t.reversal_before {
            reversals += 1;
            body.push(Line::Reversal);
        }
        let mut via = 0;
        for (w, wp) in t.path.iter().enumerate() {
            // The first sample is where the robot stands, the last the approach point.
            let here = w == 0 && same(&wp.q, &at);
            let approach = w + 1 == t.path.len() && same(&wp.q, &t.approach_q);
            if here || approach {
                continue;
            }
            via += 1;
            let name = target(&mut decl, format!("pVia{k1}_{via}"), &wp.q);
            body.push(Line::Move("MoveJ", name, "z5"));
        }
        let appr = target(&mut decl, ident(&format!("pAppr{k1}_"), &t.joint), &t.approach_q);
        let weld = target(&mut decl, ident(&format!("pWeld{k1}_"), &t.joint), &t.weld_q);
        body.push(Line::Move("MoveJ", appr.clone(), "z1"));
        body.push(Line::Move("MoveL", weld, "fine"));
        body.push(Line::WeldDwell(jid));
        let next_reversal = rp.tasks.get(k + 1).is_some_and(|n| n.reversal_before);
        body.push(Line::Move("MoveL", appr, if next_reversal { "fine" } else { "z1" }));
        at = t.approach_q;
    }
    if !rp.end.is_empty() {
        decl.push(format!("! back to the end configuration ({} samples)", rp.end.len()));
        body.push(Line::Comment("back to the end configuration".into()));
        let mut n = 0;
        for (w, wp) in rp.end.iter().enumerate() {
            if w == 0 && same(&wp.q, &at) {
                continue;
            }
            n += 1;
            let name = target(&mut decl, format!("pEnd_{n}"), &wp.q);
            body.push(Line::Move("MoveJ", name, if w + 1 == rp.end.len() { "fine" } else { "z5" }));
        }
    }

    let tcp = &robot.tool.tcp;
    let tp = tcp.translation.vector * 1000.0;
    let tq = quaternion_wxyz(&tcp.rotation);
    let others = others(plan, rp);
    let mut head = vec![
        format!(
            "! weldcell offline program: robot '{}' of cell '{}' (cell hash {}),",
            comment_safe(&rp.robot),
            comment_safe(&plan.cell_name),
            comment_safe(&plan.cell_hash)
        ),
        format!(
            "! {} welds, {reversals} gun reversals; made by weldcell {} from its plan (predicted cell time {} s).",
            rp.tasks.len(),
            env!("CARGO_PKG_VERSION"),
            num(plan.predicted_cell_time, 3)
        ),
    ];
    if !others.is_empty() {
        head.push(format!(
            "! WARNING: none of the coordinator's runtime waits are in this program; it shares the cell with {},",
            others.join(", ")
        ));
        head.push(
            "! so run them together only with interlocks (MultiMove WaitSyncTask, or the coordinator)."
                .into(),
        );
    }
    head.extend(
        [
            "! Targets: TCP in the robot's base frame (wobj0 = base frame), mm, quaternion [w,x,y,z];",
            "! robconf [cf1,cf4,cf6,cfx]: quadrants of axes 1, 4, 6 and ABB's cfx from the planned joints",
            "! (wrist centre behind axis 1: +4, behind the lower arm: +2, axis 5 negative: +1).",
            "! Air moves: MoveJ through every planned, collision-checked sample (joint-interpolated, as planned).",
            "! s, weld dwell per joint",
        ]
        .map(String::from),
    );
    head.push(format!("CONST num nWeldTime := {};", num(p.weld_time, 6)));
    head.push("! s, gun reversal at a transition point".into());
    head.push(format!("CONST num nReversalTime := {};", num(p.reversal_time, 6)));
    head.push(
        "! travel speed at the TCP (mm/s), with the orientation and external-axis speeds of v2000"
            .into(),
    );
    head.push(format!(
        "CONST speeddata vTravel := [{},500,5000,1000];",
        num(p.travel_speed * 1000.0, 6)
    ));
    head.push(format!(
        "! tool '{}': flange -> TCP from the cell; the load (1 kg at half the TCP distance) is a placeholder",
        comment_safe(&robot.tool.name)
    ));
    head.push(format!(
        "PERS tooldata {tool} := [TRUE,[[{},{},{}],[{},{},{},{}]],[1,[{},{},{}],[1,0,0,0],0,0,0]];",
        num(tp.x, 3),
        num(tp.y, 3),
        num(tp.z, 3),
        num(tq[0], 9),
        num(tq[1], 9),
        num(tq[2], 9),
        num(tq[3], 9),
        num(tp.x / 2.0, 3),
        num(tp.y / 2.0, 3),
        num(tp.z / 2.0, 3),
    ));

    let mut m = format!("MODULE {module}\n");
    for l in head.iter().chain(&decl) {
        m.push_str("    ");
        m.push_str(l);
        m.push('\n');
    }
    m.push_str("\n    PROC main()\n        ConfJ \\On;\n        ConfL \\On;\n");
    for l in &body {
        let text = match l {
            Line::Comment(c) => format!("! {c}"),
            Line::Move(instr, target, zone) => {
                format!("{instr} {target}, vTravel, {zone}, {tool} \\WObj:=wobj0;")
            }
            Line::WeldDwell(j) => format!(
                "! weld dwell at joint '{j}' (a real cell welds with ArcLStart/ArcL/ArcLEnd of the Arc option)\n        WaitTime \\InPos, nWeldTime;"
            ),
            Line::Reversal => {
                "! gun reversal at a transition point\n        WaitTime \\InPos, nReversalTime;"
                    .into()
            }
        };
        m.push_str("        ");
        m.push_str(&text);
        m.push('\n');
    }
    m.push_str("    ENDPROC\nENDMODULE\n");
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_names() {
        assert_eq!(num(345.0, 3), "345");
        assert_eq!(num(-0.0000001, 3), "0");
        assert_eq!(num(1.23456789, 3), "1.235");
        assert_eq!(fixed(-1e-12, 6), "0.000000");
        assert_eq!(fixed(-0.5, 2), "-0.50");
        assert_eq!(ident("pWeld3_", "a-b/ç"), "pWeld3_a_b__");
        assert_eq!(ident("p", &"x".repeat(40)).len(), IDENT_MAX);
        assert_eq!(comment_safe("a\nb'\"c"), "a\\nb'\\\"c");
    }
}
