//! A scene handed over as files in memory, the way a browser gives them
//! when the user picks or drops an OBJ with its MTL files: which of the
//! files is the OBJ, and which file each `mtllib` line means.
//!
//! Not from the paper. Invariants: the text is parsed by the OBJ loader
//! itself (`obj::load`, the parser [`crate::load_obj`] and
//! [`crate::load_obj_bytes`] use), so a bundle loads exactly as the same
//! files on disk would; errors name the file as the caller named it (an MTL
//! file by the name it was given, not by its `mtllib` spelling), with the
//! line.

use crate::error::SceneError;
use crate::mesh::Mesh;
use crate::obj::{LoadOptions, load};

/// The extension that marks the OBJ file among the files given.
const OBJ_EXTENSION: &str = ".obj";

/// The extension of material libraries.
const MTL_EXTENSION: &str = ".mtl";

/// Loads an OBJ file from `files`, (name, bytes) pairs such as a file
/// picker's selection, with the MTL files among them that its `mtllib`
/// lines name.
///
/// The OBJ is the first file whose name ends in `.obj` (in any case); if
/// none does, the first file that is not an `.mtl`, so that a file of
/// another kind gets the parser's error naming it rather than being passed
/// over. An `mtllib` name finds the file given under that name, else under
/// its last path component (a browser gives no folders), else the same
/// ignoring ASCII case; one that finds none is a [`crate::LoadWarning`],
/// as a missing file on disk is.
///
/// # Errors
/// [`SceneError::NoFile`] if `files` is empty; otherwise as
/// [`crate::load_obj_bytes`].
pub fn load_obj_bundle(files: &[(&str, &[u8])], options: &LoadOptions) -> Result<Mesh, SceneError> {
    let obj = bundle_obj(files).ok_or(SceneError::NoFile)?;
    let mut read_mtl = |wanted: &str| {
        find_mtl(files, wanted)
            .map(|(name, bytes)| ((*name).to_owned(), bytes.to_vec()))
            .ok_or_else(|| format!("{wanted}: not among the files given"))
    };
    load(obj.0, obj.1, &mut read_mtl, options)
}

/// The file of `files` that [`load_obj_bundle`] parses as the OBJ (see
/// there); `None` if there are no files.
pub fn bundle_obj<'f, 'a>(files: &'f [(&'a str, &'a [u8])]) -> Option<&'f (&'a str, &'a [u8])> {
    let has_extension = |name: &str, extension: &str| {
        name.len() >= extension.len()
            && name.as_bytes()[name.len() - extension.len()..]
                .eq_ignore_ascii_case(extension.as_bytes())
    };
    files
        .iter()
        .find(|(name, _)| has_extension(name, OBJ_EXTENSION))
        .or_else(|| {
            files
                .iter()
                .find(|(name, _)| !has_extension(name, MTL_EXTENSION))
        })
        .or_else(|| files.first())
}

/// The file an `mtllib` line's `wanted` means: by its whole name, then by
/// its last path component, then by that ignoring ASCII case.
fn find_mtl<'f, 'a>(
    files: &'f [(&'a str, &'a [u8])],
    wanted: &str,
) -> Option<&'f (&'a str, &'a [u8])> {
    let base = wanted.rsplit(['/', '\\']).next().unwrap_or(wanted);
    files
        .iter()
        .find(|(name, _)| *name == wanted)
        .or_else(|| files.iter().find(|(name, _)| *name == base))
        .or_else(|| {
            files
                .iter()
                .find(|(name, _)| name.eq_ignore_ascii_case(base))
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoadWarning;

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
    const MTL: &str = "newmtl red\nKd 0.8 0.1 0.1\n";

    fn load_files(files: &[(&str, &str)]) -> Result<Mesh, SceneError> {
        let files: Vec<(&str, &[u8])> = files.iter().map(|(n, t)| (*n, t.as_bytes())).collect();
        load_obj_bundle(&files, &LoadOptions::TRIANGLES)
    }

    fn red(mesh: &Mesh) -> bool {
        mesh.materials()
            .iter()
            .any(|m| m.name == "red" && (m.diffuse.x - 0.8).abs() < 1e-6)
    }

    #[test]
    fn the_obj_is_found_and_its_mtl_by_name_path_or_case() {
        let obj = format!("mtllib models\\Red.MTL\n{SQUARE}usemtl red\nf 1 2 3\nf 1 3 4\n");
        // The MTL listed first, the OBJ's extension in capitals, the
        // library named with a Windows path and another case.
        let mesh = load_files(&[("red.mtl", MTL), ("Square.OBJ", &obj)]).unwrap();
        let named = [("red.mtl", &b""[..]), ("Square.OBJ", &b""[..])];
        assert_eq!(bundle_obj(&named).map(|f| f.0), Some("Square.OBJ"));
        assert_eq!(bundle_obj(&named[..1]).map(|f| f.0), Some("red.mtl"));
        assert!(bundle_obj(&[]).is_none());
        assert_eq!(mesh.triangle_count(), 2);
        assert!(red(&mesh), "{:?}", mesh.materials());
        assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
        // The exact name wins over a case-insensitive one.
        let obj = format!("mtllib red.mtl\n{SQUARE}usemtl red\nf 1 2 3\n");
        let other = "newmtl red\nKd 0.1 0.1 0.8\n";
        let mesh = load_files(&[("RED.mtl", other), ("red.mtl", MTL), ("a.obj", &obj)]).unwrap();
        assert!(red(&mesh));
    }

    #[test]
    fn a_missing_mtl_is_a_warning_and_a_bad_one_names_its_file() {
        let obj = format!("mtllib gone.mtl\n{SQUARE}usemtl red\nf 1 2 3\n");
        let mesh = load_files(&[("a.obj", &obj)]).unwrap();
        assert!(
            mesh.warnings()
                .iter()
                .any(|w: &LoadWarning| w.message.contains("gone.mtl: not among the files given")),
            "{:?}",
            mesh.warnings()
        );
        let obj = format!("mtllib m.mtl\n{SQUARE}f 1 2 3\n");
        let e = load_files(&[("a.obj", &obj), ("m.mtl", "newmtl x\nKd 1 oops 1\n")]).unwrap_err();
        assert!(e.to_string().starts_with("m.mtl:2:"), "{e}");
    }

    #[test]
    fn a_file_that_is_not_an_obj_gets_an_error_naming_it() {
        // No .obj among them: the first file that is not an MTL is parsed,
        // and its error names it and the line.
        let png = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR";
        let files: [(&str, &[u8]); 2] = [("m.mtl", MTL.as_bytes()), ("picture.png", png)];
        let e = load_obj_bundle(&files, &LoadOptions::TRIANGLES).unwrap_err();
        assert!(e.to_string().starts_with("picture.png"), "{e}");
        let e = load_files(&[("notes.txt", "hello world\n")]).unwrap_err();
        assert!(e.to_string().starts_with("notes.txt"), "{e}");
        let e = load_files(&[("a.obj", "v 0 0 0\nf 1 2 x\n")]).unwrap_err();
        assert!(e.to_string().starts_with("a.obj:2:"), "{e}");
        assert!(matches!(load_files(&[]), Err(SceneError::NoFile)));
    }
}
