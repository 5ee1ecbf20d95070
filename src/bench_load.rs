//! `weldcell bench load`: the runtime's availability under CPU load. The default cell's plan
//! is made once; then, for each time scale and each number of CPU hogs (`sh` busy loops, one
//! process each, started before the cell and killed after it), `weldcell run --plan` runs the
//! cell a number of times. Per row: how many robots were judged lost (each a false stop: the
//! agents are alive), the longest gap between two poses of one robot at the coordinator
//! beside the loss timeout (both in wall time: the headroom), the cell time against the plan's
//! prediction (lease expiries and the wider margin at high time scales cost time), and
//! violations.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use weldcell_model::stats::median;

/// One run's figures, from its summary.
struct LoadRun {
    ok: bool,
    lost: u64,
    gap_s: f64,
    loss_s: f64,
    lease_s: f64,
    cell_time: f64,
    predicted: f64,
    violations: u64,
}

fn hogs(n: usize) -> anyhow::Result<Vec<Child>> {
    (0..n)
        .map(|_| {
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .stdin(Stdio::null())
                .spawn()
                .map_err(|e| anyhow::anyhow!("starting a CPU hog (sh): {e}"))
        })
        .collect()
}

fn run_once(exe: &Path, plan: &Path, scale: f64, dir: &Path, tag: &str) -> anyhow::Result<LoadRun> {
    let d = dir.join(tag);
    let st = Command::new(exe)
        .args(["run", "--log-level", "error", "--time-scale", &scale.to_string(), "--plan"])
        .arg(plan)
        .arg("--dir")
        .arg(&d)
        .arg("--prefix")
        .arg(format!("wcl{}{tag}_", std::process::id()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()?;
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("summary.json"))?)?;
    let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    Ok(LoadRun {
        ok: st.success(),
        lost: s["agents_lost"].as_u64().unwrap_or(0),
        gap_s: f("longest_pose_gap_s"),
        loss_s: f("loss_timeout_s"),
        lease_s: f("lease_s"),
        cell_time: f("cell_time_s"),
        predicted: f("predicted_cell_time_s"),
        violations: s["violations"].as_u64().unwrap_or(0),
    })
}

/// The table, for every `scales` × `hog_counts`, `runs` runs each.
pub fn load(
    exe: &Path,
    scales: &[f64],
    hog_counts: &[usize],
    runs: usize,
) -> anyhow::Result<String> {
    let dir = std::env::temp_dir().join(format!("weldcell-bench-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let plan = dir.join("plan.json");
    let st = Command::new(exe)
        .args(["plan", "--out"])
        .arg(&plan)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()?;
    anyhow::ensure!(st.success(), "planning the default cell failed ({st})");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = format!(
        "CPU load beside the default cell ({cores} cores; hogs: `sh` busy loops), {runs} run(s) per row\n\n\
         | time scale | hogs | runs ok | agents lost | longest pose gap (ms wall) | loss timeout (ms wall) | lease (ms wall) | cell time, median (× plan) | violations |\n\
         |---|---|---|---|---|---|---|---|---|\n"
    );
    for &scale in scales {
        for &n in hog_counts {
            let mut hs = hogs(n)?;
            let mut rs = Vec::new();
            for k in 0..runs {
                let r = run_once(exe, &plan, scale, &dir, &format!("s{scale}h{n}r{k}"));
                rs.push(r);
            }
            for h in &mut hs {
                let _ = h.kill();
                let _ = h.wait();
            }
            let rs: Vec<LoadRun> = rs.into_iter().collect::<anyhow::Result<_>>()?;
            let ms = |s: f64| s / scale * 1e3;
            let gap = rs.iter().map(|r| r.gap_s).fold(0.0, f64::max);
            let mut times: Vec<f64> = rs.iter().map(|r| r.cell_time).collect();
            let t = median(&mut times);
            let pred = rs.first().map_or(f64::NAN, |r| r.predicted);
            out.push_str(&format!(
                "| {scale} | {n} | {}/{} | {} | {:.1} | {:.0} | {:.1} | {t:.2} s ({:.2}×) | {} |\n",
                rs.iter().filter(|r| r.ok).count(),
                rs.len(),
                rs.iter().map(|r| r.lost).sum::<u64>(),
                ms(gap),
                ms(rs.first().map_or(f64::NAN, |r| r.loss_s)),
                ms(rs.first().map_or(f64::NAN, |r| r.lease_s)),
                t / pred,
                rs.iter().map(|r| r.violations).sum::<u64>(),
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(out)
}
