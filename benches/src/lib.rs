//! Deterministic inputs shared by the benchmarks in `benches/`, drawn from
//! `protocol::SplitMix64` so that every run benchmarks the same inputs.

use glam::Vec3;
use protocol::SplitMix64;

/// The paper's Example 1 scene: `n` randomly placed, randomly oriented
/// squares of side `side` in the unit cube, each as two triangles.
pub fn random_squares(n: usize, side: f32, seed: u64) -> Vec<[Vec3; 3]> {
    let mut rng = SplitMix64::new(seed);
    let mut out = Vec::with_capacity(2 * n);
    for _ in 0..n {
        let c = rng.point_in(Vec3::ZERO, Vec3::ONE);
        let u = rng.unit_vector();
        let w = u.cross(rng.unit_vector()).normalize_or(Vec3::Z);
        let u = w.cross(u).normalize_or(Vec3::X);
        let (a, b) = (u * side * 0.5, w * side * 0.5);
        let q = [c - a - b, c + a - b, c + a + b, c - a + b];
        out.push([q[0], q[1], q[2]]);
        out.push([q[0], q[2], q[3]]);
    }
    out
}
