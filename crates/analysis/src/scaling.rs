//! Figures 11 and 12: scaled and unscaled squares, N = 10…10⁶, each swept
//! over n around the model's optimum; the time, optimum n and space at
//! the best n (Figure 11) and the irreducible part of the time (Figure 12).
//! `sweep_scene` also serves Examples 2 and 3.

use std::fmt::Write as _;

use grid_build::{Calibration, RayStarts, objects_crossed};
use grid_core::{Layout, Ray};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::{Measure, measure, measure_rho0};
use crate::model::{SWEEP_HALF_WIDTH, SWEEP_MAX_N, Setting, Sizes, sweep_around};
use crate::shading;
use crate::synth::{Prims, SEED, SQUARE_SIDE_AT_MATCH, SYNTH_BUDGET, SynthScene, scaled_side};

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
    let mut ns = sweep_around(n_model, SWEEP_HALF_WIDTH, SWEEP_MAX_N);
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
        if n == sweep_around(n_model, 0, SWEEP_MAX_N)[0] {
            at_model = Some(me);
        }
        if best.as_ref().is_none_or(|b| me.ns < b.1.ns) {
            best = Some((n, me, mem));
        }
        if counted.is_none_or(|c| cost < c.1) {
            counted = Some((n, cost));
        }
        // A minimum on the sweep's edge: extend it by one step.
        if i == ns.len()
            && best.as_ref().is_some_and(|b| b.0 == n)
            && f64::from(n) < SWEEP_MAX_N
            && ns.len() < 14
        {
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

/// One family's points (N, value) from the rows of a per-N CSV (the
/// family in the first field, N in the second): `value` reads the row's
/// fields as numbers (`None` where a field is not one) and leaves the row
/// out by returning `None`.
pub(crate) fn family_points(
    rows: &[Vec<String>],
    family: &str,
    value: impl Fn(&[Option<f64>]) -> Option<f64>,
) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.first().is_some_and(|f| f == family))
        .filter_map(|r| {
            let v: Vec<Option<f64>> = r.iter().map(|f| f.parse::<f64>().ok()).collect();
            Some((v.get(1).copied().flatten()?, value(&v)?))
        })
        .collect()
}

/// `fig11.csv`'s column `col` against N for one family.
fn by_family(rows: &[Vec<String>], family: &str, col: usize) -> Vec<(f64, f64)> {
    family_points(rows, family, |v| v.get(col).copied().flatten())
}

/// Column `col` of the sweep point (`fig11_sweep.csv`'s or
/// `examples_sweep.csv`'s rows) of family `f` at the model's n of the row
/// `v` (`fig11.csv`'s or `examples_points.csv`'s: family, N, n_model, …):
/// the n the sweep rounded the model's to. `None` where that n was over
/// budget.
pub(crate) fn at_model_n(
    sweep: &[Vec<String>],
    f: &str,
    v: &[Option<f64>],
    col: usize,
) -> Option<f64> {
    let (big_n, n_model) = (v.get(1).copied().flatten()?, v.get(2).copied().flatten()?);
    let n = sweep_around(n_model, 0, SWEEP_MAX_N)[0];
    let row = sweep.iter().find(|r| {
        r.first().is_some_and(|g| g == f)
            && r.get(1).and_then(|x| x.parse::<f64>().ok()) == Some(big_n)
            && r.get(2).and_then(|x| x.parse::<u32>().ok()) == Some(n)
    })?;
    row.get(col)?.parse().ok()
}

