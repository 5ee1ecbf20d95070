//! The simulated robot agent (`weldcell agent --robot ID`): follows its part of the plan,
//! publishes its pose over iceoryx2 at a fixed rate, and obeys its lease.
//!
//! # Motion
//! The plan's paths are joint samples checked by the planner; the agent moves through them at
//! the travel speed along the TCP path (linear in joint space between samples), approaches,
//! dwells `weld_time` on the joint, retracts, and dwells `reversal_time` before a pose change.
//! It moves only while it holds an unexpired `Go`: a `Go` runs out one lease after the pose it
//! was decided on (the lease echoes that pose's time on the agent's own clock) and at most one
//! lease after receipt, so no two clocks need to agree. Between two ticks the robot advances
//! only for the part of the interval its lease covered (a descheduled agent does not jump ahead
//! on an expired lease). On `Hold` it decelerates to a stop on its path, its speed falling
//! linearly to zero over [`HOLD_STOP_TIME`] (the coordinator's margin budgets that stopping
//! time); on `Stop` or expiry it stops where it is (an emergency stop: the simulated arm
//! stands at once, short of where any braking would bring it). A weld once started burns to its end in place whatever the lease (the gun stands
//! still while it welds); only the end of the cell, or a restart, cuts it: interrupted,
//! reported, neither counted nor redone. Which commands it obeys is [`gate`]'s rule: a lease
//! for another robot or agent session, of another or an earlier coordinator session, or out
//! of sequence is refused and counted by reason.
//!
//! # Clock
//! Cell time = wall time since start × `time_scale`; leases and the plan are in cell time.
//!
//! Transport: iceoryx2 by default; Zenoh with `--connect ENDPOINT` (a remote agent), with a
//! liveliness token.
//!
//! Every planned move — air move, approach, retract — starts and ends at rest, accelerating and
//! braking at the cell's `acceleration` on its path ([`weldcell_model::motion`], the planner's
//! time model too). A Go after a stand (a Hold, an expired lease) accelerates the robot again
//! at the same rate from the speed it has; the planner's simulation does not model that rise
//! (at most half a ramp time, 25 ms by default, later per resume).

pub mod gate;

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;
use weldcell_model::motion::{profiled_duration, profiled_progress};
use weldcell_proto::plan::{Plan, RobotPlan, TimeModel};
use weldcell_proto::wire::{LeaseSample, MotionState, PoseSample};
use weldcell_proto::{ice, zen};

/// Agent settings.
#[derive(Clone, Debug)]
pub struct AgentArgs {
    /// Robot id in the cell.
    pub robot: String,
    /// iceoryx2 prefix shared by the cell's processes.
    pub prefix: String,
    /// Cell-time speed-up.
    pub time_scale: f64,
    /// Pose rate (Hz, wall clock).
    pub rate_hz: f64,
    /// Session id (new per start).
    pub session: u64,
    /// Zenoh endpoints to connect to (e.g. `tcp/127.0.0.1:7447`); empty: iceoryx2.
    pub connect: Vec<String>,
    /// Measure each pose's round trip to its lease (wait for the lease event-driven after each
    /// pose) and write the latencies (ns, one per line) here at the end: the runtime benchmark.
    pub latency: Option<std::path::PathBuf>,
    /// TLS material (`weldcell certs`) for Zenoh; the agent presents `agent-<robot>`.
    pub tls: Option<std::path::PathBuf>,
    /// A fault to inject (tests and demos only).
    pub fault: Option<Fault>,
    /// Write the true simulated trajectory here, one line per tick (for fault-test oracles).
    pub trace: Option<std::path::PathBuf>,
    /// The simulated arm's physical state ([`ArmState`]), rewritten every tick; when the file
    /// exists at start, the agent starts from it — a restarted agent finds the arm where the
    /// killed one left it, as a real arm would stand.
    pub state: Option<std::path::PathBuf>,
}

/// Faults an agent can be told to commit, for fault-injection tests: a misbehaving robot in
/// the real process over the real transport.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// After its first `Go`, move at full speed whatever the coordinator says (a robot whose
    /// controller ignores the safety channel): the coordinator must see what follows.
    IgnoreLeases,
    /// Its clock runs this many times as fast as the true one (skew): poses carry the skewed
    /// time, leases are counted on it.
    ClockSkew(f64),
    /// After its third weld, for [`FAULT_TICKS`] ticks, it reports joint 1 a radian off its true
    /// value (an impossible jump); the robot itself does not move so.
    ReportJump,
    /// After its third weld, for [`FAULT_TICKS`] ticks, it also sends poses claiming to be the
    /// other robot, on its own service or key.
    ClaimOtherId,
    /// After its third weld, in its next air move, the process aborts (a crashed agent: no
    /// goodbye, its resources left behind, as under SIGKILL).
    Crash,
    /// In the dwell of its fourth weld its clock jumps by this many seconds of cell time
    /// (forward if positive, back if negative), once: poses carry the jumped time and leases
    /// are counted on it from then on (the torch dwells on true time, as before).
    ClockJump(f64),
}

/// How many ticks the reporting faults last.
pub const FAULT_TICKS: u32 = 50;

/// The true trajectory, one line per tick, flushed each tick so that it survives SIGKILL:
/// `wall_ns,t_true,q1,…,q6,state,welds` — Unix time, the true cell time (unskewed), the joint
/// angles (rad) the simulated robot really has, its motion state and welds done.
struct Trace(std::io::BufWriter<std::fs::File>);

impl Trace {
    fn open(p: &std::path::Path) -> anyhow::Result<Trace> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(p)
            .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        Ok(Trace(std::io::BufWriter::new(f)))
    }
    fn write(&mut self, t: f64, q: &Joints, state: MotionState, welds: u32) -> anyhow::Result<()> {
        use std::io::Write;
        let wall = weldcell_proto::status::wall_ns();
        writeln!(
            self.0,
            "{wall},{t:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},{welds}",
            q[0], q[1], q[2], q[3], q[4], q[5], state as u8
        )?;
        self.0.flush()?;
        Ok(())
    }
}

/// Where the simulated arm stands: its place on its timeline and its joints. Persisted every
/// tick (one fixed-size record rewritten in place: a process killed mid-run leaves the last
/// complete record), so that a restarted agent starts where the arm stopped. On resume the
/// record is checked against the plan: the joints must lie on the planned — collision-checked
/// — path at that place, and the weld count must match the welds before it; otherwise the agent
/// refuses to start (the arm would have to be jogged back by hand), and nothing moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Timeline piece index.
    pub piece: usize,
    /// Time into that piece (s of work).
    pub in_piece: f64,
    /// Work done (s).
    pub done: f64,
    /// Welds completed.
    pub welds: u32,
    /// Joint angles (rad).
    pub q: Joints,
}

const STATE_MAGIC: &str = "weldcell-arm-state-v1";
const STATE_BYTES: usize = 320;

