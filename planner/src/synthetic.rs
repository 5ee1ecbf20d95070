//! Synthetic cells of the default workpiece family, for scaling benchmarks: the default cell's
//! robots, guns and workpiece with `n` weld joints. The joints are the default cell's joints
//! moved along their own surfaces on a fixed lattice of offsets (20 mm apart, out to 300 mm
//! each way), in an order a seed shuffles;
//! a candidate is kept only when it lies on the mesh, its approach point is clear, it is at
//! least [`MIN_SPACING`] from every joint kept before, and some robot reaches it (the cell's
//! own reach rule). The same `n` and seed give the same cell on every machine.

use std::fmt::Write as _;
use std::path::Path;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use weldcell_model::Cell;
use weldcell_model::cell::{APPROACH_MARGIN, reach_joint};
use weldcell_model::files::DEFAULT_CELL;
use weldcell_model::geometry::{P3, V3};
use weldcell_model::joints::WeldJoint;

/// Closest two joints of a synthetic cell may be (m).
pub const MIN_SPACING: f64 = 0.012;

/// The lattice of offsets along a joint's surface: `STEP` apart, out to `REACH` each way (m),
/// so the joints spread over the part's faces as a real cell's do.
const STEP: f64 = 0.02;
const REACH: f64 = 0.3;

/// Why a synthetic cell cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum SyntheticError {
    /// The default cell did not load.
    #[error(transparent)]
    Cell(#[from] weldcell_model::CellError),
    /// The family holds fewer joints than asked for.
    #[error("the default workpiece family holds {found} reachable joints, {wanted} were asked for")]
    TooFew {
        /// Joints found.
        found: usize,
        /// Joints asked for.
        wanted: usize,
    },
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS's report.
        source: std::io::Error,
    },
}

/// Two unit vectors perpendicular to `a` and to each other.
fn tangents(a: &V3) -> (V3, V3) {
    let helper = if a.x.abs() < 0.9 { V3::x() } else { V3::y() };
    let t1 = a.cross(&helper).normalize();
    let t2 = a.cross(&t1).normalize();
    (t1, t2)
}

/// The joints of a synthetic cell of `n` joints, in order.
pub fn joints(n: usize, seed: u64) -> Result<Vec<WeldJoint>, SyntheticError> {
    let cell = Cell::load_default()?;
    let p = &cell.process;
    let k = (REACH / STEP).round() as i32;
    let steps: Vec<f64> = (-k..=k).map(|i| f64::from(i) * STEP).collect();
    let mut offsets: Vec<(f64, f64)> =
        steps.iter().flat_map(|&u| steps.iter().map(move |&v| (u, v))).collect();
    offsets.sort_by(|a, b| (a.0.hypot(a.1)).total_cmp(&b.0.hypot(b.1)));
    let mut cands: Vec<(usize, usize)> =
        (0..offsets.len()).flat_map(|k| (0..cell.joints.len()).map(move |j| (j, k))).collect();
    // The originals first, as they are; the rest in the seed's order.
    cands[cell.joints.len()..].shuffle(&mut rand_pcg::Pcg64::seed_from_u64(seed));
    let mut out: Vec<WeldJoint> = Vec::with_capacity(n);
    for (j, k) in cands {
        if out.len() == n {
            break;
        }
        let src = &cell.joints[j];
        let (t1, t2) = tangents(&src.approach);
        let (u, v) = offsets[k];
        let pos: P3 = src.position + t1 * u + t2 * v;
        if out.iter().any(|o| (o.position - pos).norm() < MIN_SPACING) {
            continue;
        }
        // On the surface, and the approach point in free space.
        let on = cell.workpiece.point_distance(&pos).is_some_and(|h| h.distance <= 1e-4);
        let ap = pos + src.approach.into_inner() * p.standoff;
        let clear = cell
            .workpiece
            .point_distance(&ap)
            .is_none_or(|h| h.distance >= p.d_ws + APPROACH_MARGIN);
        if !(on && clear) {
            continue;
        }
        let joint = WeldJoint {
            id: (out.len() + 1).to_string(),
            position: pos,
            approach: src.approach,
            group: src.group.clone(),
        };
        if cell
            .robots
            .iter()
            .any(|r| reach_joint(r, &joint, p.standoff, &cell.workpiece, p.d_ws).is_ok())
        {
            out.push(joint);
        }
    }
    if out.len() < n {
        return Err(SyntheticError::TooFew { found: out.len(), wanted: n });
    }
    Ok(out)
}

/// Writes a synthetic cell of `n` joints into `dir` (created if missing): the default cell's
/// files with its own `joints.csv` and the name `synthetic-<n>`. Returns the cell.toml path.
pub fn write_cell(dir: &Path, n: usize, seed: u64) -> Result<std::path::PathBuf, SyntheticError> {
    write_joints(dir, n, &joints(n, seed)?)
}

/// Writes the cell of [`write_cell`] with one joint edited: joint `n / 2 + 1` moved to the
/// place the family would give an (n + 1)-th joint, everything else the same (the cell's
/// name included). For timing a re-plan after one joint changes.
pub fn write_edited_cell(
    dir: &Path,
    n: usize,
    seed: u64,
) -> Result<std::path::PathBuf, SyntheticError> {
    let mut js = joints(n + 1, seed)?;
    let extra = js.pop().expect("n + 1 joints");
    let k = n / 2;
    js[k] = WeldJoint { id: js[k].id.clone(), ..extra };
    write_joints(dir, n, &js)
}

fn write_joints(
    dir: &Path,
    n: usize,
    js: &[WeldJoint],
) -> Result<std::path::PathBuf, SyntheticError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SyntheticError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    for (name, bytes) in DEFAULT_CELL {
        let path = dir.join(name);
        let bytes: Vec<u8> = match *name {
            "cell.toml" => String::from_utf8_lossy(bytes)
                .replacen("name = \"default\"", &format!("name = \"synthetic-{n}\""), 1)
                .into_bytes(),
            "joints.csv" => {
                let mut s = String::from(
                    "# weldcell weld joints — unit: mm (a synthetic cell of the default family)\n\
                     id,x,y,z,ax,ay,az,group\n",
                );
                for j in js {
                    let (p, a) = (j.position * 1000.0, j.approach.into_inner());
                    let _ = writeln!(
                        s,
                        "{},{:.3},{:.3},{:.3},{:.7},{:.7},{:.7},{}",
                        j.id,
                        p.x,
                        p.y,
                        p.z,
                        a.x,
                        a.y,
                        a.z,
                        j.group.as_deref().unwrap_or("")
                    );
                }
                s.into_bytes()
            }
            _ => bytes.to_vec(),
        };
        std::fs::write(&path, bytes).map_err(io(&path))?;
    }
    Ok(dir.join("cell.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_synthetic_cell_loads_with_every_joint_reached_and_is_reproducible() {
        let dir = std::env::temp_dir().join(format!("wc-synth-{}", std::process::id()));
        let path = write_cell(&dir, 40, 7).unwrap();
        let cell = Cell::load(&path).unwrap();
        assert_eq!(cell.joints.len(), 40);
        assert_eq!(cell.name, "synthetic-40");
        assert!(cell.reach.iter().all(|r| r.iter().any(|x| x.is_ok())));
        for (a, x) in cell.joints.iter().enumerate() {
            for y in &cell.joints[a + 1..] {
                assert!((x.position - y.position).norm() >= MIN_SPACING - 1e-6);
            }
        }
        let again = joints(40, 7).unwrap();
        let first = joints(40, 7).unwrap();
        assert!(again.iter().zip(&first).all(|(a, b)| a.position == b.position));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
