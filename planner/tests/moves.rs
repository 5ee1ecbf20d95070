//! Every move of the default cell's cost model is collision free for gun and arm under an
//! independent dense re-check, the oracle below: it poses the capsules with its own forward
//! kinematics (the URDF chain's origins and axes composed here, not `Chain::link_poses` or
//! `Robot::pose_capsules`), follows each path as the agents execute it (linear joint
//! interpolation between the path's samples, `weldcell_safety::timeline::Piece::at`), subdivided until no
//! capsule end and not the TCP moves more than 1 mm between samples (so no point of a capsule
//! does: a capsule is rigid), and tests every capsule grown by `d_ws` against the exact mesh
//! as a parry3d-f64 `TriMesh` (`query::intersection_test`, no distances, no model clearance
//! code, no grid). Air moves run between approach points and home: every capsule, the torch
//! tip included, keeps `d_ws` (the tip is exempt only inside the standoff, which is not part of
//! a move; the approach and retract are checked by their own test, with the tip exempt).
//!
//! A surface test alone cannot tell a capsule wholly inside a closed part from one outside.
//! Every path is certified outside by continuity: home is outside the mesh's bounding box, a
//! move from a certified configuration whose samples (each ≤ 1 mm from the last, less than the
//! grown capsules' diameters) never touch the surface stays outside, and a joint's approach
//! configuration is certified by the end of the checked move from home.

use nalgebra::{Isometry3, UnitQuaternion};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, TriMesh};
use weldcell_model::Cell;
use weldcell_model::geometry::P3;
use weldcell_model::kinematics::Joints;
use weldcell_model::robot::Robot;
use weldcell_planner::costs::{Edge, Node};
use weldcell_planner::moves::{Avoidance, MovePlanner};

mod common;
use common::{cell, costs, grid};

/// Largest displacement of any capsule end or the TCP between two checked samples (m).
const STEP: f64 = 0.001;
/// What a grown capsule may miss `d_ws` by before it counts as touching (m): rounding only.
const TOLERANCE: f64 = 1e-6;

/// The oracle's own forward kinematics: world poses of the base link and of every joint's
/// child link, in `Robot::capsules`' link order, from the chain's fixed origins and axes.
fn link_poses(robot: &Robot, q: &Joints) -> Vec<Isometry3<f64>> {
    let mut t = robot.base;
    let mut out = Vec::with_capacity(robot.chain.joints.len() + 1);
    out.push(t);
    for j in &robot.chain.joints {
        t *= j.origin;
        if let (Some(axis), Some(i)) = (j.axis, j.index) {
            t *= UnitQuaternion::from_axis_angle(&axis, q[i]);
        }
        out.push(t);
    }
    out
}

/// Every capsule's two axis ends (in `Robot::capsules` order), then the TCP, in the world.
fn points(robot: &Robot, q: &Joints) -> Vec<P3> {
    let links = link_poses(robot, q);
    let mut out = Vec::with_capacity(2 * robot.capsules.len() + 1);
    for c in &robot.capsules {
        let t = links[c.link];
        out.push(t * c.a);
        out.push(t * c.b);
    }
    let flange = *links.last().unwrap();
    out.push(P3::from((flange * robot.tool.tcp).translation.vector));
    out
}

