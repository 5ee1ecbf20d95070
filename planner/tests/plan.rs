//! The dual-robot plan on the default cell, under both cost models: every joint welded once by
//! a robot that reaches it, safely and without deadlock; reproducible by seed; the plan file
//! tied to the cell; the coordination diagram's bounds; the lazy model against the exhaustive.

mod common;
use common::{cell, costs, grid};
use weldcell_planner::cellplan::{PlanParams, plan, plan_file};
use weldcell_planner::costs::{CostMode, CostModel, CostParams, Node};
use weldcell_proto::plan::Plan;

fn params(seed: u64) -> PlanParams {
    PlanParams {
        pso: weldcell_planner::tsp::Params { pop: 40, iters: 100, seed, local_search: true },
    }
}

/// The plan of seed `seed` under `mode`, and the cost model it was made on: the
/// exhaustive model as it is, or the lazy one as the lazy planner left it (its candidate
/// moves and those planned on demand).
fn planned(mode: CostMode, seed: u64) -> (CostModel, weldcell_planner::cellplan::CellPlan) {
    match mode {
        CostMode::Exhaustive => {
            let mut m = costs().clone();
            let cp = plan(cell(), &mut m, &params(seed)).unwrap();
            (m, cp)
        }
        CostMode::Lazy => {
            let p = CostParams { mode, ..common::params() };
            let mut e = weldcell_planner::costs::CostEngine::with_grid(cell(), grid(), &p);
            let mut m = e.model().unwrap();
            let cp = weldcell_planner::cellplan::plan_lazily(cell(), &mut e, &mut m, &params(seed))
                .unwrap();
            (m, cp)
        }
    }
}

const MODES: [CostMode; 2] = [CostMode::Exhaustive, CostMode::Lazy];

/// The lazy model plans fewer moves than every pair, and the lazy plan's cell time is
/// near the exhaustive one's (the same seed; GC-PSO's spread over seeds is larger).
#[test]
fn the_lazy_planner_plans_fewer_moves_for_a_plan_as_fast() {
    let (lazy, lp) = planned(CostMode::Lazy, 3);
    let (_, ep) = planned(CostMode::Exhaustive, 3);
    assert!(lazy.known() < costs().known(), "{} of {}", lazy.known(), costs().known());
    assert!(lp.cell_time <= ep.cell_time * 1.05, "{} vs {}", lp.cell_time, ep.cell_time);
}

#[test]
fn every_joint_is_welded_once_by_a_robot_that_reaches_it_safely_and_without_deadlock() {
    for mode in MODES {
        welded_once_safely(mode);
    }
}

fn welded_once_safely(mode: CostMode) {
    let c = cell();
    let (costs, p) = planned(mode, 3);
    let mut seen = vec![0usize; c.joints.len()];
    for t in &p.tours {
        for &j in &t.order {
            seen[j] += 1;
            assert!(
                c.reach[j][t.robot].is_ok(),
                "joint {} given to {} which does not reach it",
                c.joints[j].id,
                c.robots[t.robot].id
            );
        }
    }
    assert!(seen.iter().all(|&n| n == 1), "{seen:?}");
    let pred = p.prediction.as_ref().expect("the final plan is simulated");
    // Balanced (|T1 − T2| < Tc), or the planner says why not: the balanced split is unsafe
    // or deadlocks under the coordinator's rules.
    assert_eq!(p.balanced, (pred.finish[0] - pred.finish[1]).abs() < c.process.balance_tolerance);
    assert!(p.balanced || p.note.is_some(), "T = {:?}", pred.finish);
    assert_eq!(p.cell_time, pred.finish[0].max(pred.finish[1]));
    // Simulated finish = tour time + time held (to one simulation step per piece).
    for (k, t) in p.tours.iter().enumerate() {
        let expect = t.time + pred.wait_time[k];
        assert!(
            (pred.finish[k] - expect).abs() < 0.05 + 1e-9,
            "robot {k}: {} vs {expect}",
            pred.finish[k]
        );
    }
    // The default cell's robots share bays: the wait rule acts, and nothing is violated.
    assert!(pred.waits.iter().sum::<u64>() >= 1, "{pred:?}");
    assert_eq!(pred.violations, 0);
    assert!(pred.min_robot_clearance >= c.process.d_safe);
    assert!(!pred.deadlock);
    // The tour time is the sum of the cost model's move times, home to home.
    for t in &p.tours {
        let rc = &costs.robots[t.robot];
        let mut nodes = vec![Node::Home];
        nodes.extend(t.order.iter().map(|&j| Node::Joint(j)));
        nodes.push(Node::Home);
        let sum: f64 = nodes.windows(2).map(|w| rc.edge(w[0], w[1]).unwrap().time).sum();
        assert!((sum - t.time).abs() < 1e-9);
        // 0.5 s per weld is in there.
        assert!(t.time >= t.order.len() as f64 * c.process.weld_time);
    }
    assert!(p.waits_modelled);
}

