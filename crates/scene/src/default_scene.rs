//! The built-in scene: Morgan McGuire's OBJ version of the Cornell box
//! ("Created by Guedis Cardenas and Morgan McGuire at Williams College,
//! 2011. Released into the Public Domain."), compiled into the binary so
//! that `gridtrace render` with no file, and the viewer, always have
//! something to show — also in a web page with no file system. The copy
//! here differs from the original only by one stray `v .1 0 0` line removed
//! from the MTL file (a vertex statement inside a material, which MTL does
//! not have).

use glam::Vec3;

use crate::camera::Camera;
use crate::error::SceneError;
use crate::mesh::Mesh;
use crate::obj::{LoadOptions, load_obj_bytes};

/// The name the built-in scene reports in messages.
pub const DEFAULT_SCENE_NAME: &str = "CornellBox-Original.obj (built in)";

const OBJ: &[u8] = include_bytes!("../assets/CornellBox-Original.obj");
const MTL: &[u8] = include_bytes!("../assets/CornellBox-Original.mtl");

/// Loads the built-in Cornell box.
pub fn default_scene(options: &LoadOptions) -> Result<Mesh, SceneError> {
    load_obj_bytes(
        DEFAULT_SCENE_NAME,
        OBJ,
        &|name| (name == "CornellBox-Original.mtl").then(|| MTL.to_vec()),
        options,
    )
}

/// The classic view of the built-in Cornell box: from the open front,
/// level with the middle of the box.
pub fn default_camera() -> Camera {
    // The box spans x -1..1, y 0..2, z -1..1; from z = 3.9 a 39° field of
    // view shows its whole opening.
    Camera::new(
        Vec3::new(0.0, 1.0, 3.9),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::Y,
        39.0,
    )
    .expect("a constant camera that Camera::new accepts")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loads_with_materials() {
        let mesh = default_scene(&LoadOptions::default()).unwrap();
        assert_eq!(mesh.triangle_count(), 36);
        assert!(mesh.materials().iter().any(|m| m.is_emissive()));
        assert!(mesh.warnings().is_empty(), "{:?}", mesh.warnings());
    }
}
