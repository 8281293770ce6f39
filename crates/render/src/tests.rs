//! Whole-renderer tests on tiny scenes, against values worked out by hand
//! or by an independent f64 ray caster.

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use glam::{DVec3, Vec3};
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{Grid, GridSpec, Polygon};
use scene::{Camera, LoadOptions, Mesh, PointLight, load_obj, load_obj_bytes};

use crate::{Aov, Frame, RenderSettings, Scene, SceneMismatch, render, to_srgb8};

/// A grid over `mesh`'s triangles, or (with `polygons`) its faces.
fn grid_of(mesh: &Mesh, polygons: bool) -> Grid {
    let polygons_wanted = polygons;
    let (triangles, polygons): (Vec<[Vec3; 3]>, Vec<Polygon>) = if polygons {
        let polygons = mesh
            .faces()
            .enumerate()
            .map(|(f, face)| {
                let vertices = face
                    .vertices
                    .iter()
                    .map(|&v| mesh.positions()[v as usize])
                    .collect();
                Polygon::new(f, vertices).unwrap()
            })
            .collect();
        (Vec::new(), polygons)
    } else {
        let triangles = (0..mesh.triangle_count())
            .map(|t| mesh.triangle_positions(t))
            .collect();
        (triangles, Vec::new())
    };
    let bounds = grid_bounds(&triangles, &polygons).unwrap();
    let primitives = (triangles.len() + polygons.len()) as u64;
    let spec = GridSpec::cubic(bounds, 8 * primitives.max(8)).unwrap();
    let grid = build_grid(triangles, polygons, spec, &BuildOptions::default()).unwrap();
    // The builder numbered the polygons 0..P, one per face in order; the
    // mesh numbers its faces traced whole after its triangles.
    if polygons_wanted {
        grid.renumbered(|i| mesh.polygon_number(i))
    } else {
        grid
    }
}

/// A mesh from OBJ and MTL text (the OBJ names its library `t.mtl`).
fn mesh_of(obj: &str, mtl: &str) -> Mesh {
    load_text(obj, mtl, &LoadOptions::default())
}

fn load_text(obj: &str, mtl: &str, options: &LoadOptions) -> Mesh {
    let mtl = mtl.as_bytes().to_vec();
    let read = move |name: &str| (name == "t.mtl").then(|| mtl.clone());
    load_obj_bytes("t.obj", obj.as_bytes(), &read, options).unwrap()
}

fn settings(width: u32, height: u32) -> RenderSettings {
    RenderSettings {
        width,
        height,
        ..RenderSettings::default()
    }
}

fn run(scene: &Scene, camera: &Camera, settings: &RenderSettings) -> Frame {
    render(scene, camera, settings, &|_, _| {}, &AtomicBool::new(false)).unwrap()
}

/// A frame's colours and depths as bits, to compare frames exactly.
fn frame_bits(f: &Frame) -> Vec<u32> {
    f.rgb
        .iter()
        .flatten()
        .chain(&f.depth)
        .map(|c| c.to_bits())
        .collect()
}

fn pixel(frame: &Frame, x: u32, y: u32) -> Vec3 {
    Vec3::from_array(frame.rgb[(y * frame.width + x) as usize])
}

fn close(a: Vec3, b: Vec3, tolerance: f32) -> bool {
    (a - b).abs().max_element() <= tolerance * (1.0 + b.abs().max_element())
}

/// Möller–Trumbore in f64: the ray parameter and the smallest barycentric
/// coordinate (negative outside), or `None` if the ray misses the plane.
fn intersect(o: DVec3, d: DVec3, [a, b, c]: [DVec3; 3]) -> Option<(f64, f64)> {
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() <= 1e-12 * e1.length() * e2.length() * d.length() {
        return None;
    }
    let s = o - a;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    Some((t, u.min(v).min(1.0 - u - v)))
}

#[test]
fn two_triangles_and_a_light_match_an_independent_ray_caster() {
    // The same picture at every scale and far from the origin (radiance is
    // scale-free with the intensity growing as the square of the scale).
    // At 1e5 an f32 ulp is 1/128, and Wächter and Binder's offsets are 256
    // ulps, 2 units: the scene there is 10 times larger so the blocker
    // stands well above that, and the comparison is looser for the
    // quantised positions.
    for (scale, shift, tolerance) in [
        (1.0f32, 0.0f32, 1e-4f32),
        (1e-6, 0.0, 1e-4),
        (1e6, 0.0, 1e-4),
        (10.0, 1e5, 1e-2),
    ] {
        two_triangles_and_a_light(scale, Vec3::splat(shift), tolerance);
    }
}

