//! Tour optimisers on instances whose optimum is known by construction (no TSPLIB files
//! needed): points on a circle, an even grid, points on a line, two circles either side of a
//! depot, and small asymmetric matrices solved by brute force. Plus the TSPLIB reader's
//! distances and its bad-input errors.

use std::fmt::Write as _;

use weldcell_planner::tsp::baselines::order_crossover;
use weldcell_planner::tsp::instance::{
    EdgeWeightType, Instance, InstanceError, real_distance, tsplib_distance,
};
use weldcell_planner::tsp::minmax::MinMax2;
use weldcell_planner::tsp::rng::{below, random_tour, seeded, uniform};
use weldcell_planner::tsp::swap::{apply, clamp, difference};
use weldcell_planner::tsp::{
    Algorithm, Cost, Matrix, Params, Problem, TourProblem, closed_length, is_permutation,
};

/// TSPLIB text for `pts` (2-D).
fn tsplib(name: &str, ewt: &str, pts: &[(f64, f64)]) -> String {
    let mut s = format!(
        "NAME : {name}\nTYPE : TSP\nDIMENSION : {}\nEDGE_WEIGHT_TYPE : {ewt}\nNODE_COORD_SECTION\n",
        pts.len()
    );
    for (i, (x, y)) in pts.iter().enumerate() {
        let _ = writeln!(s, "{} {x} {y}", i + 1);
    }
    s.push_str("EOF\n");
    s
}

