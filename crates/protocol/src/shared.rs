//! The shared benchmark data (`shared/` beside the repository): the scenes
//! that have reference ray sets, the names of their sets, and where each
//! file lives.
//!
//! ```text
//! shared/scenes/<scene>.obj
//! shared/bench/rays/<scene>/<set>.rays          the rays
//! shared/bench/rays/<scene>/<set>.embree.hits   Intel Embree's closest hits
//! shared/bench/rays/<scene>/meta.json           the camera and light they came from
//! ```

use std::path::{Path, PathBuf};

use crate::{ProtocolError, SharedView};

/// The scenes with reference ray sets, by file stem, smallest first
/// within each family.
pub const SCENES: [&str; 8] = [
    "CornellBox-Original",
    "CornellBox-Water",
    "bunny",
    "bunny_lowres",
    "teapot",
    "sponza_dabrovic",
    "conference",
    "dragon",
];

/// The ray sets of every scene: eye rays, one diffuse bounce from each
/// primary hit, and rays from each primary hit towards the light (whose
/// Embree hits are closest hits too).
pub const SETS: [&str; 3] = ["primary", "bounce", "shadow"];

/// The shared data directory, and the paths of its files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SharedDir {
    root: PathBuf,
}

impl SharedDir {
    /// The shared data at `root` (the directory holding `scenes/` and
    /// `bench/`). Nothing is checked until a file is read.
    pub fn new(root: impl Into<PathBuf>) -> SharedDir {
        SharedDir { root: root.into() }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `scenes/<scene>.obj`.
    pub fn scene(&self, scene: &str) -> PathBuf {
        self.root.join("scenes").join(format!("{scene}.obj"))
    }

    /// `bench/rays/<scene>/`, the directory of a scene's ray sets.
    pub fn ray_sets(&self, scene: &str) -> PathBuf {
        self.root.join("bench").join("rays").join(scene)
    }

    /// `bench/rays/<scene>/<set>.rays`.
    pub fn rays(&self, scene: &str, set: &str) -> PathBuf {
        self.ray_sets(scene).join(format!("{set}.rays"))
    }

    /// `bench/rays/<scene>/<set>.embree.hits`.
    pub fn embree_hits(&self, scene: &str, set: &str) -> PathBuf {
        self.ray_sets(scene).join(format!("{set}.embree.hits"))
    }

    /// `bench/rays/<scene>/meta.json`.
    pub fn meta(&self, scene: &str) -> PathBuf {
        self.ray_sets(scene).join("meta.json")
    }

    /// The camera and light `scene`'s ray sets were made from (its
    /// [`meta`](SharedDir::meta) file), or `None` if it has no such file.
    pub fn view(&self, scene: &str) -> Result<Option<SharedView>, ProtocolError> {
        SharedView::read(&self.meta(scene))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_follow_the_layout() {
        let s = SharedDir::new("/data/shared");
        assert_eq!(
            s.scene("teapot"),
            Path::new("/data/shared/scenes/teapot.obj")
        );
        assert_eq!(
            s.rays("teapot", "bounce"),
            Path::new("/data/shared/bench/rays/teapot/bounce.rays")
        );
        assert_eq!(
            s.embree_hits("teapot", "shadow"),
            Path::new("/data/shared/bench/rays/teapot/shadow.embree.hits")
        );
        assert_eq!(
            s.meta("dragon"),
            Path::new("/data/shared/bench/rays/dragon/meta.json")
        );
    }
}
