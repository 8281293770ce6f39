//! The bench's figures and the Markdown it prints (and splices into
//! `docs/benchmarks.md` with `--out`): a table per scene with every row,
//! then gridtrace against the strongest peer of each kind on every ray
//! set, build and memory, Embree's loop overhead, and gridtrace's thread
//! scaling.

use std::fmt::Write as _;

use protocol::Agreement;

use crate::embree::row_name;
use crate::rays::SETS;

/// What kind of row a figure is, to find the strongest peer of each kind.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Kind {
    Gridtrace,
    Obvhs,
    Bvh,
    /// Embree, one ray per call (rtcIntersect1 / rtcOccluded1).
    EmbreeSingle,
    /// Embree's packet API.
    EmbreePacket,
}

/// One row's figures on one scene.
pub struct Figures {
    pub name: String,
    pub kind: Kind,
    /// Build ms per thread count (NaN where not measured).
    pub build_ms: Vec<f64>,
    /// The structure's bytes, triangles included.
    pub bytes: usize,
    /// Mrays/s per set, per thread count (NaN where not measured).
    pub mrays: [Vec<f64>; 3],
    /// Rays agreeing with gridtrace by the protocol's rule, and the set's size.
    pub agree: [Option<Agreement>; 3],
    /// Why the row stopped, if it did.
    pub failed: Option<String>,
    /// gridtrace as `gridtrace trace` runs by default (structure and
    /// packets): the row the summary compares with the peers.
    pub default: bool,
}

impl Figures {
    /// A row with nothing measured yet, for `threads` thread counts.
    pub fn new(name: String, kind: Kind, threads: usize) -> Figures {
        Figures {
            name,
            kind,
            build_ms: vec![f64::NAN; threads],
            bytes: 0,
            mrays: [(); 3].map(|_| vec![f64::NAN; threads]),
            agree: [None; 3],
            failed: None,
            default: false,
        }
    }

    /// Records a pass of set `s` on thread count `p`: keeps the fastest.
    pub fn record(&mut self, s: usize, p: usize, mrays: f64) {
        let m = &mut self.mrays[s][p];
        *m = if m.is_nan() { mrays } else { m.max(mrays) };
    }
}

/// One scene's results.
pub struct SceneReport {
    pub name: String,
    pub about: String,
    pub triangles: usize,
    /// gridtrace's OBJ load (`scene::load_obj`), ms.
    pub load_ms: f64,
    pub rays: [usize; 3],
    pub view: &'static str,
    pub grid: String,
    pub figures: Vec<Figures>,
    /// Embree's loop overhead on a scene every ray misses: embreex's loop
    /// and the C loop, ns per ray.
    pub overhead_ns: Option<(f64, Option<f64>)>,
    pub notes: Vec<String>,
}

/// How the run was set up, for the report's first line.
pub struct Setup {
    pub machine: String,
    pub commit: String,
    pub rustc: String,
    pub build: String,
    pub pixels: u32,
    pub repeats: usize,
    pub threads: Vec<usize>,
}

fn num(x: f64, digits: usize) -> String {
    if x.is_nan() {
        "—".into()
    } else {
        format!("{x:.digits$}")
    }
}

fn pct(a: Option<Agreement>) -> String {
    match a {
        Some(a) => format!("{:.3}%", 100.0 * a.share()),
        None => "—".into(),
    }
}

/// The fastest row of `kind` on set `s` with one thread, if any.
fn strongest(r: &SceneReport, kind: Kind, s: usize) -> Option<&Figures> {
    r.figures
        .iter()
        .filter(|f| f.kind == kind && !f.mrays[s][0].is_nan())
        .max_by(|a, b| a.mrays[s][0].total_cmp(&b.mrays[s][0]))
}

/// gridtrace's default row (else its first).
fn gridtrace(r: &SceneReport) -> Option<&Figures> {
    let mut rows = r.figures.iter().filter(|f| f.kind == Kind::Gridtrace);
    let first = rows.clone().next();
    rows.find(|f| f.default).or(first)
}

/// A table's header line and its separator.
fn header(md: &mut String, cols: &[&str]) {
    let _ = writeln!(md, "| {} |", cols.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(cols.len()));
}

