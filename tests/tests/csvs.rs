//! The committed CSVs of docs/analysis that are deterministic (counts and
//! the model, no timing) are what the current code produces, so that they
//! cannot go stale again (issue 17: `counts.csv` predated the polygon fix
//! of a531db7). Each is regenerated here with the rays the report's
//! commands use and compared byte for byte:
//! - `sheet.csv`, `fig10_terms.csv`, `slopes.csv` and `rules.csv` in full;
//! - `optimum.csv`'s synthetic rows (its shared-scene rows load the eight
//!   shared meshes, the dragon's 871k triangles among them: too slow for
//!   `cargo test`);
//! - `counts.csv` on a representative subset: the squares and the spider's
//!   web at n = 8 and 16, beam and inside rays (72 of its 260 rows; the
//!   whole file, with 100,000 dots and n up to 128, takes over a minute in
//!   release). `gridtrace analyze counts --out docs/analysis` regenerates
//!   all of it.
//!
//! - the mechanism experiments' deterministic files (issue 17): `step.csv`
//!   and `hash.csv` in full, `signatures.csv`'s rows of the four small
//!   shared scenes (the other four load up to 871k triangles).
//!
//! - the experiments of issue 17's last parts: `three.csv` and `edges.csv`
//!   in full (edges: every count, and that both tracers found the same
//!   hit on every ray), `threads.csv`'s rows of the two small scenes.
//!
//! - `shell.csv`'s rows at N = 10⁴ (the counted ρ and hits, and (16)'s
//!   three predictions, the generator's shell among them).
//!
//! - `examples_points.csv`'s model columns (n_model, ns_pred, t0_pred),
//!   from the committed `calibration.csv` and the scenes; its other
//!   columns are timed.
//!
//! Timed CSVs (fig10, fig11, fig12, examples, polygons, auto, calibration,
//! and `*_cost.csv`) are not checked: their numbers are measurements of a
//! machine, and their instruction counts need valgrind and a release build.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use analysis::{
    COUNTS_HEADER, EDGES_HEADER, Experiment, HASH_HEADER, Options, RULES_HEADER, SHELL_HEADER,
    SIGNATURES_HEADER, STEP_HEADER, THREADS_HEADER, THREE_HEADER, counts_rows, edges_csv,
    examples_model_rows, hash_csv, sheet_csv, shell_rows, signatures_rows, step_csv, threads_rows,
    three_csv,
};

/// Rays per set of the committed files: `gridtrace analyze`'s default.
const RAYS: usize = 16_384;

fn docs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/analysis")
}

fn committed(name: &str) -> String {
    std::fs::read_to_string(docs().join(name)).unwrap()
}

/// Runs `experiment` into a fresh directory holding copies of `inputs`
/// (the committed files it reads back), without the shared scenes.
fn run(experiment: Experiment, inputs: &[&str], tag: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("gridtrace-csvs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    for name in inputs {
        std::fs::copy(docs().join(name), out.join(name)).unwrap();
    }
    let options = Options {
        out: out.clone(),
        shared: PathBuf::from("/nonexistent/shared"),
        rays: RAYS,
        repeats: 1,
        quick: false,
        figures: false,
    };
    analysis::run(experiment, &options, &|_| {}).unwrap();
    out
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap()
}

#[test]
fn sheet_csv_is_current() {
    assert_eq!(sheet_csv(RAYS).unwrap(), committed("sheet.csv"));
}

#[test]
fn model_csvs_are_current() {
    let inputs = ["calibration.csv", "fig10.csv", "fig11.csv"];
    let terms = run(Experiment::Terms, &inputs, "terms");
    assert_eq!(
        read(&terms, "fig10_terms.csv"),
        committed("fig10_terms.csv")
    );
    let optimum = run(Experiment::Optimum, &inputs, "optimum");
    assert_eq!(read(&optimum, "slopes.csv"), committed("slopes.csv"));
    let synthetic = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.starts_with("squares") || l.contains(" squares,"))
            .map(str::to_owned)
            .collect()
    };
    let ours = synthetic(&read(&optimum, "optimum.csv"));
    assert_eq!(ours.len(), 14);
    assert_eq!(ours, synthetic(&committed("optimum.csv")));
    let _ = std::fs::remove_dir_all(terms);
    let _ = std::fs::remove_dir_all(optimum);
}

/// `rules.csv` follows from the committed sweep of `auto` and the scenes'
/// boxes (`bounds.csv`): regenerated without the meshes, all 24 rows.
#[test]
fn rules_csv_is_current() {
    let inputs = ["auto.csv", "auto_sweep.csv", "bounds.csv"];
    let rules = run(Experiment::Rules, &inputs, "rules");
    let ours = read(&rules, "rules.csv");
    assert!(ours.starts_with(RULES_HEADER));
    assert_eq!(ours.lines().count(), 1 + 3 * 8);
    assert_eq!(ours, committed("rules.csv"));
    let _ = std::fs::remove_dir_all(rules);
}

