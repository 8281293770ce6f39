//! The Wavefront OBJ reader: positions, faces, normals and `usemtl` groups
//! into a [`Mesh`], with the MTL files it names.
//!
//! Not from the paper; triangle numbering follows `shared/bench/PROTOCOL.md`
//! (faces in file order, a k-gon split as the fan (v0,v1,v2), (v0,v2,v3), …,
//! consecutive numbers), in both [`Primitives`] modes.
//!
//! One pass over the text both validates and builds, so that every error
//! names its line (tobj 4's errors carry none) and a 33 MB file loads in a
//! fraction of a second. tobj is not used for reading: it numbers `l` lines as
//! faces, re-indexes positions per group, invents normals for corners without
//! one, takes `mtllib` arguments only after a space, panics on a
//! one-component `Kd`, and reports no lines; the tests use it as an
//! independent reference instead. Invariants: a file is loaded whole or is an
//! error; positions are the f32 values Rust parses from the text; what was
//! tolerated is a [`LoadWarning`] in the mesh.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;

use crate::error::{IndexKind, LoadWarning, ParseErrorKind, SceneError, parse_error};
use crate::lexer::{Ignored, Lines, decode_text, parse_f32, rest_after_keyword};
use crate::material::Material;
use crate::mesh::{FaceTable, MAX_TRIANGLES, MAX_VERTICES, Mesh, NO_NORMAL, Primitives};
use crate::mtl::parse_mtl;

/// How to load an OBJ file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub struct LoadOptions {
    /// Fan-split faces into triangles (the default), or also keep them as
    /// polygons.
    pub primitives: Primitives,
}

impl LoadOptions {
    /// Triangles only: faces of more than 3 vertices are fan-split.
    pub const TRIANGLES: LoadOptions = LoadOptions {
        primitives: Primitives::Triangles,
    };
    /// Faces kept as polygons (the triangle table is still filled).
    pub const POLYGONS: LoadOptions = LoadOptions {
        primitives: Primitives::Polygons,
    };
}

/// Loads an OBJ file and the MTL files its `mtllib` lines name (resolved
/// relative to the OBJ file's folder).
///
/// A missing or unreadable MTL file is not an error: its materials take
/// default values and the mesh records a [`LoadWarning`].
///
/// # Errors
/// [`SceneError::Io`] if the OBJ file cannot be read; [`SceneError::Parse`]
/// (naming the file and line) for malformed text in the OBJ or an MTL file;
/// [`SceneError::Empty`] if the OBJ file has no face.
pub fn load_obj(path: &Path, options: &LoadOptions) -> Result<Mesh, SceneError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        file: file.clone(),
        source,
    })?;
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut read_mtl = |name: &str| -> Result<(String, Vec<u8>), String> {
        let mtl_path = folder.join(name);
        match std::fs::read(&mtl_path) {
            Ok(bytes) => Ok((mtl_path.display().to_string(), bytes)),
            // Files written on Windows may name the library with backslashes.
            Err(error) if name.contains('\\') => {
                let unix_path = folder.join(name.replace('\\', "/"));
                std::fs::read(&unix_path)
                    .map(|bytes| (unix_path.display().to_string(), bytes))
                    .map_err(|_| format!("{}: {error}", mtl_path.display()))
            }
            Err(error) => Err(format!("{}: {error}", mtl_path.display())),
        }
    };
    load(&file, &bytes, &mut read_mtl, options)
}

/// Loads an OBJ file held in memory (no file system needed, e.g. in WASM):
/// `name` labels it in errors and warnings, and `mtl` returns the bytes of
/// the MTL file called by the name an `mtllib` line gives, or `None` if there
/// is none.
///
/// # Errors
/// As [`load_obj`], except that there is no I/O.
pub fn load_obj_bytes(
    name: &str,
    obj: &[u8],
    mtl: &dyn Fn(&str) -> Option<Vec<u8>>,
    options: &LoadOptions,
) -> Result<Mesh, SceneError> {
    let mut read_mtl = |mtl_name: &str| {
        mtl(mtl_name)
            .map(|bytes| (mtl_name.to_owned(), bytes))
            .ok_or_else(|| "no such MTL file was provided".to_owned())
    };
    load(name, obj, &mut read_mtl, options)
}

/// Finds an MTL file by the name an `mtllib` line gives: its label for
/// messages and its bytes, or why it could not be had.
pub(crate) type MtlReader<'a> = dyn FnMut(&str) -> Result<(String, Vec<u8>), String> + 'a;

/// Parses `bytes` as the OBJ file `file`, then reads its MTL files.
pub(crate) fn load(
    file: &str,
    bytes: &[u8],
    read_mtl: &mut MtlReader<'_>,
    options: &LoadOptions,
) -> Result<Mesh, SceneError> {
    let text = decode_text(file, bytes)?;
    let mut parser = ObjParser::new(file, options.primitives);
    for (line, content) in Lines::new(text) {
        parser.statement(line, &content)?;
    }
    parser.finish(read_mtl)
}

/// The material slot of faces before any `usemtl`.
const NO_USEMTL: u32 = 0;

/// A `usemtl` name seen in the file.
struct Slot {
    /// The name, `""` for [`NO_USEMTL`].
    name: String,
    /// The first `usemtl` line naming it.
    line: usize,
    /// Whether any face uses it.
    used: bool,
}

/// A positive index beyond the elements defined so far, checked against the
/// whole file's count at the end (the OBJ format does not forbid forward
/// references, and some exporters write them).
struct ForwardReference {
    /// The face's line.
    line: usize,
    /// Which index of the corner.
    kind: IndexKind,
    /// The index as written (1-based).
    index: i64,
}

/// One corner of the face being read.
#[derive(Clone, Copy)]
struct Corner {
    /// 0-based position index.
    position: u32,
    /// 0-based normal index, if the corner gives one.
    normal: Option<u32>,
}

