//! `weldcell replan` end to end: a cell planned, one robot lost halfway through its work, the
//! rest replanned for the robots still working from where they stand; bad requests refused.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use weldcell_model::Cell;
use weldcell_planner::simulate::{SIM_DT, replay};
use weldcell_planner::speed_bounds::SpeedBounds;
use weldcell_proto::Plan;
use weldcell_proto::replan::{ReplanRequest, RobotNow, Standing};
use weldcell_safety::{Config, Timeline};

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

/// `weldcell plan` of `cell` (None: the embedded one) into `dir`, its move store there too.
fn plan(dir: &Path, cell: Option<&Path>) -> (Cell, Plan, PathBuf) {
    let out = dir.join("plan.json");
    let mut c = Command::new(BIN);
    c.args(["plan", "--out"]).arg(&out).arg("--cache").arg(dir.join("cache"));
    if let Some(cell) = cell {
        c.arg(cell);
    }
    let o = c.output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let cell = match cell {
        Some(p) => Cell::load(p).unwrap(),
        None => Cell::load_default().unwrap(),
    };
    let plan = Plan::decode(&std::fs::read(&out).unwrap(), &cell.hash).unwrap();
    (cell, plan, out)
}

/// The cell at `at` of its predicted time, as the plan runs under the coordinator's core
/// (the planner's simulation): each robot's last pose by then, the robot `lost` lost there.
fn request(cell: &Cell, plan: &Plan, lost: &str, at: f64) -> ReplanRequest {
    let ix = weldcell_safety::gates::robot_indices(cell, plan).unwrap();
    let gates = weldcell_safety::gates::gates_of_plan(cell, plan, &ix);
    let cfg = Config { judge_workpiece: false, ..Config::for_cell(cell) };
    let until = at * plan.predicted_cell_time;
    let mut last: HashMap<usize, ([f64; 6], f64)> = HashMap::new();
    replay(cell, plan, &ix, &gates, cfg, SIM_DT, &SpeedBounds::default(), &mut |d| {
        if d.pose.t <= until {
            last.insert(d.robot, (d.pose.q, d.pose.progress));
        }
    });
    let robots = plan
        .robots
        .iter()
        .zip(&ix)
        .map(|(rp, r)| {
            let (q, progress) = last[r];
            let lost = rp.robot == lost;
            RobotNow {
                robot: rp.robot.clone(),
                status: if lost { Standing::Lost } else { Standing::Working },
                q,
                progress,
                speed: if lost { 0.3 } else { 0.0 },
            }
        })
        .collect();
    ReplanRequest {
        cell_hash: cell.hash.clone(),
        plan_version: plan.version,
        reason: format!("{lost} lost at {until:.1} s"),
        robots,
    }
}

/// `weldcell replan` of `plan` after `req` into `out`.
fn replan(dir: &Path, cell: Option<&Path>, plan: &Path, req: &ReplanRequest, out: &Path) -> Output {
    let rq = dir.join(format!("request-{}.json", out.file_name().unwrap().to_string_lossy()));
    std::fs::write(&rq, req.encode()).unwrap();
    let mut c = Command::new(BIN);
    c.arg("replan").arg("--plan").arg(plan).arg("--request").arg(&rq).arg("--out").arg(out);
    c.arg("--cache").arg(dir.join("cache")).arg("--json");
    if let Some(cell) = cell {
        c.arg(cell);
    }
    c.output().unwrap()
}

/// Joints done under `plan` by `req`: each robot's welds whose dwell ended by its progress,
/// and a working robot's weld begun (it finishes in place).
fn done(cell: &Cell, plan: &Plan, req: &ReplanRequest) -> Vec<String> {
    let mut out = Vec::new();
    for rp in &plan.robots {
        let r = cell.robots.iter().position(|x| x.id == rp.robot).unwrap();
        let x = req.robots.iter().find(|x| x.robot == rp.robot).unwrap();
        let line = Timeline::new(cell, r, rp, plan.time_model);
        for (t, (a, e)) in rp.tasks.iter().zip(line.weld_dwells()) {
            let begun = x.progress > a + 1e-9 && x.status == Standing::Working;
            if e <= x.progress + 1e-6 || begun {
                out.push(t.joint.clone());
            }
        }
    }
    out.sort();
    out
}

