//! Synthetic scenes and rays of the paper's analysis (§III "Example", §IV
//! Examples 1–3), generated deterministically from a seed.
//!
//! - Everything lives in the unit cube [0, 1]³, the paper's "ray traced
//!   volume", so lengths are already in the model's units.
//! - Objects are randomly placed, randomly oriented rectangles: squares
//!   (Example 1), long thin strips (Example 2, the "spider's web": area
//!   ≈ 0, circumference finite) and tiny squares (Example 3, "stellar dots":
//!   area and circumference ≈ 0). Each lies wholly inside the cube: its
//!   centre is drawn from the cube shrunk by its circumradius.
//! - "Scaled" scenes follow (14a) and (14b): α = α₀·N^(−2/3), χ = χ₀·N^(−1/3),
//!   i.e. the side shrinks as N^(−1/3); "unscaled" ones keep α and χ.
//! - Rays: a parallel beam from a viewpoint at infinity whose lines cover the
//!   cube's projection uniformly (§IV, t₀: "the viewpoint were at infinity
//!   when all initial rays would be parallel"), and random rays starting at
//!   a uniform point inside the cube in a uniform direction (secondary rays,
//!   which also exercise the rays-starting-inside term (7b)).
//! - The generator is SplitMix64: the same seed gives the same scene on
//!   every platform; no `rand` dependency.

use glam::Vec3;
use grid_build::{BuildOptions, build_grid};
use grid_core::{Aabb, Grid, GridError, GridSpec, Layout, Polygon, Ray};
use protocol::SplitMix64;

use crate::AnalysisError;

/// Seed of every synthetic scene (the scene of size N uses `SEED + N`).
pub(crate) const SEED: u64 = 1988;

/// Seed of the ray sets.
pub(crate) const RAY_SEED: u64 = 11;

/// Memory budget for one synthetic build: above it a sweep point is skipped.
pub(crate) const SYNTH_BUDGET: u64 = 1 << 30;

/// Length of a spider's-web strip at [`SQUARES_MATCH_N`] objects.
pub(crate) const WEB_LENGTH: f32 = 0.2;

/// Side at which the scaled and unscaled square scenes coincide, at
/// [`SQUARES_MATCH_N`] objects (the paper: "The constants were chosen in
/// such a way that the two ways of varying the scene coincide at
/// N=10,000"). 0.02 makes δ = αNρ₀/2 = 2 for a unit ray there: most but
/// not all rays hit a square, as in the paper's Figure 12.
pub const SQUARE_SIDE_AT_MATCH: f32 = 0.02;

/// N at which the scaled and unscaled square scenes coincide.
pub const SQUARES_MATCH_N: usize = 10_000;

/// Width over length of a spider's-web strip: thin enough that its area
/// (and so its chance of being hit) is negligible next to its perimeter.
pub const WEB_ASPECT: f32 = 1e-3;

/// Side of a stellar dot: at 10⁶ dots, α·N = 10⁻² and χ·n stays far below
/// one voxel for any resolution the analysis tries.
pub const DOT_SIDE: f32 = 1e-4;

/// The unit cube, the box of every synthetic scene.
pub fn unit_cube() -> Aabb {
    Aabb::new(Vec3::ZERO, Vec3::ONE).expect("0 and 1 are finite and ordered")
}

/// A synthetic scene: convex quadrilaterals inside the unit cube.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthScene {
    /// Each object's corners, in order around it.
    pub quads: Vec<[Vec3; 4]>,
}

impl SynthScene {
    /// `count` rectangles `a × b`, centres uniform in the cube shrunk by the
    /// circumradius, normals uniform on the sphere, in-plane rotation uniform.
    pub fn random_rectangles(count: usize, a: f32, b: f32, seed: u64) -> SynthScene {
        let mut rng = SplitMix64::new(seed);
        let r = 0.5 * (a * a + b * b).sqrt();
        let quads = (0..count)
            .map(|_| {
                let (c, e1, e2) = random_frame(&mut rng, r);
                let u = e1 * (0.5 * a);
                let v = e2 * (0.5 * b);
                [c - u - v, c + u - v, c + u + v, c - u + v]
            })
            .collect();
        SynthScene { quads }
    }

