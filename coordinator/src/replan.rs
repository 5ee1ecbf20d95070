//! Keep welding when a robot is out: the coordinator's side of a replan.
//!
//! When the core declares a robot lost, or an operator retires one, the robot is frozen where it was last seen (an
//! obstacle from then on, [`Core::freeze`]) and the core's plan version goes one up with no
//! plan behind it yet: every lease names the new version, so every agent holds (an agent
//! moves only on the plan its leases name). Once every working robot stands (held, stopped
//! or done — a weld in progress burns to its end first), the coordinator writes a
//! [`ReplanRequest`] (each robot's last accepted configuration and progress on the plan in
//! force) and runs the planner as its own process, `weldcell replan`, as the cell's first
//! plan was made by a process of its own: the coordinator's loop and its deadlines go on
//! meanwhile, and the planner's memory and crashes stay out of the safety loop. The plan it
//! writes is taken only if it decodes for this cell, is exactly the version asked for, passes
//! [`weldcell_safety::check_plan`], has the same robots, and freezes every robot the core
//! froze; then it is in force (gates, timelines, speed bounds) and published to the agents.
//! A robot lost while the planner runs ends that run (its plan would count on the robot):
//! the version goes one up again and the request is made anew. No plan: every robot stays
//! held and the cell ends (a `replan_failed` record).

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;
use weldcell_proto::replan::{ReplanRequest, RobotNow, Standing};
use weldcell_proto::status::ReplanFailure;
use weldcell_proto::wire::MotionState;
use weldcell_safety::Core;

/// How the coordinator runs the planner for a replan.
#[derive(Clone, Debug)]
pub struct ReplanSetup {
    /// The `weldcell` executable.
    pub program: PathBuf,
    /// The cell argument the coordinator was given (none: the embedded cell).
    pub cell: Option<PathBuf>,
    /// The plan file the run started with.
    pub plan: PathBuf,
    /// Where requests and new plans are written (the run directory).
    pub dir: PathBuf,
    /// The planner's move-store directory.
    pub cache: Option<PathBuf>,
    /// The seed the plan's moves were made with (`replan --seed`).
    pub seed: u64,
}

/// One replan of the run, for the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanRecord {
    /// The version it put in force.
    pub version: u32,
    /// Why it was asked for.
    pub reason: String,
    /// Cell time the robot went out (s).
    pub at: f64,
    /// From the robot going out to the plan in force (s, wall).
    pub took_s: f64,
    /// Of which the planner process (s, wall).
    pub planner_s: f64,
    /// Of which the planner's own compute (s, wall; its `--json` report's total).
    pub compute_s: f64,
    /// Welds the new plan moved from a robot out to one still working.
    pub moved: u32,
    /// Welds per robot id in the new plan.
    pub welds: Vec<(String, u32)>,
}

/// A replan under way.
struct Pending {
    version: u32,
    reason: String,
    at: f64,
    since: Instant,
    child: Option<(Child, Instant, PathBuf)>,
}

/// A robot out of the cell from this pass on, frozen at `q`.
pub(crate) struct RobotOut {
    pub(crate) robot: usize,
    pub(crate) q: [f64; 6],
    /// The plan version in force from now on (one up under a replan).
    pub(crate) version: u32,
    /// `lost` or `retired`.
    pub(crate) why: &'static str,
}

/// The robots out of the cell from this pass on. With a replanner every robot lost or
/// retired ([`Replanner::robots_out`]); without one (`--on-loss hold`) a retired robot is
/// frozen where it stands all the same, under the plan in force: the others go on with their
/// own parts where they keep clear of it, its welds left undone (a lost robot holds whoever
/// could meet it, as ever).
pub(crate) fn robots_out(
    replanner: Option<&mut Replanner>,
    cell: &Cell,
    core: &mut Core,
    robots: &[usize],
    now: f64,
) -> Vec<RobotOut> {
    if let Some(rp) = replanner {
        return rp.robots_out(cell, core, robots, now);
    }
    let mut out = Vec::new();
    for &r in robots {
        if !core.view(r).retired || core.is_frozen(r) {
            continue;
        }
        let Some((_, pose)) = core.last_pose(r) else { continue };
        core.freeze(cell, r, pose.q, core.speed(r), now);
        tracing::warn!(
            "[coordinator] {} retired at {now:.2} s, no replan (--on-loss hold): frozen where it stands, its welds left undone",
            cell.robots[r].id
        );
        out.push(RobotOut { robot: r, q: pose.q, version: core.plan_version(), why: "retired" });
    }
    out
}

/// What a pass of the coordinator learns from [`Replanner::poll`].
pub(crate) enum Step {
    /// Nothing new.
    Nothing,
    /// A checked plan of the version asked for, and its bytes.
    Plan(Box<Plan>, Vec<u8>, ReplanRecord),
    /// No plan will come: why, in a code and in words.
    Failed(ReplanFailure, String),
}

