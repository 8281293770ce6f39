//! The timed verdicts of Figures 10–12, the Examples and the polygon
//! sweep, re-timed interleaved with intervals (issue 17: those figures
//! were timed one grid after another, and two identical scenes in one run
//! came out 40% apart).
//!
//! Each comparison's grids are built first and then timed in turns
//! (`time_in_turns`: the order rotating each round; within a round each
//! chunk of 256 rays traced three times back to back and its fastest
//! kept, so that a round is not a measure of how much of a core this
//! process got), so a slow spell of the machine falls on all of them
//! alike. The rays end as `measure`'s do (its stand-in shading). A claim is read off the per-round quantity it is about (a
//! ratio of two grids' times in the same round, or a fraction of one) as
//! the median and quartiles of the rounds, and the verdict is "holds" or
//! "does not hold" when the whole interval [q1, q3] lies on one side of
//! the claim's threshold, otherwise "cannot be decided on this machine".
//! The figures' own CSVs (the sweeps that chose the best n) are not
//! re-timed; the grids here are at the n those files name.
//!
//! The Examples' exponents are fitted per round: t − t₀ of the three
//! sizes of a family, timed in the same round, against N.
//!
//! Not here: Figure 11 at N = 10⁶ (a grid near its best n takes about
//! 1 GB, two cannot be held at once under the sweep's budget).
//!
//! Written: `intervals.csv`.

use std::fmt::Write as _;

use grid_build::{Calibration, RayStarts};
use grid_core::{Grid, Layout, Ray, Scratch};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::fit::{exponent, quartiles};
use crate::measure::{counted, measure_rho0, shade, time_in_turns};
use crate::mechanism::Pass;
use crate::model::{SWEEP_MAX_N, Setting, sweep_around};
use crate::synth::{Prims, RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, WEB_LENGTH, random_rays};
use crate::threads::load_average;

/// Rounds at least, whatever `--repeats` says: a quartile of fewer rounds
/// is hardly an interval.
const MIN_ROUNDS: usize = 11;

/// The header of `intervals.csv`.
pub const INTERVALS_HEADER: &str =
    "figure,claim,quantity,threshold,rounds,q1,median,q3,verdict,load_before,load_after\n";

/// How a claim reads its quantity against the threshold.
#[derive(Clone, Copy)]
enum Side {
    /// The claim is that the quantity is above the threshold.
    Above,
    /// The claim is that it is below.
    Below,
    /// The claim is that it lies within the threshold of 1 (|q − 1| ≤ t).
    Near,
}

/// The verdict on a claim from the quartiles of its per-round quantity.
fn verdict(q: [f64; 3], side: Side, threshold: f64) -> &'static str {
    let (holds, fails) = match side {
        Side::Above => (q[0] > threshold, q[2] < threshold),
        Side::Below => (q[2] < threshold, q[0] > threshold),
        Side::Near => (
            q[0] >= 1.0 - threshold && q[2] <= 1.0 + threshold,
            q[2] < 1.0 - threshold || q[0] > 1.0 + threshold,
        ),
    };
    if holds {
        "holds"
    } else if fails {
        "does not hold"
    } else {
        "cannot be decided on this machine"
    }
}

/// The rows being written, with the load average around each timing.
struct Rows {
    csv: String,
    rounds: usize,
}

impl Rows {
    fn add(
        &mut self,
        ctx: &Ctx<'_>,
        what: [&str; 3],
        mut values: Vec<f64>,
        side: Side,
        threshold: f64,
        load: (f64, f64),
    ) {
        let q = quartiles(&mut values);
        let v = verdict(q, side, threshold);
        let line = format!(
            "{},{},{},{threshold},{},{:.4},{:.4},{:.4},{v},{:.2},{:.2}",
            what[0], what[1], what[2], self.rounds, q[0], q[1], q[2], load.0, load.1
        );
        ctx.log(&format!("  {line}"));
        let _ = writeln!(self.csv, "{line}");
    }
}

/// Times `grids` in turns: per-round ns per ray of each, and the load
/// average before and after.
/// The hit fraction of each grid comes from a counted pass first.
fn timed(grids: &[&Grid], rays: &[Ray], rounds: usize) -> (Vec<Vec<f64>>, Vec<f64>, (f64, f64)) {
    let mut scratch = Scratch::new();
    let hits = grids
        .iter()
        .map(|g| counted(g, rays, &mut scratch).hits)
        .collect();
    let mut passes: Vec<Box<Pass<'_>>> = grids
        .iter()
        .map(|&g| {
            let mut scratch = Scratch::new();
            Box::new(move |range: std::ops::Range<usize>| {
                let mut sum = 0.0f32;
                for ray in &rays[range] {
                    sum += shade(g, ray, g.closest_hit(ray, &mut scratch));
                }
                u64::from(sum.to_bits())
            }) as Box<Pass<'_>>
        })
        .collect();
    let mut refs: Vec<&mut Pass<'_>> = passes.iter_mut().map(|p| &mut **p).collect();
    let before = load_average();
    let k = rays.len().max(1) as f64;
    let ns = time_in_turns(&mut refs, rays.len(), rounds)
        .into_iter()
        .map(|v| v.into_iter().map(|t| t / k).collect())
        .collect();
    (ns, hits, (before, load_average()))
}

