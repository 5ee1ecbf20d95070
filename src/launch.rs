//! `weldcell run`: the whole cell as separate OS processes — the planner (`weldcell plan`),
//! the coordinator and one agent per robot — all children of this launcher, which supervises
//! them and prints the summary. With `--record`/`--foxglove` a monitor process attaches
//! first (it says so on its stdout) and records every pose, status and event until the
//! coordinator announces the end.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Exit status of `weldcell run` when an operator stopped the cell (`weldcell stop`): every
/// process ended cleanly, but the cell's work is not done.
pub const EXIT_OPERATOR_STOP: u8 = 3;

/// Launcher settings.
#[derive(Clone, Debug)]
pub struct LaunchArgs {
    /// A plan file to run instead of planning (already checked against the cell).
    pub plan: Option<PathBuf>,
    /// The planner's seed, if given.
    pub seed: Option<u64>,
    /// The planner's cost-model cache, if given.
    pub cache: Option<PathBuf>,
    /// The cell (`None`: embedded default).
    pub cell: Option<PathBuf>,
    /// The cell's name.
    pub cell_name: String,
    /// Run directory: plan, event log, summary.
    pub dir: PathBuf,
    /// Cell-time speed-up.
    pub time_scale: f64,
    /// iceoryx2 prefix (default: [`weldcell_transport::ice::default_prefix`] of the cell).
    pub prefix: Option<String>,
    /// Robot ids to start agents for.
    pub robots: Vec<String>,
    /// Robot ids whose agents run remote, over Zenoh on loopback.
    pub remote: Vec<String>,
    /// The coordinator's Zenoh endpoint (default: a free loopback port when an agent is remote).
    pub listen: Option<String>,
    /// Record the run to this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve Foxglove live on HOST:PORT.
    pub foxglove: Option<String>,
    /// Faults to inject, as (robot id, `weldcell agent --fault` value): tests only.
    pub faults: Vec<(String, String)>,
    /// TLS material (`weldcell certs`): Zenoh runs TLS with mutual authentication and the
    /// coordinator's access control; the default endpoint becomes `quic/localhost:PORT`.
    pub tls: Option<PathBuf>,
    /// Benchmark: each agent writes its pose → lease latencies to `DIR/latency-<robot>.txt`.
    pub latency_dir: Option<PathBuf>,
    /// The coordinator's and agents' loops on the real-time FIFO scheduler.
    pub realtime: bool,
    /// The coordinator spins on its wake-up event instead of blocking (one core kept busy).
    pub busy_poll: bool,
    /// Operator commands over Zenoh without TLS are accepted (`--allow-unauthenticated-control`).
    pub allow_unauthenticated_control: bool,
    /// A lost robot is frozen and the rest replanned (`--on-loss replan`): an agent that dies
    /// does not end the cell.
    pub replan: bool,
}

/// How long (ms, wall) the launcher lets the cell run on after a child failed, before it ends
/// the cell: several coordinator deadlines, so the loss is judged and logged first.
pub const FAILURE_GRACE_MS: u64 = 300;

struct Kids(Vec<(String, Child)>);

