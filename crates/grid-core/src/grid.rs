//! The grid: the primitives, the numbers their caller gave them, and a
//! structure of voxel lists over them, with the two queries `closest_hit`
//! and `any_hit` (paper §II, all of it).
//!
//! Invariants (checked by [`Grid::validate`]):
//! - bit `p` of the bit table is set exactly when voxel `p` has a list;
//! - every non-degenerate primitive is listed in every voxel whose overlap
//!   box ([`GridSpec::overlap_box`]) it touches, and in no other; degenerate
//!   triangles are listed nowhere (they can never be hit);
//! - each list is sorted by stored primitive number, without repeats;
//! - every primitive lies inside the grid's box.
//!
//! Primitive numbers: the grid stores triangles `0..T` in the order given,
//! then polygons `T..T+P`; the lists use these stored numbers. A builder may
//! store the primitives in another order than its caller's (grid-build
//! sorts them along a Morton curve) and gives the grid the caller's number
//! of each ([`Grid::with_ids`]); a [`Hit`] reports that number, looked up
//! once per query, as Embree reports its caller's primitive ids.

use alloc::borrow::Cow;
use alloc::vec::Vec;

use glam::Vec3;

use crate::error::GridError;
use crate::lists::{Layout, NestedLists, VoxelLists};
use crate::nested::Nested;
use crate::polygon::Polygon;
use crate::query::{Collect, Hit, Nearest, Occluded, Query, Records};
use crate::ray::Ray;
use crate::refs::References;
use crate::scratch::ScratchView;
use crate::spec::GridSpec;
use crate::stats::{Stats, count};
use crate::uniform::Uniform;

/// Memory by component, mapping onto equation (13)'s terms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryBytes {
    /// The bit table, one bit per voxel (s_b n³).
    pub bit_table: usize,
    /// The voxel table that finds a non-empty voxel's list: the hash table
    /// and the list offsets, or the dense per-voxel offsets (s_h R/λ).
    pub voxel_table: usize,
    /// Object references, with polygon cell records and their edge subsets
    /// (s_r R).
    pub references: usize,
    /// The primitives themselves (s_o N).
    pub objects: usize,
    /// The caller's number of each primitive (none when none were given:
    /// the stored order is the caller's).
    pub ids: usize,
}

impl MemoryBytes {
    /// Sum of all components.
    pub fn total(&self) -> usize {
        self.bit_table + self.voxel_table + self.references + self.objects + self.ids
    }
}

/// Which structure of voxels a grid is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Structure {
    /// The paper's uniform grid: one resolution everywhere.
    Uniform,
    /// A uniform top grid whose non-empty voxels each hold a sub-grid of
    /// their own power-of-two resolution (`nested`).
    Nested,
}

impl Structure {
    /// The structure's name on command lines and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Structure::Uniform => "uniform",
            Structure::Nested => "nested",
        }
    }
}

/// The voxels a grid traces, in one of its structures.
#[derive(Clone, Debug)]
pub(crate) enum Voxels<'a> {
    /// The paper's uniform grid.
    Uniform(Uniform<'a>),
    /// The adaptive grid one level deep.
    Nested(Nested<'a>),
}

/// A grid over triangles and polygons, ready to trace, whose arrays are
/// either its own or borrowed for `'a` from a baked grid's bytes
/// ([`GridView::in_place`]: flash, `include_bytes!`), read where they lie.
/// Both trace by the same code. Immutable: trace it from any number of
/// threads, each with its own [`crate::Scratch`].
#[derive(Clone, Debug)]
pub struct GridView<'a> {
    triangles: Cow<'a, [[Vec3; 3]]>,
    polygons: Cow<'a, [Polygon]>,
    /// The caller's number of stored primitive `i`; empty when none were
    /// given (it is `i`).
    ids: Cow<'a, [u32]>,
    voxels: Voxels<'a>,
}

/// A grid that owns its arrays (or borrows them for the whole program):
/// what builders make and [`Grid::from_bytes`] reads.
pub type Grid = GridView<'static>;

impl Grid {
    /// Makes a uniform grid from already computed voxel lists (see
    /// [`VoxelLists`]), numbering the primitives in the order given
    /// (triangles first, then polygons; see [`Grid::with_ids`] for other
    /// numbers). Checks that every voxel and primitive number of the lists
    /// is in range and every vertex finite, and computes the per-voxel edge
    /// subsets of the polygons; a polygon listed in a voxel it does not
    /// overlap is an error. Whether triangles are listed in exactly the
    /// right voxels, and lie inside the box, is checked by
    /// [`Grid::validate`], which costs an overlap test per reference.
    pub fn new(
        spec: GridSpec,
        triangles: Vec<[Vec3; 3]>,
        polygons: Vec<Polygon>,
        lists: VoxelLists,
        layout: Layout,
    ) -> Result<Grid, GridError> {
        check_primitives(&spec, &triangles, &polygons)?;
        let uniform = Uniform::new(spec, lists, layout, triangles.len(), &polygons)?;
        Ok(Grid {
            triangles: Cow::Owned(triangles),
            polygons: Cow::Owned(polygons),
            ids: Cow::Owned(Vec::new()),
            voxels: Voxels::Uniform(uniform),
        })
    }

    /// Makes a nested grid (top level `spec`) from already computed lists
    /// (see [`NestedLists`]), numbering the primitives as [`Grid::new`]
    /// does and checking what it checks.
    pub fn new_nested(
        spec: GridSpec,
        triangles: Vec<[Vec3; 3]>,
        polygons: Vec<Polygon>,
        lists: NestedLists,
    ) -> Result<Grid, GridError> {
        check_primitives(&spec, &triangles, &polygons)?;
        let nested = Nested::new(spec, lists, triangles.len(), &polygons)?;
        Ok(Grid {
            triangles: Cow::Owned(triangles),
            polygons: Cow::Owned(polygons),
            ids: Cow::Owned(Vec::new()),
            voxels: Voxels::Nested(nested),
        })
    }
}

