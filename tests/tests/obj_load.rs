//! Loading the shared real scenes (`<repo>/../shared/scenes`): triangle and
//! vertex counts, bounding boxes and zero-area counts as the scenes' README
//! tables them, the Cornell boxes' materials, and PROTOCOL triangle numbering
//! checked against Intel Embree's recorded hits (`shared/bench/rays`): for
//! every ray Embree hit, our triangle with Embree's number must lie where
//! Embree's hit is.

use std::path::PathBuf;

use glam::Vec3;
use grid_core::Ray;
use gridtrace_tests::shared;
use protocol::{SETS, read_hits, read_rays, t_agrees};
use scene::{LoadOptions, Mesh, Primitives, SceneError, load_obj, load_obj_bytes};

fn scene_path(file: &str) -> PathBuf {
    shared().root().join("scenes").join(file)
}

/// One row of the table in `shared/scenes/README.md`, plus the zero-area
/// triangle counts its "Things a loader has to cope with" section gives.
struct Expected {
    file: &'static str,
    triangles: usize,
    vertices: usize,
    min: [f32; 3],
    max: [f32; 3],
    zero_area: usize,
}

const TEAPOT: Expected = Expected {
    file: "teapot.obj",
    triangles: 992,
    vertices: 792,
    min: [-16.0703, -7.875, -10.0],
    max: [16.0703, 7.875, 10.0],
    zero_area: 0,
};
const BUNNY_LOWRES: Expected = Expected {
    file: "bunny_lowres.obj",
    triangles: 3_674,
    vertices: 1_839,
    min: [-4.95847, -0.003149, -3.72983],
    max: [4.94885, 9.65475, 3.81064],
    zero_area: 0,
};
const CORNELL_ORIGINAL: Expected = Expected {
    file: "CornellBox-Original.obj",
    triangles: 36,
    vertices: 72,
    min: [-1.02, 0.0, -1.04],
    max: [1.0, 1.99, 0.99],
    zero_area: 0,
};
const CORNELL_WATER: Expected = Expected {
    file: "CornellBox-Water.obj",
    triangles: 7_088,
    vertices: 3_666,
    min: [-1.02, 0.0, -1.04],
    max: [1.0041, 1.59, 0.99],
    zero_area: 0,
};
const BUNNY: Expected = Expected {
    file: "bunny.obj",
    triangles: 69_451,
    vertices: 35_947,
    min: [-0.09469, 0.032987, -0.061874],
    max: [0.061009, 0.187321, 0.0588],
    zero_area: 0,
};
const SPONZA: Expected = Expected {
    file: "sponza_dabrovic.obj",
    triangles: 66_454,
    vertices: 39_999,
    min: [-17.4028, -0.906689, -7.79851],
    max: [17.4172, 15.6533, 7.80149],
    zero_area: 1,
};
const CONFERENCE: Expected = Expected {
    file: "conference.obj",
    triangles: 331_179,
    vertices: 194_399,
    min: [-1020.13, -2.7924, -1055.66],
    max: [1685.81, 650.293, 668.489],
    zero_area: 53_627,
};
const DRAGON: Expected = Expected {
    file: "dragon.obj",
    triangles: 871_414,
    vertices: 437_645,
    min: [-0.108324, 0.0527295, -0.0504143],
    max: [0.0965662, 0.197173, 0.0412075],
    zero_area: 108,
};

/// The README prints bounding boxes to 6 significant digits.
const README_RELATIVE_PRECISION: f32 = 1e-5;
/// Absolute slack for README values printed as 0 or near it.
const README_ABSOLUTE_PRECISION: f32 = 1e-7;

fn assert_close(actual: Vec3, expected: [f32; 3], what: &str) {
    for (a, e) in actual.to_array().into_iter().zip(expected) {
        let tolerance = README_RELATIVE_PRECISION * e.abs() + README_ABSOLUTE_PRECISION;
        assert!(
            (a - e).abs() <= tolerance,
            "{what}: {actual} differs from the README's {expected:?}"
        );
    }
}

/// How closely Heron's formula (ill-conditioned for slivers) and the cross
/// product agree on a scene's mean triangle area.
const HERON_AGREEMENT: f64 = 1e-6;

