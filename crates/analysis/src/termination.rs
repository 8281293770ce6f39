//! Termination of the next-cell walk, measured (§II, "Termination";
//! issue 17): the limits sx, sy, sz in the paper's "three copies of the
//! code, each with only one termination test" (grid-core's loop), the
//! same limits tested in one loop (three tests, one per branch), and the
//! paper's alternative, "one layer of cells on all faces" whose bits are
//! set, so that the loop has no termination test and a ray ends when the
//! lookup of a set bit finds a boundary cell.
//!
//! The three variants are [`IntWalk`]: one fixed-point set-up (grid-core's
//! representation, `FRACTION_BITS` = 40 bits per span, in f64 as
//! grid-core's), three loops. They live here, not in grid-core, so that the
//! core keeps one loop; the three-copies variant is checked against
//! grid-core's own (`step_cost.csv`'s integer row) in instructions per
//! step. Written: `termination_cost.csv`.

use std::fmt::Write as _;

use grid_core::{FRACTION_BITS, GridSpec, Ray};

use crate::AnalysisError;
use crate::callgrind::{self, harness_kernel};
use crate::context::Ctx;
use crate::dda::{bit, clip};
use crate::fit::quartiles;
use crate::measure::time_in_turns;
use crate::mechanism::{
    MECHANISM_RAYS, Pass, STEP_NS, counted_per_step, ns_per_step_by_round, ray_set, verdict,
    walk_args,
};
use crate::synth::unit_cube;

/// A whole span in fixed point.
const ONE: f64 = (1u64 << FRACTION_BITS) as f64;
/// The largest initial distance or increment (128 spans), as grid-core's.
const CLAMP: f64 = (1u64 << (FRACTION_BITS + 7)) as f64;
/// "Never": an axis the ray does not move along.
const NEVER: u64 = u64::MAX;

/// How a walk ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Termination {
    /// Limits, one copy of the loop per exit axis, one test each (the
    /// paper's optimisation, grid-core's loop).
    ThreeCopies,
    /// Limits, one loop testing the stepped axis's limit in each branch.
    OneLoop,
    /// A boundary layer of set bits around the grid; no test in the loop.
    Boundary,
}

impl Termination {
    pub(crate) const ALL: [Termination; 3] = [
        Termination::ThreeCopies,
        Termination::OneLoop,
        Termination::Boundary,
    ];

    fn arg(self) -> &'static str {
        match self {
            Termination::ThreeCopies => "three-copies",
            Termination::OneLoop => "one-loop",
            Termination::Boundary => "boundary",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Termination::ThreeCopies => "limits: three copies of the loop (paper; grid-core)",
            Termination::OneLoop => "limits: one loop with three tests",
            Termination::Boundary => "boundary layer of set bits",
        }
    }
}

/// The fixed-point distance of `x` spans, clamped as grid-core clamps.
fn fixed(x: f64) -> u64 {
    (x * ONE).clamp(0.0, CLAMP) as u64
}

/// The linear strides of a grid of `n` voxels per axis (x fastest).
fn strides(n: [u32; 3]) -> [usize; 3] {
    [1, n[0] as usize, n[0] as usize * n[1] as usize]
}

/// A ray set up for the integer next-cell loop.
#[derive(Clone, Copy, Debug)]
pub(crate) struct IntWalk {
    /// Linear index of the current voxel (in the padded grid for
    /// [`Termination::Boundary`]).
    p: usize,
    d: [u64; 3],
    delta: [u64; 3],
    s: [u64; 3],
    step: [usize; 3],
    exit_axis: usize,
}

impl IntWalk {
    /// The set-up over `spec`, indices padded by `pad` voxels on every face
    /// (1 for the boundary layer, else 0); `None` when the ray misses.
    pub(crate) fn new(spec: &GridSpec, ray: &Ray, pad: u32) -> Option<IntWalk> {
        let (lo, hi) = (spec.bounds().min(), spec.bounds().max());
        let n = spec.resolution();
        let (org, dir) = (ray.origin(), ray.direction());
        let (t0, t1) = clip(spec, ray)?;
        let inv_span = if t1 > t0 { 1.0 / (t1 - t0) } else { f64::MAX };
        let stride = strides(n.map(|n| n + 2 * pad));
        let mut w = IntWalk {
            p: 0,
            d: [NEVER; 3],
            delta: [NEVER; 3],
            s: [NEVER; 3],
            step: [0; 3],
            exit_axis: 0,
        };
        for a in 0..3 {
            let size = f64::from(hi[a] - lo[a]) / f64::from(n[a]);
            let o = (f64::from(org[a]) - f64::from(lo[a])) / size;
            let c = f64::from(dir[a]) / size;
            let last = f64::from(n[a] - 1);
            let i0 = (o + c * t0).floor().clamp(0.0, last);
            let i1 = (o + c * t1).floor().clamp(0.0, last);
            w.p += (i0 as usize + pad as usize) * stride[a];
            if c == 0.0 {
                continue;
            }
            let right = c > 0.0;
            let frac = o + c * t0 - i0;
            let first = if right { 1.0 - frac } else { frac } / c.abs();
            w.d[a] = fixed(first * inv_span);
            w.delta[a] = fixed(inv_span / c.abs()).max(1);
            let walls = if right { i1 - i0 } else { i0 - i1 };
            w.s[a] = w.d[a] + walls.max(0.0) as u64 * w.delta[a];
            w.step[a] = if right {
                stride[a]
            } else {
                stride[a].wrapping_neg()
            };
        }
        w.exit_axis = (0..3).fold(0, |e, a| if w.s[a] < w.s[e] { a } else { e });
        Some(w)
    }

