//! Measuring one grid with one ray set: a counted pass for the paper's
//! operation counts (grid-core's `stats` counters) and the ray geometry,
//! then timed passes of the uncounted, full-speed code.
//!
//! Timing rules (the machine is shared and has 2 cores): one thread
//! traces; a warm-up pass first; each chunk of [`TIMING_CHUNK`] rays is
//! timed on its own in every pass and its fastest pass kept, since
//! interference only ever adds time; several grids compared with each
//! other are timed in turns, the order rotating each round.

use std::time::Instant;

use glam::Vec3;
use grid_build::OperationCounts;
use grid_core::{Aabb, Grid, Hit, Polygon, Ray, Scratch};

use crate::fit::median;
use crate::synth::unit_cube;

/// Rays per separately timed chunk: a few tens of microseconds, short
/// enough that many chunks escape the other processes' time slices.
const TIMING_CHUNK: usize = 256;

/// Per-ray means of the counted pass, and the median time of the timed ones.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Measure {
    /// ns per ray (trace plus shading): the sum over chunks of rays of
    /// each chunk's fastest pass.
    pub(crate) ns: f64,
    /// Median and slowest whole pass, ns per ray: how much the load of the
    /// machine added.
    pub(crate) ns_median: f64,
    pub(crate) ns_worst: f64,
    pub(crate) steps: f64,
    pub(crate) lookups: f64,
    pub(crate) initial: f64,
    pub(crate) repeated: f64,
    pub(crate) edges: f64,
    /// Fraction of rays that hit.
    pub(crate) hits: f64,
    /// ρ: mean length of a ray inside the grid box up to its hit or exit.
    pub(crate) rho: f64,
    /// The exact mean of n_axis·ℓ·|d_axis| summed over axes: the expected
    /// number of voxel walls a ray of length ℓ along d crosses.
    pub(crate) walls: f64,
    /// Wall crossings `walls` counts that are not next-cell steps: a
    /// segment starting on the box's face (entering from outside) or ending
    /// on it (leaving) lies on a wall there, which takes 1/2 off the
    /// expected count at that end.
    pub(crate) ends: f64,
}

impl Measure {
    /// The counted operations (10) charges for.
    pub(crate) fn counts(&self) -> OperationCounts {
        OperationCounts {
            steps: self.steps,
            initial: self.initial,
            repeated: self.repeated,
        }
    }
}

