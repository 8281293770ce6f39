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

use std::ops::ControlFlow;
use std::sync::Mutex;
use std::sync::PoisonError;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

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

/// Shares of the whole build each phase is reported as taking, in phase
/// order (they sum to 1). Counting and filling run the same overlap tests
/// and dominate; the sort of 8-byte keys comes next; turning the keys into
/// lists and [`Grid::new`]'s tables are single passes over the references.
/// Rough shares of a dragon build on two cores: only the shape of the
/// progress bar depends on them, never the grid.
const PHASE_SHARES: [f64; 5] = [0.38, 0.38, 0.14, 0.04, 0.06];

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
            BuildPhase::Tables => "building tables",
            BuildPhase::Done => "done",
        }
    }

    /// The share of the build done when this phase starts.
    fn start(self) -> f64 {
        PHASE_SHARES.iter().take(self as usize).sum()
    }

    /// The share of the build this phase takes.
    fn share(self) -> f64 {
        PHASE_SHARES.get(self as usize).copied().unwrap_or(0.0)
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

/// Turns per-chunk events of a build into ordered [`BuildProgress`]
/// reports and remembers a request to stop.
struct Reporter<'a> {
    observer: BuildObserver<'a>,
    /// The largest `done` reported so far; held while the observer runs so
    /// reports from different threads arrive in order.
    last: Mutex<f32>,
    stop: AtomicBool,
}

