//! The geometry of a grid: its box and its per-axis resolution (paper §II:
//! "subdivide the space being traced into equally sized subvolumes or
//! voxels"). The paper uses n×n×n cubes; per-axis resolution (nx, ny, nz) is
//! the modern generalisation, and [`GridSpec::cubic`] picks it so voxels are
//! as near cubes as the box allows. [`GridSpec::uniform`] keeps n×n×n.
//!
//! Voxel (i, j, k) has linear index `p = i + nx·(j + ny·k)`; the next-cell
//! loop keeps `p` up to date by adding the strides `±1`, `±nx`, `±nx·ny`.

use core::ops::Range;

use glam::{DVec3, Vec3};

use crate::error::GridError;

/// Largest resolution along one axis. Keeps the fixed-point range proof (see
/// [`crate::FRACTION_BITS`]) simple and the bit table addressable on 32-bit
/// targets.
pub const MAX_AXIS_RESOLUTION: u32 = 1 << 16;

/// Largest number of voxels (2^31): linear indices fit in `u32` and in
/// `usize` on every supported target, and the bit table stays below 256 MiB.
pub const MAX_VOXELS: u64 = 1 << 31;

/// Voxels used for overlap tests are grown by this fraction of a voxel on
/// every side. The ray's entry and exit of a voxel are computed in a
/// different way (fixed-point walk, f32 plane hits) than the builder's exact
/// f64 overlap tests; listing primitives that come this close keeps the two
/// views consistent at voxel walls at the cost of a few extra references.
pub const OVERLAP_MARGIN: f64 = 1e-4;

/// An axis-aligned box with finite corners and `min <= max` on every axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    min: Vec3,
    max: Vec3,
}

impl Aabb {
    /// Makes a box, rejecting non-finite corners and `min > max`.
    pub fn new(min: Vec3, max: Vec3) -> Result<Aabb, GridError> {
        if !min.is_finite() || !max.is_finite() || min.cmpgt(max).any() {
            return Err(GridError::BadBounds {
                min: min.to_array(),
                max: max.to_array(),
            });
        }
        Ok(Aabb { min, max })
    }

    /// The smallest box holding all `points`, or `None` for no points or a
    /// non-finite point.
    pub fn around(points: impl IntoIterator<Item = Vec3>) -> Option<Aabb> {
        let mut min = Vec3::INFINITY;
        let mut max = Vec3::NEG_INFINITY;
        // No early exit: a branch-free loop over millions of points is
        // faster, and a non-finite point is rare.
        let mut finite = true;
        for p in points {
            finite &= p.is_finite();
            min = min.min(p);
            max = max.max(p);
        }
        if !finite {
            return None;
        }
        Aabb::new(min, max).ok()
    }

    /// Minimum corner.
    pub fn min(&self) -> Vec3 {
        self.min
    }

    /// Maximum corner.
    pub fn max(&self) -> Vec3 {
        self.max
    }

    /// `max - min`.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// The box grown by `margin` on every side (a negative margin is not
    /// allowed to invert it).
    pub fn padded(&self, margin: Vec3) -> Aabb {
        let min = self.min - margin.max(Vec3::ZERO);
        let max = self.max + margin.max(Vec3::ZERO);
        Aabb { min, max }
    }
}

/// A grid's box and resolution. Every value is valid: a box with positive
/// extent on every axis, 1 ≤ n ≤ [`MAX_AXIS_RESOLUTION`] per axis and at
/// most [`MAX_VOXELS`] voxels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec {
    bounds: Aabb,
    resolution: [u32; 3],
}

