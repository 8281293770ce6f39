//! An adaptive grid, one level deep: the paper's uniform grid on top, each
//! non-empty top voxel cut into a sub-grid of its own power-of-two
//! resolution (Jevans and Wyvill, "Adaptive voxel subdivision for ray
//! tracing", Graphics Interface '89: "voxels holding too many objects are
//! subdivided by a nested grid"; the two-level grids of Kalojanov,
//! Billeter and Slusallek 2011 store all sub-voxels in one array, as here).
//! A uniform grid cannot be fine near surfaces and coarse in empty space at
//! once; this one can.
//!
//! # The walk at both levels
//! The top level is walked by the paper's next-cell loop (`traverse`),
//! unchanged. Inside a subdivided top voxel the walk goes on in the *same*
//! fixed-point units (fractions of the ray's span), so the sub-walk needs
//! no set-up in floating point and ends exactly where the top walk's next
//! crossing is:
//! - the distance between two sub-walls on axis `a` is `∂a >> la` (the
//!   top voxel's `∂` over its `2^la` sub-voxels; truncating moves each
//!   sub-wall by less than one unit, 2^-40 of the span);
//! - sub-walls lie at `next_a − j·(∂a >> la)`, `j = 1 .. 2^la − 1`, before
//!   the top wall `next_a` the top walk crosses next on that axis; the
//!   number `m` of them ahead of the point where the ray entered the top
//!   voxel is `⌊(next_a − enter − 1) / (∂a >> la)⌋` (at most `2^la − 1`),
//!   exactly (estimated by a multiplication and corrected by integer
//!   comparisons), so the first sub-crossing `next_a − m·∂'` lies after
//!   the entry point and the one before it at or before it;
//! - the sub-walk then steps, as the paper's loop does, to whichever
//!   sub-wall comes first, and stops when that is a top wall (its distance
//!   has reached `next_a`) or lies beyond the span's end.
//!
//! This needs the top level's true `∂`. The top walk clamps `∂` (and the
//! first distance) at 128 spans, on an axis the ray hardly moves along
//! (`fixed`), which is harmless there; such an axis, and one the ray does
//! not move along, is
//! set up from the ray's geometry in f64 instead (the sub-voxel of the
//! entry point, the distance to its next sub-wall), as `NextCell::new`
//! sets up the top level. Either way each axis's limit is the paper's
//! `s = d + k·∂` over the `k` sub-walls ahead, so the sub-walk can never
//! leave the top voxel's sub-grid.
//!
//! # Child grids
//! A top voxel may instead hold a child grid (`child`): a nested grid of
//! its own over its primitives' tight box, walked when the top walk
//! reaches the voxel by a set-up (`NextCell::new_within`) that clips the
//! ray to the child's box *within the voxel's part of the span* and
//! measures every distance in the top walk's span units. To the queries
//! the child's voxels are more voxels of the same walk, in ray order
//! (each one's span clamped to end by the parent voxel's exit, so that
//! `Nearest` never stops on a hit beyond a voxel the top walk has not
//! reached), and the signatures work unchanged. The same holds one level
//! further down, to `MAX_CHILD_DEPTH`.
//!
//! Invariants: the top bit table marks exactly the top voxels with a
//! sub-grid; each top voxel's sub-voxels are `first .. first + 2^(lx+ly+lz)`
//! of one array of lists; a sub-voxel lists exactly the primitives that
//! touch its overlap box ([`crate::SubGrid::overlap_box`]); a top voxel has
//! a sub-grid exactly when some primitive touches its own overlap box.

use alloc::borrow::Cow;
use alloc::vec;
use alloc::vec::Vec;
use core::ops::ControlFlow;

use crate::bits::BitTable;
use crate::child::{ChildRecord, Level, NestedChild};
use crate::error::GridError;
use crate::fixed::Fixed;
use crate::lists::NestedLists;
use crate::polygon::Polygon;
use crate::query::Collect;
use crate::ray::Ray;
use crate::refs::References;
use crate::spec::GridSpec;
use crate::stats::{Stats, count};
use crate::traverse::{CellSpan, Frame, NextCell, Span, Visit};