impl<'a> GridView<'a> {
    /// The grid [`Grid::to_bytes`] wrote, read in place: nothing is copied
    /// or allocated, every array of the grid is a slice of `bytes`, so a
    /// device can trace a grid that lies in flash (a nested grid with child
    /// grids allocates, while it is checked, its children's cell lists and
    /// one subdivision per top cell; its arrays still stay in `bytes`). The bytes are checked as
    /// [`Grid::from_bytes`] checks them (every malformed byte string is an
    /// error, in time linear in its length) and must also be 4-byte
    /// aligned (embed them with an alignment: `include_bytes!` alone
    /// aligns to 1) and read on a little-endian target, or the error says
    /// so. A grid with polygons is refused (their cell records are derived
    /// when a grid is loaded, not stored): load it with
    /// [`Grid::from_bytes`].
    pub fn in_place(bytes: &'a [u8]) -> Result<GridView<'a>, GridError> {
        crate::bytes::view(bytes)
    }

    /// A grid from arrays `bytes` has checked.
    pub(crate) fn borrowed(
        triangles: &'a [[Vec3; 3]],
        ids: &'a [u32],
        voxels: Voxels<'a>,
    ) -> GridView<'a> {
        GridView {
            triangles: Cow::Borrowed(triangles),
            polygons: Cow::Borrowed(&[]),
            ids: Cow::Borrowed(ids),
            voxels,
        }
    }

