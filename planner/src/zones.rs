//! Planned waits for three robots and more: every conflict of every pair a reservation zone,
//! passed in one order the plan fixes, so that no interleaving of the robots' progress can
//! hold them all.
//!
//! With two robots, the gates of the pair's fastest schedule ([`crate::coordination`]) are
//! enough: a robot that leaves the schedule's timing meets the other under the reactive
//! rules, and of two robots one can always be let go. With three and more, robots that meet
//! off the schedule can stand in each other's paths in a ring (robot A waits for B, B cannot
//! pass C, C waits for A), and gates of pairs taken one by one can wait on each other across
//! the pairs. So here:
//!
//! - **Zones.** In each pair's coordination diagram ([`Diagram`]), every connected set of
//!   states that are not free (under the hold margin, or blocked) is a conflict; conflicts
//!   whose bounding boxes overlap are one zone, its box `[a_in, a_out] × [b_in, b_out]` in
//!   the two robots' planned work.
//! - **One robot at a time.** A zone is passed by one robot first: the other holds before
//!   its box, `ahead` (a lease, the latency and the stopping time, plus one sample) short of
//!   it — where it stands still once held — until the first robot's progress is past the box.
//!   Every state any interleaving can then reach is outside every box, so the robots never
//!   meet under the margin where the plan did not say who goes first.
//! - **Who goes first** is the side a fastest path of the pair that keeps out of every box
//!   passes the box on (outside the boxes every state is free, so the path's time is its
//!   number of steps, and its sides are one order for the pair); where no path keeps out, the
//!   side of the pair's fastest schedule. Should the zones of all pairs then wait on each
//!   other in a ring ([`check_order`]: the gates' precedence graph has a cycle), a zone of the
//!   ring is turned round (each zone once), and after that one priority decides every zone
//!   (robots with more work first, then other orders) where the other robot may go first.
//!   Only gates in one order leave here: in every state of progress the unfinished robot whose
//!   next event comes first in that order may move (the proof is in [`check_order`], the
//!   enumeration in the tests).
//! - A hold never cuts a weld: a gate inside a weld's dwell (or within `ahead` before it) is
//!   moved to before the dwell — earlier, which only holds the robot farther from the zone.

use weldcell_model::Cell;
use weldcell_proto::Plan;
use weldcell_safety::gates::{GateRing, check_order};
use weldcell_safety::{Config, Gate, Timeline};

use crate::coordination::{Diagram, STEP, Zone};

