//! The rough optimum (11a) against the full model's (10) and the measured
//! best n. (11a) keeps only (10)'s terms in n and n⁻¹:
//! ```text
//! t ≈ 3/2·t_x·ρ·n + 3/2·N·B·n⁻¹,   B = ρχ·t_i/2 + α·t_i + ρχ·t_r/4
//! dt/dn = 0  ⇒  n = √(N·B/(ρ·t_x)) = √(N·(ρχ·(t_i + t_r/2) + 2α·t_i)/(2ρ·t_x))
//! ```
//! The paper prints α·t_i where the derivative gives 2α·t_i; both are
//! computed here ([`n_11a_printed`], [`n_11a`]). The α·t_i of B comes from
//! (7b), the rays starting inside a voxel: for rays from outside (the beam)
//! it is absent, and [`n_11a`] drops it. Deterministic: the model only; the
//! measured best n are those fig10, fig11 and auto wrote into the same
//! directory (their CSVs, read back when present). Also `slopes.csv`: the
//! optimum n's local exponent against N, per decade (Fig. 11b).

use std::fmt::Write as _;

use grid_build::{Calibration, CostModel, Geometry, RayStarts, grid_bounds};
use protocol::{SCENES, SharedDir};
use scene::{LoadOptions, load_obj};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::measure::measure_rho0;
use crate::model::Setting;
use crate::synth::{RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, random_rays};

/// The header of `optimum.csv`.
pub const OPTIMUM_HEADER: &str = "scene,rays,N,alpha,chi,rho,n_10,n_11a_printed,n_11a,n_12a,t_11a_printed_rel,t_11a_rel,t_11b_rel,n_best_timed,n_best_counted\n";

/// (11a) as the paper prints it: √(N·(ρχ·(t_i + t_r/2) + α·t_i)/(2ρ·t_x)).
pub fn n_11a_printed(g: &Geometry, m: &CostModel) -> f64 {
    let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
    (big_n * (rho * c * (m.t_i + m.t_r / 2.0) + a * m.t_i) / (2.0 * rho * m.t_x)).sqrt()
}

/// (11a) as the derivative of (10)'s n and n⁻¹ terms gives it, for rays
/// that start inside (`RayStarts::Inside`: (7b)'s 2α·t_i) or not.
pub fn n_11a(g: &Geometry, m: &CostModel, starts: RayStarts) -> f64 {
    let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
    let inside = match starts {
        RayStarts::Inside => 2.0 * a * m.t_i,
        RayStarts::Outside => 0.0,
    };
    (big_n * (rho * c * (m.t_i + m.t_r / 2.0) + inside) / (2.0 * rho * m.t_x)).sqrt()
}

/// (11b) as derived: (10)'s terms in n⁰, n and n⁻¹ at (11a)'s n,
/// t₀ + 3/2·N·(t_r + t_i/2)·ρα + 3·√(ρ·N·t_x·B), for rays starting inside
/// or not (B without (7b)'s α·t_i for rays from outside).
pub fn t_11b(g: &Geometry, m: &CostModel, starts: RayStarts, t0: f64) -> f64 {
    let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
    let inside = match starts {
        RayStarts::Inside => a * m.t_i,
        RayStarts::Outside => 0.0,
    };
    let b = rho * c * m.t_i / 2.0 + inside + rho * c * m.t_r / 4.0;
    t0 + 1.5 * big_n * (m.t_r + m.t_i / 2.0) * rho * a + 3.0 * (rho * big_n * m.t_x * b).sqrt()
}

/// (12a): ∛(2N·t_i/t_x), the optimum when α = χ = 0.
pub fn n_12a(g: &Geometry, m: &CostModel) -> f64 {
    (2.0 * g.objects * m.t_i / m.t_x).cbrt()
}

