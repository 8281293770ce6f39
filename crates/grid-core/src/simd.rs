//! The width of the watertight test's SIMD lane tests, chosen at run time
//! (issue 15): eight lanes in AVX2 registers on an x86-64 CPU that has
//! AVX2, four lanes (glam's `Vec4`: SSE2 on x86-64, scalar f32 on the
//! Cortex-M4F and on WASM) everywhere else.
//!
//! The width applies to the packet queries ([`crate::Grid::closest_hits`],
//! [`crate::Grid::any_hits`]), whose lane test puts a packet's rays in the
//! lanes: two halves of eight rays, or four groups of four, against each
//! triangle. The single-ray queries test a voxel's triangles four at a
//! time on every CPU: an eight-triangle test for lists of 8 or more was
//! built and measured (docs/benchmarks.md, performance log) and cut 1.4–5.9%
//! of the instructions, but its loop made primary rays 3–6% slower in the
//! wall clock on this project's machine, so it was not kept.
//!
//! Both widths compute, lane for lane, the same f32 operations in the same
//! order (`triangle::candidate_lanes` is one generic function over
//! [`Lane`]), and a lane test only ever clears lanes the full scalar test
//! would reject: the width changes how many rays one test covers, never an
//! answer. The tests compare the two widths on random scenes wherever the
//! CPU has AVX2.
//!
//! The choice lives in each [`crate::Scratch`] (set from
//! [`Lanes::preferred`] when it is made, or by [`crate::ScratchView::set_lanes`]),
//! so one process can trace with both widths side by side. Detection reads
//! CPUID, which `core` offers without `std`; the feature `baseline-lanes`
//! compiles the eight-lane path out, so that CI can run every test on the
//! baseline path of an AVX2 machine.

use core::ops::{Add, BitAnd, BitOr, Mul, Neg, Sub};
use core::sync::atomic::{AtomicU8, Ordering};

use glam::{BVec4A, Vec4};

/// How many lanes one SIMD lane test covers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Lanes {
    /// Four lanes: every CPU and target (the portable baseline).
    Four,
    /// Eight lanes in AVX2 registers: x86-64 CPUs with AVX2 (and an OS
    /// that saves their registers), detected at run time.
    Eight,
}

/// The process-wide preference ([`Lanes::prefer`]): 0 not yet decided,
/// else 1 + the index of the width.
static PREFERRED: AtomicU8 = AtomicU8::new(0);

impl Lanes {
    /// The widest lane test this CPU runs: [`Lanes::Eight`] where AVX2 is
    /// detected (and the feature `baseline-lanes` is off), else
    /// [`Lanes::Four`].
    pub fn detect() -> Lanes {
        if Lanes::Eight.is_supported() {
            Lanes::Eight
        } else {
            Lanes::Four
        }
    }

    /// Whether this CPU (and this build) can run lane tests of this width.
    pub fn is_supported(self) -> bool {
        match self {
            Lanes::Four => true,
            Lanes::Eight => cfg!(not(feature = "baseline-lanes")) && avx2(),
        }
    }

    /// The width new scratch state uses: what [`Lanes::prefer`] last set,
    /// or [`Lanes::detect`]'s answer.
    pub fn preferred() -> Lanes {
        match PREFERRED.load(Ordering::Relaxed) {
            1 => Lanes::Four,
            2 => Lanes::Eight,
            _ => {
                let best = Lanes::detect();
                PREFERRED.store(best.code(), Ordering::Relaxed);
                best
            }
        }
    }

    /// Makes `self` the width of scratch state made from now on (a
    /// process-wide setting, e.g. from a command-line option); false, and
    /// nothing changes, if this CPU cannot run it.
    pub fn prefer(self) -> bool {
        let ok = self.is_supported();
        if ok {
            PREFERRED.store(self.code(), Ordering::Relaxed);
        }
        ok
    }

    /// The number of lanes.
    pub fn count(self) -> usize {
        match self {
            Lanes::Four => 4,
            Lanes::Eight => 8,
        }
    }

    /// A name for reports: `"4"` or `"8 (AVX2)"`.
    pub fn name(self) -> &'static str {
        match self {
            Lanes::Four => "4",
            Lanes::Eight => "8 (AVX2)",
        }
    }

    fn code(self) -> u8 {
        match self {
            Lanes::Four => 1,
            Lanes::Eight => 2,
        }
    }
}

impl Default for Lanes {
    /// [`Lanes::preferred`].
    fn default() -> Lanes {
        Lanes::preferred()
    }
}

