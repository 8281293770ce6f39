//! The exact side of a ray against a triangle edge, in the expansion
//! arithmetic of J. R. Shewchuk, "Adaptive Precision Floating-Point
//! Arithmetic and Fast Robust Geometric Predicates" (Discrete &
//! Computational Geometry 18, 1997): the predicate the watertight test
//! (`triangle`) falls back to when rounding could have decided a sign.
//!
//! # The predicate
//! For a ray with origin `o` and direction `d` and an edge `p → q`,
//! [`edge_side`] returns the sign of
//!
//! ```text
//! det[q − o, p − o, d] = (q − o) · ((p − o) × d)
//! ```
//!
//! evaluated exactly on the f32 inputs: zero exactly when the ray's line
//! and the edge's line are coplanar, and reversing the edge negates it.
//! `triangle` shows why its sign is the sign of the sheared edge function
//! of that edge.
//!
//! # First in f64, with an error bound
//! Most calls are decided by the determinant evaluated in plain f64 (on
//! the f32 inputs: `p − o` rounded once, then products and sums), whose
//! sign is certain when it exceeds [`F64_ERROR`] times the permanent (the
//! same sum with every term's absolute value). Only within that band of
//! zero, on rays through or within about 2^-50 of an edge's line, does the
//! expansion arithmetic below run.
//!
//! # Expansions, and why they are exact here
//! An expansion is a sum of f64 components, nonoverlapping and in
//! increasing order of magnitude; its sign is the sign of its last
//! (largest) component. Shewchuk's Two-Sum, Two-Product (here with
//! Veltkamp's split, since `no_std` has no fused multiply-add) and the
//! expansion sums and scalings built on them are exact provided that no
//! operation overflows or underflows, under IEEE 754 round-to-nearest-even
//! (the f64 arithmetic of x86-64, AArch64, WebAssembly, and the soft-float
//! f64 of the Cortex-M4F; not x87's extended precision, which no target of
//! grid-core uses).
//!
//! Neither can happen for finite f32 inputs:
//! - Every finite f32 is an integer multiple of 2^-149 and below 2^128 in
//!   magnitude. The differences `p − o` are multiples of 2^-149 below 2^129,
//!   each held exactly as two f64 components (Two-Diff). Every product of
//!   three such values, and every component the algorithms derive from one
//!   (rounded products, their errors, partial sums and theirs), is an
//!   integer multiple of 2^-447: so each non-zero value is at least 2^-447
//!   in magnitude, far above f64's smallest normal 2^-1022. Nothing
//!   underflows.
//! - The determinant is a sum of six products of three such values, each
//!   below 2^129 · 2^129 · 2^128 = 2^386; partial sums stay below 2^389
//!   and Veltkamp's split multiplies by 2^27 + 1, so nothing comes near
//!   f64's largest finite 2^1024. Nothing overflows.

use core::cmp::Ordering;

use glam::Vec3;

/// The side of the ray an edge lies on: the exact sign of the predicate
/// (see the module doc) and an f64 estimate of its value (within a few
/// units in the last place), for barycentrics when the f32 ones are of no
/// use.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Side {
    /// The exact sign.
    pub(crate) sign: Ordering,
    /// The value, rounded; it has the exact sign (0.0 exactly when the
    /// value is zero).
    pub(crate) estimate: f64,
}

/// The forward error bound of the f64 determinant: its sign is exact when
/// `|det| > F64_ERROR · permanent`, both as computed in [`edge_side`].
///
/// With ε = 2^-53, each of the six monomials `±b_i·a_j·d_k` of the
/// determinant reaches the computed value through at most seven roundings
/// (the two differences, the product `a_j·d_k`, the difference in the
/// cross product, the product with `b_i`, and at most two of the sums), so
/// `|det − exact| ≤ γ7·P`, `γ7 = 7ε/(1 − 7ε)`, where P is the exact
/// permanent. The computed permanent passes through at most seven
/// roundings of non-negative values, each rounding down by at most a
/// factor `1 − ε`, so `P ≤ P̂/(1 − ε)⁷`, and `γ7/(1 − ε)⁷ < 8ε = 2^-50`.
/// Scaling P̂ by the power of two is exact. No value underflows or
/// overflows (see the module doc: every non-zero value here lies between
/// 2^-447 and 2^389).
const F64_ERROR: f64 = 1.0 / 1_125_899_906_842_624.0;

