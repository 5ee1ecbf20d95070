//! Gates: the planned waits of a plan's coordination diagram, as the core applies them.

use weldcell_model::Cell;
use weldcell_proto::Plan;

/// A planned wait from the coordination diagram of the plan's paths
/// (the planner's coordination diagram): `robot` holds before its planned work time reaches
/// `at` until robot `other`'s reaches `until`. Gates order the robots through their
/// conflicts before the reactive rules see them, so the robots never meet where one would
/// block the other's path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gate {
    /// The waiting robot (cell index).
    pub robot: usize,
    /// Its planned work time (s) it must not pass while the gate is closed.
    pub at: f64,
    /// The robot it waits for.
    pub other: usize,
    /// The other's planned work time (s) that opens the gate.
    pub until: f64,
}

/// The cell indices of the plan's robot parts, in the plan's order; an error names the first
/// robot the cell does not have.
pub fn robot_indices(cell: &Cell, plan: &Plan) -> Result<Vec<usize>, crate::PlanCheckError> {
    plan.robots
        .iter()
        .map(|rp| {
            cell.robots.iter().position(|r| r.id == rp.robot).ok_or_else(|| {
                crate::PlanCheckError::UnknownRobot {
                    robot: rp.robot.clone(),
                    cell: cell.name.clone(),
                }
            })
        })
        .collect()
}

/// The plan file's gates for the core, by cell index; `robots` from [`robot_indices`].
pub fn gates_of_plan(cell: &Cell, plan: &Plan, robots: &[usize]) -> Vec<Gate> {
    let index = |id: &str| cell.robots.iter().position(|r| r.id == id);
    plan.robots
        .iter()
        .zip(robots)
        .flat_map(|(rp, &r)| {
            rp.gates.iter().filter_map(move |g| {
                Some(Gate { robot: r, at: g.at, other: index(&g.other)?, until: g.until })
            })
        })
        .collect()
}
