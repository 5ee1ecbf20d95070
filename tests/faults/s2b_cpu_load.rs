//! **S2b — the cell beside twice as many CPU hogs as the machine has cores.** `sh` busy loops,
//! one process each, start before the cell and are killed after it; every process of the cell
//! runs at normal priority, as on a machine that builds or runs a client beside the cell.
//!
//! Proves: no false stop — no robot is judged lost while every agent lives: the loss timeout
//! (100 ms wall at the scenarios' time scale) lies above the longest gap between two poses of
//! a robot that a loaded scheduler makes (the summary's `longest_pose_gap_s`, printed beside
//! it) — and under the load the cell stays safe and complete: every weld once (I3), the
//! oracle agrees (I1), no violation, every process exits 0 with nothing of the prefix left but
//! its node counter (I4).

use std::process::{Child, Command, Stdio};

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

/// Busy loops, killed when dropped (also when the scenario fails).
struct Hogs(Vec<Child>);

impl Drop for Hogs {
    fn drop(&mut self) {
        for h in &mut self.0 {
            let _ = h.kill();
            let _ = h.wait();
        }
    }
}

#[test]
fn s2b_beside_twice_as_many_cpu_hogs_as_cores_no_agent_is_judged_lost() {
    let _serial = serial();
    let mut c = Cell::plan("s2b");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let hogs = Hogs(
        (0..2 * cores)
            .map(|_| {
                Command::new("sh")
                    .args(["-c", "while :; do :; done"])
                    .stdin(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect(),
    );
    c.start();
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    drop(hogs);
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    let gap = summary["longest_pose_gap_s"].as_f64().unwrap();
    let loss = summary["loss_timeout_s"].as_f64().unwrap();
    println!(
        "S2b: {} hogs on {cores} cores: longest pose gap {:.1} ms wall, loss timeout {:.0} ms wall, cell time {:.2} s (plan {:.2} s)",
        2 * cores,
        gap / SCALE * 1e3,
        loss / SCALE * 1e3,
        summary["cell_time_s"].as_f64().unwrap(),
        summary["predicted_cell_time_s"].as_f64().unwrap()
    );
    let lost: Vec<_> =
        events.iter().filter(|x| matches!(x.event, LogEvent::AgentLost { .. })).collect();
    assert!(lost.is_empty(), "a live agent judged lost under load: {lost:?}");
    assert_eq!(summary["agents_lost"], 0);
    assert!(gap < loss, "the longest pose gap {gap} s reached the loss timeout {loss} s");
    assert_eq!(summary["violations"], 0);
    let r1 = trace(&dir.path().join("trace-r1.csv"));
    let r2 = trace(&dir.path().join("trace-r2.csv"));
    let tasks = tasks(&plan);
    check_i3(&r1, &plan, "r1", tasks["r1"]);
    check_i3(&r2, &plan, "r2", tasks["r2"]);
    assert_eq!(summary["welds"], serde_json::json!([tasks["r1"], tasks["r2"]]));
    let min = check_i1(&Oracle::new().timeline(&r1, &r2), &events, 100_000_000);
    println!("S2b: oracle's smallest distance {min:.4} m");
    assert_eq!(codes, vec![Some(0), Some(0), Some(0)], "I4: every process exits cleanly");
    audit.assert_clean(1);
}
