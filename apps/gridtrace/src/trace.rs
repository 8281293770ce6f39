//! `gridtrace trace`: rays from a file, hits to a file, exactly as
//! `shared/bench/PROTOCOL.md` defines them, so gridtrace can be compared
//! with other tracers on identical rays.

use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;
use grid_core::Scratch;
use protocol::HitRecord;
use rayon::prelude::*;
use serde::Serialize;

use crate::cli::{Global, TraceArgs};
use crate::load::load_traceable;
use crate::summary::{GridSummary, emit};

/// Rays per parallel work item: large enough to amortise scheduling.
const CHUNK: usize = 1024;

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

fn trace(global: &Global, args: &TraceArgs, threads: usize) -> Result<()> {
    let loaded = load_traceable(&args.scene, false, &args.grid, global.quiet)?;
    let rays = protocol::read_rays(&args.rays)?;
    let grid = &loaded.grid;

    // One Scratch per worker thread, sized (its mailboxes zeroed) before the
    // clock starts: the records are never cleared between rays.
    let scratches: Vec<Mutex<Scratch>> = (0..threads).map(|_| Mutex::new(Scratch::new())).collect();
    if let Some(ray) = rays.first() {
        for s in &scratches {
            let mut s = s
                .lock()
                .map_err(|_| anyhow::anyhow!("a worker thread panicked"))?;
            let _ = grid.closest_hit(ray, &mut s);
        }
    }
    let start = Instant::now();
    let mut hits = vec![(u32::MAX, f32::INFINITY); rays.len()];
    hits.par_chunks_mut(CHUNK)
        .zip(rays.par_chunks(CHUNK))
        .for_each(|(out, rays)| {
            let slot = rayon::current_thread_index().unwrap_or(0) % scratches.len();
            // Each worker only ever locks its own slot, so this never waits.
            let Ok(mut guard) = scratches[slot].lock() else {
                return;
            };
            let scratch = &mut *guard;
            for (o, ray) in out.iter_mut().zip(rays) {
                *o = if args.any_hit {
                    // The triangle number of an occlusion hit is unspecified; 0 it is.
                    if grid.any_hit(ray, scratch) {
                        (0, 0.0)
                    } else {
                        (u32::MAX, f32::INFINITY)
                    }
                } else {
                    // The grid reports the mesh's numbers: the protocol's.
                    grid.closest_hit(ray, scratch)
                        .map_or((u32::MAX, f32::INFINITY), |h| (h.primitive, h.t))
                };
            }
        });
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
