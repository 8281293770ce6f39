//! Watertightness: rays fired from inside a closed mesh straight at its
//! vertices and edge midpoints — exactly where two or more triangles meet —
//! never escape, at several grid resolutions; rays from outside aimed at the
//! same points always hit.

use std::collections::HashSet;

use glam::Vec3;
use grid_core::{GridSpec, Layout, Ray, Scratch};
use scene::{BuildOptions, build_grid, grid_bounds};

/// An icosahedron subdivided `levels` times, vertices on the unit sphere
/// (shared vertices are bit-identical, so the mesh is closed).
fn icosphere(levels: u32) -> Vec<[Vec3; 3]> {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let v = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .map(|p| Vec3::from_array(p).normalize());
    let f = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[Vec3; 3]> = f.iter().map(|t| t.map(|i: usize| v[i])).collect();
    for _ in 0..levels {
        tris = tris
            .iter()
            .flat_map(|&[a, b, c]| {
                // Midpoints are computed from the sorted pair so both
                // triangles sharing an edge get the same bits.
                let mid = |p: Vec3, q: Vec3| {
                    let (p, q) = if p.to_array() < q.to_array() {
                        (p, q)
                    } else {
                        (q, p)
                    };
                    (p + q).normalize()
                };
                let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    tris
}

/// Every vertex and every edge midpoint (computed in f32 as a ray target).
fn targets(tris: &[[Vec3; 3]]) -> Vec<Vec3> {
    let key = |v: Vec3| v.to_array().map(f32::to_bits);
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for t in tris {
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            for p in [a, (a + b) * 0.5] {
                if seen.insert(key(p)) {
                    out.push(p);
                }
            }
        }
    }
    out
}

#[test]
fn no_ray_escapes_a_closed_mesh() {
    let tris = icosphere(5);
    let points = targets(&tris);
    assert!(points.len() > 40_000, "{} targets", points.len());
    let bounds = grid_bounds(&tris, &[]).expect("bounds");
    let origins = [
        Vec3::ZERO,
        Vec3::new(0.31, -0.22, 0.17),
        Vec3::new(-0.5, 0.4, -0.3),
    ];
    let mut rays = 0usize;
    for (res, layout) in [
        (8u64, Layout::Hashed),
        (24_000, Layout::Dense),
        (400_000, Layout::Hashed),
    ] {
        let spec = GridSpec::cubic(bounds, res).expect("spec");
        let options = BuildOptions {
            layout,
            ..BuildOptions::default()
        };
        let grid = build_grid(tris.clone(), vec![], spec, &options).expect("grid");
        let mut scratch = Scratch::new();
        let mut escaped = 0usize;
        for &o in &origins {
            for &p in &points {
                let ray = Ray::from_origin(o, p - o).expect("ray");
                rays += 1;
                if grid.closest_hit(&ray, &mut scratch).is_none() {
                    escaped += 1;
                }
            }
        }
        assert_eq!(
            escaped,
            0,
            "{escaped} rays escaped at resolution {:?}",
            spec.resolution()
        );
        // From outside, aimed at the same points: every ray hits.
        let mut missed = 0usize;
        for &p in &points {
            let o = p * 3.0 + Vec3::new(0.1, 0.2, -0.05);
            let ray = Ray::from_origin(o, p - o).expect("ray");
            rays += 1;
            if !grid.any_hit(&ray, &mut scratch) {
                missed += 1;
            }
        }
        assert_eq!(
            missed,
            0,
            "{missed} rays from outside missed at resolution {:?}",
            spec.resolution()
        );
    }
    assert!(rays >= 100_000, "only {rays} rays");
}
