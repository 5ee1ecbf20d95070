//! The move store: every move planned for a cell's geometry, keyed by the two configurations
//! it joins, in memory and in one file on disk.
//!
//! A planned move depends on its two end configurations and on the cell's geometry (robots,
//! tools, workpiece, process: [`Cell::geometry_hash`]) and the planner's parameters, never on
//! which weld joints the cell lists. So the store is keyed by those, and a move is found again
//! by its ends: a second plan of the same cell plans no move, and after an edit of one joint
//! only the moves that begin or end at its new configuration are new. Each move is planned
//! in one direction, from the configuration whose bits sort first, and reversed for the
//! other, so a move's path does not depend on the order the joints are listed in.
//!
//! The file is JSON (`float_roundtrip`, so a move read back is the move planned, to the bit),
//! written atomically. A file that does not decode whole, is for another key, or holds a move
//! that does not start and end at its own configurations, leaves the joint limits or has a
//! non-finite value is not used: the store starts empty and the file is rewritten.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use weldcell_model::Cell;
use weldcell_model::kinematics::Joints;

use super::CostParams;
use crate::moves::Move;

/// Bumped whenever move planning changes what a stored move would contain.
pub const STORE_VERSION: u32 = 2;

/// A planned move as the store keeps it: the path and what the cost model reads from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredMove {
    /// Joint samples (rad), from the first configuration to the second.
    pub samples: Vec<Joints>,
    /// TCP path length (m).
    pub length: f64,
    /// Obstacle-avoidance detour over the straight move (m).
    pub detour: f64,
    /// The straight gun move was blocked.
    pub avoided: bool,
    /// Via points for the arm.
    pub via_points: usize,
    /// Joint-space fallback used.
    pub joint_space: bool,
    /// Smallest clearance to the workpiece over the move (m, capped at 0.05).
    pub min_clearance: f64,
}

impl From<Move> for StoredMove {
    fn from(m: Move) -> Self {
        StoredMove {
            samples: m.samples,
            length: m.tcp_length,
            detour: m.detour,
            avoided: m.avoided,
            via_points: m.via_points,
            joint_space: m.joint_space,
            min_clearance: m.min_clearance,
        }
    }
}

/// A move's outcome: planned, or why it cannot be.
pub type Outcome = Result<StoredMove, String>;

/// The bits of a configuration: the store's key, exact.
pub type QBits = [u64; 6];

/// The bits of `q`.
pub fn bits(q: &Joints) -> QBits {
    q.map(f64::to_bits)
}

#[derive(Serialize, Deserialize)]
struct Entry {
    robot: usize,
    from: Joints,
    to: Joints,
    outcome: Outcome,
}

#[derive(Serialize, Deserialize)]
struct StoreFile {
    key: String,
    moves: Vec<Entry>,
}

/// An [`Entry`] written from the store without copying its outcome: the same JSON.
#[derive(Serialize)]
struct EntryRef<'a> {
    robot: usize,
    from: Joints,
    to: Joints,
    outcome: &'a Outcome,
}

/// A [`StoreFile`] written from the store: the same JSON.
#[derive(Serialize)]
struct StoreFileRef<'a> {
    key: &'a str,
    moves: Vec<EntryRef<'a>>,
}

/// The moves of one geometry.
#[derive(Debug, Default)]
pub struct MoveStore {
    key: String,
    file: Option<PathBuf>,
    moves: HashMap<(usize, QBits, QBits), Outcome>,
    /// Moves added since the store was read.
    added: usize,
}

/// The store's key: the cell's geometry hash, the store version and every planner parameter
/// that shapes a move (not the time model: times are computed from the samples).
pub fn store_key(cell: &Cell, p: &CostParams) -> String {
    let mut h = Sha256::new();
    h.update(format!(
        "moves-v{STORE_VERSION}|{}|{:?}|{}|{}|{:?}",
        cell.geometry_hash, p.aco, p.grid_margin, p.max_cells, p.avoidance
    ));
    h.finalize().iter().take(16).map(|b| format!("{b:02x}")).collect()
}

impl MoveStore {
    /// An empty store in memory only.
    pub fn in_memory(cell: &Cell, p: &CostParams) -> MoveStore {
        MoveStore { key: store_key(cell, p), ..MoveStore::default() }
    }

