//! Choosing the grid resolution by the paper's cost model (§III).
//!
//! Time per ray, equation (10), with n voxels per side of a unit-cube scene:
//! ```text
//! t = t₀ + 3/2·t_x·ρ·n + 3/2·N·{ (t_r + t_i/2)·ρα
//!       + [ρχ·t_i/2 + α·t_i + ρχ·t_r/4]·n⁻¹ + t_i·(ρ + χ/2)·n⁻² + 2/3·t_i·n⁻³ }
//! ```
//! and space per object, equation (13):
//! ```text
//! s = s_b·n³/N + (s_h/λ + s_r)·(3/2·α·n² + 3/4·χ·n + 1) + s_o
//! ```
//! N is the number of (non-degenerate) primitives, α their mean area, χ their
//! mean circumference, ρ the mean length of a ray inside the scene (16).
//!
//! Real scenes are not unit cubes, and our grids have cubic voxels with per-axis
//! resolution: lengths are measured in units of L = ∛(volume of the box), so
//! the box has unit volume, and n is the model's "voxels per side": the grid
//! has about n³ voxels, as near cubic as the box allows
//! ([`grid_core::GridSpec::cubic`]).
//!
//! (10) is computed term by term, as the paper derives it: the counts of
//! [`Geometry::counts`] ((6), (7b), (8), (7a)) weighed by
//! [`CostModel::time_of`]; its t₀ is (15) ([`ray_overhead`]) and its ρ
//! (16) ([`mean_ray_length`]). The analysis crate checks these against
//! counts and times measured on this implementation; it calls them, it
//! does not restate them.
//!
//! `auto` minimises (10) over integer n (the paper: "Values for n were
//! calculated by numerically minimizing (10)"), then checks the memory the
//! build will need against the budget and takes the largest n that fits.
//!
//! ## Flat and thin scenes: the model in the dimensions the grid divides
//!
//! (10) assumes n voxels along each of three axes. A floor, a terrain patch
//! or a decal sheet has a box one voxel thick at any sensible n: measured in
//! L = ∛volume its triangles look enormous and (10) asks for millions of
//! voxels (a single triangle got 4017×4017×1). [`Geometry::fitted`] applies
//! the model in the dimensions the grid actually divides ([`Dimensions`]):
//! the same derivation as (5a)–(8), with the augmented areas (1)–(3) of §III
//! in a sheet (and augmented lengths on a line), n voxels along each of the
//! d widest axes and one across the rest, L the d-th root of their product.
//! The decision is the model's own: when (10)'s optimal grid gives the
//! thinnest axis a single voxel (while dividing another), the model's "n
//! voxels along each axis" does not describe that grid; the axis's
//! resolution is then fixed at 1 and the model evaluated in two
//! dimensions, and likewise from two to one. Where (10)'s grid divides
//! every axis nothing changes (the shared scenes' grids are those of (10)).
//!
//! Why not (10) over the thin box: its rays are uniform inside the box, so
//! in a slab of thickness h their chords are about 2h, shorter than a
//! voxel, and every term but the steps favours finer voxels; measured in
//! L = ∛volume the padded sheet's triangles are also enormous. Neither is a
//! property of the scene (h is the build's padding).
//!
//! In d dimensions, for an object of d-measure α (area in three and two
//! dimensions, the length of its projection on a line in one) and
//! circumference χ, with voxel side x = 1/n and c_d the cells a unit
//! segment crosses per unit of n (3/2 by (5b), 4/π by (3a), 1 on a line):
//! ```text
//! references       V_d(x)/x^d: 3/2·α·n² + 3/4·χ·n + 1     (5a)
//!                              α·n² + 2/π·χ·n + 1          (3b)
//!                              α·n + 1                     (segment + x)
//! steps            c_d·ρ·n                                 (6), (3a)
//! checks (7a)      c_d·ρ·n^(1−d) per entered voxel × references
//! starting (7b)    references / n^d
//! initial (8)      c_d·ρ·P_d(x): P_3 = α/2 + χ/(2n) + 1/n²,
//!                  P_2 = χ/π + 1/n (a convex body's mean width is χ/π),
//!                  P_1 = 1 (the augmented measure of the object's
//!                  projections onto the box's walls)
//! ```
//! Rays are taken as the paper takes them, uniform in position and
//! direction in the space the grid divides: ρ₀ is that box's mean chord
//! (Cauchy: 4·V/S, π·A/P, the length), and objects lying in a sheet or on a
//! line do not stop rays running along it (δ = 0, ρ = ρ₀). Rays that cross
//! a sheet from outside start in one voxel and are the (7b) term.
//!
//! The unit costs t_x, t_i, t_r are [`CostModel::MEASURED`]: calibrated on
//! this project's machine by `gridtrace analyze calibrate` (docs/analysis.md),
//! once, and kept here. On another machine rerun it and read its
//! `calibration.csv` with [`crate::Calibration::read`], whose
//! `triangle_model` (or `polygon_model`) goes into the `scene` crate's
//! `GridOptions::model`.

use std::fmt;
use std::str::FromStr;

use glam::DVec3;
use grid_core::{Aabb, GridError, GridSpec, Layout, MAX_AXIS_RESOLUTION, MAX_VOXELS};

/// The unit costs and sizes of equations (10) and (13).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostModel {
    /// t_x: one next-cell step with its bit test, ns.
    pub t_x: f64,
    /// t_i: one initial intersection calculation (a triangle test), ns.
    pub t_i: f64,
    /// t_r: one repeated check answered by the ray signature, ns.
    pub t_r: f64,
    /// s_b: bytes per voxel in the bit table.
    pub s_b: f64,
    /// s_h / λ: bytes of voxel table per reference (hash entry over load
    /// factor, counted per reference as the paper does — an upper bound,
    /// since several references share a voxel's entry).
    pub s_h_over_lambda: f64,
    /// s_r: bytes per reference (the id, plus its share of list offsets).
    pub s_r: f64,
    /// s_o: bytes per object (a triangle's three vertices and the caller's
    /// number of it).
    pub s_o: f64,
}

