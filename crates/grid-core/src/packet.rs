//! Packets of coherent rays through the grid, after Wald, Ize,
//! Kensler, Knoll & Parker, "Ray tracing animated scenes using coherent
//! grid traversal" (SIGGRAPH 2006): the packet's frustum is walked through
//! the grid slice by slice along the rays' common dominant axis; in each
//! slice the cells the packet's rays cross form a rectangle, and each
//! non-empty cell's list is tested once for the whole packet, against all
//! its active rays side by side in SIMD lanes (`packet_lanes`). One ray
//! signature per packet (paper §II, "Intersection calculations") keeps any
//! ray from testing a triangle twice.
//!
//! # Why every ray gets its single-ray answer
//! Each (ray, triangle) decision is `triangle::intersect`'s, on the ray's
//! own `ShearedRay`: the lane prefilter only clears lanes `intersect` would
//! reject (see `packet_lanes`). What differs from the single-ray walk is
//! which triangles a ray is tested against, and in what order:
//!
//! - The lists are conservative: a triangle is listed in every voxel its
//!   box, grown by [`crate::OVERLAP_MARGIN`] of a cell, overlaps. A ray's
//!   nearest hit point lies in a voxel its own walk visits before it stops
//!   (the walk stops only past its nearest hit so far), so the single-ray
//!   answer is the nearest of *all* the ray's hits, and so is the packet's
//!   as long as the packet tests every triangle listed in the cells the ray
//!   crosses up to its nearest hit. Testing more triangles (cells of the
//!   rectangle the ray does not cross) only finds hits as far or farther.
//! - The rectangle of a slice covers every cell a ray crosses there, its
//!   entry and exit widened by [`CELL_MARGIN`]; a ray is retired after the
//!   slice in which its nearest hit lies, with [`DONE_MARGIN`] to spare.
//! - Equal t: the single-ray walk keeps the last of equally near hits in
//!   its test order, which the packet does not follow. Two hits at the same
//!   t share their hit point, so both triangles are listed in its voxel and
//!   the packet tests both: a ray with a tie is traced again alone.
//! - Rays that miss the box as the packet clips them, and every ray of a
//!   packet that cannot be walked as one (rays with different axis
//!   permutations of the watertight test, so different signs on the
//!   dominant axis; a grid with polygons; a frustum wider than
//!   [`WIDE_CELLS`] top voxels in a slice), are traced alone.
//! - The nested grid: each top voxel of a slice's rectangle that has a
//!   sub-grid is walked in turn the same way, its sub-slices along the
//!   same axis and each sub-slice's rectangle of sub-voxels from the same
//!   frustum (`Packet::sub_grid`); a sub-voxel lists every triangle its
//!   overlap box touches, so the argument above holds with sub-voxels for
//!   cells. Rays still retire only at a top slice's far wall.
//!
//! The property tests below compare both queries with the single-ray path
//! on random scenes and coherent packets, the shared ray sets compare the
//! hit files byte for byte.

use core::cmp::Ordering;

use glam::{DVec3, Vec3};

use crate::grid::{Grid, Voxels};
use crate::nested::Nested;
#[cfg(target_arch = "x86_64")]
use crate::packet_lanes::RayLanes8;
use crate::packet_lanes::{Beam, RayLanes4};
use crate::query::Hit;
use crate::ray::Ray;
use crate::scratch::Scratch;
use crate::simd::Lanes;
use crate::spec::GridSpec;
use crate::traverse::{max, min};
use crate::triangle::{self, ShearedRay, TriHit};
use crate::uniform::Uniform;

/// Rays walked together: a 4×4 tile of a camera's pixels, in four groups
/// of four SIMD lanes.
pub const PACKET_RAYS: usize = 16;

/// Lane groups of a packet.
const GROUPS: usize = PACKET_RAYS / 4;

/// How far (in cells) a ray's entry and exit in a slice are widened before
/// they are rounded to cells: far above the f64 error of the positions,
/// far below the lists' own margin ([`crate::OVERLAP_MARGIN`]).
const CELL_MARGIN: f64 = 1e-6;

/// A ray is retired after a slice only when its nearest hit lies before
/// the slice's far wall by this fraction of the ray's length in the slice
/// (or of its distance, if larger): a hit whose f32 t rounds across the
/// wall keeps its ray walking one slice more.
const DONE_MARGIN: f64 = 1e-3;

/// The relative share of [`DONE_MARGIN`]: many times f32's rounding of t.
const DONE_RELATIVE: f64 = 1e-6;

/// A slice whose rectangle holds more cells than this ends the packet:
/// its rays are no longer coherent, and are traced alone.
const WIDE_CELLS: i64 = 64;