/// The state of one pass over an OBJ file.
struct ObjParser<'f> {
    /// The OBJ file's label for messages.
    file: &'f str,
    /// `v` lines so far.
    positions: Vec<Vec3>,
    /// `vn` lines so far.
    normals: Vec<Vec3>,
    /// How many `vt` lines so far (checked, not kept: nothing is textured).
    texcoords: usize,
    /// Fan triangles so far, in PROTOCOL order.
    triangles: Vec<[u32; 3]>,
    /// Material slots per triangle, mapped to material indices at the end.
    triangle_slots: Vec<u32>,
    /// Filled (back to triangle 0) from the first face with normals on.
    triangle_normals: Vec<[u32; 3]>,
    /// The faces, when loading for polygons.
    faces: Option<FaceTable>,
    /// Material slots: [`NO_USEMTL`], then each `usemtl` name in order.
    slots: Vec<Slot>,
    /// The slot of each `usemtl` name.
    slot_of: HashMap<String, u32>,
    /// The slot of the latest `usemtl`.
    current_slot: u32,
    /// `mtllib` arguments with their lines.
    libraries: Vec<(String, usize)>,
    /// Indices to check once the whole file is read.
    forward: Vec<ForwardReference>,
    /// Faces with normals on only some corners: the first line, and how many.
    partial_normals: Option<(usize, usize)>,
    /// Skipped statements, summarised at the end.
    ignored: Ignored,
    /// Warnings so far.
    warnings: Vec<LoadWarning>,
    /// The corners of the face being read, kept to reuse its allocation.
    corners: Vec<Corner>,
}

impl<'f> ObjParser<'f> {
    /// A parser for the OBJ file labelled `file`.
    fn new(file: &'f str, primitives: Primitives) -> Self {
        ObjParser {
            file,
            positions: Vec::new(),
            normals: Vec::new(),
            texcoords: 0,
            triangles: Vec::new(),
            triangle_slots: Vec::new(),
            triangle_normals: Vec::new(),
            faces: (primitives == Primitives::Polygons).then(FaceTable::new),
            slots: vec![Slot {
                name: String::new(),
                line: 0,
                used: false,
            }],
            slot_of: HashMap::new(),
            current_slot: NO_USEMTL,
            libraries: Vec::new(),
            forward: Vec::new(),
            partial_normals: None,
            ignored: Ignored::default(),
            warnings: Vec::new(),
            corners: Vec::new(),
        }
    }

    /// A parse error on `line` of this file.
    fn error(&self, line: usize, kind: ParseErrorKind) -> SceneError {
        parse_error(self.file, line, kind)
    }

