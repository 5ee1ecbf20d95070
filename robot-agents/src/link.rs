//! The agent's transport to its coordinator, and its place on the host's tick grid.

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_proto::wire::{LeaseSample, PoseSample, WireError};
use weldcell_transport::{IceResult, ZenohResult, ice, zen};

use crate::{AgentArgs, AgentError};

/// A received lease: decoded and verified, or why it was rejected.
pub(crate) type Received = Result<LeaseSample, WireError>;

/// Ctrl-C or SIGTERM arrived while the agent waited for its next tick.
#[derive(Debug)]
pub(crate) struct Interrupted;

/// The agent's transport: iceoryx2 on the same host, Zenoh to a remote coordinator.
#[allow(clippy::large_enum_variant)] // one per process
pub(crate) enum Link {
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
        /// The plan in force after a replan ([`ice::plan_service`]).
        plans: iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, [u8], ()>,
    },
    Zen {
        session: zenoh::Session,
        publisher: zenoh::pubsub::Publisher<'static>,
        commands:
            zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
        _token: zenoh::liveliness::LivelinessToken,
    },
}

impl Link {
    pub(crate) fn open(cell: &Cell, r: usize, args: &AgentArgs) -> Result<Link, AgentError> {
        use zenoh::Wait;
        if args.connect.is_empty() {
            let node = ice::node(&format!("agent_{}", args.robot), &args.prefix)?;
            let publisher = ice::pose_publisher(&node, &cell.name, r)?;
            let commands = ice::command_subscriber(&node, &cell.name, r)?;
            let wake = ice::wake_service(&node, &cell.name)?;
            let notifier = wake.notifier_builder().create().ice("wake notifier")?;
            let leased = match &args.latency {
                Some(_) => Some(
                    ice::lease_event_service(&node, &cell.name, r)?
                        .listener_builder()
                        .create()
                        .ice("lease listener")?,
                ),
                None => None,
            };
            let plans = ice::plan_service(&node, &cell.name)?
                .subscriber_builder()
                .create()
                .ice("plan subscriber")?;
            Ok(Link::Ice { node, publisher, commands, notifier, leased, plans })
        } else {
            let cfg = match &args.tls {
                None => zen::config(&[], &args.connect),
                Some(dir) => zen::Tls::new(dir, &zen::agent_role(&args.robot))
                    .and_then(|t| zen::secure_config(&[], &args.connect, Some(&t), None)),
            }
            .map_err(AgentError::Config)?;
            let session = zenoh::open(cfg).wait().zenoh("zenoh session")?;
            let publisher = session
                .declare_publisher(zen::pose_key(&cell.name, r))
                .wait()
                .zenoh("zenoh publisher")?;
            let commands = session
                .declare_subscriber(zen::command_key(&cell.name, r))
                .wait()
                .zenoh("zenoh subscriber")?;
            let token = session
                .liveliness()
                .declare_token(zen::alive_key(&cell.name, "agent", &args.robot))
                .wait()
                .zenoh("zenoh liveliness")?;
            Ok(Link::Zen { session, publisher, commands, _token: token })
        }
    }

    /// Whether plans arrive by themselves (iceoryx2's plan service), rather than on asking.
    pub(crate) fn pushes_plans(&self) -> bool {
        matches!(self, Link::Ice { .. })
    }

    /// The latest plan the coordinator offers (its JSON bytes), if any: iceoryx2's plan
    /// service, or the coordinator's Zenoh plan queryable (asked with a short timeout).
    pub(crate) fn fetch_plan(&self, cell: &Cell) -> Result<Option<Vec<u8>>, AgentError> {
        use zenoh::Wait;
        match self {
            Link::Ice { plans, .. } => {
                let mut latest = None;
                while let Some(s) = plans.receive().ice("plan receive")? {
                    latest = Some(s.payload().to_vec());
                }
                Ok(latest)
            }
            Link::Zen { session, .. } => {
                let key = zen::plan_key(&cell.name);
                let replies = session
                    .get(&key)
                    .timeout(Duration::from_millis(200))
                    .wait()
                    .zenoh(&format!("zenoh get {key}"))?;
                Ok(replies
                    .recv()
                    .ok()
                    .and_then(|r| r.result().ok().map(|s| s.payload().to_bytes().to_vec())))
            }
        }
    }

