//! Adversarial scenes (issue 7): each must build within its memory budget
//! and answer every ray exactly as brute force does (`intersect_triangle`
//! against every triangle: same hit or miss, the same nearest t). Also the
//! loader's answers to malformed files, and watertightness on the shared
//! closed models.

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, empty_bounds, grid_bounds};
use grid_core::{Grid, GridSpec, Layout, Ray, Scratch, Structure, intersect_triangle};
use gridtrace_tests::shared;
use protocol::SplitMix64;
use rayon::prelude::*;
use scene::{GridOptions, LoadOptions, Mesh, MeshGrid, SceneError, load_obj, load_obj_bytes};

/// The nearest t over all triangles, by brute force.
fn brute(tris: &[[Vec3; 3]], ray: &Ray) -> Option<f32> {
    tris.iter()
        .filter_map(|t| intersect_triangle(ray, t))
        .map(|h| h.t)
        .min_by(f32::total_cmp)
}

/// Rays for a scene: a third free (random origin around the box, random
/// target in it), the rest aimed at a random point of a random triangle,
/// half of those exactly at a vertex or an edge midpoint.
fn rays_for(tris: &[[Vec3; 3]], lo: Vec3, hi: Vec3, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let centre = (lo + hi) * 0.5;
    let size = (hi - lo).max_element().max(f32::MIN_POSITIVE);
    (0..count)
        .filter_map(|i| {
            let dir = Vec3::new(
                rng.range_f32(-1.0, 1.0),
                rng.range_f32(-1.0, 1.0),
                rng.range_f32(-1.0, 1.0),
            );
            let o = centre + dir * size * 1.5;
            let target = if tris.is_empty() || i % 3 == 0 {
                rng.point_in(lo, hi)
            } else {
                let t = tris[rng.next_u64() as usize % tris.len()];
                match i % 6 {
                    1 => t[rng.next_u64() as usize % 3],
                    2 => {
                        let k = rng.next_u64() as usize % 3;
                        (t[k] + t[(k + 1) % 3]) * 0.5
                    }
                    _ => {
                        let (a, b) = (rng.next_f32(), rng.next_f32());
                        let (a, b) = if a + b > 1.0 {
                            (1.0 - a, 1.0 - b)
                        } else {
                            (a, b)
                        };
                        t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b
                    }
                }
            };
            Ray::from_origin(o, target - o).ok()
        })
        .collect()
}

/// Every ray gives brute force's answer, from both queries. Returns the
/// number of rays that hit.
fn assert_agrees(grid: &Grid, rays: &[Ray], what: &str) -> usize {
    let tris = grid.triangles();
    let hits: Vec<usize> = rays
        .par_chunks(256)
        .map_init(Scratch::new, |scratch, chunk| {
            let mut hits = 0;
            for ray in chunk {
                let expected = brute(tris, ray);
                let hit = grid.closest_hit(ray, scratch);
                assert_eq!(hit.map(|h| h.t), expected, "{what}: closest hit of {ray:?}");
                assert_eq!(
                    grid.any_hit(ray, scratch),
                    expected.is_some(),
                    "{what}: any hit of {ray:?}"
                );
                hits += usize::from(expected.is_some());
            }
            hits
        })
        .collect();
    hits.iter().sum()
}

