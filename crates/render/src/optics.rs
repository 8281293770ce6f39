//! Mirror reflection, Snell refraction and the Fresnel reflectance of a
//! dielectric: the secondary rays of T. Whitted, "An Improved Illumination
//! Model for Shaded Display" (CACM 1980), with Fresnel's exact
//! (unpolarised) equations rather than Whitted's constant weights, as in
//! Pharr, Jakob and Humphreys, *Physically Based Rendering*, §9.3 (4th ed.).
//!
//! Conventions: `d` is the unit direction of the incoming ray; `n` is a unit
//! normal on the side the ray comes from (`d · n < 0`); `eta` is the ratio
//! n₁ / n₂ of the refractive index the ray leaves to the one it enters.

use glam::Vec3;

/// Length with the hardware square root. glam's `length` and `normalize`
/// go through `libm`, which the workspace enables for the no_std core and
/// which is several times slower in this loop.
#[inline]
pub(crate) fn length(v: Vec3) -> f32 {
    v.dot(v).sqrt()
}

/// `v` scaled to unit length, or `None` if it is zero or not finite.
#[inline]
pub(crate) fn normalize(v: Vec3) -> Option<Vec3> {
    let n = v * (1.0 / length(v));
    n.is_finite().then_some(n)
}

/// The mirror direction of `d` about `n` (either side of `n` works).
#[inline]
pub(crate) fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Cosine of the refracted angle for incidence cosine `cos_i` (> 0) and
/// index ratio `eta`, or `None` under total internal reflection.
#[inline]
fn refracted_cosine(cos_i: f32, eta: f32) -> Option<f32> {
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    (sin2_t < 1.0).then(|| (1.0 - sin2_t).sqrt())
}

/// The refracted direction (unit length when `d` and `n` are) of `d`
/// entering the surface with normal `n` (facing the incoming ray), or `None`
/// under total internal reflection.
#[inline]
pub(crate) fn refract(d: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = -d.dot(n);
    let cos_t = refracted_cosine(cos_i, eta)?;
    Some(eta * d + (eta * cos_i - cos_t) * n)
}

/// The fraction of unpolarised light a dielectric interface reflects, for
/// incidence cosine `cos_i` (clamped to [0, 1]) and index ratio `eta`: the
/// mean of Fresnel's s and p reflectances; 1 under total internal
/// reflection.
#[inline]
pub(crate) fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let Some(cos_t) = refracted_cosine(cos_i, eta) else {
        return 1.0;
    };
    let s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let p = (eta * cos_t - cos_i) / (eta * cos_t + cos_i);
    (0.5 * (s * s + p * p)).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Fresnel's equations in f64 with the indices themselves.
    fn fresnel_reference(theta_i: f64, n1: f64, n2: f64) -> f64 {
        let sin_t = n1 / n2 * theta_i.sin();
        if sin_t >= 1.0 {
            return 1.0;
        }
        let (ci, ct) = (theta_i.cos(), sin_t.asin().cos());
        let rs = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct);
        let rp = (n1 * ct - n2 * ci) / (n1 * ct + n2 * ci);
        0.5 * (rs * rs + rp * rp)
    }

    #[test]
    fn normal_incidence_and_total_internal_reflection() {
        // ((1 - 1.5) / (1 + 1.5))² = 0.04, from either side.
        assert!((fresnel_dielectric(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-6);
        assert!((fresnel_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
        // Grazing incidence reflects everything.
        assert!((fresnel_dielectric(0.0, 1.0 / 1.5) - 1.0).abs() < 1e-6);
        // Leaving glass beyond the critical angle (41.8°).
        let beyond = 45f32.to_radians().cos();
        assert_eq!(fresnel_dielectric(beyond, 1.5), 1.0);
        let d = Vec3::new(45f32.to_radians().sin(), -beyond, 0.0);
        assert_eq!(refract(d, Vec3::Y, 1.5), None);
        // Index 1 on both sides: no reflection, no bending.
        assert!(fresnel_dielectric(0.3, 1.0) < 1e-12);
        assert!((refract(d, Vec3::Y, 1.0).unwrap() - d).length() < 1e-6);
    }

    #[test]
    fn reflect_mirrors_about_the_normal() {
        let d = Vec3::new(0.6, -0.8, 0.0);
        assert!((reflect(d, Vec3::Y) - Vec3::new(0.6, 0.8, 0.0)).length() < 1e-6);
        assert!((reflect(d, -Vec3::Y) - Vec3::new(0.6, 0.8, 0.0)).length() < 1e-6);
    }

    proptest! {
        #[test]
        fn fresnel_matches_the_f64_equations(theta in 0.0f64..1.57, n1 in 1.0f64..2.5, n2 in 1.0f64..2.5) {
            let f = fresnel_dielectric(theta.cos() as f32, (n1 / n2) as f32);
            let r = fresnel_reference(theta, n1, n2);
            prop_assert!((f64::from(f) - r).abs() < 1e-4, "{} vs {}", f, r);
        }

        #[test]
        fn refraction_obeys_snell(theta in 0.0f64..1.5, phi in 0.0f64..6.0, eta in 0.4f32..2.5) {
            let n = Vec3::new(0.3, 0.9, -0.2).normalize();
            // An orthonormal tangent frame around n.
            let t1 = n.cross(Vec3::X).normalize();
            let t2 = n.cross(t1);
            let tangent = (t1 * phi.cos() as f32 + t2 * phi.sin() as f32).as_dvec3();
            let d = (tangent * theta.sin() - n.as_dvec3() * theta.cos()).as_vec3();
            let sin_t = f64::from(eta) * theta.sin();
            match refract(d, n, eta) {
                None => prop_assert!(sin_t > 1.0 - 1e-5, "TIR only beyond the critical angle"),
                Some(t) => {
                    prop_assert!(sin_t < 1.0 + 1e-5);
                    let t = t.as_dvec3();
                    prop_assert!((t.length() - 1.0).abs() < 1e-5);
                    // Continues through the surface, in the plane of d and n,
                    // at the Snell angle.
                    let n64 = n.as_dvec3();
                    prop_assert!(t.dot(n64) < 0.0);
                    prop_assert!(t.dot(n64.cross(d.as_dvec3())).abs() < 1e-5);
                    let sin_measured = (t - n64 * t.dot(n64)).length();
                    prop_assert!((sin_measured - sin_t).abs() < 1e-4, "{} vs {}", sin_measured, sin_t);
                    prop_assert!(tangent.dot(t) >= -1e-6);
                }
            }
        }
    }
}
