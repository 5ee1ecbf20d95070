//! 2-opt and Or-opt local search with neighbour lists and don't-look bits.
//!
//! The search works on one closed tour, given as an array of node ids, over any [`Cost`]. The
//! tour may hold a *subset* of the nodes (the two-salesmen problem searches each sub-tour):
//! neighbours that are not in the tour are skipped.
//!
//! # Moves
//!
//! - **2-opt**: remove two edges and reconnect by reversing the path between them. Candidates:
//!   for node `a` and each of its `k` nearest neighbours `c`, the two moves that create the
//!   edge `a–c` (one through `a`'s successor, one through its predecessor).
//! - **Or-opt**: move a segment of 1, 2 or 3 consecutive nodes that starts or ends at `a` next
//!   to one of the neighbours of its end nodes, in both orientations.
//!
//! Both use the standard gain criterion: a neighbour is tried only while the new edge is
//! shorter than what the move removes at that end (neighbours are sorted, so the scan stops
//! early). The first improving move is applied.
//!
//! # Don't-look bits
//!
//! A queue holds the nodes to look at, initially all. A node whose neighbourhood yields no
//! improving move leaves the queue; the end nodes of every applied move re-enter it. The search
//! ends when the queue is empty: the tour is then a local optimum for both neighbourhoods
//! (restricted to the neighbour lists).
//!
//! # Asymmetric costs
//!
//! Reversing a path changes its cost when the costs are asymmetric. For such costs the search
//! keeps prefix sums of the tour's forward and backward arc costs, so every 2-opt gain stays
//! exact and O(1); they are rebuilt (O(n)) after each applied move. For symmetric costs
//! ([`Cost::is_symmetric`]) there are none, and a 2-opt move reverses the shorter side.
//!
//! # Performance
//!
//! O(k) gain evaluations per node visit, O(n) per applied move. eil76 from a random tour to a
//! local optimum takes some tens of µs (`weldcell bench planner` prints the time per run).

use std::collections::VecDeque;

use super::Cost;

/// Gains below this are treated as no gain (guards against cycling on rounding).
const EPS: f64 = 1e-9;

/// Position of a node that is not in the current tour.
const NONE: u32 = u32::MAX;

/// The `k` nearest neighbours of every node, nearest first.
#[derive(Clone, Debug, PartialEq)]
pub struct Neighbours {
    k: usize,
    list: Vec<u32>,
}

impl Neighbours {
    /// The `k` nearest neighbours of each node by `cost(i, j) + cost(j, i)` (fewer if there are
    /// fewer nodes); ties by node id.
    pub fn new<C: Cost + ?Sized>(c: &C, k: usize) -> Neighbours {
        let n = c.nodes();
        let k = k.min(n.saturating_sub(1));
        let mut list = Vec::with_capacity(n * k);
        let mut cand: Vec<(f64, u32)> = Vec::with_capacity(n);
        for i in 0..n {
            cand.clear();
            cand.extend(
                (0..n).filter(|&j| j != i).map(|j| (c.cost(i, j) + c.cost(j, i), j as u32)),
            );
            // The k smallest first (a total order: the same set and order as a full sort).
            let by = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
            if k < cand.len() {
                cand.select_nth_unstable_by(k, by);
                cand.truncate(k);
            }
            cand.sort_by(by);
            list.extend(cand.iter().map(|&(_, j)| j));
        }
        Neighbours { k, list }
    }

    /// Neighbours per node.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The neighbours of `node`, nearest first.
    #[inline]
    pub fn of(&self, node: usize) -> &[u32] {
        &self.list[node * self.k..(node + 1) * self.k]
    }
}

/// The local search's buffers; one per thread, reused across calls.
#[derive(Clone, Debug)]
pub struct LocalSearch {
    pos: Vec<u32>,
    active: Vec<bool>,
    queue: VecDeque<u32>,
    fwd: Vec<f64>,
    bwd: Vec<f64>,
    buf: Vec<u32>,
    /// Improving moves applied by the last call (2-opt, Or-opt).
    pub moves: (u64, u64),
}

