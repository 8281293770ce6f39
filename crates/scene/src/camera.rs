//! The pinhole camera: eye, target, up and a vertical field of view, the
//! primary rays through pixel coordinates, a default view framing a box, and
//! the orbit / pan / zoom moves of an interactive viewer.
//!
//! Not from the paper, which takes its rays as given; the model is the usual
//! "look-at" pinhole (e.g. Shirley and Marschner, *Fundamentals of Computer
//! Graphics*, §4.3). Invariants of every [`Camera`] that exists: eye and
//! target finite and distinct, `up` a unit vector not parallel to the view
//! direction, the field of view strictly inside (0°, 180°), and the cached
//! orthonormal basis (forward, right, view up) matching them. Every move
//! either keeps these invariants or leaves the camera as it was, so a
//! viewer can feed it any mouse input without ever seeing a NaN.

use glam::Vec3;
use grid_core::{Aabb, Ray};

/// Vertical field of view of [`Camera::framing`], in degrees: a normal lens,
/// little perspective distortion.
pub const DEFAULT_VFOV_DEG: f32 = 45.0;

/// The smallest sine of the angle between `up` and the view direction that
/// [`Camera::new`] accepts: below it, "right" (their cross product) is mostly
/// rounding error and the image would spin unpredictably.
const MIN_UP_SINE: f32 = 1e-4;

/// How far [`Camera::orbit`] lets the eye rise above (or sink below) the
/// plane perpendicular to `up`: 89° keeps the view direction a full degree
/// from `up`, far above [`MIN_UP_SINE`], so orbiting over a pole never
/// reaches the degenerate basis.
const MAX_ELEVATION_DEG: f32 = 89.0;

/// Where [`Camera::framing`] puts the eye, seen from the box centre: in front
/// (+z, the usual front of an OBJ model with y up), somewhat to the right
/// and above, so that three faces of the box are visible.
const FRAMING_DIRECTION: Vec3 = Vec3::new(0.45, 0.35, 1.0);

/// Extra room around the bounding sphere in [`Camera::framing`], so the
/// model does not touch the image border.
const FRAMING_MARGIN: f64 = 1.05;

/// Radius used by [`Camera::framing`] for a box of zero size, relative to the
/// magnitude of its coordinates: enough to give the eye a distinct, finite
/// position with many ulps of separation.
const POINT_BOX_RADIUS: f64 = 1e-3;

/// The closest [`Camera::zoom`] brings the eye to the target, relative to the
/// target's largest coordinate: at 1e-4 the eye-to-target vector still has
/// about 1700 ulps, so the view direction keeps three correct digits.
const MIN_ZOOM_DISTANCE: f32 = 1e-4;

/// The closest [`Camera::zoom`] brings the eye to a target at the origin,
/// in absolute terms (far below any scene scale, far above subnormals).
const MIN_ZOOM_DISTANCE_ABS: f32 = 1e-30;

/// Why a camera could not be made.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CameraError {
    /// Eye, target or up has a NaN or infinite coordinate, or eye and target
    /// are so far apart that their distance overflows.
    #[error("camera {what} is not finite")]
    NonFinite {
        /// Which input: "eye", "target", "up" or "distance".
        what: &'static str,
    },
    /// Eye and target are the same point: there is no view direction.
    #[error("camera eye and target are the same point")]
    EyeAtTarget,
    /// `up` is zero or (nearly) parallel to the view direction, so the image
    /// has no defined "up".
    #[error("camera up vector is zero or parallel to the view direction")]
    BadUp,
    /// The vertical field of view is not strictly between 0° and 180°.
    #[error("vertical field of view {degrees}° is outside (0°, 180°)")]
    FieldOfView {
        /// The field of view asked for, in degrees.
        degrees: f32,
    },
}

/// A pinhole camera looking from `eye` at `target`, with `up` pointing up in
/// the image and a vertical field of view in degrees. See the module
/// documentation for its invariants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    eye: Vec3,
    target: Vec3,
    /// The world up as given, normalised.
    up: Vec3,
    vfov_deg: f32,
    /// Unit view direction, eye to target.
    forward: Vec3,
    /// Unit image-right direction.
    right: Vec3,
    /// Unit image-up direction (perpendicular to `forward`, in the plane of
    /// `forward` and `up`).
    view_up: Vec3,
    /// tan(vfov / 2): half the image height at unit distance.
    tan_half: f32,
}

