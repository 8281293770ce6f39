//! The bench's three ray sets of a scene: primary rays from a camera,
//! one diffuse bounce and one shadow ray from every primary hit.
//! Deterministic: a bounce direction depends on its pixel only, never on
//! thread scheduling.

use anyhow::{Context, Result};
use glam::Vec3;
use grid_core::{Ray, Scratch};
use protocol::{SharedDir, SplitMix64};
use rayon::prelude::*;
use scene::{Camera, MeshGrid, default_light};

/// Rays per parallel work item: large enough to amortise rayon's
/// scheduling, small enough to balance 1024² rays over the threads.
pub const CHUNK: usize = 1024;
/// Ray origins leave the surface by this fraction of the view's scale (the
/// box diagonal of what the camera looks at) plus a relative f32 margin:
/// far above the rounding error of a hit point and far below any feature of
/// the scenes. All tracers get the same rays, so its value decides nothing
/// between them.
const ORIGIN_OFFSET: f32 = 1e-5;
/// Shadow rays stop short of the light by this fraction of their length.
const SHADOW_SHORTEN: f32 = 1e-4;

/// The camera and light of a scene's ray sets.
pub struct View {
    pub camera: Camera,
    pub light: Vec3,
    /// The size that sets the origin offset: the diagonal of the box the
    /// camera looks at.
    pub scale: f32,
    /// Where they came from, for the report.
    pub from: &'static str,
}

/// The view of the shared ray sets of `stem` (their `meta.json`), if it
/// has one.
pub fn shared_view(
    shared: &SharedDir,
    stem: &str,
    bounds: grid_core::Aabb,
) -> Result<Option<View>> {
    let Some(v) = shared.view(stem)? else {
        return Ok(None);
    };
    let eye = Vec3::from_array(v.eye);
    let camera = Camera::new(
        eye,
        eye + Vec3::from_array(v.forward),
        Vec3::from_array(v.up),
        v.vfov_deg,
    )
    .with_context(|| format!("{}: camera", shared.meta(stem).display()))?;
    Ok(Some(View {
        camera,
        light: Vec3::from_array(v.light),
        scale: diagonal(bounds),
        from: "shared meta.json",
    }))
}

/// A camera framing `bounds` and the default light for them.
pub fn framing_view(bounds: grid_core::Aabb) -> View {
    View {
        camera: Camera::framing(bounds, 1.0),
        light: default_light(bounds).position,
        scale: diagonal(bounds),
        from: "framing the box",
    }
}

/// The length of a box's diagonal (never zero).
pub fn diagonal(bounds: grid_core::Aabb) -> f32 {
    (bounds.max() - bounds.min())
        .length()
        .max(f32::MIN_POSITIVE)
}

/// A random f32 in [0, 1) keyed by `key` alone (SplitMix64's first
/// output for that seed), so that a ray's bounce never depends on which
/// thread made it.
fn keyed_unit(key: u64) -> f32 {
    SplitMix64::new(key).next_f32()
}

/// A cosine-distributed direction about the unit normal `n`.
fn cosine_direction(n: Vec3, key: u64) -> Vec3 {
    let (u1, u2) = (keyed_unit(key), keyed_unit(key ^ 0x5555_5555));
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (a, b) = n.any_orthonormal_pair();
    let d = a * (r * phi.cos()) + b * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt();
    d.normalize_or(n)
}

/// The names of the ray sets, in report order; the last is traced as an
/// occlusion query.
pub const SETS: [&str; 3] = ["primary", "bounce", "shadow"];

/// Whether set `s` of [`SETS`] is traced as an occlusion query.
pub fn is_occlusion(s: usize) -> bool {
    s == 2
}

/// The three ray sets of a scene, in [`SETS`] order, made with gridtrace's
/// grid (which every tracer agrees with on the primary hits). `tris` are
/// the scene's triangles in the file's order, the numbers hits report
/// (the grid stores its own copy in another order).
pub fn make_rays(grid: &MeshGrid, tris: &[[Vec3; 3]], view: &View, pixels: u32) -> [Vec<Ray>; 3] {
    let primary: Vec<Ray> = (0..pixels * pixels)
        .map(|i| {
            let (x, y) = (i % pixels, i / pixels);
            view.camera
                .ray(x as f32 + 0.5, y as f32 + 0.5, pixels, pixels)
        })
        .collect();
    let followers: Vec<(Ray, Ray)> = primary
        .par_chunks(CHUNK)
        .enumerate()
        .flat_map_iter(|(c, rays)| {
            let mut scratch = Scratch::new();
            let mut out = Vec::new();
            for (k, ray) in rays.iter().enumerate() {
                let Some(hit) = grid.grid.closest_hit(ray, &mut scratch) else {
                    continue;
                };
                let Some(&[a, b, c3]) = tris.get(hit.primitive as usize) else {
                    continue;
                };
                let Some(mut n) = (b - a).cross(c3 - a).try_normalize() else {
                    continue;
                };
                if n.dot(ray.direction()) > 0.0 {
                    n = -n;
                }
                let p = ray.at(hit.t);
                let offset =
                    ORIGIN_OFFSET * view.scale + p.abs().max_element() * 4.0 * f32::EPSILON;
                let origin = p + n * offset;
                let key = (c * CHUNK + k) as u64;
                let bounce = Ray::from_origin(origin, cosine_direction(n, key));
                let to_light = view.light - origin;
                let shadow = Ray::new(
                    origin,
                    to_light.normalize_or(n),
                    0.0,
                    to_light.length() * (1.0 - SHADOW_SHORTEN),
                );
                if let (Ok(b), Ok(s)) = (bounce, shadow) {
                    out.push((b, s));
                }
            }
            out
        })
        .collect();
    let (bounce, shadow) = followers.into_iter().unzip();
    [primary, bounce, shadow]
}
