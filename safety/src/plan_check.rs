//! The check every role makes before a robot moves on a plan: that it is one the planner could
//! have made for the cell, beyond its hash.

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_proto::{Plan, PlanError};

/// Why a plan is refused; each names the robot and the place.
#[derive(Debug, thiserror::Error)]
pub enum PlanCheckError {
    /// The plan file itself is malformed.
    #[error(transparent)]
    Invalid(#[from] PlanError),
    /// A robot of the plan is not in the cell.
    #[error("the plan's robot '{robot}' is not in cell '{cell}'")]
    UnknownRobot {
        /// The plan's robot id.
        robot: String,
        /// The cell's name.
        cell: String,
    },
    /// A robot's part of the plan cannot be followed.
    #[error("robot '{robot}'{}: {what}", if at.is_empty() { String::new() } else { format!(", {at}") })]
    Refused {
        /// The robot id.
        robot: String,
        /// Where in its part: a task, waypoint, the start or the end (empty: the part as a whole).
        at: String,
        /// What is wrong.
        what: String,
    },
}

/// Largest change of any joint (rad) between two consecutive configurations of a plan: the
/// planner's samples are millimetres of torch travel apart (hundredths of a radian); a larger
/// step is a plan the planner did not make, whose interpolated move nobody checked.
pub const MAX_PLAN_STEP: f64 = 0.25;

/// Whether `plan` is one the planner could have made for `cell`, beyond its hash: every robot
/// of the plan is the cell's, at most once; every task welds a joint of the cell that this
/// robot reaches, and no joint is welded twice; every configuration is within the robot's joint
/// limits; the weld configuration puts the TCP on the joint and the approach configuration on
/// its approach point (within 1 mm); every air move begins exactly where the robot stands and
/// ends exactly at the approach configuration (the agents interpolate within a piece, never
/// between pieces); and each robot's configurations, in the order it moves
/// through them, change no joint by more than [`MAX_PLAN_STEP`] (whole turns of the last
/// joint excepted when the gun is axisymmetric about the flange axis: an in-place spin); and
/// every configuration reported as an air move keeps the whole arm and gun `d_ws` from the
/// part. An error names the robot, the
/// task and what is wrong: no robot moves on such a plan.
pub fn check_plan(cell: &Cell, plan: &Plan) -> Result<(), PlanCheckError> {
    plan.validate()?;
    let mut welded = std::collections::HashMap::new();
    for rp in &plan.robots {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else {
            return Err(PlanCheckError::UnknownRobot {
                robot: rp.robot.clone(),
                cell: cell.name.clone(),
            });
        };
        let robot = &cell.robots[r];
        // A gun axisymmetric about the flange axis may spin in place on the last joint (the
        // planner ends a move on the goal's winding so): whole turns of joint 6 are no step.
        let axisym = robot.gun_is_axisymmetric();
        let mut prev = rp.start;
        let mut step = |q: &Joints, at: &str| -> Result<(), PlanCheckError> {
            if !robot.within_limits(q) {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: "a configuration outside the joint limits".to_string(),
                });
            }
            let change = |i: usize| {
                let d = q[i] - prev[i];
                if i == 5 && axisym { weldcell_model::kinematics::wrap(d).abs() } else { d.abs() }
            };
            if let Some(i) = (0..6).find(|&i| change(i) > MAX_PLAN_STEP) {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: format!(
                        "joint {} jumps {:.3} rad from the configuration before (at most {MAX_PLAN_STEP})",
                        i + 1,
                        (q[i] - prev[i]).abs()
                    ),
                });
            }
            prev = *q;
            Ok(())
        };
        step(&rp.start, "start")?;
        // Where the robot stands before each air move: the agents do not interpolate between
        // pieces, so each piece must begin exactly where the one before it ended.
        let mut stand = rp.start;
        let joins = |a: &Joints, b: &Joints| (0..6).all(|i| (a[i] - b[i]).abs() <= 1e-9);
        for (k, t) in rp.tasks.iter().enumerate() {
            let at = format!("task {k} (joint '{}')", t.joint);
            let Some(j) = cell.joints.iter().position(|x| x.id == t.joint) else {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: "no such joint in the cell".to_string(),
                });
            };
            if cell.reach[j][r].is_err() {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: "a joint this robot does not reach".to_string(),
                });
            }
            if let Some(other) = welded.insert(j, rp.robot.clone()) {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: format!("welded twice (also by '{other}')"),
                });
            }
            match (t.path.first(), t.path.last()) {
                (Some(first), Some(last)) => {
                    if !joins(&first.q, &stand) {
                        return Err(PlanCheckError::Refused {
                            robot: rp.robot.clone(),
                            at: at.to_string(),
                            what: "the air move does not start where the robot stands".to_string(),
                        });
                    }
                    if !joins(&last.q, &t.approach_q) {
                        return Err(PlanCheckError::Refused {
                            robot: rp.robot.clone(),
                            at: at.to_string(),
                            what: "the air move does not end at the approach configuration"
                                .to_string(),
                        });
                    }
                }
                _ => {
                    return Err(PlanCheckError::Refused {
                        robot: rp.robot.clone(),
                        at: at.to_string(),
                        what: "no air move".to_string(),
                    });
                }
            }
            stand = t.approach_q;
            for (w, p) in t.path.iter().enumerate() {
                step(&p.q, &format!("{at}, waypoint {w}"))?;
            }
            step(&t.approach_q, &format!("{at}, approach"))?;
            step(&t.weld_q, &format!("{at}, weld"))?;
            step(&t.approach_q, &format!("{at}, retract"))?;
            let on = |q: &Joints, p: &weldcell_model::geometry::P3| {
                (robot.tcp(q).translation.vector - p.coords).norm() <= 1e-3
            };
            if !on(&t.weld_q, &cell.joints[j].position) {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: "the weld configuration is not on the joint".to_string(),
                });
            }
            if !on(&t.approach_q, &cell.approach_point(j)) {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at.to_string(),
                    what: "the approach configuration is not at the approach point".to_string(),
                });
            }
        }
        if rp.end.first().is_some_and(|p| !joins(&p.q, &stand)) {
            return Err(PlanCheckError::Refused {
                robot: rp.robot.clone(),
                at: String::new(),
                what: "the move home does not start where the robot stands".to_string(),
            });
        }
        for (w, p) in rp.end.iter().enumerate() {
            step(&p.q, &format!("end, waypoint {w}"))?;
        }
        check_lead_in(cell, r, rp)?;
        check_air_clearance(cell, r, rp)?;
    }
    Ok(())
}

