//! Watertight ray/triangle intersection after Woop, Benthin & Wald,
//! "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013: the object test
//! the paper's traversal (§II) runs on each triangle a voxel lists.
//!
//! The vertices are moved into a ray space where the ray starts at the
//! origin and runs along +z: translate by the ray origin, permute the axes so
//! the dominant direction axis becomes z, and shear so the direction becomes
//! (0, 0, 1). The 2D edge functions U, V, W of the sheared triangle then tell
//! on which side of each edge the ray passes.
//!
//! Invariants that make the test watertight:
//! - A vertex's sheared coordinates depend only on the vertex and the ray, so
//!   two triangles that share an edge see the very same sheared edge.
//! - Each edge function is `a·b − c·d` of sheared coordinates. Rounding is
//!   monotone, so in f32 it either has the exact sign or is 0.0; on 0.0 it is
//!   recomputed in f64, where the products of f32 values are exact and the
//!   sign is exact. Reversing an edge negates its function exactly. A ray
//!   through a shared edge or vertex therefore sees consistent signs in all
//!   triangles around it and cannot slip between them.
//! - A hit counts when `tmin <= t <= tmax`, decided on the returned `t`; the
//!   early-out before the division never rejects a `t` that would pass.
//! - Zero-area triangles (see [`is_degenerate`]) never hit.

use glam::{DVec3, Vec3, Vec4, Vec4Swizzles};

/// Per-ray constants of the watertight test (axis permutation kx,ky,kz and
/// shear Sx,Sy,Sz), computed once per ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShearedRay {
    origin: Vec3,
    dir: Vec3,
    /// The permutation: ray-space x, y, z are these world axes.
    k: [usize; 3],
    /// The origin's coordinates on the permuted axes, each in all lanes.
    o: [Vec4; 3],
    /// The shear Sx = d[kx]/d[kz], Sy = d[ky]/d[kz], in all lanes.
    s: [Vec4; 2],
}

impl ShearedRay {
    /// `dir` is guaranteed finite and non-zero by the caller.
    #[inline]
    pub(crate) fn new(origin: Vec3, dir: Vec3) -> Self {
        let a = dir.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Mirroring z (a negative dominant component) flips the handedness of
        // ray space; swapping x and y flips it back, so the triangle's winding
        // keeps its meaning in the sign of det.
        // Arrays, not `Vec3`, whose `Index` is a `match` per access.
        let (d, o) = (dir.to_array(), origin.to_array());
        if d[kz] < 0.0 {
            core::mem::swap(&mut kx, &mut ky);
        }
        let dz = d[kz];
        ShearedRay {
            origin,
            dir,
            k: [kx, ky, kz],
            o: [kx, ky, kz].map(|k| Vec4::splat(o[k])),
            s: [Vec4::splat(d[kx] / dz), Vec4::splat(d[ky] / dz)],
        }
    }

    /// The three vertices in ray space, sheared so the ray runs along +z
    /// through the origin: their x in the lanes of the first vector, their y
    /// in the second (z is not needed, see `accept`). Lane i is vertex i;
    /// the fourth lane is unused.
    ///
    /// This is Woop et al.'s `A = V − O; Ax = A[kx] − Sx·A[kz]` with the
    /// three vertices side by side in SIMD lanes: the same operations in the
    /// same order as the one-vertex-at-a-time form, so the same bits, and
    /// shared edges stay shared.
    #[inline]
    fn shear(&self, v: &[Vec3; 3]) -> (Vec4, Vec4) {
        let [kx, ky, kz] = self.k;
        // Indexing the arrays, not `Vec3` (whose `Index` is a `match`).
        let [a, b, c]: [&[f32; 3]; 3] = [v[0].as_ref(), v[1].as_ref(), v[2].as_ref()];
        let lanes = |k: usize| Vec4::new(a[k], b[k], c[k], 0.0);
        let az = lanes(kz) - self.o[2];
        let x = (lanes(kx) - self.o[0]) - self.s[0] * az;
        let y = (lanes(ky) - self.o[1]) - self.s[1] * az;
        (x, y)
    }
}

/// A hit: ray parameter t (in units of the ray direction, point = origin +
/// t*dir) and barycentrics u (weight of vertex 1) and v (weight of vertex 2):
/// point = (1-u-v)*v0 + u*v1 + v*v2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TriHit {
    /// Ray parameter of the hit.
    pub(crate) t: f32,
    /// Barycentric weight of vertex 1.
    pub(crate) u: f32,
    /// Barycentric weight of vertex 2.
    pub(crate) v: f32,
}