/// A floor triangle and, above it, a smaller triangle casting a shadow;
/// both face up and have the default material (Kd 0.8, no highlight).
fn two_triangles_and_a_light(scale: f32, shift: Vec3, tolerance: f32) {
    let place = |v: Vec3| v * scale + shift;
    let positions: Vec<Vec3> = [
        Vec3::new(-4.0, 0.0, 4.0),
        Vec3::new(4.0, 0.0, 4.0),
        Vec3::new(0.0, 0.0, -4.0),
        Vec3::new(-0.5, 1.0, 0.5),
        Vec3::new(0.5, 1.0, 0.5),
        Vec3::new(0.0, 1.0, -0.5),
    ]
    .map(place)
    .to_vec();
    let mesh = Mesh::from_triangles(positions.clone(), vec![[0, 1, 2], [3, 4, 5]]).unwrap();
    let light = PointLight {
        position: place(Vec3::new(0.3, 3.0, 0.2)),
        intensity: Vec3::new(5.0, 4.0, 3.0) * scale * scale,
    };
    let ambient = Vec3::splat(0.05);
    let scene = Scene::new(grid_of(&mesh, false), mesh)
        .unwrap()
        .with_lights(vec![light])
        .with_ambient(ambient);
    let camera = Camera::new(place(Vec3::new(0.0, 6.0, 3.0)), shift, Vec3::Y, 45.0).unwrap();
    let (w, h) = (64, 48);
    let frame = run(&scene, &camera, &settings(w, h));

    let tri = |i: usize| {
        [
            positions[i].as_dvec3(),
            positions[i + 1].as_dvec3(),
            positions[i + 2].as_dvec3(),
        ]
    };
    let (floor, blocker) = (tri(0), tri(3));
    let kd = 0.8;
    let (mut lit, mut shadowed, mut background) = (0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let ray = camera.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
            let (o, d) = (ray.origin().as_dvec3(), ray.direction().as_dvec3());
            let hits = [floor, blocker].map(|t| intersect(o, d, t).filter(|&(t, _)| t > 0.0));
            let nearest = hits
                .iter()
                .enumerate()
                .filter_map(|(i, h)| h.map(|h| (i, h)))
                .filter(|(_, (_, inside))| *inside >= 0.0)
                .min_by(|a, b| a.1.0.total_cmp(&b.1.0));
            // Rays this close to an edge may go either way.
            let near_edge = hits.iter().flatten().any(|(_, inside)| inside.abs() < 1e-2);
            if near_edge {
                continue;
            }
            let got = pixel(&frame, x, y);
            let Some((which, (t, _))) = nearest else {
                assert_eq!(got, crate::DEFAULT_BACKGROUND, "{scale}: pixel {x} {y}");
                background += 1;
                continue;
            };
            let p = o + d * t;
            let to_light = light.position.as_dvec3() - p;
            let blocked = which == 0
                && match intersect(p, to_light, blocker) {
                    Some((s, inside)) if s > 0.0 && s < 1.0 => {
                        if inside.abs() < 1e-2 {
                            continue;
                        }
                        inside >= 0.0
                    }
                    _ => false,
                };
            let r2 = to_light.length_squared();
            let cos = to_light.normalize().y;
            let direct = if blocked {
                0.0
            } else {
                kd / std::f64::consts::PI * cos / r2
            };
            let expected =
                (ambient.as_dvec3() * kd + light.intensity.as_dvec3() * direct).as_vec3();
            assert!(
                close(got, expected, tolerance),
                "{scale} {shift}: pixel {x} {y}: {got} vs {expected} (blocked {blocked})"
            );
            if blocked {
                shadowed += 1;
            } else {
                lit += 1;
            }
        }
    }
    assert!(
        lit > 500 && shadowed > 20 && background > 50,
        "{scale}: {lit} {shadowed} {background}"
    );
}

/// A mirror floor seen from above, reflecting a green emissive wall behind
/// it; no lights and no ambient, so every colour comes from the wall.
const MIRROR_OBJ: &str = "mtllib t.mtl\n\
    v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\n\
    v -10 0 -3\nv 10 0 -3\nv 10 10 -3\nv -10 10 -3\n\
    usemtl mirror\nf 1 4 3\nf 1 3 2\n\
    usemtl wall\nf 5 6 7\nf 5 7 8\n";
const MIRROR_MTL: &str = "newmtl mirror\nKd 0 0 0\nKs 0.9 0.9 0.9\nNs 100\n\
    newmtl wall\nKd 0 0 0\nKe 0 1 0\n";

