//! Checking a grid against its invariants (the module docs of `grid`): the
//! bit table agrees with the voxel table, and every primitive is listed in
//! exactly the voxels the exact overlap tests give — the lists re-derived
//! from scratch, as slowly and as surely as possible.

use alloc::vec::Vec;

use crate::error::GridError;
use crate::grid::{Grid, Structure};
use crate::overlap::triangle_box_overlap;
use crate::triangle;
use crate::uniform::Uniform;

impl Grid {
    /// Checks every invariant listed in the `grid` module docs. Costs an
    /// overlap test for each primitive and each voxel near it. (That every
    /// vertex is finite and inside the box is checked when a grid is made.)
    pub fn validate(&self) -> Result<(), GridError> {
        match self.structure() {
            Structure::Uniform(u) => self.validate_uniform(u),
        }
    }

    fn validate_uniform(&self, u: &Uniform) -> Result<(), GridError> {
        // The bit table agrees with the voxel table.
        if !u.tables_agree() {
            return Err(GridError::BadVoxelLists {
                reason: "bit table and hash table disagree on the number of voxels",
                at: u.occupied_voxels() as u64,
            });
        }
        let spec = u.spec();
        for p in 0..spec.voxel_count() {
            let listed = !u.list(p).is_empty();
            if listed != u.bits().contains(p) {
                return Err(GridError::BadVoxelLists {
                    reason: "bit table and voxel table disagree about a voxel",
                    at: p as u64,
                });
            }
        }

        // Every primitive is listed exactly where it overlaps: compare the
        // (primitive, voxel) pairs listed with those the overlap tests give.
        let refs = u.refs();
        let triangles = self.triangles().len();
        let mut listed: Vec<(u32, u32)> = Vec::with_capacity(refs.refs.len());
        for p in u.bits().iter_ones() {
            for &r in &refs.refs[u.list(p)] {
                listed.push((refs.primitive_of(r, triangles), p as u32));
            }
        }
        listed.sort_unstable();
        let mut next = 0usize;
        let mut expected = Vec::new();
        for id in 0..self.primitive_count() as u32 {
            expected.clear();
            self.overlapped_voxels(u, id, &mut expected);
            let start = next;
            while next < listed.len() && listed[next].0 == id {
                next += 1;
            }
            let have = &listed[start..next];
            if let Some(i) = (0..have.len().max(expected.len()))
                .find(|&i| have.get(i).map(|e| e.1) != expected.get(i).copied())
            {
                // The first difference: whichever list has the smaller voxel there.
                let (voxel, is_listed) = match (have.get(i), expected.get(i)) {
                    (Some(h), Some(&e)) if h.1 < e => (h.1, true),
                    (Some(_), Some(&e)) => (e, false),
                    (Some(h), None) => (h.1, true),
                    (None, Some(&e)) => (e, false),
                    (None, None) => (0, false),
                };
                return Err(GridError::ListMismatch {
                    primitive: id,
                    voxel: spec.voxel_of(voxel as usize),
                    listed: is_listed,
                });
            }
        }
        Ok(())
    }

    /// Linear indices of the voxels stored primitive `id` should be listed
    /// in, ascending.
    fn overlapped_voxels(&self, u: &Uniform, id: u32, out: &mut Vec<u32>) {
        let t = self.triangles().len();
        let (lo, hi) = if (id as usize) < t {
            let tri = &self.triangles()[id as usize];
            if triangle::is_degenerate(tri) {
                return;
            }
            (
                tri[0].min(tri[1]).min(tri[2]),
                tri[0].max(tri[1]).max(tri[2]),
            )
        } else {
            self.polygons()[id as usize - t].bounds()
        };
        let spec = u.spec();
        let [ri, rj, rk] = spec.voxel_range(lo, hi);
        for k in rk {
            for j in rj.clone() {
                for i in ri.clone() {
                    let (blo, bhi) = spec.overlap_box([i, j, k]);
                    let hit = if (id as usize) < t {
                        triangle_box_overlap(&self.triangles()[id as usize], blo, bhi)
                    } else {
                        self.polygons()[id as usize - t]
                            .cell_record(blo, bhi)
                            .is_some()
                    };
                    if hit {
                        out.push(spec.linear_index([i, j, k]) as u32);
                    }
                }
            }
        }
    }
}
