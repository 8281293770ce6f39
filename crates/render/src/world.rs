//! What rendering needs besides the camera: the grid to trace, the mesh it
//! was built from (for materials, vertex normals and faces), point lights,
//! a headlight, an ambient level and a background colour; and the surface
//! at a hit.
//!
//! Not from the paper. Invariants of a [`Scene`]: every primitive number of
//! the grid is a number of the mesh ([`scene::Mesh::primitive`]): a
//! triangle's is its PROTOCOL number, a polygon's names a face with the
//! same number of corners; every light is finite; every shading material
//! (MTL values sanitised once) is finite.

use std::fmt;
use std::sync::Arc;

use glam::{DVec3, Vec3};
use grid_core::{Aabb, Grid, Hit};
use scene::{
    HEADLIGHT_EXPOSURE, Material, Mesh, MeshGrid, MeshPrimitive, PointLight, default_light,
    lights_from_emitters,
};

use crate::optics::normalize;

/// The ambient level, as a fraction of the light a white surface at the
/// scene centre receives from all lights: enough that shadows show shape
/// instead of black, little enough that they read as shadows.
const AMBIENT_FRACTION: f32 = 0.08;

/// Background radiance: a dark blue-grey, so that black objects and the
/// silhouette of the model stay visible.
pub const DEFAULT_BACKGROUND: Vec3 = Vec3::new(0.02, 0.025, 0.035);

/// The largest Blinn-Phong exponent used: `powf` with larger ones only
/// underflows, and MTL files sometimes carry huge `Ns` values for mirrors.
const MAX_SHININESS: f32 = 1e4;

/// Why a grid and a mesh do not belong together: a stored primitive whose
/// number ([`grid_core::Hit::primitive`]) names nothing of that kind in the
/// mesh ([`scene::Mesh::primitive`]).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum SceneMismatch {
    /// A triangle of the grid whose number is no triangle of the mesh.
    Triangle {
        /// The triangle's place among the grid's stored triangles.
        stored: usize,
        /// Its number.
        number: u32,
    },
    /// A polygon of the grid whose number is no face of the mesh, or a
    /// face with another number of corners.
    Polygon {
        /// The polygon's place among the grid's stored polygons.
        stored: usize,
        /// Its number.
        number: u32,
    },
}

impl fmt::Display for SceneMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SceneMismatch::Triangle { stored, number } => write!(
                f,
                "grid triangle {stored} has number {number}, which is no triangle of the mesh: they were not built from each other"
            ),
            SceneMismatch::Polygon { stored, number } => write!(
                f,
                "grid polygon {stored} has number {number}, which is no face of the mesh with its number of corners"
            ),
        }
    }
}

impl std::error::Error for SceneMismatch {}

/// A material as the shader uses it: MTL values sanitised and the
/// illumination model decoded once, not per hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Shading {
    /// `Kd`.
    pub(crate) diffuse: Vec3,
    /// `Ks`: highlight colour and, where the model says so, mirror weight.
    pub(crate) specular: Vec3,
    /// `Ns`, clamped to [0, `MAX_SHININESS`].
    pub(crate) shininess: f32,
    /// (Ns + 8) / (8π): normalises the Blinn-Phong lobe so a highlight
    /// neither vanishes nor blows up as `Ns` changes.
    pub(crate) highlight_norm: f32,
    /// `Ke`, added as is.
    pub(crate) emission: Vec3,
    /// `Ni` (1 if not positive and finite).
    pub(crate) ior: f32,
    /// Weight of the transmitting (Fresnel) layer: 1 - `d`, or 1 for an
    /// opaque-`d` material whose `illum` model is a refracting one.
    pub(crate) transparency: f32,
    /// False for `illum 0`: a constant colour, no lighting.
    pub(crate) lit: bool,
    /// False for `illum 0` and `1`: no highlight.
    pub(crate) highlight: bool,
    /// Whether `Ks` also weighs a mirror reflection: `illum` 3 and above,
    /// or no `illum` given.
    pub(crate) mirror: bool,
}

