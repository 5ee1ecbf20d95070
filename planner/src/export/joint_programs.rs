//! Programs for the robot you own, in joint space: KUKA KRL (`<robot>.src` + `<robot>.dat`),
//! FANUC TP (`<robot>.ls`, ASCII for the controller's translator) and Universal Robots
//! URScript (`<robot>.script`).
//!
//! Every target is the plan's own joint configuration, in degrees (KRL, TP) or radians
//! (URScript), in the URDF's serial convention: the start, every planned air-move sample, the
//! approach point, the weld point and back, the end path. Every move is joint-interpolated,
//! as the agents execute it and as the planner checked it (air moves sample by sample, the
//! approach's joint-space line at 1 mm of torch travel), so a controller's joint interpolation
//! follows the checked path. Air samples blend (KRL `C_PTP`, TP `CNT100`, URScript a 5 mm blend
//! radius); approach, weld and retract points are exact stops. At each weld point the program
//! calls the weld-on routine, dwells the cell's weld time and calls the weld-off routine; the
//! routines are named by [`Routines`] (KRL `EXT` declarations, TP `CALL`s of programs that
//! must exist on the controller, URScript functions defined in the file as digital-output
//! stubs to replace with the power source's interface). A gun reversal is a dwell at the
//! approach point. The header names the cell, its hash, the plan's predicted cell time and
//! the robots it shares the cell with: the programs carry none of the coordinator's runtime
//! waits.
//!
//! Joint values are checked against the robot's limits before anything is written
//! (`export::check`); a FANUC arm whose controller measures J3 from the horizontal (the J2/J3
//! interaction) needs `j23_coupled`, which writes J3 as q2 + q3.

use weldcell_model::Cell;
use weldcell_model::kinematics::{DOF, Joints};
use weldcell_proto::plan::{Plan, RobotPlan};

use super::{ExportError, ExportFile, check, comment_safe, file_stems, num, others, same};

/// The names of the weld-on and weld-off routines a program calls at each weld.
#[derive(Clone, Debug, PartialEq)]
pub struct Routines {
    /// Called with the torch on the joint, before the dwell.
    pub weld_on: String,
    /// Called after the dwell.
    pub weld_off: String,
}

impl Default for Routines {
    fn default() -> Self {
        Routines { weld_on: "WELD_ON".into(), weld_off: "WELD_OFF".into() }
    }
}

/// One step of a robot's program, in joint space.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// A comment.
    Comment(String),
    /// A move to `q`; `blend`: an air-move sample that may be blended.
    Move {
        /// The target (rad).
        q: Joints,
        /// Blended (air samples) or an exact stop.
        blend: bool,
    },
    /// Weld on, the dwell, weld off, at joint `.0`.
    Weld(String),
    /// A gun reversal: a dwell at the approach point.
    Reversal,
}

/// Robot `rp`'s program as steps, in plan order.
pub fn steps(rp: &RobotPlan) -> Vec<Step> {
    let mut out = vec![
        Step::Comment("to the start configuration".into()),
        Step::Move { q: rp.start, blend: false },
    ];
    let mut at = rp.start;
    for (k, t) in rp.tasks.iter().enumerate() {
        out.push(Step::Comment(format!("task {}: joint '{}'", k + 1, comment_safe(&t.joint))));
        if t.reversal_before {
            out.push(Step::Reversal);
        }
        for (w, wp) in t.path.iter().enumerate() {
            let here = w == 0 && same(&wp.q, &at);
            let approach = w + 1 == t.path.len() && same(&wp.q, &t.approach_q);
            if !(here || approach) {
                out.push(Step::Move { q: wp.q, blend: true });
            }
        }
        out.push(Step::Move { q: t.approach_q, blend: false });
        out.push(Step::Move { q: t.weld_q, blend: false });
        out.push(Step::Weld(comment_safe(&t.joint)));
        out.push(Step::Move { q: t.approach_q, blend: false });
        at = t.approach_q;
    }
    if !rp.end.is_empty() {
        out.push(Step::Comment("back to the end configuration".into()));
        for (w, wp) in rp.end.iter().enumerate() {
            if !(w == 0 && same(&wp.q, &at)) {
                out.push(Step::Move { q: wp.q, blend: w + 1 < rp.end.len() });
            }
        }
    }
    out
}

