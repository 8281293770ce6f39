//! Checking a grid against its invariants (the module docs of `grid`): the
//! bit table agrees with the voxel table, and every primitive is listed in
//! exactly the voxels the exact overlap tests give — the lists re-derived
//! from scratch, as slowly and as surely as possible.

use alloc::vec::Vec;

use crate::error::GridError;
use crate::grid::{GridView, Voxels};
use crate::nested::Nested;
use crate::overlap::triangle_box_overlap;
use crate::triangle;
use crate::uniform::Uniform;

impl GridView<'_> {
    /// Checks every invariant listed in the `grid` module docs. Costs an
    /// overlap test for each primitive and each voxel near it. (That every
    /// vertex is finite and inside the box is checked when a grid is made.)
    pub fn validate(&self) -> Result<(), GridError> {
        match self.voxels() {
            Voxels::Uniform(u) => self.validate_uniform(u),
            Voxels::Nested(n) => self.validate_nested(n),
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

    fn validate_nested(&self, n: &Nested) -> Result<(), GridError> {
        // The (primitive, sub-voxel) pairs listed, against those the exact
        // overlap tests give, over every level; and each level's top
        // voxels with a sub-grid or a child, against those some primitive
        // touches (in a child, a primitive of its parent voxel).
        let refs = n.refs();
        let triangles = self.triangles().len();
        let mut listed: Vec<(u32, u32)> = Vec::with_capacity(refs.refs.len());
        let mut touched = Vec::new();
        for k in 0..=n.children().len() {
            let Some(level) = n.level(k) else {
                return Err(GridError::BadVoxelLists {
                    reason: "a child grid's record is not a grid",
                    at: k as u64,
                });
            };
            for p in level.bits.iter_ones() {
                if level.subgrid(p).is_none() {
                    return Err(GridError::BadVoxelLists {
                        reason: "a top voxel's subdivision is outside the grid",
                        at: p as u64,
                    });
                }
            }
            touched.push(crate::bits::BitTable::new(level.spec.voxel_count()));
        }
        n.for_each_sub_voxel(|_, _, s, _| {
            for &r in &refs.refs[n.list(s)] {
                listed.push((refs.primitive_of(r, triangles), s as u32));
            }
        });
        listed.sort_unstable();
        let mut next = 0usize;
        let mut expected = Vec::new();
        for id in 0..self.primitive_count() as u32 {
            expected.clear();
            let Some((lo, hi)) = self.primitive_box(id) else {
                continue;
            };
            self.expected_sub_voxels(n, 0, id, (lo, hi), &mut expected, &mut touched)?;
            expected.sort_unstable();
            let start = next;
            while next < listed.len() && listed[next].0 == id {
                next += 1;
            }
            let have: Vec<u32> = listed[start..next].iter().map(|e| e.1).collect();
            if have != expected {
                let listed_extra = have.iter().any(|s| !expected.contains(s));
                return Err(GridError::ListMismatch {
                    primitive: id,
                    voxel: [0; 3],
                    listed: listed_extra,
                });
            }
        }
        for (k, touched) in touched.iter().enumerate() {
            let Some(level) = n.level(k) else { continue };
            if let Some(p) = level.bits.iter_ones().find(|&p| !touched.contains(p)) {
                return Err(GridError::BadVoxelLists {
                    reason: "a top voxel has a sub-grid but no primitive touches it",
                    at: p as u64,
                });
            }
        }
        Ok(())
    }

    /// The sub-voxels of level `k` (and of its children) that stored
    /// primitive `id`, of box `[lo, hi]`, should be listed in, pushed to
    /// `expected`; the top voxels it touches marked in `touched`. The
    /// recursion is as deep as the levels, at most `MAX_CHILD_DEPTH`
    /// (each child's parent comes before it, checked when it was made).
    fn expected_sub_voxels(
        &self,
        n: &Nested,
        k: usize,
        id: u32,
        (lo, hi): (glam::Vec3, glam::Vec3),
        expected: &mut Vec<u32>,
        touched: &mut [crate::bits::BitTable<'static>],
    ) -> Result<(), GridError> {
        let Some(level) = n.level(k) else {
            return Ok(());
        };
        let spec = level.spec;
        let [ri, rj, rk] = spec.voxel_range(lo, hi);
        for z in rk {
            for y in rj.clone() {
                for x in ri.clone() {
                    let (blo, bhi) = spec.overlap_box([x, y, z]);
                    if !self.overlaps(id, blo, bhi) {
                        continue;
                    }
                    let p = spec.linear_index([x, y, z]);
                    touched[k].set(p);
                    if !level.bits.contains(p) {
                        return Err(GridError::ListMismatch {
                            primitive: id,
                            voxel: [x, y, z],
                            listed: false,
                        });
                    }
                    let top = level.tops[p];
                    if top.pad != 0 {
                        let child = top.first as usize + 1;
                        if child <= k {
                            return Err(GridError::BadVoxelLists {
                                reason: "a child grid's parent must come before it",
                                at: child as u64,
                            });
                        }
                        self.expected_sub_voxels(n, child, id, (lo, hi), expected, touched)?;
                        continue;
                    }
                    let Some(grid) = level.subgrid(p) else {
                        continue;
                    };
                    let first = top.first as usize;
                    let [si, sj, sk] = grid.cell_range(lo, hi);
                    for c in sk {
                        for b in sj.clone() {
                            for a in si.clone() {
                                let (slo, shi) = grid.overlap_box([a, b, c]);
                                if self.overlaps(id, slo, shi) {
                                    let s = first + grid.linear_index([a, b, c]);
                                    expected.push(s as u32);
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The box of stored primitive `id`, or `None` for a degenerate
    /// triangle (listed nowhere).
    fn primitive_box(&self, id: u32) -> Option<(glam::Vec3, glam::Vec3)> {
        let t = self.triangles().len();
        if (id as usize) < t {
            let tri = &self.triangles()[id as usize];
            if triangle::is_degenerate(tri) {
                return None;
            }
            Some((
                tri[0].min(tri[1]).min(tri[2]),
                tri[0].max(tri[1]).max(tri[2]),
            ))
        } else {
            Some(self.polygons()[id as usize - t].bounds())
        }
    }

    /// Whether stored primitive `id` touches the closed box `[lo, hi]` (the
    /// exact tests the builders use).
    fn overlaps(&self, id: u32, lo: glam::DVec3, hi: glam::DVec3) -> bool {
        let t = self.triangles().len();
        if (id as usize) < t {
            triangle_box_overlap(&self.triangles()[id as usize], lo, hi)
        } else {
            self.polygons()[id as usize - t]
                .cell_record(lo, hi)
                .is_some()
        }
    }

    /// Linear indices of the voxels stored primitive `id` should be listed
    /// in, ascending.
    fn overlapped_voxels(&self, u: &Uniform, id: u32, out: &mut Vec<u32>) {
        let Some((lo, hi)) = self.primitive_box(id) else {
            return;
        };
        let spec = u.spec();
        let [ri, rj, rk] = spec.voxel_range(lo, hi);
        for k in rk {
            for j in rj.clone() {
                for i in ri.clone() {
                    let (blo, bhi) = spec.overlap_box([i, j, k]);
                    if self.overlaps(id, blo, bhi) {
                        out.push(spec.linear_index([i, j, k]) as u32);
                    }
                }
            }
        }
    }
}
