//! The teapot in a stadium: the shared teapot (about 32 units wide, at the
//! origin) inside a floor and four walls 10^5 units across, open at the
//! top. It is the scene of the teapot-in-a-stadium problem (a small
//! detailed object in a huge mostly empty box, where one uniform
//! resolution is either too coarse at the object or too fine everywhere
//! else): `docs/robustness.md` checks that it builds within its budget and
//! traces as brute force does (`adversarial::teapot_in_a_stadium`), and
//! the peers bench times it as one of issue 14's scale scenes
//! (`--stadium`). Both take the walls from here, so the robustness test
//! checks exactly the scene the bench measures.
//!
//! Invariant: the walls are five quads, each two triangles `[a, b, c]`
//! and `[a, c, d]` of its corners `a b c d`, in the order of
//! [`stadium_positions`]; changing a number or the order changes the
//! bench's generated OBJ and the triangle numbers its hits report.

use glam::Vec3;

/// Half the stadium's width in x and y: the walls stand at ±5·10^4, about
/// 3000 teapot widths apart, so the teapot fills a tiny part of the box.
pub const STADIUM_HALF_WIDTH: f32 = 5e4;

/// The floor's height: 90 units below the teapot (whose z runs from −10
/// to 10), behind it as the teapot's own camera sees it, so primary rays
/// that miss the teapot hit the floor rather than nothing.
pub const STADIUM_FLOOR: f32 = -100.0;

/// The walls' top: 500 teapot heights up, so that the box is huge next to
/// the teapot in every axis, yet ten times flatter than it is wide (the
/// automatic resolution then gives it few voxels in z).
pub const STADIUM_TOP: f32 = 1e4;

/// Vertices per wall (each a quad).
const QUAD: usize = 4;

/// The walls' 20 vertices: the floor, then the walls at y = −r, y = +r,
/// x = −r and x = +r (r = [`STADIUM_HALF_WIDTH`]), four corners each, in
/// order around the quad.
pub fn stadium_positions() -> [Vec3; 5 * QUAD] {
    let (r, lo, hi) = (STADIUM_HALF_WIDTH, STADIUM_FLOOR, STADIUM_TOP);
    [
        // The floor.
        Vec3::new(-r, -r, lo),
        Vec3::new(r, -r, lo),
        Vec3::new(r, r, lo),
        Vec3::new(-r, r, lo),
        // y = −r.
        Vec3::new(-r, -r, lo),
        Vec3::new(r, -r, lo),
        Vec3::new(r, -r, hi),
        Vec3::new(-r, -r, hi),
        // y = +r.
        Vec3::new(-r, r, lo),
        Vec3::new(r, r, lo),
        Vec3::new(r, r, hi),
        Vec3::new(-r, r, hi),
        // x = −r.
        Vec3::new(-r, -r, lo),
        Vec3::new(-r, r, lo),
        Vec3::new(-r, r, hi),
        Vec3::new(-r, -r, hi),
        // x = +r.
        Vec3::new(r, -r, lo),
        Vec3::new(r, r, lo),
        Vec3::new(r, r, hi),
        Vec3::new(r, -r, hi),
    ]
}

/// The walls' ten triangles as indices into [`stadium_positions`]: quad
/// `q`'s corners `a b c d` make `[a, b, c]` then `[a, c, d]`. A caller
/// appending the walls to a mesh adds its vertex count to every index.
pub fn stadium_triangles() -> [[u32; 3]; 10] {
    core::array::from_fn(|t| {
        let base = (t / 2 * QUAD) as u32;
        if t % 2 == 0 {
            [base, base + 1, base + 2]
        } else {
            [base, base + 2, base + 3]
        }
    })
}

/// The walls' ten triangles as vertex triples ([`stadium_triangles`] of
/// [`stadium_positions`]), for a caller that holds a triangle soup.
pub fn stadium_soup() -> [[Vec3; 3]; 10] {
    let p = stadium_positions();
    stadium_triangles().map(|t| t.map(|i| p[i as usize]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn five_walls_closing_the_box_but_its_top() {
        let soup = stadium_soup();
        let (r, lo, hi) = (STADIUM_HALF_WIDTH, STADIUM_FLOOR, STADIUM_TOP);
        // Each quad is planar on one face of the box [−r, r]² × [lo, hi].
        let faces = [(2, lo), (1, -r), (1, r), (0, -r), (0, r)];
        for (q, (axis, at)) in faces.into_iter().enumerate() {
            for t in &soup[2 * q..2 * q + 2] {
                for v in t {
                    assert_eq!(v[axis], at, "quad {q}: {t:?}");
                }
                // Not degenerate: each triangle is half its face.
                let area = (t[1] - t[0]).cross(t[2] - t[0]).length() / 2.0;
                let face = if axis == 2 {
                    4.0 * r * r
                } else {
                    2.0 * r * (hi - lo)
                };
                assert!((area - face / 2.0).abs() <= face * 1e-6, "quad {q}: {area}");
            }
        }
        // Every vertex is a corner of the box, and nothing closes the top:
        // no triangle has all three vertices at z = hi.
        for v in soup.iter().flatten() {
            assert_eq!(v.x.abs(), r);
            assert_eq!(v.y.abs(), r);
            assert!(v.z == lo || v.z == hi);
        }
        assert!(!soup.iter().any(|t| t.iter().all(|v| v.z == hi)));
    }

    #[test]
    fn indices_split_each_quad_along_its_first_diagonal() {
        let tris = stadium_triangles();
        assert_eq!(tris[0], [0, 1, 2]);
        assert_eq!(tris[1], [0, 2, 3]);
        assert_eq!(tris[8], [16, 17, 18]);
        assert_eq!(tris[9], [16, 18, 19]);
        assert!(tris.iter().flatten().all(|&i| (i as usize) < 20));
        let p = stadium_positions();
        assert_eq!(stadium_soup()[3], [p[4], p[6], p[7]]);
    }
}
