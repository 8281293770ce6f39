//! # analysis
//!
//! The paper's §III–IV analysis reproduced with this implementation
//! (docs/analysis.md): calibrated unit costs, the counting laws (5a), (6),
//! (7a), (7b), (8), the time and space models (10), (13), (15), (16),
//! Figures 10–12, Examples 2 and 3, the polygon trick, and the check of
//! `--resolution auto` against a sweep on the shared scenes. `gridtrace
//! analyze` is its command line.
//!
//! Measurement rules (the machine is shared and has 2 cores):
//! - one thread traces; each chunk of 256 rays is timed in every one of
//!   the repeated passes, after a warm-up pass, and its fastest pass kept;
//!   grids compared with each other are timed in turns;
//! - counts come from a separate counted pass (`closest_hit_counted`), so
//!   the timed passes run the uncounted, full-speed code;
//! - results are ratios within one run; absolute nanoseconds move with the
//!   load of the machine.
//!
//! Every experiment writes CSV into the output directory and, with the
//! `plots` feature (plotters and a bundled font, off by default), its
//! figures as PNG and SVG.
//!
//! | module | what |
//! |---|---|
//! | `run` | [`run`] an [`Experiment`] with [`Options`] |
//! | `synth` | the synthetic scenes and rays ([`SynthScene`], [`parallel_rays`], [`random_rays`]) and their grids |
//! | `measure` | one grid with one ray set: counted, then timed |
//! | `fit` | the median, least squares, power-law exponents |
//! | `model` | the paper's predictions for a synthetic scene |
//! | `calibrate`, `fig10`, `scaling` (Figures 11, 12), `examples`, `counts`, `polygons`, `auto` | one experiment each |
//! | `step`, `signatures`, `hashing`, `termination`, `edges` | §II's mechanisms against their alternatives (issue 17), on `mechanism`'s rays and verdict rule |
//! | `three` | the voxels a ray meets its struck object in, at large n·side |
//! | `shading` | the renderer's shading cost per hit, t₀'s lighting term (Figure 12) |
//! | `intervals` | Figures 10–12, the Examples and the polygon sweep re-timed interleaved, with intervals |
//! | `shell` | (16) with the synthetic generator's thin shell accounted for |
//! | `threads` | 1 and 2 threads on the shared scenes (the paper's multiprocessor remark) |
//! | `dda` | Amanatides and Woo's float walk, the step's alternative |
//! | `callgrind`, `harness` | instruction and misprediction counts of one pass, under callgrind |
//! | `figure`, `plot`, `glyphs` | what a figure shows; drawing it, its PNG text glyph by glyph (`plots` feature) |
//! | `context` | an experiment's settings, log and output files |
//!
//! ```
//! use analysis::{SynthScene, unit_cube_chord};
//! use glam::Vec3;
//!
//! // Example 1's squares: deterministic for a seed, inside the unit cube.
//! let squares = SynthScene::squares(100, 0.1, 7);
//! assert_eq!(squares, SynthScene::squares(100, 0.1, 7));
//! assert!((squares.mean_area() - 0.01).abs() < 1e-6);
//! assert_eq!(unit_cube_chord(Vec3::new(0.5, 0.5, -1.0), Vec3::Z), Some((1.0, 2.0)));
//! ```

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod auto;
mod calibrate;
mod callgrind;
mod context;
mod counts;
mod dda;
mod edges;
mod error;
mod examples;
mod fig10;
mod figure;
mod fit;
#[cfg(feature = "plots")]
mod glyphs;
mod harness;
mod hashing;
mod intervals;
mod measure;
mod mechanism;
mod model;
mod optimum;
#[cfg(feature = "plots")]
mod plot;
mod polygons;
mod rules;
mod run;
mod scaling;
mod shading;
mod sheet;
mod shell;
mod signatures;
mod step;
mod synth;
mod termination;
mod terms;
mod threads;
mod three;

pub use counts::{COUNTS_HEADER, COUNTS_NS, counts_rows};
pub use edges::{EDGES_HEADER, edges_csv};
pub use error::AnalysisError;
pub use examples::examples_model_rows;
pub use harness::harness;
pub use hashing::{HASH_HEADER, hash_csv};
pub use intervals::INTERVALS_HEADER;
pub use optimum::{OPTIMUM_HEADER, SLOPES_HEADER, n_11a, n_11a_printed, n_12a, t_11b};
pub use rules::{BOUNDS_HEADER, RULES_HEADER, pbrt_v2_resolution};
pub use run::{Experiment, Options, PLOTS, run};
pub use shading::SHADING_HEADER;
pub use sheet::{
    SHEET_HEADER, SHEET_NS, SHEET_SIDE, SHEET_SQUARES, SHEET_THICKNESS, SheetLaw, across_rays,
    along_rays, sheet_box, sheet_csv, sheet_laws, sheet_squares,
};
pub use shell::{SHELL_HEADER, SHELL_NS, SHELL_SAMPLES, shell_rows};
pub use signatures::{SIGNATURES_HEADER, signatures_rows};
pub use step::{STEP_HEADER, step_csv};
pub use synth::{
    BEAM_DIRECTION, DOT_SIDE, SQUARE_SIDE_AT_MATCH, SQUARES_MATCH_N, SynthScene, WEB_ASPECT,
    parallel_rays, random_rays, scaled_side, unit_cube, unit_cube_chord,
};
pub use terms::TERMS_HEADER;
pub use threads::{THREADS_HEADER, THREADS_SCENES, threads_rows};
pub use three::{THREE_HEADER, three_csv};