fn circle(n: usize, r: f64, cx: f64, cy: f64, phase: f64) -> Vec<(f64, f64)> {
    (0..n)
        .map(|k| {
            let a = phase + std::f64::consts::TAU * k as f64 / n as f64;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

fn parse(text: &str) -> Result<Instance, InstanceError> {
    Instance::parse(text, "test.tsp", "test")
}

/// GC-PSO in both readings of the paper's operators.
const GCPSO: [Algorithm; 2] = [Algorithm::GcPso, Algorithm::GcPsoEdges];

fn params(seed: u64, local_search: bool) -> Params {
    Params { pop: 100, iters: 500, seed, local_search }
}

/// 40 points on a circle of radius 1000, TSPLIB EUC_2D. The polygon is the optimum: its
/// rounded length differs from its real length by at most 0.5 per edge (20 in all), while any
/// other tour is longer in real terms by at least two chords of the second kind minus two of
/// the first (≈ 312), so rounding cannot make another tour as short.
#[test]
fn gcpso_with_local_search_reaches_the_circle_optimum() {
    let n = 40;
    let inst = parse(&tsplib("circle40", "EUC_2D", &circle(n, 1000.0, 0.0, 0.0, 0.3))).unwrap();
    let m = inst.matrix();
    let polygon: Vec<u32> = (0..n as u32).collect();
    let optimum = closed_length(&m, &polygon);
    let expected: f64 = (0..n)
        .map(|i| tsplib_distance(EdgeWeightType::Euc2d, &inst.coords[i], &inst.coords[(i + 1) % n]))
        .sum();
    assert_eq!(optimum, expected);
    let p = TourProblem::new(m);
    for alg in GCPSO {
        let o = alg.run(&p, &params(7, true));
        assert!(is_permutation(&o.tour, n));
        assert_eq!(
            o.fitness,
            optimum,
            "{} + LS on the circle: {} vs {optimum}",
            alg.name(),
            o.fitness
        );
        assert_eq!(p.fitness(&o.tour), o.fitness);
    }
}

/// A 6 × 6 grid with spacing 10 and real distances: every edge is at least 10 and a 36-edge
/// cycle of unit steps exists (even side), so the optimum is 36 × 10.
#[test]
fn gcpso_with_local_search_reaches_the_grid_optimum() {
    let pts: Vec<(f64, f64)> =
        (0..36).map(|k| ((k % 6) as f64 * 10.0, (k / 6) as f64 * 10.0)).collect();
    let inst = parse(&tsplib("grid6", "EUC_2D", &pts)).unwrap();
    let p = TourProblem::new(inst.real_matrix());
    for alg in GCPSO {
        let o = alg.run(&p, &params(3, true));
        assert!(is_permutation(&o.tour, 36));
        assert!((o.fitness - 360.0).abs() < 1e-9, "{} grid: {}", alg.name(), o.fitness);
    }
}

/// Open paths: ten points on a line, the path starting at one end. The optimum is the line.
#[test]
fn open_path_from_a_start_node_is_the_line() {
    let n = 10;
    // Shuffle the ids so the order is not the identity.
    let xs: [f64; 10] = [3.0, 9.0, 0.0, 5.0, 1.0, 8.0, 2.0, 7.0, 4.0, 6.0];
    let m = Matrix::from_fn(n, |i, j| (xs[i] - xs[j]).abs() * 10.0).with_start(Some(2));
    let p = TourProblem::new(m);
    for alg in Algorithm::ALL {
        let o = alg.run(&p, &Params { pop: 30, iters: 100, seed: 1, local_search: true });
        assert_eq!(o.tour[0], 2, "{}: the start node leads", alg.name());
        assert!((o.fitness - 90.0).abs() < 1e-9, "{}: {}", alg.name(), o.fitness);
    }
}

fn random_points(n: usize, seed: u64) -> Vec<(f64, f64)> {
    let mut rng = seeded(seed);
    (0..n).map(|_| (uniform(&mut rng) * 1000.0, uniform(&mut rng) * 1000.0)).collect()
}

fn asymmetric(n: usize, seed: u64) -> Matrix {
    let mut rng = seeded(seed);
    let pts = random_points(n, seed + 100);
    let extra: Vec<f64> = (0..n * n).map(|_| uniform(&mut rng) * 300.0).collect();
    Matrix::from_fn(n, |i, j| {
        if i == j {
            0.0
        } else {
            let (dx, dy) = (pts[i].0 - pts[j].0, pts[i].1 - pts[j].1);
            (dx * dx + dy * dy).sqrt() + extra[i * n + j]
        }
    })
}

/// Every permutation of `1..n` after node 0, visited by Heap's algorithm.
fn each_canonical_tour(n: usize, mut f: impl FnMut(&[u32])) {
    let mut t: Vec<u32> = (0..n as u32).collect();
    let k = n - 1;
    let mut c = vec![0usize; k];
    f(&t);
    let mut i = 0;
    while i < k {
        if c[i] < i {
            if i % 2 == 0 {
                t.swap(1, 1 + i);
            } else {
                t.swap(1 + c[i], 1 + i);
            }
            f(&t);
            c[i] += 1;
            i = 0;
        } else {
            c[i] = 0;
            i += 1;
        }
    }
}

#[test]
fn every_solver_returns_a_valid_tour_with_its_true_fitness() {
    let sym =
        TourProblem::new(parse(&tsplib("r30", "EUC_2D", &random_points(30, 5))).unwrap().matrix());
    let asym = TourProblem::new(asymmetric(25, 9));
    let open = TourProblem::new(asymmetric(25, 10).with_start(Some(7)));
    let mm = MinMax2::new(asymmetric(21, 11), 4);
    for alg in Algorithm::ALL {
        for ls in [false, true] {
            let prm = Params { pop: 20, iters: 40, seed: 2, local_search: ls };
            for (what, p) in [("symmetric", &sym), ("asymmetric", &asym), ("open", &open)] {
                let o = alg.run(p, &prm);
                assert!(is_permutation(&o.tour, p.nodes()), "{} {what} ls {ls}", alg.name());
                assert_eq!(o.tour[0], p.anchor());
                assert!((p.fitness(&o.tour) - o.fitness).abs() < 1e-9);
                assert_eq!(o.curve.len(), prm.iters + 1);
                assert!(o.curve.windows(2).all(|w| w[1] <= w[0]), "best-so-far never rises");
                assert_eq!(o.evaluations, (prm.pop * (prm.iters + 1)) as u64);
            }
            let o = alg.run(&mm, &prm);
            assert!(is_permutation(&o.tour, 21));
            assert_eq!(o.tour[0], 4);
            let tt = mm.split(&o.tour);
            assert!((tt.makespan() - o.fitness).abs() < 1e-9);
            let mut visited: Vec<u32> = tt.tours.iter().flat_map(|t| t[1..].to_vec()).collect();
            visited.sort_unstable();
            assert_eq!(visited, (0..21).filter(|&v| v != 4).collect::<Vec<u32>>());
        }
    }
}

#[test]
fn same_seed_same_run_other_seed_other_run() {
    let p =
        TourProblem::new(parse(&tsplib("r40", "EUC_2D", &random_points(40, 6))).unwrap().matrix());
    for alg in Algorithm::ALL {
        for ls in [false, true] {
            let prm = Params { pop: 20, iters: 30, seed: 11, local_search: ls };
            let a = alg.run(&p, &prm);
            let b = alg.run(&p, &prm);
            assert_eq!(a, b, "{} ls {ls}: same seed, same outcome", alg.name());
            if !ls && alg != Algorithm::Restarts {
                // (With local search both seeds may find the optimum at once.)
                let c = alg.run(&p, &Params { seed: 12, ..prm });
                assert_ne!(a.curve, c.curve, "{}: another seed, another run", alg.name());
            }
        }
    }
}

/// Asymmetric costs, closed and open: GC-PSO with local search matches brute force on 9 nodes.
#[test]
fn asymmetric_instances_match_brute_force() {
    for (seed, start) in [(21, None), (22, Some(5))] {
        let m = asymmetric(9, seed).with_start(start);
        let p = TourProblem::new(m);
        let mut best = f64::INFINITY;
        let anchor = p.anchor();
        each_canonical_tour(9, |t| {
            let mut t = t.to_vec();
            // brute force over tours with `anchor` first: swap labels 0 and anchor
            for v in &mut t {
                if *v == anchor {
                    *v = 0;
                } else if *v == 0 {
                    *v = anchor;
                }
            }
            best = best.min(p.fitness(&t));
        });
        for alg in GCPSO {
            let o = alg.run(&p, &Params { pop: 30, iters: 100, seed: 1, local_search: true });
            assert!(
                (o.fitness - best).abs() < 1e-9,
                "{} start {start:?}: {} vs brute force {best}",
                alg.name(),
                o.fitness
            );
        }
    }
}

/// Min-max on 8 asymmetric nodes: the giant tour with its best split represents every pair of
/// tours, so brute force over giant tours is the true optimum.
#[test]
fn minmax_matches_brute_force_on_a_small_asymmetric_instance() {
    let mm = MinMax2::new(asymmetric(8, 31), 0);
    let mut best = f64::INFINITY;
    each_canonical_tour(8, |t| best = best.min(mm.fitness(t)));
    for alg in GCPSO {
        let o = alg.run(&mm, &Params { pop: 30, iters: 60, seed: 4, local_search: true });
        assert!(
            (o.fitness - best).abs() < 1e-9,
            "{}: {} vs brute force {best}",
            alg.name(),
            o.fitness
        );
    }
}

/// Two 12-point circles (radius 20) centred 100 either side of the depot. A salesman who
/// visits both circles travels at least 4 × 80 = 320, more than one circle's tour, so each
/// serves one circle; the best tour of one circle leaves the polygon at the edge that faces
/// the depot. Both tours are equal: the optimum is that tour's length.
#[test]
fn two_salesmen_on_two_circles() {
    let half = std::f64::consts::PI / 12.0;
    let mut pts = vec![(0.0, 0.0)];
    pts.extend(circle(12, 20.0, 100.0, 0.0, std::f64::consts::PI + half));
    pts.extend(circle(12, 20.0, -100.0, 0.0, half));
    let inst = parse(&tsplib("two-circles", "EUC_2D", &pts)).unwrap();
    let m = inst.real_matrix();
    // One circle's tour: depot, the 12 points in polygon order starting next to the depot.
    let tour1: Vec<u32> = std::iter::once(0).chain(1..=12).collect();
    let expected = closed_length(&m, &tour1);
    let d =
        |a: usize, b: usize| real_distance(EdgeWeightType::Euc2d, &inst.coords[a], &inst.coords[b]);
    let chord = d(1, 2);
    let perimeter = 12.0 * chord;
    assert!((expected - (perimeter - chord + d(0, 1) + d(0, 12))).abs() < 1e-9);
    let mm = MinMax2::new(m, 0);
    for (seed, alg) in [1, 2, 3].into_iter().flat_map(|s| GCPSO.map(|a| (s, a))) {
        let o = alg.run(&mm, &Params { pop: 50, iters: 100, seed, local_search: true });
        assert!(
            (o.fitness - expected).abs() < 1e-6 * expected,
            "{} seed {seed}: {} vs {expected}",
            alg.name(),
            o.fitness
        );
        let tt = mm.split(&o.tour);
        assert!((tt.lengths[0] - tt.lengths[1]).abs() < 1e-6, "balanced: {:?}", tt.lengths);
    }
}

#[test]
fn local_search_never_worsens_and_reaches_a_2opt_optimum_on_small_instances() {
    let sym =
        TourProblem::new(parse(&tsplib("r12", "EUC_2D", &random_points(12, 8))).unwrap().matrix());
    let asym = TourProblem::new(asymmetric(12, 8));
    for p in [&sym, &asym] {
        let mut s = p.scratch();
        let mut rng = seeded(3);
        for _ in 0..50 {
            let mut t = random_tour(&mut rng, 12, 0);
            let before = p.fitness(&t);
            let after = p.improve(&mut s, &mut t);
            assert!(is_permutation(&t, 12));
            assert!(after <= before + 1e-9);
            assert!((p.fitness(&t) - after).abs() < 1e-9);
        }
    }
    // With 12 nodes and 10 neighbours, no 2-opt move of the symmetric result improves.
    let mut s = sym.scratch();
    let mut rng = seeded(4);
    for _ in 0..50 {
        let mut t = random_tour(&mut rng, 12, 0);
        let f = sym.improve(&mut s, &mut t);
        for i in 0..12 {
            for j in i + 2..12 {
                let mut u = t.clone();
                u[i + 1..=j].reverse();
                assert!(sym.fitness(&u) >= f - 1e-9, "2-opt ({i}, {j}) improves a local optimum");
            }
        }
    }
}

#[test]
fn swap_difference_turns_one_tour_into_the_other() {
    let mut rng = seeded(5);
    let mut ds = Default::default();
    for _ in 0..100 {
        let n = 2 + below(&mut rng, 0, 40);
        let a = random_tour(&mut rng, n, 0);
        let b = random_tour(&mut rng, n, 0);
        let mut v = Vec::new();
        difference(&a, &b, &mut ds, &mut v);
        assert!(v.len() < n);
        assert!(v.iter().all(|&(i, j)| i != 0 && j != 0), "position 0 stays");
        let mut x = b.clone();
        apply(&mut x, &v);
        assert_eq!(x, a);
        let mut w = v.clone();
        clamp(&mut w, 3, &mut rng);
        assert_eq!(w.len(), v.len().min(3));
        // kept in order: w is a subsequence of v
        let mut it = v.iter();
        assert!(w.iter().all(|s| it.any(|t| t == s)));
    }
}

#[test]
fn order_crossover_keeps_a_slice_and_makes_a_permutation() {
    let mut rng = seeded(6);
    let mut c = Vec::new();
    for _ in 0..200 {
        let a = random_tour(&mut rng, 15, 0);
        let b = random_tour(&mut rng, 15, 0);
        order_crossover(&a, &b, &mut rng, &mut c);
        assert!(is_permutation(&c, 15));
        assert_eq!(c[0], 0);
    }
}

#[test]
fn tsplib_distances() {
    let p = |x: f64, y: f64| [x, y, 0.0];
    use EdgeWeightType::*;
    assert_eq!(tsplib_distance(Euc2d, &p(0.0, 0.0), &p(3.0, 4.0)), 5.0);
    assert_eq!(tsplib_distance(Euc2d, &p(0.0, 0.0), &p(1.0, 1.0)), 1.0); // 1.414
    assert_eq!(tsplib_distance(Euc2d, &p(0.0, 0.0), &p(2.0, 3.0)), 4.0); // 3.606
    assert_eq!(tsplib_distance(Euc2d, &p(0.0, 0.0), &p(0.5, 0.0)), 1.0); // nint(0.5) = 1
    assert_eq!(tsplib_distance(Ceil2d, &p(0.0, 0.0), &p(1.0, 1.0)), 2.0);
    assert_eq!(tsplib_distance(Ceil2d, &p(0.0, 0.0), &p(3.0, 4.0)), 5.0);
    // ATT: r = sqrt(100 / 10) = 3.162, nint 3 < r, so 4; r = sqrt(90 / 10) = 3 exactly: 3.
    assert_eq!(tsplib_distance(Att, &p(0.0, 0.0), &p(10.0, 0.0)), 4.0);
    assert_eq!(tsplib_distance(Att, &p(0.0, 0.0), &p(9.0, 3.0)), 3.0);
    assert_eq!(tsplib_distance(Euc3d, &[0.0, 0.0, 0.0], &[1.0, 2.0, 2.0]), 3.0);
    assert_eq!(tsplib_distance(Euc3d, &[0.0, 0.0, 0.0], &[1.0, 1.0, 1.0]), 2.0); // 1.732
    assert!((real_distance(Euc2d, &p(0.0, 0.0), &p(1.0, 1.0)) - 2f64.sqrt()).abs() < 1e-15);
}

#[test]
fn tsplib_reader_accepts_the_usual_layouts() {
    let text = "NAME: tiny\nCOMMENT : three nodes : a comment with colons\nTYPE: TSP\nDIMENSION: 3\n\
                EDGE_WEIGHT_TYPE: EUC_3D\nNODE_COORD_SECTION\n2 1 0 0\n1 0 0 0\n3 0 2 0\n";
    let inst = parse(text).unwrap(); // no EOF, ids out of order
    assert_eq!(inst.name, "tiny");
    assert_eq!(inst.edge_weight_type, EdgeWeightType::Euc3d);
    assert_eq!(inst.coords[1], [1.0, 0.0, 0.0]);
    let m = inst.matrix();
    assert_eq!(m.cost(1, 2), 2.0); // sqrt(5) = 2.236
    let inst = parse(&tsplib("", "ATT", &[(0.0, 0.0), (1.0, 2.0)])).unwrap();
    assert_eq!(inst.name, "test", "empty NAME falls back to the file stem");
}

fn err(text: &str) -> (InstanceError, String) {
    let e = parse(text).unwrap_err();
    let msg = e.to_string();
    (e, msg)
}

const HEADER: &str = "NAME: t\nTYPE: TSP\nDIMENSION: 4\nEDGE_WEIGHT_TYPE: EUC_2D\n";

#[test]
fn tsplib_bad_input_is_a_clear_error() {
    // Truncated: EOF after 2 of 4 nodes.
    let (e, msg) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 0\n2 1 1\nEOF\n"));
    assert!(matches!(e, InstanceError::Truncated { found: 2, expected: 4, line: 8, .. }), "{e:?}");
    assert!(msg.starts_with("test.tsp:8:") && msg.contains("truncated"), "{msg}");
    // Truncated: the file just ends.
    let (e, _) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 0\n2 1 1\n3 2 2"));
    assert!(matches!(e, InstanceError::Truncated { found: 3, expected: 4, .. }), "{e:?}");
    // Unknown edge-weight type.
    let (e, msg) = err("NAME: t\nTYPE: TSP\nDIMENSION: 4\nEDGE_WEIGHT_TYPE: GEO\n");
    assert!(matches!(e, InstanceError::UnknownEdgeWeightType { line: 4, .. }), "{e:?}");
    assert!(msg.contains("GEO") && msg.contains("test.tsp:4"), "{msg}");
    // Garbage in a coordinate.
    let (e, msg) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 0\n2 1 x1\n"));
    assert!(matches!(e, InstanceError::NotANumber { line: 7, .. }), "{e:?}");
    assert!(msg.contains("'x1'"), "{msg}");
    let (e, _) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 NaN\n"));
    assert!(matches!(e, InstanceError::NotANumber { line: 6, .. }), "{e:?}");
    let (e, _) = err(&format!("{HEADER}NODE_COORD_SECTION\n1.5 0 0\n"));
    assert!(matches!(e, InstanceError::NotANumber { what: "node id", .. }), "{e:?}");
    let (e, _) = err("NAME: t\nDIMENSION: four\n");
    assert!(matches!(e, InstanceError::NotANumber { what: "DIMENSION", line: 2, .. }), "{e:?}");
    // Garbage as a keyword, or a whole file of it.
    let (e, _) = err("hello world\n");
    assert!(matches!(e, InstanceError::UnknownKeyword { line: 1, .. }), "{e:?}");
    let (e, _) = err("\u{0}\u{1}binary\n\u{ff}");
    assert!(matches!(e, InstanceError::UnknownKeyword { .. }), "{e:?}");
    let (e, _) = err("");
    assert!(matches!(e, InstanceError::MissingEdgeWeightType { .. }), "{e:?}");
    // Missing DIMENSION.
    let (e, msg) = err("NAME: t\nEDGE_WEIGHT_TYPE: EUC_2D\nNODE_COORD_SECTION\n1 0 0\n");
    assert!(matches!(e, InstanceError::MissingDimension { line: Some(3), .. }), "{e:?}");
    assert!(msg.contains("missing DIMENSION"), "{msg}");
    let (e, _) = err("NAME: t\nEDGE_WEIGHT_TYPE: EUC_2D\n");
    assert!(matches!(e, InstanceError::MissingDimension { line: None, .. }), "{e:?}");
    // Duplicate node ids.
    let (e, msg) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 0\n2 1 1\n2 3 3\n4 0 1\n"));
    assert!(matches!(e, InstanceError::DuplicateNode { id: 2, line: 8, first: 7, .. }), "{e:?}");
    assert!(msg.contains("duplicate node id 2"), "{msg}");
    // Ids out of range, wrong field counts, other types, zero dimension, repeated keywords.
    let (e, _) = err(&format!("{HEADER}NODE_COORD_SECTION\n5 0 0\n"));
    assert!(matches!(e, InstanceError::NodeOutOfRange { id: 5, .. }), "{e:?}");
    let (e, _) = err(&format!("{HEADER}NODE_COORD_SECTION\n1 0 0 0\n"));
    assert!(matches!(e, InstanceError::FieldCount { expected: 3, found: 4, .. }), "{e:?}");
    let (e, _) = err("NAME: t\nTYPE: ATSP\n");
    assert!(matches!(e, InstanceError::UnsupportedType { .. }), "{e:?}");
    let (e, _) = err("DIMENSION: 0\n");
    assert!(matches!(e, InstanceError::BadDimension { .. }), "{e:?}");
    let (e, _) = err("DIMENSION: 3\nDIMENSION: 3\n");
    assert!(matches!(e, InstanceError::Repeated { .. }), "{e:?}");
    let (e, _) = err(&format!("{HEADER}EDGE_WEIGHT_SECTION\n"));
    assert!(matches!(e, InstanceError::UnknownKeyword { .. }), "{e:?}");
    let (e, _) = err(HEADER);
    assert!(matches!(e, InstanceError::MissingCoordinates { .. }), "{e:?}");
    // A missing file names the file.
    let e = Instance::from_file(std::path::Path::new("/nonexistent/x.tsp")).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/x.tsp: cannot read"), "{e}");
}

/// Degenerate sizes (0 to 4 nodes) never panic and still give valid tours.
#[test]
fn tiny_instances_do_not_panic() {
    for n in 0..5 {
        let m =
            Matrix::from_fn(n, |i, j| (i as f64 - j as f64).abs() + if i < j { 0.5 } else { 0.0 });
        let p = TourProblem::new(m.clone());
        let open = TourProblem::new(m.clone().with_start(n.checked_sub(1)));
        let mm = MinMax2::new(m, 0);
        for alg in Algorithm::ALL {
            for ls in [false, true] {
                let prm = Params { pop: 4, iters: 3, seed: 1, local_search: ls };
                let o = alg.run(&p, &prm);
                assert!(is_permutation(&o.tour, n), "{} n {n}", alg.name());
                let o = alg.run(&open, &prm);
                assert!(is_permutation(&o.tour, n), "{} open n {n}", alg.name());
                let o = alg.run(&mm, &prm);
                assert!(is_permutation(&o.tour, n), "{} min-max n {n}", alg.name());
            }
        }
    }
}

/// The paper's setting (no local search, population 100, 500 iterations): GC-PSO with the operators
/// on edge sets finds a 20-point circle's polygon from random tours — the edge reading optimises by
/// itself, without the switch (the swap reading does not: 29–101 % above the polygon over seeds 1–5
/// when this test was written). The polygon is the optimum for the reason given for the 40-point
/// circle (points in convex position; rounding moves each of the 20 edges by at most 0.5, far less
/// than any other tour's excess).
#[test]
fn gcpso_on_edge_sets_reaches_a_small_circle_without_local_search() {
    let n = 20;
    let inst = parse(&tsplib("circle20", "EUC_2D", &circle(n, 1000.0, 0.0, 0.0, 0.3))).unwrap();
    let m = inst.matrix();
    let optimum = closed_length(&m, &(0..n as u32).collect::<Vec<_>>());
    let p = TourProblem::new(m);
    for seed in 1..=3 {
        let o = Algorithm::GcPsoEdges.run(&p, &params(seed, false));
        assert!(is_permutation(&o.tour, n));
        assert_eq!(o.fitness, optimum, "seed {seed}: {} vs {optimum}", o.fitness);
    }
}

/// Pins the swap reading's runs: the cell planner sequences with it, and the edge reading
/// shares its loop, so a change in the order of its random draws would change every cell plan
/// unnoticed. The values are those of `Algorithm::GcPso` before the edge reading was added, on
/// an asymmetric open-path instance; change them only on purpose.
#[test]
fn the_swap_reading_runs_as_before_the_edge_reading_was_added() {
    let p = TourProblem::new(asymmetric(25, 9).with_start(Some(3)));
    let run =
        |ls| Algorithm::GcPso.run(&p, &Params { pop: 20, iters: 40, seed: 5, local_search: ls });
    let off = run(false);
    assert_eq!(off.fitness, 12307.48213733352);
    assert_eq!(
        off.tour,
        [3, 6, 8, 22, 21, 13, 0, 4, 7, 2, 10, 14, 17, 18, 20, 11, 9, 24, 5, 19, 15, 23, 12, 16, 1]
    );
    assert_eq!(off.curve[10], 13490.488347335016);
    let on = run(true);
    assert_eq!(on.fitness, 6198.218568793662);
    assert_eq!(
        on.tour,
        [3, 16, 21, 13, 22, 8, 11, 24, 1, 6, 7, 12, 0, 5, 2, 19, 4, 18, 17, 15, 23, 20, 10, 9, 14]
    );
    assert_eq!(on.curve[10], 6212.901760010065);
}
