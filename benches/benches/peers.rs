//! gridtrace against two Rust BVH libraries, `obvhs` (a compressed wide
//! BVH8 over a PLOC build) and `bvh` (a binary SAH BVH), on identical rays
//! (issue 6).
//!
//! For every scene of `../shared/scenes/` (or the OBJ files given on the
//! command line) it makes three deterministic ray sets:
//! - primary: one ray per pixel centre of a 1024×1024 image, from the
//!   camera in `../shared/bench/rays/<scene>/meta.json` (inside the building
//!   for Sponza and the conference room) or, for other files, a camera
//!   framing the scene's box;
//! - bounce: one cosine-distributed diffuse ray from each primary hit
//!   (incoherent);
//! - shadow: one ray from each primary hit to a point light (the one in
//!   `meta.json`, else `scene::default_light`), traced as an occlusion query.
//!
//! It builds each structure, traces each set on one thread and on all
//! threads, and prints build time, Mrays/s, bytes per triangle and the
//! agreement of every peer's hits with gridtrace's (by
//! `../shared/bench/PROTOCOL.md`), then the ratios gridtrace/peer side by
//! side. Each timing is the fastest of `--repeats` runs, and the tracers
//! take turns within a run, so that load on a shared machine hits them
//! alike.
//!
//! Both peers are given the same two-sided Möller–Trumbore triangle test,
//! `obvhs::triangle::Triangle::intersect` (obvhs's own; `bvh`'s built-in one
//! culls back faces, which the protocol does not), and primitives stored in
//! the order their structure visits them.
//!
//! ```text
//! cargo bench -p gridtrace-benches --bench peers -- [OBJ ...] [--pixels 1024]
//!     [--repeats 3] [--out docs/benchmarks.md] [--only bunny,dragon]
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use bvh::aabb::{Aabb as BvhAabb, Bounded};
use bvh::bounding_hierarchy::{BHShape, BoundingHierarchy};
use bvh::bvh::Bvh;
use glam::{Vec3, Vec3A};
use grid_core::{Ray, Scratch};
use nalgebra::{Point3, Vector3};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::RayHit;
use obvhs::triangle::Triangle;
use protocol::SplitMix64;
use rayon::prelude::*;
use scene::{Camera, GridOptions, LoadOptions, MeshGrid, default_light, load_obj};

/// The shared scenes, by file stem, in the order they are reported.
const SHARED_SCENES: [&str; 8] = [
    "CornellBox-Original",
    "CornellBox-Water",
    "teapot",
    "bunny_lowres",
    "bunny",
    "dragon",
    "conference",
    "sponza_dabrovic",
];
/// Rays per parallel work item: large enough to amortise rayon's
/// scheduling, small enough to balance 1024² rays over the threads.
const CHUNK: usize = 1024;
/// Builds are repeated (for the fastest time) only while the repeats so far
/// took less than this; one build of a large scene with a slow preset
/// already takes seconds.
const BUILD_REPEAT_BUDGET: Duration = Duration::from_secs(3);
/// Ray origins leave the surface by this fraction of the scene's box
/// diagonal (plus a relative f32 margin), far above the rounding error of
/// a hit point and far below any feature of the shared scenes. All three
/// tracers get the same rays, so its value decides nothing between them.
const ORIGIN_OFFSET: f32 = 1e-5;
/// Shadow rays stop short of the light by this fraction of their length.
const SHADOW_SHORTEN: f32 = 1e-4;

/// What to do, from the command line.
struct Args {
    scenes: Vec<PathBuf>,
    pixels: u32,
    repeats: usize,
    out: Option<PathBuf>,
}

