//! `gridtrace analyze`: the paper's §III–IV analysis reproduced with our
//! implementation — calibrated unit costs, the counting laws (5a), (6),
//! (7a), (7b), (8), the time and space models (10), (13), (15), (16), the
//! Figures 10–12, Examples 2 and 3, the polygon trick, and the check of
//! `--resolution auto` against a sweep on the shared scenes.
//!
//! Measurement rules (the machine is shared and has 2 cores):
//! - one thread traces; every timing is the median of `--repeats` passes
//!   over the same rays, after a warm-up pass;
//! - counts come from a separate counted pass (`closest_hit_counted`), so
//!   the timed passes run the uncounted, full-speed code;
//! - results are ratios within one run; absolute nanoseconds move with the
//!   load of the machine.
//!
//! Every experiment writes CSV, and its figures as PNG and SVG, into `--out`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use glam::Vec3;
use grid_build::{BuildOptions, CostModel, Resolution, build_grid};
use grid_core::{Aabb, Grid, GridSpec, Hit, Layout, Polygon, Ray, Scratch};
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::prelude::*;
use protocol::{SCENES, SharedDir};
use scene::{
    BEAM_DIRECTION, GridOptions, LoadOptions, MeshGrid, SQUARES_MATCH_N, SynthScene, load_obj,
    parallel_rays, random_rays, unit_cube,
};

use crate::cli::{AnalyzeArgs, Experiment, Global};

/// Seed of every synthetic scene (the scene of size N uses `SEED + N`).
const SEED: u64 = 1988;
/// Seed of the ray sets.
const RAY_SEED: u64 = 11;
/// Memory budget for one synthetic build: above it a sweep point is skipped.
const SYNTH_BUDGET: u64 = 1 << 30;
/// Sweep points either side of the model's optimum, a factor √2 apart.
const SWEEP_HALF_WIDTH: i32 = 4;
/// Largest n the model's minimisation considers (the paper: 50–1000).
const MODEL_MAX_N: f64 = 2000.0;
/// Largest N of the scaled scenes of Figures 11 and 12, as in the paper
/// (the 10⁶-polygon sweep alone takes several minutes on a 2-core machine).
const SCALED_MAX_N: usize = 1_000_000;
/// Largest N of the unscaled scenes, as in the paper. At 10⁶ squares of
/// side 0.02 the finer sweep points need more memory than a sweep point's
/// budget allows (the paper's "space requirements ... explode"); they are
/// skipped and reported as over budget.
const UNSCALED_MAX_N: usize = 1_000_000;
/// Largest N of the Examples 2 and 3 sweeps (dots go to ten times this).
const EXAMPLES_MAX_N: usize = 10_000;
/// Length of a spider's-web strip at [`SQUARES_MATCH_N`] objects.
const WEB_LENGTH: f32 = 0.2;
/// Largest n of the t_x fit: its bit table (n³/8 bytes) still fits the caches.
const T_X_FIT_MAX_N: u32 = 128;
/// Rays per separately timed chunk: a few tens of microseconds, short
/// enough that many chunks escape the other processes' time slices.
const TIMING_CHUNK: usize = 256;
/// Auto must come within this factor of the best time of the sweep.
const AUTO_TOLERANCE: f64 = 1.10;

/// Runs one experiment (or all of them).
pub fn run(global: &Global, args: &AnalyzeArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ctx = Ctx::new(global, args);
    ctx.log(&format!(
        "analyze {:?}: {} rays, {} repeats, output in {}",
        args.experiment,
        ctx.rays,
        ctx.repeats,
        args.out.display()
    ));
    let cal = if matches!(args.experiment, Experiment::Calibrate | Experiment::All) {
        calibrate(&ctx)?
    } else {
        load_or_calibrate(&ctx)?
    };
    match args.experiment {
        Experiment::Calibrate => {}
        Experiment::Fig10 => fig10(&ctx, &cal)?,
        Experiment::Fig11 | Experiment::Fig12 => {
            // One sweep serves both figures.
            let rows = scaling(&ctx, &cal)?;
            fig11(&ctx, &rows)?;
            fig12(&ctx, &cal, &rows)?;
        }
        Experiment::Examples => examples(&ctx, &cal)?,
        Experiment::Counts => counts(&ctx)?,
        Experiment::Polygons => polygons(&ctx, &cal)?,
        Experiment::Auto => auto(&ctx, &cal)?,
        Experiment::All => {
            // Quick, deterministic and most important first.
            counts(&ctx)?;
            fig10(&ctx, &cal)?;
            auto(&ctx, &cal)?;
            polygons(&ctx, &cal)?;
            let rows = scaling(&ctx, &cal)?;
            fig11(&ctx, &rows)?;
            fig12(&ctx, &cal, &rows)?;
            examples(&ctx, &cal)?;
        }
    }
    Ok(())
}

/// What every experiment needs to know.
struct Ctx {
    out: PathBuf,
    shared: PathBuf,
    rays: usize,
    repeats: usize,
    quick: bool,
    quiet: bool,
}

impl Ctx {
    fn new(global: &Global, args: &AnalyzeArgs) -> Ctx {
        Ctx {
            out: args.out.clone(),
            shared: args.shared.clone(),
            rays: if args.quick {
                args.rays.min(5000)
            } else {
                args.rays
            },
            repeats: args.repeats.max(1),
            quick: args.quick,
            quiet: global.quiet,
        }
    }

    fn log(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.out.join(name)
    }

