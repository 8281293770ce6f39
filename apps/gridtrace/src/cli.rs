//! Command-line arguments.

use std::path::PathBuf;

use analysis::Experiment;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand, ValueEnum};
use grid_build::Resolution;
use grid_build::{NestedOptions, SubdivisionRule};
use grid_core::{Layout, Structure};
use scene::StructureChoice;

/// Ray tracing on a uniform grid (Cleary & Wyvill 1988).
#[derive(Parser, Debug)]
#[command(name = "gridtrace", version, about, long_about = None)]
pub struct Cli {
    #[command(flatten)]
    pub global: Global,
    #[command(subcommand)]
    pub command: Command,
}

/// Flags every subcommand takes.
#[derive(Args, Debug, Clone)]
pub struct Global {
    /// No progress bar or summary on stderr (errors are still printed).
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// Print the summary as one JSON object on stdout.
    #[arg(long, global = true)]
    pub json: bool,
    /// The SIMD width of the packets' lane tests (`--packets`, and
    /// `render --packets`): `auto` takes 8 (AVX2) where the CPU has it,
    /// else 4; `4` forces the portable baseline. Every width gives the same
    /// hits, bit for bit; single rays test four triangles at a time on any
    /// CPU.
    #[arg(long, global = true, value_enum, default_value_t = LanesArg::Auto)]
    pub lanes: LanesArg,
}

/// `--lanes`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LanesArg {
    /// The widest this CPU runs.
    Auto,
    /// Four lanes (every CPU).
    #[value(name = "4")]
    Four,
    /// Eight lanes (AVX2; an error where the CPU lacks it).
    #[value(name = "8")]
    Eight,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a picture (the built-in Cornell box if no scene is given).
    ///
    /// Lighting: a scene with emissive materials (MTL `Ke`) is lit by one
    /// point light per emitter, as the Cornell box is. A scene without
    /// emitters gets the default lighting: a white point light above, in
    /// front of and to the right of the scene's box (it casts the shadows),
    /// a headlight at the eye whose light does not fall off with distance
    /// (it lights whatever the camera sees, also from inside a closed
    /// building, where the first light reaches nothing), and an ambient
    /// term of 8% of the first light, so shadowed surfaces keep their
    /// shape. `--exposure` scales the result.
    Render(RenderArgs),
    /// Trace a ray file (shared/bench/PROTOCOL.md) and write the hit file.
    Trace(TraceArgs),
    /// Scene statistics and the grid `auto` would choose.
    Info(InfoArgs),
    /// Build the grid and write it as bytes for devices that link only grid-core.
    Bake(BakeArgs),
    /// Reproduce the paper's analysis (docs/analysis.md): CSV, and figures with the `plots` feature.
    Analyze(AnalyzeArgs),
    /// One pass of an analysis kernel, for `analyze` to count under
    /// callgrind (not for people: `analyze step`, `termination` and
    /// `signatures` run it).
    #[command(hide = true)]
    Harness(HarnessArgs),
}

#[derive(Args, Debug)]
pub struct HarnessArgs {
    /// The kernel and its arguments (see `analysis::harness`).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub args: Vec<String>,
}

/// How the grid is built.
#[derive(Args, Debug, Clone)]
pub struct GridArgs {
    /// Structure: auto (nested for scenes of 32768 primitives and more,
    /// where it measured faster; uniform below), uniform (the paper's grid,
    /// one resolution everywhere) or nested (a coarser uniform top level
    /// whose voxels the cost model cuts into sub-grids of their own
    /// resolution).
    #[arg(long, default_value = "auto")]
    pub structure: StructureChoice,
    /// How a nested grid's levels are sized: cost (the paper's model, (10),
    /// applied to each top voxel alone; the top level 8× coarser than the
    /// best uniform grid) or density (Kalojanov et al.'s two-level grid at
    /// hagrid's defaults: 0.12 top voxels per primitive, 2.4 sub-voxels per
    /// primitive a top voxel lists).
    #[arg(long, value_enum, default_value_t = NestedRuleArg::Cost)]
    pub nested_rule: NestedRuleArg,
    /// Let a nested grid give a top voxel whose primitives fill a small
    /// part of it a child grid of its own (the teapot in a stadium); off
    /// by default (docs/analysis.md: on the conference room it cost twice
    /// the memory).
    #[arg(long)]
    pub child_grids: bool,
    /// Grid resolution: auto (the paper's cost model), n (about n³ cubic voxels) or nx,ny,nz
    /// (a nested grid's top level).
    #[arg(long, default_value = "auto")]
    pub resolution: Resolution,
    /// Voxel table: hashed (the paper's) or dense (an offset per voxel).
    #[arg(long, value_enum, default_value_t = LayoutArg::Hashed)]
    pub layout: LayoutArg,
    /// Memory budget for the grid, in bytes (suffixes K, M, G accepted).
    #[arg(long, default_value = "2G", value_parser = parse_bytes)]
    pub memory_budget: u64,
    /// Unit costs for `--resolution auto`: the calibration.csv that
    /// `gridtrace analyze calibrate --out DIR` wrote on this machine
    /// (default: the constants measured on the project's machine).
    #[arg(long, value_name = "CSV")]
    pub calibration: Option<PathBuf>,
}