impl ArmState {
    /// The record: one text line, padded with spaces to a fixed size.
    pub fn encode(&self) -> Vec<u8> {
        let q = &self.q;
        let mut s = format!(
            "{STATE_MAGIC} {} {:.12e} {:.12e} {} {:.15e} {:.15e} {:.15e} {:.15e} {:.15e} {:.15e}",
            self.piece, self.in_piece, self.done, self.welds, q[0], q[1], q[2], q[3], q[4], q[5]
        );
        while s.len() < STATE_BYTES - 1 {
            s.push(' ');
        }
        s.push('\n');
        s.into_bytes()
    }

    /// Parses a record.
    pub fn decode(text: &str) -> Result<ArmState, String> {
        let f: Vec<&str> = text.split_whitespace().collect();
        if f.first() != Some(&STATE_MAGIC) || f.len() != 11 {
            return Err(format!("not a {STATE_MAGIC} record"));
        }
        let num = |i: usize| -> Result<f64, String> {
            f[i].parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("field {i} '{}' is not a finite number", f[i]))
        };
        let int = |i: usize| -> Result<u64, String> {
            f[i].parse::<u64>().map_err(|_| format!("field {i} '{}' is not a count", f[i]))
        };
        Ok(ArmState {
            piece: int(1)? as usize,
            in_piece: num(2)?,
            done: num(3)?,
            welds: u32::try_from(int(4)?).map_err(|_| "weld count out of range".to_string())?,
            q: [num(5)?, num(6)?, num(7)?, num(8)?, num(9)?, num(10)?],
        })
    }

    /// Reads `path` and checks it against the timeline.
    fn resume(path: &std::path::Path, line: &[Piece]) -> anyhow::Result<ArmState> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("arm state {}: {e}", path.display()))?;
        let st = ArmState::decode(&text)
            .map_err(|e| anyhow::anyhow!("arm state {}: {e}", path.display()))?;
        let bad = |why: String| {
            anyhow::anyhow!("arm state {}: {why}; the agent does not move the arm", path.display())
        };
        if st.piece > line.len() {
            return Err(bad(format!("piece {} beyond the plan's {}", st.piece, line.len())));
        }
        let welds_before = line[..st.piece]
            .iter()
            .filter(|p| matches!(p, Piece::Dwell { weld: true, .. }))
            .count() as u32;
        if st.welds != welds_before {
            return Err(bad(format!(
                "{} welds recorded, but the plan has {welds_before} before piece {}",
                st.welds, st.piece
            )));
        }
        let planned = match line.get(st.piece) {
            Some(p) => {
                if st.in_piece < 0.0 || st.in_piece > p.duration() + 1e-9 {
                    return Err(bad(format!(
                        "{} s into a piece of {} s",
                        st.in_piece,
                        p.duration()
                    )));
                }
                p.at(st.in_piece)
            }
            None => line.last().map_or(st.q, |p| p.at(p.duration())),
        };
        let off = (0..6).map(|i| (planned[i] - st.q[i]).abs()).fold(0.0, f64::max);
        if off > 1e-6 {
            return Err(bad(format!(
                "the arm stands {off:.6} rad off its planned path at piece {}",
                st.piece
            )));
        }
        Ok(st)
    }
}

struct StateFile(std::fs::File);

impl StateFile {
    fn open(p: &std::path::Path) -> anyhow::Result<StateFile> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(p)
            .map_err(|e| anyhow::anyhow!("arm state {}: {e}", p.display()))?;
        Ok(StateFile(f))
    }
    fn write(&self, st: &ArmState) -> anyhow::Result<()> {
        use std::os::unix::fs::FileExt;
        self.0.write_all_at(&st.encode(), 0)?;
        Ok(())
    }
}

/// The agent's transport: iceoryx2 on the same host, Zenoh to a remote coordinator.
#[allow(clippy::large_enum_variant)] // one per process
enum Link {
    Ice {
        node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
        publisher:
            iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, PoseSample, ()>,
        commands: iceoryx2::port::subscriber::Subscriber<
            iceoryx2::prelude::ipc::Service,
            LeaseSample,
            (),
        >,
        notifier: iceoryx2::port::notifier::Notifier<iceoryx2::prelude::ipc::Service>,
        /// The lease event, when the agent waits for its leases event-driven (`--latency`).
        leased: Option<iceoryx2::port::listener::Listener<iceoryx2::prelude::ipc::Service>>,
    },
    Zen {
        _session: zenoh::Session,
        publisher: zenoh::pubsub::Publisher<'static>,
        commands:
            zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
        _token: zenoh::liveliness::LivelinessToken,
    },
}