/// Loads a scene and checks it against its README row and Embree's hits.
fn check_scene(expected: &Expected) -> Mesh {
    let path = scene_path(expected.file);
    let mesh = load_obj(&path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let name = expected.file;
    assert_eq!(mesh.primitives(), Primitives::Triangles);
    assert_eq!(
        mesh.triangle_count(),
        expected.triangles,
        "{name} triangles"
    );
    assert_eq!(mesh.positions().len(), expected.vertices, "{name} vertices");
    assert_eq!(mesh.triangle_materials().len(), expected.triangles);

    let lo = mesh
        .positions()
        .iter()
        .fold(Vec3::INFINITY, |a, &p| a.min(p));
    let hi = mesh
        .positions()
        .iter()
        .fold(Vec3::NEG_INFINITY, |a, &p| a.max(p));
    assert_close(lo, expected.min, &format!("{name} bbox min"));
    assert_close(hi, expected.max, &format!("{name} bbox max"));

    let stats = mesh.stats();
    assert_eq!(stats.total, expected.triangles, "{name}");
    assert_eq!(
        stats.count,
        expected.triangles - expected.zero_area,
        "{name}: non-degenerate triangles"
    );
    let degenerate = (0..mesh.triangle_count())
        .filter(|&t| mesh.is_degenerate_triangle(t))
        .count();
    assert_eq!(
        degenerate, expected.zero_area,
        "{name}: zero-area triangles"
    );
    let bounds = stats.bounds.expect("non-empty");
    assert_close(
        bounds.min(),
        expected.min,
        &format!("{name} stats bounds min"),
    );
    assert_close(
        bounds.max(),
        expected.max,
        &format!("{name} stats bounds max"),
    );
    // α and χ recomputed here, from the triangles' corners, with Heron's
    // formula rather than a cross product.
    let (mut area, mut circumference, mut count) = (0.0f64, 0.0f64, 0usize);
    for t in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangle_positions(t).map(Vec3::as_dvec3);
        let sides = [a.distance(b), b.distance(c), c.distance(a)];
        let s = sides.iter().sum::<f64>() / 2.0;
        let heron = (s * (s - sides[0]) * (s - sides[1]) * (s - sides[2]))
            .max(0.0)
            .sqrt();
        if !mesh.is_degenerate_triangle(t) {
            area += heron;
            circumference += 2.0 * s;
            count += 1;
        }
    }
    let (alpha, chi) = (area / count as f64, circumference / count as f64);
    assert!(
        (stats.mean_area - alpha).abs() <= HERON_AGREEMENT * alpha,
        "{name}: α {} vs Heron {alpha}",
        stats.mean_area
    );
    assert!(
        (stats.mean_circumference - chi).abs() <= 1e-12 * chi,
        "{name}: χ {} vs {chi}",
        stats.mean_circumference
    );

    check_numbering_against_embree(&mesh, name.trim_end_matches(".obj"));
    mesh
}

/// How far outside our triangle (in barycentric terms) Embree's hit point
/// may lie: Embree's watertight test and its f32 t put hits on shared edges
/// either side of them.
const BARYCENTRIC_SLACK: f64 = 1e-4;

/// The ray parameter and barycentrics (u, v, w) of `ray` against the plane
/// of `mesh`'s triangle `t`, in f64; `None` if the ray is parallel to it.
fn plane_hit(mesh: &Mesh, t: usize, ray: &Ray) -> Option<(f64, [f64; 3])> {
    let [a, b, c] = mesh.triangle_positions(t).map(Vec3::as_dvec3);
    let (e1, e2) = (b - a, c - a);
    let (origin, direction) = (ray.origin().as_dvec3(), ray.direction().as_dvec3());
    let n = e1.cross(e2);
    let denominator = n.dot(direction);
    if denominator == 0.0 {
        return None;
    }
    let along = n.dot(a - origin) / denominator;
    let p = origin + along * direction - a;
    let nn = n.dot(n);
    let u = p.cross(e2).dot(n) / nn;
    let v = e1.cross(p).dot(n) / nn;
    Some((along, [1.0 - u - v, u, v]))
}

/// For every ray of the scene's three ray sets that Embree hit, our triangle
/// with Embree's number holds Embree's hit point at Embree's t.
fn check_numbering_against_embree(mesh: &Mesh, scene: &str) {
    for set in SETS {
        let rays = read_rays(&shared().rays(scene, set)).expect("ray file");
        let hits = read_hits(&shared().embree_hits(scene, set)).expect("hit file");
        assert_eq!(rays.len(), hits.len(), "{scene}/{set}");
        let mut checked = 0usize;
        let mut wrong = Vec::new();
        for (k, (ray, hit)) in rays.iter().zip(&hits).enumerate() {
            if hit.is_miss() {
                continue;
            }
            checked += 1;
            let triangle = hit.triangle;
            let agrees = (triangle as usize) < mesh.triangle_count()
                && plane_hit(mesh, triangle as usize, ray).is_some_and(|(along, bary)| {
                    t_agrees(along as f32, hit.t) && bary.iter().all(|&b| b >= -BARYCENTRIC_SLACK)
                });
            if !agrees {
                wrong.push((k, triangle));
            }
        }
        assert!(checked > 0, "{scene}/{set}: Embree hit nothing?");
        assert!(
            wrong.is_empty(),
            "{scene}/{set}: {} of {checked} Embree hits are not on our triangle of that number, e.g. (ray, triangle) {:?}",
            wrong.len(),
            &wrong[..wrong.len().min(5)]
        );
    }
}