/// The exact sign of `det[q − o, p − o, d]` (see the module doc).
pub(crate) fn edge_side(o: Vec3, d: Vec3, p: Vec3, q: Vec3) -> Side {
    let (o, d, p, q) = (o.to_array(), d.to_array(), p.to_array(), q.to_array());
    let f = |v: [f32; 3]| v.map(f64::from);
    let (of, df, pf, qf) = (f(o), f(d), f(p), f(q));
    let a: [f64; 3] = core::array::from_fn(|k| pf[k] - of[k]);
    let b: [f64; 3] = core::array::from_fn(|k| qf[k] - of[k]);
    let (mut det, mut permanent) = (0.0, 0.0);
    for (k, bk) in b.into_iter().enumerate() {
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        let (left, right) = (a[k1] * df[k2], a[k2] * df[k1]);
        det += bk * (left - right);
        permanent += bk.abs() * (left.abs() + right.abs());
    }
    if det.abs() > F64_ERROR * permanent {
        return Side {
            sign: det.partial_cmp(&0.0).unwrap_or(Ordering::Equal),
            estimate: det,
        };
    }
    exact_side(o, d, p, q)
}

/// [`edge_side`] in expansion arithmetic: exact for all finite inputs.
fn exact_side(o: [f32; 3], d: [f32; 3], p: [f32; 3], q: [f32; 3]) -> Side {
    let a: [Two; 3] = core::array::from_fn(|k| Two::diff(p[k], o[k]));
    let b: [Two; 3] = core::array::from_fn(|k| Two::diff(q[k], o[k]));
    let d = d.map(f64::from);
    // (a × d)_k = a_{k+1} d_{k+2} − a_{k+2} d_{k+1}; the term of b_k is
    // b_k · (a × d)_k. At most 2·2·2·2 = 16 components each before the
    // zeros go, and 48 in the sum.
    let mut terms = [Expansion::<32>::ZERO; 3];
    for (k, term) in terms.iter_mut().enumerate() {
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        let left = Expansion::<4>::scaled(a[k1].as_slice(), d[k2]);
        let right = Expansion::<4>::scaled(a[k2].as_slice(), -d[k1]);
        let cross = Expansion::<8>::sum(left.as_slice(), right.as_slice());
        *term = Expansion::<32>::product(cross.as_slice(), b[k].as_slice());
    }
    let partial = Expansion::<64>::sum(terms[0].as_slice(), terms[1].as_slice());
    let det = Expansion::<96>::sum(partial.as_slice(), terms[2].as_slice());
    det.side()
}

/// A value held exactly as an expansion of at most two components.
#[derive(Clone, Copy, Debug)]
struct Two {
    c: [f64; 2],
    len: usize,
}

impl Two {
    /// `a − b` exactly (Two-Diff), zeros eliminated.
    fn diff(a: f32, b: f32) -> Two {
        let (hi, lo) = two_diff(f64::from(a), f64::from(b));
        if lo == 0.0 {
            Two {
                c: [hi, 0.0],
                len: 1,
            }
        } else {
            Two {
                c: [lo, hi],
                len: 2,
            }
        }
    }

    fn as_slice(&self) -> &[f64] {
        &self.c[..self.len]
    }
}

/// An expansion of at most `N` components, zero-free except for a lone
/// zero (Shewchuk's "zero elimination").
#[derive(Clone, Copy, Debug)]
struct Expansion<const N: usize> {
    c: [f64; N],
    len: usize,
}

impl<const N: usize> Expansion<N> {
    const ZERO: Self = Expansion {
        c: [0.0; N],
        len: 1,
    };

    fn as_slice(&self) -> &[f64] {
        &self.c[..self.len]
    }

    fn push(&mut self, x: f64) {
        self.c[self.len] = x;
        self.len += 1;
    }

    /// Ends an output under construction: a lone zero if it is empty.
    fn finish(mut self, q: f64) -> Self {
        if q != 0.0 || self.len == 0 {
            self.push(q);
        }
        self
    }

    fn empty() -> Self {
        Expansion {
            c: [0.0; N],
            len: 0,
        }
    }

    /// `e · b` (Shewchuk's `scale_expansion_zeroelim`): at most 2·|e|
    /// components.
    fn scaled(e: &[f64], b: f64) -> Self {
        debug_assert!(2 * e.len() <= N);
        let mut h = Self::empty();
        let (mut q, low) = two_product(e[0], b);
        if low != 0.0 {
            h.push(low);
        }
        for &x in &e[1..] {
            let (p1, p0) = two_product(x, b);
            let (sum, low) = two_sum(q, p0);
            if low != 0.0 {
                h.push(low);
            }
            let (next, low) = fast_two_sum(p1, sum);
            q = next;
            if low != 0.0 {
                h.push(low);
            }
        }
        h.finish(q)
    }

