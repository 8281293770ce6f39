//! Loading a scene and building its grid, timed, as every subcommand does.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use grid_build::{Calibration, CostModel};
use scene::{GridOptions, LoadOptions, Mesh, MeshGrid, default_scene, load_obj};

use crate::cli::GridArgs;

/// A loaded scene with its grid and how long each step took.
pub struct Loaded {
    pub name: String,
    /// The built-in Cornell box (no file was given).
    pub built_in: bool,
    pub mesh: Mesh,
    pub grid: MeshGrid,
    pub load_ms: f64,
    pub build_ms: f64,
}

/// Loads `path` (or the built-in scene) and builds its grid.
pub fn load(path: Option<&Path>, polygons: bool, grid: &GridArgs, quiet: bool) -> Result<Loaded> {
    let options = if polygons {
        LoadOptions::POLYGONS
    } else {
        LoadOptions::TRIANGLES
    };
    let start = Instant::now();
    let (name, mesh) = match path {
        Some(p) => (p.display().to_string(), load_obj(p, &options)?),
        None => (
            scene::DEFAULT_SCENE_NAME.to_string(),
            default_scene(&options)?,
        ),
    };
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    if !quiet {
        for w in mesh.warnings() {
            eprintln!("{w}");
        }
    }
    let start = Instant::now();
    let model = match &grid.calibration {
        Some(csv) if polygons => Calibration::read(csv)?.polygon_model(),
        Some(csv) => Calibration::read(csv)?.triangle_model(),
        None => CostModel::MEASURED,
    };
    let grid_options = GridOptions {
        structure: grid.structure(),
        resolution: grid.resolution,
        layout: grid.layout(),
        memory_budget: grid.memory_budget,
        model,
        ..GridOptions::default()
    };
    // The error names the scene and says the grid could not be built.
    let built = MeshGrid::build(&mesh, &name, &grid_options)?;
    let build_ms = start.elapsed().as_secs_f64() * 1e3;
    if !quiet {
        for note in &built.notes {
            eprintln!("{name}: note: {note}");
        }
    }
    Ok(Loaded {
        name,
        built_in: path.is_none(),
        mesh,
        grid: built,
        load_ms,
        build_ms,
    })
}
