//! The plan of a remote agent, fetched from its coordinator over Zenoh.

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;
use weldcell_transport::{ZenohResult, zen};

use crate::AgentError;

/// Gets the plan from the coordinator over Zenoh (its queryable at
/// [`zen::plan_key`]), retrying until `timeout` (s) so that an agent may start before its
/// coordinator; the plan must be made for `cell` (its hash), as a plan file must.
pub fn fetch_plan(
    cell: &Cell,
    robot: &str,
    connect: &[String],
    tls: Option<&std::path::Path>,
    timeout: f64,
) -> Result<Plan, AgentError> {
    use zenoh::Wait;
    let cfg = match tls {
        None => zen::config(&[], connect),
        Some(dir) => zen::Tls::new(dir, &zen::agent_role(robot))
            .and_then(|t| zen::secure_config(&[], connect, Some(&t), None)),
    }
    .map_err(AgentError::Config)?;
    let session = zenoh::open(cfg).wait().zenoh("zenoh session")?;
    let deadline = Instant::now() + Duration::from_secs_f64(timeout);
    let key = zen::plan_key(&cell.name);
    loop {
        let replies = session
            .get(&key)
            .timeout(Duration::from_secs(1))
            .wait()
            .zenoh(&format!("zenoh get {key}"))?;
        if let Ok(reply) = replies.recv() {
            match reply.result() {
                Ok(sample) => {
                    return Plan::decode(&sample.payload().to_bytes(), &cell.hash).map_err(
                        |error| AgentError::FetchedPlan { from: connect.join(","), error },
                    );
                }
                Err(e) => {
                    return Err(AgentError::PlanRefused { key, detail: format!("{e:?}") });
                }
            }
        }
        // No coordinator (yet): ask again shortly.
        std::thread::sleep(Duration::from_millis(100));
        if Instant::now() >= deadline {
            return Err(AgentError::NoPlan {
                cell: cell.name.clone(),
                at: connect.join(","),
                seconds: timeout,
            });
        }
    }
}