/// Figure 11, drawn from `fig11.csv` in the output directory (written by
/// `scaling` just before, or committed: `analyze redraw`).
pub(crate) fn fig11(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    let rows = ctx.read_rows("fig11.csv");
    let rows = &rows;
    let sweep = ctx.read_rows("fig11_sweep.csv");
    let mut panels = Vec::new();
    let fams = ["scaled", "unscaled"];
    let mut t = Vec::new();
    let mut n = Vec::new();
    let mut s = Vec::new();
    for (c, f) in fams.iter().enumerate() {
        t.push(Series::points(
            &format!("{f} measured at the model's n"),
            by_family(rows, f, 6),
            c,
        ));
        t.push(Series::line(
            &format!("{f} (10) at the model's n"),
            by_family(rows, f, 7),
            c,
        ));
        n.push(Series::points(
            &format!("{f} best n (timed sweep)"),
            by_family(rows, f, 3),
            c,
        ));
        n.push(Series::dashed(
            &format!("{f} best n (counted cost)"),
            by_family(rows, f, 4),
            c,
        ));
        n.push(Series::line(
            &format!("{f} model n_opt"),
            by_family(rows, f, 2),
            c,
        ));
        s.push(Series::points(
            &format!("{f} measured at the model's n"),
            family_points(rows, f, |v| at_model_n(&sweep, f, v, 12)),
            c,
        ));
        s.push(Series::line(
            &format!("{f} (13) at the model's n"),
            by_family(rows, f, 12),
            c,
        ));
    }
    let xs: Vec<f64> = by_family(rows, "scaled", 1).iter().map(|p| p.0).collect();
    if let Some(&x0) = xs.first() {
        let n0 = by_family(rows, "scaled", 3)
            .first()
            .map_or(1.0, |p| p.1)
            .max(1.0);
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
        "Fig. 11a: time per ray at the model's n",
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
        "Fig. 11c: space per object at the model's n",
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
    for f in ["scaled", "unscaled"] {
        for r in rows.iter().filter(|r| r.family == f) {
            // Irreducible: set-up, the ending (sky or lighting) and, for a
            // ray that hits, the one successful intersection.
            let i = cal.t0_measured(r.best.hits) + r.best.hits * cal.t_i_polygon;
            let set = &r.setting;
            // (8)'s one term that does not fall with n, 3/2·ρ·N·α/2: the
            // initial checks of the objects a ray actually crosses.
            let pi = cal.t0(set.delta())
                + cal.t_i_polygon * 1.5 * set.big_n() * set.rho() * set.geometry.area / 2.0;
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
        }
    }
    ctx.write("fig12.csv", &csv)?;
    fig12_fraction(ctx)
}

/// Figure 12 as the paper means it: the irreducible fraction of the time,
/// with t₀'s lighting term measured from the renderer (`shading`) rather
/// than the synthetic trace's stand-in. Reads `fig12.csv` and `fig11.csv`
/// (the sweep's measured rows, from `analyze fig11`), measures the
/// shading, and writes `fig12_fraction.csv` and the figure. A renderer
/// shading every hit adds its cost t_shade to both the irreducible part
/// and the total of a ray that hits: the fraction is (irreducible + h ·
/// t_shade) / (total + h · t_shade) for a hit fraction h (measured, or the
/// model's 1 − e^(−δ)).
pub(crate) fn fig12_fraction(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    let input = |name: &str| -> Result<Vec<Vec<String>>, AnalysisError> {
        let rows = ctx.read_rows(name);
        if rows.is_empty() {
            return Err(AnalysisError::Input {
                file: ctx.path(name),
                what: "no rows: `gridtrace analyze fig11` writes it".into(),
            });
        }
        Ok(rows)
    };
    let (fig12, fig11) = (input("fig12.csv")?, input("fig11.csv")?);
    let costs = shading::shading(ctx)?;
    let num = |row: &[String], i: usize| row.get(i).and_then(|v| v.parse::<f64>().ok());
    let rho0 = measure_rho0(&ctx.beam());
    let mut csv = String::from(FRACTION_HEADER);
    let mut series = Vec::new();
    for (c, family) in ["scaled", "unscaled"].iter().enumerate() {
        let mut trace = Vec::new();
        let (mut shaded, mut shadows, mut model, mut model_trace) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for row in fig12
            .iter()
            .filter(|r| r.first().is_some_and(|f| f == family))
        {
            let (Some(big_n), Some(total), Some(irr), Some(pred_total), Some(pred_irr)) = (
                num(row, 1),
                num(row, 2),
                num(row, 3),
                num(row, 6),
                num(row, 7),
            ) else {
                continue;
            };
            let Some(hits) = fig11
                .iter()
                .find(|r| r.first() == row.first() && r.get(1) == row.get(1))
                .and_then(|r| num(r, 8))
            else {
                continue;
            };
            let side = if *family == "scaled" {
                scaled_side(SQUARE_SIDE_AT_MATCH, big_n as usize)
            } else {
                SQUARE_SIDE_AT_MATCH
            };
            let delta = objects_crossed(big_n, f64::from(side) * f64::from(side), rho0);
            let pred_hits = 1.0 - (-delta).exp();
            let frac = |i: f64, t: f64, h: f64, shade: f64| (i + h * shade) / (t + h * shade);
            let x = big_n;
            trace.push((x, irr / total));
            model_trace.push((x, pred_irr / pred_total));
            for cost in &costs {
                for (variant, q) in [("local", cost.local), ("shadows", cost.shadows)] {
                    let m = q.map(|t| frac(irr, total, hits, t));
                    let p = frac(pred_irr, pred_total, pred_hits, q[1]);
                    let _ = writeln!(
                        csv,
                        "{family},{big_n},{hits:.4},{pred_hits:.4},{},{variant},{:.1},{:.1},{:.1},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
                        cost.scene,
                        q[0],
                        q[1],
                        q[2],
                        irr / total,
                        m[0],
                        m[1],
                        m[2],
                        pred_irr / pred_total,
                        p
                    );
                    if cost.scene == shading::BUILT_IN {
                        if variant == "local" {
                            shaded.push((x, m[1]));
                            model.push((x, p));
                        } else {
                            shadows.push((x, m[1]));
                        }
                    }
                }
            }
        }
        series.push(Series::points(
            &format!("{family}: trace only (measured)"),
            trace,
            c,
        ));
        series.push(Series::dashed(
            &format!("{family}: trace only (model)"),
            model_trace,
            c,
        ));
        series.push(Series::points(
            &format!("{family}: + renderer's local shading (measured)"),
            shaded,
            c + 2,
        ));
        series.push(Series::line(
            &format!("{family}: + local shading (model)"),
            model,
            c + 2,
        ));
        series.push(Series::points(
            &format!("{family}: + shading with shadow rays (measured)"),
            shadows,
            c + 4,
        ));
    }
    let xs = [10.0, 1e6];
    series.push(Series::dashed(
        "the paper: one half",
        xs.map(|x| (x, 0.5)).to_vec(),
        7,
    ));
    ctx.write("fig12_fraction.csv", &csv)?;
    ctx.figure(
        "fig12",
        &[Panel::new(
            "Fig. 12: irreducible fraction of the time per ray",
            "N (objects)",
            "irreducible time / total time",
            true,
            false,
            series,
        )],
    )
}

/// The header of `fig12_fraction.csv`.
pub(crate) const FRACTION_HEADER: &str = "family,N,hits,pred_hits,shading_scene,shading,t_shade_q1,t_shade_median,t_shade_q3,fraction_trace_only,fraction_q1,fraction_median,fraction_q3,pred_fraction_trace_only,pred_fraction\n";

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(text: &str) -> Vec<Vec<String>> {
        text.lines()
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect()
    }

    /// Fig. 11c's measured point is the sweep's at the n the sweep rounded
    /// the model's to, of the same family and N; none where that n was
    /// over budget.
    #[test]
    fn the_measured_space_is_the_sweeps_at_the_models_n() {
        let sweep = rows(
            "scaled,1000,20,1,2,3,4,5,6,7,8,9,500.00\n\
             scaled,1000,21,1,2,3,4,5,6,7,8,9,595.16\n\
             unscaled,1000,21,1,2,3,4,5,6,7,8,9,463.15\n\
             scaled,10,21,1,2,3,4,5,6,7,8,9,1.00\n\
             unscaled,1000000,333,over budget",
        );
        let fig11 = rows(
            "scaled,1000,20.71,x\n\
             unscaled,1000000,333.34,x\n\
             scaled,100,21.00,x",
        );
        let got = family_points(&fig11, "scaled", |v| at_model_n(&sweep, "scaled", v, 12));
        assert_eq!(got, vec![(1000.0, 595.16)]);
        let got = family_points(&fig11, "unscaled", |v| {
            at_model_n(&sweep, "unscaled", v, 12)
        });
        assert!(got.is_empty());
    }
}
