//! The hybrid genetic search of [`MinMaxM::solve`] (see the parent module's doc).

use super::search::Search;
use super::{DEPOT, MinMaxM, Solution};
use crate::tsp::Cost;
use crate::tsp::baselines::order_crossover;
use crate::tsp::rng::{Rng, below, random_tour, seeded};

/// Objective values closer than this are equal.
const EPS: f64 = 1e-9;

/// The parameters of one [`MinMaxM::solve`] run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Config {
    /// The run's seed: equal seeds give equal runs.
    pub seed: u64,
    /// Generations (one child each); the run's length.
    pub generations: usize,
    /// Generations without a better solution after which the population is rebuilt.
    pub restart: usize,
    /// The population's base size (≥ 2).
    pub pop: usize,
    /// Children added before the population is cut back to `pop`.
    pub offspring: usize,
    /// The best individuals whose biased fitness weighs diversity less (HGS's elite).
    pub elite: usize,
    /// Closest individuals over which an individual's diversity is averaged.
    pub close: usize,
}

impl Default for Config {
    /// Seed 1, 1500 generations, rebuild after 600 without progress, population 25 + 40,
    /// elite 4, diversity over the 5 closest.
    fn default() -> Config {
        Config {
            seed: 1,
            generations: 1500,
            restart: 600,
            pop: 25,
            offspring: 40,
            elite: 4,
            close: 5,
        }
    }
}

type Key = (f64, f64);

fn better(a: Key, b: Key) -> bool {
    a.0 < b.0 - EPS || (a.0 <= b.0 + EPS && a.1 < b.1 - EPS)
}

struct Indiv {
    /// `[depot, customers…]`: the routes' customers one after the other.
    giant: Vec<u32>,
    routes: Vec<Vec<u32>>,
    key: Key,
    /// Per node: successor and predecessor in its route (the depot is 0).
    succ: Vec<u32>,
    pred: Vec<u32>,
    /// Biased fitness (lower is better).
    fit: f64,
}

impl Indiv {
    fn new(giant: Vec<u32>, routes: Vec<Vec<u32>>, key: Key, n: usize) -> Indiv {
        let (mut succ, mut pred) = (vec![DEPOT; n], vec![DEPOT; n]);
        for r in &routes {
            for (k, &v) in r.iter().enumerate() {
                pred[v as usize] = if k == 0 { DEPOT } else { r[k - 1] };
                succ[v as usize] = r.get(k + 1).copied().unwrap_or(DEPOT);
            }
        }
        Indiv { giant, routes, key, succ, pred, fit: 0.0 }
    }

    /// Broken-pairs distance (Prins 2009, as in HGS): the share of customers whose arcs differ.
    fn distance(&self, o: &Indiv) -> f64 {
        let n = self.succ.len();
        let mut diff = 0usize;
        for j in 1..n {
            let (s, p) = (self.succ[j], self.pred[j]);
            if s != o.succ[j] && s != o.pred[j] {
                diff += 1;
            }
            if p == DEPOT && o.pred[j] != DEPOT && o.succ[j] != DEPOT {
                diff += 1;
            }
        }
        diff as f64 / (n.max(2) - 1) as f64
    }
}

struct Population {
    members: Vec<Indiv>,
    /// Pairwise distances, `dist[i][j]` for members `i`, `j`.
    dist: Vec<Vec<f64>>,
}

impl Population {
    fn new() -> Population {
        Population { members: Vec::new(), dist: Vec::new() }
    }

    fn add(&mut self, ind: Indiv) {
        let row: Vec<f64> = self.members.iter().map(|m| ind.distance(m)).collect();
        for (r, &d) in self.dist.iter_mut().zip(&row) {
            r.push(d);
        }
        let mut row = row;
        row.push(0.0);
        self.dist.push(row);
        self.members.push(ind);
    }

    fn remove(&mut self, k: usize) {
        self.members.swap_remove(k);
        self.dist.swap_remove(k);
        for r in &mut self.dist {
            r.swap_remove(k);
        }
    }