#[test]
fn a_mirror_shows_the_reflected_colour() {
    let mesh = mesh_of(MIRROR_OBJ, MIRROR_MTL);
    let scene = Scene::new(grid_of(&mesh, false), mesh)
        .unwrap()
        .with_lights(Vec::new())
        .with_background(Vec3::new(0.0, 0.0, 0.5));
    assert_eq!(scene.ambient(), Vec3::ZERO, "no lights, no ambient");
    let camera = Camera::new(Vec3::new(0.0, 1.0, 3.0), Vec3::ZERO, Vec3::Y, 40.0).unwrap();
    let mut s = settings(32, 32);
    let frame = run(&scene, &camera, &s);
    // The centre ray hits the mirror at the origin and reflects onto the
    // wall at (0, 1, -3).
    assert!(
        close(pixel(&frame, 16, 16), Vec3::new(0.0, 0.9, 0.0), 1e-6),
        "{}",
        pixel(&frame, 16, 16)
    );
    // The bottom rows see the mirror reflect the wall too.
    assert!(close(pixel(&frame, 16, 30), Vec3::new(0.0, 0.9, 0.0), 1e-6));
    s.reflections = false;
    let flat = run(&scene, &camera, &s);
    assert_eq!(pixel(&flat, 16, 16), Vec3::ZERO);
    s.reflections = true;
    s.max_depth = 0;
    assert_eq!(
        pixel(&run(&scene, &camera, &s), 16, 16),
        Vec3::ZERO,
        "no bounces allowed"
    );
}

/// Two glass sheets (the front facing the camera, the back facing away)
/// in front of a red emissive wall.
const GLASS_OBJ: &str = "mtllib t.mtl\n\
    v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n\
    v -1 -1 -0.2\nv 1 -1 -0.2\nv 1 1 -0.2\nv -1 1 -0.2\n\
    v -5 -5 -2\nv 5 -5 -2\nv 5 5 -2\nv -5 5 -2\n\
    usemtl glass\nf 1 2 3\nf 1 3 4\nf 5 7 6\nf 5 8 7\n\
    usemtl wall\nf 9 10 11\nf 9 11 12\n";

#[test]
fn glass_transmits_with_fresnel_losses() {
    for glass in ["Kd 0 0 0\nNi 1.5\nd 0", "Kd 0 0 0\nNi 1.5\nillum 7"] {
        let mtl = format!("newmtl glass\n{glass}\nnewmtl wall\nKd 0 0 0\nKe 1 0 0\n");
        let mesh = mesh_of(GLASS_OBJ, &mtl);
        let scene = Scene::new(grid_of(&mesh, false), mesh)
            .unwrap()
            .with_lights(Vec::new())
            .with_background(Vec3::ZERO);
        let camera = Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 30.0).unwrap();
        let mut s = settings(33, 33);
        // At normal incidence each interface passes T = 0.96 and reflects
        // R = 0.04; light reaches the eye through both sheets directly and
        // after 2, 4, … reflections between them: T² / (1 - R²).
        let frame = run(&scene, &camera, &s);
        let centre = pixel(&frame, 16, 16);
        let expected = 0.96 * 0.96 / (1.0 - 0.04 * 0.04);
        assert!(
            close(centre, Vec3::new(expected, 0.0, 0.0), 1e-5),
            "{glass}: {centre}"
        );
        // Two bounces: the ray reaches the wall through both sheets, but
        // what the back sheet reflects ends at the front sheet: T².
        s.max_depth = 2;
        let direct = pixel(&run(&scene, &camera, &s), 16, 16);
        assert!(
            close(direct, Vec3::new(0.96 * 0.96, 0.0, 0.0), 1e-5),
            "{glass}: {direct}"
        );
        s.max_depth = 5;
        // Beside the glass, the wall as it is.
        assert!(close(pixel(&frame, 1, 16), Vec3::X, 1e-6));
        s.refraction = false;
        assert_eq!(
            pixel(&run(&scene, &camera, &s), 16, 16),
            Vec3::ZERO,
            "opaque black glass"
        );
    }
}

