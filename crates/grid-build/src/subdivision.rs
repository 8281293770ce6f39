//! How finely a nested grid cuts each top voxel: the paper's cost model,
//! equation (10), applied to the voxel alone, as if it were a scene of its
//! own (Jevans and Wyvill's adaptive subdivision asks the same question
//! of every voxel: is it cheaper to trace through a grid of it?).
//!
//! For a top voxel listing N primitives of mean area α and mean
//! circumference χ (in units of the voxel's side, each clipped to what can
//! lie inside a voxel), (10) gives the expected time of a ray through it at
//! n sub-voxels per side; n = 2^l, l = 0..=4, plus for n > 1 the cost of
//! setting up the sub-walk ([`NestedOptions::t_sub`]), and within a cap
//! on the sub-voxels per reference (memory). The cheapest n wins. A voxel
//! that is not a cube is cut so that its sub-voxels are as near cubes as
//! powers of two allow; a flat one (a top voxel of a floor or a sheet) is
//! judged by the model in the dimensions it has ([`Geometry::fitted`]), so
//! it is cut across the sheet and not through it.

use glam::{DVec3, Vec3};
use grid_core::{Aabb, GridError, GridSpec, MAX_SUBDIVISION_LOG2, Polygon};

use crate::cost::{CostModel, Dimensions, Geometry, wide_side};

/// How a nested grid's top level and its sub-grids are sized.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SubdivisionRule {
    /// The paper's cost model: the top level `top_coarsening` times coarser
    /// than the best uniform grid by (10), each top voxel cut at the n that
    /// (10) applied to the voxel alone (plus the sub-walk's set-up) says is
    /// cheapest (Jevans and Wyvill's question, answered by the paper's model).
    CostModel,
    /// Kalojanov, Billeter and Slusallek's two-level grid (2011), as
    /// hagrid's defaults size it: `top` top voxels per primitive over the
    /// scene, and `leaf` sub-voxels per primitive a top voxel lists (each
    /// axis rounded to a power of two), with no cost model at all.
    Density {
        /// Top voxels per primitive (hagrid: 0.12).
        top: f64,
        /// Sub-voxels per listed primitive in each top voxel (hagrid: 2.4).
        leaf: f64,
    },
}

impl SubdivisionRule {
    /// Kalojanov et al.'s densities as hagrid's defaults give them.
    pub const HAGRID_DENSITY: SubdivisionRule = SubdivisionRule::Density {
        top: 0.12,
        leaf: 2.4,
    };
}

/// How a nested grid is shaped: by which rule, how much coarser its top
/// level is than the uniform grid the cost model would choose, and what
/// the per-voxel choice of sub-grids weighs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NestedOptions {
    /// The rule that sizes both levels; the fields below are the cost
    /// model's ([`SubdivisionRule::CostModel`]), except the memory cap,
    /// which binds either rule.
    pub rule: SubdivisionRule,
    /// Top voxels per voxel of the best uniform grid (by the cost model) of
    /// the same scene, as a divisor: 8 halves the resolution per axis.
    pub top_coarsening: f64,
    /// The set-up of one sub-walk in ns (the entry distances of three axes
    /// and the first list lookup), added to (10) for every n > 1.
    pub t_sub: f64,
    /// Most sub-voxels a top voxel may be cut into per primitive it lists:
    /// a nested grid's memory is its sub-voxels' offsets and the references
    /// the finer cells add (equation (13)'s terms, per voxel), and this
    /// bounds both.
    pub sub_voxels_per_reference: f64,
    /// Whether top voxels may get child grids at all (off by default: on
    /// the conference room the rule below gave 286 children, 113.5
    /// instead of 52.1 bytes per triangle and a 12× longer build; the
    /// teapot in a stadium is what they are for: `--child-grids`).
    pub child_grids: bool,
    /// A top voxel whose sub-grid would leave lists longer than this on
    /// average, weighted by their references (Σ l² / Σ l), gets a child
    /// grid (grid-core's `child`) over its primitives' own box instead ...
    pub child_list_length: f64,
    /// ... if it lists more than this many primitives.
    pub child_min_primitives: usize,
}

impl Default for NestedOptions {
    fn default() -> Self {
        NestedOptions {
            rule: SubdivisionRule::CostModel,
            top_coarsening: 8.0,
            t_sub: 12.0,
            sub_voxels_per_reference: 2.0,
            child_grids: false,
            child_list_length: 64.0,
            child_min_primitives: 256,
        }
    }
}

