//! From a loaded [`Mesh`] to a traceable grid: which primitives go in, at
//! what resolution, within what memory — the step both apps share.
//!
//! - Triangle mode: a hit's primitive number is the triangle's number in
//!   the benchmark protocol, degenerate ones included (never listed, never
//!   hit). The grid stores the triangles in its own order and reports the
//!   caller's numbers (grid-core's `Grid::with_ids`), so nothing here
//!   translates.
//! - Polygon mode (the paper's polygon path): every face with more than
//!   three corners becomes a [`Polygon`], numbered [`Mesh::polygon_number`];
//!   a face that is not planar enough for that keeps its fan triangles
//!   instead, with their protocol numbers, and the fallback is reported.
//!   [`Mesh::protocol_triangle`] names the fan triangle a polygon hit lies on.
//! - The resolution comes from [`choose_resolution`]; if the build then
//!   finds more references than predicted and would exceed the budget, it
//!   is retried with half the voxels until it fits, so an adversarial scene
//!   gives a coarse grid, never an out-of-memory abort.
//! - Progress ([`MeshGrid::build_with_progress`]): the builder's reports,
//!   with a retry's reports squeezed into what is left of the bar after the
//!   refused attempt, so `done` still never decreases and ends at 1.

use std::fmt;
use std::ops::ControlFlow;
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::PoisonError;

use glam::Vec3;
use grid_core::{Grid, GridError, GridSpec, Layout, Polygon, Structure};

use crate::error::SceneError;
use crate::mesh::{Mesh, Primitives};
use grid_build::{
    BuildError, BuildObserver, BuildOptions, BuildProgress, DEFAULT_MEMORY_BUDGET,
    build_grid_with_progress, empty_bounds, grid_bounds,
};
use grid_build::{
    CostModel, Geometry, NestedOptions, Resolution, ResolutionChoice, choose_resolution,
};

/// How to turn a mesh into a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridOptions {
    /// The paper's uniform grid, or a nested grid (a coarse top level whose
    /// voxels the cost model cuts into sub-grids).
    pub structure: Structure,
    /// `auto`, n or nx,ny,nz (a nested grid's top level).
    pub resolution: Resolution,
    /// Hashed (the paper's) or dense voxel table.
    pub layout: Layout,
    /// Largest number of bytes the build may use.
    pub memory_budget: u64,
    /// Unit costs for `auto` (and a nested grid's sub-grids).
    pub model: CostModel,
    /// How a nested grid is shaped.
    pub nested: NestedOptions,
}

impl Default for GridOptions {
    fn default() -> Self {
        GridOptions {
            structure: Structure::Uniform,
            resolution: Resolution::Auto,
            layout: Layout::Hashed,
            memory_budget: DEFAULT_MEMORY_BUDGET,
            model: CostModel::MEASURED,
            nested: NestedOptions::default(),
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

/// A mesh's grid, with what the resolution choice predicted and said. A
/// hit's [`grid_core::Hit::primitive`] is a number of the mesh
/// ([`Mesh::primitive`] says what it names).
pub struct MeshGrid {
    /// The grid.
    pub grid: Grid,
    /// The resolution chosen and the cost model's predictions for it.
    pub choice: ResolutionChoice,
    /// What the user should know: reduced resolutions, polygon fallbacks.
    pub notes: Vec<String>,
}

/// Scenes of at least this many primitives get a nested grid by default,
/// smaller ones the paper's uniform grid. Measured (callgrind instruction
/// counts of the shared ray sets, docs/benchmarks.md): the nested grid
/// traced the bunny (69k triangles), Sponza (66k), the conference room
/// (331k) and the dragon (871k) in 0.52–0.90 of the uniform grid's
/// instructions on primary, bounce and shadow rays alike, and the teapot
/// (1k), the low-resolution bunny (4k) and the Cornell box with water (7k)
/// in 1.02–1.20 of them: in a small scene a top voxel seldom lists enough
/// triangles to pay for a sub-walk.
pub const NESTED_FROM_PRIMITIVES: usize = 32_768;

/// The structure a scene of `primitives` primitives gets when the user
/// does not choose one ([`NESTED_FROM_PRIMITIVES`]).
pub fn default_structure(primitives: usize) -> Structure {
    if primitives >= NESTED_FROM_PRIMITIVES {
        Structure::Nested
    } else {
        Structure::Uniform
    }
}

/// The structure asked for on a command line (`--structure`, the same in
/// `gridtrace` and the viewer): `auto` is [`default_structure`] for the
/// scene's primitive count, `uniform` the paper's grid, `nested` the
/// nested grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StructureChoice {
    /// [`default_structure`] of the scene's primitive count.
    #[default]
    Auto,
    /// Always [`Structure::Uniform`].
    Uniform,
    /// Always [`Structure::Nested`].
    Nested,
}

impl StructureChoice {
    /// The structure for a scene of `primitives` primitives.
    pub fn resolve(self, primitives: usize) -> Structure {
        match self {
            StructureChoice::Auto => default_structure(primitives),
            StructureChoice::Uniform => Structure::Uniform,
            StructureChoice::Nested => Structure::Nested,
        }
    }

    /// The word the command line takes for it.
    pub fn name(self) -> &'static str {
        match self {
            StructureChoice::Auto => "auto",
            StructureChoice::Uniform => "uniform",
            StructureChoice::Nested => "nested",
        }
    }
}

impl FromStr for StructureChoice {
    type Err = String;

