//! The hash table of §II ("Hashing"), measured against its alternatives
//! (issue 17): probes per lookup with the load factor λ swept, the
//! paper's `p mod M` (M a power of two: "a simple masking operation ...
//! care must then be taken that n is odd") against grid-core's Fibonacci
//! hash, and the bit table's saving: a walk that tests a bit and probes
//! only non-empty voxels, against one that probes the table at every voxel
//! ("If bit-indexing is slow and space must be saved, then the use of just
//! the simple hash table is preferable").
//!
//! [`ProbeTable`] is grid-core's open-addressing layout (slots of [voxel,
//! list], linear probing, an empty slot ends a miss) with either hash and
//! any power-of-two size, so that probes can be counted and the two
//! hashes timed alike; grid-core's own table is the Fibonacci one at
//! λ ≤ 1/2. The keys are a real grid's non-empty voxels (10,000 squares as
//! triangles, Figure 10's scene), the lookups those of walks through it
//! ([`IntWalk`]), to the grid's exit. Written: `hash.csv` (deterministic)
//! and `hash_cost.csv` (ns per ray timed in turns, quartiles of the rounds).

use std::fmt::Write as _;

use grid_core::{Grid, Layout, Ray};

use crate::AnalysisError;
use crate::context::Ctx;
use crate::dda::bit;
use crate::measure::time_in_turns;
use crate::mechanism::{MECHANISM_RAYS, Pass, ray_set, verdict};
use crate::synth::{Prims, SEED, SQUARES_MATCH_N, SynthScene};
use crate::termination::{IntWalk, Termination};

/// The header of `hash.csv`.
pub const HASH_HEADER: &str = "rays,n,non_empty_voxels,references,references_per_voxel,hash,slots,lambda,probes_per_lookup,probes_per_miss,lookups_per_ray,misses_per_ray,table_bytes,bit_table_bytes,eq13_table_bytes\n";

/// The resolutions: even and odd, since `p mod M` with a power-of-two M
/// sees a surface's regular strides collide unless n is odd.
const HASH_NS: [u32; 6] = [31, 32, 63, 64, 127, 128];

/// Table sizes swept, as multiples of the next power of two above the
/// keys: λ in (1/2, 1], (1/4, 1/2] (grid-core's `slots_for`), (1/8, 1/4],
/// (1/16, 1/8].
const SIZE_FACTORS: [usize; 4] = [1, 2, 4, 8];

/// Fibonacci hashing's multiplier, grid-core's: 2^32 / φ, odd.
const GOLDEN: u32 = 0x9e37_79b9;

/// An unused slot's key.
const EMPTY: u32 = u32::MAX;

/// The two hash functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Hash {
    /// grid-core's: the top bits of p·2^32/φ.
    Fibonacci,
    /// The paper's `p mod M`, M a power of two (the low bits of p).
    Modulo,
}

impl Hash {
    const ALL: [Hash; 2] = [Hash::Fibonacci, Hash::Modulo];

    fn name(self) -> &'static str {
        match self {
            Hash::Fibonacci => "fibonacci",
            Hash::Modulo => "p mod M",
        }
    }
}

/// An open-addressing table from voxel to list number (grid-core's
/// layout) with a chosen hash and size.
pub(crate) struct ProbeTable {
    slots: Vec<[u32; 2]>,
    hash: Hash,
    shift: u32,
    mask: usize,
}

impl ProbeTable {
    /// The table of `cells` (distinct) in `slots` slots (a power of two
    /// greater than the number of cells), inserted in order.
    pub(crate) fn new(cells: &[u32], slots: usize, hash: Hash) -> ProbeTable {
        debug_assert!(slots.is_power_of_two() && slots > cells.len());
        let mut t = ProbeTable {
            slots: vec![[EMPTY, 0]; slots],
            hash,
            shift: 32 - slots.trailing_zeros(),
            mask: slots - 1,
        };
        for (k, &c) in cells.iter().enumerate() {
            let mut i = t.home(c);
            while t.slots[i][0] != EMPTY {
                i = (i + 1) & t.mask;
            }
            t.slots[i] = [c, k as u32];
        }
        t
    }

    #[inline(always)]
    fn home(&self, p: u32) -> usize {
        match self.hash {
            // A one-slot table has shift 32, which `>>` cannot take: the
            // sizes here are at least 2 (one empty slot always).
            Hash::Fibonacci => (p.wrapping_mul(GOLDEN) >> self.shift) as usize,
            Hash::Modulo => p as usize & self.mask,
        }
    }