impl Shading {
    /// The shading form of `m`. Following the MTL illumination models:
    /// 0 constant `Kd`; 1 diffuse; 2 plus highlight; 3 and up plus mirror
    /// reflection; 4, 6, 7 and 9 transparent (refracting with Fresnel)
    /// even when `d` is 1. `d` < 1 makes any model partly transparent.
    /// `Tf` and `Ka` are not used.
    pub(crate) fn new(m: &Material) -> Shading {
        let colour = |c: Vec3| {
            if c.is_finite() {
                c.max(Vec3::ZERO)
            } else {
                Vec3::ZERO
            }
        };
        let shininess = if m.shininess.is_finite() {
            m.shininess.clamp(0.0, MAX_SHININESS)
        } else {
            Material::default().shininess
        };
        let ior = if m.ior.is_finite() && m.ior > 0.0 {
            m.ior
        } else {
            1.0
        };
        let dissolve = if m.dissolve.is_finite() {
            m.dissolve.clamp(0.0, 1.0)
        } else {
            1.0
        };
        let refracting_model = matches!(m.illum, Some(4 | 6 | 7 | 9));
        let transparency = if dissolve < 1.0 {
            1.0 - dissolve
        } else if refracting_model {
            1.0
        } else {
            0.0
        };
        Shading {
            diffuse: colour(m.diffuse),
            specular: colour(m.specular),
            shininess,
            highlight_norm: (shininess + 8.0) / (8.0 * std::f32::consts::PI),
            emission: colour(m.emission),
            ior,
            transparency,
            lit: m.illum != Some(0),
            highlight: !matches!(m.illum, Some(0 | 1)),
            mirror: !matches!(m.illum, Some(0..=2)),
        }
    }
}

/// The surface at a hit, as the shader needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Surface {
    /// The hit point, reconstructed from the primitive (see `offset`).
    pub(crate) point: Vec3,
    /// Per axis, the largest absolute vertex coordinate of the primitive:
    /// the scale of `point`'s rounding error.
    pub(crate) magnitude: Vec3,
    /// Unit geometric normal, turned to face the incoming ray.
    pub(crate) geometric: Vec3,
    /// Unit shading normal (interpolated vertex normals, else the geometric
    /// one), turned to the same side as `geometric`.
    pub(crate) shading: Vec3,
    /// Whether the ray hit the side the primitive's winding faces (it
    /// enters a closed object there).
    pub(crate) front: bool,
    /// Index into the scene's shading materials.
    pub(crate) material: u32,
}

/// The scene a renderer draws. Cheap to share between threads and frames:
/// grid and mesh sit behind [`Arc`]s.
#[derive(Clone)]
pub struct Scene {
    grid: Arc<Grid>,
    mesh: Arc<Mesh>,
    lights: Vec<PointLight>,
    /// For each face of the mesh, the grid's stored polygon of that face,
    /// or `u32::MAX` (a polygon hit names its face; the per-polygon data
    /// below are in stored order).
    face_polygons: Vec<u32>,
    /// The mesh face of each grid polygon.
    polygon_faces: Vec<u32>,
    /// The material of each grid polygon.
    polygon_materials: Vec<u32>,
    /// Per axis, the largest absolute vertex coordinate of each grid
    /// polygon.
    polygon_magnitudes: Vec<Vec3>,
    /// The vertex centroid of each grid polygon, through which its plane
    /// passes (computed as `grid-core` does).
    polygon_centroids: Vec<DVec3>,
    /// One per mesh material, then a default for out-of-range indices.
    materials: Vec<Shading>,
    /// The headlight's radiance factor (see [`Scene::headlight`]).
    headlight: Vec3,
    ambient: Vec3,
    background: Vec3,
}

impl fmt::Debug for Scene {
    // The grid's tables can hold millions of entries; a summary is what a
    // reader of a debug print wants.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scene")
            .field("triangles", &self.grid.triangles().len())
            .field("polygons", &self.grid.polygons().len())
            .field("mesh", &self.mesh)
            .field("lights", &self.lights)
            .field("headlight", &self.headlight)
            .field("ambient", &self.ambient)
            .field("background", &self.background)
            .finish_non_exhaustive()
    }
}

