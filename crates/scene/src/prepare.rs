//! From a loaded [`Mesh`] to a traceable grid: which primitives go in, at
//! what resolution, within what memory — the step both apps share.
//!
//! - Triangle mode: grid primitive `i` is triangle number `i` of the
//!   benchmark protocol, degenerate ones included (never listed, never hit).
//! - Polygon mode (the paper's polygon path): every face with more than
//!   three corners becomes a [`Polygon`]; a face that is not planar enough
//!   for that keeps its fan triangles instead, and the fallback is reported.
//!   [`MeshGrid::protocol_triangle`] maps a hit back to a protocol number.
//! - The resolution comes from [`choose_resolution`]; if the build then
//!   finds more references than predicted and would exceed the budget, it
//!   is retried with half the voxels until it fits, so an adversarial scene
//!   gives a coarse grid, never an out-of-memory abort.

use glam::Vec3;
use grid_core::{Grid, GridError, GridSpec, Hit, Layout, Polygon};

use crate::build::{BuildOptions, DEFAULT_MEMORY_BUDGET, build_grid, empty_bounds, grid_bounds};
use crate::cost::{CostModel, Geometry, Resolution, ResolutionChoice, choose_resolution};
use crate::error::SceneError;
use crate::mesh::{Mesh, Primitives};

/// How to turn a mesh into a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridOptions {
    /// `auto`, n or nx,ny,nz.
    pub resolution: Resolution,
    /// Hashed (the paper's) or dense voxel table.
    pub layout: Layout,
    /// Largest number of bytes the build may use.
    pub memory_budget: u64,
    /// Unit costs for `auto`.
    pub model: CostModel,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            resolution: Resolution::Auto,
            layout: Layout::Hashed,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            model: CostModel::MEASURED,
        }
    }
}

/// A grid over the same box with at most about half the voxels of `spec`
/// (which has more than one), as near cubic as the box allows, and always
/// strictly fewer: the budget retries must end. Rounding in
/// [`GridSpec::cubic`] can give a count above half (for instance when an
/// axis stays at 1 voxel); then the largest axis of `spec` is halved.
fn coarser(spec: &GridSpec) -> Result<GridSpec, GridError> {
    let voxels = spec.voxel_count();
    let cubic = GridSpec::cubic(spec.bounds(), (voxels / 2).max(1) as u64)?;
    if cubic.voxel_count() < voxels {
        return Ok(cubic);
    }
    let mut resolution = spec.resolution();
    let largest = (0..3).max_by_key(|&a| resolution[a]).unwrap_or(0);
    resolution[largest] = (resolution[largest] / 2).max(1);
    GridSpec::new(spec.bounds(), resolution)
}

/// What grid primitive `i` stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Source {
    /// A protocol triangle number.
    Triangle(u32),
    /// A face of the mesh (polygon mode).
    Face(u32),
}

/// A mesh's grid, with what the resolution choice predicted and said.
pub struct MeshGrid {
    /// The grid.
    pub grid: Grid,
    /// The resolution chosen and the cost model's predictions for it.
    pub choice: ResolutionChoice,
    /// What the user should know: reduced resolutions, polygon fallbacks.
    pub notes: Vec<String>,
    sources: Vec<Source>,
}

impl MeshGrid {
    /// Builds the grid for `mesh` (triangles or polygons, as it was loaded).
    /// `name` is the scene's file name, for errors.
    pub fn build(mesh: &Mesh, name: &str, options: &GridOptions) -> Result<MeshGrid, SceneError> {
        let grid_error = |source: GridError| SceneError::Grid {
            file: name.to_string(),
            source,
        };
        let mut notes = Vec::new();
        let mut triangles: Vec<[Vec3; 3]> = Vec::new();
        let mut sources = Vec::new();
        let mut polygons = Vec::new();
        let mut polygon_faces = Vec::new();
        if mesh.primitives() == Primitives::Polygons {
            let mut fallbacks = 0usize;
            for (f, face) in mesh.faces().enumerate() {
                if face.vertices.len() > 3 {
                    let corners = mesh.face_positions(f).unwrap_or_default();
                    match Polygon::new(polygons.len(), corners) {
                        Ok(p) => {
                            polygons.push(p);
                            polygon_faces.push(f as u32);
                            continue;
                        }
                        Err(_) => fallbacks += 1,
                    }
                }
                for t in face.triangles() {
                    triangles.push(mesh.triangle_positions(t as usize));
                    sources.push(Source::Triangle(t));
                }
            }
            if fallbacks > 0 {
                notes.push(format!(
                    "{fallbacks} face(s) are not planar enough to be polygons; their fan triangles are used"
                ));
            }
        } else {
            triangles = mesh.triangle_soup();
            sources = (0..triangles.len() as u32).map(Source::Triangle).collect();
        }
        sources.extend(polygon_faces.iter().map(|&f| Source::Face(f)));

        let stats = mesh.stats();
        let bounds = grid_bounds(&triangles, &polygons).unwrap_or_else(empty_bounds);
        let geometry = Geometry::new(
            stats.count,
            stats.mean_area,
            stats.mean_circumference,
            &bounds,
        );
        let mut choice = choose_resolution(
            options.resolution,
            &geometry,
            bounds,
            options.layout,
            options.memory_budget,
            &options.model,
        )
        .map_err(grid_error)?;
        if let Some(wanted) = choice.reduced_from {
            notes.push(format!(
                "the resolution wanted ({wanted} voxels) would exceed the memory budget of {} bytes; using {:?}",
                options.memory_budget,
                choice.spec.resolution()
            ));
        }
        let build = BuildOptions {
            layout: options.layout,
            memory_budget: options.memory_budget,
        };
        let grid = loop {
            match build_grid(triangles.clone(), polygons.clone(), choice.spec, &build) {
                Ok(grid) => break grid,
                Err(GridError::OverBudget { needed, limit }) if choice.spec.voxel_count() > 1 => {
                    let spec = coarser(&choice.spec).map_err(grid_error)?;
                    notes.push(format!(
                        "the grid {:?} needs at least {needed} bytes, over the budget of {limit}; retrying with {:?}",
                        choice.spec.resolution(),
                        spec.resolution()
                    ));
                    choice.spec = spec;
                    choice.n = (spec.voxel_count() as f64).cbrt();
                }
                Err(e) => return Err(grid_error(e)),
            }
        };
        Ok(MeshGrid {
            grid,
            choice,
            notes,
            sources,
        })
    }

    /// The protocol triangle number of a hit (for polygon hits, the fan
    /// triangle of the face holding the hit point).
    pub fn protocol_triangle(&self, mesh: &Mesh, hit: &Hit, point: Vec3) -> u32 {
        match self.sources.get(hit.primitive as usize) {
            Some(Source::Triangle(t)) => *t,
            Some(Source::Face(f)) => mesh.fan_triangle_at(*f as usize, point).unwrap_or(u32::MAX),
            None => u32::MAX,
        }
    }

    /// The mesh triangle a grid primitive is, when it is one (for materials
    /// and normals); `None` for a polygon.
    pub fn mesh_triangle(&self, primitive: u32) -> Option<u32> {
        match self.sources.get(primitive as usize)? {
            Source::Triangle(t) => Some(*t),
            Source::Face(_) => None,
        }
    }

    /// The mesh face a grid polygon is; `None` for a triangle.
    pub fn mesh_face(&self, primitive: u32) -> Option<u32> {
        match self.sources.get(primitive as usize)? {
            Source::Face(f) => Some(*f),
            Source::Triangle(_) => None,
        }
    }
}
