//! The voxel grid, the ant colony, A* and shortcutting on small meshes built in the test, with
//! exact re-checks that do not use the grid.

use weldcell_model::geometry::P3;
use weldcell_model::workpiece::{Mesh, Workpiece};
use weldcell_planner::grid::{GridError, GridParams, VoxelGrid};
use weldcell_planner::search::{AcoParams, SearchError, SegmentCheck, aco, astar, polyline_clear};

/// Appends an axis-aligned box (12 triangles, outward normals) to `m`.
fn add_box(m: &mut Mesh, lo: [f64; 3], hi: [f64; 3]) {
    let b = m.vertices.len() as u32;
    for z in [lo[2], hi[2]] {
        for y in [lo[1], hi[1]] {
            for x in [lo[0], hi[0]] {
                m.vertices.push(P3::new(x, y, z));
            }
        }
    }
    // Vertex k = x + 2y + 4z bits.
    let f: [[u32; 3]; 12] = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    for t in f {
        m.triangles.push([b + t[0], b + t[1], b + t[2]]);
    }
}

/// A floor plate with a wall across it: the straight move from one side to the other is blocked.
fn wall_mesh() -> Mesh {
    let mut m = Mesh { vertices: vec![], triangles: vec![] };
    add_box(&mut m, [-0.2, -0.15, -0.002], [0.2, 0.15, 0.0]);
    add_box(&mut m, [-0.005, -0.15, 0.0], [0.005, 0.15, 0.08]);
    m
}

fn params(dilation: f64) -> GridParams {
    GridParams { cell: 0.005, threshold: 0.006, dilation, margin: 0.1, max_cells: 64_000_000 }
}

/// The rasterised grid equals a brute-force application of the paper's rule (every cube
/// against every triangle), and of the dilated rule.
#[test]
fn grid_matches_brute_force_rule() {
    let m = wall_mesh();
    let p = params(0.02);
    let g = VoxelGrid::build(&m, &p).unwrap();
    let mut obst = 0;
    let mut blocked = 0;
    for z in 0..g.dims[2] as i32 {
        for y in 0..g.dims[1] as i32 {
            for x in 0..g.dims[0] as i32 {
                let c = g.centre([x, y, z]);
                let mut is_obst = false;
                let mut near = false;
                for t in 0..m.triangles.len() {
                    let [a, b, cc] = m.triangle(t);
                    let n = (b - a).cross(&(cc - a)).normalize();
                    let perp = (c - a).dot(&n);
                    let q = c - n * perp;
                    let e = |u: &P3, v: &P3| (v - u).cross(&(q - u)).dot(&n) >= 0.0;
                    if perp.abs() < p.threshold && e(&a, &b) && e(&b, &cc) && e(&cc, &a) {
                        is_obst = true;
                    }
                    let d = m.segment_distance_brute(&c, &c).unwrap().0.distance;
                    if d < p.threshold + p.dilation {
                        near = true;
                    }
                }
                assert_eq!(g.is_obstacle([x, y, z]), is_obst, "cube {x},{y},{z}");
                assert_eq!(g.is_blocked([x, y, z]), is_obst || near, "cube {x},{y},{z} dilated");
                obst += usize::from(is_obst);
                blocked += usize::from(is_obst || near);
            }
        }
    }
    assert_eq!(g.obstacle_count(), obst);
    assert_eq!(g.blocked_count(), blocked);
    assert!(obst > 1000 && blocked > obst);
}

/// Both grids of `a` and `b` agree cube by cube (same origin and dimensions).
fn assert_same_grids(a: &VoxelGrid, b: &VoxelGrid, what: &str) {
    assert_eq!((a.origin, a.dims), (b.origin, b.dims), "{what}");
    for_each_cube(a, |i| {
        assert_eq!(a.is_obstacle(i), b.is_obstacle(i), "{what}: obstacle cube {i:?}");
        assert_eq!(a.is_blocked(i), b.is_blocked(i), "{what}: dilated cube {i:?}");
    });
}

