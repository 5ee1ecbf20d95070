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

/// A ring among gates: following "waits for" from gate to gate through the robots' own
/// progress order comes back to where it began. Such gates can hold every robot of the ring
/// at once, for good.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("the planned waits form a ring: {}", describe(.gates))]
pub struct GateRing {
    /// The ring's gates, in order: each waits for the next one's robot.
    pub gates: Vec<Gate>,
}

fn describe(gates: &[Gate]) -> String {
    const SHOWN: usize = 4;
    let more = gates.len().saturating_sub(SHOWN);
    let shown: Vec<String> = gates
        .iter()
        .take(SHOWN)
        .map(|g| {
            format!(
                "robot {} holds at {:.2} s for robot {} to reach {:.2} s",
                g.robot, g.at, g.other, g.until
            )
        })
        .collect();
    let tail = if more > 0 { format!(", and {more} more") } else { String::new() };
    format!("{}{tail}", shown.join(", then "))
}

/// Whether gate `g` holds its robot when the robots' planned work done is `progress`: its
/// robot has reached `at` and the other has not yet reached `until`. Every role applies this
/// one rule (the core, the planner's simulation, the enumeration of interleavings).
pub fn holds(g: &Gate, progress: &[f64]) -> bool {
    progress[g.robot] >= g.at && progress[g.other] < g.until - 1e-9
}

/// The order the gates fix, checked: every gate makes two events, "robot `other` reaches
/// `until`" before "robot `robot` goes past `at`", and each robot meets its own events in the
/// order of its progress (reaching a point comes before going past it). When this precedence
/// graph has no cycle, one total order of all events (a topological order) is the order the
/// plan fixes, and no state of progress can hold every unfinished robot: the unfinished robot
/// whose next event is first in that order has every event it waits for behind it. When it
/// has a cycle, the error names one ring.
pub fn check_order(gates: &[Gate], robots: usize) -> Result<(), GateRing> {
    // Events: 2g = "gate g's robot goes past at", 2g + 1 = "gate g's other reaches until".
    let m = 2 * gates.len();
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); m];
    for (g, gate) in gates.iter().enumerate() {
        if gate.robot >= robots || gate.other >= robots {
            continue;
        }
        succ[2 * g + 1].push(2 * g);
    }
    // Each robot's events in the order of its progress: by point, reaching before passing.
    for r in 0..robots {
        let mut own: Vec<(f64, u8, usize)> = Vec::new();
        for (g, gate) in gates.iter().enumerate() {
            if gate.robot == r {
                own.push((gate.at, 1, 2 * g));
            }
            if gate.other == r {
                own.push((gate.until, 0, 2 * g + 1));
            }
        }
        own.sort_by(|a, b| {
            (a.0, a.1).partial_cmp(&(b.0, b.1)).unwrap_or(std::cmp::Ordering::Equal)
        });
        for w in own.windows(2) {
            succ[w[0].2].push(w[1].2);
        }
    }
    // Depth-first search for a back edge; colours 0 new, 1 on the stack, 2 done.
    let mut colour = vec![0u8; m];
    let mut parent = vec![usize::MAX; m];
    for s in 0..m {
        if colour[s] != 0 {
            continue;
        }
        let mut stack = vec![(s, 0usize)];
        colour[s] = 1;
        while let Some(&mut (v, ref mut k)) = stack.last_mut() {
            if let Some(&w) = succ[v].get(*k) {
                *k += 1;
                match colour[w] {
                    0 => {
                        colour[w] = 1;
                        parent[w] = v;
                        stack.push((w, 0));
                    }
                    1 => {
                        // A cycle w → … → v → w: its gates, each once, in order.
                        let mut cycle = vec![v];
                        let mut x = v;
                        while x != w {
                            x = parent[x];
                            cycle.push(x);
                        }
                        cycle.reverse();
                        let mut ring: Vec<Gate> = Vec::new();
                        for e in cycle {
                            let g = gates[e / 2];
                            if e % 2 == 0 && ring.last() != Some(&g) {
                                ring.push(g);
                            }
                        }
                        return Err(GateRing { gates: ring });
                    }
                    _ => {}
                }
            } else {
                colour[v] = 2;
                stack.pop();
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate(robot: usize, at: f64, other: usize, until: f64) -> Gate {
        Gate { robot, at, other, until }
    }

    #[test]
    fn gates_of_one_schedule_are_in_order() {
        // 1 waits at 2 s for 0 to reach 5 s; later 0 waits at 8 s for 1 to reach 6 s.
        let g = [gate(1, 2.0, 0, 5.0), gate(0, 8.0, 1, 6.0)];
        assert_eq!(check_order(&g, 2), Ok(()));
        assert!(check_order(&[], 3).is_ok());
    }

    #[test]
    fn two_robots_waiting_for_each_other_are_a_ring() {
        // 1 holds at 2 s until 0 reaches 5 s; 0 holds at 3 s until 1 reaches 4 s: both stand.
        let g = [gate(1, 2.0, 0, 5.0), gate(0, 3.0, 1, 4.0)];
        let ring = check_order(&g, 2).unwrap_err();
        assert_eq!(ring.gates.len(), 2, "{ring}");
        assert!(ring.to_string().contains("robot 1 holds at 2.00 s"), "{ring}");
    }

    #[test]
    fn a_ring_across_three_pairs_is_found() {
        // Each pair alone is in order; the three together wait in a ring.
        let g = [gate(0, 1.0, 1, 2.0), gate(1, 1.0, 2, 2.0), gate(2, 1.0, 0, 2.0)];
        assert!(check_order(&g[..2], 3).is_ok());
        assert_eq!(check_order(&g, 3).unwrap_err().gates.len(), 3);
    }

    #[test]
    fn holding_is_reaching_at_before_the_other_reaches_until() {
        let g = gate(1, 2.0, 0, 5.0);
        assert!(!holds(&g, &[0.0, 1.9]));
        assert!(holds(&g, &[4.9, 2.0]));
        assert!(!holds(&g, &[5.0, 2.0]));
    }
}
