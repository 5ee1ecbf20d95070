//! How a command ends, and its exit code, in one place: success or the role's own code (`run`:
//! 3 when stopped by the operator, 130 on Ctrl-C), 2 for bad input (a cell, plan or argument
//! that does not validate: nothing was started), 1 for a failure while running.

use std::fmt::Display;
use std::process::ExitCode;

/// Exit code for bad input.
pub const EXIT_BAD_INPUT: u8 = 2;

/// Why a command did not succeed.
#[derive(Debug)]
pub enum Failure {
    /// The input does not validate (exit 2); the message names what and where.
    BadInput(String),
    /// Something failed while running (exit 1).
    Failed(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Failure {
        Failure::Failed(e.into())
    }
}

/// A command's end: its exit code, or why it failed.
pub type Outcome = Result<ExitCode, Failure>;

/// Bad input, with its message.
pub fn bad(message: impl Display) -> Failure {
    Failure::BadInput(message.to_string())
}

/// Results whose error is bad input.
pub trait BadInput<T> {
    /// The error as bad input, its message as it displays.
    fn bad_input(self) -> Result<T, Failure>;
    /// The error as bad input of `what` (a file): `what: message`.
    fn bad_input_at(self, what: &std::path::Path) -> Result<T, Failure>;
}

impl<T, E: Display> BadInput<T> for Result<T, E> {
    fn bad_input(self) -> Result<T, Failure> {
        self.map_err(bad)
    }
    fn bad_input_at(self, what: &std::path::Path) -> Result<T, Failure> {
        self.map_err(|e| bad(format!("{}: {e}", what.display())))
    }
}

/// The exit code of `outcome`, its error printed to stderr.
pub fn code(outcome: Outcome) -> ExitCode {
    match outcome {
        Ok(code) => code,
        Err(Failure::BadInput(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
        Err(Failure::Failed(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
