//! `weldcell monitor` and `report`: watching a running cell, and a finished run's report.

use std::process::ExitCode;

use super::load;
use crate::cli::{MonitorArgs, ReportArgs};
use crate::exit::{BadInput, Outcome, bad};

/// `weldcell monitor`.
pub fn monitor(a: MonitorArgs) -> Outcome {
    let c = load(a.cell)?;
    let plan = match a.plan {
        Some(p) => Some(
            std::fs::read(&p)
                .map_err(|e| e.to_string())
                .and_then(|b| weldcell_proto::Plan::decode(&b, &c.hash).map_err(|e| e.to_string()))
                .bad_input_at(&p)?,
        ),
        None => None,
    };
    let args = weldcell_monitor::MonitorArgs {
        prefix: a.prefix.unwrap_or_else(|| weldcell_transport::ice::default_prefix(&c.name)),
        connect: a.connect,
        once: a.once,
        json: a.json,
        until: a.until,
        record: a.record,
        foxglove: a.foxglove,
        headless: a.headless,
        plan,
        timeout: a.timeout,
        tls: a.tls.or_else(|| c.zenoh_tls.clone()),
    };
    let result = weldcell_monitor::run(&c, &args);
    if args.connect.is_empty() {
        // The monitor's node is gone; where it was the prefix's last (the cell has ended, or
        // never ran), iceoryx2's per-prefix node counter would stay in /dev/shm: removed, as
        // `run` removes it. A live cell's files are never touched.
        let _ = weldcell_transport::ice::cleanup(&args.prefix);
    }
    result?;
    Ok(ExitCode::SUCCESS)
}

/// `weldcell report`.
pub fn report(a: ReportArgs) -> Outcome {
    // Without --cell: the run's own plan (`plan.json` beside the event log or recording,
    // where `weldcell run` puts it) names its cell.
    let c = match a.cell {
        Some(c) => load(Some(c))?,
        None => {
            let plan = a.input.parent().unwrap_or(std::path::Path::new(".")).join("plan.json");
            if let Ok(bytes) = std::fs::read(&plan) {
                super::plan_cell(&plan, &bytes)?
            } else {
                return Err(bad(format!(
                    "{}: no plan.json beside it to name the run's cell (d_safe, weld time): give the cell with --cell",
                    a.input.display()
                )));
            }
        }
    };
    let s = weldcell_monitor::report::report(
        &a.input,
        a.out.as_deref(),
        c.process.d_safe,
        c.process.weld_time,
    )
    .map_err(|e| bad(format!("{e:#}")))?;
    println!("{}", serde_json::to_string_pretty(&s)?);
    Ok(ExitCode::SUCCESS)
}