    /// Example 1: `count` random squares of side `side`.
    pub fn squares(count: usize, side: f32, seed: u64) -> SynthScene {
        SynthScene::random_rectangles(count, side, side, seed)
    }

    /// Example 1, scaled by (14): the side shrinks as N^(−1/3) so that the
    /// scaled and unscaled scenes coincide at [`SQUARES_MATCH_N`].
    pub fn scaled_squares(count: usize, seed: u64) -> SynthScene {
        SynthScene::squares(count, scaled_side(SQUARE_SIDE_AT_MATCH, count), seed)
    }

    /// Example 1, unscaled: the side stays [`SQUARE_SIDE_AT_MATCH`].
    pub fn unscaled_squares(count: usize, seed: u64) -> SynthScene {
        SynthScene::squares(count, SQUARE_SIDE_AT_MATCH, seed)
    }

    /// Example 2, the spider's web: strips `length × length·WEB_ASPECT`.
    pub fn spiders_web(count: usize, length: f32, seed: u64) -> SynthScene {
        SynthScene::random_rectangles(count, length, length * WEB_ASPECT, seed)
    }

    /// Example 3, stellar dots: squares of side [`DOT_SIDE`].
    pub fn stellar_dots(count: usize, seed: u64) -> SynthScene {
        SynthScene::squares(count, DOT_SIDE, seed)
    }

    /// N.
    pub fn len(&self) -> usize {
        self.quads.len()
    }

    /// No objects.
    pub fn is_empty(&self) -> bool {
        self.quads.is_empty()
    }

    /// α: the mean area (each quad as two triangles).
    pub fn mean_area(&self) -> f64 {
        mean(self.quads.iter().map(|q| {
            let d = |a: Vec3, b: Vec3, c: Vec3| f64::from((b - a).cross(c - a).length()) / 2.0;
            d(q[0], q[1], q[2]) + d(q[0], q[2], q[3])
        }))
    }

    /// χ: the mean circumference.
    pub fn mean_circumference(&self) -> f64 {
        mean(self.quads.iter().map(|q| {
            (0..4)
                .map(|i| f64::from((q[(i + 1) % 4] - q[i]).length()))
                .sum()
        }))
    }

    /// The objects as the paper's polygons (one plane test per ray, edges
    /// only in the voxels they cross).
    pub fn polygons(&self) -> Result<Vec<Polygon>, GridError> {
        self.quads
            .iter()
            .enumerate()
            .map(|(i, q)| Polygon::new(i, q.to_vec()))
            .collect()
    }

    /// The objects as two triangles each (object `i` is triangles `2i` and
    /// `2i + 1`).
    pub fn triangles(&self) -> Vec<[Vec3; 3]> {
        self.quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect()
    }
}

/// A random object frame: a centre uniform in the cube shrunk by the
/// object's circumradius `r` (so the object lies inside it), and an
/// orthonormal in-plane pair, the normal uniform on the sphere and the
/// rotation about it uniform.
pub(crate) fn random_frame(rng: &mut SplitMix64, r: f32) -> (Vec3, Vec3, Vec3) {
    let margin = f64::from(r.min(0.499));
    let c = Vec3::new(
        rng.range(margin, 1.0 - margin) as f32,
        rng.range(margin, 1.0 - margin) as f32,
        rng.range(margin, 1.0 - margin) as f32,
    );
    let normal = rng.unit_vector();
    let (u0, v0) = normal.any_orthonormal_pair();
    let theta = rng.range(0.0, std::f64::consts::TAU) as f32;
    let (s, co) = theta.sin_cos();
    (c, u0 * co + v0 * s, v0 * co - u0 * s)
}