impl Link {
    fn open(cell: &Cell, r: usize, args: &AgentArgs) -> anyhow::Result<Link> {
        use zenoh::Wait;
        if args.connect.is_empty() {
            let node = ice::node(&format!("agent_{}", args.robot), &args.prefix)
                .map_err(|e| anyhow::anyhow!("iceoryx2 node: {e}"))?;
            let publisher = ice::pose_publisher(&node, &cell.name, r)
                .map_err(|e| anyhow::anyhow!("pose publisher: {e}"))?;
            let commands = ice::command_subscriber(&node, &cell.name, r)
                .map_err(|e| anyhow::anyhow!("command subscriber: {e}"))?;
            let wake = ice::wake_service(&node, &cell.name)
                .map_err(|e| anyhow::anyhow!("wake service: {e}"))?;
            let notifier =
                wake.notifier_builder().create().map_err(|e| anyhow::anyhow!("notifier: {e:?}"))?;
            let leased = match &args.latency {
                Some(_) => Some(
                    ice::lease_event_service(&node, &cell.name, r)
                        .map_err(|e| anyhow::anyhow!("lease event service: {e}"))?
                        .listener_builder()
                        .create()
                        .map_err(|e| anyhow::anyhow!("lease listener: {e:?}"))?,
                ),
                None => None,
            };
            Ok(Link::Ice { node, publisher, commands, notifier, leased })
        } else {
            let cfg = match &args.tls {
                None => zen::config(&[], &args.connect),
                Some(dir) => zen::Tls::new(dir, &zen::agent_role(&args.robot))
                    .and_then(|t| zen::secure_config(&[], &args.connect, Some(&t), None)),
            }
            .map_err(|e| anyhow::anyhow!(e))?;
            let session =
                zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("zenoh session: {e}"))?;
            let publisher = session
                .declare_publisher(zen::pose_key(&cell.name, r))
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh publisher: {e}"))?;
            let commands = session
                .declare_subscriber(zen::command_key(&cell.name, r))
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh subscriber: {e}"))?;
            let token = session
                .liveliness()
                .declare_token(zen::alive_key(&cell.name, "agent", &args.robot))
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh liveliness: {e}"))?;
            Ok(Link::Zen { _session: session, publisher, commands, _token: token })
        }
    }

    /// Received leases: `Ok` decoded and verified, `Err` rejected.
    fn receive(&self) -> anyhow::Result<Vec<Result<LeaseSample, ()>>> {
        let mut out = Vec::new();
        match self {
            Link::Ice { commands, .. } => {
                while let Some(s) =
                    commands.receive().map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
                {
                    let l: LeaseSample = *s;
                    out.push(l.verify().map(|_| l).map_err(|_| ()));
                }
            }
            Link::Zen { commands, .. } => {
                while let Ok(Some(s)) = commands.try_recv() {
                    out.push(LeaseSample::decode(&s.payload().to_bytes()).map_err(|_| ()));
                }
            }
        }
        Ok(out)
    }

    fn send(&self, p: &PoseSample) -> anyhow::Result<()> {
        use zenoh::Wait;
        match self {
            Link::Ice { publisher, notifier, .. } => {
                publisher
                    .loan_uninit()
                    .map_err(|e| anyhow::anyhow!("loan: {e:?}"))?
                    .write_payload(*p)
                    .send()
                    .map_err(|e| anyhow::anyhow!("send: {e:?}"))?;
                let _ = notifier.notify_with_custom_event_id(ice::POSE_PUBLISHED);
            }
            Link::Zen { publisher, .. } => {
                publisher.put(p.encode()).wait().map_err(|e| anyhow::anyhow!("zenoh put: {e}"))?
            }
        }
        Ok(())
    }

    /// Waits up to `d` for leases, woken by their arrival (iceoryx2: the coordinator's lease
    /// event; Zenoh: the subscriber's channel), and returns what came.
    fn wait_lease(&self, d: Duration) -> anyhow::Result<Vec<Result<LeaseSample, ()>>> {
        match self {
            Link::Ice { leased: Some(l), .. } => {
                l.timed_wait(|_| {}, d).map_err(|e| anyhow::anyhow!("lease wait: {e:?}"))?;
            }
            Link::Ice { node, .. } => {
                let _ = node.wait(d);
            }
            Link::Zen { commands, .. } => {
                if let Ok(Some(s)) = commands.recv_timeout(d) {
                    let mut out =
                        vec![LeaseSample::decode(&s.payload().to_bytes()).map_err(|_| ())];
                    out.extend(self.receive()?);
                    return Ok(out);
                }
            }
        }
        self.receive()
    }

    fn wait(&self, d: Duration) -> anyhow::Result<()> {
        match self {
            // A stop/continue (SIGSTOP, SIGCONT) interrupts the wait too: only Ctrl-C or
            // SIGTERM end the agent.
            // (`termination_requested` consumes the signal: a `TerminationRequest` has seen it.)
            Link::Ice { node, .. } => match node.wait(d) {
                Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) => {
                    Err(anyhow::anyhow!("interrupted (SIGINT or SIGTERM)"))
                }
                Err(_) if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() => {
                    Err(anyhow::anyhow!("interrupted (SIGINT or SIGTERM)"))
                }
                _ => Ok(()),
            },
            Link::Zen { .. } => {
                std::thread::sleep(d);
                Ok(())
            }
        }
    }
}

/// Nanoseconds from monotonic time `mono_ns` back to the last tick at or before it of robot
/// `slot.0` of `slot.1` on a grid of period `p_ns`: the agents of one host tick at the same
/// rate, offset by `p / robots` from each other on the shared monotonic clock.
fn since_grid_tick(mono_ns: u64, p_ns: u64, slot: (usize, usize)) -> u64 {
    let p = p_ns.max(1);
    let offset = p * slot.0 as u64 / slot.1.max(1) as u64;
    (mono_ns % p + p - offset % p) % p
}

/// The last tick at or before `now` of robot `slot.0` of `slot.1` on this host's tick grid
/// ([`since_grid_tick`]), so that the two agents' poses do not reach the coordinator at the
/// same moment and neither decision waits for the other's (an agent on another host has its
/// own clock, hence its own phase; nothing depends on it but latency). `now` itself when the
/// clock cannot be read.
fn last_grid_tick(period: Duration, slot: (usize, usize), now: Instant) -> Instant {
    use iceoryx2_bb_posix::clock::{ClockType, Time};
    let Ok(t) = Time::now_with_clock(ClockType::Monotonic) else { return now };
    let back = since_grid_tick(t.as_duration().as_nanos() as u64, period.as_nanos() as u64, slot);
    now.checked_sub(Duration::from_nanos(back)).unwrap_or(now)
}

/// How long a robot takes to decelerate to a stop on its path after a `Hold` (s of cell time;
/// the speed falls linearly, so it covers half its speed times this). The coordinator's
/// margin counts it as the stopping time ([`HOLD_STOP_TIME`] is its `stop_time`); the
/// default cell's acceleration (40 m/s² at 2 m/s) brakes a planned move in the same time. A
/// `Stop`, or a lease running out, stops the simulated robot at once (an emergency stop).
pub const HOLD_STOP_TIME: f64 = 0.05;

/// The work done in `[a, b]` (s at full speed) by a speed fraction rising linearly from 0 at
/// `tr` to 1 at `tr + t` and staying there.
fn rising(tr: f64, t: f64, a: f64, b: f64) -> f64 {
    let f = |x: f64| {
        let u = (x - tr).max(0.0);
        if u < t { u * u / (2.0 * t) } else { u - t / 2.0 }
    };
    (f(b) - f(a)).max(0.0)
}

/// What the agent did.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentReport {
    /// Welds completed.
    pub welds: u32,
    /// Poses published.
    pub poses: u64,
    /// Leases refused, by reason ([`gate`]).
    pub rejected: gate::Refusals,
    /// Cell time at the end (s).
    pub cell_time: f64,
    /// Cell time spent not moving while work was left (s).
    pub stopped_time: f64,
    /// Welds cut off mid-dwell (by a restart, or by the end of the cell): not counted in
    /// `welds`, not redone.
    pub interrupted: u32,
}

#[derive(Clone, Debug)]
enum Piece {
    Dwell {
        q: Joints,
        secs: f64,
        state: MotionState,
        weld: bool,
    },
    /// `s`: cumulative time at full speed per sample; `ramp`: the time to full speed from rest
    /// and back to rest ([`weldcell_model::motion`]).
    Path {
        q: Vec<Joints>,
        s: Vec<f64>,
        ramp: f64,
        state: MotionState,
    },
}

impl Piece {
    fn duration(&self) -> f64 {
        match self {
            Piece::Dwell { secs, .. } => *secs,
            Piece::Path { s, ramp, .. } => {
                profiled_duration(s.last().copied().unwrap_or(0.0), *ramp)
            }
        }
    }
    fn at(&self, t: f64) -> Joints {
        match self {
            Piece::Dwell { q, .. } => *q,
            Piece::Path { q, s, ramp, .. } => {
                if q.len() < 2 {
                    return q[0];
                }
                let d = profiled_progress(t, *s.last().unwrap_or(&0.0), *ramp);
                let k = s.partition_point(|x| *x < d).clamp(1, q.len() - 1);
                let (s0, s1) = (s[k - 1], s[k]);
                let f = if s1 > s0 { (d - s0) / (s1 - s0) } else { 1.0 };
                std::array::from_fn(|i| q[k - 1][i] + (q[k][i] - q[k - 1][i]) * f)
            }
        }
    }
    fn state(&self) -> MotionState {
        match self {
            Piece::Dwell { state, .. } | Piece::Path { state, .. } => *state,
        }
    }
}