/// A packet is walked only if its frustum is estimated to cover at most
/// this many cells in a slice ([`Frame::narrow`]): beyond that its rays
/// share too few triangles for the walk to pay. Callgrind, query calls,
/// 256² centre crops of the scenes' 1024² cameras (single rays → packets):
/// at 4 cells conference 174.1M → 221.4M, dragon 557.1M → 579.4M; at 2
/// cells bunny 326.6M → 200.9M, dragon → 506.6M, conference → 183.2M (its
/// 4×4-pixel tiles estimate 2.3 cells: they go alone; [`SAMPLE_STRIDE`] skips
/// their tests); at 1.4 cells bunny → 283.2M (most of its packets go alone).
/// On a nested grid the cells are a typical top voxel's sub-voxels
/// ([`Frame::fine`]): counted in top voxels, the dragon's 4×4-pixel packets
/// of a 1024² camera passed and took 12.2k instructions a ray against 5.4k
/// alone (the bunny's 3.6k against 4.0k); counted in sub-voxels, the
/// dragon's go alone (6.1k, the sort for packets included) and so do most
/// of the bunny's (4.0k).
const NARROW_CELLS: f64 = 2.0;

/// [`Grid::closest_hits`] and [`Grid::any_hits`] estimate their rays'
/// coherence from every this-many-th run of [`PACKET_RAYS`] rays.
const SAMPLE_STRIDE: usize = 8;

/// What became of one ray of a packet.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fate {
    /// Still walking.
    Active,
    /// Its answer is known.
    Done,
    /// To be traced alone.
    Alone,
}

/// One ray of a packet: its test constants, its walk along the slices and
/// its nearest hit so far.
#[derive(Clone, Copy, Debug)]
struct Lane {
    sheared: ShearedRay,
    tmin: f32,
    /// The nearest hit's t so far, or tmax: what a new hit must not exceed.
    tmax: f32,
    best: Option<(TriHit, u32)>,
    /// Another hit at exactly the best t was found.
    tie: bool,
    /// Any hit at all (any-hit queries).
    hit: bool,
    fate: Fate,
    /// Origin and direction along the slicing axis, in grid space.
    o: f64,
    c: f64,
    /// The range of the slicing axis's coordinate the ray crosses inside
    /// the box and [tmin, tmax].
    from: f64,
    to: f64,
    /// The two other axes' coordinates (kx's, ky's) as affine functions of
    /// the slicing axis's: `x = offset + slope · a`.
    offset: [f64; 2],
    slope: [f64; 2],
    /// The first and last slices the ray crosses.
    first: i64,
    last: i64,
}

/// A grid's constants for packet walks.
struct Frame {
    min: DVec3,
    max: DVec3,
    inv_cell: DVec3,
    n: [i64; 3],
    strides: [usize; 3],
    /// The cells of the width estimate ([`Frame::narrow`]) per grid cell
    /// and axis: 1 for the uniform grid, a typical top voxel's
    /// sub-voxels across for the nested grid, whose packets test the
    /// lists of sub-voxels.
    fine: [f64; 3],
}

impl Frame {
    fn new(spec: &GridSpec, fine: [f64; 3]) -> Frame {
        let r = spec.resolution();
        Frame {
            min: spec.bounds().min().as_dvec3(),
            max: spec.bounds().max().as_dvec3(),
            inv_cell: DVec3::ONE / spec.cell_size(),
            n: r.map(i64::from),
            strides: spec.strides(),
            fine,
        }
    }

    /// Whether a packet of `rays` (sharing the axes `k`) stays within
    /// [`NARROW_CELLS`] per slice over the grid's whole depth along kz: a
    /// cheap estimate from origins and directions alone (no correctness
    /// rests on it), so that incoherent rays go straight to the
    /// single-ray path without setting up a walk.
    fn narrow(&self, rays: &[Ray], k: [usize; 3]) -> bool {
        let inv = (self.inv_cell * DVec3::from_array(self.fine)).to_array();
        let [kx, ky, ka] = k;
        // One pass over the rays: the ranges of the origin on ka, kx, ky
        // (in cells) and of the slopes of kx and ky against ka.
        let (mut lo, mut hi) = ([f64::INFINITY; 5], [f64::NEG_INFINITY; 5]);
        for r in rays {
            let (o, d) = (r.origin().to_array(), r.direction().to_array());
            let at = |v: &[f32; 3], a: usize| f64::from(v[a]) * inv[a];
            let da = at(&d, ka);
            let x = [
                at(&o, ka),
                at(&o, kx),
                at(&o, ky),
                at(&d, kx) / da,
                at(&d, ky) / da,
            ];
            for n in 0..5 {
                lo[n] = min(lo[n], x[n]);
                hi[n] = max(hi[n], x[n]);
            }
        }
        let depth = self.n[ka] as f64 * self.fine[ka];
        let width = |n: usize| {
            let steep = lo[n + 2].abs().max(hi[n + 2].abs());
            (hi[n] - lo[n]) + (hi[n + 2] - lo[n + 2]) * depth + steep * (hi[0] - lo[0]) + 1.0
        };
        width(1) * width(2) <= NARROW_CELLS
    }

