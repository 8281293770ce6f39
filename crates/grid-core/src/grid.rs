//! The grid: voxel lists over a [`GridSpec`], and the two queries
//! `closest_hit` and `any_hit` (paper §II, all of it).
//!
//! Invariants (checked by [`Grid::validate`]):
//! - bit `p` of the bit table is set exactly when voxel `p` has a list;
//! - every non-degenerate primitive is listed in every voxel whose overlap
//!   box ([`GridSpec::overlap_box`]) it touches, and in no other; degenerate
//!   triangles are listed nowhere (they can never be hit);
//! - each list is sorted by primitive id, without repeats.
//!
//! Primitive ids: triangles are `0..T` in the order given, polygons follow
//! as `T..T+P`.

use alloc::vec::Vec;
use core::ops::{ControlFlow, Range};

use glam::Vec3;

use crate::bits::BitTable;
use crate::error::GridError;
use crate::fixed::Fixed;
use crate::hash::{DenseIndex, VoxelHash};
use crate::mailbox::Mailbox;
use crate::overlap::triangle_box_overlap;
use crate::polygon::{PlaneHit, Polygon};
use crate::ray::Ray;
use crate::scratch::Scratch;
use crate::spec::GridSpec;
use crate::stats::{Stats, count};
use crate::traverse::{Frame, Visit, Walk};
use crate::triangle::{self, ShearedRay};

/// Marks a reference to a polygon cell record rather than to a triangle.
/// Ids and record numbers are therefore limited to 2^31.
const POLYGON_REF: u32 = 1 << 31;

/// How a non-empty voxel's index finds its list.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Layout {
    /// Bit table plus a hash table of the non-empty voxels (the paper's
    /// scheme): space only for non-empty voxels.
    #[default]
    Hashed,
    /// Bit table plus an offset for every voxel: no hash probe, 4 bytes per
    /// voxel.
    Dense,
}

/// Voxel lists in CSR form, as a builder produces them: list `k` belongs to
/// voxel `cells[k]` (linear index, strictly increasing) and holds the
/// primitive ids `refs[offsets[k]..offsets[k + 1]]` (strictly increasing,
/// never empty). `offsets` has `cells.len() + 1` entries, starting at 0 and
/// ending at `refs.len()`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct VoxelLists {
    /// Linear indices of the non-empty voxels.
    pub cells: Vec<u32>,
    /// Start of each list in `refs`, plus the end.
    pub offsets: Vec<u32>,
    /// Primitive ids.
    pub refs: Vec<u32>,
}

/// A ray's closest intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit point is `origin + t * direction`.
    pub t: f32,
    /// Primitive id (triangles first, then polygons).
    pub primitive: u32,
    /// Barycentric weight of the triangle's second vertex (0 for polygons).
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex (0 for polygons).
    pub v: f32,
}

/// Memory by component, mapping onto equation (13)'s terms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryBytes {
    /// The bit table, one bit per voxel (s_b n³).
    pub bit_table: usize,
    /// The voxel table: the hash table, or the dense per-voxel offsets (s_h R/λ).
    pub hash: usize,
    /// Object references and list offsets, with polygon cell records and
    /// their edge subsets (s_r R).
    pub references: usize,
    /// The primitives themselves (s_o N).
    pub objects: usize,
}

impl MemoryBytes {
    /// Sum of all components.
    pub fn total(&self) -> usize {
        self.bit_table + self.hash + self.references + self.objects
    }
}

/// What a voxel of the walk looked like (see [`Grid::walk`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelVisit {
    /// The voxel (i, j, k).
    pub voxel: [u32; 3],
    /// Ray parameter where the ray enters the voxel.
    pub t_enter: f32,
    /// Ray parameter where it leaves.
    pub t_exit: f32,
    /// Length of the voxel's object list (0 for an empty voxel).
    pub objects: u32,
}

/// One (polygon, voxel) record: a reference point of the plane inside the
/// voxel, whether it is inside the polygon, and the edges touching the voxel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PolygonCell {
    pub(crate) polygon: u32,
    pub(crate) reference: [f32; 2],
    pub(crate) reference_inside: bool,
    pub(crate) edges: (u32, u32),
}

#[derive(Clone, Debug)]
enum Index {
    Hashed { hash: VoxelHash, offsets: Vec<u32> },
    Dense(DenseIndex),
}

