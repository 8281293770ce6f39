//! Where a scene opens: a viewpoint the user saved for it (kept with the
//! other settings between runs), else the camera of the shared ray sets'
//! `meta.json` when the scene is one of the shared ones and that camera is
//! inside the scene's box (Sponza, the conference room: from outside, their
//! framing view shows only a closed hull), else the framing view.
//!
//! Not from the paper. The shared layout is `DIR/scenes/NAME.obj` with its
//! rays in `DIR/bench/rays/NAME/` (`protocol::SharedDir`), whose
//! `meta.json` `protocol::SharedView` reads.

use std::path::Path;

use glam::Vec3;
use grid_core::Aabb;
use protocol::SharedDir;
use scene::Camera;
use serde::{Deserialize, Serialize};

/// Where the target of a viewpoint from `meta.json` is put, in box
/// diagonals ahead of the eye (the file gives a direction, the camera needs
/// a point to orbit about): inside a building, a room's width away.
const TARGET_DIAGONALS: f32 = 1.0 / 16.0;

/// A camera as saved: what `scene::Camera::new` takes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Viewpoint {
    /// Eye.
    pub(crate) eye: [f32; 3],
    /// Target.
    pub(crate) target: [f32; 3],
    /// Up.
    pub(crate) up: [f32; 3],
    /// Vertical field of view in degrees.
    pub(crate) fov: f32,
}

impl Viewpoint {
    /// The viewpoint of `camera`.
    pub(crate) fn of(camera: &Camera) -> Viewpoint {
        Viewpoint {
            eye: camera.eye().to_array(),
            target: camera.target().to_array(),
            up: camera.up().to_array(),
            fov: camera.vfov_deg(),
        }
    }

    /// The camera, if the saved values still make one (a hand-edited
    /// settings file may not).
    pub(crate) fn camera(&self) -> Option<Camera> {
        Camera::new(
            Vec3::from_array(self.eye),
            Vec3::from_array(self.target),
            Vec3::from_array(self.up),
            self.fov,
        )
        .ok()
    }
}

/// The shared data directory holding the scene file `scene` (`DIR` of
/// `DIR/scenes/NAME.obj`) and the scene's name there, if `scene` is in a
/// `scenes` folder.
fn shared_scene(scene: &Path) -> Option<(SharedDir, String)> {
    let folder = scene.parent()?;
    if folder.file_name()? != "scenes" {
        return None;
    }
    let name = scene.file_stem()?.to_str()?.to_string();
    Some((SharedDir::new(folder.parent()?), name))
}

/// The camera of the shared ray sets of `scene` (a file path), if they have
/// one and its eye is inside `bounds`. `None` for any scene that is not a
/// shared one or whose `meta.json` is missing or unreadable: then the
/// scene opens framed, as any other.
pub(crate) fn shared_viewpoint(scene: &Path, bounds: Aabb) -> Option<Camera> {
    let (shared, name) = shared_scene(scene)?;
    let view = shared.view(&name).ok()??;
    let eye = Vec3::from_array(view.eye);
    let inside = eye.cmpge(bounds.min()).all() && eye.cmple(bounds.max()).all();
    if !inside {
        return None;
    }
    let forward = Vec3::from_array(view.forward).try_normalize()?;
    let reach = (bounds.extent().length() * TARGET_DIAGONALS).max(f32::MIN_POSITIVE);
    let up = Vec3::from_array(view.up);
    Camera::new(eye, eye + forward * reach, up, view.vfov_deg).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_layout() {
        let (shared, name) =
            shared_scene(Path::new("../shared/scenes/sponza_dabrovic.obj")).unwrap();
        assert_eq!(
            shared.meta(&name),
            Path::new("../shared/bench/rays/sponza_dabrovic/meta.json")
        );
        assert!(shared_scene(Path::new("elsewhere/sponza_dabrovic.obj")).is_none());
    }

    #[test]
    fn a_camera_inside_the_box_is_used_and_one_outside_is_not() {
        let dir = std::env::temp_dir().join(format!("viewer-viewpoint-{}", std::process::id()));
        let rays = dir.join("bench/rays/room");
        std::fs::create_dir_all(&rays).unwrap();
        std::fs::create_dir_all(dir.join("scenes")).unwrap();
        let scene = dir.join("scenes/room.obj");
        let meta = |eye: [f64; 3]| {
            format!(
                r#"{{"scene": "x", "camera": {{"eye": [{}, {}, {}], "forward": [1.0, 0.0, 0.0],
                "up": [0.0, 1.0, 0.0], "vfov_deg": 70.0, "width": 8, "height": 8}},
                "light": [0.0, 5.0, 0.0]}}"#,
                eye[0], eye[1], eye[2]
            )
        };
        let bounds = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0)).unwrap();
        std::fs::write(rays.join("meta.json"), meta([1.0, 2.0, 3.0])).unwrap();
        let c = shared_viewpoint(&scene, bounds).unwrap();
        assert_eq!(c.eye(), Vec3::new(1.0, 2.0, 3.0));
        assert!((c.forward() - Vec3::X).length() < 1e-6);
        assert_eq!(c.vfov_deg(), 70.0);
        std::fs::write(rays.join("meta.json"), meta([1.0, 20.0, 3.0])).unwrap();
        assert!(shared_viewpoint(&scene, bounds).is_none(), "outside");
        std::fs::write(rays.join("meta.json"), "{ not json").unwrap();
        assert!(shared_viewpoint(&scene, bounds).is_none(), "unreadable");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn viewpoints_round_trip() {
        let c = scene::default_camera();
        assert_eq!(Viewpoint::of(&c).camera(), Some(c));
        let bad = Viewpoint {
            fov: 0.0,
            ..Viewpoint::of(&c)
        };
        assert_eq!(bad.camera(), None);
    }
}