fn parse_args() -> Result<Args> {
    let mut args = Args {
        scenes: Vec::new(),
        pixels: 1024,
        repeats: 3,
        out: None,
    };
    let mut only: Option<Vec<String>> = None;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match a.as_str() {
            // cargo bench passes --bench to harness = false targets.
            "--bench" => {}
            "--pixels" => args.pixels = value("--pixels")?.parse().context("--pixels")?,
            "--repeats" => args.repeats = value("--repeats")?.parse().context("--repeats")?,
            "--out" => args.out = Some(PathBuf::from(value("--out")?)),
            "--only" => only = Some(value("--only")?.split(',').map(str::to_string).collect()),
            s if s.starts_with("--") => bail!("unknown option {s}"),
            s => args.scenes.push(PathBuf::from(s)),
        }
    }
    if !(1..=8192).contains(&args.pixels) {
        bail!("--pixels {} is outside 1..=8192", args.pixels);
    }
    args.repeats = args.repeats.max(1);
    if args.scenes.is_empty() {
        let dir = shared_dir().join("scenes");
        args.scenes = SHARED_SCENES
            .iter()
            .map(|s| dir.join(format!("{s}.obj")))
            .collect();
    }
    if let Some(only) = only {
        args.scenes.retain(|p| only.iter().any(|o| stem(p) == *o));
    }
    Ok(args)
}

/// `../shared` from the workspace root (cargo runs benches in the package
/// directory, `benches/`).
fn shared_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared")
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The view and light of a scene's shared ray sets, if it has them.
struct View {
    camera: Camera,
    light: Vec3,
    /// Where they came from, for the report.
    from_meta: bool,
}

fn view_of(path: &Path, bounds: grid_core::Aabb) -> Result<View> {
    let meta = shared_dir()
        .join("bench/rays")
        .join(stem(path))
        .join("meta.json");
    if let Ok(text) = std::fs::read_to_string(&meta) {
        let v: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}", meta.display()))?;
        let vec3 = |x: &serde_json::Value| -> Result<Vec3> {
            let a = x
                .as_array()
                .filter(|a| a.len() == 3)
                .with_context(|| format!("{}: not a 3-vector: {x}", meta.display()))?;
            let c = |i: usize| a[i].as_f64().map(|f| f as f32);
            match (c(0), c(1), c(2)) {
                (Some(x), Some(y), Some(z)) => Ok(Vec3::new(x, y, z)),
                _ => bail!("{}: not a 3-vector: {x}", meta.display()),
            }
        };
        let cam = &v["camera"];
        let eye = vec3(&cam["eye"])?;
        let forward = vec3(&cam["forward"])?;
        let up = vec3(&cam["up"])?;
        let vfov = cam["vfov_deg"].as_f64().unwrap_or(40.0) as f32;
        let camera = Camera::new(eye, eye + forward, up, vfov)
            .with_context(|| format!("{}: camera", meta.display()))?;
        return Ok(View {
            camera,
            light: vec3(&v["light"])?,
            from_meta: true,
        });
    }
    Ok(View {
        camera: Camera::framing(bounds, 1.0),
        light: default_light(bounds).position,
        from_meta: false,
    })
}

/// A random 64-bit value keyed by `key` alone (SplitMix64's first output
/// for that seed), so each bounce direction depends on its pixel only,
/// never on thread scheduling.
fn mix(key: u64) -> u64 {
    SplitMix64::new(key).next_u64()
}

fn unit_f32(bits: u64) -> f32 {
    (bits >> 40) as f32 / (1u64 << 24) as f32
}

/// A cosine-distributed direction about the unit normal `n`.
fn cosine_direction(n: Vec3, key: u64) -> Vec3 {
    let (u1, u2) = (unit_f32(mix(key)), unit_f32(mix(key ^ 0x5555_5555)));
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (a, b) = n.any_orthonormal_pair();
    let d = a * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt();
    d.normalize_or(n)
}

/// The three ray sets of a scene.
struct RaySets {
    primary: Vec<Ray>,
    bounce: Vec<Ray>,
    shadow: Vec<Ray>,
}

