//! **S6 — message faults between a remote agent and the coordinator**, from a fault-injecting
//! relay in the real Zenoh path (`weldcell-faultproxy`: r2's agent connects to it, it connects
//! to the coordinator; no mock of the transport). On both directions, by a seeded schedule:
//! 3 % dropped, 3 % duplicated, 3 % reordered, 3 % delayed 5 ms, 2 % bit-flipped, 1 % of
//! another protocol version, and replays of an earlier r2 session's poses and of the commands
//! sent to it (captured by the relay in a first phase: r2 alone, held, then stopped).
//!
//! Proves, counting each fault against the relay's own report: every corrupted or
//! wrong-version sample is rejected and counted — the coordinator's `corrupt` equals the
//! relay's flipped + versioned poses, the agent's `malformed` its flipped + versioned
//! commands; every duplicate, reordered or replayed pose is rejected (the coordinator's
//! `rejected` lies between duplicated + reordered + replayed and that plus the delayed ones),
//! the replayed commands of the earlier session are refused as addressed to another agent
//! session (`addressee` = what the relay sent addressed to another session), duplicates and
//! reordered ones as out of order; drops and delays are tolerated (leases expire, the robot
//! waits). No robot moves unsafely: no violation and the oracle agrees (I1); every weld once (I3); every process exits 0 and
//! nothing of the prefix is left but its node counter (I4). In phase 1 r2 never moved (held
//! without r1: the oracle's trace).
//!
//! I2, in a stall: the seeded faults hit single samples (a 3 % drop never silences r2 for the
//! 10 ms deadline), so once in phase 2, while r2 moves, the relay is frozen (SIGSTOP) — every
//! sample either way held back, a burst delay — and thawed (SIGCONT) once both robots have
//! stood 100 ms, inside Zenoh's 1 s link lease. r2 stops by its lease, on its own trace from its
//! last tick recorded before the freeze was certain (bound, as S3: one lease, 10 ms wall, plus
//! the tick that saw the stop and the 0.5 ms trace allowance, 12.5 ms; measured 7.8–8.0 ms,
//! `Stopped`); the coordinator declares r2 lost (100.7 ms after the freeze: the loss timeout)
//! and holds r1 until r2 is trusted again after the thaw (r1 standing ≤ 250 ms wall after the
//! freeze, as in S1, S2, S5; measured 120.7 ms: the loss timeout, the 16.7 ms Hold braking,
//! ticks); r2 trusted again 3.3 ms after the thaw.

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

const PROXY: &str = env!("CARGO_BIN_EXE_weldcell-faultproxy");

fn proxy(c: &Cell, a: u16, b: u16, extra: &[&str]) -> std::process::Child {
    std::process::Command::new(PROXY)
        .args(["--robot", "1", "--listen", &format!("tcp/127.0.0.1:{b}")])
        .args(["--connect", &format!("tcp/127.0.0.1:{a}")])
        .args(extra)
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(c.path("proxy.err")).unwrap())
        .spawn()
        .unwrap()
}

fn report(c: &Cell) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(c.path("proxy.json")).unwrap()).unwrap()
}