impl CostModel {
    /// Unit costs calibrated by `gridtrace analyze calibrate` on this
    /// project's 2-core x86_64 machine (2026-12-13, rustc 1.95, release,
    /// nothing else running, after the four-wide list tests of commit
    /// 6599176: see docs/analysis.md; three calibrations agreed within 4%).
    /// They are *in situ* values: least squares of the measured time per
    /// ray of 10,000 random squares as 20,000 triangles, n = 8..128, on the
    /// counted steps and checks, with t_r/t_i fixed at its micro-measured
    /// ratio. The micro-measurements from the caches (t_x ≈ 1.2 ns,
    /// t_i ≈ 2.9 ns, t_r ≈ 5 ns) underestimate a real scene's per-step cost
    /// many times over: each step of an incoherent ray through a large bit
    /// table and voxel hash is a cache miss. Sizes are those of the data structures:
    /// 1/8 byte per voxel bit; the open hash's 8-byte entry at its mean
    /// load (λ between 1/4 and 1/2, a power-of-two table: 3/8 on average); a
    /// 4-byte id plus a 4-byte offset; 36 bytes per triangle and 4 for its
    /// number (the grid stores triangles in its own order).
    pub const MEASURED: CostModel = CostModel {
        t_x: T_X_NS,
        t_i: T_I_NS,
        t_r: T_R_NS,
        s_b: 1.0 / 8.0,
        s_h_over_lambda: 8.0 / 0.375,
        s_r: 8.0,
        s_o: 40.0,
    };

    /// Equation (10) without the constant t₀ (which does not depend on n):
    /// predicted ns per ray at `n` voxels per side, for rays of the mean
    /// length ρ of (16) that start anywhere in the box (the paper's (10)
    /// includes (7b)).
    pub fn time_per_ray(&self, g: &Geometry, n: f64) -> f64 {
        self.time_of(&g.counts(n, g.ray_length, RayStarts::Inside))
    }

    /// The integer n minimising (10) (or its model in fewer dimensions) for
    /// `g`, with its predicted ns per ray (without t₀): a scan over the
    /// integers that needs no derivative, and stops where the time starts
    /// to rise. That is the minimum over all n because the time is convex
    /// in n: (10), and the sheet's and the line's models, are sums of
    /// terms in n, 1, n⁻¹, n⁻² and n⁻³ whose coefficients are products of
    /// N, α, χ, ρ and the unit costs, none negative (costs are positive:
    /// the calibration parser refuses others). Stopping there matters to a
    /// nested grid's build, which asks for an optimum per top voxel
    /// (`Geometry::fitted`): a scan to the largest n cost the bunny's build
    /// a third of its instructions.
    pub fn optimum(&self, g: &Geometry) -> (f64, f64) {
        let mut best = (1.0, f64::INFINITY);
        let max_n = g.dimensions.max_n();
        let mut n = 1.0;
        while n <= max_n {
            let t = self.time_per_ray(g, n);
            if t < best.1 {
                best = (n, t);
            } else if t > best.1 {
                break;
            }
            n += 1.0;
        }
        best
    }

    /// (10)'s weighting of a ray's operations, without t₀: t_x per step,
    /// t_i per initial check, t_r per repeated check. For predicted counts
    /// ([`Geometry::counts`]) or counted ones alike.
    pub fn time_of(&self, counts: &OperationCounts) -> f64 {
        self.t_x * counts.steps + self.t_i * counts.initial + self.t_r * counts.repeated
    }

    /// (10) split into its powers of n, without t₀, for rays that start
    /// inside (the paper's (10)) or outside (no (7b)); `None` for a sheet's
    /// or a line's model, whose terms are not (10)'s. The terms add up to
    /// [`CostModel::time_of`] of [`Geometry::counts`].
    pub fn terms_of_10(&self, g: &Geometry, n: f64, starts: RayStarts) -> Option<TimeTerms> {
        if g.dimensions != Dimensions::Three {
            return None;
        }
        let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
        let (ti, tr) = (self.t_i, self.t_r);
        let inside = match starts {
            RayStarts::Inside => 1.0,
            RayStarts::Outside => 0.0,
        };
        Some(TimeTerms {
            steps: 1.5 * self.t_x * rho * n,
            constant: 1.5 * big_n * (tr + ti / 2.0) * rho * a,
            inverse: 1.5 * big_n * (rho * c * ti / 2.0 + inside * a * ti + rho * c * tr / 4.0) / n,
            inverse_square: 1.5 * big_n * ti * (rho + inside * c / 2.0) / (n * n),
            inverse_cube: inside * big_n * ti / (n * n * n),
        })
    }

    /// Equation (5a) summed over the scene: predicted references at `n`.
    pub fn references(&self, g: &Geometry, n: f64) -> f64 {
        g.objects * g.references_per_object(n)
    }

    /// Equation (13) term by term: predicted bytes per object at `n`.
    pub fn space_terms(&self, g: &Geometry, n: f64) -> SpaceTerms {
        let per_object = g.references_per_object(n);
        SpaceTerms {
            bit_table: self.s_b * g.dimensions.voxels(n) / g.objects.max(1.0),
            voxel_table: self.s_h_over_lambda * per_object,
            references: self.s_r * per_object,
            objects: self.s_o,
        }
    }

    /// Equation (13): predicted bytes per object at `n`.
    pub fn bytes_per_object(&self, g: &Geometry, n: f64) -> f64 {
        self.space_terms(g, n).total()
    }
}

/// (10)'s terms by power of n, ns per ray (t₀ apart).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeTerms {
    /// 3/2·t_x·ρ·n: the steps.
    pub steps: f64,
    /// 3/2·N·(t_r + t_i/2)·ρα: the checks of objects the rays strike.
    pub constant: f64,
    /// The n⁻¹ term: rays passing near objects' edges (and (7b)'s α·t_i).
    pub inverse: f64,
    /// The n⁻² term: rays passing the corners of objects' voxels.
    pub inverse_square: f64,
    /// The n⁻³ term: (7b)'s rays starting in an object's voxel.
    pub inverse_cube: f64,
}

