//! `gridtrace render`: a picture of a scene (the built-in Cornell box when
//! none is given), with a progress bar and a summary of what the rays cost.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use indicatif::{ProgressBar, ProgressStyle};
use render::{RenderSettings, Scene, render, to_srgb8};
use scene::{Camera, CameraArgs};
use serde::Serialize;

use crate::cli::{Global, RenderArgs};
use crate::load::load;
use crate::summary::{GridSummary, emit};

#[derive(Serialize)]
struct RenderSummary {
    #[serde(flatten)]
    grid: GridSummary,
    output: String,
    width: u32,
    height: u32,
    aov: String,
    threads: usize,
    /// The SIMD width of the lane tests (`--lanes`): 4, or 8 with AVX2.
    lanes: usize,
    trace_ms: f64,
    rays: u64,
    primary_rays: u64,
    mrays_per_s: f64,
    /// Per counted primary ray (`null` when packets traced them uncounted).
    voxels_stepped_per_ray: Option<f64>,
    tests_per_ray: Option<f64>,
    heat_max: u32,
}

pub fn run(global: &Global, args: &RenderArgs) -> Result<()> {
    crate::pool::in_pool(args.threads, |threads| run_in_pool(global, args, threads))
}

fn camera(args: &RenderArgs, bounds: grid_core::Aabb, built_in: bool) -> Result<Camera> {
    let aspect = args.width as f32 / args.height as f32;
    let framed = if built_in {
        scene::default_camera()
    } else {
        Camera::framing(bounds, aspect)
    };
    let given = CameraArgs {
        eye: args.eye,
        target: args.target,
        up: args.up,
        fov: args.fov,
    };
    given.camera(framed).map_err(|e| anyhow!("bad camera: {e}"))
}

fn run_in_pool(global: &Global, args: &RenderArgs, threads: usize) -> Result<()> {
    let loaded = load(
        args.scene.as_deref(),
        args.polygons,
        &args.grid,
        global.quiet,
    )?;
    let grid_summary = GridSummary::of(&loaded);
    let bounds = loaded.grid.spec().bounds();
    let camera = camera(args, bounds, loaded.built_in)?;
    let name = loaded.name.clone();
    let scene = {
        let (mesh, grid) = loaded.into_mesh_grid()?;
        Scene::new(grid, mesh).map_err(|e| anyhow!("{name}: {e}"))?
    };
    let settings = RenderSettings {
        width: args.width,
        height: args.height,
        aov: args.aov,
        max_depth: args.max_depth.min(render::MAX_DEPTH_LIMIT),
        shadows: !args.no_shadows,
        reflections: !args.no_reflections,
        refraction: !args.no_refraction,
        exposure: args.exposure,
        packets: args.packets,
        ..RenderSettings::default()
    };

    let bar = if global.quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} rendering [{bar:40}] {pos}/{len} tiles {elapsed_precise}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    };
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let start = Instant::now();
    let frame = render(
        &scene,
        &camera,
        &settings,
        &progress,
        &AtomicBool::new(false),
    )
    .ok_or_else(|| anyhow!("rendering was cancelled"))?;
    let trace_ms = start.elapsed().as_secs_f64() * 1e3;
    bar.finish_and_clear();

    let pixels = to_srgb8(&frame);
    image::save_buffer(
        &args.output,
        &pixels,
        frame.width,
        frame.height,
        image::ColorType::Rgb8,
    )
    .with_context(|| format!("writing {}", args.output.display()))?;

    let t = frame.totals;
    let per_primary = |x: u64| (t.counted_rays > 0).then(|| x as f64 / t.counted_rays as f64);
    let summary = RenderSummary {
        grid: grid_summary,
        output: args.output.display().to_string(),
        width: frame.width,
        height: frame.height,
        aov: args.aov.to_string(),
        threads,
        lanes: grid_core::Lanes::preferred().count(),
        trace_ms,
        rays: t.rays,
        primary_rays: t.primary_rays,
        mrays_per_s: t.rays as f64 / trace_ms.max(1e-9) / 1e3,
        voxels_stepped_per_ray: per_primary(t.voxels_stepped),
        tests_per_ray: per_primary(t.intersection_tests),
        heat_max: frame.heat_max,
    };
    let mut lines = summary.grid.lines();
    lines.push(format!(
        "render       {}x{} {} in {:.1} ms on {} thread(s), {} lanes: {} rays ({} primary), {:.2} Mrays/s",
        summary.width,
        summary.height,
        summary.aov,
        summary.trace_ms,
        threads,
        summary.lanes,
        summary.rays,
        summary.primary_rays,
        summary.mrays_per_s
    ));
    lines.push(match (summary.voxels_stepped_per_ray, summary.tests_per_ray) {
        (Some(steps), Some(tests)) => format!(
            "per ray      {steps:.1} voxels stepped, {tests:.1} intersection checks (primary rays)"
        ),
        _ => "per ray      not counted (packets; without --packets they are)".to_owned(),
    });
    if args.aov.is_heatmap() {
        lines.push(format!(
            "heatmap      black = 0 .. bright = {} per pixel",
            summary.heat_max
        ));
    }
    lines.push(format!("wrote        {}", summary.output));
    emit(global, &summary, &lines)
}