/// Whether the CPU has AVX2 and the OS saves the AVX registers: CPUID leaf
/// 1 (OSXSAVE, AVX), XCR0 (XMM and YMM state enabled), CPUID leaf 7 (AVX2),
/// as `std`'s `is_x86_feature_detected!` decides.
#[cfg(target_arch = "x86_64")]
fn avx2() -> bool {
    use core::arch::x86_64::{__cpuid, __cpuid_count};
    // CPUID (a safe intrinsic) exists on every x86-64 CPU; leaf 0 says
    // which leaves do.
    let max_leaf = __cpuid(0).eax;
    if max_leaf < 7 {
        return false;
    }
    let ecx = __cpuid(1).ecx;
    let (osxsave, avx) = (ecx & (1 << 27) != 0, ecx & (1 << 28) != 0);
    if !(osxsave && avx) {
        return false;
    }
    // SAFETY: XGETBV is available: OSXSAVE is set.
    let xcr0 = unsafe { xcr0() };
    let ebx = __cpuid_count(7, 0).ebx;
    xcr0 & 0b110 == 0b110 && ebx & (1 << 5) != 0
}

/// XCR0, the OS's enabled register state.
///
/// # Safety
/// Only where CPUID says OSXSAVE.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "xsave")]
unsafe fn xcr0() -> u64 {
    // SAFETY: the caller has checked OSXSAVE, so XGETBV does not fault.
    unsafe { core::arch::x86_64::_xgetbv(0) }
}

/// No AVX2 off x86-64.
#[cfg(not(target_arch = "x86_64"))]
fn avx2() -> bool {
    false
}

/// The f32 lane vector the lane tests are written over: `Vec4`, and the
/// eight-lane AVX vector of `wide` on x86-64. One home for the arithmetic
/// of both widths: `triangle::candidate_lanes` and `triangle::error_bound`
/// are generic over it, so every width computes the same bits per lane.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// A lane mask.
    type Mask: Copy + BitOr<Output = Self::Mask> + BitAnd<Output = Self::Mask>;
    /// Every lane's bit.
    const ALL: u32;
    /// `x` in every lane.
    fn splat(x: f32) -> Self;
    /// Lane i is `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self;
    /// |x| per lane (clears the sign bit).
    fn abs(self) -> Self;
    /// `max(self, other)` per lane, as SSE's `maxps` (the second operand
    /// where either is NaN).
    fn max(self, other: Self) -> Self;
    /// `self > other` per lane (false where either is NaN).
    fn gt(self, other: Self) -> Self::Mask;
    /// `self < other` per lane (false where either is NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// Bit i set where lane i of the mask is.
    fn bits(mask: Self::Mask) -> u32;
}

impl Lane for Vec4 {
    type Mask = BVec4A;
    const ALL: u32 = 0b1111;
    #[inline(always)]
    fn splat(x: f32) -> Vec4 {
        Vec4::splat(x)
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f32) -> Vec4 {
        Vec4::from_array(core::array::from_fn(f))
    }
    #[inline(always)]
    fn abs(self) -> Vec4 {
        Vec4::abs(self)
    }
    #[inline(always)]
    fn max(self, other: Vec4) -> Vec4 {
        Vec4::max(self, other)
    }
    #[inline(always)]
    fn gt(self, other: Vec4) -> BVec4A {
        self.cmpgt(other)
    }
    #[inline(always)]
    fn lt(self, other: Vec4) -> BVec4A {
        self.cmplt(other)
    }
    #[inline(always)]
    fn bits(mask: BVec4A) -> u32 {
        mask.bitmask()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_lanes_always_run_and_the_preference_sticks() {
        assert!(Lanes::Four.is_supported());
        let detected = Lanes::detect();
        assert!(detected.is_supported());
        assert!(Lanes::Four.prefer());
        assert_eq!(Lanes::preferred(), Lanes::Four);
        assert_eq!(Lanes::Eight.prefer(), Lanes::Eight.is_supported());
        assert!(detected.prefer());
        assert_eq!(Lanes::preferred(), detected);
        assert_eq!(Lanes::Eight.count(), 8);
    }

    /// On x86-64 the answer is std's (the dev-dependency proptest links
    /// std, so its detection macro is at hand in tests).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn detection_agrees_with_std() {
        extern crate std;
        let std_says = std::is_x86_feature_detected!("avx2");
        assert_eq!(avx2(), std_says);
        assert_eq!(
            Lanes::detect() == Lanes::Eight,
            std_says && cfg!(not(feature = "baseline-lanes"))
        );
    }
}
