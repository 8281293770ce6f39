//! A loaded [`Mesh`] as bytes and back: how the web page's build worker
//! hands the mesh it parsed to the page beside the grid's own bytes
//! (`grid_core::Grid::to_bytes`), so that the page need not parse the OBJ
//! again. An OBJ file is the mesh's source, not a form of it: writing it
//! back out would cost the page the parse the worker is there to take off
//! it, and the triangle numbering, tolerated lines and material defaults
//! the loader decided are kept here as decided.
//!
//! Not from the paper. Format (little-endian, version 1; no alignment, the
//! reader copies):
//! ```text
//! magic "GTMESH\0\0" | version u32 | flags u32 (bit 0: the face table)
//! counts u32: positions P, triangles T, normals N, triangle normals TN
//!             (0 or T), materials M, warnings W, faces F, corners C,
//!             corner normals CN (0 or C); F, C and CN are 0 without faces
//! positions f32×3·P | triangles u32×3·T | triangle materials u32×T
//! normals f32×3·N | triangle normals u32×3·TN (0xFFFFFFFF: no normal)
//! faces: first triangles u32×(F+1) | corners u32×C | corner normals u32×CN
//!             | face materials u32×F                  (with bit 0 only)
//! materials ×M: name | ambient f32×3 | diffuse f32×3 | specular f32×3
//!             | shininess f32 | emission f32×3 | ior f32 | dissolve f32
//!             | transmission filter f32×3 | illum u32 (0xFFFFFFFF: none)
//! warnings ×W: file | has line u32 (0 or 1) | line u64 | message
//! a string: length u32 | UTF-8 bytes
//! ```
//! Invariants: [`Mesh::from_bytes`] accepts exactly the byte strings that
//! hold a mesh with the invariants of `mesh` (indices in range, positions
//! finite, the face table agreeing with the triangles it was split into)
//! and of `mtl` (material numbers finite, dissolve in [0, 1], illum at most
//! 10), written as [`Mesh::to_bytes`] writes it, so an accepted string
//! writes back to the same bytes; it checks every length against the bytes
//! left before allocating, so no byte string can make it panic or allocate
//! more than a small multiple of its own length.

use glam::Vec3;

use crate::error::{LoadWarning, SceneError};
use crate::material::Material;
use crate::mesh::{FaceTable, Mesh, NO_NORMAL};
use crate::mtl::MAX_ILLUM;

const MAGIC: &[u8; 8] = b"GTMESH\0\0";
const VERSION: u32 = 1;
/// Flag bit: the mesh was loaded for polygons and carries its face table.
const HAS_FACES: u32 = 1;
/// Marks a material without `illum`.
const NO_ILLUM: u32 = u32::MAX;