impl<'a> Reporter<'a> {
    fn new(observer: BuildObserver<'a>) -> Reporter<'a> {
        Reporter {
            observer,
            last: Mutex::new(0.0),
            stop: AtomicBool::new(false),
        }
    }

    /// Reports `phase` as `fraction` done (clamped to 0..=1).
    fn report(&self, phase: BuildPhase, fraction: f64) {
        let fraction = fraction.clamp(0.0, 1.0);
        let overall = if phase == BuildPhase::Done {
            1.0
        } else {
            // Never 1 before the end: f32 rounding of 0.999… would say done.
            ((phase.start() + phase.share() * fraction) as f32).min(1.0_f32.next_down())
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
        if (self.observer)(progress).is_break() {
            self.stop.store(true, Ordering::Relaxed);
        }
    }

    /// Whether the observer asked to stop.
    fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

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
    // A triangle whose box lies inside the grid and spans more than one
    // voxel on at most one axis overlaps every voxel of its range: its
    // other two coordinates stay inside one voxel (with margin to spare,
    // by `voxel_range`), and it is connected, so it passes through every
    // slab its box spans on the third axis. No separating-axis test is
    // needed then — and for fine meshes that is most triangles.
    let spans = [&ri, &rj, &rk].iter().filter(|r| r.len() > 1).count();
    let bounds = spec.bounds();
    let trivial = id < triangles.len()
        && spans <= 1
        && lo.cmpge(bounds.min()).all()
        && hi.cmple(bounds.max()).all();
    for k in rk {
        for j in rj.clone() {
            for i in ri.clone() {
                let hit = trivial || {
                    let (blo, bhi): (DVec3, DVec3) = spec.overlap_box([i, j, k]);
                    match triangles.get(id) {
                        Some(t) => triangle_box_overlap(t, blo, bhi),
                        None => polygons[id - triangles.len()].overlaps_box(blo, bhi),
                    }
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
    let grid = build_grid_with_progress(triangles, polygons, spec, options, &|_| {
        ControlFlow::Continue(())
    })?;
    // An observer that never stops the build: it always ends with a grid.
    Ok(grid.unwrap_or_else(|| unreachable!("a build that is never stopped finishes")))
}

/// [`build_grid`], telling `observer` how far it has got: after every
/// chunk of primitives in the two overlap passes, at the start and end of
/// the sort, during the list grouping, and once with [`BuildPhase::Done`]
/// and `done` = 1 at the end. The grid is the one [`build_grid`] builds.
///
/// Returns `Ok(None)` if the observer returned `ControlFlow::Break`: the
/// build then stops at its next report (within a chunk per thread in the
/// overlap passes; a sort in progress finishes first).
///
/// # Errors
/// As [`build_grid`].
pub fn build_grid_with_progress(
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    spec: GridSpec,
    options: &BuildOptions,
    observer: BuildObserver<'_>,
) -> Result<Option<Grid>, GridError> {
    let reporter = Reporter::new(observer);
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
    let count_chunk = |r: &std::ops::Range<usize>| -> Result<Vec<u64>, Stop> {
        if reporter.stopped() {
            return Err(Stop::Observer);
        }
        let mut keys = Vec::with_capacity(r.len() * 2);
        for id in r.clone() {
            let before = counted.load(Ordering::Relaxed);
            let mut n = 0u32;
            overlapped(&spec, &triangles, &polygons, id, |cell| {
                n += 1;
                keys.push((u64::from(cell) << 32) | id as u64);
                if before + u64::from(n) > max_references {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if counted.fetch_add(u64::from(n), Ordering::Relaxed) + u64::from(n) > max_references {
                return Err(Stop::OverBudget);
            }
        }
        let done = chunks_done.fetch_add(1, Ordering::Relaxed) + 1;
        reporter.report(BuildPhase::Counting, done as f64 / chunk_count);
        Ok(keys)
    };
    #[cfg(not(target_arch = "wasm32"))]
    let counts: Result<Vec<Vec<u64>>, Stop> = chunks.par_iter().map(count_chunk).collect();
    #[cfg(target_arch = "wasm32")]
    let counts: Result<Vec<Vec<u64>>, Stop> = chunks.iter().map(count_chunk).collect();
    let counts = match counts {
        Ok(counts) => counts,
        // At least one more reference than fits.
        Err(Stop::OverBudget) => {
            return Err(over_budget(&spec, max_references + 1, total, options));
        }
        Err(Stop::Observer) => return Ok(None),
    };
    if reporter.stopped() {
        return Ok(None);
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
    if reporter.stopped() {
        return Ok(None);
    }

    // Sorting by (voxel, primitive) groups each voxel's list, in id order.
    reporter.report(BuildPhase::Sorting, 0.0);
    if reporter.stopped() {
        return Ok(None);
    }
    #[cfg(not(target_arch = "wasm32"))]
    keys.par_sort_unstable();
    #[cfg(target_arch = "wasm32")]
    keys.sort_unstable();
    reporter.report(BuildPhase::Sorting, 1.0);

    let mut lists = VoxelLists {
        cells: Vec::new(),
        offsets: vec![0],
        refs: Vec::with_capacity(keys.len()),
    };
    let key_count = keys.len().max(1) as f64;
    for (block, block_keys) in keys.chunks(LIST_REPORT_KEYS).enumerate() {
        if reporter.stopped() {
            return Ok(None);
        }
        reporter.report(
            BuildPhase::Lists,
            (block * LIST_REPORT_KEYS) as f64 / key_count,
        );
        for &key in block_keys {
            let cell = (key >> 32) as u32;
            if lists.cells.last() != Some(&cell) {
                if !lists.cells.is_empty() {
                    lists.offsets.push(lists.refs.len() as u32);
                }
                lists.cells.push(cell);
            }
            lists.refs.push(key as u32);
        }
    }
    if !lists.cells.is_empty() {
        lists.offsets.push(lists.refs.len() as u32);
    }
    drop(keys);
    if reporter.stopped() {
        return Ok(None);
    }
    reporter.report(BuildPhase::Tables, 0.0);
    if reporter.stopped() {
        return Ok(None);
    }
    let grid = Grid::new(spec, triangles, polygons, lists, options.layout)?;
    reporter.report(BuildPhase::Done, 1.0);
    Ok(Some(grid))
}

/// Why a parallel pass stopped early.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stop {
    /// The references counted exceed the budget.
    OverBudget,
    /// The observer asked to stop.
    Observer,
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
    ) -> (Result<Option<Grid>, GridError>, Vec<BuildProgress>) {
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
            let grid = grid.unwrap().unwrap();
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
            assert!(result.unwrap().is_none(), "{stop_at:?}");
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
        assert_eq!(grid.unwrap().unwrap().references(), 0);
        check_reports(&reports);
        // Refused during counting: an error, and no Done report.
        let tris = triangles(4 * CHUNK, 5);
        let options = BuildOptions {
            memory_budget: 400_000,
            ..BuildOptions::default()
        };
        let (result, reports) = observed(tris.clone(), spec_for(&tris, 4096), &options);
        assert!(matches!(result, Err(GridError::OverBudget { .. })));
        assert!(!reports.is_empty());
        assert!(
            reports
                .iter()
                .all(|r| r.phase == BuildPhase::Counting && r.done < 1.0)
        );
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
            prop_assert_eq!(grid.unwrap().unwrap().to_bytes(), plain.to_bytes());
        }
    }
}
