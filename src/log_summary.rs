//! The run summary from the event log, for when the coordinator could not write its own (it was
//! killed, or crashed): `weldcell run` reads `events.jsonl`, which the coordinator flushes
//! before it tells anyone of an event, and writes `summary.json` from it, marked as written by
//! the launcher after a coordinator failure. What only the coordinator measured (clearances,
//! pose and lease counts, decision times) is absent, not zero.

use std::collections::BTreeMap;

use weldcell_proto::event_log::{LogEvent, parse_log};

/// The summary of the log `text` of a cell whose robots are `robots` (in the plan's order), as
/// JSON; `failure` says what happened to the coordinator. Lines that do not parse are left out
/// (a line the coordinator was writing when it died) and counted.
pub fn from_log(text: &str, robots: &[String], plan: &serde_json::Value, failure: &str) -> String {
    let predicted_cell_time = plan["predicted_cell_time"].as_f64().unwrap_or(f64::NAN);
    // `parse_log` skips a last line without its newline (being written when the coordinator
    // died); a damaged line elsewhere is left out here and counted.
    let (records, unreadable) = match parse_log(text) {
        Ok(r) => (r, 0usize),
        Err(_) => {
            let mut bad = 0;
            let r = text
                .lines()
                .filter(|l| !l.trim().is_empty())
                .filter_map(|l| parse_log(l).map_err(|_| bad += 1).ok())
                .flatten()
                .collect();
            (r, bad)
        }
    };
    let mut welds: BTreeMap<&str, u32> = robots.iter().map(|r| (r.as_str(), 0)).collect();
    let (mut violations, mut waits, mut interrupted, mut lost) = (0u64, 0u64, 0u64, 0u64);
    let mut last_t = 0.0f64;
    let mut ended = false;
    let mut out: BTreeMap<&str, &str> = BTreeMap::new();
    let mut replanned = false;
    for r in &records {
        last_t = last_t.max(r.event.t());
        match &r.event {
            LogEvent::WeldDone { robot, welds: n, .. } => {
                if let Some(w) = welds.get_mut(robot.as_str()) {
                    *w = (*w).max(*n);
                }
            }
            LogEvent::Recovered { welds: w, .. } => {
                for (robot, n) in w {
                    if let Some(x) = welds.get_mut(robot.as_str()) {
                        *x = (*x).max(*n);
                    }
                }
            }
            LogEvent::Violation { .. } => violations += 1,
            LogEvent::WaitStart { .. } => waits += 1,
            LogEvent::WeldInterrupted { .. } => interrupted += 1,
            LogEvent::AgentLost { .. } => lost += 1,
            LogEvent::End { .. } => ended = true,
            LogEvent::RobotOut { robot, why, .. } => {
                out.insert(robot.as_str(), why.as_str());
            }
            LogEvent::Replanned { .. } => replanned = true,
            _ => {}
        }
    }
    // Every task of the plan after its robot's last weld (the plan file is the first plan:
    // after a replan the log's replan records say what moved, and nothing is listed here).
    let not_done: Option<Vec<serde_json::Value>> = (!replanned).then(|| {
        let no_tasks = Vec::new();
        let empty = Vec::new();
        plan["robots"]
            .as_array()
            .unwrap_or(&empty)
            .iter()
            .flat_map(|rp| {
                let robot = rp["robot"].as_str().unwrap_or("");
                let done = welds.get(robot).copied().unwrap_or(0) as usize;
                let why = out
                    .get(robot)
                    .map_or("the run ended first".to_string(), |w| format!("{robot} {w}"));
                let tasks = rp["tasks"].as_array().unwrap_or(&no_tasks);
                tasks.iter().skip(done).map(move |t| {
                    serde_json::json!({ "joint": t["joint"].clone(), "reason": why.clone() })
                })
            })
            .collect()
    });
    serde_json::json!({
        "written_by": "weldcell run, from the event log, after a coordinator failure",
        "coordinator_failure": failure,
        "events": records.len(),
        "unreadable_lines": unreadable,
        "ended": ended,
        "last_event_t_s": last_t,
        "predicted_cell_time_s": predicted_cell_time,
        "welds": robots.iter().map(|r| welds.get(r.as_str()).copied().unwrap_or(0)).collect::<Vec<_>>(),
        "waits": waits,
        "welds_interrupted": interrupted,
        "violations": violations,
        "agents_lost": lost,
        "welds_not_done": not_done,
    })
    .to_string()
}

#[cfg(test)]
mod tests {
    use super::from_log;

    /// Welds are the last count per robot (a recovery's included), episodes and waits are
    /// counted, and a half-written last line is left out, not an error.
    #[test]
    fn the_summary_counts_the_log_and_leaves_a_torn_line_out() {
        let log = concat!(
            r#"{"event":"weld_done","t":1.0,"robot":"r1","welds":1,"seq":1,"wall_ns":1}"#,
            "\n",
            r#"{"event":"wait_start","t":1.5,"robot":"r2","for":"r1","clearance_m":0.4,"reason":"closing","remaining_s":9.0,"other_remaining_s":8.0,"seq":2,"wall_ns":2}"#,
            "\n",
            r#"{"event":"weld_done","t":2.0,"robot":"r1","welds":2,"seq":3,"wall_ns":3}"#,
            "\n",
            r#"{"event":"weld_done","t":2.5,"robot":"r2","welds":1,"seq":4,"wall_ns":4}"#,
            "\n",
            r#"{"event":"weld_done","t":3.0,"robot":"r2","we"#,
        );
        let robots = ["r1".to_string(), "r2".to_string()];
        let plan = serde_json::json!({
            "predicted_cell_time": 20.0,
            "robots": [
                { "robot": "r1", "tasks": [{ "joint": "1" }, { "joint": "2" }, { "joint": "3" }] },
                { "robot": "r2", "tasks": [{ "joint": "4" }] },
            ],
        });
        let v: serde_json::Value =
            serde_json::from_str(&from_log(log, &robots, &plan, "signal 9")).unwrap();
        assert_eq!(v["predicted_cell_time_s"], 20.0);
        // r1's third weld is the one not done.
        assert_eq!(
            v["welds_not_done"],
            serde_json::json!([{ "joint": "3", "reason": "the run ended first" }]),
            "{v}"
        );
        assert_eq!(v["welds"], serde_json::json!([2, 1]), "{v}");
        assert_eq!(v["waits"], 1);
        assert_eq!(v["events"], 4);
        assert_eq!(v["unreadable_lines"], 0);
        assert_eq!(v["ended"], false);
        assert_eq!(v["coordinator_failure"], "signal 9");
        assert!(v["written_by"].as_str().unwrap().contains("coordinator failure"));
    }
}
