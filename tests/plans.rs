//! Invariants of the plans the planner writes, on real plans of the default cell.

use std::path::PathBuf;
use std::process::{Command, Output};

use weldcell_model::Cell;
use weldcell_proto::Plan;

const BIN: &str = env!("CARGO_BIN_EXE_weldcell");

fn ok(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// Invariant (ARCHITECTURE.md): the gates of one plan never hold both robots for each other.
/// A gate `(at, other, until)` keeps its robot from passing planned work time `at` until
/// `other` has reached `until`. Robot A's gate `(a, B, b')` and B's gate `(b, A, a')` would
/// hold both for each other if `a' > a` and `b' > b`: each waits for a point the other can only
/// reach by passing its own gate. Checked on real plans of the default cell: both cost
/// models, seeds 1 and 2; some of them have gates (else this test shows nothing).
#[test]
fn the_plans_gates_never_hold_both_robots_for_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let cell = Cell::load_default().unwrap();
    let mut total = 0;
    for mode in ["lazy", "exhaustive"] {
        for seed in ["1", "2"] {
            let f = dir.path().join(format!("{mode}-{seed}.json"));
            let o = Command::new(BIN)
                .args(["plan", "--cost-model", mode, "--seed", seed, "--out"])
                .arg(&f)
                .arg("--cache")
                .arg(PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("export-cost-cache"))
                .output()
                .unwrap();
            ok(&o);
            let plan = Plan::decode(&std::fs::read(&f).unwrap(), &cell.hash).unwrap();
            total += plan.robots.iter().map(|r| r.gates.len()).sum::<usize>();
            gates_never_hold_both(&plan);
        }
    }
    assert!(total > 0, "no plan has gates: this test shows nothing");
}

fn gates_never_hold_both(plan: &Plan) {
    for (i, a) in plan.robots.iter().enumerate() {
        for b in &plan.robots[i + 1..] {
            for ga in a.gates.iter().filter(|g| g.other == b.robot) {
                for gb in b.gates.iter().filter(|g| g.other == a.robot) {
                    assert!(
                        !(gb.until > ga.at && ga.until > gb.at),
                        "{} at {} waits for {} to reach {}, which waits at {} for {} to reach {}",
                        a.robot,
                        ga.at,
                        b.robot,
                        ga.until,
                        gb.at,
                        a.robot,
                        gb.until
                    );
                }
            }
        }
    }
}
