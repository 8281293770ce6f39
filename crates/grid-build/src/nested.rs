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

use glam::{DVec3, Vec3};
use grid_core::{
    GridError, GridSpec, MAX_CHILD_DEPTH, MAX_CHILD_VOXELS, NestedChild, NestedLists, Polygon,
    VoxelLists, child_bounds,
};

use crate::build::{BuildOptions, BuildPhase, Reporter};
use crate::cells::overlapped;
use crate::cost::{Geometry, grid_of};
use crate::subdivision;

/// Top voxels per parallel work item.
const TOPS_PER_CHUNK: usize = 256;

/// One level's sub-grids as built: each top voxel's subdivision, the
/// lengths of its sub-voxels' lists, and the lists themselves, one after
/// the other (a voxel replaced by a child has `[0; 3]` and no sub-voxels).
#[derive(Default)]
struct Lists {
    log2: Vec<[u8; 3]>,
    lengths: Vec<u32>,
    refs: Vec<u32>,
}

/// A child grid built in a chunk (grid-core's `child`): its parent (`None`
/// the top level, `Some(k)` the chunk's child `k`), the parent's voxel,
/// the child's top level, its non-empty top voxels and their lists.
struct ChildOut {
    parent: Option<usize>,
    cell: u32,
    spec: GridSpec,
    cells: Vec<u32>,
    lists: Lists,
}

/// One chunk's top voxels: their lists, and the child grids among them.
#[derive(Default)]
struct Chunk {
    lists: Lists,
    children: Vec<ChildOut>,
}

/// The buffers a top voxel's listing reuses.
#[derive(Default)]
struct Buffers {
    pairs: Vec<(u32, u32)>,
    counts: Vec<u32>,
}

/// The sub-voxels' references counted so far exceed the budget.
struct OverBudget;

/// What cutting a top voxel needs: the primitives and the options.
struct Cutter<'b> {
    triangles: &'b [[Vec3; 3]],
    polygons: &'b [Polygon],
    options: &'b BuildOptions,
}