impl Camera {
    /// A camera at `eye` looking at `target`, with `up` up in the image and
    /// a vertical field of view of `vfov_deg` degrees.
    ///
    /// # Errors
    /// [`CameraError::NonFinite`] for a NaN or infinite input,
    /// [`CameraError::EyeAtTarget`] if they coincide, [`CameraError::BadUp`]
    /// for a zero `up` or one (nearly) parallel to the view direction,
    /// [`CameraError::FieldOfView`] unless 0 < `vfov_deg` < 180.
    pub fn new(eye: Vec3, target: Vec3, up: Vec3, vfov_deg: f32) -> Result<Camera, CameraError> {
        for (what, v) in [("eye", eye), ("target", target), ("up", up)] {
            if !v.is_finite() {
                return Err(CameraError::NonFinite { what });
            }
        }
        if !(vfov_deg > 0.0 && vfov_deg < 180.0) {
            return Err(CameraError::FieldOfView { degrees: vfov_deg });
        }
        let view = target - eye;
        if !view.is_finite() {
            return Err(CameraError::NonFinite { what: "distance" });
        }
        let forward = normalize(view).ok_or(CameraError::EyeAtTarget)?;
        let up = normalize(up).ok_or(CameraError::BadUp)?;
        let side = forward.cross(up);
        let sine = length(side);
        if sine.is_nan() || sine < MIN_UP_SINE {
            return Err(CameraError::BadUp);
        }
        let right = side / sine;
        let view_up = right.cross(forward);
        let tan_half = (vfov_deg.to_radians() * 0.5).tan();
        Ok(Camera {
            eye,
            target,
            up,
            vfov_deg,
            forward,
            right,
            view_up,
            tan_half,
        })
    }

    /// A default view of `bounds` for an image of width / height `aspect`:
    /// from the front (+z), a little right and above, looking at the box
    /// centre, with y up and a [`DEFAULT_VFOV_DEG`] field of view, far
    /// enough that the box's bounding sphere (and so the whole box) fits
    /// both vertically and horizontally. A non-positive or non-finite
    /// `aspect` is taken as 1.
    ///
    /// For a box so large that the eye would overflow f32, this falls back
    /// to looking at the origin from (0, 0, 1).
    pub fn framing(bounds: Aabb, aspect: f32) -> Camera {
        let aspect = if aspect.is_finite() && aspect > 0.0 {
            f64::from(aspect)
        } else {
            1.0
        };
        let (min, max) = (bounds.min().as_dvec3(), bounds.max().as_dvec3());
        let centre = (min + max) * 0.5;
        let mut radius = (max - min).length() * 0.5;
        if radius.is_nan() || radius <= 0.0 {
            radius = (centre.abs().max_element() * POINT_BOX_RADIUS).max(POINT_BOX_RADIUS);
        }
        let half_v = f64::from(DEFAULT_VFOV_DEG).to_radians() * 0.5;
        let half_h = (half_v.tan() * aspect).atan();
        let distance = radius * FRAMING_MARGIN / half_v.min(half_h).sin();
        let eye = centre + FRAMING_DIRECTION.as_dvec3().normalize() * distance;
        // Constant, finite, distinct eye and target, an up not along the view.
        let fallback = || {
            Camera::new(Vec3::Z, Vec3::ZERO, Vec3::Y, DEFAULT_VFOV_DEG)
                .expect("a constant camera that Camera::new accepts")
        };
        Camera::new(eye.as_vec3(), centre.as_vec3(), Vec3::Y, DEFAULT_VFOV_DEG)
            .unwrap_or_else(|_| fallback())
    }

