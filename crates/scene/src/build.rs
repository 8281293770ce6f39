//! Building a grid from primitives (the paper's §II set-up: "Each voxel has
//! a list of the objects which intersect with it").
//!
//! - Exact overlap: a primitive is listed in a voxel only if it really
//!   touches the voxel's overlap box — the separating-axis test for
//!   triangles, the plane/edge/reference-point test for polygons — not
//!   merely if their bounding boxes meet.
//! - Two passes, no per-voxel pushes: (1) count the voxels each primitive
//!   overlaps, (2) prefix-sum the counts so each primitive owns a slice of
//!   one pair buffer, (3) fill the slices in parallel, then one sort of the
//!   (voxel, primitive) keys turns the buffer into CSR lists.
//! - Parallel with rayon on native targets; single-threaded on
//!   `wasm32-unknown-unknown`, which has no threads.
//! - Degenerate (zero-area) triangles are never listed: they can never be
//!   hit, and they keep their ids.
//! - Memory is checked before the counting pass (voxel tables and objects)
//!   and during it (the counting stops as soon as the references exceed the
//!   budget), before anything large is allocated: a scene that would need
//!   more than the budget is refused with [`GridError::OverBudget`] after at
//!   most a budget's worth of overlap tests that succeed.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, Ordering};

use glam::{DVec3, Vec3};
use grid_core::{
    Aabb, Grid, GridError, GridSpec, Layout, Polygon, VoxelLists, triangle_box_overlap,
    triangle_is_degenerate,
};

#[cfg(not(target_arch = "wasm32"))]
use rayon::prelude::*;

/// Relative padding of the grid box around the scene: geometry must lie
/// strictly inside the box so that rays leaving it never skip a surface
/// lying on its faces; 1e-5 of the largest extent costs nothing measurable.
pub const BOUNDS_PADDING: f32 = 1e-5;

/// Default memory budget: 2 GiB.
pub const DEFAULT_MEMORY_BUDGET: u64 = 2 << 30;

/// Primitives per parallel work item: large enough to amortise scheduling,
/// small enough to balance two to sixty-four cores.
const CHUNK: usize = 2048;

/// How to build a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// Hashed (the paper's) or dense voxel table.
    pub layout: Layout,
    /// Refuse to build a grid needing more bytes than this.
    pub memory_budget: u64,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            layout: Layout::Hashed,
            memory_budget: DEFAULT_MEMORY_BUDGET,
        }
    }
}

/// The box a grid over these primitives should cover: their bounding box,
/// padded by [`BOUNDS_PADDING`] so every primitive lies strictly inside and
/// a flat scene still has a positive extent on every axis. `None` when
/// there are no primitives.
pub fn grid_bounds(triangles: &[[Vec3; 3]], polygons: &[Polygon]) -> Option<Aabb> {
    let points = triangles
        .iter()
        .flatten()
        .chain(polygons.iter().flat_map(|p| p.vertices()))
        .copied();
    let b = Aabb::around(points)?;
    let (min, max) = (b.min(), b.max());
    let size = b.extent().max_element();
    // A point-like scene still needs a box: scale the padding to the
    // magnitude of its coordinates (or to 1 at the origin).
    let magnitude = min.abs().max(max.abs()).max_element().max(1.0);
    let pad = if size > 0.0 {
        size * BOUNDS_PADDING
    } else {
        magnitude * BOUNDS_PADDING
    };
    let lo = Vec3::from_array(core::array::from_fn(|a| {
        let v = min[a] - pad;
        if v < min[a] { v } else { min[a].next_down() }
    }));
    let hi = Vec3::from_array(core::array::from_fn(|a| {
        let v = max[a] + pad;
        if v > max[a] { v } else { max[a].next_up() }
    }));
    Aabb::new(lo, hi).ok()
}

/// Bounds for an empty scene: the unit cube around the origin.
pub fn empty_bounds() -> Aabb {
    Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5)).unwrap_or_else(|_| unreachable!())
}

/// One primitive's voxel candidates and exact overlap test; `emit` gets
/// each overlapped voxel's linear index and may stop the enumeration.
fn overlapped(
    spec: &GridSpec,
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
    let [ri, rj, rk] = spec.voxel_range(lo, hi);
    for k in rk {
        for j in rj.clone() {
            for i in ri.clone() {
                let (blo, bhi): (DVec3, DVec3) = spec.overlap_box([i, j, k]);
                let hit = match triangles.get(id) {
                    Some(t) => triangle_box_overlap(t, blo, bhi),
                    None => polygons[id - triangles.len()].overlaps_box(blo, bhi),
                };
                if hit && emit(spec.linear_index([i, j, k]) as u32).is_break() {
                    return;
                }
            }
        }
    }
}