/// A top voxel's sub-grid: where its sub-voxels start among all
/// sub-voxels, and log2 of its resolution per axis. Laid out as a baked
/// grid stores it (`bytes`): two little-endian words, the second the
/// subdivision `x | y << 8 | z << 16`, so that a table of them is read in
/// place; every bit pattern is a value (`pad` is checked to be 0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub(crate) struct Top {
    pub(crate) first: u32,
    pub(crate) log2: [u8; 3],
    pub(crate) pad: u8,
}

/// A nested grid's voxels and their lists; every array owned, or borrowed
/// from a baked grid's bytes (`bytes`).
#[derive(Clone, Debug)]
pub(crate) struct Nested<'a> {
    spec: GridSpec,
    frame: Frame,
    bits: BitTable<'a>,
    /// One per top voxel; meaningful where the bit is set.
    tops: Cow<'a, [Top]>,
    /// The child grids (`child`), each after its parent, and the arenas
    /// of their bit tables and top records.
    children: Cow<'a, [ChildRecord]>,
    child_bits: Cow<'a, [u32]>,
    child_tops: Cow<'a, [Top]>,
    /// Sub-voxel `s` lists `refs[offsets[s]..offsets[s + 1]]`, over every
    /// level: the top level's sub-voxels first, then each child's.
    offsets: Cow<'a, [u32]>,
    refs: References<'a>,
    /// The mean subdivision of the top voxels with a sub-grid, per axis
    /// (`2^mean(l)`): how many sub-voxels a top voxel typically has across
    /// on each axis, for the packet queries' width estimate.
    typical: [f64; 3],
}

/// `2^mean(l)` per axis over the top voxels of `bits` (1 if none).
fn typical_subdivision(bits: &BitTable<'_>, tops: &[Top]) -> [f64; 3] {
    let (mut sum, mut count) = ([0u64; 3], 0u64);
    for p in bits.iter_ones() {
        if let Some(t) = tops.get(p) {
            for (s, l) in sum.iter_mut().zip(t.log2) {
                *s += u64::from(l);
            }
            count += 1;
        }
    }
    sum.map(|s| libm::exp2(s as f64 / count.max(1) as f64))
}

/// The top-voxel records of one level's nested lists `cells`, `log2`
/// (checked: one subdivision per cell), one per voxel, as [`Nested::new`]
/// makes them, one at a time: so that a borrowed table can be checked
/// without allocating. Each cell's sub-voxels follow the previous cell's,
/// from sub-voxel `first`; a cell that `child` names a child grid for
/// holds that child's mark instead, and no sub-voxels.
pub(crate) fn tops_of<'l>(
    voxels: usize,
    cells: &'l [u32],
    log2: impl Fn(usize) -> [u8; 3] + 'l,
    child: impl Fn(u32) -> Option<u32> + 'l,
    mut first: u32,
) -> impl Iterator<Item = Top> + 'l {
    let mut next = 0usize;
    (0..voxels).map(move |p| match cells.get(next) {
        Some(&c) if c as usize == p => {
            let l = log2(next);
            next += 1;
            if let Some(k) = child(c) {
                return Top {
                    first: k,
                    log2: [0; 3],
                    pad: 1,
                };
            }
            let top = Top {
                first,
                log2: l,
                pad: 0,
            };
            // Checked lists have at most 2^12 sub-voxels per cell; the
            // arithmetic is made total anyway, so no input can panic here.
            let subs = u32::from(l[0]) + u32::from(l[1]) + u32::from(l[2]);
            first = first.wrapping_add(1u32.checked_shl(subs).unwrap_or(0));
            top
        }
        _ => Top::default(),
    })
}

