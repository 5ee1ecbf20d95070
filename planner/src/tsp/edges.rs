//! Edge sets: the second reading of the paper's discrete operators (§5.2), used by
//! [GC-PSO](super::gcpso) with [`Operators::Edges`](super::gcpso::Operators::Edges).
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
//!   ([`super::swap::scale_into`], the same rule as for swaps) and `+` concatenates (a
//!   repeated edge changes nothing);
//! - `x ⊕ v` ([`rebuild`]) is the crossover of `v` with `x`: the tour is rebuilt from the
//!   anchor, each next node taken, in this order of preference, along an edge of `v` (the
//!   first such edge in `v`'s order), along an edge of `x` (its successor, then its
//!   predecessor), or as the next node not yet placed in `x`'s order. Each edge of `v` that is
//!   taken exchanges `x`'s order at that node; no cost or distance is consulted.
//!
//! Tried and dropped while choosing (`x ⊕ v` as one exchange per missing edge of `v`, `b`
//! swapped into the place of `a`'s successor, or the inversion that makes them neighbours): each
//! exchange breaks up to four edges, and the paper setting's mean on eil51 was 1096 (swaps) or
//! 900 (inversions) against 652 for the rebuild (10 runs).

use super::rng::{Rng, below};

/// A velocity on edges: undirected edges `(a, b)` between nodes, in order.
pub type EdgeSet = Vec<(u32, u32)>;

const NIL: u32 = u32::MAX;

/// Buffers for [`difference`] and [`rebuild`], reused across calls.
#[derive(Clone, Debug, Default)]
pub struct EdgeScratch {
    pos: Vec<u32>,
    head: Vec<u32>,
    next: Vec<u32>,
    to: Vec<u32>,
    placed: Vec<bool>,
    out: Vec<u32>,
}

/// Fills `pos` with the positions of `x` (`pos[x[p]] = p`).
fn positions(x: &[u32], pos: &mut Vec<u32>) {
    pos.clear();
    pos.resize(x.len(), 0);
    for (p, &v) in x.iter().enumerate() {
        pos[v as usize] = p as u32;
    }
}

/// Whether `a` and `b` are neighbours, either way round, in the closed tour of positions `pos`.
#[inline]
fn adjacent(pos: &[u32], a: u32, b: u32) -> bool {
    let n = pos.len();
    let d = (pos[a as usize] as usize + n - pos[b as usize] as usize) % n;
    d == 1 || d == n - 1
}

/// `target − current`: appends to `out` every edge `(target[i], target[i + 1])` of the closed
/// tour `target` (the last one back to `target[0]`) that `current` lacks in either direction.
/// Both are permutations of the same nodes `0..n`; nothing is appended for `n < 3`.
pub fn difference(target: &[u32], current: &[u32], s: &mut EdgeScratch, out: &mut EdgeSet) {
    let n = current.len();
    if n < 3 || target.len() != n {
        return;
    }
    positions(current, &mut s.pos);
    for i in 0..n {
        let (a, b) = (target[i], target[(i + 1) % n]);
        if !adjacent(&s.pos, a, b) {
            out.push((a, b));
        }
    }
}

