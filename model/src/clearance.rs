//! Clearance queries between robots and from robots to the workpiece, in f64.
//!
//! Robot–robot distances are analytic capsule–capsule distances over every pair of capsules
//! (arm links and gun); the workpiece distance is exact, pruned by the distance field
//! ([`crate::workpiece`]). These are the coordinator's hot path.

use crate::geometry::{Capsule, P3, capsule_capsule};
use crate::robot::{LinkCapsule, PosedRobot, Robot};
use crate::workpiece::{FieldScan, Workpiece};

/// A clearance and where it is attained.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clearance {
    /// Surface-to-surface distance (m); negative when the capsules overlap.
    pub distance: f64,
    /// Closest point on the first body's capsule axis.
    pub p1: P3,
    /// Closest point on the second body's capsule axis (or on the workpiece).
    pub p2: P3,
    /// Capsule index on the first robot ([`Robot::capsules`]).
    pub part1: usize,
    /// Capsule index on the second robot, or the triangle index for the workpiece.
    pub part2: usize,
}

/// Both robot–robot clearances of one check.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotPair {
    /// Minimum over every capsule pair (arm and gun).
    pub robot: Clearance,
    /// Minimum over gun capsule pairs only.
    pub gun: Clearance,
}

/// A posed capsule's axis midpoint and reach: every point of the capsule lies within the reach
/// of the midpoint.
fn sphere((c, m): (&Capsule, &LinkCapsule)) -> (P3, f64) {
    (nalgebra::center(&c.a, &c.b), m.reach)
}

/// Every posed capsule's [`sphere`], in `stack` where they fit (the common case, no
/// allocation), else in `heap`.
fn spheres<'a>(
    robot: &Robot,
    posed: &PosedRobot,
    stack: &'a mut [(P3, f64); 32],
    heap: &'a mut Vec<(P3, f64)>,
) -> &'a [(P3, f64)] {
    let caps = posed.caps.iter().zip(&robot.capsules);
    let n = caps.len();
    if n <= stack.len() {
        for (s, x) in stack.iter_mut().zip(caps) {
            *s = sphere(x);
        }
        &stack[..n]
    } else {
        heap.extend(caps.map(sphere));
        heap
    }
}

fn worst() -> Clearance {
    Clearance { distance: f64::INFINITY, p1: P3::origin(), p2: P3::origin(), part1: 0, part2: 0 }
}

/// Clearance between two posed robots: the whole-arm minimum and the gun–gun minimum, in one
/// pass over every capsule pair.
///
/// A pair is computed only where a bound says it could matter: every point of a capsule lies
/// within its reach (half its axis + its radius, [`crate::robot::LinkCapsule::reach`]) of the
/// axis's midpoint, so |m₁ − m₂| − both reaches is a lower bound on the pair's distance; a pair
/// whose bound is not below the minimum so far (and, for two gun capsules, the gun minimum so
/// far) cannot change the answer — the distances are the ones of testing every pair (up to
/// rounding in the bound's last bits). The pair of smallest bound (overall, and of the guns)
/// is computed first, so that the minima start tight and the bound rules out nearly every
/// other pair. Of pairs at exactly the same distance, the one found first is reported.
///
/// # Performance
/// At most n₁ × n₂ segment–segment tests (≈ 20 ns each; 10 × 10 capsules ≈ 2 µs); with the
/// bound and the seeds, mostly the two or three nearest pairs.
pub fn robot_robot(r1: &Robot, p1: &PosedRobot, r2: &Robot, p2: &PosedRobot) -> RobotPair {
    let mut robot = worst();
    let mut gun = worst();
    let (n1, n2) = (p1.caps.len().min(r1.capsules.len()), p2.caps.len().min(r2.capsules.len()));
    // Every pair's bound (on the stack for up to 256 pairs), in one branch-free pass.
    let mut stack = [0.0f64; 256];
    let mut heap = Vec::new();
    let lower: &mut [f64] = if n1 * n2 <= stack.len() {
        &mut stack[..n1 * n2]
    } else {
        heap.resize(n1 * n2, 0.0);
        &mut heap
    };
    // The second robot's midpoints and reaches, gathered once.
    let (mut sph2_stack, mut sph2_heap) = ([(P3::origin(), 0.0f64); 32], Vec::new());
    let sph2 = spheres(r2, p2, &mut sph2_stack, &mut sph2_heap);
    for (i, x) in p1.caps.iter().zip(&r1.capsules).enumerate() {
        let (m1, reach1) = sphere(x);
        for (l, &(m2, reach2)) in lower[i * n2..(i + 1) * n2].iter_mut().zip(sph2) {
            *l = (m1 - m2).norm() - reach1 - reach2;
        }
    }
    // Seeds: the pair of smallest bound overall and among gun pairs.
    let (mut seed, mut gun_seed) = ((f64::INFINITY, 0, 0), (f64::INFINITY, 0, 0));
    for i in 0..n1 {
        for j in 0..n2 {
            let l = lower[i * n2 + j];
            if l < seed.0 {
                seed = (l, i, j);
            }
            if l < gun_seed.0 && r1.capsules[i].gun && r2.capsules[j].gun {
                gun_seed = (l, i, j);
            }
        }
    }
    // A seed whose bound is not finite (no pair, or no gun pair) is no seed.
    let seeds = [seed, gun_seed].map(|(l, i, j)| (l < f64::INFINITY).then_some((i, j)));
    for &(i, j) in seeds.iter().flatten() {
        let s = capsule_capsule(&p1.caps[i], &p2.caps[j]);
        if s.distance < robot.distance {
            robot = Clearance { distance: s.distance, p1: s.p, p2: s.q, part1: i, part2: j };
        }
        if r1.capsules[i].gun && r2.capsules[j].gun && s.distance < gun.distance {
            gun = Clearance { distance: s.distance, p1: s.p, p2: s.q, part1: i, part2: j };
        }
    }
    for (i, (c1, m1)) in p1.caps.iter().zip(&r1.capsules).enumerate() {
        for (j, (c2, m2)) in p2.caps.iter().zip(&r2.capsules).enumerate() {
            let both_guns = m1.gun && m2.gun;
            let l = lower[i * n2 + j];
            if (l >= robot.distance && (!both_guns || l >= gun.distance))
                || seeds.contains(&Some((i, j)))
            {
                continue;
            }
            let s = capsule_capsule(c1, c2);
            if s.distance < robot.distance {
                robot = Clearance { distance: s.distance, p1: s.p, p2: s.q, part1: i, part2: j };
            }
            if both_guns && s.distance < gun.distance {
                gun = Clearance { distance: s.distance, p1: s.p, p2: s.q, part1: i, part2: j };
            }
        }
    }
    RobotPair { robot, gun }
}

