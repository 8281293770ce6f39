//! The bit table of non-empty voxels (paper §II, "Hashing": "a full-sized
//! array of one-bit entries to indicate whether or not each voxel is empty").
//!
//! Words are `u32` on every target, so that a table baked on a 64-bit host
//! is read in place by a 32-bit device.
//!
//! Invariant: bit `p` is set exactly when voxel `p` has a non-empty object
//! list. An empty voxel costs the traversal only this one bit test.

use alloc::borrow::Cow;
use alloc::vec;

/// Bits per word of the table.
const WORD: usize = u32::BITS as usize;

/// One bit per voxel, set for non-empty voxels: bit `p` is bit `p % 32` of
/// word `p / 32`. The words are owned, or borrowed from a baked grid's
/// bytes (`bytes`), where they are stored as they are here.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct BitTable<'a> {
    words: Cow<'a, [u32]>,
}

/// Number of words of a table of `voxels` bits.
pub(crate) fn words_for(voxels: usize) -> usize {
    voxels.div_ceil(WORD)
}

impl<'a> BitTable<'a> {
    /// All bits clear.
    pub(crate) fn new(voxels: usize) -> BitTable<'static> {
        BitTable {
            words: Cow::Owned(vec![0; words_for(voxels)]),
        }
    }

    /// A table over words checked by the caller (`bytes` compares them with
    /// the ones [`bit_words`] derives from the lists).
    pub(crate) fn borrowed(words: &'a [u32]) -> BitTable<'a> {
        BitTable {
            words: Cow::Borrowed(words),
        }
    }

    /// Sets bit `p`.
    pub(crate) fn set(&mut self, p: usize) {
        self.words.to_mut()[p / WORD] |= 1 << (p % WORD);
    }

    /// Whether bit `p` is set.
    #[inline]
    pub(crate) fn contains(&self, p: usize) -> bool {
        self.words().contains(p)
    }

    /// The words, for the walk's inner loop.
    #[inline]
    pub(crate) fn words(&self) -> BitWords<'_> {
        BitWords(&self.words)
    }

    /// The words as stored.
    pub(crate) fn raw(&self) -> &[u32] {
        &self.words
    }

    /// Number of set bits.
    pub(crate) fn count_ones(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The set bits, increasing.
    pub(crate) fn iter_ones(&self) -> impl Iterator<Item = usize> + '_ {
        self.words.iter().enumerate().flat_map(|(i, &w)| {
            let mut w = w;
            core::iter::from_fn(move || {
                (w != 0).then(|| {
                    let b = w.trailing_zeros() as usize;
                    w &= w - 1;
                    i * WORD + b
                })
            })
        })
    }

    /// Bytes of the table.
    pub(crate) fn memory_bytes(&self) -> usize {
        core::mem::size_of_val(&*self.words)
    }
}

/// The words of the bit table of `voxels` voxels whose set bits are
/// `cells` (strictly increasing, each below `voxels`), one at a time: what
/// [`BitTable::new`] and [`BitTable::set`] make, without allocating, so that
/// a borrowed table can be checked against its lists.
pub(crate) fn bit_words(voxels: usize, cells: &[u32]) -> impl Iterator<Item = u32> + '_ {
    let mut next = 0usize;
    (0..words_for(voxels)).map(move |i| {
        let mut w = 0u32;
        while let Some(&c) = cells.get(next) {
            if c as usize / WORD != i {
                break;
            }
            w |= 1 << (c as usize % WORD);
            next += 1;
        }
        w
    })
}

/// The bit table's words, borrowed for the walk.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BitWords<'a>(&'a [u32]);

impl BitWords<'_> {
    /// Whether bit `p` is set.
    #[inline(always)]
    pub(crate) fn contains(self, p: usize) -> bool {
        let word = self.0[p / WORD];
        (word >> (p % WORD)) & 1 != 0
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
        assert_eq!(t.memory_bytes(), 28);
        let cells = [0u32, 63, 64, 199];
        let words: alloc::vec::Vec<u32> = bit_words(200, &cells).collect();
        assert_eq!(words, t.raw());
        assert_eq!(BitTable::borrowed(&words), t);
    }
}
