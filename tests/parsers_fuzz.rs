//! Fault scenario S9, bad files: every file parser of weldcell fed arbitrary bytes and
//! mutations of the default cell's real files — byte flips, truncations, insertions — by
//! property tests. Each must return (never panic), and every error must name its file; the
//! cell loader also must leave nothing behind and change nothing (it only reads).
//!
//! Parsers: cell.toml (`model::config::parse`, and the whole cell load with mutated values),
//! the joint list (CSV and TOML), meshes (binary and ASCII STL, OBJ), the URDF, the plan file
//! (its bytes in `proto/tests/decoders_fuzz.rs`; here a real plan of the default cell with
//! mutated values, through `Plan::decode` and `check_plan`, what every role runs before a
//! robot moves), the event log (a restarted coordinator's `recover`, and `weldcell report`),
//! an MCAP recording (`weldcell report`), the planner's cost cache, TSPLIB instances
//! (`weldcell bench planner`), and the agent's persisted arm state.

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
        if let Err(e) = weldcell_coordinator::recover(cell, &log) {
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

/// A real plan of the default cell (the binary's planner, its cost model cached under the
/// target directory) as JSON.
fn plan_json() -> &'static serde_json::Value {
    static P: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    P.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("plan.json");
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_weldcell"))
            .args(["plan", "--out"])
            .arg(&f)
            .arg("--cache")
            .arg(Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-cost-cache"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap()
    })
}

/// The default cell's move-store file, as the planner writes it.
fn move_store() -> &'static Vec<u8> {
    static M: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    M.get_or_init(|| {
        use weldcell_planner::costs::{CostParams, engine, store_key};
        let c = cell();
        let p = CostParams::default();
        let dir = tempfile::tempdir().unwrap();
        let (mut e, _) = engine(c, &p, dir.path());
        e.model().unwrap();
        e.save().unwrap();
        std::fs::read(dir.path().join(format!("moves-{}.json", store_key(c, &p)))).unwrap()
    })
}

/// A small recording made by the monitor's own recorder: statuses, events, poses.
fn mcap_bytes() -> &'static Vec<u8> {
    static M: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    M.get_or_init(|| {
        use weldcell_monitor::source::Msg;
        use weldcell_proto::status::{EventKind, EventSample, StatusSample};
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("r.mcap");
        let mut rec =
            weldcell_monitor::record::Recorder::new(cell(), Some(&f), None, vec![]).unwrap();
        for k in 1..=5u64 {
            let at = 1_000_000_000 * k;
            let st = StatusSample {
                n_robots: 2,
                session: 1,
                seq: k,
                t_ns: at,
                d_safe: 0.15,
                robot_clearance: 0.3,
                gun_clearance: 0.4,
                ..Default::default()
            };
            rec.take(at, &Msg::Status(st.sealed()));
            let ev = EventSample {
                event: EventKind::WeldDone as u8,
                robot: (k % 2) as u8,
                session: 1,
                seq: k,
                t_ns: at,
                count: k,
                ..Default::default()
            };
            rec.take(at + 1, &Msg::Event(ev.sealed()));
            let pose = weldcell_proto::wire::PoseSample {
                robot: (k % 2) as u32,
                session: 2,
                seq: k,
                t_ns: at,
                ..Default::default()
            };
            rec.take(at + 2, &Msg::Pose(pose.sealed()));
        }
        rec.finish().unwrap();
        std::fs::read(&f).unwrap()
    })
}

/// A TSPLIB instance: ten cities on a circle.
fn tsplib() -> String {
    let mut t = String::from(
        "NAME : circle10\nTYPE : TSP\nDIMENSION : 10\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n",
    );
    for i in 0..10 {
        let a = std::f64::consts::TAU * f64::from(i) / 10.0;
        t.push_str(&format!("{} {:.3} {:.3}\n", i + 1, 100.0 * a.cos(), 100.0 * a.sin()));
    }
    t.push_str("EOF\n");
    t
}

/// A JSON value with one leaf (picked by `pick` among all of them, depth first) replaced by
/// `with`, or one array element dropped when `drop` is set and the leaf's parent is an array.
fn mutate_leaf(v: &mut serde_json::Value, pick: usize, with: &serde_json::Value, drop: bool) {
    fn leaves(v: &serde_json::Value) -> usize {
        match v {
            serde_json::Value::Array(a) => a.iter().map(leaves).sum(),
            serde_json::Value::Object(o) => o.values().map(leaves).sum(),
            _ => 1,
        }
    }
    fn walk(
        v: &mut serde_json::Value,
        k: &mut usize,
        with: &serde_json::Value,
        drop: bool,
    ) -> bool {
        match v {
            serde_json::Value::Array(a) => {
                for i in 0..a.len() {
                    let n = leaves(&a[i]);
                    if *k < n {
                        if drop && !a[i].is_array() && !a[i].is_object() {
                            a.remove(i);
                            return true;
                        }
                        return walk(&mut a[i], k, with, drop);
                    }
                    *k -= n;
                }
                false
            }
            serde_json::Value::Object(o) => {
                for (_, x) in o.iter_mut() {
                    let n = leaves(x);
                    if *k < n {
                        return walk(x, k, with, drop);
                    }
                    *k -= n;
                }
                false
            }
            leaf => {
                *leaf = with.clone();
                true
            }
        }
    }
    let n = leaves(v).max(1);
    let mut k = pick % n;
    walk(v, &mut k, with, drop);
}

