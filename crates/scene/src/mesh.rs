//! The loaded scene geometry, and the scene statistics of the paper's cost
//! model (Cleary & Wyvill, section 4: N objects of mean area α and mean
//! circumference χ).
//!
//! Invariants of a [`Mesh`]: every position is finite; every index is in
//! range; triangles are numbered as `shared/bench/PROTOCOL.md` says (faces in
//! file order, a face of k > 3 vertices split as the fan (v0,v1,v2),
//! (v0,v2,v3), … into consecutive numbers), whatever [`Primitives`] the mesh
//! was loaded for; at most `u32::MAX` triangles, so `0xFFFF_FFFF` stays free
//! for "miss". Degenerate triangles are kept with their numbers; the grid
//! builder skips them (ask [`Mesh::is_degenerate_triangle`]).

use std::fmt;
use std::ops::Range;

use glam::{DVec2, DVec3, Vec3};
use grid_core::Aabb;
#[cfg(not(target_arch = "wasm32"))]
use rayon::prelude::*;

use crate::error::{LoadWarning, SceneError};
use crate::material::Material;

/// The largest number of triangles a mesh may hold: numbers run from 0 to
/// `u32::MAX - 1` because the benchmark protocol reserves `0xFFFF_FFFF` for a
/// miss.
pub(crate) const MAX_TRIANGLES: usize = u32::MAX as usize;

/// The largest number of positions (or normals): indices are `u32`.
pub(crate) const MAX_VERTICES: usize = u32::MAX as usize;

/// Marks a triangle or face corner without a normal in the internal tables.
pub(crate) const NO_NORMAL: u32 = u32::MAX;

/// Stands in for the face table of a mesh without faces, so that iterating
/// over no faces needs no special case.
static NO_FACES: FaceTable = FaceTable {
    first_triangle: Vec::new(),
    corners: Vec::new(),
    corner_normals: Vec::new(),
    materials: Vec::new(),
};

/// What the grid is to hold: the primitives a mesh was loaded for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub enum Primitives {
    /// Triangles only: faces with more than 3 vertices are fan-split.
    #[default]
    Triangles,
    /// Faces as stored, as planar polygons, for the paper's polygon path
    /// (section 2.4: edges tested only in voxels holding them). The triangle
    /// table is still filled, so every face also knows its PROTOCOL triangle
    /// numbers.
    Polygons,
}

/// The faces of a mesh loaded for [`Primitives::Polygons`], in file order.
#[derive(Debug, Clone, Default)]
pub(crate) struct FaceTable {
    /// `first_triangle[f]..first_triangle[f + 1]` are the triangle numbers of
    /// face f's fan; one entry more than there are faces, starting at 0.
    /// Face f's corners start at `first_triangle[f] + 2 f`, since a face of
    /// k corners has k - 2 triangles.
    pub(crate) first_triangle: Vec<u32>,
    /// The position index of every face corner, face after face.
    pub(crate) corners: Vec<u32>,
    /// Empty when no face has normals; otherwise one normal index per corner,
    /// [`NO_NORMAL`] throughout a face without normals.
    pub(crate) corner_normals: Vec<u32>,
    /// The material index of every face.
    pub(crate) materials: Vec<u32>,
}

impl FaceTable {
    /// An empty table, ready for faces to be pushed.
    pub(crate) fn new() -> Self {
        FaceTable {
            first_triangle: vec![0],
            ..FaceTable::default()
        }
    }

    /// How many faces the table holds.
    fn len(&self) -> usize {
        self.first_triangle.len() - 1
    }

    /// The corner range of face `f`.
    fn corner_range(&self, f: usize) -> Range<usize> {
        let start = self.first_triangle[f] as usize + 2 * f;
        let end = self.first_triangle[f + 1] as usize + 2 * (f + 1);
        start..end
    }
}

/// One face of a mesh loaded for [`Primitives::Polygons`]: a planar polygon
/// (possibly just a triangle) as the file stores it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face<'a> {
    /// Position indices of the corners, in file order (at least 3).
    pub vertices: &'a [u32],
    /// Normal indices of the corners (indices into [`Mesh::normals`]), or
    /// `None` when the face has no normals.
    pub normals: Option<&'a [u32]>,
    /// The PROTOCOL number of the first triangle of the face's fan.
    pub first_triangle: u32,
    /// Index into [`Mesh::materials`].
    pub material: u32,
}

