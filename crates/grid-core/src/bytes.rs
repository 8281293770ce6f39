//! Serialising a built grid to bytes and back, so a grid baked on a host
//! can ship to a device that links only grid-core.
//!
//! Format (little-endian, version 2):
//! ```text
//! magic "GRIDTRC\0" | version u32 | layout u32 (0 hashed, 1 dense)
//! bounds min f32×3, max f32×3 | resolution u32×3
//! counts u32: triangles T, polygons P, polygon vertices V, cells C,
//!             references R, primitive numbers I (0, or T + P)
//! triangles f32×9·T | polygon vertex counts u32×P | polygon vertices f32×3·V
//! primitive numbers u32×I (the caller's number of each stored primitive;
//!             none when they are stored in the caller's order)
//! cells u32×C | offsets u32×(C+1) | references u32×R  (the VoxelLists form)
//! checksum u64 (FNV-1a of every byte before it)
//! ```
//! Version 1 had no primitive numbers: its grids name triangles in the
//! order the grid stored them, which since the Morton order is not the
//! order of the model file, so a device would report numbers that name no
//! triangle of the user's file. Version 1 bytes are therefore refused with
//! an error that says so ("bake the grid again"), not loaded.
//! Reading checks the length against the counts before allocating anything,
//! the checksum, and then rebuilds the grid through the same checked
//! constructors a builder uses, so no byte string can make it panic, and the
//! memory it will allocate is bounded by a limit the caller chooses.

use alloc::vec::Vec;

use glam::Vec3;

use crate::error::GridError;
use crate::grid::Grid;
use crate::lists::{Layout, VoxelLists};
use crate::polygon::Polygon;
use crate::spec::{Aabb, GridSpec};

const MAGIC: &[u8; 8] = b"GRIDTRC\0";
const VERSION: u32 = 2;
/// Fixed-size part: magic, version, layout, bounds, resolution, six counts.
const HEADER_BYTES: usize = 8 + 4 + 4 + 24 + 12 + 24;

/// Default limit on what [`Grid::from_bytes`] may allocate: 2 GiB, the same
/// default memory budget the builder uses.
pub const DEFAULT_LOAD_LIMIT: u64 = 2 << 30;

/// FNV-1a, 64-bit: enough to catch truncation and bit rot, no dependency.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

pub(crate) fn write(grid: &Grid) -> Vec<u8> {
    let spec = grid.spec();
    let lists = grid.voxel_lists();
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    let u32s = |out: &mut Vec<u8>, vals: &mut dyn Iterator<Item = u32>| {
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
    };
    let f32s = |out: &mut Vec<u8>, vals: &mut dyn Iterator<Item = f32>| {
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
    };
    let layout = match grid.layout() {
        Layout::Hashed => 0,
        Layout::Dense => 1,
    };
    u32s(&mut out, &mut [VERSION, layout].into_iter());
    let b = spec.bounds();
    f32s(
        &mut out,
        &mut b.min().to_array().into_iter().chain(b.max().to_array()),
    );
    u32s(&mut out, &mut spec.resolution().into_iter());
    let polygon_vertices: usize = grid.polygons().iter().map(|p| p.vertices().len()).sum();
    u32s(
        &mut out,
        &mut [
            grid.triangles().len(),
            grid.polygons().len(),
            polygon_vertices,
            lists.cells().len(),
            lists.refs().len(),
            grid.ids().map_or(0, <[u32]>::len),
        ]
        .into_iter()
        .map(|n| n as u32),
    );
    f32s(
        &mut out,
        &mut grid
            .triangles()
            .iter()
            .flat_map(|t| t.iter().flat_map(|v| v.to_array())),
    );
    u32s(
        &mut out,
        &mut grid.polygons().iter().map(|p| p.vertices().len() as u32),
    );
    f32s(
        &mut out,
        &mut grid
            .polygons()
            .iter()
            .flat_map(|p| p.vertices().iter().flat_map(|v| v.to_array())),
    );
    u32s(
        &mut out,
        &mut grid.ids().unwrap_or_default().iter().copied(),
    );
    u32s(&mut out, &mut lists.cells().iter().copied());
    u32s(&mut out, &mut lists.offsets().iter().copied());
    u32s(&mut out, &mut lists.refs().iter().copied());
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// A bounds-checked little-endian reader.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn u32(&mut self) -> Result<u32, GridError> {
        let b = self
            .bytes
            .get(self.at..self.at + 4)
            .ok_or(GridError::BadBytes {
                reason: "truncated",
                offset: self.at,
            })?;
        self.at += 4;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f32(&mut self) -> Result<f32, GridError> {
        self.u32().map(f32::from_bits)
    }

    fn vec3(&mut self) -> Result<Vec3, GridError> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }

    fn u32s(&mut self, n: usize) -> Result<Vec<u32>, GridError> {
        (0..n).map(|_| self.u32()).collect()
    }
}

