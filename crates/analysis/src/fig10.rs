//! Figure 10: time and space per object against n for 10,000 random
//! squares, measured and as (10) and (13) predict, term by term.

use grid_build::{Calibration, RayStarts};
use grid_core::Layout;

use crate::AnalysisError;
use crate::context::Ctx;
use crate::figure::{Panel, Series};
use crate::measure::{measure, measure_rho0};
use crate::model::{Setting, Sizes};
use crate::synth::{Prims, SEED, SQUARES_MATCH_N, SynthScene};

/// Runs the experiment: `fig10.csv`, `fig10.png`, `fig10.svg`.
pub(crate) fn fig10(ctx: &Ctx<'_>, cal: &Calibration) -> Result<(), AnalysisError> {
    ctx.log("fig10: 10,000 random squares, n swept");
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let rays = ctx.beam();
    let rho0 = measure_rho0(&rays);
    let set = Setting::of(&s, rho0, RayStarts::Outside);
    let m = cal.polygon_model();
    let mut csv = String::from(
        "n,ns_per_ray,ns_median,ns_worst,pred_ns,t0_meas,t0_pred,x_meas,x_pred,i_meas,i_pred,r_meas,r_pred,steps,initial,repeated,edges,hits,rho,rho_pred,bytes_per_object,bits_b,hash_b,refs_b,objects_b,pred_bytes_per_object,refs_per_object,pred_refs_per_object\n",
    );
    let ns: &[u32] = if ctx.quick {
        &[4, 8, 16, 32, 64, 128]
    } else {
        &[4, 6, 8, 11, 16, 23, 32, 45, 64, 90, 128, 181, 256]
    };
    // (13)'s per-item sizes, read once off the grid at n = 32, then used
    // for every n (so the space model is not fitted point by point).
    let sizes = Sizes::of(&s.required_grid(
        32,
        Prims::Polygons,
        Layout::Hashed,
        "fig10's reference grid",
    )?);
    for &n in ns {
        let Some(g) = s.grid(n, Prims::Polygons, Layout::Hashed)? else {
            continue;
        };
        let me = measure(&g, &rays, ctx.repeats);
        let nf = f64::from(n);
        let p = set.counts(nf, set.rho());
        let mem = g.memory_bytes();
        let pred_s = set.space(nf, &sizes).total();
        let per = |b: usize| b as f64 / set.big_n();
        let row = [
            nf,
            me.ns,
            me.ns_median,
            me.ns_worst,
            set.time(cal, &m, nf),
            cal.t0_measured(me.hits),
            cal.t0(set.delta()),
            m.t_x * me.steps,
            m.t_x * p.steps,
            m.t_i * me.initial,
            m.t_i * p.initial,
            m.t_r * me.repeated,
            m.t_r * p.repeated,
            me.steps,
            me.initial,
            me.repeated,
            me.edges,
            me.hits,
            me.rho,
            set.rho(),
            per(mem.total()),
            per(mem.bit_table),
            per(mem.voxel_table),
            per(mem.references),
            per(mem.objects),
            pred_s,
            g.references() as f64 / set.big_n(),
            set.refs(nf),
        ];
        push_row(&mut csv, &row);
        ctx.log(&format!(
            "  n={n:4} {:8.1} ns/ray (model {:8.1}), {:7.1} B/object (model {:7.1})",
            me.ns, row[4], row[20], pred_s
        ));
    }
    ctx.write("fig10.csv", &csv)?;
    figure(ctx)
}

/// Figure 10, drawn from `fig10.csv` in the output directory (written by
/// [`fig10`] just before, or committed: `analyze redraw`).
pub(crate) fn figure(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    let rows: Vec<Vec<f64>> = ctx
        .read_rows("fig10.csv")
        .iter()
        .map(|r| r.iter().map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    let col = |i: usize| -> Vec<(f64, f64)> { rows.iter().map(|r| (r[0], r[i])).collect() };
    let sum = |is: &[usize]| -> Vec<(f64, f64)> {
        rows.iter()
            .map(|r| (r[0], is.iter().map(|&i| r[i]).sum()))
            .collect()
    };
    let time = Panel {
        title: "Fig. 10a: time per ray vs n (10,000 squares)".into(),
        x: "n (voxels per side)".into(),
        y: "ns per ray".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series::points("measured total", col(1), 0),
            Series::line("(10) total", col(4), 0),
            Series::dashed("t0 + next-cell (counted)", sum(&[5, 7]), 1),
            Series::line("t0 + next-cell (6)", sum(&[6, 8]), 1),
            Series::dashed("initial checks (counted)", col(9), 2),
            Series::line("initial checks (8)", col(10), 2),
            Series::dashed("repeated checks (counted)", col(11), 3),
            Series::line("repeated checks (7a)-(8)", col(12), 3),
        ],
    };
    let space = Panel {
        title: "Fig. 10b: space per object vs n".into(),
        x: "n (voxels per side)".into(),
        y: "bytes per object".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series::points("measured total", col(20), 0),
            Series::line("(13) total", col(25), 0),
            Series::dashed("bit table", col(21), 1),
            Series::dashed("hash", col(22), 2),
            Series::dashed("references", col(23), 3),
            Series::dashed("objects", col(24), 4),
        ],
    };
    ctx.figure("fig10", &[time, space])
}

fn push_row(csv: &mut String, row: &[f64]) {
    let cells: Vec<String> = row.iter().map(|v| format!("{v:.5}")).collect();
    csv.push_str(&cells.join(","));
    csv.push('\n');
}
