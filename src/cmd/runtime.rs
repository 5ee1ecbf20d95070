//! `weldcell run` and the roles it starts (`coordinator`, `agent`), the operator's `pause`,
//! `resume` and `stop`, and `certs`.

use std::process::ExitCode;

use weldcell_proto::wire::OperatorCommand;
use weldcell_robot_agents::Fault;

use super::{load, load_with_plan, read_plan, refuse_fault, session_id, set_realtime, stderr_line};
use crate::cli::{AgentArgs, CertsArgs, CoordinatorArgs, OperatorTarget, RetireArgs, RunArgs};
use crate::exit::{Outcome, bad};

/// `weldcell run`: the whole cell as separate processes.
pub fn run(a: RunArgs) -> Outcome {
    let RunArgs {
        cell,
        plan,
        seed,
        cache,
        time_scale,
        dir,
        prefix,
        remote,
        listen,
        record,
        foxglove,
        inject,
        latency_dir,
        realtime,
        busy_poll,
        tls,
        allow_unauthenticated_control,
        on_loss,
    } = a;
    let c = load(cell.clone())?;
    let tls = tls.or_else(|| c.zenoh_tls.clone());
    // Refused before anything starts, as the coordinator would refuse it.
    let listening: Vec<String> = listen.iter().cloned().collect();
    if let Some(why) = weldcell_coordinator::run::refuse_listen(
        &listening,
        tls.is_some(),
        allow_unauthenticated_control,
    ) {
        return Err(bad(why));
    }
    if let Some(p) = &plan {
        // Refused before anything starts, as the coordinator and the agents would refuse it.
        read_plan(&c, p, true)?;
    }
    if !(time_scale.is_finite() && time_scale > 0.0) {
        return Err(bad(format!("--time-scale must be a positive number, got {time_scale}")));
    }
    if let Some(r) = remote.iter().find(|r| !c.robots.iter().any(|x| &x.id == *r)) {
        return Err(bad(format!("--remote {r}: no such robot in cell '{}'", c.name)));
    }
    if !inject.is_empty() {
        refuse_fault("--inject")?;
    }
    let mut faults = Vec::new();
    for i in &inject {
        match i.split_once('=') {
            Some((r, f)) if r == "planner" || c.robots.iter().any(|x| x.id == r) => {
                faults.push((r.to_string(), f.to_string()))
            }
            _ => {
                return Err(bad(format!(
                    "--inject {i}: expected ROBOT=FAULT with a robot of cell '{}'",
                    c.name
                )));
            }
        }
    }
    let robots = c.robots.iter().map(|r| r.id.clone()).collect();
    Ok(crate::launch::run(&crate::launch::LaunchArgs {
        cell,
        plan,
        seed,
        cache,
        cell_name: c.name.clone(),
        dir,
        time_scale,
        prefix,
        robots,
        remote,
        listen,
        record,
        foxglove,
        faults,
        tls,
        latency_dir,
        realtime,
        busy_poll,
        allow_unauthenticated_control,
        replan: on_loss == crate::cli::OnLoss::Replan,
    })?)
}

/// `weldcell pause | resume | stop`.
pub fn operator(t: OperatorTarget, command: OperatorCommand) -> Outcome {
    let c = load(t.cell.clone())?;
    send_operator(c, t, command, command.name())
}

/// `weldcell retire ROBOT`: the robot must be one of the cell's.
pub fn retire(a: RetireArgs) -> Outcome {
    let c = load(a.target.cell.clone())?;
    let Some(r) = c.robots.iter().position(|x| x.id == a.robot) else {
        let ids: Vec<&str> = c.robots.iter().map(|x| x.id.as_str()).collect();
        return Err(bad(format!(
            "no robot '{}' in cell '{}' (its robots: {})",
            a.robot,
            c.name,
            ids.join(", ")
        )));
    };
    if r >= weldcell_proto::status::MAX_ROBOTS {
        return Err(bad(format!(
            "robot '{}' of cell '{}': only the first {} robots of a cell can be retired",
            a.robot,
            c.name,
            weldcell_proto::status::MAX_ROBOTS
        )));
    }
    let what = format!("retire {}", a.robot);
    send_operator(c, a.target, OperatorCommand::Retire(r), &what)
}

/// Sends `command` to the running cell `c` and waits until the coordinator applied it.
fn send_operator(
    c: weldcell_model::Cell,
    t: OperatorTarget,
    command: OperatorCommand,
    what: &str,
) -> Outcome {
    let args = weldcell_coordinator::operator::OperatorArgs {
        prefix: t.prefix.unwrap_or_else(|| weldcell_transport::ice::default_prefix(&c.name)),
        cell: c.name,
        connect: t.connect,
        tls: t.tls.or_else(|| c.zenoh_tls.clone()),
        timeout: t.timeout,
    };
    let at = weldcell_coordinator::operator::send(&args, command)?;
    println!("{what}: applied by the coordinator at {at:.3} s of cell time");
    Ok(ExitCode::SUCCESS)
}