/// Time at full speed (s) of the straight joint-space step `a → b` of robot `r` under `tm`:
/// the TCP at the travel speed and, for [`TimeModel::Limits`], every joint within its speed
/// limit ([`weldcell_model::robot::Robot::move_time`]); for [`TimeModel::Paper`] the TCP
/// distance over the travel speed alone. Planner and agents time steps with this only.
pub fn step_time(cell: &Cell, r: usize, a: &Joints, b: &Joints, tm: TimeModel) -> f64 {
    let robot = &cell.robots[r];
    let v = cell.process.travel_speed;
    match tm {
        TimeModel::Limits => robot.move_time(a, b, v),
        TimeModel::Paper => {
            (robot.tcp(b).translation.vector - robot.tcp(a).translation.vector).norm() / v
        }
    }
}

/// The ramp time of planned moves under `tm` (s): the cell's `v / a`
/// ([`weldcell_model::motion`]), or 0 for the paper's plain L / v.
pub fn planned_ramp(cell: &Cell, tm: TimeModel) -> f64 {
    match tm {
        TimeModel::Limits => cell.process.ramp_time(),
        TimeModel::Paper => 0.0,
    }
}

/// Time at full speed (s) of the approach from joint `approach` to `weld` (and of the retract):
/// [`step_time`], and never faster than the standoff at the travel speed.
pub fn approach_time(
    cell: &Cell,
    r: usize,
    approach: &Joints,
    weld: &Joints,
    tm: TimeModel,
) -> f64 {
    let p = &cell.process;
    step_time(cell, r, approach, weld, tm).max(p.standoff / p.travel_speed)
}

/// A path timed by [`step_time`], from rest to rest at [`planned_ramp`]; `s` holds the
/// cumulative time at full speed.
fn path(cell: &Cell, r: usize, q: Vec<Joints>, state: MotionState, tm: TimeModel) -> Piece {
    let mut s = vec![0.0];
    for w in q.windows(2) {
        let dt = step_time(cell, r, &w[0], &w[1], tm);
        s.push(s.last().copied().unwrap_or(0.0) + dt);
    }
    Piece::Path { q, s, ramp: planned_ramp(cell, tm), state }
}

/// Cuts the weld dwelling at `at.0` short — interrupted: neither counted done nor silently
/// redone — by skipping the rest of its dwell (`secs` long); says so, with `why`.
fn cut_weld(robot: &str, why: &str, welds: u32, secs: f64, at: (&mut usize, &mut f64, &mut f64)) {
    let (piece, in_piece, done) = at;
    eprintln!(
        "[agent {robot}] weld {} was interrupted by {why}: not counted, not redone",
        welds + 1
    );
    *done += secs - *in_piece;
    *piece += 1;
    *in_piece = 0.0;
}

/// The agent's timeline from its part of the plan.
fn timeline(cell: &Cell, r: usize, rp: &RobotPlan, tm: TimeModel) -> Vec<Piece> {
    let p = &cell.process;
    let mut out = Vec::new();
    for t in &rp.tasks {
        let first = t.path.first().map_or(rp.start, |w| w.q);
        if t.reversal_before {
            out.push(Piece::Dwell {
                q: first,
                secs: p.reversal_time,
                state: MotionState::Moving,
                weld: false,
            });
        }
        out.push(path(cell, r, t.path.iter().map(|w| w.q).collect(), MotionState::Moving, tm));
        let two = |a: Joints, b: Joints| Piece::Path {
            q: vec![a, b],
            s: vec![0.0, approach_time(cell, r, &a, &b, tm)],
            ramp: planned_ramp(cell, tm),
            state: MotionState::AtJoint,
        };
        out.push(two(t.approach_q, t.weld_q));
        out.push(Piece::Dwell {
            q: t.weld_q,
            secs: p.weld_time,
            state: MotionState::AtJoint,
            weld: true,
        });
        out.push(two(t.weld_q, t.approach_q));
    }
    if !rp.end.is_empty() {
        out.push(path(cell, r, rp.end.iter().map(|w| w.q).collect(), MotionState::Moving, tm));
    }
    out
}

/// A robot's part of the plan as a function of planned work time: the one timeline the agent
/// follows and the planner's simulation predicts with.
#[derive(Clone, Debug)]
pub struct Timeline {
    pieces: Vec<Piece>,
    total: f64,
    home: Joints,
}

impl Timeline {
    /// The timeline of `rp` for robot `r` of `cell`, its moves timed by `tm` (the plan's).
    pub fn new(cell: &Cell, r: usize, rp: &RobotPlan, tm: TimeModel) -> Timeline {
        let pieces = timeline(cell, r, rp, tm);
        let total = pieces.iter().map(Piece::duration).sum();
        Timeline { pieces, total, home: rp.start }
    }

    /// Planned work time (s).
    pub fn total(&self) -> f64 {
        self.total
    }

    /// The weld dwells as intervals of planned work time `[start, end)` (s), in order.
    pub fn weld_dwells(&self) -> Vec<(f64, f64)> {
        let mut t = 0.0;
        let mut out = Vec::new();
        for p in &self.pieces {
            let d = p.duration();
            if let Piece::Dwell { weld: true, .. } = p {
                out.push((t, t + d));
            }
            t += d;
        }
        out
    }

    /// Configuration and motion state after `t` seconds of work (clamped to the end).
    pub fn at(&self, t: f64) -> (Joints, MotionState) {
        let mut left = t.max(0.0);
        for p in &self.pieces {
            let d = p.duration();
            if left < d {
                return (p.at(left), p.state());
            }
            left -= d;
        }
        (self.pieces.last().map_or(self.home, |p| p.at(p.duration())), MotionState::Done)
    }
}

/// An upper bound of how fast any point of a robot's capsules moves while it follows its
/// timeline, looking ahead: `at(p)` is the fastest capsule-end speed over the planned work in
/// `[p − step, p + horizon]`. The coordinator counts it in the separation margin, so that a
/// robot that stands (held, or dwelling at a weld) still counts at the speed it will have when
/// it moves on — the simulation starts at full speed, so speeds seen in past poses alone are
/// not a bound.
#[derive(Clone, Debug)]
pub struct SpeedBound {
    step: f64,
    v: Vec<f64>,
}

