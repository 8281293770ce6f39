//! The counting laws of §III on seeded scenes, measured against predicted:
//! references per object (5a), next-cell steps (6), initial and repeated
//! checks (7a), (7b), (8), the hit fraction (15), the ray length (16), and
//! the voxels a ray meets its hit object in (the paper's "three").
//! Deterministic for a seed: no timing.

use std::fmt::Write as _;

use glam::Vec3;
use grid_build::{RayStarts, miss_probability};
use grid_core::{Grid, Hit, Layout, Ray, Scratch};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::{counted, measure_rho0};
use crate::model::Setting;
use crate::synth::{
    BEAM_DIRECTION, Prims, RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, WEB_LENGTH, parallel_rays,
    random_rays,
};

/// Voxels in which a ray meets the object it finally hits: those it
/// visits up to the hit whose overlap box the object touches.
pub(crate) fn voxels_meeting_hit(g: &Grid, ray: &Ray, hit: &Hit) -> u32 {
    let spec = *g.spec();
    let tris = g.triangles().len();
    let mut meets = 0u32;
    g.walk(ray, |v| {
        if v.t_enter > hit.t {
            return std::ops::ControlFlow::Break(());
        }
        let (lo, hi) = spec.overlap_box(v.voxel);
        let touches = match g.triangles().get(hit.primitive as usize) {
            Some(t) => grid_core::triangle_box_overlap(t, lo, hi),
            None => g.polygons()[hit.primitive as usize - tris].overlaps_box(lo, hi),
        };
        meets += u32::from(touches);
        std::ops::ControlFlow::Continue(())
    });
    meets
}

/// The header of `counts.csv`.
pub const COUNTS_HEADER: &str = "scene,rays,n,law,predicted,measured,ratio\n";

/// The scenes of `counts.csv`, by name, built only when `keep` wants one
/// of their rows.
const COUNTS_SCENES: [&str; 3] = ["squares", "web", "dots"];

/// The resolutions of `counts.csv`.
pub const COUNTS_NS: [u32; 5] = [8, 16, 32, 64, 128];

/// The rows of `counts.csv` (after [`COUNTS_HEADER`]) for `rays` rays per
/// set, restricted to the (scene, ray set, n) that `keep` accepts: the
/// whole file with `|_, _, _| true`. Deterministic: counts, no timing.
pub fn counts_rows(
    rays: usize,
    keep: &dyn Fn(&str, &str, u32) -> bool,
) -> Result<String, AnalysisError> {
    Ok(laws(rays, keep)?.0)
}

/// Counts against predictions: the CSV rows, and the points of the figure
/// by law.
#[allow(clippy::type_complexity)]
fn laws(
    rays: usize,
    keep: &dyn Fn(&str, &str, u32) -> bool,
) -> Result<(String, Vec<(String, Vec<(f64, f64)>)>), AnalysisError> {
    let mut csv = String::new();
    let beam = parallel_rays(rays, Vec3::from_array(BEAM_DIRECTION), RAY_SEED);
    let inside = random_rays(rays, RAY_SEED);
    let scene = |name: &str| match name {
        "squares" => SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED),
        "web" => SynthScene::spiders_web(SQUARES_MATCH_N, WEB_LENGTH, SEED),
        _ => SynthScene::stellar_dots(100_000, SEED),
    };
    let mut figure_points: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for name in COUNTS_SCENES {
        let wanted = |rname: &str| COUNTS_NS.iter().any(|&n| keep(name, rname, n));
        if !wanted("beam") && !wanted("inside") {
            continue;
        }
        let s = &scene(name);
        for (rname, rays, starts) in [
            ("beam", &beam, RayStarts::Outside),
            ("inside", &inside, RayStarts::Inside),
        ] {
            let rho0 = measure_rho0(rays);
            let set = Setting::of(s, rho0, starts);
            for n in COUNTS_NS {
                if !keep(name, rname, n) {
                    continue;
                }
                let Some(g) = s.grid(n, Prims::Polygons, Layout::Hashed)? else {
                    continue;
                };
                // Counts only: the timed passes `measure` adds are not used.
                let me = counted(&g, rays, &mut Scratch::new());
                let nf = f64::from(n);
                let p = set.counts(nf, me.rho);
                let mut three = (0u64, 0u64);
                let mut scratch = Scratch::new();
                for ray in rays.iter().take(2000) {
                    if let Some(h) = g.closest_hit(ray, &mut scratch) {
                        three.0 += u64::from(voxels_meeting_hit(&g, ray, &h));
                        three.1 += 1;
                    }
                }
                let mut law = |l: &str, pred: f64, meas: f64| {
                    let _ = writeln!(
                        csv,
                        "{name},{rname},{n},{l},{pred:.5},{meas:.5},{:.4}",
                        meas / pred
                    );
                    if let Some(e) = figure_points.iter_mut().find(|e| e.0 == l) {
                        e.1.push((pred, meas));
                    } else {
                        figure_points.push((l.to_string(), vec![(pred, meas)]));
                    }
                };
                law("(6) steps vs 3/2·ρ·n", p.steps, me.steps);
                law(
                    "(6) steps vs exact per direction",
                    me.walls - me.ends,
                    me.steps,
                );
                law(
                    "(5a) references per object",
                    set.refs(nf),
                    g.references() as f64 / set.big_n(),
                );
                law("(8)+(7b) initial checks", p.initial, me.initial);
                law("(7a)-(8) repeated checks", p.repeated, me.repeated);
                law(
                    "(7a)(+7b) all checks",
                    p.initial + p.repeated,
                    me.initial + me.repeated,
                );
                law("(16) ray length ρ", set.rho(), me.rho);
                law(
                    "(15) hit fraction 1−e^−δ",
                    1.0 - miss_probability(set.delta()),
                    me.hits,
                );
                if three.1 > 0 {
                    law(
                        "voxels meeting the hit object",
                        3.0,
                        three.0 as f64 / three.1 as f64,
                    );
                }
            }
        }
    }
    Ok((csv, figure_points))
}

/// Runs the experiment: `counts.csv` and its figure.
pub(crate) fn counts(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("counts: the counting laws (5a), (6), (7a), (7b), (8), (15), (16), three voxels");
    let (rows, figure_points) = laws(ctx.rays, &|_, _, _| true)?;
    ctx.write("counts.csv", &format!("{COUNTS_HEADER}{rows}"))?;
    let series: Vec<Series> = figure_points
        .into_iter()
        .enumerate()
        .filter(|(_, (l, _))| !l.starts_with("(15)") && !l.starts_with("(16)"))
        .map(|(i, (l, pts))| Series::points(&l, pts, i))
        .collect();
    let mut all = series;
    all.push(Series::line(
        "measured = predicted",
        vec![(1e-3, 1e-3), (1e4, 1e4)],
        9,
    ));
    ctx.figure(
        "counts",
        &[Panel::new(
            "Counting laws: measured against predicted",
            "predicted (per ray or per object)",
            "measured",
            true,
            true,
            all,
        )],
    )
}
