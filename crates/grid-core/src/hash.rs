//! The voxel table: from a non-empty voxel's linear index to its object list
//! (paper §II, "Hashing": "only non-null entries need consume space").
//!
//! Lists are stored CSR-style for both layouts: one `offsets` array and one
//! `refs` array, list `k` being `refs[offsets[k]..offsets[k + 1]]` — no
//! allocation per voxel.
//! - [`VoxelHash`]: the paper's open hash table from voxel index to list
//!   number. Space grows with the non-empty voxels only.
//! - [`DenseIndex`]: an offset per voxel, no hash: one load instead of a
//!   probe, 4 bytes for every voxel, empty or not. Selectable when the grid is
//!   built, so the paper's space/speed trade-off can be measured.
//!
//! The paper keeps `p` reduced modulo the table size M inside the loop so
//! that the hash index is `p` itself; we keep the unreduced `p` because the
//! bit table is addressed by it, and hash only when the bit says the voxel
//! is non-empty, which is when the paper consults its table too.
//!
//! # Why not a general hash map
//! The bit table already says whether a voxel is in the table, so every
//! lookup the walk makes is a hit. A general map (hashbrown, which we used
//! first) pays for fast *misses* with control bytes and group probes; this
//! table hashes with one multiply (Fibonacci hashing, so the regular
//! strides of a surface's voxels do not collide the way the paper's
//! `p mod M` does unless n is odd) and probes linearly, a handful of
//! instructions for the usual one or two probes. On the shared ray sets it
//! took 3–16% off the time per ray (docs/benchmarks.md, performance log). As
//! the paper says, each entry carries the voxel's identifier, "necessary
//! because more than one voxel may hash to the same location".

use alloc::borrow::Cow;
use alloc::vec;
use core::ops::Range;

/// The key of an unused slot: never a voxel index, since a grid has at most
/// [`crate::MAX_VOXELS`] = 2^31 voxels.
const EMPTY: u32 = u32::MAX;

/// Fibonacci hashing's multiplier: 2^32 / φ, odd.
const GOLDEN: u32 = 0x9e37_79b9;

/// Open-addressing hash table from voxel index to list number: slot `h(p)`
/// or the first slot after it holding `p`, with the load factor λ kept at
/// most 1/2 (short probe runs, and always an empty slot to stop a lookup
/// for a voxel that is not in the table).
#[derive(Clone, Debug)]
pub(crate) struct VoxelHash<'a> {
    /// [voxel index, list number], or [`EMPTY`, 0]; owned, or borrowed
    /// from a baked grid's bytes, where the slots are stored as here.
    slots: Cow<'a, [[u32; 2]]>,
    /// `32 − log2(slots.len())`: the top bits of the product are the slot.
    shift: u32,
    /// Number of voxels stored.
    len: usize,
}

/// The number of slots of the table of `cells` voxels: a power of two, at
/// least two so that one is always empty; λ ≤ 1/2.
pub(crate) fn slots_for(cells: usize) -> usize {
    (2 * cells).next_power_of_two().max(2)
}