    /// Walks with termination `t`, calling `visit(p)` for each voxel
    /// `occupied(p)` says is non-empty (the bit test; for
    /// [`Termination::Boundary`], `boundary(p)` first: the lookup that ends
    /// the walk); `visit` returns `false` to stop. Returns the steps taken.
    #[inline(always)]
    pub(crate) fn run(
        self,
        t: Termination,
        occupied: impl Fn(usize) -> bool,
        boundary: impl Fn(usize) -> bool,
        mut visit: impl FnMut(usize) -> bool,
    ) -> u64 {
        match t {
            Termination::ThreeCopies => match self.exit_axis {
                0 => self.copy::<0>(&occupied, &mut visit),
                1 => self.copy::<1>(&occupied, &mut visit),
                _ => self.copy::<2>(&occupied, &mut visit),
            },
            Termination::OneLoop => self.one_loop(&occupied, &mut visit, 0),
            Termination::Boundary => self.boundary(&occupied, boundary, &mut visit),
        }
    }

    /// The paper's copy of the loop for exit axis `EXIT`; the last steps
    /// that rounding may leave on another axis by [`IntWalk::one_loop`],
    /// as grid-core's `finish` takes them.
    #[inline(always)]
    fn copy<const EXIT: usize>(
        mut self,
        occupied: &impl Fn(usize) -> bool,
        visit: &mut impl FnMut(usize) -> bool,
    ) -> u64 {
        let [mut dx, mut dy, mut dz] = self.d;
        let [ddx, ddy, ddz] = self.delta;
        let [sx, sy, sz] = self.s;
        let [px, py, pz] = self.step;
        let mut p = self.p;
        let mut steps = 0;
        loop {
            if occupied(p) && !visit(p) {
                return steps;
            }
            if dx <= dy && dx <= dz {
                if EXIT == 0 && dx >= sx {
                    break;
                }
                p = p.wrapping_add(px);
                dx += ddx;
            } else if dy <= dz {
                if EXIT == 1 && dy >= sy {
                    break;
                }
                p = p.wrapping_add(py);
                dy += ddy;
            } else {
                if EXIT == 2 && dz >= sz {
                    break;
                }
                p = p.wrapping_add(pz);
                dz += ddz;
            }
            steps += 1;
        }
        self.p = p;
        self.d = [dx, dy, dz];
        // Any axis with walls left before its limit (rounding at the exit
        // point only) is finished with all three tests, without visiting
        // the voxel it stands in again.
        let more = (0..3).any(|a| self.d[a] < self.s[a]);
        if more {
            self.one_loop_from_step(occupied, visit, steps)
        } else {
            steps
        }
    }

    /// One loop, three tests: the stepped axis's limit in each branch.
    #[inline(always)]
    fn one_loop(
        self,
        occupied: &impl Fn(usize) -> bool,
        visit: &mut impl FnMut(usize) -> bool,
        steps: u64,
    ) -> u64 {
        if occupied(self.p) && !visit(self.p) {
            return steps;
        }
        self.one_loop_from_step(occupied, visit, steps)
    }

    /// [`IntWalk::one_loop`] from the step out of the current voxel.
    #[inline(always)]
    fn one_loop_from_step(
        self,
        occupied: &impl Fn(usize) -> bool,
        visit: &mut impl FnMut(usize) -> bool,
        mut steps: u64,
    ) -> u64 {
        let [mut dx, mut dy, mut dz] = self.d;
        let [ddx, ddy, ddz] = self.delta;
        let [sx, sy, sz] = self.s;
        let [px, py, pz] = self.step;
        let mut p = self.p;
        loop {
            if dx <= dy && dx <= dz {
                if dx >= sx {
                    return steps;
                }
                p = p.wrapping_add(px);
                dx += ddx;
            } else if dy <= dz {
                if dy >= sy {
                    return steps;
                }
                p = p.wrapping_add(py);
                dy += ddy;
            } else {
                if dz >= sz {
                    return steps;
                }
                p = p.wrapping_add(pz);
                dz += ddz;
            }
            steps += 1;
            if occupied(p) && !visit(p) {
                return steps;
            }
        }
    }

