//! `weldcell plan --paths-only` and `weldcell bench paths`: the grid, the blocked pairs, ant
//! colony versus A*, and the cost model, as text.

use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

use weldcell_model::Cell;
use weldcell_model::geometry::P3;
use weldcell_model::stats::median;

use crate::costs::{CostModel, CostParams, Node, compute, grid_params};
use crate::grid::{GridError, VoxelGrid};
use crate::moves::{MovePlanner, tip_point_local};
use crate::search::{AcoParams, SearchError, aco, astar};

/// One blocked pair: the straight gun move between two approach points is not clear.
#[derive(Clone, Debug)]
pub struct PairResult {
    /// Robot index.
    pub robot: usize,
    /// Joint indices.
    pub joints: (usize, usize),
    /// Ant colony + shortcut length (m) and time (s).
    pub aco: Result<(f64, f64), SearchError>,
    /// A* + shortcut length (m) and time (s).
    pub astar: Result<(f64, f64), SearchError>,
    /// The two shortcut polylines (ACO, A*).
    pub polylines: (Vec<P3>, Vec<P3>),
    /// The ants' steps in the colony (every ant, arrived or not; 0 if it failed).
    pub aco_steps: usize,
}

/// Every blocked pair of every robot, searched by both methods.
pub fn blocked_pairs(cell: &Cell, grid: &VoxelGrid, aco_p: &AcoParams) -> Vec<PairResult> {
    let mp = MovePlanner { cell, grid, aco: *aco_p, avoidance: crate::moves::Avoidance::Aco };
    let mut out = Vec::new();
    for r in 0..cell.robots.len() {
        let check = mp.segment_check(r);
        let robot = &cell.robots[r];
        let (tip_l, _) = tip_point_local(robot);
        let idx: Vec<usize> =
            (0..cell.joints.len()).filter(|&j| cell.reach[j][r].is_ok()).collect();
        let tip_at = |j: usize| {
            let q = cell.reach[j][r].as_ref().map(|x| x.approach).unwrap_or(robot.home);
            robot.base * robot.chain.flange(&q) * tip_l
        };
        for (k, &i) in idx.iter().enumerate() {
            for &j in &idx[k + 1..] {
                let (a, b) = (tip_at(i), tip_at(j));
                if check.clear(&a, &b) {
                    continue;
                }
                let t0 = Instant::now();
                let ra = aco(grid, &check, &a, &b, aco_p);
                let ta = t0.elapsed().as_secs_f64();
                let t1 = Instant::now();
                let rs = astar(grid, &check, &a, &b);
                let ts = t1.elapsed().as_secs_f64();
                let polylines = (
                    ra.as_ref().map(|p| p.points.clone()).unwrap_or_default(),
                    rs.as_ref().map(|p| p.points.clone()).unwrap_or_default(),
                );
                let aco_steps = ra.as_ref().map_or(0, |p| p.work);
                out.push(PairResult {
                    aco_steps,
                    robot: r,
                    joints: (i, j),
                    aco: ra.map(|p| (p.length, ta)),
                    astar: rs.map(|p| (p.length, ts)),
                    polylines,
                });
            }
        }
    }
    out
}

fn grid_line(s: &mut String, grid: &VoxelGrid, gp: &crate::grid::GridParams) {
    let _ = writeln!(
        s,
        "grid: {} × {} × {} cubes of {} mm ({} cubes), {} obstacle cubes (paper's rule, {} mm), {} blocked for the gun (dilated by {:.1} mm), built in {:.1} ms",
        grid.dims[0],
        grid.dims[1],
        grid.dims[2],
        gp.cell * 1e3,
        grid.len(),
        grid.obstacle_count(),
        gp.threshold * 1e3,
        grid.blocked_count(),
        gp.dilation * 1e3,
        grid.build_seconds * 1e3
    );
}

