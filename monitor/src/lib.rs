//! The weldcell monitor (`weldcell monitor`): attaches read-only to a running cell — iceoryx2
//! on the same host, Zenoh with `--connect` — and shows it live in the terminal ([`tui`]),
//! prints one snapshot (`--once`), serves Foxglove and records MCAP ([`record`]); and
//! `weldcell report` ([`report`]) for a finished run.
//!
//! The monitor only subscribes: it never publishes on a cell service, so it cannot slow the
//! coordinator (iceoryx2 subscribers with safe overflow drop the oldest sample when a monitor
//! falls behind; the coordinator never blocks on them).

mod error;
pub mod record;
pub mod report;
pub mod source;
pub mod tui;
pub mod view;

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;

pub use crate::error::MonitorError;
use crate::record::Recorder;
use crate::source::{Msg, Source};
use crate::view::View;

/// Monitor settings.
#[derive(Clone, Debug, Default)]
pub struct MonitorArgs {
    /// iceoryx2 prefix of the cell.
    pub prefix: String,
    /// Zenoh endpoints (empty: iceoryx2).
    pub connect: Vec<String>,
    /// TLS material (`weldcell certs`) for Zenoh; the monitor presents `monitor`.
    pub tls: Option<PathBuf>,
    /// Print one snapshot and exit.
    pub once: bool,
    /// The snapshot as JSON.
    pub json: bool,
    /// With `once`: stay attached until an event of this kind has been received and a status
    /// that counts it, then print the snapshot (an error if the cell ends first).
    pub until: Option<weldcell_proto::status::EventKind>,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve Foxglove's WebSocket on HOST:PORT.
    pub foxglove: Option<String>,
    /// No terminal UI (recording or serving only): runs until the cell ends.
    pub headless: bool,
    /// The plan, for the planned paths in the 3-D scene.
    pub plan: Option<Plan>,
    /// Give up after this long without any sample (s).
    pub timeout: f64,
}

