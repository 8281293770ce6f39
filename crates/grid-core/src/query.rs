//! The two queries, `closest_hit` and `any_hit`, as what they do with each
//! non-empty voxel a walk visits (paper §II, "Intersection calculations"):
//! every object of the voxel's list is checked against the ray signature,
//! tested if it is new to the ray, and the answer kept or the walk stopped.
//!
//! A structure (the uniform grid, or the nested one) walks the ray and
//! hands each non-empty voxel's list to a [`Collect`]: [`Nearest`] keeps the
//! nearest hit and stops at the first voxel that ends beyond it, [`Occluded`]
//! stops at the first hit. Neither knows how the voxel was found.

use core::ops::ControlFlow;

use crate::fixed::Fixed;
use crate::mailbox::Signatures;
use crate::polygon::{PlaneHit, Polygon};
use crate::ray::Ray;
use crate::refs::{POLYGON_REF, References};
use crate::spec::Aabb;
use crate::stats::{Stats, count};
use crate::traverse::{CellSpan, Span};
use crate::triangle::{self, ShearedRay};

use glam::Vec3;

/// A ray's closest intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit point is `origin + t * direction`.
    pub t: f32,
    /// The number the caller gave the primitive hit: for a grid built by
    /// `grid-build` from a list of triangles, its index in that list, and
    /// whatever [`crate::Grid::with_ids`] set otherwise. The grid may store
    /// its primitives in another order; this is never that order.
    pub primitive: u32,
    /// Barycentric weight of the triangle's second vertex (0 for polygons).
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex (0 for polygons).
    pub v: f32,
}

/// What a query does with a non-empty voxel: `list` is its references,
/// `cell` its span along the ray. `Break` stops the walk.
pub(crate) trait Collect {
    /// Count the query's operations (see [`crate::stats`]).
    const COUNT: bool;

    /// One non-empty voxel.
    fn cell(&mut self, list: &[u32], cell: CellSpan) -> ControlFlow<()>;

    /// The query's counters (the walk's own are added here at the end).
    fn stats(&mut self) -> &mut Stats;
}

/// What both queries share: the primitives, the per-ray constants, the
/// mailboxes and the counters.
pub(crate) struct Query<'a> {
    triangles: &'a [[Vec3; 3]],
    polygons: &'a [Polygon],
    refs: &'a References<'a>,
    ray: &'a Ray,
    span: Span,
    sheared: ShearedRay,
    triangle_box: Signatures<'a, ()>,
    polygon_box: Signatures<'a, Option<PlaneHit>>,
    stats: &'a mut Stats,
}

/// The parts of a [`crate::Scratch`] a query writes.
pub(crate) struct Records<'a> {
    pub(crate) triangles: Signatures<'a, ()>,
    pub(crate) polygons: Signatures<'a, Option<PlaneHit>>,
    pub(crate) stats: &'a mut Stats,
}

impl<'a> Query<'a> {
    /// A query of `ray` over these primitives and references, all inside
    /// `bounds` (the grid's box); `span` is the walk's, in whose units the
    /// voxels' distances are given.
    #[inline(always)]
    pub(crate) fn new(
        triangles: &'a [[Vec3; 3]],
        polygons: &'a [Polygon],
        refs: &'a References<'a>,
        bounds: Aabb,
        ray: &'a Ray,
        span: Span,
        records: Records<'a>,
    ) -> Self {
        Query {
            triangles,
            polygons,
            refs,
            ray,
            span,
            sheared: ShearedRay::within(ray.origin(), ray.direction(), bounds.min(), bounds.max()),
            triangle_box: records.triangles,
            polygon_box: records.polygons,
            stats: records.stats,
        }
    }

    /// Whether triangle `id` is new to this ray, recording it if so (paper
    /// §II, ray signatures): a repeated check is answered here, since its
    /// result is already in the caller's nearest hit.
    #[inline]
    fn fresh<const COUNT: bool>(&mut self, id: u32) -> bool {
        let c = &mut *self.stats;
        if self.triangle_box.check(id as usize, || ()).1 {
            count!(COUNT, c.repeated_checks += 1);
            false
        } else {
            count!(COUNT, c.initial_tests += 1);
            true
        }
    }

