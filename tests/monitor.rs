//! Monitoring end to end, real processes over real iceoryx2 and Zenoh: `weldcell monitor
//! --once` attached to a running cell (locally and over Zenoh) shows both robots and the right
//! counts; the MCAP that `weldcell run --record` writes reads back with the expected channels,
//! schemas and message counts; and in a run with a forced violation (an agent that ignores
//! its leases) the monitor, the event log, the MCAP and an independent recount from the
//! recorded poses (parry3d-f64 capsule distances) all show the same number of violations,
//! the monitor within 100 ms of the coordinator logging it.
//!
//! Counts are checked against the coordinator's own records; times against recorded
//! timestamps, never this test's clock.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use weldcell_proto::event_log::{LogEvent, LogRecord};

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");
/// The fault-injection build of the same CLI (the only one that accepts `--inject`).
const ROGUE: &str = env!("CARGO_BIN_EXE_weldcell-rogue");

/// The cells of this file run one at a time (2 cores: concurrent cells push the timing far
/// from the plan's).
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static L: std::sync::Mutex<()> = std::sync::Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

fn cache() -> PathBuf {
    // Shared by the tests of this file: the cost model is written atomically.
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("monitor-cost-cache")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn start(dir: &Path, prefix: &str, extra: &[&str]) -> Child {
    Command::new(if extra.contains(&"--inject") { ROGUE } else { BIN })
        .args(["run", "--time-scale", "3", "--prefix", prefix, "--dir"])
        .arg(dir)
        .args(extra)
        .env("WELDCELL_CACHE", cache())
        .stdout(std::fs::File::create(dir.join("run.out")).unwrap())
        .stderr(std::fs::File::create(dir.join("run.err")).unwrap())
        .spawn()
        .unwrap()
}

fn finish(mut child: Child, dir: &Path) -> String {
    let st = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.join("run.err")).unwrap_or_default();
    assert!(st.success(), "weldcell run failed: {err}");
    err
}

/// One `monitor --once --json` snapshot, or `None` when the cell is not (yet) up.
fn snapshot(args: &[&str]) -> Option<serde_json::Value> {
    let out = Command::new(BIN)
        .args(["monitor", "--once", "--json", "--timeout", "2"])
        .args(args)
        .stderr(Stdio::null())
        .output()
        .unwrap();
    if !out.status.success() {
        return None;
    }
    serde_json::from_slice(&out.stdout).ok()
}

/// The event log of a running cell so far, every line a [`LogRecord`] (a line being written,
/// not yet ended by its newline, is left for the next read). A line that is not one fails the
/// test.
fn events(dir: &Path) -> Vec<LogRecord> {
    let path = dir.join("events.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_default();
    weldcell_proto::event_log::parse_log(&text)
        .unwrap_or_else(|e| panic!("{}: {e}\n{text}", path.display()))
}

/// The event log of a cell that has ended: every line, the last one too, a whole
/// [`LogRecord`].
fn finished_events(dir: &Path) -> Vec<LogRecord> {
    let path = dir.join("events.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.ends_with('\n'), "{}: the last line is not whole:\n{text}", path.display());
    events(dir)
}

/// The snapshot's counts equal the event log's (`log`) up to the snapshot's last event:
/// exact, not approximately.
fn check_counts(snap: &serde_json::Value, log: &[LogRecord]) {
    let upto = snap["events"].as_u64().unwrap();
    let before: Vec<_> = log.iter().filter(|e| e.seq <= upto).collect();
    assert_eq!(before.len() as u64, upto, "the log holds every event the monitor counts");
    let n = |k: &str| before.iter().filter(|e| e.event.name() == k).count() as u64;
    assert_eq!(snap["waits"].as_u64().unwrap(), n("wait_start"), "{snap}");
    assert_eq!(snap["violations"].as_u64().unwrap(), n("violation"), "{snap}");
    let robots = snap["robots"].as_array().unwrap();
    let ids: Vec<&str> = robots.iter().map(|r| r["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["r1", "r2"]);
    let tasks: u64 = robots.iter().map(|r| r["tasks"].as_u64().unwrap()).sum();
    assert_eq!(tasks, 31);
    for r in robots {
        assert!(r["welds"].as_u64().unwrap() <= r["tasks"].as_u64().unwrap());
        let st = r["state"].as_str().unwrap();
        assert!(
            ["idle", "moving", "at joint", "waiting", "held", "stopped", "lost", "done"]
                .contains(&st),
            "{st}"
        );
    }
}

fn mcap_messages(path: &Path) -> Vec<(String, String, String, String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone()));
            let (sn, se) = schema.unwrap_or_default();
            (
                m.channel.topic.clone(),
                m.channel.message_encoding.clone(),
                sn,
                se,
                m.log_time,
                m.data.to_vec(),
            )
        })
        .collect()
}

