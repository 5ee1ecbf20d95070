//! Sequencing a working robot's remaining joints from the node its lead-in reaches to its
//! home, on the cost model's moves, avoiding moves that come too close to a frozen robot; and
//! giving the joints of the robots out of the cell to the working robots, min-max.

use std::collections::HashSet;

use weldcell_model::Cell;

use super::frozen::Obstacles;
use crate::costs::{CostEngine, CostModel, Node};
use crate::tsp::{Algorithm, Matrix, Params, Problem, TourProblem};

/// The time of a move that cannot be used (s): far above any path.
pub(super) const UNUSABLE: f64 = 1e4;

/// Rounds of sequencing, planning the moves it asked for and checking them, at most per joint
/// dropped.
const ROUNDS: usize = 8;

/// The swarm for the final order: small, the lead-in fixes the start and most moves are few.
const PSO: Params = Params { pop: 40, iters: 150, seed: 1, local_search: true };

/// Moves found too close to a frozen robot (robot, from, to), and those checked clear.
#[derive(Default)]
pub(super) struct Checked {
    blocked: HashSet<(usize, Node, Node)>,
    clear: HashSet<(usize, Node, Node)>,
}

/// The cost of robot `r`'s move `a → b` for sequencing: its time if planned and not blocked;
/// its lower bound if not planned yet; [`UNUSABLE`] if it cannot be made or is blocked.
fn arc(model: &CostModel, checked: &Checked, r: usize, a: Node, b: Node) -> f64 {
    if a == b {
        return 0.0;
    }
    if checked.blocked.contains(&(r, a, b)) {
        return UNUSABLE;
    }
    model.robots[r].estimate(a, b, true, UNUSABLE)
}

/// The best path of robot `r` from `start` through `joints` to home it finds, and its time:
/// a closed tour over a virtual node 0 (out of it: from `start`; into it: to home).
pub(super) fn order(
    model: &CostModel,
    checked: &Checked,
    r: usize,
    start: Node,
    joints: &[usize],
    swarm: bool,
) -> (Vec<usize>, f64) {
    if joints.is_empty() {
        return (Vec::new(), arc(model, checked, r, start, Node::Home));
    }
    let from = |k: usize| if k == 0 { start } else { Node::Joint(joints[k - 1]) };
    let to = |k: usize| if k == 0 { Node::Home } else { Node::Joint(joints[k - 1]) };
    let m = Matrix::from_fn(joints.len() + 1, |a, b| {
        if a == b { 0.0 } else { arc(model, checked, r, from(a), to(b)) }
    });
    let problem = TourProblem::new(m);
    let mut tour: Vec<u32> = (0..=joints.len() as u32).collect();
    let mut s = problem.scratch();
    let mut best = problem.improve(&mut s, &mut tour);
    if swarm && joints.len() > 2 {
        let out = Algorithm::GcPso.run(&problem, &PSO);
        if out.fitness < best - 1e-9 {
            best = out.fitness;
            tour = out.tour;
        }
    }
    let at = tour.iter().position(|&k| k == 0).unwrap_or(0);
    tour.rotate_left(at);
    (tour[1..].iter().map(|&k| joints[k as usize - 1]).collect(), best)
}

/// A final order and the joints dropped from it, each with the reason.
pub(super) type Final = (Vec<usize>, Vec<(usize, String)>);

/// Robot `r`'s final order from `start` through `joints` (the lead-in's first joint not among
/// them): sequenced, the moves it uses planned if not known and checked against the frozen
/// robots, again until every move of it is planned, feasible and clear. A joint that cannot be
/// connected is dropped with the reason.
#[allow(clippy::too_many_arguments)]
pub(super) fn finalize(
    cell: &Cell,
    engine: &mut CostEngine<'_>,
    model: &mut CostModel,
    checked: &mut Checked,
    obstacles: &Obstacles,
    r: usize,
    start: Node,
    joints: &[usize],
) -> Result<Final, String> {
    let mut joints = joints.to_vec();
    let mut dropped = Vec::new();
    let mut rounds = 0;
    loop {
        rounds += 1;
        let (ord, _) = order(model, checked, r, start, &joints, true);
        let mut nodes = vec![start];
        nodes.extend(ord.iter().map(|&j| Node::Joint(j)));
        nodes.push(Node::Home);
        let arcs: Vec<(Node, Node)> =
            nodes.windows(2).filter(|w| w[0] != w[1]).map(|w| (w[0], w[1])).collect();
        let unknown: Vec<(usize, Node, Node)> = arcs
            .iter()
            .filter(|&&(a, b)| !model.robots[r].known(a, b))
            .map(|&(a, b)| (r, a, b))
            .collect();
        if !unknown.is_empty() && rounds <= ROUNDS {
            engine.extend(model, &unknown).map_err(|e| e.to_string())?;
            continue;
        }
        // The first move that cannot be used, and why.
        let mut bad: Option<((Node, Node), String)> = None;
        for &(a, b) in &arcs {
            let rc = &model.robots[r];
            let why = match rc.edge(a, b) {
                None => Some(rc.infeasible(a, b).map_or_else(
                    || "no planned move reaches it".to_string(),
                    |x| format!("no collision-free move: {}", x.reason),
                )),
                Some(_) if checked.clear.contains(&(r, a, b)) => None,
                Some(_) if checked.blocked.contains(&(r, a, b)) => {
                    Some("every move to it comes too close to a frozen robot".to_string())
                }
                Some(e) => match obstacles.along(cell, r, &e.samples) {
                    Some(c) => {
                        checked.blocked.insert((r, a, b));
                        Some(format!("a move to it comes {c}"))
                    }
                    None => {
                        checked.clear.insert((r, a, b));
                        None
                    }
                },
            };
            if let Some(w) = why {
                bad = Some(((a, b), w));
                break;
            }
        }
        let Some(((a, b), why)) = bad else { return Ok((ord, dropped)) };
        if checked.blocked.contains(&(r, a, b)) && rounds <= ROUNDS {
            // Another order may go round it.
            continue;
        }
        // Leave out the joint at the move's end (its start when the move is the one home).
        let j = match (a, b) {
            (_, Node::Joint(j)) => j,
            (Node::Joint(j), Node::Home) if joints.contains(&j) => j,
            _ => {
                return Err(format!(
                    "{}: no usable move from {} home ({why})",
                    cell.robots[r].id,
                    name(cell, a)
                ));
            }
        };
        joints.retain(|&x| x != j);
        dropped.push((j, format!("{}: {why}", cell.robots[r].id)));
        rounds = 0;
    }
}

