//! Hit files (`*.hits`, `shared/bench/PROTOCOL.md`): little-endian, no
//! header, 8 bytes per ray in ray order — the triangle number of the
//! closest hit (0xFFFFFFFF for a miss) as a u32, and its t as an f32
//! (+inf for a miss) — and the protocol's rule for when two tracers'
//! answers agree.

use std::path::Path;

use crate::{ProtocolError, io};

/// Bytes per hit record.
pub const HIT_BYTES: usize = 8;

/// One record of a hit file. Every value is a record the format can hold
/// (a NaN t simply agrees with nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HitRecord {
    /// The triangle number in the OBJ file's order (PROTOCOL.md, "Scene"),
    /// or [`HitRecord::MISS_TRIANGLE`].
    pub triangle: u32,
    /// The hit's t, in units of the ray's direction; +inf for a miss.
    pub t: f32,
}

impl HitRecord {
    /// The triangle number of a miss.
    pub const MISS_TRIANGLE: u32 = u32::MAX;

    /// A miss.
    pub const MISS: HitRecord = HitRecord {
        triangle: HitRecord::MISS_TRIANGLE,
        t: f32::INFINITY,
    };

    /// The record of an occlusion (any-hit) query that found something:
    /// which triangle it met, and where, are unspecified there, so both
    /// are 0.
    pub const OCCLUDED: HitRecord = HitRecord {
        triangle: 0,
        t: 0.0,
    };

    /// A hit on `triangle` at `t`.
    pub fn hit(triangle: u32, t: f32) -> HitRecord {
        HitRecord { triangle, t }
    }

    /// The ray hit nothing.
    pub fn is_miss(&self) -> bool {
        self.triangle == HitRecord::MISS_TRIANGLE
    }
}

/// The records of a hit file's bytes; `file` names it in errors.
pub fn hits_from_bytes(bytes: &[u8], file: &Path) -> Result<Vec<HitRecord>, ProtocolError> {
    Ok(io::records(bytes, HIT_BYTES, "hits", file)?
        .map(|r| HitRecord {
            triangle: u32::from_le_bytes([r[0], r[1], r[2], r[3]]),
            t: f32::from_le_bytes([r[4], r[5], r[6], r[7]]),
        })
        .collect())
}

/// The bytes of a hit file holding `hits`, in order.
pub fn hits_to_bytes(hits: &[HitRecord]) -> Vec<u8> {
    let mut out = Vec::with_capacity(hits.len() * HIT_BYTES);
    for h in hits {
        out.extend_from_slice(&h.triangle.to_le_bytes());
        out.extend_from_slice(&h.t.to_le_bytes());
    }
    out
}

/// Reads a hit file (see [`hits_from_bytes`]).
pub fn read_hits(path: &Path) -> Result<Vec<HitRecord>, ProtocolError> {
    let bytes = io::read(path)?;
    hits_from_bytes(&bytes, path)
}

/// Reads a hit file that answers `rays` rays: one with another number of
/// records is an error naming the file and both counts (a tracer that
/// stopped early, or was given another ray file).
pub fn read_hits_for(path: &Path, rays: usize) -> Result<Vec<HitRecord>, ProtocolError> {
    let hits = read_hits(path)?;
    if hits.len() == rays {
        Ok(hits)
    } else {
        Err(ProtocolError::Count {
            file: path.to_path_buf(),
            records: hits.len(),
            expected: rays,
            what: "hits",
        })
    }
}

/// Writes `hits` as a hit file.
pub fn write_hits(path: &Path, hits: &[HitRecord]) -> Result<(), ProtocolError> {
    io::write(path, &hits_to_bytes(hits))
}

/// Relative tolerance of the agreement rule on t.
pub const T_TOLERANCE: f32 = 1e-4;

/// Share of a ray set's rays that must agree for it to count as traced
/// correctly.
pub const REQUIRED_AGREEMENT: f64 = 0.9999;

/// The protocol's rule for two hits of one ray on t alone:
/// |t_a − t_b| ≤ 1e-4 · max(1, |t_a|).
pub fn t_agrees(t_a: f32, t_b: f32) -> bool {
    (t_a - t_b).abs() <= T_TOLERANCE * t_a.abs().max(1.0)
}

