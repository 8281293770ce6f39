//! Mouse and keyboard to camera moves: orbit (left drag), pan (right or
//! middle drag, or shift + left drag), zoom towards the cursor (wheel),
//! frame all (F) and reset (R), on top of `scene::Camera`'s moves.
//!
//! Not from the paper. Invariants: every move goes through `Camera`'s
//! checked constructors and moves, so the camera stays valid (finite, up
//! not parallel to the view) whatever the input; zooming keeps the point
//! under the cursor (on the plane through the target facing the camera)
//! where it is on screen; panning keeps the view direction.

use glam::Vec3;
use grid_core::Aabb;
use scene::Camera;

/// Orbit per point of mouse drag, in radians: a drag across a 600-point
/// view turns the model by about 200°.
pub(crate) const ORBIT_RADIANS_PER_POINT: f32 = 0.006;

/// Zoom factor per point of wheel scroll: one notch (about 50 points on
/// most systems) brings the eye 1.3 times closer.
pub(crate) const ZOOM_PER_POINT: f32 = 1.005_3;

/// A view on screen: its size in points, for turning mouse motion into
/// camera motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ViewSize {
    /// Width in points.
    pub(crate) width: f32,
    /// Height in points.
    pub(crate) height: f32,
}

impl ViewSize {
    fn aspect(&self) -> f32 {
        self.width / self.height.max(1.0)
    }
}

/// Orbits for a drag of (`dx`, `dy`) points: dragging right turns the
/// model to the right (the eye goes left), dragging down tilts it towards
/// the viewer (the eye rises).
pub(crate) fn orbit(camera: &mut Camera, dx: f32, dy: f32) {
    camera.orbit(-dx * ORBIT_RADIANS_PER_POINT, dy * ORBIT_RADIANS_PER_POINT);
}

/// Pans for a drag of (`dx`, `dy`) points so that the point under the
/// cursor at the target's distance follows it.
pub(crate) fn pan(camera: &mut Camera, view: ViewSize, dx: f32, dy: f32) {
    let h = view.height.max(1.0);
    camera.pan(-dx / h, dy / h);
}

/// Zooms by `factor` (> 1 closer) towards the cursor at `cursor` (points
/// from the view's top-left corner): the point under the cursor on the
/// plane through the target facing the camera stays where it is on screen.
pub(crate) fn zoom_towards(camera: &mut Camera, view: ViewSize, cursor: [f32; 2], factor: f32) {
    if !(factor.is_finite() && factor > 0.0) {
        return;
    }
    let before = camera.distance();
    // Measure the cursor's offset from the centre in image heights at the
    // target distance, the unit `Camera::pan` takes.
    let h = view.height.max(1.0);
    let dx = (cursor[0] - view.width * 0.5) / h;
    let dy = (view.height * 0.5 - cursor[1]) / h;
    // The distance zoom actually reaches (it may stop at its closest): the
    // view slides towards the cursor by the fraction the distance shrinks,
    // measured before the zoom, which is a scaling of the whole camera
    // about the point under the cursor.
    let mut probe = *camera;
    probe.zoom(factor);
    let shrink = 1.0 - probe.distance() / before.max(f32::MIN_POSITIVE);
    camera.pan(dx * shrink, dy * shrink);
    camera.zoom(factor);
}

/// The same view direction and up, moved back so that `bounds` fits the
/// view (as `Camera::framing` does) and looking at its centre.
pub(crate) fn frame_all(camera: &Camera, bounds: Aabb, view: ViewSize) -> Camera {
    let fit = Camera::framing(bounds, view.aspect());
    let centre = (bounds.min() + bounds.max()) * 0.5;
    // `framing`'s distance depends on the box and the aspect only; keep our
    // own direction and field of view, and make the distance fit the
    // latter (framing's field of view may differ).
    let ratio =
        (fit.vfov_deg().to_radians() * 0.5).tan() / (camera.vfov_deg().to_radians() * 0.5).tan();
    let distance = fit.distance() * ratio.max(f32::MIN_POSITIVE);
    let eye: Vec3 = centre - camera.forward() * distance;
    Camera::new(eye, centre, camera.up(), camera.vfov_deg()).unwrap_or(fit)
}