impl GridSpec {
    /// A grid over `bounds` with `resolution` = [nx, ny, nz] voxels.
    pub fn new(bounds: Aabb, resolution: [u32; 3]) -> Result<GridSpec, GridError> {
        if bounds.extent().cmple(Vec3::ZERO).any() {
            return Err(GridError::BadBounds {
                min: bounds.min.to_array(),
                max: bounds.max.to_array(),
            });
        }
        // Saturating: three u32 axes can overflow u64 (a panic in debug
        // builds, found by fuzzing `Grid::from_bytes`).
        let voxels = resolution
            .iter()
            .fold(1u64, |v, &n| v.saturating_mul(u64::from(n)));
        if resolution
            .iter()
            .any(|&n| n == 0 || n > MAX_AXIS_RESOLUTION)
            || voxels > MAX_VOXELS
        {
            return Err(GridError::BadResolution { resolution });
        }
        Ok(GridSpec { bounds, resolution })
    }

    /// The paper's n×n×n grid (voxels are cubes only if the box is one).
    pub fn uniform(bounds: Aabb, n: u32) -> Result<GridSpec, GridError> {
        GridSpec::new(bounds, [n; 3])
    }

    /// About `target_voxels` voxels, as near cubic as the box allows: each
    /// axis gets `round(extent / side)` voxels (at least 1) for the cube side
    /// `side = (volume / target)^(1/3)`, capped at the supported maximum.
    pub fn cubic(bounds: Aabb, target_voxels: u64) -> Result<GridSpec, GridError> {
        let e = bounds.extent().as_dvec3();
        if e.cmple(DVec3::ZERO).any() {
            return Err(GridError::BadBounds {
                min: bounds.min.to_array(),
                max: bounds.max.to_array(),
            });
        }
        let target = target_voxels.clamp(1, MAX_VOXELS) as f64;
        // An axis shorter than half the cube side would round to 0 voxels
        // and is given 1; the target is then shared out among the other
        // axes alone (cube side of the remaining face or length), or a flat
        // box would get about side / extent times the target (thousands of
        // times it for a padded planar scene).
        let mut thin = [false; 3];
        let mut side = libm::cbrt(e.x * e.y * e.z / target);
        for _ in 0..3 {
            let now_thin: [bool; 3] = core::array::from_fn(|a| thin[a] || e[a] / side < 0.5);
            if now_thin == thin {
                break;
            }
            thin = now_thin;
            let wide = (0..3).filter(|&a| !thin[a]);
            let (product, axes) = wide.fold((1.0, 0), |(p, k), a| (p * e[a], k + 1));
            if axes == 0 {
                break;
            }
            side = libm::pow(product / target, 1.0 / f64::from(axes));
        }
        let mut res = [0u32; 3];
        for (a, r) in res.iter_mut().enumerate() {
            let n = if thin[a] {
                1.0
            } else {
                libm::round(e[a] / side).clamp(1.0, f64::from(MAX_AXIS_RESOLUTION))
            };
            *r = n as u32;
        }
        // Rounding up on three axes can overshoot the voxel cap; shrink the
        // largest axis until it fits.
        while res.iter().map(|&n| u64::from(n)).product::<u64>() > MAX_VOXELS {
            let a = (0..3).max_by_key(|&a| res[a]).unwrap_or(0);
            res[a] -= res[a].div_ceil(8).max(1);
        }
        GridSpec::new(bounds, res)
    }

    /// The box the grid covers.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// [nx, ny, nz].
    pub fn resolution(&self) -> [u32; 3] {
        self.resolution
    }

    /// nx·ny·nz.
    pub fn voxel_count(&self) -> usize {
        self.resolution.iter().map(|&n| n as usize).product()
    }

    /// Size of one voxel along each axis, in f64.
    pub(crate) fn cell_size(&self) -> DVec3 {
        let n = DVec3::new(
            f64::from(self.resolution[0]),
            f64::from(self.resolution[1]),
            f64::from(self.resolution[2]),
        );
        // The extent in f64, not `Aabb::extent`'s f32: max − min rounded to
        // f32 can put the far faces of the box the walk sees off the box's
        // real faces (by up to half an ulp of the extent), so that a triangle
        // strictly inside the box lay on or beyond the walk's face and was
        // missed (found by fuzzing `Grid::from_bytes`: a box from −5877.5 to
        // 6.1e-10 whose f32 extent ends the walk at 0, with a triangle at 0).
        (self.bounds.max.as_dvec3() - self.bounds.min.as_dvec3()) / n
    }