/// Both faces count. Returns Some only when tmin <= t <= tmax (inclusive).
/// Zero-area triangles never hit.
#[inline]
pub(crate) fn intersect(ray: &ShearedRay, v: &[Vec3; 3], tmin: f32, tmax: f32) -> Option<TriHit> {
    let (x, y) = ray.shear(v);
    // The edge functions, one per lane: U of edge v1→v2 (the weight of v0),
    // V of v2→v0, W of v0→v1; each is q.x·p.y − q.y·p.x for edge p→q, so
    // lane i pairs vertex i+2 (q) with vertex i+1 (p).
    let (x1, y1, x2, y2) = (x.yzxw(), y.yzxw(), x.zxyw(), y.zxyw());
    let e = x2 * y1 - y2 * x1;
    let [eu, ev, ew, _] = e.to_array();
    let det = eu + ev + ew;
    // 0.0 hides the sign of an edge function (the paper's fallback); a
    // non-finite det means a product overflowed f32.
    let zero = e.cmpeq(Vec4::ZERO).bitmask() & 0b111;
    if zero != 0 || !det.is_finite() {
        let (x, y) = (x.to_array(), y.to_array());
        return intersect_f64(
            [[x[0], y[0]], [x[1], y[1]], [x[2], y[2]]],
            ray,
            v,
            tmin,
            tmax,
        );
    }
    // Mixed signs: the ray passes outside an edge.
    let negative = e.cmplt(Vec4::ZERO).bitmask() & 0b111;
    if negative != 0 && negative != 0b111 {
        return None;
    }
    // Here U, V and W are non-zero and share a sign, so det is non-zero.

    // The edge functions decided inside or outside, watertight; t comes
    // from the plane in f64 (see `accept`), so no f32 T is needed here.
    let rcp = 1.0 / det;
    accept(ray, v, ev * rcp, ew * rcp, tmin, tmax)
}

/// The first half of [`intersect`] for four triangles at once, one per
/// SIMD lane (a voxel's list is tested four at a time): a bit per lane,
/// set when [`intersect`] could hit that triangle and clear when it
/// certainly rejects it (its three edge functions are non-zero, det is
/// finite and the signs are mixed).
///
/// Lane i computes exactly the f32 operations, in the same order, that
/// [`intersect`] computes for triangle i, so the two decide every triangle
/// alike; the few candidates are then given to [`intersect`] itself, which
/// keeps the whole test watertight and the hits bit-identical.
#[inline]
pub(crate) fn candidates4(ray: &ShearedRay, tris: [&[Vec3; 3]; 4]) -> u32 {
    let [kx, ky, kz] = ray.k;
    // Vertex j of the four triangles on world axis k, one per lane
    // (arrays, not `Vec3`, whose `Index` is a `match`).
    let [a, b, c, d] = tris;
    let at = |v: &Vec3, k: usize| -> f32 { AsRef::<[f32; 3]>::as_ref(v)[k] };
    let lanes =
        |j: usize, k: usize| Vec4::new(at(&a[j], k), at(&b[j], k), at(&c[j], k), at(&d[j], k));
    let sheared = |j: usize| {
        let az = lanes(j, kz) - ray.o[2];
        let x = (lanes(j, kx) - ray.o[0]) - ray.s[0] * az;
        let y = (lanes(j, ky) - ray.o[1]) - ray.s[1] * az;
        (x, y)
    };
    let [(x0, y0), (x1, y1), (x2, y2)] = [sheared(0), sheared(1), sheared(2)];
    // U, V, W as in `intersect`: edge p→q gives q.x·p.y − q.y·p.x.
    let eu = x2 * y1 - y2 * x1;
    let ev = x0 * y2 - y0 * x2;
    let ew = x1 * y0 - y1 * x0;
    let det = eu + ev + ew;
    let zero = eu.cmpeq(Vec4::ZERO) | ev.cmpeq(Vec4::ZERO) | ew.cmpeq(Vec4::ZERO);
    let finite = det.abs().cmplt(Vec4::INFINITY);
    let (nu, nv, nw) = (
        eu.cmplt(Vec4::ZERO),
        ev.cmplt(Vec4::ZERO),
        ew.cmplt(Vec4::ZERO),
    );
    let mixed = (nu | nv | nw) & !(nu & nv & nw);
    let rejected = !zero & finite & mixed;
    !rejected.bitmask() & 0b1111
}