struct Search<'a, C: ?Sized> {
    c: &'a C,
    nb: &'a Neighbours,
    sym: bool,
    t: &'a mut [u32],
    s: &'a mut LocalSearch,
}

impl LocalSearch {
    /// Buffers for tours over nodes `0..n`.
    pub fn new(n: usize) -> LocalSearch {
        LocalSearch {
            pos: vec![NONE; n],
            active: vec![false; n],
            queue: VecDeque::with_capacity(n),
            fwd: Vec::with_capacity(n + 1),
            bwd: Vec::with_capacity(n + 1),
            buf: Vec::with_capacity(n),
            moves: (0, 0),
        }
    }

    /// Improves the closed tour `tour` (distinct nodes of `c`, any subset) in place to a
    /// 2-opt + Or-opt local optimum. The tour's rotation may change.
    pub fn improve<C: Cost + ?Sized>(&mut self, c: &C, nb: &Neighbours, tour: &mut [u32]) {
        self.improve_after(c, nb, tour, None);
    }

    /// Like [`improve`](Self::improve), but if `before` (a tour over the same nodes, usually
    /// a local optimum that `tour` was derived from) is given, only the nodes whose tour
    /// neighbours differ between `before` and `tour` start active; the others keep their
    /// don't-look bits set (as after a kick in iterated local search, Bentley 1992). Much
    /// faster when `tour` is a small change of a local optimum.
    pub fn improve_after<C: Cost + ?Sized>(
        &mut self,
        c: &C,
        nb: &Neighbours,
        tour: &mut [u32],
        before: Option<&[u32]>,
    ) {
        let n = c.nodes();
        if self.pos.len() < n {
            self.pos.resize(n, NONE);
            self.active.resize(n, false);
        }
        self.moves = (0, 0);
        if tour.len() < 4 && c.is_symmetric() {
            return; // every tour of ≤ 3 nodes has the same length
        }
        if tour.len() < 3 {
            return;
        }
        let mut s = Search { c, nb, sym: c.is_symmetric(), t: tour, s: self };
        s.run(before);
        for &v in s.t.iter() {
            s.s.pos[v as usize] = NONE;
            s.s.active[v as usize] = false;
        }
    }
}