fn make_rays(grid: &MeshGrid, view: &View, pixels: u32) -> RaySets {
    // The grid's own triangles: hits number them in the grid's order.
    let tris = grid.grid.triangles();
    let primary: Vec<Ray> = (0..pixels * pixels)
        .map(|i| {
            let (x, y) = (i % pixels, i / pixels);
            view.camera
                .ray(x as f32 + 0.5, y as f32 + 0.5, pixels, pixels)
        })
        .collect();
    let bounds = grid.grid.spec().bounds();
    let scale = (bounds.max() - bounds.min())
        .length()
        .max(f32::MIN_POSITIVE);
    let followers: Vec<(Ray, Ray)> = primary
        .par_chunks(CHUNK)
        .enumerate()
        .flat_map_iter(|(c, rays)| {
            let mut scratch = Scratch::new();
            let mut out = Vec::new();
            for (k, ray) in rays.iter().enumerate() {
                let Some(hit) = grid.grid.closest_hit(ray, &mut scratch) else {
                    continue;
                };
                let [a, b, c3] = tris[hit.primitive as usize];
                let Some(mut n) = (b - a).cross(c3 - a).try_normalize() else {
                    continue;
                };
                if n.dot(ray.direction()) > 0.0 {
                    n = -n;
                }
                let p = ray.at(hit.t);
                let offset = ORIGIN_OFFSET * scale + p.abs().max_element() * 4.0 * f32::EPSILON;
                let origin = p + n * offset;
                let key = (c * CHUNK + k) as u64;
                let bounce = Ray::from_origin(origin, cosine_direction(n, key));
                let to_light = view.light - origin;
                let shadow = Ray::new(
                    origin,
                    to_light.normalize_or(n),
                    0.0,
                    to_light.length() * (1.0 - SHADOW_SHORTEN),
                );
                if let (Ok(b), Ok(s)) = (bounce, shadow) {
                    out.push((b, s));
                }
            }
            out
        })
        .collect();
    let (bounce, shadow) = followers.into_iter().unzip();
    RaySets {
        primary,
        bounce,
        shadow,
    }
}

/// One acceleration structure under test.
trait Tracer: Sync {
    /// What each worker thread keeps between rays.
    type State: Send;
    fn state(&self) -> Self::State;
    /// The closest hit: (triangle, t), or (u32::MAX, +inf) for a miss.
    fn closest(&self, ray: &Ray, state: &mut Self::State) -> (u32, f32);
    /// Whether anything lies on the ray within its interval.
    fn occluded(&self, ray: &Ray, state: &mut Self::State) -> bool;
}

const MISS: (u32, f32) = (u32::MAX, f32::INFINITY);

struct GridTracer<'a>(&'a MeshGrid);

impl Tracer for GridTracer<'_> {
    type State = Scratch;
    fn state(&self) -> Scratch {
        Scratch::new()
    }
    fn closest(&self, ray: &Ray, s: &mut Scratch) -> (u32, f32) {
        self.0
            .grid
            .closest_hit(ray, s)
            .map_or(MISS, |h| (h.primitive, h.t))
    }
    fn occluded(&self, ray: &Ray, s: &mut Scratch) -> bool {
        self.0.grid.any_hit(ray, s)
    }
}

fn obvhs_ray(ray: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(
        Vec3A::from(ray.origin()),
        Vec3A::from(ray.direction()),
        ray.tmin(),
        ray.tmax(),
    )
}

/// obvhs's CWBVH with its triangles stored in leaf order, as its
/// `cornell_box_cwbvh` example recommends.
struct Obvhs {
    bvh: CwBvh,
    tris: Vec<Triangle>,
}

impl Obvhs {
    fn build(tris: &[Triangle], params: BvhBuildParams) -> Obvhs {
        let bvh = build_cwbvh_from_tris(tris, params, &mut Duration::default());
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        Obvhs { bvh, tris }
    }
    fn bytes(&self) -> usize {
        std::mem::size_of_val(self.bvh.nodes.as_slice())
            + std::mem::size_of_val(self.bvh.primitive_indices.as_slice())
            + std::mem::size_of_val(self.tris.as_slice())
    }
}

impl Tracer for Obvhs {
    type State = ();
    fn state(&self) {}
    fn closest(&self, ray: &Ray, _: &mut ()) -> (u32, f32) {
        let mut hit = RayHit::none();
        if self
            .bvh
            .ray_traverse(obvhs_ray(ray), &mut hit, |r, id| self.tris[id].intersect(r))
        {
            (self.bvh.primitive_indices[hit.primitive_id as usize], hit.t)
        } else {
            MISS
        }
    }
    fn occluded(&self, ray: &Ray, _: &mut ()) -> bool {
        !self
            .bvh
            .ray_traverse_miss(obvhs_ray(ray), |r, id| self.tris[id].intersect(r))
    }
}

/// A triangle as the `bvh` crate wants its shapes.
struct BvhTri {
    tri: Triangle,
    id: u32,
    node: usize,
}

