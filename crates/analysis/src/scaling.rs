//! Figures 11 and 12: scaled and unscaled squares, N = 10…10⁶, each swept
//! over n around the model's optimum; the time, optimum n and space at
//! the best n (Figure 11) and the irreducible part of the time (Figure 12).
//! `sweep_scene` also serves Examples 2 and 3.

use std::fmt::Write as _;

use grid_build::{Calibration, RayStarts};
use grid_core::{Layout, Ray};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::{Measure, measure, measure_rho0};
use crate::model::{SWEEP_HALF_WIDTH, Setting, Sizes, sweep_around};
use crate::synth::{Prims, SEED, SYNTH_BUDGET, SynthScene};

/// Largest N of the scaled scenes of Figures 11 and 12, as in the paper
/// (the 10⁶-polygon sweep alone takes several minutes on a 2-core machine).
const SCALED_MAX_N: usize = 1_000_000;

/// Largest N of the unscaled scenes, as in the paper. At 10⁶ squares of
/// side 0.02 the finer sweep points need more memory than a sweep point's
/// budget allows (the paper's "space requirements ... explode"); they are
/// skipped and reported as over budget.
const UNSCALED_MAX_N: usize = 1_000_000;

/// One scene size of a scaling experiment, at its best swept n.
#[derive(Clone, Debug)]
pub(crate) struct ScaleRow {
    pub(crate) family: &'static str,
    pub(crate) big_n: usize,
    pub(crate) n_model: f64,
    pub(crate) n_best: u32,
    pub(crate) n_counted: u32,
    pub(crate) best: Measure,
    pub(crate) at_model: Option<Measure>,
    pub(crate) t_pred: f64,
    pub(crate) bytes_per_object: f64,
    pub(crate) bytes_pred: f64,
    pub(crate) setting: Setting,
}

/// Sweeps n around the model's optimum for one scene; the best measured n,
/// and the n whose counted cost (calibrated constants × counts) is least.
pub(crate) fn sweep_scene(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    family: &'static str,
    s: &SynthScene,
    rays: &[Ray],
    starts: RayStarts,
    sweep_csv: &mut String,
) -> Result<ScaleRow, AnalysisError> {
    let rho0 = measure_rho0(rays);
    let set = Setting::of(s, rho0, starts);
    let m = cal.polygon_model();
    let n_model = set.n_opt(cal, &m);
    let mut best: Option<(u32, Measure, f64)> = None;
    let mut counted: Option<(u32, f64)> = None;
    let mut at_model = None;
    let mut ns = sweep_around(n_model, SWEEP_HALF_WIDTH, 1024.0);
    let mut i = 0;
    while i < ns.len() {
        let n = ns[i];
        i += 1;
        let Some(g) = s.grid(n, Prims::Polygons, Layout::Hashed)? else {
            let _ = writeln!(sweep_csv, "{family},{},{n},over budget", s.len());
            continue;
        };
        let me = measure(&g, rays, ctx.repeats);
        let cost = cal.t0_measured(me.hits) + m.time_of(&me.counts());
        let mem = g.memory_bytes().total() as f64 / s.len() as f64;
        let _ = writeln!(
            sweep_csv,
            "{family},{},{n},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.2}",
            s.len(),
            me.ns,
            me.ns_median,
            me.ns_worst,
            cost,
            me.steps,
            me.initial,
            me.repeated,
            me.hits,
            me.rho,
            mem
        );
        if n == sweep_around(n_model, 0, 1024.0)[0] {
            at_model = Some(me);
        }
        if best.as_ref().is_none_or(|b| me.ns < b.1.ns) {
            best = Some((n, me, mem));
        }
        if counted.is_none_or(|c| cost < c.1) {
            counted = Some((n, cost));
        }
        // A minimum on the sweep's edge: extend it by one step.
        if i == ns.len() && best.as_ref().is_some_and(|b| b.0 == n) && n < 1024 && ns.len() < 14 {
            let next = (f64::from(n) * 2f64.sqrt()).round() as u32;
            if next > n {
                ns.push(next);
            }
        }
    }
    let (n_best, me, mem) = best.ok_or_else(|| AnalysisError::OverBudget {
        what: format!("{family} N={}: every n of the sweep", s.len()),
        budget: SYNTH_BUDGET,
    })?;
    let g = s.required_grid(
        n_best,
        Prims::Polygons,
        Layout::Hashed,
        &format!("{family} N={} at its best n", s.len()),
    )?;
    let sizes = Sizes::of(&g);
    let row = ScaleRow {
        family,
        big_n: s.len(),
        n_model,
        n_best,
        n_counted: counted.map_or(n_best, |c| c.0),
        best: me,
        at_model,
        t_pred: set.time(cal, &m, n_model),
        bytes_per_object: mem,
        bytes_pred: set.space(n_model, &sizes).total(),
        setting: set,
    };
    ctx.log(&format!(
        "  {family:16} N={:8}: n model {:6.1}, best {:4} (counted {:4}), {:8.1} ns/ray (model {:8.1}), {:7.1} B/object (model {:7.1})",
        row.big_n, row.n_model, row.n_best, row.n_counted, me.ns, row.t_pred, mem, row.bytes_pred
    ));
    Ok(row)
}

