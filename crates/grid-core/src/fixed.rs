//! The fixed-point distances of the next-cell loop (paper §II,
//! "Initialization": "For working in integers, we use ∂x = q/cx where q is a
//! suitable scaling value to provide sufficient precision without causing
//! overflow").
//!
//! The representation, the range proof and the resolution are documented on
//! [`FRACTION_BITS`], the public face of this type.

use core::ops::Add;

/// Number of fraction bits of the next-cell loop's fixed-point distances:
/// the span of the ray inside the grid is `2^40` units.
///
/// # Representation
/// A `Fixed` is a `u64` counting units of `2^-FRACTION_BITS` of the ray's
/// *span*: the part of the ray inside the grid box and inside `[tmin, tmax]`.
/// The paper's `q` is chosen per ray as `q = 2^FRACTION_BITS / span`, so the
/// span itself is `Fixed::ONE` = 2^40 and every wall crossing that matters
/// lies in `[0, ONE]`.
///
/// # Why nothing overflows
/// Let `n ≤ 2^16` be the largest per-axis resolution ([`crate::MAX_AXIS_RESOLUTION`]).
/// Setup clamps each initial distance `d` and each increment `∂` to at most
/// `Fixed::CLAMP` = 2^47, 128 spans (an increment that large means the ray
/// crosses at most one wall on that axis inside its span, so clamping
/// changes nothing for the walk; it is that large so that a nested grid's
/// sub-walls, at most 16 to a voxel and so at least 8 spans apart when the
/// clamp applies, can be derived exactly from `∂` on every other axis), and
/// `∂ ≥ 1`. The exit limit of an axis is `s = d + k·∂` with `k < n` wall
/// crossings, so `s ≤ 2^47 + (2^16 − 1)·2^47 = 2^63`. Inside the loop `d`
/// only grows by `∂` while `d < s`, so `d < s + ∂ ≤ 2^63 + 2^47`. All values
/// stay below `u64::MAX` = 2^64 − 1; no addition can wrap. An axis the ray does
/// not move along has `d = s = u64::MAX` ("never") and is never stepped, so
/// nothing is ever added to it.
///
/// # Resolution
/// One unit is 2^-40 ≈ 9.1e-13 of the span. Each increment is rounded once,
/// so after `m` crossings on an axis the accumulated error is at most
/// `m/2` units: for the largest grid (m < 2^16) below 2^-25 of the span,
/// finer than the f32 coordinates the ray and the scene are given in. The
/// set-up itself is done in f64 from those f32 values. So two wall crossings
/// are ordered correctly whenever they are more than about 2^-24 of the span
/// apart ([`WALK_RESOLUTION`]); closer than that the ray passes within
/// rounding of a voxel edge or corner and either neighbouring cell order may
/// be taken. Either order is safe: the walk never leaves the grid and visits
/// every cell on one 6-connected path from the entry to the exit cell.
pub const FRACTION_BITS: u32 = 40;

/// Relative resolution (as a fraction of the ray's span in the grid) within
/// which two wall crossings may be ordered either way.
pub const WALK_RESOLUTION: f64 = 1.0 / (1u64 << 24) as f64;

/// A non-negative fixed-point distance along a ray (see [`FRACTION_BITS`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Fixed(pub(crate) u64);

impl Fixed {
    /// The whole span.
    pub(crate) const ONE: Fixed = Fixed(1 << FRACTION_BITS);
    /// Largest initial distance or increment set-up produces: 128 spans.
    pub(crate) const CLAMP: Fixed = Fixed(1 << (FRACTION_BITS + 7));
    /// "Never": an axis the ray does not move along.
    pub(crate) const NEVER: Fixed = Fixed(u64::MAX);