    /// The watertight test of triangle `id` (a stored number).
    #[inline]
    fn triangle(&self, id: u32, tmax: f32) -> Option<Hit> {
        let tri = &self.triangles[id as usize];
        triangle::intersect(&self.sheared, tri, self.ray.tmin(), tmax).map(|h| Hit {
            t: h.t,
            primitive: id,
            u: h.u,
            v: h.v,
        })
    }

    /// Which of four fresh triangles may be hit (bit i for `ids[i]`): the
    /// watertight test's edge functions for all four in SIMD lanes, so
    /// that a long voxel list costs a quarter of the tests
    /// ([`triangle::candidates4`]); the candidates still get the full test.
    #[inline]
    fn candidates(&self, ids: [u32; 4]) -> u32 {
        let tris = self.triangles;
        let [a, b, c, d] = ids;
        let tri = |id: u32| &tris[id as usize];
        triangle::candidates4(&self.sheared, [tri(a), tri(b), tri(c), tri(d)])
    }

    /// A polygon in one voxel (paper §II, "Intersection calculations"):
    /// the plane is intersected once per ray (cached under the signature);
    /// only in the voxel the plane point lies in are the edges that cross
    /// that voxel tested — none at all if the voxel lies wholly inside.
    #[inline]
    fn polygon<const COUNT: bool>(
        &mut self,
        record: u32,
        cell: CellSpan,
        tmax: f32,
    ) -> Option<(Hit, Fixed)> {
        let refs = self.refs;
        let record = &refs.polygon_cells[record as usize];
        let polygon = &self.polygons[record.polygon as usize];
        let ray = self.ray;
        let c = &mut *self.stats;
        let (plane, repeated) = self.polygon_box.check(record.polygon as usize, || {
            polygon.plane_hit(ray.origin(), ray.direction(), ray.tmin(), ray.tmax())
        });
        if repeated {
            count!(COUNT, c.repeated_checks += 1);
        } else {
            count!(COUNT, c.initial_tests += 1);
        }
        let plane = plane?;
        if plane.t > tmax {
            return None;
        }
        // The cell record's parity test is valid only for a plane point in
        // this voxel: one before or beyond the grid is no hit of this record.
        let at = self.span.fixed_within(plane.t)?;
        if at < cell.enter() || at > cell.exit() {
            return None;
        }
        let (inside, tests) = polygon.contains_in_cell(
            record.reference,
            record.reference_inside,
            refs.edges(record),
            plane.p,
        );
        count!(COUNT, c.edge_tests += tests);
        inside.then_some((
            Hit {
                t: plane.t,
                primitive: self.triangles.len() as u32 + record.polygon,
                u: 0.0,
                v: 0.0,
            },
            at,
        ))
    }
}

/// `closest_hit`'s collector: keeps the nearest hit found so far.
///
/// The paper accepts a hit found in a voxel only when it lies inside that
/// voxel ("any intersections in later voxels will be further from the ray
/// source"). We keep the nearest hit found so far and stop at the first
/// voxel whose far side lies beyond it: the same answer, and a hit found
/// early (an object reaching into a later voxel) need not be looked up again.
pub(crate) struct Nearest<'a, const COUNT: bool> {
    q: Query<'a>,
    /// The nearest hit so far, with the stored primitive number.
    pub(crate) best: Option<Hit>,
    /// The nearest hit's t so far, or the ray's tmax: what a new hit must
    /// not exceed (kept apart from `best` so the loop reads one float).
    tmax: f32,
    best_fixed: Fixed,
}

impl<'a, const COUNT: bool> Nearest<'a, COUNT> {
    /// Nothing found yet.
    #[inline(always)]
    pub(crate) fn new(q: Query<'a>) -> Self {
        let tmax = q.ray.tmax();
        Nearest {
            q,
            best: None,
            tmax,
            best_fixed: Fixed::NEVER,
        }
    }

    /// The full test of triangle `id`, keeping a nearer hit.
    #[inline]
    fn consider(&mut self, id: u32) {
        if let Some(h) = self.q.triangle(id, self.tmax) {
            self.best = Some(h);
            self.tmax = h.t;
            self.best_fixed = self.q.span.fixed_at(h.t);
        }
    }

