//! # scene
//!
//! Everything between a model file and a traceable grid: OBJ/MTL loading
//! (`obj` reads OBJ, `mtl` MTL, both on the `lexer` below them; `bundle`
//! finds the OBJ and its MTL files among files held in memory; `mesh` and
//! `material` are what they produce; `mesh_bytes` writes a loaded mesh as
//! bytes and reads it back, checked, for the web page's build worker), the
//! step from a loaded mesh to a grid at the
//! resolution the cost model picks (`prepare`, which calls `grid-build`),
//! and what a renderer needs besides: cameras (`camera`, and `camera_args`
//! for the `--eye`/`--target`/`--up`/`--fov` flags both apps take) and
//! point lights (`light`). Depends on `grid-core` and `grid-build`; never on egui, image
//! or clap.
//!
//! OBJ and MTL text is read by our own single-pass parser rather than by
//! tobj: tobj 4.0.5 panics on valid MTL (`Kd 0.5`), reports errors without
//! line numbers, turns `l` lines into triangles (breaking the benchmark
//! protocol's numbering) and is about three times slower on the dragon. tobj
//! stays as the reference our parser is tested against.
//!
//! ```
//! use glam::Vec3;
//! use grid_core::{Ray, Scratch};
//! use scene::{GridOptions, Mesh, MeshGrid};
//!
//! // Two triangles, one above the other; auto resolution, hashed table.
//! let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z, Vec3::X + Vec3::Z, Vec3::Y + Vec3::Z];
//! let mesh = Mesh::from_triangles(positions, vec![[0, 1, 2], [3, 4, 5]])?;
//! let built = MeshGrid::build(&mesh, "two.obj", &GridOptions::default())?;
//! let ray = Ray::from_origin(Vec3::new(0.2, 0.2, 2.0), -Vec3::Z)?;
//! let hit = built.grid.closest_hit(&ray, &mut Scratch::new());
//! assert_eq!(hit.map(|h| h.primitive), Some(1));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod batch;
mod bundle;
mod camera;
mod camera_args;
mod default_scene;
mod error;
mod lexer;
mod light;
mod material;
mod mesh;
mod mesh_bytes;
mod mtl;
mod obj;
mod prepare;

#[cfg(not(target_arch = "wasm32"))]
pub use batch::BatchTracer;
pub use batch::coherent_order;
pub use bundle::{bundle_obj, load_obj_bundle};
pub use camera::{Camera, CameraError, DEFAULT_VFOV_DEG};
pub use camera_args::{CameraArgs, parse_fov, parse_vec3};
pub use default_scene::{DEFAULT_SCENE_NAME, default_camera, default_scene};
pub use error::{IndexKind, LoadWarning, ParseErrorKind, SceneError};
pub use light::{HEADLIGHT_EXPOSURE, PointLight, default_light, lights_from_emitters};
pub use material::{DEFAULT_DIFFUSE, DEFAULT_SHININESS, Material};
pub use mesh::{Face, Mesh, MeshPrimitive, Primitives, SceneStats};
pub use obj::{LoadOptions, load_obj, load_obj_bytes};
pub use prepare::{
    GridOptions, MeshGrid, NESTED_FROM_PRIMITIVES, StructureChoice, default_structure,
};
