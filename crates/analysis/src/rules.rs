//! The `auto` claim against simple rules (issue 17): does the paper's
//! cost model, (10) minimised, choose better resolutions than rules that
//! need no model? Two such rules are judged on the same timed sweep that
//! judges `auto` (`auto_sweep.csv`, n a factor √2 apart on each shared
//! scene):
//! - **voxels ≈ N**: as many voxels as triangles, the folklore rule;
//! - **pbrt-v2** (`GridAccel`): `3·∛N` voxels along the box's longest
//!   extent, the same voxel size on the other axes (rounded, at least 1),
//!   and at most 64 voxels per axis.
//!
//! Neither rule lands on a sweep point, so its time is interpolated
//! between the two sweep points whose voxel counts bracket it, linearly
//! in log(voxels); `auto`'s own grid is a sweep point. A rule passes, as
//! `auto` does, when it comes within 10% of the sweep's best time. The
//! times are the sweep's (fastest of its interleaved repeats); nothing is
//! timed here, so the CSV follows from the sweep and the scenes' boxes.
//!
//! The boxes come from the shared scenes when they are present (written
//! to `bounds.csv`) and are read back from `bounds.csv` otherwise, so the
//! file can be regenerated without the meshes.

use std::fmt::Write as _;

use protocol::{SCENES, SharedDir};
use scene::{LoadOptions, load_obj};

use crate::AnalysisError;
use crate::context::Ctx;

/// The header of `rules.csv`.
pub const RULES_HEADER: &str =
    "scene,triangles,rule,voxels,below_n,above_n,ns_per_ray,best_ns,ratio,within_10pct\n";

/// The header of `bounds.csv`: each shared scene's triangle count and the
/// extent of its vertices' box.
pub const BOUNDS_HEADER: &str = "scene,triangles,extent_x,extent_y,extent_z\n";

/// A rule passes within this factor of the sweep's best time (as `auto`).
const TOLERANCE: f64 = 1.10;

/// pbrt-v2's cap on voxels per axis.
const PBRT_MAX_PER_AXIS: f64 = 64.0;

/// pbrt-v2's grid resolution for `triangles` primitives in a box of
/// `extent`: `3·∛N` voxels per longest extent, each axis rounded and
/// clamped to 1..=64 (pbrt-v2 `GridAccel::GridAccel`).
pub fn pbrt_v2_resolution(triangles: f64, extent: [f64; 3]) -> [u32; 3] {
    let longest = extent.iter().copied().fold(0.0, f64::max);
    let per_unit = if longest > 0.0 {
        3.0 * triangles.cbrt() / longest
    } else {
        0.0
    };
    extent.map(|e| (e * per_unit).round().clamp(1.0, PBRT_MAX_PER_AXIS) as u32)
}

/// The time at `voxels` on a sweep of `(voxels, ns)` points: a point's
/// own time, or linear in log(voxels) between the two points that bracket
/// it; with the bracket's voxel counts (twice the point's own for a
/// point); `None` outside the sweep.
pub(crate) fn interpolate(sweep: &[(f64, f64)], voxels: f64) -> Option<(f64, f64, f64)> {
    if let Some(&(v, t)) = sweep.iter().find(|p| p.0 == voxels) {
        return Some((t, v, v));
    }
    let mut points = sweep.to_vec();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    points.windows(2).find_map(|w| {
        let ((v0, t0), (v1, t1)) = (w[0], w[1]);
        (v0 <= voxels && voxels <= v1 && v1 > v0).then(|| {
            let f = (voxels.ln() - v0.ln()) / (v1.ln() - v0.ln());
            (t0 + f * (t1 - t0), v0, v1)
        })
    })
}

/// One scene's triangle count and box extent.
struct Bounds {
    scene: String,
    triangles: f64,
    extent: [f64; 3],
}

