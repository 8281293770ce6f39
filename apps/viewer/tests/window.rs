//! The real-window check: the viewer under an X server (Xvfb in CI, see
//! `tests/xvfb.sh`) renders the built-in scene to completion, saves its
//! window and exits; the image must not be blank and the part showing the
//! render must match `gridtrace render` of the same view.
//!
//! Needs a display, so it is `#[ignore]`d in a plain `cargo test` (listed
//! as ignored, not skipped silently); `tests/xvfb.sh` runs it with
//! `--ignored` under Xvfb after building the `gridtrace` binary.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

/// Per channel, how far a window pixel may be from the CLI's: the texture
/// goes through the GL pipeline's sRGB conversions, which may round by one.
const CHANNEL_TOLERANCE: u8 = 2;

/// The share of pixels allowed beyond [`CHANNEL_TOLERANCE`] (none are
/// expected; this leaves room for a driver's edge-of-image rounding).
const MAX_OUTLIER_FRACTION: f64 = 0.001;

/// The smallest standard deviation of the image's luminance (0..255) that
/// counts as "not blank": the Cornell box has walls from black to white.
const MIN_LUMINANCE_SPREAD: f64 = 10.0;

#[derive(Deserialize)]
struct Info {
    window: [u32; 2],
    image_rect: [u32; 4],
    eye: [f32; 3],
    target: [f32; 3],
    up: [f32; 3],
    fov: f32,
    aov: String,
    max_depth: u32,
    shadows: bool,
    reflections: bool,
    refraction: bool,
    resolution: [u32; 3],
}

fn gridtrace_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("GRIDTRACE_BIN") {
        return PathBuf::from(p);
    }
    // Built into the same target directory as the viewer.
    let viewer = Path::new(env!("CARGO_BIN_EXE_viewer"));
    viewer.with_file_name(format!("gridtrace{}", std::env::consts::EXE_SUFFIX))
}

fn vec3(v: [f32; 3]) -> String {
    format!("{},{},{}", v[0], v[1], v[2])
}

#[test]
#[ignore = "needs an X server: run apps/viewer/tests/xvfb.sh"]
fn screenshot_matches_the_cli_render() {
    assert!(
        std::env::var_os("DISPLAY").is_some(),
        "no DISPLAY: run apps/viewer/tests/xvfb.sh, which starts Xvfb"
    );
    let gridtrace = gridtrace_binary();
    assert!(
        gridtrace.exists(),
        "{} is missing: `cargo build -p gridtrace` first (xvfb.sh does)",
        gridtrace.display()
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("viewer-window");
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("window.png");
    let _ = std::fs::remove_file(&shot);
    let status = Command::new(env!("CARGO_BIN_EXE_viewer"))
        .args(["--screenshot"])
        .arg(&shot)
        .args(["--frames", "3", "--no-overlays", "--window", "900x540"])
        .status()
        .unwrap();
    assert!(status.success(), "viewer exited with {status}");
    let info: Info =
        serde_json::from_str(&std::fs::read_to_string(shot.with_extension("json")).unwrap())
            .unwrap();
    let window = image::open(&shot).unwrap().to_rgb8();
    assert_eq!([window.width(), window.height()], info.window);
    let [x, y, w, h] = info.image_rect;
    assert!(w >= 320 && h >= 240, "image area {w}x{h}");
    assert!(x > 0, "the side panel is left of the image");

    // Not blank: the window as a whole and the image area vary.
    let lum: Vec<f64> = window
        .pixels()
        .map(|p| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let spread = (lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lum.len() as f64).sqrt();
    assert!(
        spread > MIN_LUMINANCE_SPREAD,
        "window looks blank: spread {spread}"
    );

    // The same view through the CLI.
    let cli_png = dir.join("cli.png");
    let mut cli = Command::new(&gridtrace);
    cli.arg("render")
        .arg("-q")
        .arg("-o")
        .arg(&cli_png)
        .args(["--width", &w.to_string(), "--height", &h.to_string()])
        .args(["--eye", &vec3(info.eye), "--target", &vec3(info.target)])
        .args(["--up", &vec3(info.up), "--fov", &info.fov.to_string()])
        .args([
            "--aov",
            &info.aov,
            "--max-depth",
            &info.max_depth.to_string(),
        ])
        .args([
            "--resolution",
            &format!(
                "{},{},{}",
                info.resolution[0], info.resolution[1], info.resolution[2]
            ),
        ]);
    for (on, flag) in [
        (info.shadows, "--no-shadows"),
        (info.reflections, "--no-reflections"),
        (info.refraction, "--no-refraction"),
    ] {
        if !on {
            cli.arg(flag);
        }
    }
    let status = cli.status().unwrap();
    assert!(status.success(), "gridtrace render exited with {status}");
    let reference = image::open(&cli_png).unwrap().to_rgb8();
    assert_eq!([reference.width(), reference.height()], [w, h]);

    let mut outliers = 0usize;
    let mut worst = 0u8;
    for j in 0..h {
        for i in 0..w {
            let a = window.get_pixel(x + i, y + j);
            let b = reference.get_pixel(i, j);
            let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
            worst = worst.max(d);
            if d > CHANNEL_TOLERANCE {
                outliers += 1;
            }
        }
    }
    let fraction = outliers as f64 / f64::from(w * h);
    assert!(
        fraction <= MAX_OUTLIER_FRACTION,
        "{outliers} of {} pixels differ by more than {CHANNEL_TOLERANCE} (worst {worst}); see {} and {}",
        w * h,
        shot.display(),
        cli_png.display()
    );
    eprintln!("window matches the CLI: worst channel difference {worst}, {outliers} outliers");
}