    /// Recomputes every member's biased fitness: rank by objective plus `(1 − elite / N)` times
    /// rank by diversity, both ranks scaled to [0, 1].
    fn update_fitness(&mut self, elite: usize, close: usize) {
        let n = self.members.len();
        if n < 2 {
            for m in &mut self.members {
                m.fit = 0.0;
            }
            return;
        }
        let mut by_key: Vec<usize> = (0..n).collect();
        by_key.sort_by(|&a, &b| {
            let (ka, kb) = (self.members[a].key, self.members[b].key);
            ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1)).then(a.cmp(&b))
        });
        let mut diversity = vec![0.0; n];
        let mut ds = Vec::with_capacity(n);
        for (i, d) in diversity.iter_mut().enumerate() {
            ds.clear();
            ds.extend((0..n).filter(|&j| j != i).map(|j| self.dist[i][j]));
            ds.sort_by(f64::total_cmp);
            let k = close.clamp(1, ds.len());
            *d = ds[..k].iter().sum::<f64>() / k as f64;
        }
        let mut by_div: Vec<usize> = (0..n).collect();
        by_div.sort_by(|&a, &b| diversity[b].total_cmp(&diversity[a]).then(a.cmp(&b)));
        let scale = (n - 1) as f64;
        let weight = 1.0 - (elite as f64 / n as f64).min(1.0);
        let mut fit_rank = vec![0.0; n];
        for (r, &i) in by_key.iter().enumerate() {
            fit_rank[i] = r as f64 / scale;
        }
        for (r, &i) in by_div.iter().enumerate() {
            self.members[i].fit = fit_rank[i] + weight * (r as f64 / scale);
        }
    }

    /// Cuts the population back to `keep`: clones first, then the worst biased fitness.
    fn survivors(&mut self, keep: usize, elite: usize, close: usize) {
        while self.members.len() > keep.max(1) {
            self.update_fitness(elite, close);
            let n = self.members.len();
            let clone = |i: usize| (0..n).any(|j| j != i && self.dist[i][j] < EPS);
            let worst = (0..n).max_by(|&a, &b| {
                let (fa, fb) = (self.members[a].fit, self.members[b].fit);
                clone(a).cmp(&clone(b)).then(fa.total_cmp(&fb)).then(a.cmp(&b))
            });
            match worst {
                Some(k) => self.remove(k),
                None => break,
            }
        }
    }

    /// Binary tournament on biased fitness.
    fn tournament(&self, rng: &mut Rng) -> usize {
        let n = self.members.len();
        let a = below(rng, 0, n);
        let b = below(rng, 0, n);
        if self.members[b].fit < self.members[a].fit { b } else { a }
    }
}

/// One run of the hybrid genetic search.
pub(super) fn run<C: Cost>(p: &MinMaxM<C>, cfg: &Config) -> Solution {
    let n = p.nodes();
    let mut rng = seeded(cfg.seed);
    let mut search = Search::new(p);
    let mut educations = 0u64;
    let mut educate = |routes: &[Vec<u32>], rng: &mut Rng| {
        search.load(routes);
        search.run(rng);
        educations += 1;
        let routes = search.routes();
        Indiv::new(p.giant_of(&routes), routes, search.key(), n)
    };
    let pop_size = cfg.pop.max(2);
    let full = pop_size + cfg.offspring.max(1);
    let mut best: Option<(Vec<Vec<u32>>, Key)> = None;
    let mut found_at = 0;
    let mut generation = 0usize;
    loop {
        // (Re)build: random giant tours, split and educated.
        let mut pop = Population::new();
        for _ in 0..2 * pop_size {
            let giant = random_tour(&mut rng, n, DEPOT);
            let ind = educate(&p.split_routes(&giant[1..]), &mut rng);
            if best.as_ref().is_none_or(|b| better(ind.key, b.1)) {
                best = Some((ind.routes.clone(), ind.key));
                found_at = generation;
            }
            pop.add(ind);
        }
        pop.survivors(pop_size, cfg.elite, cfg.close);
        let mut stall = 0usize;
        let mut child = Vec::with_capacity(n);
        while generation < cfg.generations && stall < cfg.restart.max(1) {
            generation += 1;
            pop.update_fitness(cfg.elite, cfg.close);
            let a = pop.tournament(&mut rng);
            let mut b = pop.tournament(&mut rng);
            if b == a {
                b = pop.tournament(&mut rng);
            }
            order_crossover(&pop.members[a].giant, &pop.members[b].giant, &mut rng, &mut child);
            let ind = educate(&p.split_routes(&child[1..]), &mut rng);
            if best.as_ref().is_none_or(|b| better(ind.key, b.1)) {
                best = Some((ind.routes.clone(), ind.key));
                found_at = generation;
                stall = 0;
            } else {
                stall += 1;
            }
            pop.add(ind);
            if pop.members.len() >= full {
                pop.survivors(pop_size, cfg.elite, cfg.close);
            }
        }
        if generation >= cfg.generations {
            break;
        }
    }
    let routes = best.map(|b| b.0).unwrap_or_default();
    let tours = p.tours_of(&routes);
    let (makespan, total) = (tours.makespan(), tours.total());
    Solution { tours, makespan, total, educations, found_at }
}
