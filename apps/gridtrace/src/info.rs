//! `gridtrace info`: the scene statistics the paper's model needs (N, α, χ,
//! bounding box) and the grid `auto` chooses, with its predicted memory.

use anyhow::Result;
use serde::Serialize;

use crate::cli::{Global, InfoArgs};
use crate::load::load;
use crate::summary::{GridSummary, emit};

#[derive(Serialize)]
struct Info {
    #[serde(flatten)]
    grid: GridSummary,
    n: usize,
    degenerate: usize,
    mean_area: f64,
    mean_circumference: f64,
    bounds_min: [f32; 3],
    bounds_max: [f32; 3],
    model_n: f64,
}

pub fn run(global: &Global, args: &InfoArgs) -> Result<()> {
    let loaded = load(
        args.scene.as_deref(),
        args.polygons,
        &args.grid,
        global.quiet,
    )?;
    let stats = loaded.mesh.stats();
    let (lo, hi) = stats.bounds.map_or(([0.0; 3], [0.0; 3]), |b| {
        (b.min().to_array(), b.max().to_array())
    });
    let info = Info {
        grid: GridSummary::of(&loaded),
        n: stats.count,
        degenerate: stats.total - stats.count,
        mean_area: stats.mean_area,
        mean_circumference: stats.mean_circumference,
        bounds_min: lo,
        bounds_max: hi,
        model_n: loaded.grid.choice.n,
    };
    let mut lines = vec![
        format!(
            "N            {} primitives ({} degenerate, kept but never hit)",
            info.n, info.degenerate
        ),
        format!("mean area    α = {:.6e}", info.mean_area),
        format!("mean circ.   χ = {:.6e}", info.mean_circumference),
        format!("bounds       {lo:?} .. {hi:?}"),
        format!(
            "model        n = {:.1} voxels per side (unit-volume box), {:.1} ns/ray predicted (without t0), {:.0} bytes predicted",
            info.model_n, info.grid.predicted_ns_per_ray, info.grid.predicted_bytes
        ),
    ];
    lines.extend(info.grid.lines());
    emit(global, &info, &lines)
}
