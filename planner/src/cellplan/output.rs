//! What leaves the planner: the plan file of a [`CellPlan`] and its summary in the paper's
//! terms.

use std::fmt::Write;

use weldcell_model::Cell;
use weldcell_proto::plan::{Gate, PLAN_FORMAT, Plan, RobotPlan, Task, Waypoint};

use super::CellPlan;
use crate::costs::{CostModel, Node};

/// The plan file for `plan` (proto's schema, tied to the cell by hash).
pub fn plan_file(cell: &Cell, costs: &CostModel, plan: &CellPlan) -> Plan {
    let mut robots = Vec::new();
    for t in &plan.tours {
        let r = t.robot;
        let robot = &cell.robots[r];
        let rc = &costs.robots[r];
        let wp = |q: &[f64; 6]| {
            let p = robot.tcp(q).translation.vector;
            Waypoint { tcp: [p.x, p.y, p.z], q: *q }
        };
        let mut tasks = Vec::new();
        let mut prev = Node::Home;
        for &j in &t.order {
            let e = rc.edge(prev, Node::Joint(j));
            let reach = cell.reach[j][r].as_ref().ok();
            let reversal_before =
                matches!(prev, Node::Joint(i) if cell.joints[i].group != cell.joints[j].group);
            tasks.push(Task {
                joint: cell.joints[j].id.clone(),
                reversal_before,
                path: e.map(|e| e.samples.iter().map(wp).collect()).unwrap_or_default(),
                approach_q: reach.map_or(robot.home, |x| x.approach),
                weld_q: reach.map_or(robot.home, |x| x.weld.q),
            });
            prev = Node::Joint(j);
        }
        let end = rc
            .edge(prev, Node::Home)
            .map(|e| e.samples.iter().map(wp).collect())
            .unwrap_or_default();
        let gates = plan
            .gates
            .iter()
            .filter(|g| g.robot == r)
            .map(|g| Gate { at: g.at, other: cell.robots[g.other].id.clone(), until: g.until })
            .collect();
        robots.push(RobotPlan {
            robot: robot.id.clone(),
            start: robot.home,
            tasks,
            end,
            gates,
            lead_in: 0,
        });
    }
    Plan {
        format: PLAN_FORMAT,
        cell_name: cell.name.clone(),
        cell_hash: cell.hash.clone(),
        robots,
        predicted_cell_time: plan.cell_time,
        time_model: costs.time_model,
        cell_path: None,
        version: 1,
        frozen: Vec::new(),
        left_out: Vec::new(),
    }
}

