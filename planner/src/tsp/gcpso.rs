//! The paper's discrete group-competition PSO (GC-PSO, §5.1–5.2).
//!
//! # The algorithm
//!
//! A swarm of `pop` particles, each a canonical tour `x` with a velocity `v` (a swap sequence,
//! [`super::swap`]; or an edge set in our variant, choice 10) and a personal best `p`. Every
//! `G = 10` iterations (and at the start) the swarm is **regrouped**: particles are ranked by
//! fitness, the best 20 % become *leaders*, and each remaining particle (a *follower*) joins a
//! leader drawn uniformly at random, so groups have varying sizes (some leader may have none). Each
//! iteration, with inertia `ω = 0.9 · (0.4 / 0.9)^(t / (T − 1))` decaying exponentially from 0.9 to
//! 0.4:
//!
//! - a **leader** `i` (eq. 12, 13) draws another leader `k`, sets σ² by eq. (7)
//!   (`1` if `f_i < f_k`, else `exp((f_k − f_i) / |f_i + ε|)`), and moves by
//!   `v ← ω·v + v·N(0, σ²)`, `x ← x ⊕ v`;
//! - a **follower** `i` of leader `j₁` draws a leader `j₂` of another group and moves by
//!   eq. (14), (15): `v ← ω·v + s₁·r₁·(p_{j₁} − x_i) + s₂·r₂·(p_{j₂} − x_i)`, `x ← x ⊕ v`, with
//!   `r₁, r₂ ~ U[0, 1)` and the competition coefficients of eq. (10).
//!
//! # Interpretation choices (where §5 is ambiguous)
//!
//! 1. **Scaling a swap sequence by a real `c`** keeps each swap independently with
//!    probability `min(1, |c|)`, in order ([`super::swap::scale_into`]; Wang et al. 2003 keep swaps
//!    with probability α ∈ [0, 1]). The sign of the Gaussian factor is dropped: a set of
//!    swaps has no useful opposite direction.
//! 2. **`+` is the union** of swap sequences (§5.2). For the leader, `ω·v + v·N` scales the
//!    *same* sequence twice, so their union keeps each swap of `v` that either draw keeps
//!    ([`super::swap::scale_union_into`]); the velocity therefore never grows, and shrinks at a rate
//!    set by ω and σ — the discrete counterpart of the continuous leader's decaying random
//!    walk. For the follower the three terms are different sequences and are concatenated.
//! 3. **The differences in eq. (9)/(14)** are written `v_{j₁} − v_i` in the paper, but §5.2
//!    defines `−` as "the difference set of individual optimal position and the current
//!    position", and the text says followers move *towards* leaders. So `v_{j} − v_i` is
//!    read as `p_j − x_i`: the swap sequence that turns the follower's current tour into the
//!    leader's best tour ([`super::swap::difference`]).
//! 4. **Which fitness**: a leader stands for its personal best (it leads because of it): the
//!    ranking, σ² and the leaders' side of eq. (10) use personal-best fitness; a follower's
//!    `f_i` is the fitness of its current tour.
//! 5. **Normalised s₂**: eq. (10)'s `s₂ = exp(f_{j₂} − f_i)` overflows on raw tour lengths
//!    (and depends on their unit). It is computed as `exp((f_{j₂} − f_i) / f*)` with `f*` the
//!    swarm's best personal-best fitness at the start of the iteration, making it scale-free
//!    like s₁ and σ².
//!    `s₁ = exp((f_i − f_{j₁}) / (|f_i| + ε))` is as published. ε = 1e-12.
//! 6. **Velocity clamp** (Clerc's v_max): a follower's velocity longer than `n` swaps keeps a
//!    uniformly random `n` of them, in order ([`super::swap::clamp`]; any two tours differ by at
//!    most `n − 1` swaps, so a longer sequence only adds noise, and subsampling keeps each
//!    term's share as rescaling a continuous velocity would). Initial velocities are random
//!    swap sequences of uniform length in `1..=n`.
//! 7. **Update order**: leaders move first, then followers, each against the leaders' current
//!    personal bests (asynchronous within an iteration).
//! 8. **Canonical tours**: position 0 holds the problem's anchor node and no swap touches it
//!    (see [`super`]); otherwise rotations of one tour would look far apart.
//! 9. **A follower's attraction terms are partial moves** (rather than scaled by choice 1 with
//!    both differences taken from the tour before the move).
//!    The swaps of a difference `p_j − x` depend on each other (the greedy sequence fixes one
//!    position after another), so a random subset of them (choice 1) is not part of the way
//!    to `p_j` but a scramble; and a difference taken from the tour before the move no longer
//!    leads to `p_j` once other swaps ran first. So `s·r·(p_j − x)` is applied as the first
//!    ⌊s·r·|d| + u⌋ swaps (u ~ U[0, 1); Clerc 2004 scales a velocity by truncating it) of
//!    d = p_j − x with `x` the follower's tour at that point: the inertia term first (choice
//!    1, unchanged), then the pull of its own leader, then the other leader's. The velocity
//!    kept for the next inertia is what was applied, clamped (choice 6). Measured when
//!    choosing (10 runs each, local search off, mean tour): eil51 1249.9 → 947.4, berlin52
//!    22277 → 16921, eil76 2009 → 1534; on, eil76 538.2 → 538.0; the default cell's plan,
//!    seeds 1–4: 21.48 / 21.56 / 23.06 / 21.51 s → 21.57 / 21.44 / 21.38 / 21.81 s. Prefixes
//!    for the inertia term too helped the paper's setting more (eil51 732) but made every one
//!    of those cell plans about 1 s slower, so the inertia stays choice 1.
//! 10. **An edge-set variant** ([`Operators::Edges`], [`super::edges`]; the default, the
//!     swap reading, is [`Operators::Swaps`], choices 1–9). §5.2 calls a velocity "a set of
//!     particle exchange order" and `⊕` the conduct of those exchanges, which is the swap
//!     reading; but it also defines `+` as "the union of two edge sets", `−` as a "difference
//!     set" of two positions, and says the operators carry "the rule of particle crossover".
//!     The variant takes that side: a position is its tour's edge set, `p_j − x` the edges of
//!     `p_j` that `x` lacks, `c·` keeps each edge with probability `min(1, |c|)` (choice 1's
//!     rule), `+` the union (each edge once, in order), and `x ⊕ v` a crossover **of our
//!     design** that rebuilds the tour from the anchor along `v`'s edges where it can, then
//!     along `x`'s own, then in `x`'s order (no distance is consulted; a tour with every edge
//!     of `v` stays as it is). The paper describes no such rebuild and no fall-backs. The
//!     follower takes both pulls of eq. (14) against its tour before the move, as written,
//!     and is rebuilt once from the union, whose order is the equation's (inertia, own
//!     leader, other leader): where two edges compete for a node, the earlier term wins. The
//!     velocity kept for the next inertia is that clamped union, edges the rebuild could not
//!     take included. Choices 1 to 7 hold with edges for swaps; initial velocities are random
//!     edge sets of uniform length in `1..=n` ([`super::edges::random_edges`]), clamped to `n`
//!     edges (a tour has `n`). New edges come only from those initial velocities and the
//!     rebuild's fall-backs. Eq. (6)'s Gaussian term is coded but nearly inert: a leader's
//!     velocity is a subset of itself, its edges are soon the leader's own, and the rebuild
//!     then leaves the tour alone, so a leader hardly moves. The rebuild was chosen over two
//!     other `⊕` on eil51, a benchmark instance (see [`super::edges`]). Measured when choosing
//!     (10 runs, seeds 0–9, local search off, mean tour): eil51 953 → 652, berlin52 16826 →
//!     10578, eil76 1540 → 1157. That was before the union kept each edge once and before a
//!     tour with every edge was left alone; `bench planner` has the final figures. Edges are
//!     arcs where the problem is not symmetric ([`Problem::is_symmetric`]). On the default
//!     cell (cellplan switched to the variant in a scratch build, seeds 1–16) its mean cell
//!     time was 0.29 s shorter than the swap reading's (21.51 against 21.80 s). The standard
//!     deviation of the paired differences was 1.0 s, so the standard error is 0.25 s: not
//!     significant. The planner keeps the swap reading, with which the runtime figures were
//!     measured.
//!
//! # Local search (the switch)
//!
//! Off: the paper. On: the initial tours and, each iteration, every **leader's** new tour are
//! improved by [`Problem::improve`] (2-opt + Or-opt, or the min-max search) before they are
//! scored; followers move and are scored as in the paper ([`Config::search_followers`]
//! searches them too). The search after a move starts only at the nodes whose tour
//! neighbours the move changed ([`Problem::improve_after`]).
//!
//! Why the leaders (chosen with the swap reading): a follower's velocity (inertia plus two position
//! differences, clamped to `n` swaps) is close to a random permutation, so searching it costs a
//! search from scratch and amounts to a random restart. A leader's velocity only shrinks (choice
//! 2), so its moves become ever smaller kicks of a local optimum, followed by local search — an
//! iterated local search per leader, kept in check by the leaders' competition and regrouping.
//! Searching the leaders costs 20 % of the searches of searching everyone, and the followers still
//! feed the leader ranking at each regrouping. Measured while choosing (eil76, population 100, 500
//! iterations, seeds 0–4): searching every particle 1.6 s per run, mean 538.0; searching the
//! leaders 0.11 s per run, mean 538.2 (optimum 538). The edge reading keeps the same rule: its
//! followers, unsearched, take edges of the leaders' searched tours, and `bench planner` finds the
//! optima of eil51 and berlin52 with it in every run.
//!
//! # Budget
//!
//! `pop` evaluations to initialise, then `pop` per iteration: `pop · (iters + 1)` in all.

