//! The next-cell traversal of paper §II: "The complete algorithm, including
//! hashing and using sx, sy and sz for termination".
//!
//! Per ray, [`NextCell::new`] does the paper's "Initialization": the ray is
//! clipped to the grid box and to `[tmin, tmax]`, and for each axis it sets
//! the increment `∂ = q/|c|` (the distance between two crossings of that
//! axis's walls), the distance `d` to the first crossing (`(⌊x⌋+1−x)·∂` or
//! `(x−⌊x⌋)·∂`), the stride `p±` added to the linear cell index `p`, and the
//! termination limit `s`. All distances are [`Fixed`] integers.
//!
//! The loop then needs only integer additions and comparisons: no
//! multiplication or division, and no (i, j, k) — just `p`.
//!
//! # Termination
//! We use the limits sx, sy, sz rather than the paper's alternative, a
//! boundary layer of set bits around the grid. The boundary layer saves the
//! comparison but costs a hash probe at every exit and a bigger bit table,
//! and it cannot stop a ray at `tmax` inside the grid; the limits can, and
//! they make the walk provably stay inside the grid: `s = d₀ + k·∂` where `k`
//! is the exact number of walls between the entry and exit cells on that
//! axis, so an axis can never be stepped more than `k` times.
//!
//! Following the paper's optimisation "It is worth keeping three copies of
//! the code, each with only one termination test", [`NextCell::run`] picks the
//! axis whose limit comes first and runs a copy of the loop that tests only
//! that limit. (With the axis order x, y, z breaking ties, an axis other than
//! the exit axis is only stepped while its `d` is below its own limit — see
//! the comments in `steps`.) Rounding may leave a crossing on another axis a
//! hair before the exit axis's limit; `finish` takes those last steps with
//! all three tests, so the walk always ends in the exit cell.

use core::ops::ControlFlow;

use glam::DVec3;

use crate::bits::BitTable;
use crate::fixed::Fixed;
use crate::ray::Ray;
use crate::spec::GridSpec;
use crate::stats::{Stats, count};

const X: usize = 0;
const Y: usize = 1;
const Z: usize = 2;

/// The larger of `a` and `b`; `a` when `b` is NaN. One instruction (maxsd
/// in f64), where `f64::max`'s NaN rules take several: the set-up runs once
/// per ray (and a packet's once per lane).
#[inline(always)]
pub(crate) fn max<R: PartialOrd>(a: R, b: R) -> R {
    if b > a { b } else { a }
}

/// The smaller of `a` and `b`; `a` when `b` is NaN (see [`max`]).
#[inline(always)]
pub(crate) fn min<R: PartialOrd>(a: R, b: R) -> R {
    if b < a { b } else { a }
}

