//! Whitted-style shading (T. Whitted, "An Improved Illumination Model for
//! Shaded Display", CACM 1980): at each hit, emission, an ambient term,
//! Lambert diffuse and a Blinn-Phong highlight from every point light (and
//! the headlight at the eye, for scenes without emitters) not blocked by a
//! shadow ray, plus recursively traced mirror reflection and
//! Fresnel-weighted refraction, up to a depth limit.
//!
//! Radiometry: the diffuse BRDF is Kd / π and the highlight the normalised
//! Blinn-Phong lobe Ks (Ns + 8) / (8π) cosᴺˢ θh; a light of intensity I at
//! distance r adds BRDF · I cos θ / r². Invariants: no allocation per ray;
//! everything a ray writes is in the tracer's [`Scratch`]; the result for a
//! pixel depends on nothing but the pixel (no random numbers, no state
//! carried between rays other than the mailbox, which only saves work).

use glam::Vec3;
use grid_core::{Hit, Ray, Scratch};

use crate::frame::{Aov, srgb_to_linear};
use crate::offset::offset_ray_origin;
use crate::optics::{fresnel_dielectric, normalize, reflect, refract};
use crate::world::{Scene, Shading, Surface};

/// Where a shadow ray stops, as a fraction of the way to the light (the ray
/// runs from the surface to the light over t in [0, 1]). A light made by
/// `lights_from_emitters` sits on its emitter's surface, which the shadow ray
/// meets at t = 1 up to f32 rounding (about 1e-7); stopping 2⁻¹³ (0.012%)
/// short keeps that surface from shadowing its own light, at any scale,
/// and misses only blockers closer to the light than 0.012% of its
/// distance.
const SHADOW_RAY_END: f32 = 1.0 - 1.0 / 8192.0;

/// Where secondary rays start counting hits. Not an offset in scene units
/// (that is `offset_ray_origin`'s job, and it is far larger than this at
/// any scale): `grid-core` rounds a hit's t from f64 to f32 before checking
/// it against the interval, so the surface a ray starts just in front of,
/// at t of order -1e-50, comes back as t = -0.0, which a `tmin` of 0 would
/// accept. The smallest normal f32 rejects that and nothing real.
const SECONDARY_TMIN: f32 = f32::MIN_POSITIVE;

/// Secondary rays whose contribution to the pixel would be weighted by less
/// than this are not traced: under a quarter of one 8-bit display step of a
/// white pixel.
const MIN_RAY_WEIGHT: f32 = 1.0 / 1024.0;

/// What to trace, from the render settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Options {
    /// Trace shadow rays (otherwise every light is visible).
    pub(crate) shadows: bool,
    /// Trace mirror and Fresnel reflections.
    pub(crate) reflections: bool,
    /// Trace refraction (otherwise transparent materials are opaque).
    pub(crate) refraction: bool,
    /// Bounces allowed after the primary hit.
    pub(crate) max_depth: u32,
    /// The camera's eye: where the headlight is.
    pub(crate) eye: Vec3,
}

/// One primary ray's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    /// Linear colour for the AOV (shaded radiance before exposure, or the
    /// normal's display colour); black for the AOVs coloured afterwards.
    pub(crate) colour: Vec3,
    /// Distance to the hit, `+inf` for a miss.
    pub(crate) depth: f32,
    /// Voxels stepped.
    pub(crate) steps: u32,
    /// Intersection tests (initial + repeated).
    pub(crate) tests: u32,
}

/// Traces the rays of one tile.
pub(crate) struct Tracer<'a> {
    scene: &'a Scene,
    options: Options,
    scratch: &'a mut Scratch,
    /// Rays traced so far, of every kind.
    pub(crate) rays: u64,
}

