//! **S8 — an agent that reports an impossible pose, or claims the other robot's id**, over
//! iceoryx2: r2's agent, after its third weld, reports joint 1 a radian off for 50 ticks (its
//! true motion is unchanged: the trace records the truth); r1's agent, after its third weld,
//! also sends 50 poses claiming to be r2 on its own service. Again over Zenoh: r2 remote
//! (its own iceoryx2 prefix) claims to be r1 on its own key — the coordinator routes Zenoh
//! poses by key and rejects a sample whose id differs — while r1, local, reports the jump.
//!
//! Proves: the impossible poses are rejected (joint speed over its limit on the agent's own
//! clock), counted, raise one `untrusted` event per episode, and do not advance the jumper's
//! sequence, so its genuine poses are trusted again; the claims are rejected by the service/id check and
//! counted as corrupt. The counts are exact: `corrupt` = the 50 claims (`FAULT_TICKS`, one per
//! tick; one session per robot, in order, no other fault), and `rejected` = the oracle's count
//! of the jumper's reported poses the plausibility rule rejects, replayed on its true
//! trajectory. On time, the 50 forged poses span 0.300–0.307 s of the agent's clock, under the
//! 0.318 s a radian takes at 1.2 × joint 1's 150 °/s: 50 rejected, one untrusted episode (seven
//! runs of eight). Once (over Zenoh) the jumper's forged ticks spread over 0.456 s: its late
//! forged poses were plausible and accepted, the jump back rejected in turn — 82 rejected in two
//! episodes, the coordinator's count equal to the oracle's. A range (≥ 50) would hide which.
//!
//! I2: while untrusted the jumper counts as silent; it is lost one deadline (10 ms wall) after
//! its last accepted pose — a detected fault, not the loss timeout of a silence — (measured
//! 8.9–9.2 ms after the `untrusted` event) and the other robot
//! is held until the jumper is trusted again (bound 250 ms wall after the `untrusted` event, on
//! its own trace, as in S1, S2, S7; measured 26.9–29.0 ms, both variants). The jumper itself stands
//! within one deadline plus one lease of its last accepted pose, plus the tick that sees it and
//! the trace allowance (bound 22.5 ms: the core answers its untrusted poses with Go until the
//! deadline, not only one lease; measured 10.1–12.0 ms, by its lease or by the Stop that came
//! with `agent_lost`). The cell finishes with every weld once (I3), no violation, the oracle
//! agrees (I1), every process exits 0 and nothing of the prefix is left but its node counter
//! (I4).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s8_impossible_poses_and_claims_of_another_id_are_rejected_and_counted() {
    let _serial = serial();
    let mut c = Cell::plan("s8");
    c.start_coordinator(&[]);
    c.start_agent("r1", &["--fault", "claim-other-id"]);
    c.start_agent("r2", &["--fault", "report-jump"]);
    check(c, "r2", "r1");
}

#[test]
fn s8_over_zenoh_the_same_is_rejected_and_counted() {
    let _serial = serial();
    let mut c = Cell::plan("s8z");
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let own = format!("{}remote_", c.prefix);
    c.start_coordinator(&["--listen", &ep]);
    c.start_agent("r1", &["--fault", "report-jump"]);
    c.start_agent("r2", &["--fault", "claim-other-id", "--connect", &ep, "--prefix", &own]);
    check(c, "r1", "r2");
}