impl Face<'_> {
    /// The PROTOCOL triangle numbers of this face's fan (v0,v1,v2),
    /// (v0,v2,v3), …: one for a triangle, k - 2 for a k-gon.
    pub fn triangles(&self) -> Range<u32> {
        // A face has at least 3 corners, so this cannot underflow; the
        // loader guarantees the end fits in u32.
        let fan = self.vertices.len().saturating_sub(2) as u32;
        self.first_triangle..self.first_triangle + fan
    }
}

/// Scene statistics for the paper's cost model (section 4), over the
/// primitives the grid will hold: the triangles, or for
/// [`Primitives::Polygons`] the polygons.
///
/// Degenerate primitives (zero area, which includes those with fewer than 3
/// distinct positions) are left out of `count`, the means and the bounds,
/// because the grid builder skips them; `total` counts them too. Values are in
/// the file's units: the paper assumes the scene's bounding box is the unit
/// cube, so a cost model must scale α by 1/s² and χ by 1/s for a box of side s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneStats {
    /// What the statistics are over.
    pub primitives: Primitives,
    /// N: the number of non-degenerate primitives.
    pub count: usize,
    /// All primitives, degenerate ones included.
    pub total: usize,
    /// α: the mean area of the non-degenerate primitives (0 if there are none).
    pub mean_area: f64,
    /// χ: the mean circumference (sum of edge lengths) of the non-degenerate
    /// primitives (0 if there are none).
    pub mean_circumference: f64,
    /// The bounding box of the non-degenerate primitives' vertices, `None`
    /// if there are none.
    pub bounds: Option<Aabb>,
}

/// What a primitive number of a mesh's grid names ([`Mesh::primitive`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshPrimitive {
    /// Triangle number `t` of the benchmark protocol (faces split as fans,
    /// in file order).
    Triangle(u32),
    /// Face number `f`, traced whole as one polygon.
    Face(u32),
}

/// A triangle mesh (and, when loaded for [`Primitives::Polygons`], its
/// faces) with materials and normals, as loaded from an OBJ file.
#[derive(Clone)]
pub struct Mesh {
    /// Vertex positions, in file order (unreferenced ones included).
    pub(crate) positions: Vec<Vec3>,
    /// Position indices of each triangle, in PROTOCOL order.
    pub(crate) triangles: Vec<[u32; 3]>,
    /// Material index of each triangle.
    pub(crate) triangle_materials: Vec<u32>,
    /// Normals (`vn`), in file order, as written (not re-normalised).
    pub(crate) normals: Vec<Vec3>,
    /// Empty when no face has normals; otherwise normal indices per triangle
    /// corner, `[NO_NORMAL; 3]` for a triangle without normals.
    pub(crate) triangle_normals: Vec<[u32; 3]>,
    /// The faces, when loaded for [`Primitives::Polygons`].
    pub(crate) faces: Option<FaceTable>,
    /// Materials; never empty when there are triangles.
    pub(crate) materials: Vec<Material>,
    /// What the loader tolerated.
    pub(crate) warnings: Vec<LoadWarning>,
}

impl Mesh {
    /// A mesh from arrays rather than a file: one default material, no
    /// normals, [`Primitives::Triangles`]. Triangle k of `triangles` gets
    /// number k.
    ///
    /// # Errors
    /// [`SceneError::InvalidMesh`] if a position is not finite, an index is
    /// out of range, or there are more than `u32::MAX` positions or
    /// triangles.
    pub fn from_triangles(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Mesh, SceneError> {
        let invalid = |message: String| SceneError::InvalidMesh { message };
        if positions.len() > MAX_VERTICES {
            return Err(invalid(format!(
                "{} positions (at most {MAX_VERTICES})",
                positions.len()
            )));
        }
        if triangles.len() > MAX_TRIANGLES {
            return Err(invalid(format!(
                "{} triangles (at most {MAX_TRIANGLES})",
                triangles.len()
            )));
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(invalid(format!(
                "position {i} is not finite: {}",
                positions[i]
            )));
        }
        if let Some((t, tri)) = triangles
            .iter()
            .enumerate()
            .find(|(_, tri)| tri.iter().any(|&v| v as usize >= positions.len()))
        {
            return Err(invalid(format!(
                "triangle {t} {tri:?} indexes beyond the {} positions",
                positions.len()
            )));
        }
        Ok(Mesh {
            triangle_materials: vec![0; triangles.len()],
            positions,
            triangles,
            normals: Vec::new(),
            triangle_normals: Vec::new(),
            faces: None,
            materials: vec![Material::default()],
            warnings: Vec::new(),
        })
    }

    /// Vertex positions in file order (the `v` lines), including any that no
    /// face uses.
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// Position indices of every triangle; triangle k has PROTOCOL number k.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// How many triangles there are (degenerate ones included).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The three corner positions of triangle `t`.
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn triangle_positions(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }

    /// Every triangle as its three corner positions, in PROTOCOL order (the
    /// form the grid builder takes).
    pub fn triangle_soup(&self) -> Vec<[Vec3; 3]> {
        let p = &self.positions;
        // Indices were checked against the positions when the mesh was made.
        let corners = |t: &[u32; 3]| [p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]];
        #[cfg(not(target_arch = "wasm32"))]
        return self.triangles.par_iter().map(corners).collect();
        #[cfg(target_arch = "wasm32")]
        return self.triangles.iter().map(corners).collect();
    }

