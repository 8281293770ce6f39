//! Command-line arguments of the viewer.

use std::path::PathBuf;

use clap::Parser;
use grid_build::Resolution;
use render::Aov;
use scene::StructureChoice;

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
    /// Grid resolution: auto (the paper's cost model), n or nx,ny,nz (a
    /// nested grid's top level).
    #[arg(long, default_value = "auto")]
    pub(crate) resolution: Resolution,
    /// Grid structure, as `gridtrace --structure`: auto (nested for scenes
    /// of 32768 primitives and more, where it measured faster; uniform
    /// below), uniform (the paper's grid) or nested (a coarser top level
    /// whose voxels the cost model cuts into sub-grids).
    #[arg(long, default_value = "auto")]
    pub(crate) structure: StructureChoice,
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
    /// Camera position, x,y,z, as `gridtrace render --eye` (default: where
    /// the scene opens).
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub(crate) eye: Option<[f32; 3]>,
    /// Point looked at, x,y,z, as `gridtrace render --target`.
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub(crate) target: Option<[f32; 3]>,
    /// Up direction, x,y,z (default +y), as `gridtrace render --up`.
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub(crate) up: Option<[f32; 3]>,
    /// Vertical field of view in degrees, as `gridtrace render --fov`.
    #[arg(long, value_parser = scene::parse_fov)]
    pub(crate) fov: Option<f32>,
    /// Render N full frames of an orbit in the window, print
    /// {"frames", "seconds", "fps", ...} as JSON on stdout, and exit.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) benchmark: Option<u32>,
}

impl Args {
    /// The camera given by --eye, --target, --up and --fov.
    pub(crate) fn camera(&self) -> scene::CameraArgs {
        scene::CameraArgs {
            eye: self.eye,
            target: self.target,
            up: self.up,
            fov: self.fov,
        }
    }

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
            "--structure",
            "nested",
        ])
        .unwrap();
        assert_eq!(args.scene, Some(PathBuf::from("m.obj")));
        assert_eq!(args.frames, 5);
        assert_eq!(args.pick, Some([10.0, 20.0]));
        assert_eq!(args.orbit, Some([-120.0, 30.0]));
        assert_eq!(args.window_size(), Some([800.0, 600.0]));
        assert_eq!(args.resolution, Resolution::Cubic(16));
        assert_eq!(args.structure, StructureChoice::Nested);
        let default = Args::try_parse_from(["viewer"]).unwrap();
        assert_eq!(default.structure, StructureChoice::Auto);
        assert!(Args::try_parse_from(["viewer", "--structure", "tree"]).is_err());
        assert!(Args::try_parse_from(["viewer", "--window", "0x5"]).is_err());
        assert!(Args::try_parse_from(["viewer", "--pick", "1"]).is_err());
    }

    #[test]
    fn parses_a_camera_as_gridtrace_render_does() {
        let args = Args::try_parse_from([
            "viewer",
            "--eye",
            "-0.5,7.25,0",
            "--target",
            "1,7.25,0",
            "--fov",
            "70",
            "--benchmark",
            "20",
        ])
        .unwrap();
        let c = args.camera();
        assert_eq!(c.eye, Some([-0.5, 7.25, 0.0]));
        assert_eq!(c.target, Some([1.0, 7.25, 0.0]));
        assert_eq!((c.up, c.fov), (None, Some(70.0)));
        assert_eq!(args.benchmark, Some(20));
        assert!(Args::try_parse_from(["viewer", "--fov", "180"]).is_err());
        assert!(Args::try_parse_from(["viewer", "--benchmark", "0"]).is_err());
    }
}