    /// The primary ray through the point (`x`, `y`) of a `width` × `height`
    /// image, in pixel coordinates: x to the right, y down, (0, 0) the
    /// top-left corner of the image, pixel (i, j)'s centre at
    /// (i + 0.5, j + 0.5). The direction is unit length, so a hit's `t` is
    /// its distance from the eye; the interval is [0, +inf). A zero size is
    /// taken as 1; a NaN coordinate gives the central ray.
    #[inline]
    pub fn ray(&self, x: f32, y: f32, width: u32, height: u32) -> Ray {
        let (w, h) = (width.max(1) as f32, height.max(1) as f32);
        let sx = (2.0 * x / w - 1.0) * self.tan_half * (w / h);
        let sy = (1.0 - 2.0 * y / h) * self.tan_half;
        let direction =
            normalize(self.forward + sx * self.right + sy * self.view_up).unwrap_or(self.forward);
        // The eye is finite and the direction a finite unit vector, which is
        // all `Ray::new` checks.
        Ray::new(self.eye, direction, 0.0, f32::INFINITY)
            .expect("a finite eye and a finite unit direction make a valid ray")
    }

    /// Turns the eye around the target: by `yaw` radians about `up` (right
    /// hand rule: positive yaw moves the eye counter-clockwise seen from
    /// above) and by `pitch` radians of elevation (positive raises the eye,
    /// so the view looks further down). The distance to the target, the
    /// target and `up` stay as they are; the elevation is held within ±89°
    /// of the plane perpendicular to `up`, so the camera never flips or
    /// degenerates over a pole. Non-finite angles leave the camera unchanged.
    pub fn orbit(&mut self, yaw: f32, pitch: f32) {
        if !(yaw.is_finite() && pitch.is_finite()) {
            return;
        }
        let offset = self.eye - self.target;
        let distance = length(offset);
        let out = -self.forward;
        let sine = out.dot(self.up).clamp(-1.0, 1.0);
        let elevation = sine.asin();
        // The invariant keeps `out` at least MIN_UP_SINE away from ±up, so
        // the horizontal part has a usable length.
        let Some(horizontal) = normalize(out - sine * self.up) else {
            return;
        };
        let turned = horizontal * yaw.cos() + self.up.cross(horizontal) * yaw.sin();
        let limit = MAX_ELEVATION_DEG.to_radians().max(elevation.abs());
        let raised = (elevation + pitch).clamp(-limit, limit);
        let direction = turned * raised.cos() + self.up * raised.sin();
        self.replace(self.target + direction * distance, self.target);
    }

    /// Slides eye and target together across the image plane: by `dx` image
    /// heights to the right and `dy` image heights up, measured at the target
    /// distance (so `pan(0.0, 0.5)` moves the view up by half of what is
    /// visible at the target). Non-finite amounts leave it unchanged.
    pub fn pan(&mut self, dx: f32, dy: f32) {
        if !(dx.is_finite() && dy.is_finite()) {
            return;
        }
        let height = 2.0 * self.distance() * self.tan_half;
        let delta = (dx * self.right + dy * self.view_up) * height;
        self.replace(self.eye + delta, self.target + delta);
    }

    /// Moves the eye towards the target (`factor` > 1) or away from it
    /// (`factor` < 1), dividing the distance by `factor`. The eye never gets
    /// closer than 1e-4 of the target's largest coordinate, where the view
    /// direction would start to lose precision. A factor that is not finite
    /// and positive, or a result that would overflow, leaves it unchanged.
    pub fn zoom(&mut self, factor: f32) {
        if !(factor.is_finite() && factor > 0.0) {
            return;
        }
        let closest =
            (self.target.abs().max_element() * MIN_ZOOM_DISTANCE).max(MIN_ZOOM_DISTANCE_ABS);
        let distance = (self.distance() / factor).max(closest);
        self.replace(self.target - self.forward * distance, self.target);
    }

    /// Sets the vertical field of view, in degrees.
    ///
    /// # Errors
    /// [`CameraError::FieldOfView`] unless 0 < `vfov_deg` < 180; the camera
    /// is then unchanged.
    pub fn set_vfov(&mut self, vfov_deg: f32) -> Result<(), CameraError> {
        *self = Camera::new(self.eye, self.target, self.up, vfov_deg)?;
        Ok(())
    }

    /// Where the camera is.
    pub fn eye(&self) -> Vec3 {
        self.eye
    }

    /// The point it looks at (and orbits around).
    pub fn target(&self) -> Vec3 {
        self.target
    }

    /// The world up direction, unit length.
    pub fn up(&self) -> Vec3 {
        self.up
    }

    /// Vertical field of view, in degrees.
    pub fn vfov_deg(&self) -> f32 {
        self.vfov_deg
    }

