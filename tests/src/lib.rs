//! What the integration tests in `tests/` share: where the shared data
//! lives (its files are read with the `protocol` crate), and the exact
//! ray/triangle oracle ([`exact::exact_hit`]).

use std::path::PathBuf;

pub mod exact;

use protocol::SharedDir;

/// `../shared` beside the repository, where the scenes and ray sets live
/// (in CI too). Panics, naming the place looked at, if it is not there.
pub fn shared() -> SharedDir {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared");
    assert!(
        root.join("scenes").is_dir(),
        "shared scenes not found at {}",
        root.display()
    );
    SharedDir::new(root)
}