/// `count` regular `k`-gons of circumradius `radius`, placed and oriented
/// as [`SynthScene::random_rectangles`] places its rectangles (centres in
/// the cube shrunk by the radius, normals uniform, rotation uniform): the
/// many-edged polygons of the edge-subset experiment (`edges`).
pub(crate) fn regular_polygons(
    count: usize,
    k: usize,
    radius: f32,
    seed: u64,
) -> Result<Vec<Polygon>, GridError> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|i| {
            let (c, e1, e2) = random_frame(&mut rng, radius);
            let corners = (0..k)
                .map(|j| {
                    let (s, co) = (std::f32::consts::TAU * j as f32 / k as f32).sin_cos();
                    c + (e1 * co + e2 * s) * radius
                })
                .collect();
            Polygon::new(i, corners)
        })
        .collect()
}

/// How a synthetic scene's objects go into the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Prims {
    /// The paper's polygons.
    Polygons,
    /// Two triangles per object.
    Triangles,
}

impl SynthScene {
    /// The scene's grid over the unit cube at n×n×n; `None` when it would
    /// exceed [`SYNTH_BUDGET`].
    pub(crate) fn grid(
        &self,
        n: u32,
        prims: Prims,
        layout: Layout,
    ) -> Result<Option<Grid>, AnalysisError> {
        let error = |source| AnalysisError::Grid {
            what: format!("{} synthetic objects at n = {n}", self.len()),
            source,
        };
        let spec = GridSpec::uniform(unit_cube(), n).map_err(error)?;
        let (tris, polys) = match prims {
            Prims::Polygons => (Vec::new(), self.polygons().map_err(error)?),
            Prims::Triangles => (self.triangles(), Vec::new()),
        };
        let options = BuildOptions {
            layout,
            memory_budget: SYNTH_BUDGET,
            ..BuildOptions::default()
        };
        match build_grid(tris, polys, spec, &options) {
            Ok(g) => Ok(Some(g)),
            Err(GridError::OverBudget { .. }) => Ok(None),
            Err(e) => Err(error(e)),
        }
    }

    /// [`SynthScene::grid`] for a grid an experiment cannot do without:
    /// over the budget is an error naming `what`.
    pub(crate) fn required_grid(
        &self,
        n: u32,
        prims: Prims,
        layout: Layout,
        what: &str,
    ) -> Result<Grid, AnalysisError> {
        self.grid(n, prims, layout)?
            .ok_or_else(|| AnalysisError::OverBudget {
                what: format!("{what} (n = {n})"),
                budget: SYNTH_BUDGET,
            })
    }
}

