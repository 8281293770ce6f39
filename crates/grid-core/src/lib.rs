//! # grid-core
//!
//! The uniform-grid ray tracing algorithm of J. G. Cleary and G. Wyvill,
//! "Analysis of an algorithm for fast ray tracing using uniform space
//! subdivision" (The Visual Computer, 1988), section II, in `no_std` Rust
//! (with `alloc`). It builds for `thumbv7em-none-eabihf` and
//! `wasm32-unknown-unknown` as well as for hosts.
//!
//! Where each mechanism of the paper lives:
//!
//! | paper, §II | here |
//! |---|---|
//! | voxels, n×n×n (here nx×ny×nz) | [`GridSpec`] |
//! | next-cell calculation: dx, dy, dz, ∂x, ∂y, ∂z, p, px, py, pz | `traverse` (the loop), `fixed` ([`FRACTION_BITS`]) |
//! | termination by sx, sy, sz; one loop copy per exit axis | `traverse` |
//! | initialization: ⌊x⌋+1−x, ∂ = q/c | `traverse::Walk::new` |
//! | the bit table | `bits` |
//! | the hash table (and a dense alternative) | `hash`, [`Layout`] |
//! | ray signatures | [`Mailbox`], [`Scratch`] |
//! | polygons: plane once per ray, only the edges crossing the voxel | [`Polygon`] |
//! | the operation counts of §III | `Stats`, `Grid::closest_hit_counted` (feature `stats`) |
//!
//! Triangles use the watertight test of Woop, Benthin and Wald (2013), so
//! rays through shared edges and vertices of a closed mesh never slip through.
//!
//! The lists themselves are computed by a builder (the `scene` crate's
//! `build` module) and handed over as [`VoxelLists`]; [`Grid::to_bytes`] and
//! [`Grid::from_bytes`] move a built grid to a device.
//!
//! ```
//! use core::ops::ControlFlow;
//! use grid_core::{Aabb, Grid, GridSpec, Layout, Ray, Scratch, VoxelLists};
//! use glam::Vec3;
//!
//! // One small triangle in the plane z = 0.25 of a 2×2×2 grid over the unit
//! // cube: it lies in voxel (0, 0, 0) only, whose linear index is 0.
//! let triangle = [Vec3::new(0.1, 0.1, 0.25), Vec3::new(0.4, 0.1, 0.25), Vec3::new(0.1, 0.4, 0.25)];
//! let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE)?, 2)?;
//! let lists = VoxelLists { cells: vec![0], offsets: vec![0, 1], refs: vec![0] };
//! let grid = Grid::new(spec, vec![triangle], vec![], lists, Layout::Hashed)?;
//! grid.validate()?;
//!
//! let mut scratch = Scratch::new();
//! let ray = Ray::from_origin(Vec3::new(0.25, 0.25, -1.0), Vec3::Z)?;
//! let hit = grid.closest_hit(&ray, &mut scratch).expect("the ray hits the triangle");
//! assert!((hit.t - 1.25).abs() < 1e-6);
//! assert!(grid.any_hit(&ray, &mut scratch));
//!
//! let mut visited = 0;
//! grid.walk(&ray, |_| { visited += 1; ControlFlow::Continue(()) });
//! assert_eq!(visited, 2);
//! # Ok::<(), grid_core::GridError>(())
//! ```

#![no_std]
#![cfg_attr(test, allow(clippy::unwrap_used))]

extern crate alloc;

mod bits;
mod bytes;
mod error;
mod fixed;
mod grid;
mod hash;
mod mailbox;
mod overlap;
mod polygon;
mod ray;
mod scratch;
mod spec;
mod stats;
mod traverse;
mod triangle;

pub use bytes::DEFAULT_LOAD_LIMIT;
pub use error::GridError;
pub use fixed::{FRACTION_BITS, WALK_RESOLUTION};
pub use grid::{Grid, Hit, Layout, MemoryBytes, VoxelLists, VoxelVisit};
pub use mailbox::Mailbox;
pub use overlap::triangle_box_overlap;
pub use polygon::Polygon;
pub use ray::Ray;
pub use scratch::Scratch;
pub use spec::{Aabb, GridSpec, MAX_AXIS_RESOLUTION, MAX_VOXELS, OVERLAP_MARGIN};
#[cfg(feature = "stats")]
pub use stats::Stats;
pub use triangle::{intersect_triangle, is_degenerate as triangle_is_degenerate};
