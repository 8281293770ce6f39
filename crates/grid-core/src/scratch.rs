//! Per-thread scratch state for tracing: the ray-signature records of every
//! object (paper §II, "Intersection calculations") and the counters.
//!
//! A grid is immutable while it is traced; everything a ray writes lives
//! here, owned by the caller. One `Scratch` per thread lets any number of
//! threads trace one grid at once without locks.

use crate::mailbox::Mailbox;
use crate::polygon::PlaneHit;
use crate::stats::Stats;

/// Mailboxes and counters for one tracing thread. Reuse it for every ray of
/// that thread: the records are never cleared between rays.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub(crate) triangles: Mailbox<()>,
    pub(crate) polygons: Mailbox<Option<PlaneHit>>,
    pub(crate) stats: Stats,
}

impl Scratch {
    /// Empty scratch state; it sizes itself to a grid on first use (and
    /// again whenever it is used with a grid of another size).
    pub fn new() -> Scratch {
        Scratch::default()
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
