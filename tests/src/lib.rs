//! Helpers the integration tests in `tests/` share: where the shared data
//! lives, and reading the benchmark protocol's ray and hit files
//! (`shared/bench/PROTOCOL.md`).

use std::path::PathBuf;

use glam::Vec3;
use grid_core::Ray;

/// `../shared` beside the repository.
pub fn shared() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared")
}

/// Reads a ray file: 32-byte records of origin, tmin, direction, tmax.
pub fn read_rays(path: &std::path::Path) -> Vec<Ray> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(32)
        .map(|r| {
            let f =
                |k: usize| f32::from_le_bytes([r[4 * k], r[4 * k + 1], r[4 * k + 2], r[4 * k + 3]]);
            Ray::new(
                Vec3::new(f(0), f(1), f(2)),
                Vec3::new(f(4), f(5), f(6)),
                f(3),
                f(7),
            )
            .unwrap_or_else(|e| panic!("{}: bad ray: {e}", path.display()))
        })
        .collect()
}

/// Reads a hit file: 8-byte records of triangle number and t.
pub fn read_hits(path: &std::path::Path) -> Vec<(u32, f32)> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(8)
        .map(|r| {
            (
                u32::from_le_bytes([r[0], r[1], r[2], r[3]]),
                f32::from_le_bytes([r[4], r[5], r[6], r[7]]),
            )
        })
        .collect()
}

/// The protocol's agreement rule for one ray: both miss, or both hit with
/// |t_a − t_b| ≤ 1e-4 · max(1, |t_a|).
pub fn agree(a: (u32, f32), b: (u32, f32)) -> bool {
    match (a.0 == u32::MAX, b.0 == u32::MAX) {
        (true, true) => true,
        (false, false) => (a.1 - b.1).abs() <= 1e-4 * a.1.abs().max(1.0),
        _ => false,
    }
}

/// The scenes with reference ray sets.
pub const SCENES: [&str; 8] = [
    "CornellBox-Original",
    "CornellBox-Water",
    "bunny",
    "bunny_lowres",
    "teapot",
    "sponza_dabrovic",
    "conference",
    "dragon",
];

/// The ray sets of every scene.
pub const SETS: [&str; 3] = ["primary", "bounce", "shadow"];
