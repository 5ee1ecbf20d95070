//! Deadlock freedom with three and four robots, by enumeration: every interleaving of the
//! robots' progress through a small plan, judged by the real safety core with the plan's
//! gates and paths, as the coordinator sets them.
//!
//! The cells are the default cell's part with a third robot at one end and a fourth at the
//! other (written to a temporary directory). Each robot's plan welds the joint nearest the
//! part's centre that it reaches, that no other robot took and that some order passes with
//! every robot before it: home → approach → weld → home, so the robots' work overlaps in the
//! middle. The gates are the planner's ([`planned_gates`]: every pair's conflicts as zones in
//! one order). The core runs with the cell's own configuration, the planner's. A state is
//! each robot's progress on its timeline; in each state every robot reports its pose to the
//! core (one round: one lease of the agents' clocks), and each robot whose lease is `Go` may
//! make one lease of planned work at the lease's speed — each of them a successor. A state in
//! which no robot has `Go` moves on only by time passing (the same poses, one round later).
//! States are told apart by the progress (on a grid of a quarter lease), the core's waits and
//! the rounds passed without progress.
//!
//! **Invariant**: in every reachable state that is not the end, some robot may move within
//! the stall timeout — no dead end, no deadlock stop, no violation; the core's waits never
//! form a ring; and the core never lets a robot past a gate that holds it by the rule of
//! [`weldcell_safety::gates::holds`] (no gate released by a stall or a ring). The enumeration
//! must also meet waits (the plans do conflict), or it proves nothing.

use std::collections::HashSet;

use weldcell_model::Cell;
use weldcell_model::files::DEFAULT_CELL;
use weldcell_model::kinematics::Joints;
use weldcell_planner::cellplan::planned_gates;
use weldcell_planner::coordination::Diagram;
use weldcell_proto::plan::{PLAN_FORMAT, Plan, RobotPlan, Task, TimeModel, Waypoint};
use weldcell_proto::wire::MotionState;
use weldcell_safety::timeline::{self, SpeedBound};
use weldcell_safety::{CellEvent, Config, Core, Event, Lease, Motion, Pose, Timeline};

fn cell_with(n: usize) -> Cell {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in DEFAULT_CELL {
        std::fs::write(dir.path().join(name), bytes).unwrap();
    }
    let toml = DEFAULT_CELL.iter().find(|(f, _)| *f == "cell.toml").unwrap().1;
    let mut toml = String::from_utf8(toml.to_vec()).unwrap();
    let extra = [("r3", 1.3, std::f64::consts::PI), ("r4", -1.3, 0.0)];
    for (id, x, yaw) in extra.iter().take(n - 2) {
        toml.push_str(&format!(
            "\n[[robots]]\nid = \"{id}\"\nurdf = \"irb2400.urdf\"\nbase = {{ xyz = [{x}, 0.0, 0.0], rpy = [0.0, 0.0, {yaw}] }}\ntool = \"gtaw\"\nhome_deg = [0.0, -20.0, 10.0, 0.0, 80.0, 0.0]\n"
        ));
    }
    std::fs::write(dir.path().join("cell.toml"), toml).unwrap();
    Cell::load(&dir.path().join("cell.toml")).unwrap()
}

fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

