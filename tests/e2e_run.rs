//! End to end, real processes over real iceoryx2: `weldcell run` plans the default cell in its
//! own planner process, starts the coordinator and one agent per robot, and the cell finishes:
//! every weld done exactly once, the wait rule acted, no violation, nothing left in /dev/shm.
//!
//! Timing is judged on the processes' own records (the summary and the event log), never on
//! this test's wall clock.

use std::path::Path;
use std::process::Command;

use weldcell_proto::event_log::{LogEvent, LogRecord, parse_log};

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");
/// The fault-injection build of the same CLI (the only one that accepts `--inject`).
const ROGUE: &str = env!("CARGO_BIN_EXE_weldcell-rogue");

/// The cells of this file run one at a time (2 cores: concurrent cells push the timing far
/// from the plan's).
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static L: std::sync::Mutex<()> = std::sync::Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// A finished cell's event log `text`: every line, the last one too, a whole [`LogRecord`].
fn finished_log(text: &str) -> Vec<LogRecord> {
    assert!(text.ends_with('\n'), "the event log's last line is not whole:\n{text}");
    parse_log(text).unwrap_or_else(|e| panic!("events.jsonl: {e}\n{text}"))
}

fn field<'a>(json: &'a serde_json::Value, k: &str) -> &'a serde_json::Value {
    json.get(k).unwrap_or_else(|| panic!("summary lacks {k}: {json}"))
}

#[test]
fn the_default_cell_runs_to_completion_over_iceoryx2() {
    let _serial = serial();
    run_default_cell(&[]);
}

/// The same with robot r2's agent remote: over Zenoh on loopback, under its own iceoryx2
/// prefix, so it cannot fall back to shared memory.
#[test]
fn the_default_cell_runs_with_one_agent_over_zenoh() {
    let _serial = serial();
    run_default_cell(&["--remote", "r2"]);
}

/// The same with the coordinator spinning on its wake-up event (`--busy-poll`) instead of
/// blocking: the other loop path, the same outcome.
#[test]
fn the_default_cell_runs_with_the_coordinator_busy_polling() {
    let _serial = serial();
    run_default_cell(&["--busy-poll"]);
}