    /// Whether at least half of these runs of rays pass [`Frame::narrow`]
    /// (each with its first ray's axes, as [`Packet::new`] tests it).
    fn mostly_narrow<'r>(&self, runs: impl Iterator<Item = &'r [Ray]>) -> bool {
        let (mut narrow, mut all) = (0usize, 0usize);
        for run in runs {
            if let Some(first) = run.first().filter(|_| run.len() > 1) {
                let k = ShearedRay::new(first.origin(), first.direction())
                    .lane_constants()
                    .3;
                narrow += usize::from(self.narrow(run, k));
                all += 1;
            }
        }
        2 * narrow >= all
    }

    /// Sets `lane` up for `ray`, clipped to the box as the single-ray walk
    /// clips it; `Alone` if it misses (the single-ray query then decides).
    /// Written in place: a lane is a few hundred bytes.
    #[inline]
    fn set_lane(&self, lane: &mut Lane, ray: &Ray, sheared: ShearedRay, k: [usize; 3]) {
        let (oa, da) = (ray.origin().to_array(), ray.direction().to_array());
        let (lo, hi) = (self.min.to_array(), self.max.to_array());
        let (base, inv) = (lo, self.inv_cell.to_array());
        let mut t0 = f64::from(ray.tmin());
        let mut t1 = f64::from(ray.tmax());
        let mut inside = true;
        let (mut o, mut c) = ([0.0; 3], [0.0; 3]);
        for a in 0..3 {
            let (oa, da) = (f64::from(oa[a]), f64::from(da[a]));
            if da == 0.0 {
                inside &= oa >= lo[a] && oa <= hi[a];
            } else {
                let ta = (lo[a] - oa) / da;
                let tb = (hi[a] - oa) / da;
                t0 = max(t0, min(ta, tb));
                t1 = min(t1, max(ta, tb));
            }
            o[a] = (oa - base[a]) * inv[a];
            c[a] = da * inv[a];
        }
        let [kx, ky, ka] = k;
        let top = (self.n[ka] - 1) as f64;
        let slice = |x: f64| min(max(x, 0.0), top) as i64;
        let hits_box = inside && t0 <= t1;
        let (pa0, pa1) = (o[ka] + c[ka] * t0, o[ka] + c[ka] * t1);
        let (first, last) = if hits_box {
            (slice(pa0), slice(pa1))
        } else {
            (0, 0)
        };
        let slope = [c[kx] / c[ka], c[ky] / c[ka]];
        lane.sheared = sheared;
        lane.tmin = ray.tmin();
        lane.tmax = ray.tmax();
        lane.best = None;
        lane.tie = false;
        lane.hit = false;
        lane.fate = if hits_box { Fate::Active } else { Fate::Alone };
        lane.o = o[ka];
        lane.c = c[ka];
        lane.from = min(pa0, pa1);
        lane.to = max(pa0, pa1);
        lane.offset = [o[kx] - slope[0] * o[ka], o[ky] - slope[1] * o[ka]];
        lane.slope = slope;
        lane.first = first;
        lane.last = last;
    }
}

/// A packet's rays: their lanes and what they share. Kept in the caller's
/// [`Scratch`] between calls of the packet queries and refilled in place
/// ([`Packet::load`]): the lanes are kilobytes, which a packet set up anew
/// or returned by value per call would copy (the renderer calls once per
/// tile of 4 × 4 pixels; the copies were the largest item of its profile).
#[derive(Clone, Debug)]
pub(crate) struct PacketLanes {
    lanes: [Lane; PACKET_RAYS],
    /// The lane constants of each group of four rays.
    groups: [RayLanes4; GROUPS],
    /// The lane constants of each half of the packet, eight rays each, on
    /// the AVX2 path ([`Lanes::Eight`]): set by every load on that path.
    #[cfg(target_arch = "x86_64")]
    halves: Option<[RayLanes8; 2]>,
    /// The packet's beam, to cull a triangle for all its rays at once.
    beam: Beam,
    /// The axes kx, ky, kz every ray shares.
    k: [usize; 3],
    /// The rays still walking, a bit each.
    active: u32,
}

/// A packet's walk over one grid: its lanes and what the walk reads.
struct Packet<'a> {
    grid: &'a Grid,
    level: Level<'a>,
    frame: &'a Frame,
    s: alloc::boxed::Box<PacketLanes>,
    /// Eight-lane tests ([`Lanes::Eight`], the scratch's width).
    eight: bool,
}

/// The packet's rays as one frustum in grid space: every ray's kx and ky
/// coordinates, `x = offset + slope · (a − reference)` along the slicing
/// axis's coordinate a, lie within the interval arithmetic of these
/// bounds, and every ray crosses a-coordinates within `[from, to]`.
struct Frustum {
    reference: f64,
    offset: [[f64; 2]; 2],
    slope: [[f64; 2]; 2],
    from: f64,
    to: f64,
}

/// The voxels a packet walks: the paper's uniform grid, or the nested
/// grid, whose top voxels' sub-grids are walked slice by slice in turn.
#[derive(Clone, Copy)]
enum Level<'a> {
    Uniform(&'a Uniform<'static>),
    Nested(&'a Nested<'static>),
}