    /// Tests the fresh triangles gathered so far, in list order.
    #[inline]
    fn flush(&mut self, batch: &[u32]) {
        for &id in batch {
            self.consider(id);
        }
    }
}

impl<const COUNT: bool> Collect for Nearest<'_, COUNT> {
    const COUNT: bool = COUNT;

    fn stats(&mut self) -> &mut Stats {
        self.q.stats
    }

    #[inline]
    fn cell(&mut self, list: &[u32], cell: CellSpan) -> ControlFlow<()> {
        // Fresh triangles are tested four at a time; the candidates, and a
        // remainder of fewer than four, one at a time in list order, so the
        // hits are exactly those of testing the list one by one.
        let mut batch = [0u32; 4];
        let mut len = 0;
        for &r in list {
            if r & POLYGON_REF == 0 {
                if !self.q.fresh::<COUNT>(r) {
                    continue;
                }
                batch[len] = r;
                len += 1;
                if len == 4 {
                    len = 0;
                    let mut lanes = self.q.candidates(batch);
                    while lanes != 0 {
                        self.consider(batch[lanes.trailing_zeros() as usize]);
                        lanes &= lanes - 1;
                    }
                }
            } else {
                self.flush(&batch[..len]);
                len = 0;
                if let Some((h, at)) = self.q.polygon::<COUNT>(r & !POLYGON_REF, cell, self.tmax) {
                    self.best = Some(h);
                    self.tmax = h.t;
                    self.best_fixed = at;
                }
            }
        }
        self.flush(&batch[..len]);
        if self.best_fixed <= cell.exit() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// `any_hit`'s collector: stops at the first hit.
pub(crate) struct Occluded<'a, const COUNT: bool> {
    q: Query<'a>,
    /// Whether a hit was found.
    pub(crate) hit: bool,
}

impl<'a, const COUNT: bool> Occluded<'a, COUNT> {
    /// Nothing found yet.
    #[inline(always)]
    pub(crate) fn new(q: Query<'a>) -> Self {
        Occluded { q, hit: false }
    }
}

impl<const COUNT: bool> Collect for Occluded<'_, COUNT> {
    const COUNT: bool = COUNT;

    fn stats(&mut self) -> &mut Stats {
        self.q.stats
    }

    // Inlined into the structure's visitor, so that the walk calls one
    // function per non-empty voxel, as it did before the structures were
    // split from the queries (callgrind: an extra call level cost 3% on the
    // conference room's shadow rays).
    #[inline(always)]
    fn cell(&mut self, list: &[u32], cell: CellSpan) -> ControlFlow<()> {
        let tmax = self.q.ray.tmax();
        // As in `Nearest`: four fresh triangles at a time. The shape of
        // this loop is measured, not just tidy: the same loop with the
        // batch tests moved into helper methods executed the same
        // instructions (callgrind) but traced shadow rays 16–38% slower on
        // the project machine (docs/benchmarks.md, performance log).
        let mut batch = [0u32; 4];
        let mut len = 0;
        for &r in list {
            let hit = if r & POLYGON_REF == 0 {
                if !self.q.fresh::<COUNT>(r) {
                    continue;
                }
                batch[len] = r;
                len += 1;
                if len < 4 {
                    continue;
                }
                len = 0;
                let mut lanes = self.q.candidates(batch);
                let mut hit = false;
                while lanes != 0 && !hit {
                    hit = self
                        .q
                        .triangle(batch[lanes.trailing_zeros() as usize], tmax)
                        .is_some();
                    lanes &= lanes - 1;
                }
                hit
            } else {
                batch[..len]
                    .iter()
                    .any(|&id| self.q.triangle(id, tmax).is_some())
                    || {
                        len = 0;
                        self.q
                            .polygon::<COUNT>(r & !POLYGON_REF, cell, tmax)
                            .is_some()
                    }
            };
            if hit {
                self.hit = true;
                return ControlFlow::Break(());
            }
        }
        if batch[..len]
            .iter()
            .any(|&id| self.q.triangle(id, tmax).is_some())
        {
            self.hit = true;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
}
