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
//! - Progress and cancellation ([`build_grid_with_progress`]): an observer
//!   hears the phase and the fraction done after every chunk of
//!   primitives (not per primitive: one report per chunk of overlap
//!   enumerations costs nothing measurable), the fraction never decreases,
//!   and the observer may stop the build at its next report.

use std::convert::Infallible;
use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::PoisonError;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

use glam::Vec3;
use grid_core::{Aabb, Grid, GridError, GridSpec, Layout, Polygon, Structure, VoxelLists};

use crate::cost::CostModel;
use crate::subdivision::NestedOptions;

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

/// Shares of the whole build each phase is reported as taking, in phase
/// order (they sum to 1). Counting and filling run the same overlap tests
/// and dominate; the sort of 8-byte keys comes next; turning the keys into
/// lists and [`Grid::new`]'s tables are single passes over the references.
/// Rough shares of a dragon build on two cores: only the shape of the
/// progress bar depends on them, never the grid.
const UNIFORM_SHARES: [f64; 6] = [0.38, 0.38, 0.14, 0.04, 0.0, 0.06];

/// The same for a nested grid, whose top level is coarse and whose
/// sub-grids' overlap tests are most of the work.
const NESTED_SHARES: [f64; 6] = [0.12, 0.12, 0.04, 0.02, 0.65, 0.05];

/// Keys between two progress reports while the sorted keys become lists:
/// a report per ~1 ms of that loop.
const LIST_REPORT_KEYS: usize = 1 << 18;

/// A step of a grid build, in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BuildPhase {
    /// Pass 1: counting the voxels each primitive overlaps.
    Counting,
    /// Pass 2: writing the (voxel, primitive) pairs.
    Filling,
    /// Sorting the pairs into per-voxel order (reported at its start and
    /// end only: the parallel sort cannot report from inside).
    Sorting,
    /// Turning the sorted pairs into the voxel lists.
    Lists,
    /// A nested grid: cutting each top voxel into its sub-grid and listing
    /// the sub-voxels (absent from a uniform build).
    Subdividing,
    /// The bit table and voxel table ([`Grid::new`]).
    Tables,
    /// Finished: the last report of a build that was not stopped.
    Done,
}

impl BuildPhase {
    /// A short description, for progress displays.
    pub fn name(self) -> &'static str {
        match self {
            BuildPhase::Counting => "counting overlaps",
            BuildPhase::Filling => "filling voxel lists",
            BuildPhase::Sorting => "sorting references",
            BuildPhase::Lists => "grouping lists",
            BuildPhase::Subdividing => "subdividing voxels",
            BuildPhase::Tables => "building tables",
            BuildPhase::Done => "done",
        }
    }

    /// The share of the build done when this phase starts.
    fn start(self, shares: &[f64; 6]) -> f64 {
        shares.iter().take(self as usize).sum()
    }

    /// The share of the build this phase takes.
    fn share(self, shares: &[f64; 6]) -> f64 {
        shares.get(self as usize).copied().unwrap_or(0.0)
    }
}

/// How far a build has got.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildProgress {
    /// The step running.
    pub phase: BuildPhase,
    /// How much of that step is done, 0..=1.
    pub phase_done: f32,
    /// How much of the whole build is done, 0..=1: never smaller than in
    /// the report before, and 1 exactly in the final, [`BuildPhase::Done`]
    /// report.
    pub done: f32,
    /// 1 for the first build; a caller that retries a coarser grid after a
    /// memory budget refusal (the `scene` crate's
    /// `MeshGrid::build_with_progress`) counts up.
    pub attempt: u32,
}

/// What a build's observer is: called with each progress report, from any
/// of the build's threads (never two at once); returning
/// `ControlFlow::Break` stops the build at its next check.
pub type BuildObserver<'a> = &'a (dyn Fn(BuildProgress) -> ControlFlow<()> + Sync);

