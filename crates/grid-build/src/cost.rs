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
//! (10) is computed term by term, as the paper derives it: the counts of
//! [`Geometry::counts`] ((6), (7b), (8), (7a)) weighed by
//! [`CostModel::time_of`]; its t₀ is (15) ([`ray_overhead`]) and its ρ
//! (16) ([`mean_ray_length`]). The analysis crate checks these against
//! counts and times measured on this implementation; it calls them, it
//! does not restate them.
//!
//! `auto` minimises (10) over integer n (the paper: "Values for n were
//! calculated by numerically minimizing (10)"), then checks the memory the
//! build will need against the budget and takes the largest n that fits.
//!
//! The unit costs t_x, t_i, t_r are [`CostModel::MEASURED`]: calibrated on
//! this project's machine by `gridtrace analyze calibrate` (docs/analysis.md),
//! once, and kept here. On another machine rerun it and read its
//! `calibration.csv` with [`crate::Calibration::read`], whose
//! `triangle_model` (or `polygon_model`) goes into the `scene` crate's
//! `GridOptions::model`.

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
    /// predicted ns per ray at `n` voxels per side, for rays of the mean
    /// length ρ of (16) that start anywhere in the box (the paper's (10)
    /// includes (7b)).
    pub fn time_per_ray(&self, g: &Geometry, n: f64) -> f64 {
        self.time_of(&g.counts(n, g.ray_length, RayStarts::Inside))
    }

    /// (10)'s weighting of a ray's operations, without t₀: t_x per step,
    /// t_i per initial check, t_r per repeated check. For predicted counts
    /// ([`Geometry::counts`]) or counted ones alike.
    pub fn time_of(&self, counts: &OperationCounts) -> f64 {
        self.t_x * counts.steps + self.t_i * counts.initial + self.t_r * counts.repeated
    }

    /// Equation (5a) summed over the scene: predicted references at `n`.
    pub fn references(&self, g: &Geometry, n: f64) -> f64 {
        g.objects * g.references_per_object(n)
    }

    /// Equation (13) term by term: predicted bytes per object at `n`.
    pub fn space_terms(&self, g: &Geometry, n: f64) -> SpaceTerms {
        let per_object = g.references_per_object(n);
        SpaceTerms {
            bit_table: self.s_b * n * n * n / g.objects.max(1.0),
            voxel_table: self.s_h_over_lambda * per_object,
            references: self.s_r * per_object,
            objects: self.s_o,
        }
    }

    /// Equation (13): predicted bytes per object at `n`.
    pub fn bytes_per_object(&self, g: &Geometry, n: f64) -> f64 {
        self.space_terms(g, n).total()
    }
}

/// Equation (13)'s terms: bytes per object at n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpaceTerms {
    /// s_b·n³/N: the bit table's share.
    pub bit_table: f64,
    /// s_h/λ per reference: the voxel table's share.
    pub voxel_table: f64,
    /// s_r per reference: the voxel lists.
    pub references: f64,
    /// s_o: the object itself.
    pub objects: f64,
}

impl SpaceTerms {
    /// Their sum, (13)'s s.
    pub fn total(&self) -> f64 {
        self.bit_table + self.voxel_table + self.references + self.objects
    }
}

/// The operations of one ray that (10) charges for: predicted by (6), (8),
/// (7b) and (7a) ([`Geometry::counts`]), or counted by grid-core's `stats`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OperationCounts {
    /// (6): next-cell steps.
    pub steps: f64,
    /// (8), plus (7b) for rays starting inside: initial intersection
    /// checks.
    pub initial: f64,
    /// (7a) − (8): repeated checks, answered by the ray signature.
    pub repeated: f64,
}

