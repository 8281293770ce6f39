//! `calibrate`: the unit costs of (10) and (15) measured on this machine.
//! Micro-measurements first (each the slope or difference of medians over
//! purpose-built scenes), then t_x, t_i, t_r fitted *in situ* to the time
//! of 10,000 random squares over a sweep of n, which is what `auto` uses.

use std::fmt::Write as _;

use glam::Vec3;
use grid_build::{Calibration, CalibrationError};
use grid_core::{Grid, Layout, Ray};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::fit::{fit_line, fit_two, median};
use crate::measure::{Measure, measure_interleaved};
use crate::synth::{
    BEAM_DIRECTION, Prims, RAY_SEED, SEED, SQUARES_MATCH_N, SynthScene, parallel_rays,
};

/// The calibration's file name in an output directory.
const CALIBRATION_CSV: &str = "calibration.csv";

/// Largest n of the t_x fit: its bit table (n³/8 bytes) still fits the caches.
const T_X_FIT_MAX_N: u32 = 128;

/// The calibration in the output directory, or, when there is none, a new
/// one. A file that is there but malformed is an error: it is never
/// silently measured over.
pub(crate) fn load_or_calibrate(ctx: &Ctx<'_>) -> Result<Calibration, AnalysisError> {
    let p = ctx.path(CALIBRATION_CSV);
    match Calibration::read(&p) {
        Ok(cal) => {
            ctx.log(&format!("using the calibration in {}", p.display()));
            Ok(cal)
        }
        Err(CalibrationError::Read { source, .. })
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            calibrate(ctx)
        }
        Err(e) => Err(e.into()),
    }
}

/// A far-corner speck: a grid needs one object, and no calibration ray
/// comes near it.
fn speck() -> [Vec3; 4] {
    let (a, d) = (Vec3::splat(0.0005), 1e-4);
    [
        a,
        a + Vec3::new(d, 0.0, 0.0),
        a + Vec3::new(d, d, 0.0),
        a + Vec3::new(0.0, d, 0.0),
    ]
}

/// Rays along +x (tilted a little in y so they are not axis-parallel) in
/// the voxel layer k = floor(z·n) at height `z`, starting outside.
fn layer_rays(count: usize, z: f32) -> Vec<Ray> {
    let mut rng = protocol::SplitMix64::new(RAY_SEED);
    (0..count)
        .filter_map(|_| {
            let y = rng.range(0.1, 0.8) as f32;
            Ray::from_origin(Vec3::new(-0.5, y, z), Vec3::new(1.0, 0.1, 0.0)).ok()
        })
        .collect()
}

/// Rays along +z at uniform (x, y) in [0.02, 0.98]², starting below the cube.
fn up_rays(count: usize) -> Vec<Ray> {
    let mut rng = protocol::SplitMix64::new(RAY_SEED);
    (0..count)
        .filter_map(|_| {
            let (x, y) = (rng.range(0.02, 0.98) as f32, rng.range(0.02, 0.98) as f32);
            Ray::from_origin(Vec3::new(x, y, -0.5), Vec3::Z).ok()
        })
        .collect()
}

