//! The deterministic random numbers the benchmark's rays and the tests'
//! scenes are drawn from: SplitMix64, so that a seed names the same rays on
//! every machine and in every crate.

use glam::Vec3;

/// Deterministic random numbers (SplitMix64, Steele, Lea & Flood 2014).
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator; every seed (0 included) gives a good stream.
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1), with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// Uniform in [0, 1) as an f32: the top 24 bits of [`next_u64`]
    /// over 2^24. 24 bits are an f32's whole significand, so every value
    /// is exact (a multiple of 2^−24) and none rounds up to 1. The tests'
    /// scenes and the peers bench's bounce rays are drawn with exactly
    /// this formula: changing it changes their rays.
    ///
    /// [`next_u64`]: SplitMix64::next_u64
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi) as an f32: `lo + (hi − lo) · next_f32()`
    /// (where `hi − lo` or the product rounds, `hi` itself can come out).
    pub fn range_f32(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// A point uniform in the box from `lo` to `hi`: x, y and z in that
    /// order, each by [`range_f32`](SplitMix64::range_f32).
    pub fn point_in(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        let x = self.range_f32(lo.x, hi.x);
        let y = self.range_f32(lo.y, hi.y);
        let z = self.range_f32(lo.z, hi.z);
        Vec3::new(x, y, z)
    }

    /// A direction uniform on the unit sphere (Archimedes: z uniform in
    /// [−1, 1], azimuth uniform).
    pub fn unit_vector(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, core::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_stream() {
        // SplitMix64's published first outputs for seed 0 (Vigna's
        // reference implementation): the generator must never drift, or
        // every seeded scene and ray set changes.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(rng.next_u64(), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn next_f32_is_the_top_24_bits() {
        let (mut a, mut b) = (SplitMix64::new(42), SplitMix64::new(42));
        for _ in 0..10_000 {
            let bits = b.next_u64() >> 40;
            let x = a.next_f32();
            assert_eq!(x, bits as f32 / 16_777_216.0);
            // Exact: scaling back gives the integer again.
            assert_eq!((x * 16_777_216.0) as u64, bits);
            assert!((0.0..1.0).contains(&x));
        }
        // The largest value stays below 1.
        assert!(((1u64 << 24) - 1) as f32 / 16_777_216.0 < 1.0);
    }

    #[test]
    fn ranges_and_points_stay_in_their_bounds_and_spread() {
        let mut rng = SplitMix64::new(7);
        let (lo, hi) = (Vec3::new(-2.0, 0.5, 10.0), Vec3::new(3.0, 0.75, 1e3));
        let mut low_half = [0usize; 3];
        for _ in 0..4000 {
            let r = rng.range_f32(-1.0, 1.0);
            assert!((-1.0..1.0).contains(&r), "{r}");
            let p = rng.point_in(lo, hi);
            for k in 0..3 {
                assert!(p[k] >= lo[k] && p[k] < hi[k], "{p}");
                low_half[k] += usize::from(p[k] < (lo[k] + hi[k]) / 2.0);
            }
        }
        // Each coordinate is drawn over its own interval, uniformly: about
        // half of 4000 below the middle (±5 standard deviations).
        for n in low_half {
            assert!((1840..=2160).contains(&n), "{low_half:?}");
        }
        // point_in draws x, y, z in turn by range_f32.
        let (mut a, mut b) = (SplitMix64::new(3), SplitMix64::new(3));
        let p = a.point_in(lo, hi);
        let q = Vec3::new(
            b.range_f32(lo.x, hi.x),
            b.range_f32(lo.y, hi.y),
            b.range_f32(lo.z, hi.z),
        );
        assert_eq!(p, q);
    }
}