/// Why a build did not finish: the observer stopped it
/// ([`build_grid_with_progress`]), or the grid could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The observer returned `ControlFlow::Break` (a build superseded by a
    /// newer one, or cancelled by the user).
    #[error("the build was cancelled")]
    Cancelled,
    /// The grid could not be made: over the memory budget, non-finite
    /// vertices, more than 2^31 primitives or references.
    #[error(transparent)]
    Grid(#[from] GridError),
}

/// Turns per-chunk events of a build into ordered [`BuildProgress`]
/// reports and remembers a request to stop, with the observer's reason
/// `S` (`Infallible` for [`build_grid`], whose observer never stops).
pub(crate) struct Reporter<'a, S> {
    observer: &'a (dyn Fn(BuildProgress) -> ControlFlow<S> + Sync),
    shares: &'static [f64; 6],
    /// The largest `done` reported so far; held while the observer runs so
    /// reports from different threads arrive in order.
    last: Mutex<f32>,
    stop: AtomicBool,
    reason: Mutex<Option<S>>,
}

impl<'a, S> Reporter<'a, S> {
    fn new(
        observer: &'a (dyn Fn(BuildProgress) -> ControlFlow<S> + Sync),
        structure: Structure,
    ) -> Reporter<'a, S> {
        Reporter {
            observer,
            shares: match structure {
                Structure::Nested => &NESTED_SHARES,
                Structure::Uniform => &UNIFORM_SHARES,
            },
            last: Mutex::new(0.0),
            stop: AtomicBool::new(false),
            reason: Mutex::new(None),
        }
    }

    /// The observer's reason for stopping, once the build has stopped.
    pub(crate) fn take_reason(&self) -> Option<S> {
        self.reason
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
    }

    /// Reports `phase` as `fraction` done (clamped to 0..=1).
    pub(crate) fn report(&self, phase: BuildPhase, fraction: f64) {
        let fraction = fraction.clamp(0.0, 1.0);
        let overall = if phase == BuildPhase::Done {
            1.0
        } else {
            // Never 1 before the end: f32 rounding of 0.999… would say done.
            ((phase.start(self.shares) + phase.share(self.shares) * fraction) as f32)
                .min(1.0_f32.next_down())
        };
        let mut last = self.last.lock().unwrap_or_else(PoisonError::into_inner);
        let done = overall.max(*last);
        *last = done;
        let progress = BuildProgress {
            phase,
            phase_done: fraction as f32,
            done,
            attempt: 1,
        };
        if let ControlFlow::Break(reason) = (self.observer)(progress) {
            self.reason
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .get_or_insert(reason);
            self.stop.store(true, Ordering::Relaxed);
        }
    }

    /// Whether the observer asked to stop.
    pub(crate) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// How to build a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// The paper's uniform grid, or a nested grid whose top level is the
    /// spec given to the build.
    pub structure: Structure,
    /// Hashed (the paper's) or dense voxel table (a uniform grid's).
    pub layout: Layout,
    /// Refuse to build a grid needing more bytes than this.
    pub memory_budget: u64,
    /// The unit costs a nested grid's subdivisions are chosen by.
    pub model: CostModel,
    /// How a nested grid is shaped.
    pub nested: NestedOptions,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            structure: Structure::Uniform,
            layout: Layout::Hashed,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            model: CostModel::MEASURED,
            nested: NestedOptions::default(),
        }
    }
}