    /// Unit view direction, from eye to target.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// Unit direction to the right in the image.
    pub fn right(&self) -> Vec3 {
        self.right
    }

    /// Unit direction up in the image (perpendicular to [`Camera::forward`]).
    pub fn view_up(&self) -> Vec3 {
        self.view_up
    }

    /// Distance from eye to target.
    pub fn distance(&self) -> f32 {
        length(self.target - self.eye)
    }

    /// Moves to a new eye and target with the same up and field of view, if
    /// they make a valid camera; otherwise stays.
    fn replace(&mut self, eye: Vec3, target: Vec3) {
        if let Ok(camera) = Camera::new(eye, target, self.up, self.vfov_deg) {
            *self = camera;
        }
    }
}

/// Length with the hardware square root (glam's goes through `libm`, which
/// the workspace enables for the no_std core).
#[inline]
fn length(v: Vec3) -> f32 {
    v.dot(v).sqrt()
}

/// `v` scaled to unit length, or `None` if it is zero, subnormal-small or
/// not finite.
#[inline]
fn normalize(v: Vec3) -> Option<Vec3> {
    let n = v * (1.0 / length(v));
    n.is_finite().then_some(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;
    use proptest::prelude::*;

    /// Projects `p` with `camera` onto normalised image coordinates: (0, 0) top
    /// left, (1, 1) bottom right; `None` behind the eye. Computed in f64, as an
    /// independent check of [`Camera::ray`] and [`Camera::framing`].
    fn project(camera: &Camera, p: DVec3, aspect: f64) -> Option<(f64, f64)> {
        let rel = p - camera.eye.as_dvec3();
        let z = rel.dot(camera.forward.as_dvec3());
        if z <= 0.0 {
            return None;
        }
        let tan_half = (f64::from(camera.vfov_deg).to_radians() * 0.5).tan();
        let x = rel.dot(camera.right.as_dvec3()) / (z * tan_half * aspect);
        let y = rel.dot(camera.view_up.as_dvec3()) / (z * tan_half);
        Some(((x + 1.0) * 0.5, (1.0 - y) * 0.5))
    }

    fn camera() -> Camera {
        Camera::new(
            Vec3::new(1.0, 2.0, 5.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::Y,
            60.0,
        )
        .unwrap()
    }

    fn elevation_deg(c: &Camera) -> f32 {
        (-c.forward()).dot(c.up()).asin().to_degrees()
    }

    #[test]
    fn rejects_bad_cameras() {
        let (e, t, up) = (Vec3::Z, Vec3::ZERO, Vec3::Y);
        assert!(Camera::new(e, t, up, 45.0).is_ok());
        assert_eq!(Camera::new(t, t, up, 45.0), Err(CameraError::EyeAtTarget));
        assert_eq!(Camera::new(e, t, Vec3::Z, 45.0), Err(CameraError::BadUp));
        assert_eq!(
            Camera::new(e, t, -Vec3::Z * 3.0, 45.0),
            Err(CameraError::BadUp)
        );
        assert_eq!(Camera::new(e, t, Vec3::ZERO, 45.0), Err(CameraError::BadUp));
        assert_eq!(
            Camera::new(e, t, Vec3::new(0.0, 1e-6, 1.0), 45.0),
            Err(CameraError::BadUp)
        );
        assert!(matches!(
            Camera::new(Vec3::NAN, t, up, 45.0),
            Err(CameraError::NonFinite { what: "eye" })
        ));
        assert!(matches!(
            Camera::new(e, Vec3::INFINITY, up, 45.0),
            Err(CameraError::NonFinite { .. })
        ));
        assert!(matches!(
            Camera::new(Vec3::splat(3e38), Vec3::splat(-3e38), up, 45.0),
            Err(CameraError::NonFinite { what: "distance" })
        ));
        for fov in [0.0, -1.0, 180.0, 200.0, f32::NAN, f32::INFINITY] {
            assert!(
                matches!(
                    Camera::new(e, t, up, fov),
                    Err(CameraError::FieldOfView { .. })
                ),
                "{fov}"
            );
        }
    }

    #[test]
    fn basis_is_orthonormal_and_right_handed() {
        let c = camera();
        for v in [c.forward(), c.right(), c.view_up(), c.up()] {
            assert!((v.length() - 1.0).abs() < 1e-6);
        }
        assert!(c.forward().dot(c.right()).abs() < 1e-6);
        assert!(c.forward().dot(c.view_up()).abs() < 1e-6);
        assert!(c.right().dot(c.view_up()).abs() < 1e-6);
        // Looking down -z with y up, right is +x.
        let straight = Camera::new(Vec3::Z, Vec3::ZERO, Vec3::Y, 45.0).unwrap();
        assert!((straight.right() - Vec3::X).length() < 1e-6);
        assert!((straight.view_up() - Vec3::Y).length() < 1e-6);
    }

    #[test]
    fn rays_span_the_field_of_view() {
        let c = camera();
        let (w, h) = (200, 100);
        let angle = |a: Vec3, b: Vec3| f64::from(a.dot(b)).clamp(-1.0, 1.0).acos().to_degrees();
        let centre = c.ray(100.0, 50.0, w, h);
        assert_eq!(centre.origin(), c.eye());
        assert!(angle(centre.direction(), c.forward()) < 1e-3);
        assert!((centre.direction().length() - 1.0).abs() < 1e-6);
        // Top edge centre: half the vertical field of view, upwards.
        let top = c.ray(100.0, 0.0, w, h).direction();
        assert!((angle(top, c.forward()) - 30.0).abs() < 1e-3);
        assert!(top.dot(c.view_up()) > 0.0);
        // Right edge centre: atan(tan(30°) * aspect), to the right.
        let right = c.ray(200.0, 50.0, w, h).direction();
        let expected = (30f64.to_radians().tan() * 2.0).atan().to_degrees();
        assert!((angle(right, c.forward()) - expected).abs() < 1e-3);
        assert!(right.dot(c.right()) > 0.0);
        // Pixel centres project back onto themselves (f64 reference).
        for (x, y) in [(0.5, 0.5), (199.5, 99.5), (17.5, 80.5)] {
            let r = c.ray(x, y, w, h);
            let p = r.at(3.0).as_dvec3();
            let (u, v) = project(&c, p, 2.0).unwrap();
            assert!((u * 200.0 - f64::from(x)).abs() < 1e-3, "{x} {u}");
            assert!((v * 100.0 - f64::from(y)).abs() < 1e-3, "{y} {v}");
        }
        // Degenerate inputs still give valid rays.
        assert!(c.ray(f32::NAN, 0.0, 0, 0).direction().is_finite());
    }

    #[test]
    fn orbit_keeps_distance_target_and_up() {
        let mut c = camera();
        let (d, t, up) = (c.distance(), c.target(), c.up());
        c.orbit(0.7, 0.3);
        assert!((c.distance() - d).abs() < 1e-5 * d);
        assert_eq!((c.target(), c.up()), (t, up));
        // Yaw and back returns to the start; a full turn too.
        let start = camera();
        let mut back = start;
        back.orbit(1.1, 0.0);
        back.orbit(-1.1, 0.0);
        assert!((back.eye() - start.eye()).length() < 1e-5);
        let mut full = start;
        full.orbit(std::f32::consts::TAU, 0.0);
        assert!((full.eye() - start.eye()).length() < 1e-5);
        // Yaw alone keeps the elevation; positive pitch raises the eye.
        let mut yawed = start;
        yawed.orbit(2.0, 0.0);
        assert!((elevation_deg(&yawed) - elevation_deg(&start)).abs() < 1e-3);
        let mut raised = start;
        raised.orbit(0.0, 0.2);
        assert!(
            (elevation_deg(&raised) - elevation_deg(&start) - 0.2f32.to_degrees()).abs() < 1e-3
        );
        // Positive yaw is counter-clockwise seen from above (+y).
        let mut front = Camera::new(Vec3::Z, Vec3::ZERO, Vec3::Y, 45.0).unwrap();
        front.orbit(std::f32::consts::FRAC_PI_2, 0.0);
        assert!((front.eye() - Vec3::X).length() < 1e-6, "{}", front.eye());
    }

    #[test]
    fn orbit_over_the_poles_clamps_and_never_goes_nan() {
        let mut c = camera();
        for _ in 0..50 {
            c.orbit(0.3, 1.0);
            assert!(c.eye().is_finite() && c.forward().is_finite() && c.right().is_finite());
            assert!(elevation_deg(&c) <= MAX_ELEVATION_DEG + 1e-3);
        }
        assert!((elevation_deg(&c) - MAX_ELEVATION_DEG).abs() < 1e-2);
        for _ in 0..50 {
            c.orbit(-0.2, -3.0);
            assert!(c.eye().is_finite());
            assert!(elevation_deg(&c) >= -MAX_ELEVATION_DEG - 1e-3);
        }
        let before = c;
        c.orbit(f32::NAN, 0.0);
        c.orbit(0.0, f32::INFINITY);
        assert_eq!(c, before);
    }

    #[test]
    fn pan_moves_eye_and_target_together() {
        let mut c = camera();
        let start = c;
        c.pan(0.25, -0.5);
        let moved = c.target() - start.target();
        assert!((c.eye() - start.eye() - moved).length() < 1e-5);
        assert!((c.forward() - start.forward()).length() < 1e-6);
        let height = 2.0 * start.distance() * (30f32).to_radians().tan();
        let expected = (0.25 * start.right() - 0.5 * start.view_up()) * height;
        assert!((moved - expected).length() < 1e-5, "{moved} {expected}");
        c.pan(f32::NAN, 0.0);
        assert_eq!(c.target(), start.target() + moved);
    }

    #[test]
    fn zoom_divides_the_distance_and_stays_valid() {
        let mut c = camera();
        let (d, f) = (c.distance(), c.forward());
        c.zoom(2.0);
        assert!((c.distance() - d / 2.0).abs() < 1e-5);
        assert!((c.forward() - f).length() < 1e-6);
        assert_eq!(c.target(), camera().target());
        let before = c;
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            c.zoom(bad);
            assert_eq!(c, before);
        }
        for _ in 0..20 {
            c.zoom(1e10);
        }
        assert!(c.distance() > 0.0 && c.eye() != c.target() && c.forward().is_finite());
        for _ in 0..20 {
            c.zoom(1e-10);
        }
        assert!(c.eye().is_finite() && c.forward().is_finite());
    }

    #[test]
    fn set_vfov_checks() {
        let mut c = camera();
        c.set_vfov(90.0).unwrap();
        assert_eq!(c.vfov_deg(), 90.0);
        assert!(c.set_vfov(180.0).is_err());
        assert_eq!(c.vfov_deg(), 90.0);
    }

    #[test]
    fn framing_of_a_point_or_a_huge_box_is_valid() {
        let point = Aabb::new(Vec3::splat(2.0), Vec3::splat(2.0)).unwrap();
        let c = Camera::framing(point, 1.5);
        assert_eq!(c.target(), Vec3::splat(2.0));
        assert!(c.distance() > 0.0);
        let huge = Aabb::new(Vec3::splat(-3e38), Vec3::splat(3e38)).unwrap();
        assert!(Camera::framing(huge, 1.0).eye().is_finite());
        let unit = Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap();
        assert_eq!(Camera::framing(unit, f32::NAN), Camera::framing(unit, 1.0));
    }

    proptest! {
        #[test]
        fn framing_shows_the_whole_box(
            centre in prop::array::uniform3(-1e3f32..1e3),
            log_size in prop::array::uniform3(-6f32..6.0),
            log_aspect in -1.5f32..1.5,
        ) {
            let half = Vec3::from_array(log_size.map(|l| 10f32.powf(l) * 0.5));
            let c0 = Vec3::from_array(centre) * half.max_element();
            let bounds = Aabb::new(c0 - half, c0 + half).unwrap();
            let aspect = 2f32.powf(log_aspect);
            let camera = Camera::framing(bounds, aspect);
            prop_assert_eq!(camera.up(), Vec3::Y);
            prop_assert!(camera.forward().z < 0.0, "looks from the front");
            let (min, max) = (bounds.min().as_dvec3(), bounds.max().as_dvec3());
            for k in 0..8 {
                let corner = DVec3::new(
                    if k & 1 == 0 { min.x } else { max.x },
                    if k & 2 == 0 { min.y } else { max.y },
                    if k & 4 == 0 { min.z } else { max.z },
                );
                let (u, v) = project(&camera, corner, f64::from(aspect)).expect("in front");
                prop_assert!((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v), "{} {} {}", k, u, v);
            }
        }
    }
}
