//! Child grids of a nested grid (issue 14, "a teapot in a stadium"): a top
//! voxel whose sub-grid, even at [`crate::MAX_SUBDIVISION_LOG2`], would
//! still leave long lists (its primitives fill a small part of it) is
//! replaced by a nested grid of its own over the tight box of its
//! primitives, recursively, at most [`MAX_CHILD_DEPTH`] levels below the
//! top. Jevans and Wyvill's adaptive subdivision (Graphics Interface '89)
//! nests grids to any depth; here a child is walked by the paper's
//! next-cell loop (§II) in the *parent walk's* span units, so the queries'
//! stop rule and the ray signatures see its voxels as more voxels along the
//! same ray, in order (`nested`).
//!
//! Storage: every level's sub-voxels share one array of offsets and one
//! of references (one index space, so diagnostics and validation stay
//! global); a child is a record ([`ChildRecord`]: its box, resolution,
//! parent and where its bit table and top records start in two shared
//! arenas). Its parent's top record marks it ([`crate::nested`]'s `Top`
//! with `pad` 1 and `first` the child's number).
//!
//! Invariants (checked when a grid is made or read): a child's parent is
//! the top level or an earlier child, so the levels form a tree of depth
//! at most [`MAX_CHILD_DEPTH`]; each marked top voxel has exactly one
//! child, whose box lies inside the voxel's overlap box; a child lists, in
//! its voxels, exactly the primitives of its parent voxel that touch their
//! overlap boxes.

use alloc::vec::Vec;

use glam::{DVec3, Vec3};

use crate::bits::BitTable;
use crate::error::GridError;
use crate::nested::Top;
use crate::spec::{Aabb, GridSpec};
use crate::traverse::Frame;

/// The deepest a child grid may lie below the top level (a child of a
/// child of a child): enough for a scene 3000× the size of its detail
/// (the stadium needs one), and a bound on the recursion of the walk.
pub const MAX_CHILD_DEPTH: u32 = 3;

/// The most top voxels a child grid may have (64³): its tables cost
/// 8¼ bytes a voxel, which the builder keeps well below this.
pub const MAX_CHILD_VOXELS: usize = 1 << 18;

/// A child grid in builder form: which top voxel of which level it
/// replaces, its own top level and that level's non-empty voxels with
/// their subdivisions (their sub-voxels' lists are in the
/// [`crate::NestedLists`] it is given to, after the earlier levels').
/// Checked by [`crate::NestedLists::with_children`] and [`crate::Grid::new_nested`].
#[derive(Clone, Debug, PartialEq)]
pub struct NestedChild {
    /// The level whose top voxel the child replaces: 0 for the nested
    /// grid's top level, `k + 1` for child `k` (an earlier one).
    pub parent: u32,
    /// That level's top voxel (linear index), listed there with
    /// subdivision `[0; 3]` and no sub-voxels of its own.
    pub cell: u32,
    /// The child's top level: a box inside the voxel's overlap box, and
    /// its resolution (at most [`MAX_CHILD_VOXELS`] voxels).
    pub spec: GridSpec,
    /// The child's non-empty top voxels, strictly increasing.
    pub cells: Vec<u32>,
    /// log2 of each of those voxels' sub-resolution per axis.
    pub log2: Vec<[u8; 3]>,
}

/// A child as a baked grid stores it, read in place (little-endian words,
/// every bit pattern a value; `bytes` checks them): its box, resolution,
/// parent level and voxel, and where its bit table (in words) and its top
/// records start in the shared arenas.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub(crate) struct ChildRecord {
    pub(crate) min: [f32; 3],
    pub(crate) max: [f32; 3],
    pub(crate) resolution: [u32; 3],
    pub(crate) parent: u32,
    pub(crate) cell: u32,
    pub(crate) bits: u32,
    pub(crate) tops: u32,
}

impl ChildRecord {
    /// The child's top level, or `None` for a record no checked grid holds.
    pub(crate) fn spec(&self) -> Option<GridSpec> {
        let bounds = Aabb::new(Vec3::from(self.min), Vec3::from(self.max)).ok()?;
        GridSpec::new(bounds, self.resolution).ok()
    }
}

/// One level of a nested grid as a walk needs it: the top level, or a
/// child's, with its tables borrowed from the grid.
#[derive(Clone, Debug)]
pub(crate) struct Level<'n> {
    pub(crate) spec: GridSpec,
    pub(crate) frame: Frame,
    pub(crate) bits: BitTable<'n>,
    pub(crate) tops: &'n [Top],
}

impl Level<'_> {
    /// The geometry of top voxel `p`'s sub-grid (meaningful where its bit
    /// is set and it has no child).
    pub(crate) fn subgrid(&self, p: usize) -> Option<crate::SubGrid> {
        let top = self.tops.get(p)?;
        self.spec.subgrid(self.spec.voxel_of(p), top.log2)
    }
}

/// That a child's box lies inside the overlap box of voxel `cell` of its
/// parent level `parent` (closed comparisons in f64, as the overlap tests).
pub(crate) fn check_inside(
    parent: &GridSpec,
    cell: u32,
    child: &GridSpec,
) -> Result<(), GridError> {
    let inside = (cell as usize) < parent.voxel_count() && {
        let (lo, hi) = parent.overlap_box(parent.voxel_of(cell as usize));
        let b = child.bounds();
        b.min().as_dvec3().cmpge(lo).all() && b.max().as_dvec3().cmple(hi).all()
    };
    if !inside || child.voxel_count() > MAX_CHILD_VOXELS {
        return Err(GridError::BadVoxelLists {
            reason: "a child grid must lie inside its top voxel and have at most 2^18 voxels",
            at: u64::from(cell),
        });
    }
    Ok(())
}

/// The tight box of the points `lo..hi` (a primitive set's bounds) inside
/// the closed box `(olo, ohi)` (a voxel's overlap box), as f32 rounded
/// inwards so it stays inside; `None` if it is empty or flat on an axis.
pub fn child_bounds(lo: Vec3, hi: Vec3, (olo, ohi): (DVec3, DVec3)) -> Option<Aabb> {
    let inward = |x: f64, up: bool| {
        let f = x as f32;
        match (f64::from(f) < x, f64::from(f) > x, up) {
            (true, _, true) => f.next_up(),
            (_, true, false) => f.next_down(),
            _ => f,
        }
    };
    let min = Vec3::from_array(core::array::from_fn(|a| lo[a].max(inward(olo[a], true))));
    let max = Vec3::from_array(core::array::from_fn(|a| hi[a].min(inward(ohi[a], false))));
    if (0..3).any(|a| max[a] <= min[a]) {
        return None;
    }
    Aabb::new(min, max).ok()
}
