//! Fuzzes the mesh's byte form (`scene::Mesh::from_bytes`), which the web
//! page reads from its build worker beside the grid's bytes (the
//! `grid_bytes` target fuzzes those), and what the page does with a mesh
//! it accepts: its statistics, `MeshGrid::build` under a small memory
//! budget, the renderer's scene and a tiny frame traced a tile at a time.
//!
//! Input: the bytes (the seeds are the meshes of the `obj_loader` corpus,
//! loaded for triangles and for polygons, as `Mesh::to_bytes` writes them).
//! The properties: no panic, no hang, no allocation beyond the budget; a
//! mesh that loads writes back to exactly the same bytes.

#![no_main]

use libfuzzer_sys::fuzz_target;
use render::{IncrementalRender, RenderSettings, Scene};
use scene::{Camera, GridOptions, Mesh, MeshGrid};

/// Grid memory allowed per input, as in the `obj_loader` target.
const BUDGET: u64 = 2 << 20;

/// The frame traced per accepted mesh, as in the `web_upload` target.
const FRAME: [u32; 2] = [12, 9];

fuzz_target!(|data: &[u8]| {
    let mesh = match Mesh::from_bytes(data) {
        Ok(mesh) => mesh,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    assert_eq!(mesh.to_bytes(), data, "a mesh must write back to its bytes");
    let _ = mesh.stats();
    let options = GridOptions {
        memory_budget: BUDGET,
        ..GridOptions::default()
    };
    let Ok(built) = MeshGrid::build(&mesh, "mesh bytes", &options) else {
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
