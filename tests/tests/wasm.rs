//! grid-core and the scene builder compiled to `wasm32-unknown-unknown` and
//! run under Node give exactly the hits of the native build.
//!
//! The test builds `wasm-check` for the wasm target itself (in its own
//! target directory, so it never waits on the outer cargo's lock) and runs
//! it with `node`. Both the target (`rustup target add
//! wasm32-unknown-unknown`) and Node are required: CI installs them, and the
//! test fails with a message saying which is missing.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn wasm_hits_equal_native_hits() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let workspace = root.parent().expect("tests/ sits in the workspace");
    let target_dir = workspace.join("target").join("wasm-check");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(&cargo)
        .current_dir(workspace)
        .args([
            "build",
            "--quiet",
            "--release",
            "-p",
            "wasm-check",
            "--target",
            "wasm32-unknown-unknown",
        ])
        .arg("--target-dir")
        .arg(&target_dir)
        .status()
        .expect("could not run cargo");
    assert!(
        status.success(),
        "building wasm-check for wasm32-unknown-unknown failed (is the target installed? `rustup target add wasm32-unknown-unknown`)"
    );
    let wasm = target_dir.join("wasm32-unknown-unknown/release/wasm_check.wasm");
    let out = Command::new("node")
        .arg(root.join("wasm-check/run.mjs"))
        .arg(&wasm)
        .output()
        .expect("could not run `node`: Node.js is needed for the WebAssembly check");
    assert!(
        out.status.success(),
        "node failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let from_wasm = String::from_utf8(out.stdout).expect("hex output");

    let native = wasm_check::fixture_hits();
    // The fixture traces 2 × RAYS rays, 20 bytes each, plus the grid bytes.
    assert!(native.len() > 2 * wasm_check::RAYS as usize * 20);
    let hits = native
        .chunks(20)
        .take(wasm_check::RAYS as usize)
        .filter(|r| r[..4] != [0xff; 4])
        .count();
    assert!(hits > 500, "the fixture should hit something: {hits} hits");
    let native_hex: String = native.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(
        from_wasm.len(),
        native_hex.len(),
        "wasm and native results differ in length"
    );
    assert!(from_wasm == native_hex, "wasm and native hits differ");
}