impl TimeTerms {
    /// Their sum: (10) without t₀.
    pub fn total(&self) -> f64 {
        self.steps + self.constant + self.inverse + self.inverse_square + self.inverse_cube
    }
}

/// Equation (13)'s terms: bytes per object at n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpaceTerms {
    /// s_b·n³/N (n^d in d [`Dimensions`]): the bit table's share.
    pub bit_table: f64,
    /// s_h/λ per reference: the voxel table's share.
    pub voxel_table: f64,
    /// s_r per reference: the voxel lists.
    pub references: f64,
    /// s_o: the object itself.
    pub objects: f64,
}

impl SpaceTerms {
    /// Their sum, (13)'s s.
    pub fn total(&self) -> f64 {
        self.bit_table + self.voxel_table + self.references + self.objects
    }
}

/// The operations of one ray that (10) charges for: predicted by (6), (8),
/// (7b) and (7a) ([`Geometry::counts`]), or counted by grid-core's `stats`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OperationCounts {
    /// (6): next-cell steps.
    pub steps: f64,
    /// (8), plus (7b) for rays starting inside: initial intersection
    /// checks.
    pub initial: f64,
    /// (7a) − (8): repeated checks, answered by the ray signature.
    pub repeated: f64,
}

/// Where the rays of a set start, for (7b).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayStarts {
    /// Outside the box, as eye rays from a distant viewpoint: every voxel
    /// is entered through a wall.
    Outside,
    /// At random points inside, as secondary rays: (7b) adds the checks of
    /// the voxel each ray starts in.
    Inside,
}

/// t_x in ns: in situ, a next-cell step with its bit test and its share of
/// the voxel-table lookups (`analyze calibrate`, "t_x").
const T_X_NS: f64 = 14.7;
/// t_i in ns: in situ, one watertight triangle test ("t_i_triangle").
const T_I_NS: f64 = 4.77;
/// t_r in ns: in situ, one repeated check with its voxel lookup
/// ("t_r_triangle").
const T_R_NS: f64 = 8.05;

/// How many axes of its box a grid divides: three for a volume, two for a
/// flat scene (a floor, a terrain patch, a decal sheet), one for a line of
/// thin objects. The model of (10) is derived for each from the paper's
/// augmented volumes (2), (5) and areas (1), (3) (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dimensions {
    /// A line: n voxels along one axis.
    One,
    /// A sheet: n × n voxels, one across.
    Two,
    /// A volume: n³ voxels, the paper's (10).
    Three,
}

impl Dimensions {
    /// d as a number.
    pub fn count(self) -> u32 {
        match self {
            Dimensions::One => 1,
            Dimensions::Two => 2,
            Dimensions::Three => 3,
        }
    }

    /// n^d: the voxels of a grid with n voxels along each divided axis.
    pub fn voxels(self, n: f64) -> f64 {
        match self {
            Dimensions::One => n,
            Dimensions::Two => n * n,
            Dimensions::Three => n * n * n,
        }
    }

    /// The model's n of a grid of `voxels` voxels: their d-th root.
    pub fn n_of(self, voxels: f64) -> f64 {
        match self {
            Dimensions::One => voxels,
            Dimensions::Two => voxels.sqrt(),
            Dimensions::Three => voxels.cbrt(),
        }
    }

    /// c_d: voxel walls a unit segment of uniform direction crosses per
    /// unit of n, (5b)'s 3/2 in a volume, (3a)'s 4/π in a sheet, 1 on a
    /// line.
    pub fn crossings(self) -> f64 {
        match self {
            Dimensions::One => 1.0,
            Dimensions::Two => 4.0 / std::f64::consts::PI,
            Dimensions::Three => 1.5,
        }
    }

    /// The largest useful n: within the voxel cap and the per-axis cap.
    fn max_n(self) -> f64 {
        self.n_of(MAX_VOXELS as f64)
            .floor()
            .min(f64::from(MAX_AXIS_RESOLUTION))
    }
}

/// A scene's quantities in the model's units (the box scaled to unit
/// measure in the dimensions the grid divides).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    /// N.
    pub objects: f64,
    /// α, in units of L² (on a line: the objects' mean length along it, in
    /// units of L).
    pub area: f64,
    /// χ, in units of L (unused on a line).
    pub circumference: f64,
    /// ρ, in units of L: equation (16) with ρ₀ the mean chord of the box.
    pub ray_length: f64,
    /// The axes the grid divides, whose model this is.
    pub dimensions: Dimensions,
}

impl Geometry {
    /// From a scene's N, mean area and mean circumference (in the scene's
    /// own units) and the grid box, in three dimensions. ρ₀ is the mean
    /// length of a random chord of the box, 4·volume/surface (Cauchy's
    /// formula; 2/3 for the unit cube), and ρ follows (16).
    pub fn new(objects: usize, mean_area: f64, mean_circumference: f64, bounds: &Aabb) -> Geometry {
        Geometry::in_dimensions(
            Dimensions::Three,
            objects,
            mean_area,
            mean_circumference,
            bounds.extent().as_dvec3(),
        )
    }

    /// As [`Geometry::new`], in the dimensions the grid that `model`'s
    /// optimum divides (module doc): (10) if its optimal grid gives every
    /// axis more than one voxel; else, that axis's resolution fixed at 1,
    /// the sheet's model, and, if its optimum leaves the middle axis one
    /// voxel too, the line's. A grid of one voxel (n = 1) is a volume's.
    pub fn fitted(
        model: &CostModel,
        objects: usize,
        mean_area: f64,
        mean_circumference: f64,
        bounds: &Aabb,
    ) -> Geometry {
        let extent = bounds.extent().as_dvec3();
        let axes = axes_by_extent(extent);
        let of = |d| Geometry::in_dimensions(d, objects, mean_area, mean_circumference, extent);
        // Whether the optimum of `g`'s model gives `axis` one voxel and
        // some other axis more.
        let flattens = |g: &Geometry, axis: usize| {
            let voxels = g.dimensions.voxels(model.optimum(g).0);
            grid_of(g.dimensions, *bounds, voxels).is_ok_and(|s| {
                let r = s.resolution();
                r[axis] == 1 && r.iter().any(|&k| k > 1)
            })
        };
        let volume = of(Dimensions::Three);
        if !flattens(&volume, axes[2]) {
            return volume;
        }
        let sheet = of(Dimensions::Two);
        if !flattens(&sheet, axes[1]) {
            return sheet;
        }
        of(Dimensions::One)
    }

