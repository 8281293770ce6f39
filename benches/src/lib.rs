//! Deterministic inputs shared by the benchmarks in `benches/`.

use glam::Vec3;

/// A small deterministic generator, so every run benchmarks the same inputs.
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }

    /// Uniform in the unit cube.
    pub fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.next_f32(), self.next_f32(), self.next_f32())
    }

    /// Uniform on the unit sphere.
    pub fn direction(&mut self) -> Vec3 {
        loop {
            let v = self.vec3() * 2.0 - Vec3::ONE;
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

/// The paper's Example 1 scene: `n` randomly placed, randomly oriented
/// squares of side `side` in the unit cube, each as two triangles.
pub fn random_squares(n: usize, side: f32, seed: u64) -> Vec<[Vec3; 3]> {
    let mut rng = Lcg(seed);
    let mut out = Vec::with_capacity(2 * n);
    for _ in 0..n {
        let c = rng.vec3();
        let u = rng.direction();
        let w = u.cross(rng.direction()).normalize_or(Vec3::Z);
        let u = w.cross(u).normalize_or(Vec3::X);
        let (a, b) = (u * side * 0.5, w * side * 0.5);
        let q = [c - a - b, c + a - b, c + a + b, c - a + b];
        out.push([q[0], q[1], q[2]]);
        out.push([q[0], q[2], q[3]]);
    }
    out
}