/// The header lines (without comment markers): cell, hash, plan, the other robots.
fn header(plan: &Plan, rp: &RobotPlan) -> Vec<String> {
    let others = others(plan, rp);
    let mut h = vec![
        format!("weldcell offline program: robot '{}' of cell '{}'", comment_safe(&rp.robot), comment_safe(&plan.cell_name)),
        format!("cell hash {}", comment_safe(&plan.cell_hash)),
        format!(
            "plan: {} welds, predicted cell time {} s; made by weldcell {}",
            rp.tasks.len(),
            num(plan.predicted_cell_time, 3),
            env!("CARGO_PKG_VERSION")
        ),
        "joint targets in the URDF's serial convention; every move joint-interpolated, as planned and checked".into(),
    ];
    if !others.is_empty() {
        h.push(format!(
            "WARNING: none of the coordinator's runtime waits are here; the cell is shared with {}: run together only with interlocks",
            others.join(", ")
        ));
    }
    h
}

/// An identifier of letters, digits and `_` from `s`, starting with a letter, at most `max`.
fn name(s: &str, max: usize) -> String {
    let mut n: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    if !n.starts_with(|c: char| c.is_ascii_alphabetic()) {
        n.insert(0, 'R');
    }
    n.truncate(max);
    n
}

fn deg(q: &Joints) -> [f64; DOF] {
    q.map(f64::to_degrees)
}

/// KUKA KRL: `<stem>.src` (the program) and `<stem>.dat` (its E6AXIS points).
pub fn krl(cell: &Cell, plan: &Plan, routines: &Routines) -> Result<Vec<ExportFile>, ExportError> {
    let robots = check(cell, plan)?;
    let mut files = Vec::new();
    for ((_, rp), stem) in robots.iter().zip(&plan.robots).zip(file_stems(plan)) {
        // KRL names: at most 24 characters; the DEF must be the file's name.
        let module = name(&format!("{stem}_weld"), 24);
        let (on, off) = (name(&routines.weld_on, 24), name(&routines.weld_off, 24));
        let mut src = String::from("&ACCESS RVP\n&REL 1\n");
        let mut dat = format!("&ACCESS RVP\n&REL 1\nDEFDAT {module} PUBLIC\n");
        src.push_str(&format!("DEF {module}( )\n"));
        for h in header(plan, rp) {
            src.push_str(&format!("; {h}\n"));
        }
        src.push_str(&format!("EXT {on}( )\nEXT {off}( )\n"));
        src.push_str("  BAS(#INITMOV, 0)\n  $APO.CPTP = 5\n");
        let p = &cell.process;
        let mut n = 0;
        for s in steps(rp) {
            match s {
                Step::Comment(c) => src.push_str(&format!("  ; {c}\n")),
                Step::Move { q, blend } => {
                    n += 1;
                    let d = deg(&q);
                    dat.push_str(&format!(
                        "DECL E6AXIS XP{n}={{A1 {},A2 {},A3 {},A4 {},A5 {},A6 {},E1 0.0,E2 0.0,E3 0.0,E4 0.0,E5 0.0,E6 0.0}}\n",
                        num(d[0], 6), num(d[1], 6), num(d[2], 6), num(d[3], 6), num(d[4], 6), num(d[5], 6)
                    ));
                    src.push_str(&format!("  PTP XP{n}{}\n", if blend { " C_PTP" } else { "" }));
                }
                Step::Weld(j) => src.push_str(&format!(
                    "  ; weld at joint '{j}'\n  {on}( )\n  WAIT SEC {}\n  {off}( )\n",
                    num(p.weld_time, 6)
                )),
                Step::Reversal => src.push_str(&format!(
                    "  ; gun reversal\n  WAIT SEC {}\n",
                    num(p.reversal_time, 6)
                )),
            }
        }
        src.push_str("END\n");
        dat.push_str("ENDDAT\n");
        files.push(ExportFile { name: format!("{module}.src"), text: src });
        files.push(ExportFile { name: format!("{module}.dat"), text: dat });
    }
    Ok(files)
}