#[test]
fn the_coordination_diagram_s_bounds_give_the_zones_of_computing_every_state() {
    use weldcell_planner::coordination::Diagram;
    use weldcell_safety::Timeline;
    let c = cell();
    let (costs, p) = planned(CostMode::Lazy, 3);
    let f = plan_file(c, &costs, &p);
    let robots = [p.tours[0].robot, p.tours[1].robot];
    let lines = [
        Timeline::new(c, robots[0], &f.robots[0], f.time_model),
        Timeline::new(c, robots[1], &f.robots[1], f.time_model),
    ];
    let fast = Diagram::new(c, robots, [&lines[0], &lines[1]]);
    let exact = Diagram::exhaustive(c, robots, [&lines[0], &lines[1]]);
    assert_eq!(fast.n, exact.n);
    let mut kinds = [0usize; 3];
    for i in 0..fast.n[0] {
        for j in 0..fast.n[1] {
            let z = exact.zone(i, j);
            assert_eq!(fast.zone(i, j), z, "state ({i}, {j})");
            kinds[match z {
                weldcell_planner::coordination::Zone::Free => 0,
                weldcell_planner::coordination::Zone::Margin(_) => 1,
                weldcell_planner::coordination::Zone::Blocked => 2,
            }] += 1;
        }
    }
    // The plan's robots meet: every kind of state is there to compare.
    assert!(kinds.iter().all(|&k| k > 0), "{kinds:?}");
    assert_eq!(fast.schedule().map(|s| s.time), exact.schedule().map(|s| s.time));
}

#[test]
fn speed_bounds_kept_across_checks_are_the_ones_computed_afresh() {
    use weldcell_planner::coordination::{coordinate, coordinate_with};
    use weldcell_planner::simulate::{simulate, simulate_with};
    use weldcell_planner::speed_bounds::SpeedBounds;
    use weldcell_safety::timeline::{SPEED_HORIZON, SPEED_STEP};
    use weldcell_safety::{SpeedBound, Timeline};
    let c = cell();
    let (costs, p) = planned(CostMode::Lazy, 3);
    let f = plan_file(c, &costs, &p);
    let store = SpeedBounds::default();
    for (k, rp) in f.robots.iter().enumerate() {
        let r = p.tours[k].robot;
        let line = Timeline::new(c, r, rp, f.time_model);
        let fresh = SpeedBound::new(c, r, &line, SPEED_STEP, SPEED_HORIZON);
        let (a, b) = (store.get(c, r, &line), store.get(c, r, &line.clone()));
        assert!(std::sync::Arc::ptr_eq(&a, &b), "robot {r}: the same timeline computed twice");
        let mut t = 0.0;
        while t <= line.total() {
            assert_eq!(a.at(t), fresh.at(t), "robot {r} at {t} s");
            t += 0.0007;
        }
    }
    // The other robot's timeline is another bound.
    let l0 = Timeline::new(c, p.tours[0].robot, &f.robots[0], f.time_model);
    let other = store.get(c, p.tours[1].robot, &l0);
    assert!(!std::sync::Arc::ptr_eq(&other, &store.get(c, p.tours[0].robot, &l0)));
    // A shared store, used twice, changes neither the diagram's gates nor the simulation.
    for _ in 0..2 {
        assert_eq!(
            coordinate_with(c, &f, &store).map(|x| x.gates),
            coordinate(c, &f).map(|x| x.gates)
        );
        assert_eq!(simulate_with(c, &costs, &p, &store), simulate(c, &costs, &p));
    }
}

#[test]
fn the_plan_is_reproducible_by_seed() {
    for mode in MODES {
        assert_eq!(planned(mode, 5).1, planned(mode, 5).1, "{mode:?}");
    }
}

#[test]
fn the_plan_file_is_tied_to_the_cell_and_its_paths_connect() {
    for mode in MODES {
        plan_file_connects(mode);
    }
}

fn plan_file_connects(mode: CostMode) {
    let c = cell();
    let (costs, p) = planned(mode, 3);
    let f = plan_file(c, &costs, &p);
    let bytes = f.encode();
    let back = Plan::decode(&bytes, &c.hash).unwrap();
    assert!(Plan::decode(&bytes, "another-cell").is_err());
    assert_eq!(back.robots.iter().map(|r| r.tasks.len()).sum::<usize>(), c.joints.len());
    for (rp, t) in back.robots.iter().zip(&p.tours) {
        let mut at = rp.start;
        for task in &rp.tasks {
            let first = task.path.first().unwrap().q;
            let last = task.path.last().unwrap().q;
            assert!(first.iter().zip(&at).all(|(a, b)| (a - b).abs() < 1e-9));
            assert!(last.iter().zip(&task.approach_q).all(|(a, b)| (a - b).abs() < 1e-9));
            at = task.approach_q;
        }
        assert!(
            rp.end
                .last()
                .unwrap()
                .q
                .iter()
                .zip(&c.robots[t.robot].home)
                .all(|(a, b)| (a - b).abs() < 1e-9)
        );
    }
}
