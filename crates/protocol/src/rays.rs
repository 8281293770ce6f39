//! Ray files (`*.rays`, `shared/bench/PROTOCOL.md`): little-endian, no
//! header, 32 bytes per ray — origin x, y, z, tmin, direction x, y, z,
//! tmax, each an f32.
//!
//! Invariant: a file is read whole or not at all, and every ray read is a
//! valid [`Ray`] (grid-core's checks), so a tracer never meets a NaN.

use std::path::Path;

use glam::Vec3;
use grid_core::Ray;

use crate::{ProtocolError, io};

/// Bytes per ray record.
pub const RAY_BYTES: usize = 32;

/// The rays of a ray file's bytes; `file` names it in errors. A length
/// that is not a whole number of records, or a record that is not a valid
/// ray, is an error naming the file (and the ray's index).
pub fn rays_from_bytes(bytes: &[u8], file: &Path) -> Result<Vec<Ray>, ProtocolError> {
    io::records(bytes, RAY_BYTES, "rays", file)?
        .enumerate()
        .map(|(index, r)| {
            let f =
                |k: usize| f32::from_le_bytes([r[4 * k], r[4 * k + 1], r[4 * k + 2], r[4 * k + 3]]);
            let origin = Vec3::new(f(0), f(1), f(2));
            let direction = Vec3::new(f(4), f(5), f(6));
            Ray::new(origin, direction, f(3), f(7)).map_err(|source| ProtocolError::BadRay {
                file: file.to_path_buf(),
                index,
                source,
            })
        })
        .collect()
}

/// The bytes of a ray file holding `rays`, in order.
pub fn rays_to_bytes(rays: &[Ray]) -> Vec<u8> {
    let mut out = Vec::with_capacity(rays.len() * RAY_BYTES);
    for ray in rays {
        let (o, d) = (ray.origin(), ray.direction());
        for x in [o.x, o.y, o.z, ray.tmin(), d.x, d.y, d.z, ray.tmax()] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    out
}

/// Reads a ray file (see [`rays_from_bytes`]).
pub fn read_rays(path: &Path) -> Result<Vec<Ray>, ProtocolError> {
    let bytes = io::read(path)?;
    rays_from_bytes(&bytes, path)
}

/// Writes `rays` as a ray file.
pub fn write_rays(path: &Path, rays: &[Ray]) -> Result<(), ProtocolError> {
    io::write(path, &rays_to_bytes(rays))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SplitMix64;

    fn random_rays(count: usize) -> Vec<Ray> {
        let mut rng = SplitMix64::new(5);
        (0..count)
            .map(|i| {
                let o = Vec3::new(
                    rng.range(-1e3, 1e3) as f32,
                    rng.range(-1.0, 1.0) as f32,
                    rng.range(-1e-3, 1e-3) as f32,
                );
                let tmax = if i % 2 == 0 { f32::INFINITY } else { 7.5 };
                Ray::new(o, rng.unit_vector() * 3.0, 1e-4, tmax).unwrap()
            })
            .collect()
    }

    #[test]
    fn round_trip_is_exact() {
        let rays = random_rays(100);
        let bytes = rays_to_bytes(&rays);
        assert_eq!(bytes.len(), 100 * RAY_BYTES);
        assert_eq!(rays_from_bytes(&bytes, Path::new("r.rays")).unwrap(), rays);
        assert!(
            rays_from_bytes(&[], Path::new("empty.rays"))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn layout_is_the_protocols() {
        let ray = Ray::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(5.0, 6.0, 7.0), 4.0, 8.0).unwrap();
        let bytes = rays_to_bytes(&[ray]);
        let floats: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(floats, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    }

    #[test]
    fn a_partial_record_is_an_error_naming_the_file_and_length() {
        let bytes = rays_to_bytes(&random_rays(2));
        for len in [1, 31, 33, 63] {
            let e = rays_from_bytes(&bytes[..len], Path::new("short.rays")).unwrap_err();
            assert!(matches!(e, ProtocolError::Length { bytes, .. } if bytes == len));
            assert_eq!(
                e.to_string(),
                format!("short.rays: {len} bytes is not a whole number of 32-byte rays")
            );
        }
    }

    #[test]
    fn a_non_finite_or_zero_ray_is_an_error_naming_its_index() {
        let good = rays_to_bytes(&random_rays(3));
        // Field k of ray 1, as a float offset into its record.
        for (k, bad) in [
            (0, f32::NAN),
            (2, f32::INFINITY),
            (5, f32::NEG_INFINITY),
            (3, f32::NAN),
            (7, f32::NAN),
        ] {
            let mut bytes = good.clone();
            let at = RAY_BYTES + 4 * k;
            bytes[at..at + 4].copy_from_slice(&bad.to_le_bytes());
            let e = rays_from_bytes(&bytes, Path::new("bad.rays")).unwrap_err();
            assert!(
                matches!(e, ProtocolError::BadRay { index: 1, .. }),
                "field {k}: {e:?}"
            );
            assert_eq!(e.to_string(), "bad.rays: ray 1");
        }
        let mut bytes = good.clone();
        bytes[2 * RAY_BYTES + 16..2 * RAY_BYTES + 28].fill(0);
        let e = rays_from_bytes(&bytes, Path::new("zero.rays")).unwrap_err();
        assert!(matches!(
            e,
            ProtocolError::BadRay {
                index: 2,
                source: grid_core::GridError::BadDirection { .. },
                ..
            }
        ));
    }

    #[test]
    fn files_round_trip_and_a_missing_file_is_named() {
        let dir = std::env::temp_dir().join(format!("protocol-rays-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.rays");
        let rays = random_rays(10);
        write_rays(&path, &rays).unwrap();
        assert_eq!(read_rays(&path).unwrap(), rays);
        let missing = dir.join("missing.rays");
        let e = read_rays(&missing).unwrap_err();
        assert_eq!(e.to_string(), format!("cannot read {}", missing.display()));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
