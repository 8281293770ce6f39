//! The packet queries (`Grid::closest_hits`, `Grid::any_hits`) against the
//! single-ray path: every ray's answer must be the one `closest_hit` /
//! `any_hit` give it alone, bit for bit (t, u, v and the triangle, ties
//! included), on random scenes with random coherent packets, and the
//! watertight test on the packet path, on the uniform and the nested grid.

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{Grid, GridSpec, Hit, Layout, Ray, Scratch, Structure, packet_key};
use proptest::prelude::*;
use wasm_check::icosphere;

/// The bits of a closest-hit answer, so that -0.0 and 0.0 differ.
fn bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32)> {
    h.map(|h| (h.t.to_bits(), h.primitive, h.u.to_bits(), h.v.to_bits()))
}

/// Checks both packet queries against the single-ray ones on `rays`.
fn same_as_single(grid: &Grid, rays: &[Ray]) -> Result<(), TestCaseError> {
    same_with(grid, rays, &mut Scratch::new())
}

/// [`same_as_single`] with the caller's scratch.
fn same_with(grid: &Grid, rays: &[Ray], scratch: &mut Scratch) -> Result<(), TestCaseError> {
    let mut hits = vec![None; rays.len()];
    grid.closest_hits(rays, &mut hits, scratch);
    let mut occluded = vec![false; rays.len()];
    grid.any_hits(rays, &mut occluded, scratch);
    for (i, ray) in rays.iter().enumerate() {
        let alone = grid.closest_hit(ray, scratch);
        prop_assert_eq!(bits(hits[i]), bits(alone), "ray {} {:?}", i, ray);
        prop_assert_eq!(occluded[i], grid.any_hit(ray, scratch), "ray {}", i);
    }
    Ok(())
}

/// The packet queries called a tile of 16 rays at a time, as the renderer
/// calls them, with one scratch that alternates between `grids` (it keeps
/// the packet's lanes from call to call): every answer is still the
/// single ray's on its grid.
fn same_in_tiles(grids: [&Grid; 2], rays: &[Ray]) -> Result<(), TestCaseError> {
    let mut scratch = Scratch::new();
    for (n, tile) in rays.chunks(16).enumerate() {
        let order = if n % 2 == 0 {
            grids
        } else {
            [grids[1], grids[0]]
        };
        for grid in order {
            same_with(grid, tile, &mut scratch)?;
        }
    }
    Ok(())
}

/// A random soup of triangles in the unit cube, some large, some tiny,
/// and a closed mesh (shared edges: equal-t ties) among them.
fn soup() -> impl Strategy<Value = Vec<[Vec3; 3]>> {
    let v = || prop::array::uniform3(0.0f32..1.0).prop_map(Vec3::from_array);
    let tri = (v(), v(), v(), 0.02f32..1.0)
        .prop_map(|(a, b, c, s)| [a, a + (b - a) * s, a + (c - a) * s]);
    (prop::collection::vec(tri, 1..120), any::<bool>()).prop_map(|(mut tris, sphere)| {
        if sphere {
            tris.extend(
                icosphere(2)
                    .into_iter()
                    .map(|t| t.map(|p| p * 0.3 + Vec3::splat(0.5))),
            );
        }
        tris
    })
}

/// Coherent rays: a pinhole camera's tile of pixels (shared origin), or
/// rays from nearby points towards one light (shadow rays, `tmax` just
/// short of the light), in the order a sort by [`packet_key`] gives.
fn packet_rays(
    eye: Vec3,
    look: Vec3,
    spread: f32,
    shadow: bool,
    bounds: grid_core::Aabb,
) -> Vec<Ray> {
    let forward = (look - eye).normalize_or(Vec3::Z);
    let right = forward.any_orthonormal_vector();
    let up = forward.cross(right);
    let side = 8usize;
    let mut rays = Vec::new();
    for y in 0..side {
        for x in 0..side {
            let (a, b) = (
                (x as f32 / side as f32 - 0.5) * spread,
                (y as f32 / side as f32 - 0.5) * spread,
            );
            let ray = if shadow {
                // From points near `look` to the light at `eye`.
                let from = look + (right * a + up * b);
                Ray::new(from, eye - from, 1e-4, 0.999)
            } else {
                Ray::from_origin(eye, forward + right * a + up * b)
            };
            if let Ok(r) = ray {
                rays.push(r);
            }
        }
    }
    rays.sort_by_key(|r| packet_key(r.origin(), r.direction(), bounds));
    rays
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn packets_answer_as_single_rays(
        tris in soup(),
        res in 1u64..20_000,
        dense in any::<bool>(),
        nested in any::<bool>(),
        eye in prop::array::uniform3(-1.0f32..2.0).prop_map(Vec3::from_array),
        look in prop::array::uniform3(0.2f32..0.8).prop_map(Vec3::from_array),
        spread in prop_oneof![Just(0.01f32), 0.001f32..0.5, Just(2.0)],
        shadow in any::<bool>(),
    ) {
        let bounds = grid_bounds(&tris, &[]).expect("bounds");
        let spec = GridSpec::cubic(bounds, res).expect("spec");
        let layout = if dense { Layout::Dense } else { Layout::Hashed };
        let structure = if nested { Structure::Nested } else { Structure::Uniform };
        let options = BuildOptions { layout, structure, ..BuildOptions::default() };
        let other = BuildOptions {
            structure: if nested { Structure::Uniform } else { Structure::Nested },
            ..options
        };
        let second = build_grid(tris.clone(), vec![], spec, &other).expect("grid");
        let grid = build_grid(tris, vec![], spec, &options).expect("grid");
        let rays = packet_rays(eye, look, spread, shadow, bounds);
        same_as_single(&grid, &rays)?;
        same_in_tiles([&grid, &second], &rays)?;
    }
}