fn mesh_of(tris: &[[Vec3; 3]]) -> Mesh {
    let positions: Vec<Vec3> = tris.iter().flatten().copied().collect();
    let indices = (0..tris.len() as u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    Mesh::from_triangles(positions, indices).expect("valid mesh")
}

/// Builds with the automatic resolution within `budget`, checks the grid
/// and its size, and compares `rays` rays with brute force.
fn check_auto(tris: Vec<[Vec3; 3]>, budget: u64, rays: usize, what: &str) -> (MeshGrid, usize) {
    let mesh = mesh_of(&tris);
    let options = GridOptions {
        memory_budget: budget,
        ..GridOptions::default()
    };
    let built = MeshGrid::build(&mesh, what, &options).unwrap_or_else(|e| panic!("{what}: {e}"));
    let bytes = built.grid.memory_bytes().total() as u64;
    assert!(
        bytes <= budget,
        "{what}: {bytes} bytes over the budget {budget}"
    );
    let b = built.grid.spec().bounds();
    let rays = rays_for(&tris, b.min(), b.max(), rays, 7);
    let hits = assert_agrees(&built.grid, &rays, what);
    (built, hits)
}

fn load(file: &str) -> Vec<[Vec3; 3]> {
    let path = shared().root().join("scenes").join(file);
    load_obj(&path, &LoadOptions::TRIANGLES)
        .unwrap_or_else(|e| panic!("{e}"))
        .triangle_soup()
}

#[test]
fn all_triangles_span_the_whole_box() {
    // 2000 large triangles, each with a vertex near three different corners
    // of the unit cube: every one overlaps most voxels of any grid.
    let mut rng = SplitMix64::new(1);
    let corners: Vec<Vec3> = (0..8)
        .map(|c| Vec3::new((c & 1) as f32, ((c >> 1) & 1) as f32, ((c >> 2) & 1) as f32))
        .collect();
    let tris: Vec<[Vec3; 3]> = (0..2000)
        .map(|_| {
            let mut pick = || {
                corners[rng.next_u64() as usize % 8] + rng.point_in(Vec3::ZERO, Vec3::splat(0.01))
            };
            [pick(), pick(), pick()]
        })
        .collect();
    let budget = 64 << 20;
    let (built, hits) = check_auto(tris, budget, 3000, "spanning");
    assert!(hits > 2000, "{hits} hits");
    // Nearly every voxel lists nearly every triangle: the grid stays coarse.
    assert!(built.grid.references() as u64 * 4 <= budget);
}

#[test]
fn teapot_in_a_stadium() {
    // The teapot (about 32 units wide) inside a stadium 10^5 units across:
    // a floor and four walls of two triangles each, the scene the peers
    // bench times (`--stadium`).
    let mut tris = load("teapot.obj");
    let teapot = tris.len();
    tris.extend(protocol::stadium_soup());
    let budget = 256 << 20;
    let (built, _) = check_auto(tris.clone(), budget, 3000, "stadium");
    // Rays from around the teapot at its triangles: the dense part.
    let pot = &tris[..teapot];
    let rays = rays_for(pot, Vec3::splat(-20.0), Vec3::splat(20.0), 20_000, 3);
    let hits = assert_agrees(&built.grid, &rays, "stadium, at the teapot");
    assert!(hits >= 12_000, "{hits} hits");
    // The nested grid gives the teapot's top voxel a child grid (issue
    // 14): the same answers as brute force, at the teapot and everywhere.
    let options = GridOptions {
        memory_budget: budget,
        structure: Structure::Nested,
        nested: grid_build::NestedOptions {
            child_grids: true,
            ..grid_build::NestedOptions::default()
        },
        ..GridOptions::default()
    };
    let nested = MeshGrid::build(&mesh_of(&tris), "stadium", &options).expect("builds");
    assert!(
        nested.grid.child_grids() >= 1,
        "the teapot gets a child grid"
    );
    nested.grid.validate().expect("valid");
    assert!(nested.grid.memory_bytes().total() as u64 <= budget);
    assert_eq!(assert_agrees(&nested.grid, &rays, "nested stadium"), hits);
    let b = nested.grid.spec().bounds();
    let around = rays_for(&tris, b.min(), b.max(), 3000, 7);
    assert_agrees(&nested.grid, &around, "nested stadium, anywhere");
    // And from its bytes, owned and in place.
    let bytes = nested.grid.to_bytes();
    let loaded = Grid::from_bytes(&bytes).expect("loads");
    assert_eq!(loaded.child_grids(), nested.grid.child_grids());
    assert_eq!(assert_agrees(&loaded, &rays, "loaded stadium"), hits);
    let words: Vec<u32> = bytes
        .chunks_exact(4)
        .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
        .collect();
    let view = grid_core::GridView::in_place(bytemuck::cast_slice(&words)).expect("in place");
    assert_eq!(view.child_grids(), nested.grid.child_grids());
    assert_eq!(view.to_bytes(), bytes);
    let (mut s, mut t) = (Scratch::new(), Scratch::new());
    for ray in &rays {
        assert_eq!(
            view.closest_hit(ray, &mut s),
            loaded.closest_hit(ray, &mut t)
        );
    }
}

#[test]
fn a_million_coincident_triangles() {
    let t = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.2),
        Vec3::new(0.0, 1.0, 0.4),
    ];
    let mesh = Mesh::from_triangles(t.to_vec(), vec![[0, 1, 2]; 1_000_000]).expect("mesh");
    let budget = 512 << 20;
    let options = GridOptions {
        memory_budget: budget,
        ..GridOptions::default()
    };
    let built = MeshGrid::build(&mesh, "coincident", &options).expect("builds");
    let grid = &built.grid;
    assert!(grid.memory_bytes().total() as u64 <= budget);
    let mut scratch = Scratch::new();
    let mut rng = SplitMix64::new(5);
    for _ in 0..32 {
        let (a, b) = (rng.next_f32(), rng.next_f32());
        let inside = a + b < 0.99;
        let target = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b;
        let o = target + Vec3::new(0.3, -0.2, 2.0);
        let ray = Ray::from_origin(o, target - o).expect("ray");
        let expected = intersect_triangle(&ray, &t).map(|h| h.t);
        assert!(
            expected.is_some() || !inside,
            "{ray:?} passes inside the triangle"
        );
        assert_eq!(grid.closest_hit(&ray, &mut scratch).map(|h| h.t), expected);
        assert_eq!(grid.any_hit(&ray, &mut scratch), expected.is_some());
    }
}

