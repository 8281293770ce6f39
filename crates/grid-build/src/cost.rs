//! Choosing the grid resolution by the paper's cost model (§III).
//!
//! Time per ray, equation (10), with n voxels per side of a unit-cube scene:
//! ```text
//! t = t₀ + 3/2·t_x·ρ·n + 3/2·N·{ (t_r + t_i/2)·ρα
//!       + [ρχ·t_i/2 + α·t_i + ρχ·t_r/4]·n⁻¹ + t_i·(ρ + χ/2)·n⁻² + 2/3·t_i·n⁻³ }
//! ```
//! and space per object, equation (13):
//! ```text
//! s = s_b·n³/N + (s_h/λ + s_r)·(3/2·α·n² + 3/4·χ·n + 1) + s_o
//! ```
//! N is the number of (non-degenerate) primitives, α their mean area, χ their
//! mean circumference, ρ the mean length of a ray inside the scene (16).
//!
//! Real scenes are not unit cubes, and our grids have cubic voxels with per-axis
//! resolution: lengths are measured in units of L = ∛(volume of the box), so
//! the box has unit volume, and n is the model's "voxels per side": the grid
//! has about n³ voxels, as near cubic as the box allows
//! ([`grid_core::GridSpec::cubic`]).
//!
//! `auto` minimises (10) over integer n (the paper: "Values for n were
//! calculated by numerically minimizing (10)"), then checks the memory the
//! build will need against the budget and takes the largest n that fits.
//!
//! The unit costs t_x, t_i, t_r are [`CostModel::MEASURED`]: calibrated on
//! this project's machine by `gridtrace analyze calibrate` (docs/analysis.md),
//! once, and kept here; rerun it on another machine and pass the result as
//! the `scene` crate's `GridOptions::model`.

use std::fmt;
use std::str::FromStr;

use grid_core::{Aabb, GridError, GridSpec, Layout, MAX_AXIS_RESOLUTION, MAX_VOXELS};

/// The unit costs and sizes of equations (10) and (13).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostModel {
    /// t_x: one next-cell step with its bit test, ns.
    pub t_x: f64,
    /// t_i: one initial intersection calculation (a triangle test), ns.
    pub t_i: f64,
    /// t_r: one repeated check answered by the ray signature, ns.
    pub t_r: f64,
    /// s_b: bytes per voxel in the bit table.
    pub s_b: f64,
    /// s_h / λ: bytes of voxel table per reference (hash entry over load
    /// factor, counted per reference as the paper does — an upper bound,
    /// since several references share a voxel's entry).
    pub s_h_over_lambda: f64,
    /// s_r: bytes per reference (the id, plus its share of list offsets).
    pub s_r: f64,
    /// s_o: bytes per object (a triangle's three vertices and the caller's
    /// number of it).
    pub s_o: f64,
}

impl CostModel {
    /// Unit costs calibrated by `gridtrace analyze calibrate` on this
    /// project's 2-core x86_64 machine (2026-12-13, rustc 1.95, release,
    /// nothing else running, after the four-wide list tests of commit
    /// 6599176: see docs/analysis.md; three calibrations agreed within 4%).
    /// They are *in situ* values: least squares of the measured time per
    /// ray of 10,000 random squares as 20,000 triangles, n = 8..128, on the
    /// counted steps and checks, with t_r/t_i fixed at its micro-measured
    /// ratio. The micro-measurements from the caches (t_x ≈ 1.2 ns,
    /// t_i ≈ 2.9 ns, t_r ≈ 5 ns) underestimate a real scene's per-step cost
    /// many times over: each step of an incoherent ray through a large bit
    /// table and voxel hash is a cache miss. Sizes are those of the data structures:
    /// 1/8 byte per voxel bit; the open hash's 8-byte entry at its mean
    /// load (λ between 1/4 and 1/2, a power-of-two table: 3/8 on average); a
    /// 4-byte id plus a 4-byte offset; 36 bytes per triangle and 4 for its
    /// number (the grid stores triangles in its own order).
    pub const MEASURED: CostModel = CostModel {
        t_x: T_X_NS,
        t_i: T_I_NS,
        t_r: T_R_NS,
        s_b: 1.0 / 8.0,
        s_h_over_lambda: 8.0 / 0.375,
        s_r: 8.0,
        s_o: 40.0,
    };

    /// Equation (10) without the constant t₀ (which does not depend on n):
    /// predicted ns per ray at `n` voxels per side.
    pub fn time_per_ray(&self, g: &Geometry, n: f64) -> f64 {
        let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
        let (ti, tr) = (self.t_i, self.t_r);
        1.5 * self.t_x * rho * n
            + 1.5
                * big_n
                * ((tr + ti / 2.0) * rho * a
                    + (rho * c * ti / 2.0 + a * ti + rho * c * tr / 4.0) / n
                    + ti * (rho + c / 2.0) / (n * n)
                    + 2.0 / 3.0 * ti / (n * n * n))
    }

