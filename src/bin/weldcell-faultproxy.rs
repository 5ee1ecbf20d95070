//! `weldcell-faultproxy`: a fault-injecting relay in the real Zenoh path between one remote
//! agent and the coordinator (fault scenario S6). Two Zenoh sessions: one listens where the
//! agent connects, one connects to the coordinator; the relay carries the robot's poses up and
//! its commands down, and commits, by a seeded schedule, one fault per sample at the given
//! rates: drop, duplicate, reorder (held back behind the next sample), delay, bit flip
//! (within the CRC-covered bytes or the CRC), a well-formed sample of another protocol
//! version, and the replay of samples captured from an earlier run (`--capture` writes them,
//! `--replay` injects them). It counts what it did in a JSON report, rewritten every 100 ms.
//! A test tool: it is not part of a cell.

use std::collections::VecDeque;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Parser;
use rand::{Rng, SeedableRng};
use weldcell_proto::wire::WIRE_VERSION;
use weldcell_transport::zen;
use zenoh::Wait;

#[derive(Parser)]
struct Args {
    /// Cell name (for the keys).
    #[arg(long, default_value = "default")]
    cell: String,
    /// Robot index whose traffic is relayed.
    #[arg(long)]
    robot: usize,
    /// Endpoint the agent connects to.
    #[arg(long)]
    listen: String,
    /// The coordinator's endpoint.
    #[arg(long)]
    connect: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 0.0)]
    drop: f64,
    #[arg(long, default_value_t = 0.0)]
    duplicate: f64,
    #[arg(long, default_value_t = 0.0)]
    reorder: f64,
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
    /// Delay of a delayed sample (ms, wall).
    #[arg(long, default_value_t = 5.0)]
    delay_ms: f64,
    #[arg(long, default_value_t = 0.0)]
    flip: f64,
    #[arg(long, default_value_t = 0.0)]
    version: f64,
    /// Write the first 500 samples of each direction here (hex lines `pose …` / `command …`).
    #[arg(long)]
    capture: Option<PathBuf>,
    /// Inject samples from this capture, at `--replay-rate` per relayed sample.
    #[arg(long)]
    replay: Option<PathBuf>,
    #[arg(long, default_value_t = 0.0)]
    replay_rate: f64,
    /// The JSON report.
    #[arg(long)]
    report: PathBuf,
}

#[derive(Default, serde::Serialize)]
struct Counts {
    relayed: u64,
    dropped: u64,
    duplicated: u64,
    reordered: u64,
    delayed: u64,
    flipped: u64,
    versioned: u64,
    replayed: u64,
    /// Passed untouched: nobody listened yet, or the cell had ended.
    passed: u64,
}

