//! Per-thread scratch state for tracing: the ray-signature records of every
//! object (paper §II, "Intersection calculations") and the counters.
//!
//! A grid is immutable while it is traced; everything a ray writes lives
//! here, owned by the caller. One `Scratch` per thread lets any number of
//! threads trace one grid at once without locks.

use crate::mailbox::{Mailbox, SignatureRecord};
use crate::packet::PacketLanes;
use crate::polygon::PlaneHit;
use crate::simd::Lanes;
use crate::stats::Stats;

/// Mailboxes and counters for one tracing thread. Reuse it for every ray of
/// that thread: the records are never cleared between rays. The triangles'
/// records live in the scratch ([`Scratch`], sized to a grid on first use)
/// or in a buffer the caller lends it for `'b`
/// ([`ScratchView::with_buffer`]), so that tracing needs no heap.
#[derive(Clone, Debug, Default)]
pub struct ScratchView<'b> {
    pub(crate) triangles: Mailbox<'b, ()>,
    pub(crate) polygons: Mailbox<'static, Option<PlaneHit>>,
    pub(crate) stats: Stats,
    /// The packet queries' lanes, kept between calls (`packet`).
    pub(crate) packet: Option<alloc::boxed::Box<PacketLanes>>,
    /// The width of the lane tests (`simd`); never a width the CPU lacks.
    pub(crate) lanes: Lanes,
}

/// Scratch state that owns its records: what a host thread uses.
pub type Scratch = ScratchView<'static>;

impl<'b> ScratchView<'b> {
    /// Empty scratch state; it sizes itself to a grid on first use (and
    /// again whenever it is used with a grid of another size).
    pub fn new() -> ScratchView<'b> {
        ScratchView::default()
    }

    /// Scratch state whose triangle records are `records` (one per
    /// triangle of the grids it will trace: [`crate::GridView::triangles`]):
    /// tracing a grid of triangles then allocates nothing. With fewer
    /// records than triangles, the triangles beyond the buffer's end lose
    /// their ray signature (each of their repeated checks is a test again:
    /// slower, the same hits). Polygons' records are allocated as
    /// [`Scratch::new`] allocates them.
    pub fn with_buffer(records: &'b mut [SignatureRecord]) -> ScratchView<'b> {
        ScratchView {
            triangles: Mailbox::borrowing(records),
            polygons: Mailbox::default(),
            stats: Stats::default(),
            packet: None,
            lanes: Lanes::preferred(),
        }
    }

    /// The width of the lane tests this scratch's packet queries use: from
    /// [`Lanes::preferred`] when it was made, or [`ScratchView::set_lanes`].
    pub fn lanes(&self) -> Lanes {
        self.lanes
    }

    /// Makes the packet queries traced with this scratch use lane tests of
    /// this width; false, and nothing changes, if the CPU cannot run it. Every
    /// width gives the same answers, bit for bit (`simd`): this changes
    /// only the speed, e.g. to compare the widths in one process.
    pub fn set_lanes(&mut self, lanes: Lanes) -> bool {
        let ok = lanes.is_supported();
        if ok {
            self.lanes = lanes;
        }
        ok
    }

    /// Gives the next ray its signature.
    #[inline]
    pub(crate) fn begin_ray(&mut self, triangles: usize, polygons: usize) {
        self.triangles.begin_ray(triangles);
        self.polygons.begin_ray(polygons);
    }

    /// The operation counts of all rays traced with this scratch by the
    /// `*_counted` queries so far.
    #[cfg(feature = "stats")]
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Sets the counts back to zero.
    #[cfg(feature = "stats")]
    pub fn reset_stats(&mut self) {
        self.stats = Stats::default();
    }
}