impl GridArgs {
    /// The structure for a scene of `primitives` primitives.
    pub fn structure(&self, primitives: usize) -> Structure {
        self.structure.resolve(primitives)
    }

    /// The nested grid's shape for `--nested-rule`.
    pub fn nested(&self) -> NestedOptions {
        let rule = match self.nested_rule {
            NestedRuleArg::Cost => SubdivisionRule::CostModel,
            NestedRuleArg::Density => SubdivisionRule::HAGRID_DENSITY,
        };
        NestedOptions {
            rule,
            child_grids: self.child_grids,
            ..NestedOptions::default()
        }
    }

    pub fn layout(&self) -> Layout {
        match self.layout {
            LayoutArg::Hashed => Layout::Hashed,
            LayoutArg::Dense => Layout::Dense,
        }
    }
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum NestedRuleArg {
    Cost,
    Density,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayoutArg {
    Hashed,
    Dense,
}

/// Accepts `123`, `64K`, `512M`, `2G` (binary units).
fn parse_bytes(s: &str) -> Result<u64, String> {
    let s = s.trim();
    let (digits, unit) = match s.char_indices().find(|(_, c)| !c.is_ascii_digit()) {
        Some((i, _)) => (&s[..i], s[i..].trim()),
        None => (s, ""),
    };
    let shift = match unit
        .to_ascii_uppercase()
        .trim_end_matches("IB")
        .trim_end_matches('B')
    {
        "" => 0,
        "K" => 10,
        "M" => 20,
        "G" => 30,
        "T" => 40,
        _ => {
            return Err(format!(
                "bad byte count {s:?}: use a number with an optional K, M, G or T"
            ));
        }
    };
    let n: u64 = digits
        .parse()
        .map_err(|_| format!("bad byte count {s:?}"))?;
    n.checked_mul(1u64 << shift)
        .filter(|&b| b > 0)
        .ok_or_else(|| format!("bad byte count {s:?}"))
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The scene (Wavefront OBJ with its MTL); the built-in Cornell box if omitted.
    pub scene: Option<PathBuf>,
    /// Where to write the PNG.
    #[arg(short, long, default_value = "render.png")]
    pub output: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 640, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 480, value_parser = clap::value_parser!(u32).range(1..=16384))]
    pub height: u32,
    /// Camera position, x,y,z (default: framing the scene's box).
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<[f32; 3]>,
    /// Point looked at, x,y,z (default: the box's centre).
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub target: Option<[f32; 3]>,
    /// Up direction, x,y,z (default: +y).
    #[arg(long, value_parser = scene::parse_vec3, allow_hyphen_values = true)]
    pub up: Option<[f32; 3]>,
    /// Vertical field of view in degrees (default: the framing view's, or 45 with --eye).
    #[arg(long, value_parser = scene::parse_fov)]
    pub fov: Option<f32>,
    /// What to write: the shaded image, normals, depth, or heatmaps of the
    /// primary rays' voxels stepped (steps) or intersection checks (tests).
    #[arg(long, default_value = "shaded")]
    pub aov: render::Aov,
    /// Bounces after the primary hit.
    #[arg(long, default_value_t = 5)]
    pub max_depth: u32,
    /// No shadow rays.
    #[arg(long)]
    pub no_shadows: bool,
    /// No reflection rays.
    #[arg(long)]
    pub no_reflections: bool,
    /// No refraction (transparent surfaces are drawn opaque).
    #[arg(long)]
    pub no_refraction: bool,
    /// Factor on the radiance before display.
    #[arg(long, default_value_t = 1.0)]
    pub exposure: f32,
    /// Trace the camera rays of each 4 x 4 pixels as a packet and the
    /// shadow rays from their hits as a packet per light (Wald et al.
    /// 2006); the same image either way. Off by default: slower on this
    /// machine's benchmark (docs/benchmarks.md). With packets the summary
    /// has no voxels stepped and checks per ray (the heatmap AOVs always
    /// trace alone, counted).
    #[arg(long)]
    pub packets: bool,
    /// Worker threads (default: all cores); the image is the same for any number.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Load faces with more than three corners as polygons (the paper's polygon path).
    #[arg(long)]
    pub polygons: bool,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Args, Debug)]