    /// `e + f` (Shewchuk's `fast_expansion_sum_zeroelim`, which needs
    /// round-to-nearest-even): at most |e| + |f| components.
    fn sum(e: &[f64], f: &[f64]) -> Self {
        debug_assert!(e.len() + f.len() <= N);
        let mut h = Self::empty();
        // Merge the components by increasing magnitude.
        let (mut i, mut j) = (0, 0);
        let mut next = || {
            let take_e = match (e.get(i), f.get(j)) {
                (Some(&x), Some(&y)) => (y > x) == (y > -x),
                (Some(_), None) => true,
                (None, _) => false,
            };
            if take_e {
                i += 1;
                e[i - 1]
            } else {
                j += 1;
                f[j - 1]
            }
        };
        let total = e.len() + f.len();
        let mut q = next();
        if total > 1 {
            let (s, low) = fast_two_sum(next(), q);
            q = s;
            if low != 0.0 {
                h.push(low);
            }
            for _ in 2..total {
                let (s, low) = two_sum(q, next());
                q = s;
                if low != 0.0 {
                    h.push(low);
                }
            }
        }
        h.finish(q)
    }

    /// `e · f` for `f` of one or two components (at most 8 for `e`): the
    /// sum of `e` scaled by each component of `f`.
    fn product(e: &[f64], f: &[f64]) -> Self {
        let first = Expansion::<16>::scaled(e, f[0]);
        let second = match f.get(1) {
            Some(&y) => Expansion::<16>::scaled(e, y),
            None => Expansion::<16>::ZERO,
        };
        Self::sum(first.as_slice(), second.as_slice())
    }

    /// The sign is the last (largest) component's; the estimate sums the
    /// components from the smallest up.
    fn side(&self) -> Side {
        let top = self.c[self.len - 1];
        Side {
            sign: top.partial_cmp(&0.0).unwrap_or(Ordering::Equal),
            estimate: self.as_slice().iter().sum(),
        }
    }
}

/// `a + b = x + y` exactly, `x = fl(a + b)`, given `|a| >= |b|` (or a = 0).
#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    (x, b - (x - a))
}

/// `a + b = x + y` exactly, `x = fl(a + b)` (Knuth's Two-Sum).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    (x, (a - av) + (b - bv))
}

/// `a − b = x + y` exactly, `x = fl(a − b)`.
#[inline]
fn two_diff(a: f64, b: f64) -> (f64, f64) {
    let x = a - b;
    let bv = a - x;
    let av = x + bv;
    (x, (a - av) + (bv - b))
}

/// Veltkamp's split: `a = hi + lo`, each with at most 26 significant bits.
#[inline]
fn split(a: f64) -> (f64, f64) {
    /// 2^27 + 1 (Shewchuk's `splitter` for 53-bit doubles).
    const SPLITTER: f64 = 134_217_729.0;
    let c = SPLITTER * a;
    let big = c - a;
    let hi = c - big;
    (hi, a - hi)
}