    /// The store of `cell` under `dir`: what its file holds, if the file is whole and the
    /// cell's; else empty (the reason is returned, and the file is rewritten on [`Self::save`]).
    pub fn open(cell: &Cell, p: &CostParams, dir: &Path) -> (MoveStore, Option<String>) {
        let key = store_key(cell, p);
        let file = dir.join(format!("moves-{key}.json"));
        let mut store =
            MoveStore { key: key.clone(), file: Some(file.clone()), ..MoveStore::default() };
        let why = match std::fs::read(&file) {
            Ok(bytes) => match decode(&bytes, cell, &key) {
                Ok(moves) => {
                    store.moves = moves;
                    None
                }
                Err(e) => Some(format!("{}: {e}", file.display())),
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => Some(format!("{}: {e}", file.display())),
        };
        (store, why)
    }

    /// The in-memory store of a store file's bytes, if they are whole and the file is the one
    /// for `cell` and `p`: else why not.
    pub fn from_bytes(bytes: &[u8], cell: &Cell, p: &CostParams) -> Result<MoveStore, String> {
        let key = store_key(cell, p);
        let moves = decode(bytes, cell, &key)?;
        Ok(MoveStore { key, moves, ..MoveStore::default() })
    }

    /// The file the store lives in, if it has one.
    pub fn file(&self) -> Option<&Path> {
        self.file.as_deref()
    }

    /// Moves held.
    pub fn len(&self) -> usize {
        self.moves.len()
    }

    /// Whether the store holds no move.
    pub fn is_empty(&self) -> bool {
        self.moves.is_empty()
    }

    /// Moves added since the store was opened.
    pub fn added(&self) -> usize {
        self.added
    }

    /// The planning direction of a move between `a` and `b`: whether `a` comes first.
    pub fn forward(a: &Joints, b: &Joints) -> bool {
        bits(a) <= bits(b)
    }

    /// The outcome of robot `r`'s move from `a` to `b` in the planning direction
    /// ([`Self::forward`] of `a`, `b` must hold), if stored.
    pub fn get(&self, r: usize, a: &Joints, b: &Joints) -> Option<&Outcome> {
        self.moves.get(&(r, bits(a), bits(b)))
    }

    /// Stores robot `r`'s move from `a` to `b` (the planning direction).
    pub fn insert(&mut self, r: usize, a: &Joints, b: &Joints, o: Outcome) {
        if self.moves.insert((r, bits(a), bits(b)), o).is_none() {
            self.added += 1;
        }
    }

    /// Writes the store to its file (atomically) if moves were added, keeping only the moves
    /// whose ends `keep` accepts (the nodes of the cell now: an edited joint's old moves go).
    pub fn save(&self, keep: impl Fn(usize, &QBits) -> bool) -> std::io::Result<()> {
        let Some(file) = &self.file else { return Ok(()) };
        if self.added == 0 {
            return Ok(());
        }
        let mut moves: Vec<EntryRef<'_>> = self
            .moves
            .iter()
            .filter(|((r, a, b), _)| keep(*r, a) && keep(*r, b))
            .map(|(&(robot, a, b), outcome)| EntryRef {
                robot,
                from: a.map(f64::from_bits),
                to: b.map(f64::from_bits),
                outcome,
            })
            .collect();
        moves.sort_by_key(|e| (e.robot, bits(&e.from), bits(&e.to)));
        // Streamed to the file: a store of thousands of moves is tens of MB of JSON.
        let store = StoreFileRef { key: &self.key, moves };
        write_atomic(file, |w| serde_json::to_writer(w, &store).map_err(std::io::Error::other))
    }
}

/// The moves of a store file, if it is whole and is the one for `cell` under `key`.
fn decode(
    bytes: &[u8],
    cell: &Cell,
    key: &str,
) -> Result<HashMap<(usize, QBits, QBits), Outcome>, String> {
    let f: StoreFile = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
    if f.key != key {
        return Err(format!("key {} is not {key}", f.key));
    }
    let mut out = HashMap::with_capacity(f.moves.len());
    for (i, e) in f.moves.into_iter().enumerate() {
        let Some(robot) = cell.robots.get(e.robot) else {
            return Err(format!("move {i}: robot {} is not in the cell", e.robot));
        };
        let finite = |q: &Joints| q.iter().all(|x| x.is_finite());
        if !(finite(&e.from) && finite(&e.to) && MoveStore::forward(&e.from, &e.to)) {
            return Err(format!("move {i} of {}: its ends are damaged", robot.id));
        }
        if let Ok(m) = &e.outcome {
            let ok = [m.length, m.detour, m.min_clearance].iter().all(|x| x.is_finite())
                && m.length >= 0.0
                && m.samples.len() >= 2
                && m.samples.first().is_some_and(|q| near(q, &e.from))
                && m.samples.last().is_some_and(|q| near(q, &e.to))
                && m.samples.iter().all(|q| finite(q) && robot.within_limits(q));
            if !ok {
                return Err(format!("move {i} of {} is damaged", robot.id));
            }
        }
        if out.insert((e.robot, bits(&e.from), bits(&e.to)), e.outcome).is_some() {
            return Err(format!("move {i} of {} is there twice", robot.id));
        }
    }
    Ok(out)
}

/// Two configurations equal to within rounding (1e-9 rad per joint).
fn near(a: &Joints, b: &Joints) -> bool {
    (0..6).all(|i| (a[i] - b[i]).abs() <= 1e-9)
}

fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<&std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let f = std::fs::File::create(&tmp)?;
    let written = (|| {
        let mut w = std::io::BufWriter::new(&f);
        write(&mut w)?;
        w.flush()?;
        f.sync_all()
    })();
    if let Err(e) = written {
        // Nothing half-written is left behind under the store's name or beside it.
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path)
}