/// Builds a grid over `triangles` (ids `0..T`) and `polygons` (ids
/// `T..T+P`) with the given box and resolution.
///
/// # Errors
/// [`GridError::OverBudget`] if the grid would need more than
/// `options.memory_budget` bytes; when the counting pass stopped early,
/// `needed` is what the references counted by then would need, a lower
/// bound. Otherwise whatever [`Grid::new`] refuses (non-finite vertices,
/// more than 2^31 primitives or references).
pub fn build_grid(
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    spec: GridSpec,
    options: &BuildOptions,
) -> Result<Grid, GridError> {
    let total = triangles.len() + polygons.len();
    let chunks: Vec<std::ops::Range<usize>> = (0..total)
        .step_by(CHUNK)
        .map(|s| s..(s + CHUNK).min(total))
        .collect();

    // Pass 1: count each primitive's voxels, giving up as soon as the
    // references counted so far exceed what the budget can hold: otherwise
    // an over-budget grid (one polygon covering a few million voxels of a
    // flat box) costs a full counting pass before it is refused, and the
    // retries at coarser resolutions each cost another.
    let max_references = reference_limit(&spec, total, options)?;
    let counted = AtomicU64::new(0);
    let count_chunk = |r: &std::ops::Range<usize>| -> Option<Vec<u32>> {
        let mut counts = Vec::with_capacity(r.len());
        for id in r.clone() {
            let before = counted.load(Ordering::Relaxed);
            let mut n = 0u32;
            overlapped(&spec, &triangles, &polygons, id, |_| {
                n += 1;
                if before + u64::from(n) > max_references {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if counted.fetch_add(u64::from(n), Ordering::Relaxed) + u64::from(n) > max_references {
                return None;
            }
            counts.push(n);
        }
        Some(counts)
    };
    #[cfg(not(target_arch = "wasm32"))]
    let counts: Option<Vec<Vec<u32>>> = chunks.par_iter().map(count_chunk).collect();
    #[cfg(target_arch = "wasm32")]
    let counts: Option<Vec<Vec<u32>>> = chunks.iter().map(count_chunk).collect();
    let Some(counts) = counts else {
        // At least one more reference than fits.
        return Err(over_budget(&spec, max_references + 1, total, options));
    };

    // Prefix sum: where each chunk's pairs start.
    let mut starts = Vec::with_capacity(chunks.len() + 1);
    let mut references = 0u64;
    starts.push(0usize);
    for c in &counts {
        references += c.iter().map(|&n| u64::from(n)).sum::<u64>();
        starts.push(references as usize);
    }
    check_budget(&spec, references, total, options)?;

    // Pass 2: fill (voxel, primitive) keys into each chunk's slice.
    let mut keys = vec![0u64; references as usize];
    let mut slices = Vec::with_capacity(chunks.len());
    let mut rest = keys.as_mut_slice();
    for w in starts.windows(2) {
        let (head, tail) = rest.split_at_mut(w[1] - w[0]);
        slices.push(head);
        rest = tail;
    }
    let fill_chunk = |(r, out): (&std::ops::Range<usize>, &mut &mut [u64])| {
        let mut at = 0;
        for id in r.clone() {
            overlapped(&spec, &triangles, &polygons, id, |cell| {
                out[at] = (u64::from(cell) << 32) | id as u64;
                at += 1;
                ControlFlow::Continue(())
            });
        }
    };
    #[cfg(not(target_arch = "wasm32"))]
    chunks
        .par_iter()
        .zip(slices.par_iter_mut())
        .for_each(fill_chunk);
    #[cfg(target_arch = "wasm32")]
    chunks.iter().zip(slices.iter_mut()).for_each(fill_chunk);

    // Sorting by (voxel, primitive) groups each voxel's list, in id order.
    #[cfg(not(target_arch = "wasm32"))]
    keys.par_sort_unstable();
    #[cfg(target_arch = "wasm32")]
    keys.sort_unstable();

    let mut lists = VoxelLists {
        cells: Vec::new(),
        offsets: vec![0],
        refs: Vec::with_capacity(keys.len()),
    };
    for &key in &keys {
        let cell = (key >> 32) as u32;
        if lists.cells.last() != Some(&cell) {
            if !lists.cells.is_empty() {
                lists.offsets.push(lists.refs.len() as u32);
            }
            lists.cells.push(cell);
        }
        lists.refs.push(key as u32);
    }
    if !lists.cells.is_empty() {
        lists.offsets.push(lists.refs.len() as u32);
    }
    drop(keys);
    Grid::new(spec, triangles, polygons, lists, options.layout)
}

/// Bytes a build with `references` references needs at its peak.
fn needed_bytes(
    spec: &GridSpec,
    references: u64,
    primitives: usize,
    options: &BuildOptions,
) -> u64 {
    let voxels = spec.voxel_count() as u64;
    let table = match options.layout {
        Layout::Hashed => 0,
        Layout::Dense => 4 * voxels,
    };
    // The key buffer (8 B per reference) and the lists (4 B per reference
    // plus up to 4 + 16 B of offsets and hash per occupied voxel) coexist
    // briefly; objects take 36 B per triangle.
    (voxels / 8 + table)
        .saturating_add(references.saturating_mul(32))
        .saturating_add(36 * primitives as u64)
}

/// The error for a build needing at least `references` references.
fn over_budget(
    spec: &GridSpec,
    references: u64,
    primitives: usize,
    options: &BuildOptions,
) -> GridError {
    GridError::OverBudget {
        needed: needed_bytes(spec, references, primitives, options),
        limit: options.memory_budget,
    }
}

/// The most references a build within the budget can have; refuses at
/// once a grid whose voxel tables and objects alone exceed it.
fn reference_limit(
    spec: &GridSpec,
    primitives: usize,
    options: &BuildOptions,
) -> Result<u64, GridError> {
    let fixed = needed_bytes(spec, 0, primitives, options);
    if fixed > options.memory_budget {
        return Err(over_budget(spec, 0, primitives, options));
    }
    Ok((options.memory_budget - fixed) / 32)
}

/// Refuses a build whose grid, or whose build buffers, would exceed the budget.
fn check_budget(
    spec: &GridSpec,
    references: u64,
    primitives: usize,
    options: &BuildOptions,
) -> Result<(), GridError> {
    if needed_bytes(spec, references, primitives, options) > options.memory_budget {
        return Err(over_budget(spec, references, primitives, options));
    }
    Ok(())
}