    /// Converts a distance given in spans (may be any f64) to fixed point,
    /// clamped to `[0, CLAMP]`; NaN and negatives give zero.
    #[inline]
    pub(crate) fn from_spans(x: f64) -> Fixed {
        // Clamping in f64 first keeps the overflow proof's bound and lets
        // the value convert through i64: one instruction on x86-64, where a
        // u64 conversion takes a dozen. Written as selects (maxsd, minsd):
        // the set-up runs once per ray and branches here mispredict.
        const CLAMP: f64 = Fixed::CLAMP.0 as f64;
        let units = x * Fixed::ONE.0 as f64;
        let units = if units > 0.0 { units } else { 0.0 }; // NaN → 0
        let units = if units < CLAMP { units } else { CLAMP };
        Fixed(units as i64 as u64)
    }

    /// An increment: like [`Fixed::from_spans`] but at least one unit, so
    /// that every axis the ray moves along makes progress.
    #[inline]
    pub(crate) fn increment_from_spans(x: f64) -> Fixed {
        Fixed(Fixed::from_spans(x).0.max(1))
    }

    /// [`Fixed::from_spans`] from an f32 (the opt-in f32 set-up): the same
    /// clamps, so the same overflow proof; 24 significant bits.
    #[inline]
    pub(crate) fn from_spans_f32(x: f32) -> Fixed {
        const CLAMP: f32 = Fixed::CLAMP.0 as f32;
        // 2^40 and 2^47 are exact in f32.
        let units = x * Fixed::ONE.0 as f32;
        let units = if units > 0.0 { units } else { 0.0 }; // NaN → 0
        let units = if units < CLAMP { units } else { CLAMP };
        Fixed(units as i64 as u64)
    }

    /// [`Fixed::increment_from_spans`] from an f32.
    #[inline]
    pub(crate) fn increment_from_spans_f32(x: f32) -> Fixed {
        Fixed(Fixed::from_spans_f32(x).0.max(1))
    }

    /// `self + k * step`, for the exit limit `s = d + k·∂` (see the module
    /// docs for why it cannot overflow; saturating anyway costs nothing at set-up).
    #[inline]
    pub(crate) fn plus_steps(self, k: u32, step: Fixed) -> Fixed {
        Fixed(self.0.saturating_add(step.0.saturating_mul(u64::from(k))))
    }

    /// Back to spans (for reporting t values).
    pub(crate) fn to_spans(self) -> f64 {
        self.0 as f64 / Fixed::ONE.0 as f64
    }
}

impl Add for Fixed {
    type Output = Fixed;

    #[inline(always)]
    fn add(self, rhs: Fixed) -> Fixed {
        // Cannot wrap: see "Why nothing overflows" above.
        Fixed(self.0 + rhs.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_clamp() {
        assert_eq!(Fixed::from_spans(-1.0), Fixed(0));
        assert_eq!(Fixed::from_spans(f64::NAN), Fixed(0));
        assert_eq!(Fixed::from_spans(1.0), Fixed::ONE);
        assert_eq!(Fixed::from_spans(1e300), Fixed::CLAMP);
        assert_eq!(Fixed::from_spans(f64::INFINITY), Fixed::CLAMP);
        assert_eq!(Fixed::increment_from_spans(0.0), Fixed(1));
        assert!((Fixed::from_spans(0.25).to_spans() - 0.25).abs() < 1e-12);
        // The f32 forms clamp alike.
        assert_eq!(Fixed::from_spans_f32(-1.0), Fixed(0));
        assert_eq!(Fixed::from_spans_f32(f32::NAN), Fixed(0));
        assert_eq!(Fixed::from_spans_f32(1.0), Fixed::ONE);
        assert_eq!(Fixed::from_spans_f32(f32::INFINITY), Fixed::CLAMP);
        assert_eq!(Fixed::increment_from_spans_f32(0.0), Fixed(1));
        assert_eq!(Fixed::from_spans_f32(0.25), Fixed::from_spans(0.25));
    }

    #[test]
    fn worst_case_fits() {
        // At most n − 1 walls between the entry and exit cells.
        let k = crate::MAX_AXIS_RESOLUTION - 1;
        let s = Fixed::CLAMP.plus_steps(k, Fixed::CLAMP);
        // d < s + ∂ must not wrap.
        assert!(s.0.checked_add(Fixed::CLAMP.0).is_some());
        assert!(s.0 <= 1 << 63);
    }
}
