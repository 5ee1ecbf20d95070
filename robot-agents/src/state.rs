//! What the agent keeps on disk: the true trajectory it traces, and where the simulated arm
//! stands, so that a restarted agent starts where the arm stopped.

use weldcell_model::kinematics::Joints;
use weldcell_proto::wire::MotionState;
use weldcell_safety::timeline::Piece;

use crate::{AgentError, StateError};

/// The true trajectory, one line per tick, flushed each tick so that it survives SIGKILL:
/// `wall_ns,t_true,q1,…,q6,state,welds` — Unix time, the true cell time (unskewed), the joint
/// angles (rad) the simulated robot really has, its motion state and welds done.
pub(crate) struct Trace(std::io::BufWriter<std::fs::File>, std::path::PathBuf);

impl Trace {
    pub(crate) fn open(p: &std::path::Path) -> Result<Trace, AgentError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(p)
            .map_err(AgentError::io(p))?;
        Ok(Trace(std::io::BufWriter::new(f), p.to_path_buf()))
    }
    pub(crate) fn write(
        &mut self,
        t: f64,
        q: &Joints,
        state: MotionState,
        welds: u32,
    ) -> Result<(), AgentError> {
        use std::io::Write;
        let wall = weldcell_proto::status::wall_ns();
        writeln!(
            self.0,
            "{wall},{t:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{},{welds}",
            q[0], q[1], q[2], q[3], q[4], q[5], state as u8
        )
        .and_then(|_| self.0.flush())
        .map_err(AgentError::io(&self.1))
    }
}

/// Where the simulated arm stands: its place on its timeline and its joints. Persisted every
/// tick (one fixed-size record rewritten in place: a process killed mid-run leaves the last
/// complete record), so that a restarted agent starts where the arm stopped. On resume the
/// record is checked against the plan: the joints must lie on the planned — collision-checked
/// — path at that place, and the weld count must match the welds before it; otherwise the agent
/// refuses to start (the arm would have to be jogged back by hand), and nothing moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Timeline piece index.
    pub piece: usize,
    /// Time into that piece (s of work).
    pub in_piece: f64,
    /// Work done (s).
    pub done: f64,
    /// Welds completed.
    pub welds: u32,
    /// Joint angles (rad).
    pub q: Joints,
}

pub(crate) const STATE_MAGIC: &str = "weldcell-arm-state-v1";
pub(crate) const STATE_BYTES: usize = 320;

impl ArmState {
    /// The record: one text line, padded with spaces to a fixed size.
    pub fn encode(&self) -> Vec<u8> {
        let q = &self.q;
        let mut s = format!(
            "{STATE_MAGIC} {} {:.12e} {:.12e} {} {:.15e} {:.15e} {:.15e} {:.15e} {:.15e} {:.15e}",
            self.piece, self.in_piece, self.done, self.welds, q[0], q[1], q[2], q[3], q[4], q[5]
        );
        while s.len() < STATE_BYTES - 1 {
            s.push(' ');
        }
        s.push('\n');
        s.into_bytes()
    }

    /// Parses a record.
    pub fn decode(text: &str) -> Result<ArmState, String> {
        let f: Vec<&str> = text.split_whitespace().collect();
        if f.first() != Some(&STATE_MAGIC) || f.len() != 11 {
            return Err(format!("not a {STATE_MAGIC} record"));
        }
        let num = |i: usize| -> Result<f64, String> {
            f[i].parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("field {i} '{}' is not a finite number", f[i]))
        };
        let int = |i: usize| -> Result<u64, String> {
            f[i].parse::<u64>().map_err(|_| format!("field {i} '{}' is not a count", f[i]))
        };
        Ok(ArmState {
            piece: int(1)? as usize,
            in_piece: num(2)?,
            done: num(3)?,
            welds: u32::try_from(int(4)?).map_err(|_| "weld count out of range".to_string())?,
            q: [num(5)?, num(6)?, num(7)?, num(8)?, num(9)?, num(10)?],
        })
    }

    /// Reads `path` and checks it against the timeline.
    pub(crate) fn resume(path: &std::path::Path, line: &[Piece]) -> Result<ArmState, StateError> {
        let text = std::fs::read_to_string(path).map_err(StateError::io(path))?;
        let st = ArmState::decode(&text)
            .map_err(|why| StateError::Malformed { path: path.to_path_buf(), why })?;
        let bad = |why: String| StateError::OffPlan { path: path.to_path_buf(), why };
        if st.piece > line.len() {
            return Err(bad(format!("piece {} beyond the plan's {}", st.piece, line.len())));
        }
        let welds_before = line[..st.piece]
            .iter()
            .filter(|p| matches!(p, Piece::Dwell { weld: true, .. }))
            .count() as u32;
        if st.welds != welds_before {
            return Err(bad(format!(
                "{} welds recorded, but the plan has {welds_before} before piece {}",
                st.welds, st.piece
            )));
        }
        let planned = match line.get(st.piece) {
            Some(p) => {
                if st.in_piece < 0.0 || st.in_piece > p.duration() + 1e-9 {
                    return Err(bad(format!(
                        "{} s into a piece of {} s",
                        st.in_piece,
                        p.duration()
                    )));
                }
                p.at(st.in_piece)
            }
            None => line.last().map_or(st.q, |p| p.at(p.duration())),
        };
        let off = (0..6).map(|i| (planned[i] - st.q[i]).abs()).fold(0.0, f64::max);
        if off > 1e-6 {
            return Err(bad(format!(
                "the arm stands {off:.6} rad off its planned path at piece {}",
                st.piece
            )));
        }
        Ok(st)
    }
}

pub(crate) struct StateFile(std::fs::File, std::path::PathBuf);

impl StateFile {
    pub(crate) fn open(p: &std::path::Path) -> Result<StateFile, StateError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(p)
            .map_err(StateError::io(p))?;
        Ok(StateFile(f, p.to_path_buf()))
    }
    pub(crate) fn write(&self, st: &ArmState) -> Result<(), StateError> {
        use std::os::unix::fs::FileExt;
        self.0.write_all_at(&st.encode(), 0).map_err(StateError::io(&self.1))
    }
}