    /// Linear index strides: `[1, nx, nx·ny]`.
    pub(crate) fn strides(&self) -> [usize; 3] {
        let [nx, ny, _] = self.resolution;
        [1, nx as usize, nx as usize * ny as usize]
    }

    /// Linear index of voxel (i, j, k).
    pub fn linear_index(&self, v: [u32; 3]) -> usize {
        let s = self.strides();
        v[0] as usize * s[0] + v[1] as usize * s[1] + v[2] as usize * s[2]
    }

    /// Voxel (i, j, k) of a linear index.
    pub fn voxel_of(&self, p: usize) -> [u32; 3] {
        let [nx, ny, _] = self.resolution.map(|n| n as usize);
        [
            (p % nx) as u32,
            (p / nx % ny) as u32,
            (p / (nx * ny)) as u32,
        ]
    }

    /// The closed box used to decide which primitives a voxel lists: the
    /// voxel grown by [`OVERLAP_MARGIN`] of its size on every side.
    pub fn overlap_box(&self, v: [u32; 3]) -> (DVec3, DVec3) {
        let cell = self.cell_size();
        let lo = self.bounds.min.as_dvec3()
            + DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])) * cell;
        let margin = cell * OVERLAP_MARGIN;
        (lo - margin, lo + cell + margin)
    }

    /// The voxels whose overlap boxes can touch the box `[lo, hi]`: per-axis
    /// index ranges, clamped to the grid. Empty if the box lies outside.
    pub fn voxel_range(&self, lo: Vec3, hi: Vec3) -> [Range<u32>; 3] {
        let cell = self.cell_size();
        let min = self.bounds.min.as_dvec3();
        // Called for every primitive of a build: unrolled by hand (a
        // `from_fn` closure was not inlined) and without libm's floor.
        let axis = |a: usize| index_range(lo[a], hi[a], min[a], cell[a], self.resolution[a]);
        [axis(0), axis(1), axis(2)]
    }
}

/// The cells `0..n` of size `cell` from `min` along one axis whose overlap
/// intervals (grown by [`OVERLAP_MARGIN`] of a cell) touch `[lo, hi]`;
/// empty if none does.
#[inline]
fn index_range(lo: f32, hi: f32, min: f64, cell: f64, n: u32) -> Range<u32> {
    let first = (f64::from(lo) - min) / cell - OVERLAP_MARGIN;
    let last = (f64::from(hi) - min) / cell + OVERLAP_MARGIN;
    // Also catches NaN from a degenerate box.
    if last < 0.0 || first >= f64::from(n) || first.partial_cmp(&last).is_none_or(|o| o.is_gt()) {
        return 0..0;
    }
    // Both are now finite or ±inf with first <= last, last >= 0 and
    // first < n: clamped into [0, n - 1] they floor by truncation.
    let first = first.clamp(0.0, f64::from(n - 1)) as u32;
    let last = last.clamp(0.0, f64::from(n - 1)) as u32;
    first..last + 1
}

/// Largest subdivision of one voxel along an axis in a nested grid, as a
/// power of two (2^4 = 16 sub-voxels per axis, 4096 per voxel): enough to
/// give the densest voxel of the shared scenes a list of a few triangles,
/// and small enough that a voxel's sub-voxel index fits in 12 bits.
pub const MAX_SUBDIVISION_LOG2: u8 = 4;

/// The sub-grid of one voxel of a nested grid: the voxel cut into
/// 2^l per axis equal sub-voxels (paper's voxels, one level down). Every
/// value is valid: its parent voxel lies in the grid and each `l` is at
/// most [`MAX_SUBDIVISION_LOG2`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubGrid {
    /// The parent voxel's minimum corner.
    min: DVec3,
    /// The size of one sub-voxel.
    cell: DVec3,
    /// log2 of the sub-resolution on each axis.
    log2: [u8; 3],
}

