//! Fly mode, beside the orbit: WASD or the arrows move the eye along the
//! view, Q/E or Ctrl/Space down and up along the world's up, a drag turns
//! the view about the eye (mouse look), the wheel changes the speed and
//! Shift flies faster. Speeds are fractions of the scene's size per
//! second, so the same keys cross a bunny and a building in the same time.
//!
//! Not from the paper. Invariants: every move goes through
//! `scene::Camera::new`, so the camera stays valid (a move that would break
//! it leaves the camera as it was); moving keeps the view direction and
//! the eye-to-target distance; looking keeps the eye and the distance and
//! never turns the view closer than 1° to up.

use eframe::egui;
use glam::Vec3;
use grid_core::Aabb;
use scene::Camera;
use serde::{Deserialize, Serialize};

/// Flying speed at the default [`Fly::speed_exponent`], in scene sizes
/// (the box's diagonal) per second: a building is crossed in about eight
/// seconds, a room of it in one or two.
pub(crate) const SIZES_PER_SECOND: f32 = 0.125;

/// How much faster Shift flies.
pub(crate) const FAST_FACTOR: f32 = 4.0;

/// Mouse look per point of drag, in radians: a drag across a 600-point view
/// turns the view by about 140°.
pub(crate) const LOOK_RADIANS_PER_POINT: f32 = 0.004;

/// Wheel points per doubling of the speed: about one notch.
pub(crate) const WHEEL_POINTS_PER_DOUBLING: f32 = 50.0;

/// The speed exponent's range: from 1/256 to 256 times the default.
const MAX_SPEED_EXPONENT: f32 = 8.0;

/// The longest time step a frame moves the eye by, in seconds: after a
/// stall (a slow frame, a window in the background) the eye does not jump.
pub(crate) const MAX_STEP_S: f32 = 0.1;

/// How far from up (and down) mouse look lets the view turn: as the orbit.
const MAX_ELEVATION_DEG: f32 = 89.0;

/// The fly-mode settings, kept between runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub(crate) struct Fly {
    /// Fly (true) or orbit (false).
    pub(crate) on: bool,
    /// The speed is 2^this times the default.
    pub(crate) speed_exponent: f32,
}

impl Fly {
    /// Flying speed in scene units per second for a scene with box
    /// `bounds`, Shift not held.
    pub(crate) fn speed(&self, bounds: Aabb) -> f32 {
        let diagonal = bounds.extent().length();
        let size = if diagonal.is_finite() && diagonal > 0.0 {
            diagonal
        } else {
            1.0
        };
        size * SIZES_PER_SECOND * self.speed_exponent.exp2()
    }

    /// Changes the speed for `points` of wheel scroll (up is faster).
    pub(crate) fn scroll(&mut self, points: f32) {
        if points.is_finite() {
            self.speed_exponent = (self.speed_exponent + points / WHEEL_POINTS_PER_DOUBLING)
                .clamp(-MAX_SPEED_EXPONENT, MAX_SPEED_EXPONENT);
        }
    }
}

/// The direction the keys held ask for, in the camera's terms: x right,
/// y up (the world's up), z forward; each component -1, 0 or 1.
pub(crate) fn keys_motion(input: &egui::InputState) -> Vec3 {
    use egui::Key;
    let held = |keys: &[Key]| keys.iter().any(|&k| input.key_down(k));
    let axis = |plus: bool, minus: bool| f32::from(i8::from(plus) - i8::from(minus));
    Vec3::new(
        axis(
            held(&[Key::D, Key::ArrowRight]),
            held(&[Key::A, Key::ArrowLeft]),
        ),
        axis(
            held(&[Key::E, Key::Space]),
            held(&[Key::Q]) || input.modifiers.ctrl,
        ),
        axis(
            held(&[Key::W, Key::ArrowUp]),
            held(&[Key::S, Key::ArrowDown]),
        ),
    )
}

/// Moves eye and target by `distance` in the direction `motion` (camera
/// terms, as [`keys_motion`] gives; normalised, so diagonal moves are not
/// faster): right along the image's right, forward along the view, up along
/// the world's up.
pub(crate) fn fly(camera: &mut Camera, motion: Vec3, distance: f32) {
    let world = camera.right() * motion.x + camera.up() * motion.y + camera.forward() * motion.z;
    let Some(direction) = world.try_normalize() else {
        return;
    };
    let step = direction * distance;
    if let Ok(moved) = Camera::new(
        camera.eye() + step,
        camera.target() + step,
        camera.up(),
        camera.vfov_deg(),
    ) {
        *camera = moved;
    }
}

