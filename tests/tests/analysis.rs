//! The counting laws of the paper's §III on small seeded scenes
//! (docs/analysis.md, experiment 5): counts, deterministic for a seed,
//! against the predictions of the model `auto` uses (grid-build's `cost`),
//! within the tolerances measured there; no timing.
//!
//! Needs grid-core's `stats` feature, which tests/Cargo.toml turns on.

#![allow(clippy::unwrap_used)]

use analysis::{BEAM_DIRECTION, SynthScene, parallel_rays, random_rays};
use glam::Vec3;
use grid_build::{BuildOptions, Geometry, RayStarts, build_grid};
use grid_core::{GridSpec, Ray, Scratch};

/// Per-ray means of one ray set through one grid.
struct Counts {
    steps: f64,
    initial: f64,
    repeated: f64,
    /// ρ: mean length inside the cube up to the hit or exit.
    rho: f64,
    /// Mean over rays of n·ℓ·(|dx| + |dy| + |dz|), the expected number of
    /// voxel walls crossed by a segment of length ℓ along unit d, less ½
    /// for each end of the segment lying on the cube's face (entering from
    /// outside, leaving without a hit): a wall there is not a step.
    walls: f64,
    /// The ½-per-end correction included in `walls`.
    ends: f64,
    hits: f64,
    references_per_object: f64,
}

fn count(s: &SynthScene, n: u32, rays: &[Ray]) -> Counts {
    let spec = GridSpec::uniform(analysis::unit_cube(), n).unwrap();
    let grid = build_grid(
        Vec::new(),
        s.polygons().unwrap(),
        spec,
        &BuildOptions::default(),
    )
    .unwrap();
    let mut scratch = Scratch::new();
    let (mut rho, mut walls, mut ends, mut hits) = (0.0, 0.0, 0.0, 0.0);
    for r in rays {
        let hit = grid.closest_hit_counted(r, &mut scratch);
        let (t0, t1) = analysis::unit_cube_chord(r.origin(), r.direction()).unwrap();
        let (start, end) = (t0.max(0.0), hit.map_or(t1, |h| h.t));
        let seg = r.direction() * (end - start);
        rho += f64::from(seg.length());
        let end =
            0.5 * f64::from(u8::from(t0 > r.tmin())) + 0.5 * f64::from(u8::from(hit.is_none()));
        walls += f64::from(n) * f64::from(seg.abs().element_sum()) - end;
        ends += end;
        hits += f64::from(u8::from(hit.is_some()));
    }
    let st = scratch.stats();
    let k = rays.len() as f64;
    Counts {
        steps: st.voxels_stepped as f64 / k,
        initial: st.initial_tests as f64 / k,
        repeated: st.repeated_checks as f64 / k,
        rho: rho / k,
        walls: walls / k,
        ends: ends / k,
        hits: hits / k,
        references_per_object: grid.references() as f64 / s.len() as f64,
    }
}

fn beam(k: usize) -> Vec<Ray> {
    parallel_rays(k, Vec3::from_array(BEAM_DIRECTION), 3)
}

fn within(what: &str, measured: f64, predicted: f64, tolerance: f64) {
    let ratio = measured / predicted;
    assert!(
        (ratio - 1.0).abs() <= tolerance,
        "{what}: measured {measured:.4}, predicted {predicted:.4}, ratio {ratio:.4} outside 1 ± {tolerance}"
    );
}

/// (6): next-cell steps per ray. Exactly the expected wall crossings of
/// each ray's own segment, up to the voxel the ray starts in; 3/2·ρ·n for
/// rays in uniform directions.
#[test]
fn next_cell_steps_follow_6() {
    let empty = SynthScene::squares(1, 1e-4, 1);
    for n in [16u32, 64] {
        let c = count(&empty, n, &beam(3000));
        // A ray crossing w walls on average steps w times; the tolerance
        // covers the f32 rounding at the walls and the rays ending at an
        // edge or corner.
        within("beam steps vs walls", c.steps, c.walls, 0.01);
        let inside = random_rays(3000, 4);
        let c = count(&empty, n, &inside);
        within("random steps vs walls", c.steps, c.walls, 0.01);
        // The orientation average 3/2 holds for uniform directions (3000
        // rays: the mean of |dx|+|dy|+|dz| has a standard error of ~0.5%).
        within(
            "random steps vs 3/2·ρ·n",
            c.steps + c.ends,
            Geometry::with_chord(1.0, 0.0, 0.0, 1.0)
                .counts(f64::from(n), c.rho, RayStarts::Inside)
                .steps,
            0.03,
        );
    }
    // An axis-parallel ray crosses n walls per unit length, not 3/2·n: the
    // 3/2 is an average over orientations.
    let c = count(&empty, 32, &parallel_rays(2000, Vec3::Z, 5));
    within(
        "axis beam steps vs n·ρ",
        c.steps + c.ends,
        32.0 * c.rho,
        0.01,
    );
}

