//! Secondary rays at every scale (issue 7): from hit points reconstructed
//! and offset exactly as the renderer does it (barycentric point from the
//! triangle's f32 vertices, geometric normal facing the incoming ray,
//! `render::offset_ray_origin` with the triangle's per-axis magnitude,
//! `tmin` = the smallest normal f32, shadow rays ending 2⁻¹³ short of the
//! light), shadow, reflection and refraction rays
//! - never hit the triangle they leave (0 in 10^6 rays at each scale), and
//! - do not skip a parallel surface 1e-4 of the scene size away.

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{Grid, GridSpec, Hit, Ray, Scratch};
use gridtrace_tests::shared;
use protocol::SplitMix64;
use rayon::prelude::*;
use render::offset_ray_origin;
use scene::{LoadOptions, load_obj};

/// The renderer's shadow-ray end (shade.rs `SHADOW_RAY_END`).
const SHADOW_RAY_END: f32 = 1.0 - 1.0 / 8192.0;
/// The renderer's secondary-ray `tmin` (shade.rs `SECONDARY_TMIN`).
const SECONDARY_TMIN: f32 = f32::MIN_POSITIVE;
/// Secondary rays per scale.
const SECONDARY_PER_SCALE: usize = 1_000_000;

/// A point of triangle `t`, away from its edges by `margin` (barycentric).
fn on(rng: &mut SplitMix64, t: &[Vec3; 3], margin: f32) -> Vec3 {
    let (a, b) = (rng.next_f32(), rng.next_f32());
    let (a, b) = if a + b > 1.0 {
        (1.0 - a, 1.0 - b)
    } else {
        (a, b)
    };
    let k = 1.0 - 3.0 * margin;
    let (a, b) = (margin + a * k, margin + b * k);
    t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b
}

/// What the renderer knows at a hit (render's `Scene::surface`): the point,
/// the geometric normal facing the incoming direction `d`, and the
/// per-axis magnitude of the triangle's vertices.
/// The surface at `hit` of a grid built from `tris` (whose numbers the hit
/// reports).
fn surface(tris: &[[Vec3; 3]], d: Vec3, hit: &Hit) -> (Vec3, Vec3, Vec3) {
    let [a, b, c] = tris[hit.primitive as usize];
    let (u, v) = (hit.u, hit.v);
    let point = a * (1.0 - u - v) + b * u + c * v;
    let raw = (b - a).cross(c - a).normalize_or(-d);
    let normal = if raw.dot(d) < 0.0 { raw } else { -raw };
    let magnitude = [a, b, c].iter().fold(Vec3::ZERO, |m, p| m.max(p.abs()));
    (point, normal, magnitude)
}

fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

fn grid_of(tris: Vec<[Vec3; 3]>) -> Grid {
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let spec = GridSpec::cubic(bounds, 4 * tris.len() as u64).expect("spec");
    build_grid(tris, vec![], spec, &BuildOptions::default()).expect("grid")
}

/// The low-resolution bunny scaled to unit size at the origin, on a floor
/// (an axis-aligned quad, whose normal axis has no rounding error at all)
/// and beside a tilted mirror quad.
fn bunny_on_a_floor() -> Vec<[Vec3; 3]> {
    let path = shared().scene("bunny_lowres");
    let tris = load_obj(&path, &LoadOptions::TRIANGLES)
        .expect("bunny")
        .triangle_soup();
    let b = grid_bounds(&tris, &[]).expect("bounds");
    let (c, size) = ((b.min() + b.max()) * 0.5, b.extent().max_element());
    let mut out: Vec<[Vec3; 3]> = tris.iter().map(|t| t.map(|v| (v - c) / size)).collect();
    let quad = |p: [Vec3; 4]| [[p[0], p[1], p[2]], [p[0], p[2], p[3]]];
    let y = -0.5;
    out.extend(quad([
        Vec3::new(-1.0, y, -1.0),
        Vec3::new(1.0, y, -1.0),
        Vec3::new(1.0, y, 1.0),
        Vec3::new(-1.0, y, 1.0),
    ]));
    out.extend(quad([
        Vec3::new(0.7, -0.5, -0.9),
        Vec3::new(0.9, -0.4, 0.8),
        Vec3::new(0.6, 0.7, 0.9),
        Vec3::new(0.4, 0.6, -0.8),
    ]));
    out
}