impl Level<'_> {
    /// [`Frame::fine`] for these voxels.
    fn fine(self) -> [f64; 3] {
        match self {
            Level::Uniform(_) => [1.0; 3],
            Level::Nested(n) => n.typical_subdivision(),
        }
    }
}

impl Frustum {
    /// The range of the frustum's coordinate on kx (`n` = 0) or ky (1),
    /// in top cells and not yet rounded, over the slicing axis's
    /// coordinates `[lo, hi]`: interval arithmetic on `offset + slope · (a
    /// − reference)`.
    #[inline]
    fn across(&self, n: usize, lo: f64, hi: f64) -> (f64, f64) {
        let (d0, d1) = (lo - self.reference, hi - self.reference);
        let [s0, s1] = self.slope[n];
        let corners = [s0 * d0, s0 * d1, s1 * d0, s1 * d1];
        let low = corners.iter().fold(f64::INFINITY, |m, &x| m.min(x));
        let high = corners.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
        (self.offset[n][0] + low, self.offset[n][1] + high)
    }
}

/// The cells `[⌊lo − CELL_MARGIN⌋, ⌊hi + CELL_MARGIN⌋]` of a coordinate
/// range, clamped to `0..=top` first so that the cast is ⌊x⌋.
#[inline]
fn cell_range((lo, hi): (f64, f64), top: f64) -> (i64, i64) {
    let clamp = |x: f64| x.max(0.0).min(top) as i64;
    (clamp(lo - CELL_MARGIN), clamp(hi + CELL_MARGIN))
}

/// The set bits of `mask`, lowest first.
#[inline]
fn bits(mut mask: u32) -> impl Iterator<Item = usize> {
    core::iter::from_fn(move || {
        (mask != 0).then(|| {
            let i = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            i
        })
    })
}