#[test]
fn counts_csv_is_current_on_a_subset() {
    let keep = |scene: &str, _: &str, n: u32| scene != "dots" && n <= 16;
    let ours = counts_rows(RAYS, &keep).unwrap();
    let all = committed("counts.csv");
    assert!(all.starts_with(COUNTS_HEADER));
    // The committed rows of the same scenes, ray sets and n, in order.
    let theirs: Vec<&str> = all
        .lines()
        .skip(1)
        .filter(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep(f[0], f[1], f[2].parse().unwrap())
        })
        .collect();
    let ours: Vec<&str> = ours.lines().collect();
    assert_eq!(ours.len(), 72);
    assert_eq!(ours, theirs);
}

/// Both walks' steps, and the rays on which the float walk visits exactly
/// grid-core's voxels.
#[test]
fn step_csv_is_current() {
    let ours = step_csv().unwrap();
    assert!(ours.starts_with(STEP_HEADER));
    assert_eq!(ours, committed("step.csv"));
}

/// Probes per lookup for both hashes and every load factor swept.
#[test]
fn hash_csv_is_current() {
    let ours = hash_csv().unwrap();
    assert!(ours.starts_with(HASH_HEADER));
    assert_eq!(ours, committed("hash.csv"));
}

/// Tests with the signatures on and off, and the hits compared, on the
/// small shared scenes.
#[test]
fn signatures_csv_is_current_on_the_small_scenes() {
    let small = [
        "CornellBox-Original",
        "CornellBox-Water",
        "bunny_lowres",
        "teapot",
    ];
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    let ours = signatures_rows(&shared, &small).unwrap();
    assert_rows_current("signatures.csv", SIGNATURES_HEADER, &small, &ours);
}

/// That `ours`, the rows of the `scenes` regenerated, are the committed
/// `file`'s rows for them (which has `header`), each ending in `true`
/// (the experiment's own check of its hits).
fn assert_rows_current(file: &str, header: &str, scenes: &[&str], ours: &str) {
    let all = committed(file);
    assert!(all.starts_with(header));
    let theirs: Vec<&str> = all
        .lines()
        .filter(|l| scenes.iter().any(|s| l.starts_with(&format!("{s},"))))
        .collect();
    assert_eq!(ours.lines().collect::<Vec<_>>(), theirs);
    assert!(theirs.iter().all(|l| l.ends_with(",true")));
}

/// The voxels a ray meets its struck square in, n·side up to 32, and the
/// infinite plane's limit.
#[test]
fn three_csv_is_current() {
    let ours = three_csv(&["beam", "inside"]).unwrap();
    assert!(ours.starts_with(THREE_HEADER));
    assert_eq!(ours, committed("three.csv"));
}

/// Edge tests of grid-core's subsets and of the all-edges baseline, and
/// the hits of both compared on every ray (the last field: 0 rays differ).
#[test]
fn edges_csv_is_current() {
    let ours = edges_csv(&|_, _| true).unwrap();
    assert!(ours.starts_with(EDGES_HEADER));
    assert_eq!(ours.lines().count(), 1 + 2 * 7 * 3);
    assert!(ours.lines().skip(1).all(|l| l.ends_with(",0")), "{ours}");
    assert_eq!(ours, committed("edges.csv"));
}

/// Counts per ray and the hits of 1 and 2 threads compared, on the two
/// small scenes of `threads.csv`.
#[test]
fn threads_csv_is_current_on_the_small_scenes() {
    let small = ["CornellBox-Water", "teapot"];
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    let ours = threads_rows(&shared, &small).unwrap();
    assert_rows_current("threads.csv", THREADS_HEADER, &small, &ours);
}

/// (16)'s ray length against the counts with the generator's shell
/// accounted for: the rows at N = 10⁴ (the other sizes take a minute).
#[test]
fn shell_csv_is_current_at_ten_thousand() {
    let ours = shell_rows(RAYS, &[10_000]).unwrap();
    let all = committed("shell.csv");
    assert!(all.starts_with(SHELL_HEADER));
    let theirs: Vec<&str> = all.lines().filter(|l| l.contains(",10000,")).collect();
    assert_eq!(theirs.len(), 2);
    assert_eq!(ours.lines().collect::<Vec<_>>(), theirs);
}

/// The model's columns of `examples_points.csv` (family, N, n_model,
/// ns_pred, t0_pred: no timing) from the committed calibration.
#[test]
fn examples_points_model_columns_are_current() {
    let cal = grid_build::Calibration::read(&docs().join("calibration.csv")).unwrap();
    let ours = examples_model_rows(&cal, RAYS);
    let all = committed("examples_points.csv");
    // The file groups the rows by family; the sweep goes by N.
    let mut ours: Vec<&str> = ours.lines().collect();
    ours.sort_unstable();
    let mut theirs: Vec<String> = all
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [f[0], f[1], f[2], f[8], f[9]].join(",")
        })
        .collect();
    theirs.sort_unstable();
    assert_eq!(theirs.len(), 12);
    assert_eq!(ours, theirs);
}
