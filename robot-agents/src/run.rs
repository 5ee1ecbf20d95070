//! The agent's loop: follow its part of the plan while it holds a lease, publish its pose
//! every tick, obey its commands.

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;
use weldcell_proto::wire::{MotionState, PoseSample};
use weldcell_safety::timeline::{HOLD_STOP_TIME, Piece, pieces};

use crate::link::*;
use crate::state::*;
use crate::{AgentArgs, AgentError, AgentReport, FAULT_TICKS, Fault, command_filter};

/// The work done in `[a, b]` (s at full speed) by a speed fraction rising linearly from 0 at
/// `tr` to 1 at `tr + t` and staying there.
pub(crate) fn rising(tr: f64, t: f64, a: f64, b: f64) -> f64 {
    let f = |x: f64| {
        let u = (x - tr).max(0.0);
        if u < t { u * u / (2.0 * t) } else { u - t / 2.0 }
    };
    (f(b) - f(a)).max(0.0)
}

/// Cuts the weld dwelling at `at.0` short — interrupted: neither counted done nor silently
/// redone — by skipping the rest of its dwell (`secs` long); says so, with `why`.
pub(crate) fn cut_weld(
    robot: &str,
    why: &str,
    welds: u32,
    secs: f64,
    at: (&mut usize, &mut f64, &mut f64),
) {
    let (piece, in_piece, done) = at;
    tracing::warn!(
        "[agent {robot}] weld {} was interrupted by {why}: not counted, not redone",
        welds + 1
    );
    *done += secs - *in_piece;
    *piece += 1;
    *in_piece = 0.0;
}

