//! Exact simulation of a dual-robot plan under the coordinator's own safety core, to predict
//! the waits the wait rule imposes and the cell time including them.
//!
//! The plan's gates (its coordination diagram's planned waits, [`crate::coordination`]) are
//! set in the core as the coordinator sets them. Both robots follow their plan-file parts
//! through the agents' own
//! [`weldcell_safety::Timeline`] on a common clock in steps of [`SIM_DT`]; each step each
//! robot reports its pose to a [`weldcell_safety::Core`] and advances only while
//! its lease says `Go` (a `Hold` stops it in place — the runtime's agents decelerate on the
//! path, which the margin's stopping term covers). Moves run at the travel speed along the
//! TCP path, the approach, weld dwell and retract at each joint and the reversal dwell before
//! a pose change follow the cost model's time model, so without conflicts the simulated times
//! equal the tours' times. A replan's robots out of the cell stand frozen where they were
//! last seen, as the coordinator freezes them.

use std::time::Instant;

use weldcell_model::Cell;
use weldcell_safety::{CellEvent, Config, Core, Event, Gate, Lease, Motion, Pose};

use weldcell_proto::Plan;
use weldcell_proto::wire::MotionState;
use weldcell_safety::Timeline;

use crate::cellplan::{CellPlan, plan_file};
use crate::costs::CostModel;
use crate::speed_bounds::SpeedBounds;

/// Simulation step (s, cell time).
pub const SIM_DT: f64 = 0.01;

/// What the simulation predicts.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// Finish time of each robot, waits included (s).
    pub finish: Vec<f64>,
    /// max of `finish`.
    pub cell_time: f64,
    /// Waits started, per robot.
    pub waits: Vec<u64>,
    /// Time lost to the safety core, per robot (s): held, plus the share of each step a speed
    /// reduction took.
    pub wait_time: Vec<f64>,
    /// Robot–robot violations the core raised (0 for a safe plan; the workpiece rule is the
    /// cost model's, see [`simulate`]).
    pub violations: u64,
    /// Smallest robot–robot clearance (m).
    pub min_robot_clearance: f64,
    /// Smallest gun–gun clearance (m).
    pub min_gun_clearance: f64,
    /// The core stopped both robots (deadlock): the plan cannot run as is.
    pub deadlock: bool,
    /// Where the plan first went wrong, if it did: the first violation between two robots,
    /// else the last wait begun before a deadlock.
    pub clash: Option<Clash>,
}

/// Two robots that met where the plan cannot go on (see [`Prediction::clash`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Clash {
    /// Cell indices of the two robots.
    pub robots: (usize, usize),
    /// When (s, simulated cell time).
    pub t: f64,
    /// The task (index into each robot's plan-file tasks) each was at or heading to; `None`
    /// past its last task.
    pub tasks: (Option<usize>, Option<usize>),
    /// A violation (else a deadlock).
    pub violation: bool,
}

/// Simulates `plan` under the coordinator's core with its default configuration, but for
/// the workpiece rule ([`Config::judge_workpiece`]): a hold re-times a path and never moves
/// it, so the clearance of the plan's paths to the part is the cost model's, not the
/// simulation's, and [`Prediction::violations`] counts robot–robot violations.
pub fn simulate(cell: &Cell, costs: &CostModel, plan: &CellPlan) -> Prediction {
    simulate_with(cell, costs, plan, &SpeedBounds::default())
}

/// [`simulate`], the timelines' speed bounds taken from (and added to) `bounds`.
pub fn simulate_with(
    cell: &Cell,
    costs: &CostModel,
    plan: &CellPlan,
    bounds: &SpeedBounds,
) -> Prediction {
    let file = plan_file(cell, costs, plan);
    let robots: Vec<usize> = plan.tours.iter().map(|t| t.robot).collect();
    let cfg = Config { judge_workpiece: false, ..Config::for_cell(cell) };
    replay(cell, &file, &robots, &plan.gates, cfg, SIM_DT, bounds, &mut |_| {})
}