#[test]
fn a_scene_flat_in_one_axis() {
    // A 100 × 100 triangulated sheet at z = 0 (zero extent in z before
    // padding): the builder must neither loop nor blow the budget, and
    // rays in the sheet's plane must miss it as brute force does.
    let n = 100;
    let p = |i: u32, j: u32| Vec3::new(i as f32 / n as f32, j as f32 / n as f32, 0.0);
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            tris.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    let (built, hits) = check_auto(tris.clone(), 64 << 20, 4000, "flat");
    assert!(hits > 2500, "{hits}");
    assert_eq!(
        built.grid.spec().resolution()[2],
        1,
        "{:?}",
        built.grid.spec()
    );
    let mut rng = SplitMix64::new(9);
    let in_plane: Vec<Ray> = (0..500)
        .filter_map(|_| {
            let o = Vec3::new(rng.range_f32(-1.0, 2.0), rng.range_f32(-1.0, 2.0), 0.0);
            let d = Vec3::new(rng.range_f32(-1.0, 1.0), rng.range_f32(-1.0, 1.0), 0.0);
            Ray::from_origin(o, d).ok()
        })
        .collect();
    assert_agrees(&built.grid, &in_plane, "flat, in-plane rays");

    // One big quad in a flat box under a small budget: the case the OBJ
    // fuzzer found, where the budget retries never shrank the grid.
    let quad = vec![
        [
            Vec3::new(1.0, 0.0, -1.04),
            Vec3::new(-0.99, 0.0, -1.04),
            Vec3::new(1.0, 1.99, -1.04),
        ],
        [
            Vec3::new(1.0, 0.0, -1.04),
            Vec3::new(1.0, 1.99, -1.04),
            Vec3::new(-1.02, 1.99, -1.04),
        ],
    ];
    check_auto(quad, 16 << 20, 2000, "flat quad, 16 MiB");
}

#[test]
fn a_single_triangle() {
    let t = [
        Vec3::new(0.2, -0.3, 0.1),
        Vec3::new(1.0, 0.1, -0.2),
        Vec3::new(-0.4, 0.9, 0.5),
    ];
    let (_, hits) = check_auto(vec![t], 1 << 20, 3000, "single");
    assert!(hits > 1000, "{hits}");
}

