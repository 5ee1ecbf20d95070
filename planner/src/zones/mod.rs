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
//! - **Fine zones first.** Each pair's coordination diagram ([`Diagram`]) is cut into tiles
//!   of `TILE` × `TILE` samples (1 s × 1 s of work); the states of a tile that are not
//!   free (under the hold margin, or blocked) are its zone, their bounding box in the two
//!   robots' planned work. A state where a robot stands at home and that is not blocked is
//!   left to the core (the robot at home stands; the other passes under speed and separation
//!   monitoring), as a robot held from its first pose is below.
//! - **Sides from one timed schedule** (`schedule.rs`): the robots in a priority order, each
//!   the fastest progress over time that keeps its state with every robot before it out of
//!   every tile, each tile reaching down to where a held robot stands. A tile is passed first
//!   by the robot the schedule brings to it first; the other holds before it. The gates' two
//!   events then come in the schedule's time order, so they are in one order by
//!   construction. The priorities tried: robots with more work first and the other orders
//!   (every order up to five robots, rotations and reversals beyond), each changed to let a
//!   robot whose home meets another's path leave first and come home after it; the schedule
//!   that ends first wins. A robot stands before a tile only as long as the other is in it,
//!   so robots follow each other closely through shared space.
//! - **Whole conflicts otherwise.** Where no priority gives a schedule (a robot planned late
//!   finds a robot planned earlier standing at home in its path for good), every connected
//!   set of states that are not free is a conflict, and conflicts whose bounding boxes
//!   overlap are one zone, its box `[a_in, a_out] × [b_in, b_out]`.
//! - **One robot at a time.** A zone is passed by one robot first: the other holds before
//!   its box, `ahead` (a lease, the latency and the stopping time, plus one sample) short of
//!   it — where it stands still once held — until the first robot's progress is past the box.
//!   Every state any interleaving can then reach is outside every box, so the robots never
//!   meet under the margin where the plan did not say who goes first.
//! - **Who goes first** through a whole conflict is the side a fastest path of the pair that
//!   keeps out of every box passes the box on (outside the boxes every state is free, so the
//!   path's time is its number of steps, and its sides are one order for the pair); where no
//!   path keeps out, the side of the pair's fastest schedule. Should the zones of all pairs
//!   then wait on each other in a ring ([`check_order`]: the gates' precedence graph has a
//!   cycle), a zone of the ring is turned round (each zone once), and after that one priority
//!   decides every zone (robots with more work first, then other orders) where the other
//!   robot may go first.
//! - Only gates in one order leave here, either way: in every state of progress the
//!   unfinished robot whose next event comes first in that order may move (the proof is in
//!   [`check_order`], the enumeration in the tests).
//! - A hold never cuts a weld: a gate inside a weld's dwell (or within `ahead` before it) is
//!   moved to before the dwell — earlier, which only holds the robot farther from the zone.

use weldcell_model::Cell;
use weldcell_proto::Plan;
use weldcell_safety::gates::{GateRing, check_order};
use weldcell_safety::{Config, Gate, Timeline};

use crate::coordination::{Diagram, STEP, Zone};

mod schedule;

/// The side of a tile of a pair's coordination diagram, in samples of each robot's work.
const TILE: usize = 50;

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

/// The exclusive states of each tile of [`TILE`] × [`TILE`] samples of `d`, as a box bounding
/// them. A state where a robot stands at home (its first or last sample) and that is not
/// blocked is left out: the robot at home stands, and the other passes it under the core's
/// speed and separation monitoring.
fn tiles(d: &Diagram) -> Vec<Found> {
    let [n0, n1] = d.n;
    let t1 = n1.div_ceil(TILE);
    let mut found: Vec<Option<Found>> = vec![None; n0.div_ceil(TILE) * t1];
    for i in 0..n0 {
        for j in 0..n1 {
            let home = i == 0 || i + 1 == n0 || j == 0 || j + 1 == n1;
            if d.zone(i, j) == Zone::Free || (home && !d.blocked(i, j)) {
                continue;
            }
            match &mut found[(i / TILE) * t1 + j / TILE] {
                Some((lo, hi, _)) => {
                    *lo = [lo[0].min(i), lo[1].min(j)];
                    *hi = [hi[0].max(i), hi[1].max(j)];
                }
                f => *f = Some(([i, j], [i, j], (i, j))),
            }
        }
    }
    found.into_iter().flatten().collect()
}