/// `weldcell certs`.
pub fn certs(a: CertsArgs) -> Outcome {
    let c = load(a.cell)?;
    let robots: Vec<String> = c.robots.iter().map(|r| r.id.clone()).collect();
    let files = crate::certs::make(&a.dir, &robots, &a.hosts).map_err(|e| bad(format!("{e:#}")))?;
    for f in files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `weldcell coordinator`, the role `run` starts.
pub fn coordinator(a: CoordinatorArgs) -> Outcome {
    if a.realtime {
        set_realtime("coordinator", weldcell_transport::ice::PRIORITY_COORDINATOR);
    }
    let (c, p) = load_with_plan(a.cell.clone(), &a.plan, true)?;
    let replan = match a.on_loss {
        crate::cli::OnLoss::Hold => None,
        crate::cli::OnLoss::Replan => Some(weldcell_coordinator::replan::ReplanSetup {
            program: std::env::current_exe()?,
            cell: a.cell.clone(),
            plan: a.plan.clone(),
            dir: a
                .log
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or_else(|| ".".into(), |p| p.to_path_buf()),
            cache: a.cache.clone(),
            seed: a.seed,
        }),
    };
    let args = weldcell_coordinator::run::CoordArgs {
        prefix: a.prefix,
        time_scale: a.time_scale,
        log: a.log,
        stall_timeout: 30.0,
        session: session_id(),
        listen: a.listen,
        tls: a.tls.or_else(|| c.zenoh_tls.clone()),
        busy_poll: a.busy_poll,
        allow_unauthenticated_control: a.allow_unauthenticated_control,
        replan,
    };
    let s = weldcell_coordinator::run::run(&c, &p, &args)?;
    let code = if s.interrupted { ExitCode::from(130) } else { ExitCode::SUCCESS };
    let json = s.to_json(p.predicted_cell_time);
    if let Some(f) = a.summary {
        std::fs::write(f, &json)?;
    } else {
        println!("{json}");
    }
    Ok(code)
}

/// The agent's `--fault` value.
fn parse_fault(f: &str) -> Option<Fault> {
    let positive = |k: &str| k.parse::<f64>().ok().filter(|k| *k > 0.0);
    let nonzero = |k: &str| k.parse::<f64>().ok().filter(|k| k.is_finite() && *k != 0.0);
    match (f, f.split_once('=')) {
        ("ignore-leases", _) => Some(Fault::IgnoreLeases),
        ("report-jump", _) => Some(Fault::ReportJump),
        ("claim-other-id", _) => Some(Fault::ClaimOtherId),
        ("crash", _) => Some(Fault::Crash),
        (_, Some(("crash-at", k))) => {
            k.parse::<f64>().ok().filter(|k| (0.0..1.0).contains(k)).map(Fault::CrashAt)
        }
        (_, Some(("clock-skew", k))) => positive(k).map(Fault::ClockSkew),
        (_, Some(("clock-jump", k))) => nonzero(k).map(Fault::ClockJump),
        _ => None,
    }
}

/// `weldcell agent`, the role `run` starts once per robot.
pub fn agent(a: AgentArgs) -> Outcome {
    let AgentArgs {
        cell,
        robot,
        plan,
        prefix,
        time_scale,
        rate,
        connect,
        fault,
        trace,
        tls,
        state,
        latency,
        realtime,
    } = a;
    if realtime {
        set_realtime(&format!("agent {robot}"), weldcell_transport::ice::PRIORITY_AGENT);
    }
    if fault.is_some() {
        refuse_fault("--fault")?;
    }
    let fault = match fault.as_deref() {
        None => None,
        Some(f) => Some(parse_fault(f).ok_or_else(|| {
            bad(format!(
                "--fault {f}: expected ignore-leases, report-jump, claim-other-id, crash, clock-skew=K (K > 0) or clock-jump=S (S ≠ 0 s)"
            ))
        })?),
    };
    let (c, p) = match &plan {
        Some(plan) => load_with_plan(cell, plan, true)?,
        None if !connect.is_empty() => {
            let c = load(cell)?;
            let tls = tls.clone().or_else(|| c.zenoh_tls.clone());
            let p = weldcell_robot_agents::fetch_plan(&c, &robot, &connect, tls.as_deref(), 30.0)
                .map_err(|e| bad(format!("{e:#}")))?;
            (c, p)
        }
        None => {
            return Err(bad(
                "--plan FILE is needed (or --connect, to get the plan from the coordinator)",
            ));
        }
    };
    let args = weldcell_robot_agents::AgentArgs {
        robot,
        prefix,
        time_scale,
        rate_hz: rate,
        session: session_id(),
        connect,
        tls: tls.or_else(|| c.zenoh_tls.clone()),
        fault,
        trace,
        state,
        latency,
    };
    let rep = weldcell_robot_agents::run(&c, &p, &args)?;
    stderr_line(format_args!(
        "[agent {}] {} welds, {} poses, {} leases rejected (malformed {}, addressee {}, session {}, order {}), stopped {:.2} s of cell time",
        args.robot,
        rep.welds,
        rep.poses,
        rep.rejected.total(),
        rep.rejected.malformed,
        rep.rejected.addressee,
        rep.rejected.session,
        rep.rejected.order,
        rep.stopped_time
    ));
    if rep.interrupted > 0 {
        stderr_line(format_args!(
            "[agent {}] {} weld(s) interrupted mid-dwell: not counted, not redone",
            args.robot, rep.interrupted
        ));
    }
    if rep.plans_taken + rep.plans_refused as u32 > 0 || rep.stale_leases > 0 {
        stderr_line(format_args!(
            "[agent {}] ended on plan version {}: {} plan(s) taken over, {} refused, {} lease(s) for an older plan refused",
            args.robot, rep.plan_version, rep.plans_taken, rep.plans_refused, rep.stale_leases
        ));
    }
    Ok(ExitCode::SUCCESS)
}
