//! `gridtrace info`: the scene statistics the paper's model needs (N, α, χ,
//! bounding box) and the grid `auto` chooses, with its predicted memory.

use anyhow::Result;
use serde::Serialize;

use crate::cli::{Global, InfoArgs};
use crate::load::{load, load_traceable};
use crate::summary::{GridSummary, emit};

#[derive(Serialize)]
struct Info {
    #[serde(flatten)]
    grid: GridSummary,
    n: usize,
    degenerate: Option<usize>,
    mean_area: Option<f64>,
    mean_circumference: Option<f64>,
    bounds_min: [f32; 3],
    bounds_max: [f32; 3],
    model_n: Option<f64>,
    /// The axes the model divided: 3, or 2 for a flat scene, 1 for a line.
    model_dimensions: Option<u32>,
}

pub fn run(global: &Global, args: &InfoArgs) -> Result<()> {
    let loaded = match args.scene.as_deref() {
        Some(path) => load_traceable(path, args.polygons, &args.grid, global.quiet)?,
        None => load(None, args.polygons, &args.grid, global.quiet)?,
    };
    let info = match &loaded.mesh {
        Some(mesh) => {
            let stats = mesh.stats();
            let (lo, hi) = stats.bounds.map_or(([0.0; 3], [0.0; 3]), |b| {
                (b.min().to_array(), b.max().to_array())
            });
            Info {
                grid: GridSummary::of(&loaded),
                n: stats.count,
                degenerate: Some(stats.total - stats.count),
                mean_area: Some(stats.mean_area),
                mean_circumference: Some(stats.mean_circumference),
                bounds_min: lo,
                bounds_max: hi,
                model_n: loaded.choice.as_ref().map(|c| c.n),
                model_dimensions: loaded.choice.as_ref().map(|c| c.dimensions.count()),
            }
        }
        None => {
            // A baked grid: its own primitives and box.
            let b = loaded.grid.spec().bounds();
            Info {
                grid: GridSummary::of(&loaded),
                n: loaded.grid.primitive_count(),
                degenerate: None,
                mean_area: None,
                mean_circumference: None,
                bounds_min: b.min().to_array(),
                bounds_max: b.max().to_array(),
                model_n: None,
                model_dimensions: None,
            }
        }
    };
    let (lo, hi) = (info.bounds_min, info.bounds_max);
    let mut lines = Vec::new();
    if let (Some(degenerate), Some(area), Some(circumference), Some(model_n)) = (
        info.degenerate,
        info.mean_area,
        info.mean_circumference,
        info.model_n,
    ) {
        lines.push(format!(
            "N            {} primitives ({degenerate} degenerate, kept but never hit)",
            info.n
        ));
        lines.push(format!("mean area    α = {area:.6e}"));
        lines.push(format!("mean circ.   χ = {circumference:.6e}"));
        lines.push(format!("bounds       {lo:?} .. {hi:?}"));
        let unit = match info.model_dimensions {
            Some(2) => "unit-area sheet: a flat scene, modelled in 2-D",
            Some(1) => "unit line: a thin scene, modelled in 1-D",
            _ => "unit-volume box",
        };
        lines.push(format!(
            "model        n = {model_n:.1} voxels per side ({unit}), {:.1} ns/ray predicted (without t0), {:.0} bytes predicted",
            info.grid.predicted_ns_per_ray.unwrap_or(f64::NAN),
            info.grid.predicted_bytes.unwrap_or(f64::NAN)
        ));
    } else {
        lines.push(format!("N            {} primitives (a baked grid)", info.n));
        lines.push(format!("grid box     {lo:?} .. {hi:?}"));
    }
    lines.extend(info.grid.lines());
    emit(global, &info, &lines)
}
