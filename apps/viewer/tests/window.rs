//! The real-window checks: the viewer under an X server (Xvfb in CI, see
//! `tests/xvfb.sh`) renders a view to completion, saves its window and
//! exits; the image must not be blank and the part showing the render must
//! match the image of the `gridtrace render` command the viewer's panel
//! copies for that view. Views: the built-in scene, and Sponza from inside
//! its courtyard (`--eye`/`--target`, the shared ray sets' camera), which
//! must show the lit architecture.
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
    /// The `gridtrace render` arguments the panel copies for the view.
    command: Vec<String>,
}

fn gridtrace_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("GRIDTRACE_BIN") {
        return PathBuf::from(p);
    }
    // Built into the same target directory as the viewer.
    let viewer = Path::new(env!("CARGO_BIN_EXE_viewer"));
    viewer.with_file_name(format!("gridtrace{}", std::env::consts::EXE_SUFFIX))
}

/// The shared data directory (scenes and ray sets), beside the workspace.
fn shared() -> PathBuf {
    std::env::var_os("GRIDTRACE_SHARED").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
        PathBuf::from,
    )
}

/// The luminance (0..255) of each pixel of `image`.
fn luminance(image: &image::RgbImage) -> Vec<f64> {
    image
        .pixels()
        .map(|p| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
        .collect()
}

/// Mean and standard deviation.
fn spread(values: &[f64]) -> (f64, f64) {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let var = values.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / values.len() as f64;
    (mean, var.sqrt())
}

/// Runs the viewer with `args` and `--screenshot`, checks the window is
/// not blank, runs the command the viewer gives for the view and compares
/// the images. Returns the rendered image area of the window.
fn screenshot_matches_the_command(name: &str, args: &[&str]) -> image::RgbImage {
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
    let shot = dir.join(format!("{name}-window.png"));
    let _ = std::fs::remove_file(&shot);
    let status = Command::new(env!("CARGO_BIN_EXE_viewer"))
        .args(["--screenshot"])
        .arg(&shot)
        .args(["--frames", "3", "--no-overlays", "--window", "900x540"])
        .args(args)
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

    // Not blank: the window as a whole varies.
    let (_, window_spread) = spread(&luminance(&window));
    assert!(
        window_spread > MIN_LUMINANCE_SPREAD,
        "window looks blank: spread {window_spread}"
    );

    // The command the panel copies, writing our file instead of view.png.
    let cli_png = dir.join(format!("{name}-cli.png"));
    let mut command = info.command.clone();
    let o = command.iter().position(|a| a == "-o").expect("an -o flag");
    command[o + 1] = cli_png.display().to_string();
    let status = Command::new(&gridtrace)
        .args(&command)
        .arg("-q")
        .status()
        .unwrap();
    assert!(
        status.success(),
        "gridtrace {command:?} exited with {status}"
    );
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
    eprintln!(
        "{name}: window matches `gridtrace {}`: worst channel difference {worst}, {outliers} outliers",
        command.join(" ")
    );
    image::imageops::crop_imm(&window, x, y, w, h).to_image()
}

#[test]
#[ignore = "needs an X server: run apps/viewer/tests/xvfb.sh"]
fn screenshot_matches_the_cli_render() {
    screenshot_matches_the_command("cornell", &[]);
}

/// The shared ray sets' camera inside Sponza's courtyard, as the README
/// gives it.
const SPONZA_EYE: &str = "0.00724,7.37331,0.00149";
const SPONZA_TARGET: &str = "1.00724,7.37331,0.00149";

/// The share of the image that must be lit architecture: pixels that hit
/// something (not the background's near-black) and are not flat grey.
const MIN_LIT_SHARE: f64 = 0.5;

#[test]
#[ignore = "needs an X server: run apps/viewer/tests/xvfb.sh"]
fn from_inside_sponza_the_courtyard_is_lit() {
    let sponza = shared().join("scenes/sponza_dabrovic.obj");
    assert!(
        sponza.exists(),
        "{} is missing (set GRIDTRACE_SHARED to the shared data directory)",
        sponza.display()
    );
    let scene = sponza.display().to_string();
    let image = screenshot_matches_the_command(
        "sponza",
        &[
            &scene,
            "--eye",
            SPONZA_EYE,
            "--target",
            SPONZA_TARGET,
            "--fov",
            "70",
        ],
    );
    // The courtyard fills the view: most pixels are lit surfaces (brighter
    // than the background and the ambient-only shadow), and they vary:
    // columns, arches and floor, not one flat grey.
    let lum = luminance(&image);
    let lit = lum.iter().filter(|&&l| l > 40.0).count() as f64 / lum.len() as f64;
    let (mean, spread) = spread(&lum);
    assert!(
        lit >= MIN_LIT_SHARE,
        "only {:.0}% of the view is lit (mean {mean:.0})",
        lit * 100.0
    );
    assert!(
        spread > MIN_LUMINANCE_SPREAD,
        "the view is flat: spread {spread:.1}"
    );
    eprintln!(
        "sponza: {:.0}% lit, mean luminance {mean:.0}, spread {spread:.1}",
        lit * 100.0
    );
}