impl Bounded<f32, 3> for BvhTri {
    fn aabb(&self) -> BvhAabb<f32, 3> {
        let p = |v: Vec3A| Point3::new(v.x, v.y, v.z);
        BvhAabb::empty()
            .grow(&p(self.tri.v0))
            .grow(&p(self.tri.v1))
            .grow(&p(self.tri.v2))
    }
}

impl BHShape<f32, 3> for BvhTri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// The `bvh` crate's binary SAH BVH, built in parallel.
struct SahBvh {
    bvh: Bvh<f32, 3>,
    shapes: Vec<BvhTri>,
}

impl SahBvh {
    fn build(tris: &[Triangle]) -> SahBvh {
        let mut shapes: Vec<BvhTri> = tris
            .iter()
            .enumerate()
            .map(|(i, &tri)| BvhTri {
                tri,
                id: i as u32,
                node: 0,
            })
            .collect();
        let bvh = Bvh::build_par(&mut shapes);
        SahBvh { bvh, shapes }
    }
    fn bytes(&self) -> usize {
        std::mem::size_of_val(self.bvh.nodes.as_slice()) + std::mem::size_of_val(&self.shapes[..])
    }
}

fn bvh_ray(ray: &Ray) -> bvh::ray::Ray<f32, 3> {
    let (o, d) = (ray.origin(), ray.direction());
    bvh::ray::Ray::new(Point3::new(o.x, o.y, o.z), Vector3::new(d.x, d.y, d.z))
}

