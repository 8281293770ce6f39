//! gridtrace against its peers at their best, on identical rays (issues 6
//! and 14): obvhs 0.4 in its fastest-tracing configurations, the `bvh`
//! crate, and Intel Embree 4 (through the Python package `embreex`, one
//! thread pinned, single rays and, on the library embreex ships, the packet
//! API).
//!
//! For every scene of `../shared/scenes/` (or the OBJ files given, or the
//! generated scale scenes: `--stadium`, `--dragons N`) it makes three
//! deterministic ray sets:
//! - primary: one ray per pixel centre of a `--pixels`² image (1024²), from
//!   the camera in `../shared/bench/rays/<scene>/meta.json` (inside the
//!   building for Sponza and the conference room) or a camera framing the
//!   scene's box;
//! - bounce: one cosine-distributed diffuse ray from each primary hit;
//! - shadow: one ray from each primary hit to the point light of
//!   `meta.json` (else `scene::default_light`), an occlusion query.
//!
//! It builds every structure, traces each set on one thread and on all
//! threads (Embree on one), and prints build time, Mrays/s, bytes per
//! triangle and each row's agreement with gridtrace by
//! `../shared/bench/PROTOCOL.md`, then gridtrace's ratio to the strongest
//! obvhs and Embree row of every set. Each timing is the fastest of
//! `--repeats` runs, and the rows take turns within a run (Embree's
//! process too), so that load on a shared machine hits them alike. Scenes
//! of more than [`ONE_AT_A_TIME_TRIANGLES`] triangles (or all, with
//! `--one-at-a-time`) build, time and drop one structure at a time instead,
//! so that memory stays that of the largest one.
//!
//! ```text
//! CARGO_TARGET_DIR=target/native RUSTFLAGS='-C target-cpu=native' \
//!   cargo bench -p gridtrace-benches --bench peers -- [OBJ ...] [--pixels 1024]
//!     [--repeats 3] [--out docs/benchmarks.md] [--only bunny,dragon]
//!     [--stadium] [--dragons 8] [--obvhs-sweep] [--no-embree] [--one-at-a-time]
//!     [--write-rays DIR [--rays-only]]
//! ```

mod bvh_peer;
mod contender;
mod embree;
mod obvhs_peer;
mod rays;
mod report;
mod scenes;

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use grid_core::Structure;
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use protocol::{Agreement, HitRecord, SharedDir, write_rays};
use scene::{GridOptions, LoadOptions, MeshGrid, default_structure, load_obj};

use crate::bvh_peer::SahBvh;
use crate::contender::{Contender, GridPackets, GridTracer, InProcess, RaySet, timed_build};
use crate::embree::{Embree, EmbreeRow, row_name};
use crate::obvhs_peer::{Config, Obvhs, ObvhsTree, Test, Tree, build_tree};
use crate::rays::{SETS, framing_view, is_occlusion, make_rays, shared_view};
use crate::report::{Figures, Kind, SceneReport, Setup, report, splice};
use crate::scenes::Source;

/// Above this many triangles a scene's structures are built and timed one
/// at a time: all of them at once would need several GB for the 7M
/// triangles of `--dragons 8`.
const ONE_AT_A_TIME_TRIANGLES: usize = 2_000_000;

/// What to do, from the command line.
struct Args {
    objs: Vec<PathBuf>,
    pixels: u32,
    repeats: usize,
    out: Option<PathBuf>,
    only: Option<Vec<String>>,
    stadium: bool,
    dragons: Option<usize>,
    obvhs_sweep: bool,
    embree: bool,
    one_at_a_time: bool,
    /// Where to keep each scene's ray sets as protocol ray files.
    write_rays: Option<PathBuf>,
    /// Only write the ray sets (with `--write-rays`), trace nothing.
    rays_only: bool,
}

