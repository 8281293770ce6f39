//! The paper's unit costs, one benchmark each, so the cost model can be
//! calibrated (section III): t_x (one next-cell step with its bit test),
//! t_i (one triangle test, and one polygon test), t_r (one repeated check
//! answered by the ray signature), and closest_hit on a random scene.
//!
//! Throughput is reported per element (steps, tests, checks, rays), so
//! criterion prints the time per operation directly.

use std::hint::black_box;
use std::ops::ControlFlow;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{
    Aabb, Grid, GridSpec, Layout, Polygon, Ray, Scratch, VoxelLists, intersect_triangle,
};
use gridtrace_benches::random_squares;
use protocol::SplitMix64;

/// Rays from outside the unit cube towards random points inside it.
fn rays(n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .filter_map(|_| {
            let target = rng.point_in(Vec3::ZERO, Vec3::ONE);
            let origin = target - rng.unit_vector() * 3.0;
            Ray::from_origin(origin, target - origin).ok()
        })
        .collect()
}

/// t_x: walking an empty 128³ grid is nothing but next-cell steps and bit tests.
fn next_cell(c: &mut Criterion) {
    let spec =
        GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).expect("box"), 128).expect("spec");
    let grid = Grid::new(spec, vec![], vec![], VoxelLists::empty(), Layout::Hashed).expect("grid");
    let rays = rays(1024, 1);
    let mut steps = 0u64;
    for r in &rays {
        grid.walk(r, |_| {
            steps += 1;
            ControlFlow::Continue(())
        });
        steps -= 1; // voxels visited less one: the next-cell calculations
    }
    let mut scratch = Scratch::new();
    let mut g = c.benchmark_group("t_x");
    g.throughput(Throughput::Elements(steps));
    g.bench_function("next-cell step (empty 128^3 grid)", |b| {
        b.iter(|| {
            for r in &rays {
                black_box(grid.closest_hit(black_box(r), &mut scratch));
            }
        })
    });
    g.finish();
}

/// t_i: one watertight ray/triangle test (including its per-ray shear set-up), and one polygon test.
fn intersection(c: &mut Criterion) {
    let tris = random_squares(512, 0.2, 2);
    let rays = rays(1024, 3);
    let mut g = c.benchmark_group("t_i");
    g.throughput(Throughput::Elements((tris.len() * 8) as u64));
    g.bench_function("triangle test", |b| {
        b.iter(|| {
            let mut hits = 0u32;
            for (k, t) in tris.iter().enumerate() {
                for r in &rays[k % 128..k % 128 + 8] {
                    hits += u32::from(intersect_triangle(black_box(r), black_box(t)).is_some());
                }
            }
            hits
        })
    });
    let polygons: Vec<Polygon> = tris
        .chunks(2)
        .enumerate()
        .filter_map(|(i, q)| Polygon::new(i, vec![q[0][0], q[0][1], q[0][2], q[1][2]]).ok())
        .collect();
    g.throughput(Throughput::Elements((polygons.len() * 8) as u64));
    g.bench_function("polygon test (plane + all 4 edges)", |b| {
        b.iter(|| {
            let mut hits = 0u32;
            for (k, p) in polygons.iter().enumerate() {
                for r in &rays[k % 128..k % 128 + 8] {
                    hits += u32::from(p.intersect(black_box(r)).is_some());
                }
            }
            hits
        })
    });
    g.finish();
}

/// t_r: a repeated check answered by the ray signature. A square wall of
/// two triangles, seen edge-on, lies in every voxel of a row of a 128³
/// grid; a ray along the row tests each triangle once and answers the
/// other 2·127 checks by its signature. The figure is per voxel of that
/// walk, so it includes the step and the list lookup: two t_r are this
/// minus t_x and the lookup.
fn signature(c: &mut Criterion) {
    let n = 128;
    let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).expect("box"), n).expect("spec");
    let corner = |x: f32, z: f32| Vec3::new(x, 0.55, z);
    let wall = vec![
        [corner(0.0, 0.0), corner(1.0, 0.0), corner(1.0, 1.0)],
        [corner(0.0, 0.0), corner(1.0, 1.0), corner(0.0, 1.0)],
    ];
    let grid = build_grid(wall, vec![], spec, &BuildOptions::default()).expect("grid");
    let rays: Vec<Ray> = (0..64)
        .map(|k| {
            let z = (k as f32 + 0.5) / 64.0 * 0.45;
            Ray::from_origin(Vec3::new(-1.0, 0.5501, z), Vec3::X).expect("ray")
        })
        .collect();
    let mut scratch = Scratch::new();
    let mut g = c.benchmark_group("t_r");
    g.throughput(Throughput::Elements(rays.len() as u64 * u64::from(n)));
    g.bench_function(
        "voxel with a repeated check (edge-on wall, 128 voxels)",
        |b| {
            b.iter(|| {
                rays.iter()
                    .filter(|r| grid.closest_hit(black_box(r), &mut scratch).is_some())
                    .count()
            })
        },
    );
    g.finish();
}

/// closest_hit and any_hit on the paper's Example 1 scene (10,000 squares).
fn queries(c: &mut Criterion) {
    let tris = random_squares(10_000, 0.02, 5);
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let rays = rays(4096, 6);
    let mut g = c.benchmark_group("queries");
    g.throughput(Throughput::Elements(rays.len() as u64));
    for layout in [Layout::Hashed, Layout::Dense] {
        let spec = GridSpec::cubic(bounds, 2 * tris.len() as u64).expect("spec");
        let options = BuildOptions {
            layout,
            ..BuildOptions::default()
        };
        let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
        let mut scratch = Scratch::new();
        g.bench_function(format!("closest_hit, 10k squares, {layout:?}"), |b| {
            b.iter(|| {
                rays.iter()
                    .filter(|r| grid.closest_hit(r, &mut scratch).is_some())
                    .count()
            })
        });
        g.bench_function(format!("any_hit, 10k squares, {layout:?}"), |b| {
            b.iter(|| {
                rays.iter()
                    .filter(|r| grid.any_hit(r, &mut scratch))
                    .count()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, next_cell, intersection, signature, queries);
criterion_main!(benches);