    /// The boundary layer: no limit in the loop; a set bit is looked up,
    /// and a boundary cell ends the walk (after the step into it).
    #[inline(always)]
    fn boundary(
        self,
        occupied: &impl Fn(usize) -> bool,
        boundary: impl Fn(usize) -> bool,
        visit: &mut impl FnMut(usize) -> bool,
    ) -> u64 {
        let [mut dx, mut dy, mut dz] = self.d;
        let [ddx, ddy, ddz] = self.delta;
        let [px, py, pz] = self.step;
        let mut p = self.p;
        let mut steps = 0;
        loop {
            if occupied(p) && (boundary(p) || !visit(p)) {
                return steps;
            }
            if dx <= dy && dx <= dz {
                p = p.wrapping_add(px);
                dx += ddx;
            } else if dy <= dz {
                p = p.wrapping_add(py);
                dy += ddy;
            } else {
                p = p.wrapping_add(pz);
                dz += ddz;
            }
            steps += 1;
        }
    }
}

/// An empty grid at n for the three variants: its bit table (padded by a
/// set boundary layer for [`Termination::Boundary`]) and which cells are
/// the boundary's (what the paper's hash lookup answers: "no
/// corresponding entry in the hash table").
pub(crate) struct Tables {
    spec: GridSpec,
    words: Vec<u32>,
    padded: Vec<u32>,
    /// One byte per padded cell: 1 on the boundary layer.
    is_boundary: Vec<u8>,
}

impl Tables {
    pub(crate) fn new(n: u32) -> Result<Tables, AnalysisError> {
        let spec = GridSpec::uniform(unit_cube(), n).map_err(|source| AnalysisError::Grid {
            what: format!("an empty grid at n = {n}"),
            source,
        })?;
        let m = n as usize + 2;
        let mut padded = vec![0u32; (m * m * m).div_ceil(32)];
        let mut is_boundary = vec![0u8; m * m * m];
        for z in 0..m {
            for y in 0..m {
                for x in 0..m {
                    let edge = |v: usize| v == 0 || v == m - 1;
                    if edge(x) || edge(y) || edge(z) {
                        let p = x + m * (y + m * z);
                        padded[p / 32] |= 1 << (p % 32);
                        is_boundary[p] = 1;
                    }
                }
            }
        }
        Ok(Tables {
            words: vec![0; spec.voxel_count().div_ceil(32)],
            spec,
            padded,
            is_boundary,
        })
    }

    /// One pass of variant `t` over `rays`: the steps taken.
    pub(crate) fn pass(&self, t: Termination, rays: &[Ray]) -> u64 {
        let (pad, words) = match t {
            Termination::Boundary => (1, &self.padded),
            _ => (0, &self.words),
        };
        let kind = &self.is_boundary;
        let mut steps = 0;
        for ray in rays {
            if let Some(w) = IntWalk::new(&self.spec, ray, pad) {
                steps += w.run(t, |p| bit(words, p), |p| kind[p] != 0, |_| true);
            }
        }
        steps
    }
}

/// `gridtrace harness termination VARIANT N RAYS`.
pub(crate) fn harness(args: &[String]) -> Result<u64, AnalysisError> {
    let variants = Termination::ALL.map(|t| (t, t.arg()));
    let (t, n, rays) = walk_args("termination", args, &variants)?;
    let tables = Tables::new(n)?;
    Ok(harness_kernel(&mut || tables.pass(t, &rays)))
}

