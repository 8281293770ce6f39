//! Voxel lists in the form a builder hands them over (paper §II: "Each
//! voxel has a list of the objects which intersect with it"), and the
//! layouts of the voxel table that finds them.
//!
//! Invariants of a [`VoxelLists`], checked by [`VoxelLists::new`] so that
//! every value of the type has them: one list per listed voxel, voxels
//! strictly increasing, each list non-empty and strictly increasing. That
//! the voxels and primitive numbers are in range of a particular grid is
//! checked by the grid that takes the lists.

use alloc::vec::Vec;

use crate::child::NestedChild;
use crate::error::GridError;

/// How a non-empty voxel's index finds its list.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// Bit table plus a hash table of the non-empty voxels (the paper's
    /// scheme): space only for non-empty voxels.
    #[default]
    Hashed,
    /// Bit table plus an offset for every voxel: no hash probe, 4 bytes per
    /// voxel.
    Dense,
}

/// Voxel lists in CSR form: list `k` belongs to voxel `cells()[k]` (a
/// linear index) and holds the primitive numbers
/// `refs()[offsets()[k]..offsets()[k + 1]]`, numbered as the grid stores
/// its primitives (triangles first, then polygons).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VoxelLists {
    cells: Vec<u32>,
    offsets: Vec<u32>,
    refs: Vec<u32>,
}

impl VoxelLists {
    /// Lists from their three arrays: `cells` strictly increasing,
    /// `offsets` with `cells.len() + 1` entries from 0 to `refs.len()`,
    /// each list non-empty and strictly increasing. Anything else is
    /// [`GridError::BadVoxelLists`], naming the offending position.
    pub fn new(
        cells: Vec<u32>,
        offsets: Vec<u32>,
        refs: Vec<u32>,
    ) -> Result<VoxelLists, GridError> {
        check_voxel_lists(&cells, &offsets, &refs)?;
        Ok(VoxelLists {
            cells,
            offsets,
            refs,
        })
    }

    /// No lists at all (an empty grid).
    pub fn empty() -> VoxelLists {
        VoxelLists {
            cells: Vec::new(),
            offsets: alloc::vec![0],
            refs: Vec::new(),
        }
    }

    /// The linear indices of the listed voxels, increasing.
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// Where each list starts in [`VoxelLists::refs`], plus the end.
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// The primitive numbers of all lists, list after list.
    pub fn refs(&self) -> &[u32] {
        &self.refs
    }

    /// List `k`: the primitives of voxel `cells()[k]`.
    pub fn list(&self, k: usize) -> &[u32] {
        &self.refs[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }

    /// Lists a grid has already checked (its own, for serialisation).
    pub(crate) fn from_parts_unchecked(
        cells: Vec<u32>,
        offsets: Vec<u32>,
        refs: Vec<u32>,
    ) -> VoxelLists {
        debug_assert!(VoxelLists::new(cells.clone(), offsets.clone(), refs.clone()).is_ok());
        VoxelLists {
            cells,
            offsets,
            refs,
        }
    }

    /// The three arrays, for a grid to take over.
    pub(crate) fn into_parts(self) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
        (self.cells, self.offsets, self.refs)
    }
}

/// The lists of a nested grid (Jevans and Wyvill's adaptive subdivision,
/// one level deep): its non-empty top voxels, each cut into its own
/// power-of-two sub-grid ([`crate::SubGrid`]), and the lists of all their
/// sub-voxels, top voxel after top voxel, each top voxel's sub-voxels in
/// their linear order.
///
/// Invariants, checked by [`NestedLists::new`]: `cells` strictly
/// increasing; one `log2` per cell, each axis at most
/// [`crate::MAX_SUBDIVISION_LOG2`]; `offsets` one entry per sub-voxel of
/// all cells plus one, from 0 to `refs.len()`, never decreasing; each
/// sub-voxel's list strictly increasing (empty lists allowed).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NestedLists {
    pub(crate) cells: Vec<u32>,
    pub(crate) log2: Vec<[u8; 3]>,
    /// Where each top voxel's sub-voxels start, plus the end.
    pub(crate) first_sub: Vec<u32>,
    pub(crate) offsets: Vec<u32>,
    pub(crate) refs: Vec<u32>,
    /// The child grids, each after its parent ([`NestedChild`]).
    pub(crate) children: Vec<NestedChild>,
}

impl NestedLists {
    /// Lists from their arrays (see the type's invariants); anything else
    /// is [`GridError::BadVoxelLists`] naming the offending position.
    pub fn new(
        cells: Vec<u32>,
        log2: Vec<[u8; 3]>,
        offsets: Vec<u32>,
        refs: Vec<u32>,
    ) -> Result<NestedLists, GridError> {
        NestedLists::with_children(cells, log2, Vec::new(), offsets, refs)
    }