/// The protocol's agreement rule for one ray: both miss, or both hit at
/// agreeing t ([`t_agrees`]). The triangle numbers may differ: two
/// triangles are hit at the same t on a shared edge or coincident faces.
pub fn agree(a: HitRecord, b: HitRecord) -> bool {
    match (a.is_miss(), b.is_miss()) {
        (true, true) => true,
        (false, false) => t_agrees(a.t, b.t),
        _ => false,
    }
}

/// How many rays of a set agree between two tracers' hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Agreement {
    /// Rays that agree by [`agree`].
    pub agreeing: usize,
    /// Rays compared.
    pub rays: usize,
}

impl Agreement {
    /// Compares two hit lists ray by ray (up to the shorter one's length;
    /// a caller that needs them equally long checks that first).
    pub fn of(a: &[HitRecord], b: &[HitRecord]) -> Agreement {
        Agreement {
            agreeing: a.iter().zip(b).filter(|(a, b)| agree(**a, **b)).count(),
            rays: a.len().min(b.len()),
        }
    }

    /// The share of agreeing rays (1 for an empty set).
    pub fn share(&self) -> f64 {
        if self.rays == 0 {
            1.0
        } else {
            self.agreeing as f64 / self.rays as f64
        }
    }

    /// The set counts as traced correctly: at least
    /// [`REQUIRED_AGREEMENT`] of its rays agree.
    pub fn is_correct(&self) -> bool {
        self.share() >= REQUIRED_AGREEMENT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let hits = vec![
            HitRecord::hit(0, 0.5),
            HitRecord::MISS,
            HitRecord::OCCLUDED,
            HitRecord::hit(871_413, 1e30),
        ];
        let bytes = hits_to_bytes(&hits);
        assert_eq!(bytes.len(), 4 * HIT_BYTES);
        assert_eq!(&bytes[8..16], &[0xFF, 0xFF, 0xFF, 0xFF, 0, 0, 0x80, 0x7F]);
        assert_eq!(hits_from_bytes(&bytes, Path::new("h.hits")).unwrap(), hits);
        let dir = std::env::temp_dir().join(format!("protocol-hits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("h.hits");
        write_hits(&path, &hits).unwrap();
        assert_eq!(read_hits(&path).unwrap(), hits);
        assert_eq!(read_hits_for(&path, 4).unwrap(), hits);
        let e = read_hits_for(&path, 5).unwrap_err();
        assert!(matches!(
            e,
            ProtocolError::Count {
                records: 4,
                expected: 5,
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            format!("{}: 4 hits, expected 5 (one per ray)", path.display())
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_partial_record_is_an_error_naming_the_file_and_length() {
        for len in [1, 7, 9, 15] {
            let e = hits_from_bytes(&vec![0; len], Path::new("short.hits")).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("short.hits: {len} bytes is not a whole number of 8-byte hits")
            );
        }
    }

    #[test]
    fn agreement_rule() {
        let hit = HitRecord::hit;
        assert!(agree(HitRecord::MISS, HitRecord::MISS));
        assert!(!agree(HitRecord::MISS, hit(0, 1.0)));
        assert!(!agree(hit(0, 1.0), HitRecord::MISS));
        // The triangle may differ; t within 1e-4 · max(1, |t_a|).
        assert!(agree(hit(3, 1.0), hit(4, 1.0 + 0.9e-4)));
        assert!(!agree(hit(3, 1.0), hit(3, 1.0 + 1.1e-4)));
        assert!(agree(hit(3, 0.01), hit(3, 0.01 + 0.9e-4)));
        assert!(agree(hit(3, 1000.0), hit(3, 1000.09)));
        assert!(!agree(hit(3, 1000.0), hit(3, 1000.11)));
        assert!(!agree(hit(3, f32::NAN), hit(3, f32::NAN)));
        let a = [hit(0, 1.0), HitRecord::MISS, hit(1, 2.0)];
        let b = [hit(0, 1.0), HitRecord::MISS, HitRecord::MISS];
        let agreement = Agreement::of(&a, &b);
        assert_eq!(
            agreement,
            Agreement {
                agreeing: 2,
                rays: 3
            }
        );
        assert!(!agreement.is_correct());
        assert!(Agreement::of(&a, &a).is_correct());
    }
}
