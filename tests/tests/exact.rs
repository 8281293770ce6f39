//! Exact decisions at edges and vertices (issue 19): the triangle test's
//! hit or miss equals exact rational arithmetic on the f32 ray and triangle
//! (`gridtrace_tests::exact::exact_hit`), on rays aimed exactly at vertices
//! and edges, where rounding decides if anything does.

use std::collections::HashMap;

use glam::Vec3;
use grid_core::{Ray, intersect_triangle, triangle_is_degenerate};
use gridtrace_tests::exact::{exact_hit, f64_difference_is_exact};
use gridtrace_tests::shared;
use proptest::prelude::*;
use protocol::SplitMix64;
use rayon::prelude::*;
use scene::{LoadOptions, load_obj};

/// How a set of (ray, triangle) pairs compares with exact arithmetic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    pairs: usize,
    /// Exact arithmetic says hit.
    hits: usize,
    /// Exact hit, the test said miss.
    false_misses: usize,
    /// Exact miss, the test said hit.
    false_hits: usize,
}

impl Counts {
    fn of(ray: &Ray, tri: &[Vec3; 3]) -> Counts {
        let (got, want) = (intersect_triangle(ray, tri).is_some(), exact_hit(ray, tri));
        Counts {
            pairs: 1,
            hits: usize::from(want),
            false_misses: usize::from(want && !got),
            false_hits: usize::from(got && !want),
        }
    }

    fn add(self, o: Counts) -> Counts {
        Counts {
            pairs: self.pairs + o.pairs,
            hits: self.hits + o.hits,
            false_misses: self.false_misses + o.false_misses,
            false_hits: self.false_hits + o.false_hits,
        }
    }

    fn exact(&self) -> bool {
        self.false_misses == 0 && self.false_hits == 0
    }
}

/// The measurement: the lone tilted triangle (0,0,0), (1,0,0),
/// (0,1,0.5); 2,000 random unit directions through each vertex, each ray
/// starting one unit back (origin = vertex − direction, in f32, so the f32
/// ray passes through the vertex or within rounding of it: exactly the
/// rays whose answer rounding decides).
#[test]
fn rays_at_the_vertices_of_a_lone_triangle_are_decided_exactly() {
    let tri = [Vec3::ZERO, Vec3::X, Vec3::new(0.0, 1.0, 0.5)];
    let mut rng = SplitMix64::new(19);
    let mut counts = Counts::default();
    for vertex in tri {
        for _ in 0..2000 {
            let d = rng.unit_vector();
            let ray = Ray::from_origin(vertex - d, d).expect("ray");
            counts = counts.add(Counts::of(&ray, &tri));
        }
    }
    println!("lone tilted triangle: {counts:?}");
    assert_eq!(counts.pairs, 6000);
    // Not a vacuous test: exact arithmetic hits a good share of them.
    assert!(counts.hits > 1000 && counts.hits < 5500, "{counts:?}");
    assert!(counts.exact(), "{counts:?}");
}

/// Every vertex and edge midpoint (midpoints computed in f32, so on the
/// edge or within rounding of it) with the triangles incident to it and
/// the normal of that fan (area-weighted), in first-seen order.
fn targets_with_fans(tris: &[[Vec3; 3]]) -> Vec<(Vec3, Vec3, Vec<usize>)> {
    let key = |v: Vec3| v.to_array().map(f32::to_bits);
    let mut index: HashMap<[u32; 3], usize> = HashMap::new();
    let mut out: Vec<(Vec3, Vec3, Vec<usize>)> = Vec::new();
    for (i, t) in tris.iter().enumerate() {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        for k in 0..3 {
            for p in [t[k], (t[k] + t[(k + 1) % 3]) * 0.5] {
                let slot = *index.entry(key(p)).or_insert_with(|| {
                    out.push((p, Vec3::ZERO, Vec::new()));
                    out.len() - 1
                });
                out[slot].1 += n;
                out[slot].2.push(i);
            }
        }
    }
    out.into_iter()
        .filter_map(|(p, n, fan)| Some((p, n.try_normalize()?, fan)))
        .collect()
}

/// Rays at every `every`-th vertex and edge midpoint of a model, each
/// compared with exact arithmetic on every triangle incident to its
/// target: from outside along the fan's normal at 5% of the model's size
/// (as the watertightness test aims them), and from three fixed points in
/// the model's box (inside or not: each pair is compared on its own).
fn model_counts(file: &str, every: usize) -> Counts {
    let path = shared().root().join("scenes").join(file);
    let tris = load_obj(&path, &LoadOptions::TRIANGLES)
        .unwrap_or_else(|e| panic!("{e}"))
        .triangle_soup();
    let (lo, hi) = tris.iter().flatten().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &v| (lo.min(v), hi.max(v)),
    );
    let size = (hi - lo).max_element();
    let inner = [0.5f32, 0.37, 0.61].map(|s| lo + (hi - lo) * Vec3::new(s, 1.0 - s, s * s));
    let targets: Vec<_> = targets_with_fans(&tris)
        .into_iter()
        .step_by(every)
        .collect();
    let tris = &tris;
    targets
        .par_iter()
        .map(|(p, n, fan)| {
            let origins = [*p + *n * (0.05 * size)].into_iter().chain(inner);
            origins
                .filter_map(|o| Ray::from_origin(o, *p - o).ok())
                .flat_map(|ray| fan.iter().map(move |&i| Counts::of(&ray, &tris[i])))
                .fold(Counts::default(), Counts::add)
        })
        .reduce(Counts::default, Counts::add)
}

