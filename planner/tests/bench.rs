//! `weldcell bench planner` as a library call: tables, plots and its input errors, on a
//! generated instance (no `../shared` needed); the min-max multiple TSP mode (`--salesmen`).

use std::path::PathBuf;

use weldcell_planner::tsp::bench::{BenchError, LsMode, Options, run};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("weldcell-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_circle(dir: &std::path::Path, name: &str, n: usize) -> PathBuf {
    let mut s = format!(
        "NAME : {name}\nTYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
    );
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        s += &format!("{} {:.3} {:.3}\n", k + 1, 500.0 * a.cos(), 500.0 * a.sin());
    }
    s += "EOF\n";
    let p = dir.join(format!("{name}.tsp"));
    std::fs::write(&p, s).unwrap();
    p
}

fn small(dir: &std::path::Path, files: Vec<PathBuf>) -> Options {
    Options {
        runs: 2,
        pop: 10,
        iters: 5,
        seed: 3,
        local_search: LsMode::Both,
        out: dir.join("plots"),
        files,
        threads: 2,
        progress: false,
        salesmen: Vec::new(),
    }
}

#[test]
fn bench_prints_tables_and_writes_plots() {
    let dir = temp_dir("ok");
    let f = write_circle(&dir, "circle12", 12);
    let text = run(&small(&dir, vec![f])).unwrap();
    for needle in [
        "### Local search off",
        "### Local search on",
        "| circle12 | GC-PSO |",
        "| circle12 | GC-PSO (edge sets) |",
        "| circle12 | edge sets (variant) |",
        "| circle12 | swap sequences |",
        "| circle12 | GAPSO |",
        "| circle12 | 2-opt+Or-opt restarts |",
        "### Two salesmen",
        "CPU time",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    assert!(!text.contains("invalid tour"), "{text}");
    for mode in ["on", "off"] {
        let svg = dir.join(format!("plots/convergence-circle12-ls-{mode}.svg"));
        let body = std::fs::read_to_string(&svg).unwrap();
        assert!(body.starts_with("<svg") && body.contains("GC-PSO"), "{}", svg.display());
        assert!(body.contains("GC-PSO (edge sets)"), "{}", svg.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_input_errors_are_bad_input() {
    let dir = temp_dir("bad");
    let e = run(&small(&dir, vec![dir.join("missing.tsp")])).unwrap_err();
    assert!(matches!(e, BenchError::Instance(_)) && e.is_bad_input(), "{e}");
    assert!(e.to_string().contains("missing.tsp"), "{e}");
    let f = write_circle(&dir, "c5", 5);
    let e = run(&Options { runs: 0, ..small(&dir, vec![f.clone()]) }).unwrap_err();
    assert!(matches!(e, BenchError::BadOption(_)) && e.is_bad_input(), "{e}");
    let e = run(&Options { pop: 1, ..small(&dir, vec![f]) }).unwrap_err();
    assert!(matches!(e, BenchError::BadOption(_)), "{e}");
    // No files and (from the package directory of a clone) no ../shared/benchmarks/tsplib.
    if !std::path::Path::new(weldcell_planner::tsp::bench::DEFAULT_DIR).exists() {
        let e = run(&small(&dir, Vec::new())).unwrap_err();
        assert!(matches!(e, BenchError::NoInstances { .. }) && e.is_bad_input(), "{e}");
        assert!(e.to_string().contains("shared/benchmarks/tsplib"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn salesmen_mode_prints_one_row_per_instance_and_m() {
    let dir = temp_dir("mtsp");
    let f = write_circle(&dir, "circle12", 12);
    let opts = Options { salesmen: vec![1, 2, 3], ..small(&dir, vec![f]) };
    let text = run(&opts).unwrap();
    for needle in [
        "### Min-max multiple TSP",
        "| instance | m | best known¹ |",
        "| circle12 | 1 | — |",
        "| circle12 | 2 | — |",
        "| circle12 | 3 | — |",
        "CPU time",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    assert!(!text.contains("Local search") && !text.contains("invalid"), "{text}");
    assert!(!dir.join("plots").exists());
    assert_eq!(weldcell_planner::tsp::bench::mtsp::known_mtsp("eil76", 5), Some(143.38));
    assert_eq!(weldcell_planner::tsp::bench::mtsp::known_mtsp("eil76", 4), None);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn salesmen_out_of_range_are_refused_naming_the_flag() {
    let dir = temp_dir("mtsp-bad");
    let f = write_circle(&dir, "c5", 5);
    for m in [vec![0], vec![2, 17], vec![5], vec![7]] {
        let e = run(&Options { salesmen: m.clone(), ..small(&dir, vec![f.clone()]) }).unwrap_err();
        assert!(matches!(e, BenchError::BadOption(_)) && e.is_bad_input(), "{m:?}: {e}");
        assert!(e.to_string().contains("--salesmen"), "{e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
