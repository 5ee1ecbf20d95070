//! Every move of the default cell's cost model is collision free for gun and arm under an
//! independent dense re-check: configurations interpolated so that no capsule end moves more
//! than 1 mm, distances against the exact mesh (parry3d-f64's TriMesh for a sample of moves,
//! the model's exact query — itself property-tested against parry and brute force — for all),
//! with at least d_ws clearance.

use std::sync::OnceLock;

use weldcell_model::Cell;
use weldcell_model::clearance::{WorkpieceParts, robot_workpiece};
use weldcell_model::kinematics::Joints;
use weldcell_model::parry;
use weldcell_planner::costs::{CostModel, CostParams, Node, compute, grid_params};
use weldcell_planner::grid::VoxelGrid;
use weldcell_planner::moves::{Avoidance, MovePlanner};

fn cell() -> &'static Cell {
    static C: OnceLock<Cell> = OnceLock::new();
    C.get_or_init(|| Cell::load_default().unwrap())
}

fn params() -> CostParams {
    CostParams { avoidance: Avoidance::AStar, ..CostParams::default() }
}

fn grid() -> &'static VoxelGrid {
    static G: OnceLock<VoxelGrid> = OnceLock::new();
    G.get_or_init(|| {
        VoxelGrid::build(&cell().workpiece.mesh, &grid_params(cell(), &params())).unwrap()
    })
}

fn costs() -> &'static CostModel {
    static M: OnceLock<CostModel> = OnceLock::new();
    M.get_or_init(|| compute(cell(), grid(), &params()))
}

/// Configurations between consecutive samples such that no capsule end moves more than 1 mm.
fn dense(r: usize, samples: &[Joints]) -> Vec<Joints> {
    let robot = &cell().robots[r];
    let mut out = vec![samples[0]];
    for w in samples.windows(2) {
        let (a, b) = (robot.posed(&w[0]), robot.posed(&w[1]));
        let moved = a
            .caps
            .iter()
            .zip(&b.caps)
            .map(|(x, y)| (x.a - y.a).norm().max((x.b - y.b).norm()))
            .fold(0.0, f64::max);
        let k = ((moved / 0.001).ceil() as usize).max(1);
        for s in 1..=k {
            let t = s as f64 / k as f64;
            out.push(std::array::from_fn(|i| w[0][i] + (w[1][i] - w[0][i]) * t));
        }
    }
    out
}

#[test]
fn every_move_keeps_d_ws_from_the_workpiece() {
    let c = cell();
    let m = costs();
    let d_ws = c.process.d_ws;
    for (r, rc) in m.robots.iter().enumerate() {
        assert!(!rc.edges.is_empty());
        for e in &rc.edges {
            let robot = &c.robots[r];
            for q in dense(r, &e.samples) {
                assert!(
                    robot.within_limits(&q),
                    "{} {:?}→{:?} leaves the joint limits",
                    rc.robot,
                    e.from,
                    e.to
                );
                let p = robot.posed(&q);
                let cl =
                    robot_workpiece(robot, &p, &c.workpiece, WorkpieceParts::All, f64::INFINITY)
                        .unwrap();
                assert!(
                    cl.distance >= d_ws,
                    "{} {:?}→{:?}: {} at {:.5} m",
                    rc.robot,
                    e.from,
                    e.to,
                    robot.capsules[cl.part1].name,
                    cl.distance
                );
            }
        }
    }
}

