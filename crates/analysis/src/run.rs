//! Which experiment to run, with what, and running it.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use crate::AnalysisError;
use crate::calibrate::{calibrate, load_or_calibrate};
use crate::context::Ctx;
use crate::{
    auto, counts, edges, examples, fig10, hashing, intervals, optimum, polygons, rules, scaling,
    sheet, shell, signatures, step, termination, terms, threads, three,
};

/// Whether this build can draw figures (the crate's `plots` feature).
pub const PLOTS: bool = cfg!(feature = "plots");

/// The experiments of docs/analysis.md; [`Experiment::about`] says what
/// each measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Experiment {
    /// The unit costs.
    Calibrate,
    /// Figure 10.
    Fig10,
    /// Figure 11 (the same sweep as Figure 12).
    Fig11,
    /// Figure 12 (the same sweep as Figure 11).
    Fig12,
    /// Examples 2 and 3.
    Examples,
    /// The counting laws.
    Counts,
    /// The counting laws of a flat scene, (1)–(3).
    Sheet,
    /// Polygons against triangles, hashed against dense.
    Polygons,
    /// `--resolution auto` on the shared scenes.
    Auto,
    /// (11a) against (10)'s optimum and the measured best n.
    Optimum,
    /// Figure 10's statements about (10)'s n⁻² and n⁻³ terms.
    Terms,
    /// `auto`'s choice against simple rules (voxels = N, pbrt-v2's) on
    /// `auto`'s sweep.
    Rules,
    /// The integer next-cell step against Amanatides and Woo's float step.
    Step,
    /// Ray signatures on and off on the shared scenes.
    Signatures,
    /// The hash table: probes, λ, `p mod M` against Fibonacci, the bit
    /// table's saving.
    Hash,
    /// Termination by limits (three copies, one loop) or a boundary layer.
    Termination,
    /// The voxels a ray meets its struck object in, big squares.
    Three,
    /// Polygon edge subsets against testing every edge, regular k-gons.
    Edges,
    /// 1 and 2 threads on the shared scenes.
    Threads,
    /// (16)'s ray length with the generator's thin shell accounted for.
    Shell,
    /// Figures 10–12, the Examples and the polygon sweep re-timed interleaved, with
    /// intervals and verdicts.
    Intervals,
    /// Figures 10 and 11, the Examples' and the polygon figure drawn again
    /// from the CSVs in the output directory (no timing).
    Redraw,
    /// Every experiment.
    All,
}

