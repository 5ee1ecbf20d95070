//! The plan cache: a plan is a pure function of the cell, the planner's parameters, its seed
//! and the planner's code, so `weldcell plan` keeps the last plan of each such key beside
//! the move store and answers a repeated request from it.
//!
//! The key hashes the cell's hash, every cost-model and sequencing parameter, the seed, and the
//! identity of this executable (its path, size and modification time: a rebuilt planner
//! never answers from a plan an older build made). A cached plan is read back through
//! [`Plan::decode`] (its format and the cell's hash) and [`check_plan`] (every move against the
//! cell's robots and joints) before it is written out, exactly as a plan file given to `run
//! --plan` is; a cache entry that fails either is ignored and the cell is planned again.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use weldcell_model::Cell;
use weldcell_planner::cellplan::PlanParams;
use weldcell_planner::costs::CostParams;
use weldcell_proto::Plan;

/// Bumped whenever an entry's layout changes.
const VERSION: u32 = 1;

/// A cached plan and what `weldcell plan` printed for it.
#[derive(Serialize, Deserialize)]
pub struct Entry {
    /// The plan file's bytes.
    pub plan: String,
    /// The text summary.
    pub summary: String,
    /// The JSON summary (timings as of the run that planned it).
    pub report: serde_json::Value,
}

/// The cache file for this request, or `None` where the executable cannot be identified.
pub fn file(cell: &Cell, p: &CostParams, pp: &PlanParams, dir: &Path) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let meta = std::fs::metadata(&exe).ok()?;
    let mtime = meta.modified().ok()?.duration_since(std::time::UNIX_EPOCH).ok()?;
    let mut h = Sha256::new();
    h.update(format!(
        "plan-cache-v{VERSION}|{}|{p:?}|{pp:?}|{}|{}|{}",
        cell.hash,
        exe.display(),
        meta.len(),
        mtime.as_nanos()
    ));
    let key: String = h.finalize().iter().take(16).map(|b| format!("{b:02x}")).collect();
    Some(dir.join(format!("plan-{key}.json")))
}

/// The cached entry at `file` and its plan, if it reads back whole and its plan passes the
/// checks every role runs on a plan (see the module doc).
pub fn read(file: &Path, cell: &Cell) -> Option<(Entry, Plan)> {
    let bytes = std::fs::read(file).ok()?;
    let entry: Entry = serde_json::from_slice(&bytes).ok()?;
    let plan = Plan::decode(entry.plan.as_bytes(), &cell.hash).ok()?;
    weldcell_safety::check_plan(cell, &plan).ok()?;
    Some((entry, plan))
}

/// Writes `entry` to `file` atomically; a failure only costs the next plan its shortcut.
pub fn write(file: &Path, entry: &Entry) {
    let Ok(bytes) = serde_json::to_vec(entry) else { return };
    let tmp = file.with_extension(format!("tmp{}", std::process::id()));
    let ok = file.parent().is_some_and(|d| std::fs::create_dir_all(d).is_ok())
        && std::fs::write(&tmp, &bytes).is_ok()
        && std::fs::rename(&tmp, file).is_ok();
    if !ok {
        let _ = std::fs::remove_file(&tmp);
        tracing::warn!("could not write the plan cache {}", file.display());
    }
}
