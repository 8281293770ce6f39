//! A baked grid traced on a Cortex-M4F (issue 16), under QEMU's
//! `mps2-an386` board.
//!
//! The grid (`gridtrace bake`) and a ray file of the shared protocol are
//! embedded in flash (build.rs: `GRIDTRACE_GRID`, `GRIDTRACE_RAYS`). The
//! grid is read where it lies (`GridView::in_place`: no copy), each ray's
//! signature records live in a static buffer (`ScratchView::with_buffer`),
//! and the global allocator has nothing to give, so tracing provably
//! allocates nothing: any allocation would end the run with an error.
//!
//! Prints, through semihosting, the number of rays and hits, the digest of
//! the hit file (`digest <16 hex>`: 64-bit FNV-1a of the bytes the host's
//! `gridtrace trace` writes for the same rays), and what tracing cost:
//! instructions per ray (QEMU's `-icount shift=0` advances the emulated
//! clock 1 ns per instruction; SysTick counts that clock, calibrated below
//! by a loop of known length) and rays per second of QEMU's CPU time.

#![no_std]
#![no_main]

use core::alloc::{GlobalAlloc, Layout};
use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hprintln, syscall};
use glam::Vec3;
use grid_core::{GridView, Ray, ScratchView, SignatureRecord};
use panic_semihosting as _;

include!(concat!(env!("OUT_DIR"), "/sizes.rs"));

/// Bytes with the alignment a grid read in place needs (4): `include_bytes!`
/// alone gives 1.
#[repr(C, align(4))]
struct Aligned<B: ?Sized>(B);

static GRID: &Aligned<[u8]> = &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/grid.bin")));
static RAYS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rays.bin"));

/// The global allocator: no heap. grid-core links `alloc`, so a binary
/// must name an allocator; this one refuses every request, which makes an
/// allocation on the traced path an error (`handle_alloc_error`) instead of
/// a silent cost.
struct NoHeap;

// SAFETY: returning null is always allowed by `GlobalAlloc::alloc`'s
// contract ("returning a null pointer indicates that either memory is
// exhausted or layout does not meet this allocator's constraints"), and
// `dealloc` is only ever called with pointers `alloc` returned, of which
// there are none. The firmware run in `.ci/firmware` exercises it.
unsafe impl GlobalAlloc for NoHeap {
    unsafe fn alloc(&self, _: Layout) -> *mut u8 {
        core::ptr::null_mut()
    }

    unsafe fn dealloc(&self, _: *mut u8, _: Layout) {}
}

#[global_allocator]
static HEAP: NoHeap = NoHeap;

/// SysTick's reload value: its full 24 bits.
const RELOAD: u32 = 0x00FF_FFFF;

/// SysTick wraps so far.
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks since it was started (64 bits, so it never wraps here).
fn ticks() -> u64 {
    loop {
        let before = WRAPS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        if WRAPS.load(Ordering::Relaxed) == before {
            return u64::from(before) * (u64::from(RELOAD) + 1) + u64::from(RELOAD - current);
        }
    }
}

/// Runs `2 * n` instructions (`subs`, `bne`) and returns the ticks they
/// took: the calibration of ticks against instructions. Not inlined, so
/// that a profile (profile.py) can tell its instructions from the rays'.
#[inline(never)]
fn calibrate(n: u32) -> u64 {
    let start = ticks();
    // SAFETY: the loop only counts its own scratch register down to zero;
    // it touches no memory and no other register, and the flags are
    // declared clobbered (no `preserves_flags`).
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
    ticks() - start
}

/// QEMU's CPU time so far, in centiseconds (semihosting SYS_CLOCK).
fn clock_cs() -> u32 {
    // SAFETY: SYS_CLOCK takes no argument block and returns a number.
    unsafe { syscall!(CLOCK) as u32 }
}

/// 64-bit FNV-1a, fed a hit file's bytes record by record.
struct Fnv1a(u64);

impl Fnv1a {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Ray `k` of the embedded ray file (`../shared/bench/PROTOCOL.md`).
fn ray(k: usize) -> Result<Ray, grid_core::GridError> {
    let f = |i: usize| {
        let at = 32 * k + 4 * i;
        f32::from_le_bytes([RAYS[at], RAYS[at + 1], RAYS[at + 2], RAYS[at + 3]])
    };
    Ray::new(
        Vec3::new(f(0), f(1), f(2)),
        Vec3::new(f(4), f(5), f(6)),
        f(3),
        f(7),
    )
}

fn fail(what: &str, e: grid_core::GridError) -> ! {
    hprintln!("error: {}: {}", what, e);
    debug::exit(debug::EXIT_FAILURE);
    halt()
}

/// Where a run ends if semihosting's exit returns (no debugger attached).
fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[entry]
fn main() -> ! {
    let mut core = cortex_m::Peripherals::take().expect("the core peripherals, taken once");
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(RELOAD);
    core.SYST.clear_current();
    core.SYST.enable_interrupt();
    core.SYST.enable_counter();

    // `--features f32-setup`: rays set up in the FPU's f32 instead of
    // software f64 (`GridView::with_f32_setup`; opt-in, because the hits
    // may then differ from the host's where two triangles are hit at the
    // same t).
    let grid = GridView::in_place(&GRID.0)
        .unwrap_or_else(|e| fail("the embedded grid", e))
        .with_f32_setup(cfg!(feature = "f32-setup"));
    let records = cortex_m::singleton!(
        : [SignatureRecord; TRIANGLES] = [SignatureRecord::EMPTY; TRIANGLES]
    )
    .expect("the records, taken once");
    let mut scratch = ScratchView::with_buffer(records);

    let rays = RAYS.len() / 32;
    hprintln!(
        "grid {} ({} triangles, {} bytes in flash, read in place), {} rays, set-up in {}",
        grid.structure().name(),
        grid.triangles().len(),
        GRID.0.len(),
        rays,
        if grid.f32_setup() { "f32" } else { "f64" }
    );

    // Ticks per instruction, from a loop of 2 * 2^20 instructions.
    const LOOP: u32 = 1 << 20;
    let calibration = calibrate(LOOP);

    let mut digest = Fnv1a(0xcbf2_9ce4_8422_2325);
    let mut hits = 0usize;
    let (clock, start) = (clock_cs(), ticks());
    for k in 0..rays {
        let ray = ray(k).unwrap_or_else(|e| fail("a ray of the embedded ray file", e));
        let (triangle, t) = match grid.closest_hit(&ray, &mut scratch) {
            Some(h) => {
                hits += 1;
                (h.primitive, h.t)
            }
            None => (u32::MAX, f32::INFINITY),
        };
        digest.write(&triangle.to_le_bytes());
        digest.write(&t.to_le_bytes());
    }
    let (elapsed, cs) = (ticks() - start, clock_cs() - clock);

    hprintln!("hits {}", hits);
    hprintln!("digest {:016x}", digest.0);
    // Instructions = ticks * (2 * LOOP) / calibration.
    let per_ray = elapsed as f64 * (2.0 * LOOP as f64) / calibration as f64 / rays.max(1) as f64;
    hprintln!(
        "instructions per ray {:.0} (SysTick under -icount shift=0: {} ticks for {} rays, {} ticks per {} calibration instructions)",
        per_ray,
        elapsed,
        rays,
        calibration,
        2 * LOOP
    );
    if cs > 0 {
        hprintln!(
            "emulated rays per second {:.0} (QEMU CPU time {} cs)",
            rays as f64 * 100.0 / cs as f64,
            cs
        );
    }
    debug::exit(debug::EXIT_SUCCESS);
    halt()
}