fn agent_poses(stderr: &str, robot: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.starts_with(&format!("[agent {robot}]")))
        .unwrap_or_else(|| panic!("no report of agent {robot}: {stderr}"));
    let w: Vec<&str> = line.split_whitespace().collect();
    let k = w.iter().position(|x| x.starts_with("poses")).unwrap();
    w[k - 1].parse().unwrap()
}

#[test]
fn monitor_once_shows_both_robots_and_exact_counts_locally_and_over_zenoh_and_the_mcap_reads_back()
{
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcmon{}_", std::process::id());
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mcap = dir.path().join("run.mcap");
    let child = start(dir.path(), &prefix, &["--listen", &ep, "--record", mcap.to_str().unwrap()]);
    // Snapshots while it runs: over iceoryx2 and over Zenoh, once the robots have started.
    let deadline = Instant::now() + Duration::from_secs(180);
    let (mut local, mut remote) = (None, None);
    while local.is_none() || remote.is_none() {
        assert!(Instant::now() < deadline, "no snapshot of the running cell");
        if local.is_none() {
            local = snapshot(&["--prefix", &prefix])
                .filter(|s| s["waits"].as_u64().unwrap_or(0) >= 1 && s["ended"] == false);
        }
        if remote.is_none() {
            remote = snapshot(&["--connect", &ep]).filter(|s| s["ended"] == false);
        }
    }
    for s in [local.as_ref().unwrap(), remote.as_ref().unwrap()] {
        check_counts(s, &events(dir.path()));
        assert_eq!(s["violations"], 0);
    }
    // The iceoryx2 snapshot shows the latest events (the service keeps a history).
    assert!(!local.unwrap()["last_events"].as_array().unwrap().is_empty());
    let stderr = finish(child, dir.path());
    // The MCAP: every channel with its schema; every event and every pose recorded.
    let msgs = mcap_messages(&mcap);
    let count = |t: &str| msgs.iter().filter(|m| m.0 == t).count() as u64;
    let kinds: std::collections::BTreeSet<(String, String, String, String)> =
        msgs.iter().map(|m| (m.0.clone(), m.1.clone(), m.2.clone(), m.3.clone())).collect();
    for (topic, enc, schema, senc) in [
        ("/weldcell/status", "json", "weldcell.Status", "jsonschema"),
        ("/weldcell/events", "json", "weldcell.Event", "jsonschema"),
        ("/weldcell/robot/r1/pose", "json", "weldcell.Pose", "jsonschema"),
        ("/weldcell/robot/r2/pose", "json", "weldcell.Pose", "jsonschema"),
        ("/scene", "protobuf", "foxglove.SceneUpdate", "protobuf"),
        ("/tf", "protobuf", "foxglove.FrameTransforms", "protobuf"),
    ] {
        assert!(
            kinds.contains(&(topic.into(), enc.into(), schema.into(), senc.into())),
            "{topic}: {kinds:?}"
        );
        assert!(count(topic) > 0, "{topic} is empty");
    }
    let log = finished_events(dir.path());
    assert_eq!(count("/weldcell/events"), log.len() as u64, "every logged event recorded");
    for r in ["r1", "r2"] {
        assert_eq!(
            count(&format!("/weldcell/robot/{r}/pose")),
            agent_poses(&stderr, r),
            "poses of {r}"
        );
    }
    // The recorder's own count of what it wrote, topic by topic, is what the file holds.
    let rec_line = stderr.lines().find(|l| l.contains("[run] recorded")).expect("recorder report");
    let rec: serde_json::Value =
        serde_json::from_str(&rec_line[rec_line.find('{').unwrap()..]).unwrap();
    let written = rec["recorded"].as_object().unwrap();
    assert!(written.len() >= 6, "{rec}");
    for (topic, n) in written {
        assert_eq!(count(topic), n.as_u64().unwrap(), "{topic}: the file against the recorder");
    }
    // The 3-D scene: both robots' capsules, the workpiece mesh whole, both planned paths; and
    // every link frame of both robots on /tf.
    let cell = harness::cell();
    let mut entities = std::collections::BTreeMap::new();
    for m in msgs.iter().filter(|m| m.0 == "/scene") {
        use prost::Message;
        for e in foxglove::messages::SceneUpdate::decode(m.5.as_slice()).unwrap().entities {
            let size = e.cylinders.len()
                + e.triangles.iter().map(|t| t.indices.len()).sum::<usize>()
                + e.lines.iter().map(|l| l.points.len()).sum::<usize>();
            entities.insert(e.id.clone(), size);
        }
    }
    let tri = cell.workpiece.mesh.triangles.len();
    assert_eq!(entities.get("workpiece"), Some(&(3 * tri)), "{entities:?}");
    for r in &cell.robots {
        assert_eq!(entities.get(&format!("{}/capsules", r.id)), Some(&r.capsules.len()));
        assert!(entities.get(&format!("{}/planned_path", r.id)).is_some_and(|n| *n > 31));
    }
    let mut frames = std::collections::BTreeSet::new();
    for m in msgs.iter().filter(|m| m.0 == "/tf") {
        use prost::Message;
        for t in foxglove::messages::FrameTransforms::decode(m.5.as_slice()).unwrap().transforms {
            frames.insert(t.child_frame_id);
        }
    }
    for r in &cell.robots {
        let n = frames.iter().filter(|f| f.starts_with(&format!("{}/link_", r.id))).count();
        assert!(n >= 7, "{} has {n} link frames: {frames:?}", r.id);
    }
    // The last status says the run ended, with the summary's counts.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let last: serde_json::Value =
        serde_json::from_slice(&msgs.iter().rev().find(|m| m.0 == "/weldcell/status").unwrap().5)
            .unwrap();
    assert_eq!(last["ended"], true);
    assert_eq!(last["waits"], summary["waits"]);
    assert_eq!(last["violations"], summary["violations"]);
    // The report reads both files and writes its plots.
    for input in [mcap.clone(), dir.path().join("events.jsonl")] {
        let out = Command::new(BIN).arg("report").arg(&input).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let rep: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(rep["waits"], summary["waits"]);
        assert_eq!(rep["welds"]["r1"].as_u64().unwrap() + rep["welds"]["r2"].as_u64().unwrap(), 31);
        for k in ["clearance_plot", "gantt_chart"] {
            let svg = std::fs::read_to_string(rep[k].as_str().unwrap()).unwrap();
            assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{k}");
        }
    }
}

