//! The benchmark protocol's files and agreement rule
//! (`../shared/bench/PROTOCOL.md`), as far as this bench needs them: it
//! writes its ray sets as ray files for Embree's script, reads Embree's hit
//! files back and compares hits by the protocol's rule.
//!
//! Kept in this one module, with nothing else of the bench in it, so that
//! the `protocol` crate (which is to own the ray and hit formats and the
//! rule) can replace it by a `use`.

use std::io::{BufWriter, Write as _};
use std::path::Path;

use anyhow::{Context, Result, bail};
use grid_core::Ray;

/// The miss of a hit file: no triangle, t = +inf.
pub const MISS: (u32, f32) = (u32::MAX, f32::INFINITY);
/// Bytes of one hit record: triangle (u32), t (f32).
const HIT_BYTES: usize = 8;
/// The protocol's tolerance on t, relative to max(1, |t|).
const T_TOLERANCE: f32 = 1e-4;

/// Writes `rays` as a protocol ray file.
pub fn write_rays(path: &Path, rays: &[Ray]) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = BufWriter::new(file);
    for r in rays {
        let (o, d) = (r.origin(), r.direction());
        let record = [o.x, o.y, o.z, r.tmin(), d.x, d.y, d.z, r.tmax()];
        for v in record {
            out.write_all(&v.to_le_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    out.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// The hits of a protocol hit file, which must hold `expected` records.
pub fn read_hits(path: &Path, expected: usize) -> Result<Vec<(u32, f32)>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if bytes.len() != expected * HIT_BYTES {
        bail!(
            "{}: {} bytes, expected {} hits of {HIT_BYTES} bytes ({} bytes)",
            path.display(),
            bytes.len(),
            expected,
            expected * HIT_BYTES
        );
    }
    Ok(bytes
        .chunks_exact(HIT_BYTES)
        .map(|c| {
            let word = |i: usize| [c[i], c[i + 1], c[i + 2], c[i + 3]];
            (u32::from_le_bytes(word(0)), f32::from_le_bytes(word(4)))
        })
        .collect())
}

/// Whether two hits agree: both miss, or both hit with t within the
/// protocol's tolerance (the triangles may differ where two are hit at the
/// same t).
pub fn agrees((ia, ta): (u32, f32), (ib, tb): (u32, f32)) -> bool {
    match (ia == MISS.0, ib == MISS.0) {
        (true, true) => true,
        (false, false) => (ta - tb).abs() <= T_TOLERANCE * ta.abs().max(1.0),
        _ => false,
    }
}

/// How many of `b`'s hits agree with `a`'s, and how many there are.
pub fn agreement(a: &[(u32, f32)], b: &[(u32, f32)]) -> (usize, usize) {
    let agree = a.iter().zip(b).filter(|(x, y)| agrees(**x, **y)).count();
    (agree, a.len())
}