/// The side of a scaled object at `count` objects whose side is `side` at
/// [`SQUARES_MATCH_N`]: (14a) α ∝ N^(−2/3) makes the side ∝ N^(−1/3).
pub fn scaled_side(side: f32, count: usize) -> f32 {
    let ratio = SQUARES_MATCH_N as f64 / count.max(1) as f64;
    (f64::from(side) * ratio.cbrt()) as f32
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// The oblique direction of the parallel beam. Not along an axis (an
/// axis-parallel beam crosses exactly n voxels per unit length, not the
/// orientation average 3/2·n of (6)); its |x|+|y|+|z| is 1.41.
pub const BEAM_DIRECTION: [f32; 3] = [0.2, 0.3, 1.0];

/// Distance behind the cube at which beam rays start: outside it, so that
/// every beam ray enters from outside as the paper's eye rays do.
const BEAM_BACKOFF: f32 = 2.0;

/// The chord of the line `origin + t·dir` through the unit cube: `(t0, t1)`
/// with `t0 < t1`, or `None` when it misses.
pub fn unit_cube_chord(origin: Vec3, dir: Vec3) -> Option<(f32, f32)> {
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    for a in 0..3 {
        if dir[a] == 0.0 {
            if !(0.0..=1.0).contains(&origin[a]) {
                return None;
            }
            continue;
        }
        let (u, v) = ((0.0 - origin[a]) / dir[a], (1.0 - origin[a]) / dir[a]);
        t0 = t0.max(u.min(v));
        t1 = t1.min(u.max(v));
    }
    (t0 < t1).then_some((t0, t1))
}

/// `count` parallel rays along `direction` (normalised), their lines
/// uniform over the cube's projection: points uniform in a disc around the
/// cube's centre perpendicular to the beam, those missing the cube
/// rejected. Each starts 2 units (`BEAM_BACKOFF`) before the cube's centre plane.
pub fn parallel_rays(count: usize, direction: Vec3, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let d = direction.normalize_or(Vec3::Z);
    let (u, v) = d.any_orthonormal_pair();
    let centre = Vec3::splat(0.5);
    // The cube's circumradius: the disc covers its whole projection.
    let radius = 3f64.sqrt() / 2.0;
    let mut rays = Vec::with_capacity(count);
    while rays.len() < count {
        let (x, y) = (rng.range(-radius, radius), rng.range(-radius, radius));
        if x * x + y * y > radius * radius {
            continue;
        }
        let origin = centre + u * x as f32 + v * y as f32 - d * BEAM_BACKOFF;
        if unit_cube_chord(origin, d).is_some()
            && let Ok(r) = Ray::from_origin(origin, d)
        {
            rays.push(r);
        }
    }
    rays
}

/// `count` rays from uniform points inside the cube in uniform directions.
pub fn random_rays(count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix64::new(seed);
    let mut rays = Vec::with_capacity(count);
    while rays.len() < count {
        let o = Vec3::new(
            rng.next_f64() as f32,
            rng.next_f64() as f32,
            rng.next_f64() as f32,
        );
        if let Ok(r) = Ray::from_origin(o, rng.unit_vector()) {
            rays.push(r);
        }
    }
    rays
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_inside_the_cube() {
        let a = SynthScene::squares(500, 0.1, 7);
        assert_eq!(a, SynthScene::squares(500, 0.1, 7));
        assert_ne!(a, SynthScene::squares(500, 0.1, 8));
        for q in &a.quads {
            for p in q {
                assert!(p.cmpge(Vec3::ZERO).all() && p.cmple(Vec3::ONE).all(), "{p}");
            }
        }
        assert!((a.mean_area() - 0.01).abs() < 1e-6);
        assert!((a.mean_circumference() - 0.4).abs() < 1e-5);
        assert_eq!(a.polygons().unwrap().len(), 500);
        assert_eq!(a.triangles().len(), 1000);
    }

    #[test]
    fn scaling_follows_14() {
        let s = scaled_side(SQUARE_SIDE_AT_MATCH, SQUARES_MATCH_N * 1000);
        assert!((s - SQUARE_SIDE_AT_MATCH / 10.0).abs() < 1e-7);
        let scene = SynthScene::scaled_squares(80_000, 1);
        let expect = f64::from(SQUARE_SIDE_AT_MATCH / 2.0).powi(2);
        assert!((scene.mean_area() - expect).abs() < 1e-6 * expect.max(1e-9) + 1e-9);
    }

    #[test]
    fn normals_are_isotropic() {
        // The mean |n_z| of uniform unit vectors is 1/2.
        let s = SynthScene::squares(20_000, 0.01, 3);
        let m: f64 = s
            .quads
            .iter()
            .map(|q| f64::from((q[1] - q[0]).cross(q[3] - q[0]).normalize().z.abs()))
            .sum::<f64>()
            / 20_000.0;
        assert!((m - 0.5).abs() < 0.01, "{m}");
    }

    #[test]
    fn beam_mean_chord_is_volume_over_projected_area() {
        // Parallel lines uniform over a convex body's projection have mean
        // chord volume / projected area; the cube's projection along d is
        // |dx| + |dy| + |dz| for unit d.
        let d = Vec3::from_array(BEAM_DIRECTION).normalize();
        let rays = parallel_rays(50_000, d, 11);
        let mean: f64 = rays
            .iter()
            .map(|r| {
                let (a, b) = unit_cube_chord(r.origin(), r.direction()).unwrap();
                f64::from(b - a)
            })
            .sum::<f64>()
            / rays.len() as f64;
        let expect = 1.0 / f64::from(d.abs().element_sum());
        assert!((mean - expect).abs() < 0.01 * expect, "{mean} vs {expect}");
    }

    #[test]
    fn random_rays_start_inside() {
        for r in random_rays(1000, 5) {
            let o = r.origin();
            assert!(o.cmpge(Vec3::ZERO).all() && o.cmple(Vec3::ONE).all());
            assert!((r.direction().length() - 1.0).abs() < 1e-5);
        }
    }
}