    /// Equation (5a) summed over the scene: predicted references at `n`.
    pub fn references(&self, g: &Geometry, n: f64) -> f64 {
        g.objects * (1.5 * g.area * n * n + 0.75 * g.circumference * n + 1.0)
    }

    /// Equation (13): predicted bytes per object at `n`.
    pub fn bytes_per_object(&self, g: &Geometry, n: f64) -> f64 {
        let per_object = self.references(g, n) / g.objects.max(1.0);
        self.s_b * n * n * n / g.objects.max(1.0)
            + (self.s_h_over_lambda + self.s_r) * per_object
            + self.s_o
    }
}

/// t_x in ns: in situ, a next-cell step with its bit test and its share of
/// the voxel-table lookups (`analyze calibrate`, "t_x").
const T_X_NS: f64 = 14.7;
/// t_i in ns: in situ, one watertight triangle test ("t_i_triangle").
const T_I_NS: f64 = 4.77;
/// t_r in ns: in situ, one repeated check with its voxel lookup
/// ("t_r_triangle").
const T_R_NS: f64 = 8.05;

/// A scene's quantities in the model's units (the box scaled to unit volume).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    /// N.
    pub objects: f64,
    /// α, in units of L².
    pub area: f64,
    /// χ, in units of L.
    pub circumference: f64,
    /// ρ, in units of L: equation (16) with ρ₀ the mean chord of the box.
    pub ray_length: f64,
}

impl Geometry {
    /// From a scene's N, mean area and mean circumference (in the scene's
    /// own units) and the grid box. ρ₀ is the mean length of a random chord
    /// of the box, 4·volume/surface (Cauchy's formula; 2/3 for the unit
    /// cube), and ρ follows (16): ρ = ρ₀/δ·(1 − e^−δ) with δ = αNρ₀/2.
    pub fn new(objects: usize, mean_area: f64, mean_circumference: f64, bounds: &Aabb) -> Geometry {
        let e = bounds.extent().as_dvec3();
        let volume = e.x * e.y * e.z;
        let l = volume.cbrt();
        let surface = 2.0 * (e.x * e.y + e.y * e.z + e.z * e.x);
        let rho0 = 4.0 * volume / surface / l;
        let objects = objects as f64;
        let area = mean_area / (l * l);
        let delta = area * objects * rho0 / 2.0;
        let ray_length = if delta > 1e-9 {
            rho0 / delta * (1.0 - (-delta).exp())
        } else {
            rho0
        };
        Geometry {
            objects,
            area,
            circumference: mean_circumference / l,
            ray_length,
        }
    }
}

/// How the grid resolution is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Resolution {
    /// Minimise the paper's cost model (10) within the memory budget.
    #[default]
    Auto,
    /// About n³ voxels, as near cubic as the box allows (exactly n×n×n for a
    /// cubic box): the paper's n.
    Cubic(u32),
    /// Exactly nx × ny × nz.
    PerAxis([u32; 3]),
}

impl FromStr for Resolution {
    type Err = String;

    /// `auto`, `n` or `nx,ny,nz`.
    fn from_str(s: &str) -> Result<Resolution, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Resolution::Auto);
        }
        let parse = |x: &str| -> Result<u32, String> {
            match x.trim().parse::<u32>() {
                Ok(n) if (1..=MAX_AXIS_RESOLUTION).contains(&n) => Ok(n),
                _ => Err(format!(
                    "bad resolution {s:?}: expected auto, n or nx,ny,nz with 1 <= n <= {MAX_AXIS_RESOLUTION}"
                )),
            }
        };
        let parts: Vec<&str> = s.split(',').collect();
        match parts.as_slice() {
            [n] => Ok(Resolution::Cubic(parse(n)?)),
            [x, y, z] => Ok(Resolution::PerAxis([parse(x)?, parse(y)?, parse(z)?])),
            _ => Err(format!(
                "bad resolution {s:?}: expected auto, n or nx,ny,nz"
            )),
        }
    }
}

impl fmt::Display for Resolution {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Resolution::Auto => write!(f, "auto"),
            Resolution::Cubic(n) => write!(f, "{n}"),
            Resolution::PerAxis([x, y, z]) => write!(f, "{x},{y},{z}"),
        }
    }
}

/// The resolution chosen, with the model's predictions for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResolutionChoice {
    /// The grid to build.
    pub spec: GridSpec,
    /// The model's n (voxels per side of the unit-volume box) for `spec`.
    pub n: f64,
    /// Predicted ns per ray from (10), without t₀.
    pub predicted_ns_per_ray: f64,
    /// Predicted references from (5a).
    pub predicted_references: f64,
    /// Predicted bytes of the built grid from (13).
    pub predicted_bytes: f64,
    /// Set when the resolution asked for (or the model's optimum) would not
    /// fit the memory budget: the voxel count that was wanted.
    pub reduced_from: Option<u64>,
}

/// Bytes a build at `voxels` voxels and `references` references needs at its
/// peak; the same estimate the builder checks before allocating.
pub fn build_bytes(voxels: u64, references: f64, objects: f64, layout: Layout) -> f64 {
    let table = match layout {
        Layout::Hashed => 0.0,
        Layout::Dense => 4.0 * voxels as f64,
    };
    voxels as f64 / 8.0 + table + 32.0 * references + 40.0 * objects
}