impl Cutter<'_> {
    /// Cuts top voxel `cell` of the level `spec` (`depth` levels below the
    /// top), which lists `items`: its sub-grid's lists pushed to `out`, or,
    /// when even that would leave long lists ([`Cutter::wants_child`]), a
    /// child grid pushed to `children` (with `parent` its parent) and cut
    /// the same way, recursively. Returns the sub-voxels, references and
    /// child voxels added (the budget's measure).
    #[allow(clippy::too_many_arguments)]
    fn cut(
        &self,
        spec: &GridSpec,
        cell: u32,
        items: &[u32],
        depth: u32,
        parent: Option<usize>,
        out: &mut Lists,
        children: &mut Vec<ChildOut>,
        buffers: &mut Buffers,
    ) -> u64 {
        let (triangles, polygons, options) = (self.triangles, self.polygons, self.options);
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
        let chosen = subdivision::choose(
            &options.model,
            &options.nested,
            extent,
            items.len(),
            sums[0],
            sums[1],
        );
        let (log2, sub) = match spec.subgrid(voxel, chosen) {
            Some(sub) => (chosen, Some(sub)),
            None => ([0; 3], None),
        };
        let (before, lengths_before) = (out.refs.len(), out.lengths.len());
        out.log2.push(log2);
        match sub {
            Some(sub) if log2 != [0; 3] => {
                let Buffers { pairs, counts } = &mut *buffers;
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
                for &(s, _) in pairs.iter() {
                    counts[s as usize + 1] += 1;
                }
                out.lengths.extend_from_slice(&counts[1..]);
                for s in 1..counts.len() {
                    counts[s] += counts[s - 1];
                }
                out.refs.resize(before + pairs.len(), 0);
                for &(s, id) in pairs.iter() {
                    let at = &mut counts[s as usize];
                    out.refs[before + *at as usize] = id;
                    *at += 1;
                }
            }
            _ => {
                // One sub-voxel, the top voxel itself: its list as it is.
                out.lengths.push(items.len() as u32);
                out.refs.extend_from_slice(items);
            }
        }
        let listed = &out.lengths[lengths_before..];
        if depth < MAX_CHILD_DEPTH
            && self.wants_child(items.len(), listed)
            && let Some(child) = self.child_spec(items, (lo, hi))
        {
            out.log2.pop();
            out.log2.push([0; 3]);
            out.lengths.truncate(lengths_before);
            out.refs.truncate(before);
            return self.child(cell, child, items, depth, parent, children, buffers);
        }
        (out.refs.len() - before + out.lengths.len() - lengths_before) as u64
    }

    /// Whether a top voxel listing `count` primitives whose (capped)
    /// sub-grid's lists have these lengths gets a child grid instead: more
    /// than `child_min_primitives` primitives, and a mean list length,
    /// weighted by the references (Σ l² / Σ l: the length of the list a
    /// reference, and so a hit, typically lies in), above
    /// `child_list_length`. Weighted, because a wall crossing the voxel
    /// adds many short lists that would hide a cluster's one long list
    /// from a plain mean. Equation (10) cannot say this itself: it models
    /// a voxel's primitives as spread over the whole voxel, so it expects
    /// the capped sub-grid's lists to be short; long lists after listing
    /// are the evidence that the primitives fill only a small part of it
    /// (a teapot in a stadium's voxel), where a grid over their own box
    /// pays.
    fn wants_child(&self, count: usize, lengths: &[u32]) -> bool {
        let o = &self.options.nested;
        let (sum, squares) = lengths.iter().fold((0u64, 0u64), |(s, q), &l| {
            let l = u64::from(l);
            (s + l, q + l * l)
        });
        o.child_grids
            && count > o.child_min_primitives
            && squares as f64 > o.child_list_length * sum.max(1) as f64
    }

    /// The top level of a child grid over `items` inside the overlap box
    /// `(lo, hi)` of their voxel: the tight box of the primitives (clipped
    /// to the overlap box), at the cost model's resolution for them alone
    /// as [`crate::nested_top`] sizes a nested grid's top level, at most
    /// `sub_voxels_per_reference` voxels per primitive; `None`
    /// for a box that is flat or empty, or a grid over the cap.
    fn child_spec(&self, items: &[u32], clip: (DVec3, DVec3)) -> Option<GridSpec> {
        let (triangles, polygons, options) = (self.triangles, self.polygons, self.options);
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let (mut area, mut circumference) = (0.0, 0.0);
        for &id in items {
            let (blo, bhi) = match triangles.get(id as usize) {
                Some(t) => (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])),
                None => polygons[id as usize - triangles.len()].bounds(),
            };
            lo = lo.min(blo);
            hi = hi.max(bhi);
            let (a, c) = subdivision::measures(triangles, polygons, id as usize);
            area += a;
            circumference += c;
        }
        let bounds = child_bounds(lo, hi, clip)?;
        let n = items.len();
        let g = Geometry::fitted(
            &options.model,
            n,
            area / n as f64,
            circumference / n as f64,
            &bounds,
        );
        // Within the memory cap the sub-grids obey (sub-voxels per
        // reference): a child's voxels cost what sub-voxels cost, and a
        // wall crossing the voxel (in the box with the cluster) would
        // otherwise make the model ask for a grid fine enough for the
        // wall's area over the whole box.
        let uniform = g.dimensions.voxels(options.model.optimum(&g).0);
        let cap = options.nested.sub_voxels_per_reference * n as f64;
        let voxels = (uniform / options.nested.top_coarsening.max(1.0))
            .min(cap)
            .clamp(1.0, MAX_CHILD_VOXELS as f64);
        grid_of(g.dimensions, bounds, voxels)
            .ok()
            .filter(|s| s.voxel_count() <= MAX_CHILD_VOXELS)
    }

    /// Child grid `spec` replacing top voxel `cell` (of the level `depth`
    /// below the top, itself a child of `parent`'s or the top level), over
    /// `items`: its top level listed by the exact overlap tests, and each
    /// of its non-empty voxels cut by [`Cutter::cut`].
    #[allow(clippy::too_many_arguments)]
    fn child(
        &self,
        cell: u32,
        spec: GridSpec,
        items: &[u32],
        depth: u32,
        parent: Option<usize>,
        children: &mut Vec<ChildOut>,
        buffers: &mut Buffers,
    ) -> u64 {
        let mut pairs = Vec::new();
        for &id in items {
            overlapped(&spec, self.triangles, self.polygons, id as usize, |v| {
                pairs.push((v, id));
                ControlFlow::Continue(())
            });
        }
        // Stable: each voxel's list keeps the items' increasing order.
        pairs.sort_by_key(|&(v, _)| v);
        let k = children.len();
        children.push(ChildOut {
            parent,
            cell,
            spec,
            cells: Vec::new(),
            lists: Lists::default(),
        });
        let (mut cells, mut lists) = (Vec::new(), Lists::default());
        let mut added = spec.voxel_count() as u64;
        let mut list = Vec::new();
        for group in pairs.chunk_by(|a, b| a.0 == b.0) {
            list.clear();
            list.extend(group.iter().map(|&(_, id)| id));
            cells.push(group[0].0);
            added += self.cut(
                &spec,
                group[0].0,
                &list,
                depth + 1,
                Some(k),
                &mut lists,
                children,
                buffers,
            );
        }
        children[k].cells = cells;
        children[k].lists = lists;
        added
    }
}

