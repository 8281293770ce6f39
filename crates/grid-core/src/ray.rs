//! Rays, checked when they are made so that traversal never has to fail.
//!
//! The paper's rays start at an origin and head along direction cosines
//! (cx, cy, cz). Here the direction need not be unit length: a point on the
//! ray is `origin + t * direction`, and hits count for `tmin <= t <= tmax`,
//! as in `../shared/bench/PROTOCOL.md`.

use glam::Vec3;

use crate::error::GridError;

/// A ray with a parameter interval. Every `Ray` that exists is valid: finite
/// origin, a finite direction with at least one normal (non-subnormal)
/// component, and an interval without NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    origin: Vec3,
    direction: Vec3,
    tmin: f32,
    tmax: f32,
}

impl Ray {
    /// Makes a ray, rejecting a non-finite origin, a zero, subnormal or
    /// non-finite direction, and a NaN interval bound. `tmin > tmax` is
    /// allowed and simply never hits anything.
    pub fn new(origin: Vec3, direction: Vec3, tmin: f32, tmax: f32) -> Result<Ray, GridError> {
        if !origin.is_finite() {
            return Err(GridError::NonFiniteOrigin {
                origin: origin.to_array(),
            });
        }
        // A subnormal-only direction would make the shear constants of the
        // watertight test (1 / d[kz]) overflow to infinity.
        if !direction.is_finite() || direction.abs().max_element() < f32::MIN_POSITIVE {
            return Err(GridError::BadDirection {
                direction: direction.to_array(),
            });
        }
        if tmin.is_nan() || tmax.is_nan() {
            return Err(GridError::BadInterval { tmin, tmax });
        }
        Ok(Ray {
            origin,
            direction,
            tmin,
            tmax,
        })
    }

    /// Makes a ray over `[0, +inf)`.
    pub fn from_origin(origin: Vec3, direction: Vec3) -> Result<Ray, GridError> {
        Ray::new(origin, direction, 0.0, f32::INFINITY)
    }

    /// Where the ray starts (t = 0).
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// The direction; not necessarily unit length.
    pub fn direction(&self) -> Vec3 {
        self.direction
    }

    /// Smallest t at which a hit counts.
    pub fn tmin(&self) -> f32 {
        self.tmin
    }

    /// Largest t at which a hit counts (may be +inf).
    pub fn tmax(&self) -> f32 {
        self.tmax
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.direction
    }

    /// The same ray with another interval (for shadow rays limited to a light).
    pub fn with_interval(&self, tmin: f32, tmax: f32) -> Result<Ray, GridError> {
        Ray::new(self.origin, self.direction, tmin, tmax)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_rays() {
        let o = Vec3::ZERO;
        assert!(Ray::new(o, Vec3::ZERO, 0.0, 1.0).is_err());
        assert!(Ray::new(o, Vec3::new(f32::NAN, 1.0, 0.0), 0.0, 1.0).is_err());
        assert!(Ray::new(o, Vec3::new(f32::INFINITY, 1.0, 0.0), 0.0, 1.0).is_err());
        assert!(Ray::new(o, Vec3::new(1e-40, 0.0, 0.0), 0.0, 1.0).is_err());
        assert!(Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::X, 0.0, 1.0).is_err());
        assert!(Ray::new(o, Vec3::X, f32::NAN, 1.0).is_err());
        assert!(Ray::new(o, Vec3::X, 0.0, f32::NAN).is_err());
        assert!(Ray::new(o, Vec3::X, 0.0, f32::INFINITY).is_ok());
        assert!(Ray::new(o, Vec3::X, 2.0, 1.0).is_ok());
    }
}
