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

/// Triangle orientation does not matter: inverted normals give the same grids.
#[test]
fn inverted_normals_give_the_same_grid() {
    let m = wall_mesh();
    let mut flipped = m.clone();
    for t in &mut flipped.triangles {
        t.swap(1, 2);
    }
    let a = VoxelGrid::build(&m, &params(0.02)).unwrap();
    let b = VoxelGrid::build(&flipped, &params(0.02)).unwrap();
    assert_eq!(a.obstacle_count(), b.obstacle_count());
    assert_eq!(a.blocked_count(), b.blocked_count());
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
    assert!(path.length >= (b - a).norm());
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