pub(crate) fn read(bytes: &[u8], limit: u64) -> Result<Grid, GridError> {
    let bad = |reason, offset| GridError::BadBytes { reason, offset };
    if bytes.len() < HEADER_BYTES + 8 || &bytes[..8] != MAGIC {
        return Err(bad("not a gridtrace grid (bad magic or too short)", 0));
    }
    let mut r = Reader { bytes, at: 8 };
    match r.u32()? {
        VERSION => {}
        1 => {
            return Err(bad(
                "version 1 grids carry no primitive numbers of the model file (triangles are named in the grid's storage order); bake the grid again",
                8,
            ));
        }
        _ => return Err(bad("unsupported version", 8)),
    }
    let layout = match r.u32()? {
        0 => Layout::Hashed,
        1 => Layout::Dense,
        _ => return Err(bad("unknown layout", 12)),
    };
    let (min, max) = (r.vec3()?, r.vec3()?);
    let resolution = [r.u32()?, r.u32()?, r.u32()?];
    let counts: [u64; 6] = [
        r.u32()?.into(),
        r.u32()?.into(),
        r.u32()?.into(),
        r.u32()?.into(),
        r.u32()?.into(),
        r.u32()?.into(),
    ];
    let [t, p, v, c, refs, ids] = counts;
    if ids != 0 && ids != t + p {
        return Err(bad(
            "the number of primitive numbers is neither 0 nor one per primitive",
            HEADER_BYTES - 4,
        ));
    }
    // 4-byte words after the header, then the checksum.
    let words = 9 * t + p + 3 * v + ids + c + (c + 1) + refs;
    let expected = HEADER_BYTES as u64 + 4 * words + 8;
    if bytes.len() as u64 != expected {
        return Err(bad(
            "length does not match the counts in the header",
            HEADER_BYTES,
        ));
    }
    let body = bytes.len() - 8;
    let mut sum = [0u8; 8];
    sum.copy_from_slice(&bytes[body..]);
    if fnv1a(&bytes[..body]) != u64::from_le_bytes(sum) {
        return Err(bad("checksum mismatch", body));
    }

    let spec = GridSpec::new(Aabb::new(min, max)?, resolution)?;
    // What the grid will allocate: bit table, voxel table, lists, objects.
    let voxels = spec.voxel_count() as u64;
    let table = match layout {
        Layout::Hashed => 16 * c,
        Layout::Dense => 4 * voxels,
    };
    let needed = voxels / 8 + table + 4 * words + 64 * p;
    if needed > limit {
        return Err(GridError::OverBudget { needed, limit });
    }

    let mut triangles = Vec::with_capacity(t as usize);
    for _ in 0..t {
        triangles.push([r.vec3()?, r.vec3()?, r.vec3()?]);
    }
    let sizes = r.u32s(p as usize)?;
    if sizes.iter().map(|&k| u64::from(k)).sum::<u64>() != v {
        return Err(bad("polygon vertex counts do not add up", HEADER_BYTES));
    }
    let mut polygons = Vec::with_capacity(p as usize);
    for (i, &k) in sizes.iter().enumerate() {
        let vertices = (0..k).map(|_| r.vec3()).collect::<Result<Vec<_>, _>>()?;
        polygons.push(Polygon::new(i, vertices)?);
    }
    let ids = r.u32s(ids as usize)?;
    let lists = VoxelLists::new(
        r.u32s(c as usize)?,
        r.u32s(c as usize + 1)?,
        r.u32s(refs as usize)?,
    )?;
    let grid = Grid::new(spec, triangles, polygons, lists, layout)?;
    if ids.is_empty() {
        Ok(grid)
    } else {
        grid.with_ids(ids)
    }
}
