//! **S12 — a plan of the previous version arrives after the replan.** S10's run (r1 lost past
//! half its work, r2 takes over on plan version 2); once r2 welds on version 2, the plan of
//! version 1 is published three times on the cell's plan service, as a replayed or delayed
//! plan message would come.
//!
//! Proves: r2 refuses each (its report counts 3 plans refused, it ends on plan version 2), it
//! never moves on the old plan — the run satisfies every invariant of S10 (every joint welded
//! once or reported not done, I1 with the frozen r1, I3 from the joint angles, I4).

use crate::harness::*;
use crate::s10_robot_lost_replan::{check_takeover, start_with_r1_lost};
use weldcell_proto::event_log::LogEvent;

#[test]
fn s12_a_plan_of_the_previous_version_after_the_replan_is_refused_and_counted() {
    let _serial = serial();
    let c = start_with_r1_lost("s12");
    c.wait_for("a weld of r2 on plan version 2", |e| {
        let Some(k) = e.iter().position(|x| matches!(x.event, LogEvent::Replanned { .. })) else {
            return false;
        };
        e[k..].iter().any(|x| matches!(&x.event, LogEvent::WeldDone { robot, .. } if robot == "r2"))
    });
    let old = std::fs::read(&c.plan).unwrap();
    let node = weldcell_transport::ice::node("s12_replay", &c.prefix).unwrap();
    let publisher = weldcell_transport::ice::plan_publisher(&node, "default", old.len()).unwrap();
    for _ in 0..3 {
        weldcell_transport::ice::publish_plan(&publisher, &old).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    drop(publisher);
    drop(node);
    c.wait_for("the end", |e| e.iter().any(|x| matches!(x.event, LogEvent::End { .. })));
    let dir = check_takeover(c);
    let err: String = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("agent-r2."))
        .map(|e| std::fs::read_to_string(e.path()).unwrap())
        .collect();
    assert!(
        err.contains("ended on plan version 2: 1 plan(s) taken over, 3 refused"),
        "r2's report: {err}"
    );
    assert!(err.contains("older than version 2 followed"), "r2's log: {err}");
}