fn for_each_cube(g: &VoxelGrid, mut f: impl FnMut([i32; 3])) {
    for z in 0..g.dims[2] as i32 {
        for y in 0..g.dims[1] as i32 {
            for x in 0..g.dims[0] as i32 {
                f([x, y, z]);
            }
        }
    }
}

/// Triangle orientation does not matter: inverted normals (either way of reversing a
/// triangle's winding) give the same grids, cube by cube.
#[test]
fn inverted_normals_give_the_same_grid() {
    let m = wall_mesh();
    let a = VoxelGrid::build(&m, &params(0.02)).unwrap();
    for (what, flip) in [
        ("swap 1 2", (|t: &mut [u32; 3]| t.swap(1, 2)) as fn(&mut [u32; 3])),
        ("swap 0 1", |t| t.swap(0, 1)),
        ("reverse", |t| t.reverse()),
    ] {
        let mut flipped = m.clone();
        flipped.triangles.iter_mut().for_each(flip);
        let b = VoxelGrid::build(&flipped, &params(0.02)).unwrap();
        assert_same_grids(&a, &b, what);
    }
}

/// The default workpiece with holes (every 7th triangle removed) or with every 3rd triangle's
/// normal inverted: the documented behaviour of `grid` — both rules use unsigned distances
/// per triangle, so the grids do not depend on orientation or on the mesh being closed. An
/// inverted mesh gives the same grids cube by cube; a holed one gives exactly the cubes of
/// its remaining triangles (the full grid is the holed grid united with the grid of the
/// removed triangles). A* plans across both without panicking: on the inverted mesh the
/// same path as on the original, on the holed mesh a path clear of what is left.
#[test]
fn a_mesh_with_holes_or_inverted_normals_gives_the_documented_grids() {
    use weldcell_planner::costs::{CostParams, grid_params};
    use weldcell_planner::moves::{gun_clearance_radius, tip_point_local};
    let cell = weldcell_model::Cell::load_default().unwrap();
    let full = cell.workpiece.mesh.clone();
    let p = grid_params(&cell, &CostParams::default());
    let g = VoxelGrid::build(&full, &p).unwrap();
    let part = |keep: &dyn Fn(usize) -> bool| Mesh {
        vertices: full.vertices.clone(),
        triangles: (0..full.triangles.len())
            .filter(|&t| keep(t))
            .map(|t| full.triangles[t])
            .collect(),
    };
    let holed = part(&|t| t % 7 != 3);
    let removed = part(&|t| t % 7 == 3);
    assert!(removed.triangles.len() * 10 >= full.triangles.len(), "a real fraction removed");
    let gh = VoxelGrid::build(&holed, &p).unwrap();
    let gr = VoxelGrid::build(&removed, &p).unwrap();
    assert_eq!((gh.origin, gh.dims), (g.origin, g.dims));
    assert_eq!((gr.origin, gr.dims), (g.origin, g.dims));
    let mut lost = 0;
    for_each_cube(&g, |i| {
        assert_eq!(g.is_obstacle(i), gh.is_obstacle(i) || gr.is_obstacle(i), "obstacle {i:?}");
        assert_eq!(g.is_blocked(i), gh.is_blocked(i) || gr.is_blocked(i), "dilated {i:?}");
        lost += usize::from(g.is_obstacle(i) && !gh.is_obstacle(i));
    });
    assert!(lost > 0, "the holes remove obstacle cubes");
    let mut flipped = full.clone();
    for t in flipped.triangles.iter_mut().step_by(3) {
        t.swap(1, 2);
    }
    let gf = VoxelGrid::build(&flipped, &p).unwrap();
    assert_same_grids(&g, &gf, "every 3rd triangle inverted");

    // A* between two approach points of robot 1 across a rib (joints 1 and 4, a blocked pair).
    let robot = &cell.robots[0];
    let tip = |j: usize| {
        let q = cell.reach[j][0].as_ref().unwrap().approach;
        robot.base * robot.chain.flange(&q) * tip_point_local(robot).0
    };
    let (a, b) = (tip(0), tip(3));
    let radius = gun_clearance_radius(&cell, 0);
    let on = |mesh: Mesh, grid: &VoxelGrid| {
        let wp = Workpiece::new(mesh);
        let check = SegmentCheck { workpiece: &wp, radius };
        let found = astar(grid, &check, &a, &b).map(|r| r.points);
        if let Ok(pts) = &found {
            assert!(polyline_clear(&check, pts));
        }
        found
    };
    let original = on(full, &g).expect("the default cell plans this pair");
    assert_eq!(on(flipped, &gf).unwrap(), original);
    let through_holes = on(holed, &gh).unwrap();
    assert_eq!((through_holes.first(), through_holes.last()), (Some(&a), Some(&b)));
}