/// Every configuration robot `r` reports as in an air move on `rp` (as
/// [`crate::timeline::pieces`] states them: each air move and the move home, a reversal dwell
/// before one, all but a replan's lead-in) keeps the whole arm and gun, torch tip included,
/// the cell's `d_ws` from the part: the core judges every air-move pose so,
/// and a plan that breaks the rule by construction moves no robot.
fn check_air_clearance(
    cell: &Cell,
    r: usize,
    rp: &weldcell_proto::RobotPlan,
) -> Result<(), PlanCheckError> {
    use weldcell_model::clearance::{WorkpieceParts, robot_workpiece};
    let robot = &cell.robots[r];
    let d_ws = cell.process.d_ws;
    let lead = rp.first_lead_in();
    // The first of a move's configurations that is reported in the air.
    let from = |first_move: bool| match lead {
        Some(lead) if first_move => lead - 1,
        _ => 0,
    };
    let judge = |qs: &[weldcell_proto::Waypoint], skip: usize, at: &dyn Fn(usize) -> String| {
        for (w, p) in qs.iter().enumerate().skip(skip) {
            let posed = robot.posed(&p.q);
            let d = robot_workpiece(robot, &posed, &cell.workpiece, WorkpieceParts::All, d_ws)
                .map_or(f64::INFINITY, |c| c.distance);
            if d < d_ws {
                return Err(PlanCheckError::Refused {
                    robot: rp.robot.clone(),
                    at: at(w),
                    what: format!(
                        "an air move comes {:.1} mm from the part (at least {:.1} mm)",
                        d * 1e3,
                        d_ws * 1e3
                    ),
                });
            }
        }
        Ok(())
    };
    for (k, t) in rp.tasks.iter().enumerate() {
        let at = |w: usize| format!("task {k} (joint '{}'), waypoint {w}", t.joint);
        judge(&t.path, from(k == 0), &at)?;
    }
    let at = |w: usize| format!("end, waypoint {w}");
    judge(&rp.end, from(rp.tasks.is_empty()), &at)
}

/// A part's `lead_in` (see [`weldcell_proto::RobotPlan::lead_in`]): at least two and at most
/// the first move's configurations, every one with the TCP within 1 mm of the approach line
/// (joint to approach point) of one joint the robot reaches.
fn check_lead_in(
    cell: &Cell,
    r: usize,
    rp: &weldcell_proto::RobotPlan,
) -> Result<(), PlanCheckError> {
    let lead = rp.lead_in as usize;
    if lead == 0 {
        return Ok(());
    }
    let first = rp.tasks.first().map_or(&rp.end, |t| &t.path);
    let refuse = |what: String| PlanCheckError::Refused {
        robot: rp.robot.clone(),
        at: "lead-in".to_string(),
        what,
    };
    if lead < 2 || lead > first.len() {
        return Err(refuse(format!(
            "lead_in {lead}: a lead-in is 2 to {} configurations of the first move",
            first.len()
        )));
    }
    let robot = &cell.robots[r];
    let on_line = |j: usize| {
        let (a, b) = (cell.joints[j].position.coords, cell.approach_point(j).coords);
        first[..lead].iter().all(|w| {
            let p = robot.tcp(&w.q).translation.vector;
            let ab = b - a;
            let f = if ab.norm_squared() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (a + ab * f)).norm() <= 1e-3
        })
    };
    if (0..cell.joints.len()).any(|j| cell.reach[j][r].is_ok() && on_line(j)) {
        Ok(())
    } else {
        Err(refuse(
            "its configurations do not lie on the approach line of a joint it reaches".to_string(),
        ))
    }
}