    /// The model of a scene over a box of `extent` in `dimensions`: the d
    /// longest axes divided, L the d-th root of their product. Over fewer
    /// than three axes, the objects' measures are those of their
    /// projections (at most α and χ in a sheet, at most χ/2 on a line: a
    /// closed boundary projects onto a line at most twice), and ρ is the
    /// chord of the divided box (module doc).
    pub fn in_dimensions(
        dimensions: Dimensions,
        objects: usize,
        mean_area: f64,
        mean_circumference: f64,
        extent: DVec3,
    ) -> Geometry {
        let l = wide_side(dimensions, extent);
        let mut e = extent.to_array();
        e.sort_by(|a, b| b.total_cmp(a));
        match dimensions {
            Dimensions::Three => {
                let volume = extent.x * extent.y * extent.z;
                let surface =
                    2.0 * (extent.x * extent.y + extent.y * extent.z + extent.z * extent.x);
                let rho0 = 4.0 * volume / surface / l;
                Geometry::with_chord(
                    objects as f64,
                    mean_area / (l * l),
                    mean_circumference / l,
                    rho0,
                )
            }
            Dimensions::Two => Geometry {
                objects: objects as f64,
                area: mean_area / (l * l),
                circumference: mean_circumference / l,
                // Cauchy in the plane: the mean chord is π·area/perimeter.
                ray_length: std::f64::consts::PI * e[0] * e[1] / (2.0 * (e[0] + e[1])) / l,
                dimensions,
            },
            Dimensions::One => Geometry {
                objects: objects as f64,
                area: mean_circumference / 2.0 / l,
                circumference: 0.0,
                ray_length: 1.0,
                dimensions,
            },
        }
    }

    /// From quantities already in the model's units (a box of unit
    /// volume, such as the analysis's unit cube), for rays whose mean chord
    /// through the empty box is ρ₀ = `chord`; ρ follows (16).
    pub fn with_chord(objects: f64, area: f64, circumference: f64, chord: f64) -> Geometry {
        let delta = objects_crossed(objects, area, chord);
        Geometry {
            objects,
            area,
            circumference,
            ray_length: mean_ray_length(chord, delta),
            dimensions: Dimensions::Three,
        }
    }

    /// Equation (5a): references per object at `n`, 3/2·α·n² + 3/4·χ·n + 1
    /// (the voxels an object's augmented volume overlaps); in a sheet
    /// (3b)'s α·n² + 2/π·χ·n + 1, on a line α·n + 1.
    pub fn references_per_object(&self, n: f64) -> f64 {
        let (a, c) = (self.area, self.circumference);
        match self.dimensions {
            Dimensions::Three => 1.5 * a * n * n + 0.75 * c * n + 1.0,
            Dimensions::Two => a * n * n + 2.0 / std::f64::consts::PI * c * n + 1.0,
            Dimensions::One => a * n + 1.0,
        }
    }

    /// The operations (10) charges for, per ray at `n`, for rays of mean
    /// length `ray_length` inside the box up to their hit or exit (ρ: this
    /// geometry's own, from (16), or one measured): (6) 3/2·ρ·n steps;
    /// (8) 3/2·ρ·N·(α/2 + χ/(2n) + 1/n²) initial checks, plus (7b)
    /// N·(3/2·α/n + 3/4·χ/n² + 1/n³) for rays starting inside; (7a) − (8)
    /// 3/2·ρ·N·(α + χ/(4n)) repeated ones. In fewer dimensions the same
    /// laws with the augmented areas and lengths (module doc).
    pub fn counts(&self, n: f64, ray_length: f64, starts: RayStarts) -> OperationCounts {
        let (big_n, a, c, rho) = (self.objects, self.area, self.circumference, ray_length);
        if self.dimensions == Dimensions::Three {
            let entering = 1.5 * rho * (a / 2.0 + c / (2.0 * n) + 1.0 / (n * n));
            let starting = match starts {
                RayStarts::Inside => 1.5 * a / n + 0.75 * c / (n * n) + 1.0 / (n * n * n),
                RayStarts::Outside => 0.0,
            };
            return OperationCounts {
                steps: 1.5 * rho * n,
                initial: big_n * (entering + starting),
                repeated: big_n * 1.5 * rho * (a + c / (4.0 * n)),
            };
        }
        let d = self.dimensions;
        let cd = d.crossings();
        let references = self.references_per_object(n);
        // Rays entering a voxel, per ray: c_d·ρ·n steps shared by n^d voxels.
        let entries_per_voxel = cd * rho * n / d.voxels(n);
        let projection = match d {
            Dimensions::Two => c / std::f64::consts::PI + 1.0 / n,
            _ => 1.0,
        };
        let entering = cd * rho * projection;
        let starting = match starts {
            RayStarts::Inside => references / d.voxels(n),
            RayStarts::Outside => 0.0,
        };
        OperationCounts {
            steps: cd * rho * n,
            initial: big_n * (entering + starting),
            repeated: big_n * (references * entries_per_voxel - entering),
        }
    }
}

/// The axes from the longest extent to the shortest (ties by axis order).
fn axes_by_extent(extent: DVec3) -> [usize; 3] {
    let mut axes = [0, 1, 2];
    axes.sort_by(|&a, &b| extent[b].total_cmp(&extent[a]));
    axes
}

