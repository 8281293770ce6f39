//! Building a nested grid (grid-core's `nested` module): the uniform
//! builder's lists for the top level, then every non-empty top voxel cut
//! by the cost model ([`crate::subdivision`]) and its sub-voxels listed by
//! the same exact overlap tests, top voxels in parallel.
//!
//! A top voxel is kept exactly when some primitive touches its overlap box
//! (the top lists say so); a sub-voxel lists exactly the primitives of its
//! top voxel that touch its own overlap box. `Grid::validate` re-derives
//! both.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

#[cfg(not(target_arch = "wasm32"))]
use rayon::prelude::*;

use glam::Vec3;
use grid_core::{GridError, GridSpec, NestedLists, Polygon, VoxelLists};

use crate::build::{BuildOptions, BuildPhase, Reporter};
use crate::cells::overlapped;
use crate::subdivision;

/// Top voxels per parallel work item.
const TOPS_PER_CHUNK: usize = 256;

/// One chunk's sub-grids: each top voxel's subdivision, the lengths of its
/// sub-voxels' lists, and the lists themselves, one after the other.
#[derive(Default)]
struct Chunk {
    log2: Vec<[u8; 3]>,
    lengths: Vec<u32>,
    refs: Vec<u32>,
}

/// The sub-voxels' references counted so far exceed the budget.
struct OverBudget;

