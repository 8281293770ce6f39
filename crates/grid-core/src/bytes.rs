//! Serialising a built grid to bytes and back, so a grid baked on a host
//! can ship to a device that links only grid-core.
//!
//! Format (little-endian, version 4):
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
//! the traced tables, as the grid holds them (N voxels of the top level):
//!   bit table u32×⌈N/32⌉ (bit p is bit p%32 of word p/32)
//!   uniform hashed: hash slots [voxel u32, list u32]×H (H = the table
//!             size for C cells, `hash::slots_for`; empty slots 0xFFFFFFFF)
//!   uniform dense:  per-voxel offsets u32×(N+1)
//!   nested:         per-top-voxel records [first sub-voxel u32,
//!             subdivision u32]×N (zero for an empty top voxel; a voxel
//!             replaced by a child grid: [child number, 1 << 24])
//! nested only, the child grids (`child`):
//!   counts u32: children K, child bit-table words B, child top records W
//!   child records [min f32×3, max f32×3, resolution u32×3, parent level,
//!             parent voxel, first bit word, first top record]×K
//!   child bit tables u32×B | child top records [first u32, subdivision
//!             u32]×W (each child's, child after child)
//! checksum u64 (FNV-1a of every byte before it)
//! ```
//! The sub-voxels of all levels share the offsets and references: the
//! top level's first, then each child's, in the children's order. A
//! child's lists (its cells, their subdivisions) are read from its tables
//! and the grid rebuilt from them, then its tables compared with the
//! rebuilt grid's, so a child table is accepted exactly when it is the one
//! a builder would make. Version 3 is version 4 without the child section
//! (and so without children), and still loads. The in-place reader checks
//! a grid with children by the same rules without rebuilding it
//! (`view_children`).
//! Every section starts at a multiple of 4 bytes, so a grid whose bytes
//! start 4-byte aligned is read in place ([`crate::GridView::in_place`]) on
//! a little-endian target: each array of the traced grid is a slice of
//! the bytes, nothing is copied. The tables are what a loaded grid derives
//! from its lists; reading checks them against the lists (both readers,
//! with the same functions: `bits::bit_words`, `VoxelHash::borrowed`,
//! `DenseIndex::borrowed`, `nested::tops_of`), so a byte string is traced
//! the same whichever way it is read.
//!
//! Version 2 had no tables (a device had to rebuild them in its heap);
//! [`Grid::from_bytes`] still reads it, the in-place reader asks for the
//! grid to be baked again.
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

use crate::bits::{BitTable, bit_words, words_for};
use crate::child::{ChildRecord, NestedChild};
use crate::error::GridError;
use crate::grid::{Grid, GridView, Voxels, check_primitives};
use crate::hash::{DenseIndex, VoxelHash, slots_for};
use crate::lists::{
    Layout, NestedLists, VoxelLists, check_children, check_nested_lists, check_sub_lists,
    check_voxel_lists, count_subs,
};
use crate::nested::{Nested, Top, tops_of};
use crate::polygon::Polygon;
use crate::refs::POLYGON_REF;
use crate::spec::{Aabb, GridSpec};
use crate::uniform::{Index, Uniform, check_in_range};

const MAGIC: &[u8; 8] = b"GRIDTRC\0";
const VERSION: u32 = 4;
/// The last version without child grids (read as version 4 without any).
const VERSION_WITHOUT_CHILDREN: u32 = 3;
/// The last version without the traced tables.
const VERSION_WITHOUT_TABLES: u32 = 2;
/// Fixed-size part: magic, version, structure, bounds, resolution, seven counts.
const HEADER_BYTES: usize = 8 + 4 + 4 + 24 + 12 + 28;
/// Words of a child record.
const RECORD_WORDS: u64 = (core::mem::size_of::<ChildRecord>() / 4) as u64;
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

