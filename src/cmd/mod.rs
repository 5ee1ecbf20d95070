//! One module per group of subcommands; [`run`] dispatches, the helpers every group shares
//! (loading a cell and a plan, the fault-injection gate) live here.

mod bench;
mod cell;
mod replan;
mod runtime;
mod watch;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::cli::{Cli, Command};
use crate::exit::{BadInput, Failure, Outcome, bad};

/// Runs the command `cli` names.
pub fn run(cli: Cli) -> Outcome {
    match cli.command {
        Command::Check(a) => cell::check(a),
        Command::Plan(a) => cell::plan(a),
        Command::Replan(a) => replan::replan(a),
        Command::Export { what } => cell::export(what),
        Command::Run(a) => runtime::run(a),
        Command::Coordinator(a) => runtime::coordinator(a),
        Command::Agent(a) => runtime::agent(a),
        Command::Pause(t) => runtime::operator(t, weldcell_proto::wire::OperatorCommand::Pause),
        Command::Resume(t) => runtime::operator(t, weldcell_proto::wire::OperatorCommand::Resume),
        Command::Stop(t) => runtime::operator(t, weldcell_proto::wire::OperatorCommand::Stop),
        Command::Retire(a) => runtime::retire(a),
        Command::Certs(a) => runtime::certs(a),
        Command::Monitor(a) => watch::monitor(a),
        Command::Report(a) => watch::report(a),
        Command::Bench { what } => bench::bench(what),
        Command::BenchEcho(a) => {
            crate::bench_runtime::echo(&a.transport, &a.at)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The cell at `cell` (a cell.toml or a directory holding one), or the embedded default cell;
/// a cell that does not load is bad input.
fn load(cell: Option<PathBuf>) -> Result<weldcell_model::Cell, Failure> {
    load_cell(cell).bad_input()
}

/// [`load`]'s cell, or the model's error.
fn load_cell(cell: Option<PathBuf>) -> Result<weldcell_model::Cell, weldcell_model::CellError> {
    match cell {
        Some(p) => weldcell_model::Cell::load(&p),
        None => weldcell_model::Cell::load_default(),
    }
}

/// A session id that differs between process starts.
fn session_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    t ^ (u64::from(std::process::id()) << 32)
}

/// The cell and a plan made for it and checked against it
/// ([`weldcell_safety::check_plan`]); with `execute`, the plan must also be one robots may
/// follow ([`weldcell_proto::Plan::check_executable`]). Anything else is bad input.
fn load_with_plan(
    cell: Option<PathBuf>,
    plan: &Path,
    execute: bool,
) -> Result<(weldcell_model::Cell, weldcell_proto::Plan), Failure> {
    let bytes =
        std::fs::read(plan).map_err(|e| bad(format!("{}: cannot read: {e}", plan.display())))?;
    let c = match cell {
        Some(c) => load(Some(c))?,
        None => plan_cell(plan, &bytes)?,
    };
    let p = decode_plan(&c, plan, &bytes, execute)?;
    Ok((c, p))
}

/// The cell a plan was made for, when no `--cell` is given: the `cell.toml` the plan records
/// (it must still have the plan's hash), else the embedded default cell if the plan is for it;
/// otherwise an error naming the cell the plan needs.
fn plan_cell(plan: &Path, bytes: &[u8]) -> Result<weldcell_model::Cell, Failure> {
    let Some(pc) = weldcell_proto::plan::PlanCell::peek(bytes) else {
        // Unreadable or not a plan: the plan's own reading says why.
        return load(None);
    };
    let short = |h: &str| h.chars().take(12).collect::<String>();
    if let Some(path) = &pc.path {
        let c = weldcell_model::Cell::load(Path::new(path)).map_err(|e| {
            bad(format!(
                "{}: made for cell '{}' at {path}, which does not load ({e}); give the cell with --cell",
                plan.display(),
                pc.name
            ))
        })?;
        if c.hash != pc.hash {
            return Err(bad(format!(
                "{}: made for cell '{}' at {path} with hash {}…, but that cell now has hash {}… (edited since); plan it again, or give the cell it was made for with --cell",
                plan.display(),
                pc.name,
                short(&pc.hash),
                short(&c.hash)
            )));
        }
        return Ok(c);
    }
    let c = load(None)?;
    if c.hash != pc.hash {
        return Err(bad(format!(
            "{}: made for cell '{}' (hash {}…), not the embedded default cell, and it records no cell path: give its cell with --cell",
            plan.display(),
            pc.name,
            short(&pc.hash)
        )));
    }
    Ok(c)
}

/// [`load_with_plan`]'s plan, for a cell already loaded.
fn read_plan(
    c: &weldcell_model::Cell,
    plan: &Path,
    execute: bool,
) -> Result<weldcell_proto::Plan, Failure> {
    let bytes =
        std::fs::read(plan).map_err(|e| bad(format!("{}: cannot read: {e}", plan.display())))?;
    decode_plan(c, plan, &bytes, execute)
}

/// [`read_plan`] on the bytes of `plan`, already read.
fn decode_plan(
    c: &weldcell_model::Cell,
    plan: &Path,
    bytes: &[u8],
    execute: bool,
) -> Result<weldcell_proto::Plan, Failure> {
    let p = weldcell_proto::Plan::decode(bytes, &c.hash)
        .and_then(|p| if execute { p.check_executable().map(|()| p) } else { Ok(p) })
        .bad_input_at(plan)?;
    weldcell_safety::check_plan(c, &p).bad_input_at(plan)?;
    Ok(p)
}

/// Set in `weldcell-rogue`, the fault-injection build of this CLI (`src/bin/weldcell-rogue.rs`):
/// only it accepts `--fault` and `--inject`. The `weldcell` binary refuses them, so a
/// production agent or planner can never be told to misbehave.
pub static ROGUE: AtomicBool = AtomicBool::new(false);

/// Refuses fault injection outside `weldcell-rogue` (bad input), naming the option.
fn refuse_fault(option: &str) -> Result<(), Failure> {
    if ROGUE.load(Ordering::Relaxed) {
        return Ok(());
    }
    Err(bad(format!(
        "{option} is fault injection for the fault tests: only the test binary weldcell-rogue accepts it"
    )))
}

/// The real-time scheduler for this role's loop, or a warning that it runs without.
fn set_realtime(role: &str, priority: u8) {
    if let Err(e) = weldcell_transport::ice::realtime(priority) {
        tracing::warn!(
            "[{role}] warning: --realtime not applied ({e}); running at normal priority"
        );
    }
}

/// Writes one line to stderr in a single write. `eprintln!` writes each formatted piece on
/// its own, and the agents of a cell share the supervisor's stderr: their report lines would
/// interleave mid-line (`tests/monitor.rs` reads them).
fn stderr_line(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let line = format!("{args}\n");
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}
