//! The `gridtrace render` command line that renders what the viewer shows:
//! the same scene, camera, image size, view and ray toggles, exposure, grid
//! structure and resolution (a nested grid's top level, from which the
//! build cuts the same sub-grids), so a view found interactively can be rendered
//! headless (the panel's "Copy command" button).
//!
//! Not from the paper. Invariant: the command's image equals the viewer's
//! final frame of that view (checked by `tests/window.rs` under Xvfb): the
//! camera goes through `scene::CameraArgs`, which writes floats so that
//! `gridtrace render` reads back the same bits. A light moved in the panel
//! is not part of it (`gridtrace render` has no flag for it).

use std::path::Path;

use grid_core::Structure;
use render::RenderSettings;
use scene::{Camera, CameraArgs};

/// The arguments after `gridtrace` (starting with `render`) for rendering
/// `scene` (`None`: the built-in one) through `camera` with `settings`
/// (its width and height the image's) on a grid of `structure` and
/// `resolution`, into `output`.
pub(crate) fn render_args(
    scene: Option<&Path>,
    camera: &Camera,
    settings: &RenderSettings,
    structure: Structure,
    resolution: [u32; 3],
    output: &str,
) -> Vec<String> {
    let mut args = vec!["render".to_owned()];
    if let Some(path) = scene {
        args.push(path.display().to_string());
    }
    let s = settings;
    let [nx, ny, nz] = resolution;
    for (flag, value) in [
        ("--width", s.width.to_string()),
        ("--height", s.height.to_string()),
    ] {
        args.push(flag.to_owned());
        args.push(value);
    }
    args.extend(CameraArgs::of(camera).to_flags());
    for (flag, value) in [
        ("--aov", s.aov.name().to_owned()),
        ("--max-depth", s.max_depth.to_string()),
        ("--exposure", s.exposure.to_string()),
        ("--structure", structure.name().to_owned()),
        ("--resolution", format!("{nx},{ny},{nz}")),
        ("-o", output.to_owned()),
    ] {
        args.push(flag.to_owned());
        args.push(value);
    }
    for (on, flag) in [
        (s.shadows, "--no-shadows"),
        (s.reflections, "--no-reflections"),
        (s.refraction, "--no-refraction"),
    ] {
        if !on {
            args.push(flag.to_owned());
        }
    }
    if s.packets {
        args.push("--packets".to_owned());
    }
    args
}

/// `gridtrace` and `args` as one line for a POSIX shell: arguments with
/// anything but safe characters are put in single quotes.
pub(crate) fn shell_line(args: &[String]) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "-_.,/=+:@%".contains(c);
    let mut line = String::from("gridtrace");
    for a in args {
        line.push(' ');
        if !a.is_empty() && a.chars().all(safe) {
            line.push_str(a);
        } else {
            line.push('\'');
            line.push_str(&a.replace('\'', r"'\''"));
            line.push('\'');
        }
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use render::Aov;

    #[test]
    fn the_command_names_the_whole_view() {
        let settings = RenderSettings {
            width: 570,
            height: 540,
            aov: Aov::Normal,
            shadows: false,
            exposure: 1.5,
            ..RenderSettings::default()
        };
        let camera = scene::default_camera();
        let args = render_args(
            Some(Path::new("my scenes/room.obj")),
            &camera,
            &settings,
            Structure::Nested,
            [8, 9, 10],
            "view.png",
        );
        let line = shell_line(&args);
        assert_eq!(
            line,
            "gridtrace render 'my scenes/room.obj' --width 570 --height 540 \
             --eye 0,1,3.9 --target 0,1,0 --up 0,1,0 --fov 39 --aov normal --max-depth 5 \
             --exposure 1.5 --structure nested --resolution 8,9,10 -o view.png --no-shadows"
        );
        assert_eq!(shell_line(&["it's".to_owned()]), r"gridtrace 'it'\''s'");
        let built_in = render_args(
            None,
            &camera,
            &settings,
            Structure::Uniform,
            [1, 1, 1],
            "v.png",
        );
        assert_eq!(built_in[1], "--width");
    }
}
