//! Two salesmen, min-max: both tours are closed through a depot, every other node is visited
//! by exactly one of them, and the longer tour is minimised (the mTSPLib convention with
//! `m = 2`; the dual-robot split has the same shape).
//!
//! # Representation: giant tour + optimal split
//!
//! A solution is a canonical tour `[depot, c₁, …, c_{n−1}]` (so the solvers run unchanged).
//! Its fitness is the best cut: tour 1 = depot → c₁ … c_k → depot, tour 2 = depot →
//! c_{k+1} … c_{n−1} → depot, minimising `max(len₁, len₂)` over every `k` in `0..=n−1` (an empty
//! tour has length 0). Prefix sums make the split O(n) ([`MinMax2::split`]).
//!
//! # Local search ([`Problem::improve`])
//!
//! Split; 2-opt + Or-opt on each sub-tour ([`super::local_search`]); then moves between the
//! tours until none helps: **relocate** a node to its cheapest insertion in the other tour,
//! **exchange** a node with one of its nearest neighbours in the other tour (each inserted at
//! its cheapest place), and **2-opt\*** (the tours, as depot-to-depot paths, trade tails).
//! The best move by (makespan, total length) that lowers the makespan, or keeps it and lowers
//! the total, is applied; after each, both sub-tours are searched again. The result is
//! written back as a giant tour: tour 1's customers, then tour 2's.
//!
//! Works for any [`Cost`] (asymmetric included: insertions and the split are directed).

use super::local_search::{LocalSearch, Neighbours};
use super::{Cost, Problem, canonicalise};

/// Nearest neighbours per node for the sub-tour search and the exchange move (half of them
/// are in the other tour, so more than a single tour's).
pub const MINMAX_NEIGHBOURS: usize = 16;

const EPS: f64 = 1e-9;

/// The two-salesmen min-max problem over a cost matrix, with a depot.
#[derive(Clone, Debug)]
pub struct MinMax2<C> {
    cost: C,
    depot: usize,
    neighbours: Neighbours,
}

/// A solution in plain form: the two closed tours (each starting at the depot) and lengths.
#[derive(Clone, Debug, PartialEq)]
pub struct TwoTours {
    /// The two tours, each starting with the depot (a tour may be the depot alone).
    pub tours: [Vec<u32>; 2],
    /// Their closed lengths.
    pub lengths: [f64; 2],
}

impl TwoTours {
    /// The objective: the longer tour.
    pub fn makespan(&self) -> f64 {
        self.lengths[0].max(self.lengths[1])
    }
}

/// Buffers of the min-max local search.
#[derive(Clone, Debug)]
pub struct MinMaxScratch {
    ls: LocalSearch,
    prefix: Vec<f64>,
    tours: [Vec<u32>; 2],
    which: Vec<u8>,
}

impl<C: Cost> MinMax2<C> {
    /// The problem over `cost` with `depot` (mTSPLib: node 1, index 0). A depot outside the
    /// nodes is taken as 0.
    pub fn new(cost: C, depot: usize) -> MinMax2<C> {
        let depot = if depot < cost.nodes() { depot } else { 0 };
        let neighbours = Neighbours::new(&cost, MINMAX_NEIGHBOURS);
        MinMax2 { cost, depot, neighbours }
    }

    /// The cost matrix.
    pub fn cost(&self) -> &C {
        &self.cost
    }

    /// The depot.
    pub fn depot(&self) -> usize {
        self.depot
    }

    #[inline]
    fn c(&self, a: u32, b: u32) -> f64 {
        self.cost.cost(a as usize, b as usize)
    }

    /// The closed length of a tour (any rotation).
    pub fn tour_length(&self, t: &[u32]) -> f64 {
        super::closed_length(&self.cost, t)
    }

    fn best_cut(&self, giant: &[u32], prefix: &mut Vec<f64>) -> (usize, f64, f64) {
        let d = self.depot as u32;
        let cust = giant.get(1..).unwrap_or(&[]);
        let m = cust.len();
        if m == 0 {
            return (0, 0.0, 0.0);
        }
        prefix.clear();
        prefix.push(0.0);
        for w in cust.windows(2) {
            let last = *prefix.last().unwrap_or(&0.0);
            prefix.push(last + self.c(w[0], w[1]));
        }
        let total = prefix[m - 1];
        let mut best: (usize, f64, f64) = (0, 0.0, f64::INFINITY);
        for k in 0..=m {
            let l1 = if k == 0 {
                0.0
            } else {
                self.c(d, cust[0]) + prefix[k - 1] + self.c(cust[k - 1], d)
            };
            let l2 = if k == m {
                0.0
            } else {
                self.c(d, cust[k]) + (total - prefix[k]) + self.c(cust[m - 1], d)
            };
            if l1.max(l2) < best.1.max(best.2) {
                best = (k, l1, l2);
            }
        }
        best
    }

