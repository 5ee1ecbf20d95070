//! The coordinator's Zenoh side, for remote agents and monitors: the same samples in their
//! documented encoding, the pose waker, liveliness, operator commands and the plan queryable.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use weldcell_model::Cell;
use weldcell_transport::{IceError, IceResult, ZenohResult, ice};

use crate::CoordinatorError;
use crate::outbox::{Waker, ZenOut};
use crate::run::CoordArgs;

/// What the coordinator reads from Zenoh, and what must live as long as it listens.
pub(crate) struct ZenIn {
    _session: zenoh::Session,
    _poses: zenoh::pubsub::Subscriber<()>,
    /// Remote poses, handed over by the subscriber's callback.
    pub(crate) poses_rx: std::sync::mpsc::Receiver<zenoh::sample::Sample>,
    _waker: Waker,
    _token: zenoh::liveliness::LivelinessToken,
    _plan: zenoh::query::Queryable<()>,
    /// Operator commands.
    pub(crate) ops:
        zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

/// Opens the Zenoh session on `args.listen`; the plan queryable answers with `plan`'s bytes
/// as they are when asked (the plan in force: replaced after a replan).
pub(crate) fn open(
    cell: &Cell,
    robots: &[usize],
    args: &CoordArgs,
    plan: Arc<Mutex<Vec<u8>>>,
) -> Result<(ZenIn, ZenOut), CoordinatorError> {
    use zenoh::Wait;
    let cfg = match &args.tls {
        None => weldcell_transport::zen::config(&args.listen, &[]),
        Some(dir) => weldcell_transport::zen::Tls::new(dir, "coordinator").and_then(|t| {
            let ids: Vec<(usize, String)> =
                robots.iter().map(|&r| (r, cell.robots[r].id.clone())).collect();
            let acl = weldcell_transport::zen::access_control(&cell.name, &ids);
            weldcell_transport::zen::secure_config(&args.listen, &[], Some(&t), Some(acl))
        }),
    }
    .map_err(CoordinatorError::Config)?;
    let session = zenoh::open(cfg).wait().zenoh("zenoh session")?;
    // A remote pose wakes the pass as a local one does: the subscriber's callback hands the
    // sample over and pokes the waker, a thread whose own iceoryx2 node notifies the
    // coordinator's wake-up event (iceoryx2 ports stay in the thread that made them), so
    // the pass runs on arrival instead of at the next 1 ms tick.
    // Bounded: a flood of remote samples is dropped here (the robot then goes stale and
    // holds), never an unbounded queue in the coordinator.
    let (pose_tx, pose_rx) = std::sync::mpsc::sync_channel::<zenoh::sample::Sample>(1 << 14);
    let (poke, poked) = std::sync::mpsc::sync_channel::<()>(1);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_w = stop.clone();
    let waker = {
        let (prefix, name) = (args.prefix.clone(), cell.name.clone());
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), IceError>>();
        let spawned = std::thread::Builder::new().name("zenoh-waker".into()).spawn(move || {
            let made = ice::node("coordinator-waker", &prefix).and_then(|n| {
                let f = ice::wake_service(&n, &name)?;
                let notifier = f.notifier_builder().create().ice("waker notifier")?;
                Ok((n, f, notifier))
            });
            let (_node, _factory, notifier) = match made {
                Ok(x) => {
                    let _ = ready_tx.send(Ok(()));
                    x
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            // Ends when told (or when the subscriber's callback is gone).
            while !stop_w.load(std::sync::atomic::Ordering::Relaxed) {
                match poked.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) => {
                        let _ = notifier.notify();
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                }
            }
        });
        let h = spawned.map_err(CoordinatorError::WakerSpawn)?;
        ready_rx
            .recv()
            .map_err(|_| CoordinatorError::WakerEnded)?
            .map_err(CoordinatorError::Waker)?;
        h
    };
    let poses = session
        .declare_subscriber(format!("weldcell/{}/robot/*/pose", cell.name))
        .callback(move |s| {
            if pose_tx.try_send(s).is_ok() {
                let _ = poke.try_send(());
            }
        })
        .wait()
        .zenoh("zenoh subscriber")?;
    let poses = (poses, pose_rx, Waker { stop, thread: Some(waker) });
    let publisher = |key: String| session.declare_publisher(key).wait().zenoh("zenoh publisher");
    let mut leases = Vec::new();
    for &r in robots {
        leases.push(publisher(weldcell_transport::zen::command_key(&cell.name, r))?);
    }
    let out = ZenOut {
        leases,
        events: publisher(weldcell_transport::zen::event_key(&cell.name))?,
        status: publisher(weldcell_transport::zen::status_key(&cell.name))?,
    };
    let token = session
        .liveliness()
        .declare_token(weldcell_transport::zen::alive_key(&cell.name, "coordinator", "0"))
        .wait()
        .zenoh("zenoh liveliness")?;
    let ops = session
        .declare_subscriber(weldcell_transport::zen::operator_key(&cell.name))
        .wait()
        .zenoh("zenoh subscriber")?;
    // The plan in force, for remote agents started without a plan file and after a
    // replan.
    let plan_queryable = session
        .declare_queryable(weldcell_transport::zen::plan_key(&cell.name))
        .callback(move |q| {
            let bytes = plan.lock().map(|b| b.clone()).unwrap_or_default();
            let _ = q.reply(q.key_expr().clone(), bytes).wait();
        })
        .wait()
        .zenoh("zenoh queryable")?;
    Ok((
        ZenIn {
            _session: session,
            _poses: poses.0,
            poses_rx: poses.1,
            _waker: poses.2,
            _token: token,
            _plan: plan_queryable,
            ops,
        },
        out,
    ))
}
