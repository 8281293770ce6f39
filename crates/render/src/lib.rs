//! # render
//!
//! The renderer the gridtrace apps share: Whitted-style ray tracing — the
//! setting of Cleary and Wyvill's paper, whose uniform grid (`grid-core`)
//! answers every ray — with shadow rays, mirror reflection, Fresnel
//! refraction and a depth limit; false-colour views of the primary rays'
//! traversal cost (the paper's §III counts); tile-parallel with rayon, the
//! same image bit for bit on any number of threads. No GUI, image-file or
//! command-line code: the apps bring those.
//!
//! | module | what |
//! |---|---|
//! | `world` | [`Scene`]: grid, mesh, lights, ambient, background; the surface at a hit |
//! | `shade` | the Whitted shader and its shadow, reflected and refracted rays |
//! | `optics` | reflection, Snell refraction, Fresnel's equations |
//! | `offset` | [`offset_ray_origin`], Wächter and Binder's self-intersection-free ray origins |
//! | `tiles` | [`render`] and [`RenderSettings`]: tiles, threads, progress, cancelling; [`IncrementalRender`], a tile per call |
//! | `frame` | [`Frame`], [`Aov`], [`to_srgb8`], the heatmap ramp |
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use glam::Vec3;
//! use grid_core::GridSpec;
//! use render::{RenderSettings, Scene, render, to_srgb8};
//! use grid_build::{BuildOptions, build_grid, grid_bounds};
//! use scene::{Camera, Mesh};
//!
//! // A floor and a wall, lit by the default light.
//! let positions = vec![
//!     Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 1.0),
//!     Vec3::new(-1.0, 1.0, -1.0), Vec3::new(1.0, 1.0, -1.0),
//! ];
//! let mesh = Mesh::from_triangles(positions, vec![[0, 2, 1], [0, 3, 2], [0, 1, 5], [0, 5, 4]])?;
//! let triangles: Vec<[Vec3; 3]> = (0..mesh.triangle_count()).map(|t| mesh.triangle_positions(t)).collect();
//! let bounds = grid_bounds(&triangles, &[]).expect("not empty");
//! let grid = build_grid(triangles, vec![], GridSpec::cubic(bounds, 64)?, &BuildOptions::default())?;
//! let scene = Scene::new(grid, mesh)?;
//!
//! let settings = RenderSettings { width: 40, height: 30, ..RenderSettings::default() };
//! let camera = Camera::framing(scene.bounds(), 40.0 / 30.0);
//! let frame = render(&scene, &camera, &settings, &|_done, _total| {}, &AtomicBool::new(false))
//!     .expect("not cancelled");
//! assert_eq!(to_srgb8(&frame).len(), 40 * 30 * 3);
//! assert_eq!(frame.totals.primary_rays, 40 * 30);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod frame;
mod offset;
mod optics;
mod shade;
mod tiles;
mod world;

#[cfg(test)]
mod tests;

pub use frame::{Aov, Frame, Totals, UnknownAov, heat_colour, linear_to_srgb8, to_srgb8};
pub use offset::offset_ray_origin;
pub use tiles::{IncrementalRender, MAX_DEPTH_LIMIT, RenderSettings, render};
pub use world::{DEFAULT_BACKGROUND, Scene, SceneMismatch};