impl<'a> Packet<'a> {
    /// The packet for a call of the packet queries, with the lanes the
    /// scratch keeps (or new ones, on a scratch's first call), to be
    /// [`Packet::load`]ed; [`Packet::finish`] gives them back.
    fn reuse(
        grid: &'a Grid,
        level: Level<'a>,
        frame: &'a Frame,
        scratch: &mut Scratch,
        ray: &Ray,
    ) -> Packet<'a> {
        let s = scratch.packet.take().unwrap_or_else(|| {
            let sheared = ShearedRay::new(ray.origin(), ray.direction());
            let k = sheared.lane_constants().3;
            let mut lane = Lane {
                sheared,
                tmin: 0.0,
                tmax: 0.0,
                best: None,
                tie: false,
                hit: false,
                fate: Fate::Done,
                o: 0.0,
                c: 0.0,
                from: 0.0,
                to: 0.0,
                offset: [0.0; 2],
                slope: [0.0; 2],
                first: 0,
                last: 0,
            };
            frame.set_lane(&mut lane, ray, sheared, k);
            lane.fate = Fate::Done;
            alloc::boxed::Box::new(PacketLanes {
                lanes: [lane; PACKET_RAYS],
                groups: [RayLanes4::new(&[&sheared; 4]); GROUPS],
                #[cfg(target_arch = "x86_64")]
                halves: None,
                beam: Beam::empty(),
                k,
                active: 0,
            })
        });
        Packet {
            grid,
            level,
            frame,
            s,
            eight: scratch.lanes == Lanes::Eight,
        }
    }

    /// Gives the lanes back to the scratch for the next call.
    fn finish(self, scratch: &mut Scratch) {
        scratch.packet = Some(self.s);
    }

    /// Fills the packet with `rays` (at most [`PACKET_RAYS`]); false when
    /// they cannot be walked together (judged too wide, or their axis
    /// permutations differ), and the packet is then to be ignored.
    fn load(&mut self, rays: &[Ray]) -> bool {
        let Some(first) = rays.first() else {
            return false;
        };
        let frame = self.frame;
        // The width estimate first, from the first ray's axes alone: a
        // packet judged wide costs only this before its rays go alone.
        let k = ShearedRay::new(first.origin(), first.direction())
            .lane_constants()
            .3;
        if !frame.narrow(rays, k) {
            return false;
        }
        let (min, max) = (frame.min.as_vec3(), frame.max.as_vec3());
        self.s.k = k;
        self.s.active = 0;
        for i in 0..PACKET_RAYS {
            let r = rays.get(i).unwrap_or(first);
            let sheared = ShearedRay::within(r.origin(), r.direction(), min, max);
            if sheared.lane_constants().3 != k {
                return false;
            }
            let lane = &mut self.s.lanes[i];
            frame.set_lane(lane, r, sheared, k);
            if i >= rays.len() {
                lane.fate = Fate::Done;
            }
            self.s.active |= u32::from(lane.fate == Fate::Active) << i;
        }
        let sheared = |i: usize| &self.s.lanes[i].sheared;
        #[cfg(target_arch = "x86_64")]
        if self.eight {
            // SAFETY: `eight` is set only for a scratch whose lanes are
            // `Lanes::Eight`, which it holds only where
            // `Lanes::is_supported` found AVX2 by CPUID.
            let half = |h: usize| unsafe {
                RayLanes8::new8(&core::array::from_fn(|i| sheared(8 * h + i)))
            };
            self.s.halves = Some([half(0), half(1)]);
        }
        if !self.eight {
            for g in 0..GROUPS {
                self.s.groups[g] =
                    RayLanes4::new(&core::array::from_fn::<_, 4, _>(|i| sheared(4 * g + i)));
            }
        }
        let permuted = |v: Vec3| {
            let a = v.to_array();
            [a[k[0]], a[k[1]], a[k[2]]]
        };
        match Beam::new(
            (0..PACKET_RAYS)
                .map(|i| rays.get(i).unwrap_or(first))
                .map(|r| (permuted(r.origin()), permuted(r.direction()))),
        ) {
            Some(beam) => {
                self.s.beam = beam;
                true
            }
            None => false,
        }
    }

    /// The frustum of the active rays.
    fn frustum(&self) -> Frustum {
        let reference = self.s.lanes[0].o;
        let mut f = Frustum {
            reference,
            offset: [[f64::INFINITY, f64::NEG_INFINITY]; 2],
            slope: [[f64::INFINITY, f64::NEG_INFINITY]; 2],
            from: f64::INFINITY,
            to: f64::NEG_INFINITY,
        };
        for i in bits(self.s.active) {
            let l = &self.s.lanes[i];
            for n in 0..2 {
                let offset = l.offset[n] + l.slope[n] * reference;
                f.offset[n] = [f.offset[n][0].min(offset), f.offset[n][1].max(offset)];
                f.slope[n] = [f.slope[n][0].min(l.slope[n]), f.slope[n][1].max(l.slope[n])];
            }
            f.from = f.from.min(l.from);
            f.to = f.to.max(l.to);
        }
        f
    }

    /// Ray `i`'s walk ends: `fate` is `Done` or `Alone`.
    #[inline]
    fn retire(&mut self, i: usize, fate: Fate) {
        self.s.lanes[i].fate = fate;
        self.s.active &= !(1 << i);
    }

    /// Walks the slices (Wald et al. 2006, §4: the frustum's cells slice
    /// by slice along the dominant axis) until every ray is done, testing
    /// the triangles of each slice's cells against the active rays.
    fn walk<const ANY: bool, const WIDE: bool>(&mut self, scratch: &mut Scratch) {
        let [kb, kc, ka] = self.s.k;
        if self.s.active == 0 {
            return;
        }
        let forward = self.s.lanes[0].c > 0.0;
        let step = if forward { 1 } else { -1 };
        // From the first slice any ray enters to the last any leaves.
        let init = if forward {
            (i64::MAX, i64::MIN)
        } else {
            (i64::MIN, i64::MAX)
        };
        let (mut j, end) = bits(self.s.active)
            .map(|i| (self.s.lanes[i].first, self.s.lanes[i].last))
            .fold(init, |(j, end), (first, last)| {
                if forward {
                    (j.min(first), end.max(last))
                } else {
                    (j.max(first), end.min(last))
                }
            });
        scratch.triangles.begin_ray(self.grid.triangles().len());
        let [top_b, top_c] = [kb, kc].map(|a| (self.frame.n[a] - 1) as f64);
        let f = self.frustum();
        loop {
            // The rectangle of cells the frustum crosses in slice j: its
            // part of the slice along ka, on kx and ky.
            let (wall_lo, wall_hi) = (j as f64, (j + 1) as f64);
            let (lo, hi) = (f.from.max(wall_lo), f.to.min(wall_hi));
            let in_slice = if lo <= hi { self.s.active } else { 0 };
            let (b0, b1) = cell_range(f.across(0, lo, hi), top_b);
            let (c0, c1) = cell_range(f.across(1, lo, hi), top_c);
            if in_slice != 0 {
                if (b1 - b0 + 1) * (c1 - c0 + 1) > WIDE_CELLS {
                    for i in bits(self.s.active) {
                        self.retire(i, Fate::Alone);
                    }
                    return;
                }
                let s = self.frame.strides;
                let base = j as usize * s[ka];
                match self.level {
                    Level::Uniform(u) => {
                        let words = u.bits().words();
                        for cc in c0..=c1 {
                            for bb in b0..=b1 {
                                let p = base + bb as usize * s[kb] + cc as usize * s[kc];
                                if words.contains(p) {
                                    self.cell::<ANY, WIDE>(&u.refs().refs[u.list(p)], scratch);
                                }
                            }
                        }
                    }
                    Level::Nested(n) => {
                        let rect = [(b0, b1), (c0, c1)];
                        self.nested_slice::<ANY, WIDE>(n, j, rect, (lo, hi), &f, scratch);
                    }
                }
                if ANY && self.s.active == 0 {
                    return;
                }
                // Retire the rays that leave the grid in this slice, and
                // those whose nearest hit lies before its far wall.
                let far = if forward { wall_hi } else { wall_lo };
                for i in bits(self.s.active & in_slice) {
                    if j == self.s.lanes[i].last || self.found_before(i, far, forward) {
                        self.retire(i, Fate::Done);
                    }
                }
            }
            if j == end || self.s.active == 0 {
                return;
            }
            j += step;
        }
    }

    /// One non-empty cell: each triangle new to the packet against every
    /// active ray (paper §II, "Intersection calculations", per packet).
    #[inline]
    fn cell<const ANY: bool, const WIDE: bool>(&mut self, refs: &[u32], scratch: &mut Scratch) {
        let triangles = self.grid.triangles();
        let [kx, ky, kz] = self.s.k;
        let mut signatures = scratch.triangles.for_ray();
        for &id in refs {
            if signatures.check(id as usize, || ()).1 {
                continue;
            }
            let tri = &triangles[id as usize];
            let v = tri.map(|p| {
                let a: &[f32; 3] = p.as_ref();
                [a[kx], a[ky], a[kz]]
            });
            if self.s.beam.culls(&v) {
                continue;
            }
            // Which active rays may hit it: the lane tests of every group
            // of the packet's rays first (they do not depend on the hits
            // found), then the full test of each, lowest ray first.
            let mut lanes = self.candidates::<WIDE>(&v) & self.s.active;
            while lanes != 0 {
                let i = lanes.trailing_zeros() as usize;
                lanes &= lanes - 1;
                self.test::<ANY>(i, tri, id);
            }
            if ANY && self.s.active == 0 {
                return;
            }
        }
    }

    /// Bit i set unless ray i certainly misses the triangle with vertices
    /// `v` (on the axes kx, ky, kz): the lane tests of four rays at a time,
    /// or eight on the AVX2 path.
    #[inline]
    fn candidates<const WIDE: bool>(&self, v: &[[f32; 3]; 3]) -> u32 {
        #[cfg(target_arch = "x86_64")]
        if let Some(halves) = self.s.halves.as_ref().filter(|_| WIDE) {
            // SAFETY: `WIDE` walks are made only for a scratch whose lanes
            // are `Lanes::Eight` (`Grid::packets`), which it holds only
            // where `Lanes::is_supported` found AVX2 by CPUID.
            let [a, b] = halves.each_ref().map(|h| unsafe { h.candidates8(v) });
            return a | b << 8;
        }
        let mut mask = 0;
        for (g, group) in self.s.groups.iter().enumerate() {
            mask |= group.candidates(v) << (4 * g);
        }
        mask
    }

    /// Whether ray `i`'s nearest hit so far lies before the wall at
    /// slicing coordinate `far` (its far side in the walk's direction),
    /// with [`DONE_MARGIN`] to spare.
    #[inline]
    fn found_before(&self, i: usize, far: f64, forward: bool) -> bool {
        let l = &self.s.lanes[i];
        l.best.is_some() && {
            let at = l.o + l.c * f64::from(l.tmax);
            let spare = DONE_MARGIN + DONE_RELATIVE * (at - l.o).abs();
            if forward {
                at <= far - spare
            } else {
                at >= far + spare
            }
        }
    }

    /// Slice `j` of a nested grid, whose rectangle of top voxels is `rect`
    /// (on kx and ky) and which the frustum `f` crosses over the slicing
    /// coordinates `range`. Each top voxel with a sub-grid is walked as the
    /// top level is, sub-slice by sub-slice along the slicing axis, each
    /// sub-slice's rectangle of sub-voxels from the same frustum in the
    /// sub-grid's units (`2^l` sub-voxels to a top voxel on an axis of
    /// subdivision `l`), and each non-empty sub-voxel's list tested once
    /// for the packet.
    ///
    /// The top voxels take turns in slabs of the finest subdivision among
    /// them, in the rays' direction: after each slab every triangle listed
    /// where any ray crosses the slice up to the slab's far wall has been
    /// tested, so a ray whose nearest hit lies before that wall is done
    /// (the module doc's argument, with slabs for slices) and the packet
    /// stops testing triangles behind its hits.
    fn nested_slice<const ANY: bool, const WIDE: bool>(
        &mut self,
        n: &'a Nested<'static>,
        j: i64,
        [(b0, b1), (c0, c1)]: [(i64, i64); 2],
        range: (f64, f64),
        f: &Frustum,
        scratch: &mut Scratch,
    ) {
        let [kb, kc, ka] = self.s.k;
        let s = self.frame.strides;
        let base = j as usize * s[ka];
        let words = n.bits().words();
        // The rectangle's top voxels with a sub-grid (at most WIDE_CELLS):
        // index, coordinates on kx and ky, subdivision along the slicing
        // axis, and the last sub-slice walked.
        let mut cells = [(0usize, 0i64, 0i64, 0u8, -1i64); WIDE_CELLS as usize];
        let mut count = 0;
        let mut finest = 0u8;
        for cc in c0..=c1 {
            for bb in b0..=b1 {
                let p = base + bb as usize * s[kb] + cc as usize * s[kc];
                if words.contains(p) && count < cells.len() {
                    if n.top(p).pad != 0 {
                        // A child grid: the packet's rays go alone
                        // (correct and simple; packets could walk it).
                        for i in bits(self.s.active) {
                            self.retire(i, Fate::Alone);
                        }
                        return;
                    }
                    let la = n.top(p).log2[ka];
                    cells[count] = (p, bb, cc, la, -1);
                    count += 1;
                    finest = finest.max(la);
                }
            }
        }
        let cells = &mut cells[..count];
        if cells.is_empty() {
            return;
        }
        let slabs = f64::from(1u32 << finest);
        let (lo, hi) = range;
        let (first, last) = cell_range(
            ((lo - j as f64) * slabs, (hi - j as f64) * slabs),
            slabs - 1.0,
        );
        let forward = self.s.lanes[0].c > 0.0;
        for k in 0..=last - first {
            let slab = if forward { first + k } else { last - k };
            for c in cells.iter_mut() {
                // The sub-slice of this voxel that holds the slab: each is
                // walked once, at the first of its slabs.
                let js = slab >> (finest - c.3);
                if js != c.4 {
                    c.4 = js;
                    self.sub_slice::<ANY, WIDE>(n, c.0, [c.1, c.2, j], js, range, f, scratch);
                    if ANY && self.s.active == 0 {
                        return;
                    }
                }
            }
            let far = j as f64 + (if forward { slab + 1 } else { slab }) as f64 / slabs;
            for i in bits(self.s.active) {
                if self.found_before(i, far, forward) {
                    self.retire(i, Fate::Done);
                }
            }
            if self.s.active == 0 {
                return;
            }
        }
    }

    /// Sub-slice `js` (along the slicing axis) of the sub-grid of top voxel
    /// `p` at `cell` (its coordinates on kx, ky and the slicing axis): the
    /// rectangle of sub-voxels the frustum `f` crosses there, within the
    /// slicing coordinates `(lo, hi)`, each non-empty one's list tested.
    #[allow(clippy::too_many_arguments)]
    fn sub_slice<const ANY: bool, const WIDE: bool>(
        &mut self,
        n: &'a Nested<'static>,
        p: usize,
        cell: [i64; 3],
        js: i64,
        (lo, hi): (f64, f64),
        f: &Frustum,
        scratch: &mut Scratch,
    ) {
        let [kb, kc, ka] = self.s.k;
        let top = n.top(p);
        let l = top.log2;
        // The sub-voxel strides of the real axes, as `SubGrid::cell_of`
        // numbers them.
        let strides = [1usize, 1 << l[0], 1 << (l[0] + l[1])];
        let scale = [kb, kc, ka].map(|a| f64::from(1u32 << l[a]));
        let [b, c, j] = cell.map(|x| x as f64);
        let wall = |x: i64| j + x as f64 / scale[2];
        let (slo, shi) = (lo.max(wall(js)), hi.min(wall(js + 1)));
        if slo > shi {
            return;
        }
        let (xb, yb) = f.across(0, slo, shi);
        let (xc, yc) = f.across(1, slo, shi);
        let (b0, b1) = cell_range(((xb - b) * scale[0], (yb - b) * scale[0]), scale[0] - 1.0);
        let (c0, c1) = cell_range(((xc - c) * scale[1], (yc - c) * scale[1]), scale[1] - 1.0);
        let base = top.first as usize + js as usize * strides[ka];
        for cc in c0..=c1 {
            for bb in b0..=b1 {
                let sub = base + bb as usize * strides[kb] + cc as usize * strides[kc];
                let list = n.list(sub);
                if !list.is_empty() {
                    self.cell::<ANY, WIDE>(&n.refs().refs[list], scratch);
                    if ANY && self.s.active == 0 {
                        return;
                    }
                }
            }
        }
    }

    /// The full test of triangle `id` for ray `i`.
    #[inline]
    fn test<const ANY: bool>(&mut self, i: usize, tri: &[Vec3; 3], id: u32) {
        let l = &mut self.s.lanes[i];
        let Some(h) = triangle::intersect(&l.sheared, tri, l.tmin, l.tmax) else {
            return;
        };
        if ANY {
            l.hit = true;
            self.retire(i, Fate::Done);
            return;
        }
        match l.best {
            Some((b, _)) if h.t.total_cmp(&b.t) == Ordering::Equal => l.tie = true,
            _ => {
                l.best = Some((h, id));
                l.tmax = h.t;
                l.tie = false;
            }
        }
    }
}