#[test]
fn an_empty_scene() {
    // As a file: refused, with the reason.
    let err = load_obj_bytes(
        "empty.obj",
        b"# nothing\nv 1 2 3\n",
        &|_| None,
        &LoadOptions::TRIANGLES,
    )
    .expect_err("an OBJ without faces is refused");
    assert!(
        matches!(err, SceneError::Empty { vertices: 1, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("no faces"), "{err}");
    // As arrays: a grid over the default box in which every ray misses.
    assert_eq!(grid_bounds(&[], &[]), None);
    let grid = build_grid(
        vec![],
        vec![],
        GridSpec::uniform(empty_bounds(), 4).expect("spec"),
        &BuildOptions::default(),
    )
    .expect("empty grid");
    let rays = rays_for(&[], Vec3::splat(-0.5), Vec3::splat(0.5), 1000, 2);
    assert_eq!(assert_agrees(&grid, &rays, "empty"), 0);
    let mesh = Mesh::from_triangles(vec![], vec![]).expect("empty mesh");
    let built = MeshGrid::build(&mesh, "empty", &GridOptions::default()).expect("empty grid");
    assert_eq!(assert_agrees(&built.grid, &rays, "empty mesh"), 0);
}

#[test]
fn tiny_huge_and_far_coordinates() {
    // The low-resolution bunny at 1e-6, 1e6, and translated 1e5 from the
    // origin (size 1 and size 1e3 there), in both layouts. At size 1e-3 and
    // 1e5 from the origin its detail is below f32's spacing there (1/128):
    // its triangles collapse to slivers and points, which are never hit, and
    // the grid must still agree.
    let base = load("bunny_lowres.obj");
    let b = grid_bounds(&base, &[]).expect("bounds");
    let (c, size) = ((b.min() + b.max()) * 0.5, b.extent().max_element());
    for (scale, shift) in [
        (1e-6f32, 0.0f32),
        (1e6, 0.0),
        (1.0, 1e5),
        (1e3, 1e5),
        (1e-3, 1e5),
    ] {
        let tris: Vec<[Vec3; 3]> = base
            .iter()
            .map(|t| t.map(|v| (v - c) / size * scale + Vec3::splat(shift)))
            .collect();
        for layout in [Layout::Hashed, Layout::Dense] {
            let bounds = grid_bounds(&tris, &[]).expect("bounds");
            let spec = GridSpec::cubic(bounds, 4 * tris.len() as u64).expect("spec");
            let options = BuildOptions {
                layout,
                ..BuildOptions::default()
            };
            let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
            grid.validate().expect("valid");
            let rays = rays_for(&tris, bounds.min(), bounds.max(), 1500, 11);
            let what = format!("bunny at scale {scale} shifted {shift} ({layout:?})");
            let hits = assert_agrees(&grid, &rays, &what);
            let resolvable = scale / shift.max(1.0) > 1e-4;
            assert!(hits > 750 || !resolvable, "{what}: {hits}");
        }
    }
}

#[test]
fn malformed_obj_files_give_errors_naming_file_and_line() {
    let cases: [(&[u8], &str); 7] = [
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "bad.obj:4:"),
        (b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "bad.obj:2:"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "bad.obj:4:"),
        (b"v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", "bad.obj:2:"),
        (b"v 0 0 0\n\0\n", "bad.obj:2:"),
        (b"v 0 0 0\n\xff\n", "bad.obj:2:"),
        (b"v 0 0\nf 1 1 1\n", "bad.obj:1:"),
    ];
    for (text, prefix) in cases {
        let err = load_obj_bytes("bad.obj", text, &|_| None, &LoadOptions::TRIANGLES)
            .expect_err("malformed");
        let message = err.to_string();
        assert!(
            message.starts_with(prefix),
            "{message:?} for {:?}",
            String::from_utf8_lossy(text)
        );
    }
}

/// Every `every`-th vertex and edge midpoint around which the surface is
/// closed and not folded, with its outward normal (area-weighted sum of the
/// incident triangles' normals). Closed: the point is on no boundary edge
/// (an edge of only one triangle), so no hole touches it. Not folded: every
/// incident triangle faces the same side as that normal, so seen along the
/// normal the triangles around the point cover a disk around it and a ray
/// aimed there must hit (a fold would let it pass just beside, legitimately).
fn closed_targets(tris: &[[Vec3; 3]], every: usize) -> Vec<(Vec3, Vec3)> {
    use std::collections::{HashMap, HashSet};
    type Key = [u32; 3];
    let key = |v: Vec3| v.to_array().map(f32::to_bits);
    let edge = |a: Vec3, b: Vec3| {
        let (a, b) = (key(a), key(b));
        if a < b { (a, b) } else { (b, a) }
    };
    let mut edges: HashMap<(Key, Key), u32> = HashMap::new();
    for t in tris {
        for i in 0..3 {
            *edges.entry(edge(t[i], t[(i + 1) % 3])).or_default() += 1;
        }
    }
    let mut on_boundary: HashSet<Key> = HashSet::new();
    for (&(a, b), &n) in &edges {
        if n != 2 {
            on_boundary.insert(a);
            on_boundary.insert(b);
        }
    }
    // Per target point: the incident triangles' normals, in first-seen order.
    let mut order: Vec<(Key, Vec3, bool)> = Vec::new();
    let mut fans: HashMap<Key, Vec<Vec3>> = HashMap::new();
    for t in tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            let closed_edge = edges[&edge(a, b)] == 2;
            for (p, closed) in [
                (a, !on_boundary.contains(&key(a))),
                ((a + b) * 0.5, closed_edge),
            ] {
                let fan = fans.entry(key(p)).or_default();
                if fan.is_empty() {
                    order.push((key(p), p, closed));
                }
                fan.push(n);
            }
        }
    }
    order
        .iter()
        .enumerate()
        .filter(|(i, (_, _, closed))| i % every == 0 && *closed)
        .filter_map(|(_, (k, p, _))| {
            let fan = &fans[k];
            let n = fan.iter().sum::<Vec3>().try_normalize()?;
            fan.iter().all(|f| f.dot(n) > 0.0).then_some((*p, n))
        })
        .collect()
}