/// The grid of about `voxels` near-cubic voxels over the `dimensions`
/// longest axes of `bounds`, one voxel across the others: in three,
/// [`GridSpec::cubic`] itself.
pub fn grid_of(dimensions: Dimensions, bounds: Aabb, voxels: f64) -> Result<GridSpec, GridError> {
    if dimensions == Dimensions::Three {
        return GridSpec::cubic(bounds, voxels as u64);
    }
    let extent = bounds.extent().as_dvec3();
    let side = wide_side(dimensions, extent) / dimensions.n_of(voxels.max(1.0));
    let mut resolution = [1u32; 3];
    for &a in axes_by_extent(extent)
        .iter()
        .take(dimensions.count() as usize)
    {
        resolution[a] = (extent[a] / side)
            .round()
            .clamp(1.0, f64::from(MAX_AXIS_RESOLUTION)) as u32;
    }
    // Rounding up can overshoot the voxel cap; shrink the longest axis.
    while resolution.iter().map(|&k| u64::from(k)).product::<u64>() > MAX_VOXELS {
        let a = axes_by_extent(extent)[0];
        resolution[a] -= 1;
    }
    GridSpec::new(bounds, resolution)
}

/// L: the d-th root of the product of the d longest extents.
pub(crate) fn wide_side(dimensions: Dimensions, extent: DVec3) -> f64 {
    let mut e = extent.to_array();
    e.sort_by(|a, b| b.total_cmp(a));
    match dimensions {
        // In the order (10)'s unit cube has always been scaled by.
        Dimensions::Three => (extent.x * extent.y * extent.z).cbrt(),
        Dimensions::Two => (e[0] * e[1]).sqrt(),
        Dimensions::One => e[0],
    }
}

/// δ = αNρ₀/2 (§IV, after (15)): the mean number of objects a chord of
/// length ρ₀ = `chord` crosses (a randomly oriented flat object of area α
/// shows α/2 on average).
pub fn objects_crossed(objects: f64, area: f64, chord: f64) -> f64 {
    area * objects * chord / 2.0
}

/// Equation (16): ρ = ρ₀/δ·(1 − e^−δ), the mean length of a ray up to its
/// first hit or its exit, for chords of mean length ρ₀ = `chord` that cross
/// δ objects on average ([`objects_crossed`]).
pub fn mean_ray_length(chord: f64, delta: f64) -> f64 {
    // Below this δ, 1 − e^−δ cancels to nothing and ρ is ρ₀.
    const NEGLIGIBLE_DELTA: f64 = 1e-9;
    if delta > NEGLIGIBLE_DELTA {
        chord / delta * (1.0 - (-delta).exp())
    } else {
        chord
    }
}

/// Equation (15)'s chance that a ray hits nothing: e^−δ.
pub fn miss_probability(delta: f64) -> f64 {
    (-delta).exp()
}

/// Equation (15): t₀ = t_s + t_e·e^−δ + t_l·(1 − e^−δ), from the cost of a
/// ray that misses (`t_miss` = t_s + t_e) and of one that ends on an
/// object (`t_hit` = t_s + t_l).
pub fn ray_overhead(t_miss: f64, t_hit: f64, delta: f64) -> f64 {
    let miss = miss_probability(delta);
    t_miss * miss + t_hit * (1.0 - miss)
}

/// How the grid resolution is chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Resolution {
    /// Minimise the paper's cost model (10) within the memory budget.
    #[default]
    Auto,
    /// About n³ voxels, as near cubic as the box allows (exactly n×n×n for a
    /// cubic box): the paper's n.
    Cubic(u32),
    /// Exactly nx × ny × nz.
    PerAxis([u32; 3]),
}

impl FromStr for Resolution {
    type Err = String;

    /// `auto`, `n` or `nx,ny,nz`.
    fn from_str(s: &str) -> Result<Resolution, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Resolution::Auto);
        }
        let parse = |x: &str| -> Result<u32, String> {
            match x.trim().parse::<u32>() {
                Ok(n) if (1..=MAX_AXIS_RESOLUTION).contains(&n) => Ok(n),
                _ => Err(format!(
                    "bad resolution {s:?}: expected auto, n or nx,ny,nz with 1 <= n <= {MAX_AXIS_RESOLUTION}"
                )),
            }
        };
        let parts: Vec<&str> = s.split(',').collect();
        match parts.as_slice() {
            [n] => Ok(Resolution::Cubic(parse(n)?)),
            [x, y, z] => Ok(Resolution::PerAxis([parse(x)?, parse(y)?, parse(z)?])),
            _ => Err(format!(
                "bad resolution {s:?}: expected auto, n or nx,ny,nz"
            )),
        }
    }
}

impl fmt::Display for Resolution {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Resolution::Auto => write!(f, "auto"),
            Resolution::Cubic(n) => write!(f, "{n}"),
            Resolution::PerAxis([x, y, z]) => write!(f, "{x},{y},{z}"),
        }
    }
}

/// The resolution chosen, with the model's predictions for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResolutionChoice {
    /// The grid to build.
    pub spec: GridSpec,
    /// The model's n (voxels per side of the unit-volume box, in the
    /// geometry's [`Dimensions`]) for `spec`.
    pub n: f64,
    /// Predicted ns per ray from (10), without t₀.
    pub predicted_ns_per_ray: f64,
    /// Predicted references from (5a).
    pub predicted_references: f64,
    /// Predicted bytes of the built grid from (13).
    pub predicted_bytes: f64,
    /// Set when the resolution asked for (or the model's optimum) would not
    /// fit the memory budget: the voxel count that was wanted.
    pub reduced_from: Option<u64>,
    /// The axes the model divided ([`Geometry::fitted`]): `n` is voxels per
    /// side of a unit-volume box, a unit-area sheet or a unit line.
    pub dimensions: Dimensions,
}

/// Bytes a build at `voxels` voxels and `references` references needs at its
/// peak; the same estimate the builder checks before allocating.
pub fn build_bytes(voxels: u64, references: f64, objects: f64, layout: Layout) -> f64 {
    let table = match layout {
        Layout::Hashed => 0.0,
        Layout::Dense => 4.0 * voxels as f64,
    };
    voxels as f64 / 8.0 + table + 32.0 * references + 40.0 * objects
}