/// Cuts every top voxel of `top` (the top level's lists over the stored
/// primitives) into its sub-grid and lists the sub-voxels; the observer's
/// reason if it stopped the build.
pub(crate) fn subdivide<S: Send>(
    top: &VoxelLists,
    triangles: &[[Vec3; 3]],
    polygons: &[Polygon],
    spec: &GridSpec,
    options: &BuildOptions,
    reporter: &Reporter<'_, S>,
) -> Result<Result<NestedLists, S>, GridError> {
    reporter.report(BuildPhase::Subdividing, 0.0);
    let primitives = triangles.len() + polygons.len();
    // What fits in the budget: the top tables and the objects first, then
    // 4 bytes per sub-voxel offset and per reference, with the chunks'
    // buffers and the final arrays briefly side by side.
    let fixed = spec.voxel_count() as u64 * 9 + 40 * primitives as u64;
    if fixed > options.memory_budget {
        return Err(GridError::OverBudget {
            needed: fixed,
            limit: options.memory_budget,
        });
    }
    let limit = (options.memory_budget - fixed) / 8;
    let used = AtomicU64::new(0);
    let done = AtomicUsize::new(0);
    let cells = top.cells();
    let chunks = cells.len().div_ceil(TOPS_PER_CHUNK).max(1);
    let chunk = |c: usize| -> Result<Chunk, OverBudget> {
        let mut out = Chunk::default();
        if reporter.stopped() {
            return Ok(out);
        }
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        let mut counts: Vec<u32> = Vec::new();
        let first = c * TOPS_PER_CHUNK;
        let last = (first + TOPS_PER_CHUNK).min(cells.len());
        for (k, &cell) in cells.iter().enumerate().take(last).skip(first) {
            let items = top.list(k);
            let voxel = spec.voxel_of(cell as usize);
            let (lo, hi) = spec.overlap_box(voxel);
            let extent = hi - lo;
            let mut sums = [(0.0, 0.0); 2];
            let clip = subdivision::Clip::new(extent);
            for &id in items {
                let (a, c) = subdivision::measures(triangles, polygons, id as usize);
                for (sum, (a, c)) in sums.iter_mut().zip(clip.clipped(a, c)) {
                    sum.0 += a;
                    sum.1 += c;
                }
            }
            let log2 = subdivision::choose(
                &options.model,
                &options.nested,
                extent,
                items.len(),
                sums[0],
                sums[1],
            );
            let Some(sub) = spec.subgrid(voxel, log2) else {
                continue;
            };
            out.log2.push(log2);
            let before = out.refs.len();
            if log2 == [0; 3] {
                // One sub-voxel, the top voxel itself: its list as it is.
                out.lengths.push(items.len() as u32);
                out.refs.extend_from_slice(items);
            } else {
                pairs.clear();
                for &id in items {
                    overlapped(&sub, triangles, polygons, id as usize, |s| {
                        pairs.push((s, id));
                        ControlFlow::Continue(())
                    });
                }
                // A counting sort by sub-voxel: stable, so each list keeps
                // the top list's increasing order.
                counts.clear();
                counts.resize(sub.cell_count() + 1, 0);
                for &(s, _) in &pairs {
                    counts[s as usize + 1] += 1;
                }
                out.lengths.extend_from_slice(&counts[1..]);
                for s in 1..counts.len() {
                    counts[s] += counts[s - 1];
                }
                out.refs.resize(before + pairs.len(), 0);
                for &(s, id) in &pairs {
                    let at = &mut counts[s as usize];
                    out.refs[before + *at as usize] = id;
                    *at += 1;
                }
            }
            let added = (out.refs.len() - before + sub.cell_count()) as u64;
            if used.fetch_add(added, Ordering::Relaxed) + added > limit {
                return Err(OverBudget);
            }
        }
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        reporter.report(BuildPhase::Subdividing, n as f64 / chunks as f64);
        Ok(out)
    };
    #[cfg(not(target_arch = "wasm32"))]
    let parts: Result<Vec<Chunk>, OverBudget> = (0..chunks).into_par_iter().map(chunk).collect();
    #[cfg(target_arch = "wasm32")]
    let parts: Result<Vec<Chunk>, OverBudget> = (0..chunks).map(chunk).collect();
    let Ok(parts) = parts else {
        return Err(GridError::OverBudget {
            needed: fixed + 8 * used.load(Ordering::Relaxed),
            limit: options.memory_budget,
        });
    };
    if let Some(reason) = reporter.take_reason() {
        return Ok(Err(reason));
    }
    let (mut log2, mut offsets, mut refs) = (Vec::new(), vec![0u32], Vec::new());
    for part in parts {
        log2.extend(part.log2);
        let mut at = refs.len() as u32;
        for len in part.lengths {
            at += len;
            offsets.push(at);
        }
        refs.extend(part.refs);
    }
    Ok(Ok(NestedLists::new(cells.to_vec(), log2, offsets, refs)?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::{build_grid, grid_bounds};
    use grid_core::{Ray, Scratch, Structure};
    use protocol::SplitMix64;

    /// Clusters of small triangles in an otherwise empty box, so that some
    /// top voxels are cut finely and others not at all.
    fn clusters(count: usize, seed: u64) -> Vec<[Vec3; 3]> {
        let mut rng = SplitMix64::new(seed);
        let mut p = || {
            Vec3::new(
                rng.next_f64() as f32,
                rng.next_f64() as f32,
                rng.next_f64() as f32,
            )
        };
        let centres: Vec<Vec3> = (0..4).map(|_| p()).collect();
        (0..count)
            .map(|i| {
                let c = centres[i % 4] + (p() - 0.5) * 0.1;
                let (a, b) = ((p() - 0.5) * 0.02, (p() - 0.5) * 0.02);
                [c, c + a, c + b]
            })
            .collect()
    }

    #[test]
    fn nested_grids_validate_and_trace_as_the_uniform_grid_does() {
        for (count, seed) in [(0, 1), (1, 2), (50, 3), (3000, 4)] {
            let tris = clusters(count, seed);
            let bounds = grid_bounds(&tris, &[]).unwrap_or_else(crate::build::empty_bounds);
            let top = GridSpec::cubic(bounds, (count as u64 / 8).max(1)).unwrap();
            let options = BuildOptions {
                structure: Structure::Nested,
                ..BuildOptions::default()
            };
            let nested = build_grid(tris.clone(), vec![], top, &options).unwrap();
            assert_eq!(nested.structure(), Structure::Nested);
            nested.validate().unwrap();
            if count >= 3000 {
                assert!(
                    nested.sub_voxels() > nested.occupied_voxels(),
                    "something is cut"
                );
            }
            let fine = GridSpec::cubic(bounds, 2 * count as u64 + 8).unwrap();
            let uniform = build_grid(tris.clone(), vec![], fine, &BuildOptions::default()).unwrap();
            let loaded = grid_core::Grid::from_bytes(&nested.to_bytes()).unwrap();
            let mut rng = SplitMix64::new(seed + 100);
            let mut s = Scratch::new();
            let mut hits = 0;
            for i in 0..4000 {
                let target = if count > 0 && i % 2 == 0 {
                    let t = tris[i % count];
                    (t[0] + t[1] + t[2]) / 3.0
                } else {
                    Vec3::new(
                        rng.next_f64() as f32,
                        rng.next_f64() as f32,
                        rng.next_f64() as f32,
                    )
                };
                let o = target - rng.unit_vector() * 2.0;
                let ray = Ray::from_origin(o, target - o).unwrap();
                let a = nested.closest_hit(&ray, &mut s);
                let b = uniform.closest_hit(&ray, &mut s);
                assert_eq!(a.map(|h| h.t), b.map(|h| h.t), "{ray:?}");
                assert_eq!(nested.any_hit(&ray, &mut s), b.is_some());
                assert_eq!(loaded.closest_hit(&ray, &mut s), a);
                hits += usize::from(a.is_some());
            }
            assert!(count == 0 || hits > 1000, "{hits}");
        }
    }
}