impl Tracer for SahBvh {
    type State = ();
    fn state(&self) {}
    fn closest(&self, ray: &Ray, _: &mut ()) -> (u32, f32) {
        let query = bvh_ray(ray);
        // `bvh` normalises the direction: its distances are ours times |d|.
        let length = ray.direction().length();
        let mut r = obvhs_ray(ray);
        let mut best = MISS;
        for shape in self.bvh.nearest_traverse_iterator(&query, &self.shapes) {
            // Shapes come nearest box first: once a box starts beyond the
            // best hit, nothing later can beat it.
            if let Some((entry, _)) = query.intersection_slice_for_aabb(&shape.aabb())
                && entry > r.tmax * length
            {
                break;
            }
            let t = shape.tri.intersect(&r);
            if t < r.tmax || (t == r.tmax && best.0 == u32::MAX && t.is_finite()) {
                best = (shape.id, t);
                r.tmax = t;
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray, _: &mut ()) -> bool {
        let query = bvh_ray(ray);
        let r = obvhs_ray(ray);
        self.bvh
            .traverse_iterator(&query, &self.shapes)
            .any(|s| s.tri.intersect(&r).is_finite())
    }
}

/// Traces `rays` on the current rayon pool; returns the hits and the wall
/// time. `states` holds one state per pool thread, made before the clock
/// starts.
fn trace<T: Tracer>(
    tracer: &T,
    rays: &[Ray],
    any_hit: bool,
    states: &[Mutex<T::State>],
) -> (Vec<(u32, f32)>, Duration) {
    let mut hits = vec![MISS; rays.len()];
    // Warm every state (gridtrace's mailboxes size themselves on first use)
    // before the clock starts.
    if let Some(first) = rays.first() {
        for s in states {
            if let Ok(mut s) = s.lock() {
                tracer.closest(first, &mut s);
            }
        }
    }
    let start = Instant::now();
    hits.par_chunks_mut(CHUNK)
        .zip(rays.par_chunks(CHUNK))
        .for_each(|(out, rays)| {
            let slot = rayon::current_thread_index().unwrap_or(0) % states.len();
            // Each worker only ever locks its own slot, so this never waits.
            let Ok(mut state) = states[slot].lock() else {
                return;
            };
            for (o, ray) in out.iter_mut().zip(rays) {
                *o = if any_hit {
                    if tracer.occluded(ray, &mut state) {
                        (0, 0.0)
                    } else {
                        MISS
                    }
                } else {
                    tracer.closest(ray, &mut state)
                };
            }
        });
    (hits, start.elapsed())
}

/// Protocol agreement of two hit lists (closest: by t; occlusion: both hit
/// or both miss).
fn agreement(a: &[(u32, f32)], b: &[(u32, f32)]) -> (usize, usize) {
    let agree = a
        .iter()
        .zip(b)
        .filter(
            |((ia, ta), (ib, tb))| match (*ia == u32::MAX, *ib == u32::MAX) {
                (true, true) => true,
                (false, false) => (ta - tb).abs() <= 1e-4 * ta.abs().max(1.0),
                _ => false,
            },
        )
        .count();
    (agree, a.len())
}

/// The names of the ray sets, in report order.
const SETS: [&str; 3] = ["primary", "bounce", "shadow"];
/// The thread counts measured: one, and all of the machine's.
fn thread_counts() -> Vec<usize> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    if all > 1 { vec![1, all] } else { vec![1] }
}

/// One tracer's figures on one scene.
#[derive(Default, Clone)]
struct Figures {
    name: String,
    /// Build ms, per thread count.
    build_ms: Vec<f64>,
    bytes: usize,
    /// Mrays/s per set, per thread count.
    mrays: [Vec<f64>; 3],
    /// Rays agreeing with gridtrace per set, and the set's size.
    agree: [(usize, usize); 3],
}

/// Builds with `build` on each pool, keeping the fastest of up to
/// `repeats` builds (within `BUILD_REPEAT_BUDGET`) per pool; returns the
/// structure built on the last pool and the times.
fn timed_build<B: Send>(
    pools: &[rayon::ThreadPool],
    repeats: usize,
    build: impl Fn() -> B + Sync,
) -> (B, Vec<f64>) {
    let mut times = Vec::new();
    let mut last = None;
    for pool in pools {
        let mut best = f64::INFINITY;
        let started = Instant::now();
        for _ in 0..repeats {
            let t = Instant::now();
            let b = pool.install(&build);
            best = best.min(t.elapsed().as_secs_f64() * 1e3);
            last = Some(b);
            if started.elapsed() > BUILD_REPEAT_BUDGET {
                break;
            }
        }
        times.push(best);
    }
    (last.expect("at least one pool and one repeat"), times)
}

struct SceneReport {
    name: String,
    triangles: usize,
    rays: [usize; 3],
    view: &'static str,
    grid: String,
    figures: Vec<Figures>,
}

fn bench_scene(path: &Path, args: &Args, pools: &[rayon::ThreadPool]) -> Result<SceneReport> {
    let name = stem(path);
    let mesh = load_obj(path, &LoadOptions::TRIANGLES)
        .with_context(|| format!("loading {}", path.display()))?;
    let soup = mesh.triangle_soup();
    let obvhs_tris: Vec<Triangle> = soup
        .iter()
        .map(|t| Triangle {
            v0: t[0].into(),
            v1: t[1].into(),
            v2: t[2].into(),
        })
        .collect();
    let shown = path.display().to_string();

    let (grid, grid_ms) = timed_build(pools, args.repeats, || {
        MeshGrid::build(&mesh, &shown, &GridOptions::default())
    });
    // The error names the scene.
    let grid = grid?;
    let view = view_of(path, grid.grid.spec().bounds())?;
    let sets = make_rays(&grid, &view, args.pixels);
    let rays: [&[Ray]; 3] = [&sets.primary, &sets.bounce, &sets.shadow];

    let (fast, fast_ms) = timed_build(pools, args.repeats, || {
        Obvhs::build(&obvhs_tris, BvhBuildParams::fast_build())
    });
    let (medium, medium_ms) = timed_build(pools, args.repeats, || {
        Obvhs::build(&obvhs_tris, BvhBuildParams::medium_build())
    });
    let (sah, sah_ms) = timed_build(pools, args.repeats, || SahBvh::build(&obvhs_tris));

    let mut figures = vec![
        Figures {
            name: "gridtrace".into(),
            build_ms: grid_ms,
            bytes: grid.grid.memory_bytes().total(),
            ..Figures::default()
        },
        Figures {
            name: "obvhs fast".into(),
            build_ms: fast_ms,
            bytes: fast.bytes(),
            ..Figures::default()
        },
        Figures {
            name: "obvhs medium".into(),
            build_ms: medium_ms,
            bytes: medium.bytes(),
            ..Figures::default()
        },
        Figures {
            name: "bvh".into(),
            build_ms: sah_ms,
            bytes: sah.bytes(),
            ..Figures::default()
        },
    ];
    for f in &mut figures {
        f.mrays = [(); 3].map(|_| vec![0.0; pools.len()]);
    }

    let gt = GridTracer(&grid);
    for (s, set) in rays.iter().enumerate() {
        let any_hit = s == 2;
        let mut reference: Option<Vec<(u32, f32)>> = None;
        for _ in 0..args.repeats {
            for (p, pool) in pools.iter().enumerate() {
                pool.install(|| {
                    let mut run = |k: usize, hits: Vec<(u32, f32)>, time: Duration| {
                        let m = set.len() as f64 / time.as_secs_f64().max(1e-9) / 1e6;
                        let f = &mut figures[k];
                        f.mrays[s][p] = f.mrays[s][p].max(m);
                        if k == 0 {
                            reference.get_or_insert(hits);
                        } else if let Some(r) = &reference {
                            f.agree[s] = agreement(r, &hits);
                        }
                    };
                    let n = pool.current_num_threads();
                    let (h, t) = trace(&gt, set, any_hit, &states(&gt, n));
                    run(0, h, t);
                    let (h, t) = trace(&fast, set, any_hit, &states(&fast, n));
                    run(1, h, t);
                    let (h, t) = trace(&medium, set, any_hit, &states(&medium, n));
                    run(2, h, t);
                    let (h, t) = trace(&sah, set, any_hit, &states(&sah, n));
                    run(3, h, t);
                });
            }
        }
        if let Some(r) = &reference {
            figures[0].agree[s] = (r.len(), r.len());
        }
    }
    let [nx, ny, nz] = grid.grid.spec().resolution();
    Ok(SceneReport {
        name,
        triangles: soup.len(),
        rays: [sets.primary.len(), sets.bounce.len(), sets.shadow.len()],
        view: if view.from_meta {
            "shared meta.json"
        } else {
            "framing"
        },
        grid: format!("{nx}×{ny}×{nz}, {} refs", grid.grid.references()),
        figures,
    })
}

/// One state per pool thread.
fn states<T: Tracer>(tracer: &T, n: usize) -> Vec<Mutex<T::State>> {
    (0..n).map(|_| Mutex::new(tracer.state())).collect()
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {threads} hardware threads")
}

fn command_out(cmd: &str, args: &[&str]) -> String {
    std::process::Command::new(cmd)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn report(reports: &[SceneReport], args: &Args, threads: &[usize]) -> String {
    let mut md = String::new();
    let commit = command_out("git", &["rev-parse", "--short", "HEAD"]);
    let dirty = !command_out("git", &["status", "--porcelain", "--untracked-files=no"]).is_empty();
    let _ = writeln!(
        md,
        "Measured on {}; commit {commit}{}; {}; {}×{} primary rays per scene; fastest of {} runs.\n",
        machine(),
        if dirty {
            " (with uncommitted changes)"
        } else {
            ""
        },
        command_out("rustc", &["-V"]),
        args.pixels,
        args.pixels,
        args.repeats
    );
    let t_last = threads.last().copied().unwrap_or(1);
    for r in reports {
        let _ = writeln!(
            md,
            "### {} ({} triangles; camera: {}; grid {})\n",
            r.name, r.triangles, r.view, r.grid
        );
        let _ = writeln!(
            md,
            "rays: primary {}, bounce {}, shadow {}\n",
            r.rays[0], r.rays[1], r.rays[2]
        );
        let mut head = String::from("| tracer | build ms 1T | build ms ");
        let _ = write!(head, "{t_last}T | B/tri |");
        for s in SETS {
            for t in threads {
                let _ = write!(head, " {s} {t}T |");
            }
        }
        head.push_str(" agreement p / b / s |");
        let _ = writeln!(md, "{head}");
        let cols = head.matches('|').count() - 1;
        let _ = writeln!(md, "|{}", "---|".repeat(cols));
        for f in &r.figures {
            let mut row = format!(
                "| {} | {:.1} | {:.1} | {:.1} |",
                f.name,
                f.build_ms.first().copied().unwrap_or(f64::NAN),
                f.build_ms.last().copied().unwrap_or(f64::NAN),
                f.bytes as f64 / r.triangles.max(1) as f64
            );
            for s in 0..3 {
                for m in &f.mrays[s] {
                    let _ = write!(row, " {m:.2} |");
                }
            }
            let pct = |(a, n): (usize, usize)| 100.0 * a as f64 / n.max(1) as f64;
            let _ = write!(
                row,
                " {:.3}% / {:.3}% / {:.3}% |",
                pct(f.agree[0]),
                pct(f.agree[1]),
                pct(f.agree[2])
            );
            let _ = writeln!(md, "{row}");
        }
        let _ = writeln!(md);
    }
    // Ratios gridtrace / peer, single thread, and build with all threads.
    let peers: Vec<String> = reports
        .first()
        .map(|r| r.figures.iter().skip(1).map(|f| f.name.clone()).collect())
        .unwrap_or_default();
    let _ = writeln!(
        md,
        "### Ratios gridtrace / peer (trace: Mrays/s ratio, 1 thread, >1 is gridtrace faster; build: time ratio, {t_last} threads, <1 is gridtrace faster)\n"
    );
    let mut head = String::from("| scene |");
    for p in &peers {
        let _ = write!(head, " {p}: primary | bounce | shadow | build |");
    }
    let _ = writeln!(md, "{head}");
    let _ = writeln!(md, "|{}", "---|".repeat(head.matches('|').count() - 1));
    for r in reports {
        let g = &r.figures[0];
        let mut row = format!("| {} |", r.name);
        for f in r.figures.iter().skip(1) {
            for s in 0..3 {
                let _ = write!(row, " {:.2} |", g.mrays[s][0] / f.mrays[s][0]);
            }
            let build = g.build_ms.last().copied().unwrap_or(f64::NAN)
                / f.build_ms.last().copied().unwrap_or(f64::NAN);
            let _ = write!(row, " {build:.3} |");
        }
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(
        md,
        "\n### Thread scaling of gridtrace ({t_last} threads / 1 thread, Mrays/s)\n"
    );
    let _ = writeln!(
        md,
        "| scene | primary | bounce | shadow |\n|---|---|---|---|"
    );
    for r in reports {
        let g = &r.figures[0];
        let sc = |s: usize| g.mrays[s].last().copied().unwrap_or(f64::NAN) / g.mrays[s][0];
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {:.2} |",
            r.name,
            sc(0),
            sc(1),
            sc(2)
        );
    }
    md
}

/// Markers around the generated part of `docs/benchmarks.md`: the rest of
/// the file (the performance log) is written by hand and kept.
const BEGIN: &str = "<!-- peers: generated by `cargo bench --bench peers`, do not edit -->";
const END: &str = "<!-- peers: end -->";

/// `doc` with the text between the markers replaced by `generated` (or,
/// without markers, `generated` appended in a pair of new markers).
fn splice(doc: &str, generated: &str) -> String {
    let block = format!("{BEGIN}\n{generated}\n{END}");
    match (doc.find(BEGIN), doc.find(END)) {
        (Some(a), Some(b)) if a < b => format!("{}{block}{}", &doc[..a], &doc[b + END.len()..]),
        _ if doc.is_empty() => format!("{block}\n"),
        _ => format!("{}\n\n{block}\n", doc.trim_end()),
    }
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let threads = thread_counts();
    let pools: Vec<rayon::ThreadPool> = threads
        .iter()
        .map(|&n| rayon::ThreadPoolBuilder::new().num_threads(n).build())
        .collect::<Result<_, _>>()
        .context("starting the worker threads")?;
    let mut reports = Vec::new();
    for path in &args.scenes {
        eprintln!("{} …", path.display());
        let r = bench_scene(path, &args, &pools)?;
        eprintln!("{}", report(std::slice::from_ref(&r), &args, &threads));
        reports.push(r);
    }
    let md = report(&reports, &args, &threads);
    println!("{md}");
    if let Some(out) = &args.out {
        let path = if out.is_relative() {
            // cargo runs benches in benches/; paths are meant from the root.
            Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(out)
        } else {
            out.clone()
        };
        let text = splice(&std::fs::read_to_string(&path).unwrap_or_default(), &md);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
