//! t₀'s lighting term measured from the renderer (§IV, t₀: "the time to do
//! the lighting calculations when an intersection occurs"; Figure 12;
//! issue 17). The synthetic experiments end a ray with a stand-in of a few
//! multiplications (`measure`'s Lambert term), so their t_s + t_l says
//! nothing of a real shader's cost; this measures what `crates/render`'s
//! Whitted shader adds per primary hit.
//!
//! The same frame (camera rays, tiles, one thread: `IncrementalRender`) is
//! rendered three ways: the depth AOV (trace only: the same counted
//! closest hit per pixel, no shading), shaded with no secondary rays
//! (emission, ambient, Lambert and Blinn–Phong terms of every light: the
//! local lighting model), and shaded with shadow rays (one per light per
//! lit hit; still no reflection or refraction). The shading cost per hit
//! is the difference to the depth frame divided by the frame's hits, read
//! two ways: callgrind instructions (deterministic; the harness kernel
//! `shading`) and ns timed in turns (the quartiles of the per-round
//! differences). The depth AOV's own colouring pass (a min/max and a grey
//! per pixel) counts against the shading, so the cost is if anything
//! underestimated, by a few instructions per pixel.
//!
//! Written: `shading.csv`.

use std::fmt::Write as _;
use std::path::Path;

use render::{Aov, Frame, IncrementalRender, RenderSettings, Scene};
use scene::{Camera, GridOptions, LoadOptions, MeshGrid, default_camera, default_scene, load_obj};

use crate::AnalysisError;
use crate::callgrind::{self, harness_kernel};
use crate::context::Ctx;
use crate::fit::quartiles;
use crate::measure::time_in_turns;

/// The built-in Cornell box (`gridtrace render` with no scene), by the
/// name the harness takes for it.
pub(crate) const BUILT_IN: &str = "built-in";

/// The scenes: the README's built-in Cornell box (one light from its
/// emitter) and the shared bunny (the default light and the headlight).
const SCENES: [&str; 2] = [BUILT_IN, "bunny"];

/// The frame: 12,288 camera rays, a few ms a frame.
const WIDTH: u32 = 128;
const HEIGHT: u32 = 96;

/// Rounds of the timed frames at least: a frame is a few ms, so 21 rounds
/// of three frames (best of 3 each) take about a second per scene.
const MIN_ROUNDS: usize = 21;

/// The header of `shading.csv`.
pub const SHADING_HEADER: &str = "scene,pixels,hits,ir_depth_per_pixel,ir_local_per_hit,ir_shadows_per_hit,ns_local_per_hit_q1,ns_local_per_hit_median,ns_local_per_hit_q3,ns_shadows_per_hit_q1,ns_shadows_per_hit_median,ns_shadows_per_hit_q3,rounds\n";

/// The three renderings of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Variant {
    /// The depth AOV: trace only.
    Depth,
    /// Shaded, local lighting only.
    Local,
    /// Shaded with shadow rays.
    Shadows,
}

impl Variant {
    const ALL: [Variant; 3] = [Variant::Depth, Variant::Local, Variant::Shadows];

    fn arg(self) -> &'static str {
        match self {
            Variant::Depth => "depth",
            Variant::Local => "local",
            Variant::Shadows => "shadows",
        }
    }

    fn settings(self) -> RenderSettings {
        RenderSettings {
            width: WIDTH,
            height: HEIGHT,
            aov: if self == Variant::Depth {
                Aov::Depth
            } else {
                Aov::Shaded
            },
            max_depth: 0,
            shadows: self == Variant::Shadows,
            reflections: false,
            refraction: false,
            ..RenderSettings::default()
        }
    }
}

/// A scene to render and its camera: the built-in box with its own
/// camera, or a shared scene framed as `gridtrace render` frames it.
fn load(shared: &Path, name: &str) -> Result<(Scene, Camera), AnalysisError> {
    let (mesh, camera) = if name == BUILT_IN {
        (
            default_scene(&LoadOptions::TRIANGLES)?,
            Some(default_camera()),
        )
    } else {
        let file = protocol::SharedDir::new(shared).scene(name);
        (load_obj(&file, &LoadOptions::TRIANGLES)?, None)
    };
    let built = MeshGrid::build(&mesh, name, &GridOptions::default())?;
    let scene = Scene::from_mesh_grid(built, mesh)?;
    let camera =
        camera.unwrap_or_else(|| Camera::framing(scene.bounds(), WIDTH as f32 / HEIGHT as f32));
    Ok((scene, camera))
}

/// One frame, traced a tile at a time on this thread.
fn frame(scene: &Scene, camera: &Camera, variant: Variant) -> Option<Frame> {
    let mut render = IncrementalRender::new(*camera, variant.settings());
    while render.trace_tile(scene) {}
    render.finish()
}