impl SpeedBound {
    /// Samples `line` of robot `r` every `step` seconds of work; `horizon` of look-ahead.
    pub fn new(cell: &Cell, r: usize, line: &Timeline, step: f64, horizon: f64) -> SpeedBound {
        let robot = &cell.robots[r];
        let n = (line.total() / step).ceil() as usize + 1;
        let mut links = Vec::new();
        let mut prev = weldcell_model::robot::PosedRobot::default();
        let mut cur = weldcell_model::robot::PosedRobot::default();
        let mut raw = Vec::with_capacity(n);
        for i in 0..n {
            // Sample at the pieces' joins too: a piece's first step is covered by the window.
            let (q, _) = line.at(i as f64 * step);
            robot.pose_capsules(&q, &mut links, &mut cur);
            let v = if i == 0 {
                0.0
            } else {
                prev.caps
                    .iter()
                    .zip(&cur.caps)
                    .map(|(a, b)| (a.a - b.a).norm().max((a.b - b.b).norm()))
                    .fold(0.0, f64::max)
                    / step
            };
            raw.push(v);
            std::mem::swap(&mut prev, &mut cur);
        }
        let w = (horizon / step).ceil() as usize + 1;
        let v = (0..n)
            .map(|i| raw[i.saturating_sub(1)..(i + w).min(n)].iter().copied().fold(0.0, f64::max))
            .collect();
        SpeedBound { step, v }
    }

    /// The bound (m/s) at `progress` seconds of planned work.
    pub fn at(&self, progress: f64) -> f64 {
        let i = (progress.max(0.0) / self.step).floor() as usize;
        self.v.get(i.min(self.v.len().saturating_sub(1))).copied().unwrap_or(0.0)
    }
}

/// Gets the plan from the coordinator over Zenoh (its queryable at
/// [`zen::plan_key`]), retrying until `timeout` (s) so that an agent may start before its
/// coordinator; the plan must be made for `cell` (its hash), as a plan file must.
pub fn fetch_plan(
    cell: &Cell,
    robot: &str,
    connect: &[String],
    tls: Option<&std::path::Path>,
    timeout: f64,
) -> anyhow::Result<Plan> {
    use zenoh::Wait;
    let cfg = match tls {
        None => zen::config(&[], connect),
        Some(dir) => zen::Tls::new(dir, &zen::agent_role(robot))
            .and_then(|t| zen::secure_config(&[], connect, Some(&t), None)),
    }
    .map_err(|e| anyhow::anyhow!(e))?;
    let session = zenoh::open(cfg).wait().map_err(|e| anyhow::anyhow!("zenoh session: {e}"))?;
    let deadline = Instant::now() + Duration::from_secs_f64(timeout);
    let key = zen::plan_key(&cell.name);
    loop {
        let replies = session
            .get(&key)
            .timeout(Duration::from_secs(1))
            .wait()
            .map_err(|e| anyhow::anyhow!("zenoh get {key}: {e}"))?;
        if let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    return Plan::decode(&sample.payload().to_bytes(), &cell.hash)
                        .map_err(|e| anyhow::anyhow!("the plan from {}: {e}", connect.join(",")));
                }
                Err(e) => anyhow::bail!("{key}: the coordinator answered with an error: {e:?}"),
            }
        }
        // No coordinator (yet): ask again shortly.
        std::thread::sleep(Duration::from_millis(100));
        if Instant::now() >= deadline {
            anyhow::bail!(
                "no coordinator of cell '{}' answered for its plan at {} within {timeout:.0} s",
                cell.name,
                connect.join(",")
            );
        }
    }
}

/// Largest change of any joint (rad) between two consecutive configurations of a plan: the
/// planner's samples are millimetres of torch travel apart (hundredths of a radian); a larger
/// step is a plan the planner did not make, whose interpolated move nobody checked.
pub const MAX_PLAN_STEP: f64 = 0.25;

/// Whether `plan` is one the planner could have made for `cell`, beyond its hash: every robot
/// of the plan is the cell's, at most once; every task welds a joint of the cell that this
/// robot reaches, and no joint is welded twice; every configuration is within the robot's joint
/// limits; the weld configuration puts the TCP on the joint and the approach configuration on
/// its approach point (within 1 mm); every air move begins exactly where the robot stands and
/// ends exactly at the approach configuration (the agents interpolate within a piece, never
/// between pieces); and each robot's configurations, in the order it moves
/// through them, change no joint by more than [`MAX_PLAN_STEP`] (whole turns of the last
/// joint excepted when the gun is axisymmetric about the flange axis: an in-place spin). An error names the robot, the
/// task and what is wrong: no robot moves on such a plan.
pub fn check_plan(cell: &Cell, plan: &Plan) -> anyhow::Result<()> {
    plan.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut welded = std::collections::HashMap::new();
    for rp in &plan.robots {
        let Some(r) = cell.robots.iter().position(|x| x.id == rp.robot) else {
            anyhow::bail!("the plan's robot '{}' is not in cell '{}'", rp.robot, cell.name);
        };
        let robot = &cell.robots[r];
        // A gun axisymmetric about the flange axis may spin in place on the last joint (the
        // planner ends a move on the goal's winding so): whole turns of joint 6 are no step.
        let axisym = robot.gun_is_axisymmetric();
        let mut prev = rp.start;
        let mut step = |q: &Joints, at: &str| -> anyhow::Result<()> {
            if !robot.within_limits(q) {
                anyhow::bail!(
                    "robot '{}', {at}: a configuration outside the joint limits",
                    rp.robot
                );
            }
            let change = |i: usize| {
                let d = q[i] - prev[i];
                if i == 5 && axisym { weldcell_model::kinematics::wrap(d).abs() } else { d.abs() }
            };
            if let Some(i) = (0..6).find(|&i| change(i) > MAX_PLAN_STEP) {
                anyhow::bail!(
                    "robot '{}', {at}: joint {} jumps {:.3} rad from the configuration before (at most {MAX_PLAN_STEP})",
                    rp.robot,
                    i + 1,
                    (q[i] - prev[i]).abs()
                );
            }
            prev = *q;
            Ok(())
        };
        step(&rp.start, "start")?;
        // Where the robot stands before each air move: the agents do not interpolate between
        // pieces, so each piece must begin exactly where the one before it ended.
        let mut stand = rp.start;
        let joins = |a: &Joints, b: &Joints| (0..6).all(|i| (a[i] - b[i]).abs() <= 1e-9);
        for (k, t) in rp.tasks.iter().enumerate() {
            let at = format!("task {k} (joint '{}')", t.joint);
            let Some(j) = cell.joints.iter().position(|x| x.id == t.joint) else {
                anyhow::bail!("robot '{}', {at}: no such joint in the cell", rp.robot);
            };
            if cell.reach[j][r].is_err() {
                anyhow::bail!("robot '{}', {at}: a joint this robot does not reach", rp.robot);
            }
            if let Some(other) = welded.insert(j, rp.robot.clone()) {
                anyhow::bail!("robot '{}', {at}: welded twice (also by '{other}')", rp.robot);
            }
            match (t.path.first(), t.path.last()) {
                (Some(first), Some(last)) => {
                    if !joins(&first.q, &stand) {
                        anyhow::bail!(
                            "robot '{}', {at}: the air move does not start where the robot stands",
                            rp.robot
                        );
                    }
                    if !joins(&last.q, &t.approach_q) {
                        anyhow::bail!(
                            "robot '{}', {at}: the air move does not end at the approach configuration",
                            rp.robot
                        );
                    }
                }
                _ => anyhow::bail!("robot '{}', {at}: no air move", rp.robot),
            }
            stand = t.approach_q;
            for (w, p) in t.path.iter().enumerate() {
                step(&p.q, &format!("{at}, waypoint {w}"))?;
            }
            step(&t.approach_q, &format!("{at}, approach"))?;
            step(&t.weld_q, &format!("{at}, weld"))?;
            step(&t.approach_q, &format!("{at}, retract"))?;
            let on = |q: &Joints, p: &weldcell_model::geometry::P3| {
                (robot.tcp(q).translation.vector - p.coords).norm() <= 1e-3
            };
            if !on(&t.weld_q, &cell.joints[j].position) {
                anyhow::bail!(
                    "robot '{}', {at}: the weld configuration is not on the joint",
                    rp.robot
                );
            }
            if !on(&t.approach_q, &cell.approach_point(j)) {
                anyhow::bail!(
                    "robot '{}', {at}: the approach configuration is not at the approach point",
                    rp.robot
                );
            }
        }
        if rp.end.first().is_some_and(|p| !joins(&p.q, &stand)) {
            anyhow::bail!(
                "robot '{}': the move home does not start where the robot stands",
                rp.robot
            );
        }
        for (w, p) in rp.end.iter().enumerate() {
            step(&p.q, &format!("end, waypoint {w}"))?;
        }
    }
    Ok(())
}

