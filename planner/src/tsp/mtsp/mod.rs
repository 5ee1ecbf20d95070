//! `m` salesmen, min-max (mTSPLib): every tour is closed through the depot (node 0), every
//! other node is visited by exactly one tour, and the longest tour is minimised; among equally
//! long longest tours, the smaller total length is better. `m` runs from 1 to [`MAX_SALESMEN`].
//!
//! # Algorithm: hybrid genetic search with a min-max split
//!
//! [`MinMaxM::solve`] is a memetic algorithm after Prins (2004) and Vidal et al.'s hybrid
//! genetic search (2012), with the objective and the split made min-max:
//!
//! - **Chromosome**: a *giant tour*, the customers (nodes `1..n`) in one order. Its
//!   **split** ([`MinMaxM::split`]) is a dynamic programme over the cut points that cuts it
//!   into at most `m` consecutive pieces, each closed through the depot, with the shortest
//!   longest piece (ties: the smaller total), O(m n²). It is exact for the longest piece when
//!   the cost satisfies the triangle inequality (Euclidean costs do): a piece then only grows
//!   as it starts earlier, which prunes the programme.
//! - **Education** (local search, [`MinMaxM::improve`]): 2-opt + Or-opt inside each tour
//!   ([`super::local_search`]) and moves between two tours, each creating an arc between a
//!   node and one of its [`MTSP_NEIGHBOURS`] nearest neighbours (or the depot): **relocate** a
//!   segment of 1–3 nodes in either orientation, **exchange** two nodes, **2-opt\*** (the tours
//!   trade their tails) and its reversing form (head against head, tail against tail). Moves
//!   focused on the longest tour are not restricted to neighbours: each of its nodes is
//!   relocated to its cheapest place in every other tour and exchanged with every other node.
//!   The first move that lowers (longest tour, total length) lexicographically is applied;
//!   after each scan the tours it changed are 2-opt'ed again. When no move helps, the tours
//!   are chained into a giant tour (each next tour entered at its end nearest the last) and
//!   split again, which crosses plateaus single moves cannot (one node too many in one of
//!   several equally long tours); the search ends when that does not help either. The
//!   customers are scanned in a seeded random order, and a node is tried again with a
//!   neighbour only once either of their tours has changed.
//! - **Population**: [`Config::pop`] individuals plus up to [`Config::offspring`] children;
//!   when full, the worst by *biased fitness* (objective rank plus diversity rank; diversity =
//!   mean broken-pairs distance to the closest few) are removed, clones first, until the
//!   population is back at its base size.
//! - **Generation**: two parents by binary tournament on biased fitness, order crossover (OX)
//!   of their giant tours (an individual's giant tour is its tours chained as above), split,
//!   education, insertion. After [`Config::restart`] generations without a better solution
//!   the population is rebuilt from new random giant tours (the best solution is kept aside);
//!   the run ends after [`Config::generations`] generations.
//!
//! A run is a pure function of the instance and the [`Config`], seed included: the same seed
//! gives the same tours on any machine (no clocks, no threads).
//!
//! # Costs
//!
//! The cost must be symmetric ([`Cost::is_symmetric`]): the moves that reverse a path rely on
//! it. An asymmetric cost, `m = 0`, `m >` [`MAX_SALESMEN`] and `m ≥ n` (fewer customers than
//! salesmen) are refused with an [`MtspError`]. A tour may be empty (the depot alone, length
//! 0); with the triangle inequality some optimum uses every salesman.

mod genetic;
mod search;

use super::Cost;
use super::local_search::Neighbours;

pub use genetic::Config;

/// The largest number of salesmen accepted.
pub const MAX_SALESMEN: usize = 16;

/// Nearest neighbours per node for the local search's moves.
pub const MTSP_NEIGHBOURS: usize = 12;

/// The depot's node index (mTSPLib: node 1).
pub const DEPOT: u32 = 0;

/// Why a min-max problem cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MtspError {
    /// The number of salesmen is out of range.
    #[error(
        "{salesmen} salesmen for {nodes} nodes: the number of salesmen must be 1..={max} and smaller than the number of nodes"
    )]
    Salesmen {
        /// The number asked for.
        salesmen: usize,
        /// The instance's nodes, depot included.
        nodes: usize,
        /// [`MAX_SALESMEN`].
        max: usize,
    },
    /// The cost is not symmetric.
    #[error("the min-max solver needs a symmetric cost (cost(a, b) == cost(b, a) for all nodes)")]
    Asymmetric,
}