/// The paper's double-precision fallback. It works on the same f32 sheared
/// coordinates as the fast path, so both paths agree on every sign they both
/// see: f32 products are exact in f64, and so is the sign of their difference.
#[cold]
fn intersect_f64(
    sheared: [[f32; 2]; 3],
    ray: &ShearedRay,
    v: &[Vec3; 3],
    tmin: f32,
    tmax: f32,
) -> Option<TriHit> {
    let [[ax, ay], [bx, by], [cx, cy]] = sheared.map(|p| p.map(f64::from));
    let eu = cx * by - cy * bx;
    let ev = ax * cy - ay * cx;
    let ew = bx * ay - by * ax;
    if (eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0) {
        return None;
    }
    let det = eu + ev + ew;
    if det == 0.0 {
        return None;
    }
    accept(ray, v, (ev / det) as f32, (ew / det) as f32, tmin, tmax)
}

/// The final, authoritative checks on a candidate the edge functions put
/// inside, and its t.
///
/// t is computed from the triangle's plane in f64, `t = N·(v0 − o) / N·d`
/// with `N = (v1 − v0) × (v2 − v0)`: the sheared-z interpolation of the
/// watertight test cancels badly for long thin triangles seen from nearby
/// (off by several percent for a 10 m by 1 cm sliver 3 mm from a shadow
/// ray's origin), while f32 inputs make every product here exact and the
/// sums nearly so. The same cross product tells whether the triangle has
/// zero area, which never hits.
#[inline]
fn accept(ray: &ShearedRay, v: &[Vec3; 3], u: f32, w: f32, tmin: f32, tmax: f32) -> Option<TriHit> {
    let v0 = v[0].as_dvec3();
    let n = (v[1].as_dvec3() - v0).cross(v[2].as_dvec3() - v0);
    let denom = n.dot(ray.dir.as_dvec3());
    if n == DVec3::ZERO || denom == 0.0 {
        return None;
    }
    let t = (n.dot(v0 - ray.origin.as_dvec3()) / denom) as f32;
    // The reported t is what must lie in [tmin, tmax]. The comparison is
    // total_cmp's, in which -0.0 < +0.0: a surface a hair behind the origin
    // (t rounding to -0.0) is not taken for one at tmin = 0. A NaN or
    // infinite t is no point on the ray.
    let in_range = t.total_cmp(&tmin).is_ge() && t.total_cmp(&tmax).is_le();
    (t.is_finite() && in_range).then_some(TriHit { t, u, v: w })
}

/// True when the triangle has exactly zero area (cross product of edges is
/// zero, computed in f64 from the f32 vertices).
///
/// Exactly collinear vertices are always caught when the f64 edge vectors
/// are exact, i.e. when on each axis the coordinates' exponents differ by at
/// most 29 (for example no 1.0 next to 1e-9 on the same axis; 0.0 is always
/// fine): equal real products then round to equal f64 values. A triangle so
/// thin that its products round equal also counts as degenerate.
pub fn is_degenerate(v: &[Vec3; 3]) -> bool {
    let v0 = v[0].as_dvec3();
    let e1 = v[1].as_dvec3() - v0;
    let e2 = v[2].as_dvec3() - v0;
    e1.cross(e2) == DVec3::ZERO
}

