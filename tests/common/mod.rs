//! A private copy of the default cell, broken one thing at a time by the bad-input tests.
#![allow(dead_code)] // each test crate uses its own part

use std::path::{Path, PathBuf};
use std::process::Command;

pub const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

pub fn default_cell_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default")
}

/// A private copy of the default cell.
pub struct CellCopy {
    pub dir: tempfile::TempDir,
}

impl CellCopy {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for f in ["cell.toml", "irb2400.urdf", "workpiece.stl", "joints.csv"] {
            std::fs::copy(default_cell_dir().join(f), dir.path().join(f)).unwrap();
        }
        CellCopy { dir }
    }
    pub fn path(&self, f: &str) -> PathBuf {
        self.dir.path().join(f)
    }
    pub fn read(&self, f: &str) -> String {
        std::fs::read_to_string(self.path(f)).unwrap()
    }
    pub fn write(&self, f: &str, text: &str) {
        std::fs::write(self.path(f), text).unwrap();
    }
    /// Replaces exactly one occurrence of `from` in file `f`.
    pub fn edit(&self, f: &str, from: &str, to: &str) {
        let t = self.read(f);
        assert_eq!(t.matches(from).count(), 1, "'{from}' must occur once in {f}");
        self.write(f, &t.replacen(from, to, 1));
    }
    /// Runs `weldcell <cmd> <dir>` and returns (exit code, stdout, stderr).
    pub fn run(&self, cmd: &str) -> (i32, String, String) {
        let out = Command::new(BIN).arg(cmd).arg(self.dir.path()).output().unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into(),
            String::from_utf8_lossy(&out.stderr).into(),
        )
    }
    /// Asserts `check` and `run` both fail with exit 2 and a message holding every `needle`.
    pub fn rejects(&self, needles: &[&str]) {
        for cmd in ["check", "run"] {
            let (code, stdout, stderr) = self.run(cmd);
            assert_eq!(code, 2, "{cmd}: exit code {code}, stderr: {stderr}");
            assert!(
                stdout.is_empty(),
                "{cmd}: nothing may be printed on stdout (no summary, nothing started): {stdout}"
            );
            for n in needles {
                assert!(stderr.contains(n), "{cmd}: stderr lacks '{n}': {stderr}");
            }
        }
    }
}
