//! The education of [`MinMaxM`]: inter-tour moves on granular neighbourhoods, moves focused on
//! the longest tour, and 2-opt + Or-opt inside each tour (see the parent module's doc).
//!
//! Routes hold customers only; the depot closes each. Per node the search keeps its route, its
//! position and `cum`, the length from the depot along its route up to it, so that every move's
//! two new route lengths are O(1). The three longest routes are kept so that the new longest
//! tour is O(1) too.

use super::{DEPOT, MinMaxM};
use crate::tsp::local_search::LocalSearch;
use crate::tsp::rng::{Rng, below};
use crate::tsp::{Cost, canonicalise};

/// Gains below this are no gain (guards against cycling on rounding).
const EPS: f64 = 1e-9;

/// Longest segment an inter-tour relocation moves.
const MAX_SEGMENT: usize = 3;

/// A segment of route `a` with `u` at one end, ready to move: positions `s..=e`, `u`'s end
/// and the other end, the segment's own length and route `a`'s length without it.
#[derive(Clone, Copy, Debug)]
struct Segment {
    s: usize,
    e: usize,
    u_end: u32,
    other: u32,
    inner: f64,
    new_a: f64,
}

#[derive(Clone, Copy, Debug)]
enum Move {
    /// Route `a`'s positions `s..=e` into route `b` after position `at` (−1: after the depot),
    /// reversed if `rev`.
    Relocate { a: usize, s: usize, e: usize, b: usize, at: isize, rev: bool },
    /// Route `a`'s position `i` and route `b`'s position `j` trade nodes.
    Swap { a: usize, i: usize, b: usize, j: usize },
    /// 2-opt*: `a` keeps `..=i` and takes `b`'s tail after `j`; `b` keeps `..=j` and takes
    /// `a`'s tail.
    Tails { a: usize, i: isize, b: usize, j: isize },
    /// Reversing 2-opt*: `a` = its head `..=i` then `b`'s head reversed; `b` = `a`'s tail
    /// reversed then `b`'s tail.
    Cross { a: usize, i: isize, b: usize, j: isize },
}

/// The search's state and buffers.
pub(super) struct Search<'p, C> {
    p: &'p MinMaxM<C>,
    r: Vec<Vec<u32>>,
    len: Vec<f64>,
    cum: Vec<f64>,
    route: Vec<u32>,
    pos: Vec<u32>,
    /// The three longest routes, longest first: (length, route).
    top: [(f64, usize); 3],
    total: f64,
    ls: LocalSearch,
    /// Moves applied so far, and per route the count when it last changed (or became the
    /// longest), and per node when its moves were last tried: a node whose route and
    /// neighbour's route are unchanged since is not tried with that neighbour again.
    clock: u64,
    changed: Vec<u64>,
    tried: Vec<u64>,
    /// Routes changed since their last 2-opt + Or-opt.
    dirty: Vec<bool>,
    order: Vec<u32>,
    buf: Vec<u32>,
}

