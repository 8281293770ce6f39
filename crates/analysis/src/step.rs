//! The paper's integer next-cell step against a float traversal (§II,
//! "Next cell calculation": "The advantage of this approach over [Fujimoto,
//! Amanatides and Woo] is that it uses only integer additions and
//! comparisons"; issue 17).
//!
//! Both walk the same empty grids over the unit cube (n = 8…128) along the
//! same rays: grid-core's walk through `closest_hit` (its set-up, the
//! fixed-point loop and a bit test per voxel; an empty grid never reaches a
//! list), and [`FloatDda`] with a bit test per voxel on a bit table of the
//! same size. Written: `step.csv` (deterministic: steps, and how many rays
//! visit exactly the same voxels), `step_cost.csv` (instructions and
//! simulated mispredictions per step by callgrind, ns per step timed in
//! turns with the quartiles of the rounds).

use std::fmt::Write as _;

use grid_core::{Grid, GridSpec, Layout, Ray, Scratch, VoxelLists};

use crate::AnalysisError;
use crate::callgrind::{self, harness_kernel};
use crate::context::Ctx;
use crate::dda::{FloatDda, bit};
use crate::fit::quartiles;
use crate::measure::time_in_turns;
use crate::mechanism::{
    MECHANISM_RAYS, Pass, STEP_NS, counted_per_step, ns_per_step_by_round, ray_set, verdict,
    walk_args,
};
use crate::synth::unit_cube;

/// The header of `step.csv`.
pub const STEP_HEADER: &str =
    "rays,n,ray_count,core_steps_per_ray,float_steps_per_ray,identical_rays,same_length_rays\n";

/// The two walks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Walk {
    /// grid-core's fixed-point next-cell loop (through `closest_hit`).
    Core,
    /// Amanatides and Woo's float tMax/tDelta loop ([`FloatDda`]).
    Float,
}

impl Walk {
    const ALL: [Walk; 2] = [Walk::Core, Walk::Float];

    fn name(self) -> &'static str {
        match self {
            Walk::Core => "integer (grid-core)",
            Walk::Float => "float (Amanatides-Woo)",
        }
    }

    fn arg(self) -> &'static str {
        match self {
            Walk::Core => "core",
            Walk::Float => "float",
        }
    }
}

/// An empty grid at n and a bit table of its size for the float walk.
struct Empty {
    grid: Grid,
    words: Vec<u32>,
}

impl Empty {
    fn new(n: u32) -> Result<Empty, AnalysisError> {
        let error = |source| AnalysisError::Grid {
            what: format!("an empty grid at n = {n}"),
            source,
        };
        let spec = GridSpec::uniform(unit_cube(), n).map_err(error)?;
        let grid =
            Grid::new(spec, vec![], vec![], VoxelLists::empty(), Layout::Hashed).map_err(error)?;
        Ok(Empty {
            words: vec![0; spec.voxel_count().div_ceil(32)],
            grid,
        })
    }

    /// One pass of `walk` over `rays`: a checksum (hits for the core,
    /// steps for the float walk).
    fn pass(&self, walk: Walk, rays: &[Ray], scratch: &mut Scratch) -> u64 {
        let mut sum = 0u64;
        match walk {
            Walk::Core => {
                for ray in rays {
                    sum += u64::from(self.grid.closest_hit(ray, scratch).is_some());
                }
            }
            Walk::Float => {
                let spec = self.grid.spec();
                for ray in rays {
                    if let Some(w) = FloatDda::new(spec, ray) {
                        // A set bit would be a voxel to look up: stop there,
                        // as a hit would (never, in an empty grid).
                        sum += w.run(|p| !bit(&self.words, p));
                    }
                }
            }
        }
        sum
    }
}

/// `gridtrace harness step WALK N RAYS`: one pass of a walk, counted.
pub(crate) fn harness(args: &[String]) -> Result<u64, AnalysisError> {
    let variants = Walk::ALL.map(|w| (w, w.arg()));
    let (walk, n, rays) = walk_args("step", args, &variants)?;
    let empty = Empty::new(n)?;
    let mut scratch = Scratch::new();
    Ok(harness_kernel(&mut || {
        empty.pass(walk, &rays, &mut scratch)
    }))
}

/// The voxels grid-core's walk visits (its diagnostic `walk`).
fn core_voxels(grid: &Grid, ray: &Ray) -> Vec<usize> {
    let mut out = Vec::new();
    grid.walk(ray, |v| {
        out.push(grid.spec().linear_index(v.voxel));
        std::ops::ControlFlow::Continue(())
    });
    out
}

/// A deterministic row: per ray set and n, the steps per ray of both
/// walks and the rays on which they visit the same voxels (or as many).
struct StepRow {
    set: &'static str,
    n: u32,
    /// Steps per ray: grid-core's (counted), the float walk's.
    steps: [f64; 2],
    identical: usize,
    same_length: usize,
}

/// `step.csv`'s text of `rows`.
fn rows_csv(rows: &[StepRow]) -> String {
    let mut csv = String::from(STEP_HEADER);
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{MECHANISM_RAYS},{:.4},{:.4},{},{}",
            r.set, r.n, r.steps[0], r.steps[1], r.identical, r.same_length
        );
    }
    csv
}