/// How long the working robots may take to stand before the request is made anyway
/// (s, wall): a weld burns to its end first, and the longest dwell of a cell is seconds.
const STAND_WAIT: f64 = 30.0;

/// The coordinator's replans.
pub(crate) struct Replanner {
    setup: ReplanSetup,
    /// The file of the plan in force.
    in_force: PathBuf,
    in_force_version: u32,
    pending: Option<Pending>,
    /// Replans done.
    pub(crate) records: Vec<ReplanRecord>,
}

impl Replanner {
    pub(crate) fn new(setup: ReplanSetup, version: u32) -> Replanner {
        let in_force = setup.plan.clone();
        Replanner { setup, in_force, in_force_version: version, pending: None, records: Vec::new() }
    }

    /// Whether a replan is under way (every robot held).
    pub(crate) fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Freezes every robot the core has declared lost, or an operator retired, and not
    /// frozen yet; returns the robots frozen now, with the version asked for. Every robot is
    /// held from here on: the core's plan version is one the agents do not have.
    pub(crate) fn robots_out(
        &mut self,
        cell: &Cell,
        core: &mut Core,
        robots: &[usize],
        now: f64,
    ) -> Vec<RobotOut> {
        let mut out = Vec::new();
        for &r in robots {
            let v = core.view(r);
            if !(v.lost || v.retired) || core.is_frozen(r) {
                continue;
            }
            let why = if v.retired { "retired" } else { "lost" };
            let Some((_, pose)) = core.last_pose(r) else {
                // Never heard from: nowhere known to freeze it; the core holds whoever could
                // meet it, as before.
                continue;
            };
            core.freeze(cell, r, pose.q, core.speed(r), now);
            let version = self.pending.as_ref().map_or(self.in_force_version, |p| p.version) + 1;
            if let Some(p) = self.pending.as_mut()
                && let Some((mut child, _, _)) = p.child.take()
            {
                // Its plan would count on the robot just out.
                let _ = child.kill();
                let _ = child.wait();
                tracing::warn!(
                    "[coordinator] {} {why} while plan version {} was being made: asking for version {version}",
                    cell.robots[r].id,
                    p.version
                );
            }
            let reason = format!("{} {why} at {now:.2} s", cell.robots[r].id);
            match self.pending.as_mut() {
                Some(p) => {
                    p.version = version;
                    p.reason = format!("{}; {reason}", p.reason);
                }
                None => {
                    self.pending = Some(Pending {
                        version,
                        reason,
                        at: now,
                        since: Instant::now(),
                        child: None,
                    })
                }
            }
            core.new_plan(version, Vec::new());
            out.push(RobotOut { robot: r, q: pose.q, version, why });
        }
        out
    }