impl<'a> Nested<'a> {
    /// The nested grid over `spec` (the top level) with `lists`, numbered
    /// as the primitives are stored (`triangles` triangles, then `polygons`).
    pub(crate) fn new(
        spec: GridSpec,
        lists: NestedLists,
        triangles: usize,
        polygons: &[Polygon],
    ) -> Result<Nested<'static>, GridError> {
        let primitives = triangles as u64 + polygons.len() as u64;
        crate::uniform::check_in_range(&spec, lists.cells(), lists.refs(), primitives)?;
        let NestedLists {
            cells,
            log2,
            first_sub,
            offsets,
            refs,
            children,
        } = lists;
        // Every level's tables: the top level's own, the children's in the
        // arenas; a voxel replaced by a child is marked in its parent's.
        let mut bits = BitTable::new(spec.voxel_count());
        let mut tops = vec![Top::default(); spec.voxel_count()];
        let mut records = Vec::with_capacity(children.len());
        let (mut child_bits, mut child_tops) = (Vec::new(), Vec::new());
        for child in &children {
            let parent = match child.parent {
                0 => spec,
                p => children[p as usize - 1].spec,
            };
            crate::child::check_inside(&parent, child.cell, &child.spec)?;
            crate::uniform::check_in_range(&child.spec, &child.cells, &[], 0)?;
            let b = child.spec.bounds();
            records.push(ChildRecord {
                min: b.min().to_array(),
                max: b.max().to_array(),
                resolution: child.spec.resolution(),
                parent: child.parent,
                cell: child.cell,
                bits: child_bits.len() as u32,
                tops: child_tops.len() as u32,
            });
            let voxels = child.spec.voxel_count();
            child_bits.resize(child_bits.len() + crate::bits::words_for(voxels), 0);
            child_tops.resize(child_tops.len() + voxels, Top::default());
        }
        let mut first = first_sub.iter().copied();
        let levels = core::iter::once((&cells[..], &log2[..]))
            .chain(children.iter().map(|c| (&c.cells[..], &c.log2[..])));
        for (level, (lc, ll)) in levels.enumerate() {
            for (&c, &l) in lc.iter().zip(ll) {
                let f = first.next().unwrap_or(0);
                let top = Top {
                    first: f,
                    log2: l,
                    pad: 0,
                };
                if level == 0 {
                    bits.set(c as usize);
                    tops[c as usize] = top;
                } else {
                    let r = records[level - 1];
                    let w = r.bits as usize + c as usize / 32;
                    child_bits[w] |= 1 << (c % 32);
                    child_tops[r.tops as usize + c as usize] = top;
                }
            }
        }
        for (k, child) in children.iter().enumerate() {
            let mark = Top {
                first: k as u32,
                log2: [0; 3],
                pad: 1,
            };
            match child.parent {
                0 => tops[child.cell as usize] = mark,
                p => child_tops[records[p as usize - 1].tops as usize + child.cell as usize] = mark,
            }
        }
        let nested = Nested {
            spec,
            frame: Frame::new(&spec),
            typical: typical_subdivision(&bits, &tops),
            bits,
            tops: Cow::Owned(tops),
            children: Cow::Owned(records),
            child_bits: Cow::Owned(child_bits),
            child_tops: Cow::Owned(child_tops),
            offsets: Cow::Owned(offsets),
            refs: References::borrowed(&[]),
        };
        let refs = {
            let mut sub_lists = Vec::new();
            nested.for_each_sub_voxel(|level, p, s, sub| {
                let voxel = level.spec.voxel_of(p);
                sub_lists.push((nested.list(s), voxel, sub));
            });
            References::new(refs, triangles, polygons, sub_lists.into_iter())?
        };
        Ok(Nested { refs, ..nested })
    }

    /// Calls `f` with every sub-voxel of every level: the level, the top
    /// voxel, the sub-voxel's index among all sub-voxels and its overlap
    /// box, level by level in the order of the offsets.
    pub(crate) fn for_each_sub_voxel(
        &self,
        mut f: impl FnMut(&Level<'_>, usize, usize, (glam::DVec3, glam::DVec3)),
    ) {
        for k in 0..=self.children.len() {
            let Some(level) = self.level(k) else {
                continue;
            };
            for p in level.bits.iter_ones() {
                let top = level.tops[p];
                if top.pad != 0 {
                    continue;
                }
                let Some(sub) = level.subgrid(p) else {
                    continue;
                };
                for i in 0..sub.cell_count() {
                    f(
                        &level,
                        p,
                        top.first as usize + i,
                        sub.overlap_box(sub.cell_of(i)),
                    );
                }
            }
        }
    }

    /// Level `k`: 0 the top level, `k + 1` child `k`; `None` for a child
    /// whose record is not a grid (never for a checked one).
    pub(crate) fn level(&self, k: usize) -> Option<Level<'_>> {
        if k == 0 {
            return Some(Level {
                spec: self.spec,
                frame: self.frame,
                bits: BitTable::borrowed(self.bits.raw()),
                tops: &self.tops,
            });
        }
        let r = self.children.get(k - 1)?;
        let spec = r.spec()?;
        let n = spec.voxel_count();
        let (w, t) = (r.bits as usize, r.tops as usize);
        Some(Level {
            spec,
            frame: Frame::new(&spec),
            bits: BitTable::borrowed(self.child_bits.get(w..w + crate::bits::words_for(n))?),
            tops: self.child_tops.get(t..t + n)?,
        })
    }

    /// The child records.
    pub(crate) fn children(&self) -> &[ChildRecord] {
        &self.children
    }

    /// The child records and the arenas of their bit tables and top
    /// records, as stored.
    pub(crate) fn child_tables(&self) -> (&[ChildRecord], &[u32], &[Top]) {
        (&self.children, &self.child_bits, &self.child_tops)
    }

    /// The nested grid over `spec` from arrays checked by the caller
    /// (`bytes`), of a grid without polygons.
    pub(crate) fn borrowed(
        spec: GridSpec,
        bits: BitTable<'a>,
        tops: &'a [Top],
        children: (&'a [ChildRecord], &'a [u32], &'a [Top]),
        offsets: &'a [u32],
        refs: &'a [u32],
    ) -> Nested<'a> {
        let typical = typical_subdivision(&bits, tops);
        Nested {
            spec,
            frame: Frame::new(&spec),
            bits,
            tops: Cow::Borrowed(tops),
            children: Cow::Borrowed(children.0),
            child_bits: Cow::Borrowed(children.1),
            child_tops: Cow::Borrowed(children.2),
            offsets: Cow::Borrowed(offsets),
            refs: References::borrowed(refs),
            typical,
        }
    }

    /// The top-voxel records, as stored.
    pub(crate) fn tops(&self) -> &[Top] {
        &self.tops
    }

    /// The top level's box and resolution.
    pub(crate) fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// The references and polygon cell records.
    pub(crate) fn refs(&self) -> &References<'a> {
        &self.refs
    }

    /// Sub-voxels across a typical subdivided top voxel, per axis
    /// (`2^mean(l)`).
    pub(crate) fn typical_subdivision(&self) -> [f64; 3] {
        self.typical
    }

    /// The top bit table.
    pub(crate) fn bits(&self) -> &BitTable<'a> {
        &self.bits
    }

    /// Number of top voxels with a sub-grid.
    pub(crate) fn occupied_voxels(&self) -> usize {
        self.bits.count_ones()
    }

    /// Number of sub-voxels over all sub-grids.
    pub(crate) fn sub_voxels(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Top voxel `p`'s sub-grid (meaningful where its bit is set).
    pub(crate) fn top(&self, p: usize) -> Top {
        self.tops[p]
    }

    /// The range of `refs` that is sub-voxel `s`'s list.
    #[inline]
    pub(crate) fn list(&self, s: usize) -> core::ops::Range<usize> {
        self.offsets[s] as usize..self.offsets[s + 1] as usize
    }

    /// The constants the walks are set up from.
    pub(crate) fn frame(&self) -> &Frame {
        &self.frame
    }

    /// Sets rays up in f32 where they can be (`Frame::with_f32_setup`).
    pub(crate) fn set_f32_setup(&mut self, on: bool) {
        self.frame = self.frame.with_f32_setup(on);
    }

    /// Sets up the walk of `ray`, or `None` if it misses the box.
    #[inline]
    pub(crate) fn walk(&self, ray: &Ray) -> Option<NextCell> {
        NextCell::new(&self.frame, ray)
    }

    /// Walks `walk` through the top voxels, their sub-grids and child
    /// grids, handing each non-empty sub-voxel's list to `collect` until
    /// it breaks.
    #[inline]
    pub(crate) fn trace<C: Collect>(
        &self,
        walk: NextCell,
        ray: &Ray,
        collect: &mut C,
        stats: &mut Stats,
    ) {
        let mut v = ToSubLists::<C, false> {
            nested: self,
            tops: &self.tops,
            ray,
            sub: SubRay::new(&self.frame, &walk, ray, Fixed(0), Fixed::NEVER),
            collect,
        };
        let _ = walk.run(&self.bits, &mut v, stats);
    }

    /// Walks every voxel and sub-voxel of `walk`, empty ones included
    /// (diagnostics): `f` gets the level (0 the top level, `k + 1` child
    /// `k`), the level's top voxel, the sub-voxel's index among all
    /// sub-voxels (`None` for an empty top voxel) and its span.
    pub(crate) fn walk_all(
        &self,
        walk: NextCell,
        ray: &Ray,
        f: &mut dyn FnMut(usize, usize, Option<usize>, CellSpan) -> ControlFlow<()>,
    ) {
        let mut v = AllVoxels::<false> {
            nested: self,
            level: 0,
            tops: &self.tops,
            ray,
            sub: SubRay::new(&self.frame, &walk, ray, Fixed(0), Fixed::NEVER),
            f,
        };
        let _ = walk.run(&self.bits, &mut v, &mut Stats::default());
    }

    /// The walk of child `k` along `ray` within the part `[from, to]` of
    /// the parent walk's span (its top voxel's), in that span's units, and
    /// the child's level; `None` if the ray misses the child's box there.
    #[inline]
    fn child_walk(
        &self,
        k: usize,
        ray: &Ray,
        span: &Span,
        (from, to): (Fixed, Fixed),
    ) -> Option<(Level<'_>, NextCell, SubRay)> {
        let level = self.level(k + 1)?;
        let (walk, start) = NextCell::new_within(&level.frame, ray, span, from, to)?;
        let sub = SubRay::new(&level.frame, &walk, ray, start, to);
        Some((level, walk, sub))
    }

    /// Bytes of the bit tables and of the top voxels' records plus the
    /// sub-voxels' offsets and the child records, over every level.
    pub(crate) fn table_bytes(&self) -> (usize, usize) {
        use core::mem::size_of;
        (
            self.bits.memory_bytes() + self.child_bits.len() * size_of::<u32>(),
            (self.tops.len() + self.child_tops.len()) * size_of::<Top>()
                + self.offsets.len() * size_of::<u32>()
                + self.children.len() * size_of::<ChildRecord>(),
        )
    }

    /// The lists in builder form (stored primitive numbers), for
    /// serialisation and validation.
    pub(crate) fn lists(&self, triangles: usize) -> NestedLists {
        let mut offsets = Vec::with_capacity(self.offsets.len());
        let mut refs = Vec::with_capacity(self.refs.refs.len());
        offsets.push(0);
        self.for_each_sub_voxel(|_, _, s, _| {
            for &r in &self.refs.refs[self.list(s)] {
                refs.push(self.refs.primitive_of(r, triangles));
            }
            offsets.push(refs.len() as u32);
        });
        let level_lists = |level: &Level<'_>| -> (Vec<u32>, Vec<[u8; 3]>) {
            level
                .bits
                .iter_ones()
                .map(|p| (p as u32, level.tops[p].log2))
                .unzip()
        };
        let Some(top) = self.level(0) else {
            return NestedLists::default();
        };
        let (cells, log2) = level_lists(&top);
        let mut children = Vec::with_capacity(self.children.len());
        for (k, r) in self.children.iter().enumerate() {
            let Some(level) = self.level(k + 1) else {
                continue;
            };
            let (cells, log2) = level_lists(&level);
            children.push(NestedChild {
                parent: r.parent,
                cell: r.cell,
                spec: level.spec,
                cells,
                log2,
            });
        }
        NestedLists {
            first_sub: Vec::new(),
            cells,
            log2,
            offsets,
            refs,
            children,
        }
    }
}

