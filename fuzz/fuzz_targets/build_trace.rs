//! Fuzzes building a grid from arbitrary triangles (`grid_build::build_grid` over
//! `grid_build::grid_bounds`) and tracing arbitrary rays through it, comparing
//! every answer with brute force: `grid_core::intersect_triangle` against
//! every triangle.
//!
//! The bytes are decoded, never rejected (missing bytes read as 0):
//! - flags: layout (hashed/dense), how coordinates are read (small
//!   integers with many coincident vertices, 16-bit fixed point, raw f32
//!   bits, or corners drawn from a small pool of shared vertices, which
//!   makes shared edges and coincident triangles), explicit or automatic
//!   resolution;
//! - a power-of-two scale from 2^-24 to 2^23 and a translation up to about
//!   2^38 from the origin, so the same shapes appear at 1e-7 and at 1e7,
//!   far from the origin;
//! - up to 48 triangles, then up to 32 rays: free, or aimed exactly at a
//!   vertex, an edge midpoint or an interior point of a triangle, from near
//!   or far, optionally axis-parallel, with one of several intervals
//!   (including `tmax` ending exactly on the target).
//!
//! The properties: building never panics (an error is allowed only for
//! input the API documents as refused); the grid passes `validate`;
//! `closest_hit` returns exactly brute force's nearest t (or both miss) —
//! ignoring false hits of the f32 triangle test outside the grid box, see
//! below — and `any_hit` agrees with it.

#![no_main]

use glam::Vec3;
use grid_core::{GridSpec, Layout, Ray, Scratch, intersect_triangle};
use libfuzzer_sys::fuzz_target;
use grid_build::{BuildOptions, build_grid, empty_bounds, grid_bounds};

/// Most triangles per input: brute force stays cheap.
const MAX_TRIANGLES: u8 = 48;
/// Most rays per input.
const MAX_RAYS: usize = 32;
/// Shared-vertex pool size for the pool coordinate mode.
const POOL: usize = 8;
/// Rays from further than this many box diagonals are not compared with
/// brute force (the decoder's own far rays come from up to 4096 scene sizes
/// away; raw coordinates from anywhere).
const FAR_LIMIT: f64 = 64.0;
/// Largest explicit resolution per axis.
const MAX_AXIS: u8 = 48;

/// The input as a stream; reads past the end give zeros.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
}

/// How coordinates are decoded.
#[derive(Clone, Copy)]
enum Coords {
    /// i8 / 8: a coarse lattice, many coincident and axis-aligned corners.
    Small,
    /// i16 / 256.
    Fixed,
    /// Raw f32 bits (non-finite values become 0), unscaled.
    Raw,
    /// Corners chosen from a pool of [`POOL`] `Fixed` vertices.
    Pool,
}

struct Decoder<'a> {
    bytes: Bytes<'a>,
    coords: Coords,
    scale: f32,
    shift: Vec3,
    pool: Vec<Vec3>,
}