/// The checks of a replan of `old` after `req` (robot `lost` lost): the plan check, the
/// version, the frozen robot, the starts, every joint once, the simulation.
fn check_replan(cell: &Cell, old: &Plan, req: &ReplanRequest, lost: &str, new_file: &Path) {
    let new = Plan::decode(&std::fs::read(new_file).unwrap(), &cell.hash).unwrap();
    weldcell_safety::check_plan(cell, &new).unwrap();
    assert_eq!(new.version, old.version + 1);
    let frozen: Vec<&str> = new.frozen.iter().map(|f| f.robot.as_str()).collect();
    assert_eq!(frozen, [lost]);
    let lost_now = req.robots.iter().find(|x| x.robot == lost).unwrap();
    assert_eq!(new.frozen[0].q, lost_now.q);
    assert_eq!(new.frozen[0].why, "lost");
    for rp in &new.robots {
        let x = req.robots.iter().find(|x| x.robot == rp.robot).unwrap();
        assert_eq!(rp.start, x.q, "{} starts where it stands", rp.robot);
        if rp.robot == lost {
            assert!(rp.tasks.is_empty() && rp.end.is_empty(), "the lost robot's part is empty");
            continue;
        }
        let first = rp.tasks.first().map(|t| &t.path[0]).or(rp.end.first());
        if let Some(w) = first {
            assert_eq!(w.q, x.q, "{}'s first waypoint is exactly where it stands", rp.robot);
        }
    }
    // Every joint exactly once: welded in the new plan, or left out with a reason (the ones
    // done before as `welded`).
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for t in new.robots.iter().flat_map(|r| &r.tasks) {
        *seen.entry(t.joint.as_str()).or_default() += 1;
    }
    for l in &new.left_out {
        assert!(!l.reason.is_empty(), "joint {} left out without a reason", l.joint);
        *seen.entry(l.joint.as_str()).or_default() += 1;
    }
    for j in &cell.joints {
        assert_eq!(seen.get(j.id.as_str()), Some(&1), "joint {} once: {:?}", j.id, new.left_out);
    }
    let mut welded: Vec<String> =
        new.left_out.iter().filter(|l| l.reason == "welded").map(|l| l.joint.clone()).collect();
    welded.sort();
    assert_eq!(welded, done(cell, old, req), "the welds done before are the welded ones");
    let p = weldcell_planner::simulate::simulate_file(cell, &new).unwrap();
    assert_eq!(p.violations, 0, "{p:?}");
    assert!(!p.deadlock && p.cell_time.is_finite(), "{p:?}");
    assert!((new.predicted_cell_time - p.cell_time).abs() < 1e-9);
}