pub struct TraceArgs {
    /// The scene: a Wavefront OBJ, or a grid baked by `gridtrace bake`
    /// (told apart by its contents), traced exactly as a device would.
    pub scene: PathBuf,
    /// The ray file: 32-byte little-endian records (origin, tmin, direction, tmax).
    pub rays: PathBuf,
    /// Where to write the hit file: 8-byte records (triangle number, t).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Occlusion rays: any hit ends the ray (the hit file then gives t = 0 for occluded rays).
    #[arg(long)]
    pub any_hit: bool,
    /// Group coherent rays into packets of 16 walked through the grid
    /// together (Wald et al. 2006), sorting the file's rays first unless
    /// their order already is coherent; the hits are the same either way.
    /// Off by default: on this machine's benchmark (docs/benchmarks.md)
    /// packets, their sort included, traced 1024² camera images at about
    /// half the single-ray rate.
    #[arg(long)]
    pub packets: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// After the timed pass, trace the rays again with the counted queries
    /// and report what a ray costs on average: voxels stepped, sub-grids
    /// entered, lists looked up, triangles tested, repeats the signatures
    /// answered (single rays; not timed).
    #[arg(long)]
    pub counts: bool,
    /// Set rays up in f32 instead of f64, as a device without f64 hardware
    /// would with `GridView::with_f32_setup` (grids of at most 64 voxels
    /// per axis; other grids and far-away origins keep f64): checks on the
    /// host what such a device will report.
    #[arg(long)]
    pub f32_setup: bool,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The scene: a Wavefront OBJ or a grid baked by `gridtrace bake`
    /// (told apart by its contents); the built-in Cornell box if omitted.
    pub scene: Option<PathBuf>,
    /// Load faces with more than three corners as polygons (the paper's polygon path).
    #[arg(long)]
    pub polygons: bool,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The scene (Wavefront OBJ); the built-in Cornell box if omitted.
    pub scene: Option<PathBuf>,
    /// Where to write the grid.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Load faces with more than three corners as polygons.
    #[arg(long)]
    pub polygons: bool,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// Which experiment.
    #[arg(value_parser = experiment_parser())]
    pub experiment: Experiment,
    /// Directory for the CSV, PNG and SVG files (and calibration.csv, reused if present).
    #[arg(long)]
    pub out: PathBuf,
    /// The shared data directory (scenes/ and bench/rays/), for `auto`.
    #[arg(long, default_value = "../shared")]
    pub shared: PathBuf,
    /// Rays per measurement (per ray set for `auto`).
    #[arg(long, default_value_t = 16384)]
    pub rays: usize,
    /// Timed passes per measurement; each chunk of rays keeps its fastest.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Smaller scenes and fewer rays: a smoke run in seconds.
    #[arg(long)]
    pub quick: bool,
    /// Draw the figures (PNG and SVG) beside the CSV: auto draws them when
    /// gridtrace was built with its `plots` feature; always fails without it.
    #[arg(long, value_enum, default_value_t = Figures::Auto)]
    pub figures: Figures,
}

/// When `gridtrace analyze` draws figures.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Figures {
    /// When built with the `plots` feature; CSV only (and a note) otherwise.
    Auto,
    /// Always; an error if built without the `plots` feature.
    Always,
    /// Never: CSV only.
    Never,
}

/// `gridtrace analyze`'s experiments, with the analysis crate's names and
/// descriptions.
fn experiment_parser() -> impl TypedValueParser<Value = Experiment> {
    PossibleValuesParser::new(Experiment::ALL.map(|e| PossibleValue::new(e.name()).help(e.about())))
        .try_map(|name| name.parse::<Experiment>())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts() {
        assert_eq!(parse_bytes("2G"), Ok(grid_build::DEFAULT_MEMORY_BUDGET));
        assert_eq!(parse_bytes("512MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes("1000"), Ok(1000));
        for bad in ["", "0", "x", "1Q", "99999999999T"] {
            assert!(parse_bytes(bad).is_err(), "{bad}");
        }
    }
}