/// Runs the monitor.
pub fn run(cell: &Cell, args: &MonitorArgs) -> Result<(), MonitorError> {
    let ids: Vec<String> = cell.robots.iter().map(|r| r.id.clone()).collect();
    let want_poses = args.record.is_some() || args.foxglove.is_some();
    let src = Source::attach(
        &cell.name,
        cell.robots.len(),
        &args.prefix,
        &args.connect,
        args.tls.as_deref(),
        want_poses,
    )?;
    let mut view = View::new(&cell.name, ids, cell.process.d_ws);
    let timeout = Duration::from_secs_f64(args.timeout.max(0.1));
    if args.once {
        let t0 = Instant::now();
        let mut buf = Vec::new();
        let mut corrupt = 0;
        let mut seen: Option<Instant> = None;
        // With `until`: the sequence number of the first event of that kind received.
        let mut awaited: Option<u64> = None;
        let mut last_sample = Instant::now();
        loop {
            buf.clear();
            src.poll(&mut buf, &mut corrupt)?;
            if !buf.is_empty() {
                last_sample = Instant::now();
            }
            for (at, m) in &buf {
                view.take(*at, m);
                if let Msg::Event(e) = m
                    && awaited.is_none()
                    && args.until.is_some()
                    && e.event_kind() == args.until
                {
                    awaited = Some(e.seq);
                }
            }
            if let Some(kind) = args.until {
                let counted = awaited.is_some_and(|q| view.status.is_some_and(|s| s.events >= q));
                if counted {
                    // A status that counts the event is in: drain briefly, then print.
                    if seen.is_none() {
                        seen = Some(Instant::now());
                    }
                } else if view.ended() {
                    return Err(MonitorError::EndedWithout {
                        cell: cell.name.clone(),
                        kind: kind.name(),
                    });
                } else if last_sample.elapsed() > timeout {
                    return Err(MonitorError::SilentWhileWaiting {
                        cell: cell.name.clone(),
                        seconds: args.timeout,
                        kind: kind.name(),
                    });
                }
            } else if view.status.is_some() && seen.is_none() {
                seen = Some(Instant::now());
            }
            // Once a status is in, drain what else is queued (the event history) briefly.
            if seen.is_some_and(|t| t.elapsed() > Duration::from_millis(100)) {
                break;
            }
            if seen.is_none() && view.status.is_none() && t0.elapsed() > timeout {
                return Err(MonitorError::NoStatus {
                    cell: cell.name.clone(),
                    seconds: args.timeout,
                    from: if args.connect.is_empty() {
                        format!("iceoryx2 prefix '{}'", args.prefix)
                    } else {
                        format!("Zenoh {}", args.connect.join(","))
                    },
                });
            }
            if !src.wait(Duration::from_millis(2)) {
                return Err(MonitorError::Interrupted { cell: cell.name.clone() });
            }
        }
        view.corrupt = corrupt;
        if args.json {
            println!("{}", view.json());
        } else {
            print!("{}", view.text());
        }
        return Ok(());
    }
    let paths = args.plan.as_ref().map(|p| planned_paths(cell, p)).unwrap_or_default();
    let mut rec = if want_poses {
        Some(Recorder::new(cell, args.record.as_deref(), args.foxglove.as_deref(), paths)?)
    } else {
        None
    };
    if args.headless {
        // Attached: tell a launcher waiting for us.
        println!("[monitor] attached to cell {}", cell.name);
        let _ = std::io::stdout().flush();
        let mut buf: Vec<(u64, Msg)> = Vec::new();
        let mut corrupt = 0;
        let mut last_sample = Instant::now();
        let mut ended_at: Option<Instant> = None;
        loop {
            buf.clear();
            src.poll(&mut buf, &mut corrupt)?;
            if !buf.is_empty() {
                last_sample = Instant::now();
            }
            for (at, m) in &buf {
                view.take(*at, m);
                if let Some(r) = rec.as_mut() {
                    r.take(*at, m);
                }
            }
            if view.ended() && ended_at.is_none() {
                ended_at = Some(Instant::now());
            }
            // After the end, drain what is still in flight (the last poses and events).
            if ended_at.is_some_and(|t| t.elapsed() > Duration::from_millis(200)) {
                break;
            }
            if last_sample.elapsed() > timeout {
                tracing::warn!(
                    "[monitor] nothing from cell '{}' for {:.1} s: closing the recording",
                    cell.name,
                    args.timeout
                );
                break;
            }
            if !src.wait(Duration::from_millis(1)) {
                break;
            }
        }
        view.corrupt = corrupt;
    } else {
        tui::run(&src, &mut view, |at, m| {
            if let Some(r) = rec.as_mut() {
                r.take(at, m);
            }
        })?;
    }
    if let Some(r) = rec {
        let counts = r.finish()?;
        let s = view.json();
        println!(
            "{}",
            serde_json::json!({
                "recorded": counts,
                "violations": s["violations"],
                "violation_events_seen": view.violation_events,
                "missed_events": view.missed_events,
                "max_violation_delay_ms": view.max_violation_delay_ns as f64 * 1e-6,
            })
        );
    }
    Ok(())
}

/// Each robot's planned TCP path (world, m): the air moves and the approach/weld points.
pub fn planned_paths(cell: &Cell, plan: &Plan) -> Vec<Vec<[f64; 3]>> {
    let mut out = vec![Vec::new(); cell.robots.len()];
    for rp in &plan.robots {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else { continue };
        let robot = &cell.robots[r];
        let mut pts = Vec::new();
        let mut push = |q: &weldcell_model::kinematics::Joints| {
            let t = robot.tcp(q).translation.vector;
            pts.push([t.x, t.y, t.z]);
        };
        for t in &rp.tasks {
            for w in &t.path {
                push(&w.q);
            }
            push(&t.approach_q);
            push(&t.weld_q);
            push(&t.approach_q);
        }
        for w in &rp.end {
            push(&w.q);
        }
        out[r] = pts;
    }
    out
}
