//! Why a ray file, a hit file or a scene's `meta.json` could not be read
//! or written.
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
    /// A hit file holds another number of records than the rays it
    /// answers.
    #[error("{}: {records} {what}, expected {expected} (one per ray)", file.display())]
    Count {
        /// The file.
        file: PathBuf,
        /// The records it holds.
        records: usize,
        /// The records expected.
        expected: usize,
        /// What the records are ("hits").
        what: &'static str,
    },
    /// A `meta.json` is not JSON.
    #[error("{}: not JSON", file.display())]
    Json {
        /// The file.
        file: PathBuf,
        /// Where and why the JSON parser stopped.
        source: serde_json::Error,
    },
    /// A field of a `meta.json` is missing or not what the layout says.
    #[error("{}: {field}: {reason}", file.display())]
    Field {
        /// The file.
        file: PathBuf,
        /// The field, as a dotted path (`camera.eye`).
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
}