/// The arithmetic the per-ray set-up is written in: f64, the default, or
/// f32, the opt-in for devices without f64 hardware
/// ([`NextCell::new_f32`]). One set-up, so the two cannot drift apart.
trait Real:
    Copy
    + PartialOrd
    + core::ops::Add<Output = Self>
    + core::ops::Sub<Output = Self>
    + core::ops::Mul<Output = Self>
    + core::ops::Div<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    const MAX: Self;
    /// An f32 input (exact in either type).
    fn of(x: f32) -> Self;
    /// A cell index.
    fn of_u32(x: u32) -> Self;
    /// The truncating (saturating) cast: ⌊x⌋ for x ≥ 0.
    fn trunc(self) -> u32;
    fn abs(self) -> Self;
    /// As f64, for the span the queries measure hits in.
    fn wide(self) -> f64;
    /// A distance in spans as fixed point ([`Fixed::from_spans`]).
    fn fixed(self) -> Fixed;
    /// An increment in spans as fixed point ([`Fixed::increment_from_spans`]).
    fn increment(self) -> Fixed;
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const MAX: f64 = f64::MAX;
    #[inline(always)]
    fn of(x: f32) -> f64 {
        f64::from(x)
    }
    #[inline(always)]
    fn of_u32(x: u32) -> f64 {
        f64::from(x)
    }
    #[inline(always)]
    fn trunc(self) -> u32 {
        self as u32
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        self
    }
    #[inline(always)]
    fn fixed(self) -> Fixed {
        Fixed::from_spans(self)
    }
    #[inline(always)]
    fn increment(self) -> Fixed {
        Fixed::increment_from_spans(self)
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const MAX: f32 = f32::MAX;
    #[inline(always)]
    fn of(x: f32) -> f32 {
        x
    }
    #[inline(always)]
    fn of_u32(x: u32) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn trunc(self) -> u32 {
        self as u32
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn wide(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn fixed(self) -> Fixed {
        Fixed::from_spans_f32(self)
    }
    #[inline(always)]
    fn increment(self) -> Fixed {
        Fixed::increment_from_spans_f32(self)
    }
}

/// What the walk calls for the voxels it visits, in ray order.
pub(crate) trait Visit {
    /// Also call [`Visit::voxel`] for empty voxels (for diagnostics).
    const ALL_VOXELS: bool;
    /// Count the walk's operations (see [`crate::stats`]).
    const COUNT: bool;

    /// Voxel `p` is visited; `next` holds the distances to the next wall
    /// crossing on each axis ([`CellSpan`] turns them into the voxel's
    /// span). Return `Break` to stop the walk.
    fn voxel(&mut self, p: usize, occupied: bool, next: [Fixed; 3]) -> ControlFlow<()>;
}

/// A grid's constants for setting up walks, computed once per grid so that
/// the per-ray set-up needs no division by the voxel size.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame {
    /// In f64, for the default set-up.
    wide: Consts<f64>,
    /// In f32, when the caller opted in to the f32 set-up
    /// ([`Frame::with_f32_setup`]) and the grid is small enough for it
    /// ([`F32_SETUP_LIMIT`]).
    narrow: Option<Consts<f32>>,
    /// Linear index strides.
    strides: [usize; 3],
}

/// The largest coordinate, in voxels, that the opt-in f32 set-up works
/// with: grids of at most this many voxels per axis, rays whose origin
/// lies within this many voxels of the box's minimum corner (others are
/// set up in f64). Why 64 is safe is the argument on `NextCell::new_f32`.
pub const F32_SETUP_LIMIT: f32 = 64.0;

/// A grid box's constants in the set-up's arithmetic `R`.
#[derive(Clone, Copy, Debug)]
struct Consts<R> {
    /// The box's minimum corner.
    min: [R; 3],
    /// The box's maximum corner.
    max: [R; 3],
    /// Voxels per unit length on each axis.
    inv_cell: [R; 3],
    /// The size of a voxel on each axis.
    cell: [R; 3],
    /// The resolution (nx, ny, nz).
    n: [R; 3],
}

impl Frame {
    /// The constants of `spec`.
    pub(crate) fn new(spec: &GridSpec) -> Frame {
        let cell = spec.cell_size();
        Frame {
            wide: Consts {
                min: spec.bounds().min().as_dvec3().to_array(),
                max: spec.bounds().max().as_dvec3().to_array(),
                inv_cell: (DVec3::ONE / cell).to_array(),
                cell: cell.to_array(),
                n: spec.resolution().map(f64::from),
            },
            narrow: None,
            strides: spec.strides(),
        }
    }

    /// The frame with the f32 set-up on (`on`) or off. It is on only if
    /// every axis has at most [`F32_SETUP_LIMIT`] voxels; otherwise every
    /// ray is set up in f64 as before.
    pub(crate) fn with_f32_setup(mut self, on: bool) -> Frame {
        let w = &self.wide;
        let n = w.n.map(|n| n as f32);
        let small = n.iter().all(|&n| n <= F32_SETUP_LIMIT);
        self.narrow = (on && small).then(|| Consts {
            min: w.min.map(|v| v as f32),
            max: w.max.map(|v| v as f32),
            inv_cell: w.inv_cell.map(|v| v as f32),
            cell: w.cell.map(|v| v as f32),
            n,
        });
        self
    }

    /// Whether rays are set up in f32 where they can be.
    pub(crate) fn f32_setup(&self) -> bool {
        self.narrow.is_some()
    }
}

/// Where a ray's fixed-point distances start and how long they are: the
/// part of the ray inside the grid box and `[tmin, tmax]`, as ray
/// parameters. Every distance of a walk (and of a nested walk inside one of
/// its cells) is in units of this span.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Span {
    /// Ray parameter where the walk starts (the span's start).
    t0: f64,
    /// Length of the span in ray parameter units.
    length: f64,
    /// `1 / length`, or a huge finite value for a zero span.
    inv_length: f64,
}

impl Span {
    /// A ray parameter as a fixed-point distance from the span's start.
    #[inline]
    pub(crate) fn fixed_at(&self, t: f32) -> Fixed {
        Fixed::from_spans((f64::from(t) - self.t0) * self.inv_length)
    }

    /// A ray parameter as a fixed-point distance, or `None` when it lies
    /// outside the span (before the ray enters the grid or after it
    /// leaves): [`Span::fixed_at`] would clamp such a t onto the span's
    /// ends, where it would look as if it lay in the first or last voxel.
    #[inline]
    pub(crate) fn fixed_within(&self, t: f32) -> Option<Fixed> {
        let spans = (f64::from(t) - self.t0) * self.inv_length;
        (0.0..=1.0)
            .contains(&spans)
            .then(|| Fixed::from_spans(spans))
    }

    /// A ray parameter given in f64 as a fixed-point distance (clamped
    /// onto the span's ends, as [`Span::fixed_at`]).
    #[inline]
    pub(crate) fn fixed_at_f64(&self, t: f64) -> Fixed {
        Fixed::from_spans((t - self.t0) * self.inv_length)
    }

    /// A length along the ray (in ray parameter units) in spans.
    #[inline]
    pub(crate) fn spans(&self, length: f64) -> f64 {
        length * self.inv_length
    }

    /// A fixed-point distance as a ray parameter.
    pub(crate) fn t_at(&self, f: Fixed) -> f64 {
        self.t0 + f.to_spans() * self.length
    }
}

/// One voxel of a walk, as the distances the loop holds when it visits it:
/// the next wall crossing on each axis and the distance between crossings.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CellSpan {
    /// Distances to the next wall crossing on each axis.
    pub(crate) next: [Fixed; 3],
    /// Distances between two crossings on each axis (∂x, ∂y, ∂z).
    pub(crate) delta: [Fixed; 3],
    /// Where the voxel's walk began: a voxel is never entered before it (a
    /// sub-voxel of a nested grid, whose sub-walls on another axis may have
    /// been crossed before the ray entered their top voxel); 0 for a
    /// uniform grid.
    pub(crate) from: Fixed,
}

impl CellSpan {
    /// The span of a voxel of a walk that began at the span's start.
    #[inline]
    pub(crate) fn new(next: [Fixed; 3], delta: [Fixed; 3]) -> CellSpan {
        CellSpan {
            next,
            delta,
            from: Fixed(0),
        }
    }

