//! Cameras given on a command line: `--eye`, `--target`, `--up` and `--fov`
//! with one meaning in every app (`gridtrace render` and the viewer), and
//! the same flags written back for a camera, so that a view seen in one
//! app can be given to the other.
//!
//! Not from the paper. Invariant: [`CameraArgs::of`] a camera, written by
//! [`CameraArgs::to_flags`] and read back by [`parse_vec3`] and
//! [`parse_fov`], gives that camera again bit for bit (floats are written
//! in their shortest round-trip form).

use glam::Vec3;

use crate::camera::{Camera, CameraError, DEFAULT_VFOV_DEG};

/// A camera as the command line gives it: each part optional.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraArgs {
    /// `--eye x,y,z`: the camera's position (default: the framing view's).
    pub eye: Option<[f32; 3]>,
    /// `--target x,y,z`: the point looked at (default: the framing view's,
    /// the box's centre).
    pub target: Option<[f32; 3]>,
    /// `--up x,y,z`: the up direction (default +y).
    pub up: Option<[f32; 3]>,
    /// `--fov degrees`: the vertical field of view (default: the framing
    /// view's, or 45° when an eye is given).
    pub fov: Option<f32>,
}

impl CameraArgs {
    /// Whether no part is given.
    pub fn is_empty(&self) -> bool {
        *self == CameraArgs::default()
    }

    /// Every part of `camera`.
    pub fn of(camera: &Camera) -> CameraArgs {
        CameraArgs {
            eye: Some(camera.eye().to_array()),
            target: Some(camera.target().to_array()),
            up: Some(camera.up().to_array()),
            fov: Some(camera.vfov_deg()),
        }
    }

    /// The camera these arguments ask for, with the parts not given taken
    /// from `framed` (the app's default view): its eye and target; up +y;
    /// its field of view, or [`DEFAULT_VFOV_DEG`] if an eye is given (a
    /// chosen viewpoint is not the framing distance the default view's
    /// field of view was picked for). No part given: `framed` itself.
    ///
    /// # Errors
    /// What [`Camera::new`] finds wrong with the result (eye at the target,
    /// up along the view, field of view out of range).
    pub fn camera(&self, framed: Camera) -> Result<Camera, CameraError> {
        if self.is_empty() {
            return Ok(framed);
        }
        let eye = self.eye.map_or(framed.eye(), Vec3::from_array);
        let target = self.target.map_or(framed.target(), Vec3::from_array);
        let up = self.up.map_or(Vec3::Y, Vec3::from_array);
        let fov = self.fov.unwrap_or(if self.eye.is_some() {
            DEFAULT_VFOV_DEG
        } else {
            framed.vfov_deg()
        });
        Camera::new(eye, target, up, fov)
    }

    /// The command-line flags of the parts given, e.g. `["--eye",
    /// "0,1,3.9", "--fov", "39"]`.
    pub fn to_flags(&self) -> Vec<String> {
        let mut flags = Vec::new();
        for (flag, v) in [
            ("--eye", self.eye),
            ("--target", self.target),
            ("--up", self.up),
        ] {
            if let Some([x, y, z]) = v {
                flags.push(flag.to_owned());
                flags.push(format!("{x},{y},{z}"));
            }
        }
        if let Some(fov) = self.fov {
            flags.push("--fov".to_owned());
            flags.push(fov.to_string());
        }
        flags
    }
}

/// Reads `x,y,z` (three finite numbers, spaces allowed around them), as
/// `--eye`, `--target` and `--up` take them.
///
/// # Errors
/// A message quoting `s` if it is not three finite numbers.
pub fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("bad vector {s:?}: expected x,y,z"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "bad vector {s:?}: expected three finite numbers x,y,z"
        )),
    }
}

/// Reads a vertical field of view in degrees, strictly between 0 and 180,
/// as `--fov` takes it.
///
/// # Errors
/// A message quoting `s` if it is not such a number.
pub fn parse_fov(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(f) if f > 0.0 && f < 180.0 => Ok(f),
        _ => Err(format!(
            "bad field of view {s:?}: expected degrees between 0 and 180"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn framed() -> Camera {
        Camera::new(Vec3::new(0.0, 1.0, 5.0), Vec3::ZERO, Vec3::Y, 30.0).unwrap()
    }

    #[test]
    fn vectors_and_fields_of_view() {
        assert_eq!(parse_vec3("1, 2,3.5"), Ok([1.0, 2.0, 3.5]));
        for bad in ["", "1,2", "1,2,3,4", "a,b,c", "nan,0,0", "inf,0,0"] {
            assert!(parse_vec3(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_fov(" 70"), Ok(70.0));
        for bad in ["0", "180", "-5", "nan", "x", ""] {
            assert!(parse_fov(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn missing_parts_come_from_the_framing_view() {
        assert_eq!(CameraArgs::default().camera(framed()), Ok(framed()));
        let target_only = CameraArgs {
            target: Some([0.0, 1.0, 0.0]),
            ..CameraArgs::default()
        };
        let c = target_only.camera(framed()).unwrap();
        assert_eq!(c.eye(), framed().eye());
        assert_eq!(c.vfov_deg(), 30.0);
        let eye_only = CameraArgs {
            eye: Some([3.0, 0.0, 0.0]),
            ..CameraArgs::default()
        };
        let c = eye_only.camera(framed()).unwrap();
        assert_eq!(c.target(), Vec3::ZERO);
        assert_eq!(c.vfov_deg(), DEFAULT_VFOV_DEG);
        let bad = CameraArgs {
            eye: Some([0.0; 3]),
            ..CameraArgs::default()
        };
        assert_eq!(bad.camera(framed()), Err(CameraError::EyeAtTarget));
    }

    #[test]
    fn flags_give_the_same_camera_back() {
        let mut c = Camera::new(
            Vec3::new(0.1, 7.373_311, -1e-7),
            Vec3::new(1.0 / 3.0, 7.0, 2.5),
            Vec3::new(0.0, 1.0, 0.1),
            68.123_45,
        )
        .unwrap();
        c.orbit(0.37, -0.21);
        let flags = CameraArgs::of(&c).to_flags();
        assert_eq!(flags.len(), 8);
        let read = CameraArgs {
            eye: Some(parse_vec3(&flags[1]).unwrap()),
            target: Some(parse_vec3(&flags[3]).unwrap()),
            up: Some(parse_vec3(&flags[5]).unwrap()),
            fov: Some(parse_fov(&flags[7]).unwrap()),
        };
        assert_eq!(read.camera(framed()), Ok(c));
    }
}