pub(crate) const SWEEP_HEADER: &str = "family,N,n,ns_per_ray,ns_median,ns_worst,counted_cost_ns,steps,initial,repeated,hits,rho,bytes_per_object\n";

pub(crate) fn scaling(ctx: &Ctx<'_>, cal: &Calibration) -> Result<Vec<ScaleRow>, AnalysisError> {
    ctx.log("fig11/fig12: scaled and unscaled squares, N swept");
    let rays = ctx.beam();
    let mut sweep = String::from(SWEEP_HEADER);
    let mut rows = Vec::new();
    let (scaled_max, unscaled_max) = if ctx.quick {
        (10_000, 10_000)
    } else {
        (SCALED_MAX_N, UNSCALED_MAX_N)
    };
    let mut big_n = 10;
    while big_n <= scaled_max {
        let s = SynthScene::scaled_squares(big_n, SEED + big_n as u64);
        rows.push(sweep_scene(
            ctx,
            cal,
            "scaled",
            &s,
            &rays,
            RayStarts::Outside,
            &mut sweep,
        )?);
        if big_n <= unscaled_max {
            let s = SynthScene::unscaled_squares(big_n, SEED + big_n as u64);
            rows.push(sweep_scene(
                ctx,
                cal,
                "unscaled",
                &s,
                &rays,
                RayStarts::Outside,
                &mut sweep,
            )?);
        }
        big_n *= 10;
    }
    ctx.write("fig11_sweep.csv", &sweep)?;
    let mut csv = String::from(
        "family,N,n_model,n_best,n_counted,ns_best,ns_at_model,ns_pred,hits,rho,rho_pred,bytes_per_object,bytes_pred\n",
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{:.2},{},{},{:.3},{:.3},{:.3},{:.4},{:.5},{:.5},{:.2},{:.2}",
            r.family,
            r.big_n,
            r.n_model,
            r.n_best,
            r.n_counted,
            r.best.ns,
            r.at_model.map_or(f64::NAN, |m| m.ns),
            r.t_pred,
            r.best.hits,
            r.best.rho,
            r.setting.rho(),
            r.bytes_per_object,
            r.bytes_pred
        );
    }
    ctx.write("fig11.csv", &csv)?;
    Ok(rows)
}

fn by_family(rows: &[ScaleRow], family: &str, f: impl Fn(&ScaleRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.family == family)
        .map(|r| (r.big_n as f64, f(r)))
        .collect()
}