impl Mesh {
    /// The mesh as bytes (the format in this module's documentation), for
    /// [`Mesh::from_bytes`].
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        w.u32(VERSION);
        let faces = self.faces.as_ref();
        w.u32(if faces.is_some() { HAS_FACES } else { 0 });
        let empty = FaceTable::default();
        let table = faces.unwrap_or(&empty);
        for count in [
            self.positions.len(),
            self.triangles.len(),
            self.normals.len(),
            self.triangle_normals.len(),
            self.materials.len(),
            self.warnings.len(),
            table.first_triangle.len().saturating_sub(1),
            table.corners.len(),
            table.corner_normals.len(),
        ] {
            w.len(count);
        }
        self.positions.iter().for_each(|&p| w.vec3(p));
        self.triangles.iter().flatten().for_each(|&i| w.u32(i));
        self.triangle_materials.iter().for_each(|&i| w.u32(i));
        self.normals.iter().for_each(|&n| w.vec3(n));
        self.triangle_normals
            .iter()
            .flatten()
            .for_each(|&i| w.u32(i));
        if faces.is_some() {
            for list in [
                &table.first_triangle,
                &table.corners,
                &table.corner_normals,
                &table.materials,
            ] {
                list.iter().for_each(|&i| w.u32(i));
            }
        }
        for m in &self.materials {
            w.str(&m.name);
            for v in [m.ambient, m.diffuse, m.specular] {
                w.vec3(v);
            }
            w.f32(m.shininess);
            w.vec3(m.emission);
            w.f32(m.ior);
            w.f32(m.dissolve);
            w.vec3(m.transmission_filter);
            w.u32(m.illum.map_or(NO_ILLUM, u32::from));
        }
        for warning in &self.warnings {
            w.str(&warning.file);
            w.u32(u32::from(warning.line.is_some()));
            w.0.extend_from_slice(&(warning.line.unwrap_or(0) as u64).to_le_bytes());
            w.str(&warning.message);
        }
        w.0
    }

    /// The mesh [`Mesh::to_bytes`] wrote.
    ///
    /// # Errors
    /// [`SceneError::InvalidMesh`], saying what and at which byte, if
    /// `bytes` are not such a mesh (see the module documentation).
    pub fn from_bytes(bytes: &[u8]) -> Result<Mesh, SceneError> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(MAGIC.len())? != MAGIC {
            return Err(r.bad("not mesh bytes (no GTMESH magic)"));
        }
        if r.u32()? != VERSION {
            return Err(r.bad("unknown version"));
        }
        let flags = r.u32()?;
        if flags & !HAS_FACES != 0 {
            return Err(r.bad("unknown flags"));
        }
        let mut counts = [0usize; 9];
        for c in &mut counts {
            *c = r.u32()? as usize;
        }
        let [p, t, n, tn, m, w, f, c, cn] = counts;
        if flags & HAS_FACES == 0 && (f, c, cn) != (0, 0, 0) {
            return Err(r.bad("a face table's counts without its flag"));
        }
        if tn != 0 && tn != t {
            return Err(r.bad("triangle normals neither none nor one per triangle"));
        }
        if (t > 0 && m == 0) || (cn != 0 && cn != c) {
            return Err(r.bad("counts that disagree"));
        }
        let positions = r.vec3s(p)?;
        if positions.iter().any(|v| !v.is_finite()) {
            return Err(r.bad("a position that is not finite"));
        }
        let triangles = r.triples(t)?;
        if triangles.iter().flatten().any(|&i| i as usize >= p) {
            return Err(r.bad("a triangle corner beyond the positions"));
        }
        let triangle_materials = r.u32s(t)?;
        if triangle_materials.iter().any(|&i| i as usize >= m) {
            return Err(r.bad("a triangle material beyond the materials"));
        }
        let normals = r.vec3s(n)?;
        let triangle_normals = r.triples(tn)?;
        if !triangle_normals.iter().all(|t| normal_triple(t, n)) {
            return Err(r.bad("a triangle's normals neither all given nor all absent"));
        }
        let faces = if flags & HAS_FACES != 0 {
            let table = FaceTable {
                first_triangle: r.u32s(f.checked_add(1).ok_or_else(|| r.bad("too many faces"))?)?,
                corners: r.u32s(c)?,
                corner_normals: r.u32s(cn)?,
                materials: r.u32s(f)?,
            };
            check_faces(&table, &triangles, &triangle_normals, p, n, m)
                .map_err(|reason| r.bad(reason))?;
            Some(table)
        } else {
            None
        };
        let mut materials = Vec::new();
        for _ in 0..m {
            materials.push(r.material()?);
        }
        let mut warnings = Vec::new();
        for _ in 0..w {
            let file = r.string()?;
            let line = match (r.u32()?, r.u64()?) {
                (0, 0) => None,
                (1, line) => Some(usize::try_from(line).map_err(|_| r.bad("a line too large"))?),
                _ => return Err(r.bad("a warning's line neither given nor absent")),
            };
            let message = r.string()?;
            warnings.push(LoadWarning {
                file,
                line,
                message,
            });
        }
        if r.at != bytes.len() {
            return Err(r.bad("bytes after the mesh"));
        }
        Ok(Mesh {
            positions,
            triangles,
            triangle_materials,
            normals,
            triangle_normals,
            faces,
            materials,
            warnings,
        })
    }
}

/// Whether `triple` names three normals below `normals`, or none.
fn normal_triple(triple: &[u32; 3], normals: usize) -> bool {
    triple == &[NO_NORMAL; 3] || triple.iter().all(|&i| (i as usize) < normals)
}