    /// One pass: makes the request once the working robots stand, then watches the planner.
    pub(crate) fn poll(
        &mut self,
        cell: &Cell,
        core: &Core,
        robots: &[usize],
        states: &[MotionState],
    ) -> Step {
        let Some(p) = self.pending.as_mut() else { return Step::Nothing };
        match p.child.as_mut() {
            None => {
                let standing = robots.iter().zip(states).all(|(&r, s)| {
                    core.is_frozen(r)
                        || matches!(s, MotionState::Held | MotionState::Stopped | MotionState::Done)
                });
                if !standing && p.since.elapsed().as_secs_f64() < STAND_WAIT {
                    return Step::Nothing;
                }
                let req = ReplanRequest {
                    cell_hash: cell.hash.clone(),
                    plan_version: self.in_force_version,
                    reason: p.reason.clone(),
                    robots: robots
                        .iter()
                        .filter_map(|&r| {
                            let (_, pose) = core.last_pose(r)?;
                            Some(RobotNow {
                                robot: cell.robots[r].id.clone(),
                                status: match (core.is_frozen(r), core.view(r).retired) {
                                    (false, _) => Standing::Working,
                                    (true, false) => Standing::Lost,
                                    (true, true) => Standing::Retired,
                                },
                                q: pose.q,
                                progress: pose.progress,
                                speed: core.speed(r),
                            })
                        })
                        .collect(),
                };
                if req.robots.len() != robots.len() {
                    return Step::Failed(
                        ReplanFailure::RobotUnheard,
                        "a robot of the cell was never heard from".to_string(),
                    );
                }
                let dir = &self.setup.dir;
                let request = dir.join(format!("replan-v{}.request.json", p.version));
                let out = dir.join(format!("plan-v{}.json", p.version));
                if let Err(e) = write_new(&request, &req.encode()) {
                    return Step::Failed(ReplanFailure::Io, format!("{}: {e}", request.display()));
                }
                let mut cmd = Command::new(&self.setup.program);
                cmd.arg("replan");
                if let Some(c) = &self.setup.cell {
                    cmd.arg(c);
                }
                cmd.arg("--plan").arg(&self.in_force).arg("--request").arg(&request);
                cmd.arg("--out").arg(&out);
                if let Some(c) = &self.setup.cache {
                    cmd.arg("--cache").arg(c);
                }
                cmd.arg("--seed").arg(self.setup.seed.to_string());
                // Its report (JSON) beside the plan: the timing and the welds moved.
                let report = dir.join(format!("plan-v{}.report.json", p.version));
                let stdout = match std::fs::File::create(&report) {
                    Ok(f) => Stdio::from(f),
                    Err(e) => {
                        return Step::Failed(
                            ReplanFailure::Io,
                            format!("{}: {e}", report.display()),
                        );
                    }
                };
                cmd.arg("--json").stdin(Stdio::null()).stdout(stdout);
                match cmd.spawn() {
                    Ok(c) => {
                        tracing::info!(
                            "[coordinator] every robot stands: planner asked for plan version {} ({})",
                            p.version,
                            request.display()
                        );
                        p.child = Some((c, Instant::now(), out));
                        Step::Nothing
                    }
                    Err(e) => Step::Failed(
                        ReplanFailure::PlannerNotRun,
                        format!("{}: {e}", self.setup.program.display()),
                    ),
                }
            }
            Some((child, started, out)) => {
                let status = match child.try_wait() {
                    Ok(None) => return Step::Nothing,
                    Ok(Some(s)) => s,
                    Err(e) => {
                        return Step::Failed(
                            ReplanFailure::PlannerNotRun,
                            format!("the planner: {e}"),
                        );
                    }
                };
                let planner_s = started.elapsed().as_secs_f64();
                let out = out.clone();
                let p = self.pending.take().expect("pending");
                if !status.success() {
                    return Step::Failed(
                        ReplanFailure::PlannerFailed,
                        format!("the planner failed ({status})"),
                    );
                }
                let bytes = match std::fs::read(&out) {
                    Ok(b) => b,
                    Err(e) => {
                        return Step::Failed(ReplanFailure::Io, format!("{}: {e}", out.display()));
                    }
                };
                match take(cell, core, robots, &bytes, p.version) {
                    Ok(plan) => {
                        let report: serde_json::Value =
                            std::fs::read(out.with_extension("report.json"))
                                .ok()
                                .and_then(|b| serde_json::from_slice(&b).ok())
                                .unwrap_or_default();
                        let record = ReplanRecord {
                            compute_s: report["timing_s"]["total"].as_f64().unwrap_or(f64::NAN),
                            moved: report["moved"].as_array().map_or(0, |m| m.len() as u32),
                            version: p.version,
                            reason: p.reason,
                            at: p.at,
                            took_s: p.since.elapsed().as_secs_f64(),
                            planner_s,
                            welds: plan
                                .robots
                                .iter()
                                .map(|rp| (rp.robot.clone(), rp.tasks.len() as u32))
                                .collect(),
                        };
                        self.in_force = out;
                        self.in_force_version = p.version;
                        self.records.push(record.clone());
                        Step::Plan(Box::new(plan), bytes, record)
                    }
                    Err(why) => Step::Failed(
                        ReplanFailure::PlanRejected,
                        format!("{}: {why}", out.display()),
                    ),
                }
            }
        }
    }
}

/// The checks a new plan passes before it is in force (see the module doc).
fn take(
    cell: &Cell,
    core: &Core,
    robots: &[usize],
    bytes: &[u8],
    version: u32,
) -> Result<Plan, String> {
    let plan = Plan::decode(bytes, &cell.hash).map_err(|e| e.to_string())?;
    if plan.version != version {
        return Err(format!("plan version {}, asked for {version}", plan.version));
    }
    plan.check_executable().map_err(|e| e.to_string())?;
    weldcell_safety::check_plan(cell, &plan).map_err(|e| e.to_string())?;
    let got = weldcell_safety::gates::robot_indices(cell, &plan).map_err(|e| e.to_string())?;
    if got != robots {
        return Err("not the robots of the plan in force".to_string());
    }
    for &r in robots {
        let id = &cell.robots[r].id;
        let frozen = plan.frozen.iter().any(|f| &f.robot == id);
        if frozen != core.is_frozen(r) {
            return Err(format!(
                "robot '{id}' is {} in the plan but {} in the cell",
                if frozen { "frozen" } else { "working" },
                if core.is_frozen(r) { "out" } else { "working" }
            ));
        }
    }
    Ok(plan)
}

/// Writes `bytes` to a new file at `path` (whole or not at all: a temporary file renamed).
fn write_new(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}
