//! Watertight ray/triangle intersection after Woop, Benthin & Wald,
//! "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013: the object test
//! the paper's traversal (§II) runs on each triangle a voxel lists, with
//! its inside/outside decision made exact.
//!
//! The vertices are moved into a ray space where the ray starts at the
//! origin and runs along +z: translate by the ray origin, permute the axes so
//! the dominant direction axis becomes z, and shear so the direction becomes
//! (0, 0, 1). The 2D edge functions U, V, W of the sheared triangle then tell
//! on which side of each edge the ray passes.
//!
//! The shear rounds, so near an edge or a vertex the f32 edge functions can
//! have another sign than the same functions of the exact, unrounded
//! shear. Each comes with a forward error bound ([`EDGE_ERROR`] gives the
//! bound and its proof); beyond its bound an f32 sign is certainly the
//! exact one. Only when an edge function is within its bound of zero are
//! the three signs decided again, exactly, by `exact::edge_side`
//! (Shewchuk's expansion arithmetic on the f32 inputs). So for every ray:
//!
//! - The decision is that of exact arithmetic on the f32 ray and triangle:
//!   the ray's line passes through the closed triangle (edges and vertices
//!   included, both faces), and the triangle is not parallel to the ray or
//!   of zero area. Then `tmin <= t <= tmax` decides, on the returned `t`.
//! - Watertight: the exact predicate of an edge is negated exactly when
//!   the edge is reversed, so a ray through a shared edge or vertex of a
//!   closed mesh sees consistent signs in every triangle around it and
//!   cannot slip between them. The fast path and the exact path never
//!   disagree on a sign: the fast path only uses signs that are the exact
//!   ones.
//! - Away from edges the f32 path decides alone, as before: on the shared
//!   ray sets all but 5 to 190 of every million triangle tests
//!   (docs/robustness.md, with the bound's cost).
//! - Zero-area triangles (see [`is_degenerate`]) never hit.

use core::cmp::Ordering;

use crate::simd::Lane;
use glam::{DVec3, Vec3, Vec4, Vec4Swizzles};

use crate::exact::{self, Side};