/// Where the rays of a set start, for (7b).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayStarts {
    /// Outside the box, as eye rays from a distant viewpoint: every voxel
    /// is entered through a wall.
    Outside,
    /// At random points inside, as secondary rays: (7b) adds the checks of
    /// the voxel each ray starts in.
    Inside,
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
    /// cube), and ρ follows (16).
    pub fn new(objects: usize, mean_area: f64, mean_circumference: f64, bounds: &Aabb) -> Geometry {
        let e = bounds.extent().as_dvec3();
        let volume = e.x * e.y * e.z;
        let l = volume.cbrt();
        let surface = 2.0 * (e.x * e.y + e.y * e.z + e.z * e.x);
        let rho0 = 4.0 * volume / surface / l;
        Geometry::with_chord(
            objects as f64,
            mean_area / (l * l),
            mean_circumference / l,
            rho0,
        )
    }

    /// From quantities already in the model's units (a box of unit
    /// volume, such as the analysis's unit cube), for rays whose mean chord
    /// through the empty box is ρ₀ = `chord`; ρ follows (16).
    pub fn with_chord(objects: f64, area: f64, circumference: f64, chord: f64) -> Geometry {
        let delta = objects_crossed(objects, area, chord);
        Geometry {
            objects,
            area,
            circumference,
            ray_length: mean_ray_length(chord, delta),
        }
    }

    /// Equation (5a): references per object at `n`, 3/2·α·n² + 3/4·χ·n + 1
    /// (the voxels an object's augmented volume overlaps).
    pub fn references_per_object(&self, n: f64) -> f64 {
        1.5 * self.area * n * n + 0.75 * self.circumference * n + 1.0
    }

    /// The operations (10) charges for, per ray at `n`, for rays of mean
    /// length `ray_length` inside the box up to their hit or exit (ρ: this
    /// geometry's own, from (16), or one measured): (6) 3/2·ρ·n steps;
    /// (8) 3/2·ρ·N·(α/2 + χ/(2n) + 1/n²) initial checks, plus (7b)
    /// N·(3/2·α/n + 3/4·χ/n² + 1/n³) for rays starting inside; (7a) − (8)
    /// 3/2·ρ·N·(α + χ/(4n)) repeated ones.
    pub fn counts(&self, n: f64, ray_length: f64, starts: RayStarts) -> OperationCounts {
        let (big_n, a, c, rho) = (self.objects, self.area, self.circumference, ray_length);
        let entering = 1.5 * rho * (a / 2.0 + c / (2.0 * n) + 1.0 / (n * n));
        let starting = match starts {
            RayStarts::Inside => 1.5 * a / n + 0.75 * c / (n * n) + 1.0 / (n * n * n),
            RayStarts::Outside => 0.0,
        };
        OperationCounts {
            steps: 1.5 * rho * n,
            initial: big_n * (entering + starting),
            repeated: big_n * 1.5 * rho * (a + c / (4.0 * n)),
        }
    }
}

/// δ = αNρ₀/2 (§IV, after (15)): the mean number of objects a chord of
/// length ρ₀ = `chord` crosses (a randomly oriented flat object of area α
/// shows α/2 on average).
pub fn objects_crossed(objects: f64, area: f64, chord: f64) -> f64 {
    area * objects * chord / 2.0
}

/// Equation (16): ρ = ρ₀/δ·(1 − e^−δ), the mean length of a ray up to its
/// first hit or its exit, for chords of mean length ρ₀ = `chord` that cross
/// δ objects on average ([`objects_crossed`]).
pub fn mean_ray_length(chord: f64, delta: f64) -> f64 {
    // Below this δ, 1 − e^−δ cancels to nothing and ρ is ρ₀.
    const NEGLIGIBLE_DELTA: f64 = 1e-9;
    if delta > NEGLIGIBLE_DELTA {
        chord / delta * (1.0 - (-delta).exp())
    } else {
        chord
    }
}

/// Equation (15)'s chance that a ray hits nothing: e^−δ.
pub fn miss_probability(delta: f64) -> f64 {
    (-delta).exp()
}