/// The box a grid over these primitives should cover: their bounding box,
/// padded by [`BOUNDS_PADDING`] so every primitive lies strictly inside and
/// a flat scene still has a positive extent on every axis. `None` when
/// there are no primitives.
pub fn grid_bounds(triangles: &[[Vec3; 3]], polygons: &[Polygon]) -> Option<Aabb> {
    // A plain loop over the triangles: through a flatten-chain iterator the
    // box took a quarter of a large scene's whole build.
    let chunk = |c: &[[Vec3; 3]]| {
        let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        let mut finite = true;
        for t in c {
            for &v in t {
                finite &= v.is_finite();
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (finite, lo, hi)
    };
    let merge =
        |a: (bool, Vec3, Vec3), b: (bool, Vec3, Vec3)| (a.0 & b.0, a.1.min(b.1), a.2.max(b.2));
    let empty = (true, Vec3::INFINITY, Vec3::NEG_INFINITY);
    // min and max are exact, so the box is the same on any thread count.
    #[cfg(not(target_arch = "wasm32"))]
    let (finite, mut lo, mut hi) = triangles
        .par_chunks(BOUNDS_CHUNK)
        .map(chunk)
        .reduce(|| empty, merge);
    #[cfg(target_arch = "wasm32")]
    let (finite, mut lo, mut hi) = triangles.chunks(BOUNDS_CHUNK).map(chunk).fold(empty, merge);
    if !finite {
        return None;
    }
    let polygon_box = Aabb::around(polygons.iter().flat_map(|p| p.vertices()).copied());
    if !polygons.is_empty() {
        let p = polygon_box?;
        (lo, hi) = (lo.min(p.min()), hi.max(p.max()));
    }
    let b = Aabb::new(lo, hi).ok()?;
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

/// Triangles per parallel work item of [`grid_bounds`].
const BOUNDS_CHUNK: usize = 16384;

/// Bounds for an empty scene: the unit cube around the origin.
pub fn empty_bounds() -> Aabb {
    Aabb::new(Vec3::splat(-0.5), Vec3::splat(0.5)).expect("constant, finite, ordered corners")
}

/// Builds a grid over `triangles` (numbered `0..T` in the order given) and
/// `polygons` (numbered `T..T+P`) with the given box and resolution.
///
/// The grid stores the triangles in Morton order of their centroids
/// ([`crate::morton_order`], for locality) and reports every hit by the
/// number given here ([`grid_core::Hit::primitive`]).
///
/// # Errors
/// [`GridError::OverBudget`] if the grid would need more than
/// `options.memory_budget` bytes; when the counting pass stopped early,
/// `needed` is what the references counted by then would need, a lower
/// bound. Otherwise whatever [`Grid::new`] refuses (non-finite vertices,
/// primitives outside the box, more than 2^31 primitives or references).
pub fn build_grid(
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    spec: GridSpec,
    options: &BuildOptions,
) -> Result<Grid, GridError> {
    let never_stops = |_| ControlFlow::<Infallible>::Continue(());
    match build(triangles, polygons, spec, options, &never_stops)? {
        Ok(grid) => Ok(grid),
        Err(never) => match never {},
    }
}

/// [`build_grid`], telling `observer` how far it has got: after every
/// chunk of primitives in the two overlap passes, at the start and end of
/// the sort, during the list grouping, and once with [`BuildPhase::Done`]
/// and `done` = 1 at the end. The grid is the one [`build_grid`] builds.
///
/// # Errors
/// [`BuildError::Cancelled`] if the observer returned
/// `ControlFlow::Break`: the build then stops at its next report (within a
/// chunk per thread in the overlap passes; a sort in progress finishes
/// first). Otherwise as [`build_grid`], in [`BuildError::Grid`].
pub fn build_grid_with_progress(
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    spec: GridSpec,
    options: &BuildOptions,
    observer: BuildObserver<'_>,
) -> Result<Grid, BuildError> {
    match build(triangles, polygons, spec, options, observer)? {
        Ok(grid) => Ok(grid),
        Err(()) => Err(BuildError::Cancelled),
    }
}

/// The build itself: the grid, or the reason the observer gave for
/// stopping it.
fn build<S: Send>(
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    spec: GridSpec,
    options: &BuildOptions,
    observer: &(dyn Fn(BuildProgress) -> ControlFlow<S> + Sync),
) -> Result<Result<Grid, S>, GridError> {
    let reporter = Reporter::new(observer, options.structure);
    // Triangles in Morton order (see `order`); `order[i]` is the caller's
    // number of the i-th triangle stored. Polygons keep their order.
    let bounds = spec.bounds();
    let order = crate::order::morton_order(&triangles, bounds.min(), bounds.max());
    let triangles = crate::order::permuted(&triangles, &order);
    let first_polygon = triangles.len() as u32;
    let ids: Vec<u32> = order
        .into_iter()
        .chain((0..polygons.len() as u32).map(|p| first_polygon + p))
        .collect();
    let lists = match voxel_lists(&triangles, &polygons, &spec, options, &reporter)? {
        Ok(lists) => lists,
        Err(reason) => return Ok(Err(reason)),
    };
    let grid = match options.structure {
        Structure::Uniform => {
            reporter.report(BuildPhase::Tables, 0.0);
            if let Some(reason) = reporter.take_reason() {
                return Ok(Err(reason));
            }
            Grid::new(spec, triangles, polygons, lists, options.layout)?
        }
        Structure::Nested => {
            let nested = match crate::nested::subdivide(
                &lists, &triangles, &polygons, &spec, options, &reporter,
            )? {
                Ok(nested) => nested,
                Err(reason) => return Ok(Err(reason)),
            };
            drop(lists);
            reporter.report(BuildPhase::Tables, 0.0);
            if let Some(reason) = reporter.take_reason() {
                return Ok(Err(reason));
            }
            Grid::new_nested(spec, triangles, polygons, nested)?
        }
    };
    let grid = grid.with_ids(ids)?;
    reporter.report(BuildPhase::Done, 1.0);
    Ok(Ok(grid))
}

/// The builder's passes (paper §II: "each voxel has a list of the objects
/// which intersect with it"): the lists of `spec`'s voxels over the
/// primitives as stored, or the observer's reason for stopping.
fn voxel_lists<S: Send>(
    triangles: &[[Vec3; 3]],
    polygons: &[Polygon],
    spec: &GridSpec,
    options: &BuildOptions,
    reporter: &Reporter<'_, S>,
) -> Result<Result<VoxelLists, S>, GridError> {
    let spec = *spec;
    let total = triangles.len() + polygons.len();
    let chunks: Vec<std::ops::Range<usize>> = (0..total)
        .step_by(CHUNK)
        .map(|s| s..(s + CHUNK).min(total))
        .collect();
    let chunk_count = chunks.len().max(1) as f64;

    // Pass 1: count each primitive's voxels, giving up as soon as the
    // references counted so far exceed what the budget can hold: otherwise
    // an over-budget grid (one polygon covering a few million voxels of a
    // flat box) costs a full counting pass before it is refused, and the
    // retries at coarser resolutions each cost another.
    let max_references = reference_limit(&spec, total, options)?;
    reporter.report(BuildPhase::Counting, 0.0);
    let counted = AtomicU64::new(0);
    let chunks_done = AtomicUsize::new(0);
    // Each chunk keeps the (voxel, primitive) keys it finds, so the overlap
    // tests run once (they are most of a build's time); the fill pass only
    // copies them into place.
    let count_chunk = |r: &std::ops::Range<usize>| -> Result<Vec<u64>, OverBudget> {
        // A stopped build's keys are thrown away: leave the chunk undone.
        if reporter.stopped() {
            return Ok(Vec::new());
        }
        let mut keys = Vec::with_capacity(r.len() * 2);
        for id in r.clone() {
            let before = counted.load(Ordering::Relaxed);
            let mut n = 0u32;
            crate::cells::overlapped(&spec, triangles, polygons, id, |cell| {
                n += 1;
                keys.push((u64::from(cell) << 32) | id as u64);
                if before + u64::from(n) > max_references {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if counted.fetch_add(u64::from(n), Ordering::Relaxed) + u64::from(n) > max_references {
                return Err(OverBudget);
            }
        }
        let done = chunks_done.fetch_add(1, Ordering::Relaxed) + 1;
        reporter.report(BuildPhase::Counting, done as f64 / chunk_count);
        Ok(keys)
    };
    #[cfg(not(target_arch = "wasm32"))]
    let counts: Result<Vec<Vec<u64>>, OverBudget> = chunks.par_iter().map(count_chunk).collect();
    #[cfg(target_arch = "wasm32")]
    let counts: Result<Vec<Vec<u64>>, OverBudget> = chunks.iter().map(count_chunk).collect();
    let counts = match counts {
        Ok(counts) => counts,
        // At least one more reference than fits.
        Err(OverBudget) => {
            return Err(over_budget(&spec, max_references + 1, total, options));
        }
    };
    if let Some(reason) = reporter.take_reason() {
        return Ok(Err(reason));
    }

    // Prefix sum: where each chunk's pairs start.
    let mut starts = Vec::with_capacity(chunks.len() + 1);
    let mut references = 0u64;
    starts.push(0usize);
    for c in &counts {
        references += c.len() as u64;
        starts.push(references as usize);
    }
    check_budget(&spec, references, total, options)?;

    // Pass 2: fill (voxel, primitive) keys into each chunk's slice.
    reporter.report(BuildPhase::Filling, 0.0);
    let mut keys = vec![0u64; references as usize];
    let mut slices = Vec::with_capacity(chunks.len());
    let mut rest = keys.as_mut_slice();
    for w in starts.windows(2) {
        let (head, tail) = rest.split_at_mut(w[1] - w[0]);
        slices.push(head);
        rest = tail;
    }
    let chunks_done = AtomicUsize::new(0);
    let fill_chunk = |(found, out): (&Vec<u64>, &mut &mut [u64])| {
        // A stopped build's keys are thrown away, so the rest need not be
        // written.
        if reporter.stopped() {
            return;
        }
        out.copy_from_slice(found);
        let done = chunks_done.fetch_add(1, Ordering::Relaxed) + 1;
        reporter.report(BuildPhase::Filling, done as f64 / chunk_count);
    };
    #[cfg(not(target_arch = "wasm32"))]
    counts
        .par_iter()
        .zip(slices.par_iter_mut())
        .for_each(fill_chunk);
    #[cfg(target_arch = "wasm32")]
    counts.iter().zip(slices.iter_mut()).for_each(fill_chunk);
    drop(counts);
    if let Some(reason) = reporter.take_reason() {
        return Ok(Err(reason));
    }

    // Sorting by (voxel, primitive) groups each voxel's list, in id order.
    reporter.report(BuildPhase::Sorting, 0.0);
    if let Some(reason) = reporter.take_reason() {
        return Ok(Err(reason));
    }
    #[cfg(not(target_arch = "wasm32"))]
    keys.par_sort_unstable();
    #[cfg(target_arch = "wasm32")]
    keys.sort_unstable();
    reporter.report(BuildPhase::Sorting, 1.0);

    let (mut cells, mut offsets, mut refs) = (Vec::new(), vec![0], Vec::with_capacity(keys.len()));
    let key_count = keys.len().max(1) as f64;
    for (block, block_keys) in keys.chunks(LIST_REPORT_KEYS).enumerate() {
        if let Some(reason) = reporter.take_reason() {
            return Ok(Err(reason));
        }
        reporter.report(
            BuildPhase::Lists,
            (block * LIST_REPORT_KEYS) as f64 / key_count,
        );
        for &key in block_keys {
            let cell = (key >> 32) as u32;
            if cells.last() != Some(&cell) {
                if !cells.is_empty() {
                    offsets.push(refs.len() as u32);
                }
                cells.push(cell);
            }
            refs.push(key as u32);
        }
    }
    if !cells.is_empty() {
        offsets.push(refs.len() as u32);
    }
    drop(keys);
    if let Some(reason) = reporter.take_reason() {
        return Ok(Err(reason));
    }
    Ok(Ok(VoxelLists::new(cells, offsets, refs)?))
}

/// Why the counting pass stopped early: the references counted exceed the
/// budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct OverBudget;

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
    // briefly; objects take 36 B per triangle and 4 B for its number.
    (voxels / 8 + table)
        .saturating_add(references.saturating_mul(32))
        .saturating_add(40 * primitives as u64)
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use protocol::SplitMix64;

    /// `count` small random triangles in the unit cube, some of them
    /// degenerate (a repeated corner), so every code path of the passes runs.
    fn triangles(count: usize, seed: u64) -> Vec<[Vec3; 3]> {
        let mut rng = SplitMix64::new(seed);
        let mut point = || {
            Vec3::new(
                rng.next_f64() as f32,
                rng.next_f64() as f32,
                rng.next_f64() as f32,
            )
        };
        (0..count)
            .map(|i| {
                let a = point();
                let b = a + (point() - 0.5) * 0.2;
                let c = if i % 17 == 0 {
                    a
                } else {
                    a + (point() - 0.5) * 0.2
                };
                [a, b, c]
            })
            .collect()
    }

    fn spec_for(tris: &[[Vec3; 3]], voxels: u64) -> GridSpec {
        GridSpec::cubic(grid_bounds(tris, &[]).unwrap(), voxels).unwrap()
    }

    /// Builds with an observer that records every report.
    fn observed(
        tris: Vec<[Vec3; 3]>,
        spec: GridSpec,
        options: &BuildOptions,
    ) -> (Result<Grid, BuildError>, Vec<BuildProgress>) {
        let seen = Mutex::new(Vec::new());
        let result = build_grid_with_progress(tris, vec![], spec, options, &|p| {
            seen.lock().unwrap().push(p);
            ControlFlow::Continue(())
        });
        (result, seen.into_inner().unwrap())
    }

    /// The invariants of one finished build's reports.
    fn check_reports(reports: &[BuildProgress]) {
        assert!(!reports.is_empty());
        for w in reports.windows(2) {
            assert!(w[0].done <= w[1].done, "done went back: {w:?}");
            assert!(w[0].phase <= w[1].phase, "phase went back: {w:?}");
        }
        for r in reports {
            assert!((0.0..=1.0).contains(&r.done) && (0.0..=1.0).contains(&r.phase_done));
            assert_eq!(r.attempt, 1);
        }
        let last = reports.last().unwrap();
        assert_eq!((last.phase, last.done), (BuildPhase::Done, 1.0));
        assert_eq!(
            reports.iter().filter(|r| r.done == 1.0).count(),
            1,
            "1.0 only at the end"
        );
    }

    #[test]
    fn progress_is_monotone_and_reaches_one_with_the_same_grid() {
        // 20 chunks of primitives, so the parallel passes report from both
        // threads at once.
        let tris = triangles(20 * CHUNK, 3);
        let spec = spec_for(&tris, 40 * 40 * 40);
        for layout in [Layout::Hashed, Layout::Dense] {
            let options = BuildOptions {
                layout,
                ..BuildOptions::default()
            };
            let (grid, reports) = observed(tris.clone(), spec, &options);
            let grid = grid.unwrap();
            check_reports(&reports);
            // A report per chunk in each overlap pass, plus their starts.
            for phase in [BuildPhase::Counting, BuildPhase::Filling] {
                let n = reports.iter().filter(|r| r.phase == phase).count();
                assert_eq!(n, 20 + 1, "{phase:?}");
            }
            for phase in [BuildPhase::Sorting, BuildPhase::Lists, BuildPhase::Tables] {
                assert!(reports.iter().any(|r| r.phase == phase), "{phase:?}");
            }
            let plain = build_grid(tris.clone(), vec![], spec, &options).unwrap();
            assert_eq!(grid.to_bytes(), plain.to_bytes());
            grid.validate().unwrap();
        }
    }

    #[test]
    fn the_observer_can_stop_the_build() {
        let tris = triangles(8 * CHUNK, 4);
        let spec = spec_for(&tris, 32 * 32 * 32);
        for stop_at in [
            BuildPhase::Counting,
            BuildPhase::Filling,
            BuildPhase::Sorting,
            BuildPhase::Lists,
            BuildPhase::Tables,
        ] {
            let seen = Mutex::new(Vec::new());
            let result = build_grid_with_progress(
                tris.clone(),
                vec![],
                spec,
                &BuildOptions::default(),
                &|p| {
                    seen.lock().unwrap().push(p.phase);
                    if p.phase >= stop_at {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                },
            );
            assert!(matches!(result, Err(BuildError::Cancelled)), "{stop_at:?}");
            let seen = seen.into_inner().unwrap();
            // Nothing after the phase it was stopped in (a chunk each thread
            // had started may still report).
            assert!(seen.iter().all(|&p| p <= stop_at), "{stop_at:?}: {seen:?}");
            assert!(!seen.contains(&BuildPhase::Done));
        }
    }

    #[test]
    fn an_empty_scene_and_an_over_budget_one_report_sensibly() {
        let spec = GridSpec::cubic(empty_bounds(), 8).unwrap();
        let (grid, reports) = observed(vec![], spec, &BuildOptions::default());
        assert_eq!(grid.unwrap().references(), 0);
        check_reports(&reports);
        // Refused during counting: an error, and no Done report.
        let tris = triangles(4 * CHUNK, 5);
        let options = BuildOptions {
            memory_budget: 400_000,
            ..BuildOptions::default()
        };
        let (result, reports) = observed(tris.clone(), spec_for(&tris, 4096), &options);
        assert!(matches!(
            result,
            Err(BuildError::Grid(GridError::OverBudget { .. }))
        ));
        assert!(!reports.is_empty());
        assert!(
            reports
                .iter()
                .all(|r| r.phase == BuildPhase::Counting && r.done < 1.0)
        );
    }

    /// The grid stores the triangles in Morton order, not the caller's,
    /// and every hit names the caller's triangle: a ray down onto the
    /// centroid of each triangle of a scattered set hits that triangle.
    #[test]
    fn hits_name_the_callers_triangles() {
        use grid_core::{Ray, Scratch};
        let tris: Vec<[Vec3; 3]> = (0..500)
            .map(|i| {
                // A scattered order along a 100 × 5 layout of small flat
                // triangles, so the Morton order differs from the file's.
                let (x, y) = ((i * 37 % 100) as f32 * 0.01, (i / 100) as f32 * 0.2);
                let c = Vec3::new(x, y, 0.5);
                [
                    c,
                    c + Vec3::new(0.008, 0.0, 0.0),
                    c + Vec3::new(0.0, 0.15, 0.0),
                ]
            })
            .collect();
        let grid = build_grid(
            tris.clone(),
            vec![],
            spec_for(&tris, 4096),
            &BuildOptions::default(),
        )
        .unwrap();
        grid.validate().unwrap();
        let stored: Vec<u32> = (0..tris.len() as u32)
            .map(|i| grid.primitive_id(i))
            .collect();
        assert_ne!(
            stored,
            (0..tris.len() as u32).collect::<Vec<_>>(),
            "not the identity"
        );
        let mut sorted = stored.clone();
        sorted.sort_unstable();
        assert_eq!(
            sorted,
            (0..tris.len() as u32).collect::<Vec<_>>(),
            "a permutation"
        );
        let mut scratch = Scratch::new();
        for (i, t) in tris.iter().enumerate() {
            let centroid = (t[0] + t[1] + t[2]) / 3.0;
            let ray = Ray::from_origin(centroid + Vec3::Z, -Vec3::Z).unwrap();
            let hit = grid.closest_hit(&ray, &mut scratch).unwrap();
            assert_eq!(hit.primitive, i as u32);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_build_reports_in_order_and_builds_the_plain_grid(
            count in 0usize..6000,
            n in 1u64..24,
            seed in any::<u64>(),
        ) {
            let tris = triangles(count, seed);
            let spec = if tris.is_empty() {
                GridSpec::cubic(empty_bounds(), n * n * n).unwrap()
            } else {
                spec_for(&tris, n * n * n)
            };
            let options = BuildOptions::default();
            let (grid, reports) = observed(tris.clone(), spec, &options);
            check_reports(&reports);
            let plain = build_grid(tris, vec![], spec, &options).unwrap();
            prop_assert_eq!(grid.unwrap().to_bytes(), plain.to_bytes());
        }
    }
}
