//! Tracing a whole set of rays at once, as `gridtrace trace` and the peers
//! bench do: on every thread of the current rayon pool, each with its own
//! [`Scratch`], by the packet queries (after putting coherent rays next to
//! each other, whatever order the caller gave them in: a shuffled ray
//! file, rays of several cameras mixed) or one ray at a time.

use grid_core::{Aabb, Ray, packet_key};
#[cfg(not(target_arch = "wasm32"))]
use grid_core::{Grid, Hit, Scratch};
#[cfg(not(target_arch = "wasm32"))]
use rayon::prelude::*;
#[cfg(not(target_arch = "wasm32"))]
use std::sync::Mutex;

/// Rays per parallel work item: large enough to amortise rayon's
/// scheduling and to hold many packets, small enough to balance a million
/// rays over the threads.
#[cfg(not(target_arch = "wasm32"))]
const CHUNK: usize = 1024;

/// Traces sets of rays through one grid on the current rayon pool, with
/// one [`Scratch`] per worker thread made (its mailboxes sized and zeroed)
/// when the tracer is, so that a timed pass measures the queries alone.
#[cfg(not(target_arch = "wasm32"))]
pub struct BatchTracer<'g> {
    grid: &'g Grid,
    scratches: Vec<Mutex<Scratch>>,
}

#[cfg(not(target_arch = "wasm32"))]
impl<'g> BatchTracer<'g> {
    /// A tracer for `grid` with a scratch for each thread of the current
    /// rayon pool (call it inside the pool that will trace).
    pub fn new(grid: &'g Grid) -> BatchTracer<'g> {
        // A query sizes a scratch's records for the grid: one along the
        // box's diagonal (which enters the box) does it before any timing.
        let bounds = grid.spec().bounds();
        let diagonal = Ray::new(
            bounds.min(),
            bounds.max() - bounds.min(),
            0.0,
            f32::INFINITY,
        );
        let scratches = (0..rayon::current_num_threads())
            .map(|_| {
                let mut s = Scratch::new();
                if let Ok(ray) = &diagonal {
                    let _ = grid.closest_hit(ray, &mut s);
                }
                Mutex::new(s)
            })
            .collect();
        BatchTracer { grid, scratches }
    }

    /// The closest hit of each of `rays`, in their order: by the packet
    /// queries if `packets` (the same answers, bit for bit), else one ray
    /// at a time.
    pub fn closest_hits(&self, rays: &[Ray], packets: bool) -> Vec<Option<Hit>> {
        let grid = self.grid;
        self.run(rays, packets, None, |rays, out, s| {
            if packets {
                grid.closest_hits(rays, out, s);
            } else {
                for (o, r) in out.iter_mut().zip(rays) {
                    *o = grid.closest_hit(r, s);
                }
            }
        })
    }

    /// Whether anything lies on each of `rays` within its interval, in
    /// their order, by the packet queries if `packets`.
    pub fn any_hits(&self, rays: &[Ray], packets: bool) -> Vec<bool> {
        let grid = self.grid;
        self.run(rays, packets, false, |rays, out, s| {
            if packets {
                grid.any_hits(rays, out, s);
            } else {
                for (o, r) in out.iter_mut().zip(rays) {
                    *o = grid.any_hit(r, s);
                }
            }
        })
    }

    /// Traces `rays` in chunks on the pool with `trace`, after sorting them
    /// into coherent runs when packets are asked for and their own order
    /// would not do ([`Grid::runs_are_coherent`]); the answers come back in
    /// the rays' order.
    fn run<A: Copy + Send + Sync>(
        &self,
        rays: &[Ray],
        packets: bool,
        empty: A,
        trace: impl Fn(&[Ray], &mut [A], &mut Scratch) + Sync,
    ) -> Vec<A> {
        let order = (packets && !self.grid.runs_are_coherent(rays))
            .then(|| coherent_order(self.grid.spec().bounds(), rays));
        let sorted: Vec<Ray> = match &order {
            Some(order) => order.par_iter().map(|&i| rays[i as usize]).collect(),
            None => Vec::new(),
        };
        let queue = if order.is_some() { &sorted[..] } else { rays };
        let mut found = vec![empty; rays.len()];
        found
            .par_chunks_mut(CHUNK)
            .zip(queue.par_chunks(CHUNK))
            .for_each(|(out, rays)| {
                let slot = rayon::current_thread_index().unwrap_or(0) % self.scratches.len();
                // Each worker only ever locks its own slot, so this never
                // waits; a slot poisoned by a panicking query is still a
                // valid scratch (its records only save work).
                let mut scratch = self.scratches[slot]
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                trace(rays, out, &mut scratch);
            });
        match order {
            Some(order) => {
                let mut back = vec![empty; rays.len()];
                for (&i, a) in order.iter().zip(&found) {
                    back[i as usize] = *a;
                }
                back
            }
            None => found,
        }
    }
}

/// The indices of `rays` sorted by [`packet_key`] for a grid over
/// `bounds`, so that every run of [`grid_core::PACKET_RAYS`] rays of the
/// reordered set is as coherent as the set allows. Ties keep no particular
/// order (the packet queries answer each ray as it would be answered
/// alone, so the order changes no answer). Parallel on the current rayon
/// pool, except on `wasm32`.
pub fn coherent_order(bounds: Aabb, rays: &[Ray]) -> Vec<u32> {
    let key = |(i, r): (usize, &Ray)| (packet_key(r.origin(), r.direction(), bounds), i as u32);
    #[cfg(not(target_arch = "wasm32"))]
    let keyed: Vec<(u64, u32)> = {
        let mut k: Vec<(u64, u32)> = rays.par_iter().enumerate().map(key).collect();
        k.par_sort_unstable();
        k
    };
    #[cfg(target_arch = "wasm32")]
    let keyed: Vec<(u64, u32)> = {
        let mut k: Vec<(u64, u32)> = rays.iter().enumerate().map(key).collect();
        k.sort_unstable();
        k
    };
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Every ray appears exactly once, and rays from one origin in
    /// nearby directions end up next to each other even when the input
    /// interleaves them with rays going the other way.
    #[test]
    fn the_order_is_a_permutation_that_groups_directions() {
        let bounds = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0)).unwrap();
        let rays: Vec<Ray> = (0..64)
            .map(|i| {
                let s = (i / 2) as f32 / 32.0;
                let d = if i % 2 == 0 {
                    Vec3::new(s, 0.1, 1.0)
                } else {
                    Vec3::new(-s, 0.1, -1.0)
                };
                Ray::new(Vec3::ZERO, d, 0.0, f32::INFINITY).unwrap()
            })
            .collect();
        let order = coherent_order(bounds, &rays);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..64).collect::<Vec<u32>>());
        // The two directions' rays form two runs of 32, not 64 alternations.
        let sign = |i: &u32| rays[*i as usize].direction().z > 0.0;
        let changes = order
            .windows(2)
            .filter(|w| sign(&w[0]) != sign(&w[1]))
            .count();
        assert_eq!(changes, 1);
    }
}
