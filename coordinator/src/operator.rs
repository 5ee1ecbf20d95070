//! `weldcell pause | resume | stop | retire`: an operator's command to a running cell. It goes
//! to the coordinator like everything else (iceoryx2 on the cell's host, Zenoh with
//! `--connect`), the coordinator's core applies it (pause: every robot holds; resume; stop:
//! every robot stops and the cell ends; retire: one robot stops where it stands, out of the
//! cell for good, its remaining welds replanned onto the others) and logs an `operator` event,
//! and the command returns once that event has come back — so a zero exit means the cell did
//! it, not that a sample was sent.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use weldcell_proto::status::{EventKind, EventSample};
use weldcell_proto::wire::OperatorSample;
use weldcell_transport::{IceResult, ZenohResult, ice, zen};

use weldcell_safety::OperatorCommand;

use crate::OperatorError;

/// Where the cell is.
#[derive(Clone, Debug)]
pub struct OperatorArgs {
    /// The cell's name.
    pub cell: String,
    /// Its iceoryx2 prefix.
    pub prefix: String,
    /// Zenoh endpoints (empty: iceoryx2).
    pub connect: Vec<String>,
    /// TLS material (`weldcell certs`): present the `operator` identity.
    pub tls: Option<PathBuf>,
    /// Give up after this long without the coordinator's answer (s).
    pub timeout: f64,
}

/// Sends `command` and waits for the coordinator to apply it; returns the cell time (s) at
/// which it did.
pub fn send(args: &OperatorArgs, command: OperatorCommand) -> Result<f64, OperatorError> {
    let seq = weldcell_proto::status::wall_ns();
    let sample = OperatorSample {
        command: command.wire(),
        session: seq ^ (u64::from(std::process::id()) << 32),
        seq,
        ..Default::default()
    }
    .sealed();
    let acked = |e: &EventSample| {
        e.event_kind() == Some(EventKind::Operator)
            && e.count == seq
            && u32::from(e.other) == command.wire()
    };
    let deadline = Instant::now() + Duration::from_secs_f64(args.timeout.max(0.1));
    let none = || OperatorError::NotApplied {
        cell: args.cell.clone(),
        command: command.name(),
        seconds: args.timeout,
        at: if args.connect.is_empty() {
            format!("under iceoryx2 prefix '{}'", args.prefix)
        } else {
            format!("at {}", args.connect.join(","))
        },
    };
    if args.connect.is_empty() {
        let node = ice::node("operator", &args.prefix)?;
        let events = ice::event_service(&node, &args.cell)?
            .subscriber_builder()
            .create()
            .ice("event subscriber")?;
        let publisher = ice::operator_service(&node, &args.cell)?
            .publisher_builder()
            .create()
            .ice("operator publisher")?;
        publisher.send_copy(sample).ice("operator send")?;
        while Instant::now() < deadline {
            while let Some(s) = events.receive().ice("event receive")? {
                let e: EventSample = *s;
                if e.verify().is_ok() && acked(&e) {
                    return Ok(e.t_ns as f64 * 1e-9);
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Err(none())
    } else {
        use zenoh::Wait;
        let cfg = match &args.tls {
            None => zen::config(&[], &args.connect),
            Some(dir) => zen::Tls::new(dir, "operator")
                .and_then(|t| zen::secure_config(&[], &args.connect, Some(&t), None)),
        }
        .map_err(OperatorError::Config)?;
        let session = zenoh::open(cfg).wait().zenoh("zenoh session")?;
        let events = session
            .declare_subscriber(zen::event_key(&args.cell))
            .wait()
            .zenoh("zenoh subscriber")?;
        let publisher = session
            .declare_publisher(zen::operator_key(&args.cell))
            .wait()
            .zenoh("zenoh publisher")?;
        // Put again every 100 ms until applied: a put made before the session knew of the
        // coordinator's subscriber goes nowhere; the coordinator applies each command once.
        let mut next_put = Instant::now();
        while Instant::now() < deadline {
            if Instant::now() >= next_put {
                publisher.put(sample.encode()).wait().zenoh("put")?;
                next_put = Instant::now() + Duration::from_millis(100);
            }
            if let Ok(Some(s)) = events.recv_timeout(Duration::from_millis(5))
                && let Ok(e) = EventSample::decode(&s.payload().to_bytes())
                && acked(&e)
            {
                return Ok(e.t_ns as f64 * 1e-9);
            }
        }
        Err(none())
    }
}