impl<'a> Tracer<'a> {
    /// A tracer over `scene` writing into `scratch`.
    pub(crate) fn new(scene: &'a Scene, options: Options, scratch: &'a mut Scratch) -> Tracer<'a> {
        Tracer {
            scene,
            options,
            scratch,
            rays: 0,
        }
    }

    /// Traces a camera ray (unit direction), counting the traversal
    /// operations, and computes what `aov` needs of it.
    pub(crate) fn primary(&mut self, ray: &Ray, aov: Aov) -> Sample {
        let before = self.scratch.stats();
        let hit = self.scene.grid().closest_hit_counted(ray, self.scratch);
        let counts = self.scratch.stats() - before;
        self.rays += 1;
        let steps = saturate(counts.voxels_stepped);
        let tests = saturate(counts.initial_tests + counts.repeated_checks);
        let d = ray.direction();
        let (colour, depth) = match hit {
            None => {
                let colour = if aov == Aov::Shaded {
                    self.scene.background()
                } else {
                    Vec3::ZERO
                };
                (colour, f32::INFINITY)
            }
            Some(hit) => {
                let colour = match aov {
                    Aov::Shaded => self.shade(ray.origin(), d, &hit, 0, 1.0),
                    Aov::Normal => {
                        let n = self.scene.surface(d, ray.origin(), &hit).shading;
                        (n * 0.5 + 0.5).map(srgb_to_linear)
                    }
                    Aov::Depth | Aov::Steps | Aov::Tests => Vec3::ZERO,
                };
                (colour, hit.t)
            }
        };
        Sample {
            colour,
            depth,
            steps,
            tests,
        }
    }

    /// Radiance arriving at `origin` from direction `-d` (unit `d`), after
    /// `depth` bounces, for a ray whose contribution is weighted by
    /// `weight`.
    fn radiance(&mut self, origin: Vec3, d: Vec3, depth: u32, weight: f32) -> Vec3 {
        let Ok(ray) = Ray::new(origin, d, SECONDARY_TMIN, f32::INFINITY) else {
            return Vec3::ZERO;
        };
        self.rays += 1;
        match self.scene.grid().closest_hit(&ray, self.scratch) {
            Some(hit) => self.shade(origin, d, &hit, depth, weight),
            None => self.scene.background(),
        }
    }

    /// Whether anything lies between `from` and just short of `to`.
    fn occluded(&mut self, from: Vec3, to: Vec3) -> bool {
        let Ok(ray) = Ray::new(from, to - from, SECONDARY_TMIN, SHADOW_RAY_END) else {
            return false;
        };
        self.rays += 1;
        self.scene.grid().any_hit(&ray, self.scratch)
    }

    /// The radiance leaving `hit` of the ray from `origin` along unit `d`
    /// back towards its origin.
    fn shade(&mut self, origin: Vec3, d: Vec3, hit: &Hit, depth: u32, weight: f32) -> Vec3 {
        let scene = self.scene;
        let s = scene.surface(d, origin, hit);
        let m = *scene.shading(s.material);
        let mut colour = m.emission;
        if !m.lit {
            return colour + m.diffuse;
        }
        let transparency = if self.options.refraction {
            m.transparency
        } else {
            0.0
        };
        let opacity = 1.0 - transparency;
        let diffuse = m.diffuse * opacity;
        colour += scene.ambient() * diffuse;
        colour += self.direct(&s, d, diffuse * std::f32::consts::FRAC_1_PI, &m, depth);

        if depth >= self.options.max_depth {
            return colour;
        }
        // Weights of the reflected and the refracted ray.
        let mut reflected = Vec3::ZERO;
        if self.options.reflections && m.mirror {
            reflected += m.specular * opacity;
        }
        let mut refracted = None;
        if transparency > 0.0 {
            let eta = if s.front { 1.0 / m.ior } else { m.ior };
            let (cos_i, normal) = match -d.dot(s.shading) {
                c if c > 0.0 => (c, s.shading),
                _ => (-d.dot(s.geometric), s.geometric),
            };
            let fresnel = fresnel_dielectric(cos_i, eta);
            if self.options.reflections {
                reflected += Vec3::splat(transparency * fresnel);
            }
            let through = transparency * (1.0 - fresnel);
            if through * weight > MIN_RAY_WEIGHT {
                // With an interpolated normal the refracted ray can come out
                // on the incoming side; the geometric normal never does that.
                refracted = refract(d, normal, eta)
                    .filter(|t| t.dot(s.geometric) < 0.0)
                    .or_else(|| refract(d, s.geometric, eta))
                    .map(|t| (t, through));
            }
        }
        let reflected_weight = reflected.max_element() * weight;
        if reflected_weight > MIN_RAY_WEIGHT {
            let mut r = reflect(d, s.shading);
            if r.dot(s.geometric) <= 0.0 {
                r = reflect(d, s.geometric);
            }
            let from = offset_ray_origin(s.point, s.geometric, s.magnitude);
            colour += reflected * self.radiance(from, r, depth + 1, reflected_weight);
        }
        if let Some((t, through)) = refracted {
            let from = offset_ray_origin(s.point, -s.geometric, s.magnitude);
            colour += through * self.radiance(from, t, depth + 1, through * weight);
        }
        colour
    }

    /// Light from the point lights and the headlight: `diffuse` (Kd / π,
    /// already weighted by opacity) plus the highlight, times irradiance,
    /// for every light in front of the surface and not shadowed, at a hit
    /// `depth` bounces after the primary one.
    fn direct(&mut self, s: &Surface, d: Vec3, diffuse: Vec3, m: &Shading, depth: u32) -> Vec3 {
        let highlight = m.highlight && m.specular.max_element() > 0.0;
        if !highlight && diffuse.max_element() <= 0.0 {
            return Vec3::ZERO;
        }
        let scene = self.scene;
        let mut from = None;
        let mut sum = Vec3::ZERO;
        for light in scene.lights() {
            let to_light = light.position - s.point;
            let distance_squared = to_light.dot(to_light);
            let Some((brdf, cos)) = reflected(s, d, diffuse, m, highlight, to_light) else {
                continue;
            };
            let contribution = brdf * light.intensity * (cos / distance_squared);
            if !contribution.is_finite() || contribution.max_element() <= 0.0 {
                continue;
            }
            if self.options.shadows {
                let origin = *from
                    .get_or_insert_with(|| offset_ray_origin(s.point, s.geometric, s.magnitude));
                if self.occluded(origin, light.position) {
                    continue;
                }
            }
            sum += contribution;
        }
        let headlight = scene.headlight();
        if headlight.max_element() > 0.0 {
            let eye = self.options.eye;
            // Irradiance π · headlight at any distance: a white Lambertian
            // surface facing the eye reflects radiance `headlight`.
            let contribution = reflected(s, d, diffuse, m, highlight, eye - s.point)
                .map(|(brdf, cos)| brdf * headlight * (cos * std::f32::consts::PI))
                .filter(|c| c.is_finite() && c.max_element() > 0.0);
            if let Some(contribution) = contribution {
                // A primary hit is the closest thing on the segment from the
                // eye, so nothing blocks the headlight there; only the hits
                // of reflected and refracted rays need a shadow ray.
                let visible = depth == 0 || !self.options.shadows || {
                    let origin = *from.get_or_insert_with(|| {
                        offset_ray_origin(s.point, s.geometric, s.magnitude)
                    });
                    !self.occluded(origin, eye)
                };
                if visible {
                    sum += contribution;
                }
            }
        }
        sum
    }
}

/// The BRDF and cos θ at surface `s` seen along unit `d`, for light
/// arriving from `to_light` (not normalised): `None` if the light is behind
/// the geometric or the shading normal.
fn reflected(
    s: &Surface,
    d: Vec3,
    diffuse: Vec3,
    m: &Shading,
    highlight: bool,
    to_light: Vec3,
) -> Option<(Vec3, f32)> {
    let l = normalize(to_light)?;
    // A light behind the geometric surface cannot reach it, whatever the
    // interpolated normal says.
    if l.dot(s.geometric) <= 0.0 {
        return None;
    }
    let cos = l.dot(s.shading);
    if cos <= 0.0 {
        return None;
    }
    let mut brdf = diffuse;
    if highlight {
        let c = normalize(l - d).map_or(0.0, |h| h.dot(s.shading));
        if c > 0.0 {
            brdf += m.specular * (m.highlight_norm * c.powf(m.shininess));
        }
    }
    Some((brdf, cos))
}

/// A counter as `u32`, held at `u32::MAX`.
fn saturate(n: u64) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}
