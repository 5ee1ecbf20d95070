//! Edge sets: our variant reading of the paper's discrete operators (§5.2), used by
//! [GC-PSO](super::gcpso) with [`Operators::Edges`](super::gcpso::Operators::Edges)
//! ([`Algorithm::GcPsoEdges`](super::Algorithm::GcPsoEdges)). The default reading is the
//! swap sequences of [`super::swap`].
//!
//! §5.2 calls a velocity "a set of particle exchange order" (the swap sequences of
//! [`super::swap`]) but defines `+` as "the union of two edge sets", `−` as "the difference set
//! of individual optimal position and the current position", and says the operators include
//! "the rule of particle crossover". Read on edges:
//!
//! - a **position** is a closed tour, seen as the set of its `n` undirected edges;
//! - a **velocity** is a sequence of edges `(a, b)` ([`EdgeSet`]);
//! - `a − b` ([`difference`]) is the set difference: the edges of tour `a` that tour `b`
//!   lacks (in either direction), in `a`'s order;
//! - `c · v` keeps each edge independently with probability `min(1, |c|)`
//!   ([`super::swap::scale_into`], the same rule as for swaps) and `+` is the union: the
//!   edges in order, each once ([`union_in_place`]);
//! - `x ⊕ v` ([`rebuild`]) is a crossover of `v` with `x`, of our design (the paper gives no
//!   rule for it): `x` itself if it already has every edge of `v`; otherwise the tour rebuilt
//!   from the anchor, each next node taken, in this order of preference, along an edge of `v`
//!   (the first such edge in `v`'s order), along an edge of `x` (its successor, then its
//!   predecessor), or as the next node not yet placed after it in `x`'s cyclic order. Each
//!   edge of `v` that is taken exchanges `x`'s order at that node; no cost or distance is
//!   consulted.
//!
//! **Directions.** Where the problem is symmetric ([`Problem::is_symmetric`]: closed tours
//! over symmetric costs) edges are undirected, so a tour and its reversal are one position.
//! Elsewhere — asymmetric costs, open paths such as the cell's sequencing — an edge is the arc
//! `a → b`: the difference keeps the arcs the current tour lacks in that direction, and the
//! rebuild follows only `v`'s arcs out of a node and `x`'s successor (not its predecessor).
//!
//! [`Problem::is_symmetric`]: super::Problem::is_symmetric
//!
//! Tried and dropped while choosing (`x ⊕ v` as one exchange per missing edge of `v`: `b`
//! swapped into the place of `a`'s successor, which breaks up to four edges, or the inversion
//! that makes them neighbours, which breaks two): the paper setting's mean on eil51 was 1096
//! (swaps) or 900 (inversions) against 652 for the rebuild (10 runs, seeds 0–9).

use super::rng::{Rng, below};

/// A velocity on edges: edges `(a, b)` between nodes, in order (arcs `a → b` where the
/// problem is not symmetric).
pub type EdgeSet = Vec<(u32, u32)>;

const NIL: u32 = u32::MAX;

/// Buffers for [`difference`], [`union_in_place`] and [`rebuild`], reused across calls.
#[derive(Clone, Debug, Default)]
pub struct EdgeScratch {
    pos: Vec<u32>,
    head: Vec<u32>,
    next: Vec<u32>,
    to: Vec<u32>,
    placed: Vec<bool>,
    skip: Vec<u32>,
    out: Vec<u32>,
}

impl EdgeScratch {
    /// Empties the adjacency lists over nodes `0..n`.
    fn clear_lists(&mut self, n: usize) {
        self.head.clear();
        self.head.resize(n, NIL);
        self.next.clear();
        self.to.clear();
    }

    /// Puts `b` at the front of `a`'s list and, unless `directed`, `a` at the front of `b`'s.
    fn push_edge(&mut self, a: u32, b: u32, directed: bool) {
        let arcs: &[(u32, u32)] = if directed { &[(a, b)] } else { &[(a, b), (b, a)] };
        for &(p, q) in arcs {
            self.to.push(q);
            self.next.push(self.head[p as usize]);
            self.head[p as usize] = (self.to.len() - 1) as u32;
        }
    }

    /// Whether `b` is in `a`'s list.
    fn listed(&self, a: u32, b: u32) -> bool {
        let mut e = self.head[a as usize];
        while e != NIL {
            if self.to[e as usize] == b {
                return true;
            }
            e = self.next[e as usize];
        }
        false
    }

    /// Adjacency lists of `v` over nodes `0..n`, each in `v`'s order (pushed back to front,
    /// read front first); `directed`: only the arcs out of each node.
    fn lists(&mut self, n: usize, v: &[(u32, u32)], directed: bool) {
        self.clear_lists(n);
        for &(a, b) in v.iter().rev() {
            self.push_edge(a, b, directed);
        }
    }
}

