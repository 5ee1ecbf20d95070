//! The m-salesmen min-max solver on instances whose optimum is known by construction (no
//! TSPLIB files needed): points on a circle around the depot, rays out of the depot, a polygon
//! for one salesman; the split against brute force; every solution a partition; determinism;
//! the refused inputs.

use weldcell_planner::tsp::mtsp::{Config, DEPOT, MAX_SALESMEN, MinMaxM, MtspError, Tours};
use weldcell_planner::tsp::rng::{seeded, uniform};
use weldcell_planner::tsp::{Cost, Matrix, closed_length};

fn euclid(pts: &[(f64, f64)]) -> Matrix {
    Matrix::from_fn(pts.len(), |i, j| {
        let (dx, dy) = (pts[i].0 - pts[j].0, pts[i].1 - pts[j].1);
        (dx * dx + dy * dy).sqrt()
    })
}

/// A shorter run than the default: the instances here are small.
fn quick(seed: u64) -> Config {
    Config { seed, generations: 300, restart: 150, ..Config::default() }
}

/// Checks what every solution must satisfy: `m` tours from the depot, each other node once,
/// lengths that are the tours' closed lengths, the makespan their maximum.
fn check(p: &MinMaxM<Matrix>, t: &Tours) {
    assert_eq!(t.tours.len(), p.salesmen());
    assert!(t.is_partition(p.nodes()), "not a partition: {:?}", t.tours);
    for (tour, &len) in t.tours.iter().zip(&t.lengths) {
        assert_eq!(tour[0], DEPOT);
        assert!((closed_length(p.cost(), tour) - len).abs() < 1e-9);
    }
}

/// The depot at the centre of a circle of radius `r` holding `m · k` equally spaced points.
/// Every two of them are at least a chord `c = 2 r sin(π / (m k))` apart, so a tour visiting
/// `s` of them is at least `2 r + (s − 1) c` long; some tour visits at least `k`, and `m` arcs
/// of `k` consecutive points reach the bound: the optimum is `2 r + (k − 1) c`.
#[test]
fn circle_around_the_depot_splits_into_equal_arcs() {
    let r = 100.0;
    for (m, k) in [(2, 12), (3, 8), (5, 6), (7, 5)] {
        let q = m * k;
        let mut pts = vec![(0.0, 0.0)];
        pts.extend((0..q).map(|i| {
            let a = 0.1 + std::f64::consts::TAU * i as f64 / q as f64;
            (r * a.cos(), r * a.sin())
        }));
        let p = MinMaxM::new(euclid(&pts), m).unwrap();
        let c = 2.0 * r * (std::f64::consts::PI / q as f64).sin();
        let optimum = 2.0 * r + (k - 1) as f64 * c;
        let s = p.solve(&quick(1));
        check(&p, &s.tours);
        assert!((s.makespan - optimum).abs() < 1e-6, "m = {m}: {} vs {optimum}", s.makespan);
        assert!(s.tours.tours.iter().all(|t| t.len() == k + 1), "m = {m}: {:?}", s.tours.tours);
    }
}

/// `m` rays out of the depot at equal angles, `k` points on each, the farthest at distance
/// `f`. Any tour through a farthest point is at least `2 f` long, one through two of them
/// longer; so the optimum is `2 f`, reached only by one ray per salesman.
#[test]
fn rays_give_one_ray_per_salesman() {
    let (m, k) = (6, 7);
    let mut pts = vec![(0.0, 0.0)];
    let mut ray = vec![usize::MAX];
    for i in 0..m {
        let a = std::f64::consts::TAU * i as f64 / m as f64;
        for j in 0..k {
            let d = 40.0 + 10.0 * j as f64;
            pts.push((d * a.cos(), d * a.sin()));
            ray.push(i);
        }
    }
    let far = 40.0 + 10.0 * (k - 1) as f64;
    let p = MinMaxM::new(euclid(&pts), m).unwrap();
    let s = p.solve(&quick(2));
    check(&p, &s.tours);
    assert!((s.makespan - 2.0 * far).abs() < 1e-6, "{}", s.makespan);
    for t in &s.tours.tours {
        let rays: Vec<usize> = t[1..].iter().map(|&v| ray[v as usize]).collect();
        assert!(rays.len() == k && rays.iter().all(|&x| x == rays[0]), "{t:?}");
    }
}

/// One salesman: a TSP tour. On a regular polygon (the depot one of its corners) the
/// optimum is the perimeter.
#[test]
fn one_salesman_is_the_tsp_tour() {
    let n = 30;
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (50.0 * a.cos(), 50.0 * a.sin())
        })
        .collect();
    let p = MinMaxM::new(euclid(&pts), 1).unwrap();
    let perimeter = n as f64 * 2.0 * 50.0 * (std::f64::consts::PI / n as f64).sin();
    let s = p.solve(&quick(3));
    check(&p, &s.tours);
    assert!((s.makespan - perimeter).abs() < 1e-6, "{} vs {perimeter}", s.makespan);
    assert_eq!(s.makespan, s.total);
}