/// What the sub-walks of one ray share.
#[derive(Clone, Copy, Debug)]
struct SubRay {
    /// The top walk's ∂ per axis.
    delta: [Fixed; 3],
    /// `1 / ∂` per axis, in units.
    inv_delta: [f64; 3],
    /// Whether the ray moves towards +∞ on each axis.
    positive: [bool; 3],
    /// The span the distances are measured in.
    span: Span,
    /// The ray's origin and direction in top-grid space (for the axes set
    /// up in floating point, see [`SubRay::axis_by_geometry`]).
    o: [f64; 3],
    c: [f64; 3],
    /// The top grid's resolution and linear index strides.
    n: [u32; 3],
    strides: [usize; 3],
    /// Where the level's walk begins (0 for the top level; a child's walk
    /// begins where the ray enters its box within its parent voxel).
    from: Fixed,
    /// Where it must end: a child's parent voxel's exit (`NEVER` for the
    /// top level, whose walk ends at the span's end by itself).
    to: Fixed,
}

impl SubRay {
    /// The per-ray constants of the sub-walks of the level whose frame is
    /// `frame` and walk `walk`, which runs from `from` to `to`.
    #[inline]
    fn new(frame: &Frame, walk: &NextCell, ray: &Ray, from: Fixed, to: Fixed) -> SubRay {
        let (o, c) = frame.grid_ray(ray);
        let delta = walk.delta();
        SubRay {
            delta,
            inv_delta: delta.map(|d| 1.0 / d.0 as f64),
            positive: c.map(|c| c > 0.0),
            span: walk.span(),
            o,
            c,
            n: frame.resolution(),
            strides: frame.strides(),
            from,
            to,
        }
    }