    /// The material index (into [`Mesh::materials`]) of every triangle.
    pub fn triangle_materials(&self) -> &[u32] {
        &self.triangle_materials
    }

    /// The materials: those of the MTL files in definition order (a name
    /// defined twice keeps its first place and its last values), then, when
    /// some face needs one, a default material named `""` for faces before
    /// any `usemtl`, and a default-valued material for each `usemtl` name no
    /// MTL file defines (each with a warning). Never empty.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The index of the material called `name`, if there is one.
    pub fn material_index(&self, name: &str) -> Option<u32> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .map(|i| i as u32)
    }

    /// The normals (`vn` lines) in file order, as written (not re-normalised).
    pub fn normals(&self) -> &[Vec3] {
        &self.normals
    }

    /// Whether any face has normals.
    pub fn has_normals(&self) -> bool {
        !self.triangle_normals.is_empty()
    }

    /// Normal indices (into [`Mesh::normals`]) of triangle `t`'s corners, or
    /// `None` if its face gave no normals (or gave them for only some corners:
    /// see the warnings).
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn triangle_normals(&self, t: usize) -> Option<[u32; 3]> {
        assert!(t < self.triangles.len(), "triangle {t} out of range");
        self.triangle_normals
            .get(t)
            .copied()
            .filter(|n| n[0] != NO_NORMAL)
    }

    /// What the mesh was loaded for.
    pub fn primitives(&self) -> Primitives {
        if self.faces.is_some() {
            Primitives::Polygons
        } else {
            Primitives::Triangles
        }
    }

    /// How many faces there are: 0 unless loaded for [`Primitives::Polygons`].
    pub fn face_count(&self) -> usize {
        self.faces.as_ref().map_or(0, FaceTable::len)
    }

    /// Face `f` (in file order), or `None` if there is no such face (always
    /// `None` unless loaded for [`Primitives::Polygons`]).
    pub fn face(&self, f: usize) -> Option<Face<'_>> {
        let table = self.faces.as_ref()?;
        (f < table.len()).then(|| face_in(table, f))
    }

    /// The corner positions of face `f`, or `None` if there is no such face.
    pub fn face_positions(&self, f: usize) -> Option<Vec<Vec3>> {
        let face = self.face(f)?;
        Some(
            face.vertices
                .iter()
                .map(|&i| self.positions[i as usize])
                .collect(),
        )
    }

    /// All faces in file order (none unless loaded for
    /// [`Primitives::Polygons`]).
    pub fn faces(&self) -> impl ExactSizeIterator<Item = Face<'_>> + '_ {
        let table = self.faces.as_ref().unwrap_or(&NO_FACES);
        (0..self.face_count()).map(move |f| face_in(table, f))
    }

    /// The primitive number of face `f` traced whole, as one polygon (in
    /// [`Primitives::Polygons`] mode): the triangle count plus `f`, so
    /// that triangles keep the protocol's numbers `0..T` and every number
    /// names one thing (see [`Mesh::primitive`]).
    pub fn polygon_number(&self, f: u32) -> u32 {
        self.triangle_count() as u32 + f
    }

    /// What a primitive number of this mesh's grid names: below the
    /// triangle count, that protocol triangle; above it, the face
    /// [`Mesh::polygon_number`] gave it. `None` for a number beyond both.
    pub fn primitive(&self, number: u32) -> Option<MeshPrimitive> {
        let triangles = self.triangle_count() as u32;
        if number < triangles {
            Some(MeshPrimitive::Triangle(number))
        } else {
            let f = number - triangles;
            ((f as usize) < self.face_count()).then_some(MeshPrimitive::Face(f))
        }
    }

    /// The protocol triangle number of a hit on primitive `number` at
    /// `point`: the triangle itself, or for a polygon the fan triangle of
    /// its face holding the point ([`Mesh::fan_triangle_at`]); `u32::MAX`
    /// (a miss in a hit file) for a number that names nothing.
    pub fn protocol_triangle(&self, number: u32, point: Vec3) -> u32 {
        match self.primitive(number) {
            Some(MeshPrimitive::Triangle(t)) => t,
            Some(MeshPrimitive::Face(f)) => {
                self.fan_triangle_at(f as usize, point).unwrap_or(u32::MAX)
            }
            None => u32::MAX,
        }
    }

    /// The face that triangle `t` belongs to, when loaded for
    /// [`Primitives::Polygons`].
    pub fn face_of_triangle(&self, t: u32) -> Option<usize> {
        let table = self.faces.as_ref()?;
        if t as usize >= self.triangles.len() {
            return None;
        }
        // first_triangle is sorted and starts at 0; the face is the last one
        // starting at or before t.
        Some(table.first_triangle.partition_point(|&first| first <= t) - 1)
    }

    /// The PROTOCOL triangle number for a hit at `point` on face `f`: the fan
    /// triangle of the face that contains the point (the one it is deepest
    /// inside, measured by its smallest barycentric coordinate, if rounding
    /// puts it on an edge or just outside). `None` if there is no face `f`.
    ///
    /// `point` is taken to lie in the face's plane; it is projected along the
    /// axis the face is most nearly perpendicular to.
    pub fn fan_triangle_at(&self, f: usize, point: Vec3) -> Option<u32> {
        let face = self.face(f)?;
        let v = face.vertices;
        if v.len() == 3 {
            return Some(face.first_triangle);
        }
        let world: Vec<DVec3> = v
            .iter()
            .map(|&i| self.positions[i as usize].as_dvec3())
            .collect();
        let normal = vector_area(world.iter().copied());
        let drop_axis = normal.abs().max_position();
        let flat = |p: DVec3| match drop_axis {
            0 => DVec2::new(p.y, p.z),
            1 => DVec2::new(p.z, p.x),
            _ => DVec2::new(p.x, p.y),
        };
        let p = flat(point.as_dvec3());
        let a = flat(world[0]);
        let mut best = (0u32, f64::NEG_INFINITY);
        for (i, pair) in world[1..].windows(2).enumerate() {
            let (b, c) = (flat(pair[0]), flat(pair[1]));
            let det = (b - a).perp_dot(c - a);
            if det == 0.0 {
                continue;
            }
            let u = (p - a).perp_dot(c - a) / det;
            let w = (b - a).perp_dot(p - a) / det;
            let depth = u.min(w).min(1.0 - u - w);
            if depth > best.1 {
                best = (i as u32, depth);
            }
        }
        Some(face.first_triangle + best.0)
    }

    /// Whether triangle `t` has zero area (computed in f64 from the f32
    /// positions), which includes having fewer than 3 distinct positions. The
    /// grid builder skips such triangles; they can never be hit.
    ///
    /// # Panics
    /// If `t >= triangle_count()`.
    pub fn is_degenerate_triangle(&self, t: usize) -> bool {
        triangle_vector_area(self.triangle_positions(t)) == DVec3::ZERO
    }

    /// Whether face `f` has zero (vector) area; `None` if there is no face `f`.
    pub fn is_degenerate_face(&self, f: usize) -> Option<bool> {
        let face = self.face(f)?;
        let points = face
            .vertices
            .iter()
            .map(|&i| self.positions[i as usize].as_dvec3());
        Some(vector_area(points) == DVec3::ZERO)
    }

    /// What the loader tolerated (a missing MTL file, unknown statements, …).
    pub fn warnings(&self) -> &[LoadWarning] {
        &self.warnings
    }

    /// The paper's scene statistics over the primitives the grid will hold
    /// (see [`SceneStats`]); one pass over the primitives.
    pub fn stats(&self) -> SceneStats {
        let mut acc = StatsAccumulator::default();
        match &self.faces {
            None => return self.triangle_stats(),
            Some(_) => {
                for face in self.faces() {
                    let points = face.vertices.iter().map(|&i| self.positions[i as usize]);
                    let area = 0.5 * length(vector_area(points.clone().map(Vec3::as_dvec3)));
                    acc.add(points, area);
                }
            }
        }
        acc.finish(self.primitives())
    }
}