#[test]
fn teapot() {
    check_scene(&TEAPOT);
}

#[test]
fn bunny_lowres() {
    check_scene(&BUNNY_LOWRES);
}

#[test]
fn bunny() {
    let mesh = check_scene(&BUNNY);
    assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
}

#[test]
fn sponza() {
    let mesh = check_scene(&SPONZA);
    // Normals on every corner (`f v/vt/vn`), no materials.
    assert!(mesh.has_normals());
    assert!((0..mesh.triangle_count()).all(|t| mesh.triangle_normals(t).is_some()));
    assert_eq!(mesh.materials().len(), 1, "one default material");
    assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
}

#[test]
fn conference() {
    check_scene(&CONFERENCE);
}

#[test]
fn dragon() {
    let mesh = check_scene(&DRAGON);
    assert!(!mesh.has_normals());
    assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
}

#[test]
fn cornell_box_original_quads_and_materials() {
    let mesh = check_scene(&CORNELL_ORIGINAL);
    // 18 quads given with relative indices `f -4 -3 -2 -1`, fan-split.
    let names: Vec<&str> = mesh.materials().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "leftWall",
            "rightWall",
            "floor",
            "ceiling",
            "backWall",
            "shortBox",
            "tallBox",
            "light"
        ]
    );
    let material = |t: usize| {
        mesh.materials()[mesh.triangle_materials()[t] as usize]
            .name
            .as_str()
    };
    // Faces in file order: floor, ceiling, back, right, left walls, the short
    // and the tall box (6 quads each), the light.
    let expected: Vec<&str> = [
        ("floor", 2),
        ("ceiling", 2),
        ("backWall", 2),
        ("rightWall", 2),
        ("leftWall", 2),
        ("shortBox", 12),
        ("tallBox", 12),
        ("light", 2),
    ]
    .iter()
    .flat_map(|&(name, n)| std::iter::repeat_n(name, n))
    .collect();
    let actual: Vec<&str> = (0..36).map(material).collect();
    assert_eq!(actual, expected);

    let by_name =
        |name: &str| &mesh.materials()[mesh.material_index(name).expect("defined") as usize];
    let light = by_name("light");
    assert_eq!(light.emission, Vec3::new(17.0, 12.0, 4.0));
    assert!(light.is_emissive());
    let left = by_name("leftWall");
    assert_eq!(left.diffuse, Vec3::new(0.63, 0.065, 0.05));
    assert_eq!(
        left.ambient,
        Vec3::new(0.63, 0.065, 0.05),
        "`# Red` after the values"
    );
    assert_eq!((left.shininess, left.ior, left.illum), (10.0, 1.5, Some(2)));
    assert_eq!(by_name("floor").ior, 1.0);
    assert!(!by_name("floor").is_emissive());

    // The MTL file has a stray `v .1 0 0` line inside `shortBox`.
    let [warning] = mesh.warnings() else {
        panic!("one warning expected: {:?}", mesh.warnings())
    };
    assert!(
        warning.file.ends_with("CornellBox-Original.mtl"),
        "{warning}"
    );
    assert!(warning.message.starts_with("`v`"), "{warning}");
}