/// A frame's checksum, kept from the optimiser: rays traced and hits.
fn checksum(frame: Option<Frame>) -> u64 {
    frame.map_or(0, |f| {
        f.totals.rays + f.depth.iter().filter(|d| d.is_finite()).count() as u64
    })
}

/// `gridtrace harness shading depth|local|shadows SHARED SCENE`.
pub(crate) fn harness(args: &[String]) -> Result<u64, AnalysisError> {
    let bad = || AnalysisError::Harness {
        message: format!("shading wants depth|local|shadows SHARED SCENE, not {args:?}"),
    };
    let [variant, shared, name] = args else {
        return Err(bad());
    };
    let variant = Variant::ALL
        .into_iter()
        .find(|v| v.arg() == variant)
        .ok_or_else(bad)?;
    let (scene, camera) = load(Path::new(shared), name)?;
    Ok(harness_kernel(&mut || {
        checksum(frame(&scene, &camera, variant))
    }))
}

/// What the renderer adds per primary hit, in one scene.
#[derive(Clone, Debug)]
pub(crate) struct ShadingCost {
    /// The scene's name.
    pub(crate) scene: String,
    /// ns per hit of the local lighting, quartiles of the rounds.
    pub(crate) local: [f64; 3],
    /// ns per hit with the shadow rays, quartiles of the rounds.
    pub(crate) shadows: [f64; 3],
}

/// Measures the scenes (the built-in one only in a quick run, or when the
/// shared scenes are not there) and writes `shading.csv`.
pub(crate) fn shading(ctx: &Ctx<'_>) -> Result<Vec<ShadingCost>, AnalysisError> {
    ctx.log("shading: the renderer's cost per primary hit (depth AOV against shaded)");
    let count = callgrind::available();
    let mut csv = String::from(SHADING_HEADER);
    let mut out = Vec::new();
    for name in SCENES {
        if name != BUILT_IN
            && (ctx.quick || !protocol::SharedDir::new(&ctx.shared).scene(name).exists())
        {
            ctx.log(&format!(
                "  {name}: not measured (quick run or no shared scene)"
            ));
            continue;
        }
        let (scene, camera) = load(&ctx.shared, name)?;
        let hits = frame(&scene, &camera, Variant::Depth)
            .map_or(0, |f| f.depth.iter().filter(|d| d.is_finite()).count())
            .max(1) as f64;
        let pixels = f64::from(WIDTH * HEIGHT);
        let ir = |v: Variant| -> Result<Option<f64>, AnalysisError> {
            if !count {
                return Ok(None);
            }
            let shared = ctx.shared.display().to_string();
            let args = ["shading", v.arg(), &shared, name].map(String::from);
            Ok(Some(callgrind::count(&args)?.ir as f64))
        };
        let (ir_depth, ir_local, ir_shadows) = (
            ir(Variant::Depth)?,
            ir(Variant::Local)?,
            ir(Variant::Shadows)?,
        );
        let per_hit = |a: Option<f64>| match (a, ir_depth) {
            (Some(a), Some(d)) => format!("{:.1}", (a - d) / hits),
            _ => String::new(),
        };
        let rounds = ctx.repeats.max(MIN_ROUNDS);
        let mut passes: Vec<Box<dyn FnMut(std::ops::Range<usize>) -> u64>> = Variant::ALL
            .into_iter()
            .map(|v| {
                let (scene, camera) = (&scene, &camera);
                Box::new(move |_: std::ops::Range<usize>| checksum(frame(scene, camera, v)))
                    as Box<dyn FnMut(std::ops::Range<usize>) -> u64>
            })
            .collect();
        let mut refs: Vec<&mut dyn FnMut(std::ops::Range<usize>) -> u64> =
            passes.iter_mut().map(|p| &mut **p as _).collect();
        let ns = time_in_turns(&mut refs, 1, rounds);
        let diff = |i: usize| -> [f64; 3] {
            let mut d: Vec<f64> = ns[i]
                .iter()
                .zip(&ns[0])
                .map(|(a, b)| (a - b) / hits)
                .collect();
            quartiles(&mut d)
        };
        let (local, shadows) = (diff(1), diff(2));
        let line = format!(
            "{name},{pixels},{hits},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{rounds}",
            ir_depth.map_or(String::new(), |d| format!("{:.1}", d / pixels)),
            per_hit(ir_local),
            per_hit(ir_shadows),
            local[0],
            local[1],
            local[2],
            shadows[0],
            shadows[1],
            shadows[2],
        );
        ctx.log(&format!("  {line}"));
        let _ = writeln!(csv, "{line}");
        out.push(ShadingCost {
            scene: name.to_owned(),
            local,
            shadows,
        });
    }
    ctx.write("shading.csv", &csv)?;
    Ok(out)
}
