//! Flat and thin scenes get grids sized by the cost model in the
//! dimensions they have (grid-build's `cost`, "Flat and thin scenes"): the
//! issue-17 triangle that got 4017×4017×1 voxels and 8 million references,
//! a floor, and a strip, built through the scene crate as `gridtrace` does.
//! Sizes, not times: a grid of a few voxels cannot take seconds to build.

#![allow(clippy::unwrap_used)]

use glam::Vec3;
use grid_core::{Ray, Scratch, Structure};
use scene::{GridOptions, LoadOptions, MeshGrid, load_obj_bytes};

fn build(obj: &str, structure: Structure) -> MeshGrid {
    let mesh = load_obj_bytes(
        "flat.obj",
        obj.as_bytes(),
        &|_| None,
        &LoadOptions::default(),
    )
    .unwrap();
    let options = GridOptions {
        structure,
        ..GridOptions::default()
    };
    MeshGrid::build(&mesh, "flat.obj", &options).unwrap()
}

#[test]
fn the_single_triangle_builds_a_small_grid() {
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    for structure in [Structure::Uniform, Structure::Nested] {
        let g = build(obj, structure);
        let [nx, ny, nz] = g.grid.spec().resolution();
        assert_eq!(nz, 1);
        assert!(
            nx * ny <= 16,
            "{structure:?}: {:?}",
            g.grid.spec().resolution()
        );
        assert!(g.grid.references() <= 16, "{}", g.grid.references());
        assert!(
            g.grid.memory_bytes().total() < 4096,
            "{:?}",
            g.grid.memory_bytes()
        );
        assert!(g.notes.is_empty(), "{:?}", g.notes);
        g.grid.validate().unwrap();
        // And it is still hit where it is, and missed where it is not.
        let mut s = Scratch::new();
        let down = |x: f32, y: f32| Ray::from_origin(Vec3::new(x, y, 1.0), -Vec3::Z).unwrap();
        assert_eq!(
            g.grid
                .closest_hit(&down(0.2, 0.3), &mut s)
                .map(|h| h.primitive),
            Some(0)
        );
        assert!(g.grid.closest_hit(&down(0.7, 0.7), &mut s).is_none());
    }
}

#[test]
fn a_floor_and_a_strip_are_divided_along_their_lengths_only() {
    let mut floor = String::new();
    for j in 0..=40 {
        for i in 0..=40 {
            floor += &format!("v {i} {j} 0\n");
        }
    }
    for j in 0..40 {
        for i in 0..40 {
            let v = |di: usize, dj: usize| (j + dj) * 41 + i + di + 1;
            floor += &format!(
                "f {} {} {}\nf {} {} {}\n",
                v(0, 0),
                v(1, 0),
                v(1, 1),
                v(0, 0),
                v(1, 1),
                v(0, 1)
            );
        }
    }
    let g = build(&floor, Structure::Uniform);
    let [nx, ny, nz] = g.grid.spec().resolution();
    assert_eq!((nz, nx), (1, ny));
    // 3200 triangles: a few per voxel (the sheet's optimum), not millions of voxels.
    assert!((8..=80).contains(&nx), "{nx}");
    assert!(g.grid.references() < 10 * 3200, "{}", g.grid.references());
    g.grid.validate().unwrap();

    let mut strip = String::new();
    for i in 0..200 {
        strip += &format!("v {i} 0 0\nv {} 0 0\nv {}.5 0.01 0\nf -3 -2 -1\n", i + 1, i);
    }
    let g = build(&strip, Structure::Uniform);
    let [nx, ny, nz] = g.grid.spec().resolution();
    assert_eq!((ny, nz), (1, 1));
    assert!(nx > 1, "{nx}");
    g.grid.validate().unwrap();
}