#[test]
fn s6_message_faults_are_rejected_or_tolerated_counted_and_never_move_a_robot_unsafely() {
    let _serial = serial();
    let mut c = Cell::plan("s6");
    let (a, b) = (free_port(), free_port());
    let remote_prefix = format!("{}remote_", c.prefix);
    c.start_coordinator(&["--listen", &format!("tcp/127.0.0.1:{a}")]);
    let capture = c.path("capture.txt");
    let report_path = c.path("proxy.json");
    let report_arg = report_path.to_str().unwrap();
    // Phase 1: r2 alone (an earlier session), held while r1 is absent; the relay captures.
    let mut p1 = proxy(&c, a, b, &["--capture", capture.to_str().unwrap(), "--report", report_arg]);
    let trace1 = c.path("trace-r2-phase1.csv");
    let mut early = std::process::Command::new(BIN)
        .args(["agent", "--robot", "r2", "--plan"])
        .arg(&c.plan)
        .args(["--prefix", &remote_prefix, "--time-scale", &SCALE.to_string()])
        .args(["--connect", &format!("tcp/127.0.0.1:{b}"), "--trace"])
        .arg(&trace1)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    c.wait_for("r2's first session joined", |e| {
        e.iter().any(|x| matches!(&x.event, LogEvent::AgentJoined { robot, .. } if robot == "r2"))
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let text = std::fs::read_to_string(&capture).unwrap_or_default();
        let poses = text.lines().filter(|l| l.starts_with("pose ")).count();
        let commands = text.lines().filter(|l| l.starts_with("command ")).count();
        if poses >= 200 && commands >= 50 {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the relay captured too little");
        std::thread::yield_now();
    }
    signal(early.id(), "TERM");
    early.wait().unwrap();
    let _ = p1.kill();
    p1.wait().unwrap();
    let t1 = trace(&trace1);
    assert!(t1.len() > 10);
    assert!(t1.iter().all(|t| t.q == t1[0].q), "r2 moved while r1 was absent");

    // Phase 2: the faults, r1 local, r2 (a new session) through the relay.
    let mut p2 = proxy(
        &c,
        a,
        b,
        &[
            "--seed",
            "6",
            "--drop",
            "0.03",
            "--duplicate",
            "0.03",
            "--reorder",
            "0.03",
            "--delay",
            "0.03",
            "--delay-ms",
            "5",
            "--flip",
            "0.02",
            "--version",
            "0.01",
            "--replay",
            capture.to_str().unwrap(),
            "--replay-rate",
            "0.01",
            "--report",
            report_arg,
        ],
    );
    c.start_agent("r1", &[]);
    c.start_agent("r2", &["--prefix", &remote_prefix, "--connect", &format!("tcp/127.0.0.1:{b}")]);
    // The stall (I2): the relay frozen (SIGSTOP) while r2 moves, so that every sample either
    // way is held back as long — a burst delay in the path: r2's poses stop arriving and its
    // leases stop coming. Thawed (SIGCONT) once both robots have stood 100 ms by their own
    // traces, well inside Zenoh's 1 s link lease, so both of the relay's sessions survive and
    // the held-back samples go on through the relay's faults, counted as the rest.
    c.wait_for("r2's second weld", |e| {
        e.iter()
            .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
            .count()
            >= 2
    });
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let t = trace(&c.path("trace-r2.csv"));
        if t.len() > 2 && t[t.len() - 1].state == MOVING && t[t.len() - 1].q != t[t.len() - 2].q {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "r2 never moved");
        std::thread::yield_now();
    }
    let t_stall = now_ns();
    signal(p2.id(), "STOP");
    // Frozen once `kill` has returned: no pose of r2 sent later gets through before the thaw.
    let t_stalled = now_ns();
    c.wait_for("r2 lost", |e| event_at(e, "agent_lost", "r2", t_stall).is_some());
    c.wait_standing(
        &["r1", "r2"],
        t_stall,
        100_000_000,
        "a robot kept moving with the relay stalled",
    );
    let t_thaw = now_ns();
    signal(p2.id(), "CONT");
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    // The relay's last report (it rewrites it every 100 ms; nothing flows after the end).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let mut rep = report(&c);
    loop {
        std::thread::yield_now();
        let next = report(&c);
        if next == rep && std::time::Instant::now() > deadline {
            break;
        }
        rep = next;
    }
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let _ = p2.kill();
    p2.wait().unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    println!("S6: relay {rep}\nS6: summary {summary}");
    let n = |d: &str, k: &str| rep[d][k].as_u64().unwrap();
    for d in ["pose", "command"] {
        for k in
            ["dropped", "duplicated", "reordered", "delayed", "flipped", "versioned", "replayed"]
        {
            assert!(n(d, k) > 0, "the relay committed no {k} on {d}s: {rep}");
        }
    }
    // Poses: corrupt exactly the flipped + versioned; rejected the duplicates, reordered and
    // replayed ones, and at most also the delayed ones (overtaken on the way).
    assert_eq!(summary["corrupt"].as_u64().unwrap(), n("pose", "flipped") + n("pose", "versioned"));
    let rejected = summary["rejected"].as_u64().unwrap();
    let floor = n("pose", "duplicated") + n("pose", "reordered") + n("pose", "replayed");
    assert!(rejected >= floor && rejected <= floor + n("pose", "delayed"), "{rejected} vs {rep}");
    // Commands: the agent's own counts.
    let err: String = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|f| f.file_name().to_string_lossy().starts_with("agent-r2"))
        .map(|f| std::fs::read_to_string(f.path()).unwrap_or_default())
        .collect();
    let line = err.lines().find(|l| l.starts_with("[agent r2]")).expect("r2's report line");
    let count = |k: &str| -> u64 {
        let at = line.find(k).unwrap() + k.len();
        line[at..].split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
    };
    assert_eq!(count("malformed "), n("command", "flipped") + n("command", "versioned"), "{line}");
    // Addressed to another agent session: the replays, and leases the coordinator still sent
    // to r2's earlier session before the new one took over (the relay counts both).
    let foreign = rep["foreign_commands"].as_u64().unwrap();
    assert!(foreign >= n("command", "replayed"));
    assert_eq!(count("addressee "), foreign, "{line}");
    let order = count("order ");
    let floor = n("command", "duplicated") + n("command", "reordered");
    assert!(order >= floor && order <= floor + n("command", "delayed"), "{line} vs {rep}");
    // Safety and progress.
    assert_eq!(summary["violations"], 0);
    let tasks = tasks(&plan);
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S6: oracle's smallest distance {min:.4} m");
    // I2 for the stall: r2 stands by its lease (on its own trace), r1 is held from the stall
    // until r2 is trusted again after the thaw (on r1's trace).
    let lost = event_at(&events, "agent_lost", "r2", t_stall).unwrap();
    let back = event_at(&events, "agent_joined", "r2", lost).expect("r2 rejoined after the thaw");
    assert!(back >= t_thaw, "r2 trusted again before the thaw");
    let r2_stop = lease_stop(&r2, t_stalled, t_thaw);
    let r1_stood = stopped_at(&r1, t_stall, back).unwrap().saturating_sub(t_stall) as f64 * 1e-6;
    println!(
        "S6: stall: r2 lost {:.1} ms after it; r2 standing {:.2} ms after its last pose before it (bound {:.2} ms: state {}, tick {:.2} ms), r1 {r1_stood:.2} ms after it; r2 trusted again {:.1} ms after the thaw",
        (lost - t_stall) as f64 * 1e-6,
        r2_stop.ms(),
        r2_stop.bound_ns() as f64 * 1e-6,
        r2_stop.state,
        r2_stop.tick_ns as f64 * 1e-6,
        (back - t_thaw) as f64 * 1e-6
    );
    r2_stop.assert_within("r2");
    assert!(r1_stood <= 250.0, "I2: r1 stood only {r1_stood} ms after the stall");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    audit.assert_clean(1);
}