fn moved(a: &[P3], b: &[P3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

fn pv(p: &P3) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

/// A sample that comes closer to the workpiece than `d_ws`.
#[derive(Debug)]
#[allow(dead_code)] // Read through `Debug` in the failure message.
struct Violation {
    /// Which path.
    path: String,
    /// The capsule.
    part: String,
    /// Index of the dense sample along the path, and of the path sample it follows.
    sample: usize,
    after_path_sample: usize,
    /// parry's distance from the capsule (not grown) to the mesh (m).
    distance: f64,
    /// The triangle touched.
    triangle: u32,
    q: Joints,
}

#[derive(Debug, Default)]
struct Tally {
    /// Dense samples checked.
    samples: usize,
    /// Capsule–mesh intersection tests.
    tests: usize,
    /// Largest capsule-end / TCP displacement between consecutive dense samples (m).
    max_step: f64,
    violations: Vec<Violation>,
}

impl Tally {
    fn merge(&mut self, o: Tally) {
        self.samples += o.samples;
        self.tests += o.tests;
        self.max_step = self.max_step.max(o.max_step);
        self.violations.extend(o.violations);
    }
}

struct Oracle {
    mesh: TriMesh,
    d_ws: f64,
}

impl Oracle {
    fn new(c: &Cell) -> Oracle {
        let m = &c.workpiece.mesh;
        let v = m.vertices.iter().map(pv).collect();
        Oracle { mesh: TriMesh::new(v, m.triangles.clone()).unwrap(), d_ws: c.process.d_ws }
    }

    /// Whether every capsule of `robot` posed at `pts`, grown by `d_ws`, lies outside the
    /// mesh's bounding box (and so outside the part).
    fn outside_bounds(&self, robot: &Robot, pts: &[P3]) -> bool {
        let bb = self.mesh.local_aabb();
        robot.capsules.iter().enumerate().all(|(k, c)| {
            let r = c.radius + self.d_ws;
            let (a, b) = (pts[2 * k], pts[2 * k + 1]);
            (0..3).any(|i| a[i].max(b[i]) + r < bb.mins[i] || a[i].min(b[i]) - r > bb.maxs[i])
        })
    }

    /// Tests one configuration: every capsule (but the tip when `exempt_tip`) grown by `d_ws`
    /// against the mesh.
    #[allow(clippy::too_many_arguments)]
    fn test(
        &self,
        robot: &Robot,
        path: &dyn Fn() -> String,
        q: &Joints,
        pts: &[P3],
        exempt_tip: bool,
        at: (usize, usize),
        tally: &mut Tally,
    ) {
        tally.samples += 1;
        for (k, c) in robot.capsules.iter().enumerate() {
            if exempt_tip && c.tip {
                continue;
            }
            tally.tests += 1;
            let (a, b) = (pv(&pts[2 * k]), pv(&pts[2 * k + 1]));
            let grown = Capsule::new(a, b, c.radius + self.d_ws - TOLERANCE);
            let hit =
                query::intersection_test(&Pose::IDENTITY, &grown, &Pose::IDENTITY, &self.mesh)
                    .unwrap();
            if hit.intersecting && tally.violations.len() < 50 {
                let bare = Capsule::new(a, b, c.radius);
                let distance = query::distance(&Pose::IDENTITY, &bare, &Pose::IDENTITY, &self.mesh)
                    .unwrap()
                    .distance;
                tally.violations.push(Violation {
                    path: path(),
                    part: c.name.clone(),
                    sample: at.0,
                    after_path_sample: at.1,
                    distance,
                    triangle: hit.subshape2,
                    q: *q,
                });
            }
        }
    }

    /// Follows `path` (joint samples, executed linearly in joint space between them) in
    /// steps of at most [`STEP`] of any capsule end and the TCP, testing every step's end.
    /// Returns the posed points of the last sample.
    fn walk(
        &self,
        robot: &Robot,
        label: &dyn Fn() -> String,
        path: &[Joints],
        exempt_tip: bool,
        tally: &mut Tally,
    ) -> Vec<P3> {
        assert!(path.iter().all(|q| robot.within_limits(q)), "{} leaves the joint limits", label());
        let mut dense = 0;
        let mut pa = points(robot, &path[0]);
        self.test(robot, label, &path[0], &pa, exempt_tip, (0, 0), tally);
        for (k, w) in path.windows(2).enumerate() {
            let pb = points(robot, &w[1]);
            // Subdivide [a, b] until each piece moves no point more than STEP.
            let mut stack = vec![(w[1], pb.clone())];
            let (mut qa, mut pts_a) = (w[0], pa);
            while let Some((qb, pts_b)) = stack.pop() {
                let d = moved(&pts_a, &pts_b);
                if d <= STEP {
                    dense += 1;
                    tally.max_step = tally.max_step.max(d);
                    self.test(robot, label, &qb, &pts_b, exempt_tip, (dense, k), tally);
                    (qa, pts_a) = (qb, pts_b);
                } else {
                    let n = ((d / STEP).ceil() as usize).max(2);
                    stack.push((qb, pts_b));
                    for s in (1..n).rev() {
                        let q = lerp(&qa, &qb, s as f64 / n as f64);
                        stack.push((q, points(robot, &q)));
                    }
                }
            }
            pa = pts_a;
        }
        pa
    }
}

/// Node configuration as the plan file gives it (approach point or home).
fn node_q(c: &Cell, r: usize, n: Node) -> Joints {
    match n {
        Node::Home => c.robots[r].home,
        Node::Joint(j) => c.reach[j][r].as_ref().unwrap().approach,
    }
}

/// What the agent executes for `e`: its samples, from the configuration it stands at before
/// the move (home or the approach point) to the one the next piece starts from.
fn executed(c: &Cell, r: usize, e: &Edge) -> Vec<Joints> {
    let mut q = vec![node_q(c, r, e.from)];
    q.extend(e.samples.iter().copied());
    q.push(node_q(c, r, e.to));
    q.dedup();
    q
}

/// The cost model's moves are planned once per unordered pair: `from` is home or the lower
/// joint, and the opposite edge is the same path reversed (checked by the caller).
fn is_forward(e: &Edge) -> bool {
    match (e.from, e.to) {
        (Node::Home, Node::Joint(_)) => true,
        (Node::Joint(a), Node::Joint(b)) => a < b,
        _ => false,
    }
}

#[test]
fn every_move_of_both_robots_keeps_d_ws_under_the_parry_oracle_at_1_mm() {
    let c = cell();
    let m = costs();
    let oracle = Oracle::new(c);
    let t0 = std::time::Instant::now();
    let mut total = Tally::default();
    for (r, rc) in m.robots.iter().enumerate() {
        let robot = &c.robots[r];
        let forward: Vec<&Edge> = rc.edges.iter().filter(|e| is_forward(e)).collect();
        // The other direction of every forward edge is its path reversed, to the bit; so
        // checking the forward path checks both.
        let mut reversed = 0;
        for e in &forward {
            let back = rc.edge(e.to, e.from).expect("both directions of a planned pair");
            let mut s = back.samples.clone();
            s.reverse();
            let bits = |v: &[Joints]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&s), bits(&e.samples), "{} {:?}→{:?}", rc.robot, e.to, e.from);
            reversed += 1;
        }
        assert!(!forward.is_empty());
        assert_eq!(forward.len() + reversed, rc.edges.len(), "{}: every edge accounted", rc.robot);
        // Home is certified outside the part by the bounding box.
        assert!(
            oracle.outside_bounds(robot, &points(robot, &robot.home)),
            "{}: home is not clear of the mesh's bounding box",
            rc.robot
        );
        // Both robots' moves, split over two threads.
        let (tally, ends): (Tally, Vec<(Node, Vec<P3>)>) = std::thread::scope(|s| {
            let handles: Vec<_> = (0..2)
                .map(|t| {
                    let (forward, oracle) = (&forward, &oracle);
                    s.spawn(move || {
                        let mut tally = Tally::default();
                        let mut ends = Vec::new();
                        for e in forward.iter().skip(t).step_by(2) {
                            let label = || format!("{} {:?}→{:?}", rc.robot, e.from, e.to);
                            let path = executed(c, r, e);
                            let last = oracle.walk(robot, &label, &path, false, &mut tally);
                            if e.from == Node::Home {
                                ends.push((e.to, last));
                            }
                        }
                        (tally, ends)
                    })
                })
                .collect();
            let mut tally = Tally::default();
            let mut ends = Vec::new();
            for h in handles {
                let (t, e) = h.join().unwrap();
                tally.merge(t);
                ends.extend(e);
            }
            (tally, ends)
        });
        // Every joint-to-joint move starts where a checked move from home ended (the same
        // approach configuration), so it starts outside the part too.
        for e in forward.iter().filter(|e| e.from != Node::Home) {
            let start = points(robot, &node_q(c, r, e.from));
            let end = ends.iter().find(|(n, _)| *n == e.from).map(|(_, p)| p);
            assert!(
                end.is_some_and(|p| moved(p, &start) <= STEP),
                "{} {:?}→{:?} starts where no checked move from home ends",
                rc.robot,
                e.from,
                e.to
            );
        }
        eprintln!(
            "{}: {} moves ({} paths) checked, {} samples, {} capsule tests, largest step {:.3} mm",
            rc.robot,
            rc.edges.len(),
            forward.len(),
            tally.samples,
            tally.tests,
            tally.max_step * 1e3
        );
        total.merge(tally);
    }
    eprintln!(
        "oracle: {} samples, {} capsule tests in {:.1} s",
        total.samples,
        total.tests,
        t0.elapsed().as_secs_f64()
    );
    assert!(total.max_step <= STEP);
    assert!(total.violations.is_empty(), "closer than d_ws: {:#?}", total.violations);
}

