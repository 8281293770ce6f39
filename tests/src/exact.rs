//! The exact answer to "does this ray hit this closed triangle", in big
//! integers on the very f32 values of the ray and the triangle: the oracle
//! the exactness tests compare `grid_core::intersect_triangle` with.
//!
//! It is written independently of grid-core's test (Möller–Trumbore's
//! Cramer's rule here, sheared edge functions there) so that the two share
//! no mistake. Semantics are grid-core's: both faces count, the closed
//! triangle (its edges and vertices included) is hit, a ray parallel to the
//! triangle's plane (in it included) and a zero-area triangle are never
//! hit, and a hit counts when `tmin <= t <= tmax`.

use std::cmp::Ordering;

use glam::Vec3;
use grid_core::Ray;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};

/// `x · 2^149` as an integer: exact for every finite f32, since each
/// (subnormals included) is an integer multiple of 2^-149.
fn scaled(x: f32) -> BigInt {
    assert!(x.is_finite(), "{x} is not finite");
    let bits = x.to_bits();
    let exponent = ((bits >> 23) & 0xff) as i32;
    let fraction = i64::from(bits & 0x7f_ffff);
    // x = mantissa · 2^(shift − 149)
    let (mantissa, shift) = if exponent == 0 {
        (fraction, 0)
    } else {
        (fraction | 0x80_0000, exponent - 1)
    };
    let magnitude = BigInt::from(mantissa) << shift;
    if bits >> 31 == 1 {
        -magnitude
    } else {
        magnitude
    }
}

type V = [BigInt; 3];

fn vector(v: Vec3) -> V {
    v.to_array().map(scaled)
}

fn sub(a: &V, b: &V) -> V {
    [&a[0] - &b[0], &a[1] - &b[1], &a[2] - &b[2]]
}

fn cross(a: &V, b: &V) -> V {
    [
        &a[1] * &b[2] - &a[2] * &b[1],
        &a[2] * &b[0] - &a[0] * &b[2],
        &a[0] * &b[1] - &a[1] * &b[0],
    ]
}

fn dot(a: &V, b: &V) -> BigInt {
    &a[0] * &b[0] + &a[1] * &b[1] + &a[2] * &b[2]
}

/// Whether `ray` hits the closed triangle `tri`, in exact arithmetic on
/// the f32 inputs (see the module doc for the semantics).
pub fn exact_hit(ray: &Ray, tri: &[Vec3; 3]) -> bool {
    let (o, d) = (vector(ray.origin()), vector(ray.direction()));
    let [v0, v1, v2] = tri.map(vector);
    let (e1, e2) = (sub(&v1, &v0), sub(&v2, &v0));
    // Cramer's rule for o + t·d = v0 + b1·e1 + b2·e2 (Möller–Trumbore):
    // every quantity below is the f32 inputs times 2^149, to the third
    // power, so the ratios are the exact t, b1, b2.
    let p = cross(&d, &e2);
    let det = dot(&e1, &p);
    if det.is_zero() {
        // Parallel to the plane, in it, or a zero-area triangle.
        return false;
    }
    let s = sub(&o, &v0);
    let q = cross(&s, &e1);
    let (b1, b2, t) = (dot(&s, &p), dot(&d, &q), dot(&e2, &q));
    // Divide by det's sign so that the inequalities read as for det > 0.
    let (b1, b2, t, det) = if det.is_negative() {
        (-b1, -b2, -t, -det)
    } else {
        (b1, b2, t, det)
    };
    let inside = !b1.is_negative() && !b2.is_negative() && &b1 + &b2 <= det;
    inside && in_interval(BigRational::new(t, det), ray.tmin(), ray.tmax())
}

/// Whether `a − b` is exact in f64 (the vertices' differences of
/// grid-core's f64 plane, `accept`, are exact for a triangle when this holds
/// on every axis).
pub fn f64_difference_is_exact(a: f32, b: f32) -> bool {
    let exact = |x: f64| BigRational::from_float(x).expect("finite");
    exact(f64::from(a) - f64::from(b)) == exact(f64::from(a)) - exact(f64::from(b))
}

/// `tmin <= t <= tmax` for an exact t.
fn in_interval(t: BigRational, tmin: f32, tmax: f32) -> bool {
    let above = |bound: f32| match BigRational::from_float(bound) {
        Some(b) => t.cmp(&b) != Ordering::Less,
        None => bound == f32::NEG_INFINITY,
    };
    let below = |bound: f32| match BigRational::from_float(bound) {
        Some(b) => t.cmp(&b) != Ordering::Greater,
        None => bound == f32::INFINITY,
    };
    above(tmin) && below(tmax)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_is_exact() {
        assert_eq!(scaled(1.0), BigInt::from(1) << 149u32);
        assert_eq!(scaled(-0.5), -(BigInt::from(1) << 148u32));
        assert_eq!(scaled(f32::from_bits(1)), BigInt::from(1));
        assert_eq!(scaled(-f32::from_bits(3)), BigInt::from(-3));
        assert_eq!(scaled(0.0), BigInt::zero());
        assert_eq!(
            scaled(f32::MAX),
            BigInt::from(0xff_ffffu32) << (127 - 23 + 149)
        );
    }

    #[test]
    fn f64_differences() {
        assert!(f64_difference_is_exact(1.0, 1e-8));
        assert!(f64_difference_is_exact(3e38, -3e38));
        assert!(!f64_difference_is_exact(1e10, 1e-10));
        assert!(f64_difference_is_exact(1e10, 0.0));
    }

    #[test]
    fn closed_triangle_semantics() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let down =
            |x: f32, y: f32| Ray::from_origin(Vec3::new(x, y, 1.0), Vec3::NEG_Z).expect("ray");
        assert!(exact_hit(&down(0.25, 0.25), &tri));
        // Vertices and edges belong to the triangle.
        assert!(exact_hit(&down(0.0, 0.0), &tri));
        assert!(exact_hit(&down(0.5, 0.5), &tri));
        assert!(exact_hit(&down(0.5, 0.0), &tri));
        // Just outside the hypotenuse x + y = 1.
        assert!(!exact_hit(&down(0.5, 0.5f32.next_up()), &tri));
        assert!(!exact_hit(&down(-f32::from_bits(1), 0.5), &tri));
        // Behind the origin, and the interval bounds.
        let up = Ray::from_origin(Vec3::new(0.25, 0.25, 1.0), Vec3::Z).expect("ray");
        assert!(!exact_hit(&up, &tri));
        let ray = |tmin: f32, tmax: f32| {
            Ray::new(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z, tmin, tmax).expect("ray")
        };
        assert!(exact_hit(&ray(1.0, 1.0), &tri));
        assert!(!exact_hit(&ray(1.0f32.next_up(), 2.0), &tri));
        assert!(!exact_hit(&ray(0.0, 1.0f32.next_down()), &tri));
        // In the plane, parallel to it, and zero area: never.
        let along = Ray::from_origin(Vec3::new(-1.0, 0.25, 0.0), Vec3::X).expect("ray");
        assert!(!exact_hit(&along, &tri));
        let flat = [Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)];
        assert!(!exact_hit(&down(0.5, 0.0), &flat));
    }
}
