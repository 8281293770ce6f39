//! The bit table of non-empty voxels (paper §II, "Hashing": "a full-sized
//! array of one-bit entries to indicate whether or not each voxel is empty").
//!
//! Words are `usize` so the table works on 32-bit targets too.
//!
//! Invariant: bit `p` is set exactly when voxel `p` has a non-empty object
//! list. An empty voxel costs the traversal only this one bit test.

use bitvec::prelude::{BitVec, Lsb0};

/// One bit per voxel, set for non-empty voxels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct BitTable {
    bits: BitVec<usize, Lsb0>,
}

impl BitTable {
    /// All voxels empty.
    pub(crate) fn new(voxels: usize) -> BitTable {
        BitTable {
            bits: BitVec::repeat(false, voxels),
        }
    }

    /// Marks voxel `p` non-empty.
    pub(crate) fn set(&mut self, p: usize) {
        self.bits.set(p, true);
    }

    /// Is voxel `p` non-empty?
    #[inline]
    pub(crate) fn contains(&self, p: usize) -> bool {
        self.words().contains(p)
    }

    /// The raw words, for the hot loop: fetched once per ray, because
    /// bitvec's `as_raw_slice` decodes its tagged pointer on every call.
    #[inline]
    pub(crate) fn words(&self) -> BitWords<'_> {
        BitWords(self.bits.as_raw_slice())
    }

    /// Number of set bits.
    pub(crate) fn count_ones(&self) -> usize {
        self.bits.count_ones()
    }

    /// Indices of the set bits, ascending.
    pub(crate) fn iter_ones(&self) -> impl Iterator<Item = usize> + '_ {
        self.bits.iter_ones()
    }

    /// Bytes of storage (the paper's `s_b n³`).
    pub(crate) fn memory_bytes(&self) -> usize {
        core::mem::size_of_val(self.bits.as_raw_slice())
    }
}

/// The bit table's words, borrowed for one ray's walk.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BitWords<'a>(&'a [usize]);

impl BitWords<'_> {
    /// Is voxel `p` non-empty? The hot-loop test: one word load, shift, mask.
    /// `p` is always a valid voxel index (the walk never leaves the grid), so
    /// the slice's bounds check never fails and is well predicted.
    #[inline(always)]
    pub(crate) fn contains(self, p: usize) -> bool {
        let word = self.0[p / usize::BITS as usize];
        (word >> (p % usize::BITS as usize)) & 1 != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_and_test() {
        let mut t = BitTable::new(200);
        for p in [0, 63, 64, 199] {
            t.set(p);
        }
        for p in 0..200 {
            assert_eq!(t.contains(p), [0, 63, 64, 199].contains(&p));
        }
        assert_eq!(t.count_ones(), 4);
        assert_eq!(
            t.iter_ones().collect::<alloc::vec::Vec<_>>(),
            [0, 63, 64, 199]
        );
        assert_eq!(t.memory_bytes(), 32);
    }
}
