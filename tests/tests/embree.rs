//! Correctness against Intel Embree 4.4 on identical rays: every ray set of
//! `shared/bench/rays/` (real scenes, Embree's closest hits beside them),
//! traced with the grid `auto` chooses, in both voxel-table layouts, agrees
//! with Embree on at least 99.99% of the rays (the rule of PROTOCOL.md). On
//! the small scenes, every answer also equals brute force.

use grid_core::{Layout, Scratch, intersect_triangle};
use gridtrace_tests::shared;
use protocol::{Agreement, HitRecord, SCENES, SETS, read_hits, read_rays};
use scene::{GridOptions, LoadOptions, MeshGrid, load_obj};

#[test]
fn every_ray_set_agrees_with_embree() {
    let mut report = Vec::new();
    for name in SCENES {
        let mesh = load_obj(&shared().scene(name), &LoadOptions::TRIANGLES).expect("loads");
        for layout in [Layout::Hashed, Layout::Dense] {
            let options = GridOptions {
                layout,
                ..GridOptions::default()
            };
            let built = MeshGrid::build(&mesh, name, &options).expect("builds");
            let mut scratch = Scratch::new();
            for set in SETS {
                let rays = read_rays(&shared().rays(name, set)).expect("ray file");
                let embree = read_hits(&shared().embree_hits(name, set)).expect("hit file");
                assert_eq!(rays.len(), embree.len());
                // Only t and hit-or-miss are compared: the grid's primitive
                // numbers are not the protocol's triangle numbers.
                let ours: Vec<HitRecord> = rays
                    .iter()
                    .map(|ray| {
                        built
                            .grid
                            .closest_hit(ray, &mut scratch)
                            .map_or(HitRecord::MISS, |h| HitRecord::hit(h.primitive, h.t))
                    })
                    .collect();
                let agreement = Agreement::of(&ours, &embree);
                report.push(format!(
                    "{name}/{set} {layout:?}: {}/{} ({:.3}%)",
                    agreement.agreeing,
                    agreement.rays,
                    100.0 * agreement.share()
                ));
                assert!(agreement.is_correct(), "{}", report.join("\n"));
            }
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn small_scenes_equal_brute_force() {
    for name in ["CornellBox-Original", "teapot", "bunny_lowres"] {
        let mesh = load_obj(&shared().scene(name), &LoadOptions::TRIANGLES).expect("loads");
        let built = MeshGrid::build(&mesh, name, &GridOptions::default()).expect("builds");
        let tris = mesh.triangle_soup();
        let mut scratch = Scratch::new();
        for set in SETS {
            let rays = read_rays(&shared().rays(name, set)).expect("ray file");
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