#[test]
fn offsets_keep_a_floor_free_of_self_shadowing_at_any_scale() {
    for (scale, shift) in [
        (1e-6f32, 0.0f32),
        (1.0, 0.0),
        (1e6, 0.0),
        (1.0, 1e5),
        (1e3, -3e4),
        (1e4, 0.0),
    ] {
        // A bumpy floor: a grid of triangles at slightly different heights
        // so shadow rays leave at many angles and positions.
        let n = 6;
        let mut positions = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let bump = ((i * 7 + j * 3) % 5) as f32 * 0.01;
                positions.push(
                    Vec3::new(i as f32 / n as f32 - 0.5, bump, j as f32 / n as f32 - 0.5) * scale
                        + shift,
                );
            }
        }
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let v = |i: u32, j: u32| j * (n + 1) + i;
                triangles.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
                triangles.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
            }
        }
        let mesh = Mesh::from_triangles(positions, triangles).unwrap();
        let grid = grid_of(&mesh, false);
        let scene = Scene::new(grid, mesh).unwrap();
        let centre = (scene.bounds().min() + scene.bounds().max()) * 0.5;
        // Overhead, and low and to the side, where the shadow ray's
        // dominant axis is not the floor's normal (the hard case for a fixed
        // epsilon, whose error grows with the coordinates along that axis).
        for direction in [Vec3::new(0.1, 1.0, 0.2), Vec3::new(1.0, 0.9, 0.3)] {
            let light = PointLight {
                position: centre + direction * scale,
                intensity: Vec3::splat(scale * scale),
            };
            // No ambient: a shadowed pixel is black.
            let scene = scene
                .clone()
                .with_lights(vec![light])
                .with_ambient(Vec3::ZERO);
            let eye = centre + Vec3::new(0.0, 0.8, 0.6) * scale;
            let camera = Camera::new(eye, centre, Vec3::Y, 50.0).unwrap();
            let frame = run(&scene, &camera, &settings(40, 40));
            let floor: Vec<&[f32; 3]> = frame
                .rgb
                .iter()
                .zip(&frame.depth)
                .filter(|(_, d)| d.is_finite())
                .map(|(c, _)| c)
                .collect();
            assert!(
                floor.len() > 800,
                "{scale} {shift}: the floor fills the view"
            );
            let dark = floor.iter().filter(|c| c[0] <= 0.0).count();
            assert_eq!(
                dark, 0,
                "{scale} {shift} {direction}: {dark} self-shadowed pixels"
            );
        }
    }
}

/// The shared Cornell box with water (a refracting surface and a mirror
/// sphere), as loaded from the shared scenes.
fn cornell_water() -> Scene {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/scenes/CornellBox-Water.obj"
    );
    let mesh = load_obj(std::path::Path::new(path), &LoadOptions::default()).unwrap();
    Scene::new(grid_of(&mesh, false), mesh).unwrap()
}

#[test]
fn the_same_image_on_one_or_two_threads_and_any_tile_size() {
    let scene = cornell_water();
    let camera = Camera::framing(scene.bounds(), 1.0);
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    for aov in [Aov::Shaded, Aov::Steps] {
        let mut s = settings(40, 40);
        s.aov = aov;
        let one = pool(1).install(|| run(&scene, &camera, &s));
        let two = pool(2).install(|| run(&scene, &camera, &s));
        s.tile = 7;
        let odd_tiles = pool(2).install(|| run(&scene, &camera, &s));
        assert_eq!(to_srgb8(&one), to_srgb8(&two));
        for other in [&two, &odd_tiles] {
            let bits = |f: &Frame| {
                f.rgb
                    .iter()
                    .flatten()
                    .map(|c| c.to_bits())
                    .collect::<Vec<u32>>()
            };
            assert_eq!(bits(&one), bits(other));
            assert_eq!(
                (&one.steps, &one.tests, one.totals),
                (&other.steps, &other.tests, other.totals)
            );
        }
        if aov == Aov::Shaded {
            assert!(
                one.totals.rays > one.totals.primary_rays,
                "secondary rays were traced"
            );
        }
    }
}

