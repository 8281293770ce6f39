//! `gridtrace trace`: rays from a file, hits to a file, exactly as
//! `shared/bench/PROTOCOL.md` defines them, so gridtrace can be compared
//! with other tracers on identical rays.

use std::time::Instant;

use anyhow::Result;
use grid_core::{Grid, Hit, Ray, Scratch, Stats};
use protocol::HitRecord;
use scene::BatchTracer;
use serde::Serialize;

use crate::cli::{Global, TraceArgs};
use crate::load::load_traceable;
use crate::summary::{GridSummary, emit};

#[derive(Serialize)]
struct TraceSummary {
    #[serde(flatten)]
    grid: GridSummary,
    rays: usize,
    hits: usize,
    any_hit: bool,
    threads: usize,
    /// The SIMD width of the lane tests (`--lanes`): 4, or 8 with AVX2.
    lanes: usize,
    trace_ms: f64,
    mrays_per_s: f64,
    /// Operations per ray, with `--counts`.
    #[serde(skip_serializing_if = "Option::is_none")]
    counts: Option<PerRay>,
}

/// What a ray costs on average, by the counted queries (`--counts`).
#[derive(Serialize)]
struct PerRay {
    /// Next-cell steps at the top level.
    voxels_stepped: f64,
    /// Sub-grids entered (a nested grid's subdivided voxels).
    subgrids: f64,
    /// Next-cell steps inside sub-grids.
    sub_steps: f64,
    /// Non-empty voxels or sub-voxels whose list was looked up.
    lists: f64,
    /// Initial intersection tests (the first check of an object by a ray).
    tests: f64,
    /// Repeated checks the ray signature answered.
    repeats: f64,
}

/// Traces `rays` one at a time with the counted queries, on this thread.
fn per_ray(grid: &Grid, rays: &[Ray], any_hit: bool) -> PerRay {
    let mut scratch = Scratch::new();
    for r in rays {
        if any_hit {
            grid.any_hit_counted(r, &mut scratch);
        } else {
            grid.closest_hit_counted(r, &mut scratch);
        }
    }
    let s: Stats = scratch.stats();
    let n = rays.len().max(1) as f64;
    PerRay {
        voxels_stepped: s.voxels_stepped as f64 / n,
        subgrids: s.subgrids as f64 / n,
        sub_steps: s.sub_steps as f64 / n,
        lists: s.hash_lookups as f64 / n,
        tests: s.initial_tests as f64 / n,
        repeats: s.repeated_checks as f64 / n,
    }
}

pub fn run(global: &Global, args: &TraceArgs) -> Result<()> {
    crate::pool::in_pool(args.threads, |threads| trace(global, args, threads))
}

/// A miss in the hit file.
const MISS: (u32, f32) = (u32::MAX, f32::INFINITY);

/// An any-hit ray's record: the triangle number of an occlusion hit is
/// unspecified; 0 it is, with t = 0.
fn occlusion(occluded: bool) -> (u32, f32) {
    if occluded { (0, 0.0) } else { MISS }
}

/// A closest-hit ray's record: the grid reports the mesh's triangle
/// numbers, the protocol's.
fn nearest(hit: Option<Hit>) -> (u32, f32) {
    hit.map_or(MISS, |h| (h.primitive, h.t))
}

fn trace(global: &Global, args: &TraceArgs, threads: usize) -> Result<()> {
    let mut loaded = load_traceable(&args.scene, false, &args.grid, global.quiet)?;
    let rays = protocol::read_rays(&args.rays)?;
    if args.f32_setup {
        // The flag changes only the per-ray set-up's constants: no copy.
        loaded.grid = loaded.grid.with_f32_setup(true);
    }
    let grid = &loaded.grid;

    // One Scratch per worker thread, sized (its mailboxes zeroed) before the
    // clock starts: the records are never cleared between rays.
    let tracer = BatchTracer::new(grid);
    let start = Instant::now();
    // Packets if asked for: rays already in coherent runs (a camera's rows)
    // are traced as they come, others sorted first (the sort is timed with
    // the tracing it serves).
    let packets = args.packets;
    let hits: Vec<(u32, f32)> = if args.any_hit {
        tracer
            .any_hits(&rays, packets)
            .into_iter()
            .map(occlusion)
            .collect()
    } else {
        tracer
            .closest_hits(&rays, packets)
            .into_iter()
            .map(nearest)
            .collect()
    };
    let trace_ms = start.elapsed().as_secs_f64() * 1e3;

    // The grid reports the mesh's numbers, which in triangle mode are the
    // protocol's.
    let records: Vec<HitRecord> = hits
        .iter()
        .map(|&(primitive, t)| match primitive {
            u32::MAX => HitRecord::MISS,
            _ if args.any_hit => HitRecord::OCCLUDED,
            p => HitRecord::hit(p, t),
        })
        .collect();
    protocol::write_hits(&args.output, &records)?;

    let summary = TraceSummary {
        grid: GridSummary::of(&loaded),
        rays: rays.len(),
        hits: hits.iter().filter(|h| h.0 != u32::MAX).count(),
        any_hit: args.any_hit,
        threads,
        lanes: grid_core::Lanes::preferred().count(),
        trace_ms,
        mrays_per_s: rays.len() as f64 / trace_ms.max(1e-9) / 1e3,
        counts: args.counts.then(|| per_ray(grid, &rays, args.any_hit)),
    };
    let mut lines = summary.grid.lines();
    lines.push(format!(
        "trace        {} rays, {} hits, {:.1} ms on {} thread(s), {} lanes: {:.2} Mrays/s",
        summary.rays, summary.hits, summary.trace_ms, threads, summary.lanes, summary.mrays_per_s
    ));
    if let Some(c) = &summary.counts {
        lines.push(format!(
            "per ray      {:.1} voxel steps, {:.2} sub-grids, {:.1} sub-steps, {:.1} lists, {:.1} tests, {:.1} repeats (counted queries, single rays)",
            c.voxels_stepped, c.subgrids, c.sub_steps, c.lists, c.tests, c.repeats
        ));
    }
    emit(global, &summary, &lines)
}