/// The top level of a nested grid over `primitives` primitives for a
/// scene whose best uniform grid (by the cost model) is `uniform`, dividing
/// `dimensions` axes: by the cost model, `options.top_coarsening` times
/// fewer voxels over the same box (the same coarsening per axis in a sheet
/// or on a line: its d/3-th power); by density, `top` voxels per primitive.
pub fn nested_top(
    uniform: &GridSpec,
    primitives: usize,
    dimensions: Dimensions,
    options: &NestedOptions,
) -> Result<GridSpec, GridError> {
    let voxels = match options.rule {
        SubdivisionRule::CostModel => {
            let per_axis = options.top_coarsening.max(1.0).cbrt();
            uniform.voxel_count() as f64 / dimensions.voxels(per_axis)
        }
        SubdivisionRule::Density { top, .. } => top * primitives as f64,
    };
    GridSpec::cubic(uniform.bounds(), voxels.max(1.0) as u64)
}

/// A primitive's area and circumference (a triangle's or a polygon's).
pub(crate) fn measures(triangles: &[[Vec3; 3]], polygons: &[Polygon], id: usize) -> (f64, f64) {
    // Asked once per primitive a top voxel lists (the nested build's
    // inner loop), so no allocation: each edge from the vertices in place.
    let loop_measures = |v: &[Vec3]| {
        let mut cross = DVec3::ZERO;
        let mut perimeter = 0.0;
        for (i, a) in v.iter().enumerate() {
            let (a, b) = (a.as_dvec3(), v[(i + 1) % v.len()].as_dvec3());
            cross += a.cross(b);
            perimeter += (b - a).length();
        }
        (0.5 * cross.length(), perimeter)
    };
    match triangles.get(id) {
        Some(t) => loop_measures(t),
        None => loop_measures(polygons[id - triangles.len()].vertices()),
    }
}

/// log2 of the sub-resolution per axis for a top voxel of `extent` whose
/// list holds `count` primitives with these summed areas and
/// circumferences, clipped as [`Clip::clipped`] does: `in_cube` to a cube of the
/// voxel's volume (the volume's model), `in_face` to the voxel's largest
/// face (the model of a flat voxel).
pub(crate) fn choose(
    model: &CostModel,
    options: &NestedOptions,
    extent: DVec3,
    count: usize,
    in_cube: (f64, f64),
    in_face: (f64, f64),
) -> [u8; 3] {
    if count == 0 {
        return [0; 3];
    }
    let side = (extent.x * extent.y * extent.z).cbrt();
    let Ok(cube) = Aabb::new(Vec3::ZERO, (extent / side).as_vec3().max(Vec3::splat(1e-6))) else {
        return [0; 3];
    };
    let n = count as f64;
    let fit = |(area_sum, circumference_sum): (f64, f64)| {
        Geometry::fitted(
            model,
            count,
            area_sum / n / (side * side),
            circumference_sum / n / side,
            &cube,
        )
    };
    // A flat voxel holds more of a primitive than a cube of its volume
    // would: judged flat on the cube's measures, it is modelled on the
    // face's (which can only make it flatter).
    let g = match fit(in_cube) {
        g if g.dimensions == Dimensions::Three => g,
        _ => fit(in_face),
    };
    // The side of the divided axes' unit (L of the model, in the voxel's
    // units): sub-voxels are near cubes of side side/n.
    let side = match g.dimensions {
        Dimensions::Three => side,
        d => side * wide_side(d, cube.extent().as_dvec3()),
    };
    let cap = options.sub_voxels_per_reference * n;
    let best_l = match options.rule {
        SubdivisionRule::CostModel => cheapest(model, options, &g, cap),
        SubdivisionRule::Density { leaf, .. } => {
            // Cubic sub-voxels, leaf·N of them (at least one), under the cap.
            let wanted = (leaf * n).min(cap.max(1.0)).max(1.0);
            (wanted.log2() / f64::from(g.dimensions.count()))
                .round()
                .clamp(0.0, f64::from(MAX_SUBDIVISION_LOG2)) as u8
        }
    };
    // Per axis: as near cubic sub-voxels as powers of two allow.
    let l = f64::from(best_l);
    let per_axis = |e: f64| {
        (l + (e / side).log2())
            .round()
            .clamp(0.0, f64::from(MAX_SUBDIVISION_LOG2)) as u8
    };
    [per_axis(extent.x), per_axis(extent.y), per_axis(extent.z)]
}

/// log2 of the cheapest cuts per side by (10) for a voxel of geometry `g`
/// (in its own units), within `cap` sub-voxels.
fn cheapest(model: &CostModel, options: &NestedOptions, g: &Geometry, cap: f64) -> u8 {
    let mut best = (f64::INFINITY, 0u8);
    for l in 0..=MAX_SUBDIVISION_LOG2 {
        let cuts = f64::from(1u32 << l);
        if l > 0 && g.dimensions.voxels(cuts) > cap {
            break;
        }
        let setup = if l == 0 { 0.0 } else { options.t_sub };
        let t = model.time_per_ray(g, cuts) + setup;
        if t < best.0 {
            best = (t, l);
        }
    }
    best.1
}