impl Mesh {
    /// [`Mesh::stats`] for a triangle mesh: fixed chunks of triangles
    /// summed in parallel, the chunk sums then added in order, so the result
    /// is the same on any number of threads (the resolution chosen from it
    /// must not depend on the machine).
    fn triangle_stats(&self) -> SceneStats {
        let chunk = |c: &[[u32; 3]]| {
            let mut acc = TriangleSums::default();
            for t in c {
                acc.add(t.map(|v| self.positions[v as usize]));
            }
            acc
        };
        #[cfg(not(target_arch = "wasm32"))]
        let sums: Vec<TriangleSums> = self.triangles.par_chunks(STATS_CHUNK).map(chunk).collect();
        #[cfg(target_arch = "wasm32")]
        let sums: Vec<TriangleSums> = self.triangles.chunks(STATS_CHUNK).map(chunk).collect();
        let total = sums.iter().fold(TriangleSums::default(), |a, b| a.merge(b));
        let acc = StatsAccumulator {
            total: self.triangles.len(),
            count: total.count,
            area: total.area,
            circumference: total.circumference,
            bounds: (total.count > 0).then_some((total.lo, total.hi)),
        };
        acc.finish(self.primitives())
    }
}

/// Triangles per parallel work item of [`Mesh::triangle_stats`].
const STATS_CHUNK: usize = 4096;