/// (5a): references per object 3/2·α·n² + 3/4·χ·n + 1 for random squares.
#[test]
fn references_follow_5a() {
    let side = 0.05f64;
    let s = SynthScene::squares(2000, side as f32, 7);
    for n in [8u32, 16, 32, 64] {
        let c = count(&s, n, &beam(10));
        // The model's (5a), as `auto` uses it; ρ plays no part.
        let model = Geometry::with_chord(2000.0, side * side, 4.0 * side, 1.0);
        within(
            "references per object",
            c.references_per_object,
            model.references_per_object(f64::from(n)),
            TOL_5A,
        );
    }
}

/// Tolerance of (5a): the builder's overlap boxes are padded by
/// `OVERLAP_MARGIN`, so it lists a few touching voxels more than the
/// exact augmented volume; squares near the cube's faces lose none.
const TOL_5A: f64 = 0.05;

/// (8) (+ (7b) for rays starting inside) and (7a) − (8): initial and
/// repeated intersection checks per ray, using each ray set's measured ρ.
#[test]
fn checks_follow_7_and_8() {
    let side = 0.05f64;
    let s = SynthScene::squares(1000, side as f32, 9);
    // The model's (7a), (7b) and (8), as `auto` uses them, at the measured ρ.
    let model = Geometry::with_chord(1000.0, side * side, 4.0 * side, 1.0);
    for (rays, starts) in [
        (beam(4000), RayStarts::Outside),
        (random_rays(4000, 6), RayStarts::Inside),
    ] {
        for n in [16u32, 32] {
            let c = count(&s, n, &rays);
            let predicted = model.counts(f64::from(n), c.rho, starts);
            within("initial checks", c.initial, predicted.initial, TOL_CHECKS);
            within(
                "repeated checks",
                c.repeated,
                predicted.repeated,
                TOL_CHECKS,
            );
            assert!(c.hits > 0.0 && c.hits < 1.0);
        }
    }
}

/// Tolerance of (7a) and (8). Measured: initial checks 0.82–0.99 of (8)
/// for the beam and 0.96–0.98 for inside rays; repeated checks 0.75–0.87
/// and 0.97–1.01 (docs/analysis.md: rays that hit stop early, and the
/// beam's chords are not all of length ρ).
const TOL_CHECKS: f64 = 0.25;

/// The same squares as polygons and as two triangles each must be hit by
/// the same rays at every resolution. (This caught a grid-core bug: a plane
/// point before the ray's entry into the grid was clamped onto the first
/// voxel and resolved with that voxel's edge subset, accepting points
/// outside squares that stick out of the unit cube — 311 of 4000 rays at
/// n = 4.)
#[test]
fn polygon_and_triangle_hits_agree() {
    let s = SynthScene::squares(2000, 0.05, 13);
    let rays = beam(4000);
    for n in [4u32, 8, 16, 64] {
        let spec = GridSpec::uniform(analysis::unit_cube(), n).unwrap();
        let p = build_grid(
            Vec::new(),
            s.polygons().unwrap(),
            spec,
            &BuildOptions::default(),
        )
        .unwrap();
        let t = build_grid(s.triangles(), Vec::new(), spec, &BuildOptions::default()).unwrap();
        let (mut sp, mut st) = (Scratch::new(), Scratch::new());
        let mut differ = 0;
        for r in &rays {
            let a = p.closest_hit(r, &mut sp).map(|h| h.primitive);
            let b = t.closest_hit(r, &mut st).map(|h| h.primitive / 2);
            differ += usize::from(a != b);
        }
        // Rays through a shared edge or corner may round either way.
        assert!(
            differ <= rays.len() / 1000,
            "n = {n}: {differ} of {} rays differ",
            rays.len()
        );
    }
}
