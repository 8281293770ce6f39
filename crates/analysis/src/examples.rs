//! Examples 2 and 3 of §IV: the spider's web (scaled and unscaled strips)
//! and stellar dots (beam and inside rays), N swept over three decades;
//! the exponents of the optimum n and of t − t₀ against N, measured and
//! predicted.

use std::fmt::Write as _;

use glam::Vec3;
use grid_build::{Calibration, RayStarts};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::fit::exponent;
use crate::measure::measure_rho0;
use crate::model::Setting;
use crate::scaling::{SWEEP_HEADER, ScaleRow, at_model_n, family_points, sweep_scene};
use crate::synth::{
    BEAM_DIRECTION, RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, WEB_LENGTH, parallel_rays,
    random_rays,
};

/// Largest N of the Examples 2 and 3 sweeps (dots go to ten times this).
const EXAMPLES_MAX_N: usize = 10_000;

/// Runs the experiment: `examples.csv`, `examples_points.csv`,
/// `examples_sweep.csv` and the figure.
pub(crate) fn examples(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("examples: spider's web (scaled, unscaled) and stellar dots");
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    let mut sweep = String::from(SWEEP_HEADER);
    let max = if ctx.quick { 1_000 } else { EXAMPLES_MAX_N };
    let mut rows: Vec<ScaleRow> = Vec::new();
    for (family, scene, starts) in scenes(max) {
        let rays = if starts == RayStarts::Inside {
            &inside
        } else {
            &beam
        };
        rows.push(sweep_scene(
            ctx, cal, family, &scene, rays, starts, &mut sweep,
        )?);
    }
    ctx.write("examples_sweep.csv", &sweep)?;
    // Predicted exponents: Example 2 and (12a)/(12b) vs Example 3.
    let families: [(&str, &str, f64, f64); 4] = [
        (
            "web scaled",
            "Example 2: n ∝ N^1/3, t−t0 ∝ N^1/3",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
        (
            "web unscaled",
            "Example 2: n ∝ N^1/2, t−t0 ∝ N^1/2",
            0.5,
            0.5,
        ),
        (
            "dots beam",
            "(12a),(12b): n ∝ N^1/3, t−t0 ∝ N^1/3; Example 3: N^1/4",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
        (
            "dots inside",
            "(12a),(12b): n ∝ N^1/3, t−t0 ∝ N^1/3; Example 3: N^1/4",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
    ];
    let mut csv = String::from(
        "family,claim,n_exponent_pred,n_exponent_timed,n_exponent_counted,n_exponent_model,t_exponent_pred,t_exponent_measured,t_exponent_model\n",
    );
    let mut per_n = String::from(POINTS_HEADER);
    for (f, claim, pn, pt) in &families {
        let rs: Vec<&ScaleRow> = rows.iter().filter(|r| r.family == *f).collect();
        let over = |r: &ScaleRow| r.best.ns - cal.t0_measured(r.best.hits);
        let t0_pred = |r: &ScaleRow| cal.t0(r.setting.delta());
        let pts = |g: &dyn Fn(&ScaleRow) -> f64| -> Vec<(f64, f64)> {
            rs.iter().map(|r| (r.big_n as f64, g(r))).collect()
        };
        for r in &rs {
            let _ = writeln!(
                per_n,
                "{f},{},{:.2},{},{},{:.3},{:.3},{:.3},{:.3},{:.3}",
                r.big_n,
                r.n_model,
                r.n_best,
                r.n_counted,
                r.best.ns,
                cal.t0_measured(r.best.hits),
                over(r),
                r.t_pred,
                t0_pred(r)
            );
        }
        let _ = writeln!(
            csv,
            "{f},\"{claim}\",{pn:.3},{:.3},{:.3},{:.3},{pt:.3},{:.3},{:.3}",
            exponent(&pts(&|r| f64::from(r.n_best))),
            exponent(&pts(&|r| f64::from(r.n_counted))),
            exponent(&pts(&|r| r.n_model)),
            exponent(&pts(&over)),
            exponent(&pts(&|r| r.t_pred - t0_pred(r)))
        );
    }
    ctx.write("examples.csv", &csv)?;
    ctx.write("examples_points.csv", &per_n)?;
    figure(ctx)
}

/// The Examples' scenes in the order of the sweep, N = 100 … `max` (the
/// dots ten times that): family, scene, and where its rays start (beam
/// rays from outside, or random rays inside the box).
fn scenes(max: usize) -> Vec<(&'static str, SynthScene, RayStarts)> {
    let mut v = Vec::new();
    let mut big_n = 100;
    while big_n <= max {
        let seed = SEED + big_n as u64;
        let len = WEB_LENGTH * (SQUARES_MATCH_N as f32 / big_n as f32).cbrt();
        let web_scaled = SynthScene::spiders_web(big_n, len.min(0.9), seed);
        v.push(("web scaled", web_scaled, RayStarts::Outside));
        let web = SynthScene::spiders_web(big_n, WEB_LENGTH, seed);
        v.push(("web unscaled", web, RayStarts::Outside));
        let dots = SynthScene::stellar_dots(big_n * 10, seed);
        v.push(("dots beam", dots.clone(), RayStarts::Outside));
        v.push(("dots inside", dots, RayStarts::Inside));
        big_n *= 10;
    }
    v
}

/// The model's columns of `examples_points.csv` (family, N, n_model,
/// ns_pred, t0_pred), recomputed from a calibration and the scenes with
/// `rays` rays per set, as the run that wrote the file had them: no
/// timing, so `tests/tests/csvs.rs` can hold the committed file to it.
pub fn examples_model_rows(cal: &Calibration, rays: usize) -> String {
    let beam = parallel_rays(rays, Vec3::from_array(BEAM_DIRECTION), RAY_SEED);
    let inside = random_rays(rays, RAY_SEED);
    let m = cal.polygon_model();
    let mut out = String::new();
    for (family, scene, starts) in scenes(EXAMPLES_MAX_N) {
        let rays = if starts == RayStarts::Inside {
            &inside
        } else {
            &beam
        };
        let set = Setting::of(&scene, measure_rho0(rays), starts);
        let n_model = set.n_opt(cal, &m);
        let _ = writeln!(
            out,
            "{family},{},{n_model:.2},{:.3},{:.3}",
            scene.len(),
            set.time(cal, &m, n_model),
            cal.t0(set.delta())
        );
    }
    out
}

/// The header of `examples_points.csv`: per family and N, the model's,
/// the timed and the counted best n, the time at the best n, the measured
/// t₀ (at the measured hit fraction) and the time above it, and the
/// model's time (10) and t₀ (at the model's δ), so that the figure can be
/// drawn from the file alone.
const POINTS_HEADER: &str =
    "family,N,n_model,n_best,n_counted,ns_best,t0,overhead,ns_pred,t0_pred\n";

/// The figure of Examples 2 and 3, drawn from `examples_points.csv` and
/// (the measured time at the model's n) `examples_sweep.csv` in the
/// output directory (written by [`examples`] just before, or committed:
/// `analyze redraw`).
pub(crate) fn figure(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    let rows = ctx.read_rows("examples_points.csv");
    let sweep = ctx.read_rows("examples_sweep.csv");
    let mut families: Vec<&str> = Vec::new();
    for f in rows.iter().filter_map(|r| r.first()) {
        if !families.contains(&f.as_str()) {
            families.push(f);
        }
    }
    let num = |v: &[Option<f64>], i: usize| v.get(i).copied().flatten();
    let mut ns_series = Vec::new();
    let mut t_series = Vec::new();
    for (c, f) in families.iter().enumerate() {
        let pts = |g: &dyn Fn(&[Option<f64>]) -> Option<f64>| family_points(&rows, f, g);
        ns_series.push(Series::points(
            &format!("{f}: best n (timed)"),
            pts(&|v| num(v, 3)),
            c,
        ));
        ns_series.push(Series::line(
            &format!("{f}: model n_opt"),
            pts(&|v| num(v, 2)),
            c,
        ));
        // The measured time at the model's n (the sweep's point there),
        // less t₀ at the scene's hit fraction, which n does not change.
        t_series.push(Series::points(
            &format!("{f}: measured t − t0 at the model's n"),
            pts(&|v| Some(at_model_n(&sweep, f, v, 3)? - num(v, 6)?)),
            c,
        ));
        t_series.push(Series::line(
            &format!("{f}: (10) t − t0 at the model's n"),
            pts(&|v| Some(num(v, 8)? - num(v, 9)?)),
            c,
        ));
    }
    ctx.figure(
        "examples",
        &[
            Panel::new(
                "Examples 2, 3: optimum n",
                "N (objects)",
                "n",
                true,
                true,
                ns_series,
            ),
            Panel::new(
                "Examples 2, 3: time above t0 at the model's n",
                "N (objects)",
                "ns per ray",
                true,
                true,
                t_series,
            ),
        ],
    )
}