impl<'a> VoxelHash<'a> {
    /// A table for the given non-empty voxels (`cells[k]` has list `k`;
    /// distinct, each below [`crate::MAX_VOXELS`]).
    pub(crate) fn new(cells: &[u32]) -> VoxelHash<'static> {
        let size = slots_for(cells.len());
        let mut slots = vec![[EMPTY, 0]; size];
        let shift = 32 - size.trailing_zeros();
        let mask = size - 1;
        for (k, &cell) in cells.iter().enumerate() {
            let mut i = home(cell, shift);
            while slots[i][0] != EMPTY {
                i = (i + 1) & mask;
            }
            slots[i] = [cell, k as u32];
        }
        VoxelHash {
            slots: Cow::Owned(slots),
            shift,
            len: cells.len(),
        }
    }

    /// The table stored in `slots` for the voxels `cells` (strictly
    /// increasing), if it is the one [`VoxelHash::new`] makes: as many
    /// slots, each occupied slot holding `[cells[k], k]` for some `k`, as
    /// many occupied slots as cells (so at least half are empty, and every
    /// lookup ends), and each cell `k` found by the probe from its home
    /// slot past cells inserted before it only, which is where `new`,
    /// inserting in the order of `k`, puts it. Checked without allocating:
    /// a device reads the table where it lies.
    pub(crate) fn borrowed(slots: &'a [[u32; 2]], cells: &[u32]) -> Option<VoxelHash<'a>> {
        let size = slots.len();
        if size != slots_for(cells.len()) {
            return None;
        }
        let shift = 32 - size.trailing_zeros();
        let mut occupied = 0usize;
        for &[key, list] in slots {
            if key == EMPTY {
                // As `new` leaves it, so that the bytes round-trip.
                if list != 0 {
                    return None;
                }
                continue;
            }
            occupied += 1;
            if cells.get(list as usize) != Some(&key) {
                return None;
            }
        }
        if occupied != cells.len() {
            return None;
        }
        let placed = |k: usize, cell: u32| {
            let mut i = home(cell, shift);
            loop {
                let [key, list] = slots[i];
                if key == cell {
                    return list as usize == k;
                }
                // An empty slot, or a cell inserted after this one, where
                // `new` would have put this one.
                if key == EMPTY || list as usize >= k {
                    return false;
                }
                i = (i + 1) & (size - 1);
            }
        };
        cells
            .iter()
            .enumerate()
            .all(|(k, &c)| placed(k, c))
            .then_some(VoxelHash {
                slots: Cow::Borrowed(slots),
                shift,
                len: cells.len(),
            })
    }

    /// The slots as stored.
    pub(crate) fn raw(&self) -> &[[u32; 2]] {
        &self.slots
    }

    /// The home slot of voxel `p`.
    #[inline(always)]
    fn slot(&self, p: u32) -> usize {
        home(p, self.shift)
    }

    /// The list number of voxel `p`, if it is non-empty.
    #[inline]
    pub(crate) fn get(&self, p: u32) -> Option<u32> {
        let mask = self.slots.len() - 1;
        let mut i = self.slot(p);
        loop {
            let [key, list] = self.slots[i];
            if key == p {
                return Some(list);
            }
            if key == EMPTY {
                return None;
            }
            i = (i + 1) & mask;
        }
    }

    /// Number of voxels stored.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Bytes allocated by the table (the paper's `s_h R / λ`).
    pub(crate) fn memory_bytes(&self) -> usize {
        core::mem::size_of_val(&*self.slots)
    }
}

/// The home slot of voxel `p` in a table of `2^(32 − shift)` slots.
#[inline(always)]
fn home(p: u32, shift: u32) -> usize {
    // `shift` is at most 31; a one-slot table cannot occur (`slots_for`).
    (p.wrapping_mul(GOLDEN) >> shift) as usize
}

/// An offset per voxel: voxel `p`'s list is `offsets[p]..offsets[p + 1]`.
/// Owned, or borrowed from a baked grid's bytes (stored as here).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct DenseIndex<'a> {
    offsets: Cow<'a, [u32]>,
}

impl<'a> DenseIndex<'a> {
    /// Builds the per-voxel offsets from the sparse CSR form.
    pub(crate) fn new(voxels: usize, cells: &[u32], offsets: &[u32]) -> DenseIndex<'static> {
        DenseIndex {
            offsets: Cow::Owned(dense_offsets(voxels, cells, offsets).collect()),
        }
    }

    /// The stored per-voxel offsets, if they are the ones [`DenseIndex::new`]
    /// makes from the CSR form (`cells`, `offsets`: checked lists).
    pub(crate) fn borrowed(
        stored: &'a [u32],
        voxels: usize,
        cells: &[u32],
        offsets: &[u32],
    ) -> Option<DenseIndex<'a>> {
        (stored.len() == voxels + 1
            && dense_offsets(voxels, cells, offsets).eq(stored.iter().copied()))
        .then_some(DenseIndex {
            offsets: Cow::Borrowed(stored),
        })
    }

    /// The offsets as stored.
    pub(crate) fn raw(&self) -> &[u32] {
        &self.offsets
    }

    /// The range of the lists' references that is voxel `p`'s list.
    #[inline]
    pub(crate) fn range(&self, p: usize) -> Range<usize> {
        self.offsets[p] as usize..self.offsets[p + 1] as usize
    }

    /// Bytes of the offsets.
    pub(crate) fn memory_bytes(&self) -> usize {
        core::mem::size_of_val(&*self.offsets)
    }
}