/// A solution: one closed tour per salesman, each starting with the depot.
#[derive(Clone, Debug, PartialEq)]
pub struct Tours {
    /// The tours, `m` of them, each `[depot, c₁, …, c_k]` (closed back to the depot; `k` may
    /// be 0).
    pub tours: Vec<Vec<u32>>,
    /// Their closed lengths.
    pub lengths: Vec<f64>,
}

impl Tours {
    /// The objective: the longest tour (0 without tours).
    pub fn makespan(&self) -> f64 {
        self.lengths.iter().copied().fold(0.0, f64::max)
    }

    /// The total length of all tours.
    pub fn total(&self) -> f64 {
        self.lengths.iter().sum()
    }

    /// Whether the tours start at the depot and visit every other node of `0..n` exactly once.
    pub fn is_partition(&self, n: usize) -> bool {
        let mut seen = vec![false; n];
        for t in &self.tours {
            if t.first() != Some(&DEPOT) {
                return false;
            }
            for &v in &t[1..] {
                match seen.get_mut(v as usize) {
                    Some(s) if !*s && v != DEPOT => *s = true,
                    _ => return false,
                }
            }
        }
        seen.iter().skip(1).all(|&s| s)
    }
}

/// The result of [`MinMaxM::solve`].
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The best solution found.
    pub tours: Tours,
    /// Its longest tour.
    pub makespan: f64,
    /// Its total length.
    pub total: f64,
    /// Local searches run (initial individuals and children).
    pub educations: u64,
    /// The generation at which the best solution was found (0: in an initial population).
    pub found_at: usize,
}

/// The `m`-salesmen min-max problem over a symmetric cost matrix, depot node 0.
#[derive(Clone, Debug)]
pub struct MinMaxM<C> {
    cost: C,
    m: usize,
    neighbours: Neighbours,
}

impl<C: Cost> MinMaxM<C> {
    /// The problem over `cost` with `salesmen` tours.
    ///
    /// # Errors
    ///
    /// [`MtspError::Salesmen`] unless `1 <= salesmen <= MAX_SALESMEN` and
    /// `salesmen < cost.nodes()`; [`MtspError::Asymmetric`] if the cost is not symmetric.
    pub fn new(cost: C, salesmen: usize) -> Result<MinMaxM<C>, MtspError> {
        let nodes = cost.nodes();
        if salesmen == 0 || salesmen > MAX_SALESMEN || salesmen >= nodes {
            return Err(MtspError::Salesmen { salesmen, nodes, max: MAX_SALESMEN });
        }
        if !cost.is_symmetric() {
            return Err(MtspError::Asymmetric);
        }
        let neighbours = Neighbours::new(&cost, MTSP_NEIGHBOURS);
        Ok(MinMaxM { cost, m: salesmen, neighbours })
    }

    /// The cost matrix.
    pub fn cost(&self) -> &C {
        &self.cost
    }

    /// The number of salesmen.
    pub fn salesmen(&self) -> usize {
        self.m
    }

    /// The number of nodes, depot included.
    pub fn nodes(&self) -> usize {
        self.cost.nodes()
    }

    #[inline]
    fn c(&self, a: u32, b: u32) -> f64 {
        self.cost.cost(a as usize, b as usize)
    }

    /// The closed length of a tour through the depot given by its customers alone (0 if none).
    fn route_length(&self, customers: &[u32]) -> f64 {
        match (customers.first(), customers.last()) {
            (Some(&first), Some(&last)) => {
                let inner: f64 = customers.windows(2).map(|w| self.c(w[0], w[1])).sum();
                self.c(DEPOT, first) + inner + self.c(last, DEPOT)
            }
            _ => 0.0,
        }
    }

    /// Tours from the customers of each (depot prepended, lengths computed), padded with empty
    /// tours to `m`.
    fn tours_of(&self, routes: &[Vec<u32>]) -> Tours {
        let mut tours: Vec<Vec<u32>> = routes
            .iter()
            .map(|r| std::iter::once(DEPOT).chain(r.iter().copied()).collect())
            .collect();
        tours.resize(self.m.max(tours.len()), vec![DEPOT]);
        let lengths = tours.iter().map(|t| self.route_length(&t[1..])).collect();
        Tours { tours, lengths }
    }

