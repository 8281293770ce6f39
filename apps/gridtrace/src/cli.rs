//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use grid_core::Layout;
use scene::Resolution;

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
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Trace a ray file (shared/bench/PROTOCOL.md) and write the hit file.
    Trace(TraceArgs),
    /// Scene statistics and the grid `auto` would choose.
    Info(InfoArgs),
    /// Build the grid and write it as bytes for devices that link only grid-core.
    Bake(BakeArgs),
}

/// How the grid is built.
#[derive(Args, Debug, Clone)]
pub struct GridArgs {
    /// Grid resolution: auto (the paper's cost model), n (about n³ cubic voxels) or nx,ny,nz.
    #[arg(long, default_value = "auto")]
    pub resolution: Resolution,
    /// Voxel table: hashed (the paper's) or dense (an offset per voxel).
    #[arg(long, value_enum, default_value_t = LayoutArg::Hashed)]
    pub layout: LayoutArg,
    /// Memory budget for the grid, in bytes (suffixes K, M, G accepted).
    #[arg(long, default_value = "2G", value_parser = parse_bytes)]
    pub memory_budget: u64,
}

impl GridArgs {
    pub fn layout(&self) -> Layout {
        match self.layout {
            LayoutArg::Hashed => Layout::Hashed,
            LayoutArg::Dense => Layout::Dense,
        }
    }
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
pub struct TraceArgs {
    /// The scene (Wavefront OBJ).
    pub scene: PathBuf,
    /// The ray file: 32-byte little-endian records (origin, tmin, direction, tmax).
    pub rays: PathBuf,
    /// Where to write the hit file: 8-byte records (triangle number, t).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Occlusion rays: any hit ends the ray (the hit file then gives t = 0 for occluded rays).
    #[arg(long)]
    pub any_hit: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub grid: GridArgs,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The scene (Wavefront OBJ); the built-in Cornell box if omitted.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts() {
        assert_eq!(parse_bytes("2G"), Ok(scene::DEFAULT_MEMORY_BUDGET));
        assert_eq!(parse_bytes("512MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes("1000"), Ok(1000));
        for bad in ["", "0", "x", "1Q", "99999999999T"] {
            assert!(parse_bytes(bad).is_err(), "{bad}");
        }
    }
}