    /// The span of the level's voxel whose next crossings are `next`.
    #[inline]
    fn cell(&self, next: [Fixed; 3]) -> CellSpan {
        CellSpan {
            next,
            delta: self.delta,
            from: self.from,
        }
    }

    /// `cell` as a query of a child level must see it (`CHILD`): ending
    /// no later than the parent voxel's exit, so that the stop rule of
    /// `Nearest` (a hit before the cell's exit ends the walk) never stops
    /// on a hit in a top voxel the parent walk has not reached yet.
    #[inline(always)]
    fn clamped<const CHILD: bool>(&self, cell: CellSpan) -> CellSpan {
        if CHILD && cell.exit() > self.to {
            CellSpan {
                next: cell.next.map(|n| n.min(self.to)),
                delta: cell.delta,
                from: cell.enter(),
            }
        } else {
            cell
        }
    }

    /// Walks the sub-grid `top` of the top voxel whose next crossings are
    /// `next`, calling `leaf` with each sub-voxel's index (among all
    /// sub-voxels) and span in ray order, until it breaks or the ray
    /// leaves the top voxel or its span. See the module docs for why the
    /// sub-walk starts and ends exactly where the top walk says.
    #[inline(always)]
    fn sub_walk(
        &self,
        p: usize,
        top: Top,
        next: [Fixed; 3],
        counting: bool,
        stats: &mut Stats,
        mut leaf: impl FnMut(usize, CellSpan) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let l = top.log2;
        let strides = [1usize, 1 << l[0], 1 << (l[0] + l[1])];
        let enter = self.cell(next).enter();
        let mut d = [Fixed::NEVER; 3];
        let mut ds = [Fixed::NEVER; 3];
        let mut lim = [Fixed::NEVER; 3];
        let mut step = [0usize; 3];
        let mut s = top.first as usize;
        for a in 0..3 {
            let last = (1u64 << l[a]) - 1;
            let axis = if self.delta[a] < Fixed::CLAMP {
                // The exact integer set-up of the module docs. The
                // quotient is estimated with the ray's 1/∂ (sub-walls are
                // ∂/2^l apart to within 2^-36 of a wall's distance, so the
                // estimate is off by at most one) and corrected exactly:
                // a multiplication instead of a division per axis. All
                // values are below 2^63 (`fixed`), so they convert through
                // i64 in one instruction each.
                let sub = (self.delta[a].0 >> l[a]).max(1);
                let ahead = next[a].0.saturating_sub(enter.0).saturating_sub(1);
                let r = (1u64 << l[a]) as f64;
                let mut m = ((ahead as i64 as f64 * self.inv_delta[a] * r) as i64 as u64).min(last);
                if m * sub > ahead {
                    m -= 1;
                }
                if m < last && (m + 1) * sub <= ahead {
                    m += 1;
                }
                Axis {
                    d: Fixed(next[a].0 - m * sub),
                    delta: Fixed(sub),
                    ahead: m,
                    // d + m·sub: the top wall itself, exactly.
                    limit: next[a],
                }
            } else {
                self.axis_by_geometry(a, p, l[a], enter)
            };
            // The sub-voxel the ray enters, counted from the low side.
            let i = if self.positive[a] {
                last - axis.ahead
            } else {
                axis.ahead
            };
            s += i as usize * strides[a];
            d[a] = axis.d;
            ds[a] = axis.delta;
            // The paper's termination: the distance at which the axis has
            // crossed all its sub-walls (the top wall), or the span's end.
            lim[a] = axis.limit.min(Fixed::ONE);
            step[a] = if self.positive[a] {
                strides[a]
            } else {
                strides[a].wrapping_neg()
            };
        }
        count!(counting, stats.subgrids += 1);
        let [mut dx, mut dy, mut dz] = d;
        let [sx, sy, sz] = ds;
        let [lx, ly, lz] = lim;
        let [px, py, pz] = step;
        loop {
            leaf(
                s,
                CellSpan {
                    next: [dx, dy, dz],
                    delta: ds,
                    from: enter,
                },
            )?;
            // Next sub-voxel: whichever wall comes first (paper §II's
            // step, one level down); a top wall or the span's end stops.
            if dx <= dy && dx <= dz {
                if dx >= lx {
                    break;
                }
                s = s.wrapping_add(px);
                dx = dx + sx;
            } else if dy <= dz {
                if dy >= ly {
                    break;
                }
                s = s.wrapping_add(py);
                dy = dy + sy;
            } else {
                if dz >= lz {
                    break;
                }
                s = s.wrapping_add(pz);
                dz = dz + sz;
            }
            count!(counting, stats.sub_steps += 1);
        }
        ControlFlow::Continue(())
    }
}