/// Chooses the grid for a scene of `geometry` over `bounds`.
pub fn choose_resolution(
    resolution: Resolution,
    geometry: &Geometry,
    bounds: Aabb,
    layout: Layout,
    budget: u64,
    model: &CostModel,
) -> Result<ResolutionChoice, GridError> {
    let fits = |voxels: u64, n: f64| {
        build_bytes(
            voxels,
            model.references(geometry, n),
            geometry.objects,
            layout,
        ) <= budget as f64
    };
    let d = geometry.dimensions;
    let mut spec = match resolution {
        Resolution::PerAxis(r) => GridSpec::new(bounds, r)?,
        Resolution::Cubic(n) => GridSpec::cubic(bounds, u64::from(n).pow(3))?,
        Resolution::Auto => grid_of(d, bounds, d.voxels(model.optimum(geometry).0))?,
    };
    let n_of = |s: &GridSpec| d.n_of(s.voxel_count() as f64);
    let mut reduced_from = None;
    if !fits(spec.voxel_count() as u64, n_of(&spec)) {
        reduced_from = Some(spec.voxel_count() as u64);
        // The largest cubic grid that fits: shrink n by 2% steps (a
        // geometric search; memory grows with n² to n³).
        let mut n = n_of(&spec);
        loop {
            n = (n * 0.98).min(n - 1.0).max(1.0);
            let candidate = grid_of(d, bounds, d.voxels(n).ceil())?;
            if fits(candidate.voxel_count() as u64, n_of(&candidate)) || n <= 1.0 {
                spec = candidate;
                break;
            }
        }
    }
    let n = n_of(&spec);
    Ok(ResolutionChoice {
        spec,
        n,
        predicted_ns_per_ray: model.time_per_ray(geometry, n),
        predicted_references: model.references(geometry, n),
        predicted_bytes: model.bytes_per_object(geometry, n) * geometry.objects,
        reduced_from,
        dimensions: d,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use proptest::prelude::*;

    /// The scan over every n that [`CostModel::optimum`] stops early.
    fn full_scan(model: &CostModel, g: &Geometry) -> (f64, f64) {
        let mut best = (1.0, f64::INFINITY);
        let mut n = 1.0;
        while n <= g.dimensions.max_n() {
            let t = model.time_per_ray(g, n);
            if t < best.1 {
                best = (n, t);
            }
            n += 1.0;
        }
        best
    }

    proptest! {
        /// Stopping where the time rises finds the full scan's minimum, in
        /// every dimension, for any positive costs and any scene measures.
        #[test]
        fn the_early_stop_finds_the_full_scans_optimum(
            dims in prop_oneof![
                Just(Dimensions::One),
                Just(Dimensions::Two),
                Just(Dimensions::Three)
            ],
            objects in 0usize..2_000_000,
            area in prop_oneof![Just(0.0), 1e-12f64..10.0],
            circumference in prop_oneof![Just(0.0), 1e-6f64..10.0],
            extent in (1e-3f64..1e3, 1e-3f64..1e3, 1e-3f64..1e3),
            costs in (0.01f64..100.0, 0.01f64..100.0, 0.01f64..100.0),
        ) {
            let g = Geometry::in_dimensions(
                dims,
                objects,
                area,
                circumference,
                DVec3::new(extent.0, extent.1, extent.2),
            );
            let model = CostModel { t_x: costs.0, t_i: costs.1, t_r: costs.2, ..CostModel::MEASURED };
            prop_assert_eq!(model.optimum(&g), full_scan(&model, &g));
        }
    }

    fn unit() -> Aabb {
        Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap()
    }

    #[test]
    fn parses_resolutions() {
        assert_eq!("auto".parse::<Resolution>(), Ok(Resolution::Auto));
        assert_eq!(" 64 ".parse::<Resolution>(), Ok(Resolution::Cubic(64)));
        assert_eq!(
            "3,4,5".parse::<Resolution>(),
            Ok(Resolution::PerAxis([3, 4, 5]))
        );
        for bad in ["", "0", "-1", "a", "1,2", "1,2,3,4", "99999999"] {
            assert!(bad.parse::<Resolution>().is_err(), "{bad}");
        }
    }

    /// (10) as the paper prints it, expanded, against the sum of its terms.
    #[test]
    fn time_per_ray_is_the_papers_10() {
        let m = CostModel {
            t_x: 3.0,
            t_i: 7.0,
            t_r: 2.0,
            ..CostModel::MEASURED
        };
        for g in [
            Geometry::new(1000, 1e-4, 0.05, &unit()),
            Geometry::new(1_000_000, 1e-6, 0.005, &unit()),
            Geometry::with_chord(10.0, 0.3, 2.0, 0.5),
        ] {
            for n in [1.0, 7.0, 64.0, 1000.0] {
                let (big_n, a, c, rho) = (g.objects, g.area, g.circumference, g.ray_length);
                let (ti, tr) = (m.t_i, m.t_r);
                let paper = 1.5 * m.t_x * rho * n
                    + 1.5
                        * big_n
                        * ((tr + ti / 2.0) * rho * a
                            + (rho * c * ti / 2.0 + a * ti + rho * c * tr / 4.0) / n
                            + ti * (rho + c / 2.0) / (n * n)
                            + 2.0 / 3.0 * ti / (n * n * n));
                let ours = m.time_per_ray(&g, n);
                assert!(
                    (ours - paper).abs() <= 1e-12 * paper,
                    "n = {n}: {ours} vs {paper}"
                );
            }
        }
    }

    #[test]
    fn the_terms_of_10_add_up() {
        let m = CostModel::MEASURED;
        let g = Geometry::with_chord(10_000.0, 4e-4, 0.08, 0.7);
        for starts in [RayStarts::Inside, RayStarts::Outside] {
            for n in [3.0, 40.0, 300.0] {
                let t = m.terms_of_10(&g, n, starts).unwrap();
                let whole = m.time_of(&g.counts(n, g.ray_length, starts));
                assert!(
                    (t.total() - whole).abs() < 1e-9 * whole,
                    "{n}: {t:?} {whole}"
                );
            }
        }
        assert_eq!(
            m.terms_of_10(&g, 8.0, RayStarts::Outside)
                .unwrap()
                .inverse_cube,
            0.0
        );
        let sheet = Geometry {
            dimensions: Dimensions::Two,
            ..g
        };
        assert_eq!(m.terms_of_10(&sheet, 8.0, RayStarts::Inside), None);
    }

    #[test]
    fn rays_from_outside_skip_7b() {
        let g = Geometry::with_chord(100.0, 0.01, 0.4, 0.6);
        let (inside, outside) = (
            g.counts(8.0, 0.5, RayStarts::Inside),
            g.counts(8.0, 0.5, RayStarts::Outside),
        );
        assert_eq!(
            (inside.steps, inside.repeated),
            (outside.steps, outside.repeated)
        );
        let b7 = 100.0 * (1.5 * 0.01 / 8.0 + 0.75 * 0.4 / 64.0 + 1.0 / 512.0);
        assert!((inside.initial - outside.initial - b7).abs() < 1e-12);
        assert_eq!(outside.steps, 1.5 * 0.5 * 8.0);
    }

    #[test]
    fn space_terms_add_up_to_13() {
        let m = CostModel::MEASURED;
        let g = Geometry::new(5000, 1e-4, 0.04, &unit());
        let t = m.space_terms(&g, 20.0);
        let refs = g.references_per_object(20.0);
        assert!((refs - (1.5 * 1e-4 * 400.0 + 0.75 * 0.04 * 20.0 + 1.0)).abs() < 1e-12);
        assert!((m.references(&g, 20.0) - 5000.0 * refs).abs() < 1e-9);
        assert_eq!(t.bit_table, m.s_b * 8000.0 / 5000.0);
        assert_eq!(t.total(), m.bytes_per_object(&g, 20.0));
        let expect = m.s_b * 8000.0 / 5000.0 + (m.s_h_over_lambda + m.s_r) * refs + m.s_o;
        assert!((t.total() - expect).abs() < 1e-9 * expect);
    }

    #[test]
    fn overhead_and_ray_length_follow_15_and_16() {
        assert_eq!(objects_crossed(1e4, 4e-4, 0.5), 1.0);
        assert_eq!(miss_probability(0.0), 1.0);
        assert_eq!(ray_overhead(80.0, 90.0, 0.0), 80.0);
        assert!((ray_overhead(80.0, 90.0, 50.0) - 90.0).abs() < 1e-12);
        let d = 2.0f64;
        let t0 = ray_overhead(80.0, 90.0, d);
        assert!((t0 - (80.0 * (-d).exp() + 90.0 * (1.0 - (-d).exp()))).abs() < 1e-12);
        // No objects: the whole chord; many: ρ → 2/(αN) = ρ₀/δ.
        assert_eq!(mean_ray_length(0.7, 0.0), 0.7);
        assert!((mean_ray_length(0.7, 1e3) - 0.7 / 1e3).abs() < 1e-15);
    }

    #[test]
    fn unit_cube_geometry() {
        let g = Geometry::new(0, 0.0, 0.0, &unit());
        assert!((g.ray_length - 2.0 / 3.0).abs() < 1e-12);
        // Large N: ρ → 2/(αN) (the paper, after (16)).
        let g = Geometry::new(1_000_000, 1e-3, 0.1, &unit());
        assert!((g.ray_length - 2.0 / (1e-3 * 1e6)).abs() < 1e-6);
    }

    #[test]
    fn auto_grows_with_n_and_respects_budget() {
        let m = CostModel::MEASURED;
        let small = Geometry::new(1000, 1e-4, 0.05, &unit());
        let large = Geometry::new(1_000_000, 1e-6, 0.005, &unit());
        let a = choose_resolution(
            Resolution::Auto,
            &small,
            unit(),
            Layout::Hashed,
            u64::MAX,
            &m,
        )
        .unwrap();
        let b = choose_resolution(
            Resolution::Auto,
            &large,
            unit(),
            Layout::Hashed,
            u64::MAX,
            &m,
        )
        .unwrap();
        assert!(b.n > a.n);
        // The optimum is a minimum of (10).
        for dn in [-2.0, 2.0] {
            assert!(m.time_per_ray(&small, a.n + dn) >= a.predicted_ns_per_ray);
        }
        // The paper's unscaled blow-up: every object spans the box.
        let huge = Geometry::new(1_000_000, 1.0, 4.0, &unit());
        let c = choose_resolution(
            Resolution::Cubic(200),
            &huge,
            unit(),
            Layout::Hashed,
            1 << 30,
            &m,
        )
        .unwrap();
        assert!(c.reduced_from.is_some());
        assert!(
            build_bytes(
                c.spec.voxel_count() as u64,
                m.references(&huge, c.n),
                1e6,
                Layout::Hashed
            ) <= (1u64 << 30) as f64
        );
    }

    /// The grid box and (α, χ) of a triangle soup, as the scene crate gives
    /// them to [`Geometry::fitted`].
    fn soup(triangles: &[[Vec3; 3]]) -> (Aabb, f64, f64) {
        let bounds = crate::grid_bounds(triangles, &[]).unwrap();
        let (mut area, mut circumference) = (0.0, 0.0);
        for t in triangles {
            let [a, b, c] = t.map(|v| v.as_dvec3());
            area += 0.5 * (b - a).cross(c - a).length();
            circumference += (b - a).length() + (c - b).length() + (a - c).length();
        }
        let k = triangles.len() as f64;
        (bounds, area / k, circumference / k)
    }

    fn auto(triangles: &[[Vec3; 3]]) -> (Geometry, ResolutionChoice) {
        let m = CostModel::MEASURED;
        let (bounds, area, circumference) = soup(triangles);
        let g = Geometry::fitted(&m, triangles.len(), area, circumference, &bounds);
        let c =
            choose_resolution(Resolution::Auto, &g, bounds, Layout::Hashed, u64::MAX, &m).unwrap();
        (g, c)
    }

    /// The floor of `side` × `side` unit squares, two triangles each.
    fn floor(side: u32) -> Vec<[Vec3; 3]> {
        let mut t = Vec::new();
        for i in 0..side {
            for j in 0..side {
                let p = |di: u32, dj: u32| Vec3::new((i + di) as f32, (j + dj) as f32, 0.0);
                t.push([p(0, 0), p(1, 0), p(1, 1)]);
                t.push([p(0, 0), p(1, 1), p(0, 1)]);
            }
        }
        t
    }

    /// The issue's new user: one triangle got 4017×4017×1 voxels (8
    /// million references) because its padded flat box was a volume.
    #[test]
    fn a_single_triangle_is_a_sheet_with_a_small_grid() {
        let (g, c) = auto(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
        assert_eq!(g.dimensions, Dimensions::Two);
        let [nx, ny, nz] = c.spec.resolution();
        assert_eq!(nz, 1);
        assert!(nx * ny <= 16, "{:?}", c.spec.resolution());
        assert!(c.predicted_references < 20.0, "{}", c.predicted_references);
        assert_eq!(c.reduced_from, None);
    }

    /// A floor of 100 × 100 squares (20,000 triangles): a sheet, one voxel
    /// thick, with about one voxel per square or two (the 2-D optimum of the
    /// module doc: n ≈ 65 at the measured unit costs).
    #[test]
    fn a_floor_gets_a_sheet_of_voxels() {
        let (g, c) = auto(&floor(100));
        assert_eq!(g.dimensions, Dimensions::Two);
        let [nx, ny, nz] = c.spec.resolution();
        assert_eq!((nz, nx), (1, ny), "{:?}", c.spec.resolution());
        assert!((30..=150).contains(&nx), "{nx}");
        // (3b): references stay a few per triangle, not thousands.
        assert!(c.predicted_references < 10.0 * 20_000.0);
        // The same floor tilted out of the axes' planes is a slab: (10).
        let tilted: Vec<[Vec3; 3]> = floor(100)
            .iter()
            .map(|t| t.map(|v| Vec3::new(v.x, v.y, 0.3 * v.x)))
            .collect();
        assert_eq!(auto(&tilted).0.dimensions, Dimensions::Three);
    }

    /// A line of 100 thin triangles along x: a line of voxels, one across.
    #[test]
    fn a_thin_strip_gets_a_line_of_voxels() {
        let strip: Vec<[Vec3; 3]> = (0..100)
            .map(|i| {
                let x = i as f32;
                [
                    Vec3::new(x, 0.0, 0.0),
                    Vec3::new(x + 1.0, 0.0, 0.0),
                    Vec3::new(x + 0.5, 0.01, 0.0),
                ]
            })
            .collect();
        let (g, c) = auto(&strip);
        assert_eq!(g.dimensions, Dimensions::One);
        let [nx, ny, nz] = c.spec.resolution();
        assert_eq!((ny, nz), (1, 1), "{:?}", c.spec.resolution());
        assert!(nx > 1, "{nx}");
        eprintln!("strip {:?} n = {}", c.spec.resolution(), c.n);
    }

    /// In a sheet and on a line the counts are (3a), (3b) and their 1-D
    /// forms, and the model reduces to (10)'s structure: every term but the
    /// steps falls with n.
    #[test]
    fn the_reduced_models_follow_1_to_3() {
        let pi = std::f64::consts::PI;
        let sheet = Geometry {
            objects: 100.0,
            area: 1e-3,
            circumference: 0.2,
            ray_length: pi / 4.0,
            dimensions: Dimensions::Two,
        };
        let n = 10.0;
        assert!((sheet.references_per_object(n) - (0.1 + 2.0 / pi * 2.0 + 1.0)).abs() < 1e-12);
        let c = sheet.counts(n, 0.5, RayStarts::Inside);
        assert!((c.steps - 4.0 / pi * 0.5 * n).abs() < 1e-12);
        // Every check: the references times the entries per voxel.
        let all = 100.0 * sheet.references_per_object(n) * (4.0 / pi * 0.5 / n);
        let starting = 100.0 * sheet.references_per_object(n) / (n * n);
        assert!((c.initial + c.repeated - starting - all).abs() < 1e-9);
        let entering = 100.0 * 4.0 / pi * 0.5 * (0.2 / pi + 1.0 / n);
        assert!((c.initial - starting - entering).abs() < 1e-9);
        let line = Geometry {
            objects: 10.0,
            area: 0.05,
            circumference: 0.0,
            ray_length: 1.0,
            dimensions: Dimensions::One,
        };
        assert_eq!(line.references_per_object(20.0), 2.0);
        let c = line.counts(20.0, 1.0, RayStarts::Outside);
        assert_eq!((c.steps, c.initial), (20.0, 10.0));
        assert!((c.repeated - 10.0 * 0.05 * 20.0).abs() < 1e-12);
    }

    /// Where (10)'s own grid divides every axis, the fitted model is (10)
    /// ([`Geometry::new`]); where it leaves an axis one voxel, it is not.
    #[test]
    fn volumes_keep_10() {
        let m = CostModel::MEASURED;
        let mut kept = 0;
        for b in [
            unit(),
            Aabb::new(Vec3::ZERO, Vec3::new(4.0, 2.0, 0.5)).unwrap(),
        ] {
            for (k, a, c) in [
                (10usize, 0.01, 0.4),
                (100_000, 1e-5, 0.01),
                (2000, 1e-3, 0.1),
            ] {
                let volume = Geometry::new(k, a, c, &b);
                let grid =
                    choose_resolution(Resolution::Auto, &volume, b, Layout::Hashed, u64::MAX, &m)
                        .unwrap();
                let divides_all = grid.spec.resolution().iter().all(|&r| r > 1);
                let fitted = Geometry::fitted(&m, k, a, c, &b);
                assert_eq!(fitted == volume, divides_all, "{k} in {b:?}: {fitted:?}");
                kept += usize::from(divides_all);
            }
        }
        assert!(kept >= 4, "{kept}");
    }
}