/// Rays from inside a closed mesh at its vertices and edge midpoints, in
/// packets: none escapes, and each answer is the single ray's.
#[test]
fn packets_are_watertight() {
    let tris = icosphere(4);
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let mut targets: Vec<Vec3> = tris
        .iter()
        .flat_map(|t| (0..3).flat_map(move |i| [t[i], (t[i] + t[(i + 1) % 3]) * 0.5]))
        .collect();
    targets.sort_by_key(|p| packet_key(Vec3::ZERO, *p, bounds));
    let nested = BuildOptions {
        structure: Structure::Nested,
        ..BuildOptions::default()
    };
    for (res, options) in [
        (8u64, BuildOptions::default()),
        (24_000, BuildOptions::default()),
        (8, nested),
        (3_000, nested),
    ] {
        let spec = GridSpec::cubic(bounds, res).expect("spec");
        let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
        let origin = Vec3::new(0.01, -0.02, 0.015);
        let rays: Vec<Ray> = targets
            .iter()
            .map(|&p| Ray::from_origin(origin, p - origin).expect("ray"))
            .collect();
        let mut scratch = Scratch::new();
        let mut hits = vec![None; rays.len()];
        grid.closest_hits(&rays, &mut hits, &mut scratch);
        let escaped = hits.iter().filter(|h| h.is_none()).count();
        assert_eq!(
            escaped,
            0,
            "{escaped} of {} rays escaped at {res}",
            rays.len()
        );
        for (ray, hit) in rays.iter().zip(&hits) {
            assert_eq!(bits(*hit), bits(grid.closest_hit(ray, &mut scratch)));
        }
        let mut occluded = vec![false; rays.len()];
        grid.any_hits(&rays, &mut occluded, &mut scratch);
        assert!(occluded.iter().all(|&o| o));
    }
}

/// The nested grid's sub-walks on the packet path: a fine closed mesh
/// under a coarse top level (every occupied top voxel subdivided), seen by
/// cameras at several distances and spreads and lit by shadow rays; every
/// answer is the single ray's, bit for bit.
#[test]
fn packets_walk_the_sub_grids_as_single_rays_do() {
    let tris = icosphere(5);
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let options = BuildOptions {
        structure: Structure::Nested,
        ..BuildOptions::default()
    };
    for res in [27u64, 200] {
        let spec = GridSpec::cubic(bounds, res).expect("spec");
        let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
        for (eye, spread) in [
            (Vec3::new(0.3, 0.2, 3.0), 0.05f32),
            (Vec3::new(2.5, -1.5, 0.7), 0.2),
            (Vec3::new(-0.2, 4.0, -0.4), 0.01),
            (Vec3::new(1.0, 1.0, 1.0), 0.6),
            (Vec3::new(-0.4, -0.3, -3.0), 0.05),
            (Vec3::new(-2.6, 0.5, -0.8), 0.3),
            (Vec3::new(0.1, -3.5, 0.3), 0.02),
        ] {
            // Looks at the middle and towards the eight corners, so that
            // the packets end in many different top voxels and sub-slices.
            let looks = (0..9).map(|i| match i {
                8 => Vec3::new(0.05, -0.1, 0.02),
                _ => Vec3::new(
                    if i & 1 == 0 { -0.55 } else { 0.5 },
                    if i & 2 == 0 { -0.45 } else { 0.6 },
                    if i & 4 == 0 { -0.5 } else { 0.52 },
                ),
            });
            for look in looks {
                for shadow in [false, true] {
                    let rays = packet_rays(eye, look, spread, shadow, bounds);
                    if let Err(e) = same_as_single(&grid, &rays) {
                        panic!(
                            "res {res}, eye {eye}, look {look}, spread {spread}, shadow {shadow}: {e}"
                        );
                    }
                }
            }
        }
    }
}