impl<'p, C: Cost> Search<'p, C> {
    pub(super) fn new(p: &'p MinMaxM<C>) -> Search<'p, C> {
        let n = p.nodes();
        Search {
            p,
            r: vec![Vec::new(); p.m],
            len: vec![0.0; p.m],
            cum: vec![0.0; n],
            route: vec![0; n],
            pos: vec![0; n],
            top: [(0.0, usize::MAX); 3],
            total: 0.0,
            ls: LocalSearch::new(n),
            clock: 1,
            changed: vec![0; p.m],
            tried: vec![0; n],
            dirty: vec![false; p.m],
            order: Vec::with_capacity(n),
            buf: Vec::with_capacity(n + 1),
        }
    }

    /// Loads a solution (customers per route; missing routes are empty).
    pub(super) fn load(&mut self, routes: &[Vec<u32>]) {
        for (k, r) in self.r.iter_mut().enumerate() {
            r.clear();
            if let Some(src) = routes.get(k) {
                r.extend_from_slice(src);
            }
        }
        for k in 0..self.p.m {
            self.intra(k);
            self.index(k);
        }
        self.rank();
        self.clock = 1;
        self.changed.fill(1);
        self.tried.fill(0);
    }

    /// The routes (customers only).
    pub(super) fn routes(&self) -> Vec<Vec<u32>> {
        self.r.clone()
    }

    /// The current (longest, total).
    pub(super) fn key(&self) -> (f64, f64) {
        (self.top[0].0, self.total)
    }

    #[inline]
    fn c(&self, a: u32, b: u32) -> f64 {
        self.p.c(a, b)
    }

    /// Arc cost, 0 from the depot to itself (an empty route).
    #[inline]
    fn link(&self, a: u32, b: u32) -> f64 {
        if a == b { 0.0 } else { self.c(a, b) }
    }

    /// Node at position `i` of route `k`; the depot outside `0..len`.
    #[inline]
    fn node(&self, k: usize, i: isize) -> u32 {
        if i < 0 { DEPOT } else { self.r[k].get(i as usize).copied().unwrap_or(DEPOT) }
    }

    /// Length from the depot up to position `i` of route `k` (0 for −1, the route's length
    /// past its end).
    #[inline]
    fn head(&self, k: usize, i: isize) -> f64 {
        if i < 0 {
            0.0
        } else if i as usize >= self.r[k].len() {
            self.len[k]
        } else {
            self.cum[self.r[k][i as usize] as usize]
        }
    }

    /// Length from position `i + 1` of route `k` back to the depot.
    #[inline]
    fn tail(&self, k: usize, i: isize) -> f64 {
        self.len[k] - self.head(k, i + 1)
    }

    /// 2-opt + Or-opt inside route `k`.
    fn intra(&mut self, k: usize) {
        if self.r[k].len() < 3 {
            return;
        }
        self.buf.clear();
        self.buf.push(DEPOT);
        self.buf.extend_from_slice(&self.r[k]);
        self.ls.improve(&self.p.cost, &self.p.neighbours, &mut self.buf);
        canonicalise(&mut self.buf, DEPOT);
        self.r[k].clear();
        self.r[k].extend_from_slice(&self.buf[1..]);
    }

    /// Recomputes route `k`'s positions, `cum` and length.
    fn index(&mut self, k: usize) {
        let mut acc = 0.0;
        let mut prev = DEPOT;
        for (i, &v) in self.r[k].iter().enumerate() {
            acc += self.p.c(prev, v);
            self.cum[v as usize] = acc;
            self.route[v as usize] = k as u32;
            self.pos[v as usize] = i as u32;
            prev = v;
        }
        self.len[k] = if self.r[k].is_empty() { 0.0 } else { acc + self.p.c(prev, DEPOT) };
    }

    /// Recomputes the three longest routes and the total.
    fn rank(&mut self) {
        self.top = [(f64::NEG_INFINITY, usize::MAX); 3];
        self.total = 0.0;
        for (k, &l) in self.len.iter().enumerate() {
            self.total += l;
            if l > self.top[0].0 {
                self.top = [(l, k), self.top[0], self.top[1]];
            } else if l > self.top[1].0 {
                self.top = [self.top[0], (l, k), self.top[1]];
            } else if l > self.top[2].0 {
                self.top[2] = (l, k);
            }
        }
        for t in &mut self.top {
            if t.1 == usize::MAX {
                t.0 = 0.0;
            }
        }
    }

    /// The longest route other than `a` and `b` (0 if none).
    #[inline]
    fn longest_except(&self, a: usize, b: usize) -> f64 {
        self.top.iter().find(|t| t.1 != a && t.1 != b && t.1 != usize::MAX).map_or(0.0, |t| t.0)
    }

    /// Whether routes `a`, `b` becoming `la`, `lb` long lowers (longest, total).
    #[inline]
    fn improves(&self, a: usize, la: f64, b: usize, lb: f64) -> bool {
        let dt = la + lb - self.len[a] - self.len[b];
        let longest = self.top[0].0;
        if dt >= -EPS && a != self.top[0].1 && b != self.top[0].1 {
            return false;
        }
        let new = la.max(lb).max(self.longest_except(a, b));
        new < longest - EPS || (new <= longest && dt < -EPS)
    }

    /// Runs the search to a local optimum; `rng` orders the customers.
    pub(super) fn run(&mut self, rng: &mut Rng) {
        if self.p.m == 1 {
            return; // `load` has 2-opt'ed the only route
        }
        self.order.clear();
        self.order.extend(1..self.p.nodes() as u32);
        for i in (1..self.order.len()).rev() {
            let j = below(rng, 0, i + 1);
            self.order.swap(i, j);
        }
        // Each applied move lowers (longest, total); the bound only guards against rounding.
        let mut budget = 50 * self.p.nodes() + 100;
        loop {
            let mut improved = false;
            for q in 0..self.order.len() {
                let u = self.order[q];
                if budget > 0 && self.granular(u) {
                    improved = true;
                    budget -= 1;
                }
            }
            if budget > 0 && self.longest_focus() {
                improved = true;
                budget -= 1;
            }
            improved |= self.polish();
            if !improved && budget > 0 {
                improved = self.resplit();
                budget -= 1;
            }
            if !improved || budget == 0 {
                break;
            }
        }
        self.polish();
    }

    /// Chains the routes into a giant tour and splits it again; keeps the split if it lowers
    /// (longest, total). Crosses plateaus of the longest tour that single moves cannot (equal
    /// arcs of a circle around the depot, one node out of balance).
    fn resplit(&mut self) -> bool {
        let giant = self.p.giant_of(&self.r);
        let routes = self.p.split_routes(&giant[1..]);
        let (longest, total) = self.key();
        let lens: Vec<f64> = routes.iter().map(|r| self.p.route_length(r)).collect();
        let new_longest = lens.iter().copied().fold(0.0, f64::max);
        let new_total: f64 = lens.iter().sum();
        if !(new_longest < longest - EPS || (new_longest <= longest && new_total < total - EPS)) {
            return false;
        }
        for k in 0..self.p.m {
            self.r[k].clear();
            if let Some(src) = routes.get(k) {
                self.r[k].extend_from_slice(src);
            }
            self.index(k);
            self.dirty[k] = true;
        }
        self.rank();
        self.clock += 1;
        self.changed.fill(self.clock);
        true
    }

    /// Applies the first improving move of `u` with a neighbour (or the depot) in another
    /// route.
    fn granular(&mut self, u: u32) -> bool {
        let a = self.route[u as usize] as usize;
        let i = self.pos[u as usize] as isize;
        let nb = self.p.neighbours.of(u as usize);
        let depot_near = nb.contains(&DEPOT);
        let since = self.tried[u as usize];
        self.tried[u as usize] = self.clock;
        let fresh = |s: &Self, b: usize| s.changed[a] >= since || s.changed[b] >= since;
        let (segs, count) = self.segments(a, i);
        let segs = &segs[..count];
        for &v in nb {
            if v == DEPOT {
                continue;
            }
            let b = self.route[v as usize] as usize;
            if b == a || !fresh(self, b) {
                continue;
            }
            let j = self.pos[v as usize] as isize;
            let found = self
                .relocations(segs, a, b, j, true)
                .or_else(|| self.relocations(segs, a, b, j - 1, false))
                .or_else(|| self.swaps(a, i as usize, b, j as usize))
                .or_else(|| self.two_opt_star(a, i, b, j));
            if let Some(mv) = found {
                self.apply(mv);
                return true;
            }
        }
        for b in 0..self.p.m {
            if b == a || !(depot_near || self.r[b].is_empty()) || !fresh(self, b) {
                continue;
            }
            let last = self.r[b].len() as isize - 1;
            let mut found = self.relocations(segs, a, b, -1, true);
            if found.is_none() && last >= 0 {
                found = self.relocations(segs, a, b, last, false);
            }
            if found.is_none() && last >= 0 {
                found =
                    self.two_opt_star(a, i, b, -1).or_else(|| self.two_opt_star(a, i - 1, b, -1));
            }
            if let Some(mv) = found {
                self.apply(mv);
                return true;
            }
        }
        false
    }

    /// The segments of 1–3 nodes of route `a` with position `i` at one end.
    fn segments(&self, a: usize, i: isize) -> ([Segment; 2 * MAX_SEGMENT - 1], usize) {
        let la = self.r[a].len() as isize;
        let none = Segment { s: 0, e: 0, u_end: DEPOT, other: DEPOT, inner: 0.0, new_a: 0.0 };
        let mut out = [none; 2 * MAX_SEGMENT - 1];
        let mut count = 0;
        for l in 1..=MAX_SEGMENT as isize {
            for u_starts in [true, false] {
                if l == 1 && !u_starts {
                    break;
                }
                let (s, e) = if u_starts { (i, i + l - 1) } else { (i - l + 1, i) };
                if s < 0 || e >= la {
                    continue;
                }
                let (first, last) = (self.node(a, s), self.node(a, e));
                let inner = self.cum[last as usize] - self.cum[first as usize];
                let (pa, sa) = (self.node(a, s - 1), self.node(a, e + 1));
                let new_a = if s == 0 && e == la - 1 {
                    0.0
                } else {
                    self.len[a] - self.c(pa, first) - inner - self.c(last, sa) + self.link(pa, sa)
                };
                let (u_end, other) = if u_starts { (first, last) } else { (last, first) };
                out[count] = Segment { s: s as usize, e: e as usize, u_end, other, inner, new_a };
                count += 1;
            }
        }
        (out, count)
    }

    /// The segments `segs` of route `a` into route `b` between positions `at` and `at + 1`,
    /// `u` next to position `at` if `u_first`, else next to `at + 1`: the first improving one.
    fn relocations(
        &self,
        segs: &[Segment],
        a: usize,
        b: usize,
        at: isize,
        u_first: bool,
    ) -> Option<Move> {
        let x = self.node(b, at);
        let y = self.node(b, at + 1);
        let base = self.len[b] - self.link(x, y);
        for g in segs {
            let (e1, e2) = if u_first { (g.u_end, g.other) } else { (g.other, g.u_end) };
            let new_b = base + self.link(x, e1) + g.inner + self.link(e2, y);
            if self.improves(a, g.new_a, b, new_b) {
                let rev = e1 != self.r[a][g.s];
                return Some(Move::Relocate { a, s: g.s, e: g.e, b, at, rev });
            }
        }
        None
    }

    /// New length of route `k` with position `i` holding `w` instead.
    #[inline]
    fn with_node(&self, k: usize, i: usize, w: u32) -> f64 {
        let (p, v, s) = (self.node(k, i as isize - 1), self.r[k][i], self.node(k, i as isize + 1));
        self.len[k] - self.c(p, v) - self.c(v, s) + self.c(p, w) + self.c(w, s)
    }

    /// Exchanges putting `a[i]` next to `b[j]`: with `b[j]` itself, its successor, its
    /// predecessor.
    fn swaps(&self, a: usize, i: usize, b: usize, j: usize) -> Option<Move> {
        let u = self.r[a][i];
        for jj in [j as isize, j as isize + 1, j as isize - 1] {
            if jj < 0 || jj as usize >= self.r[b].len() {
                continue;
            }
            let jj = jj as usize;
            let w = self.r[b][jj];
            let (na, nb) = (self.with_node(a, i, w), self.with_node(b, jj, u));
            if self.improves(a, na, b, nb) {
                return Some(Move::Swap { a, i, b, j: jj });
            }
        }
        None
    }

    /// The 2-opt* moves creating an arc between `a[i]` and `b[j]` (or their successors).
    fn two_opt_star(&self, a: usize, i: isize, b: usize, j: isize) -> Option<Move> {
        let tails = |i: isize, j: isize| {
            if i < -1 || j < -1 {
                return None;
            }
            let na =
                self.head(a, i) + self.link(self.node(a, i), self.node(b, j + 1)) + self.tail(b, j);
            let nb =
                self.head(b, j) + self.link(self.node(b, j), self.node(a, i + 1)) + self.tail(a, i);
            self.improves(a, na, b, nb).then_some(Move::Tails { a, i, b, j })
        };
        let cross = |i: isize, j: isize| {
            if i < -1 || j < -1 {
                return None;
            }
            let na =
                self.head(a, i) + self.link(self.node(a, i), self.node(b, j)) + self.head(b, j);
            let nb = self.tail(a, i)
                + self.link(self.node(a, i + 1), self.node(b, j + 1))
                + self.tail(b, j);
            self.improves(a, na, b, nb).then_some(Move::Cross { a, i, b, j })
        };
        tails(i, j)
            .or_else(|| tails(i, j - 1))
            .or_else(|| tails(i - 1, j))
            .or_else(|| cross(i, j))
            .or_else(|| cross(i - 1, j - 1))
    }

    /// 2-opt + Or-opt on the routes changed since their last; whether one got shorter.
    fn polish(&mut self) -> bool {
        let mut shorter = false;
        for k in 0..self.p.m {
            if !std::mem::take(&mut self.dirty[k]) {
                continue;
            }
            let before = self.len[k];
            self.intra(k);
            self.index(k);
            if self.len[k] < before - EPS {
                shorter = true;
                self.clock += 1;
                self.changed[k] = self.clock;
            }
        }
        if shorter {
            self.rank();
        }
        shorter
    }

    /// Moves of the longest route's nodes without the neighbour restriction: each relocated
    /// to its cheapest place in every other route, and exchanged with every other node.
    fn longest_focus(&mut self) -> bool {
        let a = self.top[0].1;
        if a == usize::MAX {
            return false;
        }
        for i in 0..self.r[a].len() {
            let u = self.r[a][i];
            let (p, s) = (self.node(a, i as isize - 1), self.node(a, i as isize + 1));
            let new_a = if self.r[a].len() == 1 {
                0.0
            } else {
                self.len[a] - self.c(p, u) - self.c(u, s) + self.c(p, s)
            };
            for b in 0..self.p.m {
                if b == a {
                    continue;
                }
                let mut best = (f64::INFINITY, -1isize);
                for at in -1..self.r[b].len() as isize {
                    let (x, y) = (self.node(b, at), self.node(b, at + 1));
                    let inc = self.link(x, u) + self.link(u, y) - self.link(x, y);
                    if inc < best.0 {
                        best = (inc, at);
                    }
                }
                if self.improves(a, new_a, b, self.len[b] + best.0) {
                    let at = best.1;
                    self.apply(Move::Relocate { a, s: i, e: i, b, at, rev: false });
                    return true;
                }
                for j in 0..self.r[b].len() {
                    let w = self.r[b][j];
                    if self.improves(a, self.with_node(a, i, w), b, self.with_node(b, j, u)) {
                        self.apply(Move::Swap { a, i, b, j });
                        return true;
                    }
                }
            }
        }
        false
    }

    fn apply(&mut self, mv: Move) {
        let (a, b) = match mv {
            Move::Relocate { a, s, e, b, at, rev } => {
                let mut seg: Vec<u32> = self.r[a].drain(s..=e).collect();
                if rev {
                    seg.reverse();
                }
                let at = (at + 1) as usize;
                self.r[b].splice(at..at, seg);
                (a, b)
            }
            Move::Swap { a, i, b, j } => {
                let u = self.r[a][i];
                self.r[a][i] = self.r[b][j];
                self.r[b][j] = u;
                (a, b)
            }
            Move::Tails { a, i, b, j } => {
                let ta = self.r[a].split_off((i + 1) as usize);
                let tb = self.r[b].split_off((j + 1) as usize);
                self.r[a].extend_from_slice(&tb);
                self.r[b].extend_from_slice(&ta);
                (a, b)
            }
            Move::Cross { a, i, b, j } => {
                let mut ta = self.r[a].split_off((i + 1) as usize);
                let tb = self.r[b].split_off((j + 1) as usize);
                let mut hb = std::mem::take(&mut self.r[b]);
                hb.reverse();
                ta.reverse();
                self.r[a].extend_from_slice(&hb);
                ta.extend_from_slice(&tb);
                self.r[b] = ta;
                (a, b)
            }
        };
        self.clock += 1;
        let longest = self.top[0].1;
        for k in [a, b] {
            self.index(k);
            self.changed[k] = self.clock;
            self.dirty[k] = true;
        }
        self.rank();
        if self.top[0].1 != longest && self.top[0].1 != usize::MAX {
            self.changed[self.top[0].1] = self.clock;
        }
    }
}
