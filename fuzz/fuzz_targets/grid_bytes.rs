//! Fuzzes grid deserialisation (`grid_core::Grid::from_bytes`, through
//! `from_bytes_with_limit` so that a header asking for a huge grid is
//! refused inside the fuzzer's memory).
//!
//! Input: byte 0 is a flag; the rest is the grid's bytes. If the flag is odd
//! the last 8 bytes are overwritten with the correct checksum first, so the
//! fuzzer reaches the checks behind the checksum instead of being stopped by
//! it at every mutation. The properties: no panic or hang; a grid that loads
//! serialises back to exactly the same bytes (a version 2 or 3 grid: to
//! bytes that load as the same grid); and if it also passes `validate`, every ray
//! agrees with brute force over its triangles. The same bytes read in
//! place (`GridView::in_place`, from an aligned copy) must be accepted
//! exactly when `from_bytes` accepts them (unless the grid has polygons or
//! is version 2, which the view refuses, or is over the fuzzer's memory
//! limit, which only `from_bytes` has), and then trace every ray as the
//! loaded grid does and write the same bytes back.

#![no_main]

use grid_core::{Grid, GridError, GridView, Ray, Scratch, intersect_triangle};
use libfuzzer_sys::fuzz_target;

/// What a fuzzed grid may allocate: enough for every seed, small enough that
/// `validate` (which visits every voxel) stays fast.
const LIMIT: u64 = 1 << 20;

/// FNV-1a 64, as the format defines its checksum.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fuzz_target!(|data: &[u8]| {
    let Some((&flag, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if flag & 1 == 1 && bytes.len() >= 8 {
        let body = bytes.len() - 8;
        let sum = fnv1a(&bytes[..body]);
        bytes[body..].copy_from_slice(&sum.to_le_bytes());
    }
    // An aligned copy for the in-place reader (a grid's length is a
    // multiple of 4; other lengths are refused before alignment matters).
    let mut words = vec![0u32; bytes.len().div_ceil(4)];
    let aligned = &mut bytemuck::cast_slice_mut::<u32, u8>(&mut words)[..bytes.len()];
    aligned.copy_from_slice(&bytes);
    let view = GridView::in_place(aligned);
    let loaded = Grid::from_bytes_with_limit(&bytes, LIMIT);
    let version_2 = bytes.get(8..12) == Some(&2u32.to_le_bytes()[..]);
    match (&loaded, &view) {
        (Ok(g), Err(e)) => assert!(
            version_2 || !g.polygons().is_empty(),
            "from_bytes accepts what in_place refuses: {e}"
        ),
        (Err(GridError::OverBudget { .. }), _) | (Err(_), Err(_)) | (Ok(_), Ok(_)) => {}
        (Err(e), Ok(_)) => panic!("in_place accepts what from_bytes refuses: {e}"),
    }
    // Version 3 is version 4 without the child section: such a grid is
    // written back as version 4.
    let version_3 = bytes.get(8..12) == Some(&3u32.to_le_bytes()[..]);
    if let Ok(view) = &view {
        match &loaded {
            Ok(g) if version_3 => assert_eq!(view.to_bytes(), g.to_bytes()),
            _ => assert_eq!(
                view.to_bytes(),
                bytes,
                "a view must serialise back to its bytes"
            ),
        }
    }
    let Ok(grid) = loaded else {
        return;
    };
    if version_2 || version_3 {
        // Version 3 adds the tables, which count against the limit: the
        // rewritten bytes may need more than LIMIT, never more than that.
        // A version 3 grid is rewritten as version 4.
        let again = Grid::from_bytes(&grid.to_bytes()).expect("rewritten bytes load");
        assert_eq!(again.to_bytes(), grid.to_bytes());
    } else {
        assert_eq!(
            grid.to_bytes(),
            bytes,
            "a loaded grid must serialise back to its bytes"
        );
    }
    // Brute force over the grid's own triangles is the reference for every
    // valid grid: loading refuses primitives outside the (closed) box, so
    // the grid must find every hit its triangle test finds (issue 19).
    let b = grid.spec().bounds();
    let compare = grid.polygons().is_empty() && grid.validate().is_ok();

    // Rays between the box's corners, its centre and the triangles' vertices.
    let mut points = vec![b.min(), b.max(), (b.min() + b.max()) * 0.5];
    points.extend(grid.triangles().iter().take(8).flatten().copied());
    let mut scratch = Scratch::new();
    for &o in &points {
        for &p in &points {
            let Ok(ray) = Ray::from_origin(o - (p - o), p - o) else {
                continue;
            };
            let hit = grid.closest_hit(&ray, &mut scratch);
            let any = grid.any_hit(&ray, &mut scratch);
            if let Ok(view) = &view {
                assert_eq!(
                    view.closest_hit(&ray, &mut scratch),
                    hit,
                    "view's closest hit of {ray:?}"
                );
                assert_eq!(
                    view.any_hit(&ray, &mut scratch),
                    any,
                    "view's any hit of {ray:?}"
                );
            }
            if compare {
                let brute = grid
                    .triangles()
                    .iter()
                    .filter_map(|t| intersect_triangle(&ray, t))
                    .map(|h| h.t)
                    .min_by(f32::total_cmp);
                assert_eq!(hit.map(|h| h.t), brute, "closest hit of {ray:?}");
                assert_eq!(any, brute.is_some(), "any hit of {ray:?}");
            }
        }
    }
});
