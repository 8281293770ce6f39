//! Why a ray file or a hit file could not be read or written.
//!
//! Invariant: every error names the file, and a bad record its 0-based
//! index in the file, so that a user can find it with `xxd -s`. `Display`
//! is one line and does not repeat the `source()` (the operating system's
//! or grid-core's reason), which a chain-walking reporter such as anyhow's
//! `{:#}` prints after it.

use std::path::PathBuf;

/// An error reading or writing a file of `shared/bench/PROTOCOL.md`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProtocolError {
    /// The file could not be read.
    #[error("cannot read {}", file.display())]
    Read {
        /// The file as the caller named it.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("cannot write {}", file.display())]
    Write {
        /// The file as the caller named it.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file's length is not a whole number of records.
    #[error("{}: {bytes} bytes is not a whole number of {record_bytes}-byte {what}", file.display())]
    Length {
        /// The file.
        file: PathBuf,
        /// Its length in bytes.
        bytes: usize,
        /// The size of one record.
        record_bytes: usize,
        /// What the records are ("rays" or "hits").
        what: &'static str,
    },
    /// A ray record is not a valid ray: a non-finite origin, a zero,
    /// subnormal or non-finite direction, or a NaN interval bound.
    #[error("{}: ray {index}", file.display())]
    BadRay {
        /// The ray file.
        file: PathBuf,
        /// The 0-based index of the ray in the file.
        index: usize,
        /// What grid-core found wrong with it.
        source: grid_core::GridError,
    },
}
