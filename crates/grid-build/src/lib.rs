//! # grid-build
//!
//! Building the grids `grid-core` traces, kept apart from the traversal as
//! Embree keeps its builders apart from its kernels: the core stays
//! `no_std` and small, and the builder may use threads (rayon) and the
//! standard library.
//!
//! | module | what |
//! |---|---|
//! | `build` | [`build_grid`]: the paper's "each voxel has a list of the objects which intersect with it", by exact overlap tests in two parallel passes, within a memory budget, with progress and cancellation |
//! | `nested` | the nested grid: the uniform builder's lists for the top level, then each non-empty top voxel's sub-voxels listed by the same exact tests |
//! | `subdivision` | how finely the nested grid cuts each top voxel: the cost model's (10) applied to the voxel alone ([`SubdivisionRule`], [`NestedOptions`]) |
//! | `cells` | which cells a primitive is listed in: a uniform grid's voxels, or one top voxel's sub-voxels |
//! | `calibration` | [`Calibration`]: the unit costs measured on a machine, read from (and written as) `calibration.csv` |
//! | `order` | [`morton_order`]: the order triangles are stored in (locality) |
//! | `cost` | the paper's cost model, the one implementation of its equations (5a), (6)–(8), (10), (13), (15) and (16) that `auto` and the analysis share, and its forms in a sheet or on a line from the augmented areas (1)–(3) ([`Geometry::fitted`]); [`choose_resolution`] by (10) and (13) |
//!
//! ```
//! use glam::Vec3;
//! use grid_core::{GridSpec, Ray, Scratch};
//! use grid_build::{BuildOptions, build_grid, grid_bounds};
//!
//! let triangles = vec![[Vec3::ZERO, Vec3::X, Vec3::Y], [Vec3::Z, Vec3::X + Vec3::Z, Vec3::Y + Vec3::Z]];
//! let bounds = grid_bounds(&triangles, &[]).expect("non-empty scene");
//! let spec = GridSpec::cubic(bounds, 64)?;
//! let grid = build_grid(triangles, vec![], spec, &BuildOptions::default())?;
//! grid.validate()?;
//! let hit = grid.closest_hit(&Ray::from_origin(Vec3::new(0.2, 0.2, 2.0), -Vec3::Z)?, &mut Scratch::new());
//! assert_eq!(hit.map(|h| h.primitive), Some(1));
//! # Ok::<(), grid_core::GridError>(())
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod build;
mod calibration;
mod cells;
mod cost;
mod nested;
mod order;
mod subdivision;

pub use build::{
    BOUNDS_PADDING, BuildError, BuildObserver, BuildOptions, BuildPhase, BuildProgress,
    DEFAULT_MEMORY_BUDGET, build_grid, build_grid_with_progress, empty_bounds, grid_bounds,
};
pub use calibration::{CALIBRATION_HEADER, Calibration, CalibrationError};
pub use cost::{
    CostModel, Dimensions, Geometry, OperationCounts, RayStarts, Resolution, ResolutionChoice,
    SpaceTerms, build_bytes, choose_resolution, grid_of, mean_ray_length, miss_probability,
    objects_crossed, ray_overhead,
};
pub use order::morton_order;
pub use subdivision::{NestedOptions, SubdivisionRule, nested_top};