/// A uniform grid over triangles and polygons, ready to trace. Immutable:
/// trace it from any number of threads, each with its own [`Scratch`].
#[derive(Clone, Debug)]
pub struct Grid {
    spec: GridSpec,
    frame: Frame,
    layout: Layout,
    bits: BitTable,
    index: Index,
    refs: Vec<u32>,
    triangles: Vec<[Vec3; 3]>,
    polygons: Vec<Polygon>,
    polygon_cells: Vec<PolygonCell>,
    polygon_edges: Vec<u32>,
}

/// Finding a voxel's list, monomorphised per layout.
trait Lists: Copy {
    fn list(self, p: usize) -> Range<usize>;
}

#[derive(Clone, Copy)]
struct HashedLists<'a> {
    hash: &'a VoxelHash,
    offsets: &'a [u32],
}

impl Lists for HashedLists<'_> {
    #[inline]
    fn list(self, p: usize) -> Range<usize> {
        match self.hash.get(p as u32) {
            Some(k) => self.offsets[k as usize] as usize..self.offsets[k as usize + 1] as usize,
            None => 0..0,
        }
    }
}

impl Lists for &DenseIndex {
    #[inline]
    fn list(self, p: usize) -> Range<usize> {
        self.range(p)
    }
}

impl Grid {
    /// Makes a grid from already computed voxel lists (see [`VoxelLists`]).
    /// Checks the lists' structure and that every id and voxel is in range,
    /// and computes the per-voxel edge subsets of the polygons; a polygon
    /// listed in a voxel it does not overlap is an error. Whether triangles
    /// are listed in exactly the right voxels is checked by
    /// [`Grid::validate`], which costs an overlap test per reference.
    pub fn new(
        spec: GridSpec,
        triangles: Vec<[Vec3; 3]>,
        polygons: Vec<Polygon>,
        lists: VoxelLists,
        layout: Layout,
    ) -> Result<Grid, GridError> {
        let primitives = triangles.len() as u64 + polygons.len() as u64;
        if primitives >= u64::from(POLYGON_REF) {
            return Err(GridError::TooLarge {
                what: "primitives",
                count: primitives,
            });
        }
        if lists.refs.len() as u64 >= u64::from(POLYGON_REF) {
            return Err(GridError::TooLarge {
                what: "references",
                count: lists.refs.len() as u64,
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
        check_lists(&lists, spec.voxel_count(), primitives)?;

        let VoxelLists {
            cells,
            offsets,
            mut refs,
        } = lists;
        let mut bits = BitTable::new(spec.voxel_count());
        for &c in &cells {
            bits.set(c as usize);
        }

        // Polygon references become cell records with their edge subsets.
        let first_polygon = triangles.len() as u32;
        let mut polygon_cells = Vec::new();
        let mut polygon_edges = Vec::new();
        for (k, &cell) in cells.iter().enumerate() {
            if polygons.is_empty() {
                break;
            }
            let voxel = spec.voxel_of(cell as usize);
            let (lo, hi) = spec.overlap_box(voxel);
            for r in &mut refs[offsets[k] as usize..offsets[k + 1] as usize] {
                if *r < first_polygon {
                    continue;
                }
                let polygon = *r - first_polygon;
                let record = polygons[polygon as usize].cell_record(lo, hi).ok_or(
                    GridError::ListMismatch {
                        primitive: *r,
                        voxel,
                        listed: true,
                    },
                )?;
                let start = polygon_edges.len() as u32;
                polygon_edges.extend_from_slice(&record.edges);
                if polygon_cells.len() as u64 >= u64::from(POLYGON_REF) {
                    return Err(GridError::TooLarge {
                        what: "polygon cell records",
                        count: polygon_cells.len() as u64,
                    });
                }
                *r = POLYGON_REF | polygon_cells.len() as u32;
                polygon_cells.push(PolygonCell {
                    polygon,
                    reference: record.reference,
                    reference_inside: record.reference_inside,
                    edges: (start, polygon_edges.len() as u32),
                });
            }
        }

        let index = match layout {
            Layout::Hashed => Index::Hashed {
                hash: VoxelHash::new(&cells),
                offsets,
            },
            Layout::Dense => Index::Dense(DenseIndex::new(spec.voxel_count(), &cells, &offsets)),
        };
        Ok(Grid {
            spec,
            frame: Frame::new(&spec),
            layout,
            bits,
            index,
            refs,
            triangles,
            polygons,
            polygon_cells,
            polygon_edges,
        })
    }

    /// The grid's box and resolution.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// The voxel-table layout chosen when the grid was built.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The triangles, by id.
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.triangles
    }

    /// The polygons; polygon `i` has primitive id `triangles().len() + i`.
    pub fn polygons(&self) -> &[Polygon] {
        &self.polygons
    }

    /// Number of non-empty voxels.
    pub fn occupied_voxels(&self) -> usize {
        self.bits.count_ones()
    }

    /// Total number of object references over all voxel lists (the paper's R).
    pub fn references(&self) -> usize {
        self.refs.len()
    }

    /// Memory by component (see [`MemoryBytes`]).
    pub fn memory_bytes(&self) -> MemoryBytes {
        let u32s = core::mem::size_of::<u32>();
        let (hash, offsets) = match &self.index {
            Index::Hashed { hash, offsets } => (hash.memory_bytes(), offsets.len() * u32s),
            Index::Dense(d) => (d.memory_bytes(), 0),
        };
        MemoryBytes {
            bit_table: self.bits.memory_bytes(),
            hash,
            references: self.refs.len() * u32s
                + offsets
                + self.polygon_cells.len() * core::mem::size_of::<PolygonCell>()
                + self.polygon_edges.len() * u32s,
            objects: self.triangles.len() * core::mem::size_of::<[Vec3; 3]>()
                + self
                    .polygons
                    .iter()
                    .map(Polygon::memory_bytes)
                    .sum::<usize>(),
        }
    }

    /// The closest hit along `ray` within `[tmin, tmax]`, or `None`.
    pub fn closest_hit(&self, ray: &Ray, scratch: &mut Scratch) -> Option<Hit> {
        self.closest::<false>(ray, scratch)
    }

    /// Whether anything is hit along `ray` within `[tmin, tmax]` (for shadow
    /// rays): stops at the first hit found, which need not be the closest.
    pub fn any_hit(&self, ray: &Ray, scratch: &mut Scratch) -> bool {
        self.any::<false>(ray, scratch)
    }

    /// [`Grid::closest_hit`], adding the operations it performs to
    /// `scratch`'s [`crate::Stats`].
    #[cfg(feature = "stats")]
    pub fn closest_hit_counted(&self, ray: &Ray, scratch: &mut Scratch) -> Option<Hit> {
        self.closest::<true>(ray, scratch)
    }

    /// [`Grid::any_hit`], adding the operations it performs to `scratch`'s
    /// [`crate::Stats`].
    #[cfg(feature = "stats")]
    pub fn any_hit_counted(&self, ray: &Ray, scratch: &mut Scratch) -> bool {
        self.any::<true>(ray, scratch)
    }

    fn closest<const COUNT: bool>(&self, ray: &Ray, scratch: &mut Scratch) -> Option<Hit> {
        scratch.begin_ray(self.triangles.len(), self.polygons.len());
        let c = &mut scratch.stats;
        count!(COUNT, c.rays += 1);
        let walk = Walk::new(&self.frame, ray)?;
        match &self.index {
            Index::Hashed { hash, offsets } => {
                self.nearest::<_, COUNT>(HashedLists { hash, offsets }, walk, ray, scratch)
            }
            Index::Dense(dense) => self.nearest::<_, COUNT>(dense, walk, ray, scratch),
        }
    }

    fn any<const COUNT: bool>(&self, ray: &Ray, scratch: &mut Scratch) -> bool {
        scratch.begin_ray(self.triangles.len(), self.polygons.len());
        let c = &mut scratch.stats;
        count!(COUNT, c.rays += 1);
        let Some(walk) = Walk::new(&self.frame, ray) else {
            return false;
        };
        match &self.index {
            Index::Hashed { hash, offsets } => {
                self.occluded::<_, COUNT>(HashedLists { hash, offsets }, walk, ray, scratch)
            }
            Index::Dense(dense) => self.occluded::<_, COUNT>(dense, walk, ray, scratch),
        }
    }

    /// Walks the voxels `ray` passes through, in order, empty ones
    /// included, calling `f` for each until it returns `Break` (the paper's
    /// Figure 1: for diagnostics and visualisation, not for speed).
    pub fn walk(&self, ray: &Ray, f: impl FnMut(&VoxelVisit) -> ControlFlow<()>) {
        let Some(walk) = Walk::new(&self.frame, ray) else {
            return;
        };
        let mut v = Diagnostic {
            grid: self,
            walk,
            f,
        };
        walk.run(&self.bits, &mut v, &mut Stats::default());
    }

    fn list(&self, p: usize) -> Range<usize> {
        match &self.index {
            Index::Hashed { hash, offsets } => HashedLists { hash, offsets }.list(p),
            Index::Dense(dense) => dense.list(p),
        }
    }

    fn nearest<L: Lists, const COUNT: bool>(
        &self,
        lists: L,
        walk: Walk,
        ray: &Ray,
        s: &mut Scratch,
    ) -> Option<Hit> {
        let mut v = Nearest::<L, COUNT> {
            q: Query::new(
                self,
                lists,
                walk,
                ray,
                &mut s.triangles,
                &mut s.polygons,
                &mut s.stats,
            ),
            best: None,
            tmax: ray.tmax(),
            best_fixed: Fixed::NEVER,
        };
        let mut walked = Stats::default();
        walk.run(&self.bits, &mut v, &mut walked);
        let best = v.best;
        if COUNT {
            s.stats += walked;
        }
        best
    }

    fn occluded<L: Lists, const COUNT: bool>(
        &self,
        lists: L,
        walk: Walk,
        ray: &Ray,
        s: &mut Scratch,
    ) -> bool {
        let mut v = Occluded::<L, COUNT> {
            q: Query::new(
                self,
                lists,
                walk,
                ray,
                &mut s.triangles,
                &mut s.polygons,
                &mut s.stats,
            ),
            hit: false,
        };
        let mut walked = Stats::default();
        walk.run(&self.bits, &mut v, &mut walked);
        let hit = v.hit;
        if COUNT {
            s.stats += walked;
        }
        hit
    }

    /// Checks every invariant listed in the module docs. Costs an overlap
    /// test for each primitive and each voxel near it.
    pub fn validate(&self) -> Result<(), GridError> {
        // The bit table agrees with the voxel table.
        let occupied = self.bits.count_ones();
        let lists = match &self.index {
            Index::Hashed { hash, offsets } => {
                if hash.len() != occupied || offsets.len() != occupied + 1 {
                    return Err(GridError::BadVoxelLists {
                        reason: "bit table and hash table disagree on the number of voxels",
                        at: occupied as u64,
                    });
                }
                occupied
            }
            Index::Dense(_) => self.spec.voxel_count(),
        };
        let _ = lists;
        for p in 0..self.spec.voxel_count() {
            let listed = !self.list(p).is_empty();
            if listed != self.bits.contains(p) {
                return Err(GridError::BadVoxelLists {
                    reason: "bit table and voxel table disagree about a voxel",
                    at: p as u64,
                });
            }
        }

        // Every primitive is listed exactly where it overlaps: compare the
        // (primitive, voxel) pairs listed with those the overlap tests give.
        let mut listed: Vec<(u32, u32)> = Vec::with_capacity(self.refs.len());
        for p in self.bits.iter_ones() {
            for &r in &self.refs[self.list(p)] {
                listed.push((self.primitive_of(r), p as u32));
            }
        }
        listed.sort_unstable();
        let mut next = 0usize;
        let total = self.triangles.len() + self.polygons.len();
        let mut expected = Vec::new();
        for id in 0..total as u32 {
            expected.clear();
            self.overlapped_voxels(id, &mut expected);
            let start = next;
            while next < listed.len() && listed[next].0 == id {
                next += 1;
            }
            let have = &listed[start..next];
            if let Some(i) = (0..have.len().max(expected.len()))
                .find(|&i| have.get(i).map(|e| e.1) != expected.get(i).copied())
            {
                // The first difference: whichever list has the smaller voxel there.
                let (voxel, is_listed) = match (have.get(i), expected.get(i)) {
                    (Some(h), Some(&e)) if h.1 < e => (h.1, true),
                    (Some(_), Some(&e)) => (e, false),
                    (Some(h), None) => (h.1, true),
                    (None, Some(&e)) => (e, false),
                    (None, None) => (0, false),
                };
                return Err(GridError::ListMismatch {
                    primitive: id,
                    voxel: self.spec.voxel_of(voxel as usize),
                    listed: is_listed,
                });
            }
        }
        Ok(())
    }

    /// The primitive id a reference stands for.
    fn primitive_of(&self, r: u32) -> u32 {
        if r & POLYGON_REF == 0 {
            r
        } else {
            self.triangles.len() as u32 + self.polygon_cells[(r & !POLYGON_REF) as usize].polygon
        }
    }

    /// Linear indices of the voxels primitive `id` should be listed in, ascending.
    fn overlapped_voxels(&self, id: u32, out: &mut Vec<u32>) {
        let t = self.triangles.len();
        let (lo, hi) = if (id as usize) < t {
            let tri = &self.triangles[id as usize];
            if triangle::is_degenerate(tri) {
                return;
            }
            (
                tri[0].min(tri[1]).min(tri[2]),
                tri[0].max(tri[1]).max(tri[2]),
            )
        } else {
            self.polygons[id as usize - t].bounds()
        };
        let [ri, rj, rk] = self.spec.voxel_range(lo, hi);
        for k in rk {
            for j in rj.clone() {
                for i in ri.clone() {
                    let (blo, bhi) = self.spec.overlap_box([i, j, k]);
                    let hit = if (id as usize) < t {
                        triangle_box_overlap(&self.triangles[id as usize], blo, bhi)
                    } else {
                        self.polygons[id as usize - t]
                            .cell_record(blo, bhi)
                            .is_some()
                    };
                    if hit {
                        out.push(self.spec.linear_index([i, j, k]) as u32);
                    }
                }
            }
        }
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

    /// [`Grid::from_bytes`] with a memory limit in bytes.
    pub fn from_bytes_with_limit(bytes: &[u8], limit: u64) -> Result<Grid, GridError> {
        crate::bytes::read(bytes, limit)
    }

    /// The lists in builder form, for serialisation.
    pub(crate) fn voxel_lists(&self) -> VoxelLists {
        let mut lists = VoxelLists {
            cells: Vec::with_capacity(self.bits.count_ones()),
            offsets: Vec::with_capacity(self.bits.count_ones() + 1),
            refs: Vec::with_capacity(self.refs.len()),
        };
        lists.offsets.push(0);
        for p in self.bits.iter_ones() {
            lists.cells.push(p as u32);
            for &r in &self.refs[self.list(p)] {
                lists.refs.push(self.primitive_of(r));
            }
            lists.offsets.push(lists.refs.len() as u32);
        }
        lists
    }
}

/// Structural checks of builder lists.
fn check_lists(l: &VoxelLists, voxels: usize, primitives: u64) -> Result<(), GridError> {
    let bad = |reason, at: usize| {
        Err(GridError::BadVoxelLists {
            reason,
            at: at as u64,
        })
    };
    if l.offsets.len() != l.cells.len() + 1 || l.offsets.first() != Some(&0) {
        return bad(
            "offsets must have one entry per cell plus one, starting at 0",
            0,
        );
    }
    if l.offsets.last().map(|&o| o as usize) != Some(l.refs.len()) {
        return bad(
            "the last offset must equal the number of references",
            l.offsets.len() - 1,
        );
    }
    for (k, w) in l.cells.windows(2).enumerate() {
        if w[0] >= w[1] {
            return bad("cells must be strictly increasing", k + 1);
        }
    }
    if let Some(&c) = l.cells.last()
        && c as usize >= voxels
    {
        return bad("cell index outside the grid", l.cells.len() - 1);
    }
    for k in 0..l.cells.len() {
        let (a, b) = (l.offsets[k] as usize, l.offsets[k + 1] as usize);
        if a >= b || b > l.refs.len() {
            return bad("each list must be non-empty and offsets increasing", k);
        }
        for i in a..b {
            if u64::from(l.refs[i]) >= primitives {
                return bad("primitive id out of range", i);
            }
            if i > a && l.refs[i - 1] >= l.refs[i] {
                return bad("each list must be strictly increasing", i);
            }
        }
    }
    Ok(())
}

/// What both queries share: the grid, the per-ray constants, the
/// mailboxes and the counters.
struct Query<'a, L> {
    grid: &'a Grid,
    lists: L,
    walk: Walk,
    ray: &'a Ray,
    sheared: ShearedRay,
    triangle_box: &'a mut Mailbox<()>,
    polygon_box: &'a mut Mailbox<Option<PlaneHit>>,
    stats: &'a mut Stats,
}

impl<'a, L: Lists> Query<'a, L> {
    fn new(
        grid: &'a Grid,
        lists: L,
        walk: Walk,
        ray: &'a Ray,
        triangle_box: &'a mut Mailbox<()>,
        polygon_box: &'a mut Mailbox<Option<PlaneHit>>,
        stats: &'a mut Stats,
    ) -> Self {
        Query {
            grid,
            lists,
            walk,
            ray,
            sheared: ShearedRay::new(ray.origin(), ray.direction()),
            triangle_box,
            polygon_box,
            stats,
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

    /// The watertight test of triangle `id`.
    #[inline]
    fn triangle(&self, id: u32, tmax: f32) -> Option<Hit> {
        let tri = &self.grid.triangles[id as usize];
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
        let tris = &self.grid.triangles;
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
        next: [Fixed; 3],
        tmax: f32,
    ) -> Option<(Hit, Fixed)> {
        let grid = self.grid;
        let cell = &grid.polygon_cells[record as usize];
        let polygon = &grid.polygons[cell.polygon as usize];
        let ray = self.ray;
        let c = &mut *self.stats;
        let (plane, repeated) = self.polygon_box.check(cell.polygon as usize, || {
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
        let at = self.walk.fixed_within(plane.t)?;
        if at < self.walk.enter_of(next) || at > Walk::exit_of(next) {
            return None;
        }
        let edges = &grid.polygon_edges[cell.edges.0 as usize..cell.edges.1 as usize];
        let (inside, tests) =
            polygon.contains_in_cell(cell.reference, cell.reference_inside, edges, plane.p);
        count!(COUNT, c.edge_tests += tests);
        inside.then_some((
            Hit {
                t: plane.t,
                primitive: grid.triangles.len() as u32 + cell.polygon,
                u: 0.0,
                v: 0.0,
            },
            at,
        ))
    }
}

/// `closest_hit`'s visitor: keeps the nearest hit found so far.
///
/// The paper accepts a hit found in a voxel only when it lies inside that
/// voxel ("any intersections in later voxels will be further from the ray
/// source"). We keep the nearest hit found so far and stop at the first
/// voxel whose far side lies beyond it: the same answer, and a hit found
/// early (an object reaching into a later voxel) need not be looked up again.
struct Nearest<'a, L, const COUNT: bool> {
    q: Query<'a, L>,
    best: Option<Hit>,
    /// The nearest hit's t so far, or the ray's tmax: what a new hit must
    /// not exceed (kept apart from `best` so the loop reads one float).
    tmax: f32,
    best_fixed: Fixed,
}

impl<L: Lists, const COUNT: bool> Nearest<'_, L, COUNT> {
    /// The full test of triangle `id`, keeping a nearer hit.
    #[inline]
    fn consider(&mut self, id: u32) {
        if let Some(h) = self.q.triangle(id, self.tmax) {
            self.best = Some(h);
            self.tmax = h.t;
            self.best_fixed = self.q.walk.fixed_at(h.t);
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

impl<L: Lists, const COUNT: bool> Visit for Nearest<'_, L, COUNT> {
    const ALL_VOXELS: bool = false;
    const COUNT: bool = COUNT;

    #[inline]
    fn voxel(&mut self, p: usize, _: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let c = &mut *self.q.stats;
        count!(COUNT, c.hash_lookups += 1);
        let grid = self.q.grid;
        let exit = Walk::exit_of(next);
        // Fresh triangles are tested four at a time; the candidates, and a
        // remainder of fewer than four, one at a time in list order, so the
        // hits are exactly those of testing the list one by one.
        let mut batch = [0u32; 4];
        let mut len = 0;
        for &r in &grid.refs[self.q.lists.list(p)] {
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
                if let Some((h, at)) = self.q.polygon::<COUNT>(r & !POLYGON_REF, next, self.tmax) {
                    self.best = Some(h);
                    self.tmax = h.t;
                    self.best_fixed = at;
                }
            }
        }
        self.flush(&batch[..len]);
        if self.best_fixed <= exit {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

/// `any_hit`'s visitor: stops at the first hit.
struct Occluded<'a, L, const COUNT: bool> {
    q: Query<'a, L>,
    hit: bool,
}

impl<L: Lists, const COUNT: bool> Visit for Occluded<'_, L, COUNT> {
    const ALL_VOXELS: bool = false;
    const COUNT: bool = COUNT;

    #[inline]
    fn voxel(&mut self, p: usize, _: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let c = &mut *self.q.stats;
        count!(COUNT, c.hash_lookups += 1);
        let grid = self.q.grid;
        let tmax = self.q.ray.tmax();
        // As in `Nearest`: four fresh triangles at a time. The shape of
        // this loop is measured, not just tidy: the same loop with the
        // batch tests moved into helper methods executed the same
        // instructions (callgrind) but traced shadow rays 16–43% slower on
        // the project machine (docs/benchmarks.md, performance log).
        let mut batch = [0u32; 4];
        let mut len = 0;
        for &r in &grid.refs[self.q.lists.list(p)] {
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
                            .polygon::<COUNT>(r & !POLYGON_REF, next, tmax)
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

/// [`Grid::walk`]'s visitor.
struct Diagnostic<'a, F> {
    grid: &'a Grid,
    walk: Walk,
    f: F,
}

impl<F: FnMut(&VoxelVisit) -> ControlFlow<()>> Visit for Diagnostic<'_, F> {
    const ALL_VOXELS: bool = true;
    const COUNT: bool = false;

    fn voxel(&mut self, p: usize, occupied: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let objects = if occupied {
            self.grid.list(p).len() as u32
        } else {
            0
        };
        (self.f)(&VoxelVisit {
            voxel: self.grid.spec.voxel_of(p),
            t_enter: self.walk.t_at(self.walk.enter_of(next)) as f32,
            t_exit: self.walk.t_at(Walk::exit_of(next)) as f32,
            objects,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Aabb;
    use alloc::vec;
    use glam::Vec3;
    use proptest::prelude::*;

    /// The slowest correct builder: every primitive against every voxel.
    fn brute_lists(spec: &GridSpec, tris: &[[Vec3; 3]], polys: &[Polygon]) -> VoxelLists {
        let mut lists = VoxelLists {
            cells: vec![],
            offsets: vec![0],
            refs: vec![],
        };
        for p in 0..spec.voxel_count() {
            let (lo, hi) = spec.overlap_box(spec.voxel_of(p));
            let before = lists.refs.len();
            for (i, t) in tris.iter().enumerate() {
                if !triangle::is_degenerate(t) && triangle_box_overlap(t, lo, hi) {
                    lists.refs.push(i as u32);
                }
            }
            for (i, q) in polys.iter().enumerate() {
                if q.cell_record(lo, hi).is_some() {
                    lists.refs.push((tris.len() + i) as u32);
                }
            }
            if lists.refs.len() > before {
                lists.cells.push(p as u32);
                lists.offsets.push(lists.refs.len() as u32);
            }
        }
        lists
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
            let dense = Grid::new(*grid.spec(), tris.clone(), polys.clone(), grid.voxel_lists(), Layout::Dense).unwrap();
            dense.validate().unwrap();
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
        let extra = VoxelLists {
            cells: vec![good.cells[0], 63],
            offsets: vec![0, 1, 2],
            refs: vec![0, 0],
        };
        let err = Grid::new(spec, vec![tri], vec![], extra, Layout::Hashed)
            .unwrap()
            .validate();
        assert!(
            matches!(err, Err(GridError::ListMismatch { listed: true, .. })),
            "{err:?}"
        );
        // Missing entirely.
        let none = VoxelLists {
            cells: vec![],
            offsets: vec![0],
            refs: vec![],
        };
        let err = Grid::new(spec, vec![tri], vec![], none, Layout::Dense)
            .unwrap()
            .validate();
        assert!(
            matches!(err, Err(GridError::ListMismatch { listed: false, .. })),
            "{err:?}"
        );
        // Structural errors are caught at construction.
        let bad = [
            VoxelLists {
                cells: vec![64],
                offsets: vec![0, 1],
                refs: vec![0],
            },
            VoxelLists {
                cells: vec![0],
                offsets: vec![0, 1],
                refs: vec![1],
            },
            VoxelLists {
                cells: vec![1, 0],
                offsets: vec![0, 1, 2],
                refs: vec![0, 0],
            },
            VoxelLists {
                cells: vec![0],
                offsets: vec![0, 0],
                refs: vec![],
            },
            VoxelLists {
                cells: vec![0],
                offsets: vec![0, 2],
                refs: vec![0, 0],
            },
            VoxelLists {
                cells: vec![0],
                offsets: vec![1],
                refs: vec![0],
            },
        ];
        for l in bad {
            assert!(
                Grid::new(spec, vec![tri], vec![], l.clone(), Layout::Hashed).is_err(),
                "{l:?}"
            );
        }
        let nan = [Vec3::NAN, Vec3::X, Vec3::Y];
        assert!(
            Grid::new(
                spec,
                vec![nan],
                vec![],
                VoxelLists {
                    cells: vec![],
                    offsets: vec![0],
                    refs: vec![]
                },
                Layout::Hashed
            )
            .is_err()
        );
    }

    /// The two grids of issue 19's fuzz finds (`shared/fuzz-finds/`),
    /// built without bytes: one triangle strictly inside a 3×2×1 box whose
    /// z extent is huge next to its upper face (−5877.5 to 1.5e-16, and
    /// −3.9e8 to 6.1e-10). A ray from just below the upper face through
    /// the vertex (0, 0, 0) was clipped away in grid space, where its
    /// origin rounded onto that face; the triangle test alone hits it.
    #[test]
    fn fuzz_finds_tiny_face_beside_a_huge_extent() {
        let f = f32::from_bits;
        let tri = [
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, f(0x3f80_0040), 0.0),
        ];
        for (z_min, z_max) in [(0xc5b7_ac27, 0x2527_c5ac), (0xcdb7_ac27, 0x3027_c5ac)] {
            let min = Vec3::new(f(0xb727_c5ac), f(0xb727_c5ac), f(z_min));
            let max = Vec3::new(f(0x3f80_0054), f(0x3f80_2c54), f(z_max));
            let spec = GridSpec::new(Aabb::new(min, max).unwrap(), [3, 2, 1]).unwrap();
            let lists = brute_lists(&spec, &[tri], &[]);
            assert_eq!(
                lists.cells.len(),
                5,
                "the triangle overlaps five of the six voxels"
            );
            let grid = Grid::new(spec, vec![tri], vec![], lists, Layout::Hashed).unwrap();
            grid.validate().unwrap();
            let mut s = Scratch::new();
            // The fuzz target's rays: between the box's corners, its centre
            // and the triangle's vertices, each starting one length back.
            let mut points = vec![min, max, (min + max) * 0.5];
            points.extend(tri);
            let mut compared = 0;
            for &o in &points {
                for &p in &points {
                    let Ok(ray) = Ray::from_origin(o - (p - o), p - o) else {
                        continue;
                    };
                    let want = crate::intersect_triangle(&ray, &tri).map(|h| h.t);
                    assert_eq!(grid.closest_hit(&ray, &mut s).map(|h| h.t), want, "{ray:?}");
                    assert_eq!(grid.any_hit(&ray, &mut s), want.is_some(), "{ray:?}");
                    compared += 1;
                }
            }
            assert!(compared >= 30);
            // The failing ray itself: from the vertex (0, 0, 0) towards the
            // box's maximum corner, starting one length back (t = 1 there).
            let ray = Ray::from_origin(-max, max).unwrap();
            assert_eq!(grid.closest_hit(&ray, &mut s).map(|h| h.t), Some(1.0));
        }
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
        // along x at y = 0.56: every voxel of the row lists it, the ray
        // tests it once and answers the other 7 checks by its signature.
        let big = [
            Vec3::new(-1.0, 0.55, -1.0),
            Vec3::new(3.0, 0.55, -1.0),
            Vec3::new(-1.0, 0.55, 3.0),
        ];
        let (grid, _, _) = scene(vec![big], vec![], [8, 8, 8], Layout::Hashed);
        s.reset_stats();
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.56, 0.5), Vec3::X).unwrap();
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