pub(crate) fn fig11(ctx: &Ctx<'_>, rows: &[ScaleRow]) -> Result<(), AnalysisError> {
    let mut panels = Vec::new();
    let fams = ["scaled", "unscaled"];
    let mut t = Vec::new();
    let mut n = Vec::new();
    let mut s = Vec::new();
    for (c, f) in fams.iter().enumerate() {
        t.push(Series::points(
            &format!("{f} measured (best n)"),
            by_family(rows, f, |r| r.best.ns),
            c,
        ));
        t.push(Series::line(
            &format!("{f} model (10)"),
            by_family(rows, f, |r| r.t_pred),
            c,
        ));
        n.push(Series::points(
            &format!("{f} best n (timed sweep)"),
            by_family(rows, f, |r| f64::from(r.n_best)),
            c,
        ));
        n.push(Series::dashed(
            &format!("{f} best n (counted cost)"),
            by_family(rows, f, |r| f64::from(r.n_counted)),
            c,
        ));
        n.push(Series::line(
            &format!("{f} model n_opt"),
            by_family(rows, f, |r| r.n_model),
            c,
        ));
        s.push(Series::points(
            &format!("{f} measured"),
            by_family(rows, f, |r| r.bytes_per_object),
            c,
        ));
        s.push(Series::line(
            &format!("{f} model (13)"),
            by_family(rows, f, |r| r.bytes_pred),
            c,
        ));
    }
    let xs: Vec<f64> = by_family(rows, "scaled", |_| 0.0)
        .iter()
        .map(|p| p.0)
        .collect();
    if let Some(&x0) = xs.first() {
        let n0 = rows.first().map_or(1.0, |r| f64::from(r.n_best)).max(1.0);
        n.push(Series::dashed(
            "c·N^(1/3), through the first best n",
            xs.iter().map(|&x| (x, n0 * (x / x0).cbrt())).collect(),
            4,
        ));
        n.push(Series::dashed(
            "c·N^(1/2), through the first best n",
            xs.iter().map(|&x| (x, n0 * (x / x0).sqrt())).collect(),
            5,
        ));
    }
    panels.push(Panel::new(
        "Fig. 11a: time per ray at the best n",
        "N (objects)",
        "ns per ray",
        true,
        true,
        t,
    ));
    panels.push(Panel::new(
        "Fig. 11b: optimum n",
        "N (objects)",
        "n",
        true,
        true,
        n,
    ));
    panels.push(Panel::new(
        "Fig. 11c: space per object at the best n",
        "N (objects)",
        "bytes per object",
        true,
        true,
        s,
    ));
    ctx.figure("fig11", &panels)
}

pub(crate) fn fig12(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    rows: &[ScaleRow],
) -> Result<(), AnalysisError> {
    let mut csv = String::from(
        "family,N,ns_total,ns_irreducible,ns_overhead,irreducible_fraction,pred_total,pred_irreducible,pred_fraction\n",
    );
    let mut series = Vec::new();
    for (c, f) in ["scaled", "unscaled"].iter().enumerate() {
        let mut total = Vec::new();
        let mut irr = Vec::new();
        let mut pirr = Vec::new();
        let mut ptot = Vec::new();
        for r in rows.iter().filter(|r| r.family == *f) {
            // Irreducible: set-up, the ending (sky or lighting) and, for a
            // ray that hits, the one successful intersection.
            let i = cal.t0_measured(r.best.hits) + r.best.hits * cal.t_i_polygon;
            let set = &r.setting;
            // (8)'s one term that does not fall with n, 3/2·ρ·N·α/2: the
            // initial checks of the objects a ray actually crosses.
            let pi = cal.t0(set.delta())
                + cal.t_i_polygon * 1.5 * set.big_n() * set.rho() * set.geometry.area / 2.0;
            let x = r.big_n as f64;
            let _ = writeln!(
                csv,
                "{f},{},{:.3},{:.3},{:.3},{:.4},{:.3},{:.3},{:.4}",
                r.big_n,
                r.best.ns,
                i,
                r.best.ns - i,
                i / r.best.ns,
                r.t_pred,
                pi,
                pi / r.t_pred
            );
            total.push((x, r.best.ns));
            irr.push((x, i));
            pirr.push((x, pi));
            ptot.push((x, r.t_pred));
        }
        series.push(Series::points(&format!("{f} measured total"), total, c));
        series.push(Series::dashed(
            &format!("{f} irreducible (calibrated)"),
            irr,
            c,
        ));
        series.push(Series::line(&format!("{f} model total (10)"), ptot, c + 2));
        series.push(Series::line(&format!("{f} model irreducible"), pirr, c + 2));
    }
    ctx.write("fig12.csv", &csv)?;
    ctx.figure(
        "fig12",
        &[Panel::new(
            "Fig. 12: total time and its irreducible part",
            "N (objects)",
            "ns per ray",
            true,
            false,
            series,
        )],
    )
}
