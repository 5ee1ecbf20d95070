//! `weldcell bench clearance`: the cost of the coordinator's hot-path queries, as a table.
//!
//! Each row times one query over `samples` configurations, `rounds` times, and reports the
//! median and the spread (min–max) in ns per call. Configurations: "work" = each robot's weld
//! poses from the reach table, perturbed by up to ±0.05 rad per joint (the arm near the
//! part); "random" = uniform within the joint limits.

use std::fmt::Write;
use std::hint::black_box;
use std::time::Instant;

use crate::cell::Cell;
use crate::clearance::{WorkpieceParts, robot_robot, robot_workpiece};
use crate::kinematics::{DOF, Joints};
use crate::robot::PosedRobot;
use crate::stats::median;

/// SplitMix64: a tiny deterministic generator for benchmark inputs.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn time<F: FnMut(usize) -> f64>(samples: usize, rounds: usize, mut f: F) -> (f64, f64, f64) {
    for i in 0..samples.min(200) {
        black_box(f(i));
    }
    let mut per = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let t0 = Instant::now();
        let mut acc = 0.0;
        for i in 0..samples {
            acc += f(i);
        }
        black_box(acc);
        per.push(t0.elapsed().as_nanos() as f64 / samples as f64);
    }
    let lo = per.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = per.iter().copied().fold(0.0, f64::max);
    (median(&mut per), lo, hi)
}

