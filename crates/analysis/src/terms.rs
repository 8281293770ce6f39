//! Figure 10's own statements about (10)'s terms: "the term in n⁻³ is so
//! small as to be invisible, while the term in n⁻² is about 5% of the
//! total", computed for Figure 10's scene (10,000 squares) at the model's
//! optimum and at the measured best n (timed and counted, read back from
//! `fig10.csv`). Deterministic: the model only.

use std::fmt::Write as _;

use grid_build::{Calibration, RayStarts};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::measure::measure_rho0;
use crate::model::Setting;
use crate::synth::{RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, random_rays};

/// The header of `fig10_terms.csv`.
pub const TERMS_HEADER: &str = "rays,model,at,n,t0,steps,constant,inverse,inverse_square,inverse_cube,total,share_inverse_square,share_inverse_cube,share_inverse_square_without_t0\n";

/// The n of fig10.csv's least timed (column 1) and least counted cost
/// (steps, initial, repeated in columns 13–15 at the calibrated costs).
fn fig10_best(ctx: &Ctx<'_>, cal: &Calibration) -> Vec<(&'static str, f64)> {
    let m = cal.polygon_model();
    let Ok(text) = std::fs::read_to_string(ctx.path("fig10.csv")) else {
        return Vec::new();
    };
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').filter_map(|x| x.parse().ok()).collect())
        .filter(|r: &Vec<f64>| r.len() > 15)
        .collect();
    let best = |v: &dyn Fn(&[f64]) -> f64| {
        rows.iter()
            .min_by(|a, b| v(a).total_cmp(&v(b)))
            .map(|r| r[0])
    };
    let counted = |r: &[f64]| m.t_x * r[13] + m.t_i * r[14] + m.t_r * r[15];
    [
        ("timed best", best(&|r| r[1])),
        ("counted best", best(&counted)),
    ]
    .into_iter()
    .filter_map(|(k, n)| Some((k, n?)))
    .collect()
}

/// Runs the experiment: `fig10_terms.csv`.
pub(crate) fn terms(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("terms: Figure 10's n^-2 and n^-3 terms at the model's and the measured optimum");
    let m = cal.polygon_model();
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    let measured = fig10_best(ctx, cal);
    let mut csv = String::from(TERMS_HEADER);
    // The paper's (10) counts (7b) for every ray; our beam starts outside.
    for (rname, rays, model, starts) in [
        ("beam", &beam, "paper (10)", RayStarts::Inside),
        ("beam", &beam, "no (7b)", RayStarts::Outside),
        ("inside", &inside, "paper (10)", RayStarts::Inside),
    ] {
        let set = Setting::of(&s, measure_rho0(rays), starts);
        let mut at = vec![("model optimum", set.n_opt_fine(cal, &m))];
        if rname == "beam" {
            at.extend(measured.iter().copied());
        }
        for (what, n) in at {
            let Some(t) = m.terms_of_10(&set.geometry, n, starts) else {
                continue;
            };
            let t0 = cal.t0(set.delta());
            let total = t0 + t.total();
            let _ = writeln!(
                csv,
                "{rname},{model},{what},{n:.1},{t0:.2},{:.2},{:.2},{:.2},{:.2},{:.4},{total:.2},{:.4},{:.6},{:.4}",
                t.steps,
                t.constant,
                t.inverse,
                t.inverse_square,
                t.inverse_cube,
                t.inverse_square / total,
                t.inverse_cube / total,
                t.inverse_square / t.total(),
            );
        }
    }
    ctx.write("fig10_terms.csv", &csv)
}