    /// Lists with child grids ([`NestedChild`]): the sub-voxels of the top
    /// level come first in `offsets`, then each child's, child after child;
    /// a top voxel replaced by a child has subdivision `[0; 3]` and no
    /// sub-voxels. Checked as [`NestedLists::new`] checks, and that each
    /// child's parent is the top level or an earlier child at most
    /// [`crate::MAX_CHILD_DEPTH`] deep, its voxel is one of the parent's
    /// cells and no other child's, and its cells lie in its grid.
    pub fn with_children(
        cells: Vec<u32>,
        log2: Vec<[u8; 3]>,
        children: Vec<NestedChild>,
        offsets: Vec<u32>,
        refs: Vec<u32>,
    ) -> Result<NestedLists, GridError> {
        if log2.len() != cells.len() {
            return bad("one subdivision per cell", log2.len().min(cells.len()));
        }
        let marks = check_children(&cells, &log2, &children)?;
        let mut first_sub = Vec::with_capacity(cells.len() + 1);
        let mut subs = 0u64;
        let levels = core::iter::once((&cells[..], &log2[..]))
            .chain(children.iter().map(|c| (&c.cells[..], &c.log2[..])));
        for (level, (c, l)) in levels.enumerate() {
            let marked = |cell: u32| marks.binary_search(&(level as u32, cell)).is_ok();
            count_subs(c, l.iter().copied(), marked, &mut subs, |f| {
                first_sub.push(f)
            })?;
        }
        first_sub.push(subs as u32);
        check_sub_lists(subs, &offsets, &refs)?;
        Ok(NestedLists {
            cells,
            log2,
            first_sub,
            offsets,
            refs,
            children,
        })
    }

    /// The child grids, each after its parent.
    pub fn children(&self) -> &[NestedChild] {
        &self.children
    }

    /// The linear indices of the non-empty top voxels, increasing.
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// log2 of each top voxel's sub-resolution per axis.
    pub fn log2(&self) -> &[[u8; 3]] {
        &self.log2
    }

    /// Where each sub-voxel's list starts in [`NestedLists::refs`], plus the end.
    pub fn offsets(&self) -> &[u32] {
        &self.offsets
    }

    /// The primitive numbers of all lists, list after list.
    pub fn refs(&self) -> &[u32] {
        &self.refs
    }

    /// The index of top voxel `k`'s first sub-voxel among all sub-voxels.
    pub fn first_sub(&self, k: usize) -> u32 {
        self.first_sub[k]
    }

    /// Sub-voxel `s`'s list (`s` counted over all top voxels).
    pub fn list(&self, s: usize) -> &[u32] {
        &self.refs[self.offsets[s] as usize..self.offsets[s + 1] as usize]
    }
}

/// [`GridError::BadVoxelLists`] naming `reason` and the position `at`.
fn bad<T>(reason: &'static str, at: usize) -> Result<T, GridError> {
    Err(GridError::BadVoxelLists {
        reason,
        at: at as u64,
    })
}

/// That the offsets end at the number of references.
fn check_last_offset(offsets: &[u32], refs: &[u32]) -> Result<(), GridError> {
    if offsets.last().map(|&o| o as usize) != Some(refs.len()) {
        return bad(
            "the last offset must equal the number of references",
            offsets.len().saturating_sub(1),
        );
    }
    Ok(())
}

/// That the cells are strictly increasing.
fn check_increasing(cells: &[u32]) -> Result<(), GridError> {
    for (k, w) in cells.windows(2).enumerate() {
        if w[0] >= w[1] {
            return bad("cells must be strictly increasing", k + 1);
        }
    }
    Ok(())
}

/// The invariants of [`VoxelLists`], checked on the three arrays wherever
/// they lie (a builder's vectors, or a baked grid's bytes).
pub(crate) fn check_voxel_lists(
    cells: &[u32],
    offsets: &[u32],
    refs: &[u32],
) -> Result<(), GridError> {
    if offsets.len() != cells.len() + 1 || offsets.first() != Some(&0) {
        return bad(
            "offsets must have one entry per cell plus one, starting at 0",
            0,
        );
    }
    check_last_offset(offsets, refs)?;
    check_increasing(cells)?;
    for k in 0..cells.len() {
        let (a, b) = (offsets[k] as usize, offsets[k + 1] as usize);
        if a >= b || b > refs.len() {
            return bad("each list must be non-empty and offsets increasing", k);
        }
        for i in a + 1..b {
            if refs[i - 1] >= refs[i] {
                return bad("each list must be strictly increasing", i);
            }
        }
    }
    Ok(())
}

/// The invariants of [`NestedLists`] without children, checked on its
/// arrays wherever they lie: `log2` gives one subdivision per cell (the
/// caller checks there are as many), and `first` gets each cell's first
/// sub-voxel, then the total.
pub(crate) fn check_nested_lists(
    cells: &[u32],
    log2: impl Iterator<Item = [u8; 3]>,
    offsets: &[u32],
    refs: &[u32],
    mut first: impl FnMut(u32),
) -> Result<(), GridError> {
    let mut subs = 0u64;
    count_subs(cells, log2, |_| false, &mut subs, &mut first)?;
    first(subs as u32);
    check_sub_lists(subs, offsets, refs)
}