    /// The best split of a canonical giant tour (depot first) into two tours.
    pub fn split(&self, giant: &[u32]) -> TwoTours {
        let mut prefix = Vec::new();
        let (k, l1, l2) = self.best_cut(giant, &mut prefix);
        let d = self.depot as u32;
        let cust = giant.get(1..).unwrap_or(&[]);
        let mut t1 = vec![d];
        t1.extend_from_slice(&cust[..k]);
        let mut t2 = vec![d];
        t2.extend_from_slice(&cust[k..]);
        TwoTours { tours: [t1, t2], lengths: [l1, l2] }
    }

    /// The cheapest insertion of `v` into closed tour `t`: (cost increase, insert after index).
    fn cheapest_insertion(&self, t: &[u32], v: u32) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0);
        for i in 0..t.len() {
            let (a, b) = (t[i], t[(i + 1) % t.len()]);
            let inc = if t.len() == 1 {
                self.c(a, v) + self.c(v, a)
            } else {
                self.c(a, v) + self.c(v, b) - self.c(a, b)
            };
            if inc < best.0 {
                best = (inc, i);
            }
        }
        best
    }

    /// The cheapest insertion of `v` into `t` without its node at index `skip` (not 0):
    /// (cost increase, insert after this index of `t` once `skip` is removed).
    fn cheapest_insertion_without(&self, t: &[u32], skip: usize, v: u32) -> (f64, usize) {
        let m = t.len();
        if m == 2 {
            return (self.c(t[0], v) + self.c(v, t[0]), 0);
        }
        let mut best = (f64::INFINITY, 0);
        for i in 0..m {
            if i == skip {
                continue;
            }
            let mut jn = (i + 1) % m;
            if jn == skip {
                jn = (jn + 1) % m;
            }
            let (a, b) = (t[i], t[jn]);
            let inc = self.c(a, v) + self.c(v, b) - self.c(a, b);
            if inc < best.0 {
                // index of `a` after removing `skip`
                best = (inc, if i > skip { i - 1 } else { i });
            }
        }
        best
    }

    /// The saving of removing the node at index `i` (not the depot) from closed tour `t`.
    fn removal_saving(&self, t: &[u32], i: usize) -> f64 {
        let m = t.len();
        let (p, v, s) = (t[(i + m - 1) % m], t[i], t[(i + 1) % m]);
        if m == 2 {
            return self.c(p, v) + self.c(v, p);
        }
        self.c(p, v) + self.c(v, s) - self.c(p, s)
    }

    fn search_tour(&self, s: &mut MinMaxScratch, which: usize) -> f64 {
        let mut t = std::mem::take(&mut s.tours[which]);
        s.ls.improve(&self.cost, &self.neighbours, &mut t);
        canonicalise(&mut t, self.depot as u32);
        let len = self.tour_length(&t);
        s.tours[which] = t;
        len
    }

    /// One best-improving inter-tour move; returns whether one was applied.
    ///
    /// A move improves if it lowers the makespan, or keeps it and lowers the total length
    /// (the tie-break lets the search cross plateaus of the makespan); the best by
    /// (makespan, total) is applied.
    fn inter_tour_move(&self, s: &mut MinMaxScratch, len: &mut [f64; 2]) -> bool {
        let d = self.depot as u32;
        for (w, t) in s.tours.iter().enumerate() {
            for &v in t {
                s.which[v as usize] = w as u8;
            }
        }
        enum Move {
            /// Node at `i` of tour `from` to just after index `after` of the other tour.
            Relocate { from: usize, i: usize, after: usize },
            /// Node at `i` of tour 0 and at `j` of tour 1 trade places (cheapest insertions).
            Exchange { i: usize, j: usize, ins_u: usize, ins_v: usize },
            /// 2-opt*: tour 0 keeps `..=i` and takes tour 1's tail after `j`, and vice versa.
            Tails { i: usize, j: usize },
        }
        let cur = (len[0].max(len[1]), len[0] + len[1]);
        let improves = |m: f64, t: f64| m < cur.0 - EPS || (m <= cur.0 && t < cur.1 - EPS);
        let mut best: Option<((f64, f64), Move)> = None;
        let mut offer = |l0: f64, l1: f64, mv: Move| {
            let key = (l0.max(l1), l0 + l1);
            if improves(key.0, key.1) && best.as_ref().is_none_or(|b| key < b.0) {
                best = Some((key, mv));
            }
        };
        let t = &s.tours;
        for from in 0..2 {
            let to = 1 - from;
            for i in 1..t[from].len() {
                let u = t[from][i];
                let save = self.removal_saving(&t[from], i);
                let (inc, after) = self.cheapest_insertion(&t[to], u);
                let mut l = *len;
                l[from] -= save;
                l[to] += inc;
                offer(l[0], l[1], Move::Relocate { from, i, after });
            }
        }
        for i in 1..t[0].len() {
            let u = t[0][i];
            let save_u = self.removal_saving(&t[0], i);
            for &v in self.neighbours.of(u as usize) {
                if v == d || s.which[v as usize] != 1 {
                    continue;
                }
                let Some(j) = t[1].iter().position(|&x| x == v) else { continue };
                let (inc_v, ins_v) = self.cheapest_insertion_without(&t[0], i, v);
                let (inc_u, ins_u) = self.cheapest_insertion_without(&t[1], j, u);
                let l0 = len[0] - save_u + inc_v;
                let l1 = len[1] - self.removal_saving(&t[1], j) + inc_u;
                offer(l0, l1, Move::Exchange { i, j, ins_u, ins_v });
            }
        }
        // 2-opt* over the tours as depot-to-depot paths (`x[k]` with the depot again at the end).
        let (a, b) = (&t[0], &t[1]);
        let at = |x: &[u32], k: usize| if k == x.len() { d } else { x[k] };
        let prefix = |x: &[u32]| {
            let mut p = Vec::with_capacity(x.len() + 1);
            p.push(0.0);
            for k in 0..x.len() {
                let last = p[k];
                p.push(last + self.c(x[k], at(x, k + 1)));
            }
            p
        };
        let (pa, pb) = (prefix(a), prefix(b));
        let (la, lb) = (pa[a.len()], pb[b.len()]);
        for i in 0..a.len() {
            for j in 0..b.len() {
                if (i == 0 && j == 0) || (i + 1 == a.len() && j + 1 == b.len()) {
                    continue;
                }
                let l0 = pa[i] + self.c(a[i], at(b, j + 1)) + (lb - pb[j + 1]);
                let l1 = pb[j] + self.c(b[j], at(a, i + 1)) + (la - pa[i + 1]);
                offer(l0, l1, Move::Tails { i, j });
            }
        }
        let Some((_, mv)) = best else { return false };
        match mv {
            Move::Relocate { from, i, after } => {
                let u = s.tours[from].remove(i);
                s.tours[1 - from].insert(after + 1, u);
            }
            Move::Exchange { i, j, ins_u, ins_v } => {
                let u = s.tours[0].remove(i);
                let v = s.tours[1].remove(j);
                s.tours[0].insert(ins_v + 1, v);
                s.tours[1].insert(ins_u + 1, u);
            }
            Move::Tails { i, j } => {
                let tail_a = s.tours[0].split_off(i + 1);
                let tail_b = s.tours[1].split_off(j + 1);
                s.tours[0].extend_from_slice(&tail_b);
                s.tours[1].extend_from_slice(&tail_a);
            }
        }
        len[0] = self.tour_length(&s.tours[0]);
        len[1] = self.tour_length(&s.tours[1]);
        true
    }

    /// Local search on a solution: sub-tour 2-opt + Or-opt and inter-tour moves (see the
    /// module doc). Returns the improved two tours.
    pub fn improve_tours(&self, s: &mut MinMaxScratch, tt: TwoTours) -> TwoTours {
        s.tours = tt.tours;
        let mut len = [self.search_tour(s, 0), self.search_tour(s, 1)];
        // Each applied move lowers (makespan, total); the bound only guards against rounding.
        for _ in 0..10 * self.cost.nodes() + 10 {
            if !self.inter_tour_move(s, &mut len) {
                break;
            }
            len = [self.search_tour(s, 0), self.search_tour(s, 1)];
        }
        TwoTours { tours: s.tours.clone(), lengths: len }
    }

    /// The giant tour of two tours (each starting at the depot): tour 1's customers, then
    /// tour 2's.
    pub fn join(&self, tt: &TwoTours, out: &mut [u32]) {
        out[0] = self.depot as u32;
        let mut k = 1;
        for t in &tt.tours {
            for &v in &t[1..] {
                out[k] = v;
                k += 1;
            }
        }
    }
}

