//! A baked grid read in place (`GridView::in_place`, issue 16): it answers
//! every ray as the grid `Grid::from_bytes` loads from the same bytes, with
//! the scratch's records owned or in a caller's buffer; the bytes it
//! accepts are exactly those `from_bytes` accepts (for grids of triangles),
//! and misaligned bytes, polygons and version 2 bytes get errors that say
//! what to do.

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{
    Grid, GridError, GridSpec, GridView, Layout, Polygon, Ray, Scratch, ScratchView,
    SignatureRecord, Structure,
};
use proptest::prelude::*;

/// The bytes copied into 4-byte words, so that they start aligned whatever
/// the allocator does (every grid's length is a multiple of 4).
fn aligned(bytes: &[u8]) -> Vec<u32> {
    assert_eq!(bytes.len() % 4, 0);
    bytes
        .chunks_exact(4)
        .map(|w| u32::from_ne_bytes([w[0], w[1], w[2], w[3]]))
        .collect()
}

/// The words' bytes in memory order.
fn as_bytes(words: &[u32]) -> &[u8] {
    bytemuck::cast_slice(words)
}

/// FNV-1a 64, the format's checksum.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn fix_checksum(bytes: &mut [u8]) {
    if bytes.len() >= 8 {
        let body = bytes.len() - 8;
        let sum = fnv1a(&bytes[..body]);
        bytes[body..].copy_from_slice(&sum.to_le_bytes());
    }
}

fn build(tris: Vec<[Vec3; 3]>, res: [u32; 3], structure: Structure, layout: Layout) -> Grid {
    let bounds = grid_bounds(&tris, &[]).expect("a non-empty scene has a box");
    let spec = GridSpec::new(bounds, res).expect("spec");
    let options = BuildOptions {
        structure,
        layout,
        ..BuildOptions::default()
    };
    build_grid(tris, vec![], spec, &options).expect("build")
}