/// `+` on edge sets: keeps the first copy of each edge of `v` (undirected, or arcs if
/// `directed`), in order, and drops later copies (and loops `(a, a)`). Nodes must be `< n`.
pub fn union_in_place(v: &mut EdgeSet, n: usize, directed: bool, s: &mut EdgeScratch) {
    s.clear_lists(n);
    v.retain(|&(a, b)| {
        if a == b || s.listed(a, b) {
            return false;
        }
        s.push_edge(a, b, directed);
        true
    });
}

/// Fills `pos` with the positions of `x` (`pos[x[p]] = p`).
fn positions(x: &[u32], pos: &mut Vec<u32>) {
    pos.clear();
    pos.resize(x.len(), 0);
    for (p, &v) in x.iter().enumerate() {
        pos[v as usize] = p as u32;
    }
}

/// Whether `b` follows `a` in the closed tour of positions `pos` or, unless `directed`,
/// precedes it.
#[inline]
fn adjacent(pos: &[u32], a: u32, b: u32, directed: bool) -> bool {
    let n = pos.len();
    if directed {
        return (pos[a as usize] as usize + 1) % n == pos[b as usize] as usize;
    }
    let d = (pos[a as usize] as usize + n - pos[b as usize] as usize) % n;
    d == 1 || d == n - 1
}

/// `target − current`: appends to `out` every edge `(target[i], target[i + 1])` of the closed
/// tour `target` (the last one back to `target[0]`) that `current` lacks in either direction,
/// or, if `directed`, as that arc. Both are permutations of the same nodes `0..n`; nothing is
/// appended for `n < 3`.
pub fn difference(
    target: &[u32],
    current: &[u32],
    directed: bool,
    s: &mut EdgeScratch,
    out: &mut EdgeSet,
) {
    let n = current.len();
    debug_assert_eq!(target.len(), n, "tours of different sizes");
    if n < 3 || target.len() != n {
        return;
    }
    positions(current, &mut s.pos);
    for i in 0..n {
        let (a, b) = (target[i], target[(i + 1) % n]);
        if !adjacent(&s.pos, a, b, directed) {
            out.push((a, b));
        }
    }
}

/// `x ⊕ v`: `x` unchanged if it already has every edge of `v` (in either direction, or as that
/// arc if `directed`); otherwise `x` rebuilt in place from `x[0]` (the anchor stays first),
/// each next node taken along the first edge of `v` to a node not yet placed (if `directed`,
/// an arc out of the current node), else `x`'s successor, else (unless `directed`) `x`'s
/// predecessor, else the first node not yet placed after it in `x`'s cyclic order. `x` must be
/// a permutation of `0..n` (checked in debug builds); `v`'s nodes must be `< n`. Tours of fewer
/// than three nodes are left as they are.
pub fn rebuild(x: &mut [u32], v: &[(u32, u32)], directed: bool, s: &mut EdgeScratch) {
    let n = x.len();
    debug_assert!(super::is_permutation(x, n), "not a permutation of 0..{n}");
    if n < 3 || v.is_empty() {
        return;
    }
    positions(x, &mut s.pos);
    if v.iter().all(|&(a, b)| a == b || adjacent(&s.pos, a, b, directed)) {
        return;
    }
    s.lists(n, v, directed);
    s.placed.clear();
    s.placed.resize(n, false);
    // skip[q] == q: position q's node is not placed yet; else a position at or after q
    // (cyclically) from which to look further (path-halving, as in union–find).
    s.skip.clear();
    s.skip.extend(0..n as u32);
    let place = |s: &mut EdgeScratch, node: u32| {
        s.placed[node as usize] = true;
        let q = s.pos[node as usize] as usize;
        s.skip[q] = ((q + 1) % n) as u32;
        s.out.push(node);
    };
    s.out.clear();
    place(s, x[0]);
    while s.out.len() < n {
        let c = s.out[s.out.len() - 1] as usize;
        let mut pick = NIL;
        let mut e = s.head[c];
        while e != NIL {
            let u = s.to[e as usize];
            if !s.placed[u as usize] {
                pick = u;
                break;
            }
            e = s.next[e as usize];
        }
        if pick == NIL {
            let pc = s.pos[c] as usize;
            let (succ, pred) = (x[(pc + 1) % n], x[(pc + n - 1) % n]);
            pick = if !s.placed[succ as usize] {
                succ
            } else if !directed && !s.placed[pred as usize] {
                pred
            } else {
                // The first unplaced position after pc: some position is unplaced.
                let mut q = (pc + 1) % n;
                while s.skip[q] as usize != q {
                    let up = s.skip[q] as usize;
                    s.skip[q] = s.skip[up];
                    q = up;
                }
                x[q]
            };
        }
        place(s, pick);
    }
    x.copy_from_slice(&s.out);
}