/// The chord of a ray through `b`, clipped to the ray's interval; in t.
pub(crate) fn chord(b: &Aabb, ray: &Ray) -> Option<(f32, f32)> {
    let (o, d) = (ray.origin(), ray.direction());
    let (mut t0, mut t1) = (ray.tmin(), ray.tmax());
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < b.min()[a] || o[a] > b.max()[a] {
                return None;
            }
            continue;
        }
        let (u, v) = ((b.min()[a] - o[a]) / d[a], (b.max()[a] - o[a]) / d[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    (t0 < t1).then_some((t0, t1))
}

/// Stands for the paper's "lighting calculations" (t_l) and background
/// (t_e): a Lambert term for a hit, a sky gradient for a miss. Small, but
/// it makes t_l ≠ t_e as in the paper's (15).
pub(crate) fn shade(grid: &Grid, ray: &Ray, hit: Option<Hit>) -> f32 {
    const LIGHT: Vec3 = Vec3::new(0.48, 0.6, 0.64);
    match hit {
        Some(h) => {
            let tris = grid.triangles();
            let normal = match tris.get(h.primitive as usize) {
                Some(t) => (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero(),
                None => grid
                    .polygons()
                    .get(h.primitive as usize - tris.len())
                    .map_or(Vec3::Z, Polygon::normal),
            };
            0.1 + 0.9 * normal.dot(LIGHT).abs()
        }
        None => 0.5 + 0.5 * ray.direction().normalize_or_zero().y,
    }
}
/// Counts, then times, `rays` through `grid` (closest hits).
pub(crate) fn measure(grid: &Grid, rays: &[Ray], repeats: usize) -> Measure {
    measure_interleaved(&[grid], rays, repeats)[0]
}

/// [`measure`] for several grids on the same rays, their timed passes
/// taken in turns (the order rotating each round): a slow spell of the
/// machine then falls on all of them alike instead of on whichever grid
/// happened to be measured during it.
pub(crate) fn measure_interleaved(grids: &[&Grid], rays: &[Ray], repeats: usize) -> Vec<Measure> {
    let mut scratch = Scratch::new();
    let k = rays.len().max(1) as f64;
    let mut out: Vec<Measure> = grids
        .iter()
        .map(|g| counted(g, rays, &mut scratch))
        .collect();
    let mut sink = 0.0f32;
    // Warm-up: caches, branch predictors, mailbox sizes.
    for grid in grids {
        for ray in rays {
            sink += shade(grid, ray, grid.closest_hit(ray, &mut scratch));
        }
    }
    // Each chunk of rays is timed on its own in every pass and the fastest
    // pass of each chunk is kept: on a shared machine interference only
    // ever adds time, and a short chunk is often untouched by it.
    let chunks: Vec<&[Ray]> = rays.chunks(TIMING_CHUNK).collect();
    let mut fastest = vec![vec![f64::INFINITY; chunks.len()]; grids.len()];
    let mut passes = vec![Vec::with_capacity(repeats); grids.len()];
    for round in 0..repeats {
        for turn in 0..grids.len() {
            let i = (turn + round) % grids.len();
            let grid = grids[i];
            let mut pass = 0.0;
            for (c, chunk) in chunks.iter().enumerate() {
                let start = Instant::now();
                for ray in *chunk {
                    sink += shade(grid, ray, grid.closest_hit(ray, &mut scratch));
                }
                let dt = start.elapsed().as_secs_f64() * 1e9;
                fastest[i][c] = fastest[i][c].min(dt);
                pass += dt;
            }
            passes[i].push(pass / k);
        }
    }
    std::hint::black_box(sink);
    for (i, m) in out.iter_mut().enumerate() {
        m.ns = fastest[i].iter().sum::<f64>() / k;
        m.ns_median = median(&mut passes[i]);
        m.ns_worst = passes[i].iter().copied().fold(0.0, f64::max);
    }
    out
}

/// Times each of `passes` over `items` (rays) in every round, `repeats`
/// rounds, in turns with the order rotating each round (as
/// [`measure_interleaved`] times grids), after one warm-up pass of each.
/// Within a round a pass is timed in chunks of [`TIMING_CHUNK`] items,
/// each chunk run three times back to back and its fastest kept (on a
/// loaded machine a pass of milliseconds is preempted; a chunk of tens of
/// microseconds often is not); the round's time is the sum over chunks.
/// `result[i][r]` is pass `i`'s ns in round `r`. A pass is called with the
/// range of items to do and returns a checksum, kept from the optimiser.
/// For comparisons that are not one grid against another (two walks, two
/// hash functions): the rounds give the distribution an interval is read
/// from.
pub(crate) fn time_in_turns<'a>(
    passes: &mut [&mut (dyn FnMut(std::ops::Range<usize>) -> u64 + 'a)],
    items: usize,
    repeats: usize,
) -> Vec<Vec<f64>> {
    const BEST_OF: usize = 3;
    let mut sink = 0u64;
    for pass in passes.iter_mut() {
        sink = sink.wrapping_add(pass(0..items));
    }
    let k = passes.len();
    let mut out = vec![Vec::with_capacity(repeats); k];
    for round in 0..repeats {
        for turn in 0..k {
            let i = (turn + round) % k;
            let mut total = 0.0;
            for start in (0..items).step_by(TIMING_CHUNK) {
                let range = start..(start + TIMING_CHUNK).min(items);
                let mut best = f64::INFINITY;
                for _ in 0..BEST_OF {
                    let t = Instant::now();
                    sink = sink.wrapping_add(std::hint::black_box(passes[i](range.clone())));
                    best = best.min(t.elapsed().as_secs_f64() * 1e9);
                }
                total += best;
            }
            out[i].push(total);
        }
    }
    std::hint::black_box(sink);
    out
}

/// The counted pass of [`measure`]: per-ray means of the operations and
/// of the ray geometry (times left at zero).
pub(crate) fn counted(grid: &Grid, rays: &[Ray], scratch: &mut Scratch) -> Measure {
    scratch.reset_stats();
    let bounds = grid.spec().bounds();
    let res = grid.spec().resolution();
    let cell = grid.spec().bounds().extent() / Vec3::from_array(res.map(|r| r as f32));
    let (mut rho, mut walls, mut ends, mut hits) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for ray in rays {
        let hit = grid.closest_hit_counted(ray, scratch);
        if let Some((t0, t1)) = chord(&bounds, ray) {
            let end = hit.map_or(t1, |h| h.t.min(t1));
            let seg = ray.direction() * (end - t0).max(0.0);
            rho += f64::from(seg.length());
            walls += f64::from((seg.abs() / cell).element_sum());
            ends += 0.5 * f64::from(u8::from(t0 > ray.tmin()))
                + 0.5 * f64::from(u8::from(hit.is_none()));
        }
        hits += usize::from(hit.is_some());
    }
    let s = scratch.stats();
    let k = rays.len().max(1) as f64;
    Measure {
        ns: 0.0,
        ns_median: 0.0,
        ns_worst: 0.0,
        steps: s.voxels_stepped as f64 / k,
        lookups: s.hash_lookups as f64 / k,
        initial: s.initial_tests as f64 / k,
        repeated: s.repeated_checks as f64 / k,
        edges: s.edge_tests as f64 / k,
        hits: hits as f64 / k,
        rho: rho / k,
        walls: walls / k,
        ends: ends / k,
    }
}

/// ρ₀ of a ray set: its mean chord through the empty unit cube.
pub(crate) fn measure_rho0(rays: &[Ray]) -> f64 {
    let b = unit_cube();
    let total: f64 = rays
        .iter()
        .filter_map(|r| chord(&b, r).map(|(a, c)| f64::from((r.direction() * (c - a)).length())))
        .sum();
    total / rays.len().max(1) as f64
}
