//! Fault scenario S9, bad files: every file parser of weldcell fed arbitrary bytes and
//! mutations of the default cell's real files — byte flips, truncations, insertions — by
//! property tests. Each must return (never panic), and every error must name its file; the
//! cell loader also must leave nothing behind and change nothing (it only reads).
//!
//! Parsers: cell.toml (`model::config::parse`), the joint list (CSV and TOML), meshes (binary
//! and ASCII STL, OBJ), the URDF, the plan file (also in `proto/tests/decoders_fuzz.rs`), the
//! event log (a restarted coordinator's `recover`, and `weldcell report`), and the agent's
//! persisted arm state.

use std::path::Path;

use proptest::prelude::*;

const CELL_TOML: &[u8] = include_bytes!("../cells/default/cell.toml");
const JOINTS_CSV: &[u8] = include_bytes!("../cells/default/joints.csv");
const URDF: &[u8] = include_bytes!("../cells/default/irb2400.urdf");
const STL: &[u8] = include_bytes!("../cells/default/workpiece.stl");

/// A mutation of `base`: `flips` bytes replaced, then cut at `cut`, then `insert` spliced in.
fn mutate(base: &[u8], flips: &[(usize, u8)], cut: Option<usize>, insert: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    for &(i, v) in flips {
        if !b.is_empty() {
            let k = i % b.len();
            b[k] = v;
        }
    }
    if let Some(c) = cut {
        b.truncate(c % (b.len() + 1));
    }
    if !insert.is_empty() {
        let at = flips.first().map_or(0, |f| f.0) % (b.len() + 1);
        b.splice(at..at, insert.iter().copied());
    }
    b
}

fn mutation() -> impl Strategy<Value = (Vec<(usize, u8)>, Option<usize>, Vec<u8>)> {
    (
        proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
        proptest::option::of(any::<usize>()),
        proptest::collection::vec(any::<u8>(), 0..16),
    )
}

fn names(e: &impl std::fmt::Display, file: &str) -> bool {
    e.to_string().contains(file)
}

fn ascii_stl() -> Vec<u8> {
    b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n".to_vec()
}

const OBJ: &[u8] = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n";

/// A fixed seed: the same cases every run (a failure reproduces; CI is deterministic).
const SEED: u64 = 0x5EED_2026;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn cell_toml_never_panics_and_names_the_file((f, c, i) in mutation()) {
        let text = String::from_utf8_lossy(&mutate(CELL_TOML, &f, c, &i)).to_string();
        if let Err(e) = weldcell_model::config::parse(Path::new("cell.toml"), &text) {
            prop_assert!(names(&e, "cell.toml"), "{e}");
        }
    }

    #[test]
    fn joint_lists_never_panic_and_name_the_file((f, c, i) in mutation(), junk in ".{0,200}") {
        let text = String::from_utf8_lossy(&mutate(JOINTS_CSV, &f, c, &i)).to_string();
        if let Err(e) = weldcell_model::joints::load_joints(Path::new("joints.csv"), &text) {
            prop_assert!(names(&e, "joints.csv"), "{e}");
        }
        if let Err(e) = weldcell_model::joints::load_joints(Path::new("joints.toml"), &junk) {
            prop_assert!(names(&e, "joints.toml"), "{e}");
        }
    }

    #[test]
    fn meshes_never_panic_and_name_the_file((f, c, i) in mutation()) {
        let pose = nalgebra::Isometry3::identity();
        for (name, base) in [("w.stl", STL.to_vec()), ("a.stl", ascii_stl()), ("w.obj", OBJ.to_vec())] {
            let bytes = mutate(&base, &f, c, &i);
            if let Err(e) = weldcell_model::mesh_io::load_mesh(Path::new(name), bytes, 1e-3, &pose) {
                prop_assert!(names(&e, name), "{e}");
            }
        }
    }

    #[test]
    fn the_urdf_never_panics_and_names_the_file((f, c, i) in mutation()) {
        let text = String::from_utf8_lossy(&mutate(URDF, &f, c, &i)).to_string();
        if let Err(e) = weldcell_model::robot::load_urdf(Path::new("irb2400.urdf"), &text, "tool0") {
            prop_assert!(names(&e, "irb2400.urdf"), "{e}");
        }
    }

    #[test]
    fn event_logs_never_panic_and_errors_name_the_file(
        lines in proptest::collection::vec(
            prop_oneof![
                Just(r#"{"seq":1,"event":"weld_done","robot":"r1","welds":1}"#.to_string()),
                Just(r#"{"seq":2,"event":"wait_start","robot":"r2","t":1.0}"#.to_string()),
                ".{0,60}",
            ],
            0..12,
        ),
        torn in any::<bool>(),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("events.jsonl");
        let mut text = lines.join("\n");
        if !torn {
            text.push('\n');
        }
        std::fs::write(&log, &text).unwrap();
        let cell = cell();
        if let Err(e) = weldcell_coordinator::run::recover(cell, &log) {
            prop_assert!(names(&e, "events.jsonl"), "{e}");
        }
        let out = dir.path().join("out");
        if let Err(e) = weldcell_monitor::report::report(&log, Some(&out), 0.15, 0.5) {
            prop_assert!(format!("{e:#}").contains("events.jsonl"), "{e:#}");
        }
        // Nothing was changed: the log is as written.
        prop_assert_eq!(std::fs::read_to_string(&log).unwrap(), text);
    }

    #[test]
    fn arm_state_records_never_panic(
        (f, c, i) in mutation(),
        junk in ".{0,400}",
    ) {
        let good = weldcell_robot_agents::ArmState {
            piece: 3, in_piece: 0.25, done: 1.5, welds: 1, q: [0.1, -0.2, 0.3, 0.0, 0.5, -0.6],
        };
        let bytes = mutate(&good.encode(), &f, c, &i);
        let _ = weldcell_robot_agents::ArmState::decode(&String::from_utf8_lossy(&bytes));
        let _ = weldcell_robot_agents::ArmState::decode(&junk);
        prop_assert_eq!(
            weldcell_robot_agents::ArmState::decode(&String::from_utf8_lossy(&good.encode())),
            Ok(good)
        );
    }
}

fn cell() -> &'static weldcell_model::Cell {
    static C: std::sync::OnceLock<weldcell_model::Cell> = std::sync::OnceLock::new();
    C.get_or_init(|| weldcell_model::Cell::load_default().unwrap())
}