impl SubGrid {
    /// log2 of the resolution on each axis.
    pub fn log2_resolution(&self) -> [u8; 3] {
        self.log2
    }

    /// Sub-voxels per axis.
    pub fn resolution(&self) -> [u32; 3] {
        self.log2.map(|l| 1 << l)
    }

    /// The box the sub-voxels tile: the parent voxel's.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let r = DVec3::new(
            f64::from(1u32 << self.log2[0]),
            f64::from(1u32 << self.log2[1]),
            f64::from(1u32 << self.log2[2]),
        );
        (self.min, self.min + self.cell * r)
    }

    /// Number of sub-voxels.
    pub fn cell_count(&self) -> usize {
        1 << (self.log2[0] + self.log2[1] + self.log2[2])
    }

    /// Linear index of sub-voxel (a, b, c): `a + rx·(b + ry·c)`.
    pub fn linear_index(&self, v: [u32; 3]) -> usize {
        let [rx, ry, _] = self.resolution().map(|r| r as usize);
        v[0] as usize + rx * (v[1] as usize + ry * v[2] as usize)
    }

    /// Sub-voxel (a, b, c) of a linear index.
    pub fn cell_of(&self, k: usize) -> [u32; 3] {
        let [rx, ry, _] = self.resolution().map(|r| r as usize);
        [
            (k % rx) as u32,
            (k / rx % ry) as u32,
            (k / (rx * ry)) as u32,
        ]
    }

    /// The closed box deciding which primitives a sub-voxel lists: the
    /// sub-voxel grown by [`OVERLAP_MARGIN`] of its size on every side, as
    /// [`GridSpec::overlap_box`] does for voxels.
    pub fn overlap_box(&self, v: [u32; 3]) -> (DVec3, DVec3) {
        let lo =
            self.min + DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])) * self.cell;
        let margin = self.cell * OVERLAP_MARGIN;
        (lo - margin, lo + self.cell + margin)
    }

    /// The sub-voxels whose overlap boxes can touch the box `[lo, hi]`,
    /// clamped to the sub-grid: per-axis index ranges, empty if the box
    /// lies outside.
    pub fn cell_range(&self, lo: Vec3, hi: Vec3) -> [Range<u32>; 3] {
        let axis =
            |a: usize| index_range(lo[a], hi[a], self.min[a], self.cell[a], 1 << self.log2[a]);
        [axis(0), axis(1), axis(2)]
    }
}

