//! Eight f32 lanes in one AVX register: the [`Lane`] of the eight-lane
//! tests (`simd`), x86-64 only.
//!
//! Each operation is the AVX form of the SSE instruction glam's `Vec4` uses
//! for it (`maxps` → `vmaxps` with the operands in the same order, `cmpps`
//! greater/less ordered, the sign bit cleared for |x|, flipped for −x), so
//! a lane computes the bits a `Vec4` lane computes.
//!
//! Every operation is `#[inline(always)]` and calls its intrinsic in an
//! `unsafe` block: a [`F8`] is made only inside functions compiled with
//! `#[target_feature(enable = "avx2")]` (`packet_lanes::RayLanes8`'s
//! `new8` and `candidates8`), which the packet queries call only when the
//! scratch's [`crate::Lanes`] is `Eight`, which
//! [`crate::Lanes::is_supported`] allows only where CPUID reports AVX2;
//! inlined there, the intrinsics compile to single AVX instructions.

use core::arch::x86_64::{
    __m256, _CMP_GT_OQ, _CMP_LT_OQ, _mm256_add_ps, _mm256_and_ps, _mm256_andnot_ps, _mm256_cmp_ps,
    _mm256_max_ps, _mm256_movemask_ps, _mm256_mul_ps, _mm256_or_ps, _mm256_set1_ps, _mm256_setr_ps,
    _mm256_sub_ps, _mm256_xor_ps,
};
use core::ops::{Add, BitAnd, BitOr, Mul, Neg, Sub};

use crate::simd::Lane;

/// Eight f32 lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F8(__m256);

/// A lane mask of [`F8`] (all bits set in a true lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct M8(__m256);

impl F8 {
    /// The lanes `x[0]`, …, `x[7]`.
    #[inline(always)]
    pub(crate) fn new(x: [f32; 8]) -> F8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        F8(unsafe { _mm256_setr_ps(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]) })
    }
}

macro_rules! binary {
    ($trait:ident, $method:ident, $intrinsic:ident, $t:ident) => {
        impl $trait for $t {
            type Output = $t;
            #[inline(always)]
            fn $method(self, other: $t) -> $t {
                // SAFETY: see the module doc (only reached with AVX2 detected).
                $t(unsafe { $intrinsic(self.0, other.0) })
            }
        }
    };
}

binary!(Add, add, _mm256_add_ps, F8);
binary!(Sub, sub, _mm256_sub_ps, F8);
binary!(Mul, mul, _mm256_mul_ps, F8);
binary!(BitOr, bitor, _mm256_or_ps, M8);
binary!(BitAnd, bitand, _mm256_and_ps, M8);

impl Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        F8(unsafe { _mm256_xor_ps(_mm256_set1_ps(-0.0), self.0) })
    }
}

impl Lane for F8 {
    type Mask = M8;
    const ALL: u32 = 0xff;
    #[inline(always)]
    fn splat(x: f32) -> F8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        F8(unsafe { _mm256_set1_ps(x) })
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f32) -> F8 {
        F8::new(core::array::from_fn(f))
    }
    #[inline(always)]
    fn abs(self) -> F8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        F8(unsafe { _mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0) })
    }
    #[inline(always)]
    fn max(self, other: F8) -> F8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        F8(unsafe { _mm256_max_ps(self.0, other.0) })
    }
    #[inline(always)]
    fn gt(self, other: F8) -> M8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        M8(unsafe { _mm256_cmp_ps::<_CMP_GT_OQ>(self.0, other.0) })
    }
    #[inline(always)]
    fn lt(self, other: F8) -> M8 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        M8(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, other.0) })
    }
    #[inline(always)]
    fn bits(mask: M8) -> u32 {
        // SAFETY: see the module doc (only reached with AVX2 detected).
        unsafe { _mm256_movemask_ps(mask.0) as u32 }
    }
}