/// The small plan: each robot to the joint nearest the centre that it reaches, that no other
/// robot took and whose way there some order passes with every robot before it (the pair's
/// coordination diagram has a schedule), and back; joint-space paths.
fn plan(cell: &Cell) -> Plan {
    let n = cell.robots.len();
    let centre = (0..cell.joints.len())
        .map(|j| cell.approach_point(j).coords)
        .sum::<nalgebra::Vector3<f64>>()
        / cell.joints.len() as f64;
    let part = |r: usize, j: usize| -> RobotPlan {
        let robot = &cell.robots[r];
        let reach = cell.reach[j][r].as_ref().unwrap();
        let wp = |q: Joints| {
            let p = robot.tcp(&q).translation.vector;
            Waypoint { tcp: [p.x, p.y, p.z], q }
        };
        let leg = |a: &Joints, b: &Joints| -> Vec<Waypoint> {
            (0..=8).map(|k| wp(lerp(a, b, k as f64 / 8.0))).collect()
        };
        RobotPlan {
            robot: robot.id.clone(),
            start: robot.home,
            tasks: vec![Task {
                joint: cell.joints[j].id.clone(),
                reversal_before: false,
                path: leg(&robot.home, &reach.approach),
                approach_q: reach.approach,
                weld_q: reach.weld.q,
            }],
            end: leg(&reach.approach, &robot.home),
            gates: Vec::new(),
            lead_in: 0,
        }
    };
    let mut taken: Vec<usize> = Vec::new();
    let mut robots: Vec<RobotPlan> = Vec::new();
    for r in 0..n {
        let mut js: Vec<usize> = (0..cell.joints.len())
            .filter(|&j| cell.reach[j][r].is_ok() && !taken.contains(&j))
            .collect();
        let d = |j: usize| (cell.approach_point(j).coords - centre).norm();
        js.sort_by(|&a, &b| d(a).total_cmp(&d(b)));
        let mine = js
            .into_iter()
            .map(|j| (j, part(r, j)))
            .find(|(_, rp)| {
                let line = Timeline::new(cell, r, rp, TimeModel::Limits);
                robots.iter().enumerate().all(|(e, other)| {
                    let before = Timeline::new(cell, e, other, TimeModel::Limits);
                    Diagram::new(cell, [e, r], [&before, &line]).schedule().is_some()
                })
            })
            .expect("the robot reaches a joint some order passes");
        taken.push(mine.0);
        robots.push(mine.1);
    }
    Plan {
        format: PLAN_FORMAT,
        cell_name: cell.name.clone(),
        cell_hash: cell.hash.clone(),
        robots,
        predicted_cell_time: 0.0,
        time_model: TimeModel::Limits,
        cell_path: None,
        version: 1,
        frozen: Vec::new(),
        left_out: Vec::new(),
    }
}

/// A state as told apart: progress on the grid, the core's waits, rounds idle and slow.
type Seen = (Vec<i64>, Vec<Option<usize>>, usize, usize);

#[derive(Clone)]
struct Node {
    core: Core,
    /// Planned work done per robot (s).
    at: Vec<f64>,
    idle: usize,
    /// Rounds moved without leaving the state's grid cell (slowed robots).
    slow: usize,
    round: u64,
}

