//! Overlap tests of closed primitives against closed axis-aligned boxes, in
//! f64. They decide which voxels list an object when the grid is built (paper
//! §II: "Each voxel has a list of the objects which intersect with it"), and
//! `Grid::validate()` re-checks the lists with the very same functions.
//!
//! - Triangle against box: the separating-axis test of Akenine-Möller, "Fast
//!   3D Triangle-Box Overlap Testing", JGT 6(1), 2001: the 3 box axes, the
//!   triangle normal and the 9 cross products of edges with box axes.
//! - Segment against box: slab clipping.
//! - Plane against box, and a point inside the plane's section of the box:
//!   what polygons need (paper §II: a polygon's edges are checked only in
//!   the voxels that contain them; a voxel its plane crosses without meeting
//!   an edge lies wholly inside or wholly outside the polygon).
//!
//! Invariants:
//! - Every set is closed: touching counts as overlap.
//! - f32 vertices convert exactly to f64 and all arithmetic is f64. The box
//!   axes compare the inputs themselves, so contact with a box face is exact.
//!   Other axes project relative to `box_min`, so a vertex exactly on a face
//!   or corner projects exactly where that face or corner does (the same
//!   subtraction, rounded the same way); elsewhere results are exact up to
//!   f64 rounding (about 1e-16 of the box-local size).
//! - Degenerate triangles (segments, points) get correct answers: a zero axis
//!   is skipped, and the remaining axes still form a complete test.

use glam::{DVec3, Vec3};

/// The box axes, for the edge cross products.
const BOX_AXES: [DVec3; 3] = [DVec3::X, DVec3::Y, DVec3::Z];

/// Separating-axis test (Akenine-Möller 2001: 3 box axes, the triangle
/// normal, 9 edge cross products) of a closed triangle against a closed
/// axis-aligned box; a triangle with a vertex in the box is accepted
/// before any axis is tried.
///
/// The builder runs it for every voxel a triangle's box touches on two or
/// three axes, so it is written for speed: the nine axes `e × X`, `e × Y`,
/// `e × Z` have a zero component, and their projections skip it. Dropping
/// a product with an exact zero and adding an exact zero change no bits
/// (only, perhaps, the sign of a zero, which no comparison sees), so the
/// answers are exactly those of the textbook form, all thirteen axes in
/// full (a test checks it). Non-finite input goes to the textbook form.
pub fn triangle_box_overlap(v: &[Vec3; 3], box_min: DVec3, box_max: DVec3) -> bool {
    // Arrays built element by element: `array::map` does not inline here,
    // and its calls cost more than the arithmetic.
    let p = [v[0].as_dvec3(), v[1].as_dvec3(), v[2].as_dvec3()];
    let finite = p[0].is_finite()
        && p[1].is_finite()
        && p[2].is_finite()
        && box_min.is_finite()
        && box_max.is_finite();
    if !finite {
        return triangle_box_overlap_general(v, box_min, box_max);
    }
    // Box axes: the triangle's bounds against the box, exactly.
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    if lo.cmpgt(box_max).any() || hi.cmplt(box_min).any() {
        return false;
    }
    // A vertex inside the box: they overlap, and comparisons alone say so
    // (the textbook form asks the same first). Most voxels a fine mesh's
    // triangle touches hold one of its vertices: the dragon's build makes
    // 12% fewer instructions with this.
    if has_vertex_inside(&p, box_min, box_max) {
        return true;
    }
    let extent = box_max - box_min;
    let w = [p[0] - box_min, p[1] - box_min, p[2] - box_min];
    let edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    if separates(edges[0].cross(edges[1]), &w, extent) {
        return false;
    }
    // e × X = (0, e.z, −e.y), e × Y = (−e.z, 0, e.x), e × Z = (e.y, −e.x, 0):
    // each a 2D projection onto the other two axes.
    for e in edges {
        if separates_2d([e.z, -e.y], [1, 2], &w, extent)
            || separates_2d([-e.z, e.x], [0, 2], &w, extent)
            || separates_2d([e.y, -e.x], [0, 1], &w, extent)
        {
            return false;
        }
    }
    true
}

/// [`separates`] for an axis whose only non-zero components are `axis`, on
/// the world axes `k` (in increasing order, as `dot` adds them).
#[inline(always)]
fn separates_2d(axis: [f64; 2], k: [usize; 2], w: &[DVec3; 3], extent: DVec3) -> bool {
    let [a, b] = axis;
    if a == 0.0 && b == 0.0 {
        return false;
    }
    let d = [
        a * w[0][k[0]] + b * w[0][k[1]],
        a * w[1][k[0]] + b * w[1][k[1]],
        a * w[2][k[0]] + b * w[2][k[1]],
    ];
    let tri_lo = min(min(d[0], d[1]), d[2]);
    let tri_hi = max(max(d[0], d[1]), d[2]);
    let (ra, rb) = (a * extent[k[0]], b * extent[k[1]]);
    let box_lo = min(ra, 0.0) + min(rb, 0.0);
    let box_hi = max(ra, 0.0) + max(rb, 0.0);
    tri_lo > box_hi || tri_hi < box_lo
}

