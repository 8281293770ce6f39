//! Deterministic costs of the mechanism experiments (issue 17):
//! instructions and simulated branch mispredictions of one harness pass,
//! counted by callgrind.
//!
//! An experiment runs its own executable (`gridtrace`, whose hidden
//! `harness` subcommand calls [`crate::harness`]) under `valgrind
//! --tool=callgrind --branch-sim=yes --toggle-collect=*harness_kernel*`:
//! the harness builds its scene and rays uncounted, then makes exactly one
//! pass inside [`harness_kernel`], the only function whose events (with its
//! callees') are collected. The counts are those of the release build that
//! ran them and are the same run to run; the misprediction counts are
//! callgrind's simulated predictor, not the CPU's.

use std::path::PathBuf;
use std::process::Command;

use crate::AnalysisError;

/// The only function callgrind counts in a harness run.
#[inline(never)]
pub(crate) fn harness_kernel(pass: &mut dyn FnMut() -> u64) -> u64 {
    std::hint::black_box(pass())
}

/// What callgrind counted in one harness pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Instructions {
    /// Instructions executed (Ir).
    pub(crate) ir: u64,
    /// Branches executed, conditional and indirect (Bc + Bi).
    pub(crate) branches: u64,
    /// Of those, mispredicted by callgrind's simulated predictor (Bcm + Bim).
    pub(crate) mispredicted: u64,
}

/// Whether this process can count: `valgrind` runs, and the process is
/// `gridtrace` (whose `harness` subcommand runs a kernel). A test binary
/// or a machine without valgrind cannot; the experiments then leave the
/// instruction columns empty and say so.
pub(crate) fn available() -> bool {
    let gridtrace = std::env::current_exe()
        .ok()
        .and_then(|p| p.file_stem().map(|s| s == "gridtrace"))
        .unwrap_or(false);
    gridtrace
        && Command::new("valgrind")
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
}

/// Runs `gridtrace harness ARGS` under callgrind and returns the kernel's
/// counts.
pub(crate) fn count(args: &[String]) -> Result<Instructions, AnalysisError> {
    let fail = |message: String| AnalysisError::Callgrind {
        args: args.join(" "),
        message,
    };
    let exe = std::env::current_exe().map_err(|e| fail(e.to_string()))?;
    let out: PathBuf = std::env::temp_dir().join(format!(
        "gridtrace-callgrind-{}-{}.out",
        std::process::id(),
        args.join("-").replace(['/', ' '], "_")
    ));
    let status = Command::new("valgrind")
        .args([
            "--tool=callgrind",
            "--branch-sim=yes",
            "--collect-atstart=no",
            "--toggle-collect=*harness_kernel*",
        ])
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&exe)
        .arg("--quiet")
        .arg("harness")
        .args(args)
        .output()
        .map_err(|e| fail(e.to_string()))?;
    if !status.status.success() {
        return Err(fail(String::from_utf8_lossy(&status.stderr).into_owned()));
    }
    let text = std::fs::read_to_string(&out).map_err(|e| fail(e.to_string()))?;
    let _ = std::fs::remove_file(&out);
    parse(&text).ok_or_else(|| fail("no events or totals line in callgrind's output".into()))
}

/// The kernel's counts from a callgrind output file: its `events:` line
/// names the columns of its `totals:` (or `summary:`) line.
fn parse(text: &str) -> Option<Instructions> {
    let line = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(key))
            .map(|l| l.split_whitespace().collect::<Vec<_>>())
    };
    let events = line("events:")?;
    let totals = line("totals:").or_else(|| line("summary:"))?;
    let get = |name: &str| -> u64 {
        events
            .iter()
            .position(|e| *e == name)
            .and_then(|i| totals.get(i))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    Some(Instructions {
        ir: get("Ir"),
        branches: get("Bc") + get("Bi"),
        mispredicted: get("Bcm") + get("Bim"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn totals_are_read_by_the_events_line() {
        let text = "version: 1\nevents: Ir Bc Bcm Bi Bim\nfn=x\n1 2\ntotals: 1000 200 30 4 1\n";
        assert_eq!(
            parse(text),
            Some(Instructions {
                ir: 1000,
                branches: 204,
                mispredicted: 31
            })
        );
        assert_eq!(parse("events: Ir\nsummary: 77\n").map(|i| i.ir), Some(77));
        assert_eq!(parse("events: Ir\n"), None);
    }
}