/// A frame traced a tile per call (as the web viewer does) is the
/// parallel render's, bit for bit, whatever the tile size or preview block.
#[test]
fn a_frame_traced_tile_by_tile_is_the_parallel_render() {
    let scene = cornell_water();
    let camera = Camera::framing(scene.bounds(), 1.25);
    for (aov, tile, downscale) in [(Aov::Shaded, 16, 1), (Aov::Steps, 7, 1), (Aov::Depth, 5, 4)] {
        let s = RenderSettings {
            aov,
            tile,
            downscale,
            ..settings(50, 40)
        };
        let whole = run(&scene, &camera, &s);
        let mut incremental = crate::IncrementalRender::new(camera, s);
        let mut calls = 1;
        let mut fractions = vec![incremental.fraction()];
        while incremental.trace_tile(&scene) {
            calls += 1;
            fractions.push(incremental.fraction());
        }
        assert!(incremental.is_done() && incremental.fraction() == 1.0);
        // One call per tile: the tiles are cut as `render` cuts them.
        let side = tile.div_ceil(downscale) * downscale;
        assert_eq!(calls, 50u32.div_ceil(side) * 40u32.div_ceil(side));
        assert!(fractions.windows(2).all(|w| w[0] < w[1]), "{fractions:?}");
        let frame = incremental.finish().unwrap();
        assert_eq!(frame_bits(&frame), frame_bits(&whole));
        assert_eq!(
            (&frame.steps, &frame.tests, frame.totals, frame.heat_max),
            (&whole.steps, &whole.tests, whole.totals, whole.heat_max)
        );
    }
    // Not finished: no frame.
    let mut partial = crate::IncrementalRender::new(camera, settings(40, 40));
    assert!(partial.trace_tile(&scene));
    assert!(partial.finish().is_none());
    // An empty image has no tiles and is done at once.
    let empty = crate::IncrementalRender::new(camera, settings(0, 0));
    assert!(empty.is_done());
    assert_eq!(empty.finish().map(|f| f.rgb.len()), Some(0));
}

#[test]
fn cornell_box_renders_plausibly() {
    let scene = cornell_water();
    assert_eq!(scene.lights().len(), 1, "one emitter");
    let camera = Camera::new(
        Vec3::new(0.0, 0.8, 3.5),
        Vec3::new(0.0, 0.8, 0.0),
        Vec3::Y,
        40.0,
    )
    .unwrap();
    let frame = run(&scene, &camera, &settings(48, 48));
    let bytes = to_srgb8(&frame);
    // The left wall is red and the right blue, as the MTL file says.
    let at = |x: usize, y: usize| &bytes[(y * 48 + x) * 3..(y * 48 + x) * 3 + 3];
    let (left, right) = (at(3, 24), at(44, 24));
    assert!(left[0] > left[1] && left[0] > left[2], "{left:?}");
    assert!(right[2] > right[0] && right[2] > right[1], "{right:?}");
    assert!(
        frame
            .rgb
            .iter()
            .flatten()
            .all(|c| c.is_finite() && *c >= 0.0)
    );
}

/// A room of quads and a pentagon, one quad with vertex normals, under
/// the default light.
const POLYGON_OBJ: &str = "mtllib t.mtl\n\
    v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\n\
    v -2 3 -2\nv 2 3 -2\n\
    v -0.5 0.8 -0.5\nv 0.5 0.8 -0.5\nv 0.7 0.8 0.3\nv 0 0.8 0.8\nv -0.7 0.8 0.3\n\
    v -1.5 0.01 0.5\nv -0.5 0.01 0.5\nv -0.5 1 0.5\nv -1.5 1 0.5\n\
    vn 0 0 1\nvn 0.3 0 1\nvn 0 0.3 1\nvn -0.3 0 1\n\
    usemtl floor\nf 1 4 3 2\nf 1 2 6 5\n\
    usemtl shiny\nf 7 11 10 9 8\n\
    f 12//1 13//2 14//3 15//4\n";
const POLYGON_MTL: &str =
    "newmtl floor\nKd 0.7 0.6 0.5\nnewmtl shiny\nKd 0.2 0.3 0.6\nKs 0.5 0.5 0.5\nNs 30\n";

#[test]
fn polygons_and_triangles_give_the_same_picture() {
    let mesh = load_text(POLYGON_OBJ, POLYGON_MTL, &LoadOptions::POLYGONS);
    assert_eq!(mesh.face_count(), 4);
    let camera = Camera::new(
        Vec3::new(0.5, 2.0, 4.0),
        Vec3::new(0.0, 0.7, 0.0),
        Vec3::Y,
        50.0,
    )
    .unwrap();
    let s = settings(48, 48);
    let triangles = Scene::new(grid_of(&mesh, false), mesh.clone()).unwrap();
    let polygons = Scene::new(grid_of(&mesh, true), mesh).unwrap();
    let (by_triangles, by_polygons) = (run(&triangles, &camera, &s), run(&polygons, &camera, &s));
    assert_eq!(by_polygons.totals.primary_rays, 48 * 48);
    assert!(
        by_polygons.totals.rays > 48 * 48 * 3 / 2,
        "shadow and mirror rays: {:?}",
        by_polygons.totals
    );
    // Only pixels whose rays graze an edge may differ by more than rounding.
    let (a, b) = (to_srgb8(&by_triangles), to_srgb8(&by_polygons));
    let differing = a
        .chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 1))
        .count();
    assert!(differing <= 24, "{differing} of {} pixels differ", 48 * 48);
    let dark = a.chunks(3).filter(|p| p.iter().all(|&c| c < 8)).count();
    assert!(dark < 48 * 48 / 2, "mostly lit");
    // The quad with vertex normals: the polygon path interpolates them in
    // its own way (fan triangle found by projection) and must agree.
    let normals = RenderSettings {
        aov: Aov::Normal,
        ..s
    };
    let (a, b) = (
        to_srgb8(&run(&triangles, &camera, &normals)),
        to_srgb8(&run(&polygons, &camera, &normals)),
    );
    let differing = a
        .chunks(3)
        .zip(b.chunks(3))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 1))
        .count();
    assert!(differing <= 24, "normals: {differing} pixels differ");
    let tilted = a
        .chunks(3)
        .filter(|p| p[2] > 250 && p[0].abs_diff(128) > 8)
        .count();
    assert!(tilted > 20, "the interpolated normals show: {tilted}");
}