impl Decoder<'_> {
    fn coordinate(&mut self, coords: Coords) -> f32 {
        match coords {
            Coords::Small => f32::from(self.bytes.u8() as i8) / 8.0,
            Coords::Fixed | Coords::Pool => f32::from(self.bytes.u16() as i16) / 256.0,
            Coords::Raw => {
                let x = f32::from_bits(self.bytes.u32());
                if x.is_finite() { x } else { 0.0 }
            }
        }
    }

    /// A point in scene space: decoded, scaled and translated (raw points
    /// are used as they are).
    fn point(&mut self, coords: Coords) -> Vec3 {
        let p = Vec3::new(
            self.coordinate(coords),
            self.coordinate(coords),
            self.coordinate(coords),
        );
        match coords {
            Coords::Raw => p,
            _ => {
                let q = p * self.scale + self.shift;
                if q.is_finite() { q } else { self.shift }
            }
        }
    }

    fn vertex(&mut self) -> Vec3 {
        match self.coords {
            Coords::Pool => {
                if self.pool.is_empty() {
                    for _ in 0..POOL {
                        let p = self.point(Coords::Fixed);
                        self.pool.push(p);
                    }
                }
                self.pool[usize::from(self.bytes.u8()) % POOL]
            }
            c => self.point(c),
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut bytes = Bytes(data);
    let flags = bytes.u8();
    let layout = if flags & 1 == 0 {
        Layout::Hashed
    } else {
        Layout::Dense
    };
    let coords = match (flags >> 1) & 3 {
        0 => Coords::Small,
        1 => Coords::Fixed,
        2 => Coords::Raw,
        _ => Coords::Pool,
    };
    let explicit_resolution = flags & 8 != 0;
    let scale = 2f32.powi(i32::from(bytes.u8() % 48) - 24);
    let shift_unit = 2f32.powi(i32::from(bytes.u8() % 40) - 8);
    let shift = Vec3::new(
        f32::from(bytes.u8() as i8),
        f32::from(bytes.u8() as i8),
        f32::from(bytes.u8() as i8),
    ) * shift_unit;
    let resolution = [bytes.u8(), bytes.u8(), bytes.u8()].map(|b| 1 + u32::from(b % MAX_AXIS));
    let target_voxels = 1 + 4 * u64::from(bytes.u8()).pow(2);
    let count = bytes.u8() % (MAX_TRIANGLES + 1);

    let mut d = Decoder {
        bytes,
        coords,
        scale,
        shift,
        pool: Vec::new(),
    };
    let triangles: Vec<[Vec3; 3]> = (0..count)
        .map(|_| [d.vertex(), d.vertex(), d.vertex()])
        .collect();

    let bounds = match grid_bounds(&triangles, &[]) {
        Some(b) => b,
        None if triangles.is_empty() => empty_bounds(),
        // Raw coordinates near f32::MAX: the padded box is not finite.
        None => return,
    };
    let spec = if explicit_resolution {
        GridSpec::new(bounds, resolution)
    } else {
        GridSpec::cubic(bounds, target_voxels)
    };
    // A box whose extent overflows f32 (raw coordinates of opposite sign
    // near f32::MAX) is refused with BadBounds; nothing else may fail.
    let spec = match spec {
        Ok(s) => s,
        Err(e) => {
            assert!(!bounds.extent().is_finite(), "{e} for {bounds:?}");
            return;
        }
    };
    let options = BuildOptions {
        layout,
        ..BuildOptions::default()
    };
    let grid = build_grid(triangles.clone(), vec![], spec, &options)
        .unwrap_or_else(|e| panic!("build failed: {e}"));
    grid.validate()
        .unwrap_or_else(|e| panic!("invalid grid: {e}"));

    let mut scratch = Scratch::new();
    for _ in 0..MAX_RAYS {
        if d.bytes.0.is_empty() {
            break;
        }
        let kind = d.bytes.u8();
        let far = [1.0f32, 4.0, 64.0, 4096.0][usize::from((kind >> 2) & 3)];
        let origin_coords = match coords {
            Coords::Pool => Coords::Fixed,
            c => c,
        };
        let o = d.point(origin_coords);
        let o = if matches!(coords, Coords::Raw) {
            o
        } else {
            (o - shift) * far + shift
        };
        let pick = usize::from(d.bytes.u8());
        let direction = match (kind & 3, triangles.get(pick % triangles.len().max(1))) {
            (1, Some(t)) => t[pick / 64 % 3] - o,
            (2, Some(t)) => (t[pick / 64 % 3] + t[(pick / 64 + 1) % 3]) * 0.5 - o,
            (3, Some(t)) => {
                let (a, b) = (
                    f32::from(d.bytes.u8()) / 255.0,
                    f32::from(d.bytes.u8()) / 255.0,
                );
                let (a, b) = if a + b > 1.0 {
                    (1.0 - a, 1.0 - b)
                } else {
                    (a, b)
                };
                t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b - o
            }
            _ => d.point(origin_coords) - o,
        };
        let mut direction = direction;
        if kind & 16 != 0 {
            let mask = d.bytes.u8() % 7;
            for a in 0..3 {
                if mask & (1 << a) != 0 {
                    direction[a] = 0.0;
                }
            }
        }
        let (tmin, tmax) = match (kind >> 5) & 3 {
            0 => (0.0, f32::INFINITY),
            1 => {
                let tmin = f32::from(d.bytes.u8()) / 64.0;
                (tmin, tmin + f32::from(d.bytes.u8()) / 16.0)
            }
            2 => (0.0, 1.0),
            _ => (f32::MIN_POSITIVE, f32::INFINITY),
        };
        let Ok(ray) = Ray::new(o, direction, tmin, tmax) else {
            continue;
        };
        // Brute force over every triangle, and over the hits whose point lies
        // in the grid's box. They differ only for a false hit outside the
        // box: the triangle test works on f32 vertices translated to the
        // origin, so from an origin D away it can accept a ray passing up to
        // about ulp(D) outside the triangle (a miss by 16000 units from 1e12
        // away; see docs/robustness.md). The grid sees only its box, where
        // every real hit lies; it must give one of the two answers.
        let b = spec.bounds();
        let (lo, hi) = (b.min().as_dvec3(), b.max().as_dvec3());
        let point = |t: f32| ray.origin().as_dvec3() + ray.direction().as_dvec3() * f64::from(t);
        let hits: Vec<(f32, usize)> = triangles
            .iter()
            .enumerate()
            .filter_map(|(i, t)| intersect_triangle(&ray, t).map(|h| (h.t, i)))
            .collect();
        let nearest =
            |h: &mut dyn Iterator<Item = &(f32, usize)>| h.map(|x| x.0).min_by(f32::total_cmp);
        let brute = nearest(&mut hits.iter());
        let in_box = nearest(&mut hits.iter().filter(|x| {
            let p = point(x.0);
            p.cmpge(lo).all() && p.cmple(hi).all()
        }));
        let hit = grid.closest_hit(&ray, &mut scratch);
        let any = grid.any_hit(&ray, &mut scratch);
        // Compared only from within FAR_LIMIT box diagonals: from further
        // away the f32 triangle test's error (about ulp of the distance)
        // near a triangle's boundary exceeds the builder's overlap margin,
        // so brute force can report a hit on a ray passing beside the
        // triangle, in voxels where it is rightly not listed (found: a ray
        // from 3.7e5 diagonals away 16 units off an edge); beyond 2^52 the
        // walk cannot place the ray at all. There only the absence of
        // panics is checked. See docs/robustness.md.
        let o = ray.origin().as_dvec3();
        if (o - o.clamp(lo, hi)).length() > FAR_LIMIT * (hi - lo).length() {
            continue;
        }
        let got = hit.map(|h| h.t);
        assert!(
            got == brute || got == in_box,
            "closest hit differs from brute force: {ray:?}, grid {hit:?}, brute force {brute:?} (in the box {in_box:?}), hits {hits:?}, spec {spec:?}, triangles {:?}",
            hits.iter().map(|h| triangles[h.1]).collect::<Vec<_>>()
        );
        if let Some(h) = hit {
            let own = intersect_triangle(&ray, &triangles[h.primitive as usize]).map(|x| x.t);
            assert_eq!(
                own,
                Some(h.t),
                "the reported primitive is not hit at t: {ray:?} {h:?}"
            );
        }
        assert!(
            (any || in_box.is_none()) && (!any || brute.is_some()),
            "any hit {any} differs from brute force {brute:?} (in the box {in_box:?}): {ray:?}, spec {spec:?}"
        );
    }
});
