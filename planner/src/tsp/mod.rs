//! Tour optimisation: the paper's GC-PSO (§5), its baselines, local search, TSPLIB input, the
//! two-salesmen min-max problem and a solver for `m` salesmen.
//!
//! # Representation
//!
//! A **tour** is a permutation of the nodes `0..n` as a `Vec<u32>`. Its fitness is what a
//! [`Problem`] says (lower is better): for [`TourProblem`] the closed tour length under a
//! [`Cost`], or, when the cost has a [`start`](Cost::start) node, the length of the open path
//! that begins there; for [`minmax::MinMax2`] the longer of two closed tours through a depot.
//!
//! Every solver keeps its tours *canonical*: the problem's [`anchor`](Problem::anchor) node
//! (node 0, the start node or the depot) sits at position 0 and no operator moves it, so that
//! two tours that differ only by rotation are one tour to the swarm's difference operator.
//!
//! # Solvers
//!
//! [`Algorithm`] runs one of six solvers on any [`Problem`] with one [`Params`]: the paper's
//! [GC-PSO](gcpso) (on swap sequences, and our edge-set variant of §5.2's operators), and the
//! baselines in [`baselines`] (swap-sequence PSO, a GA, Juang's GA–PSO hybrid, and restarted local
//! search). Each run is a pure function of the problem and the parameters, seed included.
//!
//! # Modules
//!
//! - [`instance`]: TSPLIB reader (EUC_2D, CEIL_2D, ATT, EUC_3D) and TSPLIB's distances.
//! - [`local_search`]: 2-opt and Or-opt with neighbour lists and don't-look bits.
//! - [`swap`]: swap sequences, the discrete PSO's velocities, and their operators.
//! - [`edges`]: edge sets, our variant reading of §5.2's operators.
//! - [`gcpso`], [`baselines`]: the solvers.
//! - [`minmax`]: two salesmen, min-max, giant tour with an optimal split.
//! - [`mtsp`]: `m` salesmen (1–16), min-max: a hybrid genetic search of its own (giant tours,
//!   a min-max split, inter-tour local search), not a [`Problem`] for the swarm solvers.
//! - [`mod@bench`]: `weldcell bench planner` (and `--salesmen`, the multiple TSP).

pub mod baselines;
pub mod bench;
pub mod edges;
pub mod gcpso;
pub mod instance;
pub mod local_search;
pub mod minmax;
pub mod mtsp;
pub mod rng;
pub mod swap;

use local_search::{LocalSearch, Neighbours};

/// A cost between nodes `0..nodes()`: the matrix every solver works on.
///
/// Asymmetric costs are allowed; a solver never assumes `cost(a, b) == cost(b, a)` unless
/// [`is_symmetric`](Cost::is_symmetric) says so, and then only to go faster.
pub trait Cost: Sync {
    /// Number of nodes.
    fn nodes(&self) -> usize;

    /// The cost of going from node `from` to node `to` (both `< nodes()`).
    fn cost(&self, from: usize, to: usize) -> f64;

    /// A fixed start node: tours are then open paths that begin there and do not return.
    /// `None` (the default): closed tours.
    fn start(&self) -> Option<usize> {
        None
    }

    /// Whether `cost(a, b) == cost(b, a)` for all nodes (a promise that enables faster moves).
    fn is_symmetric(&self) -> bool {
        false
    }
}

/// A dense `n × n` cost matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix {
    n: usize,
    d: Vec<f64>,
    symmetric: bool,
    start: Option<usize>,
}

impl Matrix {
    /// Builds the matrix from `f(from, to)`; symmetry is detected exactly.
    pub fn from_fn(n: usize, mut f: impl FnMut(usize, usize) -> f64) -> Matrix {
        let mut d = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                d.push(f(i, j));
            }
        }
        let symmetric = (0..n).all(|i| (0..i).all(|j| d[i * n + j] == d[j * n + i]));
        Matrix { n, d, symmetric, start: None }
    }

    /// The same costs, with open paths from `start` (see [`Cost::start`]). `None` closes them.
    /// A `start` outside `0..n` is ignored (closed tours).
    #[must_use]
    pub fn with_start(mut self, start: Option<usize>) -> Matrix {
        self.start = start.filter(|&s| s < self.n);
        self
    }
}

impl Cost for Matrix {
    fn nodes(&self) -> usize {
        self.n
    }

