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
use grid_core::{Hit, PACKET_RAYS, Ray, Scratch};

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
    /// One surface's light terms ([`Tracer::shade`]), kept to reuse the
    /// memory.
    terms: Vec<LightTerm>,
    /// A packet's light terms and where each of its surfaces' start
    /// ([`Tracer::primaries`]).
    packet_terms: Vec<LightTerm>,
    packet_starts: Vec<usize>,
    /// A packet's shadow rays, light by light: the term each is for, the
    /// rays, and the answers.
    shadow_terms: Vec<usize>,
    shadow_rays: Vec<Ray>,
    shadow_hits: Vec<bool>,
    /// Per packet term, whether its shadow ray is blocked.
    blocked: Vec<bool>,
}

impl<'a> Tracer<'a> {
    /// A tracer over `scene` writing into `scratch`.
    pub(crate) fn new(scene: &'a Scene, options: Options, scratch: &'a mut Scratch) -> Tracer<'a> {
        Tracer {
            scene,
            options,
            scratch,
            rays: 0,
            terms: Vec::new(),
            packet_terms: Vec::new(),
            packet_starts: Vec::new(),
            shadow_terms: Vec::new(),
            shadow_rays: Vec::new(),
            shadow_hits: Vec::new(),
            blocked: Vec::new(),
        }
    }

    /// Traces a camera ray (unit direction), counting the traversal
    /// operations, and computes what `aov` needs of it.
    pub(crate) fn primary(&mut self, ray: &Ray, aov: Aov) -> Sample {
        let before = self.scratch.stats();
        let hit = self.scene.grid().closest_hit_counted(ray, self.scratch);
        let counts = self.scratch.stats() - before;
        self.rays += 1;
        let colour = match hit {
            Some(hit) if aov == Aov::Shaded => {
                self.shade(ray.origin(), ray.direction(), &hit, 0, 1.0)
            }
            _ => self.unshaded(ray, hit.as_ref(), aov),
        };
        Sample {
            colour,
            depth: hit.map_or(f32::INFINITY, |h| h.t),
            steps: saturate(counts.voxels_stepped),
            tests: saturate(counts.initial_tests + counts.repeated_checks),
        }
    }

    /// [`Tracer::primary`] for up to [`PACKET_RAYS`] camera rays from
    /// neighbouring pixels, written to `samples`: the same colours and
    /// depths bit for bit, found with the camera rays walked as a packet
    /// ([`grid_core::Grid::closest_hits`]) and the shadow rays from their
    /// hits as a packet per light (`any_hits`; reflected and refracted rays
    /// are traced alone). Steps and tests are not counted (0).
    ///
    /// # Panics
    /// If `samples` and `rays` differ in length or hold more than
    /// [`PACKET_RAYS`].
    pub(crate) fn primaries(&mut self, rays: &[Ray], aov: Aov, samples: &mut [Sample]) {
        assert!(rays.len() == samples.len() && rays.len() <= PACKET_RAYS);
        let mut hits = [None; PACKET_RAYS];
        let hits = &mut hits[..rays.len()];
        self.scene.grid().closest_hits(rays, hits, self.scratch);
        self.rays += rays.len() as u64;
        if aov != Aov::Shaded {
            for ((ray, hit), sample) in rays.iter().zip(&*hits).zip(samples) {
                *sample = Sample {
                    colour: self.unshaded(ray, hit.as_ref(), aov),
                    depth: hit.map_or(f32::INFINITY, |h| h.t),
                    steps: 0,
                    tests: 0,
                };
            }
            return;
        }
        // Every lit surface's light terms (Tracer::shade's), then their
        // shadow rays light by light, so that each light's rays from
        // neighbouring hit points go through the grid as one packet.
        let mut terms = std::mem::take(&mut self.packet_terms);
        terms.clear();
        self.packet_starts.clear();
        let mut ats = [None; PACKET_RAYS];
        for ((ray, hit), slot) in rays.iter().zip(&*hits).zip(&mut ats) {
            self.packet_starts.push(terms.len());
            if let Some(hit) = hit {
                let at = self.at(ray.origin(), ray.direction(), hit);
                if at.m.lit {
                    self.light_terms(&at, ray.direction(), 0, &mut terms);
                }
                *slot = Some(at);
            }
        }
        self.packet_starts.push(terms.len());
        self.shadow_terms.clear();
        self.shadow_terms
            .extend((0..terms.len()).filter(|&k| terms[k].shadow.is_some()));
        // (light, term) keys are unique: the unstable sort is deterministic.
        self.shadow_terms
            .sort_unstable_by_key(|&k| (terms[k].light, k));
        self.shadow_rays.clear();
        self.shadow_rays
            .extend(self.shadow_terms.iter().filter_map(|&k| terms[k].shadow));
        self.shadow_hits.clear();
        self.shadow_hits.resize(self.shadow_rays.len(), false);
        self.scene
            .grid()
            .any_hits(&self.shadow_rays, &mut self.shadow_hits, self.scratch);
        self.rays += self.shadow_rays.len() as u64;
        self.blocked.clear();
        self.blocked.resize(terms.len(), false);
        for (&k, &hit) in self.shadow_terms.iter().zip(&self.shadow_hits) {
            self.blocked[k] = hit;
        }
        for (i, ((ray, hit), sample)) in rays.iter().zip(&*hits).zip(samples).enumerate() {
            let colour = match &ats[i] {
                None => self.scene.background(),
                Some(at) => {
                    let d = ray.direction();
                    if at.m.lit {
                        // Tracer::visible's sum, with the answers above.
                        let mut direct = Vec3::ZERO;
                        let own = self.packet_starts[i]..self.packet_starts[i + 1];
                        for (term, &blocked) in terms[own.clone()].iter().zip(&self.blocked[own]) {
                            if !blocked {
                                direct += term.contribution;
                            }
                        }
                        self.finish(at, d, direct, 0, 1.0)
                    } else {
                        at.m.emission + at.m.diffuse
                    }
                }
            };
            *sample = Sample {
                colour,
                depth: hit.map_or(f32::INFINITY, |h| h.t),
                steps: 0,
                tests: 0,
            };
        }
        self.packet_terms = terms;
    }

    /// A camera ray's colour in the AOVs that shade nothing: the
    /// background or black for a miss, the normal's colour, or black (the
    /// depth and heatmap AOVs are coloured from the whole frame).
    fn unshaded(&self, ray: &Ray, hit: Option<&Hit>, aov: Aov) -> Vec3 {
        match (hit, aov) {
            (None, Aov::Shaded) => self.scene.background(),
            (Some(hit), Aov::Normal) => {
                let n = self
                    .scene
                    .surface(ray.direction(), ray.origin(), hit)
                    .shading;
                (n * 0.5 + 0.5).map(srgb_to_linear)
            }
            _ => Vec3::ZERO,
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

    /// Whether anything blocks the shadow ray `ray`.
    fn occluded(&mut self, ray: &Ray) -> bool {
        self.rays += 1;
        self.scene.grid().any_hit(ray, self.scratch)
    }

    /// The radiance leaving `hit` of the ray from `origin` along unit `d`
    /// back towards its origin.
    fn shade(&mut self, origin: Vec3, d: Vec3, hit: &Hit, depth: u32, weight: f32) -> Vec3 {
        let at = self.at(origin, d, hit);
        if !at.m.lit {
            return at.m.emission + at.m.diffuse;
        }
        let mut terms = std::mem::take(&mut self.terms);
        terms.clear();
        self.light_terms(&at, d, depth, &mut terms);
        let direct = self.visible(&terms);
        self.terms = terms;
        self.finish(&at, d, direct, depth, weight)
    }

    /// The surface and material at `hit` (the first half of
    /// [`Tracer::shade`]).
    fn at(&self, origin: Vec3, d: Vec3, hit: &Hit) -> At {
        let s = self.scene.surface(d, origin, hit);
        let m = *self.scene.shading(s.material);
        let transparency = if self.options.refraction {
            m.transparency
        } else {
            0.0
        };
        let opacity = 1.0 - transparency;
        At {
            s,
            m,
            transparency,
            opacity,
            diffuse: m.diffuse * opacity,
        }
    }

    /// The sum of the contributions of `terms` whose light is not
    /// shadowed, in their order (so the sum is the same bit for bit
    /// whether the shadow rays are traced here or in a packet before).
    fn visible(&mut self, terms: &[LightTerm]) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for term in terms {
            if !term.shadow.is_some_and(|ray| self.occluded(&ray)) {
                sum += term.contribution;
            }
        }
        sum
    }

    /// The rest of [`Tracer::shade`] once the direct light is known:
    /// emission, ambient, `direct`, and the reflected and refracted rays.
    fn finish(&mut self, at: &At, d: Vec3, direct: Vec3, depth: u32, weight: f32) -> Vec3 {
        let (s, m) = (&at.s, &at.m);
        let (transparency, opacity) = (at.transparency, at.opacity);
        let mut colour = m.emission;
        colour += self.scene.ambient() * at.diffuse;
        colour += direct;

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

    /// What the point lights and the headlight could give the lit surface
    /// `at`, `depth` bounces after the primary hit, appended to `terms`:
    /// the diffuse term (Kd / π, weighted by opacity) plus the highlight,
    /// times irradiance, for every light in front of the surface, each
    /// with the shadow ray that decides whether it arrives.
    fn light_terms(&self, at: &At, d: Vec3, depth: u32, terms: &mut Vec<LightTerm>) {
        let (s, m) = (&at.s, &at.m);
        let diffuse = at.diffuse * std::f32::consts::FRAC_1_PI;
        let highlight = m.highlight && m.specular.max_element() > 0.0;
        if !highlight && diffuse.max_element() <= 0.0 {
            return;
        }
        let scene = self.scene;
        let mut from = None;
        let mut shadow_ray = |to: Vec3| {
            let origin =
                *from.get_or_insert_with(|| offset_ray_origin(s.point, s.geometric, s.magnitude));
            Ray::new(origin, to - origin, SECONDARY_TMIN, SHADOW_RAY_END).ok()
        };
        for (light, l) in scene.lights().iter().zip(0u32..) {
            let to_light = light.position - s.point;
            let distance_squared = to_light.dot(to_light);
            let Some((brdf, cos)) = reflected(s, d, diffuse, m, highlight, to_light) else {
                continue;
            };
            let contribution = brdf * light.intensity * (cos / distance_squared);
            if !contribution.is_finite() || contribution.max_element() <= 0.0 {
                continue;
            }
            terms.push(LightTerm {
                light: l,
                contribution,
                shadow: if self.options.shadows {
                    shadow_ray(light.position)
                } else {
                    None
                },
            });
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
                let shadowed = depth > 0 && self.options.shadows;
                terms.push(LightTerm {
                    light: u32::try_from(scene.lights().len()).unwrap_or(u32::MAX),
                    contribution,
                    shadow: if shadowed { shadow_ray(eye) } else { None },
                });
            }
        }
    }
}

/// A hit's surface and material, with the weights [`Tracer::shade`] needs.
#[derive(Clone, Copy)]
struct At {
    s: Surface,
    m: Shading,
    /// The material's transparency, 0 when refraction is off.
    transparency: f32,
    opacity: f32,
    /// Kd weighted by opacity.
    diffuse: Vec3,
}

/// One light's share of a surface's direct light: what it adds if nothing
/// blocks `shadow` (no ray: nothing can).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightTerm {
    /// The light's index in [`Scene::lights`] (the headlight after them):
    /// the shadow rays of a packet are traced light by light.
    light: u32,
    contribution: Vec3,
    shadow: Option<Ray>,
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