/// One axis of a sub-walk: the distance to its first sub-wall crossing,
/// the distance between crossings, and how many sub-walls lie ahead
/// before the top voxel's wall.
#[derive(Clone, Copy, Debug)]
struct Axis {
    d: Fixed,
    delta: Fixed,
    ahead: u64,
    /// `d + ahead·delta`: where the axis has crossed all its sub-walls.
    limit: Fixed,
}

impl SubRay {
    /// An axis whose top-level distances were clamped (the ray crosses at
    /// most one top wall on it within its span, so `∂ >> l` would not be
    /// its sub-walls' spacing) or that the ray does not move along, set up
    /// from the ray's geometry in f64, as [`NextCell::new`] sets up an
    /// axis: the sub-voxel of the point where the ray enters top voxel
    /// `p`, and the distance to its next sub-wall. The sub-walk's limit on
    /// the axis is then `d + ahead·∂`, so it never leaves the sub-grid
    /// whatever the rounding.
    #[cold]
    fn axis_by_geometry(&self, a: usize, p: usize, l: u8, enter: Fixed) -> Axis {
        let r = 1u64 << l;
        // The top voxel's index on this axis (a division, but only here).
        let i = (p / self.strides[a]) as u64 % u64::from(self.n[a]);
        let t = self.span.t_at(enter);
        let local = self.o[a] + self.c[a] * t - i as f64;
        let k = ((local.clamp(0.0, 1.0) * r as f64) as u64).min(r - 1);
        if self.c[a] == 0.0 {
            return Axis {
                d: Fixed::NEVER,
                delta: Fixed::NEVER,
                ahead: if self.positive[a] { r - 1 - k } else { k },
                limit: Fixed::NEVER,
            };
        }
        let wall = if self.positive[a] { k + 1 } else { k };
        let at = i as f64 + wall as f64 / r as f64;
        let inv_c = 1.0 / self.c[a];
        let d = self.span.fixed_at_f64((at - self.o[a]) * inv_c).max(enter);
        let delta = Fixed::increment_from_spans(self.span.spans(inv_c.abs() / r as f64));
        let ahead = if self.positive[a] { r - 1 - k } else { k };
        Axis {
            d,
            delta,
            ahead,
            limit: d.plus_steps(ahead as u32, delta),
        }
    }
}