impl Grid {
    /// [`Grid::closest_hit`] for each of `rays`, written to `hits`: the
    /// same answers, bit for bit, found faster when neighbouring rays are
    /// coherent (a camera's rays in tiles, shadow rays from nearby points
    /// to one light). Consecutive runs of [`PACKET_RAYS`] rays are walked
    /// through the grid together, uniform or nested (see the module doc);
    /// rays that cannot be are traced alone, as is every ray of a grid
    /// with polygons.
    ///
    /// # Panics
    /// If `hits` and `rays` differ in length.
    pub fn closest_hits(&self, rays: &[Ray], hits: &mut [Option<Hit>], scratch: &mut Scratch) {
        assert_eq!(rays.len(), hits.len(), "one hit slot per ray");
        self.packets::<false>(rays, scratch, |i, grid, lane, scratch| {
            hits[i] = match lane {
                Some(l) if l.fate == Fate::Done && !l.tie => l.best.map(|(h, id)| Hit {
                    t: h.t,
                    primitive: grid.primitive_id(id),
                    u: h.u,
                    v: h.v,
                }),
                _ => grid.closest_hit(&rays[i], scratch),
            }
        });
    }

    /// [`Grid::any_hit`] for each of `rays`, written to `hits`, walking
    /// packets as [`Grid::closest_hits`] does.
    ///
    /// # Panics
    /// If `hits` and `rays` differ in length.
    pub fn any_hits(&self, rays: &[Ray], hits: &mut [bool], scratch: &mut Scratch) {
        assert_eq!(rays.len(), hits.len(), "one hit slot per ray");
        self.packets::<true>(rays, scratch, |i, grid, lane, scratch| {
            hits[i] = match lane {
                Some(l) if l.fate == Fate::Done => l.hit,
                _ => grid.any_hit(&rays[i], scratch),
            }
        });
    }

