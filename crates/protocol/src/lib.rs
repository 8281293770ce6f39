//! # protocol
//!
//! The benchmark protocol of `shared/bench/PROTOCOL.md`, in one place for
//! the command line, the tests, the benches and the analysis.
//!
//! ```
//! use protocol::SplitMix64;
//!
//! let mut a = SplitMix64::new(7);
//! let mut b = SplitMix64::new(7);
//! assert_eq!(a.next_u64(), b.next_u64());
//! assert!((0.0..1.0).contains(&a.next_f64()));
//! ```

mod rng;

pub use rng::SplitMix64;
