//! The watertight test's prefilter with rays, not triangles, in the SIMD
//! lanes: one triangle against four rays of a packet at once (Wald et al.
//! 2006 test each cell's triangles against the packet's rays side by side).
//!
//! Lane i computes, for ray i, exactly the f32 operations in the same order
//! that `triangle::candidates4` computes for one triangle of its lanes
//! (and so that `triangle::intersect` computes first): the shear of each
//! vertex, the edge functions U, V, W, and the rejection by the ray's box
//! bound and then by the triangle's own bound with that ray's σ (both of
//! `candidates4`'s rules, `triangle::candidate_lanes`). So a lane is cleared only where
//! `intersect` would return `None` without its exact path, and every other
//! lane goes on to `intersect` itself: the hits are the single-ray path's,
//! bit for bit.
//!
//! The rays of a packet share their axis permutation (kx, ky, kz), so a
//! vertex's coordinates on those axes are the same in every lane.

use glam::Vec4;

use crate::simd::Lane;
use crate::triangle::{self, ShearedRay};

/// The prefilter's constants of as many rays as the lane type `L` has
/// lanes (four in a `Vec4`; eight in the AVX2 path's vector), one ray per
/// lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayLanes<L> {
    /// The origins on the axes kx, ky, kz.
    o: [L; 3],
    /// The shears Sx, Sy.
    s: [L; 2],
    /// The rays' error bounds for the grid's box (`ShearedRay::within`).
    bound: L,
    /// The rays' σ of the triangles' own error bounds.
    sigma: L,
}

/// Four rays in `Vec4` lanes: every CPU.
pub(crate) type RayLanes4 = RayLanes<Vec4>;

impl<L: Lane> RayLanes<L> {
    /// The lanes of rays sharing one axis permutation (lane i is ray i;
    /// `rays` has one per lane).
    #[inline(always)]
    pub(crate) fn new(rays: &[&ShearedRay]) -> RayLanes<L> {
        // Each ray's constants once (at most eight lanes): o[kx], o[ky],
        // o[kz], Sx, Sy, the box bound, σ.
        let mut c = [[0.0f32; 7]; 8];
        for (slot, ray) in c.iter_mut().zip(rays) {
            let (o, s, bound, _, sigma) = ray.lane_constants();
            *slot = [o[0], o[1], o[2], s[0], s[1], bound, sigma];
        }
        let lane = |k: usize| L::from_fn(|i| c[i][k]);
        RayLanes {
            o: [lane(0), lane(1), lane(2)],
            s: [lane(3), lane(4)],
            bound: lane(5),
            sigma: lane(6),
        }
    }

    /// Which of the rays may hit the triangle whose vertices are
    /// `v[j] = (v[kx], v[ky], v[kz])` on the rays' permuted axes: bit i for
    /// lane i, clear when the triangle is certainly missed (see the module
    /// doc).
    #[inline(always)]
    pub(crate) fn candidates(&self, v: &[[f32; 3]; 3]) -> u32 {
        // `ShearedRay::shear_lanes`, with the vertex splat and the ray in
        // the lanes: A = V − O; x = A[kx] − Sx·A[kz], y likewise.
        // A function, not a closure: a closure would not be inlined into
        // the AVX2 code of `candidates8`.
        #[inline(always)]
        fn shear<L: Lane>(o: [L; 3], s: [L; 2], p: &[f32; 3]) -> [L; 4] {
            triangle::shear_lanes(o, s, [L::splat(p[0]), L::splat(p[1]), L::splat(p[2])])
        }
        let (o, s) = (self.o, self.s);
        triangle::candidate_lanes(
            [shear(o, s, &v[0]), shear(o, s, &v[1]), shear(o, s, &v[2])],
            self.bound,
            self.sigma,
        )
    }
}

/// Eight rays in AVX2 lanes ([`crate::Lanes::Eight`]).
#[cfg(target_arch = "x86_64")]
pub(crate) type RayLanes8 = RayLanes<crate::wide::F8>;

#[cfg(target_arch = "x86_64")]
impl RayLanes8 {
    /// [`RayLanes::new`] for eight rays, compiled for AVX2.
    ///
    /// Safe to call only where the CPU has AVX2 (`Lanes::is_supported`).
    #[target_feature(enable = "avx2")]
    pub(crate) fn new8(rays: &[&ShearedRay; 8]) -> RayLanes8 {
        RayLanes::new(rays)
    }

    /// [`RayLanes::candidates`] compiled for AVX2: the eight rays' lanes
    /// against one triangle.
    ///
    /// Safe to call only where the CPU has AVX2 (`Lanes::is_supported`).
    #[target_feature(enable = "avx2")]
    pub(crate) fn candidates8(&self, v: &[[f32; 3]; 3]) -> u32 {
        self.candidates(v)
    }
}