    #[inline]
    fn cost(&self, from: usize, to: usize) -> f64 {
        self.d[from * self.n + to]
    }

    fn start(&self) -> Option<usize> {
        self.start
    }

    fn is_symmetric(&self) -> bool {
        self.symmetric
    }
}

/// The closed tour length of `tour` under `c` (ignores [`Cost::start`]).
pub fn closed_length<C: Cost + ?Sized>(c: &C, tour: &[u32]) -> f64 {
    match tour {
        [] | [_] => 0.0,
        [first, .., last] => {
            let inner: f64 = tour.windows(2).map(|w| c.cost(w[0] as usize, w[1] as usize)).sum();
            inner + c.cost(*last as usize, *first as usize)
        }
    }
}

/// The length of the open path that begins at `start` and follows `tour` cyclically, without
/// returning (`start` must be in `tour`; otherwise the closed length).
pub fn open_length<C: Cost + ?Sized>(c: &C, tour: &[u32], start: usize) -> f64 {
    match tour.iter().position(|&v| v as usize == start) {
        Some(p) if tour.len() > 1 => {
            let pred = tour[(p + tour.len() - 1) % tour.len()] as usize;
            closed_length(c, tour) - c.cost(pred, start)
        }
        _ => closed_length(c, tour),
    }
}

/// Whether `tour` holds every node of `0..n` exactly once.
pub fn is_permutation(tour: &[u32], n: usize) -> bool {
    if tour.len() != n {
        return false;
    }
    let mut seen = vec![false; n];
    for &v in tour {
        match seen.get_mut(v as usize) {
            Some(s) if !*s => *s = true,
            _ => return false,
        }
    }
    true
}

/// What a solver optimises: a fitness over canonical tours (lower is better) and the local
/// search that the solvers' local-search switch applies.
///
/// Implementations: [`TourProblem`] (TSP, closed or open) and [`minmax::MinMax2`] (two
/// salesmen, min-max).
pub trait Problem: Sync {
    /// Per-thread buffers of the local search.
    type Scratch: Send;

    /// Number of nodes; a tour is a permutation of `0..nodes()`.
    fn nodes(&self) -> usize;

    /// The node that a canonical tour holds at position 0.
    fn anchor(&self) -> u32;

    /// The fitness of a canonical tour (lower is better).
    fn fitness(&self, tour: &[u32]) -> f64;

    /// Fresh local-search buffers.
    fn scratch(&self) -> Self::Scratch;

    /// Improves `tour` in place to a local optimum and returns its fitness; the tour stays a
    /// canonical permutation.
    fn improve(&self, scratch: &mut Self::Scratch, tour: &mut [u32]) -> f64;

    /// Whether a tour and its reversal (anchor kept first) always have the same fitness.
    /// Default `false`, which is always safe: the edge reading of GC-PSO then tells an edge's
    /// directions apart ([`edges`]).
    fn is_symmetric(&self) -> bool {
        false
    }

    /// Like [`improve`](Self::improve) for a `tour` derived from `before` (a local optimum):
    /// an implementation may search only around what changed. Default: `improve`.
    fn improve_after(&self, scratch: &mut Self::Scratch, tour: &mut [u32], before: &[u32]) -> f64 {
        let _ = before;
        self.improve(scratch, tour)
    }
}

/// Rotates `tour` so that `anchor` is at position 0 (no-op if it is absent).
pub fn canonicalise(tour: &mut [u32], anchor: u32) {
    if let Some(p) = tour.iter().position(|&v| v == anchor) {
        tour.rotate_left(p);
    }
}

/// The travelling-salesman problem over a [`Cost`]: closed tours, or open paths from
/// [`Cost::start`]. Local search: 2-opt + Or-opt ([`local_search`]).
#[derive(Clone, Debug)]
pub struct TourProblem<C> {
    cost: C,
    neighbours: Neighbours,
}

/// How many nearest neighbours the local search tries per node on a single tour.
pub const TSP_NEIGHBOURS: usize = 10;

impl<C: Cost> TourProblem<C> {
    /// Wraps `cost` and precomputes the local search's neighbour lists.
    pub fn new(cost: C) -> TourProblem<C> {
        let neighbours = match cost.start() {
            None => Neighbours::new(&cost, TSP_NEIGHBOURS),
            Some(s) => Neighbours::new(&OpenView { c: &cost, start: s }, TSP_NEIGHBOURS),
        };
        TourProblem { cost, neighbours }
    }