/// A top record's second word, as it lies in memory: the subdivision,
/// and the child mark in the top byte.
fn pack_top(t: &Top) -> u32 {
    pack(t.log2) | u32::from(t.pad) << 24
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

fn body(grid: &GridView<'_>) -> Body {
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
            let NestedLists {
                cells,
                log2,
                offsets,
                refs,
                ..
            } = n.lists(triangles);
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

pub(crate) fn write(grid: &GridView<'_>) -> Vec<u8> {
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
    match grid.voxels() {
        Voxels::Uniform(u) => {
            u32s(&mut out, &mut u.bits().raw().iter().copied());
            match u.index() {
                Index::Hashed { hash, .. } => {
                    u32s(&mut out, &mut hash.raw().iter().flatten().copied());
                }
                Index::Dense(dense) => u32s(&mut out, &mut dense.raw().iter().copied()),
            }
        }
        Voxels::Nested(n) => {
            u32s(&mut out, &mut n.bits().raw().iter().copied());
            let tops = n.tops().iter();
            u32s(&mut out, &mut tops.flat_map(|t| [t.first, pack_top(t)]));
            let (records, bits, tops) = n.child_tables();
            let counts = [records.len(), bits.len(), tops.len()];
            u32s(&mut out, &mut counts.into_iter().map(|n| n as u32));
            u32s(
                &mut out,
                &mut bytemuck::cast_slice::<ChildRecord, u32>(records)
                    .iter()
                    .copied(),
            );
            u32s(&mut out, &mut bits.iter().copied());
            u32s(
                &mut out,
                &mut tops.iter().flat_map(|t| [t.first, pack_top(t)]),
            );
        }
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

/// What the header says, checked: the version, the structure, the grid's
/// box and resolution, the counts, and where the traced tables start (in
/// 4-byte words after the header) and how long they are.
struct Header {
    version: u32,
    code: u32,
    spec: GridSpec,
    /// T, P, V, C, R, I, S (see the format).
    counts: [u64; 7],
    /// Words before the tables, and the tables' words (0 in version 2).
    lists_words: u64,
    table_words: u64,
    /// The child section's counts (version 4, nested): children, child
    /// bit-table words, child top records.
    children: [u64; 3],
    /// Where the checksum starts.
    body: usize,
}

/// [`GridError::BadBytes`].
fn bad(reason: &'static str, offset: usize) -> GridError {
    GridError::BadBytes { reason, offset }
}

/// Reads and checks the header, the length against the counts, and the
/// checksum: what both readers do first.
fn header(bytes: &[u8]) -> Result<Header, GridError> {
    if bytes.len() < HEADER_BYTES + 8 || &bytes[..8] != MAGIC {
        return Err(bad("not a gridtrace grid (bad magic or too short)", 0));
    }
    let mut r = Reader { bytes, at: 8 };
    let version = r.u32()?;
    match version {
        VERSION | VERSION_WITHOUT_CHILDREN | VERSION_WITHOUT_TABLES => {}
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
    let spec = GridSpec::new(Aabb::new(min, max)?, resolution)?;
    // 4-byte words after the header, then the checksum.
    let lists = if code == NESTED {
        c + c + (subs + 1) + refs
    } else {
        c + (c + 1) + refs
    };
    let lists_words = 9 * t + p + 3 * v + ids + lists;
    let voxels = spec.voxel_count() as u64;
    let table_words = if version == VERSION_WITHOUT_TABLES {
        0
    } else {
        words_for(spec.voxel_count()) as u64
            + match code {
                UNIFORM_HASHED => 2 * slots_for(c as usize) as u64,
                UNIFORM_DENSE => voxels + 1,
                _ => 2 * voxels,
            }
    };
    // Version 4's nested grids end with the child section, whose first
    // three words count it.
    let mut children = [0u64; 3];
    let mut child_words = 0;
    if version == VERSION && code == NESTED {
        let mut r = Reader {
            bytes,
            at: (HEADER_BYTES as u64 + 4 * (lists_words + table_words)).min(bytes.len() as u64)
                as usize,
        };
        for c in &mut children {
            *c = r.u32()?.into();
        }
        let [k, cb, ct] = children;
        child_words = 3 + RECORD_WORDS * k + cb + 2 * ct;
    }
    let expected = HEADER_BYTES as u64 + 4 * (lists_words + table_words + child_words) + 8;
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
    Ok(Header {
        version,
        code,
        spec,
        counts,
        lists_words,
        table_words,
        children,
        body,
    })
}

/// The traced tables of a grid, checked against its lists.
enum Tables<'b> {
    Hashed(BitTable<'b>, VoxelHash<'b>),
    Dense(BitTable<'b>, DenseIndex<'b>),
    Nested(BitTable<'b>, &'b [Top]),
}

/// Checks the stored tables `words` (the tables' section, aligned) against
/// the lists (`cells`, the packed subdivisions `log2` of a nested grid,
/// the CSR `offsets` of a uniform grid; all checked): the bit table marks
/// exactly the cells, the voxel table finds each cell's list, the top
/// records are the ones a loaded grid makes. `at` is the section's offset
/// in the bytes, for the errors.
fn tables<'b>(
    h: &Header,
    words: &'b [u32],
    cells: &[u32],
    log2: &[u32],
    offsets: &[u32],
    at: usize,
) -> Result<Tables<'b>, GridError> {
    let voxels = h.spec.voxel_count();
    let (bits, rest) = top_bits(h, words, cells, at)?;
    let at = at + 4 * words_for(voxels);
    match h.code {
        UNIFORM_HASHED => {
            let slots: &[[u32; 2]] = bytemuck::try_cast_slice(rest)
                .map_err(|_| bad("the hash table is cut short", at))?;
            let hash = VoxelHash::borrowed(slots, cells).ok_or(bad(
                "the hash table does not find each listed voxel's list",
                at,
            ))?;
            Ok(Tables::Hashed(bits, hash))
        }
        UNIFORM_DENSE => {
            let dense = DenseIndex::borrowed(rest, voxels, cells, offsets)
                .ok_or(bad("the per-voxel offsets are not the lists'", at))?;
            Ok(Tables::Dense(bits, dense))
        }
        _ => {
            let tops: &[Top] = bytemuck::try_cast_slice(rest)
                .map_err(|_| bad("the top-voxel records are cut short", at))?;
            let log2 = |k: usize| unpack(log2[k]).unwrap_or_default();
            if tops.len() != voxels
                || !tops_of(voxels, cells, log2, |_| None, 0).eq(tops.iter().copied())
            {
                return Err(bad("the top-voxel records are not the lists'", at));
            }
            Ok(Tables::Nested(bits, tops))
        }
    }
}

/// The top level's bit table at the start of the traced tables `words`
/// (at byte `at`), checked to mark exactly the listed `cells`, and the
/// words after it.
fn top_bits<'b>(
    h: &Header,
    words: &'b [u32],
    cells: &[u32],
    at: usize,
) -> Result<(BitTable<'b>, &'b [u32]), GridError> {
    let voxels = h.spec.voxel_count();
    let (bits, rest) = words.split_at(words_for(voxels).min(words.len()));
    if !bit_words(voxels, cells).eq(bits.iter().copied()) {
        return Err(bad(
            "the bit table does not mark exactly the listed voxels",
            at,
        ));
    }
    Ok((BitTable::borrowed(bits), rest))
}

/// The children's lists as the stored child tables give them (each
/// child's cells its set bits, their subdivisions its top records'), to
/// be rebuilt and compared; `None` if the records do not say where each
/// child's tables lie, one after the other.
fn child_lists(records: &[u32], bits: &[u32], tops: &[u32]) -> Option<Vec<NestedChild>> {
    let records: &[ChildRecord] = bytemuck::try_cast_slice(records).ok()?;
    let (mut w, mut t) = (0usize, 0usize);
    let mut children = Vec::with_capacity(records.len());
    for r in records {
        let spec = r.spec()?;
        let voxels = spec.voxel_count();
        if r.bits as usize != w || r.tops as usize != t || voxels > crate::child::MAX_CHILD_VOXELS {
            return None;
        }
        let words = bits.get(w..w + words_for(voxels))?;
        let level_tops = tops.get(2 * t..2 * (t + voxels))?;
        let table = BitTable::borrowed(words);
        let cells: Vec<u32> = table.iter_ones().map(|p| p as u32).collect();
        if cells.last().is_some_and(|&c| c as usize >= voxels) {
            return None;
        }
        let log2 = cells
            .iter()
            .map(|&c| unpack(level_tops[2 * c as usize + 1] & 0x00ff_ffff))
            .collect::<Option<Vec<_>>>()?;
        children.push(NestedChild {
            parent: r.parent,
            cell: r.cell,
            spec,
            cells,
            log2,
        });
        w += words_for(voxels);
        t += voxels;
    }
    (w == bits.len() && 2 * t == tops.len()).then_some(children)
}

pub(crate) fn read(bytes: &[u8], limit: u64) -> Result<Grid, GridError> {
    let h = header(bytes)?;
    let (code, spec) = (h.code, h.spec);
    let [t, p, v, c, refs, ids, subs] = h.counts;
    // What the grid will allocate: bit table, voxel table, lists, objects.
    let voxels = spec.voxel_count() as u64;
    let table = match code {
        UNIFORM_HASHED => 16 * c,
        UNIFORM_DENSE => 4 * voxels,
        _ => 8 * voxels,
    };
    let [k, cb, ct] = h.children;
    let child_bytes = 4 * (RECORD_WORDS * k + cb) + 8 * ct;
    let needed =
        voxels / 8 + table + 4 * (h.lists_words + h.table_words) + 64 * p + 3 * child_bytes;
    if needed > limit {
        return Err(GridError::OverBudget { needed, limit });
    }

    let mut r = Reader {
        bytes,
        at: HEADER_BYTES,
    };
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
    let cells = r.u32s(c as usize)?;
    let log2_at = r.at;
    let log2 = r.u32s(if code == NESTED { c as usize } else { 0 })?;
    let offsets = r.u32s(if code == NESTED {
        subs as usize + 1
    } else {
        c as usize + 1
    })?;
    let list_refs = r.u32s(refs as usize)?;
    let tables_at = r.at;
    let stored = r.u32s(h.table_words as usize)?;
    let grid = if code == NESTED {
        let unpacked = log2
            .iter()
            .map(|&w| unpack(w))
            .collect::<Option<Vec<_>>>()
            .ok_or(bad("a subdivision word with its top byte set", log2_at))?;
        let children_at = r.at;
        let (children, child_tables) = if h.version == VERSION {
            r.at += 12;
            let records = r.u32s((RECORD_WORDS * k) as usize)?;
            let bits = r.u32s(cb as usize)?;
            let tops = r.u32s(2 * ct as usize)?;
            let children = child_lists(&records, &bits, &tops).ok_or(bad(
                "the child tables are not a tree of child grids",
                children_at,
            ))?;
            (children, Some((records, bits, tops)))
        } else {
            (Vec::new(), None)
        };
        let lists = NestedLists::with_children(
            cells.clone(),
            unpacked,
            children,
            offsets.clone(),
            list_refs,
        )?;
        let grid = Grid::new_nested(spec, triangles, polygons, lists)?;
        // The tables are the ones the grid derived from the lists.
        if let (Some((records, bits, tops)), Voxels::Nested(n)) = (child_tables, grid.voxels()) {
            let (r2, b2, t2) = n.child_tables();
            let same = bytemuck::cast_slice::<ChildRecord, u32>(r2) == &records[..]
                && b2 == &bits[..]
                && t2
                    .iter()
                    .flat_map(|t| [t.first, pack_top(t)])
                    .eq(tops.iter().copied());
            if !same {
                return Err(bad("the child tables are not the lists'", children_at));
            }
        }
        grid
    } else {
        let layout = if code == UNIFORM_HASHED {
            Layout::Hashed
        } else {
            Layout::Dense
        };
        let lists = VoxelLists::new(cells.clone(), offsets.clone(), list_refs)?;
        Grid::new(spec, triangles, polygons, lists, layout)?
    };
    if h.version != VERSION_WITHOUT_TABLES {
        match grid.voxels() {
            Voxels::Nested(n) if !n.child_tables().0.is_empty() => {
                // Marked voxels: the records the loaded grid made.
                let words = words_for(spec.voxel_count());
                let tops = n.tops().iter().flat_map(|t| [t.first, pack_top(t)]);
                if stored.get(..words) != Some(n.bits().raw())
                    || !tops.eq(stored[words..].iter().copied())
                {
                    return Err(bad("the top-voxel records are not the lists'", tables_at));
                }
            }
            _ => {
                tables(&h, &stored, &cells, &log2, &offsets, tables_at)?;
            }
        }
    }
    if ids.is_empty() {
        Ok(grid)
    } else {
        grid.with_ids(ids)
    }
}

/// Reads `bytes` in place (see [`GridView::in_place`]): the same checks as
/// [`read`], on slices of the bytes.
pub(crate) fn view(bytes: &[u8]) -> Result<GridView<'_>, GridError> {
    if cfg!(target_endian = "big") {
        return Err(bad(
            "a grid is read in place on little-endian targets only; load it with Grid::from_bytes",
            0,
        ));
    }
    let h = header(bytes)?;
    if h.version == VERSION_WITHOUT_TABLES {
        return Err(bad(
            "version 2 grids have no traced tables to read in place; bake the grid again",
            8,
        ));
    }
    let [t, p, v, c, refs, ids, subs] = h.counts.map(|n| n as usize);
    let [k, cb, ct] = h.children.map(|n| n as usize);
    if p != 0 || v != 0 {
        return Err(bad(
            "a grid with polygons cannot be read in place (their cell records are derived when loading); load it with Grid::from_bytes",
            HEADER_BYTES - 24,
        ));
    }
    let words: &[u32] = bytemuck::try_cast_slice(&bytes[HEADER_BYTES..h.body]).map_err(|_| {
        bad(
            "the bytes are not 4-byte aligned; embed them with an alignment (a #[repr(align(4))] wrapper around include_bytes!)",
            0,
        )
    })?;
    // The sections, in the order of the format; the length check made
    // every one of them lie inside `words`.
    let mut rest = words;
    let mut take = |n: usize| {
        let (section, after) = rest.split_at(n.min(rest.len()));
        rest = after;
        section
    };
    let triangles: &[[glam::Vec3; 3]] = bytemuck::try_cast_slice(take(9 * t))
        .map_err(|_| bad("the triangles are cut short", HEADER_BYTES))?;
    let ids = take(ids);
    let cells = take(c);
    let log2 = take(if h.code == NESTED { c } else { 0 });
    let offsets = take(if h.code == NESTED { subs + 1 } else { c + 1 });
    let list_refs = take(refs);
    let table = take(h.table_words as usize);
    // Version 4's nested grids end with the child section (`read`).
    let sectioned = h.version == VERSION && h.code == NESTED;
    let counts = take(if sectioned { 3 } else { 0 });
    let children_at =
        bytes.len() - 8 - 4 * (counts.len() + RECORD_WORDS as usize * k + cb + 2 * ct);
    let section = (take(RECORD_WORDS as usize * k), take(cb), take(2 * ct));
    let tables_at = children_at - 4 * table.len();

    check_primitives(&h.spec, triangles, &[])?;
    if h.code == NESTED {
        if let Some(k) = log2.iter().position(|&w| unpack(w).is_none()) {
            let at = HEADER_BYTES + 4 * (9 * t + ids.len() + c + k);
            return Err(bad("a subdivision word with its top byte set", at));
        }
        if k == 0 {
            let unpacked = log2.iter().map(|&w| unpack(w).unwrap_or_default());
            check_nested_lists(cells, unpacked, offsets, list_refs, |_| {})?;
        }
    } else {
        check_voxel_lists(cells, offsets, list_refs)?;
    }
    check_in_range(&h.spec, cells, list_refs, t as u64)?;
    if list_refs.len() as u64 >= u64::from(POLYGON_REF) {
        return Err(GridError::TooLarge {
            what: "references",
            count: list_refs.len() as u64,
        });
    }
    if k != 0 {
        let at = (tables_at, children_at);
        let voxels = view_children(&h, [cells, log2, offsets, list_refs], table, section, at)?;
        return Ok(GridView::borrowed(triangles, ids, voxels));
    }
    let voxels = match tables(&h, table, cells, log2, offsets, tables_at)? {
        Tables::Hashed(bits, hash) => {
            let index = Index::Hashed {
                hash,
                offsets: offsets.into(),
            };
            Voxels::Uniform(Uniform::borrowed(h.spec, bits, index, list_refs))
        }
        Tables::Dense(bits, dense) => Voxels::Uniform(Uniform::borrowed(
            h.spec,
            bits,
            Index::Dense(dense),
            list_refs,
        )),
        Tables::Nested(bits, tops) => Voxels::Nested(Nested::borrowed(
            h.spec,
            bits,
            tops,
            (&[], &[], &[]),
            offsets,
            list_refs,
        )),
    };
    Ok(GridView::borrowed(triangles, ids, voxels))
}

