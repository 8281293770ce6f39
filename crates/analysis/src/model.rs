//! The paper's model applied to a synthetic scene: the counts (5a), (6),
//! (7a), (7b), (8) and the times (10), (15), (16) it predicts at n, and the
//! space (13) with our structures' sizes.

use grid_build::CostModel;
use grid_core::Grid;

use crate::calibration::Calibration;
use crate::synth::SynthScene;

/// Sweep points either side of the model's optimum, a factor √2 apart.
pub(crate) const SWEEP_HALF_WIDTH: i32 = 4;

/// Largest n the model's minimisation considers (the paper: 50–1000).
const MODEL_MAX_N: f64 = 2000.0;

/// A synthetic scene's Geometry and ray set, in the model's terms.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Setting {
    pub(crate) big_n: f64,
    pub(crate) alpha: f64,
    pub(crate) chi: f64,
    /// ρ₀: mean length of the rays in the empty cube.
    pub(crate) rho0: f64,
    /// Rays start inside the cube (adds (7b)).
    pub(crate) inside: bool,
}

/// Counts the model predicts per ray at n, with ρ given.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Predicted {
    pub(crate) steps: f64,
    pub(crate) initial: f64,
    pub(crate) repeated: f64,
}

impl Setting {
    pub(crate) fn of(s: &SynthScene, rho0: f64, inside: bool) -> Setting {
        Setting {
            big_n: s.len() as f64,
            alpha: s.mean_area(),
            chi: s.mean_circumference(),
            rho0,
            inside,
        }
    }

    /// δ = αNρ₀/2 (§IV, t₀).
    pub(crate) fn delta(&self) -> f64 {
        self.alpha * self.big_n * self.rho0 / 2.0
    }

    /// (16): ρ = ρ₀/δ·(1 − e^(−δ)).
    pub(crate) fn rho(&self) -> f64 {
        let d = self.delta();
        if d > 1e-9 {
            self.rho0 / d * (1.0 - (-d).exp())
        } else {
            self.rho0
        }
    }

    /// (6), (8) (+ (7b) for rays starting inside) and (7a) − (8), at ρ.
    pub(crate) fn counts(&self, n: f64, rho: f64) -> Predicted {
        let (big_n, a, c) = (self.big_n, self.alpha, self.chi);
        let entering = 1.5 * rho * (a / 2.0 + c / (2.0 * n) + 1.0 / (n * n));
        let starting = if self.inside {
            1.5 * a / n + 0.75 * c / (n * n) + 1.0 / (n * n * n)
        } else {
            0.0
        };
        Predicted {
            steps: 1.5 * rho * n,
            initial: big_n * (entering + starting),
            repeated: big_n * 1.5 * rho * (a + c / (4.0 * n)),
        }
    }

    /// (10) with (15) and (16): predicted ns per ray at n.
    pub(crate) fn time(&self, cal: &Calibration, m: &CostModel, n: f64) -> f64 {
        let p = self.counts(n, self.rho());
        cal.t0(self.delta()) + m.t_x * p.steps + m.t_i * p.initial + m.t_r * p.repeated
    }

    /// The n minimising (10), by scanning (the paper: "numerically minimizing (10)").
    pub(crate) fn n_opt(&self, cal: &Calibration, m: &CostModel) -> f64 {
        let mut best = (f64::INFINITY, 1.0);
        let mut n = 1.0;
        while n <= MODEL_MAX_N {
            let t = self.time(cal, m, n);
            if t < best.0 {
                best = (t, n);
            }
            n += if n < 100.0 { 1.0 } else { n * 0.01 };
        }
        best.1
    }

    /// (5a): references per object.
    pub(crate) fn refs(&self, n: f64) -> f64 {
        1.5 * self.alpha * n * n + 0.75 * self.chi * n + 1.0
    }
}

/// (13) with our structures' sizes: bit table, hash entry per occupied
/// voxel (bounded by one per reference), reference, object.
pub(crate) fn space_model(s: &Setting, n: f64, sizes: &Sizes) -> [f64; 4] {
    let refs = s.refs(n);
    [
        sizes.s_b * n * n * n / s.big_n,
        sizes.s_h * refs,
        sizes.s_r * refs,
        sizes.s_o,
    ]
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
            s_h: m.hash as f64 / refs,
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