/// A node in words.
pub(super) fn name(cell: &Cell, n: Node) -> String {
    match n {
        Node::Home => "home".into(),
        Node::Joint(j) => format!("joint '{}'", cell.joints[j].id),
    }
}

/// Gives each joint of `orphans` to one of the working robots that may take it (`can(j, r)`),
/// min-max on the robots' estimated finishing times (`base[k]` the lead-in's time of working
/// robot `k`, `own[k]` the joints it keeps): each joint in turn to the robot it delays least,
/// then moves of one joint off the robot that finishes last while that lowers the latest
/// finish. Returns each working robot's joints (its own first).
#[allow(clippy::too_many_arguments)]
pub(super) fn allocate(
    model: &CostModel,
    checked: &Checked,
    working: &[usize],
    starts: &[Node],
    base: &[f64],
    own: &[Vec<usize>],
    orphans: &[(usize, Vec<usize>)],
) -> Vec<Vec<usize>> {
    let n = working.len();
    let mut sets: Vec<Vec<usize>> = own.to_vec();
    let time = |k: usize, set: &[usize]| {
        base[k] + order(model, checked, working[k], starts[k], set, false).1
    };
    let mut t: Vec<f64> = (0..n).map(|k| time(k, &sets[k])).collect();
    for (j, cands) in orphans {
        let best = cands
            .iter()
            .map(|&k| {
                let mut s = sets[k].clone();
                s.push(*j);
                let tk = time(k, &s);
                let mx = (0..n).map(|i| if i == k { tk } else { t[i] }).fold(0.0, f64::max);
                (mx, tk, k)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
        if let Some((_, tk, k)) = best {
            sets[k].push(*j);
            t[k] = tk;
        }
    }
    for _ in 0..4 * orphans.len() {
        let max = t.iter().copied().fold(0.0, f64::max);
        let slow = (0..n).max_by(|&a, &b| t[a].total_cmp(&t[b]).then(b.cmp(&a))).unwrap_or(0);
        let mut best: Option<(f64, usize, usize, f64, f64)> = None;
        for (j, cands) in orphans {
            if !sets[slow].contains(j) {
                continue;
            }
            let rest: Vec<usize> = sets[slow].iter().copied().filter(|x| x != j).collect();
            let t_rest = time(slow, &rest);
            for &k in cands.iter().filter(|&&k| k != slow) {
                let mut more = sets[k].clone();
                more.push(*j);
                let t_more = time(k, &more);
                let mx = (0..n)
                    .map(|i| match i {
                        i if i == slow => t_rest,
                        i if i == k => t_more,
                        _ => t[i],
                    })
                    .fold(0.0, f64::max);
                if mx < max - 1e-6 && best.is_none_or(|b| mx < b.0) {
                    best = Some((mx, *j, k, t_rest, t_more));
                }
            }
        }
        let Some((_, j, k, t_rest, t_more)) = best else { break };
        sets[slow].retain(|&x| x != j);
        sets[k].push(j);
        t[slow] = t_rest;
        t[k] = t_more;
    }
    sets
}

/// Whether robot `r`'s order `ord` from `start` to home can be flown as is: every move of it
/// planned (the unknown ones planned now), feasible and clear of the frozen robots.
#[allow(clippy::too_many_arguments)]
pub(super) fn usable(
    cell: &Cell,
    engine: &mut CostEngine<'_>,
    model: &mut CostModel,
    checked: &mut Checked,
    obstacles: &Obstacles,
    r: usize,
    start: Node,
    ord: &[usize],
) -> bool {
    let mut nodes = vec![start];
    nodes.extend(ord.iter().map(|&j| Node::Joint(j)));
    nodes.push(Node::Home);
    let arcs: Vec<(Node, Node)> =
        nodes.windows(2).filter(|w| w[0] != w[1]).map(|w| (w[0], w[1])).collect();
    let unknown: Vec<(usize, Node, Node)> = arcs
        .iter()
        .filter(|&&(a, b)| !model.robots[r].known(a, b))
        .map(|&(a, b)| (r, a, b))
        .collect();
    if !unknown.is_empty() && engine.extend(model, &unknown).is_err() {
        return false;
    }
    for (a, b) in arcs {
        if checked.clear.contains(&(r, a, b)) {
            continue;
        }
        if checked.blocked.contains(&(r, a, b)) {
            return false;
        }
        let Some(e) = model.robots[r].edge(a, b) else { return false };
        if obstacles.along(cell, r, &e.samples).is_some() {
            checked.blocked.insert((r, a, b));
            return false;
        }
        checked.clear.insert((r, a, b));
    }
    true
}
