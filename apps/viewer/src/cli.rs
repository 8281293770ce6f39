//! Command-line arguments of the viewer.

use std::path::PathBuf;

use clap::Parser;
use grid_build::Resolution;
use render::Aov;

/// Default window size in points: room for the side panel and a 640 × 480
/// image.
const DEFAULT_WINDOW: [f32; 2] = [980.0, 540.0];

/// Interactive viewer for gridtrace: orbit a model, watch the uniform grid
/// (Cleary & Wyvill 1988) at work.
#[derive(Parser, Debug)]
#[command(name = "viewer", version, about, long_about = None)]
pub(crate) struct Args {
    /// The scene (Wavefront OBJ with its MTL); the built-in Cornell box if omitted.
    pub(crate) scene: Option<PathBuf>,
    /// Grid resolution: auto (the paper's cost model), n or nx,ny,nz.
    #[arg(long, default_value = "auto")]
    pub(crate) resolution: Resolution,
    /// The view to start with: shaded, normal, depth, steps or tests.
    #[arg(long, default_value = "shaded")]
    pub(crate) aov: Aov,
    /// Window size in points, WIDTHxHEIGHT (default: the last run's, or 980x540).
    #[arg(long, value_parser = parse_size)]
    pub(crate) window: Option<[f32; 2]>,
    /// Render to completion, save the window's image as this PNG (and a
    /// JSON description of the view next to it), and exit.
    #[arg(long)]
    pub(crate) screenshot: Option<PathBuf>,
    /// With --screenshot: UI frames to wait after the final image is shown.
    #[arg(long, default_value_t = 3)]
    pub(crate) frames: u32,
    /// With --screenshot: click this image pixel first, X,Y, to show its ray.
    #[arg(long, value_parser = parse_pair)]
    pub(crate) pick: Option<[f32; 2]>,
    /// With --screenshot: then orbit by this drag in points, DX,DY.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub(crate) orbit: Option<[f32; 2]>,
    /// With --screenshot: hide the overlays (bounds, voxels, ray).
    #[arg(long)]
    pub(crate) no_overlays: bool,
    /// With --screenshot: fail if not done after this many seconds.
    #[arg(long, default_value_t = 300.0)]
    pub(crate) timeout: f64,
}

impl Args {
    /// The window size to open with, if one is forced.
    pub(crate) fn window_size(&self) -> Option<[f32; 2]> {
        self.window
            .or_else(|| self.screenshot.as_ref().map(|_| DEFAULT_WINDOW))
    }

    /// The default window size.
    pub(crate) fn default_window() -> [f32; 2] {
        DEFAULT_WINDOW
    }
}

/// `WIDTHxHEIGHT`.
fn parse_size(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("bad size {s:?}: expected WIDTHxHEIGHT"))?;
    let parse = |v: &str| match v.trim().parse::<f32>() {
        Ok(x) if x.is_finite() && x >= 1.0 => Ok(x),
        _ => Err(format!("bad size {s:?}: expected WIDTHxHEIGHT")),
    };
    Ok([parse(w)?, parse(h)?])
}

/// `X,Y`.
fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("bad pair {s:?}: expected X,Y"))?;
    let parse = |v: &str| match v.trim().parse::<f32>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("bad pair {s:?}: expected two numbers X,Y")),
    };
    Ok([parse(a)?, parse(b)?])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_screenshot_flags() {
        let args = Args::try_parse_from([
            "viewer",
            "m.obj",
            "--screenshot",
            "s.png",
            "--frames",
            "5",
            "--pick",
            "10,20",
            "--orbit",
            "-120,30",
            "--window",
            "800x600",
            "--resolution",
            "16",
        ])
        .unwrap();
        assert_eq!(args.scene, Some(PathBuf::from("m.obj")));
        assert_eq!(args.frames, 5);
        assert_eq!(args.pick, Some([10.0, 20.0]));
        assert_eq!(args.orbit, Some([-120.0, 30.0]));
        assert_eq!(args.window_size(), Some([800.0, 600.0]));
        assert_eq!(args.resolution, Resolution::Cubic(16));
        assert!(Args::try_parse_from(["viewer", "--window", "0x5"]).is_err());
        assert!(Args::try_parse_from(["viewer", "--pick", "1"]).is_err());
    }
}