/// Turns the view about the eye for a drag of (`dx`, `dy`) points: right
/// looks right, down looks down.
pub(crate) fn look(camera: &mut Camera, dx: f32, dy: f32) {
    let up = camera.up();
    let forward = camera.forward();
    let elevation = forward.dot(up).clamp(-1.0, 1.0).asin();
    let flat = (forward - up * forward.dot(up))
        .try_normalize()
        .unwrap_or(camera.view_up());
    let side = flat.cross(up);
    let yaw = dx * LOOK_RADIANS_PER_POINT;
    let limit = MAX_ELEVATION_DEG.to_radians();
    let pitch = (elevation - dy * LOOK_RADIANS_PER_POINT).clamp(-limit, limit);
    let heading = flat * yaw.cos() + side * yaw.sin();
    let direction = heading * pitch.cos() + up * pitch.sin();
    let target = camera.eye() + direction * camera.distance();
    if let Ok(turned) = Camera::new(camera.eye(), target, up, camera.vfov_deg()) {
        *camera = turned;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The Cornell box's view, turned so that no axis lines up.
    fn camera() -> Camera {
        let mut c = scene::default_camera();
        c.orbit(0.4, 0.3);
        c
    }

    #[test]
    fn flying_keeps_the_view_and_moves_by_the_distance() {
        let before = camera();
        let mut c = before;
        fly(&mut c, Vec3::Z, 2.0);
        assert!((c.forward() - before.forward()).length() < 1e-5);
        assert!((c.eye() - (before.eye() + before.forward() * 2.0)).length() < 1e-5);
        assert!((c.distance() - before.distance()).abs() < 1e-5);
        // Diagonal: still 2 in all.
        let mut d = before;
        fly(&mut d, Vec3::new(1.0, 1.0, 0.0), 2.0);
        assert!(((d.eye() - before.eye()).length() - 2.0).abs() < 1e-5);
        assert!((d.eye() - before.eye()).dot(before.right()) > 0.0);
        assert!(d.eye().y > before.eye().y);
        // No keys: no move.
        let mut e = before;
        fly(&mut e, Vec3::ZERO, 2.0);
        assert_eq!(e, before);
    }

    #[test]
    fn looking_turns_about_the_eye() {
        let before = camera();
        let mut c = before;
        look(&mut c, 100.0, 0.0);
        assert_eq!(c.eye(), before.eye());
        assert!((c.distance() - before.distance()).abs() < 1e-4);
        // Right looks right, by the drag times the rate about up.
        assert!(c.forward().dot(before.right()) > 0.0);
        let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z).normalize();
        let turned = flat(c.forward()).dot(flat(before.forward())).acos();
        assert!(
            (turned - 100.0 * LOOK_RADIANS_PER_POINT).abs() < 1e-4,
            "{turned}"
        );
        let mut down = before;
        look(&mut down, 0.0, 50.0);
        assert!(down.forward().y < before.forward().y);
        // Never over the pole.
        for _ in 0..100 {
            look(&mut down, 3.0, 500.0);
            let elevation = down.forward().dot(Vec3::Y).asin().to_degrees();
            assert!(elevation >= -MAX_ELEVATION_DEG - 1e-3, "{elevation}");
        }
    }

    #[test]
    fn speed_follows_the_scene_size_and_the_wheel() {
        let small = Aabb::new(Vec3::ZERO, Vec3::splat(1.0)).unwrap();
        let big = Aabb::new(Vec3::ZERO, Vec3::splat(1000.0)).unwrap();
        let mut fly = Fly::default();
        assert!((fly.speed(big) / fly.speed(small) - 1000.0).abs() < 1e-2);
        assert!((fly.speed(small) - 3f32.sqrt() * SIZES_PER_SECOND).abs() < 1e-6);
        fly.scroll(WHEEL_POINTS_PER_DOUBLING);
        assert!((fly.speed(small) - 2.0 * 3f32.sqrt() * SIZES_PER_SECOND).abs() < 1e-5);
        fly.scroll(f32::NAN);
        fly.scroll(1e9);
        assert_eq!(fly.speed_exponent, MAX_SPEED_EXPONENT);
        let point = Aabb::new(Vec3::ONE, Vec3::ONE).unwrap();
        assert!(fly.speed(point).is_finite() && fly.speed(point) > 0.0);
    }

    proptest! {
        #[test]
        fn any_flight_keeps_the_camera_valid(
            moves in prop::collection::vec((any::<bool>(), -2e3f32..2e3, -2e3f32..2e3, -1i8..=1), 1..40)
        ) {
            let mut c = camera();
            for (moving, a, b, k) in moves {
                if moving {
                    fly(&mut c, Vec3::new(f32::from(k), a.signum(), b.signum()), a.abs());
                } else {
                    look(&mut c, a, b);
                }
                prop_assert!(c.eye().is_finite() && c.forward().is_finite());
                prop_assert!(c.forward().dot(c.up()).abs() < 1.0);
                prop_assert_eq!(c.up(), Vec3::Y);
            }
        }
    }
}
