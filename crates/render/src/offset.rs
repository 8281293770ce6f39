//! Origins of secondary rays, moved off the surface they start on so that
//! they do not hit it again: the integer-ulp offsets of C. Wächter and
//! N. Binder, "A Fast and Robust Method for Avoiding Self-Intersection",
//! *Ray Tracing Gems* (2019), ch. 6, sized by a rounding-error bound as in
//! Pharr, Jakob and Humphreys, *Physically Based Rendering* (3rd ed.),
//! §3.9.5, instead of by a fixed count.
//!
//! The hit point is reconstructed from the primitive — barycentric weights
//! of the triangle's f32 vertices, or the ray point projected onto the
//! polygon's plane — so its error is a few ulps of the primitive's own
//! coordinates, however far the ray travelled. Wächter and Binder then push
//! each coordinate along the geometric normal by a number of ulps
//! proportional to that normal component: the offset scales with the
//! coordinates by construction, with no epsilon in scene units. Their fixed
//! 256 ulps (plus an absolute 1/65536 near zero, tuned for scenes of size 1)
//! is far more than the few ulps of error: at 1e5 from the origin it is two
//! whole units, enough to lift shadow rays over a small blocker. Here the
//! distance is twice the error bound of the reconstructed point along the
//! normal, computed per hit from the primitive's per-axis magnitudes; after
//! rounding, each coordinate takes one more integer ulp step in its normal
//! component's direction, so it provably moves at least its share of that
//! distance and never the wrong way, at any scale (`grid-core` computes a
//! triangle's and a polygon's t from its plane in f64, so a point strictly
//! off the plane is never taken for a hit).

use glam::Vec3;

/// Ulps of the primitive's coordinates (per axis) bounding the error of a
/// reconstructed hit point along the normal, for a unit normal. Barycentric
/// interpolation of f32 vertices rounds three products and two sums, and
/// the weights sum to 1 only to one ulp: at most 4.5 ulps per axis. A point
/// projected onto a polygon's plane in f64 is rounded once (half an ulp),
/// and the f32 normal it is projected with tilts the plane by up to about 2
/// ulps of the polygon's size. 8 covers both.
const ERROR_ULPS: f32 = 8.0;

/// How far beyond the error bound the point is moved: twice, so that a
/// point at the bound's edge is still clearly outside.
const MARGIN: f32 = 2.0;

/// The spacing of f32 values at `x` (the unit in the last place of |x|),
/// the smallest subnormal for 0.
#[inline]
fn ulp(x: f32) -> f32 {
    let a = x.abs();
    a.next_up() - a
}