/// Runs the experiment: `termination_cost.csv`.
pub(crate) fn termination(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("termination: limits in three copies, in one loop, and a boundary layer");
    let counting = callgrind::available();
    let mut csv = String::from(
        "rays,termination,steps_per_ray_n64,ir_per_step,ir_setup_per_ray,branches_per_step,mispredicted_per_step,ns_per_step_q1,ns_per_step_median,ns_per_step_q3,over_three_copies_q1,over_three_copies_median,over_three_copies_q3,verdict_three_copies_cheaper\n",
    );
    let tables: Vec<Tables> = STEP_NS
        .iter()
        .map(|&n| Tables::new(n))
        .collect::<Result<_, _>>()?;
    for set in ["inside", "beam"] {
        let rays = ray_set(set, MECHANISM_RAYS)?;
        // Every variant's own steps at each n (the boundary layer's
        // include the step into the layer).
        let steps: Vec<Vec<f64>> = Termination::ALL
            .iter()
            .map(|&t| tables.iter().map(|g| g.pass(t, &rays) as f64).collect())
            .collect();
        let mut closures: Vec<Box<Pass<'_>>> = Vec::new();
        for t in Termination::ALL {
            for g in &tables {
                let rays = &rays;
                closures.push(Box::new(move |r| g.pass(t, &rays[r])));
            }
        }
        let mut passes: Vec<&mut Pass<'_>> = closures.iter_mut().map(|c| c.as_mut()).collect();
        let ns = time_in_turns(&mut passes, rays.len(), ctx.repeats);
        let k = STEP_NS.len();
        let per_round: Vec<Vec<f64>> = (0..Termination::ALL.len())
            .map(|i| ns_per_step_by_round(&steps[i], &ns[i * k..(i + 1) * k], MECHANISM_RAYS))
            .collect();
        for (i, t) in Termination::ALL.iter().enumerate() {
            let counts = if counting {
                // The set-up's mispredictions (the last field) are §1's
                // question, not this one's.
                let c = counted_per_step("termination", t.arg(), set, &steps[i])?;
                c.rsplit_once(',')
                    .map_or(c.clone(), |(head, _)| head.to_owned())
            } else {
                ",,,".to_owned()
            };
            let q = quartiles(&mut per_round[i].clone());
            let ratios: Vec<f64> = per_round[i]
                .iter()
                .zip(&per_round[0])
                .map(|(x, base)| x / base)
                .collect();
            let (rq, v) = verdict(ratios);
            let v = if i == 0 { "" } else { v };
            let at64 = steps[i][STEP_NS.iter().position(|&n| n == 64).unwrap_or(0)]
                / MECHANISM_RAYS as f64;
            let _ = writeln!(
                csv,
                "{set},{},{at64:.3},{counts},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{v}",
                t.name(),
                q[0],
                q[1],
                q[2],
                rq[0],
                rq[1],
                rq[2]
            );
            ctx.log(&format!(
                "  {set:6} {:52} {counts}; ns/step {:.3} [{:.3}, {:.3}]; /three copies {:.3} [{:.3}, {:.3}] {v}",
                t.name(),
                q[1],
                q[0],
                q[2],
                rq[1],
                rq[0],
                rq[2]
            ));
        }
    }
    ctx.write("termination_cost.csv", &csv)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dda::FloatDda;
    use crate::synth::{parallel_rays, random_rays};
    use glam::Vec3;

    /// The voxels (unpadded indices) variant `t` visits, with every bit
    /// set inside the grid.
    fn voxels(t: Termination, spec: &GridSpec, ray: &Ray) -> Vec<usize> {
        let n = spec.resolution()[0] as usize;
        let m = n + 2;
        let mut out = Vec::new();
        let (pad, words, kind): (u32, Vec<u32>, Vec<u8>) = if t == Termination::Boundary {
            let tables = Tables::new(n as u32).unwrap();
            (1, vec![u32::MAX; tables.padded.len()], tables.is_boundary)
        } else {
            (0, vec![u32::MAX; spec.voxel_count().div_ceil(32)], vec![])
        };
        if let Some(w) = IntWalk::new(spec, ray, pad) {
            w.run(
                t,
                |p| bit(&words, p),
                |p| kind[p] != 0,
                |p| {
                    let p = if pad == 1 {
                        let (x, y, z) = (p % m - 1, (p / m) % m - 1, p / (m * m) - 1);
                        x + n * (y + n * z)
                    } else {
                        p
                    };
                    out.push(p);
                    true
                },
            );
        }
        out
    }

    /// All three terminations visit the same voxels as the float walk
    /// (itself checked against grid-core's) on all but near-tie rays.
    #[test]
    fn every_termination_visits_the_same_voxels() {
        let mut rays = random_rays(1000, 3);
        rays.extend(parallel_rays(1000, Vec3::new(0.2, 0.3, 1.0), 4));
        for n in [1, 5, 16, 33] {
            let spec = GridSpec::uniform(unit_cube(), n).unwrap();
            let mut differ = 0;
            for ray in &rays {
                let mut want = Vec::new();
                if let Some(w) = FloatDda::new(&spec, ray) {
                    w.run(|p| {
                        want.push(p);
                        true
                    });
                }
                for t in Termination::ALL {
                    let got = voxels(t, &spec, ray);
                    if got != want {
                        differ += 1;
                        assert_eq!(got.len(), want.len(), "{t:?} n = {n} {ray:?}");
                    }
                }
            }
            assert!(differ <= 6, "n = {n}: {differ} walks differ");
        }
    }

    /// The boundary layer takes one step more per ray that leaves the
    /// grid (into the layer); the limits' two loops take the same steps.
    #[test]
    fn steps_agree_but_for_the_step_into_the_layer() {
        let rays = random_rays(500, 9);
        let tables = Tables::new(16).unwrap();
        let three = tables.pass(Termination::ThreeCopies, &rays);
        assert_eq!(tables.pass(Termination::OneLoop, &rays), three);
        assert_eq!(tables.pass(Termination::Boundary, &rays), three + 500);
    }
}