fn scene_table(md: &mut String, r: &SceneReport, threads: &[usize]) {
    let _ = writeln!(
        md,
        "### {} ({} triangles; camera: {}; grid {})\n",
        r.name, r.triangles, r.view, r.grid
    );
    if !r.about.is_empty() {
        let _ = writeln!(md, "{}.\n", r.about);
    }
    let _ = writeln!(
        md,
        "rays: primary {}, bounce {}, shadow {}; gridtrace's OBJ load {} ms\n",
        r.rays[0],
        r.rays[1],
        r.rays[2],
        num(r.load_ms, 1)
    );
    let mut cols: Vec<String> = vec!["tracer".into()];
    for t in threads {
        cols.push(format!("build ms {t}T"));
    }
    cols.push("B/tri".into());
    for s in SETS {
        for t in threads {
            cols.push(format!("{s} {t}T"));
        }
    }
    cols.push("agreement p / b / s".into());
    header(md, &cols.iter().map(String::as_str).collect::<Vec<_>>());
    for f in &r.figures {
        let mut row = format!("| {} |", f.name);
        for b in &f.build_ms {
            let _ = write!(row, " {} |", num(*b, 1));
        }
        let _ = write!(
            row,
            " {} |",
            num(f.bytes as f64 / r.triangles.max(1) as f64, 1)
        );
        for s in 0..3 {
            for m in &f.mrays[s] {
                let _ = write!(row, " {} |", num(*m, 2));
            }
        }
        let _ = write!(
            row,
            " {} / {} / {} |",
            pct(f.agree[0]),
            pct(f.agree[1]),
            pct(f.agree[2])
        );
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(md);
    for f in &r.figures {
        if let Some(why) = &f.failed {
            let _ = writeln!(md, "- {} stopped: {why}", f.name);
        }
    }
    for n in &r.notes {
        let _ = writeln!(md, "- {n}");
    }
    if r.figures.iter().any(|f| f.failed.is_some()) || !r.notes.is_empty() {
        let _ = writeln!(md);
    }
}

/// gridtrace / the strongest row of each peer kind, per scene and set.
fn strongest_table(md: &mut String, reports: &[SceneReport]) {
    let _ = writeln!(
        md,
        "### gridtrace against the strongest peer (1 thread, Mrays/s; ratio > 1: gridtrace faster)\n"
    );
    let _ = writeln!(
        md,
        "Per set, the fastest obvhs configuration and the fastest Embree single-ray row \
         (embreex's loop or the C loop) of this run, named beside their figures; \
         gridtrace as `gridtrace trace` runs by default (its structure for the scene's size, \
         one ray at a time), with its fastest row beside it. The ratios are the default's.\n"
    );
    header(
        md,
        &[
            "scene",
            "set",
            "gridtrace (default)",
            "fastest gridtrace",
            "best obvhs",
            "gridtrace / obvhs",
            "Embree 1-ray",
            "gridtrace / Embree",
            "Embree packets",
            "gridtrace / packets",
        ],
    );
    for r in reports {
        let Some(g) = gridtrace(r) else { continue };
        for (s, set) in SETS.iter().enumerate() {
            let gm = g.mrays[s][0];
            let cell = |kind: Kind| match strongest(r, kind, s) {
                Some(f) => (
                    format!("{} ({})", num(f.mrays[s][0], 2), short(&f.name)),
                    num(gm / f.mrays[s][0], 2),
                ),
                None => ("—".into(), "—".into()),
            };
            let (o, or) = cell(Kind::Obvhs);
            let (e, er) = cell(Kind::EmbreeSingle);
            let (p, pr) = cell(Kind::EmbreePacket);
            let best = strongest(r, Kind::Gridtrace, s).map_or("—".into(), |f| {
                format!("{} ({})", num(f.mrays[s][0], 2), short(&f.name))
            });
            let _ = writeln!(
                md,
                "| {} | {set} | {} | {best} | {o} | {or} | {e} | {er} | {p} | {pr} |",
                r.name,
                num(gm, 2)
            );
        }
    }
    let _ = writeln!(md);
}

/// A row's name without its library's, for the summary's cells.
fn short(name: &str) -> &str {
    name.strip_prefix("obvhs ")
        .or_else(|| name.strip_prefix("gridtrace "))
        .or_else(|| name.strip_prefix("Embree "))
        .unwrap_or(name)
}

fn build_table(md: &mut String, reports: &[SceneReport], threads: &[usize]) {
    let t_last = threads.last().copied().unwrap_or(1);
    let _ = writeln!(
        md,
        "### Load, build and memory (build: 1 thread unless said; ratio < 1: gridtrace faster or smaller)\n"
    );
    header(
        md,
        &[
            "scene",
            "triangles",
            "gridtrace load ms",
            "gridtrace build ms 1T",
            &format!("gridtrace build ms {t_last}T"),
            "Embree build ms 1T",
            "gridtrace / Embree build",
            "gridtrace B/tri",
            "Embree B/tri",
            "gridtrace / Embree bytes",
        ],
    );
    for r in reports {
        let Some(g) = gridtrace(r) else { continue };
        // Embree's fastest build of the scene (embreex's, or the C scene's,
        // which is built second and so without the library's first-use
        // costs).
        let embree = r
            .figures
            .iter()
            .filter(|f| f.kind == Kind::EmbreeSingle && !f.build_ms[0].is_nan())
            .min_by(|a, b| a.build_ms[0].total_cmp(&b.build_ms[0]));
        let tri = r.triangles.max(1) as f64;
        let (eb, eratio, ebytes, ebratio) = match embree {
            Some(e) => (
                num(e.build_ms[0], 1),
                num(g.build_ms[0] / e.build_ms[0], 2),
                num(e.bytes as f64 / tri, 1),
                num(g.bytes as f64 / e.bytes as f64, 2),
            ),
            None => ("—".into(), "—".into(), "—".into(), "—".into()),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {eb} | {eratio} | {} | {ebytes} | {ebratio} |",
            r.name,
            r.triangles,
            num(r.load_ms, 1),
            num(g.build_ms[0], 1),
            num(g.build_ms.last().copied().unwrap_or(f64::NAN), 1),
            num(g.bytes as f64 / tri, 1)
        );
    }
    let _ = writeln!(md);
}

fn overhead_table(md: &mut String, reports: &[SceneReport]) {
    if reports.iter().all(|r| r.overhead_ns.is_none()) {
        return;
    }
    let _ = writeln!(
        md,
        "### Embree: embreex's loop against a plain C loop of the same calls (1 thread)\n"
    );
    let _ = writeln!(
        md,
        "ns per ray on a one-triangle scene every ray misses (Embree's own work near its minimum), \
         and the C loop's rate / embreex's on each set (> 1: embreex's loop costs that much).\n"
    );
    header(
        md,
        &[
            "scene",
            "embreex ns/ray (miss-all)",
            "C loop ns/ray (miss-all)",
            "C / embreex primary",
            "bounce",
            "shadow",
        ],
    );
    for r in reports {
        let Some((x, c)) = r.overhead_ns else {
            continue;
        };
        let find = |api: &str| r.figures.iter().find(|f| f.name == row_name(api));
        let ratio = |s: usize| match (find("c1"), find("embreex")) {
            (Some(c), Some(x)) => num(c.mrays[s][0] / x.mrays[s][0], 2),
            _ => "—".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            r.name,
            num(x, 1),
            num(c.unwrap_or(f64::NAN), 1),
            ratio(0),
            ratio(1),
            ratio(2)
        );
    }
    let _ = writeln!(md);
}

fn scaling_table(md: &mut String, reports: &[SceneReport], threads: &[usize]) {
    let t_last = threads.last().copied().unwrap_or(1);
    if t_last == 1 {
        return;
    }
    let _ = writeln!(
        md,
        "### Thread scaling of gridtrace ({t_last} threads / 1 thread, Mrays/s)\n"
    );
    header(md, &["scene", "primary", "bounce", "shadow"]);
    for r in reports {
        let Some(g) = gridtrace(r) else { continue };
        let sc = |s: usize| num(g.mrays[s][threads.len() - 1] / g.mrays[s][0], 2);
        let _ = writeln!(md, "| {} | {} | {} | {} |", r.name, sc(0), sc(1), sc(2));
    }
}

/// The whole report.
pub fn report(reports: &[SceneReport], setup: &Setup) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Measured on {}; commit {}; {}; {}; {}×{} primary rays per scene; fastest of {} runs.\n",
        setup.machine,
        setup.commit,
        setup.rustc,
        setup.build,
        setup.pixels,
        setup.pixels,
        setup.repeats
    );
    for r in reports {
        scene_table(&mut md, r, &setup.threads);
    }
    strongest_table(&mut md, reports);
    build_table(&mut md, reports, &setup.threads);
    overhead_table(&mut md, reports);
    scaling_table(&mut md, reports, &setup.threads);
    md
}

/// Markers around the generated part of `docs/benchmarks.md`: the rest of
/// the file (the performance log) is written by hand and kept.
const BEGIN: &str = "<!-- peers: generated by `cargo bench --bench peers`, do not edit -->";
const END: &str = "<!-- peers: end -->";

/// `doc` with the text between the markers replaced by `generated` (or,
/// without markers, `generated` appended in a pair of new markers).
pub fn splice(doc: &str, generated: &str) -> String {
    let block = format!("{BEGIN}\n{generated}\n{END}");
    match (doc.find(BEGIN), doc.find(END)) {
        (Some(a), Some(b)) if a < b => format!("{}{block}{}", &doc[..a], &doc[b + END.len()..]),
        _ if doc.is_empty() => format!("{block}\n"),
        _ => format!("{}\n\n{block}\n", doc.trim_end()),
    }
}
