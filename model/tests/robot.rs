//! Robot-level kinematics on the default cell: gun poses, the straight approach, wrist flips.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use weldcell_model::Cell;
use weldcell_model::robot::{PathIkError, Robot};

fn cell() -> Cell {
    Cell::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells/default")).unwrap()
}

#[test]
fn every_joint_is_reached_with_the_torch_on_it() {
    let c = cell();
    for (j, rs) in c.joints.iter().zip(&c.reach) {
        assert!(rs.iter().any(Result::is_ok), "joint {} unreachable", j.id);
        for (r, reach) in c.robots.iter().zip(rs) {
            let Ok(reach) = reach else { continue };
            let tcp = r.tcp(&reach.weld.q);
            assert!(
                (tcp.translation.vector - j.position.coords).norm() < 1e-9,
                "joint {} by {}",
                j.id,
                r.id
            );
            // The torch axis (TCP z) points into the work, against the approach direction.
            let z = tcp.rotation * Vector3::z();
            assert!((z + j.approach.into_inner()).norm() < 1e-9);
            assert!(r.within_limits(&reach.weld.q) && r.within_limits(&reach.approach));
        }
    }
}

#[test]
fn straight_approach_has_continuous_ik() {
    let c = cell();
    for (ji, rs) in c.reach.iter().enumerate() {
        for (r, reach) in c.robots.iter().zip(rs) {
            let Ok(reach) = reach else { continue };
            let j = &c.joints[ji];
            let ap = c.approach_point(ji);
            let poses: Vec<Isometry3<f64>> = (0..=20)
                .map(|k| {
                    let p = ap + (j.position - ap) * (k as f64 / 20.0);
                    Robot::gun_target(&p, &j.approach, reach.weld.roll)
                })
                .collect();
            let path = r
                .ik_path(&poses, &reach.approach, 0.2)
                .unwrap_or_else(|e| panic!("joint {}: {e:?}", j.id));
            let end = r.tcp(path.last().unwrap());
            assert!((end.translation.vector - j.position.coords).norm() < 1e-9);
        }
    }
}

#[test]
fn a_half_turn_in_one_step_is_reported_as_a_flip() {
    let c = cell();
    let r = &c.robots[0];
    let Ok(reach) = &c.reach[0][0] else { panic!("r1 reaches joint 1") };
    let t0 = r.tcp(&reach.weld.q);
    let t1 = Isometry3::from_parts(
        Translation3::from(t0.translation.vector),
        t0.rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
    );
    match r.ik_path(&[t0, t1], &reach.weld.q, 0.2) {
        Err(PathIkError::Flip { index: 1, jump, .. }) => assert!(jump > 0.2),
        other => panic!("expected a flip at sample 1, got {other:?}"),
    }
}

/// Joint ids of a README cell like "1, 4, 7, 10–17".
fn ids(list: &str) -> Vec<String> {
    let mut out = Vec::new();
    for part in list.split(',').map(str::trim) {
        match part.split_once('–') {
            Some((a, b)) => {
                let (a, b): (u32, u32) = (a.parse().unwrap(), b.parse().unwrap());
                out.extend((a..=b).map(|i| i.to_string()));
            }
            None => out.push(part.to_string()),
        }
    }
    out
}

/// The default cell's README says which robot reaches which joint: the model agrees.
#[test]
fn the_cell_readme_reach_table_matches_check() {
    let c = cell();
    let readme = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells/default/README.md"),
    )
    .unwrap();
    let mut rows = 0;
    for line in readme.lines().filter(|l| {
        l.starts_with("| r1 only") || l.starts_with("| r2 only") || l.starts_with("| both")
    }) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let want = match cells[1].split_whitespace().next().unwrap() {
            "r1" => [true, false],
            "r2" => [false, true],
            _ => [true, true],
        };
        let listed = ids(cells[2]);
        let n: usize = cells[1].trim_end_matches(')').rsplit('(').next().unwrap().parse().unwrap();
        assert_eq!(listed.len(), n, "{line}");
        let model: Vec<String> = c
            .joints
            .iter()
            .zip(&c.reach)
            .filter(|(_, rs)| [rs[0].is_ok(), rs[1].is_ok()] == want)
            .map(|(j, _)| j.id.clone())
            .collect();
        assert_eq!(listed, model, "README row {line:?} against the model");
        rows += 1;
    }
    assert_eq!(rows, 3, "the README's reach table has its three rows");
}