fn run_default_cell(extra: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wce2e{}_{}_", std::process::id(), extra.len());
    let out = Command::new(BIN)
        .args(["run", "--time-scale", "4", "--prefix", &prefix])
        .args(extra)
        .arg("--dir")
        .arg(dir.path())
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let log_tail = std::fs::read_to_string(dir.path().join("events.jsonl"))
        .map(|l| l.lines().rev().take(12).collect::<Vec<_>>().join("\n"))
        .unwrap_or_default();
    assert!(out.status.success(), "{stderr}\nlast events:\n{log_tail}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    // Every weld exactly once: the agents' counts equal the plan's tasks, 31 in all.
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("plan.json")).unwrap()).unwrap();
    let tasks: Vec<u64> = plan["robots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["tasks"].as_array().unwrap().len() as u64)
        .collect();
    let welds: Vec<u64> =
        field(&summary, "welds").as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    assert_eq!(welds, tasks);
    assert_eq!(welds.iter().sum::<u64>(), 31);
    let mut ids: Vec<String> = plan["robots"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| {
            r["tasks"].as_array().unwrap().iter().map(|t| t["joint"].as_str().unwrap().to_string())
        })
        .collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 31, "no joint planned twice");
    // The wait rule acted; nothing came under d_safe.
    assert!(field(&summary, "waits").as_u64().unwrap() >= 1, "{summary}");
    assert_eq!(field(&summary, "violations").as_u64().unwrap(), 0, "{summary}");
    assert!(field(&summary, "min_robot_clearance_m").as_f64().unwrap() >= 0.15);
    assert_eq!(field(&summary, "corrupt").as_u64().unwrap(), 0);
    // The loop the coordinator ran is the one asked for.
    assert_eq!(field(&summary, "busy_poll"), extra.contains(&"--busy-poll"), "{summary}");
    // The event log agrees: wait starts logged, no violation logged, every line an event.
    let log = std::fs::read_to_string(dir.path().join("events.jsonl")).unwrap();
    let events = finished_log(&log);
    let starts =
        events.iter().filter(|e| matches!(e.event, LogEvent::WaitStart { .. })).count() as u64;
    assert_eq!(starts, field(&summary, "waits").as_u64().unwrap());
    assert!(!events.iter().any(|e| matches!(e.event, LogEvent::Violation { .. })));
    assert!(events.iter().filter(|e| matches!(e.event, LogEvent::AgentJoined { .. })).count() >= 2);
    // The wait rule: where neither robot's own move closed the gap, the one with less work
    // left waits (each wait says why, with both robots' remaining work).
    for w in &events {
        let LogEvent::WaitStart {
            robot, for_robot, reason, remaining_s, other_remaining_s, ..
        } = &w.event
        else {
            continue;
        };
        assert!(
            ["closing", "less_remaining", "swap", "planned"].contains(&reason.as_str()),
            "{w:?}"
        );
        if reason == "planned" {
            // A planned wait is one of the plan's gates: this robot's, for that robot.
            let entry =
                plan["robots"].as_array().unwrap().iter().find(|r| r["robot"] == robot.as_str());
            let gates = entry.and_then(|r| r["gates"].as_array()).cloned().unwrap_or_default();
            assert!(
                gates.iter().any(|g| g["other"] == for_robot.as_str()),
                "no such gate in the plan: {w:?}"
            );
        }
        if reason == "less_remaining" {
            let (mine, other) = (*remaining_s, *other_remaining_s);
            assert!(mine <= other + 1e-9, "the robot with more work left waited: {w:?}");
        }
    }
    // The measured cell time is the plan's prediction plus start-up and scheduling slack, in
    // cell time as recorded by the coordinator.
    let measured = field(&summary, "cell_time_s").as_f64().unwrap();
    let predicted = field(&summary, "predicted_cell_time_s").as_f64().unwrap();
    assert!(measured >= predicted * 0.9, "measured {measured} vs predicted {predicted}");
    // No stale shared memory of this run.
    assert!(shm_files(&prefix).is_empty(), "left in /dev/shm: {:?}", shm_files(&prefix));
    let _ = Path::new(BIN);
    if extra.contains(&"--remote") {
        // The remote agent really went over Zenoh: the launcher says so.
        assert!(stderr.contains("over Zenoh"), "{stderr}");
    }
}

#[test]
fn a_plan_for_another_cell_is_refused_and_no_robot_moves() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    std::fs::write(&plan, br#"{"format": 3, "cell_name": "default", "cell_hash": "0000", "robots": [], "predicted_cell_time": 1.0, "time_model": "limits"}"#).unwrap();
    for role in [&["agent", "--robot", "r1"][..], &["coordinator", "--log", "/dev/null"][..]] {
        let out = Command::new(BIN)
            .args(role)
            .arg("--plan")
            .arg(&plan)
            .args(["--prefix", "wcbadplan_"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{role:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("plan.json") && e.contains("made for cell"), "{e}");
    }
    std::fs::write(&plan, br#"{"format": 9}"#).unwrap();
    let out =
        Command::new(BIN).args(["agent", "--robot", "r1", "--plan"]).arg(&plan).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(shm_files("wcbadplan_").is_empty());
}

/// Ctrl-C: SIGINT to the whole process group (as a terminal does) stops every robot and every
/// process; the coordinator records the interruption, the launcher exits 130 and cleans the
/// cell's shared memory.
#[test]
fn ctrl_c_stops_every_robot_and_process_cleanly() {
    let _serial = serial();
    ctrl_c_case(&[]);
}

/// The same with the coordinator spinning (`--busy-poll`): its loop reads the signal once per
/// pass, as the blocking loop does, and ends the cell as that one does.
#[test]
fn ctrl_c_stops_a_busy_polling_coordinator_cleanly() {
    let _serial = serial();
    ctrl_c_case(&["--busy-poll"]);
}

fn ctrl_c_case(extra: &[&str]) {
    use std::os::unix::process::CommandExt;
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcint{}_{}_", std::process::id(), extra.len());
    let mut child = Command::new(BIN)
        .args(["run", "--time-scale", "1", "--prefix", &prefix])
        .args(extra)
        .arg("--dir")
        .arg(dir.path())
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(dir.path().join("run.err")).unwrap())
        .process_group(0)
        .spawn()
        .unwrap();
    let pgid = child.id();
    // Wait (with a deadline) until both agents have joined: the cell is running.
    let log = dir.path().join("events.jsonl");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let joined = parse_log(&text)
            .unwrap_or_else(|e| panic!("{}: {e}\n{text}", log.display()))
            .iter()
            .filter(|e| matches!(e.event, LogEvent::AgentJoined { .. }))
            .count();
        if joined >= 2 {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the cell did not start");
        assert!(child.try_wait().unwrap().is_none(), "weldcell run ended early");
        std::thread::yield_now();
    }
    let st = Command::new("kill").args(["-s", "INT", "--", &format!("-{pgid}")]).status().unwrap();
    assert!(st.success());
    let status = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.path().join("run.err")).unwrap_or_default();
    assert_eq!(status.code(), Some(130), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("summary.json"))
            .unwrap_or_else(|e| panic!("no summary ({e}): {err}")),
    )
    .unwrap();
    assert_eq!(summary["interrupted"], true);
    assert_eq!(summary["busy_poll"], extra.contains(&"--busy-poll"), "{summary}");
    // No process of the group is left, nor any shared memory of the cell.
    let left = Command::new("pgrep").args(["-g", &pgid.to_string()]).output().unwrap();
    assert!(left.stdout.is_empty(), "processes left: {}", String::from_utf8_lossy(&left.stdout));
    assert!(shm_files(&prefix).is_empty(), "left in /dev/shm: {:?}", shm_files(&prefix));
}