/// Simulates plan file `file` with its own gates as [`simulate`] does; a replan's frozen
/// robots ([`Plan::frozen`]) stand frozen where they were last seen from the start (the core's
/// `freeze`), are never stepped and never waited for. An error names a robot the cell does
/// not have.
pub fn simulate_file(cell: &Cell, file: &Plan) -> Result<Prediction, String> {
    let robots = weldcell_safety::gates::robot_indices(cell, file).map_err(|e| e.to_string())?;
    let gates = weldcell_safety::gates::gates_of_plan(cell, file, &robots);
    let cfg = Config { judge_workpiece: false, ..Config::for_cell(cell) };
    Ok(replay(cell, file, &robots, &gates, cfg, SIM_DT, &SpeedBounds::default(), &mut |_| {}))
}

/// One pose decision of a [`replay`]: the robot, its reported pose, and the core's time for it.
#[derive(Clone, Copy, Debug)]
pub struct Decision {
    /// Cell index of the reporting robot.
    pub robot: usize,
    /// The pose as reported.
    pub pose: Pose,
    /// Nanoseconds the core's `step` took for it.
    pub ns: u64,
}

/// Runs plan file `file` (its parts for cell robots `robots`, with `gates`) under a core of
/// configuration `cfg` in steps of `dt`, handing every pose decision to `on_decision`, the
/// timelines' speed bounds taken from (and added to) `bounds`: [`simulate`] at [`SIM_DT`],
/// and `weldcell bench core` at the agents' pose rate with the runtime's configuration.
#[allow(clippy::too_many_arguments)]
pub fn replay(
    cell: &Cell,
    file: &Plan,
    robots: &[usize],
    gates: &[Gate],
    cfg: Config,
    dt: f64,
    bounds: &SpeedBounds,
    on_decision: &mut dyn FnMut(Decision),
) -> Prediction {
    let n = robots.len();
    let lines: Vec<Timeline> = robots
        .iter()
        .zip(&file.robots)
        .map(|(&r, rp)| Timeline::new(cell, r, rp, file.time_model))
        .collect();
    let total: Vec<f64> = lines.iter().map(Timeline::total).collect();
    let dwells: Vec<Vec<(f64, f64)>> = lines.iter().map(Timeline::weld_dwells).collect();
    let bounds: Vec<std::sync::Arc<weldcell_safety::SpeedBound>> =
        robots.iter().zip(&lines).map(|(&r, line)| bounds.get(cell, r, line)).collect();
    // A replan's robots out of the cell: frozen where last seen from the start, never
    // stepped, never waited for (their part is empty).
    let frozen: Vec<Option<&weldcell_proto::plan::FrozenRobot>> = file
        .robots
        .iter()
        .take(n)
        .map(|rp| file.frozen.iter().find(|f| f.robot == rp.robot))
        .collect();
    let mut core = Core::new(cfg, cell.robots.len());
    // Poses carry the plan's version, as the agents' do.
    core.new_plan(file.version, gates.to_vec());
    for ((line, &r), f) in lines.iter().zip(robots).zip(&frozen) {
        if f.is_none() {
            core.set_path(r, line.clone());
        }
    }
    for (k, &r) in robots.iter().enumerate() {
        match frozen[k] {
            Some(f) => core.freeze(cell, r, f.q, f.speed, 0.0),
            None => {
                core.step(cell, Event::Joined { robot: r, session: 1 + k as u64 }, 0.0);
            }
        }
    }
    let mut done = vec![0.0f64; n];
    let mut finish: Vec<f64> =
        frozen.iter().map(|f| if f.is_some() { 0.0 } else { f64::NAN }).collect();
    let mut wait_time = vec![0.0f64; n];
    let mut waits = vec![0u64; n];
    let mut lease = vec![Lease::Hold; n];
    let mut deadlock = false;
    let mut clash: Option<Clash> = None;
    let mut last_wait: Option<(usize, usize)> = None;
    let task_of = |k: usize, done: f64| {
        let i = dwells[k].iter().filter(|(_, e)| *e <= done + 1e-9).count();
        (i < file.robots[k].tasks.len()).then_some(i)
    };
    let mut now = 0.0;
    let mut seq = 0u64;
    let limit = 10.0 * total.iter().copied().fold(0.0, f64::max) + 60.0;
    while finish.iter().any(|f| f.is_nan()) && now < limit && !deadlock {
        seq += 1;
        for k in 0..n {
            if frozen[k].is_some() {
                continue;
            }
            let (q, state) = lines[k].at(done[k]);
            let motion = match state {
                MotionState::Moving => Motion::Air,
                MotionState::AtJoint => Motion::AtJoint,
                _ => Motion::Idle,
            };
            let pose = Pose {
                session: 1 + k as u64,
                seq,
                t: now,
                q,
                remaining: total[k] - done[k],
                progress: done[k],
                motion,
                v_plan: bounds[k].at(done[k]),
                welds: 0,
                plan_version: core.plan_version(),
            };
            let t0 = Instant::now();
            let out =
                core.step(cell, Event::Pose { robot: robots[k], pose }, now + 1e-4 * k as f64);
            on_decision(Decision { robot: robots[k], pose, ns: t0.elapsed().as_nanos() as u64 });
            for (rr, l) in out.leases {
                if let Some(kk) = robots.iter().position(|&x| x == rr) {
                    lease[kk] = l;
                }
            }
            for e in out.events {
                let at = |r: usize| {
                    robots.iter().position(|&x| x == r).and_then(|kk| task_of(kk, done[kk]))
                };
                match e {
                    CellEvent::WaitStart { robot, for_robot, .. } => {
                        if let Some(kk) = robots.iter().position(|&x| x == robot) {
                            waits[kk] += 1;
                        }
                        last_wait = Some((robot, for_robot));
                    }
                    CellEvent::Violation { a, b: Some(b), .. } if clash.is_none() => {
                        clash = Some(Clash {
                            robots: (a, b),
                            t: now,
                            tasks: (at(a), at(b)),
                            violation: true,
                        });
                    }
                    CellEvent::Deadlock { .. } => {
                        deadlock = true;
                        if clash.is_none()
                            && let Some((a, b)) = last_wait
                        {
                            clash = Some(Clash {
                                robots: (a, b),
                                t: now,
                                tasks: (at(a), at(b)),
                                violation: false,
                            });
                        }
                    }
                    _ => {}
                }
            }
        }
        for k in 0..n {
            if !finish[k].is_nan() {
                continue;
            }
            match lease[k] {
                Lease::Go { speed, .. } => {
                    let step = (dt * speed).min(total[k] - done[k]);
                    // Slowed down by speed and separation monitoring: lost time, like a wait.
                    wait_time[k] += dt * (1.0 - speed);
                    done[k] += step;
                    if done[k] >= total[k] {
                        finish[k] = now + step / speed.max(1e-9);
                    }
                }
                Lease::Hold | Lease::Stop | Lease::End => {
                    // A started weld burns on in place, as the agents do.
                    if let Some(&(_, end)) =
                        dwells[k].iter().find(|(a, e)| done[k] > *a + 1e-9 && done[k] < *e)
                    {
                        done[k] = (done[k] + dt).min(end);
                    } else {
                        wait_time[k] += dt;
                    }
                }
            }
        }
        now += dt;
    }
    let finish: Vec<f64> =
        finish.iter().map(|f| if f.is_nan() { f64::INFINITY } else { *f }).collect();
    Prediction {
        cell_time: finish.iter().copied().fold(0.0, f64::max),
        finish,
        waits,
        wait_time,
        violations: core.violations,
        min_robot_clearance: core.min_robot_clearance,
        min_gun_clearance: core.min_gun_clearance,
        deadlock,
        clash,
    }
}