/// Checks a face table against the triangles it was split into: every face
/// is the fan (c0, c1, c2), (c0, c2, c3), … of its corners, with the
/// normals of its corners, in consecutive triangle numbers from 0 to the
/// last; every index in range.
fn check_faces(
    table: &FaceTable,
    triangles: &[[u32; 3]],
    triangle_normals: &[[u32; 3]],
    positions: usize,
    normals: usize,
    materials: usize,
) -> Result<(), &'static str> {
    let first = &table.first_triangle;
    if first.first() != Some(&0) || first.last().map(|&l| l as usize) != Some(triangles.len()) {
        return Err("face triangles not from 0 to the last triangle");
    }
    if first.windows(2).any(|w| w[1] <= w[0]) {
        return Err("a face without a triangle");
    }
    // A face of k corners has k - 2 triangles; F + 1 first triangles fit
    // in u32, so 2 F does in usize.
    if table.corners.len() != triangles.len() + 2 * (first.len() - 1) {
        return Err("corners that are not the faces' fans");
    }
    if table.corners.iter().any(|&i| i as usize >= positions) {
        return Err("a face corner beyond the positions");
    }
    if table.materials.iter().any(|&i| i as usize >= materials) {
        return Err("a face material beyond the materials");
    }
    if table.corner_normals.is_empty() != triangle_normals.is_empty() {
        return Err("normals for faces or for triangles only");
    }
    for (f, w) in first.windows(2).enumerate() {
        let corners = (w[0] as usize + 2 * f)..(w[1] as usize + 2 * (f + 1));
        let numbers = w[0] as usize..w[1] as usize;
        if !fan(&table.corners[corners.clone()]).eq(triangles[numbers.clone()].iter().copied()) {
            return Err("a face whose fan is not its triangles");
        }
        if !triangle_normals.is_empty() {
            let c = &table.corner_normals[corners.clone()];
            if !(c.iter().all(|&i| i == NO_NORMAL) || c.iter().all(|&i| (i as usize) < normals)) {
                return Err("a face's normals neither all given nor all absent");
            }
            if !fan(c).eq(triangle_normals[numbers].iter().copied()) {
                return Err("a face whose normals are not its triangles'");
            }
        }
    }
    Ok(())
}

/// The fan (c0, c1, c2), (c0, c2, c3), … of a face's corners `c` (at
/// least 3).
fn fan(c: &[u32]) -> impl Iterator<Item = [u32; 3]> + '_ {
    (1..c.len() - 1).map(move |j| [c[0], c[j], c[j + 1]])
}

/// Appends the format's values.
#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    /// A count; a mesh's counts fit in u32 (its invariants), and a string's
    /// length does because the reader refuses longer ones.
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }

    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }

    fn vec3(&mut self, v: Vec3) {
        v.to_array().into_iter().for_each(|x| self.f32(x));
    }

    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }
}

/// Reads the format's values, each checked against the bytes left.
struct Reader<'b> {
    bytes: &'b [u8],
    at: usize,
}

impl<'b> Reader<'b> {
    fn bad(&self, reason: &str) -> SceneError {
        SceneError::InvalidMesh {
            message: format!("mesh bytes, at byte {}: {reason}", self.at),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'b [u8], SceneError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&end| end <= self.bytes.len())
            .ok_or_else(|| self.bad("the bytes end early"))?;
        let taken = &self.bytes[self.at..end];
        self.at = end;
        Ok(taken)
    }

    /// `n` items of `size` bytes, checked against the bytes left before
    /// anything is allocated.
    fn array(&mut self, n: usize, size: usize) -> Result<&'b [u8], SceneError> {
        let total = n
            .checked_mul(size)
            .ok_or_else(|| self.bad("the bytes end early"))?;
        self.take(total)
    }

    fn u32(&mut self) -> Result<u32, SceneError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn u64(&mut self) -> Result<u64, SceneError> {
        let lo = u64::from(self.u32()?);
        let hi = u64::from(self.u32()?);
        Ok(lo | hi << 32)
    }

    fn f32(&mut self) -> Result<f32, SceneError> {
        self.u32().map(f32::from_bits)
    }

