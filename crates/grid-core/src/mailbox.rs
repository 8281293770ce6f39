//! Ray signatures (paper §II, "Intersection calculations"): "associate a
//! record with each object in the system to contain the results of the last
//! intersection calculation with that object. Each new ray can be given a
//! unique integer signature which is also written into this record at the
//! time the calculation is done. [...] Because the signature is unique, these
//! records do not need to be initialized for each ray."
//!
//! A [`Mailbox`] holds one such record per object. It lives in a per-thread
//! [`crate::Scratch`] owned by the caller, never in the grid, so any number of
//! threads can trace one grid at once without locks.
//!
//! Signatures are a `u32` counter. When it would wrap, every record is
//! cleared once and counting restarts at 1 (0 marks "never checked"), so a
//! stale record can never be mistaken for the current ray's.

use alloc::vec::Vec;

/// Per-object records of the last ray signature and its result.
///
/// `R` is what a repeated check gets back: `()` for triangles (their hit is
/// already folded into the ray's nearest-so-far hit when first computed), the
/// plane intersection for polygons.
#[derive(Clone, Debug, Default)]
pub(crate) struct Mailbox<R> {
    records: Vec<(u32, R)>,
    signature: u32,
}

impl<R: Copy + Default> Mailbox<R> {
    /// Starts a new ray over `objects` objects: gives it a fresh signature.
    /// Records are not touched, except once every 2^32 − 1 rays when the
    /// counter wraps.
    #[inline]
    pub(crate) fn begin_ray(&mut self, objects: usize) {
        if self.records.len() != objects {
            self.records.clear();
            self.records.resize(objects, (0, R::default()));
            self.signature = 0;
        }
        self.signature = match self.signature.checked_add(1) {
            Some(s) => s,
            None => {
                self.records.fill((0, R::default()));
                1
            }
        };
    }

    /// The current ray's signature (1 or more once a ray has begun).
    #[cfg(test)]
    pub(crate) fn signature(&self) -> u32 {
        self.signature
    }

    /// Checks object `id` for the current ray: if this ray already checked
    /// it, returns the stored result and `true` (a repeated check);
    /// otherwise computes it, records it under the ray's signature and
    /// returns it with `false` (an initial check).
    ///
    /// # Panics
    /// If `id` is not below the object count given to [`Mailbox::begin_ray`].
    #[inline]
    pub(crate) fn check(&mut self, id: usize, compute: impl FnOnce() -> R) -> (R, bool) {
        let record = &mut self.records[id];
        if record.0 == self.signature {
            (record.1, true)
        } else {
            let r = compute();
            *record = (self.signature, r);
            (r, false)
        }
    }

    /// Test hook: jump the counter (to exercise wrap-around).
    #[cfg(test)]
    pub(crate) fn set_signature(&mut self, s: u32) {
        self.signature = s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_checks_are_answered() {
        let mut m: Mailbox<u8> = Mailbox::default();
        m.begin_ray(3);
        let mut calls = 0;
        assert_eq!(
            m.check(1, || {
                calls += 1;
                7
            }),
            (7, false)
        );
        assert_eq!(
            m.check(1, || {
                calls += 1;
                9
            }),
            (7, true)
        );
        assert_eq!(calls, 1);
        m.begin_ray(3);
        assert_eq!(m.check(1, || 9), (9, false));
    }

    #[test]
    fn wrap_around_clears_records() {
        let mut m: Mailbox<u8> = Mailbox::default();
        m.begin_ray(2);
        m.check(0, || 1);
        // Record 0 now carries signature 1. Jump to the end of the counter,
        // check object 1 there, then wrap: signature restarts at 1 and the
        // old record of object 0 (also 1) must not answer for the new ray.
        m.set_signature(u32::MAX - 1);
        m.begin_ray(2);
        assert_eq!(m.signature(), u32::MAX);
        m.check(1, || 5);
        m.begin_ray(2);
        assert_eq!(m.signature(), 1);
        assert_eq!(m.check(0, || 2), (2, false));
        assert_eq!(m.check(1, || 3), (3, false));
    }
}
