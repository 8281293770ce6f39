//! Fuzzes the OBJ/MTL loader (`scene::load_obj_bytes`) and what follows a
//! successful load: scene statistics and `MeshGrid::build`, the step both
//! apps take next, under a small memory budget.
//!
//! Input: byte 0 picks triangles (even) or polygons (odd); the rest is the
//! OBJ text up to the first NUL byte, and every MTL file any `mtllib` names
//! is the text after it (no NUL: no MTL file exists). The property: no panic,
//! no hang, no allocation beyond the budget, whatever the bytes.

#![no_main]

use libfuzzer_sys::fuzz_target;
use scene::{GridOptions, LoadOptions, MeshGrid, load_obj_bytes};

/// Grid memory allowed per input: small, so that a scene wanting a huge grid
/// takes the budget-reduction path rather than exhausting the fuzzer's RSS.
const BUDGET: u64 = 2 << 20;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let options = if mode & 1 == 0 {
        LoadOptions::TRIANGLES
    } else {
        LoadOptions::POLYGONS
    };
    let (obj, mtl) = match rest.iter().position(|&b| b == 0) {
        Some(i) => (&rest[..i], Some(&rest[i + 1..])),
        None => (rest, None),
    };
    let provide = |_name: &str| mtl.map(<[u8]>::to_vec);
    match load_obj_bytes("fuzz.obj", obj, &provide, &options) {
        Err(e) => {
            // Every error renders as a message (MTL errors name the MTL file
            // by its `mtllib` name, which is arbitrary text here).
            assert!(!e.to_string().is_empty());
        }
        Ok(mesh) => {
            let _ = mesh.stats();
            for f in 0..mesh.face_count().min(64) {
                let _ = mesh.face_positions(f);
                let _ = mesh.is_degenerate_face(f);
            }
            let grid_options = GridOptions {
                memory_budget: BUDGET,
                ..GridOptions::default()
            };
            if let Ok(built) = MeshGrid::build(&mesh, "fuzz.obj", &grid_options) {
                assert!(built.grid.memory_bytes().total() as u64 <= 2 * BUDGET);
            }
        }
    }
});
