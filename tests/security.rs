//! Security of a cell, end to end with real processes over real transports.
//!
//! - Zenoh: TLS with mutual authentication (over QUIC) and the coordinator's access control.
//!   A client without a certificate of the cell's CA cannot connect; a monitor's certificate
//!   may subscribe but its put on a command key never reaches the agent; an agent's certificate
//!   cannot put on the other robot's pose key; a command that the transport lets through (the
//!   cell's own `coordinator` identity) but that carries a wrong coordinator session, or
//!   replays an earlier command, is refused by the agent and counted — and the cell still
//!   finishes every weld with no violation.
//! - iceoryx2: two cells under different names on one host run at once and neither sees nor
//!   disturbs the other; a process of another, unprivileged user cannot open a cell's
//!   services (the test runs as root in CI and drops to uid 65534 with `setpriv`).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use weldcell_proto::wire::LeaseSample;
use weldcell_transport::zen;
use zenoh::Wait;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

/// One cell at a time in this file (2 cores).
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static L: std::sync::Mutex<()> = std::sync::Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn certs(dir: &Path) {
    let out = Command::new(BIN).arg("certs").arg(dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A Zenoh session of role `role` (certificates in `dir`) connected to `ep`, or the error:
/// it fails rather than waiting forever when it cannot connect.
fn session(ep: &str, dir: &Path, role: &str) -> zenoh::Result<zenoh::Session> {
    let t = zen::Tls::new(dir, role).unwrap();
    let mut c = zen::secure_config(&[], &[ep.to_string()], Some(&t), None).unwrap();
    c.insert_json5("connect/exit_on_failure", "true").unwrap();
    c.insert_json5("connect/timeout_ms", "20000").unwrap();
    zenoh::open(c).wait()
}

/// Counts in an agent's last line, e.g. `[agent r2] … (malformed …, addressee …, session …, order …)`.
fn refusals(stderr: &str, robot: &str) -> [u64; 4] {
    let line = stderr
        .lines()
        .find(|l| l.starts_with(&format!("[agent {robot}]")))
        .unwrap_or_else(|| panic!("no report line of agent {robot} in:\n{stderr}"));
    let mut out = [0u64; 4];
    for (i, k) in ["malformed ", "addressee ", "session ", "order "].iter().enumerate() {
        let at = line.find(k).unwrap_or_else(|| panic!("{k} missing in {line}")) + k.len();
        out[i] = line[at..].split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap();
    }
    out
}

/// Waits for the next `n` samples on `sub` (whatever they are) and returns the leases among
/// them; fails the test when the stream stops for 20 s (the cell is then not running).
fn next_leases(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    n: usize,
    log: &Path,
) -> Vec<LeaseSample> {
    let mut out = Vec::new();
    for _ in 0..n {
        let s =
            sub.recv_timeout(Duration::from_secs(20)).expect("subscriber").unwrap_or_else(|| {
                panic!(
                    "the command stream stopped; the cell's output:\n{}",
                    std::fs::read_to_string(log).unwrap_or_default()
                )
            });
        out.push(LeaseSample::decode(&s.payload().to_bytes()).expect("a valid lease"));
    }
    out
}

/// Puts each of `payloads` on `key` from `from` once per sample that arrives on `watch`, `n`
/// times, then watches `n` samples more; returns every payload `watch` received. Pacing by the
/// watched stream spreads the attempts over its live traffic, with no sleep.
fn put_while_watching(
    from: &zenoh::Session,
    key: &str,
    payloads: &[Vec<u8>],
    watch: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    n: usize,
    log: &Path,
) -> Vec<Vec<u8>> {
    let next = |out: &mut Vec<Vec<u8>>| {
        let s = watch.recv_timeout(Duration::from_secs(20)).expect("subscriber");
        let s = s.unwrap_or_else(|| {
            panic!(
                "the stream on {key} stopped; the cell's output:\n{}",
                std::fs::read_to_string(log).unwrap_or_default()
            )
        });
        out.push(s.payload().to_bytes().to_vec());
    };
    let mut out = Vec::new();
    // The sender knows a subscriber matches: its puts do go out (a client does not send what
    // nobody subscribed to), so a put that does not arrive was refused on the way.
    let publisher = from.declare_publisher(key.to_string()).wait().unwrap();
    let mut waited = 0;
    while !publisher.matching_status().wait().unwrap().matching() {
        next(&mut out);
        waited += 1;
        assert!(waited < 5000, "{key}: the sender never learned of a subscriber");
    }
    // What queued before the first attempt is not what this looks at.
    while let Ok(Some(s)) = watch.try_recv() {
        out.push(s.payload().to_bytes().to_vec());
    }
    for i in 0..2 * n {
        if i < n {
            for p in payloads {
                publisher.put(p.clone()).wait().unwrap();
            }
        }
        next(&mut out);
    }
    out
}

const MONITOR_MARK: u64 = 987_654_321;
const WRONG_SESSION_MARK: u64 = 123_456_789;

#[test]
fn zenoh_tls_admits_only_the_cells_identities_and_each_only_on_its_own_keys() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let pki = tmp.path().join("pki");
    let foreign = tmp.path().join("foreign");
    certs(&pki);
    certs(&foreign);
    let port = free_udp_port();
    let ep = format!("quic/localhost:{port}");
    let prefix = format!("wcsec{}_", std::process::id());
    let err_path = tmp.path().join("run.err");
    // The certificates named in the cell (`[zenoh] tls`, relative to its cell.toml), not on the
    // command line: every role of the run loads the cell and finds them there.
    let cell = cell_named(tmp.path(), "default");
    let toml = std::fs::read_to_string(cell.join("cell.toml")).unwrap();
    std::fs::write(cell.join("cell.toml"), format!("{toml}\n[zenoh]\ntls = \"../pki\"\n")).unwrap();
    let run = Command::new(BIN)
        .arg("run")
        .arg(&cell)
        .args(["--time-scale", "1", "--remote", "r2", "--listen", &ep, "--prefix", &prefix])
        .arg("--dir")
        .arg(tmp.path().join("run"))
        .env("WELDCELL_CACHE", tmp.path().join("cache"))
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .unwrap();

    // The cell's monitor identity connects (retrying until the coordinator listens) and reads.
    // The coordinator listens once the planner has answered (a cold cost model: tens of
    // seconds on a slow machine), so the connect's own timeout starts only then.
    let planned = Instant::now() + Duration::from_secs(300);
    while !std::fs::read_to_string(&err_path).unwrap_or_default().contains("processes started") {
        assert!(Instant::now() < planned, "the cell did not start its processes");
        std::thread::sleep(Duration::from_millis(100));
    }
    let t0 = Instant::now();
    let monitor = session(&ep, &pki, "monitor").expect("monitor connects");
    eprintln!("[test] monitor connected at {:?}", t0.elapsed());
    let status = monitor
        .declare_subscriber(zen::status_key("default"))
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .wait()
        .unwrap();
    let s = status.recv_timeout(Duration::from_secs(30)).unwrap().expect("a status sample");
    weldcell_proto::status::StatusSample::decode(&s.payload().to_bytes()).expect("valid status");

    // An observer with r2's identity sees r2's commands (index 1).
    let observer = session(&ep, &pki, "agent-r2").expect("agent identity connects");
    let commands = observer
        .declare_subscriber(zen::command_key("default", 1))
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .wait()
        .unwrap();
    let first = next_leases(&commands, 5, &err_path);
    eprintln!("[test] observing r2's commands at {:?}", t0.elapsed());
    let real = first.last().unwrap();
    assert!(real.session != 0 && real.agent_session != 0);

    // The monitor's forged Go, with the live coordinator session and r2's agent session, put
    // 200 times while r2's commands stream: the access control drops every one.
    let forged = LeaseSample {
        robot: 1,
        session: real.session,
        seq: u64::MAX / 2,
        command: 0,
        duration_ns: MONITOR_MARK,
        agent_session: real.agent_session,
        speed: 1.0,
        ..Default::default()
    }
    .sealed();
    let key = zen::command_key("default", 1);
    let seen = put_while_watching(&monitor, &key, &[forged.encode()], &commands, 200, &err_path);
    let seen: Vec<LeaseSample> = seen.iter().map(|b| LeaseSample::decode(b).unwrap()).collect();
    assert!(
        seen.iter().all(|l| l.duration_ns != MONITOR_MARK),
        "the monitor's put on a command key reached the agent"
    );

    // Poses of r2 forged by r1's identity, by the monitor's and by the coordinator's (which
    // may command but never report a robot's pose): each dropped, the monitor never sees one
    // among r2's.
    let r1 = session(&ep, &pki, "agent-r1").expect("agent identity connects");
    let admin = session(&ep, &pki, "coordinator").expect("coordinator identity");
    // Watched from a session of its own: a session's puts reach its own subscribers inside
    // the process, past any router, so the forgers must not be the watcher.
    let watcher = session(&ep, &pki, "monitor").expect("a second monitor session");
    let poses = watcher
        .declare_subscriber(zen::pose_key("default", 1))
        .with(zenoh::handlers::FifoChannel::new(1 << 16))
        .wait()
        .unwrap();
    let pkey = zen::pose_key("default", 1);
    for (who, from, mark) in [
        ("r1", &r1, 0xF0F0_F0F0u64),
        ("monitor", &monitor, 0xF0F0_F0F1),
        ("coordinator", &admin, 0xF0F0_F0F2),
    ] {
        let fake = weldcell_proto::wire::PoseSample {
            robot: 1,
            session: mark,
            seq: 1,
            ..Default::default()
        }
        .sealed();
        for b in put_while_watching(from, &pkey, &[fake.encode()], &poses, 200, &err_path) {
            let p = weldcell_proto::wire::PoseSample::decode(&b).unwrap();
            assert_ne!(p.session, mark, "the {who} identity put a pose on r2's key");
        }
    }

    // The control: the cell's coordinator identity may put on command keys, so the same
    // procedure delivers — and the agent refuses these itself: a wrong coordinator session,
    // and a replay of a command it already obeyed.
    let wrong = LeaseSample {
        session: real.session ^ 0x5555,
        seq: 1,
        duration_ns: WRONG_SESSION_MARK,
        ..forged
    }
    .sealed();
    let seen = put_while_watching(
        &admin,
        &key,
        &[wrong.encode(), real.encode()],
        &commands,
        200,
        &err_path,
    );
    let seen: Vec<LeaseSample> = seen.iter().map(|b| LeaseSample::decode(b).unwrap()).collect();
    assert!(
        seen.iter().any(|l| l.duration_ns == WRONG_SESSION_MARK),
        "the coordinator identity's put did not arrive (the control of this test)"
    );
    // Without a certificate, or with one of another CA: no connection. (Last: in zenoh
    // 1.10.2, sessions opened in a process after a refused one there did not receive.)
    let mut c = zen::config(&[], std::slice::from_ref(&ep)).unwrap();
    c.insert_json5("connect/exit_on_failure", "true").unwrap();
    c.insert_json5("connect/timeout_ms", "3000").unwrap();
    c.insert_json5(
        "transport/link/tls/root_ca_certificate",
        &format!("{:?}", pki.join("ca.pem").display().to_string()),
    )
    .unwrap();
    assert!(zenoh::open(c).wait().is_err(), "a client without a certificate connected");
    eprintln!("[test] no-certificate client refused at {:?}", t0.elapsed());
    let t = zen::Tls::new(&foreign, "monitor").unwrap();
    let mut c = zen::secure_config(&[], std::slice::from_ref(&ep), Some(&t), None).unwrap();
    c.insert_json5("connect/exit_on_failure", "true").unwrap();
    c.insert_json5("connect/timeout_ms", "3000").unwrap();
    assert!(zenoh::open(c).wait().is_err(), "a client with another CA's certificate connected");

    eprintln!("[test] foreign-CA client refused at {:?}", t0.elapsed());
    // The control of both refusals: the coordinator still serves the cell's identities (a
    // fresh process, the monitor's certificate), so the refused clients were refused for
    // their certificates, not by a cell that had stopped listening.
    let ok = Command::new(BIN)
        .args(["monitor", "--once", "--json", "--timeout", "20", "--connect", &ep])
        .arg(&cell)
        .output()
        .unwrap();
    assert!(ok.status.success(), "the monitor identity after the refusals: {ok:?}");
    let snap: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(snap["ended"], false, "the control attached to a cell still running: {snap}");
    drop((admin, r1, observer, monitor, watcher));

    let out = run.wait_with_output().unwrap();
    let stderr = std::fs::read_to_string(&err_path).unwrap();
    assert!(out.status.success(), "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(tmp.path().join("run/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["violations"], 0, "{summary}");
    assert_eq!(summary["rejected"], 0, "no forged pose reached the coordinator: {summary}");
    assert!(
        summary["acl_denied"].as_u64().is_some_and(|n| n >= 1),
        "the forged puts were denied, and counted: {summary}"
    );
    let welds: u64 = summary["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
    assert_eq!(welds, 31, "{summary}");
    let [malformed, addressee, session, order] = refusals(&stderr, "r2");
    assert_eq!((malformed, addressee), (0, 0), "{stderr}");
    assert!(session >= 1, "the wrong-session command was not refused: {stderr}");
    assert!(order >= 1, "the replayed command was not refused: {stderr}");
    assert_eq!(refusals(&stderr, "r1"), [0; 4], "{stderr}");
}

fn cell_named(dir: &Path, name: &str) -> std::path::PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
    let dst = dir.join(name);
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap().flatten() {
        std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
    }
    let toml = std::fs::read_to_string(dst.join("cell.toml")).unwrap();
    assert!(toml.contains("name = \"default\""));
    std::fs::write(
        dst.join("cell.toml"),
        toml.replace("name = \"default\"", &format!("name = \"{name}\"")),
    )
    .unwrap();
    dst
}

fn once(cell: Option<&Path>, extra: &[&str]) -> std::process::Output {
    let mut c = Command::new(BIN);
    c.arg("monitor");
    if let Some(p) = cell {
        c.arg(p);
    }
    c.args(["--once", "--timeout", "10"]).args(extra).output().unwrap()
}

#[test]
fn two_cells_on_one_host_neither_see_nor_disturb_each_other() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let other = cell_named(tmp.path(), "other");
    let start = |cell: Option<&Path>, dir: &str| {
        let mut c = Command::new(BIN);
        c.arg("run");
        if let Some(p) = cell {
            c.arg(p);
        }
        c.args(["--time-scale", "2"])
            .arg("--dir")
            .arg(tmp.path().join(dir))
            .env("WELDCELL_CACHE", tmp.path().join("cache"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    // Both under their default prefixes (wc_default_, wc_other_), as a user would run them.
    let a = start(None, "a");
    let b = start(Some(&other), "b");
    // While both run, each monitor sees its own cell only; and the two ran at once: snapshots
    // of a running A, then a running B, then A still running (a cell runs once, so A ran the
    // whole time B was seen running).
    let deadline = Instant::now() + Duration::from_secs(120);
    let running = |o: &std::process::Output, name: &str| {
        let t = String::from_utf8_lossy(&o.stdout).to_string();
        if o.status.success() {
            assert!(t.starts_with(&format!("cell {name}")), "{t}");
        }
        o.status.success() && t.lines().next().is_some_and(|l| l.ends_with("running"))
    };
    let mut seen = String::new(); // 'a' and 'b' for each running snapshot, in order
    while !seen.contains("aba") && Instant::now() < deadline {
        if running(&once(None, &[]), "default") && !seen.ends_with('a') {
            seen.push('a');
        }
        if running(&once(Some(&other), &[]), "other") && seen.ends_with('a') {
            seen.push('b');
        }
    }
    assert!(seen.contains("aba"), "the two cells were not seen running at once: {seen:?}");
    for (child, dir) in [(a, "a"), (b, "b")] {
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value = serde_json::from_slice(
            &std::fs::read(tmp.path().join(dir).join("summary.json")).unwrap(),
        )
        .unwrap();
        let welds: u64 = s["welds"].as_array().unwrap().iter().map(|w| w.as_u64().unwrap()).sum();
        assert_eq!(welds, 31, "{s}");
        assert_eq!(s["violations"], 0, "{s}");
        assert_eq!(s["rejected"], 0, "{s}");
        assert_eq!(s["corrupt"], 0, "{s}");
    }
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find(|l| l.starts_with("Uid:"))
        .is_some_and(|l| l.split_whitespace().nth(1) == Some("0"))
}

#[test]
fn another_user_cannot_open_the_cells_iceoryx2_services() {
    let _s = serial();
    let tmp = tempfile::tempdir().unwrap();
    let prefix = format!("wcperm{}_", std::process::id());
    let run = Command::new(BIN)
        .args(["run", "--time-scale", "1", "--prefix", &prefix])
        .arg("--dir")
        .arg(tmp.path().join("run"))
        .env("WELDCELL_CACHE", tmp.path().join("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The owner attaches (the control) …
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut attached = once(None, &["--prefix", &prefix]);
    while !attached.status.success() && Instant::now() < deadline {
        attached = once(None, &["--prefix", &prefix]);
    }
    assert!(attached.status.success(), "{}", String::from_utf8_lossy(&attached.stderr));
    // … every shared-memory file of the cell is the owner's alone …
    let mut shm = Vec::new();
    for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
        if e.file_name().to_string_lossy().starts_with(&prefix) {
            use std::os::unix::fs::PermissionsExt;
            // iceoryx2 creates and removes short-lived files (a connection's, a node's) while
            // the cell runs: one listed a moment ago may be gone now, and a file that is gone
            // exposes nothing. Any other error is the test's failure.
            let meta = match e.metadata() {
                Ok(m) => m,
                Err(err) if err.kind() == std::io::ErrorKind::NotFound => continue,
                Err(err) => panic!("{:?}: {err}", e.file_name()),
            };
            let mode = meta.permissions().mode();
            assert_eq!(mode & 0o077, 0, "{:?} has mode {mode:o}", e.file_name());
            shm.push(e.file_name().to_string_lossy().to_string());
        }
    }
    assert!(!shm.is_empty(), "no shared memory of the cell found under /dev/shm");
    // … and another user's monitor cannot open the cell.
    if is_root() {
        // The other user runs its own copy of weldcell (wherever this checkout lives, the copy
        // is executable by everyone), and can: the control that its failure below is the
        // cell's permissions, not a binary it could not run.
        use std::os::unix::fs::PermissionsExt;
        let bin_dir = tmp.path().join("bin");
        std::fs::create_dir(&bin_dir).unwrap();
        for d in [tmp.path(), bin_dir.as_path()] {
            std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let bin = bin_dir.join("weldcell");
        std::fs::copy(BIN, &bin).unwrap();
        std::fs::set_permissions(&bin, std::fs::Permissions::from_mode(0o755)).unwrap();
        let as_other = |args: &[&str]| {
            Command::new("setpriv")
                .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
                .arg(&bin)
                .args(args)
                .output()
                .unwrap()
        };
        let v = as_other(&["--version"]);
        assert!(v.status.success(), "uid 65534 cannot run weldcell: {:?}", v);
        let out = as_other(&["monitor", "--once", "--timeout", "5", "--prefix", &prefix]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success(),
            "uid 65534 attached to the cell:\n{}",
            String::from_utf8_lossy(&out.stdout)
        );
        // Refused by the cell's own shared memory: the prefix's node counter is the owner's,
        // so the other user cannot even make an iceoryx2 node under the cell's prefix.
        assert!(stderr.contains("iceoryx2 node"), "{stderr}");
        eprintln!("[test] uid 65534: {}", stderr.lines().last().unwrap_or(""));
        // And each of the cell's shared-memory files, opened directly: permission denied.
        let mut denied = 0;
        for name in &shm {
            let path = format!("/dev/shm/{name}");
            let out = Command::new("setpriv")
                .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--", "head", "-c", "1"])
                .arg(&path)
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            if err.contains("No such file") {
                continue; // a short-lived segment, gone since it was listed
            }
            assert!(!out.status.success(), "uid 65534 read {path}");
            assert!(err.contains("Permission denied"), "{path}: {err}");
            denied += 1;
        }
        assert!(denied > 0, "no shared memory file of the cell was left to try");
        eprintln!("[test] uid 65534 denied {denied} of the cell's /dev/shm files");
    } else {
        eprintln!("not root: the uid-drop half of this test needs root (CI runs as root)");
    }
    // The cell is stopped with Ctrl-C: it stops cleanly and leaves nothing behind.
    let pid = run.id().to_string();
    Command::new("kill").args(["-INT", &pid]).status().unwrap();
    let out = run.wait_with_output().unwrap();
    let leftovers: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}\n{}", String::from_utf8_lossy(&out.stderr));
}
