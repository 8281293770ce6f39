//! The paper's polygons (plane once per ray, edge subsets per voxel)
//! against two triangles per square, and the hashed voxel table against
//! dense offsets: time and memory for 10,000 squares over n.

use std::fmt::Write as _;

use grid_core::Layout;

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::measure;
use crate::synth::{Prims, SEED, SQUARES_MATCH_N, SynthScene};

/// The variants: the objects as polygons or triangles, in a hashed or a
/// dense voxel table.
const VARIANTS: [(&str, Prims, Layout); 4] = [
    ("polygons hashed", Prims::Polygons, Layout::Hashed),
    ("triangles hashed", Prims::Triangles, Layout::Hashed),
    ("polygons dense", Prims::Polygons, Layout::Dense),
    ("triangles dense", Prims::Triangles, Layout::Dense),
];

/// Runs the experiment: `polygons.csv` and its figure.
pub(crate) fn polygons(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("polygons: squares as polygons vs two triangles; hashed vs dense");
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let rays = ctx.beam();
    let mut csv = String::from(
        "variant,n,ns_per_ray,ns_median,ns_worst,initial,repeated,edges,lookups,bytes,bit_table,hash,references,objects\n",
    );
    let ns: &[u32] = if ctx.quick {
        &[16, 32, 64]
    } else {
        &[16, 23, 32, 45, 64, 90, 128]
    };
    for (name, prims, layout) in &VARIANTS {
        for &n in ns {
            let Some(g) = s.grid(n, *prims, *layout)? else {
                continue;
            };
            let me = measure(&g, &rays, ctx.repeats);
            let mem = g.memory_bytes();
            let _ = writeln!(
                csv,
                "{name},{n},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{}",
                me.ns,
                me.ns_median,
                me.ns_worst,
                me.initial,
                me.repeated,
                me.edges,
                me.lookups,
                mem.total(),
                mem.bit_table,
                mem.voxel_table,
                mem.references,
                mem.objects
            );
            ctx.log(&format!(
                "  {name:18} n={n:4} {:8.1} ns/ray {:8.2} MB",
                me.ns,
                mem.total() as f64 / 1e6
            ));
        }
    }
    ctx.write("polygons.csv", &csv)?;
    figure(ctx)
}

/// The polygon figure, drawn from `polygons.csv` in the output directory
/// (written by [`polygons`] just before, or committed: `analyze redraw`):
/// time and memory against n, a line per variant.
pub(crate) fn figure(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    let variants = VARIANTS.map(|v| v.0);
    let rows = ctx.read_rows("polygons.csv");
    let num = |r: &[String], i: usize| r.get(i).and_then(|v| v.parse::<f64>().ok());
    let of = |name: &str, col: usize, scale: f64| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| r.first().is_some_and(|v| v == name))
            .filter_map(|r| Some((num(r, 1)?, num(r, col)? * scale)))
            .collect()
    };
    let t_series = variants
        .iter()
        .enumerate()
        .map(|(c, v)| Series::line(v, of(v, 2, 1.0), c))
        .collect();
    let m_series = variants
        .iter()
        .enumerate()
        .map(|(c, v)| Series::line(v, of(v, 9, 1e-6), c))
        .collect();
    ctx.figure(
        "polygons",
        &[
            Panel::new(
                "10,000 squares: time per ray",
                "n",
                "ns per ray",
                true,
                false,
                t_series,
            ),
            Panel::new(
                "10,000 squares: grid memory",
                "n",
                "MB",
                true,
                true,
                m_series,
            ),
        ],
    )
}