/// The n of the least value of `value` over rows (n in column `n_col`).
fn argmin(rows: &[&Vec<String>], n_col: usize, value: impl Fn(&[String]) -> Option<f64>) -> String {
    rows.iter()
        .filter_map(|r| Some((r.get(n_col)?.parse::<f64>().ok()?, value(r)?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(String::new(), |(n, _)| format!("{n}"))
}

/// One row of `optimum.csv`.
#[allow(clippy::too_many_arguments)]
fn row(
    csv: &mut String,
    scene: &str,
    rays: &str,
    g: &Geometry,
    m: &CostModel,
    starts: RayStarts,
    n_10: f64,
    (t0, time): (f64, &dyn Fn(f64) -> f64),
    measured: (String, String),
) {
    let (printed, derived) = (n_11a_printed(g, m), n_11a(g, m, starts));
    let t10 = time(n_10);
    let _ = writeln!(
        csv,
        "{scene},{rays},{},{:.4e},{:.4e},{:.4},{n_10:.1},{printed:.1},{derived:.1},{:.1},{:.4},{:.4},{:.4},{},{}",
        g.objects,
        g.area,
        g.circumference,
        g.ray_length,
        n_12a(g, m),
        time(printed) / t10,
        time(derived) / t10,
        t_11b(g, m, starts, t0) / t10,
        measured.0,
        measured.1
    );
}

/// Runs the experiment: `optimum.csv` and `slopes.csv`.
pub(crate) fn optimum(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("optimum: (11a) printed and derived against (10)'s optimum and the measured best n");
    let mut csv = String::from(OPTIMUM_HEADER);
    let m = cal.polygon_model();
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    // Figure 10's scene: 10,000 squares; its sweep (fig10.csv) measured
    // the beam.
    let fig10 = ctx.read_rows("fig10.csv");
    let fig10: Vec<&Vec<String>> = fig10.iter().collect();
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    for (rname, rays, starts) in [
        ("beam", &beam, RayStarts::Outside),
        ("inside", &inside, RayStarts::Inside),
    ] {
        let set = Setting::of(&s, measure_rho0(rays), starts);
        let measured = if starts == RayStarts::Outside {
            // fig10.csv: n, ns_per_ray, …, steps (13), initial (14), repeated (15).
            let counted = |r: &[String]| {
                let f = |i: usize| r.get(i)?.parse::<f64>().ok();
                Some(m.t_x * f(13)? + m.t_i * f(14)? + m.t_r * f(15)?)
            };
            (
                argmin(&fig10, 0, |r| r.get(1)?.parse().ok()),
                argmin(&fig10, 0, counted),
            )
        } else {
            (String::new(), String::new())
        };
        row(
            &mut csv,
            "squares 10^4",
            rname,
            &set.geometry,
            &m,
            starts,
            set.n_opt(cal, &m),
            (cal.t0(set.delta()), &|n| set.time(cal, &m, n)),
            measured,
        );
    }
    // Figure 11's scenes, N = 10…10⁶, beam: fig11.csv holds the timed and
    // the counted best n of each sweep.
    let fig11 = ctx.read_rows("fig11.csv");
    let rho0 = measure_rho0(&beam);
    for family in ["scaled", "unscaled"] {
        let mut big_n = 10usize;
        while big_n <= 1_000_000 {
            let s = if family == "scaled" {
                SynthScene::scaled_squares(big_n, SEED + big_n as u64)
            } else {
                SynthScene::unscaled_squares(big_n, SEED + big_n as u64)
            };
            let set = Setting::of(&s, rho0, RayStarts::Outside);
            let key = big_n.to_string();
            let measured = fig11
                .iter()
                .find(|r| r.first().map(String::as_str) == Some(family) && r.get(1) == Some(&key))
                .map_or((String::new(), String::new()), |r| {
                    (r[3].clone(), r[4].clone())
                });
            row(
                &mut csv,
                &format!("{family} squares"),
                "beam",
                &set.geometry,
                &m,
                RayStarts::Outside,
                set.n_opt(cal, &m),
                (cal.t0(set.delta()), &|n| set.time(cal, &m, n)),
                measured,
            );
            big_n *= 10;
        }
    }
    slopes(ctx, cal, &fig11, rho0)?;
    // The shared scenes, as `auto` models them (triangles, rays starting
    // inside, t₀ left out); auto.csv and auto_sweep.csv hold the timed and
    // the counted best n of primary and bounce rays.
    let tm = cal.triangle_model();
    let auto_rows = ctx.read_rows("auto.csv");
    let sweep_rows = ctx.read_rows("auto_sweep.csv");
    let shared = SharedDir::new(&ctx.shared);
    for name in SCENES {
        let Ok(mesh) = load_obj(&shared.scene(name), &LoadOptions::TRIANGLES) else {
            ctx.log(&format!(
                "  {name}: not found under {}",
                ctx.shared.display()
            ));
            continue;
        };
        let stats = mesh.stats();
        let Some(bounds) = grid_bounds(&mesh.triangle_soup(), &[]) else {
            continue;
        };
        let g = Geometry::fitted(
            &tm,
            stats.count,
            stats.mean_area,
            stats.mean_circumference,
            &bounds,
        );
        let timed = auto_rows
            .iter()
            .find(|r| r.first().map(String::as_str) == Some(name))
            .and_then(|r| r.get(5).cloned())
            .unwrap_or_default();
        // auto_sweep.csv: scene, n, voxels, ns…, steps (6), initial (7), repeated (8).
        let swept: Vec<&Vec<String>> = sweep_rows
            .iter()
            .filter(|r| r.first().map(String::as_str) == Some(name))
            .collect();
        let counted = argmin(&swept, 1, |r| {
            let f = |i: usize| r.get(i)?.parse::<f64>().ok();
            Some(tm.t_x * f(6)? + tm.t_i * f(7)? + tm.t_r * f(8)?)
        });
        row(
            &mut csv,
            name,
            "primary+bounce",
            &g,
            &tm,
            RayStarts::Inside,
            tm.optimum(&g).0,
            (0.0, &|n| tm.time_per_ray(&g, n)),
            (timed, counted),
        );
    }
    ctx.write("optimum.csv", &csv)
}

/// The header of `slopes.csv`.
pub const SLOPES_HEADER: &str = "family,N_from,N_to,slope_model,slope_counted,slope_timed\n";

/// `slopes.csv`: the local exponent of the optimum n against N per decade,
/// d log n / d log N between N = 10^k and 10^(k+1), for the model (its
/// optimum to 0.1%) and the counted and timed best n of `fig11` (`fig11`:
/// the rows of fig11.csv), on the beam.
fn slopes(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    fig11: &[Vec<String>],
    rho0: f64,
) -> Result<(), AnalysisError> {
    let m = cal.polygon_model();
    let mut csv = String::from(SLOPES_HEADER);
    for family in ["scaled", "unscaled"] {
        let model_n = |big_n: usize| {
            let s = if family == "scaled" {
                SynthScene::scaled_squares(big_n, SEED + big_n as u64)
            } else {
                SynthScene::unscaled_squares(big_n, SEED + big_n as u64)
            };
            Setting::of(&s, rho0, RayStarts::Outside).n_opt_fine(cal, &m)
        };
        let measured = |big_n: usize, col: usize| {
            fig11
                .iter()
                .find(|r| {
                    r.first().map(String::as_str) == Some(family)
                        && r.get(1) == Some(&big_n.to_string())
                })
                .and_then(|r| r.get(col)?.parse::<f64>().ok())
        };
        let slope = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => format!("{:.3}", (b / a).log10()),
            _ => String::new(),
        };
        let mut big_n = 10usize;
        let mut n_model = model_n(big_n);
        while big_n < 1_000_000 {
            let next = big_n * 10;
            let n_next = model_n(next);
            let _ = writeln!(
                csv,
                "{family},{big_n},{next},{:.3},{},{}",
                (n_next / n_model).log10(),
                slope(measured(big_n, 4), measured(next, 4)),
                slope(measured(big_n, 3), measured(next, 3)),
            );
            (big_n, n_model) = (next, n_next);
        }
    }
    ctx.write("slopes.csv", &csv)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (11a) derived is the minimum of (10)'s n and n⁻¹ terms; the printed
    /// form differs from it by the factor 2 on α·t_i only.
    #[test]
    fn n_11a_minimises_the_two_leading_terms() {
        let m = CostModel::MEASURED;
        let g = Geometry::with_chord(10_000.0, 4e-4, 0.08, 0.7);
        let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
        let b = rho * c * m.t_i / 2.0 + a * m.t_i + rho * c * m.t_r / 4.0;
        let two_terms = |n: f64| 1.5 * m.t_x * rho * n + 1.5 * big_n * b / n;
        let n = n_11a(&g, &m, RayStarts::Inside);
        for dn in [-0.5, 0.5] {
            assert!(two_terms(n + dn) > two_terms(n));
        }
        let printed = n_11a_printed(&g, &m);
        assert!(printed < n);
        let no_area = Geometry { area: 0.0, ..g };
        assert!(
            (n_11a_printed(&no_area, &m) - n_11a(&no_area, &m, RayStarts::Inside)).abs() < 1e-9
        );
        // From outside, (7b)'s α·t_i is absent.
        assert!(n_11a(&g, &m, RayStarts::Outside) < printed);
        assert!((n_12a(&g, &m) - (2e4 * m.t_i / m.t_x).cbrt()).abs() < 1e-9);
        // (11b) is those terms' value there, plus the constant ones.
        let constant = 1.5 * big_n * (m.t_r + m.t_i / 2.0) * rho * a;
        let t = t_11b(&g, &m, RayStarts::Inside, 50.0);
        assert!((t - (50.0 + constant + two_terms(n))).abs() < 1e-6 * t);
    }
}
