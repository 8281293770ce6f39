//! What every row of the bench is: a structure that traces a ray set on a
//! thread pool and says how long it took. In-process tracers implement
//! [`Tracer`] (one query per ray, traced in parallel chunks by [`trace`]);
//! [`Contender`] is the object-safe face the bench's loop sees, which
//! Embree's out-of-process rows implement too.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Result;
use grid_core::{Ray, Scratch};
use protocol::HitRecord;
use rayon::prelude::*;
use scene::MeshGrid;

use crate::rays::CHUNK;

/// Builds are repeated (for the fastest time) only while the repeats so far
/// took less than this; one build of a large scene with a slow preset
/// already takes seconds.
const BUILD_REPEAT_BUDGET: Duration = Duration::from_secs(3);

/// One of a scene's ray sets, as every contender gets it.
pub struct RaySet {
    pub rays: Vec<Ray>,
    /// Traced as an occlusion query (any hit), else closest hit.
    pub occlusion: bool,
    /// The protocol ray file of `rays`, for out-of-process contenders.
    pub file: Option<PathBuf>,
}

/// One timed pass over a ray set.
pub struct Pass {
    pub time: Duration,
    /// The hits, in ray order, when they were asked for: an occluded ray
    /// as [`HitRecord::OCCLUDED`], a miss as [`HitRecord::MISS`].
    pub hits: Option<Vec<HitRecord>>,
}

/// A row of the bench, as its loop drives it.
pub trait Contender {
    /// Traces `set` once on `pool`, returning the hits if `want_hits`; `None`
    /// if this contender does not run with that many threads.
    fn pass(
        &mut self,
        set: &RaySet,
        pool: &rayon::ThreadPool,
        want_hits: bool,
    ) -> Result<Option<Pass>>;
}

/// An in-process acceleration structure.
pub trait Tracer: Sync {
    /// What each worker thread keeps between rays.
    type State: Send;
    fn state(&self) -> Self::State;
    /// The closest hit, or [`HitRecord::MISS`].
    fn closest(&self, ray: &Ray, state: &mut Self::State) -> HitRecord;
    /// Whether anything lies on the ray within its interval.
    fn occluded(&self, ray: &Ray, state: &mut Self::State) -> bool;
}

/// Every in-process tracer is a contender on any pool.
pub struct InProcess<T>(pub T);

impl<T: Tracer> Contender for InProcess<T> {
    fn pass(
        &mut self,
        set: &RaySet,
        pool: &rayon::ThreadPool,
        want_hits: bool,
    ) -> Result<Option<Pass>> {
        let (hits, time) = pool.install(|| trace(&self.0, &set.rays, set.occlusion));
        Ok(Some(Pass {
            time,
            hits: want_hits.then_some(hits),
        }))
    }
}

/// Traces `rays` on the current rayon pool; returns the hits and the wall
/// time. Every thread's state is made (and warmed) before the clock starts.
fn trace<T: Tracer>(tracer: &T, rays: &[Ray], any_hit: bool) -> (Vec<HitRecord>, Duration) {
    let states: Vec<Mutex<T::State>> = (0..rayon::current_num_threads())
        .map(|_| Mutex::new(tracer.state()))
        .collect();
    let mut hits = vec![HitRecord::MISS; rays.len()];
    // Warm every state (gridtrace's mailboxes size themselves on first use).
    if let Some(first) = rays.first() {
        for s in &states {
            if let Ok(mut s) = s.lock() {
                tracer.closest(first, &mut s);
            }
        }
    }
    let start = Instant::now();
    hits.par_chunks_mut(CHUNK)
        .zip(rays.par_chunks(CHUNK))
        .for_each(|(out, rays)| {
            let slot = rayon::current_thread_index().unwrap_or(0) % states.len();
            // Each worker only ever locks its own slot, so this never waits.
            let Ok(mut state) = states[slot].lock() else {
                return;
            };
            for (o, ray) in out.iter_mut().zip(rays) {
                *o = if any_hit {
                    if tracer.occluded(ray, &mut state) {
                        HitRecord::OCCLUDED
                    } else {
                        HitRecord::MISS
                    }
                } else {
                    tracer.closest(ray, &mut state)
                };
            }
        });
    (hits, start.elapsed())
}

/// gridtrace one ray at a time, as `gridtrace trace` runs it by default.
pub struct GridTracer(pub Arc<MeshGrid>);

impl Tracer for GridTracer {
    type State = Scratch;
    fn state(&self) -> Scratch {
        Scratch::new()
    }
    fn closest(&self, ray: &Ray, s: &mut Scratch) -> HitRecord {
        self.0
            .grid
            .closest_hit(ray, s)
            .map_or(HitRecord::MISS, |h| HitRecord::hit(h.primitive, h.t))
    }
    fn occluded(&self, ray: &Ray, s: &mut Scratch) -> bool {
        self.0.grid.any_hit(ray, s)
    }
}

/// gridtrace's packet queries, as `gridtrace trace --packets` runs them
/// ([`scene::BatchTracer`]: the rays put in coherent order first unless
/// their own order already is, timed with the tracing).
pub struct GridPackets(pub Arc<MeshGrid>);

impl Contender for GridPackets {
    fn pass(
        &mut self,
        set: &RaySet,
        pool: &rayon::ThreadPool,
        want_hits: bool,
    ) -> Result<Option<Pass>> {
        let grid = &self.0.grid;
        let (hits, time) = pool.install(|| {
            let tracer = scene::BatchTracer::new(grid);
            let start = Instant::now();
            let hits: Vec<HitRecord> = if set.occlusion {
                let hit = tracer.any_hits(&set.rays, true);
                hit.into_iter()
                    .map(|h| {
                        if h {
                            HitRecord::OCCLUDED
                        } else {
                            HitRecord::MISS
                        }
                    })
                    .collect()
            } else {
                let hit = tracer.closest_hits(&set.rays, true);
                hit.into_iter()
                    .map(|h| h.map_or(HitRecord::MISS, |h| HitRecord::hit(h.primitive, h.t)))
                    .collect()
            };
            (hits, start.elapsed())
        });
        Ok(Some(Pass {
            time,
            hits: want_hits.then_some(hits),
        }))
    }
}

/// Builds with `build` on each pool, keeping the fastest of up to
/// `repeats` builds (within [`BUILD_REPEAT_BUDGET`]) per pool; returns the
/// structure built last and the build times in ms, one per pool.
pub fn timed_build<B: Send>(
    pools: &[rayon::ThreadPool],
    repeats: usize,
    build: impl Fn() -> B + Sync,
) -> (B, Vec<f64>) {
    let mut times = Vec::new();
    let mut last = None;
    for pool in pools {
        let mut best = f64::INFINITY;
        let started = Instant::now();
        for _ in 0..repeats {
            // The previous structure goes before the next is built, so that
            // a large scene never holds two.
            drop(last.take());
            let t = Instant::now();
            let b = pool.install(&build);
            best = best.min(t.elapsed().as_secs_f64() * 1e3);
            last = Some(b);
            if started.elapsed() > BUILD_REPEAT_BUDGET {
                break;
            }
        }
        times.push(best);
    }
    (last.expect("at least one pool and one repeat"), times)
}
