//! The `gridtrace` binary end to end: the protocol's files, the JSON
//! summary, baking, and one-line errors with a non-zero exit on bad input.

#![allow(clippy::unwrap_used)] // A panic is how a test reports failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use protocol::{Agreement, HitRecord, SharedDir, read_hits};

fn shared() -> SharedDir {
    SharedDir::new(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"))
}

fn gridtrace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gridtrace"))
        .args(args)
        .output()
        .expect("runs")
}

/// `gridtrace info --json ARGS`, which must succeed, as JSON.
fn info_json(args: &[&str]) -> serde_json::Value {
    let run = gridtrace(&[&["info", "--json"], args].concat());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).expect("JSON")
}

/// `gridtrace ARGS` (with `--json` among them), which must succeed, and
/// the JSON object it prints.
fn json_ok(args: &[&str]) -> serde_json::Value {
    let run = gridtrace(args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).expect("JSON")
}

/// `gridtrace trace SCENE RAYS -o OUT EXTRA..`, which must succeed; its
/// standard output.
fn trace_ok(scene: &Path, rays: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let paths = [scene, rays, out].map(|p| p.to_str().expect("UTF-8 path"));
    let args = [&["trace", paths[0], paths[1], "-o", paths[2]][..], extra].concat();
    let run = gridtrace(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    run.stdout
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gridtrace-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn hits(path: &Path) -> Vec<HitRecord> {
    read_hits(path).expect("hit file")
}

fn one_line_error(out: &Output) -> String {
    assert!(!out.status.success(), "expected failure");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    assert!(err.starts_with("gridtrace: error: "), "{err}");
    err
}

#[test]
fn trace_writes_protocol_hits_and_json() {
    let scene = shared().scene("bunny_lowres");
    let rays = shared().rays("bunny_lowres", "primary");
    let out = tmp("primary.hits");
    let run = gridtrace(&[
        "trace",
        scene.to_str().unwrap(),
        rays.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
        "--threads",
        "2",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).expect("one JSON object");
    for key in [
        "load_ms",
        "build_ms",
        "trace_ms",
        "rays",
        "mrays_per_s",
        "threads",
        "resolution",
        "references",
        "memory_bytes",
        "bytes_per_triangle",
    ] {
        assert!(json.get(key).is_some(), "missing {key}: {json}");
    }
    assert_eq!(json["rays"], 16384);
    assert_eq!(json["threads"], 2);
    assert_eq!(json["resolution"].as_array().map(Vec::len), Some(3));
    let ours = hits(&out);
    let embree = hits(&shared().embree_hits("bunny_lowres", "primary"));
    assert_eq!(ours.len(), embree.len());
    let agreement = Agreement::of(&ours, &embree);
    assert!(agreement.is_correct(), "{agreement:?}");
    // The hit file numbers triangles as the OBJ does (the grid stores them
    // in its own order): the same triangle as Embree's, but for rays
    // through an edge shared by two.
    let hits: Vec<_> = ours
        .iter()
        .zip(&embree)
        .filter(|(a, _)| !a.is_miss())
        .collect();
    let same = hits
        .iter()
        .filter(|(a, b)| a.triangle == b.triangle)
        .count();
    assert!(
        same as f64 >= 0.999 * hits.len() as f64,
        "{same} of {} the same triangle",
        hits.len()
    );
}

#[test]
fn any_hit_marks_occluded_rays() {
    let scene = shared().scene("teapot");
    let rays = shared().rays("teapot", "shadow");
    let out = tmp("shadow.hits");
    let run = gridtrace(&[
        "-q",
        "trace",
        scene.to_str().unwrap(),
        rays.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--any-hit",
        "--layout",
        "dense",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.stderr.is_empty(), "-q prints nothing");
    let embree = hits(&shared().embree_hits("teapot", "shadow"));
    let ours = hits(&out);
    // An occlusion query says only whether something is in the way.
    let same = ours
        .iter()
        .zip(&embree)
        .filter(|(a, b)| a.is_miss() == b.is_miss())
        .count();
    assert!(same as f64 >= protocol::REQUIRED_AGREEMENT * ours.len() as f64);
    assert!(
        ours.iter()
            .all(|&h| h == HitRecord::MISS || h == HitRecord::OCCLUDED)
    );
}

#[test]
fn info_and_bake() {
    let json = info_json(&[]);
    assert_eq!(json["n"], 36);
    assert!(json["mean_area"].as_f64().unwrap_or(0.0) > 0.0);
    let out = tmp("cornell.grid");
    let run = gridtrace(&[
        "-q",
        "bake",
        "-o",
        out.to_str().unwrap(),
        "--resolution",
        "8",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let grid = grid_core::Grid::from_bytes(&std::fs::read(&out).expect("written")).expect("loads");
    grid.validate().expect("valid");
    assert_eq!(grid.triangles().len(), 36);
}

/// The issue-17 triangle: `info` says the model ran in two dimensions and
/// chose one voxel (it was 4017 × 4017 × 1).
#[test]
fn info_models_a_single_triangle_as_a_sheet() {
    let obj = tmp("triangle.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let json = info_json(&[obj.to_str().unwrap()]);
    assert_eq!(json["model_dimensions"], 2);
    assert_eq!(json["resolution"], serde_json::json!([1, 1, 1]));
    let text = gridtrace(&["info", obj.to_str().unwrap()]);
    // The summary is written to stderr (stdout carries only --json).
    assert!(String::from_utf8_lossy(&text.stderr).contains("modelled in 2-D"));
}

/// A baked grid traces on the host exactly as a device would, and its hits
/// name the OBJ's triangles (the grid's own storage order never leaks out):
/// bake the bunny, trace the baked file, compare with Embree's hit file;
/// `info` reads the baked file too. Both structures.
#[test]
fn baked_grids_trace_with_the_models_triangle_numbers() {
    let scene = shared().scene("bunny_lowres");
    let rays = shared().rays("bunny_lowres", "primary");
    let embree = hits(&shared().embree_hits("bunny_lowres", "primary"));
    for structure in ["uniform", "nested"] {
        let baked = tmp(&format!("bunny-{structure}.grid"));
        let run = gridtrace(&[
            "-q",
            "bake",
            scene.to_str().unwrap(),
            "-o",
            baked.to_str().unwrap(),
            "--structure",
            structure,
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let out = tmp(&format!("baked-{structure}.hits"));
        trace_ok(&baked, &rays, &out, &["-q"]);
        let ours = hits(&out);
        assert!(Agreement::of(&ours, &embree).is_correct());
        let hit: Vec<_> = ours
            .iter()
            .zip(&embree)
            .filter(|(a, _)| !a.is_miss())
            .collect();
        let same = hit.iter().filter(|(a, b)| a.triangle == b.triangle).count();
        assert!(
            same as f64 >= 0.999 * hit.len() as f64,
            "{structure}: {same} of {} the same triangle",
            hit.len()
        );
        // The same hits as tracing the OBJ itself.
        let direct = tmp(&format!("direct-{structure}.hits"));
        trace_ok(&scene, &rays, &direct, &["-q", "--structure", structure]);
        assert_eq!(hits(&direct), ours, "{structure}");
        let json = info_json(&[baked.to_str().unwrap()]);
        assert_eq!(json["baked"], true);
        assert_eq!(json["structure"], structure);
    }
    // A file that starts like a grid but is not one is an error naming it.
    let broken = tmp("broken.grid");
    std::fs::write(&broken, b"GRIDTRC\0 not really").unwrap();
    let err = one_line_error(&gridtrace(&[
        "trace",
        broken.to_str().unwrap(),
        rays.to_str().unwrap(),
        "-o",
        tmp("x.hits").to_str().unwrap(),
    ]));
    assert!(
        err.contains("broken.grid") && err.contains("not a valid baked grid"),
        "{err}"
    );
}

#[test]
fn bad_input_is_a_one_line_error() {
    let scene = shared().scene("teapot");
    let out = tmp("bad.hits");
    // A ray file that is not a whole number of rays.
    let short = tmp("short.rays");
    std::fs::write(&short, [0u8; 33]).expect("write");
    let err = one_line_error(&gridtrace(&[
        "trace",
        scene.to_str().unwrap(),
        short.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("33 bytes"), "{err}");
    // A zero direction, named by its index.
    let zero = tmp("zero.rays");
    let mut bytes = vec![0u8; 64];
    bytes[16..20].copy_from_slice(&1.0f32.to_le_bytes());
    bytes[60..64].copy_from_slice(&f32::INFINITY.to_le_bytes());
    std::fs::write(&zero, bytes).expect("write");
    let err = one_line_error(&gridtrace(&[
        "trace",
        scene.to_str().unwrap(),
        zero.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("ray 1") && err.contains("direction"), "{err}");
    // A malformed OBJ names its line.
    let obj = tmp("bad.obj");
    std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 nan\nf 1 2 3\n").expect("write");
    let err = one_line_error(&gridtrace(&["info", obj.to_str().unwrap()]));
    assert!(err.contains("bad.obj:3"), "{err}");
    // Missing files and bad options.
    let err = one_line_error(&gridtrace(&["info", "/nonexistent/x.obj"]));
    assert!(err.contains("x.obj"), "{err}");
    // The reason once: the scene error does not repeat its source.
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert!(!gridtrace(&["info", "--resolution", "0"]).status.success());
    assert!(
        !gridtrace(&["info", "--memory-budget", "lots"])
            .status
            .success()
    );
}

/// `--calibration` takes `analyze calibrate`'s file: costlier checks make
/// `auto` choose a finer grid; a broken file is a one-line error naming it
/// and what is wrong.
#[test]
fn calibration_file_steers_auto() {
    let resolution = |extra: &[&str]| -> Vec<u64> {
        let mut args = vec!["info", "--json"];
        args.extend_from_slice(extra);
        let json = json_ok(&args);
        json["resolution"]
            .as_array()
            .expect("resolution")
            .iter()
            .map(|v| v.as_u64().expect("integer"))
            .collect()
    };
    let csv = |t_i: &str| {
        format!(
            "constant,ns,how\nt_x,10,a\nt_x_polygon,10,b\nt_i_polygon,{t_i},c\nt_i_triangle,{t_i},d\nt_r_polygon,5,e\nt_r_triangle,5,f\nt_s+t_e,80,g\nt_s+t_l,90,h\nmicro t_x,1.2,i\n"
        )
    };
    let cheap = tmp("cheap.csv");
    let dear = tmp("dear.csv");
    std::fs::write(&cheap, csv("1")).expect("write");
    std::fs::write(&dear, csv("1000")).expect("write");
    let coarse = resolution(&["--calibration", cheap.to_str().unwrap()]);
    let fine = resolution(&["--calibration", dear.to_str().unwrap()]);
    assert!(
        fine.iter().product::<u64>() > 8 * coarse.iter().product::<u64>(),
        "{coarse:?} vs {fine:?}"
    );
    let bad = tmp("bad.csv");
    std::fs::write(&bad, csv("-3")).expect("write");
    let err = one_line_error(&gridtrace(&[
        "info",
        "--calibration",
        bad.to_str().unwrap(),
    ]));
    assert!(
        err.contains("bad.csv") && err.contains("line 4") && err.contains("t_i_polygon"),
        "{err}"
    );
    std::fs::write(&bad, "constant,ns,how\nt_x,10,a\n").expect("write");
    let err = one_line_error(&gridtrace(&[
        "info",
        "--calibration",
        bad.to_str().unwrap(),
    ]));
    assert!(
        err.contains("missing") && err.contains("t_i_triangle"),
        "{err}"
    );
}

/// Without the `plots` feature, `analyze` refuses `--figures always` at
/// once, with a one-line error saying what to build; CSV-only runs need no
/// feature.
#[cfg(not(feature = "plots"))]
#[test]
fn analyze_says_when_it_cannot_draw() {
    let out = tmp("analysis");
    let err = one_line_error(&gridtrace(&[
        "analyze",
        "counts",
        "--quick",
        "--figures",
        "always",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("--features plots"), "{err}");
    assert!(!out.join("counts.csv").exists(), "nothing was run");
}

/// The README's first command: `render` with no scene writes `render.png`
/// (the built-in Cornell box) in the current directory.
#[test]
fn render_default_scene_like_the_readme() {
    let dir = tmp("readme");
    std::fs::create_dir_all(&dir).expect("dir");
    let run = Command::new(env!("CARGO_BIN_EXE_gridtrace"))
        .current_dir(&dir)
        .args(["render", "--width", "64", "--height", "48", "--json"])
        .output()
        .expect("runs");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&run.stdout).expect("JSON");
    for key in [
        "load_ms",
        "build_ms",
        "trace_ms",
        "rays",
        "mrays_per_s",
        "resolution",
        "references",
        "memory_bytes",
        "voxels_stepped_per_ray",
        "tests_per_ray",
    ] {
        assert!(json.get(key).is_some(), "missing {key}: {json}");
    }
    assert_eq!(json["primary_rays"], 64 * 48);
    let png = std::fs::read(dir.join("render.png")).expect("render.png written");
    assert_eq!(&png[1..4], b"PNG");
    // A heatmap and a bad AOV name.
    let out = tmp("steps.png");
    let run = gridtrace(&[
        "-q",
        "render",
        "--width",
        "32",
        "--height",
        "32",
        "--aov",
        "steps",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(!gridtrace(&["render", "--aov", "sparkles"]).status.success());
    let err = one_line_error(&gridtrace(&[
        "render",
        "--eye",
        "0,1,0",
        "--target",
        "0,1,0",
        "-o",
        out.to_str().unwrap(),
    ]));
    assert!(err.contains("camera"), "{err}");
}

/// `render --packets` writes the single-ray default's picture byte for
/// byte, and its summary says the counts per ray were not taken.
#[test]
fn render_with_packets_draws_the_same_picture() {
    let scene = shared().scene("bunny_lowres");
    let render = |packets: bool, out: &str| {
        let out = tmp(out);
        let mut args = vec![
            "render",
            scene.to_str().unwrap(),
            "--width",
            "61",
            "--height",
            "43",
        ];
        args.extend(["--json", "-o", out.to_str().unwrap()]);
        if packets {
            args.push("--packets");
        }
        let json = json_ok(&args);
        (std::fs::read(out).expect("png written"), json)
    };
    let (single, single_json) = render(false, "single.png");
    let (packets, packets_json) = render(true, "packets.png");
    assert!(single == packets, "the pictures differ");
    assert_eq!(single_json["rays"], packets_json["rays"]);
    assert!(
        single_json["voxels_stepped_per_ray"]
            .as_f64()
            .is_some_and(|s| s > 0.0)
    );
    assert!(
        packets_json["voxels_stepped_per_ray"].is_null(),
        "{packets_json}"
    );
}

/// Packets (`--packets`) change no hit: a coherent camera tile and the
/// shared primary rays, in file order and shuffled, give the hits of the
/// single-ray default in file order, byte for byte (and so do shadow rays
/// as any-hit queries).
#[test]
fn packets_give_the_same_hits_in_any_order() {
    let scene = shared().scene("bunny");
    let primary = protocol::read_rays(&shared().rays("bunny", "primary")).unwrap();
    // A dense tile around the first primary ray: neighbouring pixels of
    // a 64×64 crop, the coherent case packets are for.
    let eye = primary[0].origin();
    let embree = hits(&shared().embree_hits("bunny", "primary"));
    let hit_rays: Vec<usize> = (0..embree.len())
        .filter(|&i| !embree[i].is_miss())
        .collect();
    let centre = primary[hit_rays[hit_rays.len() / 2]].direction();
    let (right, up) = centre.any_orthonormal_pair();
    let scale = centre.length() * 2e-3;
    let tile: Vec<grid_core::Ray> = (0..64 * 64)
        .map(|i| {
            let (x, y) = ((i % 64) as f32 - 32.0, (i / 64) as f32 - 32.0);
            grid_core::Ray::from_origin(eye, centre + (right * x + up * y) * scale).unwrap()
        })
        .collect();
    let shadow = protocol::read_rays(&shared().rays("bunny", "shadow")).unwrap();
    for (name, rays, any_hit) in [
        ("tile", tile, false),
        ("primary", primary, false),
        ("shadow", shadow, true),
    ] {
        // An odd multiplier permutes indices modulo a power of two; other
        // lengths are shuffled by reversing.
        let n = rays.len();
        let order: Vec<usize> = if n.is_power_of_two() {
            (0..n).map(|i| i * 7919 % n).collect()
        } else {
            (0..n).rev().collect()
        };
        let shuffled: Vec<grid_core::Ray> = order.iter().map(|&i| rays[i]).collect();
        let (ordered_path, shuffled_path) = (
            tmp(&format!("{name}.rays")),
            tmp(&format!("{name}.shuffled.rays")),
        );
        protocol::write_rays(&ordered_path, &rays).unwrap();
        protocol::write_rays(&shuffled_path, &shuffled).unwrap();
        let trace = |rays: &Path, out: &str, extra: &[&str]| {
            let out = tmp(out);
            let mut args = vec!["-q"];
            if any_hit {
                args.push("--any-hit");
            }
            args.extend_from_slice(extra);
            trace_ok(&scene, rays, &out, &args);
            std::fs::read(&out).unwrap()
        };
        let single = trace(&ordered_path, &format!("{name}.single.hits"), &[]);
        let hit = single.chunks(8).filter(|r| r[..4] != [0xff; 4]).count();
        assert!(hit > n / 10, "{name}: only {hit} of {n} rays hit");
        let packets = trace(
            &ordered_path,
            &format!("{name}.packets.hits"),
            &["--packets"],
        );
        assert_eq!(packets, single, "{name}: packets in file order");
        let mixed = trace(
            &shuffled_path,
            &format!("{name}.shuffled.hits"),
            &["--packets", "--threads", "2"],
        );
        // Record k of the shuffled file is ray order[k] of the ordered one.
        let record = |bytes: &[u8], k: usize| bytes[8 * k..8 * k + 8].to_vec();
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(
                record(&mixed, k),
                record(&single, i),
                "{name}: shuffled ray {k}"
            );
        }
    }
}

/// `--f32-setup` (the device's opt-in f32 set-up) and `--counts`: the same
/// hit file as the default f64 set-up on a shared set (documented as
/// byte-identical on all 24 of them), and per-ray counts in the JSON.
#[test]
fn trace_with_the_f32_setup_and_counts() {
    let scene = shared().scene("teapot");
    let rays = shared().rays("teapot", "bounce");
    let (plain, small) = (tmp("bounce64.hits"), tmp("bounce32.hits"));
    let trace = |out: &Path, extra: &[&str]| {
        let stdout = trace_ok(&scene, &rays, out, &[&["--json"], extra].concat());
        serde_json::from_slice::<serde_json::Value>(&stdout).expect("JSON")
    };
    let json = trace(&plain, &["--counts"]);
    trace(&small, &["--f32-setup"]);
    assert_eq!(
        std::fs::read(&plain).unwrap(),
        std::fs::read(&small).unwrap()
    );
    let counts = &json["counts"];
    let tests = counts["tests"].as_f64().expect("tests per ray");
    let steps = counts["voxels_stepped"].as_f64().expect("steps per ray");
    assert!(tests > 0.1 && steps > 0.1, "{counts}");
}