impl Experiment {
    /// Every experiment, in the order the docs list them.
    pub const ALL: [Experiment; 23] = [
        Experiment::Calibrate,
        Experiment::Fig10,
        Experiment::Fig11,
        Experiment::Fig12,
        Experiment::Examples,
        Experiment::Counts,
        Experiment::Sheet,
        Experiment::Polygons,
        Experiment::Auto,
        Experiment::Optimum,
        Experiment::Terms,
        Experiment::Rules,
        Experiment::Step,
        Experiment::Signatures,
        Experiment::Hash,
        Experiment::Termination,
        Experiment::Three,
        Experiment::Edges,
        Experiment::Threads,
        Experiment::Shell,
        Experiment::Intervals,
        Experiment::Redraw,
        Experiment::All,
    ];

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Calibrate => "calibrate",
            Experiment::Fig10 => "fig10",
            Experiment::Fig11 => "fig11",
            Experiment::Fig12 => "fig12",
            Experiment::Examples => "examples",
            Experiment::Counts => "counts",
            Experiment::Sheet => "sheet",
            Experiment::Polygons => "polygons",
            Experiment::Auto => "auto",
            Experiment::Optimum => "optimum",
            Experiment::Terms => "terms",
            Experiment::Rules => "rules",
            Experiment::Step => "step",
            Experiment::Signatures => "signatures",
            Experiment::Hash => "hash",
            Experiment::Termination => "termination",
            Experiment::Three => "three",
            Experiment::Edges => "edges",
            Experiment::Threads => "threads",
            Experiment::Shell => "shell",
            Experiment::Intervals => "intervals",
            Experiment::Redraw => "redraw",
            Experiment::All => "all",
        }
    }

    /// It draws figures besides its CSV (`calibrate`, `auto`, `sheet`,
    /// `optimum`, `terms`, `rules`, `threads`, `shell`, `intervals` and the mechanism
    /// experiments write only CSV).
    pub fn has_figures(self) -> bool {
        !matches!(
            self,
            Experiment::Calibrate
                | Experiment::Auto
                | Experiment::Sheet
                | Experiment::Optimum
                | Experiment::Terms
                | Experiment::Rules
                | Experiment::Step
                | Experiment::Signatures
                | Experiment::Hash
                | Experiment::Termination
                | Experiment::Edges
                | Experiment::Threads
                | Experiment::Shell
                | Experiment::Intervals
        )
    }

    /// What it measures, in a line.
    pub fn about(self) -> &'static str {
        match self {
            Experiment::Calibrate => {
                "Micro-measurements of t_x, t_i, t_r, t_s + t_e, t_s + t_l, fitted in situ"
            }
            Experiment::Fig10 => "Figure 10: time and space against n, 10,000 squares",
            Experiment::Fig11 => {
                "Figure 11: time, optimum n and space against N, scaled and unscaled"
            }
            Experiment::Fig12 => {
                "Figure 12: the irreducible fraction against N, from fig11's sweep (fig12.csv, fig11.csv in --out) and the renderer's shading cost per hit"
            }
            Experiment::Examples => {
                "Examples 2 and 3: exponents for the spider's web and stellar dots"
            }
            Experiment::Counts => "The counting laws (5a), (6), (7a), (7b), (8), (15), (16)",
            Experiment::Sheet => {
                "A flat scene's counting laws: (3a), (3b) and the sheet's (7a), (7b), (8)"
            }
            Experiment::Polygons => "Polygons against triangles, hashed against dense",
            Experiment::Auto => "`--resolution auto` against a sweep of n on the shared scenes",
            Experiment::Optimum => {
                "(11a) as printed and as derived against (10)'s optimum and the measured best n"
            }
            Experiment::Terms => {
                "Figure 10's n^-2 and n^-3 terms at the model's and the measured optimum"
            }
            Experiment::Rules => {
                "auto's resolution against voxels = N and pbrt-v2's 3*N^(1/3) rule on auto's sweep"
            }
            Experiment::Step => {
                "The integer next-cell step against Amanatides-Woo's float step: instructions, mispredictions, ns per step"
            }
            Experiment::Signatures => {
                "Ray signatures on and off on the shared scenes: tests, instructions and time per ray"
            }
            Experiment::Hash => {
                "The hash table: probes against load factor, p mod M against Fibonacci, bit table + hash against hash only"
            }
            Experiment::Termination => {
                "Termination: limits in three loop copies, in one loop, or a boundary layer of set bits"
            }
            Experiment::Three => {
                "Voxels a ray meets its struck object in (the paper's three), squares up to 32 voxels wide"
            }
            Experiment::Edges => {
                "Polygon edge subsets against a tracer testing every edge: edge tests, hits with none, ns per ray"
            }
            Experiment::Threads => {
                "1 and 2 threads on the shared scenes: ns per ray, speedup against the model's P"
            }
            Experiment::Shell => {
                "(16)'s ray length against the counts, the generator's thinly populated shell accounted for"
            }
            Experiment::Intervals => {
                "Figures 10-12, the Examples and the polygon sweep re-timed interleaved: median and quartiles of the rounds, verdicts"
            }
            Experiment::Redraw => {
                "Figures 10, 11, the Examples' and the polygon figure drawn again from fig10.csv, fig11.csv with fig11_sweep.csv, examples_points.csv with examples_sweep.csv and polygons.csv in --out (no timing)"
            }
            Experiment::All => "Every experiment, calibrating first",
        }
    }
}

