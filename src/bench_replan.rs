//! `weldcell bench replan`: how long the cell stands when a robot is lost. The cell is planned
//! once (its move store warm, as in production after the first plan); then, per fraction and
//! run, the coordinator (`--on-loss replan`) and one agent per robot start as processes over
//! iceoryx2, and the first robot's agent is SIGKILLed once its planned work done reaches the
//! fraction (read from the coordinator's status). From the event log, the summary and the
//! survivors' traces: detection (kill → `agent_lost`), replan (`agent_lost` → `replanned`: the
//! robots standing, the planner process, the plan's checks; of which the planner process and
//! its own compute), hand-over (`replanned` → the first survivor moving on the new plan), and
//! the total from the kill to that first move.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use weldcell_model::stats::median;
use weldcell_proto::event_log::{LogEvent, parse_log};
use weldcell_proto::status::wall_ns;

/// One run's figures (ms).
struct Run {
    detect: f64,
    replan: f64,
    planner: f64,
    compute: f64,
    handover: f64,
    total: f64,
    moved: usize,
    not_done: usize,
}

struct Kids(Vec<Child>);

impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

/// The first wall time (ns) at or after `from` at which the trace at `path` shows the robot
/// moving (a configuration different from the tick before).
fn first_move(path: &Path, from: u64) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut prev: Option<Vec<String>> = None;
    for line in text.lines() {
        let f: Vec<String> = line.split(',').map(str::to_string).collect();
        let wall: u64 = f.first()?.parse().ok()?;
        let q: Vec<String> = f.get(2..8)?.to_vec();
        if wall >= from && prev.as_ref().is_some_and(|p| *p != q) {
            return Some(wall);
        }
        prev = Some(q);
    }
    None
}

