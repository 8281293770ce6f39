//! The model of a flat scene (grid-build's `cost`, "Flat and thin scenes")
//! against counts: the paper's two-dimensional augmented areas (1)–(3) of
//! §III, in the sheet `auto` now models a floor or a decal sheet as.
//!
//! The scene: random squares lying in the plane z = ½ of the unit cube,
//! centres uniform in the square shrunk by the circumradius, in-plane
//! rotation uniform (the orientation average of (3a), (3b)). The grid: its
//! box one [`SHEET_THICKNESS`] thick, n × n × 1. Two ray sets:
//! - *along*: rays starting at uniform points of the sheet, a little above
//!   the squares, in uniform directions within the plane (no ray hits: they
//!   run parallel to the squares). Their steps are (3a)'s 4/π·ρ·n, their
//!   checks the sheet's (7a), (7b), (8).
//! - *across*: rays from above at uniform points, straight down: each enters
//!   one voxel and checks every object listed there, references/n² per
//!   object, (3b) divided by the voxels; no steps.
//!
//! References per object are (3b): α·n² + 2/π·χ·n + 1. And the cost `auto`
//! minimises, (10)'s weighting of the predicted and of the counted
//! operations at [`CostModel::MEASURED`]'s unit costs, at each n: the n
//! where each is least. Deterministic for the seeds: no timing.

use std::fmt::Write as _;

use glam::Vec3;
use grid_build::{BuildOptions, CostModel, Dimensions, Geometry, RayStarts, build_grid};
use grid_core::{Aabb, GridSpec, Ray, Scratch};
use protocol::SplitMix64;

use crate::AnalysisError;
use crate::context::Ctx;
use crate::measure::counted;
use crate::synth::{RAY_SEED, SEED, SynthScene};

/// Thickness of the sheet's box: far below any voxel side tried, as the
/// build's padding makes a planar scene's box.
pub const SHEET_THICKNESS: f32 = 1e-4;

/// Squares in the sheet.
pub const SHEET_SQUARES: usize = 2000;

/// Their side: α·N = 0.2 of the sheet covered, χ·n between 0.3 and 5.
pub const SHEET_SIDE: f32 = 0.01;

/// Resolutions (voxels per side of the sheet) the laws are checked at: a
/// factor √2 apart, so that the counted cost's least n can be compared
/// with the model's optimum.
pub const SHEET_NS: [u32; 9] = [8, 11, 16, 23, 32, 45, 64, 90, 128];

/// The header of `sheet.csv`.
pub const SHEET_HEADER: &str = "rays,n,law,predicted,measured,ratio\n";

/// `count` squares of `side` in the plane z = ½ (module doc).
pub fn sheet_squares(count: usize, side: f32, seed: u64) -> SynthScene {
    let mut rng = SplitMix64::new(seed);
    let margin = f64::from(side) * std::f64::consts::FRAC_1_SQRT_2;
    let quads = (0..count)
        .map(|_| {
            let c = Vec3::new(
                rng.range(margin, 1.0 - margin) as f32,
                rng.range(margin, 1.0 - margin) as f32,
                0.5,
            );
            let theta = rng.range(0.0, std::f64::consts::TAU) as f32;
            let (s, co) = theta.sin_cos();
            let u = Vec3::new(co, s, 0.0) * (0.5 * side);
            let v = Vec3::new(-s, co, 0.0) * (0.5 * side);
            [c - u - v, c + u - v, c + u + v, c - u + v]
        })
        .collect();
    SynthScene { quads }
}

/// The sheet's box: the unit square, [`SHEET_THICKNESS`] thick about z = ½.
pub fn sheet_box() -> Aabb {
    let h = 0.5 * SHEET_THICKNESS;
    Aabb::new(Vec3::new(0.0, 0.0, 0.5 - h), Vec3::new(1.0, 1.0, 0.5 + h))
        .expect("finite and ordered")
}

/// `count` rays of the *along* set: uniform points of the sheet a quarter
/// of its thickness above the squares, uniform directions in the plane.
pub fn along_rays(count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let z = 0.5 + 0.25 * SHEET_THICKNESS;
    (0..count)
        .filter_map(|_| {
            let o = Vec3::new(rng.next_f64() as f32, rng.next_f64() as f32, z);
            let (s, c) = (rng.range(0.0, std::f64::consts::TAU) as f32).sin_cos();
            Ray::from_origin(o, Vec3::new(c, s, 0.0)).ok()
        })
        .collect()
}

/// `count` rays of the *across* set: straight down from uniform points
/// above the sheet.
pub fn across_rays(count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .filter_map(|_| {
            let o = Vec3::new(rng.next_f64() as f32, rng.next_f64() as f32, 2.0);
            Ray::from_origin(o, -Vec3::Z).ok()
        })
        .collect()
}

/// One law at one n: the model's prediction and the count.
#[derive(Clone, Debug, PartialEq)]
pub struct SheetLaw {
    /// `along` or `across`.
    pub rays: &'static str,
    /// Voxels per side of the sheet.
    pub n: u32,
    /// Which law.
    pub law: &'static str,
    /// The model's value (grid-build's `Geometry` in two dimensions).
    pub predicted: f64,
    /// The counted value.
    pub measured: f64,
}

