//! The voxel table: from a non-empty voxel's linear index to its object list
//! (paper §II, "Hashing": "only non-null entries need consume space").
//!
//! Lists are stored CSR-style for both layouts: one `offsets` array and one
//! `refs` array, list `k` being `refs[offsets[k]..offsets[k + 1]]` — no
//! allocation per voxel.
//! - [`VoxelHash`]: an open-addressing hash table (hashbrown, with a fixed
//!   foldhash seed since `no_std` has no random state) from voxel index to
//!   list number. Space grows with the non-empty voxels only.
//! - [`DenseIndex`]: an offset per voxel, no hash: one load instead of a
//!   probe, 4 bytes for every voxel, empty or not. Selectable when the grid is
//!   built, so the paper's space/speed trade-off can be measured.
//!
//! The paper keeps `p` reduced modulo the table size M inside the loop so
//! that the hash index is `p` itself; we keep the unreduced `p` because the
//! bit table is addressed by it, and hash only when the bit says the voxel
//! is non-empty, which is when the paper consults its table too.

use alloc::vec::Vec;
use core::hash::BuildHasher;
use core::ops::Range;

use foldhash::fast::FixedState;
use hashbrown::HashTable;

/// Seed of the fixed hasher: any constant works, it only has to be the same
/// on every target so that builds are reproducible.
const HASH_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

/// Hash table from voxel index to list number.
#[derive(Clone, Debug)]
pub(crate) struct VoxelHash {
    table: HashTable<(u32, u32)>,
    hasher: FixedState,
}

impl VoxelHash {
    /// A table for the given non-empty voxels (`cells[k]` has list `k`).
    pub(crate) fn new(cells: &[u32]) -> VoxelHash {
        let hasher = FixedState::with_seed(HASH_SEED);
        let mut table = HashTable::with_capacity(cells.len());
        for (k, &cell) in cells.iter().enumerate() {
            let h = hasher.hash_one(cell);
            table.insert_unique(h, (cell, k as u32), |e| hasher.hash_one(e.0));
        }
        VoxelHash { table, hasher }
    }

    /// The list number of voxel `p`, if it is non-empty.
    #[inline]
    pub(crate) fn get(&self, p: u32) -> Option<u32> {
        let h = self.hasher.hash_one(p);
        self.table.find(h, |e| e.0 == p).map(|e| e.1)
    }

    /// Number of voxels stored.
    pub(crate) fn len(&self) -> usize {
        self.table.len()
    }

    /// Bytes allocated by the table (the paper's `s_h R / λ`).
    pub(crate) fn memory_bytes(&self) -> usize {
        self.table.allocation_size()
    }
}

/// An offset per voxel: voxel `p`'s list is `offsets[p]..offsets[p + 1]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct DenseIndex {
    offsets: Vec<u32>,
}

impl DenseIndex {
    /// Builds the per-voxel offsets from the sparse CSR form.
    pub(crate) fn new(voxels: usize, cells: &[u32], offsets: &[u32]) -> DenseIndex {
        let mut dense = Vec::with_capacity(voxels + 1);
        let mut next = 0usize;
        for p in 0..voxels {
            while next < cells.len() && (cells[next] as usize) < p {
                next += 1;
            }
            dense.push(offsets[next.min(cells.len())]);
        }
        dense.push(offsets[cells.len()]);
        DenseIndex { offsets: dense }
    }

    /// The list of voxel `p` (empty if the voxel is empty).
    #[inline]
    pub(crate) fn range(&self, p: usize) -> Range<usize> {
        self.offsets[p] as usize..self.offsets[p + 1] as usize
    }

    /// Bytes of the offsets.
    pub(crate) fn memory_bytes(&self) -> usize {
        self.offsets.len() * core::mem::size_of::<u32>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
