//! The `weldcell` command line, one program for every role: [`entry`] parses the arguments
//! (`cli`) and dispatches to the role's library (`cmd`); how a command's end maps onto the
//! exit code is written once (`exit`). The binaries `weldcell` and `weldcell-rogue` (the
//! fault-injection build for the fault tests) are this with one flag apart.

mod bench_load;
mod bench_replan;
mod bench_runtime;
mod bench_scaling;
mod certs;
mod cli;
mod cmd;
mod exit;
mod launch;
mod log_summary;
mod logging;
mod plan_cache;

use std::process::ExitCode;

use clap::Parser;

/// Runs the command line of this process. `rogue`: the fault-injection build, the only one
/// that accepts `--fault` and `--inject`.
pub fn entry(rogue: bool) -> ExitCode {
    cmd::ROGUE.store(rogue, std::sync::atomic::Ordering::Relaxed);
    weldcell_transport::ice::quiet_logs();
    let cli = cli::Cli::parse();
    if let Err(e) = logging::init(cli.log_level.as_deref()) {
        return exit::code(Err(exit::bad(e)));
    }
    exit::code(cmd::run(cli))
}