fn parse_args() -> Result<Args> {
    let mut args = Args {
        objs: Vec::new(),
        pixels: 1024,
        repeats: 3,
        out: None,
        only: None,
        stadium: false,
        dragons: None,
        obvhs_sweep: false,
        embree: true,
        one_at_a_time: false,
        write_rays: None,
        rays_only: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match a.as_str() {
            // cargo bench passes --bench to harness = false targets.
            "--bench" => {}
            "--pixels" => args.pixels = value("--pixels")?.parse().context("--pixels")?,
            "--repeats" => args.repeats = value("--repeats")?.parse().context("--repeats")?,
            "--out" => args.out = Some(PathBuf::from(value("--out")?)),
            "--only" => {
                args.only = Some(value("--only")?.split(',').map(str::to_string).collect());
            }
            "--stadium" => args.stadium = true,
            "--dragons" => args.dragons = Some(value("--dragons")?.parse().context("--dragons")?),
            "--obvhs-sweep" => args.obvhs_sweep = true,
            "--no-embree" => args.embree = false,
            "--one-at-a-time" => args.one_at_a_time = true,
            "--write-rays" => args.write_rays = Some(PathBuf::from(value("--write-rays")?)),
            "--rays-only" => args.rays_only = true,
            s if s.starts_with("--") => bail!("unknown option {s}"),
            s => args.objs.push(PathBuf::from(s)),
        }
    }
    if !(1..=8192).contains(&args.pixels) {
        bail!("--pixels {} is outside 1..=8192", args.pixels);
    }
    if let Some(n) = args.dragons
        && !(1..=64).contains(&n)
    {
        bail!("--dragons {n} is outside 1..=64");
    }
    args.repeats = args.repeats.max(1);
    Ok(args)
}

/// `../shared` from the workspace root (cargo runs benches in the package
/// directory, `benches/`).
fn shared_dir() -> SharedDir {
    SharedDir::new(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
}

/// `peers-work/` in the target directory the bench was built in (beside
/// `deps/`): the generated scenes, and each scene's ray files while it runs.
fn work_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("finding the bench's executable")?;
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .context("the bench's executable has no target directory")?
        .join("peers-work");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

/// The scenes to run: the OBJ files given (else the shared scenes), then
/// the generated scenes asked for; `--only` keeps those it names (before a
/// generated scene is written).
fn sources(args: &Args, shared: &SharedDir, work: &Path) -> Result<Vec<Source>> {
    let wanted = |name: &str| {
        args.only
            .as_ref()
            .is_none_or(|o| o.iter().any(|n| n == name))
    };
    let mut out: Vec<Source> = if args.objs.is_empty() {
        scenes::SHARED_SCENES
            .iter()
            .map(|s| scenes::obj_file(&shared.scene(s)))
            .collect()
    } else {
        args.objs.iter().map(|p| scenes::obj_file(p)).collect()
    };
    out.retain(|s| wanted(&s.name));
    if args.stadium && wanted(scenes::STADIUM) {
        out.push(scenes::teapot_stadium(shared, work)?);
    }
    if let Some(n) = args.dragons
        && wanted(&scenes::dragons_name(n))
    {
        out.push(scenes::dragons(shared, work, n)?);
    }
    Ok(out)
}

/// A row and what drives it.
type Row<'a> = (Figures, Box<dyn Contender + 'a>);
/// Builds one or more rows (an obvhs tree serves both triangle tests;
/// Embree's process serves all its APIs).
type Builder<'a> = Box<dyn FnOnce() -> Result<Vec<Row<'a>>> + 'a>;

/// The rows of one obvhs tree, one per triangle test asked for.
fn obvhs_rows<'a, B: ObvhsTree + 'a>(
    tree: Arc<B>,
    tree_ms: &[f64],
    configs: &[Config],
    tris: &[Triangle],
) -> Vec<Row<'a>> {
    configs
        .iter()
        .map(|c| match c.test {
            Test::Triangle => obvhs_row::<B, Triangle>(Arc::clone(&tree), tree_ms, c, tris),
            Test::RtTriangle => obvhs_row::<B, RtTriangle>(Arc::clone(&tree), tree_ms, c, tris),
        })
        .collect()
}

fn obvhs_row<'a, B: ObvhsTree + 'a, T: obvhs_peer::ObvhsTriangle + 'a>(
    tree: Arc<B>,
    tree_ms: &[f64],
    config: &Config,
    tris: &[Triangle],
) -> Row<'a> {
    let (tracer, order_ms) = Obvhs::<B, T>::new(tree, tris);
    let mut f = Figures::new(config.name(), Kind::Obvhs, tree_ms.len());
    f.build_ms = tree_ms.iter().map(|t| t + order_ms).collect();
    f.bytes = tracer.bytes();
    (f, Box::new(InProcess(tracer)))
}