/// Enumerates every interleaving for `n` robots: (states, states with a wait, gates).
fn enumerate(n: usize) -> (usize, usize, usize) {
    let cell = cell_with(n);
    let file = plan(&cell);
    let gates = planned_gates(&cell, &file).expect("the plan has an order");
    let lines: Vec<Timeline> =
        (0..n).map(|r| Timeline::new(&cell, r, &file.robots[r], file.time_model)).collect();
    let bounds: Vec<SpeedBound> = (0..n)
        .map(|r| {
            SpeedBound::new(&cell, r, &lines[r], timeline::SPEED_STEP, timeline::SPEED_HORIZON)
        })
        .collect();
    // One round is one step of the slowest robot's planned work: no robot outruns its plan.
    // One round is one lease of the cell's configuration, the planner's.
    let dt = Config::for_cell(&cell).lease;
    // A robot with Go moves one step: the lease is one step, the deadline covers a round.
    // The joint-space legs are not planned around the part: the robot–robot rules alone.
    let cfg = Config {
        judge_workpiece: false,
        deadline: 1.5 * dt,
        loss_timeout: 10.0 * dt,
        ..Config::for_cell(&cell)
    };
    let max_idle = (cfg.stall_timeout / dt).ceil() as usize + 3;
    let mut core = Core::new(cfg, n);
    core.set_gates(gates.clone());
    for (r, line) in lines.iter().enumerate() {
        core.set_path(r, line.clone());
        core.step(&cell, Event::Joined { robot: r, session: 1 + r as u64 }, 0.0);
    }
    let mut stack = vec![Node { core, at: vec![0.0; n], idle: 0, slow: 0, round: 0 }];
    let mut seen: HashSet<Seen> = HashSet::new();
    // States are told apart on a grid of a quarter step.
    let cell_of =
        |at: &[f64]| -> Vec<i64> { at.iter().map(|p| (4.0 * p / dt).round() as i64).collect() };
    let (mut states, mut waited) = (0usize, 0usize);
    while let Some(mut node) = stack.pop() {
        node.round += 1;
        let now = node.round as f64 * dt;
        for r in 0..n {
            let progress = node.at[r];
            let (q, state) = lines[r].at(progress);
            let pose = Pose {
                session: 1 + r as u64,
                seq: node.round,
                t: now,
                q,
                remaining: lines[r].total() - progress,
                progress,
                motion: match state {
                    MotionState::Moving => Motion::Air,
                    MotionState::AtJoint => Motion::AtJoint,
                    _ => Motion::Idle,
                },
                v_plan: bounds[r].at(progress),
                welds: 0,
                plan_version: 1,
            };
            let out = node.core.step(&cell, Event::Pose { robot: r, pose }, now + 1e-4 * r as f64);
            for e in &out.events {
                assert!(!matches!(e, CellEvent::Deadlock { .. }), "deadlock stop at {:?}", node.at);
                assert!(
                    !matches!(e, CellEvent::Violation { b: Some(_), .. }),
                    "a violation at {:?}: {e:?}",
                    node.at
                );
            }
        }
        let waits: Vec<Option<usize>> = (0..n).map(|r| node.core.view(r).waiting_for).collect();
        for a in 0..n {
            let mut r = a;
            for _ in 0..n {
                match waits[r] {
                    Some(b) => r = b,
                    None => break,
                }
                assert_ne!(r, a, "a ring of waits at {:?}: {waits:?}", node.at);
            }
        }
        if !seen.insert((cell_of(&node.at), waits.clone(), node.idle, node.slow)) {
            continue;
        }
        states += 1;
        if node.core.waits > 0
            && (0..n)
                .any(|r| node.core.is_waiting(r) || node.core.view(r).lease == Some(Lease::Hold))
        {
            waited += 1;
        }
        let done = |r: usize, at: &[f64]| at[r] >= lines[r].total() - 1e-9;
        if (0..n).all(|r| done(r, &node.at)) {
            continue;
        }
        // Each robot with Go may make its lease's worth of planned work at the lease's speed.
        let movers: Vec<(usize, f64)> = (0..n)
            .filter(|&r| !done(r, &node.at))
            .filter_map(|r| match node.core.view(r).lease {
                Some(Lease::Go { speed, .. }) => Some((r, speed)),
                _ => None,
            })
            .collect();
        for &(r, _) in &movers {
            if let Some(g) =
                gates.iter().find(|g| g.robot == r && weldcell_safety::gates::holds(g, &node.at))
            {
                panic!("robot {r} let go past {g:?} at {:?} (waits {waits:?})", node.at);
            }
        }
        if movers.is_empty() {
            assert!(
                node.idle < max_idle,
                "no robot may move at {:?} for {} rounds (waits {waits:?})",
                node.at,
                node.idle
            );
            stack.push(Node { idle: node.idle + 1, ..node });
            continue;
        }
        for &(r, speed) in &movers {
            let mut next = node.clone();
            next.at[r] = (next.at[r] + speed * dt).min(lines[r].total());
            next.idle = 0;
            next.slow = if cell_of(&next.at) == cell_of(&node.at) { node.slow + 1 } else { 0 };
            stack.push(next);
        }
    }
    (states, waited, gates.len())
}

#[test]
fn three_robots_never_deadlock_in_any_interleaving() {
    let (states, waited, gates) = enumerate(3);
    eprintln!("{states} states, {waited} with a wait, {gates} gates");
    assert!(states > 100, "{states} states");
    assert!(waited > 0, "no robot ever held: the enumeration proves nothing");
}

#[test]
fn four_robots_never_deadlock_in_any_interleaving() {
    let (states, waited, gates) = enumerate(4);
    eprintln!("{states} states, {waited} with a wait, {gates} gates");
    assert!(states > 100, "{states} states");
    assert!(waited > 0, "no robot ever held: the enumeration proves nothing");
}