/// The deterministic rows of both ray sets at every n.
fn step_rows() -> Result<Vec<StepRow>, AnalysisError> {
    let mut rows = Vec::new();
    for set in ["inside", "beam"] {
        let rays = ray_set(set, MECHANISM_RAYS)?;
        for n in STEP_NS {
            let empty = Empty::new(n)?;
            let mut scratch = Scratch::new();
            scratch.reset_stats();
            for ray in &rays {
                empty.grid.closest_hit_counted(ray, &mut scratch);
            }
            let core = scratch.stats().voxels_stepped as f64;
            let (mut float, mut same, mut length) = (0u64, 0usize, 0usize);
            for ray in &rays {
                let want = core_voxels(&empty.grid, ray);
                let mut got = Vec::new();
                if let Some(w) = FloatDda::new(empty.grid.spec(), ray) {
                    float += w.run(|p| {
                        got.push(p);
                        true
                    });
                }
                same += usize::from(got == want);
                length += usize::from(got.len() == want.len());
            }
            let k = rays.len() as f64;
            rows.push(StepRow {
                set,
                n,
                steps: [core / k, float as f64 / k],
                identical: same,
                same_length: length,
            });
        }
    }
    Ok(rows)
}

/// `step.csv`: deterministic, regenerated by `tests/tests/csvs.rs`.
pub fn step_csv() -> Result<String, AnalysisError> {
    Ok(rows_csv(&step_rows()?))
}

/// Runs the experiment: `step.csv` and `step_cost.csv`.
pub(crate) fn step(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("step: the integer next-cell step against Amanatides-Woo's float step");
    let rows = step_rows()?;
    ctx.write("step.csv", &rows_csv(&rows))?;
    let counting = callgrind::available();
    if !counting {
        ctx.log("  callgrind unavailable (needs valgrind and the gridtrace binary): no instruction counts");
    }
    let mut cost = String::from(
        "rays,walk,ir_per_step,ir_setup_per_ray,branches_per_step,mispredicted_per_step,mispredicted_setup_per_ray,ns_per_step_q1,ns_per_step_median,ns_per_step_q3,float_over_integer_q1,float_over_integer_median,float_over_integer_q3,verdict_integer_cheaper\n",
    );
    for set in ["inside", "beam"] {
        let rays = ray_set(set, MECHANISM_RAYS)?;
        let steps: Vec<f64> = rows
            .iter()
            .filter(|r| r.set == set)
            .map(|r| r.steps[0] * MECHANISM_RAYS as f64)
            .collect();
        let grids: Vec<Empty> = STEP_NS
            .iter()
            .map(|&n| Empty::new(n))
            .collect::<Result<_, _>>()?;
        // Every (walk, n) pass timed in turns, each round one pass of each.
        let mut closures: Vec<Box<Pass<'_>>> = Vec::new();
        for walk in Walk::ALL {
            for g in &grids {
                let (rays, mut scratch) = (&rays, Scratch::new());
                closures.push(Box::new(move |r| g.pass(walk, &rays[r], &mut scratch)));
            }
        }
        let mut passes: Vec<&mut Pass<'_>> = closures.iter_mut().map(|c| c.as_mut()).collect();
        let ns = time_in_turns(&mut passes, rays.len(), ctx.repeats);
        let k = STEP_NS.len();
        let by_walk: Vec<Vec<f64>> = Walk::ALL
            .iter()
            .enumerate()
            .map(|(w, _)| ns_per_step_by_round(&steps, &ns[w * k..(w + 1) * k], MECHANISM_RAYS))
            .collect();
        let ratios: Vec<f64> = by_walk[1]
            .iter()
            .zip(&by_walk[0])
            .map(|(f, i)| f / i)
            .collect();
        let (rq, v) = verdict(ratios);
        for (w, walk) in Walk::ALL.iter().enumerate() {
            let counts = if counting {
                counted_per_step("step", walk.arg(), set, &steps)?
            } else {
                ",,,,".to_owned()
            };
            let q = quartiles(&mut by_walk[w].clone());
            let _ = writeln!(
                cost,
                "{set},{},{counts},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{v}",
                walk.name(),
                q[0],
                q[1],
                q[2],
                rq[0],
                rq[1],
                rq[2]
            );
            ctx.log(&format!(
                "  {set:6} {:24} {counts}; ns/step {:.3} [{:.3}, {:.3}]",
                walk.name(),
                q[1],
                q[0],
                q[2]
            ));
        }
        ctx.log(&format!(
            "  {set:6} float/integer ns per step {:.3} [{:.3}, {:.3}]: integer cheaper {v}",
            rq[1], rq[0], rq[2]
        ));
    }
    ctx.write("step_cost.csv", &cost)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both walks take the same steps on the same rays (the deterministic
    /// file's columns agree), and a pass of either returns what it walked.
    #[test]
    fn both_walks_take_the_same_steps() {
        let rays = ray_set("inside", 200).unwrap();
        let empty = Empty::new(16).unwrap();
        let mut scratch = Scratch::new();
        assert_eq!(empty.pass(Walk::Core, &rays, &mut scratch), 0);
        scratch.reset_stats();
        for ray in &rays {
            empty.grid.closest_hit_counted(ray, &mut scratch);
        }
        let steps = empty.pass(Walk::Float, &rays, &mut scratch);
        assert_eq!(steps, scratch.stats().voxels_stepped);
        assert!(steps > 200 * 8);
    }

    #[test]
    fn harness_arguments_are_checked() {
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert!(harness(&args(&["float", "8", "beam"])).is_ok());
        assert!(harness(&args(&["fast", "8", "beam"])).is_err());
        assert!(harness(&args(&["float", "x", "beam"])).is_err());
        assert!(harness(&args(&["float", "8"])).is_err());
    }
}
