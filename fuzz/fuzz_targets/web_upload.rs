//! Fuzzes what the web page does with files a user picks or drops: the set
//! of named files to `scene::load_obj_bundle` (which file is the OBJ, which
//! MTL each `mtllib` means, the parser on both), then what the page does
//! with a loaded mesh: `MeshGrid::build` under a small memory budget, the
//! renderer's scene, and a tiny frame traced a tile at a time
//! (`render::IncrementalRender`, the page's way of tracing).
//!
//! Input: files separated by NUL bytes, each its name up to the first
//! newline and its contents after it (a file with no newline has an empty
//! name), so corpus entries read as text. The property: no panic, no hang,
//! no allocation beyond the budget, whatever the names and bytes.

#![no_main]

use libfuzzer_sys::fuzz_target;
use render::{IncrementalRender, RenderSettings, Scene};
use scene::{Camera, GridOptions, LoadOptions, MeshGrid, load_obj_bundle};

/// Grid memory allowed per input, as in the `obj_loader` target.
const BUDGET: u64 = 2 << 20;

/// The frame traced per loaded scene: a few tiles, a handful of rays each
/// with the default bounces, so shading of arbitrary materials is reached.
const FRAME: [u32; 2] = [12, 9];

fuzz_target!(|data: &[u8]| {
    let files: Vec<(String, &[u8])> = data
        .split(|&b| b == 0)
        .map(|file| match file.iter().position(|&b| b == b'\n') {
            Some(i) => (String::from_utf8_lossy(&file[..i]).into_owned(), &file[i + 1..]),
            None => (String::new(), file),
        })
        .collect();
    let named: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (n.as_str(), *b)).collect();
    let mesh = match load_obj_bundle(&named, &LoadOptions::TRIANGLES) {
        Ok(mesh) => mesh,
        Err(e) => {
            // Every error renders as a one-line message.
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    let options = GridOptions {
        memory_budget: BUDGET,
        ..GridOptions::default()
    };
    let Ok(built) = MeshGrid::build(&mesh, "upload", &options) else {
        return;
    };
    let Ok(scene) = Scene::from_mesh_grid(built, mesh) else {
        return;
    };
    let settings = RenderSettings {
        width: FRAME[0],
        height: FRAME[1],
        tile: 4,
        ..RenderSettings::default()
    };
    let camera = Camera::framing(scene.bounds(), FRAME[0] as f32 / FRAME[1] as f32);
    let mut frame = IncrementalRender::new(camera, settings);
    while frame.trace_tile(&scene) {}
    let frame = frame.finish().expect("every tile was traced");
    assert_eq!(frame.rgb.len(), (FRAME[0] * FRAME[1]) as usize);
});
