//! The object references of a grid's voxel lists, as the traversal reads
//! them: triangle numbers as they are, and for each (polygon, voxel) pair a
//! cell record with the polygon's edge subset in that voxel (paper §II,
//! "Intersection calculations": only the edges that cross the voxel need
//! testing).
//!
//! A reference with the top bit set ([`POLYGON_REF`]) names a cell record
//! rather than a triangle, so the lists stay one `u32` array and a triangle
//! costs no lookup beyond its number.

use alloc::borrow::Cow;
use alloc::vec::Vec;

use glam::DVec3;

use crate::error::GridError;
use crate::polygon::Polygon;

/// Marks a reference to a polygon cell record rather than to a triangle.
/// Primitive numbers and record numbers are therefore limited to 2^31.
pub(crate) const POLYGON_REF: u32 = 1 << 31;

/// One (polygon, voxel) record: a reference point of the plane inside the
/// voxel, whether it is inside the polygon, and the edges touching the voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PolygonCell {
    /// The polygon's number among the grid's polygons.
    pub(crate) polygon: u32,
    /// A point of the plane inside the voxel, in the polygon's 2D frame.
    pub(crate) reference: [f32; 2],
    /// Whether `reference` lies inside the polygon.
    pub(crate) reference_inside: bool,
    /// The voxel's edge subset: `edges[.0..1]` of [`References::edges`].
    pub(crate) edges: (u32, u32),
}

/// The references of every list, with the polygon cell records they name.
/// Owned, or (a grid of triangles only, whose references are its lists'
/// primitive numbers as they are) borrowed from a baked grid's bytes.
#[derive(Clone, Debug, Default)]
pub(crate) struct References<'a> {
    /// Triangle numbers, or `POLYGON_REF | record`.
    pub(crate) refs: Cow<'a, [u32]>,
    /// The polygon cell records.
    pub(crate) polygon_cells: Cow<'a, [PolygonCell]>,
    /// The edge subsets of all records, record after record.
    pub(crate) polygon_edges: Cow<'a, [u32]>,
}

impl<'a> References<'a> {
    /// The references of a grid without polygons: its lists' triangle
    /// numbers (each checked by the caller to be below the number of
    /// triangles, so below [`POLYGON_REF`]).
    pub(crate) fn borrowed(refs: &'a [u32]) -> References<'a> {
        References {
            refs: Cow::Borrowed(refs),
            polygon_cells: Cow::Borrowed(&[]),
            polygon_edges: Cow::Borrowed(&[]),
        }
    }

    /// Takes over a builder's references (primitive numbers, triangles
    /// `0..triangles` first, then polygons) and turns every polygon
    /// reference into a cell record. `lists` gives each list's range of
    /// `refs` and the closed box of its voxel (its overlap box); a polygon
    /// listed in a voxel it does not overlap is an error naming `voxel`.
    pub(crate) fn new(
        mut refs: Vec<u32>,
        triangles: usize,
        polygons: &[Polygon],
        lists: impl Iterator<Item = (core::ops::Range<usize>, [u32; 3], (DVec3, DVec3))>,
    ) -> Result<References<'static>, GridError> {
        if refs.len() as u64 >= u64::from(POLYGON_REF) {
            return Err(GridError::TooLarge {
                what: "references",
                count: refs.len() as u64,
            });
        }
        let mut polygon_cells = Vec::new();
        let mut polygon_edges = Vec::new();
        if !polygons.is_empty() {
            let first_polygon = triangles as u32;
            for (range, voxel, (lo, hi)) in lists {
                for r in &mut refs[range] {
                    if *r < first_polygon {
                        continue;
                    }
                    let polygon = *r - first_polygon;
                    let record = polygons[polygon as usize].cell_record(lo, hi).ok_or(
                        GridError::ListMismatch {
                            primitive: *r,
                            voxel,
                            listed: true,
                        },
                    )?;
                    if polygon_cells.len() as u64 >= u64::from(POLYGON_REF) {
                        return Err(GridError::TooLarge {
                            what: "polygon cell records",
                            count: polygon_cells.len() as u64,
                        });
                    }
                    let start = polygon_edges.len() as u32;
                    polygon_edges.extend_from_slice(&record.edges);
                    *r = POLYGON_REF | polygon_cells.len() as u32;
                    polygon_cells.push(PolygonCell {
                        polygon,
                        reference: record.reference,
                        reference_inside: record.reference_inside,
                        edges: (start, polygon_edges.len() as u32),
                    });
                }
            }
        }
        Ok(References {
            refs: Cow::Owned(refs),
            polygon_cells: Cow::Owned(polygon_cells),
            polygon_edges: Cow::Owned(polygon_edges),
        })
    }

    /// The primitive number (triangles first, then polygons) a reference
    /// stands for, in a grid of `triangles` triangles.
    pub(crate) fn primitive_of(&self, r: u32, triangles: usize) -> u32 {
        if r & POLYGON_REF == 0 {
            r
        } else {
            triangles as u32 + self.polygon_cells[(r & !POLYGON_REF) as usize].polygon
        }
    }

    /// The edge subset of a polygon cell record.
    #[inline]
    pub(crate) fn edges(&self, cell: &PolygonCell) -> &[u32] {
        &self.polygon_edges[cell.edges.0 as usize..cell.edges.1 as usize]
    }

    /// Bytes of the references, cell records and edge subsets.
    pub(crate) fn memory_bytes(&self) -> usize {
        use core::mem::size_of;
        self.refs.len() * size_of::<u32>()
            + self.polygon_cells.len() * size_of::<PolygonCell>()
            + self.polygon_edges.len() * size_of::<u32>()
    }
}