/// Per round, `a[r] / b[r]`.
fn ratio(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x / y).collect()
}

/// Runs the experiment: `intervals.csv`.
pub(crate) fn intervals(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("intervals: Figures 10-12, the Examples and the polygon sweep re-timed interleaved");
    let rounds = ctx.repeats.max(MIN_ROUNDS);
    let mut rows = Rows {
        csv: String::from(INTERVALS_HEADER),
        rounds,
    };
    let rays = ctx.beam();
    fig10(ctx, cal, &rays, &mut rows)?;
    polygons(ctx, &rays, &mut rows)?;
    fig11(ctx, cal, &rays, &mut rows)?;
    examples(ctx, cal, &rays, &mut rows)?;
    ctx.write("intervals.csv", &rows.csv)
}

/// Figure 10: the sweep of 10,000 squares in turns; per n the time
/// against (10), and the model's optimum against the measured best.
fn fig10(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    rays: &[Ray],
    rows: &mut Rows,
) -> Result<(), AnalysisError> {
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let set = Setting::of(&s, measure_rho0(rays), RayStarts::Outside);
    let m = cal.polygon_model();
    let n_model = sweep_around(set.n_opt(cal, &m), 0, SWEEP_MAX_N)[0];
    let mut ns: Vec<u32> = if ctx.quick {
        vec![16, 32, 64]
    } else {
        vec![4, 6, 8, 11, 16, 23, 32, 45, 64, 90, 128, 181, 256]
    };
    if !ns.contains(&n_model) {
        ns.push(n_model);
        ns.sort_unstable();
    }
    let grids: Vec<Grid> = ns
        .iter()
        .map(|&n| s.required_grid(n, Prims::Polygons, Layout::Hashed, "a Figure 10 grid"))
        .collect::<Result<_, _>>()?;
    let refs: Vec<&Grid> = grids.iter().collect();
    let (t, _, load) = timed(&refs, rays, rows.rounds);
    for (i, &n) in ns.iter().enumerate() {
        let model = set.time(cal, &m, f64::from(n));
        rows.add(
            ctx,
            [
                "fig10",
                &format!("measured time at n = {n} within 20% of (10)'s {model:.0} ns"),
                "measured / (10)",
            ],
            t[i].iter().map(|x| x / model).collect(),
            Side::Near,
            0.2,
            load,
        );
    }
    // The measured best: the least median over the rounds.
    let med = |v: &[f64]| quartiles(&mut v.to_vec())[1];
    let best = (0..ns.len())
        .min_by(|&a, &b| med(&t[a]).total_cmp(&med(&t[b])))
        .unwrap_or(0);
    let at_model = ns.iter().position(|&n| n == n_model).unwrap_or(best);
    rows.add(
        ctx,
        [
            "fig10",
            &format!(
                "the model's optimum n = {n_model} is as fast as the measured best n = {} (within 5%)",
                ns[best]
            ),
            "time at the model's n / time at the best n",
        ],
        ratio(&t[at_model], &t[best]),
        Side::Below,
        1.05,
        load,
    );
    Ok(())
}

/// The polygon sweep: at each n the four variants in turns; polygons
/// against triangles and the hashed table against dense offsets.
fn polygons(ctx: &Ctx<'_>, rays: &[Ray], rows: &mut Rows) -> Result<(), AnalysisError> {
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let ns: &[u32] = if ctx.quick {
        &[32]
    } else {
        &[16, 23, 32, 45, 64, 90, 128]
    };
    for &n in ns {
        let grid = |prims, layout| s.required_grid(n, prims, layout, "a polygon-sweep grid");
        let g = [
            grid(Prims::Polygons, Layout::Hashed)?,
            grid(Prims::Triangles, Layout::Hashed)?,
            grid(Prims::Polygons, Layout::Dense)?,
            grid(Prims::Triangles, Layout::Dense)?,
        ];
        let (t, _, load) = timed(&g.each_ref(), rays, rows.rounds);
        let claims = [
            (
                "polygons (edge subsets) faster than two triangles each; hashed",
                1,
                0,
            ),
            ("polygons faster than triangles; dense", 3, 2),
            ("dense offsets faster than the hash; polygons", 0, 2),
            ("dense offsets faster than the hash; triangles", 1, 3),
        ];
        for (claim, slow, fast) in claims {
            rows.add(
                ctx,
                [
                    "polygons",
                    &format!("{claim}; n = {n}"),
                    "time of the other / time of this",
                ],
                ratio(&t[slow], &t[fast]),
                Side::Above,
                1.0,
                load,
            );
        }
    }
    Ok(())
}