    /// Where the ray leaves the voxel: the nearest next crossing.
    #[inline]
    pub(crate) fn exit(&self) -> Fixed {
        self.next[0].min(self.next[1]).min(self.next[2])
    }

    /// Where the ray entered the voxel: the latest crossing so far,
    /// `next − ∂` on the axis crossed last (0 for the first voxel: on an
    /// axis not crossed yet the previous wall lies behind the entry point,
    /// so `next − ∂ ≤ 0` there). Costs nothing in the loop, which keeps no
    /// "enter" variable; only polygons and diagnostics ask for it.
    #[inline]
    pub(crate) fn enter(&self) -> Fixed {
        let last = |a: usize| Fixed(self.next[a].0.saturating_sub(self.delta[a].0));
        last(0).max(last(1)).max(last(2)).max(self.from)
    }
}

impl Frame {
    /// `ray`'s origin and direction in grid space (voxels are unit cubes,
    /// the box's minimum corner is the origin), as [`NextCell::new`]
    /// computes them.
    pub(crate) fn grid_ray(&self, ray: &Ray) -> ([f64; 3], [f64; 3]) {
        let w = &self.wide;
        let (org, dir) = (ray.origin().to_array(), ray.direction().to_array());
        (
            core::array::from_fn(|a| (f64::from(org[a]) - w.min[a]) * w.inv_cell[a]),
            core::array::from_fn(|a| f64::from(dir[a]) * w.inv_cell[a]),
        )
    }

    /// The resolution per axis.
    pub(crate) fn resolution(&self) -> [u32; 3] {
        self.wide.n.map(|n| n as u32)
    }

    /// The linear index strides.
    pub(crate) fn strides(&self) -> [usize; 3] {
        self.strides
    }
}

/// A ray set up for the next-cell loop.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NextCell {
    /// Linear index of the current voxel.
    p: usize,
    /// Distances to the next wall crossing on each axis (dx, dy, dz).
    d: [Fixed; 3],
    /// Distances between crossings (∂x, ∂y, ∂z).
    delta: [Fixed; 3],
    /// Termination limits (sx, sy, sz).
    s: [Fixed; 3],
    /// Strides added to `p` per crossing (px, py, pz), as wrapping adds.
    step: [usize; 3],
    /// The axis whose limit comes first.
    exit_axis: usize,
    /// The span the distances are measured in.
    span: Span,
}

impl NextCell {
    /// The paper's per-ray "Initialization", or `None` if the ray misses the
    /// grid box within `[tmin, tmax]`: in f32 if the frame asks for it and
    /// the ray allows it ([`NextCell::new_f32`]), else in f64.
    #[inline(always)]
    pub(crate) fn new(frame: &Frame, ray: &Ray) -> Option<NextCell> {
        if let Some(walk) = frame
            .narrow
            .as_ref()
            .and_then(|k| NextCell::new_f32(k, frame.strides, ray))
        {
            return walk;
        }
        NextCell::new_f64(frame, ray)
    }

    /// The set-up in f64, the default: exact to f64 precision at every
    /// scale (see [`NextCell::set_up`]), and the same bits on every target.
    #[inline(always)]
    fn new_f64(frame: &Frame, ray: &Ray) -> Option<NextCell> {
        // Grid space: voxels are unit cubes, as the paper assumes. f64 keeps
        // far-from-origin scenes exact: (origin - min) of two f32 is exact.
        let k = &frame.wide;
        let org = ray.origin().to_array();
        let o = core::array::from_fn(|a| (f64::from(org[a]) - k.min[a]) * k.inv_cell[a]);
        NextCell::set_up(k, frame.strides, ray, o)
    }

    /// The same set-up in f32, for a device whose FPU has no f64 (a
    /// Cortex-M4F emulates f64 in software: most of a ray's instructions
    /// there, issue 16). `None` when the ray's origin lies farther than
    /// [`F32_SETUP_LIMIT`] voxels from the box's minimum corner on some
    /// axis (or is not finite in grid space): the caller then sets it up
    /// in f64. `Some(None)` when it misses the box.
    ///
    /// Why the walk stays right: every value the set-up computes is a
    /// grid-space coordinate of magnitude at most 2·64 = 2^7 voxels (the
    /// origin, by the check; the entry and exit points, inside the box of
    /// at most 64 voxels per axis), or a distance derived from them by a
    /// few roundings of relative error 2^-24 each; no more than eight of
    /// them lie between the ray's f32 input and any wall crossing, so the
    /// walk follows the ray to within 8·2^7·2^-24 = 2^-14 ≈ 6.1e-5 of a
    /// voxel. Voxels list every primitive that touches their box grown by
    /// [`crate::OVERLAP_MARGIN`] = 1e-4 of a voxel, so wherever the f32
    /// walk is at a ray parameter, its voxel lists whatever the ray meets
    /// there: the same primitives are tested, by the same triangle test,
    /// and the hits are the f64 path's, except that a ray passing within
    /// about 6e-5 of a voxel of an edge or corner may visit the voxels
    /// around it in another order (either order is safe, `fixed`). The
    /// fixed-point distances keep 24 significant bits: a crossing is
    /// placed within 2^-24 of a voxel per step, 2^-18 after 64 steps.
    /// Tested against the exact walk and against brute force (`tests`).
    #[inline(always)]
    fn new_f32(k: &Consts<f32>, strides: [usize; 3], ray: &Ray) -> Option<Option<NextCell>> {
        let org = ray.origin().to_array();
        let o: [f32; 3] = core::array::from_fn(|a| (org[a] - k.min[a]) * k.inv_cell[a]);
        // NaN fails the comparison too.
        if !o.iter().all(|&v| v.abs() <= F32_SETUP_LIMIT) {
            return None;
        }
        Some(NextCell::set_up(k, strides, ray, o))
    }