/// Equation (15): t₀ = t_s + t_e·e^−δ + t_l·(1 − e^−δ), from the cost of a
/// ray that misses (`t_miss` = t_s + t_e) and of one that ends on an
/// object (`t_hit` = t_s + t_l).
pub fn ray_overhead(t_miss: f64, t_hit: f64, delta: f64) -> f64 {
    let miss = miss_probability(delta);
    t_miss * miss + t_hit * (1.0 - miss)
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

    /// (10) as the paper prints it, expanded, against the sum of its terms.
    #[test]
    fn time_per_ray_is_the_papers_10() {
        let m = CostModel {
            t_x: 3.0,
            t_i: 7.0,
            t_r: 2.0,
            ..CostModel::MEASURED
        };
        for g in [
            Geometry::new(1000, 1e-4, 0.05, &unit()),
            Geometry::new(1_000_000, 1e-6, 0.005, &unit()),
            Geometry::with_chord(10.0, 0.3, 2.0, 0.5),
        ] {
            for n in [1.0, 7.0, 64.0, 1000.0] {
                let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
                let (ti, tr) = (m.t_i, m.t_r);
                let paper = 1.5 * m.t_x * rho * n
                    + 1.5
                        * big_n
                        * ((tr + ti / 2.0) * rho * a
                            + (rho * c * ti / 2.0 + a * ti + rho * c * tr / 4.0) / n
                            + ti * (rho + c / 2.0) / (n * n)
                            + 2.0 / 3.0 * ti / (n * n * n));
                let ours = m.time_per_ray(&g, n);
                assert!(
                    (ours - paper).abs() <= 1e-12 * paper,
                    "n = {n}: {ours} vs {paper}"
                );
            }
        }
    }

    #[test]
    fn rays_from_outside_skip_7b() {
        let g = Geometry::with_chord(100.0, 0.01, 0.4, 0.6);
        let (inside, outside) = (
            g.counts(8.0, 0.5, RayStarts::Inside),
            g.counts(8.0, 0.5, RayStarts::Outside),
        );
        assert_eq!(
            (inside.steps, inside.repeated),
            (outside.steps, outside.repeated)
        );
        let b7 = 100.0 * (1.5 * 0.01 / 8.0 + 0.75 * 0.4 / 64.0 + 1.0 / 512.0);
        assert!((inside.initial - outside.initial - b7).abs() < 1e-12);
        assert_eq!(outside.steps, 1.5 * 0.5 * 8.0);
    }

    #[test]
    fn space_terms_add_up_to_13() {
        let m = CostModel::MEASURED;
        let g = Geometry::new(5000, 1e-4, 0.04, &unit());
        let t = m.space_terms(&g, 20.0);
        let refs = g.references_per_object(20.0);
        assert!((refs - (1.5 * 1e-4 * 400.0 + 0.75 * 0.04 * 20.0 + 1.0)).abs() < 1e-12);
        assert!((m.references(&g, 20.0) - 5000.0 * refs).abs() < 1e-9);
        assert_eq!(t.bit_table, m.s_b * 8000.0 / 5000.0);
        assert_eq!(t.total(), m.bytes_per_object(&g, 20.0));
        let expect = m.s_b * 8000.0 / 5000.0 + (m.s_h_over_lambda + m.s_r) * refs + m.s_o;
        assert!((t.total() - expect).abs() < 1e-9 * expect);
    }

    #[test]
    fn overhead_and_ray_length_follow_15_and_16() {
        assert_eq!(objects_crossed(1e4, 4e-4, 0.5), 1.0);
        assert_eq!(miss_probability(0.0), 1.0);
        assert_eq!(ray_overhead(80.0, 90.0, 0.0), 80.0);
        assert!((ray_overhead(80.0, 90.0, 50.0) - 90.0).abs() < 1e-12);
        let d = 2.0f64;
        let t0 = ray_overhead(80.0, 90.0, d);
        assert!((t0 - (80.0 * (-d).exp() + 90.0 * (1.0 - (-d).exp()))).abs() < 1e-12);
        // No objects: the whole chord; many: ρ → 2/(αN) = ρ₀/δ.
        assert_eq!(mean_ray_length(0.7, 0.0), 0.7);
        assert!((mean_ray_length(0.7, 1e3) - 0.7 / 1e3).abs() < 1e-15);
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