/// A packet's beam in ray space: bounds, over its rays, of the sheared
/// coordinates `X = (v[kx] − o[kx]) − σx·(v[kz] − o[kz])` (and Y) of any
/// point `v`, so that one test culls a triangle for the whole packet (the
/// frustum culling of Wald et al. 2006, §4.2): a triangle all three of
/// whose vertices lie, for every ray, on one side of the ray in x (or in
/// y) is certainly missed by every ray.
///
/// Measured from a reference point `c` (the first ray's origin): with
/// `v' = v − c` and `a = (o[kx] − c[kx]) − σx·(o[kz] − c[kz])` per ray,
/// `X = v'[kx] − σx·v'[kz] − a`, so `X ≥ v'x − max(σlo·v'z, σhi·v'z) − ahi`
/// and `X ≤ v'x − min(σlo·v'z, σhi·v'z) − alo` for every ray. The bounds are
/// computed in f32 and trusted only beyond [`BEAM_MARGIN`] of their
/// magnitudes, hundreds of times their rounding error: a culled triangle
/// is an exact miss, which `intersect` (exact there) would also reject.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Beam {
    /// The reference point on the axes kx, ky, kz, in all lanes.
    c: [Vec4; 3],
    /// The smallest and largest shear on x and on y, in all lanes.
    s_lo: [Vec4; 2],
    s_hi: [Vec4; 2],
    /// The smallest and largest intercept `a` on x and on y, in all lanes.
    a_lo: [Vec4; 2],
    a_hi: [Vec4; 2],
    /// Largest |shear| and |intercept| on x and y (for the margin).
    s_abs: [Vec4; 2],
    a_abs: [Vec4; 2],
}

/// The relative margin of [`Beam`]'s bounds: its f32 arithmetic errs by a
/// few units of 2^-24 of the magnitudes involved.
const BEAM_MARGIN: f32 = 1e-5;

/// An absolute floor of [`Beam`]'s margin, far above f32's underflow.
const BEAM_FLOOR: f32 = 1e-30;

impl Beam {
    /// A beam that culls nothing, for a packet not yet loaded.
    pub(crate) fn empty() -> Beam {
        let (zero, inf) = (Vec4::ZERO, Vec4::INFINITY);
        Beam {
            c: [zero; 3],
            s_lo: [-inf; 2],
            s_hi: [inf; 2],
            a_lo: [-inf; 2],
            a_hi: [inf; 2],
            s_abs: [inf; 2],
            a_abs: [inf; 2],
        }
    }

    /// The beam of rays with these origins and directions (on the axes kx,
    /// ky, kz; `d[2]` non-zero).
    pub(crate) fn new(rays: impl Iterator<Item = ([f32; 3], [f32; 3])> + Clone) -> Option<Beam> {
        let (c, _) = rays.clone().next()?;
        let (mut s_lo, mut s_hi, mut a_lo, mut a_hi) = (
            [f64::INFINITY; 2],
            [f64::NEG_INFINITY; 2],
            [f64::INFINITY; 2],
            [f64::NEG_INFINITY; 2],
        );
        for (o, d) in rays {
            let z = f64::from(o[2]) - f64::from(c[2]);
            for a in 0..2 {
                let s = f64::from(d[a]) / f64::from(d[2]);
                let icpt = (f64::from(o[a]) - f64::from(c[a])) - s * z;
                s_lo[a] = s_lo[a].min(s);
                s_hi[a] = s_hi[a].max(s);
                a_lo[a] = a_lo[a].min(icpt);
                a_hi[a] = a_hi[a].max(icpt);
            }
        }
        let v = |x: [f64; 2]| x.map(|x| Vec4::splat(x as f32));
        let abs = |lo: [f64; 2], hi: [f64; 2]| {
            [0, 1].map(|a| Vec4::splat(lo[a].abs().max(hi[a].abs()) as f32))
        };
        Some(Beam {
            c: c.map(Vec4::splat),
            s_lo: v(s_lo),
            s_hi: v(s_hi),
            a_lo: v(a_lo),
            a_hi: v(a_hi),
            s_abs: abs(s_lo, s_hi),
            a_abs: abs(a_lo, a_hi),
        })
    }