/// The smaller of two finite values (one instruction; `f64::min`'s NaN rule
/// costs several and the inputs here are finite).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// The larger of two finite values.
#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Whether a vertex lies in the closed box: then the triangle overlaps it
/// and no axis separates them. Both forms of the test accept such a
/// triangle before trying any axis, so that a vertex on the box's boundary
/// is never judged apart by a rounded projection (the comparisons here are
/// exact).
#[inline(always)]
fn has_vertex_inside(p: &[DVec3; 3], box_min: DVec3, box_max: DVec3) -> bool {
    let inside = |q: DVec3| q.cmpge(box_min).all() && q.cmple(box_max).all();
    inside(p[0]) || inside(p[1]) || inside(p[2])
}

/// The textbook separating-axis test, all thirteen axes computed in full:
/// the reference for [`triangle_box_overlap`], and its path for non-finite
/// input.
pub(crate) fn triangle_box_overlap_general(v: &[Vec3; 3], box_min: DVec3, box_max: DVec3) -> bool {
    let p = v.map(Vec3::as_dvec3);
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    if lo.cmpgt(box_max).any() || hi.cmplt(box_min).any() {
        return false;
    }
    if has_vertex_inside(&p, box_min, box_max) {
        return true;
    }
    let extent = box_max - box_min;
    let w = p.map(|q| q - box_min);
    let edges = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    // A degenerate triangle has a zero (or, from rounding, a meaningless)
    // normal; any axis is a valid separating-axis candidate as long as all
    // three vertices are projected, so neither case can give a wrong answer.
    if separates(edges[0].cross(edges[1]), &w, extent) {
        return false;
    }
    // For a segment or point these (and the box axes) are the complete set:
    // every non-zero edge is parallel to the segment.
    for e in edges {
        for axis in BOX_AXES {
            if separates(e.cross(axis), &w, extent) {
                return false;
            }
        }
    }
    true
}

/// Does `axis` strictly separate the triangle (vertices `w`, relative to
/// `box_min`) from the box `[0, extent]`? A zero axis separates nothing.
fn separates(axis: DVec3, w: &[DVec3; 3], extent: DVec3) -> bool {
    if axis == DVec3::ZERO {
        return false;
    }
    let d = [axis.dot(w[0]), axis.dot(w[1]), axis.dot(w[2])];
    let tri_lo = d[0].min(d[1]).min(d[2]);
    let tri_hi = d[0].max(d[1]).max(d[2]);
    // The box's extreme corners; each sum adds the same products, in the same
    // order, as `dot` does for that corner.
    let reach = axis * extent;
    let box_lo = reach.min(DVec3::ZERO).element_sum();
    let box_hi = reach.max(DVec3::ZERO).element_sum();
    tri_lo > box_hi || tri_hi < box_lo
}