    /// The cost matrix.
    pub fn cost(&self) -> &C {
        &self.cost
    }

    fn search(&self, ls: &mut LocalSearch, tour: &mut [u32], before: Option<&[u32]>) -> f64 {
        let nb = &self.neighbours;
        match self.cost.start() {
            None => ls.improve_after(&self.cost, nb, tour, before),
            Some(s) => ls.improve_after(&OpenView { c: &self.cost, start: s }, nb, tour, before),
        }
        canonicalise(tour, self.anchor());
        self.fitness(tour)
    }
}

/// An open path from `start` seen as a closed tour whose arcs into `start` cost nothing.
pub(crate) struct OpenView<'a, C: ?Sized> {
    pub(crate) c: &'a C,
    pub(crate) start: usize,
}

impl<C: Cost + ?Sized> Cost for OpenView<'_, C> {
    fn nodes(&self) -> usize {
        self.c.nodes()
    }

    #[inline]
    fn cost(&self, from: usize, to: usize) -> f64 {
        if to == self.start { 0.0 } else { self.c.cost(from, to) }
    }
}

impl<C: Cost> Problem for TourProblem<C> {
    type Scratch = LocalSearch;

    fn nodes(&self) -> usize {
        self.cost.nodes()
    }

    fn anchor(&self) -> u32 {
        self.cost.start().unwrap_or(0) as u32
    }

    fn fitness(&self, tour: &[u32]) -> f64 {
        match self.cost.start() {
            None => closed_length(&self.cost, tour),
            Some(s) => open_length(&self.cost, tour, s),
        }
    }

    fn scratch(&self) -> LocalSearch {
        LocalSearch::new(self.cost.nodes())
    }

    /// Closed tours over symmetric costs (an open path's free arc into its start is not).
    fn is_symmetric(&self) -> bool {
        self.cost.is_symmetric() && self.cost.start().is_none()
    }

    fn improve(&self, scratch: &mut LocalSearch, tour: &mut [u32]) -> f64 {
        self.search(scratch, tour, None)
    }

    fn improve_after(&self, scratch: &mut LocalSearch, tour: &mut [u32], before: &[u32]) -> f64 {
        self.search(scratch, tour, Some(before))
    }
}

/// The parameters of one solver run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    /// Population (swarm) size; values below 2 are raised to 2.
    pub pop: usize,
    /// Iterations (generations).
    pub iters: usize,
    /// The run's seed: equal seeds give equal runs.
    pub seed: u64,
    /// The local-search switch: off reproduces the paper; on applies [`Problem::improve`]
    /// (see each solver for where).
    pub local_search: bool,
}

impl Default for Params {
    /// The paper's §5.3 setting: population 100, 500 iterations, no local search.
    fn default() -> Params {
        Params { pop: 100, iters: 500, seed: 1, local_search: false }
    }
}

/// The result of one solver run.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The best canonical tour found.
    pub tour: Vec<u32>,
    /// Its fitness.
    pub fitness: f64,
    /// Best fitness so far after initialisation (index 0) and after each iteration.
    pub curve: Vec<f64>,
    /// Fitness evaluations spent (each one a candidate tour scored, local-searched first when
    /// the switch is on).
    pub evaluations: u64,
    /// The [`ELITES`] best distinct tours seen, best first, with their fitness (the first is
    /// `tour`): the candidates a caller may check further.
    pub elites: Vec<(Vec<u32>, f64)>,
}

/// How many distinct best tours a run keeps ([`Outcome::elites`]).
pub const ELITES: usize = 4;

/// The solvers, for callers that choose at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Algorithm {
    /// The paper's group-competition PSO ([`gcpso`]) with §5.2's operators on swap sequences
    /// ([`gcpso::Operators::Swaps`], the default reading): the cell planner's sequencer.
    GcPso,
    /// Our edge-set variant of GC-PSO ([`gcpso::Operators::Edges`]): the operators on edge
    /// sets, `⊕` a crossover of our design ([`edges`]).
    GcPsoEdges,
    /// Swap-sequence PSO ([`baselines::pso`]).
    Pso,
    /// Genetic algorithm ([`baselines::ga`]).
    Ga,
    /// Juang's GA–PSO hybrid ([`baselines::gapso`]).
    Gapso,
    /// Restarted 2-opt + Or-opt at the same evaluation budget ([`baselines::restarts`]).
    Restarts,
}