/// A level's walk's visitor for the queries: each top voxel's sub-grid
/// is walked, or its child grid, and each non-empty sub-voxel's list
/// handed to the query. `CHILD`: the level is a child's (its cells end at
/// the parent voxel's exit, [`SubRay::clamped`]).
struct ToSubLists<'n, 'c, C, const CHILD: bool> {
    nested: &'n Nested<'n>,
    tops: &'n [Top],
    ray: &'n Ray,
    sub: SubRay,
    collect: &'c mut C,
}

impl<C: Collect, const CHILD: bool> Visit for ToSubLists<'_, '_, C, CHILD> {
    const ALL_VOXELS: bool = false;
    const COUNT: bool = C::COUNT;

    #[inline]
    fn voxel(&mut self, p: usize, _: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let nested = self.nested;
        let top = self.tops[p];
        let refs = &nested.refs.refs;
        if top.log2 == [0; 3] {
            if top.pad != 0 {
                return self.child(top.first as usize, next);
            }
            // Not subdivided: the top voxel is its one sub-voxel.
            let collect = &mut *self.collect;
            let c = collect.stats();
            count!(C::COUNT, c.hash_lookups += 1);
            let list = nested.list(top.first as usize);
            let cell = self.sub.clamped::<CHILD>(self.sub.cell(next));
            return collect.cell(&refs[list], cell);
        }
        let collect = &mut *self.collect;
        let mut stats = Stats::default();
        let sub = &self.sub;
        let flow = sub.sub_walk(p, top, next, C::COUNT, &mut stats, |s, cell| {
            let list = nested.list(s);
            if list.is_empty() {
                return ControlFlow::Continue(());
            }
            let c = collect.stats();
            count!(C::COUNT, c.hash_lookups += 1);
            collect.cell(&refs[list], sub.clamped::<CHILD>(cell))
        });
        if C::COUNT {
            *collect.stats() += stats;
        }
        flow
    }
}

