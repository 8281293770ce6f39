//! The paper's structure: one uniform grid of voxels over the scene's box,
//! a bit table of the non-empty ones, and a voxel table (the paper's hash,
//! or dense offsets) from a non-empty voxel to its list (§II).
//!
//! A ray is walked by the next-cell loop of `traverse`; each non-empty
//! voxel's list goes to the query's [`Collect`].

use alloc::borrow::Cow;
use alloc::vec::Vec;
use core::ops::{ControlFlow, Range};

use crate::bits::BitTable;
use crate::error::GridError;
use crate::fixed::Fixed;
use crate::hash::{DenseIndex, VoxelHash};
use crate::lists::{Layout, VoxelLists};
use crate::polygon::Polygon;
use crate::query::Collect;
use crate::ray::Ray;
use crate::refs::References;
use crate::spec::GridSpec;
use crate::stats::{Stats, count};
use crate::traverse::{CellSpan, Frame, NextCell, Visit};

/// The voxel table of either layout.
#[derive(Clone, Debug)]
pub(crate) enum Index<'a> {
    /// The paper's hash, from a voxel to its list number, and the lists'
    /// offsets.
    Hashed {
        hash: VoxelHash<'a>,
        offsets: Cow<'a, [u32]>,
    },
    /// An offset per voxel.
    Dense(DenseIndex<'a>),
}

/// A uniform grid's voxels and their lists; every array owned, or borrowed
/// from a baked grid's bytes (`bytes`).
#[derive(Clone, Debug)]
pub(crate) struct Uniform<'a> {
    spec: GridSpec,
    frame: Frame,
    layout: Layout,
    bits: BitTable<'a>,
    index: Index<'a>,
    refs: References<'a>,
}

/// Finding a voxel's list, monomorphised per layout.
trait Lists: Copy {
    fn list(self, p: usize) -> Range<usize>;
}

#[derive(Clone, Copy)]
struct HashedLists<'a> {
    hash: &'a VoxelHash<'a>,
    offsets: &'a [u32],
}

impl Lists for HashedLists<'_> {
    #[inline]
    fn list(self, p: usize) -> Range<usize> {
        match self.hash.get(p as u32) {
            Some(k) => self.offsets[k as usize] as usize..self.offsets[k as usize + 1] as usize,
            None => 0..0,
        }
    }
}

impl Lists for &DenseIndex<'_> {
    #[inline]
    fn list(self, p: usize) -> Range<usize> {
        self.range(p)
    }
}

/// The walk's visitor: looks up each non-empty voxel's list (the paper's
/// hash lookup) and hands it to the query.
struct ToLists<'a, L, C> {
    lists: L,
    refs: &'a [u32],
    delta: [Fixed; 3],
    collect: &'a mut C,
}

impl<L: Lists, C: Collect> Visit for ToLists<'_, L, C> {
    const ALL_VOXELS: bool = false;
    const COUNT: bool = C::COUNT;

    #[inline]
    fn voxel(&mut self, p: usize, _: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let cell = CellSpan::new(next, self.delta);
        let c = self.collect.stats();
        count!(C::COUNT, c.hash_lookups += 1);
        self.collect.cell(&self.refs[self.lists.list(p)], cell)
    }
}

/// What a structure checks of its lists beyond their own invariants: the
/// last (largest) of the increasing `cells` is a voxel of `spec`, and every
/// reference names one of the `primitives`.
pub(crate) fn check_in_range(
    spec: &GridSpec,
    cells: &[u32],
    refs: &[u32],
    primitives: u64,
) -> Result<(), GridError> {
    if let Some(&c) = cells.last()
        && c as usize >= spec.voxel_count()
    {
        return Err(GridError::BadVoxelLists {
            reason: "cell index outside the grid",
            at: cells.len() as u64 - 1,
        });
    }
    if let Some(i) = refs.iter().position(|&r| u64::from(r) >= primitives) {
        return Err(GridError::BadVoxelLists {
            reason: "primitive id out of range",
            at: i as u64,
        });
    }
    Ok(())
}

