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

/// What a test grid is: its structure and layout, and whether (nested)
/// child grids are forced on every top voxel of more than two triangles.
type Kind = (Structure, Layout, bool);

fn build(tris: Vec<[Vec3; 3]>, res: [u32; 3], (structure, layout, children): Kind) -> Grid {
    let bounds = grid_bounds(&tris, &[]).expect("a non-empty scene has a box");
    let spec = GridSpec::new(bounds, res).expect("spec");
    let defaults = BuildOptions::default();
    let options = BuildOptions {
        structure,
        layout,
        nested: grid_build::NestedOptions {
            child_grids: children,
            child_list_length: if children {
                0.0
            } else {
                defaults.nested.child_list_length
            },
            child_min_primitives: if children {
                2
            } else {
                defaults.nested.child_min_primitives
            },
            ..defaults.nested
        },
        ..defaults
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

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just((Structure::Uniform, Layout::Hashed, false)),
        Just((Structure::Uniform, Layout::Dense, false)),
        Just((Structure::Nested, Layout::Dense, false)),
        Just((Structure::Nested, Layout::Dense, true)),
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
        kind in kind(),
        points in proptest::collection::vec((v3(), v3()), 48),
        short in 0usize..3,
    ) {
        let grid = build(tris, [res.0, res.1, res.2], kind);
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
        kind in kind(),
        flip in any::<prop::sample::Index>(), bit in 0u8..8,
        cut in any::<prop::sample::Index>(), cutting in any::<bool>(),
        points in proptest::collection::vec((v3(), v3()), 16),
    ) {
        let grid = build(tris, [res.0, res.1, res.2], kind);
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
    build(tris, [3, 2, 2], (structure, layout, false))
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

/// A nested grid with child grids (forced on every top voxel of more than
/// two triangles, so several levels deep) reads in place: the same bytes
/// back, the same counts, the same answers as the grid; and a child
/// record, a child's bit table or a child's top record changed (the
/// checksum made right again) is refused by both readers.
#[test]
fn child_grids_read_in_place() {
    // Small triangles crowded into one corner of a large box.
    let mut tris = vec![[
        Vec3::ZERO,
        Vec3::new(8.0, 0.0, 0.0),
        Vec3::new(0.0, 8.0, 8.0),
    ]];
    let mut rng = protocol::SplitMix64::new(7);
    for _ in 0..300 {
        let c = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 0.5;
        let d = |r: &mut protocol::SplitMix64| {
            Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 0.05
        };
        tris.push([c, c + d(&mut rng), c + d(&mut rng)]);
    }
    let grid = build(tris, [2, 2, 2], (Structure::Nested, Layout::Dense, true));
    assert!(
        grid.child_grids() >= 2,
        "{} child grids",
        grid.child_grids()
    );
    let bytes = grid.to_bytes();
    let words = aligned(&bytes);
    let view = GridView::in_place(as_bytes(&words)).expect("a grid with children reads in place");
    assert_eq!(view.to_bytes(), bytes);
    assert_eq!(view.child_grids(), grid.child_grids());
    assert_eq!(view.references(), grid.references());
    view.validate().expect("the view passes validation");
    let mut rng = protocol::SplitMix64::new(11);
    let points: Vec<(Vec3, Vec3)> = (0..400)
        .map(|_| {
            let mut p = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            (p(), p() * 0.5)
        })
        .collect();
    same_answers(&grid, &view, &points, grid.triangles().len()).expect("same answers");
    // A word changed: every one of the last thousand before the checksum
    // (the child section: counts, records, bit tables, top records, and
    // the top level's tables before it) and every seventh elsewhere. Both
    // readers refuse it, or both accept it and trace alike.
    let body = bytes.len() - 8;
    let tail = body.saturating_sub(4000);
    let positions = (0..tail).step_by(28).chain((tail..body).step_by(4));
    let mut refused = 0;
    for at in positions {
        let mut bad = bytes.clone();
        bad[at] ^= 0x11;
        fix_checksum(&mut bad);
        let words = aligned(&bad);
        match (Grid::from_bytes(&bad), GridView::in_place(as_bytes(&words))) {
            (Err(_), Err(_)) => refused += 1,
            (Ok(owned), Ok(view)) => same_answers(&owned, &view, &points, 0).expect("alike"),
            (o, v) => panic!(
                "byte {at}: from_bytes {:?} but in_place {:?}",
                o.err(),
                v.err()
            ),
        }
    }
    assert!(refused > 0);
}