/// Runs the agent until its part of the plan is done.
pub fn run(cell: &Cell, plan: &Plan, args: &AgentArgs) -> Result<AgentReport, AgentError> {
    let r = cell.robots.iter().position(|x| x.id == args.robot).ok_or_else(|| {
        AgentError::NoRobot { robot: args.robot.clone(), cell: cell.name.clone() }
    })?;
    let mut part = plan
        .robots
        .iter()
        .find(|x| x.robot == args.robot)
        .cloned()
        .ok_or_else(|| AgentError::NoPart { robot: args.robot.clone() })?;
    // However the plan arrived (a file, or from the coordinator over Zenoh).
    plan.check_executable()?;
    weldcell_safety::check_plan(cell, plan)?;
    let mut line = pieces(cell, r, &part, plan.time_model);
    let mut total: f64 = line.iter().map(Piece::duration).sum();
    let mut handover = crate::handover::Handover::new(plan.version);
    // Welds done before the plan followed now was taken over.
    let mut welds_before = 0u32;
    // A persisted arm state is checked before any transport resource is made: a refused state
    // file leaves nothing behind (not even the iceoryx2 prefix's node counter).
    let resumed = match args.state.as_deref().filter(|p| p.exists()) {
        Some(p) => Some((p, ArmState::resume(p, &line)?)),
        None => None,
    };
    let link = Link::open(cell, r, args)?;
    let start = Instant::now();
    let true_clock = || start.elapsed().as_secs_f64() * args.time_scale;
    let skew = match args.fault {
        Some(Fault::ClockSkew(k)) => k,
        _ => 1.0,
    };
    // A jump (fault `ClockJump`) is added once, in the dwell of the fourth weld.
    let jump = std::cell::Cell::new(0.0f64);
    let clock = || true_clock() * skew + jump.get();
    let mut trace = args.trace.as_deref().map(Trace::open).transpose()?;
    let mut fault_ticks = 0u32;
    let period = Duration::from_secs_f64(1.0 / args.rate_hz.max(1.0));
    let mut piece = 0usize;
    let mut in_piece = 0.0f64;
    let mut done = 0.0f64;
    let mut welds = 0u32;
    let mut interrupted = 0u32;
    if let Some((p, st)) = resumed {
        piece = st.piece;
        in_piece = st.in_piece;
        done = st.done;
        welds = st.welds;
        if let Some(Piece::Dwell { weld: true, secs, .. }) = line.get(piece)
            && in_piece > 0.0
        {
            cut_weld(
                &args.robot,
                "the restart",
                welds,
                *secs,
                (&mut piece, &mut in_piece, &mut done),
            );
            interrupted += 1;
        }
        tracing::info!(
            "[agent {}] resuming from {}: {welds} welds done, {:.3} s of {:.3} s of work",
            args.robot,
            p.display(),
            done,
            total
        );
    }
    let state_file = args.state.as_deref().map(StateFile::open).transpose()?;
    let mut seq = 0u64;
    let mut filter = command_filter::CommandFilter::new(r as u32, args.session);
    let mut pending: Vec<Received> = Vec::new();
    let mut latencies: Vec<u64> = Vec::new();
    let mut go_until = f64::NEG_INFINITY;
    // A deceleration in progress: when the Hold came, and the speed fraction it came at.
    let mut ramp: Option<(f64, f64)> = None;
    // An acceleration in progress after a stand: the (virtual) time the speed would have
    // left zero, rising linearly to the lease's speed over the cell's ramp time.
    let mut rise: Option<f64> = None;
    let rise_time = cell.process.ramp_time();
    let mut go_speed = 0.0f64;
    let mut stopped_time = 0.0;
    // Physics runs on true time: a skewed or jumped clock changes timestamps and lease
    // counting, never how far the arm moves or how long the torch dwells in a tick.
    let mut last_true = true_clock();
    let mut last = last_true * skew + jump.get();
    let mut done_since: Option<f64> = None;
    // When the coordinator last spoke to this agent (a lease admitted).
    let mut heard = f64::NEG_INFINITY;
    let mut end_seen = false;
    // Whether a lease decided on one of our poses came back yet (before, the coordinator is
    // not there or has not taken the robot); late round trips not yet followed by an answer,
    // and those that were.
    let mut answered = false;
    let mut late: Vec<u64> = Vec::new();
    let mut late_kept: Vec<u64> = Vec::new();
    let slot = (r, cell.robots.len());
    // The first tick at once, the next one on the grid.
    let mut next = last_grid_tick(period, slot, Instant::now());
    loop {
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            // Ctrl-C or SIGTERM: the robot stands (no lease is honoured any more) and the
            // agent ends, reporting it.
            return Err(AgentError::Interrupted { at: clock(), welds });
        }
        // One reading of the true clock for both (the agent's clock is a function of it).
        let now_true = true_clock();
        let now = now_true * skew + jump.get();
        let true_dt = (now_true - last_true).max(0.0);
        last_true = now_true;
        // Motion since the last tick, under the lease that was in force: only up to its expiry.
        let dt = now - last;
        // Work advances in true time (a skewed or jumped clock changes timestamps and lease
        // counting, not physics).
        let moved_dt = if args.fault == Some(Fault::IgnoreLeases) && filter.last_seq() > 0 {
            true_dt
        } else {
            let b = last + (now.min(go_until) - last).clamp(0.0, dt.max(0.0));
            let go = go_speed * rise.map_or(b - last, |tr| rising(tr, rise_time, last, b));
            // Decelerating on a Hold: the speed fraction falls linearly from f0 to 0 over
            // HOLD_STOP_TIME; the work done in [last, now] is the integral of that ramp.
            let ramp = ramp.map_or(0.0, |(t0, f0)| {
                let (a, b) =
                    ((last - t0).clamp(0.0, HOLD_STOP_TIME), (now - t0).clamp(0.0, HOLD_STOP_TIME));
                f0 * ((b - a) - (b * b - a * a) / (2.0 * HOLD_STOP_TIME))
            });
            // At most the true time elapsed (a clock that jumped ahead would otherwise spend
            // the rest of its lease in one tick).
            ((go + ramp) / skew).min(true_dt)
        };
        last = now;
        // Leases: strict, in sequence, one coordinator session, addressed to this agent.
        let mut got = std::mem::take(&mut pending);
        got.extend(link.receive()?);
        for l in got {
            let Ok(l) = l else {
                // Failed its size, version or CRC check.
                filter.malformed();
                continue;
            };
            if filter.admit(&l, now).is_err() {
                continue;
            }
            heard = now;
            let mut l = l;
            match handover.lease(l.plan_version) {
                // For an older plan than the one followed: refused.
                None => continue,
                // For a newer plan, not here yet: no motion on this one.
                Some(false) if l.command == 0 => l.command = 1,
                _ => {}
            }
            // The speed fraction the robot has as this command comes: braking on a Hold,
            // rising after a stand, or the Go's speed.
            let speed_now = match ramp {
                Some((t0, f0)) => f0 * (1.0 - (now - t0) / HOLD_STOP_TIME).clamp(0.0, 1.0),
                None if now < go_until => {
                    go_speed * rise.map_or(1.0, |tr| ((now - tr) / rise_time).min(1.0))
                }
                None => 0.0,
            };
            // A Hold that finds the robot moving starts its deceleration ramp from that speed
            // (one in progress goes on); any other command ends a ramp (Go: the lease governs
            // again; Stop and End: stop at once).
            ramp = match (l.command, ramp) {
                (1, Some(r)) => Some(r),
                (1, None) if speed_now > 0.0 => Some((now, speed_now)),
                _ => None,
            };
            // A Go faster than the robot is going accelerates it from the speed it has,
            // continuously (a Go renewing a rising Go gives the same rise); other commands, and
            // a Go that slows the robot down, end a rise.
            rise = match l.command {
                0 if speed_now < l.speed && rise_time > 0.0 => {
                    Some(now - speed_now / l.speed * rise_time)
                }
                _ => None,
            };
            go_until = match l.command {
                0 => {
                    let d = l.duration_ns as f64 * 1e-9;
                    let basis = if l.basis_t_ns > 0 { l.basis_t_ns as f64 * 1e-9 } else { now };
                    (now + d).min(basis + d)
                }
                _ => f64::NEG_INFINITY,
            };
            go_speed = if l.command == 0 { l.speed } else { 0.0 };
            // Stop: stand (lost, deadlocked); End: the cell is over.
            end_seen |= l.command == 3;
        }
        if ramp.is_some_and(|(t0, _)| now - t0 >= HOLD_STOP_TIME) {
            ramp = None;
        }
        if rise.is_some_and(|tr| now - tr >= rise_time) {
            rise = None;
        }
        let moving = now < go_until
            || ramp.is_some()
            || (args.fault == Some(Fault::IgnoreLeases) && filter.last_seq() > 0);
        // A weld once started burns to its end in place: the gun stands still while it welds,
        // so a Hold, a Stop or an expired lease (commands about motion) do not cut it; the arm
        // then waits at the joint for its next Go. Only the end of the cell cuts a weld
        // short: interrupted — reported, not counted, not redone.
        let mut burn = 0.0;
        if let Some(Piece::Dwell { weld: true, secs, .. }) = line.get(piece)
            && in_piece > 0.0
        {
            if end_seen {
                cut_weld(
                    &args.robot,
                    "the end of the cell",
                    welds,
                    *secs,
                    (&mut piece, &mut in_piece, &mut done),
                );
                interrupted += 1;
            } else {
                burn = true_dt.min(secs - in_piece);
            }
        }
        let moved_dt = moved_dt.max(burn);
        if piece < line.len() {
            if moved_dt <= 0.0 {
                stopped_time += dt;
            }
            if moved_dt > 0.0 {
                let mut left_dt = moved_dt;
                while left_dt > 0.0 && piece < line.len() {
                    let d = line[piece].duration() - in_piece;
                    if d <= left_dt {
                        left_dt -= d;
                        done += d;
                        if let Piece::Dwell { weld: true, .. } = line[piece] {
                            welds += 1;
                        }
                        piece += 1;
                        in_piece = 0.0;
                    } else {
                        in_piece += left_dt;
                        done += left_dt;
                        left_dt = 0.0;
                    }
                }
            }
        }
        // A newer plan in force: taken over once the robot stands (not mid-weld), from where
        // it stands.
        let welding =
            matches!(line.get(piece), Some(Piece::Dwell { weld: true, .. })) && in_piece > 0.0;
        // Plans pushed (iceoryx2) are read every tick, so a stale one is seen and counted;
        // plans pulled (Zenoh) are asked for while one is wanted.
        if (link.pushes_plans() || handover.due(Instant::now()))
            && let Some(bytes) = link.fetch_plan(cell)?
        {
            handover.received(cell, &args.robot, &bytes);
        }
        if ramp.is_none() && now >= go_until && !welding && handover.wanted.is_some() {
            let here = match line.get(piece) {
                Some(p) => p.at(in_piece),
                None => line.last().map_or(part.start, |p| p.at(p.duration())),
            };
            if let Some((new, mine)) = handover.take(cell, &args.robot, &here) {
                line = pieces(cell, r, &mine, new.time_model);
                total = line.iter().map(Piece::duration).sum();
                part = mine;
                welds_before = welds;
                (piece, in_piece, done) = (0, 0.0, 0.0);
                done_since = None;
            }
        }
        let (q, state) = if piece < line.len() {
            let p = &line[piece];
            (
                p.at(in_piece),
                if moving {
                    p.state()
                } else if go_until == f64::NEG_INFINITY && seq > 0 {
                    MotionState::Held
                } else {
                    MotionState::Stopped
                },
            )
        } else {
            (line.last().map_or(part.start, |p| p.at(p.duration())), MotionState::Done)
        };
        if let Some(tr) = trace.as_mut() {
            // Stamped with the true time the pose was computed for (this tick's clock
            // reading), not a later reading: work in the tick after it (a plan parsed, leases
            // read) would otherwise shift the stamp, and a dwell measured from the stamps
            // would come out shorter than the time the torch stood.
            tr.write(now_true, &q, state, welds)?;
        }
        if let Some(f) = &state_file {
            f.write(&ArmState { piece, in_piece, done, welds, q })?;
        }
        let tcp = cell.robots[r].tcp(&q).translation.vector;
        let faulty = welds >= 3 && fault_ticks < FAULT_TICKS;
        let mut reported = q;
        if faulty && args.fault == Some(Fault::ReportJump) {
            reported[0] += 1.0;
            fault_ticks += 1;
        }
        if let Some(Fault::ClockJump(k)) = args.fault
            && welds >= 3
            && jump.get() == 0.0
            && in_piece > 0.0
            && matches!(line.get(piece), Some(Piece::Dwell { weld: true, .. }))
        {
            tracing::warn!("[agent {}] fault injected: the clock jumps {k:+} s", args.robot);
            jump.set(k);
        }
        let crash_now = match args.fault {
            Some(Fault::Crash) => welds >= 3,
            Some(Fault::CrashAt(f)) => handover.taken == 0 && done >= f * total,
            _ => false,
        };
        if crash_now && state == MotionState::Moving {
            tracing::warn!("[agent {}] fault injected: crashing mid-move", args.robot);
            std::process::abort();
        }
        if faulty && args.fault == Some(Fault::ClaimOtherId) {
            fault_ticks += 1;
            let other = if r == 0 { 1 } else { 0 };
            seq += 1;
            let claim = PoseSample {
                robot: other,
                session: args.session,
                seq,
                t_ns: (now * 1e9) as u64,
                q,
                state: MotionState::Idle as u8,
                ..Default::default()
            }
            .sealed();
            link.send(&claim)?;
        }
        seq += 1;
        let sample = PoseSample {
            robot: r as u32,
            session: args.session,
            seq,
            t_ns: (now * 1e9) as u64,
            lease_seq: filter.last_seq(),
            q: reported,
            tcp: [tcp.x, tcp.y, tcp.z],
            progress: done,
            remaining: (total - done).max(0.0),
            task: part.tasks.len().min((welds - welds_before) as usize) as u32,
            welds_done: welds,
            state: state as u8,
            plan_version: handover.version,
            ..Default::default()
        }
        .sealed();
        // Taken before the send, as the floor's ping does.
        let sent = Instant::now();
        link.send(&sample)?;
        if args.latency.is_some() && !end_seen {
            // The round trip of this pose: until its lease (the one decided on it, Go or
            // Hold: both carry the pose's time) is back, or the next tick. What arrives is
            // handled at the next tick, like any lease. A lease not back by then is late: kept
            // at the time waited (a lower bound), so the slow tail is not dropped — once a
            // later pose is answered, which shows the coordinator was deciding; late ones
            // still open when the cell ends (or before the first answer) were never decided.
            let until = next + period;
            let mut found = false;
            while !found {
                let left = until.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    late.push((Instant::now() - sent).as_nanos() as u64);
                    break;
                }
                let got = link.wait_lease(left)?;
                let at = Instant::now();
                for l in got {
                    if l.as_ref().is_ok_and(|x| x.basis_t_ns == sample.t_ns) {
                        found = true;
                        if answered {
                            late_kept.append(&mut late);
                        }
                        late.clear();
                        answered = true;
                        latencies.push((at - sent).as_nanos() as u64);
                    }
                    pending.push(l);
                }
            }
        }
        // Keep reporting (Done included: the other robot's safety depends on knowing where this
        // one is) until the coordinator ends the cell with End — a Stop only makes the robot
        // stand (it is sent to a robot judged lost, which must come back) — or, once done,
        // until 60 s of wall time pass with no lease from a coordinator (a robot done early
        // stands and reports for as long as the others work).
        if state == MotionState::Done {
            done_since.get_or_insert(now);
        }
        if end_seen || left_alone(done_since, heard, now, args.time_scale) {
            if let Some(p) = &args.latency {
                // One round trip (ns) per line; a late one (not back within the pose period,
                // at the time waited) as `late NS`.
                let text: String = latencies
                    .iter()
                    .map(|x| format!("{x}\n"))
                    .chain(late_kept.iter().map(|x| format!("late {x}\n")))
                    .collect();
                std::fs::write(p, text).map_err(AgentError::io(p))?;
            }
            return Ok(AgentReport {
                welds,
                poses: seq,
                rejected: filter.refused,
                cell_time: now,
                stopped_time,
                interrupted,
                plan_version: handover.version,
                plans_taken: handover.taken,
                plans_refused: handover.refused,
                stale_leases: handover.stale_leases,
            });
        }
        next += period;
        let now_i = Instant::now();
        if next + period <= now_i {
            // A tick or more behind: tick at once, and from there on the grid again.
            next = last_grid_tick(period, slot, now_i);
        }
        let wait = next.saturating_duration_since(now_i);
        link.wait(wait).map_err(|Interrupted| AgentError::Interrupted { at: clock(), welds })?;
    }
}