/// The default cell, r1 lost halfway through the run: r2 takes what it reaches from where it stands;
/// requests that do not fit are refused with exit 2 and no plan written.
#[test]
fn the_default_cell_replans_with_r1_lost_halfway() {
    let dir = tempfile::tempdir().unwrap();
    let (cell, old, old_file) = plan(dir.path(), None);
    let req = request(&cell, &old, "r1", 0.5);
    let out = dir.path().join("replan.json");
    let o = replan(dir.path(), None, &old_file, &req, &out);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    eprintln!("replan: {}", serde_json::to_string_pretty(&v).unwrap());
    assert_eq!(v["version"], 2);
    assert!(v["timing_s"]["total"].as_f64().unwrap() > 0.0);
    check_replan(&cell, &old, &req, "r1", &out);
    let new = Plan::decode(&std::fs::read(&out).unwrap(), &cell.hash).unwrap();
    let moved = v["moved"].as_array().unwrap();
    let r2_tasks = new.robots.iter().find(|r| r.robot == "r2").unwrap().tasks.len();
    assert!(r2_tasks > 0, "r2 has welds left");
    for m in moved {
        assert_eq!((m["from"].as_str(), m["to"].as_str()), (Some("r1"), Some("r2")));
    }

    // The new plan replans again: r2 lost too would leave nobody; r2 working at its start.
    let again = ReplanRequest {
        plan_version: 2,
        robots: new
            .robots
            .iter()
            .map(|rp| {
                let f = new.frozen.iter().find(|f| f.robot == rp.robot);
                RobotNow {
                    robot: rp.robot.clone(),
                    status: if f.is_some() { Standing::Lost } else { Standing::Working },
                    q: f.map_or(rp.start, |f| f.q),
                    progress: 0.0,
                    speed: f.map_or(0.0, |f| f.speed),
                }
            })
            .collect(),
        ..req.clone()
    };
    let out3 = dir.path().join("replan3.json");
    let o = replan(dir.path(), None, &out, &again, &out3);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let v3 = Plan::decode(&std::fs::read(&out3).unwrap(), &cell.hash).unwrap();
    assert_eq!(v3.version, 3);
    weldcell_safety::check_plan(&cell, &v3).unwrap();

    // Bad requests: exit 2, the file and what is wrong named, nothing written.
    let refused = |req: &ReplanRequest, name: &str, says: &str| {
        let out = dir.path().join(name);
        let o = replan(dir.path(), None, &old_file, req, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains("request-"), "{name}: names the request file: {err}");
        assert!(err.contains(says), "{name}: {err}");
        assert!(!out.exists(), "{name}: nothing written");
    };
    refused(&ReplanRequest { plan_version: 5, ..req.clone() }, "v5.json", "version 5");
    let mut other = req.clone();
    other.cell_hash = "0".repeat(64);
    refused(&other, "other.json", "hash");
    let mut unknown = req.clone();
    unknown.robots[1].robot = "r9".into();
    refused(&unknown, "unknown.json", "r9");
    let mut nobody = req.clone();
    nobody.robots.iter_mut().for_each(|x| x.status = Standing::Retired);
    refused(&nobody, "nobody.json", "no robot is working");
    let mut astray = req.clone();
    astray.robots[1].q[0] += 0.5;
    refused(&astray, "astray.json", "from where its plan puts it");
}

/// The three-robot cell, its middle robot lost at 40 % of the run: the others take over its
/// welds they can reach, clear of it.
#[test]
fn the_three_robot_cell_replans_with_one_lost() {
    let dir = tempfile::tempdir().unwrap();
    let cell_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/three-robot");
    let (cell, old, old_file) = plan(dir.path(), Some(&cell_dir));
    let lost = cell.robots[1].id.clone();
    let req = request(&cell, &old, &lost, 0.4);
    let out = dir.path().join("replan.json");
    let o = replan(dir.path(), Some(&cell_dir), &old_file, &req, &out);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    eprintln!("replan: {}", String::from_utf8_lossy(&o.stdout));
    check_replan(&cell, &old, &req, &lost, &out);
}

