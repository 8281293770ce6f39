//! The scenes the bench runs: the shared ones, any OBJ file, and two it
//! generates as OBJ files (so that Embree's script reads exactly what
//! gridtrace loads) for issue 14's scale targets:
//! - the teapot in a stadium: the shared teapot (about 32 units wide)
//!   inside a floor and four walls 10^5 units across (`protocol`'s
//!   stadium, which `adversarial::teapot_in_a_stadium` of
//!   `docs/robustness.md` checks too), seen through the teapot's own
//!   camera;
//! - N copies of the dragon side by side (`--dragons 8`: 7M triangles), in
//!   a wall of ⌈√N⌉ columns facing a camera that frames them all.

use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use glam::Vec3;
use protocol::SharedDir;
use scene::{LoadOptions, load_obj};

use crate::rays::diagonal;

/// The shared scenes, by file stem, in the order they are reported.
pub const SHARED_SCENES: [&str; 8] = [
    "CornellBox-Original",
    "CornellBox-Water",
    "teapot",
    "bunny_lowres",
    "bunny",
    "dragon",
    "conference",
    "sponza_dabrovic",
];

/// The stadium's name in the report and for `--only`.
pub const STADIUM: &str = "teapot_stadium";

/// The name of `n` dragons in the report and for `--only`.
pub fn dragons_name(n: usize) -> String {
    format!("dragons_{n}")
}

/// The gap between neighbouring dragons, as a fraction of a dragon's size.
const DRAGON_GAP: f32 = 0.1;

/// A scene to bench and where its camera comes from.
pub struct Source {
    /// The name in the report (and for `--only`).
    pub name: String,
    pub obj: PathBuf,
    /// The shared ray sets whose `meta.json` camera and light to use (else
    /// a camera framing the scene's box).
    pub view_of: Option<String>,
    /// The size that sets the ray origin offset, if not the scene's box
    /// diagonal: the stadium's rays leave the teapot by the teapot's scale.
    pub scale: Option<f32>,
    /// What the scene is, for the report.
    pub about: String,
}

/// A shared scene, or any OBJ file, viewed as its shared ray sets are.
pub fn obj_file(path: &Path) -> Source {
    let name = stem(path);
    Source {
        about: String::new(),
        view_of: Some(name.clone()),
        name,
        obj: path.to_path_buf(),
        scale: None,
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The teapot in a stadium, written to `work/teapot_stadium.obj`.
pub fn teapot_stadium(shared: &SharedDir, work: &Path) -> Result<Source> {
    let teapot = shared.scene("teapot");
    let mesh = load_obj(&teapot, &LoadOptions::TRIANGLES)
        .with_context(|| format!("loading {}", teapot.display()))?;
    let mut positions = mesh.positions().to_vec();
    let mut tris = mesh.triangles().to_vec();
    // The walls after the teapot's own vertices and triangles.
    let base = positions.len() as u32;
    positions.extend(protocol::stadium_positions());
    tris.extend(protocol::stadium_triangles().map(|t| t.map(|i| i + base)));
    let obj = work.join(format!("{STADIUM}.obj"));
    write_obj(
        &obj,
        &positions,
        &tris,
        "the shared teapot inside a stadium",
    )?;
    let teapot_box = mesh
        .stats()
        .bounds
        .with_context(|| format!("{}: no triangles", teapot.display()))?;
    Ok(Source {
        name: STADIUM.into(),
        obj,
        view_of: Some("teapot".into()),
        scale: Some(diagonal(teapot_box)),
        about: format!(
            "the teapot ({} triangles) in a box {:.0}× its width; the teapot's camera and light",
            mesh.triangle_count(),
            2.0 * protocol::STADIUM_HALF_WIDTH
                / (teapot_box.max() - teapot_box.min()).max_element()
        ),
    })
}

/// `n` dragons side by side, written to `work/dragons_<n>.obj`.
pub fn dragons(shared: &SharedDir, work: &Path, n: usize) -> Result<Source> {
    let dragon = shared.scene("dragon");
    let mesh = load_obj(&dragon, &LoadOptions::TRIANGLES)
        .with_context(|| format!("loading {}", dragon.display()))?;
    let bounds = mesh
        .stats()
        .bounds
        .with_context(|| format!("{}: no triangles", dragon.display()))?;
    let step = (bounds.max() - bounds.min()) * (1.0 + DRAGON_GAP);
    let columns = (n as f64).sqrt().ceil() as usize;
    let count = mesh.positions().len();
    let mut positions = Vec::with_capacity(count * n);
    let mut tris = Vec::with_capacity(mesh.triangle_count() * n);
    for copy in 0..n {
        let (col, row) = (copy % columns, copy / columns);
        let shift = Vec3::new(col as f32 * step.x, row as f32 * step.y, 0.0);
        let base = positions.len() as u32;
        positions.extend(mesh.positions().iter().map(|&p| p + shift));
        tris.extend(
            mesh.triangles()
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    let obj = work.join(format!("{}.obj", dragons_name(n)));
    write_obj(&obj, &positions, &tris, &format!("{n} shared dragons"))?;
    Ok(Source {
        name: dragons_name(n),
        obj,
        view_of: None,
        scale: None,
        about: format!(
            "{n} copies of the dragon ({} triangles each) in {columns} columns; a camera framing them",
            mesh.triangle_count()
        ),
    })
}

/// Writes a triangle mesh as OBJ: `v` lines (shortest round-trip f32
/// decimals, so the file holds exactly these coordinates), then `f` lines
/// in triangle order (which is then the protocol's triangle numbering).
fn write_obj(path: &Path, positions: &[Vec3], tris: &[[u32; 3]], what: &str) -> Result<()> {
    let context = || format!("writing {}", path.display());
    let mut out = BufWriter::new(std::fs::File::create(path).with_context(context)?);
    writeln!(out, "# {what}, generated by the peers bench").with_context(context)?;
    for p in positions {
        writeln!(out, "v {} {} {}", p.x, p.y, p.z).with_context(context)?;
    }
    for t in tris {
        writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).with_context(context)?;
    }
    out.flush().with_context(context)
}