/// Wall time (s) a robot done with its work waits for a coordinator that says nothing.
const DONE_ALONE_S: f64 = 60.0;

/// Whether a robot done since cell time `done_since` leaves without End: once
/// [`DONE_ALONE_S`] of wall time (cell time / `time_scale`) has passed both since it was done
/// and since a coordinator last spoke to it (`heard`), at cell time `now`.
fn left_alone(done_since: Option<f64>, heard: f64, now: f64, time_scale: f64) -> bool {
    done_since.is_some_and(|since| now - since.max(heard) > DONE_ALONE_S * time_scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_done_early_stays_while_the_coordinator_speaks() {
        // Done at 10 s, leases until 200 s: still there at 250 s, gone after 260 s.
        assert!(!left_alone(Some(10.0), 200.0, 250.0, 1.0));
        assert!(left_alone(Some(10.0), 200.0, 260.5, 1.0));
        // No coordinator ever: 60 s after done.
        assert!(!left_alone(Some(10.0), f64::NEG_INFINITY, 69.0, 1.0));
        assert!(left_alone(Some(10.0), f64::NEG_INFINITY, 70.5, 1.0));
        // Cell time runs twice as fast: 120 s of cell time.
        assert!(!left_alone(Some(10.0), 0.0, 129.0, 2.0));
        // Not done: never.
        assert!(!left_alone(None, f64::NEG_INFINITY, 1e6, 1.0));
    }

    #[test]
    fn a_resumed_go_rises_linearly_to_full_speed() {
        // From 0 at t = 1 to full speed at 1.05: half the ramp's time is lost, then no more.
        assert_eq!(rising(1.0, 0.05, 0.9, 1.0), 0.0);
        assert!((rising(1.0, 0.05, 1.0, 1.05) - 0.025).abs() < 1e-12);
        assert!((rising(1.0, 0.05, 1.05, 2.0) - 0.95).abs() < 1e-12);
        assert!((rising(1.0, 0.05, 1.0, 1.025) - 0.025 * 0.025 / 0.1).abs() < 1e-12);
    }
}
