//! Puts the board's memory map on the linker's path and the grid and rays
//! the firmware embeds into OUT_DIR: `GRIDTRACE_GRID` (a file from
//! `gridtrace bake`) and `GRIDTRACE_RAYS` (a ray file of the shared
//! protocol), or by default the shared bunny_lowres scene, baked here with
//! the host's `gridtrace` (built from the workspace two levels up), and its
//! primary rays.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where the triangle count sits in a baked grid's header (after magic,
/// version, structure, bounds and resolution).
const TRIANGLES_AT: usize = 8 + 4 + 4 + 24 + 12;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let here = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = here.join("../..");
    let shared = root.join("../shared");

    fs::copy(here.join("memory.x"), out.join("memory.x")).expect("copying memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=GRIDTRACE_GRID");
    println!("cargo:rerun-if-env-changed=GRIDTRACE_RAYS");

    let grid = match env::var_os("GRIDTRACE_GRID") {
        Some(path) => PathBuf::from(path),
        None => bake_default(&root, &shared, &out),
    };
    let rays = env::var_os("GRIDTRACE_RAYS").map_or_else(
        || shared.join("bench/rays/bunny_lowres/primary.rays"),
        PathBuf::from,
    );
    println!("cargo:rerun-if-changed={}", grid.display());
    println!("cargo:rerun-if-changed={}", rays.display());

    let grid_bytes = fs::read(&grid).unwrap_or_else(|e| panic!("reading {}: {e}", grid.display()));
    let ray_bytes = fs::read(&rays).unwrap_or_else(|e| panic!("reading {}: {e}", rays.display()));
    assert!(
        ray_bytes.len().is_multiple_of(32),
        "{}: {} bytes is not a whole number of 32-byte rays",
        rays.display(),
        ray_bytes.len()
    );
    // The firmware checks the grid itself (GridView::in_place); the count
    // here only sizes its static buffer of ray-signature records.
    let triangles = grid_bytes
        .get(TRIANGLES_AT..TRIANGLES_AT + 4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .unwrap_or_else(|| panic!("{}: too short for a baked grid", grid.display()));
    fs::write(out.join("grid.bin"), &grid_bytes).expect("writing grid.bin");
    fs::write(out.join("rays.bin"), &ray_bytes).expect("writing rays.bin");
    fs::write(
        out.join("sizes.rs"),
        format!(
            "/// Triangles of the embedded grid (its header says).\nconst TRIANGLES: usize = {triangles};\n"
        ),
    )
    .expect("writing sizes.rs");
}

/// Bakes the shared bunny_lowres scene with the host's gridtrace, as
/// `.ci/firmware` does, into OUT_DIR.
fn bake_default(root: &Path, shared: &Path, out: &Path) -> PathBuf {
    let scene = shared.join("scenes/bunny_lowres.obj");
    let grid = out.join("default.grid");
    println!("cargo:rerun-if-changed={}", scene.display());
    let cargo = env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    // A host build: none of this build's target settings may leak into it.
    let status = Command::new(cargo)
        .current_dir(root)
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("CARGO_TARGET_DIR")
        .args([
            "run",
            "--release",
            "-q",
            "-p",
            "gridtrace",
            "--",
            "-q",
            "bake",
        ])
        .arg(&scene)
        .arg("-o")
        .arg(&grid)
        .status()
        .expect("running cargo to bake the default grid");
    assert!(
        status.success(),
        "baking {} failed; set GRIDTRACE_GRID to a file from `gridtrace bake`",
        scene.display()
    );
    grid
}
