//! The reader of Wavefront MTL files: the [`Material`]s an OBJ file's
//! `mtllib` names.
//!
//! Not from the paper; the statements follow the MTL specification
//! (Wavefront Technologies, "Advanced Visualizer" manual, appendix B1).
//! Invariants: every number of a loaded material is finite and the dissolve
//! is in [0, 1]; a malformed value is a [`SceneError`] naming the MTL file
//! and line, while statements this renderer has no use for (textures, PBR
//! extensions) are skipped with a warning.

use glam::Vec3;

use crate::error::{LoadWarning, ParseErrorKind, SceneError, parse_error};
use crate::lexer::{Ignored, Lines, decode_text, parse_f32, rest_after_keyword};
use crate::material::Material;

/// How far `d` and `1 - Tr` may differ, when a file gives both, before the
/// disagreement is worth a warning: MTL files write 4 to 6 decimals.
const DISSOLVE_AGREEMENT: f32 = 1e-4;

/// The largest illumination model the MTL specification defines (`illum 0`
/// to `illum 10`).
pub(crate) const MAX_ILLUM: u32 = 10;

/// A material being read, with what is needed to finish it.
struct Pending {
    material: Material,
    /// The `newmtl` line.
    line: usize,
    /// `d` as given, and its line.
    dissolve: Option<(f32, usize)>,
    /// `Tr` as given, and its line.
    transparency: Option<(f32, usize)>,
}

impl Pending {
    /// The material with `d`/`Tr` resolved.
    fn finish(mut self, file: &str, warnings: &mut Vec<LoadWarning>) -> (Material, usize) {
        match (self.dissolve, self.transparency) {
            (Some((d, _)), Some((tr, tr_line))) => {
                self.material.dissolve = d;
                if ((1.0 - tr) - d).abs() > DISSOLVE_AGREEMENT {
                    warnings.push(LoadWarning::at(
                        file,
                        tr_line,
                        format!(
                            "material \"{}\": `Tr {tr}` disagrees with `d {d}` (Tr should be 1 - d); using d",
                            self.material.name
                        ),
                    ));
                }
            }
            (Some((d, _)), None) => self.material.dissolve = d,
            (None, Some((tr, _))) => self.material.dissolve = 1.0 - tr,
            (None, None) => {}
        }
        (self.material, self.line)
    }
}

