//! Which rays of an unordered set belong in one packet: a sort key that
//! puts coherent rays next to each other, whatever order they came in.
//!
//! Rays walk together only when they share the watertight test's axis
//! permutation (the dominant axis and its sign); among those, rays from
//! nearby origins in nearby directions cross nearly the same cells. The
//! key is, from its top bit down: the permutation, the Morton code of the
//! origin in the grid's box, and the Morton code of the direction's shear
//! `(d[kx]/d[kz], d[ky]/d[kz])` — for one pinhole camera that is the image
//! plane, so its rays sort into compact tiles of pixels.

use glam::Vec3;

use crate::spec::Aabb;

/// Bits per axis of the origin's Morton code.
const ORIGIN_BITS: u32 = 9;

/// Bits per axis of the shear's Morton code.
const SHEAR_BITS: u32 = 17;

/// The Morton (Z-order) code of the cell `c`: its coordinates' low 21 bits
/// interleaved, x in bit 0, y in bit 1, z in bit 2, and so on up. One home
/// for the interleave: the packet keys here, and the order the builder
/// stores triangles in (`grid-build`).
pub fn morton3(c: [u32; 3]) -> u64 {
    spread3(u64::from(c[0])) | spread3(u64::from(c[1])) << 1 | spread3(u64::from(c[2])) << 2
}

/// Spreads the low 21 bits of `x` to every third bit (bit b to bit 3b).
fn spread3(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    (x | x << 2) & 0x1249_2492_4924_9249
}

/// Spreads the low 32 bits of `x` to every second bit (bit b to bit 2b).
fn spread2(x: u64) -> u64 {
    let mut x = x & 0xffff_ffff;
    x = (x | x << 16) & 0x0000_ffff_0000_ffff;
    x = (x | x << 8) & 0x00ff_00ff_00ff_00ff;
    x = (x | x << 4) & 0x0f0f_0f0f_0f0f_0f0f;
    x = (x | x << 2) & 0x3333_3333_3333_3333;
    (x | x << 1) & 0x5555_5555_5555_5555
}

/// `x` in `[lo, hi]` as an integer of `bits` bits (clamped; NaN gives 0).
fn quantise(x: f32, lo: f32, hi: f32, bits: u32) -> u64 {
    let top = ((1u64 << bits) - 1) as f32;
    let q = (x - lo) / (hi - lo) * top;
    if q >= 0.0 { q.min(top) as u64 } else { 0 }
}

/// The sort key of a ray from `origin` along `direction` (finite, not
/// zero) for a grid over `bounds`: sorting rays by it makes every run of
/// [`crate::PACKET_RAYS`] as coherent as the set allows.
pub fn packet_key(origin: Vec3, direction: Vec3, bounds: Aabb) -> u64 {
    let a = direction.abs();
    let kz = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let d = direction.to_array();
    let class = (kz * 2 + usize::from(d[kz] < 0.0)) as u64;
    let (lo, hi, o) = (
        bounds.min().to_array(),
        bounds.max().to_array(),
        origin.to_array(),
    );
    let origin_code = morton3([0, 1, 2].map(|k| quantise(o[k], lo[k], hi[k], ORIGIN_BITS) as u32));
    let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
    let shear = |k: usize| quantise(d[k] / d[kz], -1.0, 1.0, SHEAR_BITS);
    let shear_code = spread2(shear(kx)) | spread2(shear(ky)) << 1;
    class << 61 | origin_code << (2 * SHEAR_BITS) | shear_code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_interleave_bits() {
        let slow =
            |x: u64, bits: u32, gap: u32| (0..bits).fold(0, |m, b| m | ((x >> b) & 1) << (b * gap));
        for x in [0u64, 1, 0b1011, 0x1f_ffff, 0x15_5555, 0x0a_aaaa, 123_457] {
            assert_eq!(spread3(x), slow(x, 21, 3));
            assert_eq!(spread2(x), slow(x, 32, 2));
        }
        assert_eq!(spread2(0xffff_ffff), 0x5555_5555_5555_5555);
        assert_eq!(morton3([1, 0, 0]), 1);
        assert_eq!(morton3([0, 1, 0]), 2);
        assert_eq!(morton3([0, 0, 1]), 4);
        assert_eq!(morton3([3, 5, 6]), 0b110_101_011);
    }

    #[test]
    fn keys_group_by_permutation_then_origin_then_direction() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap();
        let o = Vec3::splat(0.5);
        // Opposite signs on the dominant axis never share a run.
        let up = packet_key(o, Vec3::new(0.1, 0.0, 1.0), b);
        let down = packet_key(o, Vec3::new(0.1, 0.0, -1.0), b);
        assert_ne!(up >> 61, down >> 61);
        // Same origin: nearby directions are nearer in key than far ones.
        let near = packet_key(o, Vec3::new(0.1001, 0.0, 1.0), b);
        let far = packet_key(o, Vec3::new(0.6, 0.3, 1.0), b);
        assert!(up.abs_diff(near) < up.abs_diff(far));
        // The origin outranks the direction.
        let moved = packet_key(Vec3::splat(0.9), Vec3::new(0.1, 0.0, 1.0), b);
        assert!(up.abs_diff(far) < up.abs_diff(moved));
        // Out-of-box origins clamp; NaN-free for any finite input.
        let outside = packet_key(Vec3::splat(-100.0), Vec3::Z, b);
        assert_eq!(outside >> (2 * SHEAR_BITS) & ((1 << 27) - 1), 0);
    }
}