    /// Reads one logical line.
    fn statement(&mut self, line: usize, content: &str) -> Result<(), SceneError> {
        let mut tokens = content.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            return Ok(());
        };
        match keyword {
            "v" => {
                let position = self.vector(line, "v", "vertex coordinate", tokens)?;
                if self.positions.len() >= MAX_VERTICES {
                    return Err(self.too_many(line, "vertices", MAX_VERTICES));
                }
                self.positions.push(position);
            }
            "f" | "fo" => self.face(line, tokens)?,
            "vn" => {
                let normal = self.vector(line, "vn", "normal coordinate", tokens)?;
                if self.normals.len() >= MAX_VERTICES {
                    return Err(self.too_many(line, "normals", MAX_VERTICES));
                }
                self.normals.push(normal);
            }
            "vt" => {
                let mut count = 0;
                for token in tokens {
                    parse_f32(self.file, line, "texture coordinate", token)?;
                    count += 1;
                }
                if !(1..=3).contains(&count) {
                    return Err(self.error(
                        line,
                        ParseErrorKind::WrongCount {
                            statement: "vt",
                            expected: "1 to 3 values (u [v [w]])",
                            found: count,
                        },
                    ));
                }
                self.texcoords += 1;
            }
            "usemtl" => self.use_material(line, rest_after_keyword(content, keyword)),
            "mtllib" => {
                let name = rest_after_keyword(content, keyword);
                if name.is_empty() {
                    self.warnings.push(LoadWarning::at(
                        self.file,
                        line,
                        "`mtllib` names no file; skipped",
                    ));
                } else {
                    self.libraries.push((name.to_owned(), line));
                }
            }
            // Grouping, smoothing and display attributes do not change the
            // geometry.
            "g" | "o" | "s" | "mg" | "usemap" | "maplib" | "lod" | "bevel" | "c_interp"
            | "d_interp" | "shadow_obj" | "trace_obj" => {}
            "l" | "p" => self.ignored.note(
                keyword,
                line,
                "is a line or point element, not a surface (it takes no triangle number)",
            ),
            "vp" | "cstype" | "deg" | "bmat" | "step" | "curv" | "curv2" | "surf" | "parm"
            | "trim" | "hole" | "scrv" | "sp" | "end" | "con" | "ctech" | "stech" => {
                self.ignored.note(
                    keyword,
                    line,
                    "is free-form geometry, which is not supported",
                );
            }
            other => self.ignored.note(other, line, "is not an OBJ statement"),
        }
        Ok(())
    }

    /// The error for a count past `limit`.
    fn too_many(&self, line: usize, what: &'static str, limit: usize) -> SceneError {
        self.error(
            line,
            ParseErrorKind::TooMany {
                what,
                limit: limit as u64,
            },
        )
    }

    /// Reads `x y z` of a `v` or `vn` line. A `v` line may add `w` (a weight
    /// for rational curves, meaningless for polygons) or `r g b` (a vertex
    /// colour), which are checked and dropped.
    fn vector<'t>(
        &self,
        line: usize,
        statement: &'static str,
        what: &'static str,
        tokens: impl Iterator<Item = &'t str>,
    ) -> Result<Vec3, SceneError> {
        let mut xyz = [0.0f32; 3];
        let mut count = 0;
        for token in tokens {
            let value = parse_f32(self.file, line, what, token)?;
            if let Some(slot) = xyz.get_mut(count) {
                *slot = value;
            }
            count += 1;
        }
        let allowed: &[usize] = if statement == "v" { &[3, 4, 6] } else { &[3] };
        if !allowed.contains(&count) {
            let expected = if statement == "v" {
                "3 coordinates (x y z, then optionally w or r g b)"
            } else {
                "3 coordinates (x y z)"
            };
            return Err(self.error(
                line,
                ParseErrorKind::WrongCount {
                    statement,
                    expected,
                    found: count,
                },
            ));
        }
        Ok(Vec3::from_array(xyz))
    }

    /// Turns a face index as written into a 0-based one, given `count`
    /// elements of its kind so far.
    fn resolve(
        &mut self,
        line: usize,
        kind: IndexKind,
        index: i64,
        count: usize,
    ) -> Result<u32, SceneError> {
        if index > 0 {
            if index as u64 > count as u64 {
                self.forward.push(ForwardReference { line, kind, index });
            }
            // An index too large for u32 is caught by the forward check,
            // since no count exceeds MAX_VERTICES.
            Ok(u32::try_from(index - 1).unwrap_or(u32::MAX))
        } else if index < 0 {
            let back = index.unsigned_abs();
            if back > count as u64 {
                return Err(self.error(
                    line,
                    ParseErrorKind::RelativeIndexBeforeStart { kind, index, count },
                ));
            }
            Ok((count as u64 - back) as u32)
        } else {
            Err(self.error(line, ParseErrorKind::ZeroIndex { kind }))
        }
    }

    /// Reads one corner `v`, `v/vt`, `v//vn` or `v/vt/vn`.
    fn corner(&mut self, line: usize, token: &str) -> Result<Corner, SceneError> {
        let bad = || {
            parse_error(
                self.file,
                line,
                ParseErrorKind::BadValue {
                    what: "face vertex",
                    token: token.to_owned(),
                    expected: "v, v/vt, v//vn or v/vt/vn with integer indices",
                },
            )
        };
        // Split at '/' by bytes ('/' is ASCII, so every cut is a char
        // boundary): `str::split` sets up a char searcher per corner, and
        // corners are most of an OBJ file.
        let mut rest = Some(token);
        let mut parts = std::iter::from_fn(|| {
            let field = rest?;
            match field.bytes().position(|b| b == b'/') {
                Some(i) => {
                    rest = Some(&field[i + 1..]);
                    Some(&field[..i])
                }
                None => {
                    rest = None;
                    Some(field)
                }
            }
        });
        let v = parts.next().and_then(parse_index).ok_or_else(bad)?;
        let vt = parts.next();
        let vn = parts.next();
        if parts.next().is_some() {
            return Err(bad());
        }
        let (vt, vn) = match (vt, vn) {
            (None, _) => (None, None),
            (Some(vt), None) => (Some(parse_index(vt).ok_or_else(bad)?), None),
            (Some(""), Some(vn)) => (None, Some(parse_index(vn).ok_or_else(bad)?)),
            (Some(vt), Some(vn)) => (
                Some(parse_index(vt).ok_or_else(bad)?),
                Some(parse_index(vn).ok_or_else(bad)?),
            ),
        };
        let position = self.resolve(line, IndexKind::Vertex, v, self.positions.len())?;
        if let Some(vt) = vt {
            self.resolve(line, IndexKind::TexCoord, vt, self.texcoords)?;
        }
        let normal = match vn {
            Some(vn) => Some(self.resolve(line, IndexKind::Normal, vn, self.normals.len())?),
            None => None,
        };
        Ok(Corner { position, normal })
    }

    /// Reads an `f` line and adds its fan triangles (and, for polygons, the
    /// face).
    fn face<'t>(
        &mut self,
        line: usize,
        tokens: impl Iterator<Item = &'t str>,
    ) -> Result<(), SceneError> {
        let mut corners = std::mem::take(&mut self.corners);
        corners.clear();
        for token in tokens {
            corners.push(self.corner(line, token)?);
        }
        let k = corners.len();
        if k < 3 {
            return Err(self.error(line, ParseErrorKind::TooFewVertices { count: k }));
        }
        if self.triangles.len() + (k - 2) > MAX_TRIANGLES {
            return Err(self.too_many(line, "triangles", MAX_TRIANGLES));
        }

        let with_normals = corners.iter().filter(|c| c.normal.is_some()).count();
        if with_normals != 0 && with_normals != k {
            let (_, count) = self.partial_normals.get_or_insert((line, 0));
            *count += 1;
        }
        let normals = (with_normals == k).then_some(());
        if normals.is_some() && self.triangle_normals.len() < self.triangles.len() {
            self.triangle_normals
                .resize(self.triangles.len(), [NO_NORMAL; 3]);
        }
        let normal = |c: &Corner| c.normal.unwrap_or(NO_NORMAL);

        let slot = self.current_slot;
        self.slots[slot as usize].used = true;
        let first = corners[0];
        for pair in corners[1..].windows(2) {
            self.triangles
                .push([first.position, pair[0].position, pair[1].position]);
            self.triangle_slots.push(slot);
            if normals.is_some() {
                self.triangle_normals
                    .push([normal(&first), normal(&pair[0]), normal(&pair[1])]);
            } else if !self.triangle_normals.is_empty() {
                self.triangle_normals.push([NO_NORMAL; 3]);
            }
        }

        if let Some(table) = self.faces.as_mut() {
            table.corners.extend(corners.iter().map(|c| c.position));
            if normals.is_some() && table.corner_normals.len() < table.corners.len() - k {
                table
                    .corner_normals
                    .resize(table.corners.len() - k, NO_NORMAL);
            }
            if normals.is_some() {
                table.corner_normals.extend(corners.iter().map(normal));
            } else if !table.corner_normals.is_empty() {
                table
                    .corner_normals
                    .extend(std::iter::repeat_n(NO_NORMAL, k));
            }
            table.materials.push(slot);
            // MAX_TRIANGLES is u32::MAX, checked above.
            table.first_triangle.push(self.triangles.len() as u32);
        }
        self.corners = corners;
        Ok(())
    }

    /// Reads a `usemtl` line. An empty name returns to the default material.
    fn use_material(&mut self, line: usize, name: &str) {
        if name.is_empty() {
            self.current_slot = NO_USEMTL;
            return;
        }
        self.current_slot = match self.slot_of.get(name) {
            Some(&slot) => slot,
            None => {
                let slot = self.slots.len() as u32;
                self.slots.push(Slot {
                    name: name.to_owned(),
                    line,
                    used: false,
                });
                self.slot_of.insert(name.to_owned(), slot);
                slot
            }
        };
    }

    /// Checks what could only be checked at the end, reads the MTL files and
    /// assembles the mesh.
    fn finish(mut self, read_mtl: &mut MtlReader<'_>) -> Result<Mesh, SceneError> {
        for reference in &self.forward {
            let count = match reference.kind {
                IndexKind::Vertex => self.positions.len(),
                IndexKind::TexCoord => self.texcoords,
                IndexKind::Normal => self.normals.len(),
            };
            if reference.index as u64 > count as u64 {
                return Err(self.error(
                    reference.line,
                    ParseErrorKind::IndexOutOfRange {
                        kind: reference.kind,
                        index: reference.index,
                        count,
                    },
                ));
            }
        }
        if self.triangles.is_empty() {
            return Err(SceneError::Empty {
                file: self.file.to_owned(),
                vertices: self.positions.len(),
            });
        }
        if !self.triangle_normals.is_empty() {
            self.triangle_normals
                .resize(self.triangles.len(), [NO_NORMAL; 3]);
        }
        if let Some(table) = self.faces.as_mut()
            && !table.corner_normals.is_empty()
        {
            table.corner_normals.resize(table.corners.len(), NO_NORMAL);
        }
        if let Some((line, count)) = self.partial_normals {
            self.warnings.push(LoadWarning::at(
                self.file,
                line,
                format!("{count} face(s) give normals for only some corners; they are loaded without normals"),
            ));
        }
        let file = self.file;
        std::mem::take(&mut self.ignored).into_warnings(file, "OBJ", &mut self.warnings);

        let materials = self.read_libraries(read_mtl)?;
        let (materials, slot_material) = self.assign_materials(materials);
        let remap = |slots: &mut Vec<u32>| {
            for slot in slots.iter_mut() {
                *slot = slot_material[*slot as usize];
            }
        };
        remap(&mut self.triangle_slots);
        if let Some(table) = self.faces.as_mut() {
            remap(&mut table.materials);
        }
        Ok(Mesh {
            positions: self.positions,
            triangles: self.triangles,
            triangle_materials: self.triangle_slots,
            normals: self.normals,
            triangle_normals: self.triangle_normals,
            faces: self.faces,
            materials,
            warnings: self.warnings,
        })
    }

    /// Reads every MTL file the `mtllib` lines name, once each, merging
    /// materials by name (a later definition replaces an earlier one in
    /// place, with a warning).
    fn read_libraries(
        &mut self,
        read_mtl: &mut MtlReader<'_>,
    ) -> Result<Vec<Material>, SceneError> {
        let mut materials: Vec<Material> = Vec::new();
        let mut index: HashMap<String, (usize, String, usize)> = HashMap::new();
        let mut seen: Vec<String> = Vec::new();
        for (argument, line) in std::mem::take(&mut self.libraries) {
            // `mtllib a.mtl b.mtl` names two files, but a file name may also
            // hold spaces: try the whole argument first.
            let found = match read_mtl(&argument) {
                Ok(found) => vec![Ok(found)],
                Err(_) if argument.contains(|c: char| c.is_ascii_whitespace()) => argument
                    .split_ascii_whitespace()
                    .map(|name| read_mtl(name).map_err(|reason| (name.to_owned(), reason)))
                    .collect(),
                Err(reason) => vec![Err((argument.clone(), reason))],
            };
            for result in found {
                let (label, bytes) = match result {
                    Ok(found) => found,
                    Err((name, reason)) => {
                        self.warnings.push(LoadWarning::at(
                            self.file,
                            line,
                            format!("material library \"{name}\" not found ({reason}); its materials take default values"),
                        ));
                        continue;
                    }
                };
                if seen.contains(&label) {
                    continue;
                }
                seen.push(label.clone());
                for (material, mtl_line) in parse_mtl(&label, &bytes, &mut self.warnings)? {
                    match index.get(&material.name) {
                        Some((i, first_file, first_line)) => {
                            self.warnings.push(LoadWarning::at(
                                &label,
                                mtl_line,
                                format!(
                                    "material \"{}\" was already defined at {first_file}:{first_line}; this later definition is used",
                                    material.name
                                ),
                            ));
                            materials[*i] = material;
                        }
                        None => {
                            index.insert(
                                material.name.clone(),
                                (materials.len(), label.clone(), mtl_line),
                            );
                            materials.push(material);
                        }
                    }
                }
            }
        }
        Ok(materials)
    }

    /// Maps each `usemtl` slot to a material index, adding default materials
    /// where a used slot has no definition.
    fn assign_materials(&mut self, mut materials: Vec<Material>) -> (Vec<Material>, Vec<u32>) {
        let by_name: HashMap<&str, u32> = materials
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.as_str(), i as u32))
            .collect();
        let mut slot_material = vec![0u32; self.slots.len()];
        let mut added = Vec::new();
        for (slot, target) in self.slots.iter().zip(slot_material.iter_mut()) {
            // MTL names are never empty, so the default slot finds nothing.
            if let Some(&i) = by_name.get(slot.name.as_str()) {
                *target = i;
                continue;
            }
            if !slot.name.is_empty() {
                self.warnings.push(LoadWarning::at(
                    self.file,
                    slot.line,
                    format!(
                        "material \"{}\" is not defined in any MTL file; it takes default values",
                        slot.name
                    ),
                ));
            }
            if slot.used {
                *target = (materials.len() + added.len()) as u32;
                added.push(Material::named(slot.name.clone()));
            }
        }
        materials.extend(added);
        (materials, slot_material)
    }
}