/// Sums over a run of triangles (only those with non-zero area count).
#[derive(Clone, Copy)]
struct TriangleSums {
    count: usize,
    area: f64,
    circumference: f64,
    lo: Vec3,
    hi: Vec3,
}

impl Default for TriangleSums {
    fn default() -> Self {
        TriangleSums {
            count: 0,
            area: 0.0,
            circumference: 0.0,
            lo: Vec3::INFINITY,
            hi: Vec3::NEG_INFINITY,
        }
    }
}

impl TriangleSums {
    #[inline]
    fn add(&mut self, p: [Vec3; 3]) {
        let area = 0.5 * length(triangle_vector_area(p));
        if area == 0.0 {
            return;
        }
        let [a, b, c] = p.map(Vec3::as_dvec3);
        self.count += 1;
        self.area += area;
        self.circumference += length(a - c) + length(b - a) + length(c - b);
        self.lo = self.lo.min(p[0]).min(p[1]).min(p[2]);
        self.hi = self.hi.max(p[0]).max(p[1]).max(p[2]);
    }

    fn merge(self, other: &TriangleSums) -> TriangleSums {
        TriangleSums {
            count: self.count + other.count,
            area: self.area + other.area,
            circumference: self.circumference + other.circumference,
            lo: self.lo.min(other.lo),
            hi: self.hi.max(other.hi),
        }
    }
}

impl fmt::Debug for Mesh {
    // The arrays can hold millions of entries; a summary is what a reader of
    // a debug print wants.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mesh")
            .field("primitives", &self.primitives())
            .field("positions", &self.positions.len())
            .field("triangles", &self.triangles.len())
            .field("faces", &self.face_count())
            .field("normals", &self.normals.len())
            .field("materials", &self.materials.len())
            .field("warnings", &self.warnings)
            .finish()
    }
}

/// Face `f` of `table`, which must exist.
fn face_in(table: &FaceTable, f: usize) -> Face<'_> {
    let range = table.corner_range(f);
    let normals = table
        .corner_normals
        .get(range.clone())
        .filter(|n| n.first().is_some_and(|&n| n != NO_NORMAL));
    Face {
        vertices: &table.corners[range],
        normals,
        first_triangle: table.first_triangle[f],
        material: table.materials[f],
    }
}

/// The length of `v` with the hardware square root: glam's `length` goes
/// through `libm` (the workspace enables it for the no_std core), which made
/// [`Mesh::stats`] four times slower.
fn length(v: DVec3) -> f64 {
    v.dot(v).sqrt()
}