/// Micro-measurements of t_x, t_i, t_r, t_s + t_e and t_s + t_l; each the
/// slope or difference of medians, written to `calibration.csv` with the
/// raw points in `calibration_points.csv`.
pub(crate) fn calibrate(ctx: &Ctx<'_>) -> Result<Calibration, AnalysisError> {
    ctx.log("calibrating t_x, t_i, t_r, t_s+t_e, t_s+t_l ...");
    let rays = ctx.rays.max(20_000);
    let reps = ctx.repeats.max(7);
    let mut raw = String::from(
        "measurement,n,objects,ns_per_ray,ns_median,ns_worst,steps,initial,repeated,lookups,edges,hits\n",
    );
    let mut note = |what: &str, n: u32, objects: usize, m: &Measure| {
        let _ = writeln!(
            raw,
            "{what},{n},{objects},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4}",
            m.ns,
            m.ns_median,
            m.ns_worst,
            m.steps,
            m.initial,
            m.repeated,
            m.lookups,
            m.edges,
            m.hits
        );
    };
    let empty = SynthScene {
        quads: vec![speck()],
    };
    let beam = parallel_rays(rays, Vec3::from_array(BEAM_DIRECTION), RAY_SEED);

    // t_x and t_s + t_e: an empty grid, n swept; time against steps. The
    // fit stops at n = 128 (a 256 KB bit table): beyond the caches each
    // step costs a memory access, which `empty` at 256 and 512 shows.
    // Each sweep's grids are built first and timed in turns
    // (`measure_interleaved`), so that a slow spell of the machine does not
    // bend the fitted line.
    let mut pts = Vec::new();
    let ns = [8u32, 16, 32, 64, 96, 128, 256, 512];
    let grids = ns
        .iter()
        .map(|&n| empty.required_grid(n, Prims::Triangles, Layout::Hashed, "a calibration grid"))
        .collect::<Result<Vec<Grid>, AnalysisError>>()?;
    let measured = measure_interleaved(&grids.iter().collect::<Vec<_>>(), &beam, reps);
    for (&n, m) in ns.iter().zip(&measured) {
        note("empty", n, 0, m);
        if n <= T_X_FIT_MAX_N {
            pts.push((m.steps, m.ns));
        }
    }
    drop(grids);
    let (t_se, t_x) = fit_line(&pts);

    // t_i: one voxel holding K dots no ray hits; time against initial tests.
    let mut t_i = [0.0; 2];
    for (slot, prims) in [(0, Prims::Polygons), (1, Prims::Triangles)] {
        let mut pts = Vec::new();
        let ks = [1usize, 16, 32, 64, 128];
        let grids = ks
            .iter()
            .map(|&k| {
                let s = SynthScene::stellar_dots(k, SEED + k as u64);
                s.required_grid(1, prims, Layout::Hashed, "a calibration grid")
            })
            .collect::<Result<Vec<Grid>, AnalysisError>>()?;
        let measured = measure_interleaved(&grids.iter().collect::<Vec<_>>(), &beam, reps);
        for (&k, &m) in ks.iter().zip(&measured) {
            note(
                if slot == 0 {
                    "t_i_polygon"
                } else {
                    "t_i_triangle"
                },
                1,
                k,
                &m,
            );
            pts.push((m.initial, m.ns));
        }
        t_i[slot] = fit_line(&pts).1;
    }

    // t_r: rays in the voxel layer of a big square parallel to them: each
    // voxel after the first is a repeated check. Against the same rays in
    // the empty grid, minus the one initial test.
    let mut t_r = [0.0; 2];
    for (slot, prims) in [(0, Prims::Polygons), (1, Prims::Triangles)] {
        let mut per = Vec::new();
        for n in [32u32, 64, 128] {
            let z = (f64::from(n / 2) + 0.5) as f32 / n as f32;
            let plane = (f64::from(n / 2) + 0.3) as f32 / n as f32;
            let big = SynthScene {
                quads: vec![
                    speck(),
                    [
                        Vec3::new(0.02, 0.02, plane),
                        Vec3::new(0.98, 0.02, plane),
                        Vec3::new(0.98, 0.98, plane),
                        Vec3::new(0.02, 0.98, plane),
                    ],
                ],
            };
            let lr = layer_rays(rays, z);
            let g0 = empty.required_grid(n, prims, Layout::Hashed, "a calibration grid")?;
            let g1 = big.required_grid(n, prims, Layout::Hashed, "a calibration grid")?;
            let m = measure_interleaved(&[&g0, &g1], &lr, reps);
            let (m0, m1) = (m[0], m[1]);
            let name = if slot == 0 {
                "t_r_polygon"
            } else {
                "t_r_triangle"
            };
            note(&format!("{name}_empty"), n, 0, &m0);
            note(name, n, 1, &m1);
            let ti = t_i[slot];
            let extra = m1.ns - m0.ns - ti * (m1.initial - m0.initial);
            per.push(extra / (m1.repeated - m0.repeated).max(1e-9));
        }
        t_r[slot] = median(&mut per);
    }

    // t_s + t_l: rays up +z all ending on a square filling the top layer,
    // against the same rays with nothing in the way.
    let n = 16;
    let lid = SynthScene {
        quads: vec![
            speck(),
            [
                Vec3::new(0.01, 0.01, 0.99),
                Vec3::new(0.99, 0.01, 0.99),
                Vec3::new(0.99, 0.99, 0.99),
                Vec3::new(0.01, 0.99, 0.99),
            ],
        ],
    };
    let ur = up_rays(rays);
    let g0 = empty.required_grid(n, Prims::Polygons, Layout::Hashed, "a calibration grid")?;
    let g1 = lid.required_grid(n, Prims::Polygons, Layout::Hashed, "a calibration grid")?;
    let m = measure_interleaved(&[&g0, &g1], &ur, reps);
    let (m0, m1) = (m[0], m[1]);
    note("t_l_miss", n, 0, &m0);
    note("t_l_hit", n, 1, &m1);
    let t_sl = t_se + (m1.ns - m0.ns)
        - t_i[0] * (m1.initial - m0.initial)
        - t_r[0] * (m1.repeated - m0.repeated)
        - t_x * (m1.steps - m0.steps);

    let micro = Calibration {
        t_x,
        t_x_polygon: t_x,
        t_i_polygon: t_i[0],
        t_i_triangle: t_i[1],
        t_r_polygon: t_r[0],
        t_r_triangle: t_r[1],
        t_se,
        t_sl,
    };

    // In situ: the micro-measurements run from the caches; a real scene
    // does not. Fit t_x, t_i, t_r to the time of 10,000 random squares
    // (as polygons, then as triangles) over a sweep of n, with t₀ from above.
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let mut fitted = [[0.0; 3]; 2];
    for (slot, prims) in [(0, Prims::Polygons), (1, Prims::Triangles)] {
        let mut rows = Vec::new();
        let ns = [8u32, 11, 16, 23, 32, 45, 64, 90, 128];
        let grids = ns
            .iter()
            .map(|&n| s.required_grid(n, prims, Layout::Hashed, "a calibration grid"))
            .collect::<Result<Vec<Grid>, AnalysisError>>()?;
        let measured = measure_interleaved(&grids.iter().collect::<Vec<_>>(), &beam, reps);
        for (&n, &m) in ns.iter().zip(&measured) {
            note(
                if slot == 0 {
                    "in_situ_polygons"
                } else {
                    "in_situ_triangles"
                },
                n,
                s.len(),
                &m,
            );
            rows.push((
                [m.steps, m.initial, m.repeated],
                m.ns - micro.t0_measured(m.hits),
            ));
        }
        let micro_c = [micro.t_x, t_i[slot], t_r[slot]];
        // Three free costs are ill-determined (initial and repeated checks
        // both fall with n): keep the micro ratio t_r/t_i, fit t_x and t_i.
        let ratio = t_r[slot] / t_i[slot];
        let two: Vec<([f64; 2], f64)> = rows
            .iter()
            .map(|(x, y)| ([x[0], x[1] + ratio * x[2]], *y))
            .collect();
        fitted[slot] = fit_two(&two)
            .map(|[tx, ti]| [tx, ti, ti * ratio])
            .unwrap_or_else(|| {
                // Degenerate or negative: keep the micro ratios, fit one factor.
                let mut k: Vec<f64> = rows
                    .iter()
                    .map(|(x, y)| {
                        y / (x[0] * micro_c[0] + x[1] * micro_c[1] + x[2] * micro_c[2]).max(1e-9)
                    })
                    .collect();
                let k = median(&mut k);
                micro_c.map(|c| c * k)
            });
    }
    let cal = Calibration {
        t_x: fitted[1][0],
        t_x_polygon: fitted[0][0],
        t_i_polygon: fitted[0][1],
        t_i_triangle: fitted[1][1],
        t_r_polygon: fitted[0][2],
        t_r_triangle: fitted[1][2],
        t_se,
        t_sl,
    };
    let how = [
        "in situ: least squares of (ns/ray − t0) = t_x·steps + t_i·(initial + (t_r/t_i)_micro·repeated), 10,000 squares as 20,000 triangles, n = 8..128",
        "in situ: the same fit, squares as polygons",
        "in situ: the same fit, squares as polygons",
        "in situ: the same fit, squares as two triangles",
        "in situ: t_i_polygon times the micro ratio t_r/t_i",
        "in situ: t_i_triangle times the micro ratio t_r/t_i",
        "micro: intercept of ns/ray against steps/ray, empty grid, n = 8..128",
        "micro: t_s+t_e plus the extra time of rays ending on a lid square, less their extra checks and steps",
    ];
    let micro_how = [
        "micro: slope of ns/ray against steps/ray, empty grid, n = 8..128",
        "micro: the same",
        "micro: slope of ns/ray against initial tests/ray, K = 1..128 dots in one voxel",
        "micro: the same with each dot as two triangles",
        "micro: (ns/ray − empty ns/ray − t_i·Δinitial)/Δrepeated, rays in a big square's voxel layer, median of n = 32, 64, 128",
        "micro: the same with the square as two triangles",
    ];
    for (name, v) in Calibration::NAMES.iter().zip(cal.values()) {
        ctx.log(&format!("  {name:14} {v:8.3} ns"));
    }
    if let Some((constant, value)) = Calibration::NAMES
        .into_iter()
        .zip(cal.values())
        .find(|(_, v)| !(v.is_finite() && *v > 0.0))
    {
        return Err(AnalysisError::Unmeasurable { constant, value });
    }
    // The micro-measurements follow as notes, which the reader passes over.
    let mut csv = cal.to_csv(&how);
    for ((name, v), h) in Calibration::NAMES.iter().zip(micro.values()).zip(micro_how) {
        let _ = writeln!(csv, "micro {name},{v:.4},\"{h}\"");
        ctx.log(&format!("  micro {name:14} {v:8.3} ns"));
    }
    ctx.write(CALIBRATION_CSV, &csv)?;
    ctx.write("calibration_points.csv", &raw)?;
    Ok(cal)
}
