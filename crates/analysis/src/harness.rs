//! The passes callgrind counts (`callgrind`): `gridtrace harness KERNEL
//! ARGS` builds a kernel's scene and rays, then makes one pass of it inside
//! `callgrind::harness_kernel`. Deterministic: the same arguments make
//! the same pass.

use crate::AnalysisError;
use crate::{shading, signatures, step, termination};

/// Runs the harness pass `args` names (`step`, `signatures`,
/// `termination` or `shading`, then that kernel's arguments) and returns its checksum,
/// which the caller prints so that the pass cannot be optimised away.
pub fn harness(args: &[String]) -> Result<u64, AnalysisError> {
    match args.split_first() {
        Some((k, rest)) if k == "step" => step::harness(rest),
        Some((k, rest)) if k == "signatures" => signatures::harness(rest),
        Some((k, rest)) if k == "termination" => termination::harness(rest),
        Some((k, rest)) if k == "shading" => shading::harness(rest),
        _ => Err(AnalysisError::Harness {
            message: format!(
                "no harness kernel {args:?}: expected step, signatures, termination or shading"
            ),
        }),
    }
}