/// The zones of the pair `robots` following `lines`, each with the side a path of the pair
/// passes it on.
fn pair_zones(d: &Diagram, robots: [usize; 2]) -> Result<Vec<Box2>, String> {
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

/// Where a robot following `line` holds for a box that starts at its sample `lo`: `ahead`
/// before it, and before a weld's dwell that the hold would fall in (or within `ahead`
/// before).
fn hold_at(line: &Timeline, lo: usize, ahead: f64) -> f64 {
    let mut at = (lo as f64 * STEP - ahead).max(0.0);
    // Latest first: a gate moved before one dwell may then meet an earlier one.
    for (start, end) in line.weld_dwells().into_iter().rev() {
        if at < end && at + ahead > start {
            at = at.min((start - ahead).max(0.0));
        }
    }
    at
}

/// The gates of the zones, each as its `first` says.
fn gates_of(zones: &[Box2], lines: &[(usize, Timeline)], ahead: f64) -> Vec<Gate> {
    let line = |r: usize| &lines.iter().find(|(x, _)| *x == r).expect("a timeline per robot").1;
    let mut gates: Vec<Gate> = zones
        .iter()
        .map(|z| {
            let (k, o) = (z.first, 1 - z.first);
            let (robot, other) = (z.robots[o], z.robots[k]);
            let at = hold_at(line(robot), z.lo[o], ahead);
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
    let n = cell.robots.len();
    let mut zones = Vec::new();
    let mut fine = Vec::new();
    let mut no_order = None;
    for a in 0..lines.len() {
        for b in a + 1..lines.len() {
            let robots = [lines[a].0, lines[b].0];
            let d = Diagram::new(cell, robots, [&lines[a].1, &lines[b].1]);
            fine.push(([a, b], tiles(&d)));
            match pair_zones(&d, robots) {
                Ok(z) => zones.extend(z),
                Err(why) => {
                    no_order.get_or_insert(ZoneError::NoOrder {
                        a: cell.robots[robots[0]].id.clone(),
                        b: cell.robots[robots[1]].id.clone(),
                        why,
                    });
                }
            }
        }
    }
    // Fine zones with sides from one timed schedule of every robot, where one exists.
    if let Some(g) = scheduled_gates(&fine, &lines, ahead, n) {
        return Ok(g);
    }
    if let Some(e) = no_order {
        return Err(e);
    }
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

/// Gates for the tiles `fine` (per pair of `lines` indices) with sides from one timed schedule
/// of every robot ([`schedule`]), the robots planned in each of a few priority orders; the
/// gates of the schedule that ends first, or `None` when no order gives one.
fn scheduled_gates(
    fine: &[([usize; 2], Vec<Found>)],
    lines: &[(usize, Timeline)],
    ahead: f64,
    n: usize,
) -> Option<Vec<Gate>> {
    let m = lines.len();
    let samples: Vec<usize> =
        lines.iter().map(|(_, l)| (l.total() / STEP).ceil() as usize + 1).collect();
    // Each tile reaching down, for each robot, to just past where it would stand held
    // before it (a robot held from its first sample stands there).
    let held = |k: usize, lo: usize| {
        (((hold_at(&lines[k].1, lo, ahead) / STEP).floor() as usize) + 1).min(lo)
    };
    // Per pair and tile, once for every priority below: each robot's reach down.
    let down: Vec<Vec<[usize; 2]>> = fine
        .iter()
        .map(|([a, b], tiles)| {
            tiles.iter().map(|(lo, _, _)| [held(*a, lo[0]), held(*b, lo[1])]).collect()
        })
        .collect();
    let mut by_work: Vec<usize> = (0..m).collect();
    by_work.sort_by(|&a, &b| lines[b].1.total().total_cmp(&lines[a].1.total()).then(a.cmp(&b)));
    // A robot whose home meets another's path too closely must leave its start before the
    // other comes (planned first), and must not come home before the other has passed (planned
    // after): each priority tried is made to keep these where they do not form a ring.
    let mut before = vec![vec![false; m]; m];
    for ([a, b], tiles) in fine {
        for (lo, hi, _) in tiles {
            for (k, o, x) in [(*a, *b, 0), (*b, *a, 1)] {
                if lo[x] == 0 {
                    before[k][o] = true;
                }
                if hi[x] + 1 == samples[k] {
                    before[o][k] = true;
                }
            }
        }
    }
    let mut orders: Vec<Vec<usize>> = Vec::new();
    for p in priorities(&by_work) {
        let o = keeping(&p, &before);
        if !orders.contains(&o) {
            orders.push(o);
        }
    }
    let mut best: Option<(usize, Vec<Gate>)> = None;
    'order: for order in &orders {
        let mut sched: Vec<Option<Vec<usize>>> = vec![None; m];
        for &k in order {
            let planned: Vec<usize> = (0..m).filter(|&h| sched[h].is_some()).collect();
            let schedules: Vec<Vec<usize>> =
                planned.iter().map(|&h| sched[h].clone().unwrap_or_default()).collect();
            let mut obstacles = Vec::new();
            for (([a, b], tiles), down) in fine.iter().zip(&down) {
                let (h, mine, theirs) = match (*a == k, *b == k) {
                    (true, _) => (*b, 0, 1),
                    (_, true) => (*a, 1, 0),
                    _ => continue,
                };
                let Some(other) = planned.iter().position(|&x| x == h) else { continue };
                for ((_, hi, _), d) in tiles.iter().zip(down) {
                    obstacles.push(schedule::Obstacle {
                        other,
                        mine: [d[mine], hi[mine]],
                        theirs: [d[theirs], hi[theirs]],
                    });
                }
            }
            match schedule::fastest(samples[k], &obstacles, &schedules) {
                Some(s) => sched[k] = Some(s),
                None => continue 'order,
            }
        }
        let sched: Vec<Vec<usize>> = sched.into_iter().map(Option::unwrap_or_default).collect();
        let end = sched.iter().map(Vec::len).max().unwrap_or(0);
        if best.as_ref().is_some_and(|(e, _)| *e <= end) {
            continue;
        }
        // First through a tile: the robot the schedule brings to it first.
        let mut zones = Vec::new();
        for (([a, b], tiles), down) in fine.iter().zip(&down) {
            for ((lo, hi, _), d) in tiles.iter().zip(down) {
                let reach_a = sched[*a].iter().position(|&p| p >= d[0]).unwrap_or(usize::MAX);
                let b_past = reach_a != usize::MAX && schedule::at(&sched[*b], reach_a) > hi[1];
                zones.push(Box2 {
                    robots: [lines[*a].0, lines[*b].0],
                    lo: *lo,
                    hi: *hi,
                    first: usize::from(b_past),
                    may_first: [true, true],
                });
            }
        }
        let gates = gates_of(&zones, lines, ahead);
        if check_order(&gates, n).is_ok() {
            best = Some((end, gates));
        }
    }
    best.map(|(_, g)| g)
}

/// `order` changed as little as it takes to put every robot after those `before` says come
/// first: repeatedly the earliest robot of `order` whose predecessors are all placed (where
/// none is, a ring: the earliest robot left).
fn keeping(order: &[usize], before: &[Vec<bool>]) -> Vec<usize> {
    let mut out = Vec::with_capacity(order.len());
    let mut left: Vec<usize> = order.to_vec();
    while !left.is_empty() {
        let free =
            left.iter().position(|&k| left.iter().all(|&o| o == k || !before[o][k])).unwrap_or(0);
        out.push(left.remove(free));
    }
    out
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
