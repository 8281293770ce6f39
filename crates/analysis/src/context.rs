//! What every experiment needs: where its files go, how many rays and
//! repeats, the progress log, and writing its CSV and figures.

use std::path::PathBuf;

use glam::Vec3;
use grid_core::Ray;

use crate::AnalysisError;
use crate::figure::Panel;
use crate::run::Options;
use crate::synth::{BEAM_DIRECTION, RAY_SEED, parallel_rays};

/// Rays per measurement at most in a `quick` run.
const QUICK_RAYS: usize = 5000;

/// An experiment's settings and outputs.
pub(crate) struct Ctx<'a> {
    out: PathBuf,
    pub(crate) shared: PathBuf,
    pub(crate) rays: usize,
    pub(crate) repeats: usize,
    pub(crate) quick: bool,
    figures: bool,
    log: &'a dyn Fn(&str),
}

impl<'a> Ctx<'a> {
    pub(crate) fn new(options: &Options, log: &'a dyn Fn(&str)) -> Ctx<'a> {
        Ctx {
            out: options.out.clone(),
            shared: options.shared.clone(),
            rays: if options.quick {
                options.rays.min(QUICK_RAYS)
            } else {
                options.rays
            },
            repeats: options.repeats.max(1),
            quick: options.quick,
            figures: options.figures,
            log,
        }
    }

    /// One line of progress.
    pub(crate) fn log(&self, line: &str) {
        (self.log)(line);
    }

    /// The path of an output file.
    pub(crate) fn path(&self, name: &str) -> PathBuf {
        self.out.join(name)
    }

    /// Writes an output file.
    pub(crate) fn write(&self, name: &str, text: &str) -> Result<(), AnalysisError> {
        let file = self.path(name);
        std::fs::write(&file, text).map_err(|source| AnalysisError::Write { file, source })
    }

    /// An output CSV read back as rows of fields (header dropped); empty
    /// when the file is missing (an experiment that reads another's results
    /// then has nothing to compare).
    pub(crate) fn read_rows(&self, name: &str) -> Vec<Vec<String>> {
        std::fs::read_to_string(self.path(name))
            .map(|t| {
                t.lines()
                    .skip(1)
                    .map(|l| l.split(',').map(str::to_owned).collect())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The parallel beam every synthetic experiment traces.
    pub(crate) fn beam(&self) -> Vec<Ray> {
        parallel_rays(self.rays, Vec3::from_array(BEAM_DIRECTION), RAY_SEED)
    }

    /// Draws a figure as `<stem>.png` and `<stem>.svg`, when figures were
    /// asked for.
    pub(crate) fn figure(&self, stem: &str, panels: &[Panel]) -> Result<(), AnalysisError> {
        if !self.figures {
            return Ok(());
        }
        self.draw(stem, panels)
    }

    #[cfg(feature = "plots")]
    fn draw(&self, stem: &str, panels: &[Panel]) -> Result<(), AnalysisError> {
        let (png, svg) = (
            self.path(&format!("{stem}.png")),
            self.path(&format!("{stem}.svg")),
        );
        crate::plot::plot(&png, &svg, panels)?;
        self.log(&format!("  wrote {} and {}", png.display(), svg.display()));
        Ok(())
    }

    /// `run` refuses figures without the `plots` feature before any
    /// experiment starts, so this is never reached with `figures` set.
    #[cfg(not(feature = "plots"))]
    fn draw(&self, _stem: &str, _panels: &[Panel]) -> Result<(), AnalysisError> {
        Err(AnalysisError::PlotsUnavailable)
    }
}