/// The `--paths-only` report: the grid, the ant colony against A* over the blocked pairs of
/// approach points, and the cost model; writes the TCP path of every move as OBJ polylines to
/// `export` if given.
pub fn paths_only(cell: &Cell, p: &CostParams, export: Option<&Path>) -> Result<String, GridError> {
    let mut s = String::new();
    let gp = grid_params(cell, p);
    let grid = VoxelGrid::build(&cell.workpiece.mesh, &gp)?;
    grid_line(&mut s, &grid, &gp);
    aco_vs_astar(&mut s, cell, &grid, p);
    let _ = writeln!(s, "\ngun obstacle avoidance of the cost model: {:?}", p.avoidance);
    let costs = compute(cell, &grid, p);
    write_costs(&mut s, cell, &costs);
    if let Some(path) = export {
        match export_obj(cell, &costs, path) {
            Ok(n) => {
                let _ = writeln!(s, "{n} TCP paths written to {}", path.display());
            }
            Err(e) => {
                let _ = writeln!(s, "could not write {}: {e}", path.display());
            }
        }
    }
    Ok(s)
}

/// Writes every move's TCP path (one direction per pair) as OBJ polylines; returns how many.
pub fn export_obj(cell: &Cell, costs: &CostModel, path: &Path) -> std::io::Result<usize> {
    let mut obj = String::from(
        "# weldcell TCP paths of the cost model, metres, world frame; one object per move\n",
    );
    let mut v = 0usize;
    let mut n = 0usize;
    let name = |x: Node| match x {
        Node::Home => "home".to_string(),
        Node::Joint(j) => cell.joints[j].id.clone(),
    };
    for (r, rc) in costs.robots.iter().enumerate() {
        let robot = &cell.robots[r];
        for e in rc.edges.iter().filter(|e| {
            matches!((e.from, e.to), (Node::Home, _))
                || matches!((e.from, e.to), (Node::Joint(a), Node::Joint(b)) if a < b)
        }) {
            let _ = writeln!(obj, "o {}_{}_{}", rc.robot, name(e.from), name(e.to));
            for q in &e.samples {
                let t = robot.tcp(q).translation.vector;
                let _ = writeln!(obj, "v {:.6} {:.6} {:.6}", t.x, t.y, t.z);
            }
            let ids: Vec<String> = (v + 1..=v + e.samples.len()).map(|i| i.to_string()).collect();
            let _ = writeln!(obj, "l {}", ids.join(" "));
            v += e.samples.len();
            n += 1;
        }
    }
    std::fs::write(path, obj)?;
    Ok(n)
}

/// `weldcell bench paths`: grid build time over `rounds` builds, then the ant colony versus A*
/// (both + shortcutting) over every blocked pair of every robot.
pub fn bench_paths(cell: &Cell, p: &CostParams, rounds: usize) -> Result<String, GridError> {
    let mut s = String::new();
    let gp = grid_params(cell, p);
    let mut times = Vec::new();
    let mut grid = VoxelGrid::build(&cell.workpiece.mesh, &gp)?;
    for _ in 0..rounds.max(1) {
        grid = VoxelGrid::build(&cell.workpiece.mesh, &gp)?;
        times.push(grid.build_seconds * 1e3);
    }
    grid_line(&mut s, &grid, &gp);
    let (tmin, tmax) = (
        times.iter().copied().fold(f64::INFINITY, f64::min),
        times.iter().copied().fold(0.0, f64::max),
    );
    let _ = writeln!(
        s,
        "grid build over {} rounds: median {:.1} ms (min {:.1}, max {:.1})\n",
        times.len(),
        median(&mut times),
        tmin,
        tmax
    );
    aco_vs_astar(&mut s, cell, &grid, p);
    Ok(s)
}

