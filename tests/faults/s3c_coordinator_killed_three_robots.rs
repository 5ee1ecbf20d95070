//! **S3c — the coordinator of the three-robot cell killed (SIGKILL) mid-run, then restarted.**
//! The scenario of S3 on `cells/three-robot`, with its planned waits (zones passed one robot at
//! a time). The coordinator is killed once two robots have welded.
//!
//! Proves, for each of the three robots: with no coordinator it stops when its lease runs out
//! (I2 on its own trace, the bound of S3: one lease plus the tick's recorded interval after its
//! last pose before the coordinator was reaped, plus the trace's recording slack; a robot held
//! at that moment stood already). The restarted coordinator recovers every robot's welds from
//! the event log (`recovered`, event numbers continue), puts the plan's gates in force again
//! and finishes the cell: every weld of the plan done once (I3 on each trace; no `weld_done`
//! repeats a recovered count), the oracle finds no moment of any pair under d_safe outside a
//! logged violation, and the log has none (I1, every pair); the killed coordinator is
//! reported by its signal, every other process exits 0, and iceoryx2 leaves only the node
//! counter (I4).

use crate::harness::*;
use crate::oracle::*;
use weldcell_proto::event_log::LogEvent;

#[test]
fn s3c_in_a_three_robot_cell_no_coordinator_stops_every_robot_and_a_restart_finishes() {
    let _serial = serial();
    let (path, model) = three_robot_cell();
    let robots = ["r1", "r2", "r3"];
    let mut c = Cell::plan_cell("s3c", Some(path));
    c.start_coordinator(&[]);
    for r in robots {
        c.start_agent(r, &[]);
    }
    // Two robots at work (the zones hold the third at its start for a while).
    c.wait_for("welds by two robots", |e| {
        let by = |r: &str| {
            e.iter().any(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == r))
        };
        robots.iter().filter(|r| by(r)).count() >= 2
    });
    let mut coord = c.coordinator.take().unwrap();
    coord.kill().unwrap(); // SIGKILL
    let killed = coord.wait().unwrap();
    let t_dead = now_ns();
    c.wait_standing(&robots, t_dead, 300_000_000, "a robot kept moving without a coordinator");
    let t_restart = now_ns();
    let before = c.events();
    let prior: Vec<u32> = robots.iter().map(|r| last_welds(&before, r)).collect();
    c.start_coordinator(&[]);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let events = c.events();
    let plan = c.plan.clone();
    let (codes, audit, dir) = c.finish();
    let traces: Vec<Vec<Tick>> =
        robots.iter().map(|r| trace(&dir.path().join(format!("trace-{r}.csv")))).collect();
    for (r, t) in robots.iter().zip(&traces) {
        let s = lease_stop(t, t_dead, t_restart);
        println!(
            "S3c: {r} stood {:.2} ms after its last pose before the kill (bound {:.2} ms, state {})",
            s.ms(),
            s.bound_ns() as f64 * 1e-6,
            s.state
        );
        s.assert_within(r);
    }
    let rec = events
        .iter()
        .find(|x| matches!(x.event, LogEvent::Recovered { .. }))
        .expect("a recovered event");
    let LogEvent::Recovered { welds, .. } = &rec.event else { unreachable!() };
    for (r, w) in robots.iter().zip(&prior) {
        assert_eq!(welds[*r], *w, "{r}'s welds recovered");
    }
    let seqs: Vec<u64> = events.iter().map(|x| x.seq).collect();
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "event numbers continue: {seqs:?}");
    for x in events.iter().filter(|x| x.seq > rec.seq) {
        if let LogEvent::WeldDone { robot, welds, .. } = &x.event {
            let k = robots.iter().position(|r| r == robot).unwrap();
            assert!(*welds > prior[k], "I3: a weld counted twice: {x:?}");
        }
    }
    assert!(
        !events.iter().any(|x| matches!(x.event, LogEvent::Violation { .. })),
        "violations logged"
    );
    let tasks = tasks(&plan);
    for (r, t) in robots.iter().zip(&traces) {
        check_i3(t, &plan, r, tasks[*r]);
    }
    let oracle = Oracle::of(model);
    let mut min = f64::INFINITY;
    for (a, b) in [(0usize, 1usize), (0, 2), (1, 2)] {
        let timeline = oracle.pair_timeline((a, &traces[a]), (b, &traces[b]));
        min = min.min(check_i1(&timeline, &events, 100_000_000));
    }
    println!("S3c: welds before the kill {prior:?}; smallest distance of any pair {min:.3} m");
    assert_eq!(killed.code(), None, "the killed coordinator is reported by its signal");
    assert_eq!(codes, vec![Some(0); 4], "the new coordinator and the three agents");
    audit.assert_clean(1);
}
