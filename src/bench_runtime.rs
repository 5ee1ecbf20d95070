//! `weldcell bench runtime`: the runtime's latency beside its transports' floor, measured in
//! one run on this machine.
//!
//! - **Floor**: a bare ping-pong between two processes over the same transport with the same
//!   wake-up mechanism and no decision — iceoryx2 publish + event notify, the other side woken
//!   by its listener; Zenoh TCP on loopback, the other side woken by its subscriber's channel —
//!   with the cell's own sample types (a pose up, a lease down) at the cell's pose rate.
//! - **Ours**: `weldcell run` of the default cell at time scale 1, both agents at 500 Hz, a
//!   recorder attached: once with both agents over iceoryx2, once with both remote over Zenoh
//!   on loopback (each under its own iceoryx2 prefix), both again with `--realtime`, and the
//!   iceoryx2 cell with the coordinator busy-polling (`--busy-poll`, one core kept busy),
//!   beside a floor whose echo side spins on its listener the same way. Each
//!   agent measures every pose's round trip to the lease decided on it (`--latency`: from
//!   before the send, it waits event-driven for that lease, Go or Hold); a lease not back
//!   within the pose period is recorded as the time waited and counted as late. Also the
//!   core's time per decision and the coordinator's CPU share, from the run's summary, and how
//!   many robots were judged lost (spurious stops).
//!
//! Percentiles are nearest-rank over every sample; nothing is dropped.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use weldcell_model::stats::percentile;
use weldcell_proto::wire::{LeaseSample, PoseSample};

/// p50, p99, p99.9 and max (µs, nearest rank) of `ns`, which it sorts; NaN when empty.
pub fn percentiles(ns: &mut [u64]) -> [f64; 4] {
    ns.sort_unstable();
    let sorted: &[u64] = ns;
    [0.5, 0.99, 0.999, 1.0].map(|p| percentile(sorted, p).map_or(f64::NAN, |v| v as f64 * 1e-3))
}

fn node(prefix: &str, name: &str) -> anyhow::Result<Node<ipc::Service>> {
    weldcell_transport::ice::node(name, prefix).map_err(|e| anyhow::anyhow!("iceoryx2 node: {e}"))
}