#[test]
fn downscaled_previews_trace_one_ray_per_block() {
    let scene = cornell_water();
    let camera = Camera::framing(scene.bounds(), 1.5);
    let mut s = settings(30, 20);
    s.downscale = 4;
    s.tile = 5;
    let frame = run(&scene, &camera, &s);
    assert_eq!(frame.totals.primary_rays, 8 * 5);
    for y in 0..20 {
        for x in 0..30 {
            assert_eq!(
                pixel(&frame, x, y),
                pixel(&frame, x / 4 * 4, y / 4 * 4),
                "{x} {y}"
            );
        }
    }
}

#[test]
fn heatmaps_report_their_maximum_and_totals_add_up() {
    let scene = cornell_water();
    let camera = Camera::framing(scene.bounds(), 1.0);
    for aov in [Aov::Steps, Aov::Tests] {
        let mut s = settings(24, 24);
        s.aov = aov;
        let frame = run(&scene, &camera, &s);
        let counts = if aov == Aov::Steps {
            &frame.steps
        } else {
            &frame.tests
        };
        assert_eq!(frame.heat_max, *counts.iter().max().unwrap());
        assert!(frame.heat_max > 0);
        assert_eq!(
            frame.totals.voxels_stepped,
            frame.steps.iter().map(|&c| u64::from(c)).sum::<u64>()
        );
        assert_eq!(
            frame.totals.intersection_tests,
            frame.tests.iter().map(|&c| u64::from(c)).sum::<u64>()
        );
        assert_eq!(frame.totals.primary_rays, 24 * 24);
        assert_eq!(frame.totals.rays, 24 * 24, "no shading rays for a heatmap");
        let hottest = counts.iter().position(|&c| c == frame.heat_max).unwrap();
        let top = crate::heat_colour(1.0);
        assert_eq!(&to_srgb8(&frame)[hottest * 3..hottest * 3 + 3], &top[..]);
    }
}

