//! Why an experiment could not be run to the end.
//!
//! Invariant: each error names what it was working on (the file written,
//! the scene built); `Display` is one line and leaves the `source()` to a
//! chain-walking reporter (anyhow's `{:#}`).

use std::path::PathBuf;

/// An error of [`crate::run`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// Figures were asked for, but the crate was built without its `plots`
    /// feature (plotters and a bundled font).
    #[error(
        "figures were asked for, but this build has no plotting (the analysis crate's `plots` feature is off)"
    )]
    PlotsUnavailable,
    /// The output directory could not be made.
    #[error("cannot create {}", dir.display())]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A result file could not be written.
    #[error("cannot write {}", file.display())]
    Write {
        /// The file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A figure could not be drawn.
    #[error("drawing {}: {message}", file.display())]
    Plot {
        /// The figure's file.
        file: PathBuf,
        /// What the plotting library said.
        message: String,
    },
    /// A synthetic scene's grid could not be made.
    #[error("{what}: the grid cannot be built")]
    Grid {
        /// The scene and resolution.
        what: String,
        /// What grid-core said.
        source: grid_core::GridError,
    },
    /// A grid an experiment cannot do without would not fit the memory
    /// budget of a synthetic build.
    #[error("{what}: over the memory budget of {budget} bytes")]
    OverBudget {
        /// The grid (or sweep) that did not fit.
        what: String,
        /// The budget.
        budget: u64,
    },
    /// A shared scene could not be loaded, or its grid built.
    #[error(transparent)]
    Scene(#[from] scene::SceneError),
    /// The renderer's scene did not match its grid.
    #[error(transparent)]
    Render(#[from] render::SceneMismatch),
    /// An experiment reads another's output, and it is not there.
    #[error("{}: {what}", file.display())]
    Input {
        /// The file read.
        file: std::path::PathBuf,
        /// What is missing, and which experiment writes it.
        what: String,
    },
    /// A shared ray set could not be read.
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
    /// The output directory's `calibration.csv` cannot be read or is
    /// malformed (delete it to calibrate afresh).
    #[error(transparent)]
    Calibration(#[from] grid_build::CalibrationError),
    /// A harness pass was asked for with arguments it does not take.
    #[error("harness: {message}")]
    Harness {
        /// What was wrong.
        message: String,
    },
    /// A harness pass could not be counted under callgrind.
    #[error("callgrind on `gridtrace harness {args}`: {message}")]
    Callgrind {
        /// The harness arguments.
        args: String,
        /// What went wrong (valgrind's stderr, or why it could not run).
        message: String,
    },
    /// A pool of worker threads could not be started.
    #[error("cannot start a pool of {threads} threads")]
    Threads {
        /// The threads asked for.
        threads: usize,
        /// What rayon said.
        source: rayon::ThreadPoolBuildError,
    },
    /// A calibration measured a constant that is no cost: the machine was
    /// too busy for the fits (nothing is written; run it again).
    #[error(
        "calibrate measured {constant} = {value} ns, which is not a positive cost; nothing written, run it again on a quieter machine"
    )]
    Unmeasurable {
        /// The constant's name.
        constant: &'static str,
        /// What came out.
        value: f64,
    },
}