/// An agent that crashes under `weldcell run --on-loss hold` (`--inject r2=crash`: it aborts
/// mid-move after its third weld): the coordinator judges the silence and logs `agent_lost`
/// before the launcher ends the cell (with the default `--on-loss replan` the cell goes on:
/// fault scenario S10); the end is logged, every process ends, `run` fails naming the
/// crashed agent, and no shared memory is left.
#[test]
fn a_crashed_agent_is_logged_lost_and_the_cell_ends_safely() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wccrash{}_", std::process::id());
    let out = Command::new(ROGUE)
        .args(["run", "--time-scale", "4", "--prefix", &prefix, "--inject", "r2=crash"])
        .args(["--on-loss", "hold", "--dir"])
        .arg(dir.path())
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("agent r2 failed"), "{err}");
    assert!(!err.contains("agent r1 failed") && !err.contains("coordinator failed"), "{err}");
    let log = std::fs::read_to_string(dir.path().join("events.jsonl")).unwrap();
    let events = finished_log(&log);
    let lost = events
        .iter()
        .position(|e| matches!(&e.event, LogEvent::AgentLost { robot, .. } if robot == "r2"));
    let end = events.iter().position(|e| matches!(e.event, LogEvent::End { .. }));
    assert!(lost.is_some() && end.is_some() && lost < end, "lost, then the end:\n{log}");
    assert!(!events.iter().any(|e| matches!(e.event, LogEvent::Violation { .. })), "{log}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["interrupted"], true);
    assert_eq!(summary["violations"], 0);
    assert!(shm_files(&prefix).is_empty(), "left in /dev/shm: {:?}", shm_files(&prefix));
}