/// Why a plan of three robots and more gets no planned waits.
#[derive(Debug, thiserror::Error)]
pub enum ZoneError {
    /// A robot of the plan is not in the cell.
    #[error("the plan's robot '{0}' is not in the cell")]
    UnknownRobot(String),
    /// Two robots' paths cross where neither can wait for the other.
    #[error("robots '{a}' and '{b}' have no order through their conflicts: {why}")]
    NoOrder {
        /// One robot.
        a: String,
        /// The other.
        b: String,
        /// Why.
        why: String,
    },
    /// The zones wait on each other in a ring in every order tried.
    #[error(transparent)]
    Ring(#[from] GateRing),
}

/// One zone of a pair: the box in sample indices, inclusive.
#[derive(Clone, Debug)]
struct Box2 {
    /// Cell indices of the pair's robots.
    robots: [usize; 2],
    lo: [usize; 2],
    hi: [usize; 2],
    /// Which robot passes first (0 or 1).
    first: usize,
    /// Whether each robot may go first (the other can hold outside the box).
    may_first: [bool; 2],
}

/// A connected set of exclusive states: its box (lowest and highest sample per robot) and a
/// state of it.
type Found = ([usize; 2], [usize; 2], (usize, usize));

/// The zones of the pair `robots` following `lines`, each with the side a path of the pair
/// passes it on.
fn pair_zones(cell: &Cell, robots: [usize; 2], lines: [&Timeline; 2]) -> Result<Vec<Box2>, String> {
    let d = Diagram::new(cell, robots, lines);
    let [n0, n1] = d.n;
    // States only one robot may be in: under the hold margin (where the core would hold one
    // of them) or blocked. Outside every such box the core's reactive rules never hold a
    // robot, so the gates alone decide, and they are in one order.
    let exclusive = |i: usize, j: usize| d.zone(i, j) != Zone::Free;
    // Connected sets of states that are not free (8-neighbours), as boxes.
    let mut label = vec![false; n0 * n1];
    let mut boxes: Vec<Found> = Vec::new();
    for i in 0..n0 {
        for j in 0..n1 {
            if label[i * n1 + j] || !exclusive(i, j) {
                continue;
            }
            let (mut lo, mut hi) = ([i, j], [i, j]);
            let mut stack = vec![(i, j)];
            label[i * n1 + j] = true;
            while let Some((a, b)) = stack.pop() {
                lo = [lo[0].min(a), lo[1].min(b)];
                hi = [hi[0].max(a), hi[1].max(b)];
                for (da, db) in
                    [(-1i64, -1i64), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
                {
                    let (x, y) = (a as i64 + da, b as i64 + db);
                    if x < 0 || y < 0 || x >= n0 as i64 || y >= n1 as i64 {
                        continue;
                    }
                    let (x, y) = (x as usize, y as usize);
                    if !label[x * n1 + y] && exclusive(x, y) {
                        label[x * n1 + y] = true;
                        stack.push((x, y));
                    }
                }
            }
            boxes.push((lo, hi, (i, j)));
        }
    }
    if boxes.is_empty() {
        return Ok(Vec::new());
    }
    // Boxes that overlap are one zone (a robot cannot be between them).
    let mut merged = true;
    while merged {
        merged = false;
        'outer: for x in 0..boxes.len() {
            for y in x + 1..boxes.len() {
                let (a, b) = (&boxes[x], &boxes[y]);
                let overlap = (0..2).all(|k| a.0[k] <= b.1[k] + 1 && b.0[k] <= a.1[k] + 1);
                if overlap {
                    let b = boxes.remove(y);
                    let a = &mut boxes[x];
                    a.0 = [a.0[0].min(b.0[0]), a.0[1].min(b.0[1])];
                    a.1 = [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])];
                    merged = true;
                    break 'outer;
                }
            }
        }
    }
    // The sides: a fastest monotone path that keeps out of every box (outside the boxes every
    // state is free, so a path's time is its number of steps) passes each box wholly on one
    // side, so its sides are one order for the pair. Where no path keeps out of the boxes
    // (a box holds where both start or end), the fastest schedule's side at a state of it.
    let (sides, kept_out) = match box_free_path([n0, n1], &boxes) {
        Some(path) => (path, true),
        None => (
            d.schedule()
                .ok_or_else(|| {
                    if d.blocked(0, 0) {
                        "they are too close where both start".to_string()
                    } else if d.blocked(n0 - 1, n1 - 1) {
                        "they are too close where both end".to_string()
                    } else {
                        "each blocks the other's path (no order of the two passes)".to_string()
                    }
                })?
                .path,
            false,
        ),
    };
    // Robot 0 first when, as the path brings robot 1 to the box's first sample, robot 0 is
    // past the box (a path through the box: past the state the box was found from).
    let first_at = |lo: [usize; 2], hi: [usize; 2], (i, j): (usize, usize)| -> usize {
        let (col, past) = if kept_out { (lo[1], hi[0]) } else { (j, i) };
        let at = sides.iter().find(|&&(_, b)| b >= col).map_or(n0, |&(a, _)| a);
        usize::from(at <= past)
    };
    let n = [n0, n1];
    Ok(boxes
        .into_iter()
        .map(|(lo, hi, seed)| {
            // Robot k may go first when the other, held before the box, stands where k's
            // whole pass is clear of it (and k, done inside the box, would not stand in
            // the other's way for good).
            let may_first = std::array::from_fn(|k| {
                let o = 1 - k;
                let state = |mine: usize, theirs: usize| {
                    if k == 0 { (mine, theirs) } else { (theirs, mine) }
                };
                // The other holds before the box (at its start, where it begins there:
                // held from its first pose) ...
                let holds_outside = lo[o] > 0
                    || (lo[k]..=hi[k]).all(|m| {
                        let (a, b) = state(m, 0);
                        !d.blocked(a, b)
                    });
                // ... and passes once k is past the box (k, done inside it, stands at its
                // end for good).
                let passes_after = hi[k] + 1 < n[k]
                    || (lo[o]..=hi[o]).all(|m| {
                        let (a, b) = state(n[k] - 1, m);
                        !d.blocked(a, b)
                    });
                holds_outside && passes_after
            });
            let mut first = first_at(lo, hi, seed);
            if !may_first[first] && may_first[1 - first] {
                first = 1 - first;
            }
            Box2 { robots, lo, hi, first, may_first }
        })
        .collect())
}

