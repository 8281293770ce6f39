//! The counting laws of §III on seeded scenes, measured against predicted:
//! references per object (5a), next-cell steps (6), initial and repeated
//! checks (7a), (7b), (8), the hit fraction (15), the ray length (16), and
//! the voxels a ray meets its hit object in (the paper's "three").
//! Deterministic for a seed: no timing.

use std::fmt::Write as _;

use grid_build::{RayStarts, miss_probability};
use grid_core::{Grid, Hit, Layout, Ray, Scratch};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::{measure, measure_rho0};
use crate::model::Setting;
use crate::synth::{Prims, RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, WEB_LENGTH, random_rays};

/// Voxels in which a ray meets the object it finally hits: those it
/// visits up to the hit whose overlap box the object touches.
fn voxels_meeting_hit(g: &Grid, ray: &Ray, hit: &Hit) -> u32 {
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

/// Runs the experiment: `counts.csv` and its figure.
pub(crate) fn counts(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("counts: the counting laws (5a), (6), (7a), (7b), (8), (15), (16), three voxels");
    let mut csv = String::from("scene,rays,n,law,predicted,measured,ratio\n");
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    let scenes = [
        (
            "squares",
            SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED),
        ),
        (
            "web",
            SynthScene::spiders_web(SQUARES_MATCH_N, WEB_LENGTH, SEED),
        ),
        ("dots", SynthScene::stellar_dots(100_000, SEED)),
    ];
    let mut figure_points: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (name, s) in &scenes {
        for (rname, rays, starts) in [
            ("beam", &beam, RayStarts::Outside),
            ("inside", &inside, RayStarts::Inside),
        ] {
            let rho0 = measure_rho0(rays);
            let set = Setting::of(s, rho0, starts);
            for n in [8u32, 16, 32, 64, 128] {
                let Some(g) = s.grid(n, Prims::Polygons, Layout::Hashed)? else {
                    continue;
                };
                let me = measure(&g, rays, 1);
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
    ctx.write("counts.csv", &csv)?;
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
