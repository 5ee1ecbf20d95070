//! `weldcell-rogue`: the fault-injection build of the `weldcell` CLI, for the fault scenarios
//! of `tests/` only. It is the same program (the same library, `weldcell::entry`) with one
//! difference: it accepts `agent --fault`, `plan --fault` and `run --inject`, which make a
//! real agent or planner process misbehave on purpose (ignore its leases, report impossible
//! poses, claim the other robot's id, skew its clock or make it jump, crash). `weldcell`
//! itself refuses those options, so no production process can be told to misbehave; install
//! only `weldcell` on a cell's hosts (`cargo install --path . --bin weldcell`).

fn main() -> std::process::ExitCode {
    weldcell::entry(true)
}