#[test]
fn moves_that_needed_avoidance_pass_parry_at_1_mm() {
    let c = cell();
    let m = costs();
    let mesh = parry::trimesh(&c.workpiece.mesh).unwrap();
    let mut checked = 0;
    for (r, rc) in m.robots.iter().enumerate() {
        // One direction of each avoided pair, at most 12 per robot.
        for e in rc
            .edges
            .iter()
            .filter(|e| {
                e.avoided && matches!((e.from, e.to), (Node::Joint(a), Node::Joint(b)) if a < b)
            })
            .take(6)
        {
            let robot = &c.robots[r];
            for q in dense(r, &e.samples) {
                for cap in &robot.posed(&q).caps {
                    let (pc, sc) = parry::capsule(cap);
                    let d = parry3d_f64::query::distance(
                        &pc,
                        &sc,
                        &parry3d_f64::math::Pose::IDENTITY,
                        &mesh,
                    )
                    .unwrap()
                    .distance;
                    assert!(
                        d >= c.process.d_ws - 2e-5,
                        "{} {:?}→{:?}: parry {d}",
                        rc.robot,
                        e.from,
                        e.to
                    );
                }
            }
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} avoided moves checked");
}

#[test]
fn the_cost_model_covers_every_reachable_pair() {
    let c = cell();
    let m = costs();
    for (r, rc) in m.robots.iter().enumerate() {
        let n = (0..c.joints.len()).filter(|&j| c.reach[j][r].is_ok()).count();
        assert_eq!(rc.joints.len(), n);
        // Every ordered pair among joints and home, planned or explained.
        assert_eq!(rc.edges.len() + rc.infeasible.len(), (n + 1) * n, "{}", rc.robot);
        for e in &rc.edges {
            let start = match e.from {
                Node::Home => c.robots[r].home,
                Node::Joint(j) => c.reach[j][r].as_ref().unwrap().approach,
            };
            assert!(e.samples[0].iter().zip(&start).all(|(a, b)| (a - b).abs() < 1e-9));
            assert!(e.time > 0.0 && e.length >= 0.0);
            assert!(e.time >= e.length / c.process.travel_speed);
        }
        // The default cell needs real avoidance work.
        assert!(rc.edges.iter().filter(|e| e.avoided).count() * 100 >= rc.edges.len() * 15);
    }
}

#[test]
fn the_colony_plans_blocked_moves_that_pass_the_arm_check() {
    let c = cell();
    let mp =
        MovePlanner { cell: c, grid: grid(), aco: Default::default(), avoidance: Avoidance::Aco };
    let q = |j: usize| c.reach[j][0].as_ref().unwrap().approach;
    // Joints 1 → 4 and 1 → 7 (indices 0, 3, 6): across one and two ribs.
    for (a, b) in [(0, 3), (0, 6)] {
        let m = mp.plan(0, &q(a), &q(b)).unwrap();
        assert!(m.avoided);
        for s in dense(0, &m.samples) {
            let p = c.robots[0].posed(&s);
            let cl =
                robot_workpiece(&c.robots[0], &p, &c.workpiece, WorkpieceParts::All, f64::INFINITY)
                    .unwrap();
            assert!(cl.distance >= c.process.d_ws);
        }
    }
}

mod dual_robot_plan {
    use super::*;
    use weldcell_planner::cellplan::{PlanParams, plan, plan_file};
    use weldcell_proto::plan::Plan;

    fn params(seed: u64) -> PlanParams {
        PlanParams {
            pso: weldcell_planner::tsp::Params { pop: 40, iters: 100, seed, local_search: true },
        }
    }

    #[test]
    fn every_joint_is_welded_once_by_a_robot_that_reaches_it_safely_and_without_deadlock() {
        let c = cell();
        let p = plan(c, costs(), &params(3)).unwrap();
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
        assert_eq!(
            p.balanced,
            (pred.finish[0] - pred.finish[1]).abs() < c.process.balance_tolerance
        );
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
            let rc = &costs().robots[t.robot];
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
        use weldcell_robot_agents::Timeline;
        let c = cell();
        let p = plan(c, costs(), &params(3)).unwrap();
        let f = plan_file(c, costs(), &p);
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
    fn the_plan_is_reproducible_by_seed() {
        let c = cell();
        assert_eq!(plan(c, costs(), &params(5)).unwrap(), plan(c, costs(), &params(5)).unwrap());
    }

    #[test]
    fn the_plan_file_is_tied_to_the_cell_and_its_paths_connect() {
        let c = cell();
        let p = plan(c, costs(), &params(3)).unwrap();
        let f = plan_file(c, costs(), &p);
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
}
