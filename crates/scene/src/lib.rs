//! # scene
//!
//! Everything between a model file and a traceable grid: OBJ/MTL loading
//! (`obj`, `mesh`, `material`), building grids from primitives (`build`),
//! the paper's cost model for choosing the resolution (`cost`), and what a
//! renderer needs besides: cameras (`camera`) and point lights (`light`).
//! Depends on `grid-core`; never on egui, image or clap.
//!
//! OBJ and MTL text is read by our own single-pass parser rather than by
//! tobj: tobj 4.0.5 panics on valid MTL (`Kd 0.5`), reports errors without
//! line numbers, turns `l` lines into triangles (breaking the benchmark
//! protocol's numbering) and is about three times slower on the dragon. tobj
//! stays as the reference our parser is tested against.
//!
//! ```
//! use glam::Vec3;
//! use grid_core::{GridSpec, Ray, Scratch};
//! use scene::{BuildOptions, build_grid, grid_bounds};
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
mod camera;
mod cost;
mod default_scene;
mod error;
mod light;
mod material;
mod mesh;
mod obj;
mod order;
mod prepare;
mod synth;

pub use build::{
    BOUNDS_PADDING, BuildObserver, BuildOptions, BuildPhase, BuildProgress, DEFAULT_MEMORY_BUDGET,
    build_grid, build_grid_with_progress, empty_bounds, grid_bounds,
};
pub use camera::{Camera, CameraError, DEFAULT_VFOV_DEG};
pub use cost::{CostModel, Geometry, Resolution, ResolutionChoice, build_bytes, choose_resolution};
pub use default_scene::{DEFAULT_SCENE_NAME, default_camera, default_scene};
pub use error::{IndexKind, LoadWarning, ParseErrorKind, SceneError};
pub use light::{PointLight, default_light, lights_from_emitters};
pub use material::{DEFAULT_DIFFUSE, DEFAULT_SHININESS, Material};
pub use mesh::{Face, Mesh, Primitives, SceneStats};
pub use obj::{LoadOptions, load_obj, load_obj_bytes};
pub use prepare::{GridOptions, MeshGrid};
pub use synth::{
    BEAM_DIRECTION, DOT_SIDE, SQUARE_SIDE_AT_MATCH, SQUARES_MATCH_N, SplitMix64, SynthScene,
    WEB_ASPECT, parallel_rays, random_rays, scaled_side, unit_cube, unit_cube_chord,
};