#[test]
fn cornell_box_original_as_polygons() {
    let path = scene_path(CORNELL_ORIGINAL.file);
    let mesh = load_obj(&path, &LoadOptions::POLYGONS).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(mesh.primitives(), Primitives::Polygons);
    assert_eq!(mesh.face_count(), 18);
    assert_eq!(mesh.triangle_count(), 36);
    for (f, face) in mesh.faces().enumerate() {
        assert_eq!(face.vertices.len(), 4);
        assert_eq!(face.triangles(), 2 * f as u32..2 * f as u32 + 2);
        assert_eq!(face.material, mesh.triangle_materials()[2 * f]);
    }
    let stats = mesh.stats();
    assert_eq!(
        (stats.primitives, stats.count, stats.total),
        (Primitives::Polygons, 18, 18)
    );

    // A hit on a quad maps back to the fan triangle Embree numbered, except
    // (rarely) right on the quad's diagonal, where either is correct.
    let rays = read_rays(&shared().rays("CornellBox-Original", "primary")).expect("ray file");
    let hits =
        read_hits(&shared().embree_hits("CornellBox-Original", "primary")).expect("hit file");
    let (mut checked, mut same) = (0usize, 0usize);
    for (ray, hit) in rays.iter().zip(&hits) {
        if hit.is_miss() {
            continue;
        }
        checked += 1;
        let triangle = hit.triangle;
        let point =
            (ray.origin().as_dvec3() + f64::from(hit.t) * ray.direction().as_dvec3()).as_vec3();
        let face = mesh
            .face_of_triangle(triangle)
            .expect("every triangle has a face");
        assert_eq!(face, triangle as usize / 2);
        if mesh.fan_triangle_at(face, point) == Some(triangle) {
            same += 1;
        }
    }
    assert!(
        same as f64 >= 0.999 * checked as f64,
        "{same} of {checked} hits map back to Embree's triangle"
    );
}

#[test]
fn cornell_box_water_materials_and_normals() {
    let mesh = check_scene(&CORNELL_WATER);
    assert_eq!(mesh.materials().len(), 9);
    let by_name =
        |name: &str| &mesh.materials()[mesh.material_index(name).expect("defined") as usize];
    let sphere = by_name("rightSphere");
    assert_eq!(sphere.ior, 2.5);
    assert_eq!(sphere.transmission_filter, Vec3::splat(0.1));
    assert_eq!(sphere.illum, Some(7));
    assert_eq!(by_name("water").ior, 1.33);
    let light = by_name("light");
    assert_eq!((light.dissolve, light.emission), (1.0, Vec3::splat(10.0)));
    assert!(mesh.has_normals());
    assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
    let lights = mesh
        .triangle_materials()
        .iter()
        .filter(|&&m| mesh.materials()[m as usize].is_emissive())
        .count();
    assert!(lights > 0);
}

#[test]
fn bytes_loader_matches_path_loader() {
    // The no-file-system path (WASM): OBJ bytes plus a closure giving MTL
    // bytes by the name the `mtllib` line uses.
    let obj = std::fs::read(scene_path("CornellBox-Water.obj")).expect("read");
    let mtl = std::fs::read(scene_path("CornellBox-Water.mtl")).expect("read");
    let provide = |name: &str| (name == "CornellBox-Water.mtl").then(|| mtl.clone());
    let from_bytes = load_obj_bytes(
        "CornellBox-Water.obj",
        &obj,
        &provide,
        &LoadOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let from_path = load_obj(&scene_path("CornellBox-Water.obj"), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(from_bytes.positions(), from_path.positions());
    assert_eq!(from_bytes.triangles(), from_path.triangles());
    assert_eq!(
        from_bytes.triangle_materials(),
        from_path.triangle_materials()
    );
    assert_eq!(from_bytes.materials(), from_path.materials());
    assert!(from_bytes.warnings().is_empty());
}

#[test]
fn missing_mtl_still_loads_the_cornell_box() {
    let dir = std::env::temp_dir().join(format!("obj-load-missing-mtl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let obj = dir.join("CornellBox-Original.obj");
    std::fs::copy(scene_path(CORNELL_ORIGINAL.file), &obj).expect("copy");
    let loaded = load_obj(&obj, &LoadOptions::default());
    std::fs::remove_dir_all(&dir).expect("clean up");
    let mesh = loaded.unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(mesh.triangle_count(), 36);
    // Every usemtl name is kept, with default values.
    assert_eq!(mesh.materials().len(), 8);
    assert!(mesh.materials().iter().all(|m| !m.is_emissive()));
    let library = &mesh.warnings()[0];
    assert_eq!(library.line, Some(12), "the mtllib line");
    assert!(
        library.message.contains("CornellBox-Original.mtl"),
        "{library}"
    );
    assert_eq!(mesh.warnings().len(), 1 + 8, "one per undefined material");
}

#[test]
fn missing_obj_is_an_io_error() {
    let path = scene_path("no-such-scene.obj");
    match load_obj(&path, &LoadOptions::default()) {
        Err(e @ SceneError::Io { .. }) => assert!(e.to_string().contains("no-such-scene.obj")),
        other => panic!("expected an I/O error, got {other:?}"),
    }
}