/// `point` moved off its surface along `normal` (unit length, pointing to
/// the side the new ray leaves on: outward for reflections and shadow rays,
/// inward, i.e. negated, for refraction). `magnitude` holds, per axis, the
/// largest absolute coordinate of the primitive's vertices, which bounds the
/// rounding error of a point reconstructed from them.
///
/// The point moves by at least twice that error bound along the normal,
/// and each coordinate moves only in the direction of its normal component
/// (or not at all where that is 0).
#[inline]
pub fn offset_ray_origin(point: Vec3, normal: Vec3, magnitude: Vec3) -> Vec3 {
    let ulps = Vec3::from_array(magnitude.to_array().map(ulp));
    let distance = MARGIN * ERROR_ULPS * normal.abs().dot(ulps);
    Vec3::from_array(core::array::from_fn(|i| {
        let (p, n) = (point[i], normal[i]);
        let q = p + n * distance;
        // Rounding to nearest may have taken back up to half an ulp of the
        // step; one more ulp in n's direction guarantees the full step.
        let q = if n > 0.0 {
            q.next_up()
        } else if n < 0.0 {
            q.next_down()
        } else {
            return p;
        };
        if q.is_finite() { q } else { p }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Per-axis magnitude of a triangle, as the renderer computes it.
    fn magnitude_of(tri: &[Vec3; 3]) -> Vec3 {
        tri.iter().fold(Vec3::ZERO, |m, v| m.max(v.abs()))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        #[test]
        fn offset_points_are_strictly_on_the_requested_side(
            scale_shift in prop::sample::select(vec![
                (1e-6f32, 0.0f32), (1.0, 0.0), (1e6, 0.0), (1.0, 1e5), (1e-3, -1e2), (1e3, 0.0),
            ]),
            corners in prop::array::uniform3(prop::array::uniform3(-1.0f32..1.0)),
            flat_axis in prop::option::of(0usize..3),
            u in 0.0f32..1.0,
            v in 0.0f32..1.0,
        ) {
            let (scale, shift) = scale_shift;
            let (u, v) = if u + v > 1.0 { (1.0 - u, 1.0 - v) } else { (u, v) };
            let mut tri = corners.map(|c| Vec3::from_array(c) * scale + Vec3::splat(shift));
            // Axis-aligned planes (an exactly flat floor) are common and
            // have a zero error bound on their normal axis.
            if let Some(axis) = flat_axis {
                for t in &mut tri {
                    t[axis] = shift;
                }
            }
            let [a, b, c] = tri.map(Vec3::as_dvec3);
            // Skip slivers: their f32 normal is itself uncertain.
            let cross = (b - a).cross(c - a);
            let longest = (b - a).length().max((c - b).length()).max((a - c).length());
            prop_assume!(cross.length() > 1e-3 * longest * longest);
            let n64 = cross.normalize();
            let d = n64.dot(a);
            // The point as the renderer reconstructs it, and the f32 normal.
            let p = tri[0] * (1.0 - u - v) + tri[1] * u + tri[2] * v;
            let n = n64.as_vec3().normalize();
            let magnitude = magnitude_of(&tri);
            for side in [1.0f32, -1.0] {
                let q = offset_ray_origin(p, n * side, magnitude);
                let distance = n64.dot(q.as_dvec3()) - d;
                prop_assert!(distance * f64::from(side) > 0.0, "side {} distance {} p {} q {}", side, distance, p, q);
                // Small: within 64 ulps of the magnitude along each axis (at
                // 1e5 that is half a unit, a quarter of Wächter and Binder's).
                for i in 0..3 {
                    let moved = f64::from(q[i]) - f64::from(p[i]);
                    prop_assert!(moved * f64::from(n[i] * side) >= 0.0, "axis {} moved against the normal", i);
                    prop_assert!(moved.abs() <= 64.0 * f64::from(ulp(magnitude.max_element())), "axis {} moved {}", i, moved);
                }
            }
        }
    }

    #[test]
    fn each_axis_moves_at_least_its_share() {
        let p = Vec3::new(0.5, -0.75, 0.01);
        let n = Vec3::new(0.6, 0.8, 0.0);
        let magnitude = Vec3::new(1.0, 1.0, 1.0);
        let q = offset_ray_origin(p, n, magnitude);
        let distance = MARGIN * ERROR_ULPS * 1.4 * ulp(1.0);
        assert!(q.x - p.x >= 0.6 * distance && q.x - p.x <= 0.6 * distance + 2.0 * ulp(p.x));
        assert!(q.y - p.y >= 0.8 * distance && q.y - p.y <= 0.8 * distance + 2.0 * ulp(p.y));
        assert_eq!(q.z, p.z, "no normal component, no move");
    }

    #[test]
    fn zeros_move_the_right_way_even_for_a_zero_magnitude() {
        for p in [Vec3::ZERO, Vec3::splat(-0.0)] {
            let q = offset_ray_origin(p, Vec3::ONE.normalize(), Vec3::ZERO);
            assert!(q.cmpgt(Vec3::ZERO).all(), "{q}");
            let r = offset_ray_origin(p, -Vec3::ONE.normalize(), Vec3::ZERO);
            assert!(r.cmplt(Vec3::ZERO).all(), "{r}");
        }
    }

    #[test]
    fn overflow_leaves_the_point() {
        let p = Vec3::splat(f32::MAX);
        assert_eq!(offset_ray_origin(p, Vec3::X, Vec3::splat(f32::MAX)), p);
    }
}