/// FANUC TP (ASCII `.ls`): joint positions `P[n]` in degrees, `J` moves. With `j23_coupled`,
/// J3 is written as q2 + q3 (controllers that measure J3 from the horizontal).
pub fn tp(
    cell: &Cell,
    plan: &Plan,
    routines: &Routines,
    j23_coupled: bool,
) -> Result<Vec<ExportFile>, ExportError> {
    let robots = check(cell, plan)?;
    let mut files = Vec::new();
    for ((_, rp), stem) in robots.iter().zip(&plan.robots).zip(file_stems(plan)) {
        let prog = name(&format!("{stem}_WELD"), 36).to_ascii_uppercase();
        let (on, off) = (
            name(&routines.weld_on, 36).to_ascii_uppercase(),
            name(&routines.weld_off, 36).to_ascii_uppercase(),
        );
        let mut mn: Vec<String> =
            header(plan, rp).into_iter().map(|h| format!("!{} ;", h.replace(';', ","))).collect();
        let mut pos = String::new();
        let p = &cell.process;
        let mut n = 0;
        for s in steps(rp) {
            match s {
                Step::Comment(c) => mn.push(format!("!{} ;", c.replace(';', ","))),
                Step::Move { q, blend } => {
                    n += 1;
                    let mut d = deg(&q);
                    if j23_coupled {
                        d[2] += d[1];
                    }
                    mn.push(format!("J P[{n}] 100% {} ;", if blend { "CNT100" } else { "FINE" }));
                    pos.push_str(&format!(
                        "P[{n}]{{\n   GP1:\n\tUF : 0, UT : 1,\n\tJ1= {} deg,\tJ2= {} deg,\tJ3= {} deg,\n\tJ4= {} deg,\tJ5= {} deg,\tJ6= {} deg\n}};\n",
                        fixed3(d[0]), fixed3(d[1]), fixed3(d[2]), fixed3(d[3]), fixed3(d[4]), fixed3(d[5])
                    ));
                }
                Step::Weld(j) => {
                    mn.push(format!("!weld at joint '{}' ;", j.replace(';', ",")));
                    mn.push(format!("CALL {on} ;"));
                    mn.push(format!("WAIT {:.2}(sec) ;", p.weld_time));
                    mn.push(format!("CALL {off} ;"));
                }
                Step::Reversal => {
                    mn.push("!gun reversal ;".into());
                    mn.push(format!("WAIT {:.2}(sec) ;", p.reversal_time));
                }
            }
        }
        let mut ls = format!(
            "/PROG  {prog}\n/ATTR\nCOMMENT\t\t= \"weldcell {}\";\nDEFAULT_GROUP\t= 1,*,*,*,*;\n/MN\n",
            comment_safe(&rp.robot).chars().take(16).collect::<String>()
        );
        for (i, l) in mn.iter().enumerate() {
            ls.push_str(&format!("{:>4}:  {l}\n", i + 1));
        }
        ls.push_str("/POS\n");
        ls.push_str(&pos);
        ls.push_str("/END\n");
        files.push(ExportFile { name: format!("{prog}.ls"), text: ls });
    }
    Ok(files)
}

fn fixed3(x: f64) -> String {
    super::fixed(x, 3)
}

/// Universal Robots URScript: one `def <robot>_weld():` with `movej` in radians.
pub fn urscript(
    cell: &Cell,
    plan: &Plan,
    routines: &Routines,
) -> Result<Vec<ExportFile>, ExportError> {
    let robots = check(cell, plan)?;
    let mut files = Vec::new();
    let p = &cell.process;
    for ((&r, rp), stem) in robots.iter().zip(&plan.robots).zip(file_stems(plan)) {
        let prog = name(&format!("{stem}_weld"), 64).to_ascii_lowercase();
        let (on, off) = (
            name(&routines.weld_on, 64).to_ascii_lowercase(),
            name(&routines.weld_off, 64).to_ascii_lowercase(),
        );
        let vmax =
            cell.robots[r].chain.limits.iter().map(|l| l.velocity).fold(f64::INFINITY, f64::min);
        let mut s = String::new();
        for h in header(plan, rp) {
            s.push_str(&format!("# {h}\n"));
        }
        s.push_str(&format!("def {prog}():\n"));
        s.push_str(&format!(
            "  # weld on/off: digital output 0 as a stub; replace with the power source's interface\n  def {on}():\n    set_standard_digital_out(0, True)\n  end\n  def {off}():\n    set_standard_digital_out(0, False)\n  end\n"
        ));
        for st in steps(rp) {
            match st {
                Step::Comment(c) => s.push_str(&format!("  # {c}\n")),
                Step::Move { q, blend } => {
                    let v: Vec<String> = q.iter().map(|x| num(*x, 6)).collect();
                    s.push_str(&format!(
                        "  movej([{}], a=1.4, v={}{})\n",
                        v.join(", "),
                        num(vmax, 3),
                        if blend { ", r=0.005" } else { "" }
                    ));
                }
                Step::Weld(j) => s.push_str(&format!(
                    "  # weld at joint '{j}'\n  {on}()\n  sleep({})\n  {off}()\n",
                    num(p.weld_time, 6)
                )),
                Step::Reversal => {
                    s.push_str(&format!("  # gun reversal\n  sleep({})\n", num(p.reversal_time, 6)))
                }
            }
        }
        s.push_str(&format!("end\n{prog}()\n"));
        files.push(ExportFile { name: format!("{stem}.script"), text: s });
    }
    Ok(files)
}
