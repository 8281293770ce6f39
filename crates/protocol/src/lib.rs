//! # protocol
//!
//! The benchmark protocol of `shared/bench/PROTOCOL.md`, in one place for
//! the command line, the tests, the benches and the analysis: the one
//! reader and writer of ray files (`rays`) and hit files (`hits`), the
//! agreement rule two tracers' hits are compared by, the shared scenes and
//! their ray sets (`shared`) with the camera and light those were made from
//! (`view`, their `meta.json`), the teapot-in-a-stadium scale scene built
//! around the shared teapot (`stadium`), and SplitMix64, the deterministic
//! generator the benchmark's rays and the tests' scenes are drawn from
//! (`rng`).
//!
//! ```
//! use std::path::Path;
//! use glam::Vec3;
//! use grid_core::Ray;
//! use protocol::{HitRecord, agree, rays_from_bytes, rays_to_bytes};
//!
//! let rays = vec![Ray::from_origin(Vec3::ZERO, Vec3::Z)?];
//! let bytes = rays_to_bytes(&rays);
//! assert_eq!(rays_from_bytes(&bytes, Path::new("one.rays"))?, rays);
//! // Truncated by a byte: an error naming the file and its length.
//! let e = rays_from_bytes(&bytes[..31], Path::new("one.rays")).unwrap_err();
//! assert_eq!(e.to_string(), "one.rays: 31 bytes is not a whole number of 32-byte rays");
//! assert!(agree(HitRecord::hit(7, 2.0), HitRecord::hit(8, 2.0001)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod error;
mod hits;
mod io;
mod rays;
mod rng;
mod shared;
mod stadium;
mod view;

pub use error::ProtocolError;
pub use hits::{
    Agreement, HIT_BYTES, HitRecord, REQUIRED_AGREEMENT, T_TOLERANCE, agree, hits_from_bytes,
    hits_to_bytes, read_hits, read_hits_for, t_agrees, write_hits,
};
pub use rays::{RAY_BYTES, rays_from_bytes, rays_to_bytes, read_rays, write_rays};
pub use rng::SplitMix64;
pub use shared::{SCENES, SETS, SharedDir};
pub use stadium::{
    STADIUM_FLOOR, STADIUM_HALF_WIDTH, STADIUM_TOP, stadium_positions, stadium_soup,
    stadium_triangles,
};
pub use view::SharedView;
