//! The coordinator process over iceoryx2: poses in, the safety core, leases out, every event to
//! an append-only JSON-lines log (flushed before anything else happens).
//!
//! The loop waits on the wake event the agents notify after each pose, with a 1 ms timeout
//! that is the deadline tick (with `--busy-poll` it spins on that event instead, the same
//! tick): each pass drains every robot's pose service, verifies each sample (version,
//! padding, CRC-32), feeds the core, and publishes the leases it returns.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use weldcell_model::Cell;
use weldcell_model::stats::percentile;
use weldcell_proto::plan::Plan;
use weldcell_proto::status::{ENDED, EventKind, EventSample, INTERRUPTED, NONE, wall_ns};
use weldcell_proto::wire::{MotionState, OperatorSample, PoseSample, WireError};
use weldcell_transport::{IceError, IceResult, ice};

use weldcell_safety::timeline::{SPEED_HORIZON, SPEED_STEP};
use weldcell_safety::{SpeedBound, Timeline};

use weldcell_safety::{Config, Core, Event, Lease};

use crate::CoordinatorError;
use crate::adapt::pose_of;
pub use crate::adapt::refuse_listen;
use crate::event_log::*;
use crate::outbox::*;
use crate::replan::{Replanner, Step};
use crate::summary::RunSummary;
use crate::zen_side::ZenIn;
use weldcell_proto::event_log::{LogEvent, LogRecord};

/// The deadline tick: the loop's longest wait for a pose before it judges silence.
pub const TICK: Duration = Duration::from_millis(1);

/// How long the coordinator reads the agents' last poses after End (wall time): an agent
/// answers End at its next tick, a few milliseconds.
pub const END_DRAIN: Duration = Duration::from_millis(500);

/// Most pose samples taken from one source (a robot's iceoryx2 service, or per robot from
/// the Zenoh subscriber) in one pass of the loop (~1 ms): 64 000 per second, over 100 × what
/// an agent at 500 Hz sends, so it binds only on a flood — which then cannot keep the loop
/// from its 1 kHz deadline tick.
pub const MAX_SAMPLES_PER_PASS: usize = 64;

/// Coordinator settings.
#[derive(Clone, Debug)]
pub struct CoordArgs {
    /// iceoryx2 prefix shared by the cell's processes.
    pub prefix: String,
    /// Cell-time speed-up (same as the agents').
    pub time_scale: f64,
    /// The event log (JSON lines, appended).
    pub log: PathBuf,
    /// Give up when no robot makes progress for this long (s, wall).
    pub stall_timeout: f64,
    /// Session id of this coordinator.
    pub session: u64,
    /// Zenoh endpoints to listen on for remote agents (empty: iceoryx2 only).
    pub listen: Vec<String>,
    /// TLS material (`weldcell certs`): with it, Zenoh runs TLS with mutual authentication and
    /// the coordinator routes under access control ([`weldcell_transport::zen::access_control`]).
    pub tls: Option<PathBuf>,
    /// Spin on the wake-up event instead of blocking in the WaitSet: a pose is taken the moment
    /// it lands and the loop's caches stay warm, at the price of one core kept busy the whole
    /// run. The deadline tick stays 1 ms. An option for a machine with a core to spare, never
    /// the default.
    pub busy_poll: bool,
    /// Without TLS a Zenoh sender has no identity. Then operator commands over Zenoh are
    /// refused, and so is `listen` on an address other hosts can reach, unless this is set: it
    /// lets anyone who reaches the endpoint pause, resume and stop the cell.
    pub allow_unauthenticated_control: bool,
    /// Replan when a robot is lost (`crate::replan`); without, the robots that could meet it
    /// hold until its agent is back.
    pub replan: Option<crate::replan::ReplanSetup>,
}

