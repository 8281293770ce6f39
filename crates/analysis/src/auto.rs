//! `--resolution auto` on the shared scenes: auto's grid against a sweep
//! of n a factor √2 apart, all timed in turns on each scene's primary and
//! bounce rays. Auto passes when it is within [`AUTO_TOLERANCE`] of the
//! sweep's best.

use std::fmt::Write as _;

use grid_build::{Calibration, Resolution};
use grid_core::Grid;
use protocol::{SCENES, SharedDir};
use scene::{GridOptions, LoadOptions, MeshGrid, load_obj};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::measure::{Measure, measure_interleaved};
use crate::model::{SWEEP_HALF_WIDTH, sweep_around};

/// Auto must come within this factor of the best time of the sweep.
const AUTO_TOLERANCE: f64 = 1.10;

/// Runs the experiment: `auto.csv` and `auto_sweep.csv`.
pub(crate) fn auto(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("auto: --resolution auto against a sweep of n on the shared scenes");
    let model = cal.triangle_model();
    let mut csv = String::from(
        "scene,triangles,auto_n,auto_voxels,auto_ns,best_n,best_ns,ratio,within_10pct,model_pred_ns\n",
    );
    let mut sweep =
        String::from("scene,n,voxels,ns_per_ray,ns_median,ns_worst,steps,initial,repeated\n");
    let shared = SharedDir::new(&ctx.shared);
    for name in SCENES {
        let mesh = load_obj(&shared.scene(name), &LoadOptions::TRIANGLES)?;
        let mut rays = Vec::new();
        for set in ["primary", "bounce"] {
            let mut r = protocol::read_rays(&shared.rays(name, set))?;
            r.truncate(ctx.rays);
            rays.extend(r);
        }
        let build = |resolution: Resolution| -> Result<MeshGrid, AnalysisError> {
            let options = GridOptions {
                resolution,
                model,
                ..GridOptions::default()
            };
            Ok(MeshGrid::build(&mesh, name, &options)?)
        };
        // Auto's grid and the sweep's, all built first and then timed in
        // turns (see `measure_interleaved`).
        let auto = build(Resolution::Auto)?;
        let n_auto = auto.choice.n;
        let mut swept = Vec::new();
        for n in sweep_around(n_auto, SWEEP_HALF_WIDTH, 1000.0) {
            let g = build(Resolution::Cubic(n))?;
            if (g.choice.n - n_auto).abs() >= 0.5 {
                swept.push(g);
            }
        }
        let grids: Vec<&Grid> = std::iter::once(&auto.grid)
            .chain(swept.iter().map(|g| &g.grid))
            .collect();
        let measured = measure_interleaved(&grids, &rays, ctx.repeats);
        let tag = |g: &Grid, n: f64, m: &Measure| {
            format!(
                "{name},{n:.1},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
                g.spec().voxel_count(),
                m.ns,
                m.ns_median,
                m.ns_worst,
                m.steps,
                m.initial,
                m.repeated
            )
        };
        let auto_ns = measured[0].ns;
        let mut best = (auto_ns, n_auto);
        sweep.push_str(&tag(&auto.grid, n_auto, &measured[0]));
        for (g, m) in swept.iter().zip(&measured[1..]) {
            sweep.push_str(&tag(&g.grid, g.choice.n, m));
            if m.ns < best.0 {
                best = (m.ns, g.choice.n);
            }
        }
        drop(swept);
        let best_ns = best.0;
        let ratio = auto_ns / best_ns;
        let _ = writeln!(
            csv,
            "{name},{},{n_auto:.1},{},{auto_ns:.3},{:.1},{best_ns:.3},{ratio:.4},{},{:.3}",
            mesh.triangle_count(),
            auto.grid.spec().voxel_count(),
            best.1,
            ratio <= AUTO_TOLERANCE,
            auto.choice.predicted_ns_per_ray
        );
        ctx.log(&format!(
            "  {name:20} auto n {n_auto:6.1}: {auto_ns:8.1} ns/ray; best n {:6.1}: {best_ns:8.1}; ratio {ratio:.3}",
            best.1
        ));
    }
    ctx.write("auto.csv", &csv)?;
    ctx.write("auto_sweep.csv", &sweep)
}
