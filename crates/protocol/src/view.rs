//! The view a scene's shared ray sets were made from
//! (`shared/bench/rays/<scene>/meta.json`): the camera (`eye`, `forward`,
//! `up`, `vfov_deg`) and the point light the shadow rays aim at, so that a
//! bench or a viewer can look at a scene as the reference rays do.
//!
//! The file is JSON, for example (other keys, such as the sets' ray
//! counts and the image size, are ignored here):
//!
//! ```text
//! {"camera": {"eye": [36.0, 21.6, 50.4], "forward": [-0.55, -0.33, -0.77],
//!             "up": [-0.19, 0.94, -0.27], "vfov_deg": 40.0, ...},
//!  "light": [3.21, 28.38, 1.0], ...}
//! ```
//!
//! Invariant: every value read is a finite f32 (the JSON's f64 rounded to
//! nearest); a missing, non-numeric or non-finite field is an error naming
//! the file and the field. Whether the numbers make a camera (a non-zero
//! `forward`, an `up` not along it, a field of view between 0° and 180°)
//! is the camera's own check, which this crate does not know.

use std::path::Path;

use serde_json::Value;

use crate::{ProtocolError, io};

/// The camera and light of a scene's shared ray sets, as `meta.json` gives
/// them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SharedView {
    /// The camera's position.
    pub eye: [f32; 3],
    /// The direction it looks in (not necessarily of unit length).
    pub forward: [f32; 3],
    /// Its up direction.
    pub up: [f32; 3],
    /// Its vertical field of view, in degrees.
    pub vfov_deg: f32,
    /// The point light the shadow rays aim at.
    pub light: [f32; 3],
}

impl SharedView {
    /// The view in the text of a `meta.json`; `file` names it in errors.
    pub fn from_json(text: &str, file: &Path) -> Result<SharedView, ProtocolError> {
        let json: Value = serde_json::from_str(text).map_err(|source| ProtocolError::Json {
            file: file.to_path_buf(),
            source,
        })?;
        let field = |path: &'static str| -> Result<&Value, ProtocolError> {
            path.split('.')
                .try_fold(&json, |v, key| v.get(key))
                .ok_or_else(|| bad(file, path, "missing"))
        };
        let number = |path: &'static str, v: &Value| -> Result<f32, ProtocolError> {
            let x = v.as_f64().map(|x| x as f32);
            x.filter(|x| x.is_finite())
                .ok_or_else(|| bad(file, path, "not a finite f32 number"))
        };
        let vec3 = |path: &'static str| -> Result<[f32; 3], ProtocolError> {
            let v = field(path)?;
            match v.as_array().map(Vec::as_slice) {
                Some([x, y, z]) => Ok([number(path, x)?, number(path, y)?, number(path, z)?]),
                _ => Err(bad(file, path, "not an array of 3 numbers")),
            }
        };
        Ok(SharedView {
            eye: vec3("camera.eye")?,
            forward: vec3("camera.forward")?,
            up: vec3("camera.up")?,
            vfov_deg: number("camera.vfov_deg", field("camera.vfov_deg")?)?,
            light: vec3("light")?,
        })
    }

    /// Reads `file` (see [`SharedView::from_json`]); a file that does not
    /// exist is `Ok(None)` (a scene without shared ray sets), any other
    /// failure to read it is an error.
    pub fn read(file: &Path) -> Result<Option<SharedView>, ProtocolError> {
        let text = match std::fs::read_to_string(file) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(io::read_error(file, source)),
        };
        SharedView::from_json(&text, file).map(Some)
    }
}

/// The error for `field` of `file`.
fn bad(file: &Path, field: &'static str, reason: &'static str) -> ProtocolError {
    ProtocolError::Field {
        file: file.to_path_buf(),
        field,
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{
        "scene": "../shared/scenes/teapot.obj",
        "camera": {"eye": [36.00355832899573, 21.6, 50.4], "forward": [-0.5, -0.25, -0.75],
                   "up": [0, 1, 0], "vfov_deg": 40.0, "width": 1024, "height": 1024},
        "light": [3.2140625000000003, 28.375, 1.0]
    }"#;

    #[test]
    fn a_good_file() {
        let v = SharedView::from_json(GOOD, Path::new("meta.json")).unwrap();
        assert_eq!(
            v,
            SharedView {
                eye: [36.00355832899573f64 as f32, 21.6, 50.4],
                forward: [-0.5, -0.25, -0.75],
                up: [0.0, 1.0, 0.0],
                vfov_deg: 40.0,
                light: [3.2140625, 28.375, 1.0],
            }
        );
    }

    #[test]
    fn a_missing_file_is_none_and_a_present_one_is_read() {
        let dir = std::env::temp_dir().join(format!("protocol-view-{}", std::process::id()));
        let shared = crate::SharedDir::new(&dir);
        assert_eq!(shared.view("teapot").unwrap(), None);
        std::fs::create_dir_all(shared.ray_sets("teapot")).unwrap();
        std::fs::write(shared.meta("teapot"), GOOD).unwrap();
        assert_eq!(shared.view("teapot").unwrap().unwrap().vfov_deg, 40.0);
        // A directory where the file should be cannot be read: an error.
        std::fs::create_dir_all(shared.meta("bunny")).unwrap();
        let e = shared.view("bunny").unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("cannot read {}", shared.meta("bunny").display())
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_malformed_field_is_an_error_naming_the_file_and_the_field() {
        let file = Path::new("rays/teapot/meta.json");
        for (from, to, message) in [
            (
                r#""vfov_deg": 40.0"#,
                r#""vfov_deg": "wide""#,
                "camera.vfov_deg: not a finite f32 number",
            ),
            (
                r#""vfov_deg": 40.0"#,
                r#""vfov_deg": 1e300"#,
                "camera.vfov_deg: not a finite f32 number",
            ),
            (r#""vfov_deg": 40.0,"#, "", "camera.vfov_deg: missing"),
            (
                r#""up": [0, 1, 0]"#,
                r#""up": [0, 1]"#,
                "camera.up: not an array of 3 numbers",
            ),
            (
                r#""eye": [36.00355832899573"#,
                r#""eye": [null"#,
                "camera.eye: not a finite f32 number",
            ),
            (
                r#""light": [3.2140625000000003, 28.375, 1.0]"#,
                r#""lamp": [1, 2, 3]"#,
                "light: missing",
            ),
        ] {
            assert!(GOOD.contains(from), "{from}");
            let text = GOOD.replace(from, to);
            let e = SharedView::from_json(&text, file).unwrap_err();
            assert_eq!(e.to_string(), format!("{}: {message}", file.display()));
        }
        let e = SharedView::from_json("{ not json", file).unwrap_err();
        assert!(matches!(e, ProtocolError::Json { .. }), "{e:?}");
        assert_eq!(e.to_string(), "rays/teapot/meta.json: not JSON");
    }
}