/// Every law of the module doc at every n of [`SHEET_NS`], for `rays` rays
/// of each set.
pub fn sheet_laws(rays: usize) -> Result<Vec<SheetLaw>, AnalysisError> {
    let scene = sheet_squares(SHEET_SQUARES, SHEET_SIDE, SEED);
    let side = f64::from(SHEET_SIDE);
    let along = along_rays(rays, RAY_SEED);
    let across = across_rays(rays, RAY_SEED);
    let m = CostModel::MEASURED;
    let mut out = Vec::new();
    // The counted cost at each n, and the model (the same at every n: no
    // ray hits, so ρ does not depend on n).
    let mut costs: Vec<(u32, f64)> = Vec::new();
    let mut sheet_model = None;
    for n in SHEET_NS {
        let error = |source| AnalysisError::Grid {
            what: format!("the sheet of {SHEET_SQUARES} squares at n = {n}"),
            source,
        };
        let spec = GridSpec::new(sheet_box(), [n, n, 1]).map_err(error)?;
        let polygons = scene.polygons().map_err(error)?;
        let grid =
            build_grid(Vec::new(), polygons, spec, &BuildOptions::default()).map_err(error)?;
        let mut scratch = Scratch::new();
        let me = counted(&grid, &along, &mut scratch);
        // The sheet's model at the measured ρ, as `auto` evaluates it.
        let model = Geometry {
            objects: SHEET_SQUARES as f64,
            area: side * side,
            circumference: 4.0 * side,
            ray_length: me.rho,
            dimensions: Dimensions::Two,
        };
        let nf = f64::from(n);
        let p = model.counts(nf, me.rho, RayStarts::Inside);
        let mut law = |rays, law, predicted, measured| {
            out.push(SheetLaw {
                rays,
                n,
                law,
                predicted,
                measured,
            });
        };
        law(
            "along",
            "(3b) references per object",
            model.references_per_object(nf),
            grid.references() as f64 / SHEET_SQUARES as f64,
        );
        // A ray leaving the sheet without a hit ends on its edge: half a
        // wall there is not a step (as for (6) in the cube).
        law(
            "along",
            "(3a) steps vs 4/π·ρ·n",
            p.steps,
            me.steps + me.ends,
        );
        law("along", "(8)+(7b) initial checks", p.initial, me.initial);
        law("along", "(7a)-(8) repeated checks", p.repeated, me.repeated);
        // What `auto` minimises, from the predicted and from the counted
        // operations, at the triangle costs it uses (the same weights on
        // both sides; the squares' own polygon tests cost more).
        costs.push((n, m.time_of(&me.counts())));
        sheet_model = Some(model);
        law(
            "along",
            "cost t_x·steps + t_i·initial + t_r·repeated (ns)",
            m.time_of(&p),
            m.time_of(&me.counts()),
        );
        let down = counted(&grid, &across, &mut scratch);
        let listed = SHEET_SQUARES as f64 * model.references_per_object(nf) / (nf * nf);
        law(
            "across",
            "(7b) checks: references / n²",
            listed,
            down.initial + down.repeated,
        );
        law("across", "steps", 0.0, down.steps);
    }
    // `auto`'s n for this sheet (its integer scan of the model) against the
    // swept n of least counted cost.
    if let (Some(model), Some(&(best, _))) =
        (sheet_model, costs.iter().min_by(|a, b| a.1.total_cmp(&b.1)))
    {
        out.push(SheetLaw {
            rays: "along",
            n: best,
            law: "optimum n: the model's vs the least counted cost's",
            predicted: m.optimum(&model).0,
            measured: f64::from(best),
        });
    }
    Ok(out)
}

/// `sheet.csv`: [`SHEET_HEADER`] and one row per law (ratio empty where
/// the prediction is zero).
pub fn sheet_csv(rays: usize) -> Result<String, AnalysisError> {
    let mut csv = String::from(SHEET_HEADER);
    for l in sheet_laws(rays)? {
        let ratio = if l.predicted == 0.0 {
            String::new()
        } else {
            format!("{:.4}", l.measured / l.predicted)
        };
        let _ = writeln!(
            csv,
            "{},{},{},{:.5},{:.5},{ratio}",
            l.rays, l.n, l.law, l.predicted, l.measured
        );
    }
    Ok(csv)
}

/// Runs the experiment: `sheet.csv`.
pub(crate) fn sheet(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("sheet: the flat scene's laws (3a), (3b) and its checks, against counts");
    ctx.write("sheet.csv", &sheet_csv(ctx.rays)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_squares_lie_in_the_sheet() {
        let s = sheet_squares(300, SHEET_SIDE, 5);
        assert_eq!(s, sheet_squares(300, SHEET_SIDE, 5));
        let b = sheet_box();
        for q in &s.quads {
            for v in q {
                assert!(v.cmpge(b.min()).all() && v.cmple(b.max()).all(), "{v}");
                assert_eq!(v.z, 0.5);
            }
        }
        assert!((s.mean_area() - f64::from(SHEET_SIDE).powi(2)).abs() < 1e-9);
    }

    /// The tolerances are those of the cube's laws (tests/tests/analysis.rs):
    /// measured at 3,000 rays, references 0.99–1.02 of (3b), steps
    /// 0.999–1.000 of 4/π·ρ·n, initial checks 0.90–0.98, repeated 0.98–1.08,
    /// checks of rays crossing the sheet 0.99–1.02.
    #[test]
    fn the_sheet_follows_its_laws() {
        let laws = sheet_laws(3000).unwrap();
        assert_eq!(laws.len(), 7 * SHEET_NS.len() + 1);
        for l in &laws {
            let tolerance = match l.law {
                "(3a) steps vs 4/π·ρ·n" => 0.01,
                "(8)+(7b) initial checks" | "(7a)-(8) repeated checks" => 0.15,
                l if l.starts_with("cost") => 0.15,
                // Within one √2 step of the sweep.
                l if l.starts_with("optimum") => 0.45,
                "steps" => {
                    assert_eq!(l.measured, 0.0, "{l:?}");
                    continue;
                }
                _ => 0.05,
            };
            let ratio = l.measured / l.predicted;
            assert!((ratio - 1.0).abs() <= tolerance, "{l:?}: {ratio}");
        }
    }
}