    /// The set-up itself, in the arithmetic `R` (f64, or the opt-in f32),
    /// from the ray's origin `o` in grid space.
    #[inline(always)]
    fn set_up<R: Real>(
        k: &Consts<R>,
        strides: [usize; 3],
        ray: &Ray,
        o: [R; 3],
    ) -> Option<NextCell> {
        // Plain arrays, not `DVec3`, whose `Index` is a `match` per access.
        let dir = ray.direction().to_array().map(R::of);
        let org = ray.origin().to_array().map(R::of);
        let c: [R; 3] = core::array::from_fn(|a| dir[a] * k.inv_cell[a]);
        // 1/d once per axis: every later per-axis quotient is a product
        // (1/c, in grid space, is cell/d).
        let inv_d = dir.map(|d| R::ONE / d);
        let inv_c: [R; 3] = core::array::from_fn(|a| inv_d[a] * k.cell[a]);

        // The ray is clipped to the box in world space, not in grid space:
        // `o` is rounded to the grid's scale, so a ray starting a hair
        // inside a face that is tiny next to the box (a box from −3.9e8 to
        // 6.1e-10 on z) would sit on that face in grid space and leave the
        // box at once, missing a triangle strictly inside it (issue 19,
        // found by fuzzing `Grid::from_bytes`). In f64 `face − origin` of
        // two f32 values is exact or within an ulp of the larger, so the
        // span is right to f64 precision at every scale.
        let mut t0 = R::of(ray.tmin());
        let mut t1 = R::of(ray.tmax());
        for a in 0..3 {
            // A zero component is rare and well predicted: a branch.
            if dir[a] == R::ZERO {
                if !(org[a] >= k.min[a] && org[a] <= k.max[a]) {
                    return None;
                }
            } else {
                let ta = (k.min[a] - org[a]) * inv_d[a];
                let tb = (k.max[a] - org[a]) * inv_d[a];
                t0 = max(t0, min(ta, tb));
                t1 = min(t1, max(ta, tb));
            }
        }
        // Empty interval, or NaN from an infinite tmin/tmax against a slab.
        if t0.partial_cmp(&t1).is_none_or(|o| o.is_gt()) {
            return None;
        }
        let span = t1 - t0;
        let inv_span = if span > R::ZERO {
            min(R::ONE / span, R::MAX)
        } else {
            R::MAX
        };

        let mut walk = NextCell {
            p: 0,
            d: [Fixed::NEVER; 3],
            delta: [Fixed::NEVER; 3],
            s: [Fixed::NEVER; 3],
            step: [0; 3],
            exit_axis: X,
            span: Span {
                t0: t0.wide(),
                length: span.wide(),
                inv_length: inv_span.wide(),
            },
        };
        for a in 0..3 {
            let entry = o[a] + c[a] * t0;
            let exit = o[a] + c[a] * t1;
            // ⌊x⌋ clamped into the grid: the truncating cast is ⌊x⌋ for
            // x ≥ 0, and a slightly negative x (rounding at the box's face)
            // belongs to cell 0 anyway. `max(0, x)` turns NaN into 0. No
            // libm call in the set-up.
            let last = k.n[a] - R::ONE;
            let i0 = min(R::of_u32(max(R::ZERO, entry).trunc()), last);
            let i1 = min(R::of_u32(max(R::ZERO, exit).trunc()), last);
            walk.p += i0.trunc() as usize * strides[a];
            if dir[a] == R::ZERO {
                continue;
            }
            // The paper's dx = (⌊x⌋ + 1 − x)·∂x heading right, (x − ⌊x⌋)·∂x
            // heading left, with ∂x = 1/|cx| in units of the span. The sign
            // of a random direction is a coin toss, so the two cases are
            // selects rather than a mispredicting branch.
            let right = c[a] > R::ZERO;
            let frac = entry - i0;
            let first = if right { R::ONE - frac } else { frac } * inv_c[a].abs();
            let walls = if right { i1 - i0 } else { i0 - i1 };
            let stride = strides[a];
            walk.step[a] = if right { stride } else { stride.wrapping_neg() };
            walk.d[a] = (first * inv_span).fixed();
            walk.delta[a] = (inv_span * inv_c[a].abs()).increment();
            walk.s[a] = walk.d[a].plus_steps(max(R::ZERO, walls).trunc(), walk.delta[a]);
        }
        // First axis (x, y, z order) with the smallest limit: see `walk`.
        walk.exit_axis = (0..3).fold(X, |e, a| if walk.s[a] < walk.s[e] { a } else { e });
        Some(walk)
    }