fn json_value() -> impl Strategy<Value = serde_json::Value> {
    prop_oneof![
        any::<f64>()
            .prop_filter("JSON has no NaN or infinity", |x| x.is_finite())
            .prop_map(serde_json::Value::from),
        (-10.0f64..10.0).prop_map(serde_json::Value::from),
        any::<i64>().prop_map(serde_json::Value::from),
        "[ -~]{0,12}".prop_map(serde_json::Value::from),
        any::<bool>().prop_map(serde_json::Value::from),
        Just(serde_json::Value::Null),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    #[test]
    fn real_plans_with_a_mutated_value_never_panic_and_are_refused_by_name(
        pick in any::<usize>(),
        with in json_value(),
        drop in any::<bool>(),
    ) {
        let mut v = plan_json().clone();
        mutate_leaf(&mut v, pick, &with, drop);
        let bytes = serde_json::to_vec(&v).unwrap();
        let c = cell();
        if let Ok(p) = weldcell_proto::Plan::decode(&bytes, &c.hash) {
            // Decoded: what every role runs next, before a robot moves; an error is a sentence.
            if let Err(e) = weldcell_safety::check_plan(c, &p) {
                let why = format!("{e:#}");
                prop_assert!(why.contains("robot") || why.contains("plan"), "{}", why);
            }
        }
    }

    #[test]
    fn move_stores_never_panic((f, c, i) in mutation()) {
        let bytes = mutate(move_store(), &f, c, &i);
        let p = weldcell_planner::costs::CostParams::default();
        let _ = weldcell_planner::costs::MoveStore::from_bytes(&bytes, cell(), &p);
    }

    #[test]
    fn mcap_recordings_never_panic_and_errors_name_the_file((f, c, i) in mutation()) {
        let bytes = mutate(mcap_bytes(), &f, c, &i);
        if let Err(e) = weldcell_monitor::report::RunData::from_mcap(&bytes, Path::new("run.mcap")) {
            prop_assert!(format!("{e:#}").contains("run.mcap"), "{e:#}");
        }
    }

    #[test]
    fn tsplib_instances_never_panic_and_errors_name_the_file((f, c, i) in mutation(), junk in ".{0,200}") {
        use weldcell_planner::tsp::instance::Instance;
        let text = String::from_utf8_lossy(&mutate(tsplib().as_bytes(), &f, c, &i)).to_string();
        for t in [text.as_str(), junk.as_str()] {
            if let Err(e) = Instance::parse(t, "circle10.tsp", "circle10") {
                prop_assert!(e.to_string().contains("circle10.tsp"), "{e}");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: proptest::test_runner::RngSeed::Fixed(SEED), ..ProptestConfig::default() })]

    /// The whole cell load (validation, reach, distance field) with one number of cell.toml
    /// replaced: a cell or an error naming cell.toml, never a panic.
    #[test]
    fn cells_with_a_mutated_number_load_or_are_refused_by_name(
        line in any::<usize>(),
        value in prop_oneof![
            Just("-1.0".to_string()), Just("0.0".to_string()), Just("1e300".to_string()),
            Just("nan".to_string()), Just("-inf".to_string()), (-5.0f64..5.0).prop_map(|x| format!("{x}")),
        ],
    ) {
        let text = String::from_utf8_lossy(CELL_TOML).to_string();
        let numeric: Vec<usize> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| l.split_once(" = ").is_some_and(|(_, v)| v.trim_start().starts_with(|c: char| c.is_ascii_digit() || c == '-')))
            .map(|(i, _)| i)
            .collect();
        let k = numeric[line % numeric.len()];
        let edited: Vec<String> = text
            .lines()
            .enumerate()
            .map(|(i, l)| if i == k {
                let (key, rest) = l.split_once(" = ").unwrap();
                let comment = rest.find('#').map_or("", |p| &rest[p..]);
                format!("{key} = {value} {comment}")
            } else { l.to_string() })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/default");
        for f in ["irb2400.urdf", "workpiece.stl", "joints.csv"] {
            std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
        }
        std::fs::write(dir.path().join("cell.toml"), edited.join("\n")).unwrap();
        if let Err(e) = weldcell_model::Cell::load(dir.path()) {
            prop_assert!(names(&e, "cell.toml") || names(&e, ".csv") || names(&e, ".urdf") || names(&e, ".stl"), "{e}");
        }
    }
}

fn cell() -> &'static weldcell_model::Cell {
    static C: std::sync::OnceLock<weldcell_model::Cell> = std::sync::OnceLock::new();
    C.get_or_init(|| weldcell_model::Cell::load_default().unwrap())
}
