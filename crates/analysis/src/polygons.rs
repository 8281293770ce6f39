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

/// Runs the experiment: `polygons.csv` and its figure.
pub(crate) fn polygons(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("polygons: squares as polygons vs two triangles; hashed vs dense");
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let rays = ctx.beam();
    let variants = [
        ("polygons hashed", Prims::Polygons, Layout::Hashed),
        ("triangles hashed", Prims::Triangles, Layout::Hashed),
        ("polygons dense", Prims::Polygons, Layout::Dense),
        ("triangles dense", Prims::Triangles, Layout::Dense),
    ];
    let mut csv = String::from(
        "variant,n,ns_per_ray,ns_median,ns_worst,initial,repeated,edges,lookups,bytes,bit_table,hash,references,objects\n",
    );
    let mut t_series = Vec::new();
    let mut m_series = Vec::new();
    let ns: &[u32] = if ctx.quick {
        &[16, 32, 64]
    } else {
        &[16, 23, 32, 45, 64, 90, 128]
    };
    for (c, (name, prims, layout)) in variants.iter().enumerate() {
        let mut tp = Vec::new();
        let mut mp = Vec::new();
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
            tp.push((f64::from(n), me.ns));
            mp.push((f64::from(n), mem.total() as f64 / 1e6));
            ctx.log(&format!(
                "  {name:18} n={n:4} {:8.1} ns/ray {:8.2} MB",
                me.ns,
                mem.total() as f64 / 1e6
            ));
        }
        t_series.push(Series::line(name, tp, c));
        m_series.push(Series::line(name, mp, c));
    }
    ctx.write("polygons.csv", &csv)?;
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