type Ports = (
    iceoryx2::port::publisher::Publisher<ipc::Service, PoseSample, ()>,
    iceoryx2::port::subscriber::Subscriber<ipc::Service, LeaseSample, ()>,
    iceoryx2::port::notifier::Notifier<ipc::Service>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type Events = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn ice_services(
    n: &Node<ipc::Service>,
) -> anyhow::Result<(PubSub<PoseSample>, PubSub<LeaseSample>, Events, Events)> {
    let e = |e: &dyn std::fmt::Debug| anyhow::anyhow!("bench service: {e:?}");
    let name = |s: &str| -> anyhow::Result<ServiceName> { s.try_into().map_err(|x| e(&x)) };
    Ok((
        n.service_builder(&name("bench/up")?)
            .publish_subscribe::<PoseSample>()
            .history_size(0)
            .subscriber_max_buffer_size(16)
            .open_or_create()
            .map_err(|x| e(&x))?,
        n.service_builder(&name("bench/down")?)
            .publish_subscribe::<LeaseSample>()
            .history_size(0)
            .subscriber_max_buffer_size(16)
            .open_or_create()
            .map_err(|x| e(&x))?,
        n.service_builder(&name("bench/up_ev")?).event().open_or_create().map_err(|x| e(&x))?,
        n.service_builder(&name("bench/down_ev")?).event().open_or_create().map_err(|x| e(&x))?,
    ))
}

/// The far side of a floor measurement (`weldcell bench-echo`): answers every pose with a
/// lease at once, woken like the coordinator (iceoryx2 listener / Zenoh channel; `ice-spin`:
/// spinning on the listener like a coordinator with `--busy-poll`), until it has been idle for
/// 5 s.
pub fn echo(transport: &str, where_: &str) -> anyhow::Result<()> {
    let idle = Duration::from_secs(5);
    if transport == "ice" || transport == "ice-spin" {
        let spin = transport == "ice-spin";
        let n = node(where_, "bench_echo")?;
        let (up, down, up_ev, down_ev) = ice_services(&n)?;
        let sub = up.subscriber_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let publ = down.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let listener = up_ev.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let notifier = down_ev.notifier_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        println!("ready");
        let mut last = Instant::now();
        while last.elapsed() < idle {
            if spin {
                while listener.try_wait(|_| {}).map_err(|e| anyhow::anyhow!("{e:?}"))? == 0
                    && last.elapsed() < idle
                {
                    std::hint::spin_loop();
                }
            } else {
                listener
                    .timed_wait(|_| {}, Duration::from_millis(100))
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            }
            while let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
                let l =
                    LeaseSample { seq: s.seq, basis_t_ns: s.t_ns, ..Default::default() }.sealed();
                publ.send_copy(l).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
                last = Instant::now();
            }
        }
        Ok(())
    } else {
        use zenoh::Wait;
        let cfg = weldcell_transport::zen::config(&[where_.to_string()], &[])
            .map_err(anyhow::Error::msg)?;
        let s = zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let sub = s.declare_subscriber("bench/up").wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let publ = s.declare_publisher("bench/down").wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        println!("ready");
        let mut last = Instant::now();
        while last.elapsed() < idle {
            if let Ok(Some(x)) = sub.recv_timeout(Duration::from_millis(100)) {
                let p = PoseSample::decode(&x.payload().to_bytes())
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                let l =
                    LeaseSample { seq: p.seq, basis_t_ns: p.t_ns, ..Default::default() }.sealed();
                publ.put(l.encode()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
                last = Instant::now();
            }
        }
        Ok(())
    }
}

fn start_echo(exe: &Path, transport: &str, where_: &str) -> anyhow::Result<std::process::Child> {
    let mut c = Command::new(exe)
        .args(["bench-echo", transport, where_])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()?;
    let mut line = String::new();
    use std::io::BufRead;
    std::io::BufReader::new(c.stdout.take().expect("piped")).read_line(&mut line)?;
    anyhow::ensure!(line.trim() == "ready", "the echo process did not start");
    Ok(c)
}

/// Round trips (ns) of `n` poses at `rate` Hz over iceoryx2 (publish + notify, listener wait;
/// the echo side spinning on its listener when `spin`).
pub fn floor_ice(exe: &Path, n: usize, rate: f64, spin: bool) -> anyhow::Result<Vec<u64>> {
    let prefix = format!("wcbench{}_", std::process::id());
    let mut child = start_echo(exe, if spin { "ice-spin" } else { "ice" }, &prefix)?;
    let out = ping_ice(&prefix, n, rate);
    let _ = child.wait();
    // Every node of the prefix gone (ours with its ports and factories, the echo's): its
    // node counter goes too.
    let _ = weldcell_transport::ice::cleanup(&prefix);
    out
}

/// The ping side of [`floor_ice`]: every iceoryx2 resource it makes is dropped on return.
fn ping_ice(prefix: &str, n: usize, rate: f64) -> anyhow::Result<Vec<u64>> {
    let nd = node(prefix, "bench_ping")?;
    let (up, down, up_ev, down_ev) = ice_services(&nd)?;
    let ports: Ports = (
        up.publisher_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?,
        down.subscriber_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?,
        up_ev.notifier_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?,
        down_ev.listener_builder().create().map_err(|e| anyhow::anyhow!("{e:?}"))?,
    );
    let (publ, sub, notifier, listener) = &ports;
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut out = Vec::with_capacity(n);
    let mut next = Instant::now();
    for seq in 1..=(n + 200) as u64 {
        let t0 = Instant::now();
        let p = PoseSample { seq, t_ns: seq, ..Default::default() }.sealed();
        publ.send_copy(p).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        notifier.notify().map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let deadline = t0 + Duration::from_millis(200);
        'wait: while Instant::now() < deadline {
            listener
                .timed_wait(|_| {}, deadline.saturating_duration_since(Instant::now()))
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            while let Some(s) = sub.receive().map_err(|e| anyhow::anyhow!("{e:?}"))? {
                if s.seq == seq {
                    if seq > 200 {
                        out.push(t0.elapsed().as_nanos() as u64);
                    }
                    break 'wait;
                }
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    Ok(out)
}

/// Round trips (ns) of `n` poses at `rate` Hz over Zenoh TCP on loopback.
pub fn floor_zenoh(exe: &Path, n: usize, rate: f64) -> anyhow::Result<Vec<u64>> {
    use zenoh::Wait;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut child = start_echo(exe, "zenoh", &ep)?;
    let cfg = weldcell_transport::zen::config(&[], std::slice::from_ref(&ep))
        .map_err(anyhow::Error::msg)?;
    let s = zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let sub = s.declare_subscriber("bench/down").wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let publ = s.declare_publisher("bench/up").wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let period = Duration::from_secs_f64(1.0 / rate);
    let mut out = Vec::with_capacity(n);
    let mut next = Instant::now();
    for seq in 1..=(n + 200) as u64 {
        let t0 = Instant::now();
        let p = PoseSample { seq, t_ns: seq, ..Default::default() }.sealed();
        publ.put(p.encode()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let deadline = t0 + Duration::from_millis(200);
        while Instant::now() < deadline {
            if let Ok(Some(x)) =
                sub.recv_timeout(deadline.saturating_duration_since(Instant::now()))
                && LeaseSample::decode(&x.payload().to_bytes()).is_ok_and(|l| l.seq == seq)
            {
                if seq > 200 {
                    out.push(t0.elapsed().as_nanos() as u64);
                }
                break;
            }
        }
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    drop((sub, publ, s));
    let _ = child.wait();
    Ok(out)
}

/// An agent's `--latency` file: every round trip (ns), and how many of them were late (lines
/// `late NS`: not back within the pose period, at the time waited).
fn read_ns(p: &Path) -> anyhow::Result<(Vec<u64>, usize)> {
    let t = std::fs::read_to_string(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
    let mut out = Vec::new();
    let mut late = 0;
    for (i, l) in t.lines().enumerate() {
        let (v, is_late) = match l.trim().strip_prefix("late ") {
            Some(v) => (v, true),
            None => (l.trim(), false),
        };
        let v: u64 =
            v.parse().map_err(|e| anyhow::anyhow!("{}: line {}: {e}", p.display(), i + 1))?;
        out.push(v);
        late += usize::from(is_late);
    }
    Ok((out, late))
}

/// One measured cell run: both agents' round trips pooled, and what its summary says.
struct CellRun {
    /// Round trips, and their p50 / p99 / p99.9 / max (µs).
    samples: usize,
    p: [f64; 4],
    /// Round trips not back within one pose period, recorded as the time waited.
    late: usize,
    summary: serde_json::Value,
    lost: usize,
    realtime_applied: bool,
}

/// `weldcell run` of the benchmark cell with `--latency-dir`: every robot over iceoryx2, or
/// every robot remote over Zenoh (`zenoh`), optionally `--realtime`.
fn measure_cell(
    exe: &Path,
    dir: &Path,
    name: &str,
    zenoh: bool,
    flags: &[&str],
) -> anyhow::Result<CellRun> {
    let d = dir.join(name);
    std::fs::create_dir_all(&d)?;
    let mut c = cell(exe, name, &d, "run", zenoh);
    c.args(flags);
    let st =
        c.arg("--latency-dir").arg(&d).stdout(Stdio::null()).stderr(Stdio::piped()).output()?;
    anyhow::ensure!(st.status.success(), "the benchmark cell {name} failed ({})", st.status);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("run/summary.json"))?)?;
    let events = std::fs::read_to_string(d.join("run/events.jsonl"))?;
    let lost = events.lines().filter(|l| l.contains("\"agent_lost\"")).count();
    let (mut lat, late1) = read_ns(&d.join("latency-r1.txt"))?;
    let (lat2, late2) = read_ns(&d.join("latency-r2.txt"))?;
    lat.extend(lat2);
    Ok(CellRun {
        samples: lat.len(),
        p: percentiles(&mut lat),
        late: late1 + late2,
        summary,
        lost,
        realtime_applied: !String::from_utf8_lossy(&st.stderr).contains("--realtime not applied"),
    })
}

/// Runs the benchmark and returns its report (a Markdown table and notes).
pub fn runtime(exe: &Path, seconds: f64, rate: f64) -> anyhow::Result<String> {
    let n = (seconds * rate) as usize;
    eprintln!("[bench] floor: iceoryx2 ping-pong, {n} round trips at {rate} Hz");
    let mut fi = floor_ice(exe, n, rate, false)?;
    eprintln!("[bench] floor: Zenoh TCP ping-pong, {n} round trips at {rate} Hz");
    let mut fz = floor_zenoh(exe, n, rate)?;
    let dir = tempfile_dir()?;
    eprintln!("[bench] the cell over iceoryx2: weldcell run, both agents local, recorder attached");
    let ice = measure_cell(exe, &dir, "ice", false, &[])?;
    eprintln!("[bench] the cell over Zenoh: both agents remote on loopback, recorder attached");
    let zen = measure_cell(exe, &dir, "zen", true, &[])?;
    // The floor again, beside a running cell (a second one, not measured): the same
    // ping-pong with the cell's processes competing for the two cores, as ours do.
    eprintln!("[bench] floor: iceoryx2 ping-pong beside a second running cell");
    let load = dir.join("load");
    std::fs::create_dir_all(&load)?;
    let mut busy = cell(exe, "wcbl", &load, "load", false)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()?;
    // Until the cell runs: its event log names both agents.
    let log = load.join("load/events.jsonl");
    let t0 = Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |l| l.matches("agent_joined").count()) < 2 {
        anyhow::ensure!(t0.elapsed() < Duration::from_secs(60), "the load cell did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let fl = floor_ice(exe, n.min((15.0 * rate) as usize), rate, false);
    let _ = busy.wait();
    let mut fl = fl?;
    eprintln!("[bench] both cells again with --realtime (SCHED_FIFO loops)");
    let ice_rt = measure_cell(exe, &dir, "ice_rt", false, &["--realtime"])?;
    let zen_rt = measure_cell(exe, &dir, "zen_rt", true, &["--realtime"])?;
    eprintln!("[bench] iceoryx2 once more with the coordinator busy-polling, and its floor");
    let mut fs = floor_ice(exe, n, rate, true)?;
    let ice_bp = measure_cell(exe, &dir, "ice_bp", false, &["--busy-poll"])?;
    let _ = std::fs::remove_dir_all(&dir);

    let pfi = percentiles(&mut fi);
    let pfz = percentiles(&mut fz);
    let pfl = percentiles(&mut fl);
    let pfs = percentiles(&mut fs);
    let (fi99, fz99, fl99, fs99) = (pfi[1], pfz[1], pfl[1], pfs[1]);
    let mut out = String::from(
        "| path (µs) | samples | late² | p50 | p99 | p99.9 | max | p99 / floor p99 |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let row = |what: &str, n: usize, late: usize, p: [f64; 4], ratio: String| {
        let [a, b, c, d] = p;
        format!("| {what} | {n} | {late} | {a:.0} | {b:.0} | {c:.0} | {d:.0} | {ratio} |\n")
    };
    // One of our cells: its ratio to the floor (and to the loaded floor where given).
    let cell_row = |label: &str, r: &CellRun, floor99: f64, loaded: Option<f64>| {
        let ratio = match loaded {
            Some(l) => format!("{:.2} ({:.2} × the loaded floor)", r.p[1] / floor99, r.p[1] / l),
            None => format!("{:.2}", r.p[1] / floor99),
        };
        let note = if r.realtime_applied { "" } else { " (not applied: no permission)" };
        row(&format!("{label}{note}"), r.samples, r.late, r.p, ratio)
    };
    for line in [
        row("floor: iceoryx2 ping-pong (event + listener)", fi.len(), 0, pfi, "1".into()),
        row(
            "floor: the same, beside a running cell",
            fl.len(),
            0,
            pfl,
            format!("{:.2}", fl99 / fi99),
        ),
        cell_row("**pose → lease, iceoryx2 (r1 + r2)**", &ice, fi99, Some(fl99)),
        cell_row("pose → lease, iceoryx2, `--realtime`", &ice_rt, fi99, None),
        row("floor: Zenoh TCP ping-pong", fz.len(), 0, pfz, "1".into()),
        cell_row("**pose → lease, Zenoh TCP (r1 + r2)**", &zen, fz99, None),
        cell_row("pose → lease, Zenoh TCP, `--realtime`", &zen_rt, fz99, None),
        row(
            "floor: iceoryx2 ping-pong, the echo side spinning on its listener",
            fs.len(),
            0,
            pfs,
            "1".into(),
        ),
        cell_row("pose → lease, iceoryx2, coordinator `--busy-poll`", &ice_bp, fs99, None),
    ] {
        out.push_str(&line);
    }
    out.push_str(
        "\n² round trips not back within one pose period (the agent's next tick), counted at the \
         time waited once a later pose was answered.\n\n",
    );
    for (what, r) in [
        ("iceoryx2", &ice),
        ("Zenoh", &zen),
        ("iceoryx2 --realtime", &ice_rt),
        ("Zenoh --realtime", &zen_rt),
        ("iceoryx2 --busy-poll", &ice_bp),
    ] {
        let cell_s = r.summary["cell_time_s"].as_f64().unwrap_or(f64::NAN);
        let cpu = r.summary["coordinator_cpu_s"].as_f64().unwrap_or(f64::NAN);
        out.push_str(&format!(
            "- {what}: safety core per pose decision median {} ns, p99 {} ns (of the poses \
             that moved: median {} ns, p99 {} ns; of that, before the lease is sent: median {} \
             ns, p99 {} ns); coordinator CPU {cpu:.2} s over {cell_s:.1} s of cell ({:.0} % of \
             one core); robots judged lost (spurious stops): {}; violations: {}.\n",
            r.summary["step_ns_p50"],
            r.summary["step_ns_p99"],
            r.summary["step_moved_ns_p50"],
            r.summary["step_moved_ns_p99"],
            r.summary["lease_moved_ns_p50"],
            r.summary["lease_moved_ns_p99"],
            100.0 * cpu / cell_s,
            r.lost,
            r.summary["violations"],
        ));
    }
    Ok(out)
}

/// `weldcell run` of the benchmark cell: time scale 1, every robot remote over Zenoh when
/// `zenoh`, the recorder attached, run directory `dir/name`, recording `dir/name.mcap`, its
/// own iceoryx2 prefix.
fn cell(exe: &Path, prefix: &str, dir: &Path, name: &str, zenoh: bool) -> Command {
    let mut c = Command::new(exe);
    c.args(["run", "--time-scale", "1"]);
    if zenoh {
        c.args(["--remote", "r1", "--remote", "r2"]);
    }
    c.arg("--prefix")
        .arg(format!("wcb{prefix}{}_", std::process::id()))
        .arg("--dir")
        .arg(dir.join(name))
        .arg("--record")
        .arg(dir.join(format!("{name}.mcap")));
    c
}

fn tempfile_dir() -> anyhow::Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("weldcell-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
