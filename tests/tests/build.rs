//! The grid builder lists every primitive in exactly the voxels it overlaps
//! (checked by `Grid::validate`, which re-derives every list with the exact
//! overlap tests), on real scenes and random ones, in both layouts, and it
//! refuses builds that would exceed the memory budget.

use std::path::PathBuf;

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{GridError, GridSpec, Layout, Polygon, Ray, Scratch};
use proptest::prelude::*;
use scene::{LoadOptions, load_obj};

fn shared(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared")
        .join(path)
}

#[test]
fn real_scenes_validate() {
    for name in ["bunny_lowres.obj", "CornellBox-Original.obj", "teapot.obj"] {
        let mesh =
            load_obj(&shared(&format!("scenes/{name}")), &LoadOptions::default()).expect("loads");
        let tris = mesh.triangle_soup();
        let bounds = grid_bounds(&tris, &[]).expect("bounds");
        for (voxels, layout) in [
            (1u64, Layout::Hashed),
            (1000, Layout::Dense),
            (tris.len() as u64 * 4, Layout::Hashed),
        ] {
            let spec = GridSpec::cubic(bounds, voxels).expect("spec");
            let options = BuildOptions {
                layout,
                ..BuildOptions::default()
            };
            let grid = build_grid(tris.clone(), vec![], spec, &options).expect("builds");
            grid.validate()
                .unwrap_or_else(|e| panic!("{name} at {:?}: {e}", spec.resolution()));
            assert!(
                grid.references()
                    >= tris.len()
                        - (0..tris.len())
                            .filter(|&t| mesh.is_degenerate_triangle(t))
                            .count()
            );
        }
    }
}

#[test]
fn over_budget_is_refused_before_allocating() {
    // The paper's "unscaled" blow-up: big triangles all spanning the box.
    let tris: Vec<[Vec3; 3]> = (0..2000)
        .map(|i| {
            let z = i as f32 / 2000.0;
            [
                Vec3::new(0.0, 0.0, z),
                Vec3::new(1.0, 0.0, 1.0 - z),
                Vec3::new(0.0, 1.0, 0.5),
            ]
        })
        .collect();
    let spec = GridSpec::uniform(grid_bounds(&tris, &[]).expect("bounds"), 100).expect("spec");
    let options = BuildOptions {
        memory_budget: 1 << 20,
        ..BuildOptions::default()
    };
    match build_grid(tris, vec![], spec, &options) {
        Err(GridError::OverBudget { needed, limit }) => assert!(needed > limit),
        other => panic!("expected OverBudget, got {other:?}"),
    }
}

#[test]
fn empty_and_flat_scenes() {
    assert!(grid_bounds(&[], &[]).is_none());
    let spec = GridSpec::uniform(grid_build::empty_bounds(), 1).expect("spec");
    let grid = build_grid(vec![], vec![], spec, &BuildOptions::default()).expect("builds");
    let ray = Ray::from_origin(Vec3::splat(-2.0), Vec3::ONE).expect("ray");
    assert!(grid.closest_hit(&ray, &mut Scratch::new()).is_none());
    // A scene flat in z: the box still has depth, and a ray along z hits.
    let flat = vec![
        [Vec3::ZERO, Vec3::X, Vec3::Y],
        [Vec3::X, Vec3::X + Vec3::Y, Vec3::Y],
    ];
    let bounds = grid_bounds(&flat, &[]).expect("bounds");
    assert!(bounds.extent().z > 0.0);
    let grid = build_grid(
        flat,
        vec![],
        GridSpec::cubic(bounds, 64).expect("spec"),
        &BuildOptions::default(),
    )
    .expect("builds");
    grid.validate().expect("valid");
    let ray = Ray::from_origin(Vec3::new(0.3, 0.6, 1.0), -Vec3::Z).expect("ray");
    assert_eq!(
        grid.closest_hit(&ray, &mut Scratch::new()).map(|h| h.t),
        Some(1.0)
    );
}

fn v3() -> impl Strategy<Value = Vec3> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_scenes_validate(
        tris in proptest::collection::vec((v3(), v3(), v3(), 0.01f32..1.0), 1..300),
        squares in proptest::collection::vec((v3(), v3(), 0.05f32..0.8), 0..10),
        voxels in 1u64..5000,
        dense in any::<bool>(),
    ) {
        let tris: Vec<[Vec3; 3]> = tris.into_iter().map(|(a, b, c, s)| [a, a + (b - a) * s, a + (c - a) * s]).collect();
        let polygons: Vec<Polygon> = squares
            .into_iter()
            .enumerate()
            .filter_map(|(i, (c, n, s))| {
                let n = n.try_normalize()?;
                let u = n.any_orthonormal_vector() * s;
                let w = n.cross(u);
                Polygon::new(i, vec![c - u - w, c + u - w, c + u + w, c - u + w]).ok()
            })
            .collect();
        let bounds = grid_bounds(&tris, &polygons).expect("bounds");
        let spec = GridSpec::cubic(bounds, voxels).expect("spec");
        let layout = if dense { Layout::Dense } else { Layout::Hashed };
        let grid = build_grid(tris, polygons, spec, &BuildOptions { layout, ..BuildOptions::default() }).expect("builds");
        prop_assert!(grid.validate().is_ok(), "{:?}", grid.validate());
    }
}
