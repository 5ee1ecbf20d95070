//! Operator commands from another terminal, end to end: `weldcell pause | resume | stop` go
//! through the coordinator like everything else (iceoryx2 on the cell's host, Zenoh with
//! `--connect`) and return once the coordinator has applied them.
//!
//! - Pause holds every robot where it is (the monitor shows both held, no weld completes while
//!   paused), resume lets the cell finish every weld with no violation.
//! - Stop (over Zenoh) stops every robot and ends the cell: every process exits, `weldcell run`
//!   with status 3, the summary says so, no shared memory is left.
//! - Retire takes one robot out mid-run: it stops where it stands, frozen, and the other
//!   robot gets its remaining welds (a replan, `why = "retired"`); the run ends normally. The
//!   robot out and the replan are live events too: a monitor shows r1 out, the recording has
//!   both. A robot the cell does not have is refused before anything is sent (exit 2).
//! - Without TLS a Zenoh sender has no identity: its commands are refused, logged and counted
//!   unless the cell was started with `--allow-unauthenticated-control`, and a `--listen` on an
//!   address other hosts reach is refused before anything starts.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use weldcell_proto::event_log::{LogEvent, LogRecord};

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

fn serial() -> std::sync::MutexGuard<'static, ()> {
    static L: std::sync::Mutex<()> = std::sync::Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

/// The event log so far, every line a [`LogRecord`] (a line being written, not yet ended by
/// its newline, is left for the next read). A line that is not one fails the test.
fn events(dir: &Path) -> Vec<LogRecord> {
    let path = dir.join("events.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    weldcell_proto::event_log::parse_log(&text)
        .unwrap_or_else(|e| panic!("{}: {e}\n{text}", path.display()))
}

/// The cell time of the first operator `command` in `ev`.
fn operator_t(ev: &[LogRecord], command: &str) -> Option<f64> {
    ev.iter().find_map(|e| match &e.event {
        LogEvent::Operator { t, command: c, .. } if c == command => Some(*t),
        _ => None,
    })
}

/// The run's `summary.json`.
fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

fn wait_welds(dir: &Path, n: usize) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while events(dir).iter().filter(|e| matches!(e.event, LogEvent::WeldDone { .. })).count() < n {
        assert!(Instant::now() < deadline, "the cell never reached {n} welds");
        std::thread::yield_now();
    }
}

fn operator(cmd: &str, target: &[&str]) -> std::process::Output {
    Command::new(BIN).arg(cmd).args(target).output().unwrap()
}

fn snapshot(prefix: &str) -> Option<serde_json::Value> {
    let out = Command::new(BIN)
        .args(["monitor", "--once", "--json", "--timeout", "2", "--prefix", prefix])
        .stderr(Stdio::null())
        .output()
        .unwrap();
    out.status.success().then(|| serde_json::from_slice(&out.stdout).ok()).flatten()
}