fn v3() -> impl Strategy<Value = Vec3> {
    (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn triangles() -> impl Strategy<Value = Vec<[Vec3; 3]>> {
    proptest::collection::vec(
        (v3(), v3(), v3(), 0.02f32..0.5).prop_map(|(c, a, b, s)| {
            [
                c,
                c + (a - Vec3::splat(0.5)) * s,
                c + (b - Vec3::splat(0.5)) * s,
            ]
        }),
        1..60,
    )
}

fn kind() -> impl Strategy<Value = (Structure, Layout)> {
    prop_oneof![
        Just((Structure::Uniform, Layout::Hashed)),
        Just((Structure::Uniform, Layout::Dense)),
        Just((Structure::Nested, Layout::Dense)),
    ]
}

/// Rays from outside and inside the unit cube towards random points.
fn rays(points: &[(Vec3, Vec3)]) -> impl Iterator<Item = Ray> + '_ {
    points.iter().filter_map(|&(o, p)| {
        let o = o * 3.0 - Vec3::splat(1.0);
        Ray::from_origin(o, p - o).ok()
    })
}

/// Every ray gets the same answer from both grids, with owned records and
/// with a buffer of `records` records.
fn same_answers(
    owned: &Grid,
    view: &GridView<'_>,
    points: &[(Vec3, Vec3)],
    records: usize,
) -> Result<(), TestCaseError> {
    let mut s = Scratch::new();
    let mut mine = Scratch::new();
    let mut buffer = vec![SignatureRecord::EMPTY; records];
    let mut lent = ScratchView::with_buffer(&mut buffer);
    for ray in rays(points) {
        let want = owned.closest_hit(&ray, &mut s);
        prop_assert_eq!(view.closest_hit(&ray, &mut mine), want, "{:?}", ray);
        prop_assert_eq!(view.closest_hit(&ray, &mut lent), want, "{:?}", ray);
        let any = owned.any_hit(&ray, &mut s);
        prop_assert_eq!(view.any_hit(&ray, &mut mine), any);
        prop_assert_eq!(view.any_hit(&ray, &mut lent), any);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The view of a grid's bytes traces as the grid does (both
    /// structures, both layouts), writes the same bytes back, and reports
    /// the same counts.
    #[test]
    fn a_view_answers_as_the_grid(
        tris in triangles(),
        res in (1u32..10, 1u32..10, 1u32..10),
        (structure, layout) in kind(),
        points in proptest::collection::vec((v3(), v3()), 48),
        short in 0usize..3,
    ) {
        let grid = build(tris, [res.0, res.1, res.2], structure, layout);
        let words = aligned(&grid.to_bytes());
        let bytes = as_bytes(&words);
        let view = GridView::in_place(bytes).expect("a baked grid reads in place");
        prop_assert_eq!(view.to_bytes(), bytes);
        prop_assert_eq!(view.structure(), grid.structure());
        prop_assert_eq!(view.references(), grid.references());
        prop_assert_eq!(view.listed_voxels(), grid.listed_voxels());
        view.validate().expect("the view passes validation");
        // A buffer with a record per triangle, or fewer (those beyond
        // lose their signature, not their hits).
        let records = grid.triangles().len() >> short;
        same_answers(&grid, &view, &points, records)?;
    }

    /// A corrupted grid (a bit flipped or the bytes cut, the checksum made
    /// right again) is refused by the view exactly when `from_bytes`
    /// refuses it, and traces as it does when accepted.
    #[test]
    fn malformed_bytes_are_refused_alike(
        tris in triangles(),
        res in (1u32..6, 1u32..6, 1u32..6),
        (structure, layout) in kind(),
        flip in any::<prop::sample::Index>(), bit in 0u8..8,
        cut in any::<prop::sample::Index>(), cutting in any::<bool>(),
        points in proptest::collection::vec((v3(), v3()), 16),
    ) {
        let grid = build(tris, [res.0, res.1, res.2], structure, layout);
        let mut bytes = grid.to_bytes();
        if cutting {
            // Whole words, so that the view sees the cut and not the
            // alignment.
            let keep = cut.index(bytes.len() / 4) * 4;
            bytes.truncate(keep);
        } else {
            let at = flip.index(bytes.len() - 8);
            bytes[at] ^= 1 << bit;
        }
        fix_checksum(&mut bytes);
        let words = aligned(&bytes);
        let owned = Grid::from_bytes(&bytes);
        let view = GridView::in_place(as_bytes(&words));
        match (&owned, &view) {
            (Ok(owned), Ok(view)) => same_answers(owned, view, &points, 0)?,
            (Err(_), Err(_)) => {}
            (o, v) => prop_assert!(false, "from_bytes {:?} but in_place {:?}", o.as_ref().err(), v.as_ref().err()),
        }
    }
}

fn cube_grid(structure: Structure, layout: Layout) -> Grid {
    let tris = vec![
        [Vec3::ZERO, Vec3::X, Vec3::Y],
        [Vec3::Z, Vec3::X + Vec3::Z, Vec3::ONE],
    ];
    build(tris, [3, 2, 2], structure, layout)
}

fn message(e: GridError) -> String {
    e.to_string()
}

#[test]
fn misaligned_bytes_are_refused_with_a_reason() {
    let grid = cube_grid(Structure::Uniform, Layout::Hashed);
    let bytes = grid.to_bytes();
    let mut words = vec![0u32; bytes.len() / 4 + 1];
    let buffer: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
    buffer[1..1 + bytes.len()].copy_from_slice(&bytes);
    let at_one = &buffer[1..1 + bytes.len()];
    let err = GridView::in_place(at_one)
        .map(|_| ())
        .expect_err("misaligned");
    assert!(message(err).contains("aligned"));
}

#[test]
fn polygons_and_version_2_are_refused_with_a_reason() {
    let square = Polygon::new(
        0,
        vec![
            Vec3::new(0.0, 0.0, 0.5),
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::new(1.0, 1.0, 0.5),
            Vec3::new(0.0, 1.0, 0.5),
        ],
    )
    .expect("a square");
    let bounds = grid_bounds(&[], std::slice::from_ref(&square)).expect("box");
    let spec = GridSpec::new(bounds, [2, 2, 2]).expect("spec");
    let grid = build_grid(vec![], vec![square], spec, &BuildOptions::default()).expect("build");
    let words = aligned(&grid.to_bytes());
    let err = GridView::in_place(as_bytes(&words))
        .map(|_| ())
        .expect_err("polygons");
    assert!(message(err).contains("polygons"));
    Grid::from_bytes(as_bytes(&words)).expect("the owned reader takes polygons");

    // Version 2: the same grid of triangles without the tables.
    let grid = cube_grid(Structure::Uniform, Layout::Hashed);
    let v3 = grid.to_bytes();
    let voxels = 3 * 2 * 2usize;
    let slots = (2 * grid.occupied_voxels()).next_power_of_two().max(2);
    let tables = 4 * (voxels.div_ceil(32) + 2 * slots);
    let mut v2 = v3[..v3.len() - 8 - tables].to_vec();
    v2[8..12].copy_from_slice(&2u32.to_le_bytes());
    v2.extend_from_slice(&[0; 8]);
    fix_checksum(&mut v2);
    let words = aligned(&v2);
    let err = GridView::in_place(as_bytes(&words))
        .map(|_| ())
        .expect_err("v2");
    assert!(message(err).contains("bake the grid again"));
    let old = Grid::from_bytes(&v2).expect("from_bytes reads version 2");
    assert_eq!(old.to_bytes(), v3);
}
