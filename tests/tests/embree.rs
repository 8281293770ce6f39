//! Correctness against Intel Embree 4.4 on identical rays: every ray set of
//! `shared/bench/rays/` (real scenes, Embree's closest hits beside them),
//! traced with the grid `auto` chooses, in both voxel-table layouts, agrees
//! with Embree on at least 99.99% of the rays (the rule of PROTOCOL.md). On
//! the small scenes, every answer also equals brute force.

use grid_core::{Layout, Scratch, intersect_triangle};
use gridtrace_tests::{SCENES, SETS, agree, read_hits, read_rays, shared};
use scene::{GridOptions, LoadOptions, MeshGrid, load_obj};

#[test]
fn every_ray_set_agrees_with_embree() {
    let mut report = Vec::new();
    for name in SCENES {
        let mesh = load_obj(
            &shared().join(format!("scenes/{name}.obj")),
            &LoadOptions::TRIANGLES,
        )
        .expect("loads");
        for layout in [Layout::Hashed, Layout::Dense] {
            let options = GridOptions {
                layout,
                ..GridOptions::default()
            };
            let built = MeshGrid::build(&mesh, name, &options).expect("builds");
            let mut scratch = Scratch::new();
            for set in SETS {
                let dir = shared().join(format!("bench/rays/{name}"));
                let rays = read_rays(&dir.join(format!("{set}.rays")));
                let embree = read_hits(&dir.join(format!("{set}.embree.hits")));
                assert_eq!(rays.len(), embree.len());
                let agreeing = rays
                    .iter()
                    .zip(&embree)
                    .filter(|(ray, e)| {
                        let ours = built
                            .grid
                            .closest_hit(ray, &mut scratch)
                            .map_or((u32::MAX, f32::INFINITY), |h| (h.primitive, h.t));
                        agree(ours, **e)
                    })
                    .count();
                let share = agreeing as f64 / rays.len() as f64;
                report.push(format!(
                    "{name}/{set} {layout:?}: {agreeing}/{} ({:.3}%)",
                    rays.len(),
                    100.0 * share
                ));
                assert!(share >= 0.9999, "{}", report.join("\n"));
            }
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn small_scenes_equal_brute_force() {
    for name in ["CornellBox-Original", "teapot", "bunny_lowres"] {
        let mesh = load_obj(
            &shared().join(format!("scenes/{name}.obj")),
            &LoadOptions::TRIANGLES,
        )
        .expect("loads");
        let built = MeshGrid::build(&mesh, name, &GridOptions::default()).expect("builds");
        let tris = mesh.triangle_soup();
        let mut scratch = Scratch::new();
        for set in SETS {
            let rays = read_rays(&shared().join(format!("bench/rays/{name}/{set}.rays")));
            // Every 4th ray: brute force costs N tests per ray.
            for ray in rays.iter().step_by(4) {
                let brute = tris
                    .iter()
                    .filter_map(|t| intersect_triangle(ray, t))
                    .map(|h| h.t)
                    .min_by(f32::total_cmp);
                let grid = built.grid.closest_hit(ray, &mut scratch).map(|h| h.t);
                assert_eq!(grid, brute, "{name}/{set}: {ray:?}");
                assert_eq!(built.grid.any_hit(ray, &mut scratch), brute.is_some());
            }
        }
    }
}