/// Runs the benchmark on the first two robots of `cell` and returns the table.
pub fn clearance(cell: &Cell, samples: usize, rounds: usize) -> String {
    let mut out = String::new();
    if cell.robots.len() < 2 {
        let _ =
            writeln!(out, "the cell has {} robot(s); the benchmark needs two", cell.robots.len());
        return out;
    }
    let samples = samples.max(1);
    let rounds = rounds.max(1);
    let (r1, r2) = (&cell.robots[0], &cell.robots[1]);
    let mut rng = SplitMix(0x5EED);
    let random = |rng: &mut SplitMix, r: &crate::robot::Robot| -> Joints {
        std::array::from_fn(|i| rng.range(r.chain.limits[i].lower, r.chain.limits[i].upper))
    };
    let work = |rng: &mut SplitMix, ri: usize| -> Joints {
        let poses: Vec<Joints> =
            cell.reach.iter().filter_map(|r| r[ri].as_ref().ok().map(|x| x.weld.q)).collect();
        let base = if poses.is_empty() {
            cell.robots[ri].home
        } else {
            poses[(rng.next_u64() as usize) % poses.len()]
        };
        let r = &cell.robots[ri];
        std::array::from_fn(|i| {
            (base[i] + rng.range(-0.05, 0.05))
                .clamp(r.chain.limits[i].lower, r.chain.limits[i].upper)
        })
    };
    let rand_pairs: Vec<(Joints, Joints)> =
        (0..samples).map(|_| (random(&mut rng, r1), random(&mut rng, r2))).collect();
    let work_pairs: Vec<(Joints, Joints)> =
        (0..samples).map(|_| (work(&mut rng, 0), work(&mut rng, 1))).collect();
    let mut links = Vec::new();
    let mut pa = PosedRobot::default();
    let mut pb = PosedRobot::default();
    let n_pairs = r1.capsules.len() * r2.capsules.len();
    let _ = writeln!(
        out,
        "clearance benchmark: {} × {} capsules ({} pairs), workpiece {} triangles; {samples} configurations × {rounds} rounds; ns per call",
        r1.capsules.len(),
        r2.capsules.len(),
        n_pairs,
        cell.workpiece.mesh.triangles.len()
    );
    let _ = writeln!(out, "| query | configurations | median ns | min–max ns |");
    let _ = writeln!(out, "|---|---|---:|---:|");
    let mut row = |name: &str, set: &str, t: (f64, f64, f64)| {
        let _ = writeln!(out, "| {name} | {set} | {:.0} | {:.0}–{:.0} |", t.0, t.1, t.2);
    };
    let trimesh = crate::parry::trimesh(&cell.workpiece.mesh).ok();
    for (set, pairs) in [("work", &work_pairs), ("random", &rand_pairs)] {
        let t = time(samples, rounds, |i| {
            r1.pose_capsules(&pairs[i].0, &mut links, &mut pa);
            pa.caps[0].radius
        });
        row("FK + capsules, one robot", set, t);
        let t = time(samples, rounds, |i| {
            r1.pose_capsules(&pairs[i].0, &mut links, &mut pa);
            r2.pose_capsules(&pairs[i].1, &mut links, &mut pb);
            let c = robot_robot(r1, &pa, r2, &pb);
            c.robot.distance + c.gun.distance
        });
        row("full two-robot check (FK both + every pair + gun–gun)", set, t);
        let posed: Vec<(PosedRobot, PosedRobot)> =
            pairs.iter().map(|(a, b)| (r1.posed(a), r2.posed(b))).collect();
        let t =
            time(samples, rounds, |i| robot_robot(r1, &posed[i].0, r2, &posed[i].1).robot.distance);
        row("capsule pairs only (posed)", set, t);
        let t = time(samples, rounds, |i| {
            robot_workpiece(r1, &posed[i].0, &cell.workpiece, WorkpieceParts::Gun, f64::INFINITY)
                .map_or(0.0, |c| c.distance)
        });
        row("gun–workpiece, exact", set, t);
        let t = time(samples, rounds, |i| {
            robot_workpiece(r1, &posed[i].0, &cell.workpiece, WorkpieceParts::All, f64::INFINITY)
                .map_or(0.0, |c| c.distance)
        });
        row("gun + arm–workpiece, exact", set, t);
        let cutoff = cell.process.d_safe;
        let t = time(samples, rounds, |i| {
            robot_workpiece(r1, &posed[i].0, &cell.workpiece, WorkpieceParts::All, cutoff)
                .map_or(0.0, |c| c.distance)
        });
        row("gun + arm–workpiece, exact below d_safe", set, t);
        // The coordinator's own query: every air-move pose against d_ws, answered exactly
        // below d_ws + 50 mm (what monitors are shown) and "farther" above.
        let cutoff = cell.process.d_ws + 0.05;
        let t = time(samples, rounds, |i| {
            robot_workpiece(r1, &posed[i].0, &cell.workpiece, WorkpieceParts::Gun, cutoff)
                .map_or(0.0, |c| c.distance)
        });
        row("gun–workpiece, the coordinator's (exact below d_ws + 50 mm)", set, t);
        let t = time(samples, rounds, |i| {
            robot_workpiece(r1, &posed[i].0, &cell.workpiece, WorkpieceParts::All, cutoff)
                .map_or(0.0, |c| c.distance)
        });
        row("gun + arm–workpiece, the coordinator's (exact below d_ws + 50 mm)", set, t);
        // Reference: brute force over every triangle, one capsule (the gun nozzle).
        let tip = r1.capsules.iter().position(|c| c.tip).unwrap_or(0);
        let brute_n = (samples / 20).max(1);
        let t = time(brute_n, rounds.min(3), |i| {
            let c = &posed[i].0.caps[tip];
            cell.workpiece.mesh.segment_distance_brute(&c.a, &c.b).map_or(0.0, |s| s.0.distance)
        });
        row("reference: one capsule vs every triangle (brute force)", set, t);
        if let Some(tm) = &trimesh {
            let t = time(brute_n, rounds.min(3), |i| {
                let (pc, sc) = crate::parry::capsule(&posed[i].0.caps[tip]);
                parry3d_f64::query::distance(&pc, &sc, &parry3d_f64::math::Pose::IDENTITY, tm)
                    .map_or(0.0, |d| d.distance)
            });
            row("reference: one capsule vs TriMesh, parry3d-f64 query::distance", set, t);
        }
        let t = time(samples, rounds, |i| {
            let c = &posed[i].0.caps[tip];
            cell.workpiece
                .capsule_distance(&c.a, &c.b, c.radius, f64::INFINITY)
                .map_or(0.0, |h| h.distance)
        });
        row("one capsule (the torch tip), exact", set, t);
    }
    let _ = DOF;
    out
}