/// The summary in the paper's terms.
pub fn summary(cell: &Cell, plan: &CellPlan) -> String {
    let mut s = String::new();
    for t in &plan.tours {
        let order: Vec<&str> = t.order.iter().map(|&j| cell.joints[j].id.as_str()).collect();
        let _ = writeln!(
            s,
            "{}: {} joints, welding path {:.3} m, obstacle-avoidance detours {:.3} m, {} gun reversals, time {:.2} s\n  order: {}",
            cell.robots[t.robot].id,
            t.order.len(),
            t.length,
            t.detour,
            t.reversals,
            t.time,
            order.join("–")
        );
    }
    if plan.tours.len() != 2 {
        many_summary(&mut s, cell, plan);
        return s;
    }
    let d = plan.prediction.as_ref().map_or((plan.tours[0].time - plan.tours[1].time).abs(), |p| {
        (p.finish[0] - p.finish[1]).abs()
    });
    let _ = writeln!(
        s,
        "cell time {:.2} s (max of the two, waits included); |T1 − T2| = {:.2} s {} Tc = {} s{}",
        plan.cell_time,
        d,
        if plan.balanced { "<" } else { "≥" },
        cell.process.balance_tolerance,
        if plan.balanced { "" } else { " — not balanced" }
    );
    if let Some(n) = &plan.note {
        let _ = writeln!(s, "note: {n}");
    }
    if let Some((blocked, t)) = plan.coordination {
        let _ = writeln!(
            s,
            "coordination diagram: {:.1} % of states blocked, fastest order {t:.2} s, {} planned waits (gates)",
            100.0 * blocked,
            plan.gates.len()
        );
    }
    if let Some((t, waits)) = plan.estimate {
        let _ = writeln!(
            s,
            "conflict table (judged on demand): {} of {} segment pairs judged, {} of them within the hold margin; the walk's estimate {t:.2} s with {waits} waits; {} candidates simulated",
            plan.conflicts.1, plan.conflicts.2, plan.conflicts.0, plan.simulated
        );
    }
    if let Some(p) = &plan.prediction {
        let _ = writeln!(
            s,
            "predicted under the coordinator's safety core: finish {:.2} s / {:.2} s, waits {} / {} ({:.2} s / {:.2} s lost to holds and slow-downs), violations {}, min robot–robot clearance {:.3} m, min gun–gun {:.3} m{}",
            p.finish[0],
            p.finish[1],
            p.waits[0],
            p.waits[1],
            p.wait_time[0],
            p.wait_time[1],
            p.violations,
            p.min_robot_clearance,
            p.min_gun_clearance,
            if p.deadlock { " — DEADLOCK: the core stopped both robots" } else { "" }
        );
    } else {
        let _ = writeln!(
            s,
            "note: {} — the paper's time model (L / v) ignores the joints' speed limits, so the plan is not simulated under the coordinator's core, and robots will not run it",
            if plan.waits_modelled {
                "waits from the conflict walk only"
            } else {
                "waits not modelled"
            }
        );
    }
    s
}

/// The summary's cell lines for one robot or three and more.
fn many_summary(s: &mut String, cell: &Cell, plan: &CellPlan) {
    let finish: Vec<f64> = match &plan.prediction {
        Some(p) => p.finish.clone(),
        None => plan.tours.iter().map(|t| t.time).collect(),
    };
    let _ = writeln!(
        s,
        "cell time {:.2} s (max of the {} robots, waits included); max − min = {:.2} s {} Tc = {} s{}",
        plan.cell_time,
        plan.tours.len(),
        super::many::spread(&finish),
        if plan.balanced { "<" } else { "≥" },
        cell.process.balance_tolerance,
        if plan.balanced { "" } else { " — not balanced" }
    );
    if let Some(n) = &plan.note {
        let _ = writeln!(s, "note: {n}");
    }
    match &plan.prediction {
        Some(p) => {
            let per: Vec<String> = plan
                .tours
                .iter()
                .enumerate()
                .map(|(k, t)| {
                    format!(
                        "{} finish {:.2} s, {} waits ({:.2} s lost)",
                        cell.robots[t.robot].id, p.finish[k], p.waits[k], p.wait_time[k]
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "predicted under the coordinator's safety core ({} candidates simulated, {} planned waits (gates) from {}{}): {}; violations {}{}",
                plan.simulated,
                plan.gates.len(),
                if plan.tours.len() > 2 {
                    "the zones of every pair, one robot at a time"
                } else {
                    "the pairs' coordination diagrams"
                },
                match weldcell_safety::gates::check_order(&plan.gates, cell.robots.len()) {
                    Ok(()) => String::new(),
                    Err(ring) => format!(
                        ", not in one order — {ring}; the core lets the robot of the ring with most work left go"
                    ),
                },
                per.join("; "),
                p.violations,
                if plan.tours.len() > 1 {
                    format!(
                        ", min robot–robot clearance {:.3} m, min gun–gun {:.3} m",
                        p.min_robot_clearance, p.min_gun_clearance
                    )
                } else {
                    String::new()
                }
            );
        }
        None => {
            let _ = writeln!(
                s,
                "note: waits not modelled — the paper's time model (L / v) ignores the joints' speed limits, so the plan is not simulated under the coordinator's core, and robots will not run it"
            );
        }
    }
}