/// One level's cells and subdivisions: cells strictly increasing, each
/// subdivision at most [`crate::MAX_SUBDIVISION_LOG2`] (and `[0; 3]` for a
/// cell `marked` as replaced by a child, which has no sub-voxels); `first`
/// gets each cell's first sub-voxel, counted on from `subs`.
pub(crate) fn count_subs(
    cells: &[u32],
    log2: impl Iterator<Item = [u8; 3]>,
    marked: impl Fn(u32) -> bool,
    subs: &mut u64,
    mut first: impl FnMut(u32),
) -> Result<(), GridError> {
    check_increasing(cells)?;
    for (k, l) in log2.enumerate() {
        if l.iter().any(|&l| l > crate::spec::MAX_SUBDIVISION_LOG2) {
            return bad("subdivision too fine", k);
        }
        first(*subs as u32);
        if cells.get(k).is_some_and(|&c| marked(c)) {
            if l != [0; 3] {
                return bad("a voxel with a child grid has no subdivision", k);
            }
            continue;
        }
        *subs += 1u64 << (l[0] + l[1] + l[2]);
        if *subs >= u64::from(u32::MAX) {
            return bad("too many sub-voxels", k);
        }
    }
    Ok(())
}

/// The sub-voxels' offsets and lists: one offset per sub-voxel plus one,
/// from 0 to the number of references, never decreasing, each list
/// strictly increasing.
pub(crate) fn check_sub_lists(subs: u64, offsets: &[u32], refs: &[u32]) -> Result<(), GridError> {
    if offsets.len() as u64 != subs + 1 || offsets.first() != Some(&0) {
        return bad(
            "offsets must have one entry per sub-voxel plus one, starting at 0",
            0,
        );
    }
    check_last_offset(offsets, refs)?;
    for k in 0..subs as usize {
        let (a, b) = (offsets[k] as usize, offsets[k + 1] as usize);
        if a > b || b > refs.len() {
            return bad("offsets must never decrease", k);
        }
        for i in a + 1..b {
            if refs[i - 1] >= refs[i] {
                return bad("each list must be strictly increasing", i);
            }
        }
    }
    Ok(())
}

/// The children's structure (see [`NestedLists::with_children`]): the
/// sorted `(level, cell)` of every voxel replaced by a child.
pub(crate) fn check_children(
    cells: &[u32],
    log2: &[[u8; 3]],
    children: &[NestedChild],
) -> Result<Vec<(u32, u32)>, GridError> {
    let mut depth = Vec::with_capacity(children.len());
    let mut marks = Vec::with_capacity(children.len());
    for (k, child) in children.iter().enumerate() {
        let parent = child.parent as usize;
        if parent > k {
            return bad("a child grid's parent must come before it", k);
        }
        let d = if parent == 0 {
            1
        } else {
            depth[parent - 1] + 1
        };
        if d > crate::child::MAX_CHILD_DEPTH {
            return bad("child grids nested too deep", k);
        }
        depth.push(d);
        let (pc, pl) = match parent {
            0 => (cells, log2),
            p => (&children[p - 1].cells[..], &children[p - 1].log2[..]),
        };
        match pc.binary_search(&child.cell) {
            Ok(i) if pl.get(i) == Some(&[0; 3]) => {}
            _ => {
                return bad(
                    "a child grid's voxel must be an unsubdivided cell of its parent",
                    k,
                );
            }
        }
        if child.log2.len() != child.cells.len() {
            return bad("one subdivision per cell of a child grid", k);
        }
        if child.spec.voxel_count() > crate::child::MAX_CHILD_VOXELS
            || child
                .cells
                .last()
                .is_some_and(|&c| c as usize >= child.spec.voxel_count())
        {
            return bad("a child grid's cell lies outside it", k);
        }
        marks.push((child.parent, child.cell));
    }
    marks.sort_unstable();
    if let Some(i) = marks.windows(2).position(|w| w[0] == w[1]) {
        return bad("two child grids replace one voxel", i);
    }
    Ok(marks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    #[test]
    fn malformed_lists_are_rejected() {
        assert!(VoxelLists::new(vec![0, 3], vec![0, 1, 3], vec![4, 1, 2]).is_ok());
        let bad = [
            (vec![1, 0], vec![0, 1, 2], vec![0, 0]),
            (vec![0], vec![0, 0], vec![]),
            (vec![0], vec![0, 2], vec![0, 0]),
            (vec![0], vec![1], vec![0]),
            (vec![0], vec![0, 1], vec![0, 1]),
            (vec![], vec![], vec![]),
        ];
        for (cells, offsets, refs) in bad {
            assert!(
                matches!(
                    VoxelLists::new(cells.clone(), offsets.clone(), refs.clone()),
                    Err(GridError::BadVoxelLists { .. })
                ),
                "{cells:?} {offsets:?} {refs:?}"
            );
        }
        let empty = VoxelLists::empty();
        assert_eq!(VoxelLists::new(vec![], vec![0], vec![]), Ok(empty));
    }
}