/// Parses a face index: an optional sign and decimal digits. `None` for
/// anything else (including more digits than any i64 holds).
fn parse_index(text: &str) -> Option<i64> {
    /// 18 decimal digits always fit in an i64 (whose maximum has 19).
    const MAX_DIGITS: usize = 18;
    let bytes = text.as_bytes();
    let (negative, digits) = match bytes.first()? {
        b'-' => (true, &bytes[1..]),
        b'+' => (false, &bytes[1..]),
        _ => (false, bytes),
    };
    if digits.is_empty() || digits.len() > MAX_DIGITS {
        return None;
    }
    let mut value: i64 = 0;
    for &digit in digits {
        let d = digit.wrapping_sub(b'0');
        if d > 9 {
            return None;
        }
        value = value * 10 + i64::from(d);
    }
    Some(if negative { -value } else { value })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_mtl(_: &str) -> Option<Vec<u8>> {
        None
    }

    fn load_text(text: &str, options: &LoadOptions) -> Result<Mesh, SceneError> {
        load_obj_bytes("test.obj", text.as_bytes(), &no_mtl, options)
    }

    fn load_ok(text: &str) -> Mesh {
        load_text(text, &LoadOptions::TRIANGLES).expect("valid OBJ")
    }

    /// Loads `text`, which must fail with a parse error in test.obj; returns
    /// the line, the kind and the displayed message.
    fn load_err(text: &[u8]) -> (usize, ParseErrorKind, String) {
        let e = load_obj_bytes("test.obj", text, &no_mtl, &LoadOptions::TRIANGLES)
            .expect_err("a parse error");
        let shown = e.to_string();
        match e {
            SceneError::Parse { file, line, kind } => {
                assert_eq!(file, "test.obj");
                assert!(shown.starts_with(&format!("test.obj:{line}: ")), "{shown}");
                assert!(!shown.contains('\n'), "one line: {shown}");
                (line, kind, shown)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

    #[test]
    fn triangle_and_quad_in_protocol_order() {
        let mesh = load_ok(&format!("{SQUARE}v 2 0 0\nf 1 2 5\nf 1 2 3 4\nf 2 5 3\n"));
        assert_eq!(
            mesh.triangles(),
            &[[0, 1, 4], [0, 1, 2], [0, 2, 3], [1, 4, 2]]
        );
        assert_eq!(mesh.primitives(), Primitives::Triangles);
        assert_eq!(mesh.face_count(), 0);
        assert!(!mesh.has_normals());
        assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
    }

    #[test]
    fn pentagon_fans_from_its_first_vertex() {
        let mesh = load_ok("v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 3 4 5 1 2\n");
        assert_eq!(mesh.triangles(), &[[2, 3, 4], [2, 4, 0], [2, 0, 1]]);
    }

    #[test]
    fn polygon_mode_keeps_faces_with_their_triangle_numbers() {
        let text = format!("{SQUARE}v 2 0 0\nf 1 2 5\nf 1 2 3 4\nf 2 5 3\n");
        let mesh = load_text(&text, &LoadOptions::POLYGONS).expect("valid");
        assert_eq!(mesh.primitives(), Primitives::Polygons);
        assert_eq!(
            mesh.triangle_count(),
            4,
            "the triangle table is still filled"
        );
        let faces: Vec<_> = mesh.faces().collect();
        assert_eq!(faces.len(), 3);
        assert_eq!(faces[0].vertices, &[0, 1, 4]);
        assert_eq!(faces[1].vertices, &[0, 1, 2, 3]);
        assert_eq!(faces[2].vertices, &[1, 4, 2]);
        let ranges: Vec<_> = faces.iter().map(|f| f.triangles()).collect();
        assert_eq!(ranges, [0..1, 1..3, 3..4]);
        assert_eq!(mesh.face_of_triangle(2), Some(1));
        assert_eq!(mesh.face_of_triangle(3), Some(2));
        assert_eq!(mesh.face_of_triangle(4), None);
        // Triangle 1 is (v0,v1,v2) of the quad, below the diagonal y = x;
        // triangle 2 is (v0,v2,v3), above it.
        assert_eq!(mesh.fan_triangle_at(1, Vec3::new(0.7, 0.2, 0.0)), Some(1));
        assert_eq!(mesh.fan_triangle_at(1, Vec3::new(0.2, 0.7, 0.0)), Some(2));
        assert_eq!(mesh.fan_triangle_at(0, Vec3::new(0.5, 0.0, 0.0)), Some(0));
        assert_eq!(mesh.fan_triangle_at(3, Vec3::ZERO), None);
        // Face 0 is collinear, so the statistics are over the unit square
        // (perimeter 4) and the triangle (1,0)-(2,0)-(1,1) (area 0.5).
        assert_eq!(mesh.is_degenerate_face(0), Some(true));
        assert_eq!(mesh.is_degenerate_face(1), Some(false));
        let stats = mesh.stats();
        assert_eq!(stats.primitives, Primitives::Polygons);
        assert_eq!((stats.count, stats.total), (2, 3));
        assert_eq!(stats.mean_area, 0.75);
        let expected = (4.0 + 2.0 + 2f64.sqrt()) / 2.0;
        assert!((stats.mean_circumference - expected).abs() < 1e-12);
        let corners = stats.bounds.map(|b| (b.min(), b.max()));
        assert_eq!(corners, Some((Vec3::ZERO, Vec3::new(2.0, 1.0, 0.0))));
    }

    #[test]
    fn negative_indices_count_back_from_the_latest_vertex() {
        // Interleaved v and f lines: each relative index counts from the
        // vertices defined before its own line.
        let mesh =
            load_ok("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -4 -1 -2\nf 1 -3 4\n");
        assert_eq!(mesh.triangles(), &[[0, 1, 2], [0, 3, 2], [0, 1, 3]]);
    }

    #[test]
    fn corners_with_texcoords_and_normals() {
        let mesh = load_ok(
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0 0\nvt 1 0\nvt 0.5\nvn 0 0 1\nvn 0 0 -1\n\
             f 1/1/1 2/2/1 3/3/2\nf 1//2 2//2 3//2\nf 1/1 2/2 3/3\nf 1 2 3\nf 1/1/1 2/2 3/3/1\n",
        );
        assert_eq!(mesh.normals(), &[Vec3::Z, Vec3::NEG_Z]);
        assert!(mesh.has_normals());
        assert_eq!(mesh.triangle_normals(0), Some([0, 0, 1]));
        assert_eq!(mesh.triangle_normals(1), Some([1, 1, 1]));
        assert_eq!(mesh.triangle_normals(2), None);
        assert_eq!(mesh.triangle_normals(3), None);
        assert_eq!(
            mesh.triangle_normals(4),
            None,
            "normals on only some corners"
        );
        assert_eq!(mesh.warnings().len(), 1, "{:?}", mesh.warnings());
        assert_eq!(mesh.warnings()[0].line, Some(13));
    }

    #[test]
    fn normals_start_late_and_are_backfilled() {
        let mesh =
            load_ok("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3\nf 1//1 2//1 3//1\nf 1 2 3\n");
        assert_eq!(mesh.triangle_normals(0), None);
        assert_eq!(mesh.triangle_normals(1), Some([0, 0, 0]));
        assert_eq!(mesh.triangle_normals(2), None);
    }

    #[test]
    fn polygon_normals_are_per_corner() {
        let text = format!("{SQUARE}vn 0 0 1\nf 1 2 3\nf 1//1 2//1 3//1 4//1\nf 1 2 3\n");
        let mesh = load_text(&text, &LoadOptions::POLYGONS).expect("valid");
        let normals: Vec<_> = mesh.faces().map(|f| f.normals).collect();
        assert_eq!(normals, [None, Some(&[0, 0, 0, 0][..]), None]);
    }

    #[test]
    fn crlf_tabs_comments_continuations_and_bom() {
        let mesh = load_ok(
            "\u{feff}# comment\r\nv\t0 0 0 \t\r\nv 1 0 0 # x\r\nv 0 \\\r\n 1 0\r\n# C:\\dir\\\r\nf 1 2 3\r\n",
        );
        assert_eq!(mesh.positions(), &[Vec3::ZERO, Vec3::X, Vec3::Y]);
        assert_eq!(mesh.triangles(), &[[0, 1, 2]]);
    }

    #[test]
    fn continuation_keeps_the_first_line_number() {
        let (line, _, _) = load_err(b"v 0 0 0\nv 1 \\\n 0 0\nv 0 1 \\\n x\nf 1 2 3\n");
        assert_eq!(line, 4);
    }

    #[test]
    fn positions_are_the_f32_nearest_the_text() {
        let mesh = load_ok("v 0.1 -9.01818e-05 16777217\nv 1e-3 2.5E2 .5\nv +3 -0 7.\nf 1 2 3\n");
        let expected = [
            Vec3::new(0.1, -9.01818e-05, 16777216.0),
            Vec3::new(0.001, 250.0, 0.5),
            Vec3::new(3.0, -0.0, 7.0),
        ];
        assert_eq!(mesh.positions(), &expected);
    }

    #[test]
    fn vertex_w_and_colour_are_accepted_and_dropped() {
        let mesh = load_ok("v 0 0 0 2\nv 1 0 0 1 0 0\nv 0 1 0\nf 1 2 3\n");
        assert_eq!(mesh.positions(), &[Vec3::ZERO, Vec3::X, Vec3::Y]);
    }

    #[test]
    fn degenerate_faces_keep_their_numbers() {
        let mesh = load_ok("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 1 2\nf 1 2 3\nf 1 2 4\n");
        assert_eq!(mesh.triangle_count(), 3);
        let degenerate: Vec<bool> = (0..3).map(|t| mesh.is_degenerate_triangle(t)).collect();
        assert_eq!(degenerate, [true, true, false]);
        let stats = mesh.stats();
        assert_eq!((stats.count, stats.total, stats.mean_area), (1, 3, 0.5));
    }

    #[test]
    fn lines_points_and_unknown_statements_are_warnings() {
        let mesh = load_ok(
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nf 1 2 3\nl 2 3\np 1\nfoo bar\ng grp\ns 1\no obj\n",
        );
        assert_eq!(mesh.triangle_count(), 1, "l and p take no triangle numbers");
        let shown: Vec<String> = mesh.warnings().iter().map(ToString::to_string).collect();
        assert_eq!(shown.len(), 3, "{shown:#?}");
        assert!(shown[0].starts_with("test.obj:4: warning: `l`") && shown[0].contains("2 lines"));
        assert!(shown[1].starts_with("test.obj:7: warning: `p`"));
        assert!(shown[2].starts_with("test.obj:8: warning: `foo`"));
    }

    #[test]
    fn forward_references_within_the_file_are_allowed() {
        let mesh = load_ok("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
        assert_eq!(mesh.triangles(), &[[0, 1, 2]]);
    }

    // One test per class of bad input: each must name the file and the line.

    #[test]
    fn malformed_coordinate() {
        let (line, kind, shown) = load_err(b"v 0 0 0\nv 1.0e 0 0\nv 0 1 0\nf 1 2 3\n");
        assert_eq!(line, 2);
        assert!(matches!(kind, ParseErrorKind::BadValue { .. }));
        assert_eq!(
            shown,
            "test.obj:2: bad vertex coordinate \"1.0e\" (expected a number)"
        );
    }

    #[test]
    fn malformed_face_index() {
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3x\n");
        assert_eq!(line, 4);
        assert!(matches!(
            kind,
            ParseErrorKind::BadValue {
                what: "face vertex",
                ..
            }
        ));
        for token in ["1/2/3/4", "/1", "1/", "1//", "1.5", "--1", ""] {
            let text = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1 2 3 {token}/\n");
            let (line, kind, _) = load_err(text.as_bytes());
            assert_eq!(line, 6, "{token}");
            assert!(
                matches!(kind, ParseErrorKind::BadValue { .. }),
                "{token}: {kind:?}"
            );
        }
    }

    #[test]
    fn wrong_number_of_coordinates() {
        let (line, kind, _) = load_err(b"v 0 0\n");
        assert_eq!(line, 1);
        assert!(matches!(
            kind,
            ParseErrorKind::WrongCount {
                statement: "v",
                found: 2,
                ..
            }
        ));
        let (line, kind, _) = load_err(b"v 0 0 0\nvn 0 0 1 0\n");
        assert_eq!(line, 2);
        assert!(matches!(
            kind,
            ParseErrorKind::WrongCount {
                statement: "vn",
                found: 4,
                ..
            }
        ));
    }

    #[test]
    fn index_out_of_range() {
        let (line, kind, shown) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n");
        assert_eq!(line, 5);
        assert_eq!(
            kind,
            ParseErrorKind::IndexOutOfRange {
                kind: IndexKind::Vertex,
                index: 4,
                count: 3
            }
        );
        assert_eq!(
            shown,
            "test.obj:5: vertex index 4 is out of range (the file defines 3)"
        );
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//2 3//1\n");
        assert_eq!(line, 5);
        assert!(matches!(
            kind,
            ParseErrorKind::IndexOutOfRange {
                kind: IndexKind::Normal,
                ..
            }
        ));
        let (_, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999\n");
        assert!(matches!(kind, ParseErrorKind::IndexOutOfRange { .. }));
    }

    #[test]
    fn index_zero() {
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
        assert_eq!(line, 4);
        assert_eq!(
            kind,
            ParseErrorKind::ZeroIndex {
                kind: IndexKind::Vertex
            }
        );
    }

    #[test]
    fn relative_index_before_the_first_vertex() {
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
        assert_eq!(line, 3);
        assert_eq!(
            kind,
            ParseErrorKind::RelativeIndexBeforeStart {
                kind: IndexKind::Vertex,
                index: -3,
                count: 2
            }
        );
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/-2 2/-1 3/-1\n");
        assert_eq!(line, 5);
        assert!(matches!(
            kind,
            ParseErrorKind::RelativeIndexBeforeStart {
                kind: IndexKind::TexCoord,
                ..
            }
        ));
    }

    #[test]
    fn non_finite_coordinate() {
        for token in ["nan", "inf", "-infinity", "1e39"] {
            let text = format!("v 0 0 0\nv 1 0 0\nv 0 {token} 0\nf 1 2 3\n");
            let (line, kind, _) = load_err(text.as_bytes());
            assert_eq!(line, 3, "{token}");
            assert!(matches!(kind, ParseErrorKind::NotFinite { .. }), "{token}");
        }
        let (line, kind, _) = load_err(b"v 0 0 0\nvn 0 NaN 1\n");
        assert_eq!(line, 2);
        assert!(matches!(
            kind,
            ParseErrorKind::NotFinite {
                what: "normal coordinate",
                ..
            }
        ));
    }

    #[test]
    fn empty_file() {
        for text in ["", "# only a comment\n", "v 0 0 0\nv 1 0 0\n"] {
            match load_text(text, &LoadOptions::TRIANGLES) {
                Err(e @ SceneError::Empty { .. }) => {
                    assert!(e.to_string().starts_with("test.obj: no faces"), "{e}");
                }
                other => panic!("expected Empty for {text:?}, got {other:?}"),
            }
        }
    }

    #[test]
    fn binary_file() {
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\n\x01\x00\x02\nf 1 2 3\n");
        assert_eq!((line, kind), (3, ParseErrorKind::Binary));
        let (line, kind, shown) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 3 \xff\xfe\n");
        assert_eq!((line, kind), (5, ParseErrorKind::InvalidUtf8));
        assert!(shown.contains("UTF-8"));
    }

    #[test]
    fn face_with_fewer_than_three_vertices() {
        let (line, kind, _) = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\nf 1 2\n");
        assert_eq!(line, 6);
        assert_eq!(kind, ParseErrorKind::TooFewVertices { count: 2 });
        let (line, _, _) = load_err(b"v 0 0 0\nf\n");
        assert_eq!(line, 2);
    }

    #[test]
    fn io_error_names_the_file() {
        let path = Path::new("/nonexistent/dir/scene.obj");
        match load_obj(path, &LoadOptions::default()) {
            Err(e @ SceneError::Io { .. }) => {
                assert_eq!(e.to_string(), "cannot read /nonexistent/dir/scene.obj");
                // The OS's reason is the source, not repeated in Display.
                let source = std::error::Error::source(&e).map(ToString::to_string);
                assert!(source.is_some_and(|s| s.contains("os error")), "{e:?}");
            }
            other => panic!("expected Io, got {other:?}"),
        }
    }

    // Materials.

    const CUBE_MTL: &str = "newmtl red\nKd 1 0 0\nnewmtl lamp\nKe 5 5 5\n";

    fn with_mtl(name: &str) -> Option<Vec<u8>> {
        (name == "m.mtl").then(|| CUBE_MTL.as_bytes().to_vec())
    }

    #[test]
    fn materials_per_triangle_and_face() {
        let text = format!(
            "mtllib m.mtl\n{SQUARE}f 1 2 3\nusemtl lamp\nf 1 2 3 4\nusemtl red\nf 1 3 4\nusemtl\nf 1 2 4\n"
        );
        for options in [LoadOptions::TRIANGLES, LoadOptions::POLYGONS] {
            let mesh =
                load_obj_bytes("test.obj", text.as_bytes(), &with_mtl, &options).expect("valid");
            let names: Vec<&str> = mesh.materials().iter().map(|m| m.name.as_str()).collect();
            assert_eq!(names, ["red", "lamp", ""], "MTL order, then the default");
            assert_eq!(mesh.triangle_materials(), &[2, 1, 1, 0, 2]);
            assert_eq!(mesh.materials()[0].diffuse, Vec3::X);
            assert!(mesh.materials()[1].is_emissive());
            assert_eq!(mesh.material_index("lamp"), Some(1));
            assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
            if options == LoadOptions::POLYGONS {
                let face_materials: Vec<u32> = mesh.faces().map(|f| f.material).collect();
                assert_eq!(face_materials, [2, 1, 0, 2]);
            }
        }
    }

    #[test]
    fn mtllib_after_usemtl_still_applies() {
        let text = format!("{SQUARE}usemtl red\nf 1 2 3\nmtllib m.mtl\n");
        let mesh = load_obj_bytes(
            "test.obj",
            text.as_bytes(),
            &with_mtl,
            &LoadOptions::TRIANGLES,
        )
        .expect("valid");
        assert_eq!(
            mesh.materials()[mesh.triangle_materials()[0] as usize].diffuse,
            Vec3::X
        );
    }

    #[test]
    fn missing_mtl_is_a_warning_and_names_are_kept() {
        let text = format!(
            "mtllib gone.mtl\n{SQUARE}usemtl red\nf 1 2 3\nusemtl blue\nf 1 3 4\nusemtl red\nf 1 2 4\n"
        );
        let mesh = load_text(&text, &LoadOptions::TRIANGLES).expect("still loads");
        let names: Vec<&str> = mesh.materials().iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["red", "blue"]);
        assert_eq!(mesh.triangle_materials(), &[0, 1, 0]);
        assert_eq!(mesh.materials()[0], Material::named("red"));
        let shown: Vec<String> = mesh.warnings().iter().map(ToString::to_string).collect();
        assert_eq!(shown.len(), 3, "{shown:#?}");
        assert!(
            shown[0].starts_with("test.obj:1: warning: material library \"gone.mtl\" not found")
        );
        assert!(shown[1].starts_with("test.obj:6: warning: material \"red\" is not defined"));
        assert!(shown[2].starts_with("test.obj:8: warning: material \"blue\""));
    }

    #[test]
    fn mtllib_with_several_files_and_duplicate_names() {
        let libraries = |name: &str| match name {
            "a.mtl" => Some(b"newmtl x\nKd 1 0 0\n".to_vec()),
            "b.mtl" => Some(b"newmtl y\nnewmtl x\nKd 0 1 0\n".to_vec()),
            _ => None,
        };
        let text = format!("mtllib a.mtl b.mtl\nmtllib a.mtl\n{SQUARE}usemtl x\nf 1 2 3\n");
        let mesh = load_obj_bytes(
            "test.obj",
            text.as_bytes(),
            &libraries,
            &LoadOptions::TRIANGLES,
        )
        .expect("valid");
        let names: Vec<&str> = mesh.materials().iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["x", "y"]);
        assert_eq!(
            mesh.materials()[0].diffuse,
            Vec3::Y,
            "the later definition wins"
        );
        assert_eq!(mesh.warnings().len(), 1, "{:?}", mesh.warnings());
        assert_eq!(mesh.warnings()[0].file, "b.mtl");
        assert_eq!(mesh.warnings()[0].line, Some(2));
    }

    #[test]
    fn malformed_mtl_is_an_error_naming_the_mtl_file() {
        let bad = |_: &str| Some(b"newmtl x\n\nKd 1 zero 0\n".to_vec());
        let text = format!("mtllib bad.mtl\n{SQUARE}f 1 2 3\n");
        match load_obj_bytes("test.obj", text.as_bytes(), &bad, &LoadOptions::TRIANGLES) {
            Err(e @ SceneError::Parse { .. }) => {
                assert_eq!(
                    e.to_string(),
                    "bad.mtl:3: bad colour component \"zero\" (expected a number)"
                );
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn load_obj_reads_the_mtl_beside_the_obj() {
        let dir = std::env::temp_dir().join(format!("scene-obj-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        std::fs::write(dir.join("m.mtl"), CUBE_MTL).expect("write");
        let obj = dir.join("scene.obj");
        std::fs::write(
            &obj,
            format!("mtllib m.mtl\nmtllib missing.mtl\n{SQUARE}usemtl lamp\nf 1 2 3\n"),
        )
        .expect("write");
        let mesh = load_obj(&obj, &LoadOptions::default());
        std::fs::remove_dir_all(&dir).expect("clean up");
        let mesh = mesh.expect("loads");
        assert!(mesh.materials()[mesh.triangle_materials()[0] as usize].is_emissive());
        assert_eq!(mesh.warnings().len(), 1, "{:?}", mesh.warnings());
        assert!(mesh.warnings()[0].message.contains("missing.mtl"));
    }

    /// tobj is an independent OBJ reader: with its fan triangulation on, its
    /// models laid end to end give the same triangles, corner by corner, as
    /// ours for every shared scene (none has the `l` lines or forward
    /// references on which the two differ).
    #[test]
    fn agrees_with_tobj_on_every_shared_scene() {
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/scenes");
        let mut checked = 0;
        for entry in
            std::fs::read_dir(&scenes).unwrap_or_else(|e| panic!("{}: {e}", scenes.display()))
        {
            let path = entry.expect("directory entry").path();
            if path.extension().and_then(|e| e.to_str()) != Some("obj") {
                continue;
            }
            let ours = load_obj(&path, &LoadOptions::TRIANGLES).unwrap_or_else(|e| panic!("{e}"));
            let options = tobj::LoadOptions {
                triangulate: true,
                ..tobj::LoadOptions::default()
            };
            let (models, _) = tobj::load_obj(&path, &options).expect("tobj reads it");
            let theirs: Vec<[Vec3; 3]> = models
                .iter()
                .flat_map(|model| {
                    let at = |i: u32| Vec3::from_slice(&model.mesh.positions[3 * i as usize..]);
                    model
                        .mesh
                        .indices
                        .chunks_exact(3)
                        .map(move |t| [at(t[0]), at(t[1]), at(t[2])])
                })
                .collect();
            assert!(ours.triangle_soup() == theirs, "{}", path.display());
            checked += 1;
        }
        assert_eq!(checked, 8, "the shared scenes");
    }

    proptest::proptest! {
        /// Any mix of vertices and faces written as OBJ text, with absolute
        /// or relative indices and faces interleaved with the `v` lines,
        /// loads as the PROTOCOL fan of the intended vertices, bit-exact
        /// positions included, in both modes.
        #[test]
        fn written_scenes_load_as_their_fans(
            points in proptest::collection::vec(
                proptest::array::uniform3(-1e6f32..1e6f32), 3..24),
            faces in proptest::collection::vec(
                (proptest::collection::vec((0usize..1000, proptest::bool::ANY), 3..8), 0usize..1000),
                1..12),
        ) {
            // Face k is written once `defined` vertices exist and uses only
            // those, each index absolute or relative as drawn.
            let mut text = String::new();
            let mut written = 0;
            let mut expected_triangles = Vec::new();
            let mut expected_faces = Vec::new();
            for (corners, after) in &faces {
                let defined = (3 + after % (points.len() - 2)).max(written);
                while written < defined {
                    let [x, y, z] = points[written];
                    text.push_str(&format!("v {x} {y} {z}\n"));
                    written += 1;
                }
                let vertices: Vec<u32> = corners.iter().map(|&(i, _)| (i % defined) as u32).collect();
                text.push('f');
                for (&v, &(_, relative)) in vertices.iter().zip(corners) {
                    if relative {
                        text.push_str(&format!(" -{}", defined - v as usize));
                    } else {
                        text.push_str(&format!(" {}", v + 1));
                    }
                }
                text.push('\n');
                for i in 1..vertices.len() - 1 {
                    expected_triangles.push([vertices[0], vertices[i], vertices[i + 1]]);
                }
                expected_faces.push(vertices);
            }
            let mesh = load_text(&text, &LoadOptions::POLYGONS).expect("valid OBJ");
            let expected_points: Vec<Vec3> = points[..written].iter().map(|&p| Vec3::from_array(p)).collect();
            proptest::prop_assert_eq!(mesh.positions(), &expected_points[..]);
            proptest::prop_assert_eq!(mesh.triangles(), &expected_triangles[..]);
            let mut next = 0;
            for (face, vertices) in mesh.faces().zip(&expected_faces) {
                proptest::prop_assert_eq!(face.vertices, &vertices[..]);
                proptest::prop_assert_eq!(face.triangles(), next..next + vertices.len() as u32 - 2);
                next = face.triangles().end;
            }
            proptest::prop_assert_eq!(mesh.face_count(), faces.len());
            let triangles_only = load_text(&text, &LoadOptions::TRIANGLES).expect("valid OBJ");
            proptest::prop_assert_eq!(triangles_only.triangles(), mesh.triangles());
        }
    }

    #[test]
    fn parse_index_accepts_signed_integers_only() {
        assert_eq!(parse_index("17"), Some(17));
        assert_eq!(parse_index("-3"), Some(-3));
        assert_eq!(parse_index("+4"), Some(4));
        for bad in ["", "-", "+", "1.0", "x", "1e3", "1234567890123456789"] {
            assert_eq!(parse_index(bad), None, "{bad}");
        }
    }
}
