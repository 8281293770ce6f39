//! The float traversal the paper's integer next-cell step is measured
//! against (issue 17): Amanatides and Woo's 3D-DDA ("A fast voxel
//! traversal algorithm for ray tracing", Eurographics 1987), the
//! tMax/tDelta walk of Fujimoto's and their papers, here so that it never
//! enters grid-core.
//!
//! Per ray: clip to the box, the entry voxel (X, Y, Z), per axis the ray
//! parameter `t_max` of the next wall crossing, the parameter `t_delta`
//! between crossings, the step ±1 and the `just_out` index that ends the
//! walk. The loop compares the three `t_max`, adds `t_delta` to the least,
//! steps that axis's index and compares it with `just_out`: float adds and
//! compares where the paper's loop has integer ones, and an index test
//! per step where the paper's has one limit test (§II, termination).
//!
//! Invariants: ties between axes go to x, then y, then z, as in grid-core's
//! loop, so that both visit the same voxels in the same order away from
//! rounding (the set-up is f64, as grid-core's; `t_max` and `t_delta` are
//! f32, as in Amanatides and Woo and pbrt); the linear index `p` is kept
//! beside (X, Y, Z) for the bit test, by the same strides as grid-core's.

use grid_core::{GridSpec, Ray};

/// Axes.
const AXES: usize = 3;

/// A ray set up for the float walk.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FloatDda {
    /// Linear index of the current voxel.
    p: usize,
    /// The voxel (X, Y, Z), as signed indices so that `just_out` can be −1.
    cell: [i32; AXES],
    /// +1, −1, or 0 for an axis the ray does not move along.
    step: [i32; AXES],
    /// The index one past the grid on the side the ray moves to.
    just_out: [i32; AXES],
    /// Strides added to `p` per step (wrapping, like grid-core's).
    stride: [usize; AXES],
    /// Ray parameter of the next wall crossing on each axis.
    t_max: [f32; AXES],
    /// Ray parameter between two crossings on each axis.
    t_delta: [f32; AXES],
}

impl FloatDda {
    /// The per-ray set-up, or `None` when the ray misses the grid's box
    /// within `[tmin, tmax]`.
    #[inline(always)]
    pub(crate) fn new(spec: &GridSpec, ray: &Ray) -> Option<FloatDda> {
        let (lo, hi) = (spec.bounds().min(), spec.bounds().max());
        let n = spec.resolution();
        let (org, dir) = (ray.origin(), ray.direction());
        let (t0, _) = clip(spec, ray)?;
        let strides = [
            spec.linear_index([1, 0, 0]),
            spec.linear_index([0, 1, 0]),
            spec.linear_index([0, 0, 1]),
        ];
        let mut walk = FloatDda {
            p: 0,
            cell: [0; AXES],
            step: [0; AXES],
            just_out: [i32::MIN; AXES],
            stride: [0; AXES],
            t_max: [f32::INFINITY; AXES],
            t_delta: [f32::INFINITY; AXES],
        };
        for a in 0..AXES {
            let size = f64::from(hi[a] - lo[a]) / f64::from(n[a]);
            let entry = f64::from(org[a]) + f64::from(dir[a]) * t0;
            let x = ((entry - f64::from(lo[a])) / size).floor();
            let cell = x.clamp(0.0, f64::from(n[a] - 1)) as i32;
            walk.cell[a] = cell;
            walk.p += cell as usize * strides[a];
            let d = f64::from(dir[a]);
            if d == 0.0 {
                continue;
            }
            let right = d > 0.0;
            let wall = f64::from(lo[a]) + f64::from(cell + i32::from(right)) * size;
            walk.t_max[a] = ((wall - f64::from(org[a])) / d) as f32;
            walk.t_delta[a] = (size / d.abs()) as f32;
            walk.step[a] = if right { 1 } else { -1 };
            walk.just_out[a] = if right { n[a] as i32 } else { -1 };
            walk.stride[a] = if right {
                strides[a]
            } else {
                strides[a].wrapping_neg()
            };
        }
        Some(walk)
    }

    /// Walks the voxels in order, calling `visit(p)` for each until it
    /// returns `false` or the ray leaves the grid (Amanatides and Woo's
    /// loop, ties to x, then y, then z). Returns the steps taken.
    #[inline(always)]
    pub(crate) fn run(self, mut visit: impl FnMut(usize) -> bool) -> u64 {
        self.walk::<false>(|p, _| visit(p))
    }

    /// [`FloatDda::run`], also telling `visit` the ray parameter where the
    /// ray leaves the voxel (the least `t_max`), for a walk that must know
    /// whether a hit lies in the voxel visited (the baseline of `edges`).
    #[inline(always)]
    pub(crate) fn run_spans(self, visit: impl FnMut(usize, f32) -> bool) -> u64 {
        self.walk::<true>(visit)
    }

    /// The loop of both: with `SPANS` false `visit` gets 0 for the exit,
    /// a constant, so `run`'s loop computes nothing it does not need.
    #[inline(always)]
    fn walk<const SPANS: bool>(self, mut visit: impl FnMut(usize, f32) -> bool) -> u64 {
        let FloatDda {
            mut p,
            cell: [mut x, mut y, mut z],
            step: [stx, sty, stz],
            just_out: [ox, oy, oz],
            stride: [px, py, pz],
            t_max: [mut tx, mut ty, mut tz],
            t_delta: [dx, dy, dz],
        } = self;
        let mut steps = 0;
        loop {
            if !visit(p, if SPANS { tx.min(ty).min(tz) } else { 0.0 }) {
                return steps;
            }
            if tx <= ty {
                if tx <= tz {
                    x += stx;
                    if x == ox {
                        return steps;
                    }
                    tx += dx;
                    p = p.wrapping_add(px);
                } else {
                    z += stz;
                    if z == oz {
                        return steps;
                    }
                    tz += dz;
                    p = p.wrapping_add(pz);
                }
            } else if ty <= tz {
                y += sty;
                if y == oy {
                    return steps;
                }
                ty += dy;
                p = p.wrapping_add(py);
            } else {
                z += stz;
                if z == oz {
                    return steps;
                }
                tz += dz;
                p = p.wrapping_add(pz);
            }
            steps += 1;
        }
    }
}