/// Whether `p` is inside the closed mesh: odd crossings along three rays.
fn inside(tris: &[[Vec3; 3]], p: Vec3) -> bool {
    let votes = [
        Vec3::new(1.0, 0.13, 0.07),
        Vec3::new(-0.11, 1.0, 0.05),
        Vec3::new(0.09, -0.03, -1.0),
    ]
    .iter()
    .filter(|&&d| {
        let ray = Ray::from_origin(p, d).expect("ray");
        tris.iter()
            .filter(|t| intersect_triangle(&ray, t).is_some())
            .count()
            % 2
            == 1
    })
    .count();
    votes >= 2
}

/// Rays from outside along each target's normal hit; rays from each inside
/// origin to the targets never escape (if the mesh is closed).
fn check_watertight(name: &str, tris: Vec<[Vec3; 3]>, every: usize, closed: bool) -> usize {
    let targets = closed_targets(&tris, every);
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let size = bounds.extent().max_element();
    let grid = MeshGrid::build(&mesh_of(&tris), name, &GridOptions::default())
        .expect("grid")
        .grid;
    let missed: usize = targets
        .par_iter()
        .map_init(Scratch::new, |s, &(p, n)| {
            let o = p + n * (0.05 * size);
            let ray = Ray::from_origin(o, p - o).expect("ray");
            usize::from(grid.closest_hit(&ray, s).is_none_or(|h| h.t > 1.0 + 1e-4))
        })
        .sum();
    assert_eq!(
        missed,
        0,
        "{name}: {missed} of {} rays from outside missed",
        targets.len()
    );
    let mut rays = targets.len();
    if closed {
        let mut rng = SplitMix64::new(3);
        let mut origins = Vec::new();
        while origins.len() < 3 {
            let p = rng.point_in(bounds.min(), bounds.max());
            if inside(&tris, p) {
                origins.push(p);
            }
        }
        for o in origins {
            let escaped: usize = targets
                .par_iter()
                .map_init(Scratch::new, |s, &(p, _)| {
                    let ray = Ray::from_origin(o, p - o).expect("ray");
                    usize::from(grid.closest_hit(&ray, s).is_none())
                })
                .sum();
            assert_eq!(escaped, 0, "{name}: {escaped} rays from inside {o} escaped");
            rays += targets.len();
        }
    }
    rays
}