    /// The grid with the caller's number of each stored primitive:
    /// `ids[i]` is what a [`Hit`] on stored primitive `i` reports
    /// (triangles first, then polygons). Any numbers are allowed; there
    /// must be one per primitive.
    pub fn with_ids(mut self, ids: Vec<u32>) -> Result<GridView<'a>, GridError> {
        let primitives = self.primitive_count();
        if ids.len() != primitives {
            return Err(GridError::BadIds {
                expected: primitives,
                got: ids.len(),
            });
        }
        self.ids = Cow::Owned(ids);
        Ok(self)
    }

    /// The grid with the per-ray set-up done in f32 (`on`) or in f64 (the
    /// default). For a device whose FPU has no f64, where the f64 set-up
    /// is emulated in software (a Cortex-M4F: about half a ray's
    /// instructions, `examples/cortex-m`). It applies to grids of at most
    /// [`crate::F32_SETUP_LIMIT`] voxels per axis (a nested grid's top
    /// level), and to rays whose origin lies within that many voxels of
    /// the box's minimum corner; other rays are set up in f64. The hits
    /// are the f64 set-up's (the same triangles are tested by the same
    /// test), except that a ray passing within about 6e-5 of a voxel of a
    /// voxel's edge or corner may meet the voxels around it in another
    /// order, which can only change which of two triangles hit at the same
    /// t is reported; see `NextCell::new_f32` in `traverse.rs` for the
    /// bound. Off, every target computes the same bits.
    pub fn with_f32_setup(mut self, on: bool) -> GridView<'a> {
        match &mut self.voxels {
            Voxels::Uniform(u) => u.set_f32_setup(on),
            Voxels::Nested(n) => n.set_f32_setup(on),
        }
        self
    }

    /// Whether rays are set up in f32 where they can be
    /// ([`GridView::with_f32_setup`]; false if the grid is too large for it).
    pub fn f32_setup(&self) -> bool {
        match &self.voxels {
            Voxels::Uniform(u) => u.frame().f32_setup(),
            Voxels::Nested(n) => n.frame().f32_setup(),
        }
    }

    /// The grid with every primitive number `id` replaced by `f(id)`: for
    /// a caller that built the grid from a list of its own and numbers
    /// that list's entries otherwise (a mesh whose faces are polygons).
    pub fn renumbered(mut self, mut f: impl FnMut(u32) -> u32) -> GridView<'a> {
        self.ids = (0..self.primitive_count() as u32)
            .map(|i| f(self.primitive_id(i)))
            .collect::<Vec<u32>>()
            .into();
        self
    }

    /// The caller's number of stored primitive `stored` (see
    /// [`Grid::with_ids`]).
    #[inline]
    pub fn primitive_id(&self, stored: u32) -> u32 {
        self.ids.get(stored as usize).copied().unwrap_or(stored)
    }

    /// The caller's numbers, or `None` when none were given (they are the
    /// stored order).
    pub(crate) fn ids(&self) -> Option<&[u32]> {
        (!self.ids.is_empty()).then_some(&self.ids[..])
    }

    /// The voxels traced.
    pub(crate) fn voxels(&self) -> &Voxels<'a> {
        &self.voxels
    }

    /// Which structure the grid is.
    pub fn structure(&self) -> Structure {
        match &self.voxels {
            Voxels::Uniform(_) => Structure::Uniform,
            Voxels::Nested(_) => Structure::Nested,
        }
    }

    /// The grid's box and resolution (a nested grid's top level).
    pub fn spec(&self) -> &GridSpec {
        match &self.voxels {
            Voxels::Uniform(u) => u.spec(),
            Voxels::Nested(n) => n.spec(),
        }
    }

    /// The voxel-table layout chosen when the grid was built (a nested
    /// grid's top voxels are found by a dense table: [`Layout::Dense`]).
    pub fn layout(&self) -> Layout {
        match &self.voxels {
            Voxels::Uniform(u) => u.layout(),
            Voxels::Nested(_) => Layout::Dense,
        }
    }

    /// Number of voxels with a list, at the finest level: a uniform grid's
    /// non-empty voxels, a nested grid's non-empty sub-voxels.
    pub fn listed_voxels(&self) -> usize {
        match &self.voxels {
            Voxels::Uniform(u) => u.occupied_voxels(),
            Voxels::Nested(n) => (0..n.sub_voxels())
                .filter(|&s| !n.list(s).is_empty())
                .count(),
        }
    }

    /// A nested grid's number of sub-voxels (all of its sub-grids'); 0 for
    /// a uniform grid.
    pub fn sub_voxels(&self) -> usize {
        match &self.voxels {
            Voxels::Uniform(_) => 0,
            Voxels::Nested(n) => n.sub_voxels(),
        }
    }

    /// A nested grid's number of child grids (top voxels, at any level,
    /// replaced by a grid of their own: `child`); 0 for a uniform grid.
    pub fn child_grids(&self) -> usize {
        match &self.voxels {
            Voxels::Uniform(_) => 0,
            Voxels::Nested(n) => n.children().len(),
        }
    }

    /// The references and polygon records of either structure.
    fn refs(&self) -> &References<'a> {
        match &self.voxels {
            Voxels::Uniform(u) => u.refs(),
            Voxels::Nested(n) => n.refs(),
        }
    }

    /// The triangles in the order the grid stores them (stored number `i`
    /// has the caller's number [`Grid::primitive_id`]`(i)`).
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.triangles
    }

    /// The polygons in stored order; polygon `i` has stored number
    /// `triangles().len() + i`.
    pub fn polygons(&self) -> &[Polygon] {
        &self.polygons
    }

    /// Number of primitives, triangles and polygons.
    pub fn primitive_count(&self) -> usize {
        self.triangles.len() + self.polygons.len()
    }

    /// Number of non-empty voxels (a nested grid's top voxels with a
    /// sub-grid).
    pub fn occupied_voxels(&self) -> usize {
        match &self.voxels {
            Voxels::Uniform(u) => u.occupied_voxels(),
            Voxels::Nested(n) => n.occupied_voxels(),
        }
    }

    /// The non-empty voxels' linear indices, increasing (a nested grid's
    /// top voxels with a sub-grid): the keys of the voxel table, for an
    /// analysis of the table itself (the analysis crate's hash probes).
    pub fn non_empty_voxels(&self) -> impl Iterator<Item = usize> + '_ {
        match &self.voxels {
            Voxels::Uniform(u) => u.bits().iter_ones(),
            Voxels::Nested(n) => n.bits().iter_ones(),
        }
    }

    /// Total number of object references over all voxel lists (the paper's R).
    pub fn references(&self) -> usize {
        self.refs().refs.len()
    }

    /// Memory by component (see [`MemoryBytes`]).
    pub fn memory_bytes(&self) -> MemoryBytes {
        let (bit_table, voxel_table) = match &self.voxels {
            Voxels::Uniform(u) => u.table_bytes(),
            Voxels::Nested(n) => n.table_bytes(),
        };
        MemoryBytes {
            bit_table,
            voxel_table,
            references: self.refs().memory_bytes(),
            objects: self.triangles.len() * core::mem::size_of::<[Vec3; 3]>()
                + self
                    .polygons
                    .iter()
                    .map(Polygon::memory_bytes)
                    .sum::<usize>(),
            ids: self.ids.len() * core::mem::size_of::<u32>(),
        }
    }

    /// The closest hit along `ray` within `[tmin, tmax]`, or `None`.
    pub fn closest_hit(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> Option<Hit> {
        self.closest::<false>(ray, scratch)
    }

    /// Whether anything is hit along `ray` within `[tmin, tmax]` (for shadow
    /// rays): stops at the first hit found, which need not be the closest.
    pub fn any_hit(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> bool {
        self.any::<false>(ray, scratch)
    }

    /// [`Grid::closest_hit`], adding the operations it performs to
    /// `scratch`'s [`crate::Stats`].
    #[cfg(feature = "stats")]
    pub fn closest_hit_counted(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> Option<Hit> {
        self.closest::<true>(ray, scratch)
    }

    /// [`Grid::any_hit`], adding the operations it performs to `scratch`'s
    /// [`crate::Stats`].
    #[cfg(feature = "stats")]
    pub fn any_hit_counted(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> bool {
        self.any::<true>(ray, scratch)
    }

    fn closest<const COUNT: bool>(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> Option<Hit> {
        let best = self.query::<_, _, COUNT>(ray, scratch, Nearest::<COUNT>::new, |n| n.best)?;
        best.map(|h| Hit {
            primitive: self.primitive_id(h.primitive),
            ..h
        })
    }

    fn any<const COUNT: bool>(&self, ray: &Ray, scratch: &mut ScratchView<'_>) -> bool {
        self.query::<_, _, COUNT>(ray, scratch, Occluded::<COUNT>::new, |o| o.hit)
            .unwrap_or(false)
    }

    /// One query: a new signature for the ray, the walk through the
    /// structure with the collector `make` gives, and `finish`'s reading of
    /// it; `None` when the ray misses the grid's box.
    #[inline(always)]
    fn query<'s, C: Collect, R, const COUNT: bool>(
        &'s self,
        ray: &'s Ray,
        scratch: &'s mut ScratchView<'_>,
        make: impl FnOnce(Query<'s>) -> C,
        finish: impl FnOnce(C) -> R,
    ) -> Option<R> {
        scratch.begin_ray(self.triangles.len(), self.polygons.len());
        let c = &mut scratch.stats;
        count!(COUNT, c.rays += 1);
        let mut walked = Stats::default();
        let records = Records {
            triangles: scratch.triangles.for_ray(),
            polygons: scratch.polygons.for_ray(),
            stats: &mut scratch.stats,
        };
        let result = match &self.voxels {
            Voxels::Uniform(u) => {
                let walk = u.walk(ray)?;
                let query = Query::new(
                    &self.triangles,
                    &self.polygons,
                    u.refs(),
                    u.spec().bounds(),
                    ray,
                    walk.span(),
                    records,
                );
                let mut collect = make(query);
                u.trace(walk, &mut collect, &mut walked);
                if COUNT {
                    *collect.stats() += walked;
                }
                finish(collect)
            }
            Voxels::Nested(n) => {
                let walk = n.walk(ray)?;
                let query = Query::new(
                    &self.triangles,
                    &self.polygons,
                    n.refs(),
                    n.spec().bounds(),
                    ray,
                    walk.span(),
                    records,
                );
                let mut collect = make(query);
                n.trace(walk, ray, &mut collect, &mut walked);
                if COUNT {
                    *collect.stats() += walked;
                }
                finish(collect)
            }
        };
        Some(result)
    }

    /// Serialises the grid (see [`Grid::from_bytes`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        crate::bytes::write(self)
    }

    /// Reads a grid written by [`Grid::to_bytes`], on any target. Malformed
    /// bytes give an error, never a panic; a grid that would need more than
    /// [`crate::DEFAULT_LOAD_LIMIT`] bytes is refused (see
    /// [`Grid::from_bytes_with_limit`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Grid, GridError> {
        crate::bytes::read(bytes, crate::bytes::DEFAULT_LOAD_LIMIT)
    }

    /// Whether `bytes` start as [`Grid::to_bytes`] output does (its magic
    /// number): for telling a baked grid file from a model file by its
    /// contents, before reading it whole with [`Grid::from_bytes`].
    pub fn is_grid_bytes(bytes: &[u8]) -> bool {
        crate::bytes::has_magic(bytes)
    }

    /// [`Grid::from_bytes`] with a memory limit in bytes.
    pub fn from_bytes_with_limit(bytes: &[u8], limit: u64) -> Result<Grid, GridError> {
        crate::bytes::read(bytes, limit)
    }
}

/// What every grid checks of its primitives: fewer than 2^31, every vertex
/// finite and in the closed box of `spec` (a grid traces nothing outside
/// its box, so a primitive poking out would be missed there without a
/// word; issue 19). Branch-free passes; the culprit is searched for only
/// when there is one.
pub(crate) fn check_primitives(
    spec: &GridSpec,
    triangles: &[[Vec3; 3]],
    polygons: &[Polygon],
) -> Result<(), GridError> {
    let primitives = triangles.len() as u64 + polygons.len() as u64;
    if primitives >= u64::from(crate::refs::POLYGON_REF) {
        return Err(GridError::TooLarge {
            what: "primitives",
            count: primitives,
        });
    }
    // One branch-free pass (millions of vertices); the search for the
    // culprit runs only when there is one.
    let finite = triangles.iter().fold(true, |ok, t| {
        ok & t[0].is_finite() & t[1].is_finite() & t[2].is_finite()
    });
    if !finite {
        for (i, t) in triangles.iter().enumerate() {
            if let Some(v) = t.iter().find(|v| !v.is_finite()) {
                return Err(GridError::NonFiniteVertex {
                    primitive: i,
                    vertex: v.to_array(),
                });
            }
        }
    }

    let (lo, hi) = (spec.bounds().min(), spec.bounds().max());
    let inside = |v: &Vec3| v.cmpge(lo).all() & v.cmple(hi).all();
    let all = triangles.iter().fold(true, |ok, t| {
        ok & inside(&t[0]) & inside(&t[1]) & inside(&t[2])
    }) && polygons.iter().all(|p| p.vertices().iter().all(inside));
    if all {
        return Ok(());
    }
    let vertices = triangles
        .iter()
        .map(|t| &t[..])
        .chain(polygons.iter().map(Polygon::vertices));
    for (primitive, vs) in vertices.enumerate() {
        if let Some(v) = vs.iter().find(|v| !inside(v)) {
            return Err(GridError::OutsideBox {
                primitive,
                vertex: v.to_array(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lists::NestedLists;
    use crate::overlap::triangle_box_overlap;
    use crate::scratch::Scratch;
    use crate::spec::Aabb;
    use crate::triangle::{self, ShearedRay};
    use alloc::vec;
    use core::ops::ControlFlow;
    use glam::Vec3;
    use proptest::prelude::*;

    /// The slowest correct builder: every primitive against every voxel.
    fn brute_lists(spec: &GridSpec, tris: &[[Vec3; 3]], polys: &[Polygon]) -> VoxelLists {
        let (mut cells, mut offsets, mut refs) = (vec![], vec![0], vec![]);
        for p in 0..spec.voxel_count() {
            let (lo, hi) = spec.overlap_box(spec.voxel_of(p));
            let before = refs.len();
            for (i, t) in tris.iter().enumerate() {
                if !triangle::is_degenerate(t) && triangle_box_overlap(t, lo, hi) {
                    refs.push(i as u32);
                }
            }
            for (i, q) in polys.iter().enumerate() {
                if q.cell_record(lo, hi).is_some() {
                    refs.push((tris.len() + i) as u32);
                }
            }
            if refs.len() > before {
                cells.push(p as u32);
                offsets.push(refs.len() as u32);
            }
        }
        VoxelLists::new(cells, offsets, refs).unwrap()
    }

    /// Closest hit by testing every primitive.
    fn brute_closest(tris: &[[Vec3; 3]], polys: &[Polygon], ray: &Ray) -> Option<(f32, u32)> {
        let sheared = ShearedRay::new(ray.origin(), ray.direction());
        let mut best: Option<(f32, u32)> = None;
        for (i, t) in tris.iter().enumerate() {
            let tmax = best.map_or(ray.tmax(), |b| b.0);
            if let Some(h) = triangle::intersect(&sheared, t, ray.tmin(), tmax)
                && best.is_none_or(|b| h.t < b.0)
            {
                best = Some((h.t, i as u32));
            }
        }
        for (i, q) in polys.iter().enumerate() {
            if let Some(h) = q.plane_hit(ray.origin(), ray.direction(), ray.tmin(), ray.tmax())
                && q.contains(h.p)
                && best.is_none_or(|b| h.t < b.0)
            {
                best = Some((h.t, (tris.len() + i) as u32));
            }
        }
        best
    }

    fn v3() -> impl Strategy<Value = Vec3> {
        (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    fn triangle_strategy() -> impl Strategy<Value = [Vec3; 3]> {
        (v3(), v3(), v3(), 0.02f32..0.6).prop_map(|(c, a, b, s)| {
            let e1 = (a - Vec3::splat(0.5)) * s;
            let e2 = (b - Vec3::splat(0.5)) * s;
            [c, c + e1, c + e2]
        })
    }

    /// A planar polygon: a star-shaped (often concave) loop in a random plane.
    fn polygon_strategy() -> impl Strategy<Value = Vec<Vec3>> {
        (
            v3(),
            v3(),
            proptest::collection::vec(0.3f32..1.0, 3..9),
            0.05f32..0.4,
        )
            .prop_map(|(c, n, radii, s)| {
                let n = (n - Vec3::splat(0.5)).try_normalize().unwrap_or(Vec3::Z);
                let u = n.any_orthonormal_vector();
                let w = n.cross(u);
                let k = radii.len();
                radii
                    .iter()
                    .enumerate()
                    .map(|(i, &r)| {
                        let a = i as f32 / k as f32 * core::f32::consts::TAU;
                        c + (u * libm::cosf(a) + w * libm::sinf(a)) * r * s
                    })
                    .collect()
            })
    }

    /// Origin, a random target, which primitive to aim at instead (if any)
    /// and where on it, an axis mask, tmin and tmax.
    type RaySeed = (Vec3, Vec3, Option<(usize, f32, f32)>, u8, f32, f32);

    fn ray_strategy() -> impl Strategy<Value = RaySeed> {
        (
            (-0.5f32..1.5, -0.5f32..1.5, -0.5f32..1.5).prop_map(|(x, y, z)| Vec3::new(x, y, z)),
            v3(),
            proptest::option::weighted(0.75, (0usize..1000, 0.0f32..1.0, 0.0f32..1.0)),
            prop_oneof![3 => Just(0u8), 1 => 0u8..8],
            prop_oneof![3 => Just(0.0f32), 1 => 0.0f32..0.5],
            prop_oneof![3 => Just(f32::INFINITY), 1 => 0.2f32..2.0],
        )
    }

    fn make_ray(
        (o, target, aim, axis_mask, tmin, tmax): RaySeed,
        tris: &[[Vec3; 3]],
        polys: &[Polygon],
    ) -> Option<Ray> {
        let n = tris.len() + polys.len();
        let target = match aim {
            Some((i, a, b)) if n > 0 => {
                let (p, q, r) = if i % n < tris.len() {
                    let t = tris[i % n];
                    (t[0], t[1], t[2])
                } else {
                    let v = polys[i % n - tris.len()].vertices();
                    (v[0], v[1 + i % (v.len() - 1)], v[(2 + i) % v.len()])
                };
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                p + (q - p) * a + (r - p) * b
            }
            _ => target,
        };
        let mut d = target - o;
        // Zero some components now and then: axis-parallel rays.
        for a in 0..3 {
            if axis_mask & (1 << a) != 0 && axis_mask != 7 {
                d[a] = 0.0;
            }
        }
        Ray::new(o, d, tmin, tmax).ok()
    }

    /// The uniform grid's lists in builder form.
    fn uniform_lists(grid: &Grid) -> VoxelLists {
        match grid.voxels() {
            Voxels::Uniform(u) => u.voxel_lists(grid.triangles().len()),
            Voxels::Nested(_) => panic!("not a uniform grid"),
        }
    }

    /// The slowest correct nested builder: every primitive against every
    /// top voxel, then against every sub-voxel of the voxels it touches;
    /// voxel `p` is cut as `log2(p)` says.
    fn brute_nested(
        spec: &GridSpec,
        tris: &[[Vec3; 3]],
        polys: &[Polygon],
        log2: impl Fn(usize) -> [u8; 3],
    ) -> NestedLists {
        let touches = |id: usize, lo, hi| {
            if id < tris.len() {
                !triangle::is_degenerate(&tris[id]) && triangle_box_overlap(&tris[id], lo, hi)
            } else {
                polys[id - tris.len()].cell_record(lo, hi).is_some()
            }
        };
        let all = tris.len() + polys.len();
        let (mut cells, mut subs, mut offsets, mut refs) = (vec![], vec![], vec![0], vec![]);
        for p in 0..spec.voxel_count() {
            let voxel = spec.voxel_of(p);
            let (lo, hi) = spec.overlap_box(voxel);
            let here: Vec<usize> = (0..all).filter(|&id| touches(id, lo, hi)).collect();
            if here.is_empty() {
                continue;
            }
            let l = log2(p);
            let grid = spec.subgrid(voxel, l).unwrap();
            cells.push(p as u32);
            subs.push(l);
            for k in 0..grid.cell_count() {
                let (slo, shi) = grid.overlap_box(grid.cell_of(k));
                refs.extend(
                    here.iter()
                        .filter(|&&id| touches(id, slo, shi))
                        .map(|&id| id as u32),
                );
                offsets.push(refs.len() as u32);
            }
        }
        NestedLists::new(cells, subs, offsets, refs).unwrap()
    }

    /// A subdivision per voxel drawn from `seed`: often none, up to 8 per axis.
    fn random_log2(seed: u64) -> impl Fn(usize) -> [u8; 3] {
        move |p| {
            let h = (p as u64 ^ seed).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
            if h.is_multiple_of(3) {
                [0; 3]
            } else {
                [(h % 4) as u8, (h / 4 % 4) as u8, (h / 16 % 3) as u8]
            }
        }
    }

    fn scene(
        tris: Vec<[Vec3; 3]>,
        polys: Vec<Vec<Vec3>>,
        res: [u32; 3],
        layout: Layout,
    ) -> (Grid, Vec<[Vec3; 3]>, Vec<Polygon>) {
        let polys: Vec<Polygon> = polys
            .into_iter()
            .enumerate()
            .filter_map(|(i, v)| Polygon::new(i, v).ok())
            .collect();
        // The box must hold every primitive (a grid covers only its box):
        // triangles lie in [0, 1]³, polygons within 0.4 of a centre there.
        let spec =
            GridSpec::new(Aabb::new(Vec3::splat(-0.5), Vec3::splat(1.5)).unwrap(), res).unwrap();
        let lists = brute_lists(&spec, &tris, &polys);
        let grid = Grid::new(spec, tris.clone(), polys.clone(), lists, layout).unwrap();
        (grid, tris, polys)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// closest_hit equals brute force; any_hit agrees with it; the hashed
        /// and dense layouts and a serialise round trip give identical hits.
        #[test]
        fn closest_hit_equals_brute_force(
            tris in proptest::collection::vec(triangle_strategy(), 0..40),
            polys in proptest::collection::vec(polygon_strategy(), 0..8),
            res in (1u32..12, 1u32..12, 1u32..12),
            rays in proptest::collection::vec(ray_strategy(), 64),
        ) {
            let res = [res.0, res.1, res.2];
            let (grid, tris, polys) = scene(tris, polys, res, Layout::Hashed);
            grid.validate().unwrap();
            let dense = Grid::new(*grid.spec(), tris.clone(), polys.clone(), uniform_lists(&grid), Layout::Dense).unwrap();
            dense.validate().unwrap();
            let bytes = grid.to_bytes();
            let loaded = Grid::from_bytes(&bytes).unwrap();
            prop_assert_eq!(loaded.to_bytes(), bytes);
            let f32_grid = grid.clone().with_f32_setup(true);
            prop_assert!(f32_grid.f32_setup() && !grid.f32_setup());
            let mut s = Scratch::new();
            for r in rays {
                let Some(ray) = make_ray(r, &tris, &polys) else { continue };
                let want = brute_closest(&tris, &polys, &ray);
                let got = grid.closest_hit(&ray, &mut s);
                match (want, got) {
                    (None, None) => {}
                    (Some((t, id)), Some(h)) => {
                        // Ties (shared edges, coincident faces) may pick either primitive.
                        prop_assert!(h.t == t || (h.t - t).abs() <= 1e-6 * t.abs().max(1.0),
                            "t {} vs brute {} (prim {} vs {})", h.t, t, h.primitive, id);
                    }
                    (w, g) => prop_assert!(false, "brute {:?} grid {:?} ray {:?}", w, g, ray),
                }
                prop_assert_eq!(grid.any_hit(&ray, &mut s), want.is_some());
                prop_assert_eq!(dense.closest_hit(&ray, &mut s), got);
                prop_assert_eq!(loaded.closest_hit(&ray, &mut s), got);
                // The opt-in f32 set-up (these grids are small enough for
                // it, and the rays start within its limit): the same t, and
                // the same primitive unless two are hit at that t.
                let small = f32_grid.closest_hit(&ray, &mut s);
                prop_assert_eq!(small.map(|h| h.t), got.map(|h| h.t), "f32 set-up, ray {:?}", ray);
                prop_assert_eq!(f32_grid.any_hit(&ray, &mut s), want.is_some());
            }
        }

        /// A nested grid with a random subdivision per voxel: closest_hit
        /// equals brute force (and the uniform grid's t), any_hit agrees,
        /// validation passes, the bytes round-trip, and the diagnostic walk
        /// visits contiguous spans of boxes the ray passes through.
        #[test]
        fn nested_closest_hit_equals_brute_force(
            tris in proptest::collection::vec(triangle_strategy(), 0..40),
            polys in proptest::collection::vec(polygon_strategy(), 0..6),
            res in (1u32..6, 1u32..6, 1u32..6),
            seed in any::<u64>(),
            rays in proptest::collection::vec(ray_strategy(), 48),
        ) {
            let res = [res.0, res.1, res.2];
            let (uniform, tris, polys) = scene(tris, polys, res, Layout::Hashed);
            let spec = *uniform.spec();
            let lists = brute_nested(&spec, &tris, &polys, random_log2(seed));
            let grid = Grid::new_nested(spec, tris.clone(), polys.clone(), lists).unwrap();
            prop_assert_eq!(grid.structure(), Structure::Nested);
            let f32_grid = grid.clone().with_f32_setup(true);
            prop_assert!(f32_grid.f32_setup());
            grid.validate().unwrap();
            let bytes = grid.to_bytes();
            let loaded = Grid::from_bytes(&bytes).unwrap();
            prop_assert_eq!(loaded.to_bytes(), bytes);
            let mut s = Scratch::new();
            for r in rays {
                let Some(ray) = make_ray(r, &tris, &polys) else { continue };
                let want = brute_closest(&tris, &polys, &ray);
                let got = grid.closest_hit(&ray, &mut s);
                match (want, got) {
                    (None, None) => {}
                    (Some((t, _)), Some(h)) => {
                        prop_assert!(h.t == t || (h.t - t).abs() <= 1e-6 * t.abs().max(1.0),
                            "t {} vs brute {}", h.t, t);
                    }
                    (w, g) => prop_assert!(false, "brute {:?} nested {:?} ray {:?}", w, g, ray),
                }
                prop_assert_eq!(got.map(|h| h.t), uniform.closest_hit(&ray, &mut s).map(|h| h.t));
                prop_assert_eq!(grid.any_hit(&ray, &mut s), want.is_some());
                prop_assert_eq!(loaded.closest_hit(&ray, &mut s), got);
                // The top level set up in f32: the same t.
                prop_assert_eq!(f32_grid.closest_hit(&ray, &mut s).map(|h| h.t), got.map(|h| h.t));
                // The walk: contiguous spans, each box holding the ray's
                // middle point of its span (to rounding).
                let mut last: Option<f32> = None;
                let mut ok = true;
                grid.walk(&ray, |v| {
                    if let Some(t) = last {
                        ok &= (v.t_enter - t).abs() <= 1e-4 * t.abs().max(1.0);
                    }
                    last = Some(v.t_exit);
                    let tm = 0.5 * (v.t_enter + v.t_exit);
                    if tm.is_finite() && v.t_exit - v.t_enter > 1e-3 {
                        let q = ray.origin() + ray.direction() * tm;
                        let slack = (v.max - v.min) * 1e-3 + Vec3::splat(1e-5);
                        ok &= q.cmpge(v.min - slack).all() && q.cmple(v.max + slack).all();
                    }
                    ControlFlow::Continue(())
                });
                prop_assert!(ok, "walk of {:?}", ray);
            }
        }

        /// The lane tests' two widths (`simd`) give the same answers bit
        /// for bit, packets (whose lanes hold the rays) and single rays
        /// (four lanes on every CPU: they must not depend on the scratch's
        /// width either), on uniform and nested grids whose voxels list many
        /// triangles. Where the CPU lacks AVX2 (or the build has
        /// `baseline-lanes`), both scratches take four lanes and this checks
        /// nothing new.
        #[test]
        fn lane_widths_agree(
            tris in proptest::collection::vec(triangle_strategy(), 0..160),
            res in (1u32..4, 1u32..4, 1u32..4),
            seed in any::<u64>(),
            rays in proptest::collection::vec(ray_strategy(), 64),
            eye in v3(),
        ) {
            let res = [res.0, res.1, res.2];
            let (uniform, tris, polys) = scene(tris, vec![], res, Layout::Hashed);
            let spec = *uniform.spec();
            let nested = Grid::new_nested(spec, tris.clone(), polys.clone(),
                brute_nested(&spec, &tris, &polys, random_log2(seed))).unwrap();
            let (mut four, mut eight) = (Scratch::new(), Scratch::new());
            prop_assert!(four.set_lanes(crate::Lanes::Four));
            prop_assert_eq!(eight.set_lanes(crate::Lanes::Eight), crate::Lanes::Eight.is_supported());
            // Random rays one at a time, and a camera's coherent rays (one
            // origin, directions on a small grid) as packets.
            let single: Vec<Ray> = rays.into_iter().filter_map(|r| make_ray(r, &tris, &polys)).collect();
            let camera: Vec<Ray> = (0..64).filter_map(|i| {
                let target = Vec3::new(0.2 + 0.6 * (i % 8) as f32 / 8.0, 0.2 + 0.6 * (i / 8) as f32 / 8.0, 0.5);
                Ray::from_origin(eye - Vec3::new(0.0, 0.0, 1.5), target - eye + Vec3::new(0.0, 0.0, 1.5)).ok()
            }).collect();
            for grid in [&uniform, &nested] {
                for ray in &single {
                    prop_assert_eq!(grid.closest_hit(ray, &mut four), grid.closest_hit(ray, &mut eight));
                    prop_assert_eq!(grid.any_hit(ray, &mut four), grid.any_hit(ray, &mut eight));
                }
                for rays in [&single, &camera] {
                    let mut hits = [vec![None; rays.len()], vec![None; rays.len()]];
                    grid.closest_hits(rays, &mut hits[0], &mut four);
                    grid.closest_hits(rays, &mut hits[1], &mut eight);
                    prop_assert_eq!(&hits[0], &hits[1]);
                    let mut any = [vec![false; rays.len()], vec![false; rays.len()]];
                    grid.any_hits(rays, &mut any[0], &mut four);
                    grid.any_hits(rays, &mut any[1], &mut eight);
                    prop_assert_eq!(&any[0], &any[1]);
                }
            }
        }

        /// Rays in the plane of a triangle (grazing) and along its edges.
        #[test]
        fn grazing_rays(
            tris in proptest::collection::vec(triangle_strategy(), 1..20),
            pick in 0usize..20, a in 0.0f32..1.0, b in 0.0f32..1.0,
            res in 1u32..10,
        ) {
            let (grid, tris, polys) = scene(tris, vec![], [res; 3], Layout::Hashed);
            let t = tris[pick % tris.len()];
            let o = t[0] + (t[1] - t[0]) * 2.0 * (a - 0.5) * 4.0;
            let target = t[0] + (t[1] - t[0]) * b + (t[2] - t[0]) * (1.0 - b) * 0.5;
            let Ok(ray) = Ray::from_origin(o, target - o) else { return Ok(()) };
            let want = brute_closest(&tris, &polys, &ray);
            let got = grid.closest_hit(&ray, &mut Scratch::new());
            prop_assert_eq!(want.map(|w| w.0), got.map(|g| g.t));
        }

        /// Bad bytes give an error, never a panic.
        #[test]
        fn corrupted_bytes_are_rejected(
            tris in proptest::collection::vec(triangle_strategy(), 1..10),
            cut in 0usize..10_000, flip in 0usize..10_000, bit in 0u8..8,
        ) {
            let (grid, _, _) = scene(tris, vec![], [3, 3, 3], Layout::Dense);
            let bytes = grid.to_bytes();
            prop_assert!(Grid::from_bytes(&bytes[..cut % bytes.len()]).is_err());
            let mut bad = bytes.clone();
            bad[flip % bytes.len()] ^= 1 << bit;
            prop_assert!(Grid::from_bytes(&bad).is_err());
        }
    }

    #[test]
    fn validate_catches_wrong_lists() {
        let tri = [
            Vec3::new(0.1, 0.1, 0.1),
            Vec3::new(0.2, 0.1, 0.1),
            Vec3::new(0.1, 0.2, 0.1),
        ];
        let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), 4).unwrap();
        let good = brute_lists(&spec, &[tri], &[]);
        Grid::new(spec, vec![tri], vec![], good.clone(), Layout::Hashed)
            .unwrap()
            .validate()
            .unwrap();
        // Listed in a far voxel too.
        let extra = VoxelLists::new(vec![good.cells()[0], 63], vec![0, 1, 2], vec![0, 0]).unwrap();
        let err = Grid::new(spec, vec![tri], vec![], extra, Layout::Hashed)
            .unwrap()
            .validate();
        assert!(
            matches!(err, Err(GridError::ListMismatch { listed: true, .. })),
            "{err:?}"
        );
        // Missing entirely.
        let err = Grid::new(spec, vec![tri], vec![], VoxelLists::empty(), Layout::Dense)
            .unwrap()
            .validate();
        assert!(
            matches!(err, Err(GridError::ListMismatch { listed: false, .. })),
            "{err:?}"
        );
        // Voxels and primitives out of range are caught at construction
        // (the lists' own structure is checked by `VoxelLists::new`).
        for (cells, refs) in [(vec![64], vec![0]), (vec![0], vec![1])] {
            let lists = VoxelLists::new(cells, vec![0, 1], refs).unwrap();
            assert!(
                matches!(
                    Grid::new(spec, vec![tri], vec![], lists.clone(), Layout::Hashed),
                    Err(GridError::BadVoxelLists { .. })
                ),
                "{lists:?}"
            );
        }
        let nan = [Vec3::NAN, Vec3::X, Vec3::Y];
        assert!(matches!(
            Grid::new(spec, vec![nan], vec![], VoxelLists::empty(), Layout::Hashed),
            Err(GridError::NonFiniteVertex { .. })
        ));
        // A triangle poking out of the box is refused: the grid would miss
        // it where it lies outside (issue 19).
        let outside = [
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::new(1.5, 0.5, 0.5),
            Vec3::new(0.5, 0.6, 0.5),
        ];
        assert!(matches!(
            Grid::new(spec, vec![outside], vec![], VoxelLists::empty(), Layout::Hashed),
            Err(GridError::OutsideBox { primitive: 0, vertex }) if vertex == [1.5, 0.5, 0.5]
        ));
    }

    #[test]
    fn empty_grid_and_mailbox_wrap() {
        let (grid, tris, _) = scene(vec![], vec![], [1, 1, 1], Layout::Hashed);
        assert!(tris.is_empty());
        let ray = Ray::from_origin(Vec3::splat(-1.0), Vec3::ONE).unwrap();
        let mut s = Scratch::new();
        assert_eq!(grid.closest_hit(&ray, &mut s), None);
        assert!(!grid.any_hit(&ray, &mut s));

        // A big triangle spanning many voxels, traced across a signature wrap.
        let big = [
            Vec3::new(-0.2, -0.2, 0.5),
            Vec3::new(1.2, -0.2, 0.5),
            Vec3::new(-0.2, 1.2, 0.6),
        ];
        let (grid, _, _) = scene(vec![big], vec![], [8, 8, 8], Layout::Hashed);
        let ray = Ray::from_origin(Vec3::new(0.3, 0.3, -1.0), Vec3::new(0.01, 0.02, 1.0)).unwrap();
        let want = grid.closest_hit(&ray, &mut s);
        assert!(want.is_some());
        s.triangles.set_signature(u32::MAX - 2);
        for _ in 0..6 {
            assert_eq!(grid.closest_hit(&ray, &mut s), want);
        }
        assert!(s.triangles.signature() < 10);
    }

    /// The counters count exactly the paper's operations.
    #[cfg(feature = "stats")]
    #[test]
    fn counters_are_exact() {
        // An empty 8³ grid, a ray along x through one row: 8 bit tests,
        // 7 next-cell steps, nothing else.
        let (grid, _, _) = scene(vec![], vec![], [8, 8, 8], Layout::Hashed);
        let mut s = Scratch::new();
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.5, 0.5), Vec3::X).unwrap();
        assert_eq!(grid.closest_hit_counted(&ray, &mut s), None);
        let st = s.stats();
        assert_eq!(
            (st.rays, st.bit_tests, st.voxels_stepped, st.hash_lookups),
            (1, 8, 7, 0)
        );

        // A large triangle in the plane y = 0.55, seen edge-on by a ray
        // along x at y = 0.56 near its long edge: every voxel of the row
        // lists it, the ray tests it once and answers the other 7 checks
        // by its signature.
        let big = [
            Vec3::new(-0.5, 0.55, -0.5),
            Vec3::new(1.5, 0.55, -0.5),
            Vec3::new(-0.5, 0.55, 1.5),
        ];
        let (grid, _, _) = scene(vec![big], vec![], [8, 8, 8], Layout::Hashed);
        s.reset_stats();
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.56, -0.4), Vec3::X).unwrap();
        assert_eq!(grid.closest_hit_counted(&ray, &mut s), None);
        let st = s.stats();
        assert_eq!(st.bit_tests, 8);
        assert_eq!(st.hash_lookups, 8);
        assert_eq!((st.initial_tests, st.repeated_checks), (1, 7));

        // A polygon hit in a voxel wholly inside it: no edge test at all.
        let square = vec![
            Vec3::new(-0.25, -0.25, 0.5),
            Vec3::new(1.25, -0.25, 0.5),
            Vec3::new(1.25, 1.25, 0.5),
            Vec3::new(-0.25, 1.25, 0.5),
        ];
        let (grid, _, _) = scene(vec![], vec![square], [8, 8, 8], Layout::Dense);
        s.reset_stats();
        let ray = Ray::from_origin(Vec3::new(0.5, 0.5, -1.0), Vec3::Z).unwrap();
        let hit = grid.closest_hit_counted(&ray, &mut s).unwrap();
        assert!((hit.t - 1.5).abs() < 1e-6);
        assert_eq!(s.stats().edge_tests, 0);
        assert_eq!(s.stats().initial_tests, 1);
        // Near its edge, the voxel there holds one edge: one edge test.
        s.reset_stats();
        let ray = Ray::from_origin(Vec3::new(1.2, 0.5, -1.0), Vec3::Z).unwrap();
        assert!(grid.closest_hit_counted(&ray, &mut s).is_some());
        assert_eq!(s.stats().edge_tests, 1);
        // The same counts from any_hit.
        s.reset_stats();
        assert!(grid.any_hit_counted(&ray, &mut s));
        assert_eq!(s.stats().edge_tests, 1);
    }
}
