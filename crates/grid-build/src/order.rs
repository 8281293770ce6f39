//! The order triangles are stored in: along a Morton (Z-order) curve of
//! their centroids, so that triangles listed by the same or neighbouring
//! voxels lie near each other in memory, and so do their ray signatures
//! (the mailbox is indexed by triangle). A voxel's list is then a few
//! cache lines rather than one line per triangle wherever the file happened
//! to put it. Measured in docs/benchmarks.md (performance log, "Triangles
//! stored in Morton order").
//!
//! Not in the paper, which leaves the order of the objects open.

#[cfg(not(target_arch = "wasm32"))]
use rayon::prelude::*;

use glam::Vec3;

/// Bits per axis of the Morton code: 32 cells per axis, 2^15 codes, so the
/// sort is a counting sort of two passes. A cell of the dragon's auto grid
/// (138×97×62) then spans a few voxels per axis; 1024 cells per axis (a
/// comparison sort of 64-bit keys, three times the time) traced no faster.
const BITS: u32 = 5;

/// The Morton code of `p` in the box `[lo, lo + cells/scale]`, per axis
/// quantised to `BITS` bits. A NaN coordinate (which the grid build
/// rejects anyway) counts as 0: no panic here.
#[inline]
fn morton(p: Vec3, lo: Vec3, scale: Vec3) -> u64 {
    let max = ((1u32 << BITS) - 1) as f32;
    // max/min, not `clamp`, which asserts; `as` saturates and maps NaN to 0.
    let q = ((p - lo) * scale).max(Vec3::ZERO).min(Vec3::splat(max));
    grid_core::morton3(q.to_array().map(|c| c as u32))
}

/// The permutation that sorts `triangles` along the Morton curve of their
/// centroids in the box `[lo, hi]` (the grid's, which holds them all):
/// `order[i]` is the index, in `triangles`, of the i-th triangle in the new
/// order. Deterministic (ties keep their original order).
pub fn morton_order(triangles: &[[Vec3; 3]], lo: Vec3, hi: Vec3) -> Vec<u32> {
    // Three times the centroid, against a box scaled by three: no division.
    let centroid = |t: &[Vec3; 3]| t[0] + t[1] + t[2];
    let (lo, hi) = (lo * 3.0, hi * 3.0);
    let extent = hi - lo;
    let cells = ((1u32 << BITS) - 1) as f32;
    // A flat axis (extent 0) or a non-finite box: scale 0, code 0.
    let scale = Vec3::select(
        extent.cmpgt(Vec3::ZERO) & extent.is_finite_mask(),
        Vec3::splat(cells) / extent,
        Vec3::ZERO,
    );
    let code = |t: &[Vec3; 3]| morton(centroid(t), lo, scale) as u16;
    #[cfg(not(target_arch = "wasm32"))]
    let codes: Vec<u16> = triangles.par_iter().map(code).collect();
    #[cfg(target_arch = "wasm32")]
    let codes: Vec<u16> = triangles.iter().map(code).collect();
    // A counting sort: stable, so ties keep the file's order.
    let mut start = vec![0u32; 1 << (3 * BITS)];
    for &c in &codes {
        start[c as usize] += 1;
    }
    let mut sum = 0;
    for s in &mut start {
        (*s, sum) = (sum, sum + *s);
    }
    let mut order = vec![0u32; triangles.len()];
    for (i, &c) in codes.iter().enumerate() {
        order[start[c as usize] as usize] = i as u32;
        start[c as usize] += 1;
    }
    order
}

/// `items` in `order` (a permutation from [`morton_order`]).
pub(crate) fn permuted<T: Copy + Send + Sync>(items: &[T], order: &[u32]) -> Vec<T> {
    #[cfg(not(target_arch = "wasm32"))]
    return order.par_iter().map(|&i| items[i as usize]).collect();
    #[cfg(target_arch = "wasm32")]
    return order.iter().map(|&i| items[i as usize]).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_quantised_centroids() {
        let p = Vec3::ZERO;
        let scale = Vec3::ONE;
        // x is the lowest bit of each triple, then y, then z.
        assert_eq!(morton(Vec3::X, p, scale), 0b001);
        assert_eq!(morton(Vec3::Y, p, scale), 0b010);
        assert_eq!(morton(Vec3::Z, p, scale), 0b100);
        assert_eq!(morton(Vec3::splat(f32::NAN), p, scale), 0);
    }

    fn tri(c: Vec3) -> [Vec3; 3] {
        [c, c + Vec3::X * 0.01, c + Vec3::Y * 0.01]
    }

    #[test]
    fn order_is_a_permutation_along_the_curve() {
        // Corners of a cube, in a scrambled order.
        let corners = [7, 0, 5, 2, 3, 6, 1, 4].map(|k: u32| {
            tri(Vec3::new(
                (k & 1) as f32,
                (k >> 1 & 1) as f32,
                (k >> 2 & 1) as f32,
            ))
        });
        let order = morton_order(&corners, Vec3::ZERO, Vec3::ONE);
        // Sorted by Morton code, corner k comes k-th.
        assert_eq!(order, [1, 6, 3, 4, 7, 2, 5, 0]);
        assert!(morton_order(&[], Vec3::ZERO, Vec3::ONE).is_empty());
        // Flat and degenerate inputs: a permutation, no panic.
        let flat = [tri(Vec3::ZERO), tri(Vec3::ZERO), tri(Vec3::X)];
        assert_eq!(morton_order(&flat, Vec3::ZERO, Vec3::X), [0, 1, 2]);
        let bad = [tri(Vec3::splat(f32::NAN)), tri(Vec3::ONE), tri(Vec3::ZERO)];
        let mut o = morton_order(&bad, Vec3::ZERO, Vec3::splat(f32::INFINITY));
        o.sort_unstable();
        assert_eq!(o, [0, 1, 2]);
    }

    #[test]
    fn permuted_follows_the_order() {
        assert_eq!(permuted(&['a', 'b', 'c'], &[2, 0, 1]), ['c', 'a', 'b']);
    }
}