impl GridSpec {
    /// The sub-grid of voxel `v` cut into `2^log2[a]` sub-voxels on each
    /// axis; `None` for a voxel outside the grid or a `log2` above
    /// [`MAX_SUBDIVISION_LOG2`].
    pub fn subgrid(&self, v: [u32; 3], log2: [u8; 3]) -> Option<SubGrid> {
        if (0..3).any(|a| v[a] >= self.resolution[a] || log2[a] > MAX_SUBDIVISION_LOG2) {
            return None;
        }
        let cell = self.cell_size();
        let min = self.bounds.min.as_dvec3()
            + DVec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2])) * cell;
        let r = DVec3::new(
            f64::from(1u32 << log2[0]),
            f64::from(1u32 << log2[1]),
            f64::from(1u32 << log2[2]),
        );
        Some(SubGrid {
            min,
            cell: cell / r,
            log2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb {
        Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap()
    }

    #[test]
    fn rejects_bad_specs() {
        assert!(Aabb::new(Vec3::ONE, Vec3::ZERO).is_err());
        assert!(Aabb::new(Vec3::ZERO, Vec3::splat(f32::INFINITY)).is_err());
        let flat = Aabb::new(Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0)).unwrap();
        assert!(GridSpec::new(flat, [2, 2, 2]).is_err());
        assert!(GridSpec::new(unit(), [0, 1, 1]).is_err());
        assert!(GridSpec::new(unit(), [MAX_AXIS_RESOLUTION + 1, 1, 1]).is_err());
        assert!(GridSpec::new(unit(), [1 << 11, 1 << 11, 1 << 10]).is_err());
        // Axes whose product overflows u64 are refused, not a panic.
        assert!(GridSpec::new(unit(), [u32::MAX; 3]).is_err());
    }

    #[test]
    fn cubic_follows_extent() {
        let b = Aabb::new(Vec3::ZERO, Vec3::new(4.0, 2.0, 1.0)).unwrap();
        let s = GridSpec::cubic(b, 8 * 64).unwrap();
        assert_eq!(s.resolution(), [16, 8, 4]);
        let huge = GridSpec::cubic(b, u64::MAX).unwrap();
        assert!(huge.voxel_count() as u64 <= MAX_VOXELS);
    }

    #[test]
    fn cubic_keeps_the_target_for_flat_and_thin_boxes() {
        // A padded planar scene: 2 × 2 × 4e-5. Before, the thin axis took 1
        // voxel and the others the full cube count: 1e6 voxels asked, 2.3e8 given.
        let flat = Aabb::new(Vec3::ZERO, Vec3::new(2.0, 2.0, 4e-5)).unwrap();
        for target in [1u64, 100, 10_000, 1_000_000] {
            let s = GridSpec::cubic(flat, target).unwrap();
            let [nx, ny, nz] = s.resolution();
            assert_eq!(nz, 1);
            assert_eq!(nx, ny);
            let got = s.voxel_count() as f64;
            assert!(
                got <= 1.1 * target as f64 + 4.0 * libm::sqrt(target as f64) + 1.0,
                "{target}: {:?}",
                s.resolution()
            );
        }
        // A thin rod: only its long axis is divided.
        let rod = Aabb::new(Vec3::ZERO, Vec3::new(1e-4, 1e-4, 3.0)).unwrap();
        assert_eq!(
            GridSpec::cubic(rod, 1000).unwrap().resolution(),
            [1, 1, 1000]
        );
        // Boxes with no thin axis are unchanged.
        let b = Aabb::new(Vec3::ZERO, Vec3::new(4.0, 2.0, 1.0)).unwrap();
        assert_eq!(GridSpec::cubic(b, 8 * 64).unwrap().resolution(), [16, 8, 4]);
    }

    #[test]
    fn cells_tile_the_box_exactly() {
        // max − min is 5877.519 in f32 but 5877.51904296936... in f64: the
        // voxels must end at max, not at min + the f32 extent (which is 0).
        let b = Aabb::new(
            Vec3::new(-1e-5, -1e-5, -5877.519),
            Vec3::new(1.00001, 1.00001, 6.1035155e-10),
        )
        .unwrap();
        let s = GridSpec::new(b, [3, 2, 1]).unwrap();
        let top = b.min.as_dvec3().z + s.cell_size().z;
        assert!((top - 6.1035155e-10f32 as f64).abs() < 1e-12, "{top}");
    }

    #[test]
    fn index_round_trip() {
        let s = GridSpec::new(unit(), [3, 5, 7]).unwrap();
        for p in 0..s.voxel_count() {
            assert_eq!(s.linear_index(s.voxel_of(p)), p);
        }
    }

    #[test]
    fn voxel_range_clamps() {
        let s = GridSpec::uniform(unit(), 10).unwrap();
        let r = s.voxel_range(Vec3::splat(0.25), Vec3::splat(0.35));
        assert_eq!(r[0], 2..4);
        let outside = s.voxel_range(Vec3::splat(2.0), Vec3::splat(3.0));
        assert!(outside[0].is_empty());
        let all = s.voxel_range(Vec3::splat(-1.0), Vec3::splat(2.0));
        assert_eq!(all[1], 0..10);
    }
}
