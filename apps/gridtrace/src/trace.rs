//! `gridtrace trace`: rays from a file, hits to a file, exactly as
//! `shared/bench/PROTOCOL.md` defines them, so gridtrace can be compared
//! with other tracers on identical rays.

use std::time::Instant;

use anyhow::Result;
use grid_core::Hit;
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
    trace_ms: f64,
    mrays_per_s: f64,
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
    let loaded = load_traceable(&args.scene, false, &args.grid, global.quiet)?;
    let rays = protocol::read_rays(&args.rays)?;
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
        trace_ms,
        mrays_per_s: rays.len() as f64 / trace_ms.max(1e-9) / 1e3,
    };
    let mut lines = summary.grid.lines();
    lines.push(format!(
        "trace        {} rays, {} hits, {:.1} ms on {} thread(s): {:.2} Mrays/s",
        summary.rays, summary.hits, summary.trace_ms, threads, summary.mrays_per_s
    ));
    emit(global, &summary, &lines)
}
