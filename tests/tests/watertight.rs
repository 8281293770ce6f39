//! Watertightness: rays fired from inside a closed mesh straight at its
//! vertices and edge midpoints — exactly where two or more triangles meet —
//! never escape, at several grid resolutions; rays from outside aimed at the
//! same points always hit.

use std::collections::HashSet;

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{GridSpec, Layout, Ray, Scratch};
use wasm_check::icosphere;

/// Every vertex and every edge midpoint (computed in f32 as a ray target).
fn targets(tris: &[[Vec3; 3]]) -> Vec<Vec3> {
    let key = |v: Vec3| v.to_array().map(f32::to_bits);
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for t in tris {
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            for p in [a, (a + b) * 0.5] {
                if seen.insert(key(p)) {
                    out.push(p);
                }
            }
        }
    }
    out
}

#[test]
fn no_ray_escapes_a_closed_mesh() {
    let tris = icosphere(5);
    let points = targets(&tris);
    assert!(points.len() > 40_000, "{} targets", points.len());
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let origins = [
        Vec3::ZERO,
        Vec3::new(0.31, -0.22, 0.17),
        Vec3::new(-0.5, 0.4, -0.3),
    ];
    let mut rays = 0usize;
    for (res, layout) in [
        (8u64, Layout::Hashed),
        (24_000, Layout::Dense),
        (400_000, Layout::Hashed),
    ] {
        let spec = GridSpec::cubic(bounds, res).expect("spec");
        let options = BuildOptions {
            layout,
            ..BuildOptions::default()
        };
        let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
        let mut scratch = Scratch::new();
        let mut escaped = 0usize;
        for &o in &origins {
            for &p in &points {
                let ray = Ray::from_origin(o, p - o).expect("ray");
                rays += 1;
                if grid.closest_hit(&ray, &mut scratch).is_none() {
                    escaped += 1;
                }
            }
        }
        assert_eq!(
            escaped,
            0,
            "{escaped} rays escaped at resolution {:?}",
            spec.resolution()
        );
        // From outside, aimed at the same points: every ray hits.
        let mut missed = 0usize;
        for &p in &points {
            let o = p * 3.0 + Vec3::new(0.1, 0.2, -0.05);
            let ray = Ray::from_origin(o, p - o).expect("ray");
            rays += 1;
            if !grid.any_hit(&ray, &mut scratch) {
                missed += 1;
            }
        }
        assert_eq!(
            missed,
            0,
            "{missed} rays from outside missed at resolution {:?}",
            spec.resolution()
        );
    }
    assert!(rays >= 100_000, "only {rays} rays");
}
