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

/// One object's record: the signature of the last ray checked against it,
/// and what that check found (`R`: nothing for a triangle). A caller may
/// give a [`crate::ScratchView`] its triangles' records in a buffer of its
/// own ([`crate::ScratchView::with_buffer`]), e.g. a `static` array on a
/// device without a heap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SignatureRecord<R = ()> {
    signature: u32,
    result: R,
}

impl SignatureRecord {
    /// A record no ray has been checked against (for initialising buffers).
    pub const EMPTY: SignatureRecord = SignatureRecord {
        signature: 0,
        result: (),
    };
}

/// Where a mailbox's records live.
#[derive(Debug)]
enum Store<'b, R> {
    /// Sized to the grid on first use.
    Owned(Vec<SignatureRecord<R>>),
    /// The caller's buffer; objects beyond its end get no record.
    Borrowed(&'b mut [SignatureRecord<R>]),
}

impl<R> Store<'_, R> {
    fn records(&mut self) -> &mut [SignatureRecord<R>] {
        match self {
            Store::Owned(v) => v,
            Store::Borrowed(b) => b,
        }
    }
}

/// Per-object records of the last ray signature and its result.
///
/// `R` is what a repeated check gets back: `()` for triangles (their hit is
/// already folded into the ray's nearest-so-far hit when first computed), the
/// plane intersection for polygons.
#[derive(Debug)]
pub(crate) struct Mailbox<'b, R> {
    records: Store<'b, R>,
    /// The number of objects the records were last reset for.
    objects: usize,
    signature: u32,
}

impl<R> Default for Mailbox<'_, R> {
    fn default() -> Self {
        Mailbox {
            records: Store::Owned(Vec::new()),
            objects: 0,
            signature: 0,
        }
    }
}

/// A clone owns its records (a clone of a borrowed buffer cannot borrow it).
impl<R: Copy> Clone for Mailbox<'_, R> {
    fn clone(&self) -> Self {
        let records = match &self.records {
            Store::Owned(v) => v.clone(),
            Store::Borrowed(b) => b.to_vec(),
        };
        Mailbox {
            records: Store::Owned(records),
            objects: self.objects,
            signature: self.signature,
        }
    }
}

impl<'b, R: Copy + Default> Mailbox<'b, R> {
    /// A mailbox whose records are `buffer`'s (see [`SignatureRecord`]).
    pub(crate) fn borrowing(buffer: &'b mut [SignatureRecord<R>]) -> Mailbox<'b, R> {
        Mailbox {
            records: Store::Borrowed(buffer),
            // Forces a reset on first use: no grid has this many objects.
            objects: usize::MAX,
            signature: 0,
        }
    }

    /// Starts a new ray over `objects` objects: gives it a fresh signature.
    /// Records are not touched, except once every 2^32 − 1 rays when the
    /// counter wraps, and when the number of objects changes.
    #[inline]
    pub(crate) fn begin_ray(&mut self, objects: usize) {
        if self.objects != objects {
            match &mut self.records {
                Store::Owned(v) => {
                    v.clear();
                    v.resize(objects, SignatureRecord::default());
                }
                Store::Borrowed(b) => b.fill(SignatureRecord::default()),
            }
            self.objects = objects;
            self.signature = 0;
        }
        self.signature = match self.signature.checked_add(1) {
            Some(s) => s,
            None => {
                self.records.records().fill(SignatureRecord::default());
                1
            }
        };
    }

    /// The records as one query reads and writes them.
    #[inline]
    pub(crate) fn for_ray(&mut self) -> Signatures<'_, R> {
        Signatures {
            signature: self.signature,
            records: self.records.records(),
        }
    }

    #[cfg(test)]
    pub(crate) fn signature(&self) -> u32 {
        self.signature
    }

    #[cfg(test)]
    pub(crate) fn set_signature(&mut self, s: u32) {
        self.signature = s;
    }
}

/// One ray's view of a [`Mailbox`]: its signature and the records.
#[derive(Debug)]
pub(crate) struct Signatures<'a, R> {
    records: &'a mut [SignatureRecord<R>],
    signature: u32,
}

impl<R: Copy> Signatures<'_, R> {
    /// The recorded result for object `id` if this ray has checked it
    /// already (`true`), or `compute()`'s, recorded (`false`). An object
    /// beyond a borrowed buffer's end is computed every time: slower, the
    /// same answer.
    #[inline]
    pub(crate) fn check(&mut self, id: usize, compute: impl FnOnce() -> R) -> (R, bool) {
        let Some(record) = self.records.get_mut(id) else {
            return (compute(), false);
        };
        if record.signature == self.signature {
            (record.result, true)
        } else {
            let r = compute();
            *record = SignatureRecord {
                signature: self.signature,
                result: r,
            };
            (r, false)
        }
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
            m.for_ray().check(1, || {
                calls += 1;
                7
            }),
            (7, false)
        );
        assert_eq!(
            m.for_ray().check(1, || {
                calls += 1;
                9
            }),
            (7, true)
        );
        assert_eq!(calls, 1);
        m.begin_ray(3);
        assert_eq!(m.for_ray().check(1, || 9), (9, false));
    }

    #[test]
    fn wrap_around_clears_records() {
        let mut m: Mailbox<u8> = Mailbox::default();
        m.begin_ray(2);
        m.for_ray().check(0, || 1);
        // Record 0 now carries signature 1. Jump to the end of the counter,
        // check object 1 there, then wrap: signature restarts at 1 and the
        // old record of object 0 (also 1) must not answer for the new ray.
        m.set_signature(u32::MAX - 1);
        m.begin_ray(2);
        assert_eq!(m.signature(), u32::MAX);
        m.for_ray().check(1, || 5);
        m.begin_ray(2);
        assert_eq!(m.signature(), 1);
        assert_eq!(m.for_ray().check(0, || 2), (2, false));
        assert_eq!(m.for_ray().check(1, || 3), (3, false));
    }

    #[test]
    fn a_borrowed_buffer_records_what_fits() {
        let mut buffer = [SignatureRecord::EMPTY; 2];
        let mut m = Mailbox::borrowing(&mut buffer);
        m.begin_ray(3);
        let mut r = m.for_ray();
        assert_eq!(r.check(1, || ()), ((), false));
        assert_eq!(r.check(1, || ()), ((), true));
        // Object 2 has no record: computed every time.
        assert_eq!(r.check(2, || ()), ((), false));
        assert_eq!(r.check(2, || ()), ((), false));
        m.begin_ray(3);
        assert_eq!(m.for_ray().check(1, || ()), ((), false));
        // Another grid's object count resets the records.
        m.set_signature(7);
        m.begin_ray(2);
        assert_eq!(m.signature(), 1);
        drop(m);
        assert_eq!(buffer, [SignatureRecord::EMPTY; 2]);
    }
}