/// The whole-arm clearance of two posed robots (`robot_robot(..).robot.distance`) and the
/// capsule pair that attains it, computed first at `guess` (a capsule pair; out of range: the
/// first pair): a sweep over a sampled path passes the last sample's nearest pair, which is
/// nearly always the next one's, so the minimum starts tight.
///
/// A pair is computed only where the reach bound (see [`robot_robot`]) could undercut the
/// minimum so far, compared squared: |m₁ − m₂|² against (minimum + both reaches)², no square
/// root per pair. The minimum is the one of testing every pair (up to rounding in the bound's
/// last bits), as [`robot_robot`]'s.
pub fn robot_distance_from(
    r1: &Robot,
    p1: &PosedRobot,
    r2: &Robot,
    p2: &PosedRobot,
    guess: (usize, usize),
) -> (f64, (usize, usize)) {
    let (n1, n2) = (p1.caps.len().min(r1.capsules.len()), p2.caps.len().min(r2.capsules.len()));
    if n1 == 0 || n2 == 0 {
        return (f64::INFINITY, (0, 0));
    }
    let guess = if guess.0 < n1 && guess.1 < n2 { guess } else { (0, 0) };
    let mut best = capsule_capsule(&p1.caps[guess.0], &p2.caps[guess.1]).distance;
    let mut at = guess;
    // The second robot's midpoints and reaches, gathered once.
    let (mut sph2_stack, mut sph2_heap) = ([(P3::origin(), 0.0f64); 32], Vec::new());
    let sph2 = spheres(r2, p2, &mut sph2_stack, &mut sph2_heap);
    for (i, x) in p1.caps.iter().zip(&r1.capsules).enumerate().take(n1) {
        let (m1, reach1) = sphere(x);
        for (j, &(m2, reach2)) in sph2.iter().enumerate() {
            // |m₁ − m₂| − reaches ≥ best ⟺ |m₁ − m₂|² ≥ (best + reaches)², where that is ≥ 0.
            let t = best + reach1 + reach2;
            if t <= 0.0 || (m1 - m2).norm_squared() >= t * t || (i, j) == guess {
                continue;
            }
            let d = capsule_capsule(x.0, &p2.caps[j]).distance;
            if d < best {
                best = d;
                at = (i, j);
            }
        }
    }
    (best, at)
}

/// Which capsules of a robot a workpiece query includes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorkpieceParts {
    /// Every capsule (an air move: the rules apply in full).
    All,
    /// Every capsule but the torch tip (welding, or inside the standoff).
    ExceptTip,
    /// The gun capsules only.
    Gun,
}

/// Minimum clearance from a posed robot's capsules to the workpiece.
///
/// # Arguments
/// * `cutoff` — capsules proven farther than this are skipped; `None` if all are. Pass
///   `f64::INFINITY` for the exact minimum.
pub fn robot_workpiece(
    robot: &Robot,
    posed: &PosedRobot,
    wp: &Workpiece,
    parts: WorkpieceParts,
    cutoff: f64,
) -> Option<Clearance> {
    // Scan every capsule in the field first, then refine nearest-first: the best distance so
    // far becomes the cut-off of the rest, and most capsules end at the field.
    let mut order: Vec<(f64, usize, FieldScan)> = Vec::with_capacity(posed.caps.len());
    for (i, (c, m)) in posed.caps.iter().zip(&robot.capsules).enumerate() {
        let take = match parts {
            WorkpieceParts::All => true,
            WorkpieceParts::ExceptTip => !m.tip,
            WorkpieceParts::Gun => m.gun,
        };
        if take {
            // One field lookup at the bounding sphere's centre rules out most capsules of an
            // arm away from the part before their axes are scanned.
            if cutoff.is_finite() && wp.ball_lower(&nalgebra::center(&c.a, &c.b), m.reach) > cutoff
            {
                continue;
            }
            let scan = wp.scan(&c.a, &c.b);
            order.push((scan.lower - c.radius, i, scan));
        }
    }
    order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let mut best: Option<Clearance> = None;
    let mut bound = cutoff;
    for &(lower, i, scan) in order.iter() {
        if lower > bound {
            break;
        }
        let c = &posed.caps[i];
        if let Some(h) = wp.refine(&c.a, &c.b, c.radius, bound, &scan)
            && best.is_none_or(|b| h.distance < b.distance)
        {
            bound = h.distance;
            best = Some(Clearance {
                distance: h.distance,
                p1: h.on_axis,
                p2: h.on_mesh,
                part1: i,
                part2: h.triangle,
            });
        }
    }
    best
}
