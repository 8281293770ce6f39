//! `gridtrace trace`: rays from a file, hits to a file, exactly as
//! `shared/bench/PROTOCOL.md` defines them, so gridtrace can be compared
//! with other tracers on identical rays.

use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::Vec3;
use grid_core::{Ray, Scratch};
use rayon::prelude::*;
use serde::Serialize;

use crate::cli::{Global, TraceArgs};
use crate::load::load;
use crate::summary::{GridSummary, emit};

/// Bytes per ray record.
const RAY_BYTES: usize = 32;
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

/// Parses a ray file; a malformed ray is an error naming it.
pub fn parse_rays(bytes: &[u8], file: &str) -> Result<Vec<Ray>> {
    if !bytes.len().is_multiple_of(RAY_BYTES) {
        bail!(
            "{file}: {} bytes is not a whole number of {RAY_BYTES}-byte rays",
            bytes.len()
        );
    }
    bytes
        .chunks_exact(RAY_BYTES)
        .enumerate()
        .map(|(i, r)| {
            let f =
                |k: usize| f32::from_le_bytes([r[4 * k], r[4 * k + 1], r[4 * k + 2], r[4 * k + 3]]);
            let origin = Vec3::new(f(0), f(1), f(2));
            let direction = Vec3::new(f(4), f(5), f(6));
            Ray::new(origin, direction, f(3), f(7)).with_context(|| format!("{file}: ray {i}"))
        })
        .collect()
}

pub fn run(global: &Global, args: &TraceArgs) -> Result<()> {
    crate::load::in_pool(args.threads, |threads| trace(global, args, threads))
}

fn trace(global: &Global, args: &TraceArgs, threads: usize) -> Result<()> {
    let loaded = load(Some(&args.scene), false, &args.grid, global.quiet)?;
    let rays_name = args.rays.display().to_string();
    let bytes = std::fs::read(&args.rays).with_context(|| format!("reading {rays_name}"))?;
    let rays = parse_rays(&bytes, &rays_name)?;
    let grid = &loaded.grid.grid;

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

    let mut out = Vec::with_capacity(hits.len() * 8);
    // The grid reports the mesh's numbers, which in triangle mode are the
    // protocol's; an occlusion hit is written as triangle 0.
    for &(primitive, t) in &hits {
        out.extend_from_slice(&primitive.to_le_bytes());
        out.extend_from_slice(&t.to_le_bytes());
    }
    std::fs::write(&args.output, out)
        .with_context(|| format!("writing {}", args.output.display()))?;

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