impl<C: Collect, const CHILD: bool> ToSubLists<'_, '_, C, CHILD> {
    /// Top voxel `next` is replaced by child `k`: the child's walk, within
    /// the voxel's part of the span (kept out of the loop above: a child
    /// is rare, and its walk is a walk of its own).
    #[cold]
    #[inline(never)]
    fn child(&mut self, k: usize, next: [Fixed; 3]) -> ControlFlow<()> {
        let cell = self.sub.clamped::<CHILD>(self.sub.cell(next));
        let within = (cell.enter(), cell.exit().min(Fixed::ONE));
        let Some((level, walk, sub)) = self.nested.child_walk(k, self.ray, &self.sub.span, within)
        else {
            return ControlFlow::Continue(());
        };
        let mut v = ToSubLists::<C, true> {
            nested: self.nested,
            tops: level.tops,
            ray: self.ray,
            sub,
            collect: &mut *self.collect,
        };
        let mut stats = Stats::default();
        count!(C::COUNT, stats.subgrids += 1);
        let flow = walk.run(&level.bits, &mut v, &mut stats);
        if C::COUNT {
            *self.collect.stats() += stats;
        }
        flow
    }
}

/// A level's walk's visitor for diagnostics: every voxel and sub-voxel,
/// child grids' included.
struct AllVoxels<'n, 'f, const CHILD: bool> {
    nested: &'n Nested<'n>,
    level: usize,
    tops: &'n [Top],
    ray: &'n Ray,
    sub: SubRay,
    f: &'f mut dyn FnMut(usize, usize, Option<usize>, CellSpan) -> ControlFlow<()>,
}

impl<const CHILD: bool> Visit for AllVoxels<'_, '_, CHILD> {
    const ALL_VOXELS: bool = true;
    const COUNT: bool = false;

    fn voxel(&mut self, p: usize, occupied: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let level = self.level;
        let cell = self.sub.clamped::<CHILD>(self.sub.cell(next));
        if !occupied {
            return (self.f)(level, p, None, cell);
        }
        let top = self.tops[p];
        if top.pad != 0 {
            let k = top.first as usize;
            let within = (cell.enter(), cell.exit().min(Fixed::ONE));
            let Some((child, walk, sub)) =
                self.nested.child_walk(k, self.ray, &self.sub.span, within)
            else {
                return ControlFlow::Continue(());
            };
            let mut v = AllVoxels::<true> {
                nested: self.nested,
                level: k + 1,
                tops: child.tops,
                ray: self.ray,
                sub,
                f: &mut *self.f,
            };
            return walk.run(&child.bits, &mut v, &mut Stats::default());
        }
        let f = &mut *self.f;
        let sub = &self.sub;
        sub.sub_walk(p, top, next, false, &mut Stats::default(), |s, cell| {
            f(level, p, Some(s), sub.clamped::<CHILD>(cell))
        })
    }
}