/// The fault suite's harness: the default cell.
#[path = "faults/harness.rs"]
mod harness;

/// The fault suite's oracle (its own URDF kinematics, parry3d-f64 distances): the recount
/// below shares nothing with the coordinator's geometry.
#[path = "faults/oracle.rs"]
mod oracle;

/// The forced-violation run's d_safe (m).
const RAISED_D_SAFE: f64 = 0.3;

/// A copy of the default cell in `dir` with d_safe = [`RAISED_D_SAFE`].
fn raised_d_safe_cell(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    let dst = dir.join("raised");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap().flatten() {
        std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
    }
    let toml = std::fs::read_to_string(dst.join("cell.toml")).unwrap();
    let line = toml.lines().find(|l| l.starts_with("d_safe =")).expect("d_safe in cell.toml");
    let toml = toml.replace(line, &format!("d_safe = {RAISED_D_SAFE}"));
    std::fs::write(dst.join("cell.toml"), toml).unwrap();
    dst.join("cell.toml")
}

#[test]
fn a_forced_violation_shows_the_same_count_in_the_monitor_the_log_the_mcap_and_a_recount() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcviol{}_", std::process::id());
    let mcap = dir.path().join("viol.mcap");
    // d_safe raised to RAISED_D_SAFE (a copy of the default cell), so that the plan leans on
    // its waits; and both agents ignore their leases: each drives its plan on its nominal
    // timeline, through the waits — whichever robot the plan makes wait. (At the default
    // 0.15 m the plan's nominal timelines keep 0.29 m apart: no violation to show. Raised:
    // one violation, closest 0.098 m.)
    let cell = raised_d_safe_cell(dir.path());
    let child = start(
        dir.path(),
        &prefix,
        &[
            cell.to_str().unwrap(),
            "--record",
            mcap.to_str().unwrap(),
            "--inject",
            "r1=ignore-leases",
            "--inject",
            "r2=ignore-leases",
        ],
    );
    // The live monitor sees it while the cell runs: once the cell is up, a `monitor --once
    // --until violation` stays attached until a violation event and a status counting it
    // have arrived (the event service keeps a history, so it cannot miss one that came
    // before it attached), then prints its snapshot; it fails if the cell ends first.
    let deadline = Instant::now() + Duration::from_secs(180);
    while snapshot(&["--prefix", &prefix]).is_none() {
        assert!(Instant::now() < deadline, "the cell never came up");
    }
    let until = Command::new(BIN)
        .args(["monitor", "--once", "--json", "--until", "violation", "--timeout", "60"])
        .args(["--prefix", &prefix])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = until.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "monitor --until violation: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(seen["violations"].as_u64().unwrap() >= 1, "{seen}");
    assert!(seen["violation_events_seen"].as_u64().unwrap() >= 1, "{seen}");
    assert!(
        seen["last_events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l.as_str().unwrap().contains("violation")),
        "{seen}"
    );
    let stderr = finish(child, dir.path());
    check_counts(&seen, &finished_events(dir.path()));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let n = summary["violations"].as_u64().unwrap();
    assert!(n >= 1, "the rogue agent must cause a violation: {summary}");
    // The event log.
    let log = finished_events(dir.path());
    let logged =
        log.iter().filter(|e| matches!(e.event, LogEvent::Violation { .. })).count() as u64;
    assert_eq!(logged, n);
    assert_eq!(
        log.iter().filter(|e| matches!(e.event, LogEvent::ViolationEnd { .. })).count() as u64,
        n,
        "each episode ends"
    );
    // The recorder (a monitor process): every violation seen, within 100 ms of the coordinator
    // logging it (Unix timestamps of both processes on this host).
    let rec_line = stderr.lines().find(|l| l.contains("[run] recorded")).expect("recorder report");
    let rec: serde_json::Value =
        serde_json::from_str(&rec_line[rec_line.find('{').unwrap()..]).unwrap();
    assert_eq!(rec["violation_events_seen"].as_u64().unwrap(), n, "{rec}");
    assert_eq!(rec["missed_events"], 0);
    let delay = rec["max_violation_delay_ms"].as_f64().unwrap();
    assert!(delay < 100.0, "a violation reached the monitor {delay} ms after it was logged");
    // The MCAP.
    let msgs = mcap_messages(&mcap);
    let recorded = msgs
        .iter()
        .filter(|m| m.0 == "/weldcell/events")
        .filter(|m| {
            serde_json::from_slice::<serde_json::Value>(&m.5).unwrap()["event"] == "violation"
        })
        .count() as u64;
    assert_eq!(recorded, n);
    // The same bound from the recording alone: each violation's receipt time at the recorder
    // (the MCAP log time) against the coordinator's detection time (the event's wall_ns).
    for m in msgs.iter().filter(|m| m.0 == "/weldcell/events") {
        let e: serde_json::Value = serde_json::from_slice(&m.5).unwrap();
        if e["event"] == "violation" {
            let ms = (m.4 as f64 - e["wall_ns"].as_f64().unwrap()) * 1e-6;
            assert!((0.0..100.0).contains(&ms), "violation {} recorded {ms} ms after", e["seq"]);
        }
    }
    // The report of the recording counts them and marks them on the clearance plot.
    let out = Command::new(BIN).arg("report").arg(&mcap).arg("--cell").arg(&cell).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(rep["violations"].as_u64(), Some(n), "{rep}");
    let svg = std::fs::read_to_string(rep["clearance_plot"].as_str().unwrap()).unwrap();
    assert!(svg.contains(&format!("violation ({n})")), "the plot's legend marks {n} violations");
    // The 3-D scene turned the guns red at the near-miss.
    let red = msgs.iter().filter(|m| m.0 == "/scene").any(|m| scene_has_red_gun(&m.5));
    assert!(red, "no scene update with a red gun during the violation run");
    // The independent recount: replay the recorded poses in arrival order, each robot at its
    // latest pose, distances by parry3d-f64; count the entries under d_safe.
    let d_safe = RAISED_D_SAFE;
    assert!(harness::cell().process.d_safe < d_safe, "the default cell's d_safe is lower");
    let mut poses: Vec<(u64, usize, [f64; 6])> = msgs
        .iter()
        .filter_map(|m| {
            let r = match m.0.as_str() {
                "/weldcell/robot/r1/pose" => 0,
                "/weldcell/robot/r2/pose" => 1,
                _ => return None,
            };
            let v: serde_json::Value = serde_json::from_slice(&m.5).unwrap();
            let q: Vec<f64> =
                v["q"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            Some((m.4, r, q.try_into().unwrap()))
        })
        .collect();
    poses.sort_by_key(|p| p.0);
    let oracle = oracle::Oracle::new();
    let mut latest: [Option<[f64; 6]>; 2] = [None, None];
    let (mut inside, mut episodes, mut min_d) = (false, 0u64, f64::INFINITY);
    for (_, r, q) in poses {
        latest[r] = Some(q);
        if let [Some(a), Some(b)] = latest {
            let d = oracle.distance(&a, &b);
            min_d = min_d.min(d);
            if d < d_safe && !inside {
                episodes += 1;
            }
            inside = d < d_safe;
        }
    }
    assert_eq!(episodes, n, "recount from poses: {episodes} episodes (smallest {min_d:.4} m)");
    let min_logged = summary["min_robot_clearance_m"].as_f64().unwrap();
    assert!((min_d - min_logged).abs() < 0.01, "recount {min_d} vs coordinator {min_logged}");
}

/// Whether a recorded `/scene` message (foxglove.SceneUpdate) draws a gun red: a robot entity
/// with a red capsule (the arm is blue, an unlit gun amber).
fn scene_has_red_gun(bytes: &[u8]) -> bool {
    use prost::Message;
    let u = foxglove::messages::SceneUpdate::decode(bytes).unwrap();
    u.entities.iter().any(|e| {
        e.cylinders.iter().any(|c| c.color.as_ref().is_some_and(|k| k.r > 0.9 && k.g < 0.2))
    })
}

/// Reads one WebSocket frame from the server (unmasked), returning its opcode and payload.
fn ws_frame(s: &mut std::net::TcpStream) -> (u8, Vec<u8>) {
    use std::io::Read;
    let mut h = [0u8; 2];
    s.read_exact(&mut h).unwrap();
    let mut len = (h[1] & 0x7f) as u64;
    if len == 126 {
        let mut b = [0u8; 2];
        s.read_exact(&mut b).unwrap();
        len = u16::from_be_bytes(b) as u64;
    } else if len == 127 {
        let mut b = [0u8; 8];
        s.read_exact(&mut b).unwrap();
        len = u64::from_be_bytes(b);
    }
    let mut p = vec![0u8; len as usize];
    s.read_exact(&mut p).unwrap();
    (h[0] & 0x0f, p)
}

/// The live Foxglove view: a client doing the Foxglove WebSocket handshake (subprotocol
/// `foxglove.sdk.v1`) against `weldcell run --foxglove` gets the server info and the
/// advertisement of the cell's channels.
#[test]
fn the_live_foxglove_server_accepts_a_client_and_advertises_the_cell_channels() {
    let _serial = serial();
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcfox{}_", std::process::id());
    let port = free_port();
    let child = start(dir.path(), &prefix, &["--foxglove", &format!("127.0.0.1:{port}")]);
    let deadline = Instant::now() + Duration::from_secs(180);
    let mut s = loop {
        if let Ok(s) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            break s;
        }
        assert!(Instant::now() < deadline, "the Foxglove server never listened");
        std::thread::yield_now();
    };
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    let head = String::from_utf8_lossy(&head).to_lowercase();
    assert!(head.starts_with("http/1.1 101"), "{head}");
    assert!(head.contains("sec-websocket-protocol: foxglove.sdk.v1"), "{head}");
    let mut ops = Vec::new();
    let mut topics = std::collections::BTreeSet::new();
    while !(topics.contains("/weldcell/status") && topics.contains("/scene")) {
        assert!(
            Instant::now() < deadline,
            "no advertisement of the cell channels: {ops:?} {topics:?}"
        );
        let (op, payload) = ws_frame(&mut s);
        if op != 1 {
            continue; // binary data frames
        }
        let v: serde_json::Value = serde_json::from_slice(&payload).unwrap();
        ops.push(v["op"].as_str().unwrap_or("").to_string());
        for c in v["channels"].as_array().into_iter().flatten() {
            topics.insert(c["topic"].as_str().unwrap_or("").to_string());
        }
    }
    assert_eq!(ops.first().map(String::as_str), Some("serverInfo"));
    drop(s);
    finish(child, dir.path());
}