/// Cuts every top voxel of `top` (the top level's lists over the stored
/// primitives) into its sub-grid, or a child grid, and lists the
/// sub-voxels; the observer's reason if it stopped the build.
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
    let cutter = Cutter {
        triangles,
        polygons,
        options,
    };
    let chunk = |c: usize| -> Result<Chunk, OverBudget> {
        let mut out = Chunk::default();
        if reporter.stopped() {
            return Ok(out);
        }
        let mut buffers = Buffers::default();
        let first = c * TOPS_PER_CHUNK;
        let last = (first + TOPS_PER_CHUNK).min(cells.len());
        for (k, &cell) in cells.iter().enumerate().take(last).skip(first) {
            let added = cutter.cut(
                spec,
                cell,
                top.list(k),
                0,
                None,
                &mut out.lists,
                &mut out.children,
                &mut buffers,
            );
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
    // The top level's sub-voxels first, then the children's, child after
    // child in chunk order (each after its parent, as grid-core asks).
    let (mut log2, mut offsets, mut refs) = (Vec::new(), vec![0u32], Vec::new());
    let append = |lists: Lists, offsets: &mut Vec<u32>, refs: &mut Vec<u32>| {
        let mut at = refs.len() as u32;
        for len in lists.lengths {
            at += len;
            offsets.push(at);
        }
        refs.extend(lists.refs);
        lists.log2
    };
    let mut child_parts = Vec::new();
    for part in parts {
        log2.extend(append(part.lists, &mut offsets, &mut refs));
        child_parts.push(part.children);
    }
    let mut children = Vec::new();
    for part in child_parts {
        let base = children.len() as u32;
        for child in part {
            let ChildOut {
                parent,
                cell,
                spec,
                cells,
                lists,
            } = child;
            let log2 = append(lists, &mut offsets, &mut refs);
            children.push(NestedChild {
                parent: parent.map_or(0, |k| base + k as u32 + 1),
                cell,
                spec,
                cells,
                log2,
            });
        }
    }
    Ok(Ok(NestedLists::with_children(
        cells.to_vec(),
        log2,
        children,
        offsets,
        refs,
    )?))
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
            // And with children forced: any top voxel of more than two
            // triangles gets a child grid, down to the deepest level.
            let forced = BuildOptions {
                nested: crate::NestedOptions {
                    child_grids: true,
                    child_list_length: 0.0,
                    child_min_primitives: 2,
                    ..options.nested
                },
                ..options
            };
            let with_children = build_grid(tris.clone(), vec![], top, &forced).unwrap();
            with_children.validate().unwrap();
            if count >= 50 {
                assert!(with_children.child_grids() > 0, "children are forced");
            }
            let loaded_children = grid_core::Grid::from_bytes(&with_children.to_bytes()).unwrap();
            assert_eq!(loaded_children.to_bytes(), with_children.to_bytes());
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
                let c = with_children.closest_hit(&ray, &mut s);
                assert_eq!(c.map(|h| h.t), b.map(|h| h.t), "children: {ray:?}");
                assert_eq!(with_children.any_hit(&ray, &mut s), b.is_some());
                assert_eq!(loaded_children.closest_hit(&ray, &mut s), c);
                let mut visits = 0;
                with_children.walk(&ray, |_| {
                    visits += 1;
                    std::ops::ControlFlow::Continue(())
                });
                assert!(visits > 0 || c.is_none());
                hits += usize::from(a.is_some());
            }
            assert!(count == 0 || hits > 1000, "{hits}");
        }
    }
}