    /// Voxel `p`'s list number, if any, and the slots inspected.
    #[inline(always)]
    pub(crate) fn get(&self, p: u32) -> (Option<u32>, u32) {
        let mut i = self.home(p);
        let mut probes = 1;
        loop {
            let [key, list] = self.slots[i];
            if key == p {
                return (Some(list), probes);
            }
            if key == EMPTY {
                return (None, probes);
            }
            i = (i + 1) & self.mask;
            probes += 1;
        }
    }
}

/// Figure 10's scene as triangles at n, its non-empty voxels and bit
/// table.
struct Keys {
    grid: Grid,
    cells: Vec<u32>,
    words: Vec<u32>,
}

impl Keys {
    fn new(n: u32) -> Result<Keys, AnalysisError> {
        let scene = SynthScene::unscaled_squares(SQUARES_MATCH_N, SEED);
        let grid = scene.required_grid(n, Prims::Triangles, Layout::Hashed, "the hash's scene")?;
        let cells: Vec<u32> = grid.non_empty_voxels().map(|p| p as u32).collect();
        let mut words = vec![0u32; grid.spec().voxel_count().div_ceil(32)];
        for &c in &cells {
            words[c as usize / 32] |= 1 << (c % 32);
        }
        Ok(Keys { grid, cells, words })
    }

    /// Every voxel each ray's walk visits to the grid's exit, as
    /// (non-empty, p).
    fn walks(&self, rays: &[Ray]) -> Vec<(bool, u32)> {
        let mut out = Vec::new();
        for ray in rays {
            if let Some(w) = IntWalk::new(self.grid.spec(), ray, 0) {
                w.run(
                    Termination::ThreeCopies,
                    |_| true,
                    |_| false,
                    |p| {
                        out.push((bit(&self.words, p), p as u32));
                        true
                    },
                );
            }
        }
        out
    }

    /// One timed pass: with the bit table, only non-empty voxels are
    /// probed; without, every voxel. A checksum of the lists found.
    fn pass(&self, table: &ProbeTable, bits: bool, rays: &[Ray]) -> u64 {
        let mut sum = 0u64;
        let spec = self.grid.spec();
        let words = &self.words;
        for ray in rays {
            if let Some(w) = IntWalk::new(spec, ray, 0) {
                let visit = |p: usize| {
                    sum += u64::from(table.get(p as u32).0.unwrap_or(0));
                    true
                };
                if bits {
                    w.run(
                        Termination::ThreeCopies,
                        |p| bit(words, p),
                        |_| false,
                        visit,
                    );
                } else {
                    w.run(Termination::ThreeCopies, |_| true, |_| false, visit);
                }
            }
        }
        sum
    }
}

/// `hash.csv`: deterministic, regenerated by `tests/tests/csvs.rs`.
pub fn hash_csv() -> Result<String, AnalysisError> {
    let mut csv = String::from(HASH_HEADER);
    for set in ["beam", "inside"] {
        let rays = ray_set(set, MECHANISM_RAYS)?;
        for n in HASH_NS {
            let keys = Keys::new(n)?;
            let visits = keys.walks(&rays);
            let (v, r) = (keys.cells.len(), keys.grid.references());
            let base = (v + 1).next_power_of_two();
            for hash in Hash::ALL {
                for f in SIZE_FACTORS {
                    let slots = base * f;
                    let t = ProbeTable::new(&keys.cells, slots, hash);
                    let (mut hit, mut hits, mut miss, mut misses) = (0u64, 0u64, 0u64, 0u64);
                    for &(full, p) in &visits {
                        let (found, probes) = t.get(p);
                        debug_assert_eq!(found.is_some(), full);
                        if full {
                            hit += u64::from(probes);
                            hits += 1;
                        } else {
                            miss += u64::from(probes);
                            misses += 1;
                        }
                    }
                    let lambda = v as f64 / slots as f64;
                    let k = rays.len() as f64;
                    let _ = writeln!(
                        csv,
                        "{set},{n},{v},{r},{:.3},{},{slots},{lambda:.4},{:.4},{:.4},{:.3},{:.3},{},{},{:.0}",
                        r as f64 / v.max(1) as f64,
                        hash.name(),
                        hit as f64 / hits.max(1) as f64,
                        miss as f64 / misses.max(1) as f64,
                        hits as f64 / k,
                        misses as f64 / k,
                        8 * slots,
                        keys.words.len() * 4,
                        8.0 / lambda * r as f64
                    );
                }
            }
        }
    }
    Ok(csv)
}