/// Does the closed segment a-b touch the closed box? (slab clipping)
pub(crate) fn segment_box_overlap(a: DVec3, b: DVec3, box_min: DVec3, box_max: DVec3) -> bool {
    // An end resting on a face is not lost to rounding: that slab's bound
    // (bound − a) / d is exactly 0 when a rests on it, and exactly 1 when b
    // does (bound − a and b − a are then the same subtraction). Slabs an end
    // lies strictly inside keep it, rounding being monotone.
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        if d[k] == 0.0 {
            // Parallel to this slab: inside it throughout or never.
            if a[k] < box_min[k] || a[k] > box_max[k] {
                return false;
            }
        } else {
            let ta = (box_min[k] - a[k]) / d[k];
            let tb = (box_max[k] - a[k]) / d[k];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Does the plane {x : normal·x = d} touch the closed box?
pub(crate) fn plane_box_overlap(normal: DVec3, d: f64, box_min: DVec3, box_max: DVec3) -> bool {
    let a = normal * box_min;
    let b = normal * box_max;
    // The lowest and highest corner values: per axis the smaller (larger)
    // product, summed as `dot` sums a corner. Rounding is monotone, so these
    // are exactly the least and greatest of `normal.dot(corner)` over the 8
    // corners, which `plane_box_section_point` relies on.
    let lo = a.min(b).element_sum();
    let hi = a.max(b).element_sum();
    (lo..=hi).contains(&d)
}

/// A point strictly inside (when the section has area) the convex polygon
/// where the plane cuts the box: the mean of the points where the plane
/// meets the 12 box edges (deduplicated enough that the mean is inside).
/// None when the plane misses the box.
///
/// Repeats need no removal: the points include every vertex of the section,
/// and a mean with positive weight on every vertex of a convex polygon lies
/// in its relative interior whatever the weights. A corner on the plane is
/// counted once per box edge through it; an edge lying in the plane adds
/// both its ends. A zero normal with `d == 0` (every point is "on" it) gives
/// the box centre.
pub(crate) fn plane_box_section_point(
    normal: DVec3,
    d: f64,
    box_min: DVec3,
    box_max: DVec3,
) -> Option<DVec3> {
    // Corner c has bit k set when its k coordinate is the box maximum.
    let corner = |c: usize| {
        DVec3::new(
            if c & 1 == 0 { box_min.x } else { box_max.x },
            if c & 2 == 0 { box_min.y } else { box_max.y },
            if c & 4 == 0 { box_min.z } else { box_max.z },
        )
    };
    // The sign of `dot - d` is exactly the sign of the comparison
    // `plane_box_overlap` makes, so the two functions agree on every box.
    let side: [f64; 8] = core::array::from_fn(|c| normal.dot(corner(c)) - d);
    if !(side.iter().any(|&s| s <= 0.0) && side.iter().any(|&s| s >= 0.0)) {
        return None;
    }
    let mut sum = DVec3::ZERO;
    let mut count = 0u32;
    for axis in 0..3 {
        let bit = 1 << axis;
        for p in (0..8).filter(|c| c & bit == 0) {
            let q = p | bit;
            let (sp, sq) = (side[p], side[q]);
            if sp == 0.0 {
                sum += corner(p);
                count += 1;
            }
            if sq == 0.0 {
                sum += corner(q);
                count += 1;
            }
            if (sp < 0.0 && sq > 0.0) || (sp > 0.0 && sq < 0.0) {
                // In (0, 1]: |sp - sq| >= |sp| survives rounding.
                let t = sp / (sp - sq);
                let (lo, hi) = (box_min[axis], box_max[axis]);
                let mut x = corner(p);
                x[axis] = (lo + t * (hi - lo)).max(lo).min(hi);
                sum += x;
                count += 1;
            }
        }
    }
    // Not reached: some corner has side <= 0 and some >= 0, so walking the
    // box's edges from one to the other meets a zero corner or a sign change.
    if count == 0 {
        return None;
    }
    // The exact mean lies in the box; rounding may not.
    Some((sum / f64::from(count)).max(box_min).min(box_max))
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;
    use proptest::prelude::*;

    /// Width of the band around the box boundary, relative to the box-local
    /// size, inside which the clipping reference is not trusted.
    const BAND: f64 = 1e-9;

    /// Sutherland–Hodgman: keep the part of `poly` with `p[axis] <= bound`
    /// (or `>=` when `below` is false). Closed half-spaces.
    fn clip(poly: &[DVec3], axis: usize, bound: f64, below: bool) -> Vec<DVec3> {
        let inside = |p: DVec3| {
            if below {
                p[axis] <= bound
            } else {
                p[axis] >= bound
            }
        };
        let mut out = Vec::new();
        for (i, &cur) in poly.iter().enumerate() {
            let next = poly[(i + 1) % poly.len()];
            if inside(cur) {
                out.push(cur);
            }
            if inside(cur) != inside(next) {
                let t = (bound - cur[axis]) / (next[axis] - cur[axis]);
                let mut x = cur + t * (next - cur);
                x[axis] = bound;
                out.push(x);
            }
        }
        out
    }

    /// Does the triangle, clipped to the box's six half-spaces, keep a point?
    fn clipped_nonempty(v: &[Vec3; 3], lo: DVec3, hi: DVec3) -> bool {
        let mut poly: Vec<DVec3> = v.iter().map(|p| p.as_dvec3()).collect();
        for axis in 0..3 {
            poly = clip(&poly, axis, hi[axis], true);
            poly = clip(&poly, axis, lo[axis], false);
            if poly.is_empty() {
                return false;
            }
        }
        true
    }

    /// The box-local size: how large the numbers in the test get after
    /// moving to the box.
    fn local_scale(points: &[DVec3], lo: DVec3, hi: DVec3) -> f64 {
        points.iter().fold((hi - lo).max_element(), |m, p| {
            m.max((*p - lo).abs().max_element())
        })
    }

    /// The reference answer, or None inside the tolerance band.
    fn triangle_reference(v: &[Vec3; 3], lo: DVec3, hi: DVec3) -> Option<bool> {
        let pts = v.map(Vec3::as_dvec3);
        let eps = DVec3::splat(BAND * local_scale(&pts, lo, hi));
        if !clipped_nonempty(v, lo - eps, hi + eps) {
            return Some(false);
        }
        let (slo, shi) = (lo + eps, hi - eps);
        if slo.cmple(shi).all() && clipped_nonempty(v, slo, shi) {
            return Some(true);
        }
        None
    }

    fn box_dist(p: DVec3, lo: DVec3, hi: DVec3) -> f64 {
        (p - p.max(lo).min(hi)).length()
    }

    /// Distance from the segment to the box by ternary search on the
    /// (convex) distance along the segment.
    fn segment_dist(a: DVec3, b: DVec3, lo: DVec3, hi: DVec3) -> f64 {
        let f = |t: f64| box_dist(a + t * (b - a), lo, hi);
        let (mut l, mut r) = (0.0f64, 1.0f64);
        for _ in 0..200 {
            let m1 = l + (r - l) / 3.0;
            let m2 = r - (r - l) / 3.0;
            if f(m1) <= f(m2) {
                r = m2;
            } else {
                l = m1;
            }
        }
        // The search may stall on the edge of a zero stretch: look at both ends.
        f(l).min(f(r)).min(f(0.0)).min(f(1.0))
    }

    fn segment_reference(a: DVec3, b: DVec3, lo: DVec3, hi: DVec3) -> Option<bool> {
        let eps = DVec3::splat(BAND * local_scale(&[a, b], lo, hi));
        if segment_dist(a, b, lo - eps, hi + eps) > 0.0 {
            return Some(false);
        }
        let (slo, shi) = (lo + eps, hi - eps);
        if slo.cmple(shi).all() && segment_dist(a, b, slo, shi) == 0.0 {
            return Some(true);
        }
        None
    }

    /// Plane against box from the centre and half-size (Akenine-Möller's
    /// form), or None inside the band.
    fn plane_reference(n: DVec3, d: f64, lo: DVec3, hi: DVec3) -> Option<bool> {
        let c = (lo + hi) * 0.5;
        let h = (hi - lo) * 0.5;
        let gap = (n.dot(c) - d).abs() - n.abs().dot(h);
        // The band: a fraction of the box, plus f64 cancellation in n·c − d.
        let tol = BAND * n.abs().dot(h) + CANCELLATION * (n.abs().dot(c.abs()) + d.abs());
        if gap.abs() <= tol {
            None
        } else {
            Some(gap < 0.0)
        }
    }

    /// Relative rounding allowed when far-from-origin sums cancel (a few
    /// f64 ulps, with room to spare).
    const CANCELLATION: f64 = 1e-13;

    const SCALES: [f64; 3] = [1e-6, 1.0, 1e6];
    const SHIFTS: [f64; 3] = [0.0, 1e5, -3.3e4];

    /// A box near a point: centre `at + s·offset`, half-sizes `s·half`.
    fn box_near(at: DVec3, s: f64, offset: [f64; 3], half: [f64; 3]) -> (DVec3, DVec3) {
        let c = at + s * DVec3::from_array(offset);
        let h = s * DVec3::from_array(half);
        (c - h, c + h)
    }

    fn unit3(r: f64) -> impl Strategy<Value = [f64; 3]> {
        prop::array::uniform3(-r..r)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        #[test]
        fn triangle_agrees_with_clipping(
            box_scale in 0usize..3,
            tri_scale in 0usize..3,
            shift in 0usize..3,
            corners in prop::array::uniform3(unit3(1.0)),
            kind in 0usize..6,
            b1 in 0.0f64..1.0,
            b2 in 0.0f64..1.0,
            offset in unit3(1.0),
            half in prop::array::uniform3(0.05f64..1.0),
        ) {
            let (s, l) = (SCALES[box_scale], SCALES[tri_scale]);
            let base = DVec3::splat(SHIFTS[shift]) + DVec3::new(0.3, -0.2, 0.1) * l;
            let mut v = corners.map(|c| (base + l * DVec3::from_array(c)).as_vec3());
            // Degenerate shapes too: a point, a repeated vertex, collinear.
            match kind {
                0 => v = [v[0]; 3],
                1 => v[2] = v[1],
                2 => v[2] = v[0] + (v[1] - v[0]) * 2.0,
                _ => {}
            }
            let [v0, v1, v2] = v.map(Vec3::as_dvec3);
            let (b1, b2) = if b1 + b2 > 1.0 { (1.0 - b1, 1.0 - b2) } else { (b1, b2) };
            let at = v0 + b1 * (v1 - v0) + b2 * (v2 - v0);
            let (lo, hi) = box_near(at, s, offset, half);
            if let Some(want) = triangle_reference(&v, lo, hi) {
                let got = triangle_box_overlap(&v, lo, hi);
                prop_assert_eq!(got, want, "{:?} vs [{}, {}]", v, lo, hi);
            }
            // The fast form answers exactly as the textbook one, also on
            // boxes whose faces pass through a vertex, where only exact
            // agreement keeps the builder's lists what `Grid::validate`
            // expects.
            let snapped = [
                (lo, hi),
                (DVec3::new(v0.x, lo.y, lo.z), hi),
                (lo, DVec3::new(hi.x, v1.y.max(lo.y), hi.z)),
                (DVec3::new(lo.x, lo.y, v2.z.min(hi.z)), hi),
            ];
            for (lo, hi) in snapped {
                prop_assert_eq!(
                    triangle_box_overlap(&v, lo, hi),
                    triangle_box_overlap_general(&v, lo, hi),
                    "{:?} vs [{}, {}]", v, lo, hi
                );
            }
        }

        #[test]
        fn segment_agrees_with_distance(
            box_scale in 0usize..3,
            seg_scale in 0usize..3,
            shift in 0usize..3,
            ends in prop::array::uniform2(unit3(1.0)),
            b in 0.0f64..1.0,
            offset in unit3(1.0),
            half in prop::array::uniform3(0.05f64..1.0),
            flat in 0usize..5,
        ) {
            let (s, l) = (SCALES[box_scale], SCALES[seg_scale]);
            let base = DVec3::splat(SHIFTS[shift]);
            let [mut a, mut e] = ends.map(|c| base + l * DVec3::from_array(c));
            // Axis-parallel segments exercise the d == 0 branch.
            if flat < 3 {
                e[flat] = a[flat];
            }
            if flat == 3 {
                a = e;
            }
            let (lo, hi) = box_near(a + b * (e - a), s, offset, half);
            if let Some(want) = segment_reference(a, e, lo, hi) {
                prop_assert_eq!(segment_box_overlap(a, e, lo, hi), want);
                prop_assert_eq!(segment_box_overlap(e, a, lo, hi), want);
            }
            // A segment is a degenerate triangle; the two tests must agree
            // wherever the f32 rounding of the ends cannot matter.
            let (af, ef) = (a.as_vec3(), e.as_vec3());
            let (a32, e32) = (af.as_dvec3(), ef.as_dvec3());
            if let Some(want) = segment_reference(a32, e32, lo, hi) {
                prop_assert_eq!(triangle_box_overlap(&[af, ef, ef], lo, hi), want);
            }
        }

        #[test]
        fn plane_agrees_with_centred_test(
            box_scale in 0usize..3,
            shift in 0usize..3,
            n in unit3(1.0),
            zeros in 0usize..7,
            through in unit3(1.6),
            half in prop::array::uniform3(0.05f64..1.0),
        ) {
            let s = SCALES[box_scale];
            let (lo, hi) = box_near(DVec3::splat(SHIFTS[shift]), s, [0.0; 3], half);
            // Some normals along one or two axes.
            let mut n = DVec3::from_array(n);
            match zeros {
                0..=2 => n[zeros] = 0.0,
                3..=5 => { n[zeros - 3] = 0.0; n[(zeros - 2) % 3] = 0.0; }
                _ => {}
            }
            prop_assume!(n != DVec3::ZERO);
            let c = (lo + hi) * 0.5;
            let p = c + (hi - lo) * 0.5 * DVec3::from_array(through);
            let d = n.dot(p);
            let got = plane_box_overlap(n, d, lo, hi);
            if let Some(want) = plane_reference(n, d, lo, hi) {
                prop_assert_eq!(got, want);
            }
            let section = plane_box_section_point(n, d, lo, hi);
            prop_assert_eq!(section.is_some(), got);
            if let Some(x) = section {
                prop_assert!(x.cmpge(lo).all() && x.cmple(hi).all(), "{x} outside [{lo}, {hi}]");
                let residual = (n.dot(x) - d).abs();
                let size = n.abs().dot(x.abs()) + d.abs();
                prop_assert!(residual <= 1e-9 * size, "{x} is {residual} off the plane");
                // When the plane clearly cuts the box, the point is in the
                // section's interior, which is inside the box.
                let sides = [0usize, 1, 2, 3, 4, 5, 6, 7].map(|k| {
                    let corner = DVec3::new(
                        if k & 1 == 0 { lo.x } else { hi.x },
                        if k & 2 == 0 { lo.y } else { hi.y },
                        if k & 4 == 0 { lo.z } else { hi.z },
                    );
                    n.dot(corner) - d
                });
                let margin = 1e-3 * n.abs().dot(hi - lo);
                let min = sides.iter().fold(f64::INFINITY, |m, &x| m.min(x));
                let max = sides.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
                if min < -margin && max > margin {
                    let interior = x.cmpgt(lo).all() && x.cmplt(hi).all();
                    prop_assert!(interior, "{x} on the boundary of [{lo}, {hi}]");
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        #[test]
        fn triangle_in_a_face_plane_touches(
            shift in 0usize..3,
            scale in 0usize..3,
            corner in prop::array::uniform3(-1.0f64..1.0),
            size in prop::array::uniform3(0.01f64..1.0),
            axis in 0usize..3,
            upper in any::<bool>(),
            at in prop::array::uniform2(0.0f32..1.0),
            spread in prop::array::uniform4(-3.0f32..3.0),
        ) {
            // Box bounds that are f32 values (at least one float wide), so a
            // triangle can lie exactly in a face plane.
            let s = SCALES[scale];
            let min = (DVec3::splat(SHIFTS[shift]) + s * DVec3::from_array(corner)).as_vec3();
            let mut max = (min.as_dvec3() + s * DVec3::from_array(size)).as_vec3();
            for a in 0..3 {
                if max[a] <= min[a] {
                    max[a] = f32_up(min[a]);
                }
            }
            let (lo, hi) = (min.as_dvec3(), max.as_dvec3());
            let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
            let face = if upper { max[axis] } else { min[axis] };
            let mut p0 = Vec3::ZERO;
            p0[axis] = face;
            p0[b] = (min[b] + at[0] * (max[b] - min[b])).clamp(min[b], max[b]);
            p0[c] = (min[c] + at[1] * (max[c] - min[c])).clamp(min[c], max[c]);
            let (mut p1, mut p2) = (p0, p0);
            p1[b] += spread[0] * (max[b] - min[b]);
            p1[c] += spread[1] * (max[c] - min[c]);
            p2[b] += spread[2] * (max[b] - min[b]);
            p2[c] += spread[3] * (max[c] - min[c]);
            let tri = [p0, p1, p2];
            prop_assert!(triangle_box_overlap(&tri, lo, hi), "{:?} vs [{}, {}]", tri, lo, hi);
            let beyond = if upper { f32_up(face) } else { f32_down(face) };
            let apart = tri.map(|mut p| {
                p[axis] = beyond;
                p
            });
            prop_assert!(!triangle_box_overlap(&apart, lo, hi), "{:?} vs [{}, {}]", apart, lo, hi);
        }
    }

    fn dv(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    /// The next f32 above `x` (`f32::next_up` is newer than the workspace's
    /// minimum Rust); `x` is finite.
    fn f32_up(x: f32) -> f32 {
        if x == 0.0 {
            f32::from_bits(1)
        } else if x > 0.0 {
            f32::from_bits(x.to_bits() + 1)
        } else {
            f32::from_bits(x.to_bits() - 1)
        }
    }

    /// The next f32 below `x`; `x` is finite.
    fn f32_down(x: f32) -> f32 {
        -f32_up(-x)
    }

    #[test]
    fn triangle_touching_a_face() {
        let (lo, hi) = (DVec3::splat(0.25), DVec3::splat(1.5));
        // Lying in the face plane x = 1.5, and one float beyond it.
        for x in [1.5f32, 0.25] {
            let flat = [
                Vec3::new(x, 0.5, 0.5),
                Vec3::new(x, 2.0, 0.5),
                Vec3::new(x, 0.5, 3.0),
            ];
            assert!(triangle_box_overlap(&flat, lo, hi));
        }
        let beyond = [
            Vec3::new(f32_up(1.5), 0.5, 0.5),
            Vec3::new(f32_up(1.5), 2.0, 0.5),
            Vec3::new(f32_up(1.5), 0.5, 3.0),
        ];
        assert!(!triangle_box_overlap(&beyond, lo, hi));
        // Touching the face at one vertex from outside.
        let vertex = [
            Vec3::new(1.5, 0.5, 0.5),
            Vec3::new(3.0, 0.5, 0.6),
            Vec3::new(3.0, 0.7, 0.5),
        ];
        assert!(triangle_box_overlap(&vertex, lo, hi));
        let off = vertex.map(|p| p + Vec3::new(1e-6, 0.0, 0.0));
        assert!(!triangle_box_overlap(&off, lo, hi));
        // Touching at a corner.
        let corner = [
            Vec3::splat(1.5),
            Vec3::new(3.0, 2.0, 2.0),
            Vec3::new(2.0, 3.0, 2.5),
        ];
        assert!(triangle_box_overlap(&corner, lo, hi));
    }

    #[test]
    fn triangle_touching_faces_at_every_scale() {
        for shift in [0.0f32, 1e5, -3.3e4] {
            for size in [1e-6f32, 1.0, 1e6] {
                // Box bounds that are f32 values, so a vertex can sit exactly
                // on a face; at least one float wide.
                let min = Vec3::splat(shift) + Vec3::new(0.1, 0.2, 0.3) * size;
                let mut max = min + Vec3::splat(size);
                for a in 0..3 {
                    if max[a] == min[a] {
                        max[a] = f32_up(min[a]);
                    }
                }
                let (lo, hi) = (min.as_dvec3(), max.as_dvec3());
                let mid = (min + max) * 0.5;
                let width = max - min;
                for a in 0..3 {
                    for (face, outward) in [(max[a], 1.0f32), (min[a], -1.0)] {
                        // One float further out.
                        let beyond = if outward > 0.0 {
                            f32_up(face)
                        } else {
                            f32_down(face)
                        };
                        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                        let mut p0 = mid;
                        p0[a] = face;
                        let mut p1 = p0;
                        p1[b] += 3.0 * width[b];
                        let mut p2 = p0;
                        p2[c] += 3.0 * width[c];
                        let in_plane = [p0, p1, p2];
                        assert!(
                            triangle_box_overlap(&in_plane, lo, hi),
                            "{in_plane:?} vs [{lo}, {hi}]"
                        );
                        // A vertex on the face, the rest outside.
                        let mut poke = in_plane;
                        poke[1][a] = face + outward * 2.0 * width[a];
                        poke[2][a] = beyond;
                        assert!(
                            triangle_box_overlap(&poke, lo, hi),
                            "{poke:?} vs [{lo}, {hi}]"
                        );
                        let apart = in_plane.map(|mut p| {
                            p[a] = beyond;
                            p
                        });
                        assert!(
                            !triangle_box_overlap(&apart, lo, hi),
                            "{apart:?} vs [{lo}, {hi}]"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn triangle_touching_an_edge_needs_the_normal_axis() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        // In the plane x + y = 2, which meets the cube only along its edge x = y = 1.
        let touch = [
            Vec3::new(2.0, 0.0, 0.5),
            Vec3::new(0.0, 2.0, 0.5),
            Vec3::new(1.0, 1.0, 3.0),
        ];
        assert!(triangle_box_overlap(&touch, lo, hi));
        let delta = 1.0 / 1024.0;
        let apart = [
            Vec3::new(2.0 + delta, 0.0, 0.5),
            Vec3::new(0.0, 2.0 + delta, 0.5),
            Vec3::new(1.0 + delta / 2.0, 1.0 + delta / 2.0, 3.0),
        ];
        assert!(!triangle_box_overlap(&apart, lo, hi));
        // A big triangle through the middle of the box, no vertex inside.
        let through = [
            Vec3::new(-5.0, -5.0, 0.5),
            Vec3::new(10.0, -5.0, 0.5),
            Vec3::new(-5.0, 10.0, 0.5),
        ];
        assert!(triangle_box_overlap(&through, lo, hi));
    }

    #[test]
    fn degenerate_triangles() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        let point = |p: Vec3| [p; 3];
        assert!(triangle_box_overlap(&point(Vec3::splat(0.5)), lo, hi));
        assert!(triangle_box_overlap(&point(Vec3::ONE), lo, hi));
        assert!(triangle_box_overlap(
            &point(Vec3::new(1.0, 0.0, 0.5)),
            lo,
            hi
        ));
        assert!(!triangle_box_overlap(
            &point(Vec3::new(1.0, f32_up(1.0), 0.5)),
            lo,
            hi
        ));
        // Collinear: a segment from (2.1, 0) to (0, 2.1) at z = 0.5 misses
        // the box though its bounds overlap it; at 2.0 it touches the edge.
        let seg = |r: f32| {
            [
                Vec3::new(r, 0.0, 0.5),
                Vec3::new(0.0, r, 0.5),
                Vec3::new(r / 2.0, r / 2.0, 0.5),
            ]
        };
        assert!(!triangle_box_overlap(&seg(2.125), lo, hi));
        assert!(triangle_box_overlap(&seg(2.0), lo, hi));
        assert!(triangle_box_overlap(&seg(1.5), lo, hi));
        // Two equal vertices: a segment through the box.
        let through = [
            Vec3::new(-1.0, 0.5, 0.5),
            Vec3::new(2.0, 0.5, 0.5),
            Vec3::new(2.0, 0.5, 0.5),
        ];
        assert!(triangle_box_overlap(&through, lo, hi));
        let past = [
            Vec3::new(-1.0, 1.5, 0.5),
            Vec3::new(2.0, 1.5, 0.5),
            Vec3::new(2.0, 1.5, 0.5),
        ];
        assert!(!triangle_box_overlap(&past, lo, hi));
    }

    #[test]
    fn segments() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        // An end resting on a face from outside.
        assert!(segment_box_overlap(
            dv(1.0, 0.3, 0.3),
            dv(3.0, 0.7, 0.1),
            lo,
            hi
        ));
        assert!(!segment_box_overlap(
            dv(1.0 + 1e-15, 0.3, 0.3),
            dv(3.0, 0.7, 0.1),
            lo,
            hi
        ));
        // Along a box edge, and parallel just outside it.
        assert!(segment_box_overlap(
            dv(-1.0, 1.0, 1.0),
            dv(2.0, 1.0, 1.0),
            lo,
            hi
        ));
        assert!(!segment_box_overlap(
            dv(-1.0, 1.0, 1.0 + 1e-15),
            dv(2.0, 1.0, 1.0 + 1e-15),
            lo,
            hi
        ));
        // Through the box, no end inside; past a corner.
        assert!(segment_box_overlap(
            dv(-1.0, -1.0, -1.0),
            dv(2.0, 2.0, 2.0),
            lo,
            hi
        ));
        assert!(segment_box_overlap(
            dv(2.0, 0.0, 0.5),
            dv(0.0, 2.0, 0.5),
            lo,
            hi
        ));
        assert!(!segment_box_overlap(
            dv(2.1, 0.0, 0.5),
            dv(0.0, 2.1, 0.5),
            lo,
            hi
        ));
        // Stopping short of the box, and a point.
        assert!(!segment_box_overlap(
            dv(-2.0, 0.5, 0.5),
            dv(-0.5, 0.5, 0.5),
            lo,
            hi
        ));
        assert!(segment_box_overlap(
            dv(0.5, 0.5, 0.5),
            dv(0.5, 0.5, 0.5),
            lo,
            hi
        ));
        assert!(!segment_box_overlap(
            dv(1.5, 0.5, 0.5),
            dv(1.5, 0.5, 0.5),
            lo,
            hi
        ));
    }

    #[test]
    fn planes() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        assert!(plane_box_overlap(DVec3::X, 1.0, lo, hi));
        assert!(plane_box_overlap(DVec3::X, 0.0, lo, hi));
        assert!(!plane_box_overlap(DVec3::X, 1.0 + 1e-15, lo, hi));
        assert!(plane_box_overlap(DVec3::ONE, 3.0, lo, hi));
        assert!(!plane_box_overlap(DVec3::ONE, 3.0 + 1e-12, lo, hi));
        assert!(plane_box_overlap(-DVec3::ONE, -1.5, lo, hi));
        // A zero normal is every point (d = 0) or none.
        assert!(plane_box_overlap(DVec3::ZERO, 0.0, lo, hi));
        assert!(!plane_box_overlap(DVec3::ZERO, 1.0, lo, hi));
    }

    #[test]
    fn section_points() {
        let (lo, hi) = (DVec3::ZERO, DVec3::ONE);
        // A face plane: the face centre.
        assert_eq!(
            plane_box_section_point(DVec3::X, 1.0, lo, hi),
            Some(dv(1.0, 0.5, 0.5))
        );
        assert_eq!(
            plane_box_section_point(DVec3::Z, 0.0, lo, hi),
            Some(dv(0.5, 0.5, 0.0))
        );
        // Through three corners: the centre of the triangle they span.
        let p = plane_box_section_point(DVec3::ONE, 1.0, lo, hi).expect("section");
        assert!((p - DVec3::splat(1.0 / 3.0)).length() < 1e-15, "{p}");
        // Through two opposite edges (x = y): the box centre.
        let p = plane_box_section_point(dv(1.0, -1.0, 0.0), 0.0, lo, hi).expect("section");
        assert!((p - DVec3::splat(0.5)).length() < 1e-15, "{p}");
        // Only touching a corner: that corner.
        assert_eq!(
            plane_box_section_point(DVec3::ONE, 3.0, lo, hi),
            Some(DVec3::ONE)
        );
        assert_eq!(
            plane_box_section_point(DVec3::ONE, 3.0 + 1e-12, lo, hi),
            None
        );
        // A hexagonal section through the centre: the centre.
        let p = plane_box_section_point(DVec3::ONE, 1.5, lo, hi).expect("section");
        assert!((p - DVec3::splat(0.5)).length() < 1e-15, "{p}");
        // Cutting off a corner: strictly inside, on the plane.
        let n = dv(1.0, 2.0, 4.0);
        let p = plane_box_section_point(n, 0.5, lo, hi).expect("section");
        assert!(
            p.cmpgt(lo).all() && p.cmplt(hi).all() && (n.dot(p) - 0.5).abs() < 1e-15,
            "{p}"
        );
        assert_eq!(
            plane_box_section_point(DVec3::ZERO, 0.0, lo, hi),
            Some(DVec3::splat(0.5))
        );
        assert_eq!(plane_box_section_point(DVec3::ZERO, 1.0, lo, hi), None);
    }
}