    /// Received leases: `Ok` decoded and verified, `Err` rejected (and why).
    pub(crate) fn receive(&self) -> Result<Vec<Received>, AgentError> {
        let mut out = Vec::new();
        match self {
            Link::Ice { commands, .. } => {
                while let Some(s) = commands.receive().ice("command receive")? {
                    let l: LeaseSample = *s;
                    out.push(l.verify().map(|_| l));
                }
            }
            Link::Zen { commands, .. } => {
                while let Ok(Some(s)) = commands.try_recv() {
                    out.push(LeaseSample::decode(&s.payload().to_bytes()));
                }
            }
        }
        Ok(out)
    }

    pub(crate) fn send(&self, p: &PoseSample) -> Result<(), AgentError> {
        use zenoh::Wait;
        match self {
            Link::Ice { publisher, notifier, .. } => {
                publisher
                    .loan_uninit()
                    .ice("pose loan")?
                    .write_payload(*p)
                    .send()
                    .ice("pose send")?;
                let _ = notifier.notify_with_custom_event_id(ice::POSE_PUBLISHED);
            }
            Link::Zen { publisher, .. } => publisher.put(p.encode()).wait().zenoh("zenoh put")?,
        }
        Ok(())
    }

    /// Waits up to `d` for leases, woken by their arrival (iceoryx2: the coordinator's lease
    /// event; Zenoh: the subscriber's channel), and returns what came.
    pub(crate) fn wait_lease(&self, d: Duration) -> Result<Vec<Received>, AgentError> {
        match self {
            Link::Ice { leased: Some(l), .. } => {
                l.timed_wait(|_| {}, d).ice("lease wait")?;
            }
            Link::Ice { node, .. } => {
                let _ = node.wait(d);
            }
            Link::Zen { commands, .. } => {
                if let Ok(Some(s)) = commands.recv_timeout(d) {
                    let mut out = vec![LeaseSample::decode(&s.payload().to_bytes())];
                    out.extend(self.receive()?);
                    return Ok(out);
                }
            }
        }
        self.receive()
    }

    /// Waits `d` (iceoryx2: in the node, which sees Ctrl-C and SIGTERM).
    pub(crate) fn wait(&self, d: Duration) -> Result<(), Interrupted> {
        match self {
            // A stop/continue (SIGSTOP, SIGCONT) interrupts the wait too: only Ctrl-C or
            // SIGTERM end the agent.
            // (`termination_requested` consumes the signal: a `TerminationRequest` has seen it.)
            Link::Ice { node, .. } => match node.wait(d) {
                Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) => Err(Interrupted),
                Err(_) if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() => {
                    Err(Interrupted)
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
pub(crate) fn since_grid_tick(mono_ns: u64, p_ns: u64, slot: (usize, usize)) -> u64 {
    let p = p_ns.max(1);
    let offset = p * slot.0 as u64 / slot.1.max(1) as u64;
    (mono_ns % p + p - offset % p) % p
}

/// The last tick at or before `now` of robot `slot.0` of `slot.1` on this host's tick grid
/// ([`since_grid_tick`]), so that the two agents' poses do not reach the coordinator at the
/// same moment and neither decision waits for the other's (an agent on another host has its
/// own clock, hence its own phase; nothing depends on it but latency). `now` itself when the
/// clock cannot be read.
pub(crate) fn last_grid_tick(period: Duration, slot: (usize, usize), now: Instant) -> Instant {
    use iceoryx2_bb_posix::clock::{ClockType, Time};
    let Ok(t) = Time::now_with_clock(ClockType::Monotonic) else { return now };
    let back = since_grid_tick(t.as_duration().as_nanos() as u64, period.as_nanos() as u64, slot);
    now.checked_sub(Duration::from_nanos(back)).unwrap_or(now)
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
}
