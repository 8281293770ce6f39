//! The paper's model applied to a synthetic scene: the counts (5a), (6),
//! (7a), (7b), (8) and the times (10), (15), (16) it predicts at n, and the
//! space (13) with our structures' sizes. The equations are grid-build's
//! (`cost`), the ones `auto` uses; this module only feeds them a scene.

use grid_build::{
    Calibration, CostModel, Geometry, OperationCounts, RayStarts, SpaceTerms, objects_crossed,
};
use grid_core::Grid;

use crate::synth::SynthScene;

/// Sweep points either side of the model's optimum, a factor √2 apart.
pub(crate) const SWEEP_HALF_WIDTH: i32 = 4;

/// The finest n a sweep tries.
pub(crate) const SWEEP_MAX_N: f64 = 1024.0;

/// Largest n the model's minimisation considers (the paper: 50–1000).
const MODEL_MAX_N: f64 = 2000.0;

/// A synthetic scene and a ray set, in the model's terms.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Setting {
    /// N, α, χ (the unit cube is the model's unit-volume box) and ρ by (16).
    pub(crate) geometry: Geometry,
    /// ρ₀: mean length of the rays in the empty cube.
    pub(crate) rho0: f64,
    /// Where the rays start ((7b) for rays inside).
    pub(crate) starts: RayStarts,
}

impl Setting {
    pub(crate) fn of(s: &SynthScene, rho0: f64, starts: RayStarts) -> Setting {
        Setting {
            geometry: Geometry::with_chord(
                s.len() as f64,
                s.mean_area(),
                s.mean_circumference(),
                rho0,
            ),
            rho0,
            starts,
        }
    }

    /// N.
    pub(crate) fn big_n(&self) -> f64 {
        self.geometry.objects
    }

    /// δ = αNρ₀/2 (§IV, t₀).
    pub(crate) fn delta(&self) -> f64 {
        objects_crossed(self.geometry.objects, self.geometry.area, self.rho0)
    }

    /// (16): ρ.
    pub(crate) fn rho(&self) -> f64 {
        self.geometry.ray_length
    }

    /// (6), (8) (+ (7b) for rays starting inside) and (7a) − (8), at ρ.
    pub(crate) fn counts(&self, n: f64, rho: f64) -> OperationCounts {
        self.geometry.counts(n, rho, self.starts)
    }

    /// (10) with (15) and (16): predicted ns per ray at n.
    pub(crate) fn time(&self, cal: &Calibration, m: &CostModel, n: f64) -> f64 {
        cal.t0(self.delta()) + m.time_of(&self.counts(n, self.rho()))
    }

    /// The n minimising (10), by scanning (the paper: "numerically
    /// minimizing (10)"): finer than `auto`'s integer scan above n = 100,
    /// and not limited by a memory budget.
    pub(crate) fn n_opt(&self, cal: &Calibration, m: &CostModel) -> f64 {
        self.scan(cal, m, |n| n + if n < 100.0 { 1.0 } else { n * 0.01 })
    }

    /// [`Setting::n_opt`] to 0.1%: a geometric scan over 1…[`MODEL_MAX_N`]
    /// (local slopes of n against N need more than integer n at n ≈ 4).
    pub(crate) fn n_opt_fine(&self, cal: &Calibration, m: &CostModel) -> f64 {
        self.scan(cal, m, |n| n * 1.001)
    }

    /// The least of (10) at n = 1, next(1), next(next(1)), … up to
    /// [`MODEL_MAX_N`].
    fn scan(&self, cal: &Calibration, m: &CostModel, next: impl Fn(f64) -> f64) -> f64 {
        let mut best = (f64::INFINITY, 1.0);
        let mut n = 1.0;
        while n <= MODEL_MAX_N {
            let t = self.time(cal, m, n);
            if t < best.0 {
                best = (t, n);
            }
            n = next(n);
        }
        best.1
    }

    /// (5a): references per object.
    pub(crate) fn refs(&self, n: f64) -> f64 {
        self.geometry.references_per_object(n)
    }

    /// (13) with our structures' sizes, read off a built grid.
    pub(crate) fn space(&self, n: f64, sizes: &Sizes) -> SpaceTerms {
        let model = CostModel {
            s_b: sizes.s_b,
            s_h_over_lambda: sizes.s_h,
            s_r: sizes.s_r,
            s_o: sizes.s_o,
            ..CostModel::MEASURED
        };
        model.space_terms(&self.geometry, n)
    }
}

/// Bytes of our structures, read off a built grid: (13)'s s_b, s_h/λ, s_r, s_o.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sizes {
    pub(crate) s_b: f64,
    pub(crate) s_h: f64,
    pub(crate) s_r: f64,
    pub(crate) s_o: f64,
}

impl Sizes {
    pub(crate) fn of(g: &Grid) -> Sizes {
        let m = g.memory_bytes();
        let refs = g.references().max(1) as f64;
        let objects = (g.triangles().len() + g.polygons().len()).max(1) as f64;
        Sizes {
            s_b: m.bit_table as f64 / g.spec().voxel_count() as f64,
            s_h: m.voxel_table as f64 / refs,
            s_r: m.references as f64 / refs,
            s_o: m.objects as f64 / objects,
        }
    }
}

/// The geometric sweep √2^k·n₀ for |k| ≤ half, deduplicated, n ≥ 1.
pub(crate) fn sweep_around(n0: f64, half: i32, max: f64) -> Vec<u32> {
    let mut v: Vec<u32> = (-half..=half)
        .map(|k| (n0 * 2f64.powf(f64::from(k) / 2.0)).round().clamp(1.0, max) as u32)
        .collect();
    v.dedup();
    v
}
