//! Which cells a primitive is listed in: the voxels of a uniform grid, or
//! the sub-voxels of one top voxel of a nested grid. Both builders and
//! both levels share this one enumeration, so a primitive is listed by the
//! same exact tests wherever it is listed (`Grid::validate` re-derives the
//! lists with the same tests).

use std::ops::{ControlFlow, Range};

use glam::{DVec3, Vec3};
use grid_core::{GridSpec, Polygon, SubGrid, triangle_box_overlap, triangle_is_degenerate};

/// A regular arrangement of cells a primitive can be listed in.
pub(crate) trait Cells {
    /// The cells whose overlap boxes can touch the box `[lo, hi]`.
    fn range(&self, lo: Vec3, hi: Vec3) -> [Range<u32>; 3];
    /// The closed box deciding whether a primitive is listed in cell `c`.
    fn overlap_box(&self, c: [u32; 3]) -> (DVec3, DVec3);
    /// The box all the cells tile.
    fn bounds(&self) -> (DVec3, DVec3);
    /// Linear index of cell `c`.
    fn index(&self, c: [u32; 3]) -> usize;
}

impl Cells for GridSpec {
    fn range(&self, lo: Vec3, hi: Vec3) -> [Range<u32>; 3] {
        self.voxel_range(lo, hi)
    }
    fn overlap_box(&self, c: [u32; 3]) -> (DVec3, DVec3) {
        GridSpec::overlap_box(self, c)
    }
    fn bounds(&self) -> (DVec3, DVec3) {
        let b = GridSpec::bounds(self);
        (b.min().as_dvec3(), b.max().as_dvec3())
    }
    fn index(&self, c: [u32; 3]) -> usize {
        self.linear_index(c)
    }
}

impl Cells for SubGrid {
    fn range(&self, lo: Vec3, hi: Vec3) -> [Range<u32>; 3] {
        self.cell_range(lo, hi)
    }
    fn overlap_box(&self, c: [u32; 3]) -> (DVec3, DVec3) {
        SubGrid::overlap_box(self, c)
    }
    fn bounds(&self) -> (DVec3, DVec3) {
        SubGrid::bounds(self)
    }
    fn index(&self, c: [u32; 3]) -> usize {
        self.linear_index(c)
    }
}

/// One primitive's cell candidates and exact overlap test; `emit` gets
/// each overlapped cell's linear index and may stop the enumeration.
pub(crate) fn overlapped(
    cells: &impl Cells,
    triangles: &[[Vec3; 3]],
    polygons: &[Polygon],
    id: usize,
    mut emit: impl FnMut(u32) -> ControlFlow<()>,
) {
    let (lo, hi) = match triangles.get(id) {
        Some(t) => {
            if triangle_is_degenerate(t) {
                return;
            }
            (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]))
        }
        None => polygons[id - triangles.len()].bounds(),
    };
    let [ri, rj, rk] = cells.range(lo, hi);
    // A triangle whose box lies inside the cells' box and spans more than
    // one cell on at most one axis overlaps every cell of its range: its
    // other two coordinates stay inside one cell (with margin to spare, by
    // `range`), and it is connected, so it passes through every slab its
    // box spans on the third axis. No separating-axis test is needed then
    // — and for fine meshes that is most triangles.
    let spans = [&ri, &rj, &rk].iter().filter(|r| r.len() > 1).count();
    let (bmin, bmax) = cells.bounds();
    let trivial = id < triangles.len()
        && spans <= 1
        && lo.as_dvec3().cmpge(bmin).all()
        && hi.as_dvec3().cmple(bmax).all();
    for k in rk {
        for j in rj.clone() {
            for i in ri.clone() {
                let hit = trivial || {
                    let (blo, bhi) = cells.overlap_box([i, j, k]);
                    match triangles.get(id) {
                        Some(t) => triangle_box_overlap(t, blo, bhi),
                        None => polygons[id - triangles.len()].overlaps_box(blo, bhi),
                    }
                };
                if hit && emit(cells.index([i, j, k]) as u32).is_break() {
                    return;
                }
            }
        }
    }
}