/// The part of `ray` inside `spec`'s box and its `[tmin, tmax]`, as ray
/// parameters in f64 (the slabs, as grid-core clips), or `None` when it
/// misses: the set-up of every walk of the analysis.
pub(crate) fn clip(spec: &GridSpec, ray: &Ray) -> Option<(f64, f64)> {
    let (lo, hi) = (spec.bounds().min(), spec.bounds().max());
    let (org, dir) = (ray.origin(), ray.direction());
    let (mut t0, mut t1) = (f64::from(ray.tmin()), f64::from(ray.tmax()));
    for a in 0..AXES {
        if dir[a] == 0.0 {
            if org[a] < lo[a] || org[a] > hi[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / f64::from(dir[a]);
        let u = (f64::from(lo[a]) - f64::from(org[a])) * inv;
        let v = (f64::from(hi[a]) - f64::from(org[a])) * inv;
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    (t0.partial_cmp(&t1)?.is_le()).then_some((t0, t1))
}

/// Whether bit `p` of a bit table of `u32` words is set (grid-core's
/// layout: bit `p % 32` of word `p / 32`), for the walks of the analysis
/// that stand beside grid-core's.
#[inline(always)]
pub(crate) fn bit(words: &[u32], p: usize) -> bool {
    words[p / 32] >> (p % 32) & 1 != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{parallel_rays, random_rays};
    use core::ops::ControlFlow;
    use glam::Vec3;
    use grid_core::{Aabb, Grid, Layout, VoxelLists};

    /// The voxels grid-core's walk visits.
    fn core_voxels(grid: &Grid, ray: &Ray) -> Vec<usize> {
        let mut out = Vec::new();
        grid.walk(ray, |v| {
            out.push(grid.spec().linear_index(v.voxel));
            ControlFlow::Continue(())
        });
        out
    }

    fn float_voxels(spec: &GridSpec, ray: &Ray) -> Vec<usize> {
        let mut out = Vec::new();
        if let Some(w) = FloatDda::new(spec, ray) {
            let steps = w.run(|p| {
                out.push(p);
                true
            });
            assert_eq!(steps as usize + 1, out.len());
        }
        out
    }

    /// On random rays, inside and from outside, over grids of several
    /// shapes, the float walk visits exactly grid-core's voxels, except
    /// where f32 rounding meets a near-tie of two crossings (a ray within
    /// rounding of a voxel edge or, at the exit, of the box's edge): at most
    /// 1 ray in 1,000 there, and even then the same entry voxel and a
    /// 6-connected path whose length differs by at most the last voxel.
    #[test]
    fn the_float_walk_visits_the_cores_voxels() {
        let mut rays = random_rays(3000, 5);
        rays.extend(parallel_rays(3000, Vec3::new(0.2, 0.3, 1.0), 6));
        rays.extend(parallel_rays(1000, Vec3::new(-0.7, 0.1, -0.2), 7));
        let (mut total, mut differ) = (0usize, 0usize);
        for res in [
            [1, 1, 1],
            [4, 4, 4],
            [7, 3, 11],
            [32, 32, 32],
            [128, 128, 128],
        ] {
            let spec = GridSpec::new(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), res).unwrap();
            let grid =
                Grid::new(spec, vec![], vec![], VoxelLists::empty(), Layout::Hashed).unwrap();
            for ray in &rays {
                let (want, got) = (core_voxels(&grid, ray), float_voxels(&spec, ray));
                total += 1;
                if want != got {
                    differ += 1;
                    assert_eq!(want.first(), got.first(), "{res:?} {ray:?}");
                    assert!(want.len().abs_diff(got.len()) <= 1, "{res:?} {ray:?}");
                    for w in got.windows(2) {
                        let (a, b) = (spec.voxel_of(w[0]), spec.voxel_of(w[1]));
                        let dist: u32 = (0..3).map(|i| a[i].abs_diff(b[i])).sum();
                        assert_eq!(dist, 1);
                    }
                }
            }
        }
        eprintln!("{differ} of {total} walks differ");
        assert!(differ * 1000 <= total, "{differ} of {total} rays differ");
    }

    #[test]
    fn axis_parallel_and_missing_rays() {
        let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), 4).unwrap();
        let ray = Ray::from_origin(Vec3::new(-1.0, 0.3, 0.6), Vec3::X).unwrap();
        let row: Vec<usize> = (0..4).map(|i| spec.linear_index([i, 1, 2])).collect();
        assert_eq!(float_voxels(&spec, &ray), row);
        let back = Ray::from_origin(Vec3::new(0.9, 0.3, 0.6), -Vec3::X).unwrap();
        let rev: Vec<usize> = row.iter().rev().copied().collect();
        assert_eq!(float_voxels(&spec, &back), rev);
        let miss = Ray::from_origin(Vec3::new(-1.0, 2.0, 0.5), Vec3::X).unwrap();
        assert!(FloatDda::new(&spec, &miss).is_none());
    }

    #[test]
    fn bits_are_read_as_grid_core_lays_them_out() {
        let words = [0b100u32, 1];
        assert!(bit(&words, 2) && bit(&words, 32));
        assert!(!bit(&words, 0) && !bit(&words, 33));
    }
}
