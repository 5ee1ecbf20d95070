//! Where a robot stands on its part of the plan in force at a given progress, which of its
//! welds are done, and a working robot's way from where it stands onto a node of the cost
//! model along geometry the plan in force already checked.

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::{profiled_duration, profiled_progress};
use weldcell_proto::plan::{RobotPlan, TimeModel};
use weldcell_safety::timeline::{Piece, approach_time, pieces, planned_ramp, step_times};

use crate::costs::Node;

/// Largest joint change between two configurations of a lead-in (rad), below the plan
/// check's 0.25 rad: a longer straight step is cut into equal parts.
pub(super) const LEAD_STEP: f64 = 0.2;

/// How far (rad, any joint) a working robot's reported configuration may be from where its
/// plan puts it at its reported progress.
pub const ON_PATH_TOLERANCE: f64 = 0.05;

/// Which piece of a robot's part a progress falls in (task index into the part's tasks).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Place {
    /// The reversal dwell before task `k`.
    Reversal(usize),
    /// The air move toward task `k`'s approach point.
    Air(usize),
    /// The approach of task `k` (approach point to the joint).
    Approach(usize),
    /// The weld dwell of task `k`.
    Weld(usize),
    /// The retract after task `k`.
    Retract(usize),
    /// The leading piece of the part's first move along a joint's approach line (a replan's
    /// way back out of a joint, [`RobotPlan::lead_in`]).
    LeadIn,
    /// The move home.
    End,
    /// Past the end of the part.
    Finished,
}

/// The piece of `rp` (robot `r`) at `progress`, the time into it, and the piece.
pub(super) fn locate(
    cell: &Cell,
    r: usize,
    rp: &RobotPlan,
    tm: TimeModel,
    progress: f64,
) -> (Place, f64, Option<Piece>) {
    let mut places = Vec::new();
    let lead = rp.first_lead_in();
    // The first move's places: its lead-in (if any), then the rest of it as `then`.
    let first_move = |len: usize, then: Place, places: &mut Vec<Place>| {
        if let Some(lead) = lead {
            places.push(Place::LeadIn);
            if len > lead {
                places.push(then);
            }
        } else {
            places.push(then);
        }
    };
    for (k, t) in rp.tasks.iter().enumerate() {
        if t.reversal_before {
            places.push(Place::Reversal(k));
        }
        if k == 0 {
            first_move(t.path.len(), Place::Air(k), &mut places);
        } else {
            places.push(Place::Air(k));
        }
        places.extend([Place::Approach(k), Place::Weld(k), Place::Retract(k)]);
    }
    if !rp.end.is_empty() {
        if rp.tasks.is_empty() {
            first_move(rp.end.len(), Place::End, &mut places);
        } else {
            places.push(Place::End);
        }
    }
    let ps = pieces(cell, r, rp, tm);
    debug_assert_eq!(ps.len(), places.len(), "one place per piece");
    let mut left = progress.max(0.0);
    for (place, piece) in places.into_iter().zip(ps) {
        let d = piece.duration();
        if left < d {
            return (place, left, Some(piece));
        }
        left -= d;
    }
    (Place::Finished, 0.0, None)
}

/// A working robot's way onto the cost model.
#[derive(Clone, Debug)]
pub struct Lead {
    /// From the robot's configuration (first, exactly) to `node`'s configuration (last,
    /// exactly), no joint step above `LEAD_STEP`.
    pub path: Vec<Joints>,
    /// The node of the cost model it ends at.
    pub node: Node,
    /// A joint not welded yet that stays the robot's first task (the lead-in is the rest of
    /// its air move, or the way back out of its approach).
    pub first: Option<usize>,
    /// Where the robot stands, in words.
    pub place: String,
    /// How many configurations at the start of `path` run along a joint's approach line
    /// (the way back out of a joint: [`RobotPlan::lead_in`] of the new part when ≥ 2).
    pub at_joint: usize,
}

