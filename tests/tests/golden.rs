//! Small golden renders (64×64) compared pixel by pixel with a tolerance:
//! the built-in default scene from its default camera, and the Cornell box
//! file (with its MTL) framed by the default camera for a file. Renders are
//! identical on one and two threads.
//!
//! To accept new goldens after a deliberate change of the shading, run with
//! `UPDATE_GOLDEN=1` and look at the PNGs in `tests/golden/` before
//! committing them.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use gridtrace_tests::shared;
use render::{RenderSettings, Scene, render, to_srgb8};
use scene::{Camera, GridOptions, LoadOptions, MeshGrid, default_camera, default_scene, load_obj};

const SIZE: u32 = 64;
/// Largest difference allowed in one channel of one pixel (of 255): covers
/// f32 differences between compilers and targets, not a changed picture.
const CHANNEL_TOLERANCE: u8 = 6;
/// Share of pixels allowed to exceed it (edge pixels can flip between two surfaces).
const OUTLIER_SHARE: f64 = 0.01;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(name)
}

fn render_rgb(scene: &Scene, camera: &Camera, threads: usize) -> Vec<u8> {
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        ..RenderSettings::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let frame = render(
            scene,
            camera,
            &settings,
            &|_, _| {},
            &AtomicBool::new(false),
        )
        .expect("not cancelled");
        to_srgb8(&frame)
    })
}

fn check(name: &str, rgb: &[u8]) {
    let path = golden(name);
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        image::save_buffer(&path, rgb, SIZE, SIZE, image::ColorType::Rgb8).expect("write golden");
        return;
    }
    let want = image::open(&path)
        .unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run with UPDATE_GOLDEN=1 to create it)",
                path.display()
            )
        })
        .to_rgb8()
        .into_raw();
    assert_close(name, &want, rgb);
}

fn assert_close(name: &str, want: &[u8], rgb: &[u8]) {
    assert_eq!(want.len(), rgb.len(), "{name}: size differs");
    let mut outliers = 0usize;
    let mut worst = 0u8;
    for (w, g) in want.chunks(3).zip(rgb.chunks(3)) {
        let d = w
            .iter()
            .zip(g)
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap_or(0);
        worst = worst.max(d);
        if d > CHANNEL_TOLERANCE {
            outliers += 1;
        }
    }
    let share = outliers as f64 / (want.len() / 3) as f64;
    assert!(
        share <= OUTLIER_SHARE,
        "{name}: {outliers} pixels differ by more than {CHANNEL_TOLERANCE} (worst {worst})"
    );
}

fn scene_of(mesh: scene::Mesh, name: &str) -> Scene {
    let built = MeshGrid::build(&mesh, name, &GridOptions::default()).expect("builds");
    Scene::from_mesh_grid(built, mesh).expect("scene")
}

#[test]
fn default_scene_matches_golden() {
    let scene = scene_of(
        default_scene(&LoadOptions::TRIANGLES).expect("built in"),
        "default",
    );
    let one = render_rgb(&scene, &default_camera(), 1);
    let two = render_rgb(&scene, &default_camera(), 2);
    assert!(one == two, "the image depends on the thread count");
    check("default-scene.png", &one);
}

#[test]
fn cornell_box_file_matches_golden() {
    let mesh = load_obj(
        &shared().scene("CornellBox-Original"),
        &LoadOptions::TRIANGLES,
    )
    .expect("loads");
    let scene = scene_of(mesh, "CornellBox-Original.obj");
    let camera = Camera::framing(scene.bounds(), 1.0);
    let rgb = render_rgb(&scene, &camera, 2);
    check("cornell-box.png", &rgb);
    // The paper's polygon path draws the same picture (the quads as polygons;
    // the one bent wall falls back to its fan triangles).
    let mesh = load_obj(
        &shared().scene("CornellBox-Original"),
        &LoadOptions::POLYGONS,
    )
    .expect("loads");
    let polygons = scene_of(mesh, "CornellBox-Original.obj");
    assert!(!polygons.grid().polygons().is_empty());
    assert_close(
        "polygons against triangles",
        &rgb,
        &render_rgb(&polygons, &camera, 2),
    );
}