#[test]
fn watertight_on_the_shared_models() {
    // bunny_lowres: closed (every edge has two triangles), so both ways.
    let rays = check_watertight("bunny_lowres", load("bunny_lowres.obj"), 1, true);
    assert!(rays > 20_000, "{rays}");
    // bunny.obj has 223 boundary edges (holes in its base) and the dragon
    // "has some holes": rays from inside may leave through those, so only
    // rays from outside, at targets away from any boundary edge.
    let rays = check_watertight("bunny", load("bunny.obj"), 2, false);
    assert!(rays > 40_000, "{rays}");
}

#[test]
#[ignore = "loads the 871k-triangle dragon (about 30 s in a debug build); .ci/run runs it with --ignored"]
fn watertight_on_the_dragon() {
    let rays = check_watertight("dragon", load("dragon.obj"), 20, false);
    assert!(rays > 50_000, "{rays}");
}

#[test]
fn a_box_whose_f32_extent_rounds_off_its_face() {
    // Found by fuzzing `Grid::from_bytes`: max − min of this box rounds to
    // f32 5877.519, so voxels sized from the f32 extent ended at z = 0
    // instead of 6.1e-10, and the triangle at z = 0, strictly inside the
    // box, lay on the walk's far face and was missed.
    let bounds = grid_core::Aabb::new(
        Vec3::new(-1e-5, -1e-5, -5877.519),
        Vec3::new(1.00001, 1.00001, 6.1035155e-10),
    )
    .expect("box");
    let tri = vec![[Vec3::ZERO, Vec3::X, Vec3::Y]];
    let spec = GridSpec::new(bounds, [3, 2, 1]).expect("spec");
    let grid = build_grid(tri.clone(), vec![], spec, &BuildOptions::default()).expect("grid");
    let ray = Ray::from_origin(
        Vec3::new(-1.00001, -1.00001, -6.1035155e-10),
        Vec3::new(1.00001, 1.00001, 6.1035155e-10),
    )
    .expect("ray");
    assert_eq!(brute(&tri, &ray), Some(1.0));
    assert_agrees(&grid, &[ray], "f32 extent");
}

#[test]
fn the_triangle_test_reports_no_hit_that_exact_arithmetic_rejects() {
    // Found by the build_trace fuzzer. From 1e12 away the watertight test's
    // f32 vertices-minus-origin are off by up to ulp(1e12) = 65536, and the
    // f32 edge functions alone accepted this ray, which in exact rational
    // arithmetic passes outside the triangle (barycentric v = -4.3e-5,
    // about 16000 units beyond the edge) at t = 1 - 6.5e-13. Their error
    // bound is larger than that here, so the exact predicate decides
    // (issue 19): no hit.
    let ray = Ray::from_origin(
        Vec3::new(-452112420000.0, -910465960000.0, 326149080000.0),
        Vec3::new(451575550000.0, 909929100000.0, -326149080000.0),
    )
    .expect("ray");
    let tri = [
        Vec3::new(-536854530.0, -536870900.0, 0.0),
        Vec3::new(0.0, 0.0, 16384.0),
        Vec3::new(0.0, -377470980.0, 0.0),
    ];
    assert_eq!(intersect_triangle(&ray, &tri), None);
}
