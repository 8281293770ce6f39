//! Times `wasm_check::build_sphere` natively, for comparison with
//! `time_build.mjs` (the same build in WebAssembly under Node): the fastest
//! of five builds per size, one thread.
//!
//! `RAYON_NUM_THREADS=1 cargo run --release -p wasm-check --example time_build`
//! (one thread, as in the browser, where the build has no threads).

use std::time::Instant;

fn main() {
    for levels in [4u32, 5, 6, 7, 8] {
        let mut best = f64::INFINITY;
        let mut refs = 0;
        for _ in 0..5 {
            let start = Instant::now();
            refs = wasm_check::build_sphere(levels);
            best = best.min(start.elapsed().as_secs_f64() * 1e3);
        }
        let triangles = 20u64 << (2 * levels);
        println!("native: {triangles} triangles, {refs} references, build {best:.1} ms");
    }
}