use super::edges::{self, EdgeScratch, random_edges, rebuild};
use super::rng::{below, normal, random_tour, seeded, uniform};
use super::swap::{
    DiffScratch, Velocity, apply, clamp, difference, random_velocity, scale_into, scale_union_into,
};
use super::{Outcome, Params, Problem, Tracker};

/// The paper's constants; [`Config::default`] is §5's setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// Fraction of the swarm that leads (0.2: "top 20 %").
    pub leader_fraction: f64,
    /// Regrouping period in iterations (G = 10).
    pub regroup: usize,
    /// Inertia at the first iteration (0.9).
    pub omega_start: f64,
    /// Inertia at the last iteration (0.4).
    pub omega_end: f64,
    /// With the local-search switch on, whether followers' new tours are searched too (default
    /// `false`: leaders only, see the module doc).
    pub search_followers: bool,
    /// How §5.2's operators are read: on swap sequences (the default, the paper's swap reading) or
    /// on edge sets (our variant).
    pub operators: Operators,
}

/// The two readings of §5.2's discrete operators (see the module doc, choice 10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Operators {
    /// Positions and velocities as edge sets, `⊕` the crossover that rebuilds the tour
    /// ([`super::edges`]).
    Edges,
    /// Velocities as swap sequences of positions ([`super::swap`]), with choice 9's partial
    /// moves.
    Swaps,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            leader_fraction: 0.2,
            regroup: 10,
            omega_start: 0.9,
            omega_end: 0.4,
            search_followers: false,
            operators: Operators::Swaps,
        }
    }
}