/// Runs the coordinator until every robot of the plan reports done.
pub fn run(cell: &Cell, plan: &Plan, args: &CoordArgs) -> Result<RunSummary, CoordinatorError> {
    // Before anything is opened or logged: robots never follow a plan they cannot follow.
    plan.check_executable()?;
    let robots = weldcell_safety::gates::robot_indices(cell, plan)?;
    let node = ice::node("coordinator", &args.prefix)?;
    let mut subs = Vec::new();
    let mut pubs = Vec::new();
    for &r in &robots {
        subs.push(ice::pose_subscriber(&node, &cell.name, r)?);
        pubs.push(ice::command_publisher(&node, &cell.name, r)?);
    }
    let wake = ice::wake_service(&node, &cell.name)?;
    let listener = wake.listener_builder().create().ice("wake listener")?;
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().ice("waitset")?;
    let _guard = waitset.attach_notification(&listener).ice("waitset attach")?;
    // Zenoh, for remote agents and monitors: the same samples in their documented encoding.
    if let Some(why) =
        refuse_listen(&args.listen, args.tls.is_some(), args.allow_unauthenticated_control)
    {
        return Err(CoordinatorError::Config(why));
    }
    // Operator commands over Zenoh count only where the sender has an identity (TLS) or the
    // user accepted anyone's.
    let zenoh_control = args.tls.is_some() || args.allow_unauthenticated_control;
    let mut refused_ops = 0u64;
    let plan_offer = std::sync::Arc::new(std::sync::Mutex::new(plan.encode()));
    let (zen_in, zen_out) = if args.listen.is_empty() {
        (None, None)
    } else {
        let (i, o) = crate::zen_side::open(cell, &robots, args, plan_offer.clone())?;
        (Some(i), Some(o))
    };
    // A restarted coordinator recovers from its log: the event numbering goes on, and welds
    // logged done stay done.
    let recovered = recover(cell, &args.log)?;
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&args.log)
        .map_err(CoordinatorError::log_io(&args.log))?;
    let events = ice::event_service(&node, &cell.name)?
        .publisher_builder()
        .create()
        .ice("event publisher")?;
    let status = ice::status_service(&node, &cell.name)?
        .publisher_builder()
        .create()
        .ice("status publisher")?;
    let mut outbox = Outbox {
        cell,
        session: args.session,
        robots: robots.clone(),
        log,
        log_path: &args.log,
        events,
        status,
        leases: pubs,
        leased: robots
            .iter()
            .map(|&r| {
                ice::lease_event_service(&node, &cell.name, r)?
                    .notifier_builder()
                    .create()
                    .ice("lease notifier")
            })
            .collect::<Result<_, IceError>>()?,
        zen: zen_out,
        event_seq: recovered.last_seq,
        lease_seq: vec![0; robots.len()],
        sessions: vec![None; robots.len()],
        remote: vec![None; robots.len()],
        leases_sent: 0,
        status_seq: 0,
        last_status: None,
        plan_version: plan.version,
    };
    // Leases, deadlines and the latency term are in cell time; the machine's scheduling delays
    // are in wall time, so at a time scale s they grow s-fold in cell time: floors in wall time.
    let cfg = Config::for_cell(cell).at_time_scale(args.time_scale);
    let mut core = Core::new(cfg, cell.robots.len());
    for (r, w) in recovered.welds.iter().enumerate() {
        core.recover_welds(r, *w);
    }
    core.set_gates(weldcell_safety::gates::gates_of_plan(cell, plan, &robots));
    for (rp, &r) in plan.robots.iter().zip(&robots) {
        let line = Timeline::new(cell, r, rp, plan.time_model);
        core.set_weld_dwells(r, line.weld_dwells());
        core.set_path(r, line);
    }
    // Each robot's planned speed ahead, looked up by the progress it reports.
    let mut bounds: Vec<SpeedBound> = plan
        .robots
        .iter()
        .zip(&robots)
        .map(|(rp, &r)| {
            let line = Timeline::new(cell, r, rp, plan.time_model);
            SpeedBound::new(cell, r, &line, SPEED_STEP, SPEED_HORIZON)
        })
        .collect();
    let mut tasks: Vec<u32> = plan.robots.iter().map(|rp| rp.tasks.len() as u32).collect();
    let mut replanner = args.replan.clone().map(|s| Replanner::new(s, plan.version));
    let plan_pub = match &replanner {
        Some(_) => Some(ice::plan_publisher(&node, &cell.name, 1 << 20)?),
        None => None,
    };
    let mut left_out: Vec<(String, String)> = Vec::new();
    // Robots out with no replan (`--on-loss hold`): their welds stay undone.
    let mut held_out: Vec<(usize, &'static str)> = Vec::new();
    // The plan version of each robot's last pose.
    let mut versions = vec![plan.version; robots.len()];
    let start = Instant::now();
    let clock = || start.elapsed().as_secs_f64() * args.time_scale;
    let mut last_state = vec![MotionState::Idle; robots.len()];
    let mut welds = vec![0u32; robots.len()];
    // When some robot last advanced on its plan, and each robot's progress at its last pose.
    let mut last_progress = (Instant::now(), vec![-1.0f64; robots.len()]);
    let mut counters = Counters { corrupt: 0, poses: 0, done: vec![false; robots.len()] };
    let mut finished_at: Option<f64> = None;
    let mut interrupted = false;
    let mut failure = None;
    let mut applied_ops: Vec<(u64, u64)> = Vec::new();
    // The safety core's cost per pose decision (ns), for the summary.
    let mut step_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let mut step_moved_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let mut lease_moved_ns: Vec<u32> = Vec::with_capacity(1 << 16);
    let op_sub = ice::operator_service(&node, &cell.name)?
        .subscriber_builder()
        .create()
        .ice("operator subscriber")?;
    if recovered.last_seq > 0 {
        outbox.event_seq += 1;
        let record = LogRecord {
            event: LogEvent::Recovered {
                t: 0.0,
                prior_events: recovered.last_seq,
                welds: cell
                    .robots
                    .iter()
                    .zip(&recovered.welds)
                    .map(|(r, w)| (r.id.clone(), *w))
                    .collect(),
            },
            seq: outbox.event_seq,
            wall_ns: wall_ns(),
        };
        write_record(&mut outbox.log, &record)
            .and_then(|_| outbox.log.flush())
            .map_err(CoordinatorError::log_io(&args.log))?;
        tracing::info!(
            "[coordinator] recovered from {}: {}",
            args.log.display(),
            serde_json::to_string(&record).unwrap_or_default()
        );
    }
    // The key prefix of remote poses, formatted once.
    let pose_prefix = weldcell_transport::zen::robot_prefix(&cell.name);
    let mut last_pass = Instant::now();
    loop {
        let terminated = if args.busy_poll {
            // Until a wake-up (an agent's pose, the Zenoh waker's poke) or the tick is due. A
            // failed or interrupted try is no reason to stop, as a failed wait is not below;
            // Ctrl-C and SIGTERM are read once, after the spin (reading clears them), so the
            // tick bounds how long they wait.
            while listener.try_wait(|_| {}).unwrap_or(0) == 0 && last_pass.elapsed() < TICK {
                std::hint::spin_loop();
            }
            false
        } else {
            let woke = waitset.wait_and_process_once_with_timeout(
                |_| {
                    let _ = listener.try_wait(|_| {});
                    CallbackProgression::Continue
                },
                TICK,
            );
            matches!(woke, Ok(WaitSetRunResult::TerminationRequest))
        };
        last_pass = Instant::now();
        // An interrupted wait alone (SIGSTOP/SIGCONT) is no reason to stop: Ctrl-C and SIGTERM are.
        if terminated || iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            interrupted = true;
            break;
        }
        let now = clock();
        let mut any = false;
        // Every pose of this pass, from both transports, in arrival order per transport.
        let mut batch: Vec<(usize, bool, Result<PoseSample, WireError>)> = Vec::new();
        // At most MAX_SAMPLES_PER_PASS per source and pass: a flooding peer cannot keep the
        // loop from its deadline tick; the rest waits in the transport's queue.
        for (k, sub) in subs.iter().enumerate() {
            for _ in 0..MAX_SAMPLES_PER_PASS {
                let Some(s) = sub.receive().ice("pose receive")? else {
                    break;
                };
                let p: PoseSample = *s;
                batch.push((k, false, p.verify().map(|_| p)));
            }
        }
        if let Some(ZenIn { poses_rx: zsub, .. }) = &zen_in {
            for _ in 0..MAX_SAMPLES_PER_PASS * robots.len() {
                let Ok(s) = zsub.try_recv() else {
                    break;
                };
                // The key names the robot; a sample claiming another robot's id is rejected.
                let keyed =
                    weldcell_transport::zen::robot_of_pose_key(&pose_prefix, s.key_expr().as_str());
                match (PoseSample::decode(&s.payload().to_bytes()), keyed) {
                    (Ok(p), Some(kr)) if p.robot as usize == kr => {
                        match robots.iter().position(|&r| r == kr) {
                            Some(k) => batch.push((k, true, Ok(p))),
                            None => counters.corrupt += 1,
                        }
                    }
                    _ => counters.corrupt += 1,
                }
            }
        }
        let mut events = false;
        for (k, via_zenoh, p) in batch {
            let Ok(p) = p else {
                // Failed its version, padding or CRC check.
                counters.corrupt += 1;
                continue;
            };
            if p.robot as usize != robots[k] {
                counters.corrupt += 1;
                continue;
            }
            any = true;
            counters.poses += 1;
            if core.session(robots[k]) != Some(p.session) {
                // The core decides whether this session may take the robot over.
                let out =
                    core.step(cell, Event::Joined { robot: robots[k], session: p.session }, now);
                // Addressed to the session the core follows now, this step's leases included.
                if outbox.sessions[k] != core.session(robots[k]) {
                    // A new agent session may listen on either transport: both, until its
                    // first accepted pose says which.
                    outbox.remote[k] = None;
                }
                outbox.sessions[k] = core.session(robots[k]);
                events |= !out.events.is_empty();
                outbox.apply(out, core.violations, None)?;
            }
            let (state, pose) = pose_of(&p, &bounds[k]);
            last_state[k] = state;
            versions[k] = p.plan_version;
            counters.done[k] = state == MotionState::Done;
            welds[k] = p.welds_done;
            // A pose that moved: the core computes its geometry (else it reuses the last).
            let moved = !core.has_angles(robots[k], &p.q);
            let t_step = Instant::now();
            let before = core.rejected;
            let out = core.step_leases(cell, Event::Pose { robot: robots[k], pose }, now);
            let lease_ns = t_step.elapsed();
            if core.rejected == before && core.session(robots[k]) == Some(p.session) {
                // An accepted pose of the followed session: its agent listens there.
                outbox.remote[k] = Some(via_zenoh);
            }
            events |= !out.events.is_empty();
            // The leases go out first; the workpiece judgement (events only) follows.
            outbox.apply(out, core.violations, Some((robots[k], p.t_ns)))?;
            let t_judge = Instant::now();
            let judged = core.judge_deferred(cell);
            let ns = |d: Duration| d.as_nanos().min(u128::from(u32::MAX)) as u32;
            let step = ns(lease_ns + t_judge.elapsed());
            step_ns.push(step);
            if moved {
                step_moved_ns.push(step);
                lease_moved_ns.push(ns(lease_ns));
            }
            events |= !judged.events.is_empty();
            outbox.apply(judged, core.violations, None)?;
            if p.progress > last_progress.1[k] + 1e-9 {
                last_progress.0 = Instant::now();
            }
            last_progress.1[k] = p.progress;
        }
        // Operator commands, from either transport, each applied once.
        let mut ops = Vec::new();
        while let Some(s) = op_sub.receive().ice("operator receive")? {
            let o: OperatorSample = *s;
            match o.verify() {
                Ok(()) => ops.push(o),
                Err(_) => counters.corrupt += 1,
            }
        }
        if let Some(ZenIn { ops: zops, .. }) = &zen_in {
            while let Ok(Some(s)) = zops.try_recv() {
                match OperatorSample::decode(&s.payload().to_bytes()) {
                    Ok(o) if zenoh_control => ops.push(o),
                    Ok(o) => {
                        refused_ops += 1;
                        tracing::warn!(
                            "[coordinator] refused operator command {} (session {:#x}, seq {}) from an unauthenticated Zenoh sender on {}: this cell runs without TLS (--allow-unauthenticated-control accepts it)",
                            weldcell_safety::OperatorCommand::from_wire(o.command)
                                .map_or("?", |c| c.name()),
                            o.session,
                            o.seq,
                            s.key_expr()
                        );
                    }
                    Err(_) => counters.corrupt += 1,
                }
            }
        }
        for o in ops {
            let Some(command) = weldcell_safety::OperatorCommand::from_wire(o.command) else {
                continue;
            };
            if applied_ops.contains(&(o.session, o.seq)) {
                continue;
            }
            applied_ops.push((o.session, o.seq));
            let who = command.robot().and_then(|r| cell.robots.get(r));
            let who = who.map_or(String::new(), |x| format!(" {}", x.id));
            tracing::info!("[coordinator] operator: {}{who} at {now:.3} s", command.name());
            let out = core.step(cell, Event::Operator { command, seq: o.seq }, now);
            events |= !out.events.is_empty();
            outbox.apply(out, core.violations, None)?;
        }
        if core.paused() {
            // A paused cell makes no progress by design: not a stall.
            last_progress.0 = Instant::now();
        }
        if !any {
            let out = core.step(cell, Event::Tick, now);
            events |= !out.events.is_empty();
            outbox.apply(out, core.violations, None)?;
        }
        for o in crate::replan::robots_out(replanner.as_mut(), cell, &mut core, &robots, now) {
            outbox.plan_version = o.version;
            outbox.log(
                LogEvent::RobotOut {
                    t: now,
                    robot: cell.robots[o.robot].id.clone(),
                    why: o.why.to_string(),
                    q: o.q,
                    version: o.version,
                },
                crate::event_log::robot_out_sample(o.robot, o.why, o.version),
            )?;
            if replanner.is_none() {
                held_out.push((o.robot, o.why));
            }
            events = true;
        }
        if let Some(rp) = replanner.as_mut() {
            match rp.poll(cell, &core, &robots, &last_state) {
                Step::Nothing => {}
                Step::Plan(new, bytes, record) => {
                    core.new_plan(
                        new.version,
                        weldcell_safety::gates::gates_of_plan(cell, &new, &robots),
                    );
                    bounds.clear();
                    for (rp, &r) in new.robots.iter().zip(&robots) {
                        let line = Timeline::new(cell, r, rp, new.time_model);
                        bounds.push(SpeedBound::new(cell, r, &line, SPEED_STEP, SPEED_HORIZON));
                        core.set_weld_dwells(r, line.weld_dwells());
                        core.set_path(r, line);
                    }
                    tasks = new.robots.iter().map(|rp| rp.tasks.len() as u32).collect();
                    left_out =
                        new.left_out.iter().map(|l| (l.joint.clone(), l.reason.clone())).collect();
                    if let Some(p) = &plan_pub {
                        ice::publish_plan(p, &bytes)?;
                    }
                    if let Ok(mut offer) = plan_offer.lock() {
                        *offer = bytes;
                    }
                    let live = crate::event_log::replanned_sample(&record);
                    outbox.log(
                        LogEvent::Replanned {
                            t: now,
                            version: new.version,
                            reason: record.reason,
                            took_s: record.took_s,
                            welds: record.welds.into_iter().collect(),
                            left_out: left_out.clone(),
                        },
                        live,
                    )?;
                    events = true;
                }
                Step::Failed(code, why) => {
                    let version = core.plan_version();
                    outbox.log(
                        LogEvent::ReplanFailed { t: now, version, why: why.clone() },
                        crate::event_log::replan_failed_sample(version, code),
                    )?;
                    failure = Some(CoordinatorError::Replan(why));
                    break;
                }
            }
            if rp.busy() {
                // Every robot held by design while the plan is made: not a stall.
                last_progress.0 = Instant::now();
            }
        }
        outbox.status(&core, &counters, &tasks, now, 0, events)?;
        if core.operator_stopped() {
            // Every robot got Stop in this pass; the cell ends below (End to every agent).
            break;
        }
        // Done: every robot still in the cell reports done on the plan in force.
        let done = robots.iter().zip(&last_state).zip(&versions).all(|((&r, s), v)| {
            core.is_frozen(r) || (*s == MotionState::Done && *v == core.plan_version())
        });
        if done && !replanner.as_ref().is_some_and(|rp| rp.busy()) {
            finished_at = Some(now);
            break;
        }
        if last_progress.0.elapsed().as_secs_f64() > args.stall_timeout {
            let views: Vec<String> = robots
                .iter()
                .map(|&r| {
                    let v = core.view(r);
                    format!(
                        "{}: lease {:?}, waiting for {:?}, lost {}, stopped {}, motion {:?}, progress {:.3} s",
                        cell.robots[r].id, v.lease, v.waiting_for, v.lost, v.stopped, v.motion, v.progress
                    )
                })
                .collect();
            failure = Some(CoordinatorError::Stalled {
                seconds: args.stall_timeout,
                state: format!(
                    "welds so far: {welds:?}; {}; rejected {:?}; clearance {:?}",
                    views.join("; "),
                    core.rejected,
                    core.now()
                ),
            });
            break;
        }
    }
    // Tell every agent to stop: the cell is done (or interrupted, or failed).
    let now = clock();
    let stop = weldcell_safety::Output {
        leases: robots.iter().map(|&r| (r, Lease::End)).collect(),
        events: Vec::new(),
    };
    let _ = outbox.apply(stop, core.violations, None);
    // An agent cuts the weld it dwells in when End arrives, and says so in one more pose (its
    // progress past the dwell, the weld not counted). Those last poses are read here, until
    // every agent that is not lost has answered End or END_DRAIN has passed, so that the
    // summary counts the interrupted welds the agents count (`Core::after_end`: welds only, no
    // lease follows End).
    let end_seq = outbox.lease_seq.clone();
    let mut answered: Vec<bool> = robots.iter().map(|&r| core.view(r).lost).collect();
    let drain = Instant::now();
    while !answered.iter().all(|a| *a) && drain.elapsed() < END_DRAIN {
        let mut got: Vec<(usize, PoseSample)> = Vec::new();
        for (k, sub) in subs.iter().enumerate() {
            while let Ok(Some(s)) = sub.receive() {
                let p: PoseSample = *s;
                if p.verify().is_ok() {
                    got.push((k, p));
                }
            }
        }
        if let Some(ZenIn { poses_rx: zsub, .. }) = &zen_in {
            while let Ok(s) = zsub.try_recv() {
                let keyed =
                    weldcell_transport::zen::robot_of_pose_key(&pose_prefix, s.key_expr().as_str());
                if let (Ok(p), Some(kr)) = (PoseSample::decode(&s.payload().to_bytes()), keyed)
                    && p.robot as usize == kr
                    && let Some(k) = robots.iter().position(|&r| r == kr)
                {
                    got.push((k, p));
                }
            }
        }
        for (k, p) in got {
            if p.robot as usize != robots[k] || core.session(robots[k]) != Some(p.session) {
                continue;
            }
            answered[k] |= p.lease_seq >= end_seq[k];
            welds[k] = p.welds_done;
            let (_, pose) = pose_of(&p, &bounds[k]);
            let out = core.after_end(robots[k], &pose, clock());
            let _ = outbox.apply(out, core.violations, None);
        }
        // Until an agent's pose wakes the coordinator, or the tick.
        let _ = waitset.wait_and_process_once_with_timeout(
            |_| {
                let _ = listener.try_wait(|_| {});
                CallbackProgression::Continue
            },
            TICK,
        );
    }
    outbox.event_seq += 1;
    let wall = wall_ns();
    let end = LogRecord {
        event: LogEvent::End { t: now, interrupted, failed: failure.is_some() },
        seq: outbox.event_seq,
        wall_ns: wall,
    };
    let _ = write_record(&mut outbox.log, &end).and_then(|_| outbox.log.flush());
    let end = EventSample {
        event: EventKind::End as u8,
        robot: NONE,
        other: NONE,
        session: args.session,
        seq: outbox.event_seq,
        t_ns: (now * 1e9) as u64,
        wall_ns: wall,
        value: f64::NAN,
        limit: f64::NAN,
        count: u64::from(interrupted),
        ..Default::default()
    }
    .sealed();
    let _ = outbox.publish_event(end);
    let flags = ENDED | if interrupted { INTERRUPTED } else { 0 };
    let _ = outbox.status(&core, &counters, &tasks, now, flags, true);
    if let Some(f) = failure {
        return Err(f);
    }
    for (r, why) in held_out {
        let done = robots.iter().position(|&x| x == r).map_or(0, |k| welds[k]);
        left_out.extend(crate::summary::undone(plan, &cell.robots[r].id, done, why));
    }
    Ok(RunSummary {
        welds,
        cell_time: finished_at.unwrap_or(now),
        d_safe: cell.process.d_safe,
        d_ws: cell.process.d_ws,
        waits: core.waits,
        wait_s: core.wait_time(finished_at.unwrap_or(now)),
        welds_interrupted: core.interrupted,
        violations: core.violations,
        min_robot_clearance: core.min_robot_clearance,
        min_gun_clearance: core.min_gun_clearance,
        min_workpiece_clearance: core.min_workpiece_clearance,
        corrupt: counters.corrupt,
        rejected: core.rejected.session
            + core.rejected.sequence
            + core.rejected.impossible
            + core.rejected.clock,
        poses: counters.poses,
        leases: outbox.leases_sent,
        interrupted,
        busy_poll: args.busy_poll,
        stopped_by_operator: core.operator_stopped(),
        operator_refused: refused_ops,
        acl_denied: weldcell_transport::zen::acl_denials(),
        agents_lost: core.losses,
        longest_pose_gap: core.longest_gap,
        timing: (core.config().lease, core.config().deadline, core.config().loss_timeout),
        step_ns: p50_p99(step_ns),
        step_moved_ns: p50_p99(step_moved_ns),
        lease_moved_ns: p50_p99(lease_moved_ns),
        cpu_s: own_cpu_seconds(),
        replans: replanner.map(|rp| rp.records).unwrap_or_default(),
        left_out,
    })
}

/// Median and 99th percentile (nearest rank) of `v` (0 for none).
fn p50_p99(mut v: Vec<u32>) -> (u64, u64) {
    v.sort_unstable();
    let q = |p: f64| percentile(&v, p).map_or(0, u64::from);
    (q(0.5), q(0.99))
}