/// The default cell, r2 lost while r1 stands at the end of a weld (a weld in progress burns
/// to its end before the replan), at each of r1's welds in turn: r1's new part leaves the joint
/// along its approach line reported at the joint, and every configuration it reports as an
/// air move — a reversal dwell before the way out included — keeps the whole arm and gun,
/// torch tip included, `d_ws` from the part, as the core judges an air move.
#[test]
fn a_robot_standing_at_a_finished_weld_leaves_it_at_the_joint() {
    use weldcell_model::clearance::{WorkpieceParts, robot_workpiece};
    use weldcell_proto::wire::MotionState;
    let dir = tempfile::tempdir().unwrap();
    let (cell, old, old_file) = plan(dir.path(), None);
    let ix = weldcell_safety::gates::robot_indices(&cell, &old).unwrap();
    let gates = weldcell_safety::gates::gates_of_plan(&cell, &old, &ix);
    let cfg = Config { judge_workpiece: false, ..Config::for_cell(&cell) };
    let (k1, k2) = (
        old.robots.iter().position(|r| r.robot == "r1").unwrap(),
        old.robots.iter().position(|r| r.robot == "r2").unwrap(),
    );
    let (r1, r2) = (ix[k1], ix[k2]);
    let line = Timeline::new(&cell, r1, &old.robots[k1], old.time_model);
    let ends: Vec<f64> = line.weld_dwells().iter().map(|&(_, e)| e).collect();
    assert!(ends.len() >= 5, "r1 welds enough joints to try: {}", ends.len());
    // r2's last pose by the time r1's progress first reaches each weld's end.
    let mut r1_progress = 0.0;
    let mut r2_at: Vec<Option<([f64; 6], f64)>> = vec![None; ends.len()];
    replay(&cell, &old, &ix, &gates, cfg, SIM_DT, &SpeedBounds::default(), &mut |d| {
        if d.robot == r1 {
            r1_progress = d.pose.progress;
        } else if d.robot == r2 {
            for (i, &e) in ends.iter().enumerate() {
                if r1_progress < e {
                    r2_at[i] = Some((d.pose.q, d.pose.progress));
                }
            }
        }
    });
    let d_ws = cell.process.d_ws;
    let mut lead_ins = 0;
    for (i, &e) in ends.iter().enumerate() {
        let (q2, p2) = r2_at[i].unwrap_or((old.robots[k2].start, 0.0));
        let now = |robot: &str, status, q, progress| RobotNow {
            robot: robot.to_string(),
            status,
            q,
            progress,
            speed: 0.0,
        };
        let req = ReplanRequest {
            cell_hash: cell.hash.clone(),
            plan_version: old.version,
            reason: format!("r2 lost while r1 stands at the end of weld {i}"),
            robots: vec![
                now("r1", Standing::Working, line.at(e).0, e),
                now("r2", Standing::Lost, q2, p2),
            ],
        };
        let out = dir.path().join(format!("at-weld-{i}.json"));
        let o = replan(dir.path(), None, &old_file, &req, &out);
        if o.status.code() == Some(2) {
            // r1 may have nothing left it can reach clear of r2 where r2 stands.
            continue;
        }
        assert_eq!(o.status.code(), Some(0), "{i}: {}", String::from_utf8_lossy(&o.stderr));
        let new = Plan::decode(&std::fs::read(&out).unwrap(), &cell.hash).unwrap();
        weldcell_safety::check_plan(&cell, &new).unwrap();
        let rp = new.robots.iter().find(|r| r.robot == "r1").unwrap();
        if rp.tasks.is_empty() && rp.end.is_empty() {
            continue;
        }
        assert!(rp.lead_in >= 2, "{i}: r1 stands at a joint, its part begins with a lead-in");
        lead_ins += 1;
        // The same part without its lead-in would leave the joint as an air move: refused.
        let mut bare = new.clone();
        bare.robots.iter_mut().filter(|r| r.robot == "r1").for_each(|r| r.lead_in = 0);
        let e = weldcell_safety::check_plan(&cell, &bare).unwrap_err().to_string();
        assert!(e.contains("'r1'") && e.contains("an air move comes"), "{i}: {e}");
        let nl = Timeline::new(&cell, r1, rp, new.time_model);
        assert_eq!(nl.at(0.0).1, MotionState::AtJoint, "{i}: at the joint from the start");
        let mut t = 0.0;
        while t <= nl.total() {
            let (q, state) = nl.at(t);
            if state == MotionState::Moving {
                let robot = &cell.robots[r1];
                let d = robot_workpiece(
                    robot,
                    &robot.posed(&q),
                    &cell.workpiece,
                    WorkpieceParts::All,
                    1.0,
                )
                .map_or(f64::INFINITY, |c| c.distance);
                assert!(
                    d >= d_ws,
                    "{i}: at {t:.2} s into its new part, in the air {:.1} mm from the part",
                    d * 1e3
                );
            }
            t += 0.01;
        }
    }
    assert!(lead_ins >= ends.len() / 2, "most weld ends replanned: {lead_ins} of {}", ends.len());
}