    /// Cuts the customers of `giant` (the depot, node 0, is skipped wherever it is) into the
    /// best min-max sequence of at most `m` consecutive tours (see the module doc; exact under
    /// the triangle inequality): `m` tours, trailing ones empty if fewer are used.
    pub fn split(&self, giant: &[u32]) -> Tours {
        let cust: Vec<u32> = giant.iter().copied().filter(|&v| v != DEPOT).collect();
        self.tours_of(&self.split_routes(&cust))
    }

    /// The routes' customers as one giant tour `[depot, …]`: from the depot, each next route
    /// is the unused one with an end nearest the tour so far, entered at that end.
    fn giant_of(&self, routes: &[Vec<u32>]) -> Vec<u32> {
        let mut giant = Vec::with_capacity(self.nodes());
        giant.push(DEPOT);
        let mut used: Vec<bool> = routes.iter().map(|r| r.is_empty()).collect();
        let mut end = DEPOT;
        while let Some((k, rev)) = (0..routes.len())
            .filter(|&k| !used[k])
            .flat_map(|k| [(k, false), (k, true)])
            .min_by(|&(a, ra), &(b, rb)| {
                let at = |k: usize, rev: bool| {
                    let r = &routes[k];
                    self.c(end, if rev { r[r.len() - 1] } else { r[0] })
                };
                at(a, ra).total_cmp(&at(b, rb))
            })
        {
            used[k] = true;
            if rev {
                giant.extend(routes[k].iter().rev());
            } else {
                giant.extend_from_slice(&routes[k]);
            }
            end = giant[giant.len() - 1];
        }
        giant
    }

    /// The split's routes (customers only) for the customer sequence `cust`.
    fn split_routes(&self, cust: &[u32]) -> Vec<Vec<u32>> {
        let n = cust.len();
        // prefix[j]: path length cust[0] → … → cust[j].
        let mut prefix = vec![0.0; n.max(1)];
        for j in 1..n {
            prefix[j] = prefix[j - 1] + self.c(cust[j - 1], cust[j]);
        }
        let piece = |i: usize, j: usize| {
            // customers i..j (j exclusive, j > i)
            self.c(DEPOT, cust[i]) + (prefix[j - 1] - prefix[i]) + self.c(cust[j - 1], DEPOT)
        };
        let w = n + 1;
        // f[k * w + j]: best (longest, total) covering the first j customers with k tours.
        let inf = (f64::INFINITY, f64::INFINITY);
        let mut f = vec![inf; (self.m + 1) * w];
        let mut from = vec![0usize; (self.m + 1) * w];
        f[0] = (0.0, 0.0);
        for k in 1..=self.m {
            for j in 0..=n {
                let mut best = f[(k - 1) * w + j];
                let mut arg = j;
                // Longer pieces first; a piece only grows as it starts earlier (triangle
                // inequality), so once it alone is longer than the best, none is better.
                for i in (0..j).rev() {
                    let l = piece(i, j);
                    if l > best.0 {
                        break;
                    }
                    let (pm, pt) = f[(k - 1) * w + i];
                    if !pm.is_finite() {
                        continue;
                    }
                    let cand = (pm.max(l), pt + l);
                    if cand.0 < best.0 || (cand.0 == best.0 && cand.1 < best.1) {
                        best = cand;
                        arg = i;
                    }
                }
                f[k * w + j] = best;
                from[k * w + j] = arg;
            }
        }
        let mut routes = Vec::with_capacity(self.m);
        let mut j = n;
        for k in (1..=self.m).rev() {
            let i = from[k * w + j];
            if i < j {
                routes.push(cust[i..j].to_vec());
            }
            j = i;
        }
        routes.reverse();
        routes
    }

    /// Improves `tours` (a partition of the customers into at most `m` tours, each starting
    /// with the depot) to a local optimum of the education moves (see the module doc); `seed`
    /// orders the scan. Returns `m` tours.
    pub fn improve(&self, tours: &Tours, seed: u64) -> Tours {
        let routes: Vec<Vec<u32>> = tours
            .tours
            .iter()
            .map(|t| t.iter().copied().filter(|&v| v != DEPOT).collect())
            .collect();
        let mut s = search::Search::new(self);
        let mut rng = super::rng::seeded(seed);
        s.load(&routes);
        s.run(&mut rng);
        self.tours_of(&s.routes())
    }

    /// Solves the problem with the hybrid genetic search (see the module doc).
    pub fn solve(&self, config: &Config) -> Solution {
        genetic::run(self, config)
    }
}
