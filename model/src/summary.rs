//! The `weldcell check` summary of a loaded cell.

use std::fmt::Write;

use crate::cell::Cell;
use crate::clearance::WorkpieceParts;

/// A plain-text summary: robots, reach of each joint by each robot, the workpiece, and the
/// clearance between the robots at their home poses.
pub fn summary(cell: &Cell) -> String {
    let mut s = String::new();
    let p = &cell.process;
    let _ = writeln!(s, "cell '{}' ({})", cell.name, cell.file.display());
    let _ = writeln!(s, "hash {}", cell.hash);
    let _ = writeln!(
        s,
        "process: v = {} m/s, a = {} m/s², weld {} s, reversal {} s, grid {} mm, obstacle {} mm, d_safe {} m, d_ws {} m, Tc {} s, standoff {} mm",
        p.travel_speed,
        p.acceleration,
        p.weld_time,
        p.reversal_time,
        p.grid_cell * 1e3,
        p.obstacle_threshold * 1e3,
        p.d_safe,
        p.d_ws,
        p.balance_tolerance,
        p.standoff * 1e3
    );
    let _ = writeln!(s, "\nrobots:");
    for r in &cell.robots {
        let t = r.base.translation.vector;
        let tcp = r.tcp(&r.home).translation.vector;
        let _ = writeln!(
            s,
            "  {}: base ({:.3}, {:.3}, {:.3}) m, {} joints, {} capsules, tool '{}', home TCP ({:.3}, {:.3}, {:.3}) m",
            r.id,
            t.x,
            t.y,
            t.z,
            r.chain.limits.len(),
            r.capsules.len(),
            r.tool.name,
            tcp.x,
            tcp.y,
            tcp.z
        );
        let _ = writeln!(s, "    IK: {}", r.ik.describe());
        for c in r.capsules.iter().filter(|c| c.fitted.is_some()) {
            let _ = writeln!(
                s,
                "    {}: capsule fitted to its collision mesh, radius {:.1} mm, length {:.1} mm, worst overshoot {:.1} mm",
                c.name,
                c.radius * 1e3,
                (c.b - c.a).norm() * 1e3,
                c.fitted.unwrap_or(0.0) * 1e3
            );
        }
    }
    let (lo, hi) = cell.workpiece.mesh.bounds();
    let _ = writeln!(
        s,
        "\nworkpiece: {} triangles ({} degenerate dropped), {} vertices, size {:.3} × {:.3} × {:.3} m, bounds ({:.3}, {:.3}, {:.3})–({:.3}, {:.3}, {:.3}); distance field {} cells",
        cell.workpiece.mesh.triangles.len(),
        cell.mesh_stats.dropped,
        cell.workpiece.mesh.vertices.len(),
        hi.x - lo.x,
        hi.y - lo.y,
        hi.z - lo.z,
        lo.x,
        lo.y,
        lo.z,
        hi.x,
        hi.y,
        hi.z,
        cell.workpiece.field_cells()
    );
    let _ = writeln!(
        s,
        "\nreach ({} weld joints; roll °, and the arm's clearance to the part at the weld, tip excluded):",
        cell.joints.len()
    );
    let ids: Vec<&str> = cell.robots.iter().map(|r| r.id.as_str()).collect();
    let _ = writeln!(s, "  {:<6} {:<8} {}", "joint", "group", ids.join(" | "));
    let mut counts = vec![0usize; cell.robots.len()];
    for (j, (jt, rs)) in cell.joints.iter().zip(&cell.reach).enumerate() {
        let cols: Vec<String> = rs
            .iter()
            .enumerate()
            .map(|(ri, r)| match r {
                Ok(reach) => {
                    counts[ri] += 1;
                    let c = cell.workpiece_clearance(ri, &reach.weld.q, WorkpieceParts::ExceptTip);
                    let cl = c.map(|c| format!("{:+.0} mm", c.distance * 1e3)).unwrap_or_default();
                    format!("ok roll {:>3.0}° arm {cl}", reach.weld.roll.to_degrees())
                }
                Err(e) => format!("no: {e}"),
            })
            .collect();
        let _ = j;
        let _ = writeln!(
            s,
            "  {:<6} {:<8} {}",
            jt.id,
            jt.group.as_deref().unwrap_or("-"),
            cols.join(" | ")
        );
    }
    for (r, n) in cell.robots.iter().zip(&counts) {
        let _ = writeln!(s, "  {} reaches {n} of {} joints", r.id, cell.joints.len());
    }
    let _ = writeln!(
        s,
        "\nstraight gun moves between approach points (torch tip swept as a capsule, blocked when within d_ws of the part):"
    );
    for (ri, r) in cell.robots.iter().enumerate() {
        let (blocked, total) = blocked_straight_moves(cell, ri);
        let pct = if total > 0 { 100.0 * blocked as f64 / total as f64 } else { 0.0 };
        let _ = writeln!(s, "  {}: {blocked} of {total} pairs blocked ({pct:.0} %)", r.id);
    }
    if cell.robots.len() >= 2 {
        let _ = writeln!(s, "\nclearance at home poses:");
        for a in 0..cell.robots.len() {
            for b in a + 1..cell.robots.len() {
                let c = cell.robot_clearance(a, &cell.robots[a].home, b, &cell.robots[b].home);
                let _ = writeln!(
                    s,
                    "  {}–{}: robot {:.3} m ({} / {}), gun–gun {:.3} m (d_safe {} m)",
                    cell.robots[a].id,
                    cell.robots[b].id,
                    c.robot.distance,
                    cell.robots[a].capsules[c.robot.part1].name,
                    cell.robots[b].capsules[c.robot.part2].name,
                    c.gun.distance,
                    p.d_safe
                );
            }
        }
    }
    for (i, r) in cell.robots.iter().enumerate() {
        if let Some(c) = cell.workpiece_clearance(i, &r.home, WorkpieceParts::All) {
            let _ = writeln!(
                s,
                "  {}–workpiece at home: {:.3} m ({})",
                r.id, c.distance, r.capsules[c.part1].name
            );
        }
    }
    s
}

/// Pairs of approach points (of joints robot `r` reaches) whose straight connection brings the
/// torch tip within `d_ws` of the workpiece: `(blocked, total)`. A first measure of how much
/// obstacle avoidance a cell needs; the planner refines it with the whole gun and arm.
pub fn blocked_straight_moves(cell: &Cell, r: usize) -> (usize, usize) {
    let tip = cell.robots[r].capsules.iter().find(|c| c.tip).map_or(0.0, |c| c.radius);
    let idx: Vec<usize> = (0..cell.joints.len()).filter(|&j| cell.reach[j][r].is_ok()).collect();
    let (mut blocked, mut total) = (0, 0);
    for (k, &i) in idx.iter().enumerate() {
        for &j in &idx[k + 1..] {
            total += 1;
            let (a, b) = (cell.approach_point(i), cell.approach_point(j));
            if cell
                .workpiece
                .capsule_distance(&a, &b, tip, cell.process.d_ws)
                .is_some_and(|h| h.distance < cell.process.d_ws)
            {
                blocked += 1;
            }
        }
    }
    (blocked, total)
}