    fn write(&self, name: &str, text: &str) -> Result<()> {
        let p = self.path(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    }

    fn beam(&self) -> Vec<Ray> {
        parallel_rays(self.rays, Vec3::from_array(BEAM_DIRECTION), RAY_SEED)
    }
}

// ---------------------------------------------------------------------------
// Measuring one grid with one ray set.

/// Per-ray means of the counted pass, and the median time of the timed ones.
#[derive(Clone, Copy, Debug, Default)]
struct Measure {
    /// ns per ray (trace plus shading): the sum over chunks of rays of
    /// each chunk's fastest pass.
    ns: f64,
    /// Median and slowest whole pass, ns per ray: how much the load of the
    /// machine added.
    ns_median: f64,
    ns_worst: f64,
    steps: f64,
    lookups: f64,
    initial: f64,
    repeated: f64,
    edges: f64,
    /// Fraction of rays that hit.
    hits: f64,
    /// ρ: mean length of a ray inside the grid box up to its hit or exit.
    rho: f64,
    /// The exact mean of n_axis·ℓ·|d_axis| summed over axes: the expected
    /// number of voxel walls a ray of length ℓ along d crosses.
    walls: f64,
    /// Wall crossings `walls` counts that are not next-cell steps: a
    /// segment starting on the box's face (entering from outside) or ending
    /// on it (leaving) lies on a wall there, which takes 1/2 off the
    /// expected count at that end.
    ends: f64,
}

/// The chord of a ray through `b`, clipped to the ray's interval; in t.
fn chord(b: &Aabb, ray: &Ray) -> Option<(f32, f32)> {
    let (o, d) = (ray.origin(), ray.direction());
    let (mut t0, mut t1) = (ray.tmin(), ray.tmax());
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < b.min()[a] || o[a] > b.max()[a] {
                return None;
            }
            continue;
        }
        let (u, v) = ((b.min()[a] - o[a]) / d[a], (b.max()[a] - o[a]) / d[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    (t0 < t1).then_some((t0, t1))
}

/// Stands for the paper's "lighting calculations" (t_l) and background
/// (t_e): a Lambert term for a hit, a sky gradient for a miss. Small, but
/// it makes t_l ≠ t_e as in the paper's (15).
fn shade(grid: &Grid, ray: &Ray, hit: Option<Hit>) -> f32 {
    const LIGHT: Vec3 = Vec3::new(0.48, 0.6, 0.64);
    match hit {
        Some(h) => {
            let tris = grid.triangles();
            let normal = match tris.get(h.primitive as usize) {
                Some(t) => (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero(),
                None => grid
                    .polygons()
                    .get(h.primitive as usize - tris.len())
                    .map_or(Vec3::Z, Polygon::normal),
            };
            0.1 + 0.9 * normal.dot(LIGHT).abs()
        }
        None => 0.5 + 0.5 * ray.direction().normalize_or_zero().y,
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.is_empty() {
        f64::NAN
    } else if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Counts, then times, `rays` through `grid` (closest hits).
fn measure(grid: &Grid, rays: &[Ray], repeats: usize) -> Measure {
    measure_interleaved(&[grid], rays, repeats)[0]
}

/// [`measure`] for several grids on the same rays, their timed passes
/// taken in turns (the order rotating each round): a slow spell of the
/// machine then falls on all of them alike instead of on whichever grid
/// happened to be measured during it.
fn measure_interleaved(grids: &[&Grid], rays: &[Ray], repeats: usize) -> Vec<Measure> {
    let mut scratch = Scratch::new();
    let k = rays.len().max(1) as f64;
    let mut out: Vec<Measure> = grids
        .iter()
        .map(|g| counted(g, rays, &mut scratch))
        .collect();
    let mut sink = 0.0f32;
    // Warm-up: caches, branch predictors, mailbox sizes.
    for grid in grids {
        for ray in rays {
            sink += shade(grid, ray, grid.closest_hit(ray, &mut scratch));
        }
    }
    // Each chunk of rays is timed on its own in every pass and the fastest
    // pass of each chunk is kept: on a shared machine interference only
    // ever adds time, and a short chunk is often untouched by it.
    let chunks: Vec<&[Ray]> = rays.chunks(TIMING_CHUNK).collect();
    let mut fastest = vec![vec![f64::INFINITY; chunks.len()]; grids.len()];
    let mut passes = vec![Vec::with_capacity(repeats); grids.len()];
    for round in 0..repeats {
        for turn in 0..grids.len() {
            let i = (turn + round) % grids.len();
            let grid = grids[i];
            let mut pass = 0.0;
            for (c, chunk) in chunks.iter().enumerate() {
                let start = Instant::now();
                for ray in *chunk {
                    sink += shade(grid, ray, grid.closest_hit(ray, &mut scratch));
                }
                let dt = start.elapsed().as_secs_f64() * 1e9;
                fastest[i][c] = fastest[i][c].min(dt);
                pass += dt;
            }
            passes[i].push(pass / k);
        }
    }
    std::hint::black_box(sink);
    for (i, m) in out.iter_mut().enumerate() {
        m.ns = fastest[i].iter().sum::<f64>() / k;
        m.ns_median = median(&mut passes[i]);
        m.ns_worst = passes[i].iter().copied().fold(0.0, f64::max);
    }
    out
}

/// The counted pass of [`measure`]: per-ray means of the operations and
/// of the ray geometry (times left at zero).
fn counted(grid: &Grid, rays: &[Ray], scratch: &mut Scratch) -> Measure {
    scratch.reset_stats();
    let bounds = grid.spec().bounds();
    let res = grid.spec().resolution();
    let cell = grid.spec().bounds().extent() / Vec3::from_array(res.map(|r| r as f32));
    let (mut rho, mut walls, mut ends, mut hits) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    for ray in rays {
        let hit = grid.closest_hit_counted(ray, scratch);
        if let Some((t0, t1)) = chord(&bounds, ray) {
            let end = hit.map_or(t1, |h| h.t.min(t1));
            let seg = ray.direction() * (end - t0).max(0.0);
            rho += f64::from(seg.length());
            walls += f64::from((seg.abs() / cell).element_sum());
            ends += 0.5 * f64::from(u8::from(t0 > ray.tmin()))
                + 0.5 * f64::from(u8::from(hit.is_none()));
        }
        hits += usize::from(hit.is_some());
    }
    let s = scratch.stats();
    let k = rays.len().max(1) as f64;
    Measure {
        ns: 0.0,
        ns_median: 0.0,
        ns_worst: 0.0,
        steps: s.voxels_stepped as f64 / k,
        lookups: s.hash_lookups as f64 / k,
        initial: s.initial_tests as f64 / k,
        repeated: s.repeated_checks as f64 / k,
        edges: s.edge_tests as f64 / k,
        hits: hits as f64 / k,
        rho: rho / k,
        walls: walls / k,
        ends: ends / k,
    }
}

/// How a synthetic scene's objects go into the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Prims {
    /// The paper's polygons.
    Polygons,
    /// Two triangles per object.
    Triangles,
}

/// Builds a synthetic scene's grid over the unit cube at n×n×n; `None`
/// when it would exceed [`SYNTH_BUDGET`].
fn build_synth(s: &SynthScene, n: u32, prims: Prims, layout: Layout) -> Result<Option<Grid>> {
    let spec = GridSpec::uniform(unit_cube(), n)?;
    let (tris, polys) = match prims {
        Prims::Polygons => (Vec::new(), s.polygons()?),
        Prims::Triangles => (s.triangles(), Vec::new()),
    };
    let options = BuildOptions {
        layout,
        memory_budget: SYNTH_BUDGET,
    };
    match build_grid(tris, polys, spec, &options) {
        Ok(g) => Ok(Some(g)),
        Err(grid_core::GridError::OverBudget { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

// ---------------------------------------------------------------------------
// Calibration.

/// The unit costs of (10) and (15), measured on this machine, ns.
#[derive(Clone, Copy, Debug)]
struct Calibration {
    /// t_x: one next-cell step with its bit test (the triangle fit).
    t_x: f64,
    /// t_x of the polygon fit, which also carries the per-voxel polygon
    /// cell records.
    t_x_polygon: f64,
    /// t_i for a polygon: plane intersection plus its edge tests.
    t_i_polygon: f64,
    /// t_i for a triangle: one watertight triangle test.
    t_i_triangle: f64,
    /// t_r for a polygon reference (signature check and voxel lookup).
    t_r_polygon: f64,
    /// t_r for a triangle reference.
    t_r_triangle: f64,
    /// t_s + t_e: a ray that exits without a hit (set-up, sky).
    t_se: f64,
    /// t_s + t_l: a ray that ends on an object (set-up, lighting).
    t_sl: f64,
}

impl Calibration {
    const NAMES: [&'static str; 8] = [
        "t_x",
        "t_x_polygon",
        "t_i_polygon",
        "t_i_triangle",
        "t_r_polygon",
        "t_r_triangle",
        "t_s+t_e",
        "t_s+t_l",
    ];

    fn values(&self) -> [f64; 8] {
        [
            self.t_x,
            self.t_x_polygon,
            self.t_i_polygon,
            self.t_i_triangle,
            self.t_r_polygon,
            self.t_r_triangle,
            self.t_se,
            self.t_sl,
        ]
    }

    fn from_values(v: [f64; 8]) -> Calibration {
        Calibration {
            t_x: v[0],
            t_x_polygon: v[1],
            t_i_polygon: v[2],
            t_i_triangle: v[3],
            t_r_polygon: v[4],
            t_r_triangle: v[5],
            t_se: v[6],
            t_sl: v[7],
        }
    }

    /// The model for the paper's polygons or for triangles.
    fn model(&self, prims: Prims) -> CostModel {
        let (t_x, t_i, t_r) = match prims {
            Prims::Polygons => (self.t_x_polygon, self.t_i_polygon, self.t_r_polygon),
            Prims::Triangles => (self.t_x, self.t_i_triangle, self.t_r_triangle),
        };
        CostModel {
            t_x,
            t_i,
            t_r,
            ..CostModel::MEASURED
        }
    }

    /// (15): t₀ = t_s + t_e·e^(−δ) + t_l·(1 − e^(−δ)), δ = αNρ₀/2.
    fn t0(&self, delta: f64) -> f64 {
        let miss = (-delta).exp();
        self.t_se * miss + self.t_sl * (1.0 - miss)
    }

    /// t₀ for a measured hit fraction.
    fn t0_measured(&self, hits: f64) -> f64 {
        self.t_se * (1.0 - hits) + self.t_sl * hits
    }
}

const CALIBRATION_CSV: &str = "calibration.csv";

fn load_or_calibrate(ctx: &Ctx) -> Result<Calibration> {
    let p = ctx.path(CALIBRATION_CSV);
    if let Ok(text) = std::fs::read_to_string(&p)
        && let Ok(cal) = parse_calibration(&text)
    {
        ctx.log(&format!("using the calibration in {}", p.display()));
        return Ok(cal);
    }
    calibrate(ctx)
}

/// The constants of a `calibration.csv` (`constant,ns,how` rows; other
/// rows, such as the micro-measurements, are ignored). Every constant of
/// [`Calibration::NAMES`] must be there once, finite and positive.
fn parse_calibration(text: &str) -> Result<Calibration, String> {
    let mut v = [f64::NAN; 8];
    for (i, line) in text.lines().enumerate().skip(1) {
        let mut f = line.split(',');
        let (Some(name), Some(value)) = (f.next(), f.next()) else {
            continue;
        };
        if let Some(k) = Calibration::NAMES.iter().position(|n| *n == name) {
            match value.trim().parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => v[k] = x,
                _ => {
                    return Err(format!(
                        "line {}: {name} must be a positive number of ns, not `{value}`",
                        i + 1
                    ));
                }
            }
        }
    }
    let missing: Vec<&str> = Calibration::NAMES
        .iter()
        .zip(v)
        .filter(|(_, x)| x.is_nan())
        .map(|(n, _)| *n)
        .collect();
    if missing.is_empty() {
        Ok(Calibration::from_values(v))
    } else {
        Err(format!("missing {}", missing.join(", ")))
    }
}

/// The cost model of a calibration file written by `analyze calibrate`,
/// for `--calibration`: the polygon or the triangle constants.
pub fn cost_model(path: &Path, polygons: bool) -> Result<CostModel> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let cal = parse_calibration(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    Ok(cal.model(if polygons {
        Prims::Polygons
    } else {
        Prims::Triangles
    }))
}

/// Least-squares line y = a + b·x; returns (a, b).
fn fit_line(points: &[(f64, f64)]) -> (f64, f64) {
    let k = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / k, sy / k);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (x, y) in points {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
    }
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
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
fn calibrate(ctx: &Ctx) -> Result<Calibration> {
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
        .map(|&n| {
            build_synth(&empty, n, Prims::Triangles, Layout::Hashed)?
                .ok_or_else(|| anyhow!("calibration grid over budget"))
        })
        .collect::<Result<Vec<Grid>>>()?;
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
                build_synth(&s, 1, prims, Layout::Hashed)?
                    .ok_or_else(|| anyhow!("calibration grid over budget"))
            })
            .collect::<Result<Vec<Grid>>>()?;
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
            let g0 = build_synth(&empty, n, prims, Layout::Hashed)?
                .ok_or_else(|| anyhow!("calibration grid over budget"))?;
            let g1 = build_synth(&big, n, prims, Layout::Hashed)?
                .ok_or_else(|| anyhow!("calibration grid over budget"))?;
            let [m0, m1] = measure_interleaved(&[&g0, &g1], &lr, reps)[..] else {
                unreachable!("two grids measured")
            };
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
    let g0 = build_synth(&empty, n, Prims::Polygons, Layout::Hashed)?
        .ok_or_else(|| anyhow!("calibration grid over budget"))?;
    let g1 = build_synth(&lid, n, Prims::Polygons, Layout::Hashed)?
        .ok_or_else(|| anyhow!("calibration grid over budget"))?;
    let [m0, m1] = measure_interleaved(&[&g0, &g1], &ur, reps)[..] else {
        unreachable!("two grids measured")
    };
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
            .map(|&n| {
                build_synth(&s, n, prims, Layout::Hashed)?
                    .ok_or_else(|| anyhow!("calibration grid over budget"))
            })
            .collect::<Result<Vec<Grid>>>()?;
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
    let mut csv = String::from("constant,ns,how\n");
    for ((name, v), h) in Calibration::NAMES.iter().zip(cal.values()).zip(how) {
        let _ = writeln!(csv, "{name},{v:.4},\"{h}\"");
        ctx.log(&format!("  {name:14} {v:8.3} ns"));
    }
    for ((name, v), h) in Calibration::NAMES.iter().zip(micro.values()).zip(micro_how) {
        let _ = writeln!(csv, "micro {name},{v:.4},\"{h}\"");
        ctx.log(&format!("  micro {name:14} {v:8.3} ns"));
    }
    ctx.write(CALIBRATION_CSV, &csv)?;
    ctx.write("calibration_points.csv", &raw)?;
    Ok(cal)
}

/// Least squares y = a·x₀ + b·x₁ (no intercept) for two positive unit
/// costs; `None` when singular or a cost comes out negative.
fn fit_two(rows: &[([f64; 2], f64)]) -> Option<[f64; 2]> {
    let (mut s00, mut s01, mut s11, mut s0y, mut s1y) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (x, y) in rows {
        s00 += x[0] * x[0];
        s01 += x[0] * x[1];
        s11 += x[1] * x[1];
        s0y += x[0] * y;
        s1y += x[1] * y;
    }
    let det = s00 * s11 - s01 * s01;
    if det.abs() < 1e-12 * (s00 * s11).max(1e-300) {
        return None;
    }
    let a = (s0y * s11 - s1y * s01) / det;
    let b = (s1y * s00 - s0y * s01) / det;
    (a > 0.0 && b > 0.0 && a.is_finite() && b.is_finite()).then_some([a, b])
}

// ---------------------------------------------------------------------------
// The model's predictions for a synthetic scene.

/// A synthetic scene's Geometry and ray set, in the model's terms.
#[derive(Clone, Copy, Debug)]
struct Setting {
    big_n: f64,
    alpha: f64,
    chi: f64,
    /// ρ₀: mean length of the rays in the empty cube.
    rho0: f64,
    /// Rays start inside the cube (adds (7b)).
    inside: bool,
}

/// Counts the model predicts per ray at n, with ρ given.
#[derive(Clone, Copy, Debug)]
struct Predicted {
    steps: f64,
    initial: f64,
    repeated: f64,
}

impl Setting {
    fn of(s: &SynthScene, rho0: f64, inside: bool) -> Setting {
        Setting {
            big_n: s.len() as f64,
            alpha: s.mean_area(),
            chi: s.mean_circumference(),
            rho0,
            inside,
        }
    }

    /// δ = αNρ₀/2 (§IV, t₀).
    fn delta(&self) -> f64 {
        self.alpha * self.big_n * self.rho0 / 2.0
    }

    /// (16): ρ = ρ₀/δ·(1 − e^(−δ)).
    fn rho(&self) -> f64 {
        let d = self.delta();
        if d > 1e-9 {
            self.rho0 / d * (1.0 - (-d).exp())
        } else {
            self.rho0
        }
    }

    /// (6), (8) (+ (7b) for rays starting inside) and (7a) − (8), at ρ.
    fn counts(&self, n: f64, rho: f64) -> Predicted {
        let (big_n, a, c) = (self.big_n, self.alpha, self.chi);
        let entering = 1.5 * rho * (a / 2.0 + c / (2.0 * n) + 1.0 / (n * n));
        let starting = if self.inside {
            1.5 * a / n + 0.75 * c / (n * n) + 1.0 / (n * n * n)
        } else {
            0.0
        };
        Predicted {
            steps: 1.5 * rho * n,
            initial: big_n * (entering + starting),
            repeated: big_n * 1.5 * rho * (a + c / (4.0 * n)),
        }
    }

    /// (10) with (15) and (16): predicted ns per ray at n.
    fn time(&self, cal: &Calibration, m: &CostModel, n: f64) -> f64 {
        let p = self.counts(n, self.rho());
        cal.t0(self.delta()) + m.t_x * p.steps + m.t_i * p.initial + m.t_r * p.repeated
    }

    /// The n minimising (10), by scanning (the paper: "numerically minimizing (10)").
    fn n_opt(&self, cal: &Calibration, m: &CostModel) -> f64 {
        let mut best = (f64::INFINITY, 1.0);
        let mut n = 1.0;
        while n <= MODEL_MAX_N {
            let t = self.time(cal, m, n);
            if t < best.0 {
                best = (t, n);
            }
            n += if n < 100.0 { 1.0 } else { n * 0.01 };
        }
        best.1
    }

    /// (5a): references per object.
    fn refs(&self, n: f64) -> f64 {
        1.5 * self.alpha * n * n + 0.75 * self.chi * n + 1.0
    }
}

/// (13) with our structures' sizes: bit table, hash entry per occupied
/// voxel (bounded by one per reference), reference, object.
fn space_model(s: &Setting, n: f64, sizes: &Sizes) -> [f64; 4] {
    let refs = s.refs(n);
    [
        sizes.s_b * n * n * n / s.big_n,
        sizes.s_h * refs,
        sizes.s_r * refs,
        sizes.s_o,
    ]
}

/// Bytes of our structures, read off a built grid: (13)'s s_b, s_h/λ, s_r, s_o.
#[derive(Clone, Copy, Debug)]
struct Sizes {
    s_b: f64,
    s_h: f64,
    s_r: f64,
    s_o: f64,
}

impl Sizes {
    fn of(g: &Grid) -> Sizes {
        let m = g.memory_bytes();
        let refs = g.references().max(1) as f64;
        let objects = (g.triangles().len() + g.polygons().len()).max(1) as f64;
        Sizes {
            s_b: m.bit_table as f64 / g.spec().voxel_count() as f64,
            s_h: m.hash as f64 / refs,
            s_r: m.references as f64 / refs,
            s_o: m.objects as f64 / objects,
        }
    }
}

/// The geometric sweep √2^k·n₀ for |k| ≤ half, deduplicated, n ≥ 1.
fn sweep_around(n0: f64, half: i32, max: f64) -> Vec<u32> {
    let mut v: Vec<u32> = (-half..=half)
        .map(|k| (n0 * 2f64.powf(f64::from(k) / 2.0)).round().clamp(1.0, max) as u32)
        .collect();
    v.dedup();
    v
}

// ---------------------------------------------------------------------------
// Experiment 1: Figure 10.

fn fig10(ctx: &Ctx, cal: &Calibration) -> Result<()> {
    ctx.log("fig10: 10,000 random squares, n swept");
    let s = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
    let rays = ctx.beam();
    let rho0 = measure_rho0(&rays);
    let set = Setting::of(&s, rho0, false);
    let m = cal.model(Prims::Polygons);
    let mut csv = String::from(
        "n,ns_per_ray,ns_median,ns_worst,pred_ns,t0_meas,t0_pred,x_meas,x_pred,i_meas,i_pred,r_meas,r_pred,steps,initial,repeated,edges,hits,rho,rho_pred,bytes_per_object,bits_b,hash_b,refs_b,objects_b,pred_bytes_per_object,refs_per_object,pred_refs_per_object\n",
    );
    let mut rows = Vec::new();
    let ns: &[u32] = if ctx.quick {
        &[4, 8, 16, 32, 64, 128]
    } else {
        &[4, 6, 8, 11, 16, 23, 32, 45, 64, 90, 128, 181, 256]
    };
    // (13)'s per-item sizes, read once off the grid at n = 32, then used
    // for every n (so the space model is not fitted point by point).
    let sizes = build_synth(&s, 32, Prims::Polygons, Layout::Hashed)?
        .map(|g| Sizes::of(&g))
        .ok_or_else(|| anyhow!("fig10 reference grid over budget"))?;
    for &n in ns {
        let Some(g) = build_synth(&s, n, Prims::Polygons, Layout::Hashed)? else {
            continue;
        };
        let me = measure(&g, &rays, ctx.repeats);
        let nf = f64::from(n);
        let p = set.counts(nf, set.rho());
        let mem = g.memory_bytes();
        let pred_s: f64 = space_model(&set, nf, &sizes).iter().sum();
        let per = |b: usize| b as f64 / set.big_n;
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
            per(mem.hash),
            per(mem.references),
            per(mem.objects),
            pred_s,
            g.references() as f64 / set.big_n,
            set.refs(nf),
        ];
        push_row(&mut csv, &row);
        ctx.log(&format!(
            "  n={n:4} {:8.1} ns/ray (model {:8.1}), {:7.1} B/object (model {:7.1})",
            me.ns, row[4], row[20], pred_s
        ));
        rows.push(row);
    }
    ctx.write("fig10.csv", &csv)?;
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
    plot(ctx, "fig10", &[time, space])
}

/// ρ₀ of a ray set: its mean chord through the empty unit cube.
fn measure_rho0(rays: &[Ray]) -> f64 {
    let b = unit_cube();
    let total: f64 = rays
        .iter()
        .filter_map(|r| chord(&b, r).map(|(a, c)| f64::from((r.direction() * (c - a)).length())))
        .sum();
    total / rays.len().max(1) as f64
}

fn push_row(csv: &mut String, row: &[f64]) {
    let cells: Vec<String> = row.iter().map(|v| format!("{v:.5}")).collect();
    csv.push_str(&cells.join(","));
    csv.push('\n');
}

// ---------------------------------------------------------------------------
// Experiments 2 and 3: Figures 11 and 12.

/// One scene size of a scaling experiment, at its best swept n.
#[derive(Clone, Debug)]
struct ScaleRow {
    family: &'static str,
    big_n: usize,
    n_model: f64,
    n_best: u32,
    n_counted: u32,
    best: Measure,
    at_model: Option<Measure>,
    t_pred: f64,
    bytes_per_object: f64,
    bytes_pred: f64,
    setting: Setting,
}

/// Sweeps n around the model's optimum for one scene; the best measured n,
/// and the n whose counted cost (calibrated constants × counts) is least.
fn sweep_scene(
    ctx: &Ctx,
    cal: &Calibration,
    family: &'static str,
    s: &SynthScene,
    rays: &[Ray],
    inside: bool,
    sweep_csv: &mut String,
) -> Result<ScaleRow> {
    let rho0 = measure_rho0(rays);
    let set = Setting::of(s, rho0, inside);
    let m = cal.model(Prims::Polygons);
    let n_model = set.n_opt(cal, &m);
    let mut best: Option<(u32, Measure, f64)> = None;
    let mut counted: Option<(u32, f64)> = None;
    let mut at_model = None;
    let mut ns = sweep_around(n_model, SWEEP_HALF_WIDTH, 1024.0);
    let mut i = 0;
    while i < ns.len() {
        let n = ns[i];
        i += 1;
        let Some(g) = build_synth(s, n, Prims::Polygons, Layout::Hashed)? else {
            let _ = writeln!(sweep_csv, "{family},{},{n},over budget", s.len());
            continue;
        };
        let me = measure(&g, rays, ctx.repeats);
        let cost =
            cal.t0_measured(me.hits) + m.t_x * me.steps + m.t_i * me.initial + m.t_r * me.repeated;
        let mem = g.memory_bytes().total() as f64 / s.len() as f64;
        let _ = writeln!(
            sweep_csv,
            "{family},{},{n},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.2}",
            s.len(),
            me.ns,
            me.ns_median,
            me.ns_worst,
            cost,
            me.steps,
            me.initial,
            me.repeated,
            me.hits,
            me.rho,
            mem
        );
        if n == sweep_around(n_model, 0, 1024.0)[0] {
            at_model = Some(me);
        }
        if best.as_ref().is_none_or(|b| me.ns < b.1.ns) {
            best = Some((n, me, mem));
        }
        if counted.is_none_or(|c| cost < c.1) {
            counted = Some((n, cost));
        }
        // A minimum on the sweep's edge: extend it by one step.
        if i == ns.len() && best.as_ref().is_some_and(|b| b.0 == n) && n < 1024 && ns.len() < 14 {
            let next = (f64::from(n) * 2f64.sqrt()).round() as u32;
            if next > n {
                ns.push(next);
            }
        }
    }
    let (n_best, me, mem) =
        best.ok_or_else(|| anyhow!("{family} N={}: every n over budget", s.len()))?;
    let g = build_synth(s, n_best, Prims::Polygons, Layout::Hashed)?
        .ok_or_else(|| anyhow!("over budget"))?;
    let sizes = Sizes::of(&g);
    let row = ScaleRow {
        family,
        big_n: s.len(),
        n_model,
        n_best,
        n_counted: counted.map_or(n_best, |c| c.0),
        best: me,
        at_model,
        t_pred: set.time(cal, &m, n_model),
        bytes_per_object: mem,
        bytes_pred: space_model(&set, n_model, &sizes).iter().sum(),
        setting: set,
    };
    ctx.log(&format!(
        "  {family:16} N={:8}: n model {:6.1}, best {:4} (counted {:4}), {:8.1} ns/ray (model {:8.1}), {:7.1} B/object (model {:7.1})",
        row.big_n, row.n_model, row.n_best, row.n_counted, me.ns, row.t_pred, mem, row.bytes_pred
    ));
    Ok(row)
}

const SWEEP_HEADER: &str = "family,N,n,ns_per_ray,ns_median,ns_worst,counted_cost_ns,steps,initial,repeated,hits,rho,bytes_per_object\n";

fn scaling(ctx: &Ctx, cal: &Calibration) -> Result<Vec<ScaleRow>> {
    ctx.log("fig11/fig12: scaled and unscaled squares, N swept");
    let rays = ctx.beam();
    let mut sweep = String::from(SWEEP_HEADER);
    let mut rows = Vec::new();
    let (scaled_max, unscaled_max) = if ctx.quick {
        (10_000, 10_000)
    } else {
        (SCALED_MAX_N, UNSCALED_MAX_N)
    };
    let mut big_n = 10;
    while big_n <= scaled_max {
        let s = SynthScene::scaled_squares(big_n, SEED + big_n as u64);
        rows.push(sweep_scene(
            ctx, cal, "scaled", &s, &rays, false, &mut sweep,
        )?);
        if big_n <= unscaled_max {
            let s = SynthScene::unscaled_squares(big_n, SEED + big_n as u64);
            rows.push(sweep_scene(
                ctx, cal, "unscaled", &s, &rays, false, &mut sweep,
            )?);
        }
        big_n *= 10;
    }
    ctx.write("fig11_sweep.csv", &sweep)?;
    let mut csv = String::from(
        "family,N,n_model,n_best,n_counted,ns_best,ns_at_model,ns_pred,hits,rho,rho_pred,bytes_per_object,bytes_pred\n",
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{:.2},{},{},{:.3},{:.3},{:.3},{:.4},{:.5},{:.5},{:.2},{:.2}",
            r.family,
            r.big_n,
            r.n_model,
            r.n_best,
            r.n_counted,
            r.best.ns,
            r.at_model.map_or(f64::NAN, |m| m.ns),
            r.t_pred,
            r.best.hits,
            r.best.rho,
            r.setting.rho(),
            r.bytes_per_object,
            r.bytes_pred
        );
    }
    ctx.write("fig11.csv", &csv)?;
    Ok(rows)
}

fn by_family(rows: &[ScaleRow], family: &str, f: impl Fn(&ScaleRow) -> f64) -> Vec<(f64, f64)> {
    rows.iter()
        .filter(|r| r.family == family)
        .map(|r| (r.big_n as f64, f(r)))
        .collect()
}

fn fig11(ctx: &Ctx, rows: &[ScaleRow]) -> Result<()> {
    let mut panels = Vec::new();
    let fams = ["scaled", "unscaled"];
    let mut t = Vec::new();
    let mut n = Vec::new();
    let mut s = Vec::new();
    for (c, f) in fams.iter().enumerate() {
        t.push(Series::points(
            &format!("{f} measured (best n)"),
            by_family(rows, f, |r| r.best.ns),
            c,
        ));
        t.push(Series::line(
            &format!("{f} model (10)"),
            by_family(rows, f, |r| r.t_pred),
            c,
        ));
        n.push(Series::points(
            &format!("{f} best n (timed sweep)"),
            by_family(rows, f, |r| f64::from(r.n_best)),
            c,
        ));
        n.push(Series::dashed(
            &format!("{f} best n (counted cost)"),
            by_family(rows, f, |r| f64::from(r.n_counted)),
            c,
        ));
        n.push(Series::line(
            &format!("{f} model n_opt"),
            by_family(rows, f, |r| r.n_model),
            c,
        ));
        s.push(Series::points(
            &format!("{f} measured"),
            by_family(rows, f, |r| r.bytes_per_object),
            c,
        ));
        s.push(Series::line(
            &format!("{f} model (13)"),
            by_family(rows, f, |r| r.bytes_pred),
            c,
        ));
    }
    let xs: Vec<f64> = by_family(rows, "scaled", |_| 0.0)
        .iter()
        .map(|p| p.0)
        .collect();
    if let Some(&x0) = xs.first() {
        let n0 = rows.first().map_or(1.0, |r| f64::from(r.n_best)).max(1.0);
        n.push(Series::dashed(
            "∝ N^1/3",
            xs.iter().map(|&x| (x, n0 * (x / x0).cbrt())).collect(),
            4,
        ));
        n.push(Series::dashed(
            "∝ N^1/2",
            xs.iter().map(|&x| (x, n0 * (x / x0).sqrt())).collect(),
            5,
        ));
    }
    panels.push(Panel::new(
        "Fig. 11a: time per ray at the best n",
        "N (objects)",
        "ns per ray",
        true,
        false,
        t,
    ));
    panels.push(Panel::new(
        "Fig. 11b: optimum n",
        "N (objects)",
        "n",
        true,
        true,
        n,
    ));
    panels.push(Panel::new(
        "Fig. 11c: space per object at the best n",
        "N (objects)",
        "bytes per object",
        true,
        true,
        s,
    ));
    plot(ctx, "fig11", &panels)
}

fn fig12(ctx: &Ctx, cal: &Calibration, rows: &[ScaleRow]) -> Result<()> {
    let mut csv = String::from(
        "family,N,ns_total,ns_irreducible,ns_overhead,irreducible_fraction,pred_total,pred_irreducible,pred_fraction\n",
    );
    let mut series = Vec::new();
    for (c, f) in ["scaled", "unscaled"].iter().enumerate() {
        let mut total = Vec::new();
        let mut irr = Vec::new();
        let mut pirr = Vec::new();
        let mut ptot = Vec::new();
        for r in rows.iter().filter(|r| r.family == *f) {
            // Irreducible: set-up, the ending (sky or lighting) and, for a
            // ray that hits, the one successful intersection.
            let i = cal.t0_measured(r.best.hits) + r.best.hits * cal.t_i_polygon;
            let set = &r.setting;
            let pi = cal.t0(set.delta())
                + cal.t_i_polygon * 1.5 * set.big_n * set.rho() * set.alpha / 2.0;
            let x = r.big_n as f64;
            let _ = writeln!(
                csv,
                "{f},{},{:.3},{:.3},{:.3},{:.4},{:.3},{:.3},{:.4}",
                r.big_n,
                r.best.ns,
                i,
                r.best.ns - i,
                i / r.best.ns,
                r.t_pred,
                pi,
                pi / r.t_pred
            );
            total.push((x, r.best.ns));
            irr.push((x, i));
            pirr.push((x, pi));
            ptot.push((x, r.t_pred));
        }
        series.push(Series::points(&format!("{f} measured total"), total, c));
        series.push(Series::dashed(
            &format!("{f} irreducible (calibrated)"),
            irr,
            c,
        ));
        series.push(Series::line(&format!("{f} model total (10)"), ptot, c + 2));
        series.push(Series::line(&format!("{f} model irreducible"), pirr, c + 2));
    }
    ctx.write("fig12.csv", &csv)?;
    plot(
        ctx,
        "fig12",
        &[Panel::new(
            "Fig. 12: total time and its irreducible part",
            "N (objects)",
            "ns per ray",
            true,
            false,
            series,
        )],
    )
}

// ---------------------------------------------------------------------------
// Experiment 4: Examples 2 and 3.

/// Least-squares slope of log y against log x.
fn exponent(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.0 > 0.0 && p.1 > 0.0)
        .map(|p| (p.0.ln(), p.1.ln()))
        .collect();
    fit_line(&logs).1
}

fn examples(ctx: &Ctx, cal: &Calibration) -> Result<()> {
    ctx.log("examples: spider's web (scaled, unscaled) and stellar dots");
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    let mut sweep = String::from(SWEEP_HEADER);
    let max = if ctx.quick { 1_000 } else { EXAMPLES_MAX_N };
    let mut rows: Vec<ScaleRow> = Vec::new();
    let mut big_n = 100;
    while big_n <= max {
        let seed = SEED + big_n as u64;
        let len = WEB_LENGTH * (SQUARES_MATCH_N as f32 / big_n as f32).cbrt();
        let web_scaled = SynthScene::spiders_web(big_n, len.min(0.9), seed);
        rows.push(sweep_scene(
            ctx,
            cal,
            "web scaled",
            &web_scaled,
            &beam,
            false,
            &mut sweep,
        )?);
        let web = SynthScene::spiders_web(big_n, WEB_LENGTH, seed);
        rows.push(sweep_scene(
            ctx,
            cal,
            "web unscaled",
            &web,
            &beam,
            false,
            &mut sweep,
        )?);
        let dots = SynthScene::stellar_dots(big_n * 10, seed);
        rows.push(sweep_scene(
            ctx,
            cal,
            "dots beam",
            &dots,
            &beam,
            false,
            &mut sweep,
        )?);
        rows.push(sweep_scene(
            ctx,
            cal,
            "dots inside",
            &dots,
            &inside,
            true,
            &mut sweep,
        )?);
        big_n *= 10;
    }
    ctx.write("examples_sweep.csv", &sweep)?;
    // Predicted exponents: Example 2 and (12a)/(12b) vs Example 3.
    let families: [(&str, &str, f64, f64); 4] = [
        (
            "web scaled",
            "Example 2: n ∝ N^1/3, t−t0 ∝ N^1/3",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
        (
            "web unscaled",
            "Example 2: n ∝ N^1/2, t−t0 ∝ N^1/2",
            0.5,
            0.5,
        ),
        (
            "dots beam",
            "(12a),(12b): n ∝ N^1/3, t−t0 ∝ N^1/3; Example 3: N^1/4",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
        (
            "dots inside",
            "(12a),(12b): n ∝ N^1/3, t−t0 ∝ N^1/3; Example 3: N^1/4",
            1.0 / 3.0,
            1.0 / 3.0,
        ),
    ];
    let mut csv = String::from(
        "family,claim,n_exponent_pred,n_exponent_timed,n_exponent_counted,n_exponent_model,t_exponent_pred,t_exponent_measured,t_exponent_model\n",
    );
    let mut per_n = String::from("family,N,n_model,n_best,n_counted,ns_best,t0,overhead,ns_pred\n");
    let mut ns_series = Vec::new();
    let mut t_series = Vec::new();
    for (c, (f, claim, pn, pt)) in families.iter().enumerate() {
        let rs: Vec<&ScaleRow> = rows.iter().filter(|r| r.family == *f).collect();
        let over = |r: &ScaleRow| r.best.ns - cal.t0_measured(r.best.hits);
        let pts = |g: &dyn Fn(&ScaleRow) -> f64| -> Vec<(f64, f64)> {
            rs.iter().map(|r| (r.big_n as f64, g(r))).collect()
        };
        let timed = pts(&|r| f64::from(r.n_best));
        let counted = pts(&|r| f64::from(r.n_counted));
        let model = pts(&|r| r.n_model);
        let t = pts(&over);
        let tm = pts(&|r| r.t_pred - cal.t0(r.setting.delta()));
        for r in &rs {
            let _ = writeln!(
                per_n,
                "{f},{},{:.2},{},{},{:.3},{:.3},{:.3},{:.3}",
                r.big_n,
                r.n_model,
                r.n_best,
                r.n_counted,
                r.best.ns,
                cal.t0_measured(r.best.hits),
                over(r),
                r.t_pred
            );
        }
        let _ = writeln!(
            csv,
            "{f},\"{claim}\",{pn:.3},{:.3},{:.3},{:.3},{pt:.3},{:.3},{:.3}",
            exponent(&timed),
            exponent(&counted),
            exponent(&model),
            exponent(&t),
            exponent(&tm)
        );
        ns_series.push(Series::points(&format!("{f}: best n (timed)"), timed, c));
        ns_series.push(Series::line(&format!("{f}: model n_opt"), model, c));
        t_series.push(Series::points(&format!("{f}: measured t − t0"), t, c));
        t_series.push(Series::line(&format!("{f}: model t − t0"), tm, c));
    }
    ctx.write("examples.csv", &csv)?;
    ctx.write("examples_points.csv", &per_n)?;
    plot(
        ctx,
        "examples",
        &[
            Panel::new(
                "Examples 2, 3: optimum n",
                "N (objects)",
                "n",
                true,
                true,
                ns_series,
            ),
            Panel::new(
                "Examples 2, 3: time above t0",
                "N (objects)",
                "ns per ray",
                true,
                true,
                t_series,
            ),
        ],
    )
}

// ---------------------------------------------------------------------------
// Experiment 5: the counting laws.

/// Voxels in which a ray meets the object it finally hits: those it
/// visits up to the hit whose overlap box the object touches.
fn voxels_meeting_hit(g: &Grid, ray: &Ray, hit: &Hit) -> u32 {
    let spec = *g.spec();
    let tris = g.triangles().len();
    let mut meets = 0u32;
    g.walk(ray, |v| {
        if v.t_enter > hit.t {
            return std::ops::ControlFlow::Break(());
        }
        let (lo, hi) = spec.overlap_box(v.voxel);
        let touches = match g.triangles().get(hit.primitive as usize) {
            Some(t) => grid_core::triangle_box_overlap(t, lo, hi),
            None => g.polygons()[hit.primitive as usize - tris].overlaps_box(lo, hi),
        };
        meets += u32::from(touches);
        std::ops::ControlFlow::Continue(())
    });
    meets
}

fn counts(ctx: &Ctx) -> Result<()> {
    ctx.log("counts: the counting laws (5a), (6), (7a), (7b), (8), (15), (16), three voxels");
    let mut csv = String::from("scene,rays,n,law,predicted,measured,ratio\n");
    let beam = ctx.beam();
    let inside = random_rays(ctx.rays, RAY_SEED);
    let scenes = [
        (
            "squares",
            SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED),
        ),
        (
            "web",
            SynthScene::spiders_web(SQUARES_MATCH_N, WEB_LENGTH, SEED),
        ),
        ("dots", SynthScene::stellar_dots(100_000, SEED)),
    ];
    let mut figure_points: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (name, s) in &scenes {
        for (rname, rays, is_inside) in [("beam", &beam, false), ("inside", &inside, true)] {
            let rho0 = measure_rho0(rays);
            let set = Setting::of(s, rho0, is_inside);
            for n in [8u32, 16, 32, 64, 128] {
                let Some(g) = build_synth(s, n, Prims::Polygons, Layout::Hashed)? else {
                    continue;
                };
                let me = measure(&g, rays, 1);
                let nf = f64::from(n);
                let p = set.counts(nf, me.rho);
                let mut three = (0u64, 0u64);
                let mut scratch = Scratch::new();
                for ray in rays.iter().take(2000) {
                    if let Some(h) = g.closest_hit(ray, &mut scratch) {
                        three.0 += u64::from(voxels_meeting_hit(&g, ray, &h));
                        three.1 += 1;
                    }
                }
                let mut law = |l: &str, pred: f64, meas: f64| {
                    let _ = writeln!(
                        csv,
                        "{name},{rname},{n},{l},{pred:.5},{meas:.5},{:.4}",
                        meas / pred
                    );
                    if let Some(e) = figure_points.iter_mut().find(|e| e.0 == l) {
                        e.1.push((pred, meas));
                    } else {
                        figure_points.push((l.to_string(), vec![(pred, meas)]));
                    }
                };
                law("(6) steps vs 3/2·ρ·n", p.steps, me.steps);
                law(
                    "(6) steps vs exact per direction",
                    me.walls - me.ends,
                    me.steps,
                );
                law(
                    "(5a) references per object",
                    set.refs(nf),
                    g.references() as f64 / set.big_n,
                );
                law("(8)+(7b) initial checks", p.initial, me.initial);
                law("(7a)-(8) repeated checks", p.repeated, me.repeated);
                law(
                    "(7a)(+7b) all checks",
                    p.initial + p.repeated,
                    me.initial + me.repeated,
                );
                law("(16) ray length ρ", set.rho(), me.rho);
                law(
                    "(15) hit fraction 1−e^−δ",
                    1.0 - (-set.delta()).exp(),
                    me.hits,
                );
                if three.1 > 0 {
                    law(
                        "voxels meeting the hit object",
                        3.0,
                        three.0 as f64 / three.1 as f64,
                    );
                }
            }
        }
    }
    ctx.write("counts.csv", &csv)?;
    let series: Vec<Series> = figure_points
        .into_iter()
        .enumerate()
        .filter(|(_, (l, _))| !l.starts_with("(15)") && !l.starts_with("(16)"))
        .map(|(i, (l, pts))| Series::points(&l, pts, i))
        .collect();
    let mut all = series;
    all.push(Series::line(
        "measured = predicted",
        vec![(1e-3, 1e-3), (1e4, 1e4)],
        9,
    ));
    plot(
        ctx,
        "counts",
        &[Panel::new(
            "Counting laws: measured against predicted",
            "predicted (per ray or per object)",
            "measured",
            true,
            true,
            all,
        )],
    )
}

// ---------------------------------------------------------------------------
// Experiment 6: polygons against triangles, hashed against dense.

fn polygons(ctx: &Ctx, cal: &Calibration) -> Result<()> {
    ctx.log("polygons: squares as polygons vs two triangles; hashed vs dense");
    let _ = cal;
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
            let Some(g) = build_synth(&s, n, *prims, *layout)? else {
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
                mem.hash,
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
    plot(
        ctx,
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

// ---------------------------------------------------------------------------
// The `auto` check on the shared scenes.

fn auto(ctx: &Ctx, cal: &Calibration) -> Result<()> {
    ctx.log("auto: --resolution auto against a sweep of n on the shared scenes");
    let model = cal.model(Prims::Triangles);
    let mut csv = String::from(
        "scene,triangles,auto_n,auto_voxels,auto_ns,best_n,best_ns,ratio,within_10pct,model_pred_ns\n",
    );
    let mut sweep =
        String::from("scene,n,voxels,ns_per_ray,ns_median,ns_worst,steps,initial,repeated\n");
    let shared = SharedDir::new(&ctx.shared);
    for name in SCENES {
        let obj = shared.scene(name);
        let mesh = load_obj(&obj, &LoadOptions::TRIANGLES)
            .with_context(|| format!("loading {}", obj.display()))?;
        let mut rays = Vec::new();
        for set in ["primary", "bounce"] {
            let mut r = protocol::read_rays(&shared.rays(name, set))?;
            r.truncate(ctx.rays);
            rays.extend(r);
        }
        let build = |resolution: Resolution| -> Result<MeshGrid> {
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

// ---------------------------------------------------------------------------
// Plots: PNG (plotters' bitmap backend, encoded by `image`) and SVG.

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Style {
    Line,
    Dashed,
    Points,
}

/// One curve of a panel.
struct Series {
    name: String,
    points: Vec<(f64, f64)>,
    style: Style,
    color: usize,
}

impl Series {
    fn line(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Line,
            color,
        }
    }
    fn dashed(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Dashed,
            color,
        }
    }
    fn points(name: &str, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            name: name.into(),
            points,
            style: Style::Points,
            color,
        }
    }
}

/// One chart.
struct Panel {
    title: String,
    x: String,
    y: String,
    log_x: bool,
    log_y: bool,
    series: Vec<Series>,
}

impl Panel {
    fn new(title: &str, x: &str, y: &str, log_x: bool, log_y: bool, series: Vec<Series>) -> Panel {
        Panel {
            title: title.into(),
            x: x.into(),
            y: y.into(),
            log_x,
            log_y,
            series,
        }
    }
}

/// Width of one panel, pixels.
const PANEL_W: u32 = 720;
/// Height of a figure, pixels.
const PANEL_H: u32 = 520;

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Registers the bundled font once: the PNGs need no system fonts.
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

fn plot(ctx: &Ctx, stem: &str, panels: &[Panel]) -> Result<()> {
    register_font();
    let size = (PANEL_W * panels.len() as u32, PANEL_H);
    let svg = ctx.path(&format!("{stem}.svg"));
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(&root, panels).map_err(|e| anyhow!("drawing {}: {e}", svg.display()))?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", svg.display()))?;
    }
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw(&root, panels).map_err(|e| anyhow!("drawing {stem}.png: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing {stem}.png: {e}"))?;
    }
    let png = ctx.path(&format!("{stem}.png"));
    image::save_buffer(&png, &buf, size.0, size.1, image::ColorType::Rgb8)
        .with_context(|| format!("writing {}", png.display()))?;
    ctx.log(&format!("  wrote {} and {}", png.display(), svg.display()));
    Ok(())
}

/// The range of the data, padded; positive for a log axis.
fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1.0, 10.0);
    }
    if log {
        (lo / 1.3, hi * 1.3)
    } else {
        let pad = ((hi - lo) * 0.05).max(hi.abs() * 1e-3).max(1e-9);
        ((lo - pad).min(0.0_f64.max(lo - pad)), hi + pad)
    }
}

type DrawResult<E> = std::result::Result<(), DrawingAreaErrorKind<E>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> DrawResult<DB::ErrorType> {
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let xs = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)),
            p.log_x,
        );
        let ys = range(
            p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)),
            p.log_y,
        );
        match (p.log_x, p.log_y) {
            (true, true) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d((xs.0..xs.1).log_scale(), (ys.0..ys.1).log_scale())?;
                finish(c, p)?;
            }
            (true, false) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d((xs.0..xs.1).log_scale(), ys.0..ys.1)?;
                finish(c, p)?;
            }
            (false, true) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d(xs.0..xs.1, (ys.0..ys.1).log_scale())?;
                finish(c, p)?;
            }
            (false, false) => {
                let c = ChartBuilder::on(area)
                    .caption(&p.title, ("sans-serif", 18))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(60)
                    .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
                finish(c, p)?;
            }
        }
    }
    Ok(())
}

fn finish<'a, DB, X, Y>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    p: &Panel,
) -> DrawResult<DB::ErrorType>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(p.x.as_str())
        .y_desc(p.y.as_str())
        .label_style(("sans-serif", 13))
        .draw()?;
    for s in &p.series {
        let color = PALETTE[s.color % PALETTE.len()];
        let pts = s
            .points
            .iter()
            .copied()
            .filter(|q| q.0.is_finite() && q.1.is_finite());
        let anno = match s.style {
            Style::Line => chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?,
            Style::Dashed => {
                chart.draw_series(DashedLineSeries::new(pts, 6, 4, color.stroke_width(2)))?
            }
            Style::Points => chart.draw_series(pts.map(|q| Circle::new(q, 4, color.filled())))?,
        };
        anno.label(s.name.as_str()).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
        });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}