#[test]
fn cancelling_returns_none_and_progress_counts_tiles() {
    let scene = cornell_water();
    let camera = Camera::framing(scene.bounds(), 1.0);
    let s = RenderSettings {
        tile: 8,
        ..settings(20, 12)
    };
    assert!(render(&scene, &camera, &s, &|_, _| {}, &AtomicBool::new(true)).is_none());
    let seen = Mutex::new(Vec::new());
    let progress = |done: usize, total: usize| seen.lock().unwrap().push((done, total));
    assert!(render(&scene, &camera, &s, &progress, &AtomicBool::new(false)).is_some());
    let mut seen = seen.into_inner().unwrap();
    seen.sort_unstable();
    assert_eq!(seen, (1..=6).map(|d| (d, 6)).collect::<Vec<_>>());
    let empty = render(
        &scene,
        &camera,
        &settings(0, 10),
        &|_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(empty.rgb.is_empty());
}

#[test]
fn normal_and_depth_views() {
    let mesh = Mesh::from_triangles(
        vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let scene = Scene::new(grid_of(&mesh, false), mesh).unwrap();
    let camera = Camera::new(Vec3::new(0.0, 0.0, 2.0), Vec3::ZERO, Vec3::Y, 60.0).unwrap();
    let mut s = settings(9, 9);
    s.aov = Aov::Normal;
    let normal = to_srgb8(&run(&scene, &camera, &s));
    // Normal +z: (0.5, 0.5, 1.0) in display values.
    assert_eq!(
        &normal[(4 * 9 + 4) * 3..(4 * 9 + 4) * 3 + 3],
        &[128, 128, 255]
    );
    assert_eq!(&normal[0..3], &[0, 0, 0], "a miss is black");
    s.aov = Aov::Depth;
    let depth = run(&scene, &camera, &s);
    let centre = (4 * 9 + 4) as usize;
    assert!((depth.depth[centre] - 2.0).abs() < 1e-5);
    assert!(depth.depth[0].is_infinite());
    assert!(depth.rgb[centre][0] > 0.0 && depth.rgb[0] == [0.0; 3]);
}

#[test]
fn mismatched_grids_are_refused() {
    let mesh = Mesh::from_triangles(
        vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
        vec![[0, 1, 2], [0, 1, 3]],
    )
    .unwrap();
    let one = Mesh::from_triangles(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    // A grid of the two-triangle mesh does not belong to the one-triangle
    // mesh: its triangle number 1 names nothing there.
    assert!(matches!(
        Scene::new(grid_of(&mesh, false), one).err(),
        Some(SceneMismatch::Triangle { number: 1, .. })
    ));
    let square = load_text(
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
        "",
        &LoadOptions::POLYGONS,
    );
    let polygons = grid_of(&square, true);
    assert!(Scene::new(polygons.clone(), square.clone()).is_ok());
    // The square's polygon number (2: after its two fan triangles) is no
    // face of the triangle mesh.
    assert!(matches!(
        Scene::new(polygons.clone(), mesh).err(),
        Some(SceneMismatch::Polygon { stored: 0, .. })
    ));
    // Numbered as a triangle, the polygon names no face.
    assert!(matches!(
        Scene::new(polygons.renumbered(|_| 0), square).err(),
        Some(SceneMismatch::Polygon {
            stored: 0,
            number: 0
        })
    ));
}

/// A closed cube, faces wound outwards, no materials: a building seen from
/// inside, with no emitters.
const CLOSED_CUBE: &str = "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\n\
    v -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
    f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 4 8 7 3\nf 1 5 8 4\nf 2 3 7 6\n";

#[test]
fn the_default_lighting_lights_a_closed_room_from_inside() {
    let mesh = mesh_of(CLOSED_CUBE, "");
    let scene = Scene::new(grid_of(&mesh, false), mesh).unwrap();
    assert_eq!(scene.lights().len(), 1, "the light placed from the box");
    assert_eq!(scene.headlight(), Vec3::splat(scene::HEADLIGHT_EXPOSURE));
    // Inside, looking at the far wall face on: the box's light is outside
    // the closed cube and shadowed; the headlight alone lights the wall
    // (a Lambertian Kd seen face on reflects Kd · headlight), plus ambient.
    let camera = Camera::new(
        Vec3::new(0.0, 0.0, 0.5),
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::Y,
        20.0,
    )
    .unwrap();
    let kd = scene::DEFAULT_DIFFUSE;
    let expected = (scene.ambient() + scene.headlight()) * kd;
    // Pixel centre (1.5, 1.5) of 4 × 4 is off axis by a fraction of a
    // degree; cos θ of it is 1 to 1e-4.
    let frame = run(&scene, &camera, &settings(4, 4));
    let got = pixel(&frame, 1, 1);
    assert!(close(got, expected, 1e-3), "{got} vs {expected}");
    assert!(got.x > 0.3, "lit, not just ambient: {got}");
    // The headlight needs no shadow ray for a primary hit: with no
    // reflections, shadows on, one shadow ray per pixel (the box's light).
    let s = RenderSettings {
        reflections: false,
        ..settings(4, 4)
    };
    assert_eq!(run(&scene, &camera, &s).totals.rays, 16 * 2);
    // Explicit lights replace the default lighting, headlight included.
    let lit = scene.clone().with_lights(Vec::new());
    assert_eq!(lit.headlight(), Vec3::ZERO);
    let dark = run(&lit, &camera, &settings(4, 4));
    assert_eq!(pixel(&dark, 1, 1), Vec3::ZERO);
    // A scene with emitters has no headlight.
    let cornell = scene::default_scene(&LoadOptions::TRIANGLES).unwrap();
    let with_emitters = Scene::new(grid_of(&cornell, false), cornell).unwrap();
    assert_eq!(with_emitters.headlight(), Vec3::ZERO);
}

#[test]
fn the_headlight_is_shadowed_for_reflected_hits() {
    // A mirror floor; the eye at (0, 1, 2) looks at its centre, whose
    // reflection shows a grey wall at z = -2, facing the eye, at (0, 1, -2).
    // A panel at z = 0 between y 0.7 and 1.3 hides that point of the wall
    // from the eye: the headlight cannot reach it, and its shadow ray (the
    // hit is a reflected ray's, not a primary one) must say so.
    let obj = "mtllib t.mtl\n\
        v -4 0 -4\nv 4 0 -4\nv 4 0 4\nv -4 0 4\n\
        v -1 0 -2\nv 1 0 -2\nv 1 3 -2\nv -1 3 -2\n\
        v -1 0.7 0\nv 1 0.7 0\nv 1 1.3 0\nv -1 1.3 0\n\
        usemtl mirror\nf 1 4 3\nf 1 3 2\n\
        usemtl grey\nf 5 6 7\nf 5 7 8\nf 9 10 11\nf 9 11 12\n";
    let mtl = "newmtl mirror\nKd 0 0 0\nKs 1 1 1\nNs 100\nillum 3\n\
        newmtl grey\nKd 0.5 0.5 0.5\nKs 0 0 0\nillum 1\n";
    let mesh = mesh_of(obj, mtl);
    let headlight = Vec3::splat(0.4);
    let scene = Scene::new(grid_of(&mesh, false), mesh)
        .unwrap()
        .with_lights(Vec::new())
        .with_headlight(headlight);
    assert_eq!(scene.ambient(), Vec3::ZERO);
    let camera = Camera::new(Vec3::new(0.0, 1.0, 2.0), Vec3::ZERO, Vec3::Y, 10.0).unwrap();
    // The centre pixel of 3 × 3 is the axis ray.
    let shadowed = pixel(&run(&scene, &camera, &settings(3, 3)), 1, 1);
    assert!(shadowed.max_element() < 1e-6, "{shadowed}");
    let no_shadows = RenderSettings {
        shadows: false,
        ..settings(3, 3)
    };
    // Unshadowed: the wall, face on to the eye, reflects Kd · headlight,
    // and the mirror passes all of it.
    let unshadowed = pixel(&run(&scene, &camera, &no_shadows), 1, 1);
    assert!(close(unshadowed, headlight * 0.5, 1e-4), "{unshadowed}");
}

/// The packet path (camera rays in 4 × 4 packets, their hits' shadow rays
/// in a packet per light) gives the single-ray frame bit for bit: every
/// AOV it serves, tiles and images cut at edges that are no multiple of
/// 4, preview blocks, uniform and nested grids, point lights from emitters
/// (the Cornell box with its mirror and water) and the default lighting
/// with its headlight (the bunny).
#[test]
fn packets_give_the_single_ray_frame() {
    let shared = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/scenes/");
    let bunny = load_obj(
        std::path::Path::new(&format!("{shared}bunny_lowres.obj")),
        &LoadOptions::TRIANGLES,
    )
    .unwrap();
    let nested = scene::GridOptions {
        structure: grid_core::Structure::Nested,
        ..scene::GridOptions::default()
    };
    let scenes = [
        cornell_water(),
        Scene::new(grid_of(&bunny, false), bunny.clone()).unwrap(),
        Scene::from_mesh_grid(
            scene::MeshGrid::build(&bunny, "bunny", &nested).unwrap(),
            bunny,
        )
        .unwrap(),
    ];
    let mut packet_rays = 0;
    for scene in &scenes {
        let camera = Camera::framing(scene.bounds(), 1.0);
        for (aov, tile, downscale) in [
            (Aov::Shaded, 16, 1),
            (Aov::Shaded, 7, 1),
            (Aov::Normal, 16, 1),
            (Aov::Depth, 6, 2),
        ] {
            let single = RenderSettings {
                aov,
                tile,
                downscale,
                packets: false,
                ..settings(53, 38)
            };
            let packets = RenderSettings {
                packets: true,
                ..single
            };
            let (a, b) = (run(scene, &camera, &single), run(scene, &camera, &packets));
            assert_eq!(
                frame_bits(&a),
                frame_bits(&b),
                "{aov:?}, tile {tile}, downscale {downscale}"
            );
            assert_eq!(a.totals.rays, b.totals.rays);
            assert_eq!(a.totals.primary_rays, b.totals.primary_rays);
            assert_eq!(a.totals.counted_rays, a.totals.primary_rays);
            assert_eq!(b.totals.counted_rays, 0, "packets count nothing");
            packet_rays += b.totals.rays;
        }
    }
    assert!(packet_rays > 0);
    // The heatmaps need counts, so they trace alone whatever the setting.
    let s = RenderSettings {
        aov: Aov::Steps,
        packets: true,
        ..settings(20, 20)
    };
    let frame = run(&scenes[0], &Camera::framing(scenes[0].bounds(), 1.0), &s);
    assert_eq!(frame.totals.counted_rays, 400);
    assert!(frame.totals.voxels_stepped > 0);
}