/// The voxels of a nested grid with child grids, read in place: accepted
/// exactly when [`read`] accepts them (it rebuilds the grid from the lists
/// and compares every table with the rebuilt grid's), here by the same
/// checks on the stored arrays: `NestedLists::with_children`'s on the
/// lists, `Nested::new`'s on the children, and each table against the one
/// `Nested::new` derives, record by record and voxel by voxel. Only the
/// children's cell lists and the top level's subdivisions are allocated
/// (the children's cells are their bit tables' set bits); the lists, the
/// references and every table stay in `bytes`.
fn view_children<'b>(
    h: &Header,
    [cells, log2, offsets, refs]: [&'b [u32]; 4],
    table: &'b [u32],
    (records, bits, tops): (&'b [u32], &'b [u32], &'b [u32]),
    (tables_at, children_at): (usize, usize),
) -> Result<Voxels<'b>, GridError> {
    let not_a_tree = || {
        bad(
            "the child tables are not a tree of child grids",
            children_at,
        )
    };
    let not_the_lists = || bad("the child tables are not the lists'", children_at);
    let children = child_lists(records, bits, tops).ok_or_else(not_a_tree)?;
    let top_log2: Vec<[u8; 3]> = log2
        .iter()
        .map(|&w| unpack(w).unwrap_or_default())
        .collect();
    // The lists, as `NestedLists::with_children` checks them.
    let marks = check_children(cells, &top_log2, &children)?;
    let levels = || {
        core::iter::once((cells, &top_log2[..]))
            .chain(children.iter().map(|c| (&c.cells[..], &c.log2[..])))
    };
    // The first sub-voxel of each level (they are numbered on through
    // the levels).
    let mut subs = 0u64;
    let mut starts = Vec::with_capacity(children.len() + 1);
    for (level, (lc, ll)) in levels().enumerate() {
        starts.push(subs as u32);
        let marked = |cell: u32| marks.binary_search(&(level as u32, cell)).is_ok();
        count_subs(lc, ll.iter().copied(), marked, &mut subs, |_| {})?;
    }
    check_sub_lists(subs, offsets, refs)?;
    // The children, as `Nested::new` checks them.
    for child in &children {
        let parent = match child.parent {
            0 => h.spec,
            p => children[p as usize - 1].spec,
        };
        crate::child::check_inside(&parent, child.cell, &child.spec)?;
        check_in_range(&child.spec, &child.cells, &[], 0)?;
    }
    // The records `Nested::new` writes: each child's box, resolution,
    // parent, and where its tables start in the arenas.
    let stored: &[ChildRecord] = bytemuck::try_cast_slice(records).map_err(|_| not_a_tree())?;
    let (mut w, mut t) = (0usize, 0usize);
    for (child, record) in children.iter().zip(stored) {
        let b = child.spec.bounds();
        let made = ChildRecord {
            min: b.min().to_array(),
            max: b.max().to_array(),
            resolution: child.spec.resolution(),
            parent: child.parent,
            cell: child.cell,
            bits: w as u32,
            tops: t as u32,
        };
        if *record != made {
            return Err(not_the_lists());
        }
        w += words_for(child.spec.voxel_count());
        t += child.spec.voxel_count();
    }
    let voxels = h.spec.voxel_count();
    let (top_bits, rest) = top_bits(h, table, cells, tables_at)?;
    // Every level's top records: a cell's first sub-voxel (numbered on
    // through the levels) and subdivision, or the mark of the child that
    // replaces it; zero elsewhere.
    let top_tops: &[Top] = bytemuck::try_cast_slice(rest)
        .map_err(|_| bad("the top-voxel records are cut short", tables_at))?;
    let child_tops: &[Top] = bytemuck::try_cast_slice(tops).map_err(|_| not_a_tree())?;
    let mut replaced: Vec<(u32, u32, u32)> = (children.iter().enumerate())
        .map(|(k, c)| (c.parent, c.cell, k as u32))
        .collect();
    replaced.sort_unstable();
    for (level, (lc, ll)) in levels().enumerate() {
        let (n, stored, at) = match level {
            0 => (voxels, top_tops, tables_at),
            k => {
                let r = stored[k - 1];
                let n = children[k - 1].spec.voxel_count();
                let level_tops = child_tops.get(r.tops as usize..r.tops as usize + n);
                (n, level_tops.ok_or_else(not_a_tree)?, children_at)
            }
        };
        let child = |c: u32| {
            let key = (level as u32, c);
            (replaced.binary_search_by(|&(lv, cell, _)| (lv, cell).cmp(&key)))
                .ok()
                .map(|i| replaced[i].2)
        };
        let made = tops_of(n, lc, |i| ll[i], child, starts[level]);
        if stored.len() != n || !made.eq(stored.iter().copied()) {
            return Err(bad("the top-voxel records are not the lists'", at));
        }
    }
    Ok(Voxels::Nested(Nested::borrowed(
        h.spec,
        top_bits,
        top_tops,
        (stored, bits, child_tops),
        offsets,
        refs,
    )))
}