/// The way of robot `r` standing at `q` after `progress` s of work on `rp` onto a node (see the
/// module doc); `Err` says why none exists.
pub(super) fn lead(
    cell: &Cell,
    r: usize,
    rp: &RobotPlan,
    tm: TimeModel,
    q: Joints,
    progress: f64,
) -> Result<Lead, String> {
    let robot = &cell.robots[r];
    let joint = |k: usize| -> Result<usize, String> {
        let id = &rp.tasks[k].joint;
        cell.joints.iter().position(|j| &j.id == id).ok_or(format!("no joint '{id}' in the cell"))
    };
    let same = |a: &Joints, b: &Joints| (0..6).all(|i| (a[i] - b[i]).abs() <= 1e-9);
    // Standing at the node before task k (its start, or the approach point of task k - 1).
    let at_node = |k: usize| -> Result<Option<Lead>, String> {
        let (node, nq) = if k == 0 {
            if !same(&rp.start, &robot.home) {
                // A part that starts off the cost model (a replan's): no node before it.
                return Ok(None);
            }
            (Node::Home, robot.home)
        } else {
            (Node::Joint(joint(k - 1)?), rp.tasks[k - 1].approach_q)
        };
        let place = match node {
            Node::Home => "at its start".to_string(),
            Node::Joint(j) => format!("at the approach point of joint '{}'", cell.joints[j].id),
        };
        Ok(Some(Lead { path: straight(q, nq), node, first: None, place, at_joint: 0 }))
    };
    let (place, t, piece) = locate(cell, r, rp, tm, progress);
    let rest = |qs: &[Joints]| -> Vec<Joints> {
        let mut out = vec![q];
        out.extend(qs.iter().copied().skip_while(|x| same(x, &q)));
        subdivide(&out)
    };
    // On the way back out of a joint (its lead-in), the samples `ahead` of it still to go:
    // the rest of the lead-in (at the joint), then the rest of the part's first move.
    let leaving = |ahead: Vec<Joints>| -> Result<Lead, String> {
        let all: Vec<Joints> = match rp.tasks.first() {
            Some(t) => t.path.iter().map(|w| w.q).collect(),
            None => rp.end.iter().map(|w| w.q).collect(),
        };
        let lead_n = rp.lead_in as usize;
        let ahead = if ahead.is_empty() { all[lead_n - 1..lead_n].to_vec() } else { ahead };
        let mut line = rest(&ahead);
        let at_joint = line.len();
        line.extend(all[lead_n..].iter().copied());
        let (node, first, place) = match rp.tasks.first() {
            Some(_) => {
                let j = joint(0)?;
                (
                    Node::Joint(j),
                    Some(j),
                    format!("leaving a joint before joint '{}'", cell.joints[j].id),
                )
            }
            None => (Node::Home, None, "leaving a joint before its move home".to_string()),
        };
        Ok(Lead { path: line, node, first, place, at_joint })
    };
    match place {
        // The reversal dwell before a lead-in: standing at its start, on the approach line.
        Place::Reversal(0) if rp.first_lead_in().is_some() => {
            let lead_n = rp.lead_in as usize;
            leaving(rp.tasks[0].path[1..lead_n].iter().map(|w| w.q).collect())
        }
        Place::Reversal(k) => {
            if let Some(l) = at_node(k)? {
                return Ok(l);
            }
            let j = joint(k)?;
            let path = rest(&rp.tasks[k].path.iter().map(|w| w.q).collect::<Vec<_>>());
            Ok(Lead {
                path,
                node: Node::Joint(j),
                first: Some(j),
                place: format!("before its air move to joint '{}'", cell.joints[j].id),
                at_joint: 0,
            })
        }
        Place::Air(k) => {
            if t <= 1e-9
                && let Some(l) = at_node(k)?
            {
                return Ok(l);
            }
            let j = joint(k)?;
            let ahead = ahead_on(&piece, t).unwrap_or_else(|| vec![rp.tasks[k].approach_q]);
            Ok(Lead {
                path: rest(&ahead),
                node: Node::Joint(j),
                first: Some(j),
                place: format!("in its air move to joint '{}'", cell.joints[j].id),
                at_joint: 0,
            })
        }
        Place::Approach(k) => {
            let j = joint(k)?;
            let path = straight(q, rp.tasks[k].approach_q);
            Ok(Lead {
                at_joint: path.len(),
                path,
                node: Node::Joint(j),
                first: Some(j),
                place: format!("in its approach to joint '{}'", cell.joints[j].id),
            })
        }
        Place::Weld(k) | Place::Retract(k) => {
            let j = joint(k)?;
            let path = straight(q, rp.tasks[k].approach_q);
            Ok(Lead {
                at_joint: path.len(),
                path,
                node: Node::Joint(j),
                first: None,
                place: format!("at or leaving joint '{}' (welded)", cell.joints[j].id),
            })
        }
        Place::LeadIn => leaving(ahead_on(&piece, t).unwrap_or_default()),
        Place::End => {
            if t <= 1e-9
                && let Some(l) = at_node(rp.tasks.len())?
            {
                return Ok(l);
            }
            let ahead = ahead_on(&piece, t).unwrap_or_else(|| rp.end.iter().map(|w| w.q).collect());
            if !ahead.last().is_some_and(|l| same(l, &robot.home)) {
                return Err("its move home does not end at its home configuration".into());
            }
            Ok(Lead {
                path: rest(&ahead),
                node: Node::Home,
                first: None,
                place: "on its move home".into(),
                at_joint: 0,
            })
        }
        Place::Finished => {
            let last = rp.end.last().map(|w| w.q).unwrap_or(rp.start);
            if !same(&last, &robot.home) {
                return Err("its part ends off its home configuration".into());
            }
            Ok(Lead {
                path: straight(q, robot.home),
                node: Node::Home,
                first: None,
                place: "home, its part done".into(),
                at_joint: 0,
            })
        }
    }
}