    /// The paper's "Initialization" for a child grid (`child`) whose
    /// frame is `frame`, inside the part `[from, to]` of an enclosing
    /// walk's span `outer` (its parent voxel's): the ray clipped to the
    /// child's box within that part, with every distance measured in
    /// `outer`'s units, so that the child's voxels are, to the queries,
    /// more voxels of the enclosing walk, in ray order. In f64 (a child
    /// is not set up in f32). Also where the child's walk begins; `None`
    /// if the ray misses the child's box there.
    pub(crate) fn new_within(
        frame: &Frame,
        ray: &Ray,
        outer: &Span,
        from: Fixed,
        to: Fixed,
    ) -> Option<(NextCell, Fixed)> {
        let k = &frame.wide;
        let (o, c) = frame.grid_ray(ray);
        let dir = ray.direction().to_array().map(f64::from);
        let org = ray.origin().to_array().map(f64::from);
        let mut t0 = outer.t_at(from);
        let mut t1 = outer.t_at(to);
        // Clipped to the box in world space, as `set_up` does.
        for a in 0..3 {
            if dir[a] == 0.0 {
                if !(org[a] >= k.min[a] && org[a] <= k.max[a]) {
                    return None;
                }
            } else {
                let inv_d = 1.0 / dir[a];
                let ta = (k.min[a] - org[a]) * inv_d;
                let tb = (k.max[a] - org[a]) * inv_d;
                t0 = max(t0, min(ta, tb));
                t1 = min(t1, max(ta, tb));
            }
        }
        if t0.partial_cmp(&t1).is_none_or(|o| o.is_gt()) {
            return None;
        }
        let start = outer.fixed_at_f64(t0).max(from);
        let mut walk = NextCell {
            p: 0,
            d: [Fixed::NEVER; 3],
            delta: [Fixed::NEVER; 3],
            s: [Fixed::NEVER; 3],
            step: [0; 3],
            exit_axis: X,
            span: *outer,
        };
        for a in 0..3 {
            let entry = o[a] + c[a] * t0;
            let exit = o[a] + c[a] * t1;
            let last = k.n[a] - 1.0;
            let i0 = min(f64::from(max(0.0, entry) as u32), last);
            let i1 = min(f64::from(max(0.0, exit) as u32), last);
            walk.p += i0 as usize * frame.strides[a];
            if dir[a] == 0.0 {
                continue;
            }
            // As `set_up`, with the distances from the outer span's start:
            // the first crossing at ray parameter t0 + first.
            let right = c[a] > 0.0;
            let inv_c = (k.cell[a] / dir[a]).abs();
            let first = if right {
                1.0 - (entry - i0)
            } else {
                entry - i0
            } * inv_c;
            let walls = if right { i1 - i0 } else { i0 - i1 };
            let stride = frame.strides[a];
            walk.step[a] = if right { stride } else { stride.wrapping_neg() };
            walk.d[a] = outer.fixed_at_f64(t0 + first).max(start);
            walk.delta[a] = Fixed::increment_from_spans(outer.spans(inv_c));
            walk.s[a] = walk.d[a].plus_steps(max(0.0, walls) as u32, walk.delta[a]);
        }
        walk.exit_axis = (0..3).fold(X, |e, a| if walk.s[a] < walk.s[e] { a } else { e });
        Some((walk, start))
    }

    /// The span the walk's distances are measured in.
    #[inline]
    pub(crate) fn span(&self) -> Span {
        self.span
    }

    /// The distances between crossings (∂x, ∂y, ∂z).
    #[inline]
    pub(crate) fn delta(&self) -> [Fixed; 3] {
        self.delta
    }

    /// Walks the voxels along the ray, calling `v` for each non-empty one
    /// (or each one, if `V::ALL_VOXELS`), until `v` breaks or the ray leaves
    /// the grid or passes `tmax`; `Break` if `v` broke.
    #[inline]
    pub(crate) fn run<V: Visit>(
        self,
        bits: &BitTable,
        v: &mut V,
        c: &mut Stats,
    ) -> ControlFlow<()> {
        match self.exit_axis {
            X => self.steps::<X, V>(bits, v, c),
            Y => self.steps::<Y, V>(bits, v, c),
            _ => self.steps::<Z, V>(bits, v, c),
        }
    }

    /// The loop, specialised for one exit axis `EXIT`.
    ///
    /// Why only `EXIT`'s limit needs testing: `EXIT` is the first axis with
    /// the smallest limit, and `d[EXIT] <= s[EXIT]` always (it only grows by
    /// ∂ from below `s`, and `s = d₀ + k·∂`). The branches give ties to x,
    /// then y, then z. An axis `a` before `EXIT` is stepped only when
    /// `d[a] <= d[EXIT] <= s[EXIT] < s[a]`; an axis after it only when
    /// `d[a] < d[EXIT] <= s[EXIT] <= s[a]`. Either way `d[a] < s[a]`: that
    /// axis still has walls left inside the grid.
    #[inline(always)]
    fn steps<const EXIT: usize, V: Visit>(
        self,
        bits: &BitTable,
        v: &mut V,
        c: &mut Stats,
    ) -> ControlFlow<()> {
        let [mut dx, mut dy, mut dz] = self.d;
        let [ddx, ddy, ddz] = self.delta;
        let [sx, sy, sz] = self.s;
        let [px, py, pz] = self.step;
        let mut p = self.p;
        let bits_words = bits.words();
        loop {
            // Bit test: an empty voxel costs only this (§II "Hashing").
            count!(V::COUNT, c.bit_tests += 1);
            let occupied = bits_words.contains(p);
            if occupied || V::ALL_VOXELS {
                v.voxel(p, occupied, [dx, dy, dz])?;
            }
            // Next cell: whichever wall comes first is crossed.
            if dx <= dy && dx <= dz {
                if EXIT == X && dx >= sx {
                    break;
                }
                p = p.wrapping_add(px);
                dx = dx + ddx;
            } else if dy <= dz {
                if EXIT == Y && dy >= sy {
                    break;
                }
                p = p.wrapping_add(py);
                dy = dy + ddy;
            } else {
                if EXIT == Z && dz >= sz {
                    break;
                }
                p = p.wrapping_add(pz);
                dz = dz + ddz;
            }
            count!(V::COUNT, c.voxels_stepped += 1);
        }
        NextCell {
            p,
            d: [dx, dy, dz],
            ..self
        }
        .finish(bits, v, c)
    }

