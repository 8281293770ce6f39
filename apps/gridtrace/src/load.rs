//! Loading a scene and building its grid, timed, as every subcommand does.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use grid_build::{Calibration, CostModel, ResolutionChoice};
use grid_core::Grid;
use scene::{GridOptions, LoadOptions, Mesh, MeshGrid, default_scene, load_obj};

use crate::cli::GridArgs;

/// A loaded scene with its grid and how long each step took.
pub struct Loaded {
    pub name: String,
    /// The built-in Cornell box (no file was given).
    pub built_in: bool,
    /// The model; `None` for a baked grid file, which holds only the grid.
    pub mesh: Option<Mesh>,
    pub grid: Grid,
    /// The resolution chosen and the cost model's predictions (models only).
    pub choice: Option<ResolutionChoice>,
    /// What the user should know about the grid.
    pub notes: Vec<String>,
    pub load_ms: f64,
    pub build_ms: f64,
}

impl Loaded {
    /// The model and its grid, for the subcommands that need both.
    pub fn into_mesh_grid(self) -> Result<(Mesh, Grid)> {
        match self.mesh {
            Some(mesh) => Ok((mesh, self.grid)),
            None => anyhow::bail!(
                "{}: a baked grid holds no materials or normals; give the model (OBJ) instead",
                self.name
            ),
        }
    }
}

/// Loads `path` as a baked grid (`gridtrace bake`'s output, told apart by
/// its contents) or as a model, for the subcommands that only trace.
pub fn load_traceable(path: &Path, polygons: bool, grid: &GridArgs, quiet: bool) -> Result<Loaded> {
    let name = path.display().to_string();
    let start = Instant::now();
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {name}"))?;
    if !Grid::is_grid_bytes(&bytes) {
        return load(Some(path), polygons, grid, quiet);
    }
    let grid =
        Grid::from_bytes(&bytes).with_context(|| format!("{name}: not a valid baked grid"))?;
    Ok(Loaded {
        name,
        built_in: false,
        mesh: None,
        grid,
        choice: None,
        notes: Vec::new(),
        load_ms: start.elapsed().as_secs_f64() * 1e3,
        build_ms: 0.0,
    })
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
        structure: grid.structure(mesh.stats().count),
        resolution: grid.resolution,
        layout: grid.layout(),
        memory_budget: grid.memory_budget,
        model,
        nested: grid.nested(),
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
        mesh: Some(mesh),
        grid: built.grid,
        choice: Some(built.choice),
        notes: built.notes,
        load_ms,
        build_ms,
    })
}