#[test]
fn a_grid_over_budget_is_refused_before_allocating() {
    let m = wall_mesh();
    let p = GridParams { cell: 0.0001, ..params(0.02) };
    match VoxelGrid::build(&m, &p) {
        Err(GridError::TooLarge { cells, budget, .. }) => {
            assert!(cells > budget);
            let msg = VoxelGrid::build(&m, &p).unwrap_err().to_string();
            assert!(
                msg.contains("cubes") && msg.contains("MiB") && msg.contains("budget"),
                "{msg}"
            );
        }
        other => panic!("expected TooLarge, got {other:?}"),
    }
}

struct Scene {
    wp: Workpiece,
    grid: VoxelGrid,
    radius: f64,
}

fn scene() -> Scene {
    let m = wall_mesh();
    let radius = 0.02;
    let grid = VoxelGrid::build(&m, &params(radius)).unwrap();
    Scene { wp: Workpiece::new(m), grid, radius }
}

/// Dense re-check at 1 mm against every triangle (brute force, not the grid, not the tree).
fn dense_clear(mesh: &Mesh, pts: &[P3], radius: f64) -> bool {
    pts.windows(2).all(|w| {
        let n = ((w[1] - w[0]).norm() / 0.001).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let p = w[0] + (w[1] - w[0]) * (k as f64 / n as f64);
            mesh.segment_distance_brute(&p, &p).unwrap().0.distance >= radius - 1e-12
        })
    })
}