/// A run whose coordinator dies (SIGKILL, mid-cell) still leaves a complete recording: the
/// launcher asks the recorder to close its MCAP once the coordinator has been gone
/// `RECORDER_DRAIN_MS` (a coordinator that died sends no `end` event), so the file has its
/// summary and footer and every message in it reads back — not a file cut off by a kill.
#[test]
fn a_run_whose_coordinator_dies_still_leaves_a_complete_recording() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("wcmonk{}_", std::process::id());
    let mcap = dir.path().join("run.mcap");
    let mut child = start(dir.path(), &prefix, &["--record", mcap.to_str().unwrap()]);
    // Once a robot has welded, the coordinator (a child of `weldcell run`) is killed.
    let deadline = Instant::now() + Duration::from_secs(180);
    while !events(dir.path()).iter().any(|e| matches!(e.event, LogEvent::WeldDone { .. })) {
        assert!(Instant::now() < deadline, "no weld within the deadline");
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    let ps = Command::new("ps")
        .args(["-o", "pid=,args=", "--ppid", &child.id().to_string()])
        .output()
        .unwrap();
    let listing = String::from_utf8_lossy(&ps.stdout).to_string();
    let pid = listing
        .lines()
        .find(|l| l.split_whitespace().nth(2) == Some("coordinator"))
        .and_then(|l| l.split_whitespace().next())
        .unwrap_or_else(|| panic!("no coordinator among the run's children: {listing}"));
    assert!(Command::new("kill").args(["-KILL", pid]).status().unwrap().success());
    let st = child.wait().unwrap();
    let err = std::fs::read_to_string(dir.path().join("run.err")).unwrap_or_default();
    assert_eq!(st.code(), Some(1), "{err}");
    assert!(err.contains("coordinator failed"), "{err}");
    let bytes = std::fs::read(&mcap).unwrap();
    mcap::read::footer(&bytes).unwrap_or_else(|e| panic!("the MCAP has no footer: {e}"));
    let summary = mcap::Summary::read(&bytes).unwrap().expect("the MCAP has a summary");
    let msgs = mcap_messages(&mcap);
    let count = summary.stats.as_ref().map(|s| s.message_count).unwrap_or(0);
    assert_eq!(count, msgs.len() as u64, "the summary counts every message");
    assert!(msgs.iter().any(|m| m.0.contains("pose")), "poses recorded");
}

/// `monitor --once` under a prefix no cell runs on fails after its timeout with a message that
/// says how long it waited, not a guess, and leaves nothing in /dev/shm (iceoryx2's per-prefix
/// node counter included).
#[test]
fn a_monitor_of_no_cell_says_so_and_leaves_no_shared_memory() {
    let prefix = format!("wcnone{}_", std::process::id());
    let out = Command::new(BIN)
        .args(["monitor", "--once", "--timeout", "1", "--prefix", &prefix])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{e}");
    assert!(e.contains("no status from cell 'default' for 1.0 s"), "{e}");
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|f| f.file_name().to_string_lossy().starts_with(&prefix))
        .map(|f| f.file_name())
        .collect();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}