/// The checks: `jumper`'s impossible poses, `claimer`'s claims.
fn check(c: Cell, jumper: &str, claimer: &str) {
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("summary.json")).unwrap_or_else(|e| {
            let err: Vec<String> = std::fs::read_dir(dir.path())
                .unwrap()
                .flatten()
                .filter(|f| f.file_name().to_string_lossy().ends_with(".err"))
                .map(|f| std::fs::read_to_string(f.path()).unwrap_or_default())
                .collect();
            let lines: Vec<String> = events
                .iter()
                .filter(|x| !matches!(x.event, LogEvent::WeldDone { .. }))
                .map(|x| serde_json::to_string(x).unwrap())
                .collect();
            panic!("no summary ({e}): {err:?}\n{}", lines.join("\n"))
        }),
    )
    .unwrap();
    println!("S8: summary {summary}");
    let traces: std::collections::HashMap<&str, Vec<Tick>> = [jumper, claimer]
        .into_iter()
        .map(|r| (r, trace(&dir.path().join(format!("trace-{r}.csv")))))
        .collect();
    // The forged ticks: each agent's first FAULT_TICKS ticks with three welds done (the
    // agent writes its trace line, then sends that tick's poses; one pose per tick).
    let n = weldcell_robot_agents::FAULT_TICKS as usize;
    let forged = |r: &str| {
        let t = &traces[r];
        let first = t.iter().position(|x| x.welds >= 3).expect("three welds");
        assert!(t.len() >= first + n, "{r} traced the whole fault");
        first
    };
    let fj = forged(jumper);
    forged(claimer);
    // The oracle's count of the rejections: the design's plausibility rule (no joint further
    // from the last accepted pose than its speed limit, with the coordinator's tolerance, lets
    // it go in the time between, on the agent's own clock) applied to what the jumper reported
    // — its true trajectory, joint 1 one radian off on the forged ticks — from the last genuine
    // pose before the fault until its stream is accepted again. With the agent on time its 50
    // forged poses span 0.300 s of its clock, and a radian needs 0.318 s at 1.2 × 150 °/s: all
    // 50 are rejected, in one untrusted episode, and the next genuine one passes. (An agent
    // descheduled past that would make its last forged poses plausible — a jump within the
    // speed limit cannot be told from motion — and the oracle counts that too.)
    let jr = cell().robots.iter().position(|x| x.id == jumper).unwrap();
    let limits = &cell().robots[jr].chain.limits;
    let tol = weldcell_safety::SPEED_TOLERANCE;
    let t = &traces[jumper];
    let (mut last, mut rejected, mut episodes, mut open) =
        ((t[fj - 1].t, t[fj - 1].q), 0, 0, false);
    for (i, x) in t[fj..].iter().enumerate() {
        let mut q = x.q;
        if i < n {
            q[0] += 1.0;
        }
        let dt = (x.t - last.0).max(0.0);
        let impossible = (0..6).any(|j| {
            let dq = (q[j] - last.1[j]).abs();
            dq > 1e-6 && dq > limits[j].velocity * tol * dt + 1e-4
        });
        if impossible {
            rejected += 1;
            episodes += usize::from(!open);
            open = true;
        } else {
            last = (x.t, q);
            open = false;
            if i >= n {
                break;
            }
        }
    }
    println!(
        "S8: the forged poses spanned {:.3} s of {jumper}'s clock; the oracle predicts {rejected} rejected in {episodes} episode(s)",
        t[fj + n - 1].t - t[fj - 1].t
    );
    // Exact: nothing else is rejected or corrupt in this run (one session per robot, poses
    // in order on each transport, no clock fault), so the counts are the faults' own: every
    // claim corrupt, every rejection the oracle's.
    assert_eq!(
        summary["corrupt"].as_u64(),
        Some(n as u64),
        "the claims, counted as corrupt: {summary}"
    );
    assert_eq!(
        summary["rejected"].as_u64(),
        Some(rejected),
        "the impossible poses, rejected: {summary}"
    );
    let untrusted: Vec<_> =
        events.iter().filter(|x| matches!(x.event, LogEvent::Untrusted { .. })).collect();
    assert!(
        untrusted.iter().any(|x| matches!(
            &x.event,
            LogEvent::Untrusted { robot, reason, .. } if robot == jumper && reason == "impossible_motion"
        )),
        "{untrusted:?}"
    );
    assert_eq!(untrusted.len(), episodes, "one untrusted event per episode: {untrusted:?}");
    assert!(
        !untrusted.iter().any(|x| x.event.robot() == Some(claimer)),
        "{claimer}'s genuine poses stay trusted"
    );
    // I2: from the untrusted event the jumper counts as silent; the claimer, the robot it
    // could endanger, is held until the jumper's genuine poses are trusted again
    // (`agent_joined`), measured on the claimer's own trace; the jumper itself stands by its
    // lease (its last accepted pose: the tick before the first forged one).
    let t_u = untrusted[0].wall_ns;
    let lost = event_at(&events, "agent_lost", jumper, t_u).expect("the jumper lost");
    let back = event_at(&events, "agent_joined", jumper, lost).expect("the jumper trusted again");
    let held = stopped_at(&traces[claimer], t_u, back).unwrap().saturating_sub(t_u) as f64 * 1e-6;
    let own = lease_stop(&traces[jumper], traces[jumper][fj - 1].wall_ns, back);
    println!(
        "S8: {jumper} untrusted, lost {:.1} ms later, trusted again {:.1} ms later; {claimer} standing {held:.2} ms after the untrusted event; {jumper} standing {:.2} ms after its last genuine pose (state {}, tick {:.2} ms)",
        (lost - t_u) as f64 * 1e-6,
        (back - t_u) as f64 * 1e-6,
        own.ms(),
        own.state,
        own.tick_ns as f64 * 1e-6
    );
    assert!(held <= 250.0, "I2: {claimer} stood only {held} ms after {jumper} was untrusted");
    // The core still answers an untrusted pose with a Go (tied to that pose's time) until the
    // deadline after the last accepted one makes the robot lost and sends Stop: so the jumper
    // may move one deadline (30 ms of cell time, 10 ms wall) plus one lease past its last
    // accepted pose, seen a tick later — not just one lease.
    assert!(
        own.stop_ns
            <= own.basis_ns + DEADLINE_WALL_NS + LEASE_WALL_NS + own.tick_ns + TRACE_SLACK_NS,
        "I2: {jumper} moved {:.2} ms past its last accepted pose: {own:?}",
        own.ms()
    );
    assert_eq!(summary["violations"], 0);
    let tasks = tasks(&plan);
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    let (r1, r2) = (&traces["r1"], &traces["r2"]);
    check_i3(r1, &plan, "r1", tasks["r1"]);
    check_i3(r2, &plan, "r2", tasks["r2"]);
    let min = check_i1(&Oracle::new().timeline(r1, r2), &events, 100_000_000);
    println!("S8: oracle's smallest distance {min:.4} m");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)]);
    audit.assert_clean(1);
}