/// One direction of the relay.
struct Lane {
    name: &'static str,
    counts: Counts,
    held: Option<Vec<u8>>,
    delayed: VecDeque<(Instant, Vec<u8>)>,
    replay: Vec<Vec<u8>>,
    captured: usize,
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(s.get(i..i + 2)?, 16).ok()).collect()
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(a.seed);
    let down =
        zenoh::open(zen::config(std::slice::from_ref(&a.listen), &[]).map_err(anyhow::Error::msg)?)
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh (agent side): {e}"))?;
    let up = zenoh::open(
        zen::config(&[], std::slice::from_ref(&a.connect)).map_err(anyhow::Error::msg)?,
    )
    .wait()
    .map_err(|e| anyhow::anyhow!("zenoh (coordinator side): {e}"))?;
    let pose_key = zen::pose_key(&a.cell, a.robot);
    let cmd_key = zen::command_key(&a.cell, a.robot);
    let poses_in = down.declare_subscriber(pose_key.clone()).wait().map_err(anyhow::Error::msg)?;
    let cmds_in = up.declare_subscriber(cmd_key.clone()).wait().map_err(anyhow::Error::msg)?;
    let poses_out = up.declare_publisher(pose_key).wait().map_err(anyhow::Error::msg)?;
    let cmds_out = down.declare_publisher(cmd_key).wait().map_err(anyhow::Error::msg)?;
    let mut lanes = [
        Lane {
            name: "pose",
            counts: Counts::default(),
            held: None,
            delayed: VecDeque::new(),
            replay: vec![],
            captured: 0,
        },
        Lane {
            name: "command",
            counts: Counts::default(),
            held: None,
            delayed: VecDeque::new(),
            replay: vec![],
            captured: 0,
        },
    ];
    if let Some(f) = &a.replay {
        for line in std::fs::read_to_string(f)?.lines() {
            if let Some((dir, h)) = line.split_once(' ')
                && let Some(b) = unhex(h)
                && let Some(l) = lanes.iter_mut().find(|l| l.name == dir)
            {
                l.replay.push(b);
            }
        }
    }
    let mut capture = a.capture.as_ref().map(std::fs::File::create).transpose()?;
    let mut last_report = Instant::now();
    let mut ended = false;
    // Commands sent to the listening agent that decode but are addressed to another agent
    // session than the one whose poses pass here (replays, and leases the coordinator still
    // sent to the earlier session): what the agent must refuse as `addressee`.
    let foreign = std::cell::Cell::new(0u64);
    let agent_session = std::cell::Cell::new(0u64);
    let counting = std::cell::Cell::new(false);
    loop {
        let mut busy = false;
        for (i, lane) in lanes.iter_mut().enumerate() {
            let sample = if i == 0 { poses_in.try_recv() } else { cmds_in.try_recv() };
            let out = if i == 0 { &poses_out } else { &cmds_out };
            let send = |b: &[u8]| {
                if i == 1
                    && counting.get()
                    && weldcell_proto::wire::LeaseSample::decode(b)
                        .is_ok_and(|l| l.agent_session != agent_session.get())
                {
                    foreign.set(foreign.get() + 1);
                }
                out.put(b.to_vec()).wait().map_err(|e| anyhow::anyhow!("put: {e}"))
            };
            // Delayed samples whose time has come.
            while lane.delayed.front().is_some_and(|(t, _)| *t <= Instant::now()) {
                let (_, b) = lane.delayed.pop_front().expect("front");
                send(&b)?;
            }
            let Ok(Some(s)) = sample else { continue };
            busy = true;
            let mut b = s.payload().to_bytes().to_vec();
            if i == 0
                && let Ok(p) = weldcell_proto::wire::PoseSample::decode(&b)
            {
                agent_session.set(p.session);
            }
            // Faults only while the receiving side listens and the cell has not ended: what
            // nobody receives is counted by nobody. The cell's End passes untouched, and after
            // it everything does.
            let listening = out.matching_status().wait().map(|m| m.matching()).unwrap_or(false);
            if i == 1 && weldcell_proto::wire::LeaseSample::decode(&b).is_ok_and(|l| l.command == 3)
            {
                ended = true;
            }
            counting.set(i == 1 && listening && !ended);
            if ended || !listening {
                lane.counts.passed += 1;
                if let Some(h) = lane.held.take() {
                    send(&h)?;
                }
                send(&b)?;
                continue;
            }
            if let Some(f) = capture.as_mut()
                && lane.captured < 500
            {
                writeln!(f, "{} {}", lane.name, hex(&b))?;
                f.flush()?;
                lane.captured += 1;
            }
            let c = &mut lane.counts;
            let x: f64 = rng.r#gen();
            let mut p = 0.0;
            let mut hit = |rate: f64| {
                p += rate;
                x < p
            };
            if hit(a.drop) {
                c.dropped += 1;
            } else if hit(a.duplicate) {
                c.duplicated += 1;
                send(&b)?;
                send(&b)?;
            } else if hit(a.reorder) {
                c.reordered += 1;
                if let Some(h) = lane.held.replace(b) {
                    send(&h)?;
                }
                continue;
            } else if hit(a.delay) {
                c.delayed += 1;
                lane.delayed
                    .push_back((Instant::now() + Duration::from_secs_f64(a.delay_ms * 1e-3), b));
            } else if hit(a.flip) && b.len() > 8 {
                c.flipped += 1;
                let bit = rng.gen_range(0..(b.len() - 4) * 8);
                b[bit / 8] ^= 1 << (bit % 8);
                send(&b)?;
            } else if hit(a.version) && b.len() > 8 {
                c.versioned += 1;
                b[0..2].copy_from_slice(&(WIRE_VERSION + 1).to_le_bytes());
                let n = b.len() - 8;
                let crc = crc32fast::hash(&b[..n]);
                b[n..n + 4].copy_from_slice(&crc.to_le_bytes());
                send(&b)?;
            } else {
                c.relayed += 1;
                send(&b)?;
            }
            // A held-back sample goes out behind the one that overtook it.
            if let Some(h) = lane.held.take() {
                send(&h)?;
            }
            if !lane.replay.is_empty() && rng.r#gen::<f64>() < a.replay_rate {
                let k = (lane.counts.replayed as usize) % lane.replay.len();
                lane.counts.replayed += 1;
                send(&lane.replay[k])?;
            }
        }
        if last_report.elapsed() > Duration::from_millis(100) {
            last_report = Instant::now();
            let json = serde_json::json!({
                "pose": &lanes[0].counts,
                "command": &lanes[1].counts,
                "foreign_commands": foreign.get(),
            });
            let tmp = a.report.with_extension("tmp");
            std::fs::write(&tmp, serde_json::to_vec(&json)?)?;
            std::fs::rename(&tmp, &a.report)?;
        }
        if !busy {
            std::thread::sleep(Duration::from_micros(100));
        }
    }
}