#[allow(clippy::too_many_arguments)]
fn run_once(
    exe: &Path,
    cell: &Option<PathBuf>,
    cell_name: &str,
    robots: &[String],
    plan: &Path,
    cache: &Path,
    fraction: f64,
    dir: &Path,
) -> anyhow::Result<Run> {
    std::fs::create_dir_all(dir)?;
    let prefix =
        format!("wcr{}{}_", std::process::id(), dir.file_name().unwrap().to_string_lossy());
    let role = |args: &[&str]| {
        let mut c = Command::new(exe);
        c.args(args).args(cell.iter()).args(["--prefix", &prefix, "--plan"]).arg(plan);
        c.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
        c
    };
    let log = dir.join("events.jsonl");
    let summary = dir.join("summary.json");
    let mut kids = Kids(Vec::new());
    kids.0.push(
        role(&["coordinator", "--on-loss", "replan"])
            .arg("--cache")
            .arg(cache)
            .arg("--log")
            .arg(&log)
            .arg("--summary")
            .arg(&summary)
            .spawn()?,
    );
    for r in robots {
        let trace = dir.join(format!("trace-{r}.csv"));
        kids.0.push(role(&["agent", "--robot", r]).arg("--trace").arg(trace).spawn()?);
    }
    // The victim's progress, from the coordinator's status.
    let node = weldcell_transport::ice::node("bench_replan", &prefix)?;
    let status = weldcell_transport::ice::status_service(&node, cell_name)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("status subscriber: {e:?}"))?;
    let deadline = Instant::now() + Duration::from_secs(300);
    let t_kill = loop {
        anyhow::ensure!(Instant::now() < deadline, "the first robot never reached {fraction}");
        let mut latest = None;
        while let Ok(Some(s)) = status.receive() {
            let st: weldcell_proto::status::StatusSample = *s;
            if st.verify().is_ok() {
                latest = Some(st);
            }
        }
        if let Some(st) = latest {
            let r = &st.robots[0];
            let total = r.progress + r.remaining;
            if total > 0.0 && r.progress >= fraction * total {
                kids.0[1].kill()?;
                break wall_ns();
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    drop(status);
    drop(node);
    let st = kids.0[0].wait()?;
    anyhow::ensure!(st.success(), "the coordinator failed ({st}); see {}", log.display());
    drop(kids);
    let events = parse_log(&std::fs::read_to_string(&log)?)?;
    let at = |name: &str| events.iter().find(|e| e.event.name() == name).map(|e| e.wall_ns);
    let lost =
        at("agent_lost").ok_or_else(|| anyhow::anyhow!("no agent_lost in {}", log.display()))?;
    let replanned =
        at("replanned").ok_or_else(|| anyhow::anyhow!("no replan in {}", log.display()))?;
    let moved = robots[1..]
        .iter()
        .filter_map(|r| first_move(&dir.join(format!("trace-{r}.csv")), replanned))
        .min()
        .ok_or_else(|| anyhow::anyhow!("no survivor moved after the replan"))?;
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary)?)?;
    let rp = &s["replans"][0];
    let ms = |a: u64, b: u64| b.saturating_sub(a) as f64 * 1e-6;
    let welds_moved = events
        .iter()
        .find_map(|e| match &e.event {
            LogEvent::Replanned { welds, .. } => Some(welds.values().sum::<u32>() as usize),
            _ => None,
        })
        .unwrap_or(0);
    Ok(Run {
        detect: ms(t_kill, lost),
        replan: ms(lost, replanned),
        planner: rp["planner_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
        compute: rp["compute_s"].as_f64().unwrap_or(f64::NAN) * 1e3,
        handover: ms(replanned, moved),
        total: ms(t_kill, moved),
        moved: welds_moved,
        not_done: s["welds_not_done"].as_array().map_or(0, Vec::len),
    })
}

/// The table (see the module doc): one row per fraction, medians over `runs`.
pub fn replan(
    exe: &Path,
    cell: Option<PathBuf>,
    fractions: &[f64],
    runs: usize,
    dir: &Path,
) -> anyhow::Result<String> {
    let c = match &cell {
        Some(p) => weldcell_model::Cell::load(p)?,
        None => weldcell_model::Cell::load_default()?,
    };
    anyhow::ensure!(c.robots.len() >= 2, "cell '{}' has one robot: no one to take over", c.name);
    std::fs::create_dir_all(dir)?;
    let plan = dir.join("plan.json");
    let cache = dir.join("cache");
    let st = Command::new(exe)
        .arg("plan")
        .args(cell.iter())
        .arg("--out")
        .arg(&plan)
        .arg("--cache")
        .arg(&cache)
        .stdout(Stdio::null())
        .status()?;
    anyhow::ensure!(st.success(), "planning the cell failed ({st})");
    let robots: Vec<String> = c.robots.iter().map(|r| r.id.clone()).collect();
    let mut out = format!(
        "Replan when {} is lost (SIGKILL at a fraction of its planned work), cell '{}', {} robots; medians of {runs} runs (ms, wall)\n\n\
         | lost at | detection | replan | planner process | planner compute | hand-over | loss → first move | welds in the new plan | not done |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        robots[0],
        c.name,
        robots.len()
    );
    for &f in fractions {
        let mut rows = Vec::new();
        for k in 0..runs {
            let d = dir.join(format!("f{:.0}-{k}", f * 100.0));
            let _ = std::fs::remove_dir_all(&d);
            rows.push(run_once(exe, &cell, &c.name, &robots, &plan, &cache, f, &d)?);
        }
        let m = |g: fn(&Run) -> f64| median(&mut rows.iter().map(g).collect::<Vec<_>>());
        out += &format!(
            "| {:.0} % | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
            f * 100.0,
            m(|r| r.detect),
            m(|r| r.replan),
            m(|r| r.planner),
            m(|r| r.compute),
            m(|r| r.handover),
            m(|r| r.total),
            m(|r| r.moved as f64),
            m(|r| r.not_done as f64),
        );
    }
    Ok(out)
}
