//! Sequencing the robots' tours on the cost model: GC-PSO or local search on travel time, and
//! GC-PSO robot by robot with the conflict walk's waits in the fitness.

use super::COORDINATION_ROUNDS;
use crate::conflicts::{Conflicts, Segment, Walk};
use crate::costs::{Node, RobotCosts};
use crate::tsp::{Algorithm, Matrix, Params, Problem, TourProblem};

/// The time of a move that cannot be made, or is not known, in a sequencing matrix (s): far
/// above any tour, and small enough that the local search's sums of a few of them keep
/// their precision (its gain test is absolute, 1e-9 s).
pub(super) const UNREACHABLE: f64 = 1e4;

/// Node 0 is home, node k ≥ 1 is `joints[k - 1]`. A move that is not known counts at its
/// lower bound when `optimistic` (the split's local search, whose tours' missing moves are
/// then planned), else as [`UNREACHABLE`] (GC-PSO keeps to the known moves).
fn matrix(rc: &RobotCosts, joints: &[usize], optimistic: bool) -> Matrix {
    let node = |k: usize| if k == 0 { Node::Home } else { Node::Joint(joints[k - 1]) };
    Matrix::from_fn(joints.len() + 1, |a, b| {
        if a == b {
            return 0.0;
        }
        rc.estimate(node(a), node(b), optimistic, UNREACHABLE)
    })
}

pub(super) fn sequence(rc: &RobotCosts, joints: &[usize], params: &Params) -> (Vec<usize>, f64) {
    if joints.is_empty() {
        return (Vec::new(), 0.0);
    }
    let m = matrix(rc, joints, false);
    let problem = TourProblem::new(m);
    let out = if joints.len() <= 2 {
        let mut t: Vec<u32> = (0..=joints.len() as u32).collect();
        let mut s = problem.scratch();
        let f = problem.improve(&mut s, &mut t);
        crate::tsp::Outcome {
            tour: t.clone(),
            fitness: f,
            curve: vec![],
            evaluations: 1,
            elites: vec![(t, f)],
        }
    } else {
        Algorithm::GcPso.run(&problem, params)
    };
    // The tour is canonical (home first).
    let order = out.tour.iter().skip(1).map(|&k| joints[k as usize - 1]).collect();
    (order, out.fitness)
}

/// Local-search-only sequencing for the split descent: the order and its time.
pub(super) fn quick(rc: &RobotCosts, joints: &[usize]) -> (Vec<usize>, f64) {
    if joints.is_empty() {
        return (Vec::new(), 0.0);
    }
    let problem = TourProblem::new(matrix(rc, joints, true));
    let mut t: Vec<u32> = (0..=joints.len() as u32).collect();
    let mut s = problem.scratch();
    let f = problem.improve(&mut s, &mut t);
    (t[1..].iter().map(|&k| joints[k as usize - 1]).collect(), f)
}

/// A walk's score: the cell time with the walk's waits, ties broken by the robots' summed
/// finish (so the robot that does not decide the cell time still takes its shortest order);
/// a deadlock or a missing move scores [`DEADLOCK`] plus the tours' work.
pub(super) fn score(w: Option<Walk>, work: f64) -> f64 {
    match w {
        Some(w) if !w.deadlock => w.cell_time() + 1e-3 * (w.finish[0] + w.finish[1]),
        _ => DEADLOCK + work,
    }
}

/// Score of a sequencing that deadlocks in the conflict walk (s): far above any cell time.
pub(super) const DEADLOCK: f64 = 1e5;

/// Robot `k`'s tour over `joints` against the other robot's fixed segments, scored by the
/// conflict walk ([`crate::conflicts`]): GC-PSO's fitness with waits. The local search
/// (2-opt + Or-opt) works on the travel times; the walk scores what it leaves.
struct Coordinated<'a> {
    inner: TourProblem<Matrix>,
    joints: &'a [usize],
    k: usize,
    conf: &'a Conflicts,
    other: &'a [Segment],
    /// Walk scores of the tours seen (the swarm meets the same local optima again and
    /// again; a walk is a pure function of the tour). Cleared when its tours hold
    /// [`SEEN_NODES`] nodes.
    seen: std::sync::Mutex<std::collections::HashMap<Vec<u32>, f64>>,
}