    /// The last steps after the exit axis reached its limit: any axis with
    /// walls left (only possible through rounding at the exit point) is
    /// stepped in order, each tested against its own limit.
    fn finish<V: Visit>(mut self, bits: &BitTable, v: &mut V, c: &mut Stats) -> ControlFlow<()> {
        loop {
            let mut axis = None;
            for a in 0..3 {
                if self.d[a] < self.s[a] && axis.is_none_or(|b: usize| self.d[a] < self.d[b]) {
                    axis = Some(a);
                }
            }
            let Some(a) = axis else {
                return ControlFlow::Continue(());
            };
            self.p = self.p.wrapping_add(self.step[a]);
            self.d[a] = self.d[a] + self.delta[a];
            count!(V::COUNT, c.voxels_stepped += 1);
            count!(V::COUNT, c.bit_tests += 1);
            let occupied = bits.contains(self.p);
            if occupied || V::ALL_VOXELS {
                v.voxel(self.p, occupied, self.d)?;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Aabb;
    use alloc::vec::Vec;
    use glam::Vec3;
    use proptest::prelude::*;

    /// Records every voxel the walk visits.
    struct Record {
        delta: [Fixed; 3],
        cells: Vec<(usize, Fixed, Fixed)>,
    }

    impl Visit for Record {
        const ALL_VOXELS: bool = true;
        const COUNT: bool = true;
        fn voxel(&mut self, p: usize, _: bool, next: [Fixed; 3]) -> ControlFlow<()> {
            let span = CellSpan::new(next, self.delta);
            self.cells.push((p, span.enter(), span.exit()));
            ControlFlow::Continue(())
        }
    }

    fn walk_cells(spec: &GridSpec, ray: &Ray) -> Option<Vec<(usize, Fixed, Fixed)>> {
        walk_cells_in(&Frame::new(spec), spec, ray)
    }

    fn walk_cells_in(
        frame: &Frame,
        spec: &GridSpec,
        ray: &Ray,
    ) -> Option<Vec<(usize, Fixed, Fixed)>> {
        let walk = NextCell::new(frame, ray)?;
        let mut r = Record {
            delta: walk.delta(),
            cells: Vec::new(),
        };
        let _ = walk.run(
            &BitTable::new(spec.voxel_count()),
            &mut r,
            &mut Stats::default(),
        );
        Some(r.cells)
    }

    /// The oracle: all wall crossings computed directly in f64 and sorted.
    /// Returns None when two crossings, or a crossing and an end of the
    /// span, are closer than `gap` spans (the ray passes near an edge or a
    /// corner, where either order is right).
    fn exact_cells(spec: &GridSpec, ray: &Ray, gap: f64) -> Option<Vec<usize>> {
        let inv_cell = DVec3::ONE / spec.cell_size();
        let n = spec.resolution().map(f64::from);
        let o = (ray.origin().as_dvec3() - spec.bounds().min().as_dvec3()) * inv_cell;
        let c = ray.direction().as_dvec3() * inv_cell;
        let (mut t0, mut t1) = (f64::from(ray.tmin()), f64::from(ray.tmax()));
        for a in 0..3 {
            if c[a] != 0.0 {
                let (ta, tb) = (-o[a] / c[a], (n[a] - o[a]) / c[a]);
                t0 = max(t0, min(ta, tb));
                t1 = min(t1, max(ta, tb));
            } else if !(0.0..=n[a]).contains(&o[a]) {
                return Some(Vec::new());
            }
        }
        if t0.partial_cmp(&t1).is_none_or(|o| o.is_gt()) {
            return Some(Vec::new());
        }
        let span = t1 - t0;
        let mut cell = [0i64; 3];
        let mut events: Vec<(f64, usize)> = Vec::new();
        for a in 0..3 {
            let last = n[a] - 1.0;
            let i0 = libm::floor(o[a] + c[a] * t0).clamp(0.0, last) as i64;
            let i1 = libm::floor(o[a] + c[a] * t1).clamp(0.0, last) as i64;
            cell[a] = i0;
            if c[a] > 0.0 {
                for w in i0 + 1..=i1 {
                    events.push(((w as f64 - o[a]) / c[a], a));
                }
            } else if c[a] < 0.0 {
                for w in (i1 + 1..=i0).rev() {
                    events.push(((w as f64 - o[a]) / c[a], a));
                }
            }
        }
        events.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut times: Vec<f64> = events.iter().map(|e| e.0).collect();
        times.push(t0);
        times.push(t1);
        times.sort_by(f64::total_cmp);
        if times.windows(2).any(|w| w[1] - w[0] < gap * span) && !events.is_empty() {
            return None;
        }
        let idx = |cell: [i64; 3]| spec.linear_index(cell.map(|x| x as u32));
        let mut out = alloc::vec![idx(cell)];
        for (_, a) in events {
            cell[a] += if c[a] > 0.0 { 1 } else { -1 };
            out.push(idx(cell));
        }
        Some(out)
    }

    type Triple = (f32, f32, f32);

    /// The grid of `res` voxels over the box at `lo` of `size`, and the ray
    /// from `o` (a point in box units) towards the box point `target`, with
    /// the components where `keep` is zero zeroed for axis-parallel rays;
    /// `None` when that leaves no direction.
    fn grid_and_ray(
        res: (u32, u32, u32),
        lo: Triple,
        size: Triple,
        o: Triple,
        target: Triple,
        keep: Triple,
        (tmin, tmax): (f32, f32),
    ) -> (GridSpec, Option<Ray>) {
        let lo = Vec3::from(lo);
        let size = Vec3::from(size);
        let spec = GridSpec::new(Aabb::new(lo, lo + size).unwrap(), [res.0, res.1, res.2]).unwrap();
        let origin = lo + Vec3::from(o) * size;
        let mask = Vec3::from(keep).cmpne(Vec3::ZERO);
        let aim = lo + Vec3::from(target) * size - origin;
        let dir = Vec3::select(mask, aim, Vec3::ZERO);
        (spec, Ray::new(origin, dir, tmin, tmax).ok())
    }

    fn component() -> impl Strategy<Value = f32> {
        prop_oneof![1 => Just(0.0f32), 6 => -1.0f32..1.0]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        /// The walk visits exactly the cells of the exact f64 walk.
        #[test]
        fn walk_matches_exact(
            res in (1u32..24, 1u32..24, 1u32..24),
            lo in (-5.0f32..5.0, -5.0f32..5.0, -5.0f32..5.0),
            size in (0.1f32..10.0, 0.1f32..10.0, 0.1f32..10.0),
            o in (-0.5f32..1.5, -0.5f32..1.5, -0.5f32..1.5),
            target in (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0),
            keep in (component(), component(), component()),
            tmin in prop_oneof![Just(0.0f32), -1.0f32..1.0],
            tmax in prop_oneof![Just(f32::INFINITY), 0.0f32..3.0],
        ) {
            let (spec, ray) = grid_and_ray(res, lo, size, o, target, keep, (tmin, tmax));
            let Some(ray) = ray else { return Ok(()) };
            let Some(want) = exact_cells(&spec, &ray, 1e-6) else { return Ok(()) };
            let got = walk_cells(&spec, &ray).unwrap_or_default();
            let got_cells: Vec<usize> = got.iter().map(|c| c.0).collect();
            prop_assert_eq!(&got_cells, &want);
            // Spans are contiguous and ordered.
            for w in got.windows(2) {
                prop_assert_eq!(w[0].2, w[1].1);
                prop_assert!(w[0].1 <= w[0].2);
            }
        }

        /// The opt-in f32 set-up visits the exact walk's cells too, away
        /// from edges and corners (crossings more than 2^-14 of a voxel
        /// apart: the bound of `NextCell::new_f32`), on grids and origins
        /// within its limit; and it is the set-up those rays get.
        #[test]
        fn f32_walk_matches_exact(
            res in (1u32..65, 1u32..65, 1u32..65),
            lo in (-50.0f32..50.0, -50.0f32..50.0, -50.0f32..50.0),
            size in (0.1f32..100.0, 0.1f32..100.0, 0.1f32..100.0),
            o in (-0.4f32..1.4, -0.4f32..1.4, -0.4f32..1.4),
            target in (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0),
            keep in (component(), component(), component()),
            tmin in prop_oneof![Just(0.0f32), -1.0f32..1.0],
            tmax in prop_oneof![Just(f32::INFINITY), 0.0f32..3.0],
        ) {
            let (spec, ray) = grid_and_ray(res, lo, size, o, target, keep, (tmin, tmax));
            let frame = Frame::new(&spec).with_f32_setup(true);
            prop_assert!(frame.f32_setup());
            let Some(ray) = ray else { return Ok(()) };
            let origin = ray.origin();
            if let Some(f) = &frame.narrow {
                // |o| <= 1.4 * 64 voxels would exceed the limit: such rays
                // fall back to f64, the others take the f32 path.
                let far = (0..3).any(|a| {
                    ((origin[a] - f.min[a]) * f.inv_cell[a]).abs() > F32_SETUP_LIMIT
                });
                prop_assert_eq!(NextCell::new_f32(f, frame.strides, &ray).is_none(), far);
            }
            // The walk's span in voxels, to turn the bound into spans.
            let c = (ray.direction() / spec.cell_size().as_vec3()).length();
            if walk_cells(&spec, &ray).is_none() {
                // Missing the box in f64: in f32 at most a graze.
                prop_assert!(walk_cells_in(&frame, &spec, &ray).is_none_or(|w| w.len() <= 1));
                return Ok(());
            }
            let span_voxels = NextCell::new(&Frame::new(&spec), &ray)
                .map_or(0.0, |w| w.span().length * f64::from(c));
            let gap = (1.0 / 16384.0) / span_voxels.max(1e-9);
            let Some(want) = exact_cells(&spec, &ray, gap.min(0.5)) else { return Ok(()) };
            let got = walk_cells_in(&frame, &spec, &ray).unwrap_or_default();
            let got_cells: Vec<usize> = got.iter().map(|c| c.0).collect();
            prop_assert_eq!(&got_cells, &want);
        }

        /// Near edges and corners the order may differ, but the walk is
        /// always a 6-connected path inside the grid that ends in the exit cell.
        #[test]
        fn walk_is_connected_near_corners(
            n in 1u32..12,
            o in (0u32..12, 0u32..12, 0u32..12),
            d in (-3i32..4, -3i32..4, -3i32..4),
        ) {
            // Rays from voxel corners along integer directions pass through
            // edges and corners all the time.
            let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::splat(n as f32)).unwrap(), n).unwrap();
            let origin = Vec3::new(o.0 as f32, o.1 as f32, o.2 as f32).min(Vec3::splat(n as f32));
            let dir = Vec3::new(d.0 as f32, d.1 as f32, d.2 as f32);
            let Ok(ray) = Ray::from_origin(origin, dir) else { return Ok(()) };
            let Some(cells) = walk_cells(&spec, &ray) else { return Ok(()) };
            for w in cells.windows(2) {
                let (a, b) = (spec.voxel_of(w[0].0), spec.voxel_of(w[1].0));
                let dist: u32 = (0..3).map(|i| a[i].abs_diff(b[i])).sum();
                prop_assert_eq!(dist, 1);
            }
        }
    }

    #[test]
    fn axis_parallel_and_outside_rays() {
        let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), 4).unwrap();
        // From outside along +x through the middle row: 4 cells.
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.3, 0.6), Vec3::X).unwrap();
        let cells: Vec<usize> = walk_cells(&spec, &ray)
            .unwrap()
            .iter()
            .map(|c| c.0)
            .collect();
        let row: Vec<usize> = (0..4).map(|i| spec.linear_index([i, 1, 2])).collect();
        assert_eq!(cells, row);
        // Backwards from inside, stopped by tmax after one wall.
        let ray = Ray::new(Vec3::new(0.9, 0.3, 0.6), -Vec3::X, 0.0, 0.3).unwrap();
        let cells: Vec<usize> = walk_cells(&spec, &ray)
            .unwrap()
            .iter()
            .map(|c| c.0)
            .collect();
        assert_eq!(
            cells,
            [spec.linear_index([3, 1, 2]), spec.linear_index([2, 1, 2])]
        );
        // Missing the box, and parallel to it outside a slab.
        assert!(
            walk_cells(
                &spec,
                &Ray::from_origin(Vec3::new(-1.0, 2.0, 0.5), Vec3::X).unwrap()
            )
            .is_none()
        );
        assert!(
            walk_cells(
                &spec,
                &Ray::from_origin(Vec3::new(2.0, 0.5, 0.5), Vec3::X).unwrap()
            )
            .is_none()
        );
        // tmin beyond the box.
        assert!(
            walk_cells(
                &spec,
                &Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X, 5.0, 6.0).unwrap()
            )
            .is_none()
        );
        // A ray grazing a corner of the box: one cell, no hang.
        let ray = Ray::from_origin(Vec3::new(0.0, -1.0, 0.5), Vec3::new(1.0, 1.0, 0.0)).unwrap();
        let cells = walk_cells(&spec, &ray).unwrap();
        assert_eq!(cells.len(), 1);
        assert_eq!(cells[0].0, spec.linear_index([3, 0, 2]));
        // Along the main diagonal, through every voxel corner: a connected
        // path of 3·4 − 2 voxels from (0, 0, 0) to (3, 3, 3).
        let ray = Ray::from_origin(Vec3::splat(-1.0), Vec3::ONE).unwrap();
        let cells = walk_cells(&spec, &ray).unwrap();
        assert_eq!(cells.len(), 10);
        assert_eq!(cells[0].0, 0);
        assert_eq!(cells[9].0, spec.linear_index([3, 3, 3]));
    }

    #[test]
    fn f32_setup_limits() {
        // Over 64 voxels on an axis: the f32 set-up does not apply.
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap();
        let big = GridSpec::new(b, [65, 2, 2]).unwrap();
        assert!(!Frame::new(&big).with_f32_setup(true).f32_setup());
        let small = GridSpec::new(b, [64, 2, 2]).unwrap();
        let frame = Frame::new(&small).with_f32_setup(true);
        let f = frame.narrow.unwrap();
        // An origin 2 box widths away on x (128 voxels): set up in f64;
        // one 0.5 widths away (32 voxels): in f32; both walks alike.
        for (x, far) in [(-2.0, true), (-0.5, false)] {
            let ray = Ray::from_origin(Vec3::new(x, 0.3, 0.6), Vec3::new(1.0, 0.01, 0.02)).unwrap();
            assert_eq!(NextCell::new_f32(&f, frame.strides, &ray).is_none(), far);
            let cells = |fr: &Frame| walk_cells_in(fr, &small, &ray).unwrap();
            let a: Vec<usize> = cells(&frame).iter().map(|c| c.0).collect();
            let b: Vec<usize> = cells(&Frame::new(&small)).iter().map(|c| c.0).collect();
            assert_eq!(a, b);
            assert_eq!(a.len(), 64);
        }
        // Turned off again: f64.
        assert!(!frame.with_f32_setup(false).f32_setup());
    }

    #[test]
    fn huge_grid_long_ray() {
        let n = crate::MAX_AXIS_RESOLUTION;
        let spec = GridSpec::new(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), [n, 2, 2]).unwrap();
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.2, 0.7), Vec3::new(1.0, 0.1, 0.05)).unwrap();
        let cells = walk_cells(&spec, &ray).unwrap();
        let want = exact_cells(&spec, &ray, 0.0).unwrap();
        assert_eq!(cells.iter().map(|c| c.0).collect::<Vec<_>>(), want);
    }
}