/// The constant K of the edge functions' error bound: the f32 edge
/// functions of a triangle have the exact signs of their predicates where
/// they exceed, in magnitude,
///
/// ```text
/// T = fl(R·N)·K,   N = fl(fl(ρ + fl(Σ·Z)) + F),   R = fl(ρ + C·N),
/// ```
///
/// computed once per triangle: `ρ` is the largest `fl(|x| + |y|)` of its
/// sheared vertices (small for a triangle near the ray), `Z` the largest
/// `|az|` (its distance along the ray's dominant axis), `Σ = 2·fl(|Sx| +
/// |Sy|)` per ray; K = 2^-20 = 16u, C = 2^-22 = 4u ([`SHEAR_ERROR`]), F =
/// 2^-40 ([`MAGNITUDE_FLOOR`]), u = 2^-24 (f32's unit roundoff). N bounds
/// how large a vertex's coordinates were before the shear cancelled them,
/// and so the shear's rounding (about 4u·N in each coordinate); the
/// coordinates themselves are at most ρ; the edge function's error is
/// about their product. The proof follows.
///
/// # The exact predicate
/// Let `o`, `d` be the f32 ray, `kx, ky, kz` the axes of ray space, `σx =
/// d[kx]/d[kz]`, `σy = d[ky]/d[kz]` (exact), and for a vertex `P` let `a =
/// P − o` (exact). Its exact sheared coordinates are `X = a[kx] − σx·a[kz]`
/// and `Y = a[ky] − σy·a[kz]`, and the exact edge function of edge `p → q`
/// is `E = X_q·Y_p − Y_q·X_p`. The shear `a' = a − (a[kz]/d[kz])·d` keeps
/// determinants with `d` and puts `a'` in the plane z = 0 of ray space, so
/// `E·d[kz] = det_k[q', p', d] = det_k[q − o, p − o, d]`, the determinant
/// taken on the axes in the order kx, ky, kz. That order is a cyclic
/// permutation of x, y, z unless `d[kz] < 0`, when x and y are swapped:
/// an odd permutation, which negates the determinant. So
///
/// ```text
/// E = det[q − o, p − o, d] / |d[kz]|,
/// ```
///
/// with the determinant in world coordinates: E has the sign of
/// `det[q − o, p − o, d]`, which `exact::edge_side` evaluates exactly.
///
/// # The computed values
/// IEEE 754 f32 with rounding to nearest and gradual underflow (no
/// flush-to-zero: the default on every target grid-core builds for). Each
/// f32 operation is `fl(x ∘ y) = (x ∘ y)(1 + δ) + η`, `|δ| ≤ u`,
/// where `η` is non-zero only for a product or quotient that underflows,
/// `|η| ≤ 2^-150`; sums and differences never need it (an underflowing
/// one is exact), and neither do max, abs and scalings by powers of two
/// with normal results. The test computes, per vertex (y alike, with Sy):
///
/// ```text
/// az = fl(P[kz] − o[kz])   ax = fl(P[kx] − o[kx])   Sx = fl(d[kx] / d[kz])
/// px = fl(Sx · az)          x  = fl(ax − px)        e  = fl(fl(x_q·y_p) − fl(y_q·x_p))
/// ```
///
/// and T as above. The bound is only used when `det = eu + ev + ew` is
/// finite; see "Overflow".
///
/// # The shear's error
/// `|σx| ≤ 1` (kz is the dominant axis). Sx is exact when `d[kx] = 0`; a
/// ray whose Sx or Sy underflowed (is subnormal, or zero with `d[kx] ≠
/// 0`) is set up with Σ = +∞, which makes T +∞ (or NaN where Z = 0):
/// no sign is certain, every decision exact. Otherwise `Sx = σx(1 +
/// δ3)`, `ax = a[kx](1 + δ1)`, `az = a[kz](1 + δ2)`, `px = Sx·az(1 + δ4) +
/// η4`, `x = (ax − px)(1 + δ5)`, and
///
/// ```text
/// |px − σx·a[kz]| ≤ γ'·(|px| + 2^-150) + 2^-150,   γ' = ((1 + u)³ − 1) / (1 − u)³
/// |x − X| ≤ u·|ax − px| + u/(1 − u)·|ax| + |px − σx·a[kz]|
///         ≤ c1·m_x + t1,     c1 = u + γ' ≈ 4u,   t1 = (1 + γ')·2^-150,
/// ```
///
/// with `m_x = |ax| + |px|` (exact). Let `G = m_x + m_y + F` and `ρ_P =
/// |x| + |y|` (exact), so `ρ_P ≤ (1 + u)·G` (monotone rounding gives `|x|
/// ≤ fl(m_x)`). Since `t1 ≤ c1·F`, `|x − X| ≤ c1·G`, and likewise for y.
///
/// # The edge function's error
/// With `P1 = x_q·y_p`, `P2 = y_q·x_p` (exact products of the computed
/// coordinates), `|P1| + |P2| ≤ ρ_q·ρ_p ≤ (1 + u)·ρ_q·G_p`, and
///
/// ```text
/// |e − (P1 − P2)| ≤ (2u + u²)·(|P1| + |P2|) + (1 + u)·2^-149
/// |P1 − P2 − E|   ≤ |x_q|·|y_p − Y_p| + |Y_p|·|x_q − X_q| + |y_q|·|x_p − X_p| + |X_p|·|y_q − Y_q|
///                 ≤ c1·(ρ_q·G_p + ρ_p·G_q) + 2c1²·G_q·G_p.
/// ```
///
/// The underflow constant is below `u²·F² = 2^-128 ≤ u²·G_q·G_p`. In all,
///
/// ```text
/// |e − E| ≤ c2·(ρ_q·G_p + ρ_p·G_q) + c3·G_q·G_p,
///   c2 = c1 + (2u + u²)(1 + u) ≈ 6u,   c3 = 2c1² + u² ≈ 33u².
/// ```
///
/// # N and R cover G and ρ
/// From `x = (ax − px)(1 + δ5)`, `|ax| ≤ |px| + |x|/(1 − u)`, and `|px| ≤
/// (1 + u)·|Sx|·|az| + 2^-150`, so `m_x + m_y ≤ (1 + u)/(1 − u)·(Σ·|az| +
/// ρ_P) + 2^-148` (as `2(|Sx| + |Sy|) ≤ Σ/(1 − u)`), and with the 2^-148
/// below `u·F`, `G ≤ λ1·(ρ + Σ·Z + F)`, `λ1 = (1 + u)²/(1 − u)`, writing
/// ρ here for the largest exact `ρ_P` (`≤ ρ_computed/(1 − u)`). Each
/// rounding of non-negative values loses at most a factor `1 − u`, and the
/// product Σ·Z at most 2^-150 besides (below `u·F`), so `N ≥ (1 − u)⁴·(ρ
/// + Σ·Z + F)`: every vertex has `G ≤ λ2·N`, `λ2 = λ1/(1 − u)⁴`. Then
///
/// ```text
/// |e − E| ≤ 2c2·λ2·N·(ρ + c3·λ2/(2c2)·N) ≤ 2c2·λ2/(1 − u)²·N·R,
/// ```
///
/// since `c3·λ2·(1 − u)/(2c2) ≈ 2.75u ≤ C` and `R ≥ (1 − u)·(ρ_computed
/// + C·N)`.
///
/// # T covers it
/// `T ≥ (1 − u)·K·R·N`, and `(1 − u)³·K = 16u·(1 − u)³ > 2c2·λ2 ≈ 12u`
/// (the test `the_edge_error_constant_covers_the_bound` checks every
/// constant in f64). Every value is normal: `N ≥ (1 − u)·F > 2^-41`, `C·N >
/// 2^-63`, `R·N > 2^-104`, `T > 2^-124`. Hence `e > T` implies `E ≥ e − |e
/// − E| > T − T = 0`, and `e < −T` implies `E < 0`. A T that overflows is
/// +∞ and decides nothing.
///
/// # Overflow
/// A finite `det` means `eu`, `ev`, `ew` are finite, so none of their
/// products overflowed, so every sheared coordinate, `ax`, `px`, `az` (and
/// so every value above) is finite: an infinite or NaN input to a product
/// or difference gives a non-finite result, except `x·0`, which cannot
/// come from an infinite `x` (∞·0 is NaN). A non-finite `det` sends the
/// triangle to the exact path.
const EDGE_ERROR: f32 = 1.0 / 1_048_576.0;