impl<C: Cost + ?Sized> Search<'_, C> {
    #[inline]
    fn arc(&self, a: u32, b: u32) -> f64 {
        self.c.cost(a as usize, b as usize)
    }

    #[inline]
    fn m(&self) -> usize {
        self.t.len()
    }

    #[inline]
    fn at(&self, p: usize) -> u32 {
        self.t[p % self.t.len()]
    }

    #[inline]
    fn pos(&self, v: u32) -> usize {
        self.s.pos[v as usize] as usize
    }

    #[inline]
    fn succ(&self, v: u32) -> u32 {
        self.at(self.pos(v) + 1)
    }

    #[inline]
    fn pred(&self, v: u32) -> u32 {
        self.at(self.pos(v) + self.m() - 1)
    }

    fn index(&mut self) {
        for (p, &v) in self.t.iter().enumerate() {
            self.s.pos[v as usize] = p as u32;
        }
        if !self.sym {
            self.s.fwd.clear();
            self.s.bwd.clear();
            self.s.fwd.push(0.0);
            self.s.bwd.push(0.0);
            self.prefix_from(0);
        }
    }

    fn activate(&mut self, v: u32) {
        if !self.s.active[v as usize] {
            self.s.active[v as usize] = true;
            self.s.queue.push_back(v);
        }
    }

    fn run(&mut self, before: Option<&[u32]>) {
        self.s.queue.clear();
        let m = self.t.len();
        match before.filter(|b| b.len() == m) {
            None => {
                for i in 0..m {
                    let v = self.t[i];
                    self.activate(v);
                }
            }
            Some(b) => {
                // pos[] still holds NONE here: use it for `before`'s positions first.
                for (p, &v) in b.iter().enumerate() {
                    self.s.pos[v as usize] = p as u32;
                }
                for i in 0..m {
                    let v = self.t[i];
                    let (tp, ts) = (self.t[(i + m - 1) % m], self.t[(i + 1) % m]);
                    let changed = match self.s.pos[v as usize] {
                        NONE => true,
                        p => {
                            let p = p as usize;
                            let (bp, bs) = (b[(p + m - 1) % m], b[(p + 1) % m]);
                            !((tp == bp && ts == bs) || (tp == bs && ts == bp))
                        }
                    };
                    if changed {
                        self.activate(v);
                    }
                }
                for &v in b {
                    self.s.pos[v as usize] = NONE;
                }
            }
        }
        self.index();
        while let Some(a) = self.s.queue.pop_front() {
            self.s.active[a as usize] = false;
            if self.two_opt(a) || self.or_opt(a) {
                self.activate(a);
            }
        }
    }

    /// The cost change of reversing `t[i+1..=j]` (`i < j < m`), which replaces the edges
    /// `t[i]→t[i+1]` and `t[j]→t[j+1]` by `t[i]→t[j]` and `t[i+1]→t[j+1]`.
    fn two_opt_delta(&self, i: usize, j: usize) -> f64 {
        let (a, b, c, d) = (self.t[i], self.t[i + 1], self.t[j], self.at(j + 1));
        let mut delta = self.arc(a, c) + self.arc(b, d) - self.arc(a, b) - self.arc(c, d);
        if !self.sym {
            // internal path b..c: forward F[j]-F[i+1], reversed B[j]-B[i+1]
            delta += (self.s.bwd[j] - self.s.bwd[i + 1]) - (self.s.fwd[j] - self.s.fwd[i + 1]);
        }
        delta
    }

    fn reverse(&mut self, i: usize, j: usize) {
        let m = self.m();
        // Reverse t[i+1..=j]; for symmetric costs the complement is equivalent, so take the
        // shorter side.
        let (mut l, mut r) = if self.sym && 2 * (j - i) > m { (j + 1, i + m) } else { (i + 1, j) };
        while l < r {
            let (pl, pr) = (l % m, r % m);
            self.t.swap(pl, pr);
            self.s.pos[self.t[pl] as usize] = pl as u32;
            self.s.pos[self.t[pr] as usize] = pr as u32;
            l += 1;
            r -= 1;
        }
        if !self.sym {
            // Positions are set above; the path sums up to t[i] did not change.
            self.prefix_from(i);
        }
    }

    /// Recomputes the forward and backward path sums from position `p0` on (those up to
    /// `p0` kept, at least the first): the same additions in the same order as from the
    /// start.
    fn prefix_from(&mut self, p0: usize) {
        let m = self.t.len();
        self.s.fwd.truncate(p0 + 1);
        self.s.bwd.truncate(p0 + 1);
        for p in p0..m - 1 {
            let (a, b) = (self.t[p], self.t[p + 1]);
            let f = self.s.fwd[p] + self.arc(a, b);
            let r = self.s.bwd[p] + self.arc(b, a);
            self.s.fwd.push(f);
            self.s.bwd.push(r);
        }
    }

    /// Tries the 2-opt moves that create an edge between `a` and one of its neighbours.
    fn two_opt(&mut self, a: u32) -> bool {
        let m = self.m();
        for dir in [true, false] {
            // dir: through a's successor (edges a→b, c→d) or predecessor (edges p→a, e→c).
            let other = if dir { self.succ(a) } else { self.pred(a) };
            let removed = if dir { self.arc(a, other) } else { self.arc(other, a) };
            for k in 0..self.nb.k() {
                let c = self.nb.of(a as usize)[k];
                if self.s.pos[c as usize] == NONE {
                    continue;
                }
                let added = if dir { self.arc(a, c) } else { self.arc(c, a) };
                if added >= removed - EPS {
                    break;
                }
                // Edge endpoints by position: the move removes the edges starting at p1, p2.
                let (p1, p2) = if dir {
                    (self.pos(a), self.pos(c))
                } else {
                    ((self.pos(a) + m - 1) % m, (self.pos(c) + m - 1) % m)
                };
                if p1 == p2 {
                    continue;
                }
                let (i, j) = if p1 < p2 { (p1, p2) } else { (p2, p1) };
                if j == i + 1 {
                    continue; // adjacent edges: no move
                }
                let delta = self.two_opt_delta(i, j);
                if delta < -EPS {
                    let ends = [self.t[i], self.t[i + 1], self.t[j], self.at(j + 1)];
                    self.reverse(i, j);
                    for v in ends {
                        self.activate(v);
                    }
                    self.s.moves.0 += 1;
                    return true;
                }
            }
        }
        false
    }

    /// Tries moving each segment of 1–3 nodes that starts or ends at `a`.
    fn or_opt(&mut self, a: u32) -> bool {
        let m = self.m();
        let pa = self.pos(a);
        for len in 1..=3usize {
            if m < len + 3 {
                break;
            }
            let starts: &[usize] = if len == 1 { &[0] } else { &[0, 1] };
            for &which in starts {
                // which = 0: segment starts at a; 1: segment ends at a.
                let s = if which == 0 { pa } else { (pa + m + 1 - len) % m };
                if self.try_segment(s, len) {
                    return true;
                }
            }
        }
        false
    }

    /// Tries moving the segment `t[s..s+len]` (cyclic positions) elsewhere.
    fn try_segment(&mut self, s: usize, len: usize) -> bool {
        let m = self.m();
        let f = self.at(s);
        let l = self.at(s + len - 1);
        let pf = self.at(s + m - 1);
        let nl = self.at(s + len);
        let in_seg = |this: &Self, v: u32| (this.pos(v) + m - s) % m < len;
        let mut fwd_in = 0.0;
        let mut rev_in = 0.0;
        for q in 0..len - 1 {
            let (u, w) = (self.at(s + q), self.at(s + q + 1));
            fwd_in += self.arc(u, w);
            rev_in += self.arc(w, u);
        }
        let removal = self.arc(pf, f) + self.arc(l, nl) - self.arc(pf, nl);
        if removal <= EPS {
            return false;
        }
        for end in [f, l] {
            for k in 0..self.nb.k() {
                let c = self.nb.of(end as usize)[k];
                if self.s.pos[c as usize] == NONE || in_seg(self, c) {
                    continue;
                }
                let near = self.arc(end, c).min(self.arc(c, end));
                if near >= removal - EPS {
                    break;
                }
                // Two insertions put `end` next to `c`: between (c, succ c) and (pred c, c).
                for after in [true, false] {
                    let (x, y) = if after { (c, self.succ(c)) } else { (self.pred(c), c) };
                    if in_seg(self, x) || in_seg(self, y) {
                        continue;
                    }
                    // Orientation: `end` must touch `c`.
                    let forward = (end == f) == after;
                    let (first, last, inner) =
                        if forward { (f, l, fwd_in) } else { (l, f, rev_in) };
                    let added = self.arc(x, first) + inner + self.arc(last, y);
                    let delta = added - self.arc(x, y) - removal - fwd_in;
                    if delta < -EPS {
                        self.move_segment(s, len, x, forward);
                        for v in [pf, f, l, nl, x, y] {
                            self.activate(v);
                        }
                        self.s.moves.1 += 1;
                        return true;
                    }
                }
            }
            if len == 1 {
                break; // f == l
            }
        }
        false
    }

    /// Moves `t[s..s+len]` to just after node `x` (outside the segment), reversed if not
    /// `forward`.
    fn move_segment(&mut self, s: usize, len: usize, x: u32, forward: bool) {
        let m = self.m();
        let mut buf = std::mem::take(&mut self.s.buf);
        buf.clear();
        // Walk the rest of the tour from the node after the segment.
        for q in 0..m - len {
            let v = self.at(s + len + q);
            buf.push(v);
            if v == x {
                if forward {
                    buf.extend((0..len).map(|r| self.at(s + r)));
                } else {
                    buf.extend((0..len).rev().map(|r| self.at(s + r)));
                }
            }
        }
        self.t.copy_from_slice(&buf);
        self.s.buf = buf;
        self.index();
    }
}
