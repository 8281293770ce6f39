//! `gridtrace analyze`: the paper's analysis (the `analysis` crate), run
//! from the command line.

use anyhow::{Result, bail};

use crate::cli::{AnalyzeArgs, Figures, Global, HarnessArgs};

/// Runs one experiment (or all of them).
pub fn run(global: &Global, args: &AnalyzeArgs) -> Result<()> {
    let drawn = args.experiment.has_figures();
    let figures = match args.figures {
        Figures::Always if !analysis::PLOTS && drawn => bail!(
            "figures were asked for (--figures always), but this gridtrace was built without its \
             `plots` feature: build it with `--features plots`, or pass --figures never for CSV only"
        ),
        Figures::Always => analysis::PLOTS,
        Figures::Never => false,
        Figures::Auto => {
            if !analysis::PLOTS && drawn && !global.quiet {
                eprintln!(
                    "note: CSV only, no figures: this gridtrace was built without its `plots` \
                     feature (build it with `--features plots` for the PNG and SVG figures)"
                );
            }
            analysis::PLOTS
        }
    };
    let options = analysis::Options {
        out: args.out.clone(),
        shared: args.shared.clone(),
        rays: args.rays,
        repeats: args.repeats,
        quick: args.quick,
        figures,
    };
    let log = |line: &str| {
        if !global.quiet {
            eprintln!("{line}");
        }
    };
    Ok(analysis::run(args.experiment, &options, &log)?)
}

/// One pass of an analysis kernel (`gridtrace harness`), its checksum
/// printed so that the pass is not optimised away.
pub fn harness(args: &HarnessArgs) -> Result<()> {
    println!("{}", analysis::harness(&args.args)?);
    Ok(())
}
