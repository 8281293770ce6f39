//! `gridtrace trace`: rays from a file, hits to a file, exactly as
//! `shared/bench/PROTOCOL.md` defines them, so gridtrace can be compared
//! with other tracers on identical rays.

use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;
use grid_core::{Grid, Hit, Ray, Scratch, packet_key};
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

/// The rays' indices sorted by [`packet_key`], so that every run of
/// [`grid_core::PACKET_RAYS`] is as coherent as the file allows.
fn coherent_order(grid: &Grid, rays: &[Ray]) -> Vec<u32> {
    let bounds = grid.spec().bounds();
    let mut keyed: Vec<(u64, u32)> = rays
        .par_iter()
        .enumerate()
        .map(|(i, r)| (packet_key(r.origin(), r.direction(), bounds), i as u32))
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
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

/// A run of coherent rays through the packet queries.
fn trace_packets(
    grid: &Grid,
    rays: &[Ray],
    out: &mut [(u32, f32)],
    any_hit: bool,
    scratch: &mut Scratch,
) {
    if any_hit {
        let mut occluded = vec![false; rays.len()];
        grid.any_hits(rays, &mut occluded, scratch);
        for (o, &hit) in out.iter_mut().zip(&occluded) {
            *o = occlusion(hit);
        }
    } else {
        let mut hits = vec![None; rays.len()];
        grid.closest_hits(rays, &mut hits, scratch);
        for (o, &hit) in out.iter_mut().zip(&hits) {
            *o = nearest(hit);
        }
    }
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
    // Packets: coherent rays next to each other, whatever the file's order
    // (the grouping is timed with the tracing it serves).
    let order = (!args.no_packets).then(|| coherent_order(grid, &rays));
    let traced: Vec<Ray> = match &order {
        Some(order) => order.par_iter().map(|&i| rays[i as usize]).collect(),
        None => Vec::new(),
    };
    let mut found = vec![MISS; rays.len()];
    let queue = if order.is_some() { &traced } else { &rays };
    found
        .par_chunks_mut(CHUNK)
        .zip(queue.par_chunks(CHUNK))
        .for_each(|(out, rays)| {
            let slot = rayon::current_thread_index().unwrap_or(0) % scratches.len();
            // Each worker only ever locks its own slot, so this never waits.
            let Ok(mut guard) = scratches[slot].lock() else {
                return;
            };
            let scratch = &mut *guard;
            if order.is_some() {
                trace_packets(grid, rays, out, args.any_hit, scratch);
            } else {
                for (o, ray) in out.iter_mut().zip(rays) {
                    *o = if args.any_hit {
                        occlusion(grid.any_hit(ray, scratch))
                    } else {
                        nearest(grid.closest_hit(ray, scratch))
                    };
                }
            }
        });
    // Back to file order.
    let hits = match &order {
        Some(order) => {
            let mut hits = vec![MISS; rays.len()];
            for (&i, h) in order.iter().zip(&found) {
                hits[i as usize] = *h;
            }
            hits
        }
        None => found,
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