/// Chooses the grid for a scene of `geometry` over `bounds`.
pub fn choose_resolution(
    resolution: Resolution,
    geometry: &Geometry,
    bounds: Aabb,
    layout: Layout,
    budget: u64,
    model: &CostModel,
) -> Result<ResolutionChoice, GridError> {
    let fits = |voxels: u64, n: f64| {
        build_bytes(
            voxels,
            model.references(geometry, n),
            geometry.objects,
            layout,
        ) <= budget as f64
    };
    let max_n = (MAX_VOXELS as f64).cbrt().floor();
    let mut spec = match resolution {
        Resolution::PerAxis(r) => GridSpec::new(bounds, r)?,
        Resolution::Cubic(n) => GridSpec::cubic(bounds, u64::from(n).pow(3))?,
        Resolution::Auto => {
            // (10) is smooth with one minimum; a scan over integers is cheap
            // (the paper's optimum lies in 50..1000) and needs no derivative.
            let mut best = (f64::INFINITY, 1.0);
            let mut n = 1.0;
            while n <= max_n {
                let t = model.time_per_ray(geometry, n);
                if t < best.0 {
                    best = (t, n);
                }
                n += 1.0;
            }
            let n = best.1;
            GridSpec::cubic(bounds, (n * n * n) as u64)?
        }
    };
    let n_of = |s: &GridSpec| (s.voxel_count() as f64).cbrt();
    let mut reduced_from = None;
    if !fits(spec.voxel_count() as u64, n_of(&spec)) {
        reduced_from = Some(spec.voxel_count() as u64);
        // The largest cubic grid that fits: shrink n by 2% steps (a
        // geometric search; memory grows with n² to n³).
        let mut n = n_of(&spec);
        loop {
            n = (n * 0.98).min(n - 1.0).max(1.0);
            let candidate = GridSpec::cubic(bounds, (n * n * n).ceil() as u64)?;
            if fits(candidate.voxel_count() as u64, n_of(&candidate)) || n <= 1.0 {
                spec = candidate;
                break;
            }
        }
    }
    let n = n_of(&spec);
    Ok(ResolutionChoice {
        spec,
        n,
        predicted_ns_per_ray: model.time_per_ray(geometry, n),
        predicted_references: model.references(geometry, n),
        predicted_bytes: model.bytes_per_object(geometry, n) * geometry.objects,
        reduced_from,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn unit() -> Aabb {
        Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap()
    }

    #[test]
    fn parses_resolutions() {
        assert_eq!("auto".parse::<Resolution>(), Ok(Resolution::Auto));
        assert_eq!(" 64 ".parse::<Resolution>(), Ok(Resolution::Cubic(64)));
        assert_eq!(
            "3,4,5".parse::<Resolution>(),
            Ok(Resolution::PerAxis([3, 4, 5]))
        );
        for bad in ["", "0", "-1", "a", "1,2", "1,2,3,4", "99999999"] {
            assert!(bad.parse::<Resolution>().is_err(), "{bad}");
        }
    }

    #[test]
    fn unit_cube_geometry() {
        let g = Geometry::new(0, 0.0, 0.0, &unit());
        assert!((g.ray_length - 2.0 / 3.0).abs() < 1e-12);
        // Large N: ρ → 2/(αN) (the paper, after (16)).
        let g = Geometry::new(1_000_000, 1e-3, 0.1, &unit());
        assert!((g.ray_length - 2.0 / (1e-3 * 1e6)).abs() < 1e-6);
    }

    #[test]
    fn auto_grows_with_n_and_respects_budget() {
        let m = CostModel::MEASURED;
        let small = Geometry::new(1000, 1e-4, 0.05, &unit());
        let large = Geometry::new(1_000_000, 1e-6, 0.005, &unit());
        let a = choose_resolution(
            Resolution::Auto,
            &small,
            unit(),
            Layout::Hashed,
            u64::MAX,
            &m,
        )
        .unwrap();
        let b = choose_resolution(
            Resolution::Auto,
            &large,
            unit(),
            Layout::Hashed,
            u64::MAX,
            &m,
        )
        .unwrap();
        assert!(b.n > a.n);
        // The optimum is a minimum of (10).
        for dn in [-2.0, 2.0] {
            assert!(m.time_per_ray(&small, a.n + dn) >= a.predicted_ns_per_ray);
        }
        // The paper's unscaled blow-up: every object spans the box.
        let huge = Geometry::new(1_000_000, 1.0, 4.0, &unit());
        let c = choose_resolution(
            Resolution::Cubic(200),
            &huge,
            unit(),
            Layout::Hashed,
            1 << 30,
            &m,
        )
        .unwrap();
        assert!(c.reduced_from.is_some());
        assert!(
            build_bytes(
                c.spec.voxel_count() as u64,
                m.references(&huge, c.n),
                1e6,
                Layout::Hashed
            ) <= (1u64 << 30) as f64
        );
    }
}