impl Scene {
    /// A scene of `grid`, built from `mesh`: every primitive's number is a
    /// number of the mesh ([`scene::Mesh::primitive`]: its triangles by
    /// their protocol numbers, faces traced as polygons by
    /// [`scene::Mesh::polygon_number`]), as [`MeshGrid`] builds it. Lights:
    /// one per emissive material ([`lights_from_emitters`]), or if there is
    /// none, the default lighting: [`default_light`] for the grid's box and
    /// a headlight at the eye of [`HEADLIGHT_EXPOSURE`] (see
    /// [`Scene::headlight`]), so that a camera inside a closed building
    /// still sees what it looks at. Ambient level from the point lights
    /// (see [`Scene::with_lights`]), background [`DEFAULT_BACKGROUND`].
    ///
    /// # Errors
    /// [`SceneMismatch`] if a primitive's number names nothing of its kind
    /// in the mesh.
    pub fn new(
        grid: impl Into<Arc<Grid>>,
        mesh: impl Into<Arc<Mesh>>,
    ) -> Result<Scene, SceneMismatch> {
        let (grid, mesh) = (grid.into(), mesh.into());
        let triangles = grid.triangles().len();
        for stored in 0..triangles {
            let number = grid.primitive_id(stored as u32);
            if !matches!(mesh.primitive(number), Some(MeshPrimitive::Triangle(_))) {
                return Err(SceneMismatch::Triangle { stored, number });
            }
        }
        let mut face_polygons = vec![u32::MAX; mesh.face_count()];
        let polygons = grid.polygons().len();
        let mut polygon_faces = Vec::with_capacity(polygons);
        let mut polygon_materials = Vec::with_capacity(polygons);
        let mut polygon_magnitudes = Vec::with_capacity(polygons);
        let mut polygon_centroids = Vec::with_capacity(polygons);
        for (stored, polygon) in grid.polygons().iter().enumerate() {
            let number = grid.primitive_id((triangles + stored) as u32);
            let mismatch = SceneMismatch::Polygon { stored, number };
            let Some(MeshPrimitive::Face(f)) = mesh.primitive(number) else {
                return Err(mismatch);
            };
            let face = mesh
                .face(f as usize)
                .filter(|face| face.vertices.len() == polygon.vertices().len())
                .ok_or(mismatch)?;
            face_polygons[f as usize] = stored as u32;
            polygon_faces.push(f);
            polygon_materials.push(face.material);
            polygon_magnitudes.push(magnitude(polygon.vertices()));
            polygon_centroids.push(centroid(polygon.vertices()));
        }
        let mut materials: Vec<Shading> = mesh.materials().iter().map(Shading::new).collect();
        materials.push(Shading::new(&Material::default()));

        let mut lights = lights_from_emitters(&mesh);
        let mut headlight = Vec3::ZERO;
        if lights.is_empty() {
            lights.push(default_light(grid.spec().bounds()));
            headlight = Vec3::splat(HEADLIGHT_EXPOSURE);
        }
        let scene = Scene {
            grid,
            mesh,
            lights: Vec::new(),
            face_polygons,
            polygon_faces,
            polygon_materials,
            polygon_magnitudes,
            polygon_centroids,
            materials,
            headlight: Vec3::ZERO,
            ambient: Vec3::ZERO,
            background: DEFAULT_BACKGROUND,
        };
        Ok(scene.with_lights(lights).with_headlight(headlight))
    }

    /// The scene of a grid built by [`MeshGrid`] from `mesh`.
    ///
    /// # Errors
    /// [`SceneMismatch`] if the grid does not belong to `mesh`.
    pub fn from_mesh_grid(
        built: MeshGrid,
        mesh: impl Into<Arc<Mesh>>,
    ) -> Result<Scene, SceneMismatch> {
        Scene::new(built.grid, mesh)
    }

