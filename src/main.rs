//! `weldcell`: planner and runtime for multi-robot welding cells, one binary for every role.

fn main() -> std::process::ExitCode {
    weldcell::entry(false)
}