    /// Whether `rays`, in the order given, are coherent enough for the
    /// packet queries to walk most of their runs of [`PACKET_RAYS`] as
    /// packets: the estimate [`Grid::closest_hits`] makes for itself (the
    /// width test of every eighth run). A caller holding rays in an
    /// arbitrary order can ask first and sort them into coherent runs
    /// (`packet_key`) only when their own order would not do: a camera's
    /// rows of pixels already do, and sorting costs about as much as
    /// tracing a third of a primary ray.
    pub fn runs_are_coherent(&self, rays: &[Ray]) -> bool {
        self.packet_level().is_some_and(|l| {
            Frame::new(self.spec(), l.fine())
                .mostly_narrow(rays.chunks(PACKET_RAYS).step_by(SAMPLE_STRIDE))
        })
    }

    /// The voxels packets walk, or `None` for a grid with polygons (which
    /// traces every ray alone).
    fn packet_level(&self) -> Option<Level<'_>> {
        match self.voxels() {
            _ if !self.polygons().is_empty() => None,
            Voxels::Uniform(u) => Some(Level::Uniform(u)),
            Voxels::Nested(n) => Some(Level::Nested(n)),
        }
    }

    /// Walks `rays` in packets, handing each ray's lane (or `None`, to be
    /// traced alone) to `answer` with its index.
    fn packets<const ANY: bool>(
        &self,
        rays: &[Ray],
        scratch: &mut Scratch,
        mut answer: impl FnMut(usize, &Grid, Option<&Lane>, &mut Scratch),
    ) {
        let level = self.packet_level();
        let frame = level.map(|l| Frame::new(self.spec(), l.fine()));
        // A cheap coherence estimate for the whole call: the width test of
        // every SAMPLE_STRIDE-th run. When most runs would go alone anyway,
        // every ray does, without a width test each (a run judged wide
        // costs its test on top of its rays' single-ray queries).
        // A call of a few packets (the renderer's, a tile's rays at a time)
        // skips it: each packet's own test decides at the same cost.
        let level = level.filter(|_| {
            rays.len() <= PACKET_RAYS * SAMPLE_STRIDE
                || frame.as_ref().is_some_and(|f| {
                    f.mostly_narrow(rays.chunks(PACKET_RAYS).step_by(SAMPLE_STRIDE))
                })
        });
        let mut packet = match (level, &frame, rays.first()) {
            (Some(l), Some(f), Some(first)) => Some(Packet::reuse(self, l, f, scratch, first)),
            _ => None,
        };
        for (n, chunk) in rays.chunks(PACKET_RAYS).enumerate() {
            let walked = match packet.as_mut() {
                Some(p) if chunk.len() > 1 => p.load(chunk).then_some(p),
                _ => None,
            };
            match walked {
                Some(packet) => {
                    if cfg!(target_arch = "x86_64") && packet.eight {
                        packet.walk::<ANY, true>(scratch);
                    } else {
                        packet.walk::<ANY, false>(scratch);
                    }
                    for (i, lane) in packet.s.lanes.iter().take(chunk.len()).enumerate() {
                        answer(n * PACKET_RAYS + i, self, Some(lane), scratch);
                    }
                }
                None => {
                    for i in 0..chunk.len() {
                        answer(n * PACKET_RAYS + i, self, None, scratch);
                    }
                }
            }
        }
        if let Some(packet) = packet {
            packet.finish(scratch);
        }
    }
}
