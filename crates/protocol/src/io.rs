//! What the ray and hit files have in common: fixed-size records and no
//! header, read and written whole, errors naming the file.

use std::path::Path;

use crate::ProtocolError;

/// The bytes of `path`.
pub(crate) fn read(path: &Path) -> Result<Vec<u8>, ProtocolError> {
    std::fs::read(path).map_err(|source| read_error(path, source))
}

/// The error for `path` that could not be read.
pub(crate) fn read_error(path: &Path, source: std::io::Error) -> ProtocolError {
    ProtocolError::Read {
        file: path.to_path_buf(),
        source,
    }
}

/// Writes `bytes` to `path`.
pub(crate) fn write(path: &Path, bytes: &[u8]) -> Result<(), ProtocolError> {
    std::fs::write(path, bytes).map_err(|source| ProtocolError::Write {
        file: path.to_path_buf(),
        source,
    })
}

/// `bytes` split into records of `record_bytes`, or an error naming `file`
/// when its length is not a whole number of them.
pub(crate) fn records<'a>(
    bytes: &'a [u8],
    record_bytes: usize,
    what: &'static str,
    file: &Path,
) -> Result<std::slice::ChunksExact<'a, u8>, ProtocolError> {
    if bytes.len().is_multiple_of(record_bytes) {
        Ok(bytes.chunks_exact(record_bytes))
    } else {
        Err(ProtocolError::Length {
            file: file.to_path_buf(),
            bytes: bytes.len(),
            record_bytes,
            what,
        })
    }
}