    fn vec3(&mut self) -> Result<Vec3, SceneError> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }

    fn u32s(&mut self, n: usize) -> Result<Vec<u32>, SceneError> {
        let raw = self.array(n, 4)?;
        Ok(raw
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    fn triples(&mut self, n: usize) -> Result<Vec<[u32; 3]>, SceneError> {
        // Checked: 3 n overflows a 32-bit usize for large n.
        let words = n
            .checked_mul(3)
            .ok_or_else(|| self.bad("the bytes end early"))?;
        let flat = self.u32s(words)?;
        Ok(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    }

    fn vec3s(&mut self, n: usize) -> Result<Vec<Vec3>, SceneError> {
        Ok(self
            .triples(n)?
            .into_iter()
            .map(|c| {
                Vec3::new(
                    f32::from_bits(c[0]),
                    f32::from_bits(c[1]),
                    f32::from_bits(c[2]),
                )
            })
            .collect())
    }

    fn string(&mut self) -> Result<String, SceneError> {
        let n = self.u32()? as usize;
        let raw = self.take(n)?;
        String::from_utf8(raw.to_vec()).map_err(|_| self.bad("a string that is not UTF-8"))
    }

    fn material(&mut self) -> Result<Material, SceneError> {
        let name = self.string()?;
        let [ambient, diffuse, specular] = [self.vec3()?, self.vec3()?, self.vec3()?];
        let shininess = self.f32()?;
        let emission = self.vec3()?;
        let ior = self.f32()?;
        let dissolve = self.f32()?;
        let transmission_filter = self.vec3()?;
        let illum = match self.u32()? {
            NO_ILLUM => None,
            i if i <= MAX_ILLUM => Some(i as u8),
            _ => return Err(self.bad("an illum beyond 10")),
        };
        let finite = [ambient, diffuse, specular, emission, transmission_filter]
            .iter()
            .all(|v| v.is_finite())
            && [shininess, ior, dissolve].iter().all(|x| x.is_finite());
        if !finite || !(0.0..=1.0).contains(&dissolve) {
            return Err(self.bad("a material number not finite, or a dissolve outside [0, 1]"));
        }
        Ok(Material {
            name,
            ambient,
            diffuse,
            specular,
            shininess,
            emission,
            ior,
            dissolve,
            transmission_filter,
            illum,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LoadOptions, default_scene, load_obj_bundle};

    /// An OBJ with everything the format holds: a quad and a triangle,
    /// normals on the quad only, two materials (one from the MTL, one not
    /// defined there: a warning), an unknown statement (another warning).
    const OBJ: &str = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n\
        vn 0 0 1\nusemtl red\nf 1//1 2//1 3//1 4//1\nusemtl blue\nf 1 2 5\nfoo bar\n";
    const MTL: &str = "newmtl red\nKd 0.8 0.1 0.1\nd 0.5\nillum 2\n";

    fn meshes() -> Vec<Mesh> {
        let files = [("a.obj", OBJ.as_bytes()), ("m.mtl", MTL.as_bytes())];
        vec![
            default_scene(&LoadOptions::TRIANGLES).unwrap(),
            load_obj_bundle(&files, &LoadOptions::TRIANGLES).unwrap(),
            load_obj_bundle(&files, &LoadOptions::POLYGONS).unwrap(),
        ]
    }

    #[test]
    fn a_mesh_round_trips() {
        for mesh in meshes() {
            let bytes = mesh.to_bytes();
            let back = Mesh::from_bytes(&bytes).unwrap();
            assert_eq!(back.to_bytes(), bytes);
            assert_eq!(back.positions(), mesh.positions());
            assert_eq!(back.triangles(), mesh.triangles());
            assert_eq!(back.triangle_materials(), mesh.triangle_materials());
            assert_eq!(back.materials(), mesh.materials());
            assert_eq!(back.warnings(), mesh.warnings());
            assert_eq!(back.primitives(), mesh.primitives());
            assert_eq!(back.face_count(), mesh.face_count());
            for t in 0..mesh.triangle_count() {
                assert_eq!(back.triangle_normals(t), mesh.triangle_normals(t));
            }
            for f in 0..mesh.face_count() {
                assert_eq!(back.face(f), mesh.face(f));
            }
        }
    }

    #[test]
    fn the_test_mesh_has_what_the_format_holds() {
        let [_, triangles, polygons] = <[Mesh; 3]>::try_from(meshes()).ok().unwrap();
        assert!(triangles.has_normals() && triangles.warnings().len() >= 2);
        assert!(triangles.materials().iter().any(|m| m.illum == Some(2)));
        assert_eq!(polygons.face_count(), 2);
    }

    #[test]
    fn every_truncation_is_an_error() {
        for mesh in meshes() {
            let bytes = mesh.to_bytes();
            for end in 0..bytes.len() {
                assert!(Mesh::from_bytes(&bytes[..end]).is_err(), "{end}");
            }
        }
    }

    proptest::proptest! {
        /// Any changed byte: an error, or a mesh that writes back to the
        /// changed bytes (never a panic).
        #[test]
        fn a_changed_byte_is_refused_or_kept(which in 0usize..3, at in 0usize..4096, value: u8) {
            let bytes = &mut meshes()[which].to_bytes();
            let at = at % bytes.len();
            bytes[at] = value;
            if let Ok(mesh) = Mesh::from_bytes(bytes) {
                proptest::prop_assert_eq!(&mesh.to_bytes(), bytes);
            }
        }
    }
}