    /// Replaces the lights (lights with a non-finite position or intensity
    /// are dropped; no lights at all is allowed), switches the headlight
    /// off (the lights given are all there is; [`Scene::with_headlight`]
    /// afterwards adds it back) and sets the ambient level
    /// to 8% of the light a white surface facing each light at the scene
    /// centre would receive, so it follows the lights' brightness. Call
    /// [`Scene::with_ambient`] afterwards to choose another.
    pub fn with_lights(mut self, lights: Vec<PointLight>) -> Scene {
        self.lights = lights
            .into_iter()
            .filter(|l| l.position.is_finite() && l.intensity.is_finite())
            .collect();
        self.ambient = auto_ambient(&self.lights, self.grid.spec().bounds());
        self.headlight = Vec3::ZERO;
        self
    }

    /// Sets the headlight: a light at the camera's eye whose irradiance
    /// does not fall off with distance, so that a white Lambertian surface
    /// facing the eye reflects radiance `headlight` (per channel) from it,
    /// wherever the camera is. Zero switches it off. Non-finite or negative
    /// components become 0.
    pub fn with_headlight(mut self, headlight: Vec3) -> Scene {
        self.headlight = finite_non_negative(headlight);
        self
    }

    /// Sets the ambient radiance factor: each surface adds `ambient · Kd`.
    /// Non-finite or negative components become 0.
    pub fn with_ambient(mut self, ambient: Vec3) -> Scene {
        self.ambient = finite_non_negative(ambient);
        self
    }

    /// Sets the radiance of rays that hit nothing. Non-finite or negative
    /// components become 0.
    pub fn with_background(mut self, background: Vec3) -> Scene {
        self.background = finite_non_negative(background);
        self
    }

    /// The grid traced.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The mesh shaded.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The lights.
    pub fn lights(&self) -> &[PointLight] {
        &self.lights
    }

    /// The headlight's radiance factor (zero: none), see
    /// [`Scene::with_headlight`].
    pub fn headlight(&self) -> Vec3 {
        self.headlight
    }

    /// The ambient radiance factor.
    pub fn ambient(&self) -> Vec3 {
        self.ambient
    }

    /// The background radiance.
    pub fn background(&self) -> Vec3 {
        self.background
    }

    /// The grid's box (what [`scene::Camera::framing`] should frame).
    pub fn bounds(&self) -> Aabb {
        self.grid.spec().bounds()
    }

    /// The shading material with index `m` (the default one if out of
    /// range).
    #[inline]
    pub(crate) fn shading(&self, m: u32) -> &Shading {
        let last = self.materials.len() - 1;
        &self.materials[(m as usize).min(last)]
    }

    /// The surface at `hit` of a ray with unit direction `d`.
    pub(crate) fn surface(&self, d: Vec3, origin: Vec3, hit: &Hit) -> Surface {
        let polygon = match self.mesh.primitive(hit.primitive) {
            Some(MeshPrimitive::Face(f)) => self.face_polygons.get(f as usize).copied(),
            _ => None,
        };
        let (point, magnitude, raw_normal, shading, material) = match polygon {
            None => {
                // A triangle: its number is the mesh's (checked by `new`).
                let t = hit.primitive as usize;
                let [a, b, c] = self.mesh.triangle_positions(t);
                let (u, v) = (hit.u, hit.v);
                let w = 1.0 - u - v;
                let point = a * w + b * u + c * v;
                let normal = (b - a).cross(c - a);
                let shading = self.mesh.triangle_normals(t).and_then(|n| {
                    let normals = self.mesh.normals();
                    let [n0, n1, n2] = n.map(|i| normals[i as usize]);
                    normalize(n0 * w + n1 * u + n2 * v)
                });
                let material = self.mesh.triangle_materials()[t];
                (point, magnitude(&[a, b, c]), normal, shading, material)
            }
            Some(p) => {
                let p = p as usize;
                let polygon = &self.grid.polygons()[p];
                let normal = polygon.normal();
                let point =
                    project_onto_plane(origin + hit.t * d, self.polygon_centroids[p], normal);
                let shading = self.polygon_shading_normal(p, point, normal);
                (
                    point,
                    self.polygon_magnitudes[p],
                    normal,
                    shading,
                    self.polygon_materials[p],
                )
            }
        };
        let raw = normalize(raw_normal).unwrap_or(-d);
        let front = raw.dot(d) < 0.0;
        let geometric = if front { raw } else { -raw };
        let shading = match shading {
            Some(n) if n.dot(geometric) < 0.0 => -n,
            Some(n) => n,
            None => geometric,
        };
        Surface {
            point,
            magnitude,
            geometric,
            shading,
            front,
            material,
        }
    }