/// `weldcell run` of the default cell at time scale 2 into `dir`, with `extra` options.
fn start_run(dir: &std::path::Path, extra: &[&str]) -> std::process::Child {
    Command::new(BIN)
        .args(["run", "--time-scale", "2"])
        .args(extra)
        .arg("--dir")
        .arg(dir)
        .env("WELDCELL_CACHE", dir.join("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn pause_holds_every_robot_and_resume_lets_the_cell_finish() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("wcop{}_", std::process::id());
    let run = start_run(tmp.path(), &["--prefix", &prefix]);
    wait_welds(tmp.path(), 4);
    let out = operator("pause", &["--prefix", &prefix]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("pause: applied"));
    // Both robots held, and three snapshots later still held with the same welds — from one
    // weld time after the pause on: a weld under way when the pause came burns to its end in
    // place (the gun stands still while it welds; a hold does not cut it).
    let deadline = Instant::now() + Duration::from_secs(30);
    let weld_time = weldcell_model::Cell::load_default().unwrap().process.weld_time;
    let t_paused = operator_t(&events(tmp.path()), "pause")
        .expect("the pause is logged before it is acknowledged");
    let held = |s: &serde_json::Value| {
        s["robots"].as_array().unwrap().iter().all(|r| r["state"] == "held")
            && s["t_s"].as_f64().unwrap() >= t_paused + weld_time + 0.1
    };
    let first = loop {
        if let Some(s) = snapshot(&prefix).filter(held) {
            break s;
        }
        assert!(Instant::now() < deadline, "the robots were not held after the pause");
    };
    for _ in 0..3 {
        let s = snapshot(&prefix).expect("the paused cell answers");
        assert!(held(&s), "{s}");
        for (a, b) in
            first["robots"].as_array().unwrap().iter().zip(s["robots"].as_array().unwrap())
        {
            assert_eq!(a["welds"], b["welds"], "a weld completed while paused");
        }
    }
    let out = operator("resume", &["--prefix", &prefix]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = run.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let ev = events(tmp.path());
    let t_of = |c: &str| operator_t(&ev, c).unwrap_or_else(|| panic!("no operator {c} event"));
    let (t_pause, t_resume) = (t_of("pause"), t_of("resume"));
    assert!(t_resume > t_pause);
    // Nothing welded between the pause (plus the weld under way, one lease and the stopping
    // time) and the resume.
    let during: Vec<_> = ev
        .iter()
        .filter(|e| matches!(e.event, LogEvent::WeldDone { .. }))
        .filter(|e| (t_pause + weld_time + 0.1..t_resume).contains(&e.event.t()))
        .collect();
    assert!(during.is_empty(), "welds while paused: {during:?}");
    let summary = summary(tmp.path());
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert_eq!(welds, 31, "{summary}");
    assert_eq!(summary["violations"], 0);
    assert_eq!(summary["stopped_by_operator"], false);
}

#[test]
fn stop_over_zenoh_stops_every_robot_and_ends_the_cell_cleanly() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("wcops{}_", std::process::id());
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let run = start_run(
        tmp.path(),
        &["--prefix", &prefix, "--listen", &ep, "--allow-unauthenticated-control"],
    );
    wait_welds(tmp.path(), 4);
    let out = operator("stop", &["--connect", &ep, "--timeout", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("stopped by the operator"), "{stderr}");
    // Both agents reported and exited (their last lines), nothing left in shared memory.
    assert!(stderr.contains("[agent r1]") && stderr.contains("[agent r2]"), "{stderr}");
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let summary = summary(tmp.path());
    assert_eq!(summary["stopped_by_operator"], true, "{summary}");
    assert_eq!(summary["violations"], 0);
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert!(welds < 31, "the cell was stopped before its end: {summary}");
    let ev = events(tmp.path());
    let stop = ev
        .iter()
        .position(|e| matches!(&e.event, LogEvent::Operator { command, .. } if command == "stop"));
    let end = ev.iter().position(|e| matches!(e.event, LogEvent::End { .. }));
    assert!(stop.is_some() && end.is_some() && stop < end, "{ev:?}");
    // No weld after the stop.
    assert!(!ev[stop.unwrap()..].iter().any(|e| matches!(e.event, LogEvent::WeldDone { .. })));
    // A weld the End cut mid-dwell is counted alike by the agents (their last lines), the
    // event log and the summary.
    let by_agents: u64 = stderr
        .lines()
        .filter(|l| l.contains("weld(s) interrupted mid-dwell"))
        .filter_map(|l| {
            l.split(" weld(s) interrupted").next()?.split(' ').next_back()?.parse::<u64>().ok()
        })
        .sum();
    let logged =
        ev.iter().filter(|e| matches!(e.event, LogEvent::WeldInterrupted { .. })).count() as u64;
    assert_eq!(summary["welds_interrupted"].as_u64(), Some(by_agents), "{summary}\n{stderr}");
    assert_eq!(logged, by_agents, "{ev:?}");
}

/// A cell without TLS refuses a stop sent over Zenoh (the operator tool times out waiting for
/// it to be applied), logs it with its sender's session and counts it in the summary, and
/// obeys the same stop over iceoryx2 from its own host. A `--listen` on an address other
/// hosts reach is refused without TLS: exit 2, naming the flag, nothing started.
#[test]
fn zenoh_commands_without_tls_are_refused_and_counted() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(BIN)
        .args(["run", "--listen", "tcp/0.0.0.0:7447", "--dir"])
        .arg(tmp.path().join("open"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("--tls") && e.contains("--allow-unauthenticated-control"), "{e}");
    assert!(!tmp.path().join("open").exists(), "nothing was started or written");

    let prefix = format!("wcopr{}_", std::process::id());
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let run = start_run(tmp.path(), &["--prefix", &prefix, "--listen", &ep]);
    wait_welds(tmp.path(), 2);
    let out = operator("stop", &["--connect", &ep, "--timeout", "3"]);
    assert!(!out.status.success(), "a stop over Zenoh without TLS was applied");
    let out = operator("stop", &["--prefix", &prefix, "--timeout", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(stderr.contains("refused operator command stop"), "{stderr}");
    let summary = summary(tmp.path());
    assert!(summary["operator_refused"].as_u64().unwrap() >= 1, "{summary}");
    assert_eq!(summary["stopped_by_operator"], true, "{summary}");
}

/// `weldcell retire r1` mid-run: r1 is frozen where it stands (a `robot_out` record, why
/// "retired"), one replan gives its remaining welds to r2, which does every weld of its new
/// plan; the run ends normally with no violation. A live monitor shows r1 out and the replan,
/// and the recording has both events with the log's robot, reason and version. `retire r9`
/// names the robot and the cell, exit 2.
#[test]
fn retire_takes_one_robot_out_and_the_other_takes_over_its_welds() {
    let _s = serial();
    let out = operator("retire", &["r9", "--timeout", "1"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{e}");
    let cell = weldcell_model::Cell::load_default().unwrap();
    assert!(e.contains("'r9'") && e.contains(&cell.name), "{e}");

    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("wcopt{}_", std::process::id());
    let mcap = tmp.path().join("run.mcap");
    let run = start_run(tmp.path(), &["--prefix", &prefix, "--record", mcap.to_str().unwrap()]);
    wait_welds(tmp.path(), 4);
    let out = operator("retire", &["r1", "--prefix", &prefix, "--timeout", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("retire r1: applied"));
    // The live view: a monitor waiting for the replan sees r1 out and the new plan in force.
    let live = Command::new(BIN)
        .args(["monitor", "--once", "--json", "--until", "replanned", "--timeout", "20"])
        .args(["--prefix", &prefix])
        .output()
        .unwrap();
    assert!(live.status.success(), "{}", String::from_utf8_lossy(&live.stderr));
    let snap: serde_json::Value = serde_json::from_slice(&live.stdout).unwrap();
    assert_eq!(snap["robots"][0]["out"], "retired", "{snap}");
    assert_eq!(snap["robots"][1]["out"], serde_json::Value::Null, "{snap}");
    let lines: Vec<&str> =
        snap["last_events"].as_array().unwrap().iter().filter_map(|l| l.as_str()).collect();
    assert!(lines.iter().any(|l| l.contains("r1 out (retired), plan v2")), "{lines:?}");
    assert!(lines.iter().any(|l| l.contains("plan v2 in force")), "{lines:?}");
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let ev = events(tmp.path());
    assert!(
        ev.iter().any(|e| matches!(&e.event,
            LogEvent::Operator { command, robot: Some(r), .. } if command == "retire" && r == "r1")),
        "{ev:?}"
    );
    let outs: Vec<_> = ev
        .iter()
        .filter_map(|e| match &e.event {
            LogEvent::RobotOut { robot, why, version, .. } => Some((robot, why, *version)),
            _ => None,
        })
        .collect();
    assert_eq!(outs.len(), 1, "{outs:?}");
    assert_eq!((outs[0].0.as_str(), outs[0].1.as_str(), outs[0].2), ("r1", "retired", 2));
    assert!(!ev.iter().any(|e| matches!(e.event, LogEvent::AgentLost { .. })), "not lost");
    let summary = summary(tmp.path());
    assert_eq!(summary["violations"], 0, "{summary}");
    assert_eq!(summary["stopped_by_operator"], false);
    let replans = summary["replans"].as_array().unwrap();
    assert_eq!(replans.len(), 1, "{summary}");
    let reason = replans[0]["reason"].as_str().unwrap();
    assert!(reason.starts_with("r1 retired at "), "{reason}");
    // r2 did every weld of the plan it was handed, after the replan.
    let replanned = ev.iter().position(|e| matches!(e.event, LogEvent::Replanned { .. }));
    let r2_after = ev[replanned.expect("a replanned record")..]
        .iter()
        .filter(|e| matches!(&e.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
        .count() as u64;
    let r2_planned = replans[0]["welds"]["r2"].as_u64().unwrap();
    assert!(r2_planned > 0 && r2_after >= r2_planned, "{r2_after} of {r2_planned}: {summary}");
    assert_eq!(replans[0]["welds"]["r1"].as_u64(), Some(0), "{summary}");
    assert!(matches!(ev.last().unwrap().event, LogEvent::End { failed: false, .. }));
    // The recording: every logged event is on the event channel, the robot out and the
    // replan too, with the robot, why and the version, in the log's order.
    let recorded = recorded_events(&mcap);
    assert_eq!(recorded.len(), ev.len(), "every logged event recorded: {recorded:?}");
    let of = |kind: &str| {
        let found: Vec<&serde_json::Value> =
            recorded.iter().filter(|e| e["event"] == kind).collect();
        assert_eq!(found.len(), 1, "one {kind}: {recorded:?}");
        found[0].clone()
    };
    let out_ev = of("robot_out");
    assert_eq!(
        (&out_ev["robot"], &out_ev["why"], &out_ev["version"]),
        (&"r1".into(), &"retired".into(), &2.into()),
        "{out_ev}"
    );
    let re = of("replanned");
    assert_eq!(re["version"], 2, "{re}");
    assert_eq!(re["robot"], serde_json::Value::Null, "{re}");
    // The live sample's times are the summary's, to the bit.
    assert!(re["took_s"].as_f64().unwrap() > 0.0, "{re}");
    assert_eq!(re["took_s"], replans[0]["took_s"], "{re} against {summary}");
    assert_eq!(re["planner_s"], replans[0]["planner_s"], "{re} against {summary}");
    let moved = replans[0]["welds_moved"].as_u64().unwrap();
    assert_eq!(re["moved"].as_u64(), Some(moved.min(254)), "{re} against {summary}");
    let seq = |kind: &str| ev.iter().find(|e| e.event.name() == kind).unwrap().seq;
    assert_eq!(out_ev["seq"].as_u64(), Some(seq("robot_out")));
    assert_eq!(re["seq"].as_u64(), Some(seq("replanned")));
    assert!(!recorded.iter().any(|e| e["event"] == "replan_failed"), "{recorded:?}");
}

/// The `/weldcell/events` messages of an MCAP recording, in sequence order.
fn recorded_events(path: &Path) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out: Vec<serde_json::Value> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/weldcell/events")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    out.sort_by_key(|e| e["seq"].as_u64());
    out
}

/// Under `--on-loss hold` a retired robot is stopped and frozen all the same (a `robot_out`
/// record, why "retired", the plan in force kept) and the other robot goes on with its own
/// plan where it keeps clear (it welds on after the retire, no violation); no replan is made.
/// Where the other's own path passes within the margin of the frozen robot it holds there
/// for good, and the run ends by the stall timer: the run's exit is not asserted.
#[test]
fn retire_without_replans_freezes_the_robot_and_the_other_goes_on() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("wcoph{}_", std::process::id());
    let run = start_run(tmp.path(), &["--prefix", &prefix, "--on-loss", "hold"]);
    wait_welds(tmp.path(), 4);
    let out = operator("retire", &["r1", "--prefix", &prefix, "--timeout", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = run.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let ev = events(tmp.path());
    let outs: Vec<_> = ev
        .iter()
        .filter_map(|e| match &e.event {
            LogEvent::RobotOut { robot, why, version, .. } => Some((robot, why, *version)),
            _ => None,
        })
        .collect();
    assert_eq!(outs.len(), 1, "{outs:?}");
    assert_eq!((outs[0].0.as_str(), outs[0].1.as_str(), outs[0].2), ("r1", "retired", 1));
    let t_out = ev.iter().find(|e| e.event.name() == "robot_out").unwrap().event.t();
    // A weld under way burns to its end; none starts after.
    let weld_time = weldcell_model::Cell::load_default().unwrap().process.weld_time;
    assert!(
        !ev.iter().any(|e| matches!(&e.event, LogEvent::WeldDone { robot, .. } if robot == "r1")
            && e.event.t() > t_out + weld_time + 0.1),
        "r1 welded after it was retired"
    );
    assert!(!ev.iter().any(|e| e.event.name() == "replanned"), "no replan under hold");
    let r2_after = ev
        .iter()
        .filter(|e| matches!(&e.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
        .filter(|e| e.event.t() > t_out + weld_time + 0.1)
        .count();
    assert!(r2_after > 0, "r2 went on with its plan after the retire: {stderr}");
    assert!(!ev.iter().any(|e| matches!(e.event, LogEvent::Violation { .. })), "{stderr}");
    let summary = summary(tmp.path());
    assert_eq!(summary["violations"], 0, "{summary}");
    // r1's welds after its last are listed as not done, for the retire; any other (the run
    // stalled before r2 was done) for the run's end.
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("plan.json")).unwrap()).unwrap();
    let r1 = plan["robots"].as_array().unwrap().iter().find(|rp| rp["robot"] == "r1").unwrap();
    let r1_tasks = r1["tasks"].as_array().unwrap().len() as u64;
    let not_done = summary["welds_not_done"].as_array().unwrap();
    let retired = not_done.iter().filter(|w| w["reason"] == "r1 retired").count() as u64;
    assert!(retired > 0, "{summary}");
    assert_eq!(summary["welds"][0].as_u64().unwrap() + retired, r1_tasks, "{summary}");
    assert!(
        not_done
            .iter()
            .all(|w| w["reason"] == "r1 retired" || w["reason"] == "the run ended first"),
        "{summary}"
    );
}