/// One builder per obvhs tree (layout and preset) that `configs` use.
fn obvhs_builders<'a>(
    configs: Vec<Config>,
    tris: &'a [Triangle],
    pools: &'a [rayon::ThreadPool],
    repeats: usize,
) -> Vec<Builder<'a>> {
    let mut trees: Vec<Vec<Config>> = Vec::new();
    for c in configs {
        match trees
            .iter_mut()
            .find(|g| g[0].layout == c.layout && g[0].preset == c.preset)
        {
            Some(g) => g.push(c),
            None => trees.push(vec![c]),
        }
    }
    trees
        .into_iter()
        .map(|group| -> Builder<'a> {
            Box::new(move || {
                let (tree, ms) = build_tree(tris, group[0].layout, group[0].preset, pools, repeats);
                Ok(match tree {
                    Tree::Bvh2(t) => obvhs_rows(t, &ms, &group, tris),
                    Tree::CwBvh(t) => obvhs_rows(t, &ms, &group, tris),
                })
            })
        })
        .collect()
}

/// Runs every row on every set: for each set, `repeats` rounds in which
/// each pool's rows take turns. The first row to trace a set (gridtrace's,
/// which always comes first) gives the reference hits every other row is
/// compared with.
fn run_rounds(
    rows: &mut [Row<'_>],
    sets: &[RaySet; 3],
    pools: &[rayon::ThreadPool],
    repeats: usize,
    reference: &mut [Option<Vec<HitRecord>>; 3],
) {
    for (s, set) in sets.iter().enumerate() {
        for _ in 0..repeats {
            for (p, pool) in pools.iter().enumerate() {
                for (f, c) in rows.iter_mut() {
                    if f.failed.is_some() {
                        continue;
                    }
                    let want = f.agree[s].is_none();
                    let pass = match c.pass(set, pool, want) {
                        Ok(Some(pass)) => pass,
                        Ok(None) => continue,
                        Err(e) => {
                            f.failed = Some(format!("{e:#}"));
                            continue;
                        }
                    };
                    let secs = pass.time.as_secs_f64().max(1e-9);
                    f.record(s, p, set.rays.len() as f64 / secs / 1e6);
                    if let Some(hits) = pass.hits {
                        match &reference[s] {
                            Some(r) => f.agree[s] = Some(Agreement::of(r, &hits)),
                            None => {
                                f.agree[s] = Some(Agreement {
                                    agreeing: hits.len(),
                                    rays: hits.len(),
                                });
                                reference[s] = Some(hits);
                            }
                        }
                    }
                }
            }
        }
    }
}

fn bench_scene(
    src: &Source,
    args: &Args,
    pools: &[rayon::ThreadPool],
    work: &Path,
) -> Result<Option<SceneReport>> {
    let threads = pools.len();
    let start = Instant::now();
    let mesh = load_obj(&src.obj, &LoadOptions::TRIANGLES)
        .with_context(|| format!("loading {}", src.obj.display()))?;
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    let soup = mesh.triangle_soup();
    let tris: Vec<Triangle> = soup
        .iter()
        .map(|t| Triangle {
            v0: t[0].into(),
            v1: t[1].into(),
            v2: t[2].into(),
        })
        .collect();
    let shown = src.obj.display().to_string();

    // The paper's uniform grid: it makes the rays (bounce and shadow rays
    // start at its primary hits) and serves the uniform rows.
    let (grid, grid_ms) = timed_build(pools, args.repeats, || {
        MeshGrid::build(&mesh, &shown, &GridOptions::default())
    });
    // The error names the scene.
    let grid = Arc::new(grid?);
    let bounds = grid.grid.spec().bounds();
    let mut view = match &src.view_of {
        Some(stem) => shared_view(&shared_dir(), stem, bounds)?,
        None => None,
    }
    .unwrap_or_else(|| framing_view(bounds));
    if let Some(scale) = src.scale {
        view.scale = scale;
    }

    let scene_work = work.join(&src.name);
    std::fs::create_dir_all(&scene_work)
        .with_context(|| format!("creating {}", scene_work.display()))?;
    let sets: [RaySet; 3] = {
        let mut made = make_rays(&grid, &soup, &view, args.pixels).into_iter();
        let mut next = |s: usize| -> Result<RaySet> {
            let rays = made.next().unwrap_or_default();
            if let Some(dir) = &args.write_rays {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                write_rays(&dir.join(format!("{}.{}.rays", src.name, SETS[s])), &rays)?;
            }
            let file = if args.embree {
                let path = scene_work.join(format!("{}.rays", SETS[s]));
                write_rays(&path, &rays)?;
                Some(path)
            } else {
                None
            };
            Ok(RaySet {
                rays,
                occlusion: is_occlusion(s),
                file,
            })
        };
        [next(0)?, next(1)?, next(2)?]
    };
    if args.rays_only {
        return Ok(None);
    }

    let notes = RefCell::new(Vec::new());
    let one_at_a_time = args.one_at_a_time || tris.len() > ONE_AT_A_TIME_TRIANGLES;
    if one_at_a_time {
        notes.borrow_mut().push(
            "structures built, timed and dropped one at a time (the rows did not take turns)"
                .to_string(),
        );
    }

    // gridtrace's rows: each structure one ray at a time and in packets;
    // the default is what `gridtrace trace` runs for a scene of this size.
    let default = default_structure(tris.len());
    let grid_rows = |name: &str, structure: Structure, grid: &Arc<MeshGrid>, ms: &[f64]| {
        let row = |packets: bool| {
            let how = if packets { "packets" } else { "1-ray" };
            let mut f = Figures::new(format!("gridtrace {name}, {how}"), Kind::Gridtrace, threads);
            f.build_ms = ms.to_vec();
            f.bytes = grid.grid.memory_bytes().total();
            f.default = !packets && structure == default;
            if f.default {
                f.name.push_str(" (default)");
            }
            f
        };
        let rows: Vec<Row<'_>> = vec![
            (
                row(false),
                Box::new(InProcess(GridTracer(Arc::clone(grid)))),
            ),
            (row(true), Box::new(GridPackets(Arc::clone(grid)))),
        ];
        rows
    };
    let uniform_rows = grid_rows("uniform", Structure::Uniform, &grid, &grid_ms);
    let mut builders: Vec<Builder<'_>> = vec![Box::new(|| {
        let options = GridOptions {
            structure: Structure::Nested,
            ..GridOptions::default()
        };
        let (nested, ms) = timed_build(pools, args.repeats, || {
            MeshGrid::build(&mesh, &shown, &options)
        });
        Ok(grid_rows(
            "nested",
            Structure::Nested,
            &Arc::new(nested?),
            &ms,
        ))
    })];
    builders.extend(obvhs_builders(
        if args.obvhs_sweep {
            obvhs_peer::sweep()
        } else {
            obvhs_peer::KEPT.to_vec()
        },
        &tris,
        pools,
        args.repeats,
    ));
    builders.push(Box::new(|| {
        let (sah, ms) = timed_build(pools, args.repeats, || SahBvh::build(&tris));
        let mut f = Figures::new("bvh".into(), Kind::Bvh, threads);
        f.build_ms = ms;
        f.bytes = sah.bytes();
        Ok(vec![(f, Box::new(InProcess(sah)) as Box<dyn Contender>)])
    }));
    let overhead_slot = RefCell::new(None);
    if args.embree {
        let (obj, scene_work, notes, overhead_slot) =
            (&src.obj, &scene_work, &notes, &overhead_slot);
        let triangles = tris.len();
        builders.push(Box::new(move || {
            let embree = match Embree::start(obj, scene_work) {
                Ok(e) => e,
                Err(e) => {
                    notes
                        .borrow_mut()
                        .push(format!("Embree not measured: {e:#}"));
                    return Ok(Vec::new());
                }
            };
            let r = &embree.ready;
            let mut n = notes.borrow_mut();
            n.push(format!(
                "Embree {} (embreex), robust mode, one thread{}; its bytes: {}; its OBJ load (Python) {:.0} ms; its process's peak resident memory {:.0} MB",
                r.version,
                r.cpu.map_or(String::new(), |c| format!(" pinned to CPU {c}")),
                r.bytes_from,
                r.load_ms,
                r.peak_rss as f64 / 1e6
            ));
            n.extend(r.notes.iter().map(|s| format!("Embree: {s}")));
            if r.triangles != triangles {
                n.push(format!(
                    "Embree loaded {} triangles, gridtrace {triangles}: their numbering differs",
                    r.triangles
                ));
            }
            *overhead_slot.borrow_mut() = r.overhead_embreex_ns.map(|x| (x, r.overhead_c1_ns));
            let (apis, build_ms, build_ms_c, bytes) =
                (r.apis.clone(), r.build_ms, r.build_ms_c, r.bytes);
            drop(n);
            let embree = Rc::new(RefCell::new(embree));
            Ok(apis
                .into_iter()
                .map(|api| {
                    let single = api == "embreex" || api == "c1";
                    let kind = if single {
                        Kind::EmbreeSingle
                    } else {
                        Kind::EmbreePacket
                    };
                    let mut f = Figures::new(row_name(&api), kind, threads);
                    f.build_ms[0] = if api == "embreex" { build_ms } else { build_ms_c };
                    f.bytes = bytes;
                    let row = EmbreeRow {
                        embree: Rc::clone(&embree),
                        api,
                    };
                    (f, Box::new(row) as Box<dyn Contender>)
                })
                .collect())
        }));
    }

    let mut reference = [None, None, None];
    let mut figures = Vec::new();
    if one_at_a_time {
        let mut rows = uniform_rows;
        run_rounds(&mut rows, &sets, pools, args.repeats, &mut reference);
        figures.extend(rows.into_iter().map(|(f, _)| f));
        for build in builders {
            let mut rows = build()?;
            run_rounds(&mut rows, &sets, pools, args.repeats, &mut reference);
            // The structures go here, before the next is built.
            figures.extend(rows.into_iter().map(|(f, _)| f));
        }
    } else {
        let mut rows = uniform_rows;
        for build in builders {
            rows.extend(build()?);
        }
        run_rounds(&mut rows, &sets, pools, args.repeats, &mut reference);
        figures.extend(rows.into_iter().map(|(f, _)| f));
    }
    let _ = std::fs::remove_dir_all(&scene_work);
    if let Some(peak) = peak_resident_bytes() {
        notes.borrow_mut().push(format!(
            "the bench's peak resident memory so far: {:.0} MB",
            peak as f64 / 1e6
        ));
    }

    let [nx, ny, nz] = grid.grid.spec().resolution();
    Ok(Some(SceneReport {
        name: src.name.clone(),
        about: src.about.clone(),
        triangles: tris.len(),
        load_ms,
        rays: [sets[0].rays.len(), sets[1].rays.len(), sets[2].rays.len()],
        view: view.from,
        grid: format!("{nx}×{ny}×{nz}, {} refs", grid.grid.references()),
        figures,
        overhead_ns: overhead_slot.into_inner(),
        notes: notes.into_inner(),
    }))
}