/// A random edge velocity: `len` edges between distinct nodes of `0..n` (empty if `n < 3`).
pub fn random_edges(rng: &mut Rng, n: usize, len: usize) -> EdgeSet {
    if n < 3 {
        return Vec::new();
    }
    (0..len)
        .map(|_| {
            let a = below(rng, 0, n);
            let mut b = below(rng, 0, n - 1);
            if b >= a {
                b += 1;
            }
            (a as u32, b as u32)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::is_permutation;
    use super::super::rng::{random_tour, seeded};
    use super::*;

    /// A tour's edges, sorted: arcs if `directed`, else each as (smaller, larger).
    fn edges_of(t: &[u32], directed: bool) -> Vec<(u32, u32)> {
        let n = t.len();
        let mut e: Vec<_> = (0..n)
            .map(|i| {
                let (a, b) = (t[i], t[(i + 1) % n]);
                if directed { (a, b) } else { (a.min(b), a.max(b)) }
            })
            .collect();
        e.sort_unstable();
        e
    }

    #[test]
    fn the_difference_is_the_targets_edges_the_current_tour_lacks() {
        let current = [0, 1, 2, 3, 4, 5];
        let target = [0, 2, 1, 3, 4, 5]; // edges 0-2, 2-1, 1-3, 3-4, 4-5, 5-0
        let mut s = EdgeScratch::default();
        let mut d = Vec::new();
        difference(&target, &current, false, &mut s, &mut d);
        assert_eq!(d, vec![(0, 2), (1, 3)]);
        // As arcs, 2 → 1 is missing too (the current tour has 1 → 2).
        d.clear();
        difference(&target, &current, true, &mut s, &mut d);
        assert_eq!(d, vec![(0, 2), (2, 1), (1, 3)]);
        // A tour and its reversal have the same edges, and none of the same arcs.
        d.clear();
        difference(&[0, 5, 4, 3, 2, 1], &current, false, &mut s, &mut d);
        assert!(d.is_empty(), "{d:?}");
        d.clear();
        difference(&[0, 5, 4, 3, 2, 1], &current, true, &mut s, &mut d);
        assert_eq!(d.len(), 6, "{d:?}");
    }

    #[test]
    fn the_difference_matches_the_edge_sets_on_random_tours() {
        let mut rng = seeded(5);
        let mut s = EdgeScratch::default();
        for directed in [false, true] {
            for n in [3, 4, 5, 17, 60] {
                for _ in 0..50 {
                    let target = random_tour(&mut rng, n, 0);
                    let current = random_tour(&mut rng, n, 0);
                    let mut d = Vec::new();
                    difference(&target, &current, directed, &mut s, &mut d);
                    let mut got: Vec<_> = d
                        .iter()
                        .map(|&(a, b)| if directed { (a, b) } else { (a.min(b), a.max(b)) })
                        .collect();
                    got.sort_unstable();
                    let mine = edges_of(&current, directed);
                    let want: Vec<_> = edges_of(&target, directed)
                        .into_iter()
                        .filter(|e| !mine.contains(e))
                        .collect();
                    assert_eq!(got, want, "n {n}, directed {directed}");
                }
            }
        }
    }

    #[test]
    fn rebuilding_from_all_the_targets_edges_gives_the_target() {
        let mut rng = seeded(7);
        let mut s = EdgeScratch::default();
        for directed in [false, true] {
            for n in [4, 5, 17, 60] {
                for _ in 0..50 {
                    let target = random_tour(&mut rng, n, 0);
                    let mut x = random_tour(&mut rng, n, 0);
                    // Every edge of the target in the velocity: each step can follow it.
                    let v: Vec<_> = (0..n).map(|i| (target[i], target[(i + 1) % n])).collect();
                    rebuild(&mut x, &v, directed, &mut s);
                    assert!(is_permutation(&x, n));
                    assert_eq!(x[0], 0);
                    if directed {
                        assert_eq!(x, target, "n {n}: the arcs give the tour itself");
                    } else {
                        assert_eq!(edges_of(&x, false), edges_of(&target, false), "n {n}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_union_keeps_each_edge_once_in_order() {
        let mut s = EdgeScratch::default();
        let mut v = vec![(1, 2), (3, 4), (2, 1), (5, 5), (4, 3), (1, 3), (1, 2)];
        union_in_place(&mut v, 6, false, &mut s);
        assert_eq!(v, vec![(1, 2), (3, 4), (1, 3)]);
        // As arcs, 2 → 1 and 4 → 3 are other edges.
        let mut v = vec![(1, 2), (3, 4), (2, 1), (5, 5), (4, 3), (1, 3), (1, 2)];
        union_in_place(&mut v, 6, true, &mut s);
        assert_eq!(v, vec![(1, 2), (3, 4), (2, 1), (4, 3), (1, 3)]);
    }

    /// Checks each step of a rebuild against the rule, independently of [`rebuild`]'s loop.
    fn follows_the_rule(
        before: &[u32],
        v: &[(u32, u32)],
        directed: bool,
        after: &[u32],
    ) -> Result<(), String> {
        let n = before.len();
        let at = |t: &[u32], node: u32| t.iter().position(|&u| u == node).unwrap();
        let has = |a: u32, b: u32| {
            let (pa, pb) = (at(before, a), at(before, b));
            (pa + 1) % n == pb || (!directed && (pb + 1) % n == pa)
        };
        if n < 3 || v.iter().all(|&(a, b)| a == b || has(a, b)) {
            return if after == before { Ok(()) } else { Err("changed, with nothing new".into()) };
        }
        let mut placed = vec![false; n];
        placed[after[0] as usize] = true;
        for k in 1..n {
            let (c, got) = (after[k - 1], after[k]);
            let along_v = v.iter().find_map(|&(a, b)| {
                let other = if a == c {
                    b
                } else if b == c && !directed {
                    a
                } else {
                    return None;
                };
                (!placed[other as usize]).then_some(other)
            });
            let pc = at(before, c);
            let (succ, pred) = (before[(pc + 1) % n], before[(pc + n - 1) % n]);
            let want = along_v
                .or((!placed[succ as usize]).then_some(succ))
                .or((!directed && !placed[pred as usize]).then_some(pred))
                .unwrap_or_else(|| {
                    (1..n).map(|d| before[(pc + d) % n]).find(|&u| !placed[u as usize]).unwrap()
                });
            if got != want {
                return Err(format!("step {k} from {c}: took {got}, the rule says {want}"));
            }
            placed[got as usize] = true;
        }
        Ok(())
    }

    #[test]
    fn rebuild_follows_the_rule_and_keeps_the_anchor_first() {
        let mut rng = seeded(11);
        let mut s = EdgeScratch::default();
        for directed in [false, true] {
            for n in [3, 4, 9, 51, 200] {
                for _ in 0..100 {
                    let anchor = below(&mut rng, 0, n) as u32;
                    let mut x = random_tour(&mut rng, n, anchor);
                    let before = x.clone();
                    let len = below(&mut rng, 1, 2 * n);
                    let v = random_edges(&mut rng, n, len);
                    rebuild(&mut x, &v, directed, &mut s);
                    assert!(is_permutation(&x, n));
                    assert_eq!(x[0], anchor);
                    follows_the_rule(&before, &v, directed, &x).unwrap();
                }
            }
        }
        // An empty velocity changes nothing.
        let mut x = vec![0, 3, 1, 2, 4];
        rebuild(&mut x, &[], false, &mut s);
        assert_eq!(x, vec![0, 3, 1, 2, 4]);
    }

    #[test]
    fn an_edge_of_the_velocity_is_taken_where_both_ends_are_free() {
        let mut s = EdgeScratch::default();
        /// A velocity, directed, the tour rebuilt from `0..8`, and why.
        type Case<'a> = (&'a [(u32, u32)], bool, [u32; 8], &'a str);
        let cases: [Case; 5] = [
            (
                &[(1, 5)],
                false,
                [0, 1, 5, 6, 7, 2, 3, 4],
                "0's successor 1, the edge 1–5, 5's successor 6, then 7, whose successor (0) \
                 and predecessor (6) are placed: the first unplaced after 7 is 2",
            ),
            (
                &[(1, 7)],
                false,
                [0, 1, 7, 6, 5, 4, 3, 2],
                "the predecessor when the successor is placed: 7's successor 0 is, so 6",
            ),
            (
                &[(1, 7)],
                true,
                [0, 1, 7, 2, 3, 4, 5, 6],
                "as an arc, no predecessor step: after 7 the first unplaced after it, 2",
            ),
            (&[(5, 1)], true, [0, 1, 2, 3, 4, 5, 6, 7], "an arc is followed only forwards"),
            (
                &[(0, 7), (3, 2)],
                false,
                [0, 1, 2, 3, 4, 5, 6, 7],
                "edges the tour has change nothing, not even the direction",
            ),
        ];
        for (v, directed, want, why) in cases {
            let mut x: Vec<u32> = (0..8).collect();
            rebuild(&mut x, v, directed, &mut s);
            assert_eq!(x, want, "{v:?}, directed {directed}: {why}");
        }
    }
}
