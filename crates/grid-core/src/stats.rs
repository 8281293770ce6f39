//! Counters of the operations the paper's analysis (§III) counts, behind
//! the `stats` feature.
//!
//! The queries are generic over a `const COUNT: bool`; every counting
//! statement is `if COUNT { ... }`, so it is folded away at compile time in
//! the `COUNT = false` copies. The plain `closest_hit` / `any_hit` are always
//! those copies. The `stats` feature adds `closest_hit_counted` /
//! `any_hit_counted`, the `COUNT = true` copies, so one binary can trace at
//! full speed and count when asked; without the feature no counting code
//! exists at all.
//!
//! What each counter counts, in the paper's terms:
//! - `voxels_stepped`: next-cell calculations, "the number of voxels which
//!   the ray intersects (less one allowing for the first voxel)" (eq. 6);
//! - `bit_tests`: voxels visited, each costing one bit-table test;
//! - `hash_lookups`: non-empty voxels visited, each costing one table lookup;
//! - `initial_tests`: initial intersection calculations: an object checked
//!   for the first time by this ray (eq. 8 and 7b); for a polygon, its
//!   plane intersection;
//! - `repeated_checks`: checks answered by the ray signature (eq. 7a);
//! - `edge_tests`: polygon edges tested in a voxel;
//! - `subgrids`, `sub_steps`: a nested grid's sub-grids walked and the
//!   next-cell steps inside them (`voxels_stepped` and `bit_tests` count
//!   the top level);
//! - `rays`: rays traced.

/// Operation counts, summed over every ray traced with one
/// [`crate::Scratch`]. Subtract two snapshots for one ray's counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Rays traced.
    pub rays: u64,
    /// Next-cell steps (voxels visited minus one per ray).
    pub voxels_stepped: u64,
    /// Bit-table tests (voxels visited).
    pub bit_tests: u64,
    /// Voxel-table lookups (non-empty voxels visited).
    pub hash_lookups: u64,
    /// Initial intersection calculations (first check of an object by a ray).
    pub initial_tests: u64,
    /// Repeated checks answered by the ray signature.
    pub repeated_checks: u64,
    /// Polygon edge tests.
    pub edge_tests: u64,
    /// Sub-grids walked (a nested grid's subdivided voxels entered).
    pub subgrids: u64,
    /// Next-cell steps inside sub-grids.
    pub sub_steps: u64,
}

impl core::ops::Sub for Stats {
    type Output = Stats;

    fn sub(self, o: Stats) -> Stats {
        Stats {
            rays: self.rays - o.rays,
            voxels_stepped: self.voxels_stepped - o.voxels_stepped,
            bit_tests: self.bit_tests - o.bit_tests,
            hash_lookups: self.hash_lookups - o.hash_lookups,
            initial_tests: self.initial_tests - o.initial_tests,
            repeated_checks: self.repeated_checks - o.repeated_checks,
            edge_tests: self.edge_tests - o.edge_tests,
            subgrids: self.subgrids - o.subgrids,
            sub_steps: self.sub_steps - o.sub_steps,
        }
    }
}

impl core::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Stats) {
        self.rays += o.rays;
        self.voxels_stepped += o.voxels_stepped;
        self.bit_tests += o.bit_tests;
        self.hash_lookups += o.hash_lookups;
        self.initial_tests += o.initial_tests;
        self.repeated_checks += o.repeated_checks;
        self.edge_tests += o.edge_tests;
        self.subgrids += o.subgrids;
        self.sub_steps += o.sub_steps;
    }
}

/// `count!(COUNT, counters.field += n)`: counts only in the `COUNT = true`
/// copies of the queries; a constant-false branch in the others.
macro_rules! count {
    ($flag:expr, $c:ident . $field:ident += $n:expr) => {
        if $flag {
            $c.$field += $n as u64;
        }
    };
}
pub(crate) use count;
