//! A fixed scene built and traced the same way natively and in WebAssembly.
//!
//! [`fixture_hits`] builds a subdivided icosahedron plus a few polygons with
//! the `scene` builder, traces a fixed set of rays (`protocol::SplitMix64`, no
//! platform randomness) and encodes every answer. Compiled to
//! `wasm32-unknown-unknown`, the exports [`run`] and [`result_ptr`] hand the
//! same bytes to a JavaScript host; `tests/tests/wasm.rs` runs that build
//! under Node and compares the bytes with the native ones.

use std::sync::OnceLock;

use glam::Vec3;
use grid_build::{BuildOptions, build_grid, grid_bounds};
use grid_core::{GridSpec, Layout, Polygon, Ray, Scratch};
use protocol::SplitMix64;

/// Rays traced per layout.
pub const RAYS: u32 = 4096;

/// An icosahedron subdivided `levels` times, vertices on the unit sphere
/// (shared vertices are bit-identical, so the mesh is closed).
pub fn icosphere(levels: u32) -> Vec<[Vec3; 3]> {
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

/// Builds the fixture and traces it: for each layout and ray, the closest
/// hit's primitive (u32, `u32::MAX` for a miss), its t and barycentrics
/// (f32 bit patterns), and the any-hit answer, all little-endian; then the
/// serialised hashed grid.
pub fn fixture_hits() -> Vec<u8> {
    let mut triangles = icosphere(3);
    let mut rng = SplitMix64::new(0x5eed);
    // A few loose triangles around the sphere.
    for _ in 0..64 {
        let c = rng.point_in(Vec3::splat(-2.0), Vec3::splat(2.0));
        let mut corner = || c + rng.point_in(Vec3::ZERO, Vec3::splat(0.5));
        triangles.push([c, corner(), corner()]);
    }
    // A concave planar L-shape and a square, for the polygon path.
    let polygons = vec![
        Polygon::new(
            0,
            vec![
                Vec3::new(-2.0, -1.5, -2.0),
                Vec3::new(2.0, -1.5, -2.0),
                Vec3::new(2.0, -1.5, -1.0),
                Vec3::new(-1.0, -1.5, -1.0),
                Vec3::new(-1.0, -1.5, 2.0),
                Vec3::new(-2.0, -1.5, 2.0),
            ],
        ),
        Polygon::new(
            1,
            vec![
                Vec3::new(1.5, -1.0, -1.0),
                Vec3::new(1.5, 1.0, -1.0),
                Vec3::new(1.5, 1.0, 1.0),
                Vec3::new(1.5, -1.0, 1.0),
            ],
        ),
    ]
    .into_iter()
    .collect::<Result<Vec<_>, _>>();
    let mut out = Vec::new();
    let Ok(polygons) = polygons else {
        return out;
    };
    let Some(bounds) = grid_bounds(&triangles, &polygons) else {
        return out;
    };
    for layout in [Layout::Hashed, Layout::Dense] {
        let Ok(spec) = GridSpec::cubic(bounds, 12 * 12 * 12) else {
            return out;
        };
        let options = BuildOptions {
            layout,
            ..BuildOptions::default()
        };
        let Ok(grid) = build_grid(triangles.clone(), polygons.clone(), spec, &options) else {
            return out;
        };
        let mut scratch = Scratch::new();
        let mut rng = SplitMix64::new(0xfeed);
        for _ in 0..RAYS {
            let origin = rng.point_in(Vec3::splat(-3.0), Vec3::splat(3.0));
            let target = rng.point_in(-Vec3::ONE, Vec3::ONE);
            let Ok(ray) = Ray::from_origin(origin, target - origin) else {
                continue;
            };
            let hit = grid.closest_hit(&ray, &mut scratch);
            let (id, t, u, v) = hit.map_or((u32::MAX, f32::INFINITY, 0.0, 0.0), |h| {
                (h.primitive, h.t, h.u, h.v)
            });
            for word in [
                id,
                t.to_bits(),
                u.to_bits(),
                v.to_bits(),
                u32::from(grid.any_hit(&ray, &mut scratch)),
            ] {
                out.extend_from_slice(&word.to_le_bytes());
            }
        }
        if layout == Layout::Hashed {
            out.extend_from_slice(&grid.to_bytes());
        }
    }
    out
}

/// Builds the grid the viewer builds for a loaded mesh (`MeshGrid::build`
/// with the default options: `auto` structure and resolution) over an
/// icosphere of `levels` subdivisions (20·4^levels triangles) and returns
/// its number of references (0 if the build failed). Timed by
/// `time_build.mjs` in WebAssembly and by `cargo run --release -p
/// wasm-check --example time_build` natively: how long the web page's
/// main thread is blocked by the build of an upload of that size.
pub fn build_sphere(levels: u32) -> u32 {
    let triangles = icosphere(levels);
    let positions: Vec<Vec3> = triangles.iter().flatten().copied().collect();
    let indices: Vec<[u32; 3]> = (0..triangles.len() as u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    let Ok(mesh) = scene::Mesh::from_triangles(positions, indices) else {
        return 0;
    };
    scene::MeshGrid::build(&mesh, "icosphere", &scene::GridOptions::default())
        .map_or(0, |g| g.grid.references() as u32)
}

/// WebAssembly export of [`build_sphere`].
// SAFETY: as for `run`.
#[unsafe(no_mangle)]
pub extern "C" fn build(levels: u32) -> u32 {
    build_sphere(levels)
}

static RESULT: OnceLock<Vec<u8>> = OnceLock::new();

/// WebAssembly export: computes the fixture and returns its length in bytes.
// SAFETY: `no_mangle` is unsafe only because two symbols of one name would
// clash at link time; these names are unique to this crate.
#[unsafe(no_mangle)]
pub extern "C" fn run() -> u32 {
    RESULT.get_or_init(fixture_hits).len() as u32
}

/// WebAssembly export: where the bytes computed by [`run`] start in memory.
// SAFETY: as for `run`.
#[unsafe(no_mangle)]
pub extern "C" fn result_ptr() -> *const u8 {
    RESULT.get_or_init(fixture_hits).as_ptr()
}