/// Counts, over secondary rays from `primary` primary rays, those whose
/// nearest hit is the triangle they start on. Returns (secondary rays,
/// self-hits).
fn self_hits(
    grid: &Grid,
    tris: &[[Vec3; 3]],
    scale: f32,
    shift: Vec3,
    primary: usize,
) -> (usize, usize) {
    let lights = [Vec3::new(2.0, 3.0, 1.5), Vec3::new(-2.5, -0.2, -2.0)].map(|l| l * scale + shift);
    (0..primary)
        .into_par_iter()
        .chunks(4096)
        .map_init(Scratch::new, |s, chunk| {
            let (mut rays, mut hits) = (0usize, 0usize);
            for i in chunk {
                let mut rng = SplitMix64::new(i as u64 * 7919 + 1);
                let k = rng.next_u64() as usize % tris.len();
                let target = on(&mut rng, &tris[k], 0.0);
                let o = target
                    + rng.point_in(-Vec3::ONE, Vec3::ONE).normalize_or(Vec3::Y) * (3.0 * scale);
                let Ok(ray) = Ray::from_origin(o, target - o) else {
                    continue;
                };
                let Some(hit) = grid.closest_hit(&ray, s) else {
                    continue;
                };
                let d = ray.direction().normalize();
                let (p, n, m) = surface(tris, d, &hit);
                let outside = offset_ray_origin(p, n, m);
                let inside = offset_ray_origin(p, -n, m);
                let mut secondary = |ray: Result<Ray, _>| {
                    if let Ok(r) = ray {
                        rays += 1;
                        if grid
                            .closest_hit(&r, s)
                            .is_some_and(|h| h.primitive == hit.primitive)
                        {
                            hits += 1;
                        }
                    }
                };
                secondary(Ray::new(
                    outside,
                    reflect(d, n),
                    SECONDARY_TMIN,
                    f32::INFINITY,
                ));
                secondary(Ray::new(inside, d, SECONDARY_TMIN, f32::INFINITY));
                if let Some(&light) = lights.iter().find(|&&l| (l - p).dot(n) > 0.0) {
                    secondary(Ray::new(
                        outside,
                        light - outside,
                        SECONDARY_TMIN,
                        SHADOW_RAY_END,
                    ));
                }
            }
            (rays, hits)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}

#[test]
fn secondary_rays_never_hit_their_own_triangle() {
    let base = bunny_on_a_floor();
    for (scale, shift) in [
        (1.0f32, Vec3::ZERO),
        (1e-6, Vec3::ZERO),
        (1e6, Vec3::ZERO),
        (1.0, Vec3::splat(1e5)),
        (1e3, Vec3::new(1e5, -1e5, 1e5)),
    ] {
        let tris: Vec<[Vec3; 3]> = base.iter().map(|t| t.map(|v| v * scale + shift)).collect();
        let grid = grid_of(tris.clone());
        // Two or three secondary rays per primary hit.
        let (rays, hits) = self_hits(&grid, &tris, scale, shift, SECONDARY_PER_SCALE * 2 / 5);
        assert!(
            rays >= SECONDARY_PER_SCALE,
            "scale {scale} shift {shift}: only {rays} rays"
        );
        assert_eq!(
            hits, 0,
            "scale {scale} shift {shift}: {hits} of {rays} secondary rays hit their own triangle"
        );
    }
}

/// Two parallel quads `gap` apart along unit `n`, centred at `c`, of size
/// `size`: A (ids 0, 1) and B (ids 2, 3) on A's `+n` side.
fn two_planes(c: Vec3, n: Vec3, size: f32, gap: f32) -> [[Vec3; 3]; 4] {
    let u = n.any_orthonormal_vector() * (0.5 * size);
    let w = n.cross(u);
    let quad = |o: Vec3| {
        let p = [o - u - w, o + u - w, o + u + w, o - u + w];
        [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
    };
    let [a0, a1] = quad(c);
    let [b0, b1] = quad(c + n * gap);
    [a0, a1, b0, b1]
}

/// Secondary rays from plane A towards plane B that do not reach B first:
/// reflection and shadow rays from hits on A's B side, and refracted rays
/// continuing through A from hits on its far side. Hits on A are found in a
/// grid of A alone (as if B were not there), the secondary rays are traced
/// with both.
fn skipped(c: Vec3, n: Vec3, size: f32, rays: usize) -> (usize, usize) {
    let gap = 1e-4 * size;
    let planes = two_planes(c, n, size, gap);
    let a_only = grid_of(planes[..2].to_vec());
    let both = grid_of(planes.to_vec());
    let mut s = Scratch::new();
    let mut rng = SplitMix64::new(17);
    let (mut traced, mut missed) = (0usize, 0usize);
    for i in 0..rays {
        // Aim at the middle 80% of A, from either side at a moderate angle.
        let target = on(&mut rng, &planes[i % 2], 0.1);
        let side = if i % 3 == 2 { -1.0 } else { 1.0 };
        let lateral = rng.point_in(-Vec3::ONE, Vec3::ONE) * 0.5;
        let o = target + (n * side + lateral - n * n.dot(lateral)) * size;
        let Ok(ray) = Ray::from_origin(o, target - o) else {
            continue;
        };
        let Some(hit) = a_only.closest_hit(&ray, &mut s) else {
            continue;
        };
        let d = ray.direction().normalize();
        let (p, normal, m) = surface(&planes[..2], d, &hit);
        let secondary = if side > 0.0 {
            let from = offset_ray_origin(p, normal, m);
            let light = p + (n + lateral * 0.1) * size;
            if i % 2 == 0 {
                Ray::new(from, reflect(d, normal), SECONDARY_TMIN, f32::INFINITY)
            } else {
                Ray::new(from, light - from, SECONDARY_TMIN, SHADOW_RAY_END)
            }
        } else {
            Ray::new(
                offset_ray_origin(p, -normal, m),
                d,
                SECONDARY_TMIN,
                f32::INFINITY,
            )
        };
        let Ok(secondary) = secondary else {
            continue;
        };
        traced += 1;
        if both
            .closest_hit(&secondary, &mut s)
            .is_none_or(|h| h.primitive < 2)
        {
            missed += 1;
        }
    }
    (traced, missed)
}

#[test]
fn secondary_rays_do_not_skip_a_surface_1e4_of_the_scene_away() {
    let tilted = Vec3::new(0.3, 0.8, -0.52).normalize();
    for (c, n, size) in [
        (Vec3::ZERO, Vec3::Z, 1.0f32),
        (Vec3::ZERO, tilted, 1.0),
        (Vec3::ZERO, tilted, 1e-6),
        (Vec3::ZERO, tilted, 1e6),
        (Vec3::splat(1e-6), Vec3::Y, 1e-6),
        // Translated 1e5 along the planes: their normal axis stays exact.
        (Vec3::new(1e5, 1e5, 0.0), Vec3::Z, 1.0),
        // Translated 1e5 on every axis: f32 spacing there is 1/128, so a gap
        // of 1e-4 of the size needs a scene of size 1e3 or more (see
        // docs/robustness.md).
        (Vec3::splat(1e5), tilted, 1e4),
    ] {
        let (traced, missed) = skipped(c, n, size, 20_000);
        assert!(traced > 15_000, "{c} {n} {size}: {traced}");
        assert_eq!(
            missed, 0,
            "centre {c} normal {n} size {size}: {missed} of {traced} secondary rays skipped the near plane"
        );
    }
}
