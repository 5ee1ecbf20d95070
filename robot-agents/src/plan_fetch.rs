//! The plan of a remote agent, fetched from its coordinator over Zenoh.

use std::time::{Duration, Instant};

use weldcell_model::Cell;
use weldcell_proto::plan::Plan;
use weldcell_transport::zen;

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