    /// Whether every ray of the beam certainly misses the triangle with
    /// vertices `v[j]` on the axes kx, ky, kz.
    #[inline]
    pub(crate) fn culls(&self, v: &[[f32; 3]; 3]) -> bool {
        let lane = |k: usize| Vec4::new(v[0][k], v[1][k], v[2][k], v[2][k]) - self.c[k];
        let z = lane(2);
        let zabs = z.abs();
        let side = |a: usize| {
            let w = lane(a);
            let (p, q) = (self.s_lo[a] * z, self.s_hi[a] * z);
            let lo = (w - p.max(q)) - self.a_hi[a];
            let hi = (w - p.min(q)) - self.a_lo[a];
            let margin = (w.abs() + self.s_abs[a] * zabs + self.a_abs[a]) * BEAM_MARGIN
                + Vec4::splat(BEAM_FLOOR);
            lo.cmpgt(margin).all() || hi.cmplt(-margin).all()
        };
        side(0) || side(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::triangle::{candidates4, intersect};
    use glam::Vec3;
    use proptest::prelude::*;

    fn vec3_in(r: f32) -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-r..r).prop_map(Vec3::from_array)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The beam culls only triangles every one of its rays misses:
        /// rays from nearby origins (or one) in nearby directions, and
        /// triangles near them, some culled, some not.
        #[test]
        fn beam_culls_only_misses(
            tri in prop::array::uniform3(vec3_in(2.0)),
            o in vec3_in(2.0),
            jitter in prop_oneof![Just(0.0f32), 1e-6f32..1e-2, 0.01f32..0.5],
            aims in prop::array::uniform8((0.0f32..1.0, 0.0f32..1.0, vec3_in(1.0))),
            offset in 0.0f32..0.3,
        ) {
            let rays: alloc::vec::Vec<(Vec3, Vec3)> = aims.iter().map(|&(a, b, j)| {
                let origin = o + j * jitter;
                let target = tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0]) + Vec3::splat(offset);
                (origin, target - origin)
            }).filter(|(_, d)| d.abs().max_element() >= f32::MIN_POSITIVE).collect();
            prop_assume!(!rays.is_empty());
            let k = ShearedRay::new(rays[0].0, rays[0].1).lane_constants().3;
            let rays: alloc::vec::Vec<_> = rays.into_iter()
                .filter(|(o, d)| ShearedRay::new(*o, *d).lane_constants().3 == k).collect();
            let perm = |v: Vec3| { let a = v.to_array(); [a[k[0]], a[k[1]], a[k[2]]] };
            let beam = Beam::new(rays.iter().map(|(o, d)| (perm(*o), perm(*d)))).unwrap();
            if beam.culls(&tri.map(perm)) {
                for (o, d) in &rays {
                    let ray = ShearedRay::new(*o, *d);
                    prop_assert!(intersect(&ray, &tri, f32::NEG_INFINITY, f32::INFINITY).is_none());
                }
            }
        }

        /// Rays in lanes decide as triangles in lanes, by both rules: a
        /// lane is kept exactly where `candidates4` keeps that ray for that
        /// triangle, and a cleared lane is a miss of `intersect`.
        #[test]
        fn ray_lanes_equal_triangle_lanes(
            tri in prop::array::uniform3(vec3_in(10.0)),
            o in vec3_in(10.0),
            aims in prop::array::uniform4((0.0f32..1.2, 0.0f32..1.2, -0.2f32..0.2)),
            pad in 0.0f32..20.0,
        ) {
            // Four rays from one origin aimed near the triangle.
            let dirs = aims.map(|(a, b, c)| {
                tri[0] + a * (tri[1] - tri[0]) + b * (tri[2] - tri[0]) + Vec3::splat(c) - o
            });
            prop_assume!(dirs.iter().all(|d| d.abs().max_element() >= f32::MIN_POSITIVE));
            let lo = tri.iter().fold(Vec3::INFINITY, |m, v| m.min(*v)).min(o) - pad;
            let hi = tri.iter().fold(Vec3::NEG_INFINITY, |m, v| m.max(*v)).max(o) + pad;
            let all = dirs.map(|d| ShearedRay::within(o, d, lo, hi));
            // A packet shares one axis permutation: others give way to ray 0.
            let k = all[0].lane_constants().3;
            let rays = all.map(|r| if r.lane_constants().3 == k { r } else { all[0] });
            let v = tri.map(|p| { let a = p.to_array(); [a[k[0]], a[k[1]], a[k[2]]] });
            let got = RayLanes4::new(&[&rays[0], &rays[1], &rays[2], &rays[3]]).candidates(&v);
            for (i, ray) in rays.iter().enumerate() {
                // candidates4 rejects by the box bound and then by the
                // triangle's own: the rays' lanes keep exactly its lanes.
                let alone = candidates4(ray, [&tri; 4]) & 1;
                prop_assert_eq!(got >> i & 1, alone, "lane {}", i);
                if got >> i & 1 == 0 {
                    prop_assert!(intersect(ray, &tri, f32::NEG_INFINITY, f32::INFINITY).is_none());
                }
            }
        }
    }
}