/// What can lie inside a voxel of some extent, twice: in a cube of the
/// voxel's volume, of side s, a plane cuts at most about s² (up to √3·s²
/// on the diagonal) along at most about 4·s of boundary; in a flat voxel
/// whose two longest extents are a ≥ b, its largest face, at most a·b
/// along 2·(a + b). Made once per top voxel and applied to each primitive
/// it lists ([`Clip::clipped`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Clip {
    /// s², 4·s.
    cube: (f64, f64),
    /// a·b, 2·(a + b).
    face: (f64, f64),
}

impl Clip {
    /// The limits of a voxel of `extent`.
    pub(crate) fn new(extent: DVec3) -> Clip {
        let side = (extent.x * extent.y * extent.z).cbrt();
        let mut e = extent.to_array();
        e.sort_by(|a, b| b.total_cmp(a));
        Clip {
            cube: (side * side, 4.0 * side),
            face: (e[0] * e[1], 2.0 * (e[0] + e[1])),
        }
    }

    /// A primitive's area and circumference clipped to the cube's limits,
    /// then to the face's.
    pub(crate) fn clipped(&self, area: f64, circumference: f64) -> [(f64, f64); 2] {
        [
            (area.min(self.cube.0), circumference.min(self.cube.1)),
            (area.min(self.face.0), circumference.min(self.face.1)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_voxels_are_cut_and_sparse_ones_not() {
        let model = CostModel::MEASURED;
        let o = NestedOptions::default();
        let e = DVec3::ONE;
        // One small triangle: not worth a sub-walk.
        assert_eq!(choose(&model, &o, e, 1, (0.001, 0.1), (0.001, 0.1)), [0; 3]);
        // Hundreds of small triangles: cut.
        let l = choose(
            &model,
            &o,
            e,
            400,
            (400.0 * 0.0005, 400.0 * 0.1),
            (400.0 * 0.0005, 400.0 * 0.1),
        );
        assert!(l[0] >= 2 && l == [l[0]; 3], "{l:?}");
        // But never into more sub-voxels than the cap allows.
        let capped = NestedOptions {
            sub_voxels_per_reference: 0.1,
            ..o
        };
        let sums = (400.0 * 0.0005, 400.0 * 0.1);
        let c = choose(&model, &capped, e, 400, sums, sums);
        assert_eq!(c, [1; 3]);
        // A flat voxel is cut more along its long axes.
        let flat = choose(&model, &o, DVec3::new(4.0, 4.0, 1.0), 400, sums, sums);
        assert!(flat[0] > flat[2], "{flat:?}");
        assert!(flat.iter().all(|&l| l <= MAX_SUBDIVISION_LOG2));
    }

    /// A top voxel of a floor, 4 × 4 and as thick as the box's padding,
    /// listing 400 triangles: judged as a sheet, it is cut across the sheet
    /// and not through it, into about a voxel per few triangles.
    #[test]
    fn a_flat_voxel_is_cut_as_a_sheet() {
        let model = CostModel::MEASURED;
        let o = NestedOptions::default();
        let e = DVec3::new(4.0, 4.0, 1e-5);
        let [cube, face] = Clip::new(e).clipped(0.02, 0.7);
        let l = choose(
            &model,
            &o,
            e,
            400,
            (400.0 * cube.0, 400.0 * cube.1),
            (400.0 * face.0, 400.0 * face.1),
        );
        assert_eq!(l[2], 0, "{l:?}");
        assert_eq!(l[0], l[1], "{l:?}");
        // 4^l sub-voxels: at least 16, within the cap of 2 per triangle.
        assert!((2..=4).contains(&l[0]), "{l:?}");
        // A cube of the voxel's volume would hold far less of each triangle.
        assert!(cube.0 < face.0 / 5.0);
    }

    #[test]
    fn the_density_rule_gives_leaf_sub_voxels_per_primitive() {
        let model = CostModel::MEASURED;
        let o = NestedOptions {
            rule: SubdivisionRule::HAGRID_DENSITY,
            ..NestedOptions::default()
        };
        let e = DVec3::ONE;
        // 2.4 · 1 rounds to one sub-voxel; 2.4 · 400 = 960 to 8³ = 512
        // (log2 960 / 3 = 3.3), within the cap of 2 · 400.
        assert_eq!(choose(&model, &o, e, 1, (0.001, 0.1), (0.001, 0.1)), [0; 3]);
        assert_eq!(choose(&model, &o, e, 400, (0.2, 40.0), (0.2, 40.0)), [3; 3]);
        // The density rule's top level: 0.12 voxels per primitive.
        let bounds = Aabb::new(Vec3::ZERO, Vec3::ONE).expect("a unit box");
        let uniform = GridSpec::cubic(bounds, 1000).expect("a grid");
        let top = nested_top(&uniform, 10_000, Dimensions::Three, &o).expect("a grid");
        assert!((1000..=1331).contains(&top.voxel_count()), "{top:?}");
    }
}