/// A fastest monotone path from `(0, 0)` to the end of an `n[0] × n[1]` grid through no
/// state of `boxes` (each step one sample of one robot or both), or `None`.
fn box_free_path(n: [usize; 2], boxes: &[Found]) -> Option<Vec<(usize, usize)>> {
    let [n0, n1] = n;
    let mut inside = vec![false; n0 * n1];
    for (lo, hi, _) in boxes {
        for i in lo[0]..=hi[0] {
            inside[i * n1 + lo[1]..=i * n1 + hi[1]].fill(true);
        }
    }
    if inside[0] || inside[n0 * n1 - 1] {
        return None;
    }
    // Steps to the end from every state, backwards.
    let mut togo = vec![u32::MAX; n0 * n1];
    togo[n0 * n1 - 1] = 0;
    for i in (0..n0).rev() {
        for j in (0..n1).rev() {
            let k = i * n1 + j;
            if inside[k] || k == n0 * n1 - 1 {
                continue;
            }
            let mut best = u32::MAX;
            for (a, b) in [(i + 1, j + 1), (i + 1, j), (i, j + 1)] {
                if a < n0 && b < n1 && togo[a * n1 + b] != u32::MAX {
                    best = best.min(togo[a * n1 + b] + 1);
                }
            }
            togo[k] = best;
        }
    }
    if togo[0] == u32::MAX {
        return None;
    }
    // Forwards: both robots where that stays fastest, else the robot with more left.
    let mut path = vec![(0, 0)];
    let (mut i, mut j) = (0usize, 0usize);
    while (i, j) != (n0 - 1, n1 - 1) {
        let here = togo[i * n1 + j];
        let single =
            if n0 - i >= n1 - j { [(i + 1, j), (i, j + 1)] } else { [(i, j + 1), (i + 1, j)] };
        (i, j) = [(i + 1, j + 1), single[0], single[1]].into_iter().find(|&(a, b)| {
            a < n0 && b < n1 && togo[a * n1 + b] != u32::MAX && togo[a * n1 + b] + 1 == here
        })?;
        path.push((i, j));
    }
    Some(path)
}