/// `x ⊕ v`: rebuilds `x` in place from `x[0]` (the anchor stays first), taking each next node
/// along the first edge of `v` to a node not yet placed, else `x`'s successor, else `x`'s
/// predecessor, else the first node not yet placed after it in `x`'s cyclic order. The result
/// is a permutation of `x`'s nodes (`0..n`); an empty `v` leaves `x` as it is.
pub fn rebuild(x: &mut [u32], v: &[(u32, u32)], s: &mut EdgeScratch) {
    let n = x.len();
    if n < 4 || v.is_empty() {
        return;
    }
    // Adjacency lists of `v`, each in `v`'s order: pushed back to front, read front first.
    s.head.clear();
    s.head.resize(n, NIL);
    s.next.clear();
    s.to.clear();
    for &(a, b) in v.iter().rev() {
        for (p, q) in [(b, a), (a, b)] {
            s.to.push(q);
            s.next.push(s.head[p as usize]);
            s.head[p as usize] = (s.to.len() - 1) as u32;
        }
    }
    positions(x, &mut s.pos);
    s.placed.clear();
    s.placed.resize(n, false);
    s.out.clear();
    s.out.push(x[0]);
    s.placed[x[0] as usize] = true;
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
            } else if !s.placed[pred as usize] {
                pred
            } else {
                let mut q = (pc + 1) % n;
                while s.placed[x[q] as usize] {
                    q = (q + 1) % n;
                }
                x[q]
            };
        }
        s.placed[pick as usize] = true;
        s.out.push(pick);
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

    fn edges_of(t: &[u32]) -> Vec<(u32, u32)> {
        let n = t.len();
        let mut e: Vec<_> = (0..n)
            .map(|i| {
                let (a, b) = (t[i], t[(i + 1) % n]);
                (a.min(b), a.max(b))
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
        difference(&target, &current, &mut s, &mut d);
        assert_eq!(d, vec![(0, 2), (1, 3)]);
        // A tour and its reversal have the same edges.
        d.clear();
        difference(&[0, 5, 4, 3, 2, 1], &current, &mut s, &mut d);
        assert!(d.is_empty(), "{d:?}");
    }

    #[test]
    fn rebuilding_from_all_the_targets_edges_gives_the_target() {
        let mut rng = seeded(7);
        let mut s = EdgeScratch::default();
        for n in [4, 5, 17, 60] {
            for _ in 0..50 {
                let target = random_tour(&mut rng, n, 0);
                let mut x = random_tour(&mut rng, n, 0);
                let mut d = Vec::new();
                difference(&target, &x, &mut s, &mut d);
                let missing = d.len();
                // With every missing edge in the velocity, each step can follow the target.
                let mut v = d.clone();
                v.extend(edges_of(&target).iter().filter(|e| !d.contains(e)).copied());
                rebuild(&mut x, &v, &mut s);
                assert!(is_permutation(&x, n));
                assert_eq!(x[0], 0);
                assert_eq!(edges_of(&x), edges_of(&target), "n {n}, {missing} missing");
            }
        }
    }

    /// Checks each step of a rebuild against the rule, independently of [`rebuild`]'s loop.
    fn follows_the_rule(before: &[u32], v: &[(u32, u32)], after: &[u32]) -> Result<(), String> {
        let n = before.len();
        let at = |t: &[u32], node: u32| t.iter().position(|&u| u == node).unwrap();
        let mut placed = vec![false; n];
        placed[after[0] as usize] = true;
        for k in 1..n {
            let (c, got) = (after[k - 1], after[k]);
            let along_v = v.iter().find_map(|&(a, b)| {
                let other = if a == c {
                    b
                } else if b == c {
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
                .or((!placed[pred as usize]).then_some(pred))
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
        for n in [4, 9, 51] {
            for _ in 0..100 {
                let anchor = below(&mut rng, 0, n) as u32;
                let mut x = random_tour(&mut rng, n, anchor);
                let before = x.clone();
                let len = below(&mut rng, 1, 2 * n);
                let v = random_edges(&mut rng, n, len);
                rebuild(&mut x, &v, &mut s);
                assert!(is_permutation(&x, n));
                assert_eq!(x[0], anchor);
                follows_the_rule(&before, &v, &x).unwrap();
            }
        }
        // An empty velocity changes nothing.
        let mut x = vec![0, 3, 1, 2, 4];
        rebuild(&mut x, &[], &mut s);
        assert_eq!(x, vec![0, 3, 1, 2, 4]);
    }

    #[test]
    fn an_edge_of_the_velocity_is_taken_where_both_ends_are_free() {
        let mut s = EdgeScratch::default();
        let mut x = vec![0, 1, 2, 3, 4, 5, 6, 7];
        rebuild(&mut x, &[(1, 5)], &mut s);
        // From 0: 0's own successor 1, then the velocity's edge 1–5, then 5's successor 6.
        assert_eq!(&x[..4], &[0, 1, 5, 6]);
        assert!(is_permutation(&x, 8));
    }
}