impl Drop for Kids {
    fn drop(&mut self) {
        // A child still running here is stopped hard; its robot is stopped anyway by lease
        // expiry, and the iceoryx2 cleanup below removes what it leaves.
        for (_, c) in &mut self.0 {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

/// After the coordinator is gone, how long the recorder may still drain before it is asked to
/// close its file (ms; it drains 200 ms after an `end` event by itself).
pub const RECORDER_DRAIN_MS: u64 = 500;

/// SIGTERM to a child the caller has seen running (a reaped child's pid may be another's).
fn terminate(c: &std::process::Child) {
    let pid = iceoryx2_bb_posix::process::ProcessId::new(c.id() as _);
    let _ = iceoryx2_bb_posix::process::Process::from_pid(pid)
        .send_signal(iceoryx2_bb_posix::signal::Signal::Terminate);
}

fn cmd(exe: &Path, role: &str, cell: &Option<PathBuf>) -> Command {
    let mut c = Command::new(exe);
    if let Some(f) = crate::logging::filter() {
        c.env("RUST_LOG", f);
    }
    c.arg(role);
    if let Some(p) = cell {
        c.arg(p);
    }
    c
}

/// Runs the cell; returns the process exit code.
pub fn run(args: &LaunchArgs) -> anyhow::Result<ExitCode> {
    let exe = std::env::current_exe()?;
    std::fs::create_dir_all(&args.dir)?;
    let plan = args.dir.join("plan.json");
    let log = args.dir.join("events.jsonl");
    let summary = args.dir.join("summary.json");
    let _ = std::fs::remove_file(&log);
    let _ = std::fs::remove_file(&summary);
    let prefix = args
        .prefix
        .clone()
        .unwrap_or_else(|| weldcell_transport::ice::default_prefix(&args.cell_name));
    // One cell per prefix: a second run of the same cell would share its services.
    match weldcell_transport::ice::cleanup(&prefix) {
        Ok(c) if c.alive_cell_nodes > 0 => {
            eprintln!(
                "error: cell '{}' is already running under iceoryx2 prefix '{prefix}' ({} live processes); stop it or pass --prefix",
                args.cell_name, c.alive_cell_nodes
            );
            return Ok(ExitCode::FAILURE);
        }
        Ok(_) => {}
        Err(e) => tracing::error!("[run] iceoryx2 pre-run cleanup failed: {e}"),
    }
    // 1. The plan: the one given, copied into the run directory whole (through a temporary
    //    file), or the planner's, as its own process.
    if let Some(given) = &args.plan {
        tracing::info!("[run] plan: {} (not replanned) → {}", given.display(), plan.display());
        let bytes = std::fs::read(given)?;
        let part = plan.with_extension("json.part");
        std::fs::write(&part, &bytes)?;
        std::fs::rename(&part, &plan)?;
    } else {
        tracing::info!("[run] planner: weldcell plan → {}", plan.display());
        let _ = std::fs::remove_file(&plan);
        let mut planner = cmd(&exe, "plan", &args.cell);
        planner.arg("--out").arg(&plan).stdout(Stdio::null());
        if let Some(s) = args.seed {
            planner.arg("--seed").arg(s.to_string());
        }
        if let Some(c) = &args.cache {
            planner.arg("--cache").arg(c);
        }
        for (_, f) in args.faults.iter().filter(|(x, _)| x == "planner") {
            planner.args(["--fault", f]);
        }
        let st = planner.status()?;
        if !st.success() {
            tracing::error!("[run] the planner failed ({st}); no robot was started");
            return Ok(ExitCode::from(st.code().map_or(1, |c| c.clamp(1, 255) as u8)));
        }
    }
    // 2. The coordinator, then the agents.
    let scale = format!("{}", args.time_scale);
    let mut kids = Kids(Vec::new());
    // A free loopback port for Zenoh, if any agent is remote.
    let endpoint = if let Some(ep) = &args.listen {
        Some(ep.clone())
    } else if args.remote.is_empty() {
        None
    } else {
        let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
        let proto = if args.tls.is_some() { "quic/localhost" } else { "tcp/127.0.0.1" };
        Some(format!("{proto}:{port}"))
    };
    // The recorder attaches before anything moves, and says when it has.
    let mut recorder_out = None;
    if args.record.is_some() || args.foxglove.is_some() {
        let mut m = cmd(&exe, "monitor", &args.cell);
        m.args(["--headless", "--prefix", &prefix, "--plan"]).arg(&plan);
        if let Some(f) = &args.record {
            m.arg("--record").arg(f);
        }
        if let Some(a) = &args.foxglove {
            m.args(["--foxglove", a]);
        }
        let mut child = m.stdout(Stdio::piped()).spawn()?;
        let mut out = std::io::BufReader::new(child.stdout.take().expect("piped"));
        let mut line = String::new();
        use std::io::BufRead;
        out.read_line(&mut line)?;
        if !line.starts_with("[monitor] attached") {
            let st = child.wait()?;
            tracing::error!("[run] the recorder did not start ({st}); no robot was started");
            return Ok(ExitCode::FAILURE);
        }
        kids.0.push(("recorder".into(), child));
        recorder_out = Some(out);
    }
    let mut coord_cmd = cmd(&exe, "coordinator", &args.cell);
    if let Some(ep) = &endpoint {
        coord_cmd.args(["--listen", ep]);
    }
    if let Some(t) = &args.tls {
        coord_cmd.arg("--tls").arg(t);
    }
    if args.allow_unauthenticated_control {
        coord_cmd.arg("--allow-unauthenticated-control");
    }
    if args.realtime {
        coord_cmd.arg("--realtime");
    }
    if args.busy_poll {
        coord_cmd.arg("--busy-poll");
    }
    if args.replan {
        coord_cmd.args(["--on-loss", "replan"]);
        if let Some(c) = &args.cache {
            coord_cmd.arg("--cache").arg(c);
        }
        // A replan reuses the moves the plan was made with: the same seed.
        if let Some(s) = args.seed {
            coord_cmd.arg("--seed").arg(s.to_string());
        }
    }
    let coord = coord_cmd
        .args(["--plan"])
        .arg(&plan)
        .arg("--log")
        .arg(&log)
        .arg("--summary")
        .arg(&summary)
        .args(["--prefix", &prefix, "--time-scale", &scale])
        .spawn()?;
    kids.0.push(("coordinator".into(), coord));
    // Agents may start at once: they stand still until the coordinator's first Go arrives.
    let mut remote_prefixes = Vec::new();
    for r in &args.robots {
        let mut a = cmd(&exe, "agent", &args.cell);
        a.args(["--robot", r, "--time-scale", &scale]);
        if args.realtime {
            a.arg("--realtime");
        }
        if let Some(d) = &args.latency_dir {
            a.arg("--latency").arg(d.join(format!("latency-{r}.txt")));
        }
        if !(endpoint.is_some() && args.remote.contains(r)) {
            // A remote agent gets the plan from the coordinator over Zenoh, as on another host.
            a.arg("--plan").arg(&plan);
        }
        for (_, f) in args.faults.iter().filter(|(x, _)| x == r) {
            a.args(["--fault", f]);
        }
        match (&endpoint, args.remote.contains(r)) {
            (Some(ep), true) => {
                // Its own iceoryx2 prefix: it cannot reach the coordinator's shared memory.
                let own = format!("{prefix}remote_{r}_");
                a.args(["--connect", ep, "--prefix", &own]);
                if let Some(t) = &args.tls {
                    a.arg("--tls").arg(t);
                }
                remote_prefixes.push(own);
            }
            _ => {
                a.args(["--prefix", &prefix]);
            }
        }
        kids.0.push((format!("agent {r}"), a.spawn()?));
    }
    tracing::info!(
        "[run] {} processes started (iceoryx2 prefix {prefix}, time scale {scale})",
        kids.0.len()
    );
    if let Some(ep) = &endpoint {
        tracing::info!("[run] remote agents {:?} over Zenoh at {ep}", args.remote);
    }
    let t0 = Instant::now();
    // On a terminal: a line per robot, welds done as a bar, its state and the live clearances.
    let mut live = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        LiveView::new(&prefix, &args.cell_name, &args.robots)
    } else {
        None
    };
    let mut failed = Vec::new();
    let mut interrupted = false;
    let mut stop_deadline: Option<Instant> = None;
    // A child failed: when to end the cell (after the coordinator has had time to judge the
    // silence and hold the other robots, and to log it).
    let mut end_at: Option<Instant> = None;
    // The recorder ends on the coordinator's `end` event. A coordinator that died cannot send
    // one: once it has been gone a while, the recorder is asked (SIGTERM) to close its file
    // — killed later by the guard, its MCAP would have no summary and footer.
    let mut coordinator_gone: Option<Instant> = None;
    let mut recorder_asked = false;
    loop {
        // Ctrl-C reaches every process of the terminal's group: the coordinator sends Stop to
        // every robot and ends; the launcher waits for all of them (2 s at most), then cleans up.
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() && !interrupted {
            interrupted = true;
            tracing::warn!("[run] interrupted: stopping every robot and process");
            stop_deadline = Some(Instant::now() + Duration::from_secs(2));
        }
        if stop_deadline.is_some_and(|d| Instant::now() > d) {
            break;
        }
        let mut running = 0;
        for (name, c) in &mut kids.0 {
            match c.try_wait()? {
                None => running += 1,
                // Once the launcher ends the cell, the others' exits are its doing, not
                // failures.
                Some(st) if !st.success() && end_at.is_none() => {
                    if !failed.iter().any(|(n, _): &(String, String)| n == name) {
                        failed.push((name.clone(), st.to_string()));
                    }
                }
                Some(_) => {}
            }
        }
        if running == 0 {
            break;
        }
        if coordinator_gone.is_none()
            && kids
                .0
                .iter_mut()
                .any(|(n, c)| n == "coordinator" && !matches!(c.try_wait(), Ok(None)))
        {
            coordinator_gone = Some(Instant::now());
        }
        if !recorder_asked
            && coordinator_gone
                .is_some_and(|t| t.elapsed() > Duration::from_millis(RECORDER_DRAIN_MS))
        {
            recorder_asked = true;
            for (name, c) in &mut kids.0 {
                if name == "recorder" && matches!(c.try_wait(), Ok(None)) {
                    terminate(c);
                    // Its own time to close the file, whatever the deadline was.
                    stop_deadline = Some(Instant::now() + Duration::from_secs(2));
                }
            }
        }
        // With replanning, a robot whose agent died is the coordinator's to handle (frozen,
        // the rest replanned): only another role's failure ends the cell.
        let agents_only = |f: &[(String, String)]| f.iter().all(|(n, _)| n.starts_with("agent "));
        let replanned_around = args.replan && agents_only(&failed);
        if !failed.is_empty() && !interrupted && end_at.is_none() && !replanned_around {
            // An agent (or another role) died: the coordinator judges its silence within its
            // deadline, logs `agent_lost` and holds whoever could meet the lost robot; then the
            // cell is ended as Ctrl-C ends it — SIGTERM to what still runs: the coordinator
            // stops every robot, logs the end and writes its summary; the agents end on it.
            tracing::error!("[run] {} failed ({}): ending the cell", failed[0].0, failed[0].1);
            end_at = Some(Instant::now() + Duration::from_millis(FAILURE_GRACE_MS));
        }
        if end_at.is_some_and(|t| Instant::now() >= t) && stop_deadline.is_none() {
            for (name, c) in &mut kids.0 {
                // Only children not yet reaped: a reaped child's pid may be another process's.
                let alive = matches!(c.try_wait(), Ok(None));
                if alive && (name == "coordinator" || name.starts_with("agent ")) {
                    terminate(c);
                }
            }
            stop_deadline = Some(Instant::now() + Duration::from_secs(2));
        }
        if let Some(l) = &mut live {
            l.update();
        }
        // Supervision poll of the children (std has no wait-for-any-child).
        std::thread::sleep(Duration::from_millis(20));
    }
    if let Some(l) = &mut live {
        l.update();
    }
    // Its iceoryx2 node goes before the cleanup below.
    drop(live);
    drop(kids);
    for p in std::iter::once(&prefix).chain(&remote_prefixes) {
        match weldcell_transport::ice::cleanup(p) {
            Ok(c) if c.dead_nodes + c.shm_files > 0 => tracing::info!(
                "[run] iceoryx2 cleanup ({p}): {} dead nodes, {} shared-memory files removed",
                c.dead_nodes,
                c.shm_files
            ),
            Ok(_) => {}
            Err(e) => tracing::error!("[run] iceoryx2 cleanup failed: {e}"),
        }
    }

    if interrupted {
        tracing::warn!(
            "[run] interrupted after {:.1} s; event log {}",
            t0.elapsed().as_secs_f64(),
            log.display()
        );
        return Ok(ExitCode::from(130));
    }
    // Agents failed, the coordinator replanned their robots' welds and finished the cell.
    let recovered = args.replan
        && !failed.is_empty()
        && failed.iter().all(|(n, _)| n.starts_with("agent "))
        && std::fs::read(&summary)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .and_then(|v| v["replans"].as_array().map(|a| !a.is_empty()))
            .unwrap_or(false);
    if recovered {
        for (n, s) in &failed {
            tracing::warn!(
                "[run] {n} failed ({s}): its robot was frozen and the rest of the welds replanned"
            );
        }
    } else if !failed.is_empty() {
        for (n, s) in &failed {
            tracing::error!("[run] {n} failed: {s}");
        }
        if let Some((_, why)) = failed.iter().find(|(n, _)| n == "coordinator")
            && !summary.exists()
        {
            // The coordinator wrote no summary: one from its event log, marked as such.
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            let plan_json = std::fs::read(&plan)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .unwrap_or_default();
            let s = crate::log_summary::from_log(&text, &args.robots, &plan_json, why);
            match std::fs::write(&summary, &s) {
                Ok(()) => {
                    println!("{s}");
                    tracing::error!(
                        "[run] the coordinator wrote no summary: {} written from the event log",
                        summary.display()
                    );
                }
                Err(e) => tracing::error!("[run] could not write {}: {e}", summary.display()),
            }
        }
        tracing::error!("[run] every robot was stopped; event log {}", log.display());
        return Ok(ExitCode::FAILURE);
    }
    let s = std::fs::read_to_string(&summary)?;
    println!("{s}");
    eprint!("{}", human_summary(&s));
    if let (Some(mut out), Some(f)) = (recorder_out, &args.record) {
        let mut rest = String::new();
        use std::io::Read;
        let _ = out.read_to_string(&mut rest);
        tracing::info!("[run] recorded {}: {}", f.display(), rest.trim());
    }
    let stopped = serde_json::from_str::<serde_json::Value>(&s)
        .is_ok_and(|v| v["stopped_by_operator"] == true);
    if stopped {
        tracing::warn!(
            "[run] stopped by the operator after {:.1} s wall; event log {}",
            t0.elapsed().as_secs_f64(),
            log.display()
        );
        return Ok(ExitCode::from(EXIT_OPERATOR_STOP));
    }
    tracing::info!(
        "[run] done in {:.1} s wall; event log {}",
        t0.elapsed().as_secs_f64(),
        log.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The run's summary for a person, from `summary.json`: cell time against the plan's
/// prediction, welds, waits (count and total time), violations, the smallest clearances
/// against their limits.
pub fn human_summary(summary: &str) -> String {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(summary) else {
        return String::new();
    };
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let (measured, predicted) = (f("cell_time_s"), f("predicted_cell_time_s"));
    let waited = f("wait_s");
    let welds: Vec<u64> = v["welds"]
        .as_array()
        .map(|w| w.iter().filter_map(|x| x.as_u64()).collect())
        .unwrap_or_default();
    let mm = |k: &str| f(k) * 1000.0;
    // One robot has no pair: its summary's robot–robot clearances are null.
    let pairs = if v["min_robot_clearance_m"].is_null() && v["min_gun_clearance_m"].is_null() {
        format!("no robot pair (d_safe {:.0} mm)", mm("d_safe_m"))
    } else {
        format!(
            "robot–robot {:.0} mm, gun–gun {:.0} mm (d_safe {:.0} mm)",
            mm("min_robot_clearance_m"),
            mm("min_gun_clearance_m"),
            mm("d_safe_m")
        )
    };
    format!(
        "[run] cell time {measured:.2} s (plan {predicted:.2} s, {:+.1} %); welds {} = {}, {} interrupted\n\
         [run] waits {}, {waited:.2} s in total; violations {}\n\
         [run] smallest clearance: {pairs}; \
         arm and gun to the workpiece in air moves {:.1} mm (d_ws {:.0} mm)\n",
        100.0 * (measured - predicted) / predicted,
        welds.iter().map(u64::to_string).collect::<Vec<_>>().join(" + "),
        welds.iter().sum::<u64>(),
        v["welds_interrupted"].as_u64().unwrap_or(0),
        v["waits"].as_u64().unwrap_or(0),
        v["violations"].as_u64().unwrap_or(0),
        mm("min_workpiece_clearance_m"),
        mm("d_ws_m"),
    ) + &replans(&v)
}

/// The summary's replans and welds not done, a line each (nothing without replans).
fn replans(v: &serde_json::Value) -> String {
    let mut s = String::new();
    for r in v["replans"].as_array().into_iter().flatten() {
        s += &format!(
            "[run] replan to plan version {}: {} — in force {:.2} s later (planner {:.2} s); welds now {}\n",
            r["version"],
            r["reason"].as_str().unwrap_or("?"),
            r["took_s"].as_f64().unwrap_or(f64::NAN),
            r["planner_s"].as_f64().unwrap_or(f64::NAN),
            r["welds"]
        );
    }
    let not_done = v["welds_not_done"].as_array().map_or(0, Vec::len);
    if not_done > 0 {
        s += &format!("[run] {not_done} weld(s) not done (welds_not_done in the summary)\n");
    }
    s
}

/// The launcher's live view: the coordinator's status over iceoryx2, drawn as one line per
/// robot (indicatif; only on a terminal, so logs and tests see none of it). Read only, and
/// lossy: it draws the latest status of each poll.
struct LiveView {
    sub: iceoryx2::port::subscriber::Subscriber<
        iceoryx2::service::ipc::Service,
        weldcell_proto::status::StatusSample,
        (),
    >,
    bars: Vec<indicatif::ProgressBar>,
    // Kept for the bars' lifetime; after `sub` so that the port goes before its node.
    _node: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    _multi: indicatif::MultiProgress,
}

impl LiveView {
    fn new(prefix: &str, cell: &str, robots: &[String]) -> Option<LiveView> {
        let node = weldcell_transport::ice::node("launcher", prefix).ok()?;
        let sub = weldcell_transport::ice::status_service(&node, cell)
            .ok()?
            .subscriber_builder()
            .create()
            .ok()?;
        let multi = indicatif::MultiProgress::new();
        let style = indicatif::ProgressStyle::with_template(
            "{prefix:>4} [{bar:24}] {pos}/{len} welds  {msg}",
        )
        .ok()?
        .progress_chars("=> ");
        let bars = robots
            .iter()
            .map(|id| {
                let b = multi.add(indicatif::ProgressBar::new(0));
                b.set_style(style.clone());
                b.set_prefix(id.clone());
                b.set_message("waiting for the coordinator");
                b
            })
            .collect();
        Some(LiveView { sub, bars, _node: node, _multi: multi })
    }

    fn update(&mut self) {
        let mut latest = None;
        while let Ok(Some(s)) = self.sub.receive() {
            let st: weldcell_proto::status::StatusSample = *s;
            if st.verify().is_ok() {
                latest = Some(st);
            }
        }
        let Some(st) = latest else { return };
        let m = |x: f64| if x.is_finite() { format!("{:.0} mm", x * 1000.0) } else { "–".into() };
        for (k, b) in self.bars.iter().enumerate().take(st.n_robots as usize) {
            let r = &st.robots[k];
            b.set_length(u64::from(r.tasks));
            b.set_position(u64::from(r.welds));
            let state =
                weldcell_proto::status::RobotState::from_u8(r.state).map_or("?", |s| s.name());
            b.set_message(format!(
                "{state:<8} clearance {} (min {})  workpiece {}",
                m(st.robot_clearance),
                m(st.min_robot_clearance),
                m(r.workpiece_clearance),
            ));
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        for b in &self.bars {
            b.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::human_summary;

    #[test]
    fn the_summary_reads_the_run_for_a_person() {
        let summary = r#"{"cell_time_s":21.7,"predicted_cell_time_s":21.5,"welds":[17,14],
            "welds_interrupted":0,"waits":3,"wait_s":3.0,"violations":0,"min_robot_clearance_m":0.302,
            "min_gun_clearance_m":0.362,"d_safe_m":0.15,"min_workpiece_clearance_m":0.013,"d_ws_m":0.01}"#;
        let s = human_summary(summary);
        assert!(s.contains("waits 3, 3.00 s in total; violations 0"), "{s}");
        assert!(s.contains("cell time 21.70 s (plan 21.50 s, +0.9 %); welds 17 + 14 = 31"), "{s}");
        assert!(s.contains("robot–robot 302 mm, gun–gun 362 mm (d_safe 150 mm)"), "{s}");
        assert!(s.contains("air moves 13.0 mm (d_ws 10 mm)"), "{s}");
        assert_eq!(human_summary("{"), "");
    }
}