/// The gates of the zones, each as its `first` says.
fn gates_of(zones: &[Box2], lines: &[(usize, Timeline)], ahead: f64) -> Vec<Gate> {
    let line = |r: usize| &lines.iter().find(|(x, _)| *x == r).expect("a timeline per robot").1;
    let mut gates: Vec<Gate> = zones
        .iter()
        .map(|z| {
            let (k, o) = (z.first, 1 - z.first);
            let (robot, other) = (z.robots[o], z.robots[k]);
            let mut at = (z.lo[o] as f64 * STEP - ahead).max(0.0);
            // Latest first: a gate moved before one dwell may then meet an earlier one.
            for (start, end) in line(robot).weld_dwells().into_iter().rev() {
                if at < end && at + ahead > start {
                    at = at.min((start - ahead).max(0.0));
                }
            }
            let until = ((z.hi[k] + 1) as f64 * STEP).min(line(other).total());
            Gate { robot, at, other, until }
        })
        .collect();
    gates.sort_by(|a, b| {
        (a.robot, a.at, a.other, a.until)
            .partial_cmp(&(b.robot, b.at, b.other, b.until))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    gates.dedup_by(|later, kept| {
        let same = later.robot == kept.robot && later.other == kept.other && later.at == kept.at;
        if same {
            kept.until = kept.until.max(later.until);
        }
        same
    });
    gates
}

/// The planned waits of plan file `file` (any number of robots; meant for three and more):
/// every pair's zones, in one order. Gates use cell indices, as the core's.
pub fn zone_gates(cell: &Cell, file: &Plan) -> Result<Vec<Gate>, ZoneError> {
    let cfg = Config::for_cell(cell);
    let ahead = cfg.latency.max(cfg.lease) + cfg.stop_time + STEP;
    let mut lines: Vec<(usize, Timeline)> = Vec::new();
    for rp in &file.robots {
        let r = cell
            .robots
            .iter()
            .position(|x| x.id == rp.robot)
            .ok_or_else(|| ZoneError::UnknownRobot(rp.robot.clone()))?;
        lines.push((r, Timeline::new(cell, r, rp, file.time_model)));
    }
    let mut zones = Vec::new();
    for a in 0..lines.len() {
        for b in a + 1..lines.len() {
            let robots = [lines[a].0, lines[b].0];
            let z = pair_zones(cell, robots, [&lines[a].1, &lines[b].1]).map_err(|why| {
                ZoneError::NoOrder {
                    a: cell.robots[robots[0]].id.clone(),
                    b: cell.robots[robots[1]].id.clone(),
                    why,
                }
            })?;
            zones.extend(z);
        }
    }
    let n = cell.robots.len();
    // The schedules' sides; a zone of each ring found turned round (once), while that helps.
    let mut turned = vec![false; zones.len()];
    let mut ring = None;
    for _ in 0..=zones.len() {
        let gates = gates_of(&zones, &lines, ahead);
        let e = match check_order(&gates, n) {
            Ok(()) => return Ok(gates),
            Err(e) => e,
        };
        let flip = e.gates.iter().find_map(|g| {
            (0..zones.len()).find(|&zi| {
                let z = &zones[zi];
                !turned[zi]
                    && z.robots[1 - z.first] == g.robot
                    && z.robots[z.first] == g.other
                    && z.may_first[1 - z.first]
            })
        });
        ring = Some(e);
        let Some(zi) = flip else { break };
        turned[zi] = true;
        zones[zi].first = 1 - zones[zi].first;
    }
    // Then one priority for every zone (where the other robot may not go first): robots with
    // more work first, then other orders; any single priority is one order wherever it fits.
    let mut by_work: Vec<usize> = (0..lines.len()).collect();
    by_work.sort_by(|&a, &b| lines[b].1.total().total_cmp(&lines[a].1.total()));
    for priority in priorities(&by_work) {
        let rank = |r: usize| {
            let k = lines.iter().position(|(x, _)| *x == r).unwrap_or(usize::MAX);
            priority.iter().position(|&p| p == k).unwrap_or(usize::MAX)
        };
        for z in &mut zones {
            let earlier = usize::from(rank(z.robots[1]) < rank(z.robots[0]));
            z.first = if z.may_first[earlier] || !z.may_first[1 - earlier] {
                earlier
            } else {
                1 - earlier
            };
        }
        let gates = gates_of(&zones, &lines, ahead);
        if check_order(&gates, n).is_ok() {
            return Ok(gates);
        }
    }
    Err(ring.expect("a ring was found").into())
}

/// Orders of the robots to try as priorities, `first` first: every permutation of up to five
/// robots, else `first`'s rotations and their reverses.
fn priorities(first: &[usize]) -> Vec<Vec<usize>> {
    let n = first.len();
    let mut out = vec![first.to_vec()];
    if n <= 5 {
        // Heap's algorithm.
        let mut a = first.to_vec();
        let mut c = vec![0usize; n];
        let mut i = 0;
        while i < n {
            if c[i] < i {
                if i % 2 == 0 {
                    a.swap(0, i)
                } else {
                    a.swap(c[i], i)
                }
                out.push(a.clone());
                c[i] += 1;
                i = 0;
            } else {
                c[i] = 0;
                i += 1;
            }
        }
    } else {
        for k in 0..n {
            let mut r: Vec<usize> = first[k..].iter().chain(&first[..k]).copied().collect();
            out.push(r.clone());
            r.reverse();
            out.push(r);
        }
    }
    out
}