/// C of [`EDGE_ERROR`]'s proof, 2^-22: the weight of N in R, for the
/// second-order term of the error (which matters only for an edge within
/// rounding of the ray).
const SHEAR_ERROR: f32 = 1.0 / 4_194_304.0;

/// F of [`EDGE_ERROR`]'s proof, 2^-40: a floor added to N so that the
/// bound covers the few absolute (underflow) errors of the shear and of
/// the products, and never itself underflows. It widens the exact band
/// only for triangles within about 1e-12 of the ray's origin.
const MAGNITUDE_FLOOR: f32 = 1.0 / 1_099_511_627_776.0;

/// Per-ray constants of the watertight test (axis permutation kx,ky,kz and
/// shear Sx,Sy,Sz), computed once per ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ShearedRay {
    /// The origin's coordinates on the permuted axes, each in all lanes.
    o: [Vec4; 3],
    /// The shear `Sx = d[kx]/d[kz]`, `Sy = d[ky]/d[kz]`, in all lanes.
    s: [Vec4; 2],
    /// Σ = 2·(|Sx| + |Sy|) of [`EDGE_ERROR`]'s bound in all lanes, or +∞
    /// (the bound is then +∞ or NaN: every decision exact) when the shear
    /// underflowed and its rounding is not relative.
    sigma: Vec4,
    /// The error bound T of every triangle inside the box the ray was set
    /// up for ([`ShearedRay::within`]), in all lanes; +∞ without a box.
    box_bound: Vec4,
    origin: Vec3,
    dir: Vec3,
    /// The permutation: ray-space x, y, z are these world axes.
    k: [usize; 3],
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
        let (sx, sy) = (d[kx] / dz, d[ky] / dz);
        // The error bound needs Sx = σx(1 + δ): a normal quotient, or an
        // exact zero.
        let relative = |s: f32, dk: f32| s.is_normal() || dk == 0.0;
        let sigma = if relative(sx, d[kx]) && relative(sy, d[ky]) {
            (sx.abs() + sy.abs()) * 2.0
        } else {
            f32::INFINITY
        };
        ShearedRay {
            o: [kx, ky, kz].map(|k| Vec4::splat(o[k])),
            s: [Vec4::splat(sx), Vec4::splat(sy)],
            sigma: Vec4::splat(sigma),
            box_bound: Vec4::INFINITY,
            origin,
            dir,
            k: [kx, ky, kz],
        }
    }

    /// [`ShearedRay::new`] for triangles that all lie in the closed box
    /// `[min, max]` (a grid's): with one error bound that covers them all,
    /// so that most tests need not compute their own.
    ///
    /// Why it covers them: [`EDGE_ERROR`]'s bound T grows with the
    /// triangle's largest computed `|x| + |y|` and `|A[kz]|`, and rounding
    /// is monotone. A vertex in the box has `A[k] = fl(v[k] − o[k])` between
    /// `fl(min[k] − o[k])` and `fl(max[k] − o[k])`, so `|A[k]|` is at most
    /// the larger of their magnitudes, `reach[k]`; `|fl(Sx·A[kz])| ≤
    /// fl(|Sx|·reach[kz])`; `|x| = |fl(ax − px)| ≤ fl(|ax| + |px|) ≤
    /// fl(reach[kx] + fl(|Sx|·reach[kz]))`, likewise y; and `|x| + |y|` is at
    /// most the f32 sum of those two. T from these upper bounds, computed by
    /// the same operations, is at least every such triangle's own T.
    #[inline]
    pub(crate) fn within(origin: Vec3, dir: Vec3, min: Vec3, max: Vec3) -> Self {
        let mut ray = ShearedRay::new(origin, dir);
        let [kx, ky, kz] = ray.k;
        let (lo, hi, o) = (min.to_array(), max.to_array(), origin.to_array());
        let reach = |k: usize| (lo[k] - o[k]).abs().max((hi[k] - o[k]).abs());
        let z = reach(kz);
        let x = reach(kx) + ray.s[0].x.abs() * z;
        let y = reach(ky) + ray.s[1].x.abs() * z;
        ray.box_bound = ray.bound(Vec4::splat(x + y), Vec4::splat(z));
        ray
    }

    /// The per-ray scalars of the four-lane prefilter, for tests that put
    /// rays rather than triangles in the lanes (`packet_lanes`): the
    /// origin on the axes kx, ky, kz, the shear Sx, Sy, the box bound, the
    /// axes themselves, and σ of the error bound ([`error_bound`]).
    #[inline]
    pub(crate) fn lane_constants(&self) -> ([f32; 3], [f32; 2], f32, [usize; 3], f32) {
        (
            self.o.map(|o| o.x),
            self.s.map(|s| s.x),
            self.box_bound.x,
            self.k,
            self.sigma.x,
        )
    }

    /// Woop et al.'s `A = V − O; Ax = A[kx] − Sx·A[kz]` (and y) for four
    /// points side by side in SIMD lanes, given their coordinates on the
    /// ray-space axes kx, ky, kz: the sheared x and y, and for the error
    /// bound `|x| + |y|` and `|A[kz]|` ([`EDGE_ERROR`]). Every form of the
    /// test shears through this one function, so a vertex gets the same
    /// bits wherever it is sheared, and shared edges stay shared.
    #[inline]
    fn shear_lanes(&self, along_x: Vec4, along_y: Vec4, along_z: Vec4) -> [Vec4; 4] {
        shear_lanes(self.o, self.s, [along_x, along_y, along_z])
    }

    /// The three vertices in ray space (lane i is vertex i; the fourth
    /// lane is unused): sheared x, y and the error bound's `|x| + |y|` and
    /// `|az|` (z is not needed, see `accept`).
    #[inline]
    fn shear(&self, v: &[Vec3; 3]) -> [Vec4; 4] {
        let [kx, ky, kz] = self.k;
        // Indexing the arrays, not `Vec3` (whose `Index` is a `match`).
        let [a, b, c]: [&[f32; 3]; 3] = [v[0].as_ref(), v[1].as_ref(), v[2].as_ref()];
        let lanes = |k: usize| Vec4::new(a[k], b[k], c[k], 0.0);
        self.shear_lanes(lanes(kx), lanes(ky), lanes(kz))
    }

    /// The error bound T of [`EDGE_ERROR`] from a triangle's largest
    /// `|x| + |y|` and `|az|` over its vertices (per lane).
    #[inline]
    fn bound(&self, rho: Vec4, z: Vec4) -> Vec4 {
        error_bound(rho, z, self.sigma)
    }
}