/// The per-voxel offsets of the CSR lists `cells`, `offsets` (checked:
/// `offsets` has `cells.len() + 1` entries), one at a time: an empty voxel
/// gets the start of the next list, so that its range is empty.
fn dense_offsets<'l>(
    voxels: usize,
    cells: &'l [u32],
    offsets: &'l [u32],
) -> impl Iterator<Item = u32> + 'l {
    let mut next = 0usize;
    (0..voxels)
        .map(move |p| {
            while next < cells.len() && (cells[next] as usize) < p {
                next += 1;
            }
            offsets[next.min(cells.len())]
        })
        .chain(core::iter::once(offsets[cells.len()]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn hash_round_trips(mut cells in proptest::collection::vec(0u32..1_000_000, 0..300)) {
            cells.sort_unstable();
            cells.dedup();
            let h = VoxelHash::new(&cells);
            prop_assert_eq!(h.len(), cells.len());
            for (k, &c) in cells.iter().enumerate() {
                prop_assert_eq!(h.get(c), Some(k as u32));
            }
            for probe in 0..2000u32 {
                let p = probe * 499;
                prop_assert_eq!(h.get(p).is_some(), cells.binary_search(&p).is_ok());
            }
        }

        /// Keys that share home slots (multiples of a power of two, a
        /// surface's regular strides) still round-trip, and a table built
        /// full to its load limit stops on an empty slot for absent keys.
        /// The stored table is accepted exactly as `new` makes it: any
        /// other arrangement of the same slots, or a wrong entry, is not.
        #[test]
        fn a_borrowed_table_is_the_built_one(mut cells in proptest::collection::vec(0u32..4096, 1..80), swap in any::<(usize, usize)>()) {
            cells.sort_unstable();
            cells.dedup();
            let built = VoxelHash::new(&cells);
            let slots = built.raw().to_vec();
            let view = VoxelHash::borrowed(&slots, &cells).expect("the built table");
            for &c in &cells {
                prop_assert_eq!(view.get(c), built.get(c));
            }
            let mut moved = slots.clone();
            moved.swap(swap.0 % slots.len(), swap.1 % slots.len());
            prop_assert_eq!(VoxelHash::borrowed(&moved, &cells).is_some(), moved == slots);
            prop_assert!(VoxelHash::borrowed(&slots[1..], &cells).is_none());
        }

        #[test]
        fn hash_handles_clustered_keys(count in 1usize..600, stride_log in 0u32..20) {
            let cells: Vec<u32> = (0..count as u32).map(|k| k << stride_log).filter(|&c| c < 1 << 31).collect();
            let h = VoxelHash::new(&cells);
            prop_assert!(2 * h.len() <= h.slots.len());
            for (k, &c) in cells.iter().enumerate() {
                prop_assert_eq!(h.get(c), Some(k as u32));
            }
            prop_assert_eq!(h.get((1 << 31) - 1), None);
        }

        #[test]
        fn dense_matches_sparse(mut cells in proptest::collection::vec(0u32..500, 0..100)) {
            cells.sort_unstable();
            cells.dedup();
            let offsets: Vec<u32> = (0..=cells.len() as u32).map(|k| k * 3).collect();
            let d = DenseIndex::new(500, &cells, &offsets);
            for p in 0..500usize {
                let want = match cells.binary_search(&(p as u32)) {
                    Ok(k) => offsets[k] as usize..offsets[k + 1] as usize,
                    Err(_) => 0..0,
                };
                let got = d.range(p);
                prop_assert_eq!(got.len(), want.len());
                if !want.is_empty() {
                    prop_assert_eq!(got, want);
                }
            }
        }
    }
}