/// Runs the agent until its part of the plan is done.
pub fn run(cell: &Cell, plan: &Plan, args: &AgentArgs) -> anyhow::Result<AgentReport> {
    let r = cell
        .robots
        .iter()
        .position(|x| x.id == args.robot)
        .ok_or_else(|| anyhow::anyhow!("no robot '{}' in cell '{}'", args.robot, cell.name))?;
    let rp = plan
        .robots
        .iter()
        .find(|x| x.robot == args.robot)
        .ok_or_else(|| anyhow::anyhow!("the plan has no part for robot '{}'", args.robot))?;
    // However the plan arrived (a file, or from the coordinator over Zenoh).
    plan.check_executable()?;
    check_plan(cell, plan)?;
    let line = timeline(cell, r, rp, plan.time_model);
    let total: f64 = line.iter().map(Piece::duration).sum();
    // A persisted arm state is checked before any transport resource is made: a refused state
    // file leaves nothing behind (not even the iceoryx2 prefix's node counter).
    let resumed = match args.state.as_deref().filter(|p| p.exists()) {
        Some(p) => Some((p, ArmState::resume(p, &line)?)),
        None => None,
    };
    let link = Link::open(cell, r, args)?;
    let start = Instant::now();
    let true_clock = || start.elapsed().as_secs_f64() * args.time_scale;
    let skew = match args.fault {
        Some(Fault::ClockSkew(k)) => k,
        _ => 1.0,
    };
    // A jump (fault `ClockJump`) is added once, in the dwell of the fourth weld.
    let jump = std::cell::Cell::new(0.0f64);
    let clock = || true_clock() * skew + jump.get();
    let mut trace = args.trace.as_deref().map(Trace::open).transpose()?;
    let mut fault_ticks = 0u32;
    let period = Duration::from_secs_f64(1.0 / args.rate_hz.max(1.0));
    let mut piece = 0usize;
    let mut in_piece = 0.0f64;
    let mut done = 0.0f64;
    let mut welds = 0u32;
    let mut interrupted = 0u32;
    if let Some((p, st)) = resumed {
        piece = st.piece;
        in_piece = st.in_piece;
        done = st.done;
        welds = st.welds;
        if let Some(Piece::Dwell { weld: true, secs, .. }) = line.get(piece)
            && in_piece > 0.0
        {
            cut_weld(
                &args.robot,
                "the restart",
                welds,
                *secs,
                (&mut piece, &mut in_piece, &mut done),
            );
            interrupted += 1;
        }
        eprintln!(
            "[agent {}] resuming from {}: {welds} welds done, {:.3} s of {:.3} s of work",
            args.robot,
            p.display(),
            done,
            total
        );
    }
    let state_file = args.state.as_deref().map(StateFile::open).transpose()?;
    let mut seq = 0u64;
    let mut gate = gate::Gate::new(r as u32, args.session);
    let mut pending: Vec<Result<LeaseSample, ()>> = Vec::new();
    let mut latencies: Vec<u64> = Vec::new();
    let mut go_until = f64::NEG_INFINITY;
    // A deceleration in progress: when the Hold came, and the speed fraction it came at.
    let mut ramp: Option<(f64, f64)> = None;
    // An acceleration in progress after a stand: the (virtual) time the speed would have
    // left zero, rising linearly to the lease's speed over the cell's ramp time.
    let mut rise: Option<f64> = None;
    let rise_time = cell.process.ramp_time();
    let mut go_speed = 0.0f64;
    let mut stopped_time = 0.0;
    // Physics runs on true time: a skewed or jumped clock changes timestamps and lease
    // counting, never how far the arm moves or how long the torch dwells in a tick.
    let mut last_true = true_clock();
    let mut last = last_true * skew + jump.get();
    let mut done_since: Option<f64> = None;
    let mut end_seen = false;
    // Whether a lease decided on one of our poses came back yet (before, the coordinator is
    // not there or has not taken the robot); late round trips not yet followed by an answer,
    // and those that were.
    let mut answered = false;
    let mut late: Vec<u64> = Vec::new();
    let mut late_kept: Vec<u64> = Vec::new();
    let slot = (r, cell.robots.len());
    // The first tick at once, the next one on the grid.
    let mut next = last_grid_tick(period, slot, Instant::now());
    loop {
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            // Ctrl-C or SIGTERM: the robot stands (no lease is honoured any more) and the
            // agent ends, reporting it.
            anyhow::bail!(
                "interrupted (SIGINT or SIGTERM) at {:.2} s of cell time, {welds} welds done: the robot stands",
                clock()
            );
        }
        // One reading of the true clock for both (the agent's clock is a function of it).
        let now_true = true_clock();
        let now = now_true * skew + jump.get();
        let true_dt = (now_true - last_true).max(0.0);
        last_true = now_true;
        // Motion since the last tick, under the lease that was in force: only up to its expiry.
        let dt = now - last;
        // Work advances in true time (a skewed or jumped clock changes timestamps and lease
        // counting, not physics).
        let moved_dt = if args.fault == Some(Fault::IgnoreLeases) && gate.last_seq() > 0 {
            true_dt
        } else {
            let b = last + (now.min(go_until) - last).clamp(0.0, dt.max(0.0));
            let go = go_speed * rise.map_or(b - last, |tr| rising(tr, rise_time, last, b));
            // Decelerating on a Hold: the speed fraction falls linearly from f0 to 0 over
            // HOLD_STOP_TIME; the work done in [last, now] is the integral of that ramp.
            let ramp = ramp.map_or(0.0, |(t0, f0)| {
                let (a, b) =
                    ((last - t0).clamp(0.0, HOLD_STOP_TIME), (now - t0).clamp(0.0, HOLD_STOP_TIME));
                f0 * ((b - a) - (b * b - a * a) / (2.0 * HOLD_STOP_TIME))
            });
            // At most the true time elapsed (a clock that jumped ahead would otherwise spend
            // the rest of its lease in one tick).
            ((go + ramp) / skew).min(true_dt)
        };
        last = now;
        // Leases: strict, in sequence, one coordinator session, addressed to this agent.
        let mut got = std::mem::take(&mut pending);
        got.extend(link.receive()?);
        for l in got {
            let Ok(l) = l else {
                gate.malformed();
                continue;
            };
            if gate.admit(&l, now).is_err() {
                continue;
            }
            // The speed fraction the robot has as this command comes: braking on a Hold,
            // rising after a stand, or the Go's speed.
            let speed_now = match ramp {
                Some((t0, f0)) => f0 * (1.0 - (now - t0) / HOLD_STOP_TIME).clamp(0.0, 1.0),
                None if now < go_until => {
                    go_speed * rise.map_or(1.0, |tr| ((now - tr) / rise_time).min(1.0))
                }
                None => 0.0,
            };
            // A Hold that finds the robot moving starts its deceleration ramp from that speed
            // (one in progress goes on); any other command ends a ramp (Go: the lease governs
            // again; Stop and End: stop at once).
            ramp = match (l.command, ramp) {
                (1, Some(r)) => Some(r),
                (1, None) if speed_now > 0.0 => Some((now, speed_now)),
                _ => None,
            };
            // A Go faster than the robot is going accelerates it from the speed it has,
            // continuously (a Go renewing a rising Go gives the same rise); other commands, and
            // a Go that slows the robot down, end a rise.
            rise = match l.command {
                0 if speed_now < l.speed && rise_time > 0.0 => {
                    Some(now - speed_now / l.speed * rise_time)
                }
                _ => None,
            };
            go_until = match l.command {
                0 => {
                    let d = l.duration_ns as f64 * 1e-9;
                    let basis = if l.basis_t_ns > 0 { l.basis_t_ns as f64 * 1e-9 } else { now };
                    (now + d).min(basis + d)
                }
                _ => f64::NEG_INFINITY,
            };
            go_speed = if l.command == 0 { l.speed } else { 0.0 };
            // Stop: stand (lost, deadlocked); End: the cell is over.
            end_seen |= l.command == 3;
        }
        if ramp.is_some_and(|(t0, _)| now - t0 >= HOLD_STOP_TIME) {
            ramp = None;
        }
        if rise.is_some_and(|tr| now - tr >= rise_time) {
            rise = None;
        }
        let moving = now < go_until
            || ramp.is_some()
            || (args.fault == Some(Fault::IgnoreLeases) && gate.last_seq() > 0);
        // A weld once started burns to its end in place: the gun stands still while it welds,
        // so a Hold, a Stop or an expired lease (commands about motion) do not cut it; the arm
        // then waits at the joint for its next Go. Only the end of the cell cuts a weld
        // short: interrupted — reported, not counted, not redone.
        let mut burn = 0.0;
        if let Some(Piece::Dwell { weld: true, secs, .. }) = line.get(piece)
            && in_piece > 0.0
        {
            if end_seen {
                cut_weld(
                    &args.robot,
                    "the end of the cell",
                    welds,
                    *secs,
                    (&mut piece, &mut in_piece, &mut done),
                );
                interrupted += 1;
            } else {
                burn = true_dt.min(secs - in_piece);
            }
        }
        let moved_dt = moved_dt.max(burn);
        if piece < line.len() {
            if moved_dt <= 0.0 {
                stopped_time += dt;
            }
            if moved_dt > 0.0 {
                let mut left_dt = moved_dt;
                while left_dt > 0.0 && piece < line.len() {
                    let d = line[piece].duration() - in_piece;
                    if d <= left_dt {
                        left_dt -= d;
                        done += d;
                        if let Piece::Dwell { weld: true, .. } = line[piece] {
                            welds += 1;
                        }
                        piece += 1;
                        in_piece = 0.0;
                    } else {
                        in_piece += left_dt;
                        done += left_dt;
                        left_dt = 0.0;
                    }
                }
            }
        }
        let (q, state) = if piece < line.len() {
            let p = &line[piece];
            (
                p.at(in_piece),
                if moving {
                    p.state()
                } else if go_until == f64::NEG_INFINITY && seq > 0 {
                    MotionState::Held
                } else {
                    MotionState::Stopped
                },
            )
        } else {
            (line.last().map_or(rp.start, |p| p.at(p.duration())), MotionState::Done)
        };
        if let Some(tr) = trace.as_mut() {
            tr.write(true_clock(), &q, state, welds)?;
        }
        if let Some(f) = &state_file {
            f.write(&ArmState { piece, in_piece, done, welds, q })?;
        }
        let tcp = cell.robots[r].tcp(&q).translation.vector;
        let faulty = welds >= 3 && fault_ticks < FAULT_TICKS;
        let mut reported = q;
        if faulty && args.fault == Some(Fault::ReportJump) {
            reported[0] += 1.0;
            fault_ticks += 1;
        }
        if let Some(Fault::ClockJump(k)) = args.fault
            && welds >= 3
            && jump.get() == 0.0
            && in_piece > 0.0
            && matches!(line.get(piece), Some(Piece::Dwell { weld: true, .. }))
        {
            eprintln!("[agent {}] fault injected: the clock jumps {k:+} s", args.robot);
            jump.set(k);
        }
        if welds >= 3 && args.fault == Some(Fault::Crash) && state == MotionState::Moving {
            eprintln!("[agent {}] fault injected: crashing mid-move", args.robot);
            std::process::abort();
        }
        if faulty && args.fault == Some(Fault::ClaimOtherId) {
            fault_ticks += 1;
            let other = if r == 0 { 1 } else { 0 };
            seq += 1;
            let claim = PoseSample {
                robot: other,
                session: args.session,
                seq,
                t_ns: (now * 1e9) as u64,
                q,
                state: MotionState::Idle as u8,
                ..Default::default()
            }
            .sealed();
            link.send(&claim)?;
        }
        seq += 1;
        let sample = PoseSample {
            robot: r as u32,
            session: args.session,
            seq,
            t_ns: (now * 1e9) as u64,
            lease_seq: gate.last_seq(),
            q: reported,
            tcp: [tcp.x, tcp.y, tcp.z],
            progress: done,
            remaining: (total - done).max(0.0),
            task: rp.tasks.len().min(welds as usize) as u32,
            welds_done: welds,
            state: state as u8,
            ..Default::default()
        }
        .sealed();
        // Taken before the send, as the floor's ping does.
        let sent = Instant::now();
        link.send(&sample)?;
        if args.latency.is_some() && !end_seen {
            // The round trip of this pose: until its lease (the one decided on it, Go or
            // Hold: both carry the pose's time) is back, or the next tick. What arrives is
            // handled at the next tick, like any lease. A lease not back by then is late: kept
            // at the time waited (a lower bound), so the slow tail is not dropped — once a
            // later pose is answered, which shows the coordinator was deciding; late ones
            // still open when the cell ends (or before the first answer) were never decided.
            let until = next + period;
            let mut found = false;
            while !found {
                let left = until.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    late.push((Instant::now() - sent).as_nanos() as u64);
                    break;
                }
                let got = link.wait_lease(left)?;
                let at = Instant::now();
                for l in got {
                    if l.as_ref().is_ok_and(|x| x.basis_t_ns == sample.t_ns) {
                        found = true;
                        if answered {
                            late_kept.append(&mut late);
                        }
                        late.clear();
                        answered = true;
                        latencies.push((at - sent).as_nanos() as u64);
                    }
                    pending.push(l);
                }
            }
        }
        // Keep reporting (Done included: the other robot's safety depends on knowing where this
        // one is) until the coordinator ends the cell with End — a Stop only makes the robot
        // stand (it is sent to a robot judged lost, which must come back) — or, once done, for
        // at most 60 s of wall time without a coordinator saying so.
        if state == MotionState::Done {
            done_since.get_or_insert(now);
        }
        if end_seen || done_since.is_some_and(|since| now - since > 60.0 * args.time_scale) {
            if let Some(p) = &args.latency {
                // One round trip (ns) per line; a late one (not back within the pose period,
                // at the time waited) as `late NS`.
                let text: String = latencies
                    .iter()
                    .map(|x| format!("{x}\n"))
                    .chain(late_kept.iter().map(|x| format!("late {x}\n")))
                    .collect();
                std::fs::write(p, text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            }
            return Ok(AgentReport {
                welds,
                poses: seq,
                rejected: gate.refused,
                cell_time: now,
                stopped_time,
                interrupted,
            });
        }
        next += period;
        let now_i = Instant::now();
        if next + period <= now_i {
            // A tick or more behind: tick at once, and from there on the grid again.
            next = last_grid_tick(period, slot, now_i);
        }
        let wait = next.saturating_duration_since(now_i);
        link.wait(wait).map_err(|e| {
            anyhow::anyhow!(
                "{e} at {:.2} s of cell time, {welds} welds done: the robot stands",
                clock()
            )
        })?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_of_one_host_tick_half_a_period_apart() {
        let p = 2_000_000u64;
        // On the grid of slot 0 (multiples of p), slot 0 is at its tick and slot 1 half a
        // period past its own.
        assert_eq!(since_grid_tick(10 * p, p, (0, 2)), 0);
        assert_eq!(since_grid_tick(10 * p, p, (1, 2)), p / 2);
        // Half a period later it is the other way round.
        assert_eq!(since_grid_tick(10 * p + p / 2, p, (0, 2)), p / 2);
        assert_eq!(since_grid_tick(10 * p + p / 2, p, (1, 2)), 0);
        // Always within one period back; a robot alone has no offset.
        for t in [0, 1, p - 1, p, 123_456_789_012] {
            for slot in [(0, 1), (0, 2), (1, 2), (2, 3)] {
                assert!(since_grid_tick(t, p, slot) < p);
            }
            assert_eq!(since_grid_tick(t, p, (0, 1)), t % p);
        }
        // Three robots, a third of a period apart.
        assert_eq!(since_grid_tick(0, 3_000, (1, 3)), 2_000);
        assert_eq!(since_grid_tick(0, 3_000, (2, 3)), 1_000);
        // The instant form: at or before now, by less than a period.
        let now = Instant::now();
        let t = last_grid_tick(Duration::from_nanos(p), (1, 2), now);
        assert!(t <= now && now - t < Duration::from_nanos(p));
    }

    #[test]
    fn the_paper_times_a_step_by_tcp_distance_alone_and_the_limits_never_faster() {
        let cell = Cell::load_default().expect("default cell");
        let robot = &cell.robots[0];
        let v = cell.process.travel_speed;
        let a = robot.home;
        // A base turn: the TCP moves ~1 m per rad, the first axis is limited to 150 °/s.
        let mut b = a;
        b[0] += 1.0;
        let d = (robot.tcp(&b).translation.vector - robot.tcp(&a).translation.vector).norm();
        let paper = step_time(&cell, 0, &a, &b, TimeModel::Paper);
        let limits = step_time(&cell, 0, &a, &b, TimeModel::Limits);
        assert!((paper - d / v).abs() < 1e-12, "{paper} vs {}", d / v);
        let joint = 1.0 / robot.chain.limits[0].velocity;
        assert!((limits - (d / v).max(joint)).abs() < 1e-12);
        assert!(limits > paper, "axis 1 at 150 °/s is slower than 2 m/s at the TCP here");
        assert_eq!(planned_ramp(&cell, TimeModel::Paper), 0.0);
        assert_eq!(planned_ramp(&cell, TimeModel::Limits), cell.process.ramp_time());
    }

    #[test]
    fn a_path_piece_starts_and_ends_at_rest() {
        let (a, b) = ([0.0; 6], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let piece = Piece::Path {
            q: vec![a, b],
            s: vec![0.0, 1.0],
            ramp: 0.05,
            state: MotionState::Moving,
        };
        assert!((piece.duration() - 1.05).abs() < 1e-12);
        let speed = |t: f64| (piece.at(t + 1e-4)[0] - piece.at(t)[0]) / 1e-4;
        assert!(speed(0.0) < 0.01, "starts at rest: {}", speed(0.0));
        assert!((speed(0.5) - 1.0).abs() < 1e-6, "full speed mid-move");
        assert!(speed(1.05 - 1e-4) < 0.01, "ends at rest");
        assert_eq!(piece.at(piece.duration()), b);
    }

    #[test]
    fn a_resumed_go_rises_linearly_to_full_speed() {
        // From 0 at t = 1 to full speed at 1.05: half the ramp's time is lost, then no more.
        assert_eq!(rising(1.0, 0.05, 0.9, 1.0), 0.0);
        assert!((rising(1.0, 0.05, 1.0, 1.05) - 0.025).abs() < 1e-12);
        assert!((rising(1.0, 0.05, 1.05, 2.0) - 0.95).abs() < 1e-12);
        assert!((rising(1.0, 0.05, 1.0, 1.025) - 0.025 * 0.025 / 0.1).abs() < 1e-12);
    }
}
