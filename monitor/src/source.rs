//! Attaching to a running cell: iceoryx2 on the same host, or Zenoh with `--connect`. Read only:
//! the monitor subscribes and never publishes, so it cannot slow or steer the cell.

use weldcell_proto::status::{EventSample, StatusSample, wall_ns};
use weldcell_proto::wire::PoseSample;
use weldcell_transport::{IceResult, ZenohResult, ice, zen};

use crate::MonitorError;

/// One received sample, with the monitor's receipt time (Unix ns).
// A status is 536 bytes, a pose 152: kept inline (a batch is one Vec), not boxed per sample.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
pub enum Msg {
    /// The coordinator's status.
    Status(StatusSample),
    /// A cell event.
    Event(EventSample),
    /// A robot's pose.
    Pose(PoseSample),
}

type Sub<T> = iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, T, ()>;
type ZSub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// A read-only attachment to a cell.
#[allow(clippy::large_enum_variant)] // one per process
pub enum Source {
    /// Over iceoryx2.
    Ice {
        /// The node (kept alive; also the Ctrl-C check).
        node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
        /// Status.
        status: Sub<StatusSample>,
        /// Events.
        events: Sub<EventSample>,
        /// Poses, per robot (empty unless asked for).
        poses: Vec<Sub<PoseSample>>,
    },
    /// Over Zenoh.
    Zen {
        /// The session.
        _session: zenoh::Session,
        /// Status.
        status: ZSub,
        /// Events.
        events: ZSub,
        /// Poses of every robot (unless not asked for).
        poses: Option<ZSub>,
    },
}

impl Source {
    /// Attaches to cell `cell` (its name) with `n` robots: over Zenoh when `connect` is not
    /// empty, else over iceoryx2 under `prefix`. `poses`: also subscribe to the robots' poses.
    pub fn attach(
        cell: &str,
        n: usize,
        prefix: &str,
        connect: &[String],
        tls: Option<&std::path::Path>,
        poses: bool,
    ) -> Result<Source, MonitorError> {
        use zenoh::Wait;
        if connect.is_empty() {
            let node = ice::node("monitor", prefix)?;
            let status = ice::status_service(&node, cell)?
                .subscriber_builder()
                .create()
                .ice("status subscriber")?;
            let events = ice::event_service(&node, cell)?
                .subscriber_builder()
                .create()
                .ice("event subscriber")?;
            let mut subs = Vec::new();
            if poses {
                for r in 0..n {
                    subs.push(ice::pose_subscriber(&node, cell, r)?);
                }
            }
            Ok(Source::Ice { node, status, events, poses: subs })
        } else {
            let cfg = match tls {
                None => zen::config(&[], connect),
                Some(dir) => zen::Tls::new(dir, "monitor")
                    .and_then(|t| zen::secure_config(&[], connect, Some(&t), None)),
            }
            .map_err(MonitorError::Config)?;
            let session = zenoh::open(cfg).wait().zenoh("zenoh session")?;
            let sub = |k: String| session.declare_subscriber(k).wait().zenoh("zenoh subscriber");
            let status = sub(zen::status_key(cell))?;
            let events = sub(zen::event_key(cell))?;
            let poses =
                if poses { Some(sub(format!("weldcell/{cell}/robot/*/pose"))?) } else { None };
            Ok(Source::Zen { _session: session, status, events, poses })
        }
    }

    /// Everything received since the last call, each with its receipt time; samples that fail
    /// their checks are counted in `corrupt`, never returned.
    pub fn poll(&self, out: &mut Vec<(u64, Msg)>, corrupt: &mut u64) -> Result<(), MonitorError> {
        match self {
            Source::Ice { status, events, poses, .. } => {
                while let Some(s) = status.receive().ice("status receive")? {
                    let v: StatusSample = *s;
                    match v.verify() {
                        Ok(()) => out.push((wall_ns(), Msg::Status(v))),
                        Err(_) => *corrupt += 1,
                    }
                }
                while let Some(s) = events.receive().ice("event receive")? {
                    let v: EventSample = *s;
                    match v.verify() {
                        Ok(()) => out.push((wall_ns(), Msg::Event(v))),
                        Err(_) => *corrupt += 1,
                    }
                }
                for p in poses {
                    while let Some(s) = p.receive().ice("pose receive")? {
                        let v: PoseSample = *s;
                        match v.verify() {
                            Ok(()) => out.push((wall_ns(), Msg::Pose(v))),
                            Err(_) => *corrupt += 1,
                        }
                    }
                }
            }
            Source::Zen { status, events, poses, .. } => {
                while let Ok(Some(s)) = status.try_recv() {
                    match StatusSample::decode(&s.payload().to_bytes()) {
                        Ok(v) => out.push((wall_ns(), Msg::Status(v))),
                        Err(_) => *corrupt += 1,
                    }
                }
                while let Ok(Some(s)) = events.try_recv() {
                    match EventSample::decode(&s.payload().to_bytes()) {
                        Ok(v) => out.push((wall_ns(), Msg::Event(v))),
                        Err(_) => *corrupt += 1,
                    }
                }
                if let Some(p) = poses {
                    while let Ok(Some(s)) = p.try_recv() {
                        match PoseSample::decode(&s.payload().to_bytes()) {
                            Ok(v) => out.push((wall_ns(), Msg::Pose(v))),
                            Err(_) => *corrupt += 1,
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Waits up to `d` for more samples (iceoryx2: the node's wait, which also sees Ctrl-C);
    /// `false` when interrupted.
    pub fn wait(&self, d: std::time::Duration) -> bool {
        match self {
            // (`termination_requested` consumes the signal: a `TerminationRequest` has seen it.)
            Source::Ice { node, .. } => match node.wait(d) {
                Ok(()) => true,
                Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) => false,
                Err(_) => !iceoryx2_bb_posix::signal::SignalHandler::termination_requested(),
            },
            Source::Zen { .. } => {
                std::thread::sleep(d);
                !iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
            }
        }
    }
}