/// Reads an MTL file: its materials, each with the line of its `newmtl`, in
/// file order (a name defined twice appears twice; the caller merges).
/// Skipped statements become warnings.
///
/// # Errors
/// [`SceneError::Parse`] naming `file` and the line for binary data, a
/// malformed or non-finite number, a wrong number of values, or a `newmtl`
/// without a name.
pub(crate) fn parse_mtl(
    file: &str,
    bytes: &[u8],
    warnings: &mut Vec<LoadWarning>,
) -> Result<Vec<(Material, usize)>, SceneError> {
    let text = decode_text(file, bytes)?;
    let mut materials = Vec::new();
    let mut current: Option<Pending> = None;
    let mut ignored = Ignored::default();

    for (line, content) in Lines::new(text) {
        let mut tokens = content.split_ascii_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        if keyword == "newmtl" {
            if let Some(done) = current.take() {
                materials.push(done.finish(file, warnings));
            }
            let name = rest_after_keyword(&content, keyword);
            if name.is_empty() {
                return Err(parse_error(
                    file,
                    line,
                    ParseErrorKind::MissingName {
                        statement: "newmtl",
                    },
                ));
            }
            current = Some(Pending {
                material: Material::named(name),
                line,
                dissolve: None,
                transparency: None,
            });
            continue;
        }
        let Some(pending) = current.as_mut() else {
            ignored.note(keyword, line, "comes before any `newmtl`");
            continue;
        };
        let m = &mut pending.material;
        let values: Vec<&str> = tokens.collect();
        if let Some((statement, field)) = colour_field(m, keyword) {
            if let Some(colour) = parse_colour(file, line, statement, &values, &mut ignored)? {
                *field = colour;
            }
            continue;
        }
        match keyword {
            "Ns" => m.shininess = parse_single(file, line, "Ns", "specular exponent", &values)?,
            "Ni" => {
                let ior = parse_single(file, line, "Ni", "index of refraction", &values)?;
                if ior > 0.0 {
                    m.ior = ior;
                } else {
                    warnings.push(LoadWarning::at(
                        file,
                        line,
                        format!(
                            "material \"{}\": `Ni {ior}` is not positive; using 1",
                            m.name
                        ),
                    ));
                }
            }
            "d" => {
                // `d -halo f` makes the dissolve depend on the view angle;
                // the plain factor is the best a renderer without halos can do.
                let values = match values.split_first() {
                    Some((&"-halo", rest)) => {
                        ignored.note("d -halo", line, "is read as a plain `d`");
                        rest
                    }
                    _ => &values[..],
                };
                let d = parse_single(file, line, "d", "dissolve", values)?;
                pending.dissolve = Some((clamp_unit(file, line, "d", d, warnings), line));
            }
            "Tr" => {
                let tr = parse_single(file, line, "Tr", "transparency", &values)?;
                pending.transparency = Some((clamp_unit(file, line, "Tr", tr, warnings), line));
            }
            "illum" => {
                let [token] = values[..] else {
                    return Err(parse_error(
                        file,
                        line,
                        ParseErrorKind::WrongCount {
                            statement: "illum",
                            expected: "1 value",
                            found: values.len(),
                        },
                    ));
                };
                match token.parse::<u32>() {
                    Ok(model) if model <= MAX_ILLUM => m.illum = Some(model as u8),
                    _ => {
                        return Err(parse_error(
                            file,
                            line,
                            ParseErrorKind::BadValue {
                                what: "illumination model",
                                token: token.to_owned(),
                                expected: "an integer from 0 to 10",
                            },
                        ));
                    }
                }
            }
            texture if is_texture_statement(texture) => {
                ignored.note(
                    texture,
                    line,
                    "is a texture, and textures are not supported",
                );
            }
            other => ignored.note(other, line, "is not used by this renderer"),
        }
    }
    if let Some(done) = current.take() {
        materials.push(done.finish(file, warnings));
    }
    ignored.into_warnings(file, "MTL", warnings);
    Ok(materials)
}

/// The colour of `m` that the statement `keyword` sets, with the keyword's
/// static name for messages.
fn colour_field<'m>(m: &'m mut Material, keyword: &str) -> Option<(&'static str, &'m mut Vec3)> {
    Some(match keyword {
        "Ka" => ("Ka", &mut m.ambient),
        "Kd" => ("Kd", &mut m.diffuse),
        "Ks" => ("Ks", &mut m.specular),
        "Ke" => ("Ke", &mut m.emission),
        "Tf" => ("Tf", &mut m.transmission_filter),
        _ => return None,
    })
}

/// Whether `keyword` names a texture map (`map_Kd`, `bump`, `refl`, …).
fn is_texture_statement(keyword: &str) -> bool {
    keyword.starts_with("map_") || matches!(keyword, "bump" | "disp" | "decal" | "refl" | "norm")
}

/// Reads `Kd r [g b]` and friends: one value means grey (g = b = r, as the
/// specification says). `None` for the `spectral` and `xyz` forms, which are
/// skipped with a warning.
fn parse_colour(
    file: &str,
    line: usize,
    keyword: &'static str,
    values: &[&str],
    ignored: &mut Ignored,
) -> Result<Option<Vec3>, SceneError> {
    if matches!(values.first(), Some(&"spectral" | &"xyz")) {
        ignored.note(
            &format!("{keyword} {}", values[0]),
            line,
            "is not supported (only RGB colours); the default is kept",
        );
        return Ok(None);
    }
    let what = "colour component";
    match values {
        [grey] => Ok(Some(Vec3::splat(parse_f32(file, line, what, grey)?))),
        [r, g, b] => Ok(Some(Vec3::new(
            parse_f32(file, line, what, r)?,
            parse_f32(file, line, what, g)?,
            parse_f32(file, line, what, b)?,
        ))),
        _ => Err(parse_error(
            file,
            line,
            ParseErrorKind::WrongCount {
                statement: keyword,
                expected: "1 or 3 values (r [g b])",
                found: values.len(),
            },
        )),
    }
}