/// Twice the vector area of a triangle, (b - a) × (c - a), in f64.
fn triangle_vector_area(p: [Vec3; 3]) -> DVec3 {
    let a = p[0].as_dvec3();
    (p[1].as_dvec3() - a).cross(p[2].as_dvec3() - a)
}

/// Twice the vector area of a polygon (the sum of its fan triangles' cross
/// products): its normal times twice its area when it is planar.
fn vector_area(mut points: impl Iterator<Item = DVec3>) -> DVec3 {
    let Some(first) = points.next() else {
        return DVec3::ZERO;
    };
    let Some(mut previous) = points.next() else {
        return DVec3::ZERO;
    };
    let mut sum = DVec3::ZERO;
    for p in points {
        sum += (previous - first).cross(p - first);
        previous = p;
    }
    sum
}

/// Running sums for [`SceneStats`].
#[derive(Default)]
struct StatsAccumulator {
    total: usize,
    count: usize,
    area: f64,
    circumference: f64,
    bounds: Option<(Vec3, Vec3)>,
}

impl StatsAccumulator {
    /// Adds one primitive with corners `points` (at least one) and area
    /// `area`.
    fn add(&mut self, points: impl DoubleEndedIterator<Item = Vec3> + Clone, area: f64) {
        self.total += 1;
        if area == 0.0 {
            return;
        }
        self.count += 1;
        self.area += area;
        let Some(last) = points.clone().next_back() else {
            return;
        };
        let mut previous = last.as_dvec3();
        for p in points {
            let p64 = p.as_dvec3();
            self.circumference += length(p64 - previous);
            previous = p64;
            self.bounds = Some(match self.bounds {
                None => (p, p),
                Some((lo, hi)) => (lo.min(p), hi.max(p)),
            });
        }
    }

    /// The statistics of everything added.
    fn finish(self, primitives: Primitives) -> SceneStats {
        let mean = |sum: f64| {
            if self.count == 0 {
                0.0
            } else {
                sum / self.count as f64
            }
        };
        SceneStats {
            primitives,
            count: self.count,
            total: self.total,
            mean_area: mean(self.area),
            mean_circumference: mean(self.circumference),
            // Positions are finite and lo <= hi by construction.
            bounds: self.bounds.and_then(|(lo, hi)| Aabb::new(lo, hi).ok()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_right_triangle() -> Mesh {
        Mesh::from_triangles(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(2.0, 0.0, 0.0)],
            vec![[0, 1, 2], [0, 1, 3]],
        )
        .expect("valid mesh")
    }

    #[test]
    fn from_triangles_rejects_bad_input() {
        let out_of_range = Mesh::from_triangles(vec![Vec3::ZERO], vec![[0, 0, 1]]);
        assert!(matches!(out_of_range, Err(SceneError::InvalidMesh { .. })));
        let nan = Mesh::from_triangles(vec![Vec3::NAN; 3], vec![[0, 1, 2]]);
        assert!(matches!(nan, Err(SceneError::InvalidMesh { .. })));
    }

    #[test]
    fn stats_skip_degenerate_triangles() {
        let mesh = unit_right_triangle();
        assert!(!mesh.is_degenerate_triangle(0));
        assert!(mesh.is_degenerate_triangle(1), "collinear corners");
        let stats = mesh.stats();
        assert_eq!((stats.count, stats.total), (1, 2));
        assert_eq!(stats.mean_area, 0.5);
        assert!((stats.mean_circumference - (2.0 + 2f64.sqrt())).abs() < 1e-12);
        // The degenerate triangle reaches x = 2 but is not in the box.
        let corners = stats.bounds.map(|b| (b.min(), b.max()));
        assert_eq!(corners, Some((Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0))));
    }

    #[test]
    fn empty_stats_have_no_bounds() {
        let mesh = Mesh::from_triangles(vec![Vec3::ZERO], vec![[0, 0, 0]]).expect("valid");
        let stats = mesh.stats();
        assert_eq!((stats.count, stats.total, stats.bounds), (0, 1, None));
        assert_eq!(stats.mean_area, 0.0);
    }

    #[test]
    fn vector_area_of_square_is_twice_its_area_along_its_normal() {
        let square = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        assert_eq!(vector_area(square.into_iter()), DVec3::new(0.0, 0.0, 2.0));
    }
}