/// Figures 11a and 12: the scenes of N = 10³…10⁵ at the best n
/// `fig11.csv` names (the model's n where it names none), in turns.
fn fig11(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    rays: &[Ray],
    rows: &mut Rows,
) -> Result<(), AnalysisError> {
    let sizes: &[usize] = if ctx.quick {
        &[1_000, 10_000]
    } else {
        &[1_000, 10_000, 100_000]
    };
    let fig11 = ctx.read_rows("fig11.csv");
    let rho0 = measure_rho0(rays);
    let m = cal.polygon_model();
    // (family, N, grid); the two families' scenes are one at N = 10⁴.
    let mut scenes: Vec<(&str, usize, Grid)> = Vec::new();
    for &big_n in sizes {
        for family in ["scaled", "unscaled"] {
            if family == "unscaled" && big_n == SQUARES_MATCH_N {
                continue;
            }
            let s = if family == "scaled" {
                SynthScene::scaled_squares(big_n, SEED + big_n as u64)
            } else {
                SynthScene::unscaled_squares(big_n, SEED + big_n as u64)
            };
            let set = Setting::of(&s, rho0, RayStarts::Outside);
            let g = at_best_n(&fig11, family, big_n, &s, set.n_opt(cal, &m))?;
            scenes.push((family, big_n, g));
        }
    }
    let refs: Vec<&Grid> = scenes.iter().map(|s| &s.2).collect();
    let (t, hits, load) = timed(&refs, rays, rows.rounds);
    let find = |family: &str, big_n: usize| {
        scenes
            .iter()
            .position(|s| s.1 == big_n && (s.0 == family || big_n == SQUARES_MATCH_N))
    };
    let t_shade = local_shading(ctx);
    for family in ["scaled", "unscaled"] {
        for pair in sizes.windows(2) {
            let (Some(a), Some(b)) = (find(family, pair[0]), find(family, pair[1])) else {
                continue;
            };
            let (claim, side, threshold) = if family == "scaled" {
                ("time approaches a constant (within 20%)", Side::Near, 0.2)
            } else if pair[0] >= SQUARES_MATCH_N {
                ("time falls above N = 10^4", Side::Below, 1.0)
            } else {
                ("time rises up to N = 10^4", Side::Above, 1.0)
            };
            rows.add(
                ctx,
                [
                    "fig11a",
                    &format!("{family}: {claim}; N = {} to {}", pair[0], pair[1]),
                    "time at the larger N / time at the smaller",
                ],
                ratio(&t[b], &t[a]),
                side,
                threshold,
                load,
            );
        }
        for &big_n in sizes {
            let Some(i) = find(family, big_n) else {
                continue;
            };
            let h = hits[i];
            let irr = cal.t0_measured(h) + h * cal.t_i_polygon + h * t_shade;
            rows.add(
                ctx,
                [
                    "fig12",
                    &format!(
                        "{family} N = {big_n}: the irreducible part is more than half (t_shade {t_shade:.1} ns per hit)"
                    ),
                    "irreducible / total",
                ],
                t[i].iter().map(|x| irr / (x + h * t_shade)).collect(),
                Side::Above,
                0.5,
                load,
            );
        }
    }
    Ok(())
}

