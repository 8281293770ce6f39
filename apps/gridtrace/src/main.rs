//! `gridtrace`: the headless command line. One module per subcommand;
//! this file only parses the arguments and reports errors.
//!
//! The modules' imports point one way: `cli` (the arguments) <- `load`
//! (scene and grid) <- `summary` (what is printed) <- the subcommands
//! `render`, `trace`, `info`, `bake`, which also use `pool` (threads);
//! `analyze` needs only `cli` and the analysis crate. No subcommand imports
//! another.

mod analyze;
mod bake;
mod cli;
mod info;
mod load;
mod pool;
mod render;
mod summary;
mod trace;

use clap::Parser;

/// Sets the lane width every scratch of this run uses (`--lanes`).
fn lanes(arg: cli::LanesArg) -> anyhow::Result<()> {
    let lanes = match arg {
        cli::LanesArg::Auto => return Ok(()),
        cli::LanesArg::Four => grid_core::Lanes::Four,
        cli::LanesArg::Eight => grid_core::Lanes::Eight,
    };
    anyhow::ensure!(
        lanes.prefer(),
        "--lanes {}: this CPU (or this build) cannot run that width",
        lanes.count()
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    let result = lanes(cli.global.lanes).and_then(|()| match &cli.command {
        cli::Command::Render(args) => render::run(&cli.global, args),
        cli::Command::Trace(args) => trace::run(&cli.global, args),
        cli::Command::Info(args) => info::run(&cli.global, args),
        cli::Command::Bake(args) => bake::run(&cli.global, args),
        cli::Command::Analyze(args) => analyze::run(&cli.global, args),
        cli::Command::Harness(args) => analyze::harness(args),
    });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line: the error and its causes.
            eprintln!("gridtrace: error: {}", format!("{e:#}").replace('\n', " "));
            std::process::ExitCode::FAILURE
        }
    }
}