/// The samples of path piece `piece` still ahead `t` s into it (the next sample on), or
/// `None` if it is no path of two samples or more.
fn ahead_on(piece: &Option<Piece>, t: f64) -> Option<Vec<Joints>> {
    match piece {
        Some(Piece::Path { q: qs, s, ramp, .. }) if qs.len() >= 2 => {
            let d = profiled_progress(t, *s.last().unwrap_or(&0.0), *ramp);
            let i = s.partition_point(|x| *x < d).clamp(1, qs.len() - 1);
            Some(qs[i..].to_vec())
        }
        _ => None,
    }
}

/// `[a, b]`, or `[a]` when they are the same, cut into steps of at most [`LEAD_STEP`].
fn straight(a: Joints, b: Joints) -> Vec<Joints> {
    if a == b { vec![a] } else { subdivide(&[a, b]) }
}

/// `path` with every straight step above [`LEAD_STEP`] cut into equal parts.
pub(super) fn subdivide(path: &[Joints]) -> Vec<Joints> {
    let mut out: Vec<Joints> = Vec::with_capacity(path.len());
    for (i, &b) in path.iter().enumerate() {
        if i > 0 {
            let a = path[i - 1];
            let big = (0..6).map(|k| (b[k] - a[k]).abs()).fold(0.0, f64::max);
            let n = (big / LEAD_STEP).ceil().max(1.0) as usize;
            for s in 1..n {
                let f = s as f64 / n as f64;
                out.push(std::array::from_fn(|k| a[k] + (b[k] - a[k]) * f));
            }
        }
        out.push(b);
    }
    out
}

/// Planned work time of a lead-in (s): its path from rest to rest, and the approach, weld and
/// retract of its first joint if it keeps one.
pub(super) fn lead_time(cell: &Cell, r: usize, l: &Lead, tm: TimeModel) -> f64 {
    let ramp = planned_ramp(cell, tm);
    let travel: f64 = step_times(cell, r, &l.path, tm).iter().sum();
    let mut t = if l.path.len() > 1 { profiled_duration(travel, ramp) } else { 0.0 };
    if let Some(j) = l.first
        && let Ok(x) = &cell.reach[j][r]
    {
        t += cell.process.weld_time
            + 2.0 * profiled_duration(approach_time(cell, r, &x.approach, &x.weld.q, tm), ramp);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lead_in_keeps_its_ends_exact_and_its_steps_small() {
        let a = [0.1, -0.2, 0.3, 0.0, 1.0, -3.0];
        let b = [0.9, -0.2, 0.31, 0.05, 1.0, 0.0];
        let p = subdivide(&[a, b, b]);
        assert_eq!(p.first(), Some(&a));
        assert_eq!(p.last(), Some(&b));
        assert!(p.len() >= 16, "3 rad on joint 6 in steps of at most {LEAD_STEP}");
        for w in p.windows(2) {
            let big = (0..6).map(|k| (w[1][k] - w[0][k]).abs()).fold(0.0, f64::max);
            assert!(big <= LEAD_STEP + 1e-12, "{big}");
        }
        assert_eq!(straight(a, a), vec![a]);
    }
}
