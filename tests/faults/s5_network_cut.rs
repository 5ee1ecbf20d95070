//! **S5 — a remote agent over Zenoh whose network is cut, then restored.** The test makes its
//! own network: a namespace with one end of a veth pair (10.254.N.2/30) for r2's agent, the
//! other end in the host namespace (10.254.N.1/30) where the coordinator listens; the cut is
//! that link set down for longer than Zenoh's link lease (1 s), so the session is lost and
//! must be made again. Namespace and link are deleted at the end, also on failure.
//!
//! Proves: with its link cut, r2 stops when its lease runs out (I2 on its own trace, measured
//! as in S3 from its last tick recorded before `ip link set … down` had returned: bound one
//! lease, 10 ms wall at time scale 3, plus the recorded interval of the tick that saw the stop
//! and the 0.5 ms trace allowance, 12.5 ms; measured 8.0–12.0 ms over three runs, `Stopped`)
//! and the coordinator declares it lost (one loss timeout, 100 ms wall, after its last pose)
//! and holds r1 (r1 standing ≤ 250 ms wall after the cut);
//! once the link is
//! back the agent's Zenoh session reconnects by itself, its fresh poses are trusted again
//! (`agent_joined` after the restore) and the cell finishes with every weld once (I3), no
//! violation and the oracle agreeing (I1), every process exiting 0 and nothing of the prefix
//! (the remote agent's `<prefix>remote_` included) left but the node counter (I4). Needs root
//! for `ip netns` (CI runs as root); elsewhere it says so and passes.

use crate::harness::*;
use crate::oracle::*;
use std::process::{Command, Stdio};
use weldcell_proto::event_log::LogEvent;

struct Net {
    ns: String,
    host_if: String,
}

impl Drop for Net {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.ns]).status();
        let _ =
            Command::new("ip").args(["link", "del", &self.host_if]).stderr(Stdio::null()).status();
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip (iproute2) runs");
    assert!(out.status.success(), "ip {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap()
        .lines()
        .find(|l| l.starts_with("Uid:"))
        .is_some_and(|l| l.split_whitespace().nth(1) == Some("0"))
}

#[test]
fn s5_a_cut_network_stops_the_remote_robot_and_it_rejoins_when_restored() {
    let _serial = serial();
    if !is_root() {
        eprintln!("S5 needs root for network namespaces (CI runs as root): not run here");
        return;
    }
    let pid = std::process::id();
    let n = 20 + pid % 200;
    let net = Net { ns: format!("wcs5n{pid}"), host_if: format!("wcs5a{pid}") };
    let peer_if = format!("wcs5b{pid}");
    let (host_ip, agent_ip) = (format!("10.254.{n}.1"), format!("10.254.{n}.2"));
    ip(&["netns", "add", &net.ns]);
    ip(&["link", "add", &net.host_if, "type", "veth", "peer", "name", &peer_if]);
    ip(&["link", "set", &peer_if, "netns", &net.ns]);
    ip(&["addr", "add", &format!("{host_ip}/30"), "dev", &net.host_if]);
    ip(&["link", "set", &net.host_if, "up"]);
    ip(&[
        "netns",
        "exec",
        &net.ns,
        "ip",
        "addr",
        "add",
        &format!("{agent_ip}/30"),
        "dev",
        &peer_if,
    ]);
    ip(&["netns", "exec", &net.ns, "ip", "link", "set", &peer_if, "up"]);
    ip(&["netns", "exec", &net.ns, "ip", "link", "set", "lo", "up"]);
    let port =
        std::net::TcpListener::bind(format!("{host_ip}:0")).unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/{host_ip}:{port}");

    let mut c = Cell::plan("s5");
    // The veth address is not loopback: a test network of this host only, opened without TLS.
    c.start_coordinator(&["--listen", &ep, "--allow-unauthenticated-control"]);
    c.start_agent("r1", &[]);
    let agent = Command::new("ip")
        .args(["netns", "exec", &net.ns, BIN, "agent", "--robot", "r2", "--plan"])
        .arg(&c.plan)
        .args(["--prefix", &format!("{}remote_", c.prefix), "--time-scale", &SCALE.to_string()])
        .args(["--connect", &ep, "--trace"])
        .arg(c.path("trace-r2.csv"))
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(c.path("agent-r2.0.err")).unwrap())
        .spawn()
        .unwrap();
    c.agents.insert("r2".into(), agent);
    c.wait_for("r2's second weld", |e| {
        e.iter()
            .filter(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
            .count()
            >= 2
    });
    let t_cut = now_ns();
    ip(&["link", "set", &net.host_if, "down"]);
    // The link is down once `ip` has returned: no pose of r2 sent later reaches the
    // coordinator, so no lease rests on one.
    let t_down = now_ns();
    c.wait_for("r2 lost", |e| {
        e.iter().any(|x| {
            matches!(&x.event, LogEvent::AgentLost { robot, .. } if robot == "r2")
                && x.wall_ns >= t_cut
        })
    });
    // Keep the link down until both robots have stood for 2 s (past Zenoh's 1 s link lease).
    c.wait_standing(&["r1", "r2"], t_cut, 2_000_000_000, "a robot kept moving with the link cut");
    let t_restore = now_ns();
    ip(&["link", "set", &net.host_if, "up"]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    let at = |ev: &str, from: u64| {
        event_at(&events, ev, "r2", from).unwrap_or_else(|| panic!("no {ev} of r2 after {from}"))
    };
    let lost = at("agent_lost", t_cut);
    let back = at("agent_joined", t_restore);
    let r2_stop = lease_stop(&r2, t_down, t_restore);
    let r1_stood = stopped_at(&r1, t_cut, t_restore).unwrap().saturating_sub(t_cut) as f64 * 1e-6;
    println!(
        "S5: lost after {:.1} ms; r2 standing {:.2} ms after its last pose before the cut (bound {:.2} ms: state {}, tick {:.2} ms; `ip` took {:.1} ms), r1 {r1_stood:.1} ms after the cut; rejoined {:.0} ms after the restore",
        (lost - t_cut) as f64 * 1e-6,
        r2_stop.ms(),
        r2_stop.bound_ns() as f64 * 1e-6,
        r2_stop.state,
        r2_stop.tick_ns as f64 * 1e-6,
        (t_down - t_cut) as f64 * 1e-6,
        (back - t_restore) as f64 * 1e-6
    );
    r2_stop.assert_within("r2");
    assert!(r1_stood <= 250.0, "I2: r1 stood only {r1_stood} ms after the cut");
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S5: oracle's smallest distance {min:.4} m");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    audit.assert_clean(1);
    drop(net);
}