impl FromStr for Experiment {
    type Err = String;

    /// An experiment by [`Experiment::name`].
    fn from_str(s: &str) -> Result<Experiment, String> {
        Experiment::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Experiment::ALL.iter().map(|e| e.name()).collect();
                format!("no experiment {s:?}: expected one of {}", names.join(", "))
            })
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How an experiment is run.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Directory for the CSV, PNG and SVG files (and `calibration.csv`,
    /// reused if present).
    pub out: PathBuf,
    /// The shared data directory (`scenes/` and `bench/rays/`), for
    /// [`Experiment::Auto`].
    pub shared: PathBuf,
    /// Rays per measurement (per ray set for [`Experiment::Auto`]).
    pub rays: usize,
    /// Timed passes per measurement (at least one).
    pub repeats: usize,
    /// Smaller scenes and fewer rays: a smoke run in seconds.
    pub quick: bool,
    /// Draw the figures as PNG and SVG besides the CSV (needs [`PLOTS`]).
    pub figures: bool,
}

/// Runs one experiment (or all of them), writing its results into
/// `options.out`; `log` gets one line per step and result.
pub fn run(
    experiment: Experiment,
    options: &Options,
    log: &dyn Fn(&str),
) -> Result<(), AnalysisError> {
    if options.figures && !PLOTS && experiment.has_figures() {
        return Err(AnalysisError::PlotsUnavailable);
    }
    std::fs::create_dir_all(&options.out).map_err(|source| AnalysisError::CreateDir {
        dir: options.out.clone(),
        source,
    })?;
    let ctx = Ctx::new(options, log);
    ctx.log(&format!(
        "analyze {experiment}: {} rays, {} repeats, output in {}",
        ctx.rays,
        ctx.repeats,
        options.out.display()
    ));
    match experiment {
        Experiment::Calibrate => {
            calibrate(&ctx)?;
        }
        // The counting laws need no unit costs.
        Experiment::Counts => counts::counts(&ctx)?,
        Experiment::Sheet => sheet::sheet(&ctx)?,
        Experiment::Fig10 => fig10::fig10(&ctx, &load_or_calibrate(&ctx)?)?,
        // From fig11's committed sweep (fig12.csv, fig11.csv in --out) and
        // the renderer's shading cost, measured now.
        Experiment::Fig12 => scaling::fig12_fraction(&ctx)?,
        Experiment::Fig11 => {
            // One sweep serves both figures.
            let cal = load_or_calibrate(&ctx)?;
            let rows = scaling::scaling(&ctx, &cal)?;
            scaling::fig11(&ctx)?;
            scaling::fig12(&ctx, &cal, &rows)?;
        }
        Experiment::Examples => examples::examples(&ctx, &load_or_calibrate(&ctx)?)?,
        Experiment::Polygons => polygons::polygons(&ctx)?,
        Experiment::Auto => auto::auto(&ctx, &load_or_calibrate(&ctx)?)?,
        Experiment::Optimum => optimum::optimum(&ctx, &load_or_calibrate(&ctx)?)?,
        Experiment::Terms => terms::terms(&ctx, &load_or_calibrate(&ctx)?)?,
        Experiment::Rules => rules::rules(&ctx)?,
        Experiment::Step => step::step(&ctx)?,
        Experiment::Signatures => signatures::signatures(&ctx)?,
        Experiment::Hash => hashing::hashing(&ctx)?,
        Experiment::Termination => termination::termination(&ctx)?,
        Experiment::Three => three::three(&ctx)?,
        Experiment::Edges => edges::edges(&ctx)?,
        Experiment::Threads => threads::threads(&ctx)?,
        Experiment::Shell => shell::shell(&ctx)?,
        Experiment::Intervals => intervals::intervals(&ctx, &load_or_calibrate(&ctx)?)?,
        Experiment::Redraw => {
            fig10::figure(&ctx)?;
            scaling::fig11(&ctx)?;
            examples::figure(&ctx)?;
            polygons::figure(&ctx)?;
        }
        Experiment::All => {
            let cal = calibrate(&ctx)?;
            // Quick, deterministic and most important first.
            counts::counts(&ctx)?;
            sheet::sheet(&ctx)?;
            fig10::fig10(&ctx, &cal)?;
            auto::auto(&ctx, &cal)?;
            polygons::polygons(&ctx)?;
            let rows = scaling::scaling(&ctx, &cal)?;
            scaling::fig11(&ctx)?;
            scaling::fig12(&ctx, &cal, &rows)?;
            examples::examples(&ctx, &cal)?;
            // Last: it reads the best n that fig10, fig11 and auto measured.
            optimum::optimum(&ctx, &cal)?;
            terms::terms(&ctx, &cal)?;
            rules::rules(&ctx)?;
            step::step(&ctx)?;
            termination::termination(&ctx)?;
            hashing::hashing(&ctx)?;
            signatures::signatures(&ctx)?;
            three::three(&ctx)?;
            edges::edges(&ctx)?;
            threads::threads(&ctx)?;
            shell::shell(&ctx)?;
            // Last: it reads fig11's best n and the shading cost.
            intervals::intervals(&ctx, &cal)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Options for a run that stops before measuring anything.
    fn tiny(out: PathBuf, figures: bool) -> Options {
        Options {
            out,
            shared: PathBuf::from("."),
            rays: 10,
            repeats: 1,
            quick: true,
            figures,
        }
    }

    #[test]
    fn names_round_trip() {
        for e in Experiment::ALL {
            assert_eq!(e.name().parse::<Experiment>(), Ok(e));
            assert_eq!(e.to_string(), e.name());
        }
        let e = "fig13".parse::<Experiment>().unwrap_err();
        assert!(e.contains("calibrate, fig10"), "{e}");
    }

    /// A malformed `calibration.csv` in the output directory stops the
    /// experiment with an error naming it; it is not measured over.
    #[test]
    fn a_bad_calibration_file_is_an_error() {
        let out = std::env::temp_dir().join(format!("analysis-cal-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let file = out.join("calibration.csv");
        std::fs::write(&file, "constant,ns,how\nt_x,-1,broken\n").unwrap();
        let e = run(Experiment::Fig10, &tiny(out.clone(), false), &|_| {}).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: line 2: t_x must be a positive number of ns, not `-1`",
                file.display()
            )
        );
        assert!(!out.join("fig10.csv").exists());
        std::fs::remove_dir_all(&out).unwrap();
    }

    /// Figure 12 reads the sweep's rows: without them it stops, naming
    /// the file and the experiment that writes it, before measuring.
    #[test]
    fn figure_12_without_the_sweep_is_an_error() {
        let out = std::env::temp_dir().join(format!("analysis-fig12-{}", std::process::id()));
        let e = run(Experiment::Fig12, &tiny(out.clone(), false), &|_| {}).unwrap_err();
        assert!(
            e.to_string()
                .contains("`gridtrace analyze fig11` writes it"),
            "{e}"
        );
        assert!(!out.join("shading.csv").exists());
        std::fs::remove_dir_all(&out).unwrap();
    }

    #[cfg(not(feature = "plots"))]
    #[test]
    fn figures_without_the_feature_are_refused_before_any_work() {
        let out = std::env::temp_dir().join(format!("analysis-plots-{}", std::process::id()));
        let e = run(Experiment::Counts, &tiny(out.clone(), true), &|_| {}).unwrap_err();
        assert!(matches!(e, AnalysisError::PlotsUnavailable), "{e}");
        assert!(!out.exists());
    }
}