/// `a · b = x + y` exactly, `x = fl(a · b)` (Dekker's Two-Product).
#[inline]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    let (ahi, alo) = split(a);
    let (bhi, blo) = split(b);
    let err1 = x - ahi * bhi;
    let err2 = err1 - alo * bhi;
    let err3 = err2 - ahi * blo;
    (x, alo * blo - err3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// `x · 2^20` for f32 on the 2^-20 lattice below 2^20 in magnitude.
    fn lattice(x: f32) -> i128 {
        let scaled = f64::from(x) * (1u64 << 20) as f64;
        assert_eq!(scaled.fract(), 0.0);
        scaled as i128
    }

    /// The predicate in i128 on lattice inputs: coordinates below 2^20
    /// (2^40 lattice units), differences below 2^41 units, products of
    /// three below 2^122, the sum of six below 2^125: exact.
    fn oracle(o: Vec3, d: Vec3, p: Vec3, q: Vec3) -> Ordering {
        let v = |x: Vec3| x.to_array().map(lattice);
        let (o, d, p, q) = (v(o), v(d), v(p), v(q));
        let a = [p[0] - o[0], p[1] - o[1], p[2] - o[2]];
        let b = [q[0] - o[0], q[1] - o[1], q[2] - o[2]];
        let c = [
            a[1] * d[2] - a[2] * d[1],
            a[2] * d[0] - a[0] * d[2],
            a[0] * d[1] - a[1] * d[0],
        ];
        (b[0] * c[0] + b[1] * c[1] + b[2] * c[2]).cmp(&0)
    }

    /// f32 values on the 2^-20 lattice, below 2^19: 39-bit integers in
    /// lattice units, so differences need 40 bits and most do not fit an
    /// f32's 24-bit significand (they exercise the two-component
    /// differences).
    fn coordinate() -> impl Strategy<Value = f32> {
        prop_oneof![
            (-(1i64 << 19)..(1i64 << 19)).prop_map(|i| i as f32),
            (-(1i32 << 23)..(1i32 << 23)).prop_map(|i| i as f32 / (1u32 << 20) as f32),
            (-(1i32 << 23)..(1i32 << 23)).prop_map(|i| i as f32 / (1u32 << 4) as f32),
        ]
    }

    fn point() -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(coordinate()).prop_map(Vec3::from_array)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(5000))]

        /// Random lattice points, and points made collinear or coplanar
        /// with the ray so that the determinant is exactly zero or a hair
        /// beside it.
        #[test]
        fn edge_side_is_the_exact_sign(
            o in point(),
            d in prop::array::uniform3(prop_oneof![
                (-4096i32..4096).prop_map(|i| i as f32),
                (-(1i32 << 23)..(1i32 << 23)).prop_map(|i| i as f32 / (1u32 << 20) as f32),
            ]).prop_map(Vec3::from_array),
            p in point(),
            q in point(),
            s in -4i32..4,
            mode in 0usize..4,
        ) {
            prop_assume!(d != Vec3::ZERO);
            let q = match mode {
                // q on the ray's line through p (zero) or one lattice
                // unit off it.
                1 => p + d * s as f32,
                2 => p + d * s as f32 + Vec3::X / (1u32 << 20) as f32,
                // q on the ray.
                3 => o + d * s as f32,
                _ => q,
            };
            // The constructions above stay below 2^20, within the oracle's
            // range.
            assert!(q.abs().max_element() < (1u32 << 20) as f32);
            let want = oracle(o, d, p, q);
            // The f64 filter with its fallback, and the expansions alone.
            let arrays = [o, d, p, q].map(|v| v.to_array());
            for side in [edge_side(o, d, p, q), exact_side(arrays[0], arrays[1], arrays[2], arrays[3])] {
                prop_assert_eq!(side.sign, want);
                prop_assert_eq!(side.estimate.partial_cmp(&0.0), Some(want));
            }
        }
    }

    #[test]
    fn extreme_magnitudes() {
        // Along +z the predicate is the 2D cross b_x·a_y − b_y·a_x of
        // a = p − o and b = q − o: for p = (t, 0), q = (0, t) it is −t².
        let tiny = f32::from_bits(1);
        let side = |o: Vec3, d: Vec3, p: Vec3, q: Vec3| {
            let sign = edge_side(o, d, p, q).sign;
            let [o, d, p, q] = [o, d, p, q].map(|v| v.to_array());
            assert_eq!(exact_side(o, d, p, q).sign, sign);
            sign
        };
        assert_eq!(
            side(Vec3::ZERO, Vec3::Z, Vec3::X * tiny, Vec3::Y * tiny),
            Ordering::Less
        );
        assert_eq!(
            side(Vec3::ZERO, Vec3::Z, Vec3::Y * tiny, Vec3::X * tiny),
            Ordering::Greater
        );
        let max = f32::MAX;
        assert_eq!(
            side(Vec3::ZERO, Vec3::Z, Vec3::X * max, Vec3::Y * max),
            Ordering::Less
        );
        // p − o = 2·MAX·(1, 1, 1) is parallel to d: exactly zero, whatever q.
        let q = Vec3::new(tiny, 0.0, -tiny);
        assert_eq!(
            side(Vec3::splat(-max), Vec3::ONE, Vec3::splat(max), q),
            Ordering::Equal
        );
    }

    #[test]
    fn the_low_components_of_the_differences_decide() {
        // p = (2^40, 2^40), q = −p, o = (±2^-60, 0), d = z: with the
        // differences rounded to one f64 each, a and b are parallel and
        // the cross product is 0; exactly it is
        // (−2^40 ∓ 2^-60)·2^40 − (−2^40)·(2^40 ∓ 2^-60) = ∓2^-19.
        let p = Vec3::new(2f32.powi(40), 2f32.powi(40), 0.0);
        for (x, sign) in [
            (1.0f32, Ordering::Less),
            (-1.0, Ordering::Greater),
            (0.0, Ordering::Equal),
        ] {
            let o = Vec3::new(x * 2f32.powi(-60), 0.0, 0.0);
            let got = edge_side(o, Vec3::Z, p, -p);
            assert_eq!(got.sign, sign, "o = {o}");
            let [oa, za, pa, qa] = [o, Vec3::Z, p, -p].map(|v| v.to_array());
            assert_eq!(exact_side(oa, za, pa, qa).sign, sign);
            let want = -f64::from(x) * 2f64.powi(-19);
            assert!((got.estimate - want).abs() <= 1e-15 * want.abs(), "{got:?}");
        }
    }
}