/// ε of eq. (7) and (10).
const EPS: f64 = 1e-12;

/// Exponentially decaying inertia: `start` at `t = 0`, `end` at `t = iters − 1`.
pub fn inertia(t: usize, iters: usize, start: f64, end: f64) -> f64 {
    if iters <= 1 {
        return start;
    }
    start * (end / start).powf(t as f64 / (iters - 1) as f64)
}

struct Particle {
    x: Vec<u32>,
    f: f64,
    v: Velocity,
    p: Vec<u32>,
    pf: f64,
}

/// Runs GC-PSO with the paper's constants ([`Config::default`]).
pub fn run<P: Problem>(problem: &P, params: &Params) -> Outcome {
    run_with(problem, params, &Config::default())
}

/// Runs GC-PSO with explicit constants.
pub fn run_with<P: Problem>(problem: &P, params: &Params, cfg: &Config) -> Outcome {
    let n = problem.nodes();
    let anchor = problem.anchor();
    let pop = params.pop.max(2);
    let on_edges = cfg.operators == Operators::Edges;
    let directed = !problem.is_symmetric();
    let mut rng = seeded(params.seed);
    let mut tr = Tracker::new(problem, params);

    let mut swarm: Vec<Particle> = (0..pop)
        .map(|_| {
            let mut x = random_tour(&mut rng, n, anchor);
            let f = tr.eval(&mut x);
            let vlen = if n >= 3 { below(&mut rng, 1, n + 1) } else { 0 };
            let v = if on_edges {
                random_edges(&mut rng, n, vlen)
            } else {
                random_velocity(&mut rng, n, vlen)
            };
            Particle { p: x.clone(), pf: f, x, f, v }
        })
        .collect();
    tr.record();

    let n_leaders = ((cfg.leader_fraction * pop as f64).ceil() as usize).clamp(1, pop - 1);
    let mut order: Vec<usize> = (0..pop).collect();
    let mut leaders: Vec<usize> = Vec::new();
    let mut group: Vec<usize> = vec![0; pop]; // follower -> index into `leaders`
    let mut is_leader = vec![false; pop];
    let mut ds = DiffScratch::default();
    let mut es = EdgeScratch::default();
    let mut diff: Velocity = Vec::with_capacity(n);
    let mut newv: Velocity = Vec::with_capacity(3 * n);
    let mut prev: Vec<u32> = Vec::with_capacity(n);
    let regroup = cfg.regroup.max(1);

    for t in 0..params.iters {
        let omega = inertia(t, params.iters, cfg.omega_start, cfg.omega_end);
        if t % regroup == 0 {
            order.sort_by(|&a, &b| swarm[a].pf.total_cmp(&swarm[b].pf).then(a.cmp(&b)));
            leaders.clear();
            leaders.extend_from_slice(&order[..n_leaders]);
            is_leader.fill(false);
            for &l in &leaders {
                is_leader[l] = true;
            }
            for &i in &order[n_leaders..] {
                group[i] = below(&mut rng, 0, n_leaders);
            }
        }
        let f_best = swarm.iter().map(|q| q.pf).fold(f64::INFINITY, f64::min);
        let f_scale = f_best.abs().max(EPS);

        // Leaders: eq. (7), (12), (13).
        for li in 0..n_leaders {
            let i = leaders[li];
            let sigma2 = if n_leaders > 1 {
                let k = other(&mut rng, li, n_leaders);
                let (fi, fk) = (swarm[i].pf, swarm[leaders[k]].pf);
                if fi < fk { 1.0 } else { ((fk - fi) / (fi + EPS).abs()).exp() }
            } else {
                1.0
            };
            let g = normal(&mut rng, sigma2);
            newv.clear();
            scale_union_into(&swarm[i].v, omega, g, &mut rng, &mut newv);
            let q = &mut swarm[i];
            std::mem::swap(&mut q.v, &mut newv);
            prev.clone_from(&q.x);
            if on_edges {
                rebuild(&mut q.x, &q.v, directed, &mut es);
            } else {
                apply(&mut q.x, &q.v);
            }
            q.f = tr.eval_after(&mut q.x, &prev);
            if q.f < q.pf {
                q.pf = q.f;
                q.p.clone_from(&q.x);
            }
        }

        // Followers: eq. (10), (14), (15).
        for i in 0..pop {
            if is_leader[i] {
                continue;
            }
            let j1 = group[i];
            let lead1 = leaders[j1];
            let fi = swarm[i].f;
            let s1 = ((fi - swarm[lead1].pf) / (fi.abs() + EPS)).exp();
            let r1 = uniform(&mut rng);
            let mut x = std::mem::take(&mut swarm[i].x);
            prev.clone_from(&x);
            newv.clear();
            // Inertia: choice 1 (with swaps, a prefix here made the cell plans worse).
            scale_into(&swarm[i].v, omega, &mut rng, &mut newv);
            if !on_edges {
                apply(&mut x, &newv);
            }
            // The pull `c·(target − x)`. Edges (choice 10): against the tour before the
            // move, rebuilt once at the end. Swaps (choice 9): a share c of the way from
            // where the follower is now, the first ⌊c·|d| + u⌋ swaps of d = target − x (u
            // uniform, so the expected share is c), each putting one more position in place.
            let mut pull = |target: &[u32], c: f64, x: &mut Vec<u32>, rng: &mut _| {
                diff.clear();
                if on_edges {
                    edges::difference(target, x, directed, &mut es, &mut diff);
                    scale_into(&diff, c, rng, &mut newv);
                } else {
                    difference(target, x, &mut ds, &mut diff);
                    let want = super::swap::keep_probability(c) * diff.len() as f64;
                    let k = ((want + uniform(rng)).floor() as usize).min(diff.len());
                    apply(x, &diff[..k]);
                    newv.extend_from_slice(&diff[..k]);
                }
            };
            pull(&swarm[lead1].p, s1 * r1, &mut x, &mut rng);
            if n_leaders > 1 {
                let lead2 = leaders[other(&mut rng, j1, n_leaders)];
                let s2 = ((swarm[lead2].pf - fi) / f_scale).exp();
                let r2 = uniform(&mut rng);
                pull(&swarm[lead2].p, s2 * r2, &mut x, &mut rng);
            }
            if on_edges {
                edges::union_in_place(&mut newv, n, directed, &mut es);
            }
            clamp(&mut newv, n, &mut rng);
            if on_edges {
                rebuild(&mut x, &newv, directed, &mut es);
            }
            let q = &mut swarm[i];
            q.x = x;
            std::mem::swap(&mut q.v, &mut newv);
            q.f = if cfg.search_followers {
                tr.eval_after(&mut q.x, &prev)
            } else {
                tr.eval_with(&mut q.x, false)
            };
            if q.f < q.pf {
                q.pf = q.f;
                q.p.clone_from(&q.x);
            }
        }
        tr.record();
    }
    tr.finish()
}

/// A uniform index in `0..count` other than `not` (`count ≥ 2`).
fn other(rng: &mut super::rng::Rng, not: usize, count: usize) -> usize {
    let k = below(rng, 0, count - 1);
    if k >= not { k + 1 } else { k }
}