    /// The interpolated vertex normal of grid polygon `p` at `point` (on its
    /// plane), if its face has normals: barycentric weights in the fan
    /// triangle (v0, vi, vi+1) the point is deepest inside, computed in the
    /// plane the polygon is flattest in. No allocation.
    fn polygon_shading_normal(&self, p: usize, point: Vec3, normal: Vec3) -> Option<Vec3> {
        let face = self.mesh.face(self.polygon_faces[p] as usize)?;
        let normal_ids = face.normals?;
        let positions = self.mesh.positions();
        let normals = self.mesh.normals();
        let axis = normal.abs().max_position();
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let origin = positions[face.vertices[0] as usize];
        let flat = |v: Vec3| {
            let r = v - origin;
            (r[i], r[j])
        };
        let (px, py) = flat(point);
        let mut best = (f32::NEG_INFINITY, 1, 0.0, 0.0);
        for k in 1..face.vertices.len() - 1 {
            let (bx, by) = flat(positions[face.vertices[k] as usize]);
            let (cx, cy) = flat(positions[face.vertices[k + 1] as usize]);
            let det = bx * cy - by * cx;
            if det == 0.0 {
                continue;
            }
            let u = (px * cy - py * cx) / det;
            let v = (bx * py - by * px) / det;
            let depth = u.min(v).min(1.0 - u - v);
            if depth > best.0 {
                best = (depth, k, u, v);
            }
        }
        let (_, k, u, v) = best;
        let n = |c: usize| normals[normal_ids[c] as usize];
        normalize(n(0) * (1.0 - u - v) + n(k) * u + n(k + 1) * v)
    }
}

/// Per axis, the largest absolute coordinate of `points`.
fn magnitude(points: &[Vec3]) -> Vec3 {
    points.iter().fold(Vec3::ZERO, |m, p| m.max(p.abs()))
}

/// The mean of `points` in f64, summed in order as `grid-core` sums them
/// for a polygon's plane, so that the plane through it with the polygon's
/// normal is the plane the grid intersects (to the rounding of the normal
/// to f32).
fn centroid(points: &[Vec3]) -> DVec3 {
    points.iter().fold(DVec3::ZERO, |s, p| s + p.as_dvec3()) / points.len().max(1) as f64
}

/// `p` moved onto the plane through `on` with unit normal `n`, in f64: a
/// point of the ray computed from a distant origin carries the error of
/// that distance, which the projection removes.
fn project_onto_plane(p: Vec3, on: DVec3, n: Vec3) -> Vec3 {
    let (p, n) = (p.as_dvec3(), n.as_dvec3());
    (p - n * n.dot(p - on)).as_vec3()
}

/// `v` with non-finite or negative components set to 0.
fn finite_non_negative(v: Vec3) -> Vec3 {
    Vec3::from_array(
        v.to_array()
            .map(|c| if c.is_finite() { c.max(0.0) } else { 0.0 }),
    )
}

/// [`AMBIENT_FRACTION`] of the irradiance / π the lights give a surface
/// facing each at the centre of `bounds` (a light closer than the box's
/// half-diagonal counts as at that distance, so a light inside the box does
/// not flood the ambient).
fn auto_ambient(lights: &[PointLight], bounds: Aabb) -> Vec3 {
    let (min, max) = (bounds.min().as_dvec3(), bounds.max().as_dvec3());
    let centre = (min + max) * 0.5;
    let radius_squared = ((max - min) * 0.5).length_squared().max(f64::MIN_POSITIVE);
    let total: DVec3 = lights
        .iter()
        .map(|l| {
            let d2 = (l.position.as_dvec3() - centre)
                .length_squared()
                .max(radius_squared);
            l.intensity.as_dvec3() / (std::f64::consts::PI * d2)
        })
        .sum();
    finite_non_negative((total * f64::from(AMBIENT_FRACTION)).as_vec3())
}