/// The starting view of a scene: the classic view for the built-in Cornell
/// box, otherwise `Camera::framing` of its box.
pub(crate) fn home(built_in: bool, bounds: Aabb, view: ViewSize) -> Camera {
    if built_in {
        scene::default_camera()
    } else {
        Camera::framing(bounds, view.aspect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const VIEW: ViewSize = ViewSize {
        width: 800.0,
        height: 600.0,
    };

    fn camera() -> Camera {
        Camera::new(
            Vec3::new(1.0, 2.0, 5.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::Y,
            45.0,
        )
        .unwrap()
    }

    /// Where `p` appears, in points from the view's top-left corner; an
    /// independent f64 projection with the pinhole model of `Camera::ray`.
    fn screen(c: &Camera, p: Vec3) -> [f64; 2] {
        let rel = (p - c.eye()).as_dvec3();
        let z = rel.dot(c.forward().as_dvec3());
        let t = (f64::from(c.vfov_deg()).to_radians() * 0.5).tan();
        let (w, h) = (f64::from(VIEW.width), f64::from(VIEW.height));
        let x = rel.dot(c.right().as_dvec3()) / (z * t * (w / h));
        let y = rel.dot(c.view_up().as_dvec3()) / (z * t);
        [(x + 1.0) * 0.5 * w, (1.0 - y) * 0.5 * h]
    }

    fn valid(c: &Camera) -> bool {
        c.eye().is_finite()
            && c.target().is_finite()
            && c.forward().is_finite()
            && c.right().is_finite()
            && c.view_up().is_finite()
            && c.distance() > 0.0
            && (c.up().length() - 1.0).abs() < 1e-5
            && c.forward().dot(c.up()).abs() < 1.0
    }

    #[test]
    fn orbit_keeps_target_distance_and_up() {
        let mut c = camera();
        let (t, d, up) = (c.target(), c.distance(), c.up());
        orbit(&mut c, 120.0, -40.0);
        assert_eq!(c.target(), t);
        assert_eq!(c.up(), up);
        assert!((c.distance() - d).abs() < 1e-4 * d);
        // Dragging right moves the eye to the camera's left.
        let mut r = camera();
        orbit(&mut r, 10.0, 0.0);
        assert!((r.eye() - camera().eye()).dot(camera().right()) < 0.0);
        // Dragging down raises the eye.
        let mut down = camera();
        orbit(&mut down, 0.0, 10.0);
        assert!(down.eye().y > camera().eye().y);
    }

    #[test]
    fn orbiting_over_the_poles_never_gives_nan() {
        let mut c = camera();
        for step in 0..400 {
            // Long drags straight up and down, and some sideways.
            let dy = if step < 200 { 500.0 } else { -700.0 };
            orbit(&mut c, (step % 7) as f32 * 3.0, dy);
            assert!(valid(&c), "step {step}: {c:?}");
            let elevation = (-c.forward()).dot(c.up()).asin().to_degrees();
            assert!(elevation.abs() <= 89.0 + 1e-2, "{elevation}");
        }
        // Rays from a camera at the pole are finite.
        let ray = c.ray(0.0, 0.0, 800, 600);
        assert!(ray.direction().is_finite());
    }

    #[test]
    fn pan_keeps_direction_and_follows_the_cursor() {
        let mut c = camera();
        let p = c.target();
        let before = screen(&c, p);
        pan(&mut c, VIEW, 40.0, -25.0);
        assert!((c.forward() - camera().forward()).length() < 1e-6);
        assert_eq!(c.up(), camera().up());
        assert!((c.distance() - camera().distance()).abs() < 1e-4);
        // The old target moved with the mouse.
        let after = screen(&c, p);
        assert!((after[0] - before[0] - 40.0).abs() < 1e-2, "{after:?}");
        assert!((after[1] - before[1] + 25.0).abs() < 1e-2, "{after:?}");
    }

    #[test]
    fn zoom_keeps_the_point_under_the_cursor() {
        let cursor = [650.0, 140.0];
        let mut c = camera();
        // The point under the cursor on the plane through the target.
        let ray = c.ray(cursor[0], cursor[1], VIEW.width as u32, VIEW.height as u32);
        let t = c.distance() / ray.direction().dot(c.forward());
        let p = ray.at(t);
        for factor in [1.3, 0.5, 4.0] {
            zoom_towards(&mut c, VIEW, cursor, factor);
            let s = screen(&c, p);
            assert!(
                (s[0] - 650.0).abs() < 0.05 && (s[1] - 140.0).abs() < 0.05,
                "{s:?}"
            );
            assert_eq!(c.up(), Vec3::Y);
            assert!((c.forward() - camera().forward()).length() < 1e-5);
        }
        let before = c;
        zoom_towards(&mut c, VIEW, cursor, f32::NAN);
        zoom_towards(&mut c, VIEW, cursor, 0.0);
        assert_eq!(c, before);
        // Zooming in without end stops short of the target, still valid.
        for _ in 0..100 {
            zoom_towards(&mut c, VIEW, cursor, 1e6);
            assert!(valid(&c));
        }
    }

    #[test]
    fn frame_all_keeps_the_direction_and_shows_the_box() {
        let bounds = Aabb::new(Vec3::new(-3.0, 0.0, -1.0), Vec3::new(5.0, 2.0, 4.0)).unwrap();
        let mut c = camera();
        orbit(&mut c, 300.0, 80.0);
        let framed = frame_all(&c, bounds, VIEW);
        assert!((framed.forward() - c.forward()).length() < 1e-5);
        assert!((framed.target() - Vec3::new(1.0, 1.0, 1.5)).length() < 1e-5);
        for k in 0..8 {
            let corner = Vec3::new(
                if k & 1 == 0 { -3.0 } else { 5.0 },
                if k & 2 == 0 { 0.0 } else { 2.0 },
                if k & 4 == 0 { -1.0 } else { 4.0 },
            );
            let [x, y] = screen(&framed, corner);
            assert!(
                (0.0..=800.0).contains(&x) && (0.0..=600.0).contains(&y),
                "{k}: {x} {y}"
            );
        }
        assert_eq!(home(true, bounds, VIEW), scene::default_camera());
    }

    proptest! {
        #[test]
        fn any_drag_sequence_keeps_the_camera_valid(
            moves in prop::collection::vec((0u8..3, -2e3f32..2e3, -2e3f32..2e3), 1..40)
        ) {
            let mut c = camera();
            for (kind, a, b) in moves {
                match kind {
                    0 => orbit(&mut c, a, b),
                    1 => pan(&mut c, VIEW, a, b),
                    _ => zoom_towards(&mut c, VIEW, [a.abs() % 800.0, b.abs() % 600.0], ZOOM_PER_POINT.powf(a / 10.0)),
                }
                prop_assert!(valid(&c), "{:?}", c);
                prop_assert_eq!(c.up(), Vec3::Y);
            }
        }
    }
}