/// Under `weldcell run` (its default `--on-loss replan`), an agent that dies past half its
/// work (`--inject r1=crash-at=0.5`) does not end the cell: r1 is frozen, the rest is
/// replanned, r2 finishes, and `run` exits 0 with the replan and the welds not done in its
/// summary and a warning naming the failed agent; no shared memory is left. The recording
/// (`--record`) has the robot out (r1, lost, version 2) and the replan (version 2) as events.
#[test]
fn under_run_a_dead_agent_is_replanned_around_and_the_cell_finishes() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcreplan{}_", std::process::id());
    let mcap = dir.path().join("run.mcap");
    let out = Command::new(ROGUE)
        .args(["run", "--time-scale", "3", "--prefix", &prefix, "--inject", "r1=crash-at=0.5"])
        .arg("--record")
        .arg(&mcap)
        .arg("--dir")
        .arg(dir.path())
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("agent r1 failed") && err.contains("replanned"), "{err}");
    assert!(err.contains("replan to plan version 2: r1 lost"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["violations"], 0, "{summary}");
    assert_eq!(summary["replans"].as_array().map(Vec::len), Some(1), "{summary}");
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    let not_done = summary["welds_not_done"].as_array().unwrap().len() as u64;
    assert_eq!(welds + not_done, 31, "every joint welded or reported not done: {summary}");
    assert!(dir.path().join("plan-v2.json").exists());
    assert!(shm_files(&prefix).is_empty(), "left in /dev/shm: {:?}", shm_files(&prefix));
    let bytes = std::fs::read(&mcap).unwrap();
    let recorded: Vec<serde_json::Value> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/weldcell/events")
        .map(|m| serde_json::from_slice(&m.data).unwrap())
        .collect();
    let of = |kind: &str| -> Vec<&serde_json::Value> {
        recorded.iter().filter(|e| e["event"] == kind).collect()
    };
    let outs = of("robot_out");
    assert_eq!(outs.len(), 1, "{recorded:?}");
    assert_eq!(
        (&outs[0]["robot"], &outs[0]["why"]),
        (&"r1".into(), &"lost".into()),
        "{recorded:?}"
    );
    assert_eq!(outs[0]["version"], 2, "{recorded:?}");
    let replanned = of("replanned");
    assert_eq!(replanned.len(), 1, "{recorded:?}");
    assert_eq!(replanned[0]["version"], 2, "{recorded:?}");
    assert!(replanned[0]["seq"].as_u64() > outs[0]["seq"].as_u64(), "{recorded:?}");
    assert!(of("replan_failed").is_empty(), "{recorded:?}");
}

/// The production binary cannot be told to misbehave: `weldcell` refuses every fault-injection
/// option (exit 2, the option named, nothing started: no run directory, no plan), which only
/// the test binary `weldcell-rogue` accepts.
#[test]
fn the_production_binary_refuses_fault_injection() {
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    for (args, option) in [
        (
            vec!["run", "--inject", "r1=ignore-leases", "--dir", run_dir.to_str().unwrap()],
            "--inject",
        ),
        (vec!["agent", "--robot", "r1", "--fault", "ignore-leases"], "--fault"),
        (vec!["plan", "--fault", "crash", "--out", run_dir.to_str().unwrap()], "--fault"),
    ] {
        let out = Command::new(BIN).args(&args).current_dir(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(option) && err.contains("weldcell-rogue"), "{args:?}: {err}");
        assert!(!run_dir.exists(), "{args:?} started something");
    }
    // The rogue build parses the same option (here: a bad value, refused by name).
    let out = Command::new(ROGUE).args(["run", "--inject", "r7=crash"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--inject r7=crash"), "{err}");
}

/// One `weldcell run`, its exit status, stderr and summary.
fn run_with(args: &[&str], run_dir: &Path) -> (bool, String, Option<serde_json::Value>) {
    let prefix = format!("wce2eplan{}_{}_", std::process::id(), args.len());
    let out = Command::new(BIN)
        .args(["run", "--time-scale", "4", "--prefix", &prefix])
        .args(args)
        .arg("--dir")
        .arg(run_dir)
        .output()
        .unwrap();
    let summary = std::fs::read(run_dir.join("summary.json"))
        .ok()
        .map(|b| serde_json::from_slice(&b).unwrap());
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into(), summary)
}

#[test]
fn run_plans_with_the_given_seed_and_cache_or_runs_a_given_plan_as_it_is() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let mine = dir.path().join("mine.json");
    let out = Command::new(BIN)
        .args(["plan", "--seed", "2", "--out"])
        .arg(&mine)
        .arg("--cache")
        .arg(&cache)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mine_bytes = std::fs::read(&mine).unwrap();
    // --seed and --cache reach the planner: the same plan, from that cache.
    let d1 = dir.path().join("seeded");
    let cache_arg = cache.to_str().unwrap();
    let (ok, stderr, summary) = run_with(&["--seed", "2", "--cache", cache_arg], &d1);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("from the plan cache"), "{stderr}");
    assert_eq!(std::fs::read(d1.join("plan.json")).unwrap(), mine_bytes, "the seed-2 plan");
    let summary = summary.expect("a summary");
    assert_eq!(field(&summary, "violations").as_u64(), Some(0), "{summary}");
    // --plan: checked, copied whole, not replanned, and run to its end.
    let d2 = dir.path().join("given");
    let (ok, stderr, summary) = run_with(&["--plan", mine.to_str().unwrap()], &d2);
    assert!(ok, "{stderr}");
    assert!(stderr.contains("(not replanned)") && !stderr.contains("[run] planner:"), "{stderr}");
    assert_eq!(std::fs::read(d2.join("plan.json")).unwrap(), mine_bytes);
    let summary = summary.expect("a summary");
    let welds: u64 =
        field(&summary, "welds").as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(welds, 31, "{summary}");
    assert_eq!(field(&summary, "violations").as_u64(), Some(0), "{summary}");
}