/// The boxes: from the shared scenes (and written to `bounds.csv`) when
/// they are there, else read back from `bounds.csv`.
fn bounds(ctx: &Ctx<'_>) -> Result<Vec<Bounds>, AnalysisError> {
    let shared = SharedDir::new(&ctx.shared);
    if SCENES.iter().all(|s| shared.scene(s).is_file()) {
        let mut csv = String::from(BOUNDS_HEADER);
        let mut out = Vec::new();
        for name in SCENES {
            let mesh = load_obj(&shared.scene(name), &LoadOptions::TRIANGLES)?;
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for p in mesh.positions() {
                for a in 0..3 {
                    lo[a] = lo[a].min(f64::from(p[a]));
                    hi[a] = hi[a].max(f64::from(p[a]));
                }
            }
            let extent = [0, 1, 2].map(|a| (hi[a] - lo[a]).max(0.0));
            let triangles = mesh.triangle_count();
            let _ = writeln!(
                csv,
                "{name},{triangles},{:.6},{:.6},{:.6}",
                extent[0], extent[1], extent[2]
            );
            out.push(Bounds {
                scene: name.to_owned(),
                triangles: triangles as f64,
                extent,
            });
        }
        ctx.write("bounds.csv", &csv)?;
        return Ok(out);
    }
    Ok(ctx
        .read_rows("bounds.csv")
        .iter()
        .filter_map(|r| {
            let num = |i: usize| r.get(i)?.parse::<f64>().ok();
            Some(Bounds {
                scene: r.first()?.clone(),
                triangles: num(1)?,
                extent: [num(2)?, num(3)?, num(4)?],
            })
        })
        .collect())
}

/// Runs the experiment: `rules.csv` from `auto_sweep.csv`, `auto.csv`
/// and the scenes' boxes.
pub(crate) fn rules(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("rules: auto's choice against voxels = N and pbrt-v2's rule, on auto's sweep");
    let sweep = ctx.read_rows("auto_sweep.csv");
    let auto = ctx.read_rows("auto.csv");
    let mut csv = String::from(RULES_HEADER);
    for b in bounds(ctx)? {
        // (voxels, ns, n) of this scene's sweep points.
        let points: Vec<(f64, f64, f64)> = sweep
            .iter()
            .filter(|r| r.first() == Some(&b.scene))
            .filter_map(|r| {
                let num = |i: usize| r.get(i)?.parse::<f64>().ok();
                Some((num(2)?, num(3)?, num(1)?))
            })
            .collect();
        let Some(best) = points.iter().map(|p| p.1).min_by(f64::total_cmp) else {
            continue;
        };
        let timed: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
        let n_of = |voxels: f64| {
            points
                .iter()
                .find(|p| p.0 == voxels)
                .map_or(f64::NAN, |p| p.2)
        };
        let auto_voxels = auto
            .iter()
            .find(|r| r.first() == Some(&b.scene))
            .and_then(|r| r.get(3)?.parse::<f64>().ok());
        let pbrt = pbrt_v2_resolution(b.triangles, b.extent);
        let rules = [
            ("auto", auto_voxels),
            ("voxels=N", Some(b.triangles)),
            (
                "pbrt-v2",
                Some(pbrt.iter().map(|&r| f64::from(r)).product()),
            ),
        ];
        for (rule, voxels) in rules {
            let Some(voxels) = voxels else { continue };
            let Some((ns, lo, hi)) = interpolate(&timed, voxels) else {
                ctx.log(&format!(
                    "rules: {} {rule}: {voxels} voxels lies outside the sweep",
                    b.scene
                ));
                continue;
            };
            let ratio = ns / best;
            let _ = writeln!(
                csv,
                "{},{},{rule},{voxels:.0},{:.1},{:.1},{ns:.3},{best:.3},{ratio:.4},{}",
                b.scene,
                b.triangles,
                n_of(lo),
                n_of(hi),
                ratio <= TOLERANCE
            );
        }
    }
    ctx.write("rules.csv", &csv)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pbrt_rule_scales_the_longest_axis_and_clamps() {
        // 1000 triangles: 3·10 = 30 voxels along the longest extent.
        assert_eq!(pbrt_v2_resolution(1000.0, [2.0, 1.0, 0.5]), [30, 15, 8]);
        // A flat box keeps one voxel across; a million triangles hit the cap.
        assert_eq!(pbrt_v2_resolution(1e6, [1.0, 1.0, 0.0]), [64, 64, 1]);
        assert_eq!(pbrt_v2_resolution(8.0, [0.0; 3]), [1, 1, 1]);
    }

    #[test]
    fn interpolation_is_linear_in_log_voxels() {
        let sweep = [(100.0, 10.0), (10_000.0, 30.0), (1000.0, 20.0)];
        assert_eq!(interpolate(&sweep, 1000.0), Some((20.0, 1000.0, 1000.0)));
        // Halfway in log between 1000 and 10,000.
        let (t, lo, hi) = interpolate(&sweep, 1000.0 * 10f64.sqrt()).unwrap();
        assert!((t - 25.0).abs() < 1e-9 && lo == 1000.0 && hi == 10_000.0);
        assert!(interpolate(&sweep, 50.0).is_none());
        assert!(interpolate(&sweep, 1e5).is_none());
    }
}