/// Reads a statement with exactly one number.
fn parse_single(
    file: &str,
    line: usize,
    keyword: &'static str,
    what: &'static str,
    values: &[&str],
) -> Result<f32, SceneError> {
    match values {
        [token] => parse_f32(file, line, what, token),
        _ => Err(parse_error(
            file,
            line,
            ParseErrorKind::WrongCount {
                statement: keyword,
                expected: "1 value",
                found: values.len(),
            },
        )),
    }
}

/// `value` clamped to [0, 1], with a warning if that changed it.
fn clamp_unit(
    file: &str,
    line: usize,
    keyword: &str,
    value: f32,
    warnings: &mut Vec<LoadWarning>,
) -> f32 {
    let clamped = value.clamp(0.0, 1.0);
    if clamped != value {
        warnings.push(LoadWarning::at(
            file,
            line,
            format!("`{keyword} {value}` is outside [0, 1]; using {clamped}"),
        ));
    }
    clamped
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{DEFAULT_DIFFUSE, DEFAULT_SHININESS};

    fn parse(text: &str) -> Result<(Vec<Material>, Vec<LoadWarning>), SceneError> {
        let mut warnings = Vec::new();
        let materials = parse_mtl("test.mtl", text.as_bytes(), &mut warnings)?;
        Ok((materials.into_iter().map(|(m, _)| m).collect(), warnings))
    }

    fn parse_ok(text: &str) -> (Vec<Material>, Vec<LoadWarning>) {
        parse(text).expect("valid MTL")
    }

    fn parse_err(text: &str) -> (usize, ParseErrorKind, String) {
        let e = parse(text).expect_err("a parse error");
        let shown = e.to_string();
        match e {
            SceneError::Parse { file, line, kind } => {
                assert_eq!(file, "test.mtl");
                (line, kind, shown)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    #[test]
    fn reads_every_supported_statement() {
        let (materials, warnings) = parse_ok(
            "# header\r\n\
             newmtl glass \r\n\
             \tKa 0.1 0.2 0.3 # ambient\r\n\
             \tKd 0.5\r\n\
             \tKs 0.9 0.8 0.7\r\n\
             \tNs 200\r\n\
             \tNi 1.5\r\n\
             \td 0.25\r\n\
             \tKe 17 12 4\r\n\
             \tTf 0.1 0.1 0.1\r\n\
             \tillum 7\r\n",
        );
        assert!(warnings.is_empty(), "{warnings:?}");
        let [glass] = &materials[..] else {
            panic!("one material expected: {materials:?}")
        };
        assert_eq!(glass.name, "glass");
        assert_eq!(glass.ambient, Vec3::new(0.1, 0.2, 0.3));
        assert_eq!(glass.diffuse, Vec3::splat(0.5));
        assert_eq!(glass.specular, Vec3::new(0.9, 0.8, 0.7));
        assert_eq!(
            (glass.shininess, glass.ior, glass.dissolve),
            (200.0, 1.5, 0.25)
        );
        assert_eq!(glass.transparency(), 0.75);
        assert_eq!(glass.emission, Vec3::new(17.0, 12.0, 4.0));
        assert!(glass.is_emissive());
        assert_eq!(glass.transmission_filter, Vec3::splat(0.1));
        assert_eq!(glass.illum, Some(7));
    }

    #[test]
    fn unspecified_values_take_the_defaults() {
        let (materials, _) = parse_ok("newmtl plain\n");
        assert_eq!(materials[0], Material::named("plain"));
        assert!(!materials[0].is_emissive());
        assert_eq!(materials[0].dissolve, 1.0);
    }

    #[test]
    fn tr_is_one_minus_d_and_d_wins() {
        let (materials, warnings) =
            parse_ok("newmtl a\nTr 0.25\nnewmtl b\nd 0.5\nTr 0.5\nnewmtl c\nTr 0.9\nd 0.3\n");
        let dissolves: Vec<f32> = materials.iter().map(|m| m.dissolve).collect();
        assert_eq!(dissolves, [0.75, 0.5, 0.3]);
        assert_eq!(warnings.len(), 1, "only c disagrees: {warnings:?}");
        assert_eq!(warnings[0].line, Some(7));
    }

    #[test]
    fn skipped_statements_are_warnings_with_counts() {
        let (materials, warnings) = parse_ok(
            "Kd 1 0 0\nnewmtl a\nmap_Kd a.png\nmap_Kd b.png\nPr 0.5\nKd spectral x.rfl\nd -halo 0.5\n",
        );
        assert_eq!(materials[0].diffuse, Vec3::splat(DEFAULT_DIFFUSE));
        assert_eq!(materials[0].dissolve, 0.5);
        let shown: Vec<String> = warnings.iter().map(ToString::to_string).collect();
        assert_eq!(warnings.len(), 5, "{shown:#?}");
        assert!(
            shown[0].starts_with("test.mtl:1: warning: `Kd`"),
            "{shown:#?}"
        );
        assert!(
            shown
                .iter()
                .any(|w| w.starts_with("test.mtl:3:") && w.contains("2 lines"))
        );
    }

    #[test]
    fn malformed_number_names_line() {
        let (line, kind, shown) = parse_err("newmtl a\nKd 0.5 x 0.5\n");
        assert_eq!(line, 2);
        assert!(matches!(kind, ParseErrorKind::BadValue { .. }));
        assert_eq!(
            shown,
            "test.mtl:2: bad colour component \"x\" (expected a number)"
        );
    }

    #[test]
    fn non_finite_value_is_an_error() {
        let (line, kind, _) = parse_err("newmtl a\n\nNs inf\n");
        assert_eq!(line, 3);
        assert!(matches!(kind, ParseErrorKind::NotFinite { .. }));
    }

    #[test]
    fn two_component_colour_is_an_error() {
        let (line, kind, _) = parse_err("newmtl a\nKd 0.5 0.5\n");
        assert_eq!(line, 2);
        assert!(matches!(kind, ParseErrorKind::WrongCount { found: 2, .. }));
    }

    #[test]
    fn newmtl_without_name_is_an_error() {
        let (line, kind, _) = parse_err("newmtl a\nnewmtl   # no name\n");
        assert_eq!(line, 2);
        assert_eq!(
            kind,
            ParseErrorKind::MissingName {
                statement: "newmtl"
            }
        );
    }

    #[test]
    fn bad_illum_is_an_error() {
        let (line, _, shown) = parse_err("newmtl a\nillum 11\n");
        assert_eq!(line, 2);
        assert!(shown.contains("illumination model \"11\""), "{shown}");
    }

    #[test]
    fn binary_mtl_is_an_error() {
        let (line, kind, _) = parse_err("newmtl a\nKd 1 1 1\n\0\0\0");
        assert_eq!((line, kind), (3, ParseErrorKind::Binary));
    }

    #[test]
    fn agrees_with_tobj_on_the_cornell_box_materials() {
        // tobj is an independent MTL reader; on the shared Cornell box files
        // (which it can read) both must give the same values.
        for name in ["CornellBox-Original.mtl", "CornellBox-Water.mtl"] {
            let path = format!(
                "{}/../../../shared/scenes/{name}",
                env!("CARGO_MANIFEST_DIR")
            );
            let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
            let (ours, _) = parse_ok(std::str::from_utf8(&bytes).expect("text"));
            let (theirs, _) =
                tobj::load_mtl_buf(&mut std::io::Cursor::new(&bytes)).expect("tobj reads it");
            assert_eq!(ours.len(), theirs.len(), "{name}");
            for (m, t) in ours.iter().zip(&theirs) {
                assert_eq!(m.name, t.name);
                let v = |c: Option<[f32; 3]>, default: Vec3| c.map_or(default, Vec3::from);
                assert_eq!(m.ambient, v(t.ambient, Vec3::ZERO), "{}", m.name);
                assert_eq!(m.diffuse, v(t.diffuse, Vec3::splat(DEFAULT_DIFFUSE)));
                assert_eq!(m.specular, v(t.specular, Vec3::ZERO));
                assert_eq!(m.emission, v(t.emissive, Vec3::ZERO));
                assert_eq!(m.shininess, t.shininess.unwrap_or(DEFAULT_SHININESS));
                assert_eq!(m.ior, t.optical_density.unwrap_or(1.0));
                assert_eq!(m.dissolve, t.dissolve.unwrap_or(1.0));
                assert_eq!(m.illum, t.illumination_model);
            }
        }
    }
}
