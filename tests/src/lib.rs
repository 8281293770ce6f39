//! Integration tests for gridtrace live in `tests/`; this library holds the
//! helpers they share (reading the shared ray sets, brute-force references).