/// The error bound T of [`EDGE_ERROR`] per lane from a triangle's largest
/// `|x| + |y|` and `|az|` over its vertices and the ray's σ (a lane's own
/// σ when the lanes hold different rays, `packet_lanes`): one home for
/// the operations, so every form of the test computes the same bits.
#[inline(always)]
pub(crate) fn error_bound<L: Lane>(rho: L, z: L, sigma: L) -> L {
    let n = (rho + sigma * z) + L::splat(MAGNITUDE_FLOOR);
    let r = rho + n * L::splat(SHEAR_ERROR);
    (r * n) * L::splat(EDGE_ERROR)
}

/// [`ShearedRay::shear_lanes`] for any lane width, given the ray's origin
/// on kx, ky, kz (`o`) and its shears Sx, Sy (`s`) in every lane, and the
/// points' coordinates on kx, ky, kz (`along`): the one home of the shear.
#[inline(always)]
pub(crate) fn shear_lanes<L: Lane>(o: [L; 3], s: [L; 2], along: [L; 3]) -> [L; 4] {
    let az = along[2] - o[2];
    let x = (along[0] - o[0]) - s[0] * az;
    let y = (along[1] - o[1]) - s[1] * az;
    [x, y, x.abs() + y.abs(), az.abs()]
}