impl<'a> Uniform<'a> {
    /// The grid over `spec` with `lists` (numbered as the primitives are
    /// stored: `triangles` triangles, then `polygons`).
    pub(crate) fn new(
        spec: GridSpec,
        lists: VoxelLists,
        layout: Layout,
        triangles: usize,
        polygons: &[Polygon],
    ) -> Result<Uniform<'static>, GridError> {
        let primitives = triangles as u64 + polygons.len() as u64;
        check_in_range(&spec, lists.cells(), lists.refs(), primitives)?;
        let (cells, offsets, refs) = lists.into_parts();
        let mut bits = BitTable::new(spec.voxel_count());
        for &c in &cells {
            bits.set(c as usize);
        }
        let voxel_lists = cells.iter().enumerate().map(|(k, &cell)| {
            let voxel = spec.voxel_of(cell as usize);
            (
                offsets[k] as usize..offsets[k + 1] as usize,
                voxel,
                spec.overlap_box(voxel),
            )
        });
        let refs = References::new(refs, triangles, polygons, voxel_lists)?;
        let index = match layout {
            Layout::Hashed => Index::Hashed {
                hash: VoxelHash::new(&cells),
                offsets: Cow::Owned(offsets),
            },
            Layout::Dense => Index::Dense(DenseIndex::new(spec.voxel_count(), &cells, &offsets)),
        };
        Ok(Uniform {
            spec,
            frame: Frame::new(&spec),
            layout,
            bits,
            index,
            refs,
        })
    }

    /// The grid over `spec` from arrays checked by the caller (`bytes`):
    /// the bit table, the voxel table and the references of a grid without
    /// polygons.
    pub(crate) fn borrowed(
        spec: GridSpec,
        bits: BitTable<'a>,
        index: Index<'a>,
        refs: &'a [u32],
    ) -> Uniform<'a> {
        let layout = match index {
            Index::Hashed { .. } => Layout::Hashed,
            Index::Dense(_) => Layout::Dense,
        };
        Uniform {
            spec,
            frame: Frame::new(&spec),
            layout,
            bits,
            index,
            refs: References::borrowed(refs),
        }
    }

    /// The voxel table.
    pub(crate) fn index(&self) -> &Index<'a> {
        &self.index
    }

    /// The box and resolution.
    pub(crate) fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// The voxel-table layout.
    pub(crate) fn layout(&self) -> Layout {
        self.layout
    }

    /// The references and polygon cell records.
    pub(crate) fn refs(&self) -> &References<'a> {
        &self.refs
    }

    /// Number of non-empty voxels.
    pub(crate) fn occupied_voxels(&self) -> usize {
        self.bits.count_ones()
    }

    /// The bit table (for validation and diagnostics).
    pub(crate) fn bits(&self) -> &BitTable<'a> {
        &self.bits
    }

    /// The range of `refs` that is voxel `p`'s list (empty for an empty voxel).
    pub(crate) fn list(&self, p: usize) -> Range<usize> {
        match &self.index {
            Index::Hashed { hash, offsets } => HashedLists { hash, offsets }.list(p),
            Index::Dense(dense) => dense.list(p),
        }
    }

    /// Whether the bit table and the voxel table agree on the number of
    /// non-empty voxels (the hash's own count; the dense table is checked
    /// voxel by voxel by the caller).
    pub(crate) fn tables_agree(&self) -> bool {
        match &self.index {
            Index::Hashed { hash, offsets } => {
                let occupied = self.bits.count_ones();
                hash.len() == occupied && offsets.len() == occupied + 1
            }
            Index::Dense(_) => true,
        }
    }

    /// The constants the walks are set up from.
    pub(crate) fn frame(&self) -> &Frame {
        &self.frame
    }

    /// Sets rays up in f32 where they can be (`Frame::with_f32_setup`).
    pub(crate) fn set_f32_setup(&mut self, on: bool) {
        self.frame = self.frame.with_f32_setup(on);
    }

    /// Sets up the walk of `ray`, or `None` if it misses the box.
    #[inline]
    pub(crate) fn walk(&self, ray: &Ray) -> Option<NextCell> {
        NextCell::new(&self.frame, ray)
    }

    /// Walks `walk` through the voxels, handing each non-empty voxel's list
    /// to `collect` until it breaks.
    #[inline]
    pub(crate) fn trace<C: Collect>(&self, walk: NextCell, collect: &mut C, stats: &mut Stats) {
        let refs = &self.refs.refs;
        let delta = walk.delta();
        match &self.index {
            Index::Hashed { hash, offsets } => {
                let mut v = ToLists {
                    lists: HashedLists { hash, offsets },
                    refs,
                    delta,
                    collect,
                };
                let _ = walk.run(&self.bits, &mut v, stats);
            }
            Index::Dense(dense) => {
                let mut v = ToLists {
                    lists: dense,
                    refs,
                    delta,
                    collect,
                };
                let _ = walk.run(&self.bits, &mut v, stats);
            }
        }
    }

    /// Walks every voxel of `walk`, empty ones included (diagnostics).
    pub(crate) fn walk_all<V: Visit>(&self, walk: NextCell, v: &mut V) {
        let _ = walk.run(&self.bits, v, &mut Stats::default());
    }

    /// Bytes of the bit table and of the voxel table.
    pub(crate) fn table_bytes(&self) -> (usize, usize) {
        let table = match &self.index {
            Index::Hashed { hash, offsets } => {
                hash.memory_bytes() + offsets.len() * core::mem::size_of::<u32>()
            }
            Index::Dense(d) => d.memory_bytes(),
        };
        (self.bits.memory_bytes(), table)
    }

    /// The lists in builder form (primitive numbers as stored), for
    /// serialisation and validation.
    pub(crate) fn voxel_lists(&self, triangles: usize) -> VoxelLists {
        let occupied = self.bits.count_ones();
        let mut cells = Vec::with_capacity(occupied);
        let mut offsets = Vec::with_capacity(occupied + 1);
        let mut refs = Vec::with_capacity(self.refs.refs.len());
        offsets.push(0);
        for p in self.bits.iter_ones() {
            cells.push(p as u32);
            for &r in &self.refs.refs[self.list(p)] {
                refs.push(self.refs.primitive_of(r, triangles));
            }
            offsets.push(refs.len() as u32);
        }
        // The grid's own lists satisfy every invariant `new` checks.
        VoxelLists::from_parts_unchecked(cells, offsets, refs)
    }
}