/// The table of the ant colony versus A* (both + shortcutting) over every pair of approach
/// points whose straight gun move is blocked, per robot and over all.
fn aco_vs_astar(s: &mut String, cell: &Cell, grid: &VoxelGrid, p: &CostParams) {
    let pairs = blocked_pairs(cell, grid, &p.aco);
    let _ = writeln!(
        s,
        "ant colony ({} ants × {} iterations, seed {}) + shortcut vs A* + shortcut, over the approach-point pairs whose straight gun move is blocked:\n",
        p.aco.ants, p.aco.iterations, p.aco.seed
    );
    let _ = writeln!(
        s,
        "| robot | blocked pairs | of pairs | length ratio median | worst | ACO median ms | A* median ms | ACO / A* time | ant steps median | ns per step | failed |"
    );
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut all_ratios = Vec::new();
    let mut all_times = Vec::new();
    let mut all_atimes = Vec::new();
    let mut all_steps = Vec::new();
    let mut all_per_step = Vec::new();
    for r in 0..cell.robots.len() {
        let n = cell.reach.iter().filter(|x| x[r].is_ok()).count();
        let total = n * n.saturating_sub(1) / 2;
        let mine: Vec<&PairResult> = pairs.iter().filter(|x| x.robot == r).collect();
        let mut ratios: Vec<f64> = mine
            .iter()
            .filter_map(|x| match (&x.aco, &x.astar) {
                (Ok(a), Ok(b)) => Some(a.0 / b.0),
                _ => None,
            })
            .collect();
        let mut times: Vec<f64> =
            mine.iter().filter_map(|x| x.aco.as_ref().ok().map(|a| a.1 * 1e3)).collect();
        let mut atimes: Vec<f64> =
            mine.iter().filter_map(|x| x.astar.as_ref().ok().map(|a| a.1 * 1e3)).collect();
        let mut steps: Vec<f64> = mine.iter().map(|x| x.aco_steps as f64).collect();
        // Time per ant step, the colony's query time over its steps (shortcutting included).
        let mut per_step: Vec<f64> = mine
            .iter()
            .filter_map(|x| match &x.aco {
                Ok(a) if x.aco_steps > 0 => Some(a.1 * 1e9 / x.aco_steps as f64),
                _ => None,
            })
            .collect();
        all_ratios.extend_from_slice(&ratios);
        all_times.extend_from_slice(&times);
        all_atimes.extend_from_slice(&atimes);
        all_steps.extend_from_slice(&steps);
        all_per_step.extend_from_slice(&per_step);
        let (tm, am) = (median(&mut times), median(&mut atimes));
        let failed = mine.iter().filter(|x| x.aco.is_err() || x.astar.is_err()).count();
        let worst = ratios.iter().copied().fold(f64::NAN, f64::max);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.4} | {:.4} | {:.1} | {:.2} | {:.2} | {:.0} | {:.1} | {} |",
            cell.robots[r].id,
            mine.len(),
            total,
            median(&mut ratios),
            worst,
            tm,
            am,
            tm / am,
            median(&mut steps),
            median(&mut per_step),
            failed
        );
    }
    let worst = all_ratios.iter().copied().fold(f64::NAN, f64::max);
    let _ = writeln!(
        s,
        "| all | {} | | {:.4} | {:.4} | {:.1} | {:.2} | {:.2} | {:.0} | {:.1} | |",
        pairs.len(),
        median(&mut all_ratios),
        worst,
        median(&mut all_times),
        median(&mut all_atimes),
        median(&mut all_times) / median(&mut all_atimes),
        median(&mut all_steps),
        median(&mut all_per_step),
    );
}

/// Appends the cost model's summary.
pub fn write_costs(s: &mut String, cell: &Cell, costs: &CostModel) {
    let _ = writeln!(s, "cost model: {:.2} s", costs.seconds);
    for rc in &costs.robots {
        let n = rc.edges.len();
        let avoided = rc.edges.iter().filter(|e| e.avoided).count();
        let via = rc.edges.iter().filter(|e| e.via_points > 0).count();
        let js = rc.edges.iter().filter(|e| e.joint_space).count();
        let minc = rc.edges.iter().map(|e| e.min_clearance).fold(f64::INFINITY, f64::min);
        let _ = writeln!(
            s,
            "  {}: {n} moves (both directions), {avoided} with gun obstacle avoidance, {via} with arm via points, {js} joint-space, {} infeasible; smallest clearance {:.1} mm",
            rc.robot,
            rc.infeasible.len(),
            minc * 1e3
        );
        for e in rc.infeasible.iter().filter(|e| {
            matches!(e.from, Node::Home)
                || matches!((e.from, e.to), (Node::Joint(a), Node::Joint(b)) if a < b)
        }) {
            let name = |n: Node| match n {
                Node::Home => "home".to_string(),
                Node::Joint(j) => cell.joints[j].id.clone(),
            };
            let _ = writeln!(s, "    {}–{}: {}", name(e.from), name(e.to), e.reason);
        }
    }
}