/// This process's peak resident memory (`VmHWM` of `/proc/self/status`).
fn peak_resident_bytes() -> Option<usize> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: usize = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// The thread counts measured: one, and all of the machine's.
fn thread_counts() -> Vec<usize> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    if all > 1 { vec![1, all] } else { vec![1] }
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

/// How this binary was compiled, for the report: gridtrace and the Rust
/// peers are one compilation, so they get the same CPU features; and the
/// width of gridtrace's lane tests, which it chooses at run time.
fn build_description() -> String {
    format!(
        "{}; gridtrace's triangle lane tests {} lanes wide (chosen at run time)",
        compilation(),
        grid_core::Lanes::preferred().name()
    )
}

/// The compiler's CPU features.
fn compilation() -> String {
    #[cfg(target_arch = "x86_64")]
    {
        if cfg!(target_feature = "avx2") {
            "gridtrace and the Rust peers compiled together with AVX2 and FMA (-C target-cpu=native)"
                .into()
        } else if std::arch::is_x86_feature_detected!("avx2") {
            "compiled for baseline x86-64 (SSE2) on a CPU with AVX2: the Rust peers are not at \
             their best (build with RUSTFLAGS='-C target-cpu=native', see docs/benchmarks.md)"
                .into()
        } else {
            "compiled for baseline x86-64 (SSE2)".into()
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        format!("compiled for {}", std::env::consts::ARCH)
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
    let work = work_dir()?;
    let commit = command_out("git", &["rev-parse", "--short", "HEAD"]);
    let dirty = !command_out("git", &["status", "--porcelain", "--untracked-files=no"]).is_empty();
    let setup = Setup {
        machine: machine(),
        commit: if dirty {
            format!("{commit} (with uncommitted changes)")
        } else {
            commit
        },
        rustc: command_out("rustc", &["-V"]),
        build: build_description(),
        pixels: args.pixels,
        repeats: args.repeats,
        threads,
    };
    eprintln!("{}", setup.build);
    let mut reports = Vec::new();
    for src in sources(&args, &shared_dir(), &work)? {
        eprintln!("{} …", src.obj.display());
        let Some(r) = bench_scene(&src, &args, &pools, &work)? else {
            continue;
        };
        eprintln!("{}", report(std::slice::from_ref(&r), &setup));
        reports.push(r);
    }
    let md = report(&reports, &setup);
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