/// The smallest instances: one customer for one salesman; two customers for two, each alone
/// (10 and 20 long) rather than together (24.85).
#[test]
fn smallest_instances() {
    let p = MinMaxM::new(euclid(&[(0.0, 0.0), (3.0, 4.0)]), 1).unwrap();
    let s = p.solve(&quick(1));
    check(&p, &s.tours);
    assert!((s.makespan - 10.0).abs() < 1e-12);
    let p = MinMaxM::new(euclid(&[(0.0, 0.0), (3.0, 4.0), (-6.0, 8.0)]), 2).unwrap();
    let s = p.solve(&quick(1));
    check(&p, &s.tours);
    assert!((s.makespan - 20.0).abs() < 1e-12 && (s.total - 30.0).abs() < 1e-12);
}

fn random_points(n: usize, seed: u64) -> Vec<(f64, f64)> {
    let mut rng = seeded(seed);
    (0..n).map(|_| (1000.0 * uniform(&mut rng), 1000.0 * uniform(&mut rng))).collect()
}

/// Every number of salesmen from 1 to 16 on random points: each solution is a partition, and
/// no better than the lower bound `max 2·d(depot, v)`.
#[test]
fn every_node_once_for_every_number_of_salesmen() {
    let pts = random_points(40, 7);
    let cost = euclid(&pts);
    let bound = (1..40).map(|v| 2.0 * cost.cost(0, v)).fold(0.0, f64::max);
    for m in 1..=MAX_SALESMEN {
        let p = MinMaxM::new(cost.clone(), m).unwrap();
        let s = p.solve(&Config { seed: m as u64, generations: 60, restart: 30, ..quick(0) });
        check(&p, &s.tours);
        assert!(s.makespan >= bound - 1e-9);
        assert!((s.makespan - s.tours.makespan()).abs() < 1e-12);
        assert!((s.total - s.tours.total()).abs() < 1e-9);
    }
}

/// The same seed gives the same tours; the local search alone never makes a solution worse.
#[test]
fn same_seed_same_tours_and_education_improves() {
    let pts = random_points(60, 11);
    let p = MinMaxM::new(euclid(&pts), 4).unwrap();
    let a = p.solve(&Config { seed: 5, generations: 100, ..quick(0) });
    let b = p.solve(&Config { seed: 5, generations: 100, ..quick(0) });
    assert_eq!(a, b);
    let giant: Vec<u32> = (0..60).collect();
    let split = p.split(&giant);
    check(&p, &split);
    let improved = p.improve(&split, 9);
    check(&p, &improved);
    assert!(improved.makespan() <= split.makespan() + 1e-9);
    assert_eq!(improved, p.improve(&split, 9));
}

/// The split against every way to cut a small giant tour into at most `m` pieces.
#[test]
fn split_is_the_best_cut() {
    let pts = random_points(10, 3);
    let cost = euclid(&pts);
    let giant: Vec<u32> = vec![0, 4, 9, 1, 7, 2, 8, 3, 6, 5];
    let cust = &giant[1..];
    for m in 1..=4 {
        let p = MinMaxM::new(cost.clone(), m).unwrap();
        let s = p.split(&giant);
        check(&p, &s);
        // Brute force: every set of at most m − 1 cut points among the 8 inner gaps.
        let mut best = f64::INFINITY;
        for mask in 0u32..(1 << (cust.len() - 1)) {
            if mask.count_ones() as usize > m - 1 {
                continue;
            }
            let mut longest: f64 = 0.0;
            let mut start = 0;
            for i in 0..cust.len() {
                if i + 1 == cust.len() || mask & (1 << i) != 0 {
                    let mut t = vec![DEPOT];
                    t.extend_from_slice(&cust[start..=i]);
                    longest = longest.max(closed_length(&cost, &t));
                    start = i + 1;
                }
            }
            best = best.min(longest);
        }
        assert!((s.makespan() - best).abs() < 1e-9, "m = {m}: {} vs {best}", s.makespan());
    }
}

/// Asymmetric costs are refused, and so are 0 salesmen, more than 16, and as many as nodes.
#[test]
fn bad_input_is_refused() {
    let asym = Matrix::from_fn(5, |i, j| if i < j { 1.0 } else { 2.0 * (i != j) as u8 as f64 });
    assert_eq!(MinMaxM::new(asym, 2).unwrap_err(), MtspError::Asymmetric);
    let pts = random_points(20, 1);
    for m in [0, MAX_SALESMEN + 1, 20, 25] {
        let e = MinMaxM::new(euclid(&pts), m).unwrap_err();
        assert!(matches!(e, MtspError::Salesmen { salesmen, nodes: 20, .. } if salesmen == m));
        assert!(e.to_string().contains("salesmen"), "{e}");
    }
    assert!(MinMaxM::new(euclid(&pts), MAX_SALESMEN).is_ok());
}