/// The largest of lanes 0, 1 and 2, in each of them (lane 3 is not used):
/// `max(max(v0, v1), v2)` in lane 0, as [`candidates4`] computes it.
#[inline]
fn max3(v: Vec4) -> Vec4 {
    v.max(v.yzxw()).max(v.zxyw())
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
/// Zero-area triangles never hit. The inside/outside decision is exact
/// (see the module doc).
#[inline]
pub(crate) fn intersect(ray: &ShearedRay, v: &[Vec3; 3], tmin: f32, tmax: f32) -> Option<TriHit> {
    let [x, y, rho, z] = ray.shear(v);
    // The edge functions, one per lane: U of edge v1→v2 (the weight of v0),
    // V of v2→v0, W of v0→v1; each is q.x·p.y − q.y·p.x for edge p→q, so
    // lane i pairs vertex i+2 (q) with vertex i+1 (p).
    let (x1, y1, x2, y2) = (x.yzxw(), y.yzxw(), x.zxyw(), y.zxyw());
    let e = x2 * y1 - y2 * x1;
    let [_, ev, ew, _] = e.to_array();
    let det = e.x + ev + ew;
    if det.is_finite() {
        // Signs beyond an error bound are the exact ones: first the ray's
        // bound for its whole box (free), then the triangle's own (tighter).
        for bound in [ray.box_bound, ray.bound(max3(rho), max3(z))] {
            let positive = e.cmpgt(bound).bitmask() & 0b111;
            let negative = e.cmplt(-bound).bitmask() & 0b111;
            // Certainly on both sides of some edge: outside.
            if positive != 0 && negative != 0 {
                return None;
            }
            // Certainly inside every edge: U, V and W share a sign, so det
            // is non-zero. t comes from the plane in f64 (see `accept`),
            // so no f32 T is needed here.
            if positive == 0b111 || negative == 0b111 {
                let rcp = 1.0 / det;
                return accept(ray, v, ev * rcp, ew * rcp, tmin, tmax);
            }
        }
    }
    // The exact signs decide only whether the line meets the triangle; a
    // plane t outside [tmin, tmax] rejects it whatever they say, and it is
    // the t `accept` would report. So the cheap test goes first: a shadow
    // ray that ends on an edge (a point light at the centre of a quad
    // light, on its diagonal) would otherwise pay the exact path for a
    // triangle beyond its end (the Cornell box: 19% of a frame's
    // instructions).
    let t = plane_t(ray, v).filter(|&t| in_range(t, tmin, tmax))?;
    intersect_exact(ray, v, [x, y], e, t)
}

/// The first half of [`intersect`] for four triangles at once, one per
/// SIMD lane (a voxel's list is tested four at a time): a bit per lane,
/// set when [`intersect`] could hit that triangle and clear when it
/// certainly rejects it (det is finite and two edge functions lie beyond
/// the error bound on opposite sides of zero).
///
/// Lane i computes exactly the f32 operations, in the same order, that
/// [`intersect`] computes for triangle i, and rejects by its two rules
/// (the ray's bound for its whole box, then for the lanes that leaves the
/// triangle's own bound, which the box bound never contradicts: it is at
/// least as large), so it clears a bit only when
/// [`intersect`] would return None without the exact path; every other
/// lane goes to [`intersect`] itself, which keeps the whole test exact and
/// the hits bit-identical.
#[inline]
pub(crate) fn candidates4(ray: &ShearedRay, tris: [&[Vec3; 3]; 4]) -> u32 {
    let [kx, ky, kz] = ray.k;
    // Vertex j of the four triangles on world axis k, one per lane
    // (arrays, not `Vec3`, whose `Index` is a `match`).
    let [a, b, c, d] = tris;
    let at = |v: &Vec3, k: usize| -> f32 { AsRef::<[f32; 3]>::as_ref(v)[k] };
    let lanes =
        |j: usize, k: usize| Vec4::new(at(&a[j], k), at(&b[j], k), at(&c[j], k), at(&d[j], k));
    let sheared = |j: usize| ray.shear_lanes(lanes(j, kx), lanes(j, ky), lanes(j, kz));
    candidate_lanes(
        [sheared(0), sheared(1), sheared(2)],
        ray.box_bound,
        ray.sigma,
    )
}

/// [`candidates4`]'s two rules per lane, from the three sheared vertices
/// (`v[j] = [x, y, |x| + |y|, |az|]` of vertex j, as `shear_lanes` gives
/// them), the box bound and σ per lane: the edge functions U, V, W as
/// `intersect` computes them (edge p→q gives q.x·p.y − q.y·p.x), and a bit
/// set unless det is finite and two of them lie beyond the bound on
/// opposite sides of zero, first by the box bound, then by the triangle's
/// own ([`error_bound`]). The lanes hold four triangles against one ray
/// (`candidates4`) or one triangle against four rays (`packet_lanes`);
/// either way a cleared bit is a lane `intersect` rejects too.
#[inline(always)]
pub(crate) fn candidate_lanes<L: Lane>(v: [[L; 4]; 3], box_bound: L, sigma: L) -> u32 {
    let [[x0, y0, r0, z0], [x1, y1, r1, z1], [x2, y2, r2, z2]] = v;
    // U, V, W as in `intersect`: edge p→q gives q.x·p.y − q.y·p.x.
    let eu = x2 * y1 - y2 * x1;
    let ev = x0 * y2 - y0 * x2;
    let ew = x1 * y0 - y1 * x0;
    let det = eu + ev + ew;
    let finite = det.abs().lt(L::splat(f32::INFINITY));
    // A function, not a closure: a closure would not be inlined into the
    // packets' eight-lane AVX2 code (`packet_lanes::RayLanes8`).
    #[inline(always)]
    fn rejected<L: Lane>([eu, ev, ew]: [L; 3], finite: L::Mask, bound: L) -> u32 {
        let below = -bound;
        let positive = eu.gt(bound) | ev.gt(bound) | ew.gt(bound);
        let negative = eu.lt(below) | ev.lt(below) | ew.lt(below);
        L::bits(finite & positive & negative) & L::ALL
    }
    let rejected_by = |bound: L| rejected([eu, ev, ew], finite, bound);
    // First the ray's bound for its whole box ([`ShearedRay::within`]),
    // which costs nothing here and rejects most lists of a ray that starts
    // near the mesh (a bounce or shadow ray).
    let rejected = rejected_by(box_bound);
    if rejected == L::ALL {
        return 0;
    }
    // Then each triangle's own bound, exactly as `intersect` computes it
    // (max is exact, so the order of the three does not matter). The box
    // bound grows with the box's distance from the origin, a triangle's
    // own with its distance from the ray: from a camera far from a fine
    // mesh, the box bound alone would send most certain misses on to
    // `intersect` (bunny primary rays: 32.1M instructions, against 23.1M
    // before the exact decisions; 26.1M with this second rule, bounce
    // rays 91.3M → 92.4M, shadow rays unchanged at 75.8M).
    let own = error_bound(r0.max(r1).max(r2), z0.max(z1).max(z2), sigma);
    !(rejected | rejected_by(own)) & L::ALL
}

/// The exact decision, for a triangle some edge function of which lies
/// within its error bound of zero (or det is not finite), whose plane t
/// (already in range) is `t`: all three signs from `exact::edge_side`,
/// then u and v as the fast path gives them.
#[cold]
#[inline(never)]
fn intersect_exact(
    ray: &ShearedRay,
    v: &[Vec3; 3],
    sheared: [Vec4; 2],
    e: Vec4,
    t: f32,
) -> Option<TriHit> {
    // U, V, W: edges v1→v2, v2→v0, v0→v1 (see `intersect`).
    let side = |p: usize, q: usize| exact::edge_side(ray.origin, ray.dir, v[p], v[q]);
    let sides = [side(1, 2), side(2, 0), side(0, 1)];
    let positive = sides.iter().any(|s| s.sign == Ordering::Greater);
    let negative = sides.iter().any(|s| s.sign == Ordering::Less);
    // Both: outside an edge. Neither: all three are zero, so the ray lies
    // in the triangle's plane or the triangle has zero area; no hit.
    if positive == negative {
        return None;
    }
    let (u, w) = barycentrics(sheared, e, &sides);
    Some(TriHit { t, u, v: w })
}

/// u and v of a hit the exact signs put inside, computed as they were
/// before the decision was exact, so a hit both decide alike keeps its
/// bits: from the f32 edge functions when they share a sign (the fast
/// path's values), else from the f64 recomputation on the same sheared
/// coordinates (the watertight paper's fallback: f32 products are exact in
/// f64) when those share a sign; else (rounding put the ray outside an
/// edge it exactly touches or crosses) from the exact determinants.
/// All three share a sign here, so u, v and 1 − u − v lie in [0, 1] up to
/// rounding.
fn barycentrics(sheared: [Vec4; 2], e: Vec4, sides: &[Side; 3]) -> (f32, f32) {
    let [eu, ev, ew, _] = e.to_array();
    let det = eu + ev + ew;
    let positive = e.cmpgt(Vec4::ZERO).bitmask() & 0b111;
    let negative = e.cmplt(Vec4::ZERO).bitmask() & 0b111;
    if det.is_finite() && (positive == 0b111 || negative == 0b111) {
        let rcp = 1.0 / det;
        return (ev * rcp, ew * rcp);
    }
    let [x, y] = sheared.map(|c| c.to_array().map(f64::from));
    let [eu, ev, ew] = [(1, 2), (2, 0), (0, 1)].map(|(p, q)| x[q] * y[p] - y[q] * x[p]);
    let det = eu + ev + ew;
    let mixed = (eu < 0.0 || ev < 0.0 || ew < 0.0) && (eu > 0.0 || ev > 0.0 || ew > 0.0);
    if !mixed && det != 0.0 && det.is_finite() {
        return ((ev / det) as f32, (ew / det) as f32);
    }
    let [su, sv, sw] = sides.map(|s| s.estimate);
    let sum = su + sv + sw;
    ((sv / sum) as f32, (sw / sum) as f32)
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
    let t = plane_t(ray, v)?;
    in_range(t, tmin, tmax).then_some(TriHit { t, u, v: w })
}

/// The t at which the ray meets the triangle's plane, as [`accept`]
/// reports it, or `None` for a zero-area triangle or a ray parallel to the
/// plane.
#[inline]
fn plane_t(ray: &ShearedRay, v: &[Vec3; 3]) -> Option<f32> {
    let v0 = v[0].as_dvec3();
    let n = (v[1].as_dvec3() - v0).cross(v[2].as_dvec3() - v0);
    let denom = n.dot(ray.dir.as_dvec3());
    if n == DVec3::ZERO || denom == 0.0 {
        return None;
    }
    Some((n.dot(v0 - ray.origin.as_dvec3()) / denom) as f32)
}

/// Whether a reported t lies in `[tmin, tmax]`. The comparison is
/// total_cmp's, in which -0.0 < +0.0: a surface a hair behind the origin
/// (t rounding to -0.0) is not taken for one at tmin = 0. A NaN or
/// infinite t is no point on the ray.
#[inline]
fn in_range(t: f32, tmin: f32, tmax: f32) -> bool {
    t.is_finite() && t.total_cmp(&tmin).is_ge() && t.total_cmp(&tmax).is_le()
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

    /// The edge functions and their error bound as the one-vertex-at-a-
    /// time scalar form computes them (`a − origin`, then `a[kx] −
    /// Sx·a[kz]`; [`EDGE_ERROR`]'s T), for checking that the SIMD forms
    /// give the same bits.
    fn scalar_edges(ray: &ShearedRay, v: &[Vec3; 3]) -> ([f32; 3], f32) {
        let [kx, ky, kz] = ray.k;
        let (sx, sy) = (ray.s[0].x, ray.s[1].x);
        let [[ax, ay, arho, az], [bx, by, brho, bz], [cx, cy, crho, cz]] = v.map(|p| {
            let a = p - ray.origin;
            let (x, y) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
            [x, y, x.abs() + y.abs(), a[kz].abs()]
        });
        let (rho, z) = (arho.max(brho).max(crho), az.max(bz).max(cz));
        let n = (rho + ray.sigma.x * z) + MAGNITUDE_FLOOR;
        let r = rho + n * SHEAR_ERROR;
        (
            [cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax],
            (r * n) * EDGE_ERROR,
        )
    }

    /// The exact signs of U, V, W.
    fn exact_signs(ray: &ShearedRay, v: &[Vec3; 3]) -> [Ordering; 3] {
        [(1, 2), (2, 0), (0, 1)]
            .map(|(p, q)| exact::edge_side(ray.origin, ray.dir, v[p], v[q]).sign)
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
            let [x, y, rho, z] = ray.shear(&v);
            let (x1, y1, x2, y2) = (x.yzxw(), y.yzxw(), x.zxyw(), y.zxyw());
            let e = (x2 * y1 - y2 * x1).to_array();
            let b = ray.bound(max3(rho), max3(z)).to_array();
            let (scalar_e, scalar_b) = scalar_edges(&ray, &v);
            prop_assert_eq!([e[0], e[1], e[2]], scalar_e);
            prop_assert_eq!([b[0], b[1], b[2]], [scalar_b; 3]);
        }

        /// The four-lane prefilter rejects exactly the lanes whose edge
        /// functions are beyond the triangle's own bound on both sides of
        /// zero (same operations, same bits as the one-lane test), the box bound
        /// covers every triangle in the box (it is at least each one's own
        /// bound), and what it rejects are exact misses: it never rejects a
        /// triangle the one-lane test hits or sends to the exact path.
        #[test]
        fn candidates4_agree_with_intersect(
            tris in prop::array::uniform4(triangle_in(10.0)),
            o in vec3_in(10.0),
            pick in 0usize..4,
            b1 in -0.25f64..1.25,
            b2 in prop_oneof![Just(0.0f64), -0.25f64..1.25],
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(-1.0)],
            pad in prop_oneof![Just(0.0f32), 0.0f32..30.0],
        ) {
            let (d, _) = aimed_ray(o, &tris[pick], b1, b2, scale);
            prop_assume!(d.abs().max_element() >= f32::MIN_POSITIVE);
            // A box holding the four triangles (tight, or padded).
            let all = tris.iter().flatten();
            let lo = all.clone().fold(Vec3::INFINITY, |m, v| m.min(*v)) - pad;
            let hi = all.fold(Vec3::NEG_INFINITY, |m, v| m.max(*v)) + pad;
            let ray = ShearedRay::within(o, d, lo, hi);
            let b = ray.box_bound.x;
            let mask = candidates4(&ray, [&tris[0], &tris[1], &tris[2], &tris[3]]);
            for (i, t) in tris.iter().enumerate() {
                let (e, own) = scalar_edges(&ray, t);
                prop_assert!(b >= own || b.is_nan() || own.is_nan(), "box bound {} below {}", b, own);
                // The box bound is a shortcut: it is at least the own
                // bound, so what it rejects the own bound rejects too, and
                // the lanes rejected are exactly the own bound's.
                let det = e[0] + e[1] + e[2];
                let positive = e.iter().any(|&x| x > own);
                let negative = e.iter().any(|&x| x < -own);
                let rejected = det.is_finite() && positive && negative;
                prop_assert_eq!(mask >> i & 1 == 0, rejected, "lane {}", i);
                if rejected {
                    prop_assert!(intersect(&ray, t, -INF, INF).is_none());
                    let signs = exact_signs(&ray, t);
                    prop_assert!(signs.contains(&Ordering::Less) && signs.contains(&Ordering::Greater));
                }
                // The box changes no decision of the one-lane test.
                let alone = ShearedRay::new(o, d);
                prop_assert_eq!(intersect(&ray, t, -INF, INF), intersect(&alone, t, -INF, INF));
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

    /// The constants of [`EDGE_ERROR`]'s proof, evaluated in f64 (each
    /// step here rounds by at most 2^-53 relative, far below the margins).
    #[test]
    fn the_edge_error_constant_covers_the_bound() {
        let u = 2f64.powi(-24);
        let k = f64::from(EDGE_ERROR);
        let (c, f) = (f64::from(SHEAR_ERROR), f64::from(MAGNITUDE_FLOOR));
        assert_eq!((k, c, f), (2f64.powi(-20), 2f64.powi(-22), 2f64.powi(-40)));
        let gamma = ((1.0 + u).powi(3) - 1.0) / (1.0 - u).powi(3);
        let c1 = u + gamma;
        assert!(c1 < 4.001 * u);
        // The shear's underflow term is covered by the floor.
        assert!((1.0 + gamma) * 2f64.powi(-150) <= c1 * f);
        // The products' underflow term is covered by u²·F², and the
        // absolute terms of N by u·F.
        assert!((1.0 + u) * 2f64.powi(-149) <= u * u * f * f);
        assert!(2f64.powi(-148) <= u * f && 2f64.powi(-150) <= u * f * (1.0 - u).powi(3));
        let c2 = c1 + (2.0 * u + u * u) * (1.0 + u);
        let c3 = 2.0 * c1 * c1 + u * u;
        assert!(c2 < 6.001 * u && c3 < 33.01 * u * u);
        let lambda2 = (1.0 + u).powi(2) / (1.0 - u).powi(5);
        assert!(c3 * lambda2 * (1.0 - u) / (2.0 * c2) <= c);
        assert!((1.0 - u).powi(3) * k > 2.0 * c2 * lambda2);
        // No value of the bound is subnormal.
        let n = (1.0 - u) * f;
        assert!(n > 2f64.powi(-41) && c * n > 2f64.powi(-63));
        let t = (1.0 - u).powi(2) * (c * n) * n * k;
        assert!(t > 2f64.powi(-124) && 2f64.powi(-124) > f64::from(f32::MIN_POSITIVE));
    }

    /// A vertex of the triangle at each of these magnitudes relative to
    /// the others, so that the error bound is tested on lopsided edges.
    fn lopsided(v: [Vec3; 3], which: usize, scale: f32) -> [Vec3; 3] {
        let mut v = v;
        v[which] = v[(which + 1) % 3] + (v[which] - v[(which + 1) % 3]) * scale;
        v
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]

        /// Wherever an f32 edge function lies beyond its error bound (and
        /// det is finite) its sign is the exact one: on rays aimed exactly
        /// at edges and vertices, from near and far, at several scales.
        /// And the bound is not vacuous: a ray aimed at a point well inside
        /// or outside is decided by the f32 signs alone.
        #[test]
        fn signs_beyond_the_bound_are_exact(
            v in triangle_in(10.0),
            o in vec3_in(10.0),
            b1 in prop_oneof![Just(0.0f64), Just(1.0), Just(0.5), -0.25f64..1.25],
            b2 in prop_oneof![Just(0.0f64), Just(0.5), -0.25f64..1.25],
            scale in prop_oneof![Just(1.0f64), Just(1e-3), Just(1e3), Just(-1.0)],
            world in prop_oneof![Just(1.0f32), Just(1e-20), Just(1e20), Just(2f32.powi(-130))],
            shift in prop_oneof![Just(Vec3::ZERO), vec3_in(1e4)],
            (which, squash) in (0usize..3, prop_oneof![Just(1.0f32), Just(1e-6), Just(1e6)]),
        ) {
            let v = lopsided(v, which, squash).map(|p| (p + shift) * world);
            let o = (o + shift) * world;
            let (d, _) = aimed_ray(o, &v, b1, b2, scale);
            // Not a reject: tiny worlds make subnormal directions often
            // enough to trip proptest's reject limit on long runs.
            if !(d.is_finite() && d.abs().max_element() >= f32::MIN_POSITIVE) {
                return Ok(());
            }
            let ray = ShearedRay::new(o, d);
            let (e, b) = scalar_edges(&ray, &v);
            let exact = exact_signs(&ray, &v);
            if (e[0] + e[1] + e[2]).is_finite() {
                for k in 0..3 {
                    if e[k] > b {
                        prop_assert_eq!(exact[k], Ordering::Greater, "edge {} of {:?}", k, v);
                    }
                    if e[k] < -b {
                        prop_assert_eq!(exact[k], Ordering::Less, "edge {} of {:?}", k, v);
                    }
                }
            }
            let w = 1.0 - b1 - b2;
            let clear = |x: f64| x.abs() > 1e-3;
            let well_placed = clear(b1) && clear(b2) && clear(w);
            let (reference, _) = (reference(o, d, &v), ());
            let not_grazing = reference.is_some_and(|r| r.3 > MIN_COS);
            if world == 1.0 && squash == 1.0 && shift == Vec3::ZERO && well_placed && not_grazing {
                prop_assert!(e.iter().all(|x| x.abs() > b), "{:?} {:?}", e, b);
            }
        }
    }

    #[test]
    fn a_shear_that_underflows_decides_everything_exactly() {
        // d[kx]/d[kz] = 1e-40: subnormal, its rounding is not relative.
        let ray = ShearedRay::new(Vec3::new(0.0, 0.0, 1.0), Vec3::new(1e-40, 0.0, -1.0));
        assert_eq!(ray.sigma, Vec4::INFINITY);
        let v = [Vec3::ZERO, Vec3::X, Vec3::Y];
        assert_eq!(candidates4(&ray, [&v; 4]), 0b1111);
        assert!(intersect(&ray, &v, 0.0, INF).is_some());
        // The vertex at the origin is hit exactly; a hair beside it is not.
        let beside = [
            Vec3::new(1e-40, 0.0, 0.0),
            Vec3::X,
            Vec3::new(1e-40, 1.0, 0.0),
        ];
        let straight = ShearedRay::new(Vec3::new(0.0, 0.5, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(straight.sigma, Vec4::ZERO);
        assert!(intersect(&straight, &beside, 0.0, INF).is_none());
        assert!(intersect(&straight, &v, 0.0, INF).is_some());
        // Zero components are exact shears.
        assert_eq!(ShearedRay::new(Vec3::ZERO, Vec3::NEG_Z).sigma, Vec4::ZERO);
    }

    /// Rays exactly through a vertex or an edge point of the triangle (the
    /// direction dyadic, so that the origin one direction back is exact):
    /// a hit, on both faces, though the shear rounds (d[kx]/d[kz] = 6/17).
    #[test]
    fn exact_edges_and_vertices_are_hit() {
        let v = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.5),
        ];
        let d = Vec3::new(0.375, -0.8125, 1.0625);
        for target in [
            v[0],
            v[1],
            v[2],
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.0, 0.5, 0.25),
        ] {
            for sign in [1.0, -1.0] {
                let o = target - d * sign;
                assert_eq!(o.as_dvec3(), target.as_dvec3() - (d * sign).as_dvec3());
                let ray = ShearedRay::new(o, d * sign);
                let signs = exact_signs(&ray, &v);
                assert!(signs.contains(&Ordering::Equal), "{signs:?}");
                assert!(!(signs.contains(&Ordering::Less) && signs.contains(&Ordering::Greater)));
                assert!(intersect(&ray, &v, 0.0, INF).is_some(), "{target} from {o}");
                assert!(intersect(&ray, &[v[0], v[2], v[1]], 0.0, INF).is_some());
            }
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
        // exact path sees any sign at all.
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