    /// `auto`, `uniform` or `nested` (any case).
    fn from_str(s: &str) -> Result<StructureChoice, String> {
        [
            StructureChoice::Auto,
            StructureChoice::Uniform,
            StructureChoice::Nested,
        ]
        .into_iter()
        .find(|c| s.trim().eq_ignore_ascii_case(c.name()))
        .ok_or_else(|| format!("bad structure {s:?}: expected auto, uniform or nested"))
    }
}

impl fmt::Display for StructureChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl MeshGrid {
    /// Builds the grid for `mesh` (triangles or polygons, as it was loaded).
    /// `name` is the scene's file name, for errors.
    ///
    /// # Errors
    /// [`SceneError::Grid`] when no grid fits the memory budget (or
    /// grid-core refuses the primitives).
    pub fn build(mesh: &Mesh, name: &str, options: &GridOptions) -> Result<MeshGrid, SceneError> {
        MeshGrid::build_with_progress(mesh, name, options, &|_| ControlFlow::Continue(()))
    }

    /// [`MeshGrid::build`], telling `observer` how far it has got (see
    /// [`build_grid_with_progress`]). A
    /// retry at a coarser resolution after a budget refusal continues the
    /// bar from where the refused attempt left it, with `attempt` counting
    /// up; `done` never decreases and is 1 exactly once, at the end. The
    /// grid is the one [`MeshGrid::build`] builds.
    ///
    /// # Errors
    /// [`SceneError::Cancelled`] if the observer returned
    /// `ControlFlow::Break` (for a build that has been superseded);
    /// otherwise as [`MeshGrid::build`].
    pub fn build_with_progress(
        mesh: &Mesh,
        name: &str,
        options: &GridOptions,
        observer: BuildObserver<'_>,
    ) -> Result<MeshGrid, SceneError> {
        let grid_error = |source: GridError| SceneError::Grid {
            file: name.to_string(),
            source,
        };
        let mut notes = Vec::new();
        let mut triangles: Vec<[Vec3; 3]> = Vec::new();
        // The mesh's number of each triangle and polygon given to the
        // builder, in that order (polygon mode only).
        let mut numbers = Vec::new();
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
                    numbers.push(t);
                }
            }
            if fallbacks > 0 {
                notes.push(format!(
                    "{fallbacks} face(s) are not planar enough to be polygons; their fan triangles are used"
                ));
            }
            numbers.extend(polygon_faces.iter().map(|&f| mesh.polygon_number(f)));
        } else {
            // The builder numbers triangles as given: the protocol's numbers.
            triangles = mesh.triangle_soup();
        }

        let stats = mesh.stats();
        let bounds = grid_bounds(&triangles, &polygons).unwrap_or_else(empty_bounds);
        let geometry = Geometry::fitted(
            &options.model,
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
        if options.structure == Structure::Nested && options.resolution == Resolution::Auto {
            // The top level of a nested grid is coarser than the uniform
            // optimum; the cost model then cuts each of its voxels.
            choice.spec = grid_build::nested_top(
                &choice.spec,
                stats.count,
                geometry.dimensions,
                &options.nested,
            )
            .map_err(grid_error)?;
            choice.n = geometry.dimensions.n_of(choice.spec.voxel_count() as f64);
        }
        let build = BuildOptions {
            structure: options.structure,
            layout: options.layout,
            memory_budget: options.memory_budget,
            model: options.model,
            nested: options.nested,
        };
        if let Some(wanted) = choice.reduced_from {
            notes.push(format!(
                "the resolution wanted ({wanted} voxels) would exceed the memory budget of {} bytes; using {:?}",
                options.memory_budget,
                choice.spec.resolution()
            ));
        }
        // Where the bar stands: a retry maps its own 0..1 onto what is left.
        let reached = Mutex::new(0.0f32);
        let mut attempt = 1u32;
        let grid = loop {
            let base = *reached.lock().unwrap_or_else(PoisonError::into_inner);
            let remapped = |p: BuildProgress| {
                let done = if p.done >= 1.0 {
                    1.0
                } else {
                    (base + (1.0 - base) * p.done).min(1.0_f32.next_down())
                };
                *reached.lock().unwrap_or_else(PoisonError::into_inner) = done;
                observer(BuildProgress { done, attempt, ..p })
            };
            match build_grid_with_progress(
                triangles.clone(),
                polygons.clone(),
                choice.spec,
                &build,
                &remapped,
            ) {
                Ok(grid) => break grid,
                Err(BuildError::Cancelled) => {
                    return Err(SceneError::Cancelled {
                        file: name.to_string(),
                    });
                }
                Err(BuildError::Grid(GridError::OverBudget { needed, limit }))
                    if choice.spec.voxel_count() > 1 =>
                {
                    attempt += 1;
                    let spec = coarser(&choice.spec).map_err(grid_error)?;
                    notes.push(format!(
                        "the grid {:?} needs at least {needed} bytes, over the budget of {limit}; retrying with {:?}",
                        choice.spec.resolution(),
                        spec.resolution()
                    ));
                    choice.spec = spec;
                    choice.n = (spec.voxel_count() as f64).cbrt();
                }
                Err(BuildError::Grid(e)) => return Err(grid_error(e)),
            }
        };
        // In polygon mode the builder numbered its own list; the mesh's
        // numbers replace them.
        let grid = if numbers.is_empty() {
            grid
        } else {
            grid.renumbered(|i| numbers[i as usize])
        };
        Ok(MeshGrid {
            grid,
            choice,
            notes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::MeshPrimitive;
    use crate::obj::LoadOptions;
    use grid_build::BuildPhase;

    #[test]
    fn structure_choices_parse_print_and_resolve() {
        for c in [
            StructureChoice::Auto,
            StructureChoice::Uniform,
            StructureChoice::Nested,
        ] {
            assert_eq!(c.to_string().parse::<StructureChoice>(), Ok(c));
        }
        assert_eq!(" Nested".parse(), Ok(StructureChoice::Nested));
        let bad = "grid".parse::<StructureChoice>().unwrap_err();
        assert!(bad.contains("\"grid\"") && bad.contains("uniform"), "{bad}");
        let big = NESTED_FROM_PRIMITIVES;
        assert_eq!(StructureChoice::Auto.resolve(big), Structure::Nested);
        assert_eq!(StructureChoice::Auto.resolve(big - 1), Structure::Uniform);
        assert_eq!(StructureChoice::Uniform.resolve(big), Structure::Uniform);
        assert_eq!(StructureChoice::Nested.resolve(1), Structure::Nested);
    }

    /// Builds with an observer that records every report.
    fn observed(
        mesh: &Mesh,
        options: &GridOptions,
    ) -> (Result<MeshGrid, SceneError>, Vec<BuildProgress>) {
        let seen = Mutex::new(Vec::new());
        let result = MeshGrid::build_with_progress(mesh, "test", options, &|p| {
            seen.lock().unwrap().push(p);
            ControlFlow::Continue(())
        });
        (result, seen.into_inner().unwrap())
    }

    fn assert_monotone_to_one(reports: &[BuildProgress]) {
        for w in reports.windows(2) {
            assert!(w[0].done <= w[1].done, "done went back: {w:?}");
            assert!(w[0].attempt <= w[1].attempt, "{w:?}");
        }
        let last = reports.last().unwrap();
        assert_eq!((last.phase, last.done), (BuildPhase::Done, 1.0));
        assert_eq!(reports.iter().filter(|r| r.done >= 1.0).count(), 1);
    }

    /// The grid stores the triangles in its own (Morton) order, but every
    /// stored primitive's number names the mesh triangle (same vertices)
    /// or polygon face it is, each exactly once.
    #[test]
    fn grid_primitives_carry_the_mesh_numbers() {
        for primitives in [LoadOptions::TRIANGLES, LoadOptions::POLYGONS] {
            let mesh = crate::default_scene(&primitives).unwrap();
            let built = MeshGrid::build(&mesh, "test", &GridOptions::default()).unwrap();
            let grid = &built.grid;
            let mut seen = vec![false; mesh.triangle_count() + mesh.face_count()];
            let mut stored_in_order = true;
            for (i, t) in grid.triangles().iter().enumerate() {
                let number = grid.primitive_id(i as u32);
                stored_in_order &= number == i as u32;
                let Some(MeshPrimitive::Triangle(m)) = mesh.primitive(number) else {
                    panic!("stored triangle {i} has number {number}, not a triangle's");
                };
                assert_eq!(*t, mesh.triangle_positions(m as usize), "primitive {i}");
                assert!(!std::mem::replace(&mut seen[number as usize], true));
            }
            let first_polygon = grid.triangles().len() as u32;
            for (k, polygon) in grid.polygons().iter().enumerate() {
                let number = grid.primitive_id(first_polygon + k as u32);
                let Some(MeshPrimitive::Face(f)) = mesh.primitive(number) else {
                    panic!("stored polygon {k} has number {number}, not a face's");
                };
                assert_eq!(
                    polygon.vertices(),
                    &mesh.face_positions(f as usize).unwrap()[..]
                );
                assert!(!std::mem::replace(&mut seen[number as usize], true));
            }
            if primitives == LoadOptions::TRIANGLES {
                assert!(seen.iter().take(mesh.triangle_count()).all(|&s| s));
                // The order is not the file's (the test would prove little).
                assert!(!stored_in_order);
            }
        }
    }

    #[test]
    fn progress_builds_the_same_mesh_grid() {
        for primitives in [LoadOptions::TRIANGLES, LoadOptions::POLYGONS] {
            let mesh = crate::default_scene(&primitives).unwrap();
            for resolution in [Resolution::Auto, Resolution::Cubic(7)] {
                let options = GridOptions {
                    resolution,
                    ..GridOptions::default()
                };
                let (built, reports) = observed(&mesh, &options);
                let built = built.unwrap();
                assert_monotone_to_one(&reports);
                let plain = MeshGrid::build(&mesh, "test", &options).unwrap();
                assert_eq!(built.grid.to_bytes(), plain.grid.to_bytes());
                assert_eq!(built.choice, plain.choice);
                assert_eq!(built.notes, plain.notes);
            }
        }
    }

    #[test]
    fn a_budget_retry_continues_the_bar() {
        // Slivers along the box's main diagonal, which passes through a
        // corner of every diagonal voxel and so touches six voxels more at
        // each: the builder lists about three times the references the
        // cost model's (5a) predicts from their circumference.
        // With four chunks of primitives, a budget a little short of the
        // first grid's needs and one thread (so the chunks run in order),
        // most of the counting is done when it is refused.
        let positions = vec![Vec3::ZERO, Vec3::ONE, Vec3::new(1.0, 1.0, 0.999)];
        let mesh = Mesh::from_triangles(positions, vec![[0, 1, 2]; 8000]).unwrap();
        let options = GridOptions {
            memory_budget: 24 << 20,
            resolution: Resolution::Cubic(16),
            ..GridOptions::default()
        };
        let one_thread = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let (built, reports) = one_thread.install(|| observed(&mesh, &options));
        let built = built.unwrap();
        assert_monotone_to_one(&reports);
        let attempts = reports.last().unwrap().attempt;
        assert!(attempts > 1, "no retry: {:?}", built.notes);
        assert!(built.notes.iter().any(|n| n.contains("retrying")));
        let plain = MeshGrid::build(&mesh, "test", &options).unwrap();
        assert_eq!(built.grid.to_bytes(), plain.grid.to_bytes());
        // Each attempt starts where the one before was refused.
        for a in 2..=attempts {
            let first = reports.iter().position(|r| r.attempt == a).unwrap();
            assert_eq!(reports[first].done, reports[first - 1].done);
            assert_eq!(reports[first].phase, BuildPhase::Counting);
        }
        let second = reports.iter().position(|r| r.attempt == 2).unwrap();
        assert!(reports[second].done > 0.0, "the retry restarted the bar");
    }

    #[test]
    fn a_stopped_build_is_cancelled() {
        let mesh = crate::default_scene(&LoadOptions::TRIANGLES).unwrap();
        let result = MeshGrid::build_with_progress(&mesh, "test", &GridOptions::default(), &|p| {
            if p.phase >= BuildPhase::Filling {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        assert!(matches!(result, Err(SceneError::Cancelled { .. })));
    }
}