#[test]
fn rays_at_the_vertices_and_edges_of_the_shared_models_are_decided_exactly() {
    for (file, every) in [("bunny_lowres.obj", 1), ("bunny.obj", 4)] {
        let counts = model_counts(file, every);
        println!("{file}: {counts:?}");
        assert!(counts.pairs > 50_000, "{file}: {counts:?}");
        assert!(counts.exact(), "{file}: {counts:?}");
    }
}

#[test]
#[ignore = "loads the 871k-triangle dragon; .ci/run runs it with --ignored"]
fn rays_at_the_vertices_and_edges_of_the_dragon_are_decided_exactly() {
    let counts = model_counts("dragon.obj", 20);
    println!("dragon.obj: {counts:?}");
    assert!(counts.pairs > 500_000, "{counts:?}");
    assert!(counts.exact(), "{counts:?}");
}

/// An f32 of any sign spread over `lo..hi` decades.
fn magnitude(lo: f32, hi: f32) -> impl Strategy<Value = f32> + Clone {
    (lo..hi, any::<bool>()).prop_map(|(e, negative)| {
        let m = 10f32.powf(e);
        if negative { -m } else { m }
    })
}

fn vec3(s: impl Strategy<Value = f32> + Clone) -> impl Strategy<Value = Vec3> {
    prop::array::uniform3(s).prop_map(Vec3::from_array)
}

/// A coordinate's random bits: a 24-bit significand with its sign, and how
/// many binary orders (0 to 29) below its axis's scale it lies, or zero.
fn coordinate_bits() -> impl Strategy<Value = (u32, i32)> {
    prop_oneof![
        1 => Just((0, 0)),
        9 => (any::<u32>(), 0i32..30),
    ]
}

/// The coordinate `bits` give on an axis of scale 2^`scale`.
fn coordinate((bits, below): (u32, i32), scale: i32) -> f32 {
    let significand = f64::from(bits & 0xff_ffff | 0x80_0000) * 2f64.powi(-23);
    let sign = if bits >> 31 == 1 { -1.0 } else { 1.0 };
    if bits == 0 && below == 0 {
        return 0.0;
    }
    (sign * significand * 2f64.powi(scale - below)) as f32
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Random triangles at scales from 1e-30 to 1e30, origins up to 1e6
    /// triangle sizes away, rays aimed at a vertex, an edge point or a
    /// point near one (each then rounded to f32): the test's answer is the
    /// exact one.
    #[test]
    fn aimed_rays_agree_with_exact_arithmetic(
        scale in -30i32..30,
        base in vec3(-1.0f32..1.0),
        shift in vec3(magnitude(-3.0, 6.0)),
        v in prop::array::uniform3(vec3(-1.0f32..1.0)),
        o in vec3(-1.0f32..1.0),
        distance in magnitude(-2.0, 6.0),
        edge in 0usize..3,
        s in prop_oneof![Just(0.0f32), Just(0.5), 0.0f32..1.0],
        nudge in prop_oneof![Just(0.0f32), magnitude(-9.0, -5.0)],
    ) {
        let unit = 2f32.powi(scale);
        let at = |p: Vec3| (base + shift + p) * unit;
        let tri = v.map(at);
        let (a, b) = (tri[edge], tri[(edge + 1) % 3]);
        let target = a + (b - a) * s + (b - a).any_orthogonal_vector() * nudge;
        let origin = target + o * distance.abs() * unit;
        let Ok(ray) = Ray::from_origin(origin, target - origin) else {
            return Ok(());
        };
        let counts = Counts::of(&ray, &tri);
        prop_assert!(counts.exact(), "{:?} at {:?}: {:?}", ray, tri, counts);
    }

    /// Coordinates with random bits at any magnitude (subnormal to near
    /// f32::MAX, each axis at its own scale), rays from anywhere aimed at a
    /// vertex or an edge midpoint, over the whole line (tmin = −∞, tmax =
    /// ∞, so that only the inside/outside decision is compared).
    #[test]
    fn random_bits_agree_with_exact_arithmetic(
        scales in prop::array::uniform3(-140i32..120),
        v in prop::array::uniform3(prop::array::uniform3(coordinate_bits())),
        o in prop_oneof![
            prop::array::uniform3(coordinate_bits()).prop_map(Some),
            Just(None),
        ],
        raw_origin in prop::array::uniform3(any::<u32>()),
        aim in 0usize..4,
    ) {
        let at = |c: [(u32, i32); 3]| {
            Vec3::from_array(core::array::from_fn(|k| coordinate(c[k], scales[k])))
        };
        let tri = v.map(at);
        // Raw origin bits with an all-ones exponent (NaN, ∞) lose its top bit.
        let finite = |b: u32| {
            let x = f32::from_bits(b);
            if x.is_finite() { x } else { f32::from_bits(b & !0x4000_0000) }
        };
        let origin = o.map_or(Vec3::from_array(raw_origin.map(finite)), at);
        let target = if aim < 3 { tri[aim] } else { (tri[0] + tri[1]) * 0.5 };
        let Ok(ray) = Ray::new(origin, target - origin, f32::NEG_INFINITY, f32::INFINITY) else {
            return Ok(());
        };
        // t comes from the triangle's plane in f64 (grid-core's `accept`),
        // which needs the vertices' differences exact in f64 (see
        // docs/robustness.md); the scales above make them so but for
        // rounding at the subnormal end.
        let exact_plane = (0..3).all(|k| {
            (1..3).all(|i| f64_difference_is_exact(tri[i][k], tri[0][k]))
        });
        prop_assume!(exact_plane && !triangle_is_degenerate(&tri));
        let counts = Counts::of(&ray, &tri);
        prop_assert!(counts.exact(), "{:?} at {:?}: {:?}", ray, tri, counts);
    }
}
