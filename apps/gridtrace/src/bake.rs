//! `gridtrace bake`: the serialised grid (`Grid::to_bytes`) for devices that
//! link only grid-core and load it with `Grid::from_bytes`.

use anyhow::{Context, Result};
use serde::Serialize;

use crate::cli::{BakeArgs, Global};
use crate::load::load;
use crate::summary::{GridSummary, emit};

#[derive(Serialize)]
struct Bake {
    #[serde(flatten)]
    grid: GridSummary,
    output: String,
    bytes: usize,
}

pub fn run(global: &Global, args: &BakeArgs) -> Result<()> {
    let loaded = load(
        args.scene.as_deref(),
        args.polygons,
        &args.grid,
        global.quiet,
    )?;
    let bytes = loaded.grid.to_bytes();
    std::fs::write(&args.output, &bytes)
        .with_context(|| format!("writing {}", args.output.display()))?;
    let bake = Bake {
        grid: GridSummary::of(&loaded),
        output: args.output.display().to_string(),
        bytes: bytes.len(),
    };
    let mut lines = bake.grid.lines();
    lines.push(format!(
        "wrote        {} ({} bytes)",
        bake.output, bake.bytes
    ));
    emit(global, &bake, &lines)
}