/// The approach and the retract (approach configuration ↔ weld configuration, linear in
/// joint space as the agents run them): every capsule but the torch tip keeps `d_ws`.
#[test]
fn approaches_keep_d_ws_for_all_but_the_tip_under_the_parry_oracle() {
    let c = cell();
    let oracle = Oracle::new(c);
    let mut tally = Tally::default();
    let mut n = 0;
    for j in 0..c.joints.len() {
        for (r, robot) in c.robots.iter().enumerate() {
            let Ok(reach) = &c.reach[j][r] else { continue };
            let label = || format!("{} approach of joint {}", robot.id, c.joints[j].id);
            oracle.walk(robot, &label, &[reach.approach, reach.weld.q], true, &mut tally);
            n += 1;
        }
    }
    eprintln!("{n} approaches, {} samples, {} capsule tests", tally.samples, tally.tests);
    assert!(n >= c.joints.len());
    assert!(tally.violations.is_empty(), "closer than d_ws: {:#?}", tally.violations);
}

/// The oracle finds what it should: its forward kinematics agrees with the model's, the
/// tip on the seam fails it, and so does the cost model's closest move when asked for a
/// little more clearance than it keeps.
#[test]
fn the_oracle_sees_a_gun_in_the_part() {
    let c = cell();
    let oracle = Oracle::new(c);
    let (j, r) = (0..c.joints.len())
        .flat_map(|j| (0..c.robots.len()).map(move |r| (j, r)))
        .find(|&(j, r)| c.reach[j][r].is_ok())
        .unwrap();
    let robot = &c.robots[r];
    let reach = c.reach[j][r].as_ref().unwrap();
    for q in [robot.home, reach.approach, reach.weld.q] {
        let ours = points(robot, &q);
        let model = robot.posed(&q);
        for (k, cap) in model.caps.iter().enumerate() {
            assert!((ours[2 * k] - cap.a).norm() < 1e-9 && (ours[2 * k + 1] - cap.b).norm() < 1e-9);
        }
        assert!((ours.last().unwrap().coords - robot.tcp(&q).translation.vector).norm() < 1e-9);
    }
    // At the weld the tip touches the seam: the full check fails there, the tip exempt passes
    // only if the body clears; the move from the approach to the weld and on fails.
    let mut tally = Tally::default();
    oracle.walk(
        robot,
        &|| "to the weld".into(),
        &[reach.approach, reach.weld.q],
        false,
        &mut tally,
    );
    assert!(!tally.violations.is_empty());
    assert!(
        tally.violations.iter().all(|v| robot.capsules.iter().any(|c| c.tip && c.name == v.part))
    );
    assert!(tally.violations[0].distance < c.process.d_ws);
    // On the cost model's own moves: the move that comes closest (by the planner's
    // measure at its samples) fails an oracle that asks 0.5 mm more than it keeps.
    for (r, rc) in costs().robots.iter().enumerate() {
        let e = rc.edges.iter().min_by(|x, y| x.min_clearance.total_cmp(&y.min_clearance)).unwrap();
        let strict = Oracle { d_ws: e.min_clearance + 0.0005, ..Oracle::new(c) };
        let mut tally = Tally::default();
        let label = || format!("{} {:?}→{:?}", rc.robot, e.from, e.to);
        strict.walk(&c.robots[r], &label, &executed(c, r, e), false, &mut tally);
        assert!(!tally.violations.is_empty(), "{}: {}", label(), e.min_clearance);
    }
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
    let oracle = Oracle::new(c);
    let mut tally = Tally::default();
    // Joints 1 → 4 and 1 → 7 (indices 0, 3, 6): across one and two ribs.
    for (a, b) in [(0, 3), (0, 6)] {
        let m = mp.plan(0, &q(a), &q(b)).unwrap();
        assert!(m.avoided);
        let label = || format!("colony {a}→{b}");
        oracle.walk(&c.robots[0], &label, &m.samples, false, &mut tally);
    }
    assert!(tally.violations.is_empty(), "closer than d_ws: {:#?}", tally.violations);
}