/// A lower bound on the length of any path from `a` (x < 0) to `b` (x > 0) that keeps
/// `radius` from `wall_mesh`'s wall (|x| ≤ 5 mm, |y| ≤ 0.15, 0 ≤ z ≤ 0.08): it crosses x = 0 at a
/// point p with z ≥ 0.08 + radius, z ≤ −radius or |y| ≥ 0.15 (elsewhere on that plane the
/// wall is nearer than `radius`), so it is at least |a − p| + |p − b| for the best such p. With
/// p on x = 0 and one more coordinate fixed at v, the best is sqrt((hₐ + h_b)² + Δ²), h the
/// distance of each end to the line {x = 0, coordinate = v} and Δ the ends' difference along
/// the free coordinate (unfold the two triangles into one plane).
fn crossing_bound(a: &P3, b: &P3, radius: f64) -> f64 {
    assert!(a.x < 0.0 && b.x > 0.0);
    let via = |k: usize, v: f64| {
        let free = 3 - k; // k is 1 (y) or 2 (z); the free coordinate is the other.
        let h = |p: &P3| p.x.hypot(p[k] - v);
        (h(a) + h(b)).hypot(b[free] - a[free])
    };
    // Beyond each bound the ends (inside it) are farther still: the nearest p is on it.
    [via(2, 0.08 + radius), via(2, -radius), via(1, 0.15), via(1, -0.15)]
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_colony_goes_over_the_wall_and_its_path_is_clear() {
    let s = scene();
    let check = SegmentCheck { workpiece: &s.wp, radius: s.radius };
    let (a, b) = (P3::new(-0.08, 0.0, 0.03), P3::new(0.08, 0.02, 0.03));
    assert!(!check.clear(&a, &b), "the wall blocks the straight move");
    let p = AcoParams { seed: 7, ..AcoParams::default() };
    let path = aco(&s.grid, &check, &a, &b, &p).unwrap();
    assert_eq!(path.points.first(), Some(&a));
    assert_eq!(path.points.last(), Some(&b));
    assert!(polyline_clear(&check, &path.points));
    assert!(dense_clear(&s.wp.mesh, &path.points, s.radius));
    // Over the wall: some point rises above the wall top plus the clearance.
    assert!(path.points.iter().any(|q| q.z >= 0.08 + s.radius - 1e-9));
    let reference = astar(&s.grid, &check, &a, &b).unwrap();
    assert!(dense_clear(&s.wp.mesh, &reference.points, s.radius));
    // The lengths are the polylines' own, and at least the shortest way that crosses the
    // wall's plane x = 0 where the clearance allows it (see `crossing_bound`): more than the
    // straight line, which passes through the wall.
    for (what, q) in [("aco", &path), ("A*", &reference)] {
        let sum: f64 = q.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        assert!((q.length - sum).abs() <= 1e-12, "{what}: {} vs polyline {sum}", q.length);
        assert!(q.length >= crossing_bound(&a, &b, s.radius) - 1e-12, "{what}: {}", q.length);
    }
    assert!(crossing_bound(&a, &b, s.radius) > (b - a).norm() + 0.02);
    assert!(
        path.length <= reference.length * 1.10,
        "aco {} vs A* {}",
        path.length,
        reference.length
    );
    assert!(path.raw_length >= path.length - 1e-12);
    // Reproducible by seed, and the same on one thread as on three.
    let again = aco(&s.grid, &check, &a, &b, &p).unwrap();
    assert_eq!(again.points, path.points);
    for threads in [1, 3] {
        let other = aco(&s.grid, &check, &a, &b, &AcoParams { threads, ..p }).unwrap();
        assert_eq!(other.points, path.points, "{threads} threads");
        assert_eq!(other.work, path.work, "{threads} threads");
    }
    // Another seed is another colony (its walks differ), still a clear path.
    let seeded = aco(&s.grid, &check, &a, &b, &AcoParams { seed: 8, ..p }).unwrap();
    assert_ne!(seeded.work, path.work);
    assert!(dense_clear(&s.wp.mesh, &seeded.points, s.radius));
}

#[test]
fn a_start_inside_an_obstacle_is_refused() {
    let s = scene();
    let check = SegmentCheck { workpiece: &s.wp, radius: s.radius };
    let inside = P3::new(0.0, 0.0, 0.04);
    let goal = P3::new(0.08, 0.0, 0.03);
    let p = AcoParams::default();
    assert!(matches!(aco(&s.grid, &check, &inside, &goal, &p), Err(SearchError::StartBlocked(..))));
    assert!(matches!(astar(&s.grid, &check, &goal, &inside), Err(SearchError::GoalBlocked(..))));
    let outside = P3::new(5.0, 0.0, 0.0);
    assert!(matches!(astar(&s.grid, &check, &outside, &goal), Err(SearchError::OutsideGrid(..))));
}

#[test]
fn an_enclosed_goal_has_no_path() {
    // A closed box (a cage of six plates) around the goal.
    let mut m = wall_mesh();
    let (c, h, t) = ([0.1, 0.0, 0.05], 0.04, 0.002);
    for k in 0..3 {
        for s in [-1.0, 1.0] {
            let mut lo = [c[0] - h, c[1] - h, c[2] - h];
            let mut hi = [c[0] + h, c[1] + h, c[2] + h];
            if s < 0.0 {
                hi[k] = lo[k] + t;
            } else {
                lo[k] = hi[k] - t;
            }
            add_box(&mut m, lo, hi);
        }
    }
    let radius = 0.01;
    let grid = VoxelGrid::build(&m, &params(radius)).unwrap();
    let wp = Workpiece::new(m);
    let check = SegmentCheck { workpiece: &wp, radius };
    let (a, goal) = (P3::new(-0.1, 0.0, 0.03), P3::new(0.1, 0.0, 0.05));
    assert_eq!(astar(&grid, &check, &a, &goal).unwrap_err(), SearchError::NoPath);
    let p = AcoParams { iterations: 3, ants: 5, ..AcoParams::default() };
    assert_eq!(aco(&grid, &check, &a, &goal, &p).unwrap_err(), SearchError::NoPath);
}