/// Nodes of the tours a [`Coordinated`] keeps the scores of, at most (2 MB of tours: 16,384
/// tours of 32 nodes, 2,800 of 185).
const SEEN_NODES: usize = 1 << 19;

impl Coordinated<'_> {
    fn order(&self, tour: &[u32]) -> Vec<usize> {
        tour[1..].iter().map(|&n| self.joints[n as usize - 1]).collect()
    }

    /// The walk's score of `tour` against the other robot's segments.
    fn walk_score(&self, tour: &[u32]) -> f64 {
        let mut segs = Vec::with_capacity(2 * tour.len() + 1);
        let w = self.conf.segments(self.k, &self.order(tour), &mut segs).map(|()| {
            if self.k == 0 {
                self.conf.walk([&segs, self.other])
            } else {
                self.conf.walk([self.other, &segs])
            }
        });
        score(w, self.inner.fitness(tour))
    }
}

impl Problem for Coordinated<'_> {
    type Scratch = <TourProblem<Matrix> as Problem>::Scratch;

    fn nodes(&self) -> usize {
        self.inner.nodes()
    }

    fn anchor(&self) -> u32 {
        0
    }

    fn fitness(&self, tour: &[u32]) -> f64 {
        if let Some(f) = self.seen.lock().ok().and_then(|m| m.get(tour).copied()) {
            return f;
        }
        let f = self.walk_score(tour);
        if let Ok(mut m) = self.seen.lock() {
            if (m.len() + 1) * tour.len() > SEEN_NODES {
                m.clear();
            }
            m.insert(tour.to_vec(), f);
        }
        f
    }

    fn scratch(&self) -> Self::Scratch {
        self.inner.scratch()
    }

    fn improve(&self, scratch: &mut Self::Scratch, tour: &mut [u32]) -> f64 {
        self.inner.improve(scratch, tour);
        self.fitness(tour)
    }

    fn improve_after(&self, scratch: &mut Self::Scratch, tour: &mut [u32], before: &[u32]) -> f64 {
        self.inner.improve_after(scratch, tour, before);
        self.fitness(tour)
    }
}

/// Sequences both robots of `side` for the shortest cell time with waits: each robot in turn
/// by GC-PSO against the other's current order ([`Coordinated`]), [`COORDINATION_ROUNDS`]
/// times, starting from the local-search orders. Returns the candidate order pairs for the
/// exact simulation: the final pair first, then each robot's runner-up orders (GC-PSO's
/// elites) with the other's final order.
pub(super) fn coordinate(
    rcs: [&RobotCosts; 2],
    conf: &Conflicts,
    side: &[usize],
    pso: &Params,
) -> Vec<[Vec<usize>; 2]> {
    let joints: [Vec<usize>; 2] =
        std::array::from_fn(|r| (0..side.len()).filter(|&j| side[j] == r).collect());
    let mut orders: [Vec<usize>; 2] = std::array::from_fn(|r| quick(rcs[r], &joints[r]).0);
    let mut elites: [Vec<Vec<usize>>; 2] = [Vec::new(), Vec::new()];
    let mut other = Vec::new();
    for round in 0..COORDINATION_ROUNDS {
        for k in 0..2 {
            if joints[k].len() <= 2 || conf.segments(1 - k, &orders[1 - k], &mut other).is_none() {
                // Too few joints for a swarm (the local search has the best order), or the
                // other robot's order has no moves to walk: sequence on travel alone.
                if round == 0 {
                    orders[k] = sequence(rcs[k], &joints[k], pso).0;
                }
                continue;
            }
            let problem = Coordinated {
                inner: TourProblem::new(matrix(rcs[k], &joints[k], false)),
                joints: &joints[k],
                k,
                conf,
                other: &other,
                seen: Default::default(),
            };
            let seed = pso.seed.wrapping_add((round * 2 + k) as u64 * 104_729);
            let out = Algorithm::GcPso.run(&problem, &Params { seed, ..*pso });
            orders[k] = problem.order(&out.tour);
            elites[k] = out.elites.iter().skip(1).map(|(t, _)| problem.order(t)).collect();
        }
    }
    let mut out = vec![orders.clone()];
    for k in 0..2 {
        for e in &elites[k] {
            let mut c = orders.clone();
            c[k] = e.clone();
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}
