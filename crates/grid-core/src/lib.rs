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
//! | next-cell calculation: dx, dy, dz, ∂x, ∂y, ∂z, p, px, py, pz | `traverse` (`NextCell`, the loop), `fixed` ([`FRACTION_BITS`]) |
//! | termination by sx, sy, sz; one loop copy per exit axis | `traverse` |
//! | initialization: ⌊x⌋+1−x, ∂ = q/c | `traverse` (`NextCell::new`) |
//! | the bit table | `bits` |
//! | the hash table (and a dense alternative) | `hash`, [`Layout`], `uniform` (the structure) |
//! | each voxel's list of objects | [`VoxelLists`], `refs` (as traced) |
//! | intersection calculations: the voxel's list, the nearest hit | `query` (`Nearest`, `Occluded`) |
//! | ray signatures | `mailbox` (the records), [`Scratch`] (one per thread) |
//! | polygons: plane once per ray, only the edges crossing the voxel | [`Polygon`] |
//! | the operation counts of §III | `Stats`, `Grid::closest_hit_counted` (feature `stats`) |
//! | (beyond the paper) the packets' lane-test SIMD width, 4 or 8 (AVX2) chosen at run time | `simd` ([`Lanes`]), `wide` |
//!
//! Triangles use the watertight test of Woop, Benthin and Wald (2013), so
//! rays through shared edges and vertices of a closed mesh never slip through.
//!
//! The lists themselves are computed by a builder (the `grid-build` crate)
//! and handed over as [`VoxelLists`], with the caller's number of each
//! primitive ([`Grid::with_ids`]: a [`Hit`] names the caller's primitive,
//! whatever order the grid stores them in); [`Grid::to_bytes`] and
//! [`Grid::from_bytes`] move a built grid to a device,
//! which can also trace the bytes where they lie, in flash, with no copy and
//! no heap ([`GridView::in_place`], [`ScratchView::with_buffer`]).
//!
//! Module map beyond the paper's mechanisms: `grid` (the [`Grid`] type and
//! its queries), `lists` and `refs` (the lists as built and as traced),
//! `uniform` (the structure: bit table, voxel table, walk), `nested` (the
//! adaptive grid) and `child` (its child grids, for a top voxel whose
//! primitives fill a small part of it), `query` (what a
//! query does with each voxel), `diagnostic` ([`Grid::walk`]), `validate`
//! ([`Grid::validate`]), `bytes` (the serialised form), `overlap` (the
//! exact triangle/box test the builder and `validate` share).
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
//! let lists = VoxelLists::new(vec![0], vec![0, 1], vec![0])?;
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
mod child;
mod diagnostic;
mod error;
mod exact;
mod fixed;
mod grid;
mod hash;
mod lists;
mod mailbox;
mod nested;
mod overlap;
mod packet;
mod packet_lanes;
mod packet_order;
mod polygon;
mod query;
mod ray;
mod refs;
mod scratch;
mod simd;
mod spec;
mod stats;
mod traverse;
mod triangle;
mod uniform;
mod validate;
#[cfg(target_arch = "x86_64")]
mod wide;

pub use bytes::DEFAULT_LOAD_LIMIT;
pub use child::{MAX_CHILD_DEPTH, MAX_CHILD_VOXELS, NestedChild, child_bounds};
pub use diagnostic::VoxelVisit;
pub use error::GridError;
pub use fixed::{FRACTION_BITS, WALK_RESOLUTION};
pub use grid::{Grid, GridView, MemoryBytes, Structure};
pub use lists::{Layout, NestedLists, VoxelLists};
pub use mailbox::SignatureRecord;
pub use overlap::triangle_box_overlap;
pub use packet::PACKET_RAYS;
pub use packet_order::{morton3, packet_key};
pub use polygon::Polygon;
pub use query::Hit;
pub use ray::Ray;
pub use scratch::{Scratch, ScratchView};
pub use simd::Lanes;
pub use spec::{
    Aabb, GridSpec, MAX_AXIS_RESOLUTION, MAX_SUBDIVISION_LOG2, MAX_VOXELS, OVERLAP_MARGIN, SubGrid,
};
#[cfg(feature = "stats")]
pub use stats::Stats;
pub use traverse::F32_SETUP_LIMIT;
pub use triangle::{intersect_triangle, is_degenerate as triangle_is_degenerate};
