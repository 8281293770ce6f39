//! Serialising a built grid to bytes and back, so a grid baked on a host
//! can ship to a device that links only grid-core.
//!
//! Format (little-endian, version 2):
//! ```text
//! magic "GRIDTRC\0" | version u32 | structure u32 (0 uniform hashed,
//!             1 uniform dense, 2 nested)
//! bounds min f32×3, max f32×3 | resolution u32×3 (a nested grid's top level)
//! counts u32: triangles T, polygons P, polygon vertices V, cells C,
//!             references R, primitive numbers I (0, or T + P),
//!             sub-voxels S (0 for a uniform grid)
//! triangles f32×9·T | polygon vertex counts u32×P | polygon vertices f32×3·V
//! primitive numbers u32×I (the caller's number of each stored primitive;
//!             none when they are stored in the caller's order)
//! uniform: cells u32×C | offsets u32×(C+1) | references u32×R
//!             (the VoxelLists form)
//! nested:  cells u32×C | subdivisions u32×C (log2 per axis, x | y<<8 | z<<16)
//!             | offsets u32×(S+1) | references u32×R (the NestedLists form)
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
use crate::grid::{Grid, Voxels};
use crate::lists::{Layout, NestedLists, VoxelLists};
use crate::polygon::Polygon;
use crate::spec::{Aabb, GridSpec};

const MAGIC: &[u8; 8] = b"GRIDTRC\0";
const VERSION: u32 = 2;
/// Fixed-size part: magic, version, structure, bounds, resolution, seven counts.
const HEADER_BYTES: usize = 8 + 4 + 4 + 24 + 12 + 28;
/// The structure codes.
const UNIFORM_HASHED: u32 = 0;
const UNIFORM_DENSE: u32 = 1;
const NESTED: u32 = 2;

/// Default limit on what [`Grid::from_bytes`] may allocate: 2 GiB, the same
/// default memory budget the builder uses.
pub const DEFAULT_LOAD_LIMIT: u64 = 2 << 30;

/// Whether `bytes` begin with the format's magic number.
pub(crate) fn has_magic(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// FNV-1a, 64-bit: enough to catch truncation and bit rot, no dependency.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A subdivision as one word: log2 per axis in bytes 0, 1, 2.
fn pack(l: [u8; 3]) -> u32 {
    u32::from(l[0]) | u32::from(l[1]) << 8 | u32::from(l[2]) << 16
}

/// [`pack`]'s inverse; `None` for a word with its top byte set.
fn unpack(w: u32) -> Option<[u8; 3]> {
    (w >> 24 == 0).then_some([w as u8, (w >> 8) as u8, (w >> 16) as u8])
}

/// The structure's lists, as stored: code, cells, subdivisions (nested
/// only), offsets, references, sub-voxel count.
struct Body {
    code: u32,
    cells: Vec<u32>,
    log2: Vec<u32>,
    offsets: Vec<u32>,
    refs: Vec<u32>,
    subs: usize,
}

fn body(grid: &Grid) -> Body {
    let triangles = grid.triangles().len();
    match grid.voxels() {
        Voxels::Uniform(u) => {
            let lists = u.voxel_lists(triangles);
            let code = match u.layout() {
                Layout::Hashed => UNIFORM_HASHED,
                Layout::Dense => UNIFORM_DENSE,
            };
            let (cells, offsets, refs) = lists.into_parts();
            Body {
                code,
                cells,
                log2: Vec::new(),
                offsets,
                refs,
                subs: 0,
            }
        }
        Voxels::Nested(n) => {
            let (cells, log2, offsets, refs) = n.lists(triangles);
            Body {
                code: NESTED,
                cells,
                log2: log2.into_iter().map(pack).collect(),
                subs: offsets.len() - 1,
                offsets,
                refs,
            }
        }
    }
}

pub(crate) fn write(grid: &Grid) -> Vec<u8> {
    let spec = grid.spec();
    let body = body(grid);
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
    u32s(&mut out, &mut [VERSION, body.code].into_iter());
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
            body.cells.len(),
            body.refs.len(),
            grid.ids().map_or(0, <[u32]>::len),
            body.subs,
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
    for part in [&body.cells, &body.log2, &body.offsets, &body.refs] {
        u32s(&mut out, &mut part.iter().copied());
    }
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
    let code = r.u32()?;
    if code > NESTED {
        return Err(bad("unknown structure", 12));
    }
    let (min, max) = (r.vec3()?, r.vec3()?);
    let resolution = [r.u32()?, r.u32()?, r.u32()?];
    let mut counts = [0u64; 7];
    for c in &mut counts {
        *c = r.u32()?.into();
    }
    let [t, p, v, c, refs, ids, subs] = counts;
    if ids != 0 && ids != t + p {
        return Err(bad(
            "the number of primitive numbers is neither 0 nor one per primitive",
            HEADER_BYTES - 8,
        ));
    }
    if code != NESTED && subs != 0 {
        return Err(bad(
            "a sub-voxel count for a uniform grid",
            HEADER_BYTES - 4,
        ));
    }
    // 4-byte words after the header, then the checksum.
    let lists = if code == NESTED {
        c + c + (subs + 1) + refs
    } else {
        c + (c + 1) + refs
    };
    let words = 9 * t + p + 3 * v + ids + lists;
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
    let table = match code {
        UNIFORM_HASHED => 16 * c,
        UNIFORM_DENSE => 4 * voxels,
        _ => 8 * voxels,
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
    let grid = if code == NESTED {
        let cells = r.u32s(c as usize)?;
        let at = r.at;
        let log2 = r
            .u32s(c as usize)?
            .into_iter()
            .map(unpack)
            .collect::<Option<Vec<_>>>()
            .ok_or(bad("a subdivision word with its top byte set", at))?;
        let lists = NestedLists::new(
            cells,
            log2,
            r.u32s(subs as usize + 1)?,
            r.u32s(refs as usize)?,
        )?;
        Grid::new_nested(spec, triangles, polygons, lists)?
    } else {
        let layout = if code == UNIFORM_HASHED {
            Layout::Hashed
        } else {
            Layout::Dense
        };
        let lists = VoxelLists::new(
            r.u32s(c as usize)?,
            r.u32s(c as usize + 1)?,
            r.u32s(refs as usize)?,
        )?;
        Grid::new(spec, triangles, polygons, lists, layout)?
    };
    if ids.is_empty() {
        Ok(grid)
    } else {
        grid.with_ids(ids)
    }
}