/// The watertight ray/triangle test on its own (both faces, hits with
/// `tmin <= t <= tmax`), for callers with their own acceleration structure
/// or as a reference. `primitive` in the result is 0. The grid shares the
/// per-ray shear between all the triangles a ray meets; this function sets
/// it up on every call.
pub fn intersect_triangle(ray: &crate::Ray, vertices: &[Vec3; 3]) -> Option<crate::Hit> {
    let sheared = ShearedRay::new(ray.origin(), ray.direction());
    intersect(&sheared, vertices, ray.tmin(), ray.tmax()).map(|h| crate::Hit {
        t: h.t,
        primitive: 0,
        u: h.u,
        v: h.v,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The edge functions as the one-vertex-at-a-time scalar form computes
    /// them (`a − origin`, then `a[kx] − Sx·a[kz]`), for checking that the
    /// SIMD form gives the same bits.
    fn scalar_edges(ray: &ShearedRay, v: &[Vec3; 3]) -> [f32; 3] {
        let [kx, ky, kz] = ray.k;
        let (sx, sy) = (ray.s[0].x, ray.s[1].x);
        let [[ax, ay], [bx, by], [cx, cy]] = v.map(|p| {
            let a = p - ray.origin;
            [a[kx] - sx * a[kz], a[ky] - sy * a[kz]]
        });
        [cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax]
    }
    use alloc::vec::Vec;
    use glam::Mat3;
    use proptest::prelude::*;

    const INF: f32 = f32::INFINITY;

    /// Möller–Trumbore in f64: `(t, u, v, cos)` where u, v weigh vertices 1
    /// and 2 and `cos` is |cos| of the angle between the ray and the normal
    /// (small means grazing). None when exactly parallel or degenerate.
    fn reference(o: Vec3, d: Vec3, v: &[Vec3; 3]) -> Option<(f64, f64, f64, f64)> {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let [v0, v1, v2] = v.map(|p| p.as_dvec3());
        let (e1, e2) = (v1 - v0, v2 - v0);
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            return None;
        }
        let s = o - v0;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let w = d.dot(q) / det;
        let t = e2.dot(q) / det;
        let cos = det.abs() / (d.length() * e1.cross(e2).length());
        Some((t, u, w, cos))
    }

    fn hit(o: Vec3, d: Vec3, v: &[Vec3; 3]) -> Option<TriHit> {
        intersect(&ShearedRay::new(o, d), v, 0.0, INF)
    }

    /// Rays aimed at a point given by barycentrics (b1, b2), possibly outside
    /// the triangle; `scale` sets t ≈ 1/scale (negative: the triangle is
    /// behind the origin).
    fn aimed_ray(o: Vec3, v: &[Vec3; 3], b1: f64, b2: f64, scale: f64) -> (Vec3, f64) {
        let [v0, v1, v2] = v.map(|p| p.as_dvec3());
        let target = v0 + b1 * (v1 - v0) + b2 * (v2 - v0);
        (((target - o.as_dvec3()) * scale).as_vec3(), scale)
    }

    fn vec3_in(r: f32) -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-r..r).prop_map(Vec3::from_array)
    }

    fn triangle_in(r: f32) -> impl Strategy<Value = [Vec3; 3]> {
        prop::array::uniform3(vec3_in(r))
    }

    /// Margin (in barycentric units) keeping a compared ray off the edges,
    /// where f32 and f64 may legitimately disagree.
    const EDGE_MARGIN: f64 = 1e-3;
    /// Rays closer to grazing than this are not compared with the reference.
    const MIN_COS: f64 = 1e-2;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The SIMD shear and edge functions give exactly the scalar
        /// form's values (zeros of either sign compare equal, and only
        /// their being zero is ever used), on grazing and edge-on rays too.
        #[test]
        fn simd_edges_equal_scalar_edges(
            v in triangle_in(10.0),
            o in vec3_in(10.0),
            b1 in -0.25f64..1.25,
            b2 in prop_oneof![Just(0.0f64), -0.25f64..1.25],
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(1e3), Just(-1.0)],
        ) {
            let (d, _) = aimed_ray(o, &v, b1, b2, scale);
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            let ray = ShearedRay::new(o, d);
            let (x, y) = ray.shear(&v);
            let (x1, y1, x2, y2) = (x.yzxw(), y.yzxw(), x.zxyw(), y.zxyw());
            let e = (x2 * y1 - y2 * x1).to_array();
            prop_assert_eq!([e[0], e[1], e[2]], scalar_edges(&ray, &v));
        }

        /// The four-lane prefilter never rejects a triangle the one-lane
        /// test hits, and keeps every lane whose edge functions that test
        /// does not reject on (same operations, same bits).
        #[test]
        fn candidates4_agree_with_intersect(
            tris in prop::array::uniform4(triangle_in(10.0)),
            o in vec3_in(10.0),
            pick in 0usize..4,
            b1 in -0.25f64..1.25,
            b2 in prop_oneof![Just(0.0f64), -0.25f64..1.25],
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(-1.0)],
        ) {
            let (d, _) = aimed_ray(o, &tris[pick], b1, b2, scale);
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            let ray = ShearedRay::new(o, d);
            let mask = candidates4(&ray, [&tris[0], &tris[1], &tris[2], &tris[3]]);
            for (i, t) in tris.iter().enumerate() {
                let e = scalar_edges(&ray, t);
                let det = e[0] + e[1] + e[2];
                let neg = e.iter().filter(|x| **x < 0.0).count();
                let rejected = !e.contains(&0.0) && det.is_finite() && neg != 0 && neg != 3;
                prop_assert_eq!(mask >> i & 1 == 0, rejected, "lane {}", i);
                if rejected {
                    prop_assert!(intersect(&ray, t, -INF, INF).is_none());
                }
            }
        }

        #[test]
        fn agrees_with_f64_reference(
            v in triangle_in(10.0),
            o in vec3_in(10.0),
            b1 in -0.25f64..1.0,
            b2 in -0.25f64..1.0,
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(1e3), Just(0.37), Just(-1.0)],
        ) {
            let (d, scale) = aimed_ray(o, &v, b1, b2, scale);
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            let Some((t_ref, u_ref, v_ref, cos)) = reference(o, d, &v) else {
                return Ok(());
            };
            // Grazing rays are not compared (not a reject: they are common
            // enough to trip proptest's reject limit on long runs).
            if cos <= MIN_COS {
                return Ok(());
            }
            let got = hit(o, d, &v);
            let w_ref = 1.0 - u_ref - v_ref;
            let inside = u_ref > EDGE_MARGIN && v_ref > EDGE_MARGIN && w_ref > EDGE_MARGIN;
            let outside = u_ref < -EDGE_MARGIN || v_ref < -EDGE_MARGIN || w_ref < -EDGE_MARGIN;
            if outside || scale < 0.0 {
                prop_assert!(got.is_none(), "{got:?} but reference {t_ref} {u_ref} {v_ref}");
            } else if inside {
                let h = got.ok_or_else(|| TestCaseError::fail("missed"))?;
                let t_err = (f64::from(h.t) - t_ref).abs();
                prop_assert!(t_err <= 1e-4 * t_ref.abs(), "{h:?} vs {t_ref}");
                prop_assert!((f64::from(h.u) - u_ref).abs() <= 1e-3, "{h:?} vs {u_ref}");
                prop_assert!((f64::from(h.v) - v_ref).abs() <= 1e-3, "{h:?} vs {v_ref}");
                // The hit point on the ray and from the barycentrics agree.
                let [v0, v1, v2] = v.map(|p| p.as_dvec3());
                let (hu, hv) = (f64::from(h.u), f64::from(h.v));
                let from_bary = (1.0 - hu - hv) * v0 + hu * v1 + hv * v2;
                let on_ray = o.as_dvec3() + f64::from(h.t) * d.as_dvec3();
                prop_assert!((from_bary - on_ray).length() <= 1e-2, "{from_bary} vs {on_ray}");
                // The other winding is hit at the same t with u and v swapped.
                let flipped = hit(o, d, &[v[0], v[2], v[1]])
                    .ok_or_else(|| TestCaseError::fail("missed the flipped triangle"))?;
                prop_assert!((flipped.t - h.t).abs() <= 1e-6 * h.t.abs(), "{flipped:?} vs {h:?}");
                prop_assert!((flipped.u - h.v).abs() <= 1e-5 && (flipped.v - h.u).abs() <= 1e-5);
            }
        }

        #[test]
        fn interval_is_inclusive(
            v in triangle_in(10.0),
            o in vec3_in(10.0),
            b1 in 0.05f64..0.45,
            b2 in 0.05f64..0.45,
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(1e3), Just(0.7)],
        ) {
            let (d, _) = aimed_ray(o, &v, b1, b2, scale);
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            let ray = ShearedRay::new(o, d);
            let Some(h) = intersect(&ray, &v, 0.0, INF) else {
                return Ok(());
            };
            prop_assert_eq!(intersect(&ray, &v, h.t, h.t), Some(h));
            prop_assert_eq!(intersect(&ray, &v, h.t, INF), Some(h));
            prop_assert_eq!(intersect(&ray, &v, f32::NEG_INFINITY, h.t), Some(h));
            prop_assert_eq!(intersect(&ray, &v, h.t.next_up(), INF), None);
            prop_assert_eq!(intersect(&ray, &v, 0.0, h.t.next_down()), None);
        }

        #[test]
        fn degenerate_never_hit(
            base in prop::array::uniform3(-64i32..64),
            step in prop::array::uniform3(-8i32..8),
            ks in prop::array::uniform3(-3i32..4),
            exp in -20i32..20,
            o in vec3_in(100.0),
            aim in 0usize..4,
        ) {
            // Integer coordinates times a power of two: exactly collinear.
            let unit = libm::ldexpf(1.0, exp);
            let p = |k: i32| {
                Vec3::from_array(core::array::from_fn(|a| (base[a] + k * step[a]) as f32 * unit))
            };
            let v = ks.map(p);
            prop_assert!(is_degenerate(&v));
            let targets = [v[0], v[1], v[2], (v[0] + v[1]) * 0.5];
            let d = targets[aim] - o;
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            prop_assert_eq!(hit(o, d, &v), None);
        }

        #[test]
        fn shared_edge_never_leaks(
            p in vec3_in(1000.0),
            e1 in vec3_in(10.0),
            e2 in vec3_in(10.0),
            s in 0.01f32..0.99,
            alpha in -1.0f32..2.0,
            beta in -1.0f32..2.0,
            height in prop_oneof![0.1f32..10.0, -10.0f32..-0.1],
        ) {
            let n = e1.cross(e2);
            prop_assume!(e1.length() >= 1.0 && e2.length() >= 1.0);
            prop_assume!(n.length() >= 0.1 * e1.length() * e2.length());
            // A quad a b c d split along its diagonal a–c.
            let (a, b, c, d) = (p, p + e1, p + e1 + e2, p + e2);
            let t1 = [a, b, c];
            let t2 = [a, c, d];
            let target = a + s * (c - a);
            let size = e1.length().max(e2.length());
            let o = p + alpha * e1 + beta * e2 + height * size * n.normalize();
            let dir = target - o;
            prop_assume!(dir.abs().max_element() >= f32::MIN_POSITIVE);
            let hits = [t1, t2].iter().filter(|t| hit(o, dir, t).is_some()).count();
            prop_assert!(hits >= 1, "ray from {o} at {target} slipped through the edge");
        }
    }

    #[test]
    fn both_faces_hit() {
        let v = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let target = Vec3::new(0.25, 0.25, 0.0);
        for v in [v, [v[0], v[2], v[1]]] {
            for z in [1.0f32, -1.0] {
                let o = Vec3::new(0.1, 0.2, z);
                let h = hit(o, target - o, &v).expect("hit");
                assert!((h.t - 1.0).abs() <= 1e-6, "{h:?}");
            }
        }
        let h = hit(Vec3::new(0.25, 0.25, 2.0), Vec3::NEG_Z, &v).expect("hit");
        assert_eq!(
            h,
            TriHit {
                t: 2.0,
                u: 0.25,
                v: 0.25
            }
        );
        // Behind the origin or outside: no hit.
        assert_eq!(hit(Vec3::new(0.25, 0.25, 2.0), Vec3::Z, &v), None);
        assert_eq!(hit(Vec3::new(0.75, 0.75, 2.0), Vec3::NEG_Z, &v), None);
    }

    #[test]
    fn degenerate_triangles() {
        let collinear = [
            Vec3::ZERO,
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(3.0, 6.0, 9.0),
        ];
        let repeated = [Vec3::ONE, Vec3::ONE, Vec3::new(2.0, 0.0, 1.0)];
        let point = [Vec3::splat(0.5); 3];
        for v in [collinear, repeated, point] {
            assert!(is_degenerate(&v));
            for target in [v[0], v[1], v[2], (v[0] + v[2]) * 0.5] {
                for o in [
                    Vec3::new(5.0, -3.0, 1.0),
                    Vec3::new(-0.3, 0.1, 0.7),
                    Vec3::ZERO,
                ] {
                    let d = target - o;
                    if d != Vec3::ZERO {
                        assert_eq!(hit(o, d, &v), None, "{v:?} from {o}");
                    }
                }
            }
        }
        // Tiny and thin, but not zero: still a triangle.
        let tiny = [
            Vec3::ZERO,
            Vec3::new(1e-30, 0.0, 0.0),
            Vec3::new(0.0, 1e-30, 0.0),
        ];
        assert!(!is_degenerate(&tiny));
        let sliver = [
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.5, 1e-6, 0.0),
        ];
        assert!(!is_degenerate(&sliver));
        let h = hit(Vec3::new(0.5, 2e-7, 1.0), Vec3::NEG_Z, &sliver);
        assert!(h.is_some());
    }

    #[test]
    fn interval_bounds() {
        let v = [Vec3::ZERO, Vec3::X, Vec3::Y];
        // Dyadic coordinates: every step is exact and t is exactly 1.5.
        let ray = ShearedRay::new(Vec3::new(0.25, 0.25, 3.0), Vec3::new(0.0, 0.0, -2.0));
        assert_eq!(intersect(&ray, &v, 0.0, INF).map(|h| h.t), Some(1.5));
        assert!(intersect(&ray, &v, 1.5, 1.5).is_some());
        assert!(intersect(&ray, &v, 0.0, 1.5f32.next_down()).is_none());
        assert!(intersect(&ray, &v, 1.5f32.next_up(), INF).is_none());
        assert!(intersect(&ray, &v, 2.0, 1.0).is_none());
        // Negative t is reachable when the interval allows it.
        let back = ShearedRay::new(Vec3::new(0.25, 0.25, 3.0), Vec3::new(0.0, 0.0, 2.0));
        assert_eq!(
            intersect(&back, &v, f32::NEG_INFINITY, 0.0).map(|h| h.t),
            Some(-1.5)
        );
        assert!(intersect(&back, &v, 0.0, INF).is_none());
    }

    #[test]
    fn huge_coordinates_do_not_produce_bogus_hits() {
        // Edge products overflow f32 here; the f64 path takes over.
        let big = 1e30f32;
        let v = [
            Vec3::new(-big, -big, 0.0),
            Vec3::new(big, -big, 0.0),
            Vec3::new(0.0, big, 0.0),
        ];
        let h = hit(Vec3::new(0.0, 0.0, 1e30), Vec3::new(0.0, 0.0, -1.0), &v).expect("hit");
        assert_eq!(h.t, 1e30);
        assert!(
            (h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6,
            "{h:?}"
        );
        assert_eq!(
            hit(Vec3::new(3e30, 0.0, 1e30), Vec3::new(0.0, 0.0, -1.0), &v),
            None
        );
    }

    /// A closed triangle mesh with every vertex shared bit-for-bit: vertices
    /// come from integer lattice points through one deterministic map.
    struct Mesh {
        triangles: Vec<[Vec3; 3]>,
    }

    impl Mesh {
        /// The octahedron |x|+|y|+|z| = n with each face cut into n² triangles.
        fn octahedron(n: i32, map: &dyn Fn([i32; 3]) -> Vec3) -> Mesh {
            let mut triangles = Vec::new();
            for s in 0..8 {
                let sign = |bit: i32| if s & (1 << bit) == 0 { 1 } else { -1 };
                let (sx, sy, sz) = (sign(0), sign(1), sign(2));
                let p = |i: i32, j: i32| map([sx * (n - i - j), sy * i, sz * j]);
                for i in 0..n {
                    for j in 0..n - i {
                        triangles.push([p(i, j), p(i + 1, j), p(i, j + 1)]);
                        if i + j < n - 1 {
                            triangles.push([p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)]);
                        }
                    }
                }
            }
            Mesh { triangles }
        }

        /// The surface of the cube [0, n]³ with each face cut into n² quads,
        /// each split into two triangles.
        fn cube(n: i32, map: &dyn Fn([i32; 3]) -> Vec3) -> Mesh {
            let mut triangles = Vec::new();
            for axis in 0..3 {
                for side in [0, n] {
                    let p = |u: i32, w: i32| {
                        let mut l = [0; 3];
                        l[axis] = side;
                        l[(axis + 1) % 3] = u;
                        l[(axis + 2) % 3] = w;
                        map(l)
                    };
                    for u in 0..n {
                        for w in 0..n {
                            // Alternate the diagonal so both kinds of shared edge occur.
                            if (u + w) % 2 == 0 {
                                triangles.push([p(u, w), p(u + 1, w), p(u + 1, w + 1)]);
                                triangles.push([p(u, w), p(u + 1, w + 1), p(u, w + 1)]);
                            } else {
                                triangles.push([p(u, w), p(u + 1, w), p(u, w + 1)]);
                                triangles.push([p(u + 1, w), p(u + 1, w + 1), p(u, w + 1)]);
                            }
                        }
                    }
                }
            }
            Mesh { triangles }
        }

        /// Every vertex and every edge midpoint (with repeats).
        fn targets(&self) -> Vec<Vec3> {
            let mut out = Vec::new();
            for t in &self.triangles {
                for k in 0..3 {
                    out.push(t[k]);
                    out.push((t[k] + t[(k + 1) % 3]) * 0.5);
                }
            }
            out
        }

        fn hits(&self, o: Vec3, d: Vec3) -> usize {
            let ray = ShearedRay::new(o, d);
            self.triangles
                .iter()
                .filter(|t| intersect(&ray, t, 0.0, INF).is_some())
                .count()
        }

        /// Rays from `o` at every vertex and edge midpoint that hit nothing.
        fn escapes(&self, o: Vec3) -> Vec<Vec3> {
            self.targets()
                .into_iter()
                .filter(|&target| self.hits(o, target - o) == 0)
                .collect()
        }
    }

    fn lattice(l: [i32; 3]) -> Vec3 {
        Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32)
    }

    /// A rotation with no special angles, so no edge is axis-parallel.
    fn tilt() -> Mat3 {
        Mat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1)
    }

    #[test]
    fn octahedron_is_watertight() {
        const N: i32 = 8;
        let flat = |l: [i32; 3]| lattice(l) / N as f32;
        let sphere = |l: [i32; 3]| lattice(l).normalize();
        let moved = |l: [i32; 3]| {
            tilt() * (lattice(l) * (0.37 / N as f32)) + Vec3::new(1234.5, -77.25, 3.0)
        };
        let origins = [
            Vec3::ZERO,
            Vec3::new(0.1, 0.2, -0.15),
            Vec3::new(-0.3, 0.05, 0.2),
            Vec3::new(0.0, 0.0, 0.5),
        ];
        for (name, map) in [
            ("flat", &flat as &dyn Fn([i32; 3]) -> Vec3),
            ("sphere", &sphere),
        ] {
            let mesh = Mesh::octahedron(N, map);
            for o in origins {
                assert_eq!(mesh.escapes(o), Vec::<Vec3>::new(), "{name} from {o}");
            }
        }
        let mesh = Mesh::octahedron(N, &moved);
        for o in origins {
            let o = tilt() * (o * 0.37) + Vec3::new(1234.5, -77.25, 3.0);
            assert_eq!(mesh.escapes(o), Vec::<Vec3>::new(), "moved from {o}");
        }
        // So small that every f32 edge product underflows to 0.0: only the
        // f64 fallback sees any sign at all.
        const TINY: f32 = 1e-24;
        let tiny = |l: [i32; 3]| tilt() * (lattice(l) * (TINY / N as f32));
        let mesh = Mesh::octahedron(N, &tiny);
        for o in origins {
            let o = tilt() * (o * TINY);
            assert_eq!(mesh.escapes(o), Vec::<Vec3>::new(), "tiny from {o}");
        }
    }

    #[test]
    fn cube_is_watertight() {
        const N: i32 = 6;
        let to_local = |p: Vec3| p * (2.0 / N as f32) - Vec3::ONE;
        let axis_aligned = |l: [i32; 3]| to_local(lattice(l));
        let tilted =
            |l: [i32; 3]| tilt() * to_local(lattice(l)) * 1e-3 + Vec3::new(-0.5, 0.25, 1e2);
        let origins = [
            Vec3::ZERO,
            Vec3::new(0.3, -0.6, 0.2),
            Vec3::new(-0.9, 0.9, -0.9),
            Vec3::new(1.0 / 3.0, 0.0, 0.0),
        ];
        let mesh = Mesh::cube(N, &axis_aligned);
        for o in origins {
            assert_eq!(mesh.escapes(o), Vec::<Vec3>::new(), "axis-aligned from {o}");
        }
        let mesh = Mesh::cube(N, &tilted);
        for o in origins {
            let o = tilt() * o * 1e-3 + Vec3::new(-0.5, 0.25, 1e2);
            assert_eq!(mesh.escapes(o), Vec::<Vec3>::new(), "tilted from {o}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn cube_is_watertight_for_random_rays(
            o in prop::array::uniform3(-0.99f32..0.99),
            d in vec3_in(1.0),
        ) {
            prop_assume!(d.abs().max_element() >= 1e-3);
            const N: i32 = 4;
            const SHIFT: Vec3 = Vec3::new(10.0, 0.0, -3.0);
            let map = |l: [i32; 3]| tilt() * (lattice(l) * (2.0 / N as f32) - Vec3::ONE) + SHIFT;
            let mesh = Mesh::cube(N, &map);
            let o = tilt() * Vec3::from_array(o) + SHIFT;
            prop_assert!(mesh.hits(o, d) >= 1, "ray from {o} along {d} escaped");
        }
    }

    /// A surface a hair behind the origin is not hit at tmin = 0 (its t
    /// would round to -0.0 in f32, which compares equal to 0).
    #[test]
    fn just_behind_the_origin_is_no_hit() {
        let v = [
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let behind = Vec3::new(0.0, 0.0, 1e-30);
        let ray = ShearedRay::new(behind, Vec3::Z);
        assert_eq!(intersect(&ray, &v, 0.0, f32::INFINITY), None);
        let ahead = ShearedRay::new(-behind, Vec3::Z);
        assert_eq!(
            intersect(&ahead, &v, 0.0, f32::INFINITY).map(|h| h.t),
            Some(1e-30)
        );
    }
}