impl Algorithm {
    /// Every algorithm, in table order.
    pub const ALL: [Algorithm; 6] = [
        Algorithm::GcPso,
        Algorithm::GcPsoEdges,
        Algorithm::Pso,
        Algorithm::Ga,
        Algorithm::Gapso,
        Algorithm::Restarts,
    ];

    /// The name used in tables and plots.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::GcPso => "GC-PSO",
            Algorithm::GcPsoEdges => "GC-PSO (edge sets)",
            Algorithm::Pso => "PSO",
            Algorithm::Ga => "GA",
            Algorithm::Gapso => "GAPSO",
            Algorithm::Restarts => "2-opt+Or-opt restarts",
        }
    }

    /// Runs the algorithm on `problem`.
    pub fn run<P: Problem>(self, problem: &P, params: &Params) -> Outcome {
        match self {
            Algorithm::GcPso => gcpso::run(problem, params),
            Algorithm::GcPsoEdges => gcpso::run_with(
                problem,
                params,
                &gcpso::Config { operators: gcpso::Operators::Edges, ..Default::default() },
            ),
            Algorithm::Pso => baselines::pso(problem, params),
            Algorithm::Ga => baselines::ga(problem, params),
            Algorithm::Gapso => baselines::gapso(problem, params),
            Algorithm::Restarts => baselines::restarts(problem, params),
        }
    }
}

/// Shared bookkeeping of a run: evaluations, best so far, the convergence curve.
pub(crate) struct Tracker<'p, P: Problem> {
    pub(crate) problem: &'p P,
    pub(crate) scratch: P::Scratch,
    pub(crate) local_search: bool,
    pub(crate) evaluations: u64,
    pub(crate) best: Vec<u32>,
    pub(crate) best_fitness: f64,
    pub(crate) curve: Vec<f64>,
    elites: Vec<(Vec<u32>, f64)>,
}

impl<'p, P: Problem> Tracker<'p, P> {
    pub(crate) fn new(problem: &'p P, params: &Params) -> Self {
        Tracker {
            problem,
            scratch: problem.scratch(),
            local_search: params.local_search,
            evaluations: 0,
            best: Vec::new(),
            best_fitness: f64::INFINITY,
            curve: Vec::with_capacity(params.iters + 1),
            elites: Vec::with_capacity(ELITES + 1),
        }
    }

    /// Scores `tour`, local-searching it first if `improve` (the tour is changed in place).
    pub(crate) fn eval_with(&mut self, tour: &mut [u32], improve: bool) -> f64 {
        self.evaluations += 1;
        let f = if improve {
            self.problem.improve(&mut self.scratch, tour)
        } else {
            self.problem.fitness(tour)
        };
        self.note(tour, f);
        f
    }

    /// Scores `tour`, local-searched first when the switch is on.
    pub(crate) fn eval(&mut self, tour: &mut [u32]) -> f64 {
        let ls = self.local_search;
        self.eval_with(tour, ls)
    }

    /// Scores `tour`, derived from `before`; local-searched first (around what changed) when
    /// the switch is on.
    pub(crate) fn eval_after(&mut self, tour: &mut [u32], before: &[u32]) -> f64 {
        if !self.local_search {
            return self.eval_with(tour, false);
        }
        self.evaluations += 1;
        let f = self.problem.improve_after(&mut self.scratch, tour, before);
        self.note(tour, f);
        f
    }

    fn note(&mut self, tour: &[u32], f: f64) {
        if f < self.best_fitness {
            self.best_fitness = f;
            self.best.clear();
            self.best.extend_from_slice(tour);
        }
        let worst =
            if self.elites.len() < ELITES { f64::INFINITY } else { self.elites[ELITES - 1].1 };
        if f < worst && !self.elites.iter().any(|(t, _)| t.as_slice() == tour) {
            let at = self.elites.partition_point(|(_, g)| *g <= f);
            self.elites.insert(at, (tour.to_vec(), f));
            self.elites.truncate(ELITES);
        }
    }

    /// Closes an iteration: records the best so far.
    pub(crate) fn record(&mut self) {
        self.curve.push(self.best_fitness);
    }

    pub(crate) fn finish(self) -> Outcome {
        Outcome {
            tour: self.best,
            fitness: self.best_fitness,
            curve: self.curve,
            evaluations: self.evaluations,
            elites: self.elites,
        }
    }
}