/// Runs the experiment: `hash.csv` and `hash_cost.csv`.
pub(crate) fn hashing(ctx: &Ctx<'_>) -> Result<(), AnalysisError> {
    ctx.log("hash: probes, load factor, p mod M against Fibonacci, the bit table's saving");
    ctx.write("hash.csv", &hash_csv()?)?;
    let mut cost = String::from(
        "rays,n,variant,ns_per_ray_q1,ns_per_ray_median,ns_per_ray_q3,over_bits_fibonacci_q1,over_bits_fibonacci_median,over_bits_fibonacci_q3,verdict_bits_fibonacci_cheaper\n",
    );
    let rays = ray_set("inside", MECHANISM_RAYS)?;
    for n in [63, 64, 128] {
        let keys = Keys::new(n)?;
        let slots = (2 * keys.cells.len()).next_power_of_two().max(2);
        let tables: Vec<ProbeTable> = Hash::ALL
            .iter()
            .map(|&h| ProbeTable::new(&keys.cells, slots, h))
            .collect();
        let variants = [
            ("bit table + fibonacci (grid-core)", 0, true),
            ("bit table + p mod M", 1, true),
            ("hash only: fibonacci", 0, false),
            ("hash only: p mod M", 1, false),
        ];
        let mut closures: Vec<Box<Pass<'_>>> = variants
            .iter()
            .map(|&(_, h, bits)| {
                let (keys, table, rays) = (&keys, &tables[h], &rays);
                Box::new(move |r| keys.pass(table, bits, &rays[r])) as Box<Pass<'_>>
            })
            .collect();
        let mut passes: Vec<&mut Pass<'_>> = closures.iter_mut().map(|c| c.as_mut()).collect();
        let ns = time_in_turns(&mut passes, rays.len(), ctx.repeats);
        let k = rays.len() as f64;
        for (i, (name, _, _)) in variants.iter().enumerate() {
            let per_ray: Vec<f64> = ns[i].iter().map(|t| t / k).collect();
            let q = crate::fit::quartiles(&mut per_ray.clone());
            let ratios: Vec<f64> = ns[i].iter().zip(&ns[0]).map(|(x, b)| x / b).collect();
            let (rq, v) = verdict(ratios);
            let v = if i == 0 { "" } else { v };
            let _ = writeln!(
                cost,
                "inside,{n},{name},{:.2},{:.2},{:.2},{:.4},{:.4},{:.4},{v}",
                q[0], q[1], q[2], rq[0], rq[1], rq[2]
            );
            ctx.log(&format!(
                "  n = {n:3} {name:34} ns/ray {:.1} [{:.1}, {:.1}]; / grid-core's {:.3} [{:.3}, {:.3}] {v}",
                q[1], q[0], q[2], rq[1], rq[0], rq[2]
            ));
        }
    }
    ctx.write("hash_cost.csv", &cost)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both hashes at every size find every key and refuse the rest; a
    /// power-of-two stride of keys piles up under `p mod M` only.
    #[test]
    fn tables_round_trip_and_strides_collide_under_the_modulus() {
        let cells: Vec<u32> = (0..200u32).map(|k| k * 64).collect();
        for hash in Hash::ALL {
            for slots in [256usize, 512, 4096] {
                let t = ProbeTable::new(&cells, slots, hash);
                for (k, &c) in cells.iter().enumerate() {
                    assert_eq!(t.get(c).0, Some(k as u32));
                }
                assert_eq!(t.get(1).0, None);
                assert_eq!(t.get(64 * 200).0, None);
            }
        }
        let mean = |hash| {
            let t = ProbeTable::new(&cells, 512, hash);
            cells.iter().map(|&c| t.get(c).1).sum::<u32>() as f64 / 200.0
        };
        assert!(mean(Hash::Fibonacci) < 4.0, "{}", mean(Hash::Fibonacci));
        assert!(mean(Hash::Modulo) > 10.0, "{}", mean(Hash::Modulo));
    }

    /// The walks' non-empty voxels are the table's keys, and the bit
    /// table is grid-core's (every key's bit set, no other).
    #[test]
    fn walks_see_the_grids_keys() {
        let keys = Keys::new(16).unwrap();
        assert_eq!(keys.cells.len(), keys.grid.occupied_voxels());
        let rays = ray_set("beam", 200).unwrap();
        let visits = keys.walks(&rays);
        let t = ProbeTable::new(
            &keys.cells,
            4 * keys.cells.len().next_power_of_two(),
            Hash::Fibonacci,
        );
        assert!(visits.iter().any(|v| v.0) && visits.iter().any(|v| !v.0));
        for &(full, p) in &visits {
            assert_eq!(t.get(p).0.is_some(), full);
        }
        let with = keys.pass(&t, true, &rays);
        assert_eq!(with, keys.pass(&t, false, &rays));
    }
}