/// Examples 2 and 3: each family's three sizes at the best n
/// `examples_points.csv` names (the model's where it names none), in
/// turns; per round the exponent of t − t₀ against N, against the
/// prediction (within 20% of it), and for the dots against Example 3's
/// N^1/4 as well.
fn examples(
    ctx: &Ctx<'_>,
    cal: &Calibration,
    beam: &[Ray],
    rows: &mut Rows,
) -> Result<(), AnalysisError> {
    let points = ctx.read_rows("examples_points.csv");
    let inside = random_rays(ctx.rays, RAY_SEED);
    let m = cal.polygon_model();
    let sizes: &[usize] = if ctx.quick {
        &[100, 1_000]
    } else {
        &[100, 1_000, 10_000]
    };
    // (family, predicted exponent, rays, where the rays start).
    let families: [(&str, f64, &[Ray], RayStarts); 4] = [
        ("web scaled", 1.0 / 3.0, beam, RayStarts::Outside),
        ("web unscaled", 0.5, beam, RayStarts::Outside),
        ("dots beam", 1.0 / 3.0, beam, RayStarts::Outside),
        ("dots inside", 1.0 / 3.0, &inside, RayStarts::Inside),
    ];
    for (family, predicted, rays, starts) in families {
        let mut grids = Vec::new();
        let mut big_ns = Vec::new();
        for &size in sizes {
            let seed = SEED + size as u64;
            let (s, big_n) = match family {
                "web scaled" => {
                    let len = WEB_LENGTH * (SQUARES_MATCH_N as f32 / size as f32).cbrt();
                    (SynthScene::spiders_web(size, len.min(0.9), seed), size)
                }
                "web unscaled" => (SynthScene::spiders_web(size, WEB_LENGTH, seed), size),
                _ => (SynthScene::stellar_dots(size * 10, seed), size * 10),
            };
            let set = Setting::of(&s, measure_rho0(rays), starts);
            grids.push(at_best_n(&points, family, big_n, &s, set.n_opt(cal, &m))?);
            big_ns.push(big_n as f64);
        }
        let refs: Vec<&Grid> = grids.iter().collect();
        let (t, hits, load) = timed(&refs, rays, rows.rounds);
        let exponents: Vec<f64> = (0..rows.rounds)
            .map(|r| {
                let pts: Vec<(f64, f64)> = (0..grids.len())
                    .map(|i| (big_ns[i], t[i][r] - cal.t0_measured(hits[i])))
                    .collect();
                exponent(&pts)
            })
            .collect();
        let mut claims = vec![(predicted, "the paper's")];
        if family.starts_with("dots") {
            claims.push((0.25, "Example 3's"));
        }
        for (p, whose) in claims {
            rows.add(
                ctx,
                [
                    "examples",
                    &format!("{family}: t - t0 grows as {whose} N^{p:.3} (within 20%)"),
                    "fitted exponent / predicted",
                ],
                exponents.iter().map(|e| e / p).collect(),
                Side::Near,
                0.2,
                load,
            );
        }
        let q = quartiles(&mut exponents.clone());
        ctx.log(&format!(
            "  {family}: t - t0 exponent {:.3} [{:.3}, {:.3}]",
            q[1], q[0], q[2]
        ));
    }
    Ok(())
}

/// The grid of `s` at the best n a sweep's per-N rows (`fig11.csv`,
/// `examples_points.csv`: family, N, n_model, n_best, …) name for
/// `family` at `big_n`, or at the model's `n_model` where they name none.
fn at_best_n(
    rows: &[Vec<String>],
    family: &str,
    big_n: usize,
    s: &SynthScene,
    n_model: f64,
) -> Result<Grid, AnalysisError> {
    let n = rows
        .iter()
        .find(|r| {
            r.first().is_some_and(|f| f == family)
                && r.get(1).is_some_and(|v| *v == big_n.to_string())
        })
        .and_then(|r| r.get(3)?.parse::<u32>().ok())
        .unwrap_or_else(|| sweep_around(n_model, 0, SWEEP_MAX_N)[0]);
    s.required_grid(
        n,
        Prims::Polygons,
        Layout::Hashed,
        "a grid at a sweep's best n",
    )
}

/// The renderer's local shading per hit (`shading.csv`, the built-in
/// Cornell box's median), or 0 where it has not been measured.
fn local_shading(ctx: &Ctx<'_>) -> f64 {
    ctx.read_rows("shading.csv")
        .iter()
        .find(|r| r.first().is_some_and(|s| s == crate::shading::BUILT_IN))
        .and_then(|r| r.get(7)?.parse().ok())
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_verdict_needs_the_whole_interval_on_one_side_of_the_threshold() {
        assert_eq!(verdict([0.6, 0.7, 0.8], Side::Above, 0.5), "holds");
        assert_eq!(verdict([0.3, 0.4, 0.45], Side::Above, 0.5), "does not hold");
        assert_eq!(
            verdict([0.45, 0.5, 0.55], Side::Above, 0.5),
            "cannot be decided on this machine"
        );
        assert_eq!(verdict([0.9, 0.95, 1.04], Side::Below, 1.05), "holds");
        assert_eq!(verdict([1.1, 1.2, 1.3], Side::Below, 1.05), "does not hold");
        assert_eq!(verdict([0.85, 1.0, 1.15], Side::Near, 0.2), "holds");
        assert_eq!(verdict([1.3, 1.5, 1.7], Side::Near, 0.2), "does not hold");
        assert_eq!(
            verdict([1.1, 1.2, 1.3], Side::Near, 0.2),
            "cannot be decided on this machine"
        );
        assert_eq!(ratio(&[2.0, 3.0], &[1.0, 2.0]), vec![2.0, 1.5]);
    }
}