#[test]
fn run_refuses_a_bad_plan_file_before_anything_starts() {
    let _g = serial();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    // Missing, not a plan, and a plan with --seed (which only the planner takes).
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, b"{\"format\": 1}").unwrap();
    for (args, needle) in [
        (vec!["--plan", "/nonexistent/plan.json"], "cannot read"),
        (vec!["--plan", junk.to_str().unwrap()], "junk.json"),
        (vec!["--plan", junk.to_str().unwrap(), "--seed", "3"], "cannot be used with"),
    ] {
        let out =
            Command::new(BIN).arg("run").args(&args).arg("--dir").arg(&run_dir).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!run_dir.join("events.jsonl").exists(), "{args:?}: nothing started");
    }
}

/// A coordinator SIGKILLed under `weldcell run` writes no summary and no `end` event; the
/// launcher, still alive, writes `summary.json` from the event log, marked as written after a
/// coordinator failure, with at least every weld the log shows at the kill, and exits 1.
#[test]
fn a_killed_coordinator_leaves_a_summary_written_from_its_log() {
    use std::os::unix::process::CommandExt;
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wckill{}_", std::process::id());
    let mut child = Command::new(BIN)
        .args(["run", "--time-scale", "2", "--prefix", &prefix])
        .arg("--dir")
        .arg(dir.path())
        .env("WELDCELL_CACHE", dir.path().join("cache"))
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(dir.path().join("run.err")).unwrap())
        .process_group(0)
        .spawn()
        .unwrap();
    let pgid = child.id();
    let log = dir.path().join("events.jsonl");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let welds_at_kill = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let welds = parse_log(&text)
            .unwrap_or_default()
            .iter()
            .filter(|e| matches!(e.event, LogEvent::WeldDone { .. }))
            .count();
        if welds >= 3 {
            break welds;
        }
        assert!(std::time::Instant::now() < deadline, "the cell did not weld");
        assert!(child.try_wait().unwrap().is_none(), "weldcell run ended early");
        std::thread::yield_now();
    };
    // The coordinator of this group: `weldcell coordinator …`.
    let ps = Command::new("pgrep").args(["-g", &pgid.to_string(), "-a"]).output().unwrap();
    let list = String::from_utf8_lossy(&ps.stdout);
    let pid = list
        .lines()
        .find(|l| l.contains(" coordinator "))
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or_else(|| panic!("no coordinator in {list}"))
        .to_string();
    assert!(Command::new("kill").args(["-9", &pid]).status().unwrap().success());
    let status = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.path().join("run.err")).unwrap_or_default();
    assert_eq!(status.code(), Some(1), "{err}");
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("summary.json"))
            .unwrap_or_else(|e| panic!("no summary ({e}): {err}")),
    )
    .unwrap();
    assert!(summary["written_by"].as_str().unwrap().contains("coordinator failure"), "{summary}");
    assert_eq!(summary["ended"], false, "{summary}");
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert!(welds as usize >= welds_at_kill, "{summary}");
    assert_eq!(summary["violations"], 0, "{summary}");
    let left = Command::new("pgrep").args(["-g", &pgid.to_string()]).output().unwrap();
    assert!(left.stdout.is_empty(), "processes left: {}", String::from_utf8_lossy(&left.stdout));
}