impl<C: Cost> Problem for MinMax2<C> {
    type Scratch = MinMaxScratch;

    fn nodes(&self) -> usize {
        self.cost.nodes()
    }

    /// Symmetric costs: the reversed giant tour splits into the same two tours, reversed.
    fn is_symmetric(&self) -> bool {
        self.cost.is_symmetric()
    }

    fn anchor(&self) -> u32 {
        self.depot as u32
    }

    fn fitness(&self, tour: &[u32]) -> f64 {
        let mut prefix = Vec::with_capacity(tour.len());
        let (_, l1, l2) = self.best_cut(tour, &mut prefix);
        l1.max(l2)
    }

    fn scratch(&self) -> MinMaxScratch {
        let n = self.cost.nodes();
        MinMaxScratch {
            ls: LocalSearch::new(n),
            prefix: Vec::with_capacity(n),
            tours: [Vec::new(), Vec::new()],
            which: vec![0; n],
        }
    }

    fn improve(&self, s: &mut MinMaxScratch, tour: &mut [u32]) -> f64 {
        if tour.len() < 3 {
            return self.fitness(tour);
        }
        let tt = self.split(tour);
        let tt = self.improve_tours(s, tt);
        self.join(&tt, tour);
        let mut prefix = std::mem::take(&mut s.prefix);
        let (_, l1, l2) = self.best_cut(tour, &mut prefix);
        s.prefix = prefix;
        l1.max(l2)
    }
}
