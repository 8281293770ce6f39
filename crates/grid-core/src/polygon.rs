//! Planar polygons, convex or concave, tested against a ray as in Cleary &
//! Wyvill's section "Intersection calculations": the ray meets the polygon's
//! plane once (the caller caches that [`PlaneHit`] under the ray's
//! signature), and in each voxel the hit point is checked only against the
//! polygon edges that cross that voxel. A voxel lying wholly inside the
//! polygon needs no edge test at all.
//!
//! How a voxel's check is made exact: for each (polygon, voxel) pair the grid
//! keeps a [`CellRecord`]: a reference point R of the plane inside the voxel,
//! whether R is inside the whole polygon, and the edges touching the voxel.
//! The plane ∩ voxel section is convex, so the segment from R to a hit point P
//! in the same section stays in the voxel and can only cross edges that touch
//! it; P is inside iff R is, flipped once per crossing.
//!
//! Invariants:
//! - All inside tests work in 2D, on the plane projected along its dominant
//!   normal axis. The polygon that is tested is that 2D loop lifted back onto
//!   the Newell plane (its vertices moved along the dropped axis by at most the
//!   planarity tolerance), so the 2D and 3D views agree exactly.
//! - Inside means the even-odd (crossing-number) rule, so self-touching loops
//!   still give a definite answer.
//! - Degenerate positions (a point on an edge, a segment through a vertex, a
//!   horizontal edge at the point's height) are resolved by one symbolic
//!   perturbation: every query point is treated as moved by (δ, ε) with
//!   0 < δ ≪ ε infinitesimal. The full test and the cell test see the same
//!   perturbed world, so they agree even there whenever the f64 orientation
//!   signs are exact (always so for small integer or dyadic coordinates).

use alloc::vec::Vec;
use glam::{DVec2, DVec3, Vec3};

use crate::error::GridError;
use crate::overlap::{plane_box_overlap, plane_box_section_point, segment_box_overlap};

/// Largest allowed distance of a vertex from the Newell plane, relative to the
/// polygon's size (its bounding-box diagonal). Modelling tools and exporters
/// write quads that are planar only to a few digits; 1e-4 accepts those, while
/// a larger bend would make the tested polygon (the one lifted onto the plane)
/// visibly differ from the one given.
pub(crate) const PLANARITY_TOLERANCE: f64 = 1e-4;

/// Slack for f32 rounding, relative to the largest coordinate magnitude
/// involved. Vertices (and hit points) are f32, so a polygon far from the
/// origin is planar, or a point is inside a voxel, only up to a few ulps of
/// its coordinates; 16 ulps leaves room for rounding in the producer too.
const F32_ROUNDING_SLACK: f64 = 16.0 * f32::EPSILON as f64;

/// A polygon whose thickness (twice its area over its size) is at most this
/// many times its largest coordinate magnitude has no reliable plane: its
/// width is lost in f32 rounding of its coordinates.
const DEGENERATE_THICKNESS: f64 = 16.0 * f32::EPSILON as f64;

/// Edges are listed for a voxel when they touch the voxel grown by this
/// fraction of its largest side (plus [`F32_ROUNDING_SLACK`] of its
/// coordinates). Listing an extra edge is always safe (it just isn't crossed),
/// but missing one breaks the parity, so the margin absorbs the rounding of R
/// and P to f32 and hit points found a hair outside the voxel.
const EDGE_LIST_MARGIN: f64 = 1e-4;

/// Smallest distance, relative to the voxel's largest side, wanted between
/// the reference point and the line of any listed edge. Nearer than that, the
/// f64 orientation sign for R could be wrong when coordinates are large, so R
/// is nudged.
const REFERENCE_CLEARANCE: f64 = 1e-6;

/// How far R moves from the section point towards a section vertex when it
/// has to be nudged. All of them stay well inside the convex section.
const NUDGE_FRACTIONS: [f64; 3] = [0.25, 0.5, 0.125];

/// A planar polygon, convex or concave, as a closed loop of vertices.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// The vertices as given.
    vertices: Vec<Vec3>,
    /// Unit normal by Newell's method, computed in f64.
    normal: DVec3,
    /// Plane offset: the plane is `normal · x = d`.
    d: f64,
    /// The axis dropped for the 2D frame: that of the largest `|normal|` component.
    axis: usize,
    /// The two kept axes, `(axis + 1) % 3` and `(axis + 2) % 3`, as (u, v).
    kept: [usize; 2],
    /// Vertices in the 2D frame (exact copies of f32 coordinates).
    flat: Vec<DVec2>,
    /// Vertices lifted from the 2D frame onto the plane: the polygon whose
    /// edges are tested against voxel boxes.
    lifted: Vec<DVec3>,
}

/// Result of the once-per-ray plane intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PlaneHit {
    /// Ray parameter of the hit.
    pub(crate) t: f32,
    /// The hit point in the polygon's 2D frame.
    pub(crate) p: [f32; 2],
}

/// What the grid stores for one (polygon, voxel) pair.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CellRecord {
    /// A point of the plane inside the voxel, in the polygon's 2D frame.
    pub(crate) reference: [f32; 2],
    /// Whether `reference` is inside the whole polygon.
    pub(crate) reference_inside: bool,
    /// The polygon edges touching the voxel (edge `i` runs from vertex `i`
    /// to vertex `i + 1`, wrapping), in increasing order.
    pub(crate) edges: Vec<u32>,
}

impl Polygon {
    /// Checks: at least 3 vertices ([`GridError::TooFewVertices`]), all
    /// finite ([`GridError::NonFiniteVertex`]), non-zero area
    /// ([`GridError::DegeneratePolygon`]), planar: every vertex within
    /// `PLANARITY_TOLERANCE` (1e-4) of the polygon's size (plus f32 rounding of its
    /// coordinates) from the Newell plane ([`GridError::NonPlanarPolygon`]).
    /// More than `u32::MAX` vertices is [`GridError::TooLarge`].
    ///
    /// `index` is only used in the error.
    pub fn new(index: usize, vertices: Vec<Vec3>) -> Result<Polygon, GridError> {
        let count = vertices.len();
        if count < 3 {
            return Err(GridError::TooFewVertices {
                polygon: index,
                count,
            });
        }
        if u32::try_from(count).is_err() {
            return Err(GridError::TooLarge {
                what: "polygon vertices",
                count: count as u64,
            });
        }
        if let Some(bad) = vertices.iter().find(|v| !v.is_finite()) {
            return Err(GridError::NonFiniteVertex {
                primitive: index,
                vertex: bad.to_array(),
            });
        }

        let points: Vec<DVec3> = vertices.iter().map(|v| v.as_dvec3()).collect();
        let centroid = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / count as f64;
        let (lo, hi) = points.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let size = (hi - lo).length();
        let scale = lo.abs().max(hi.abs()).max_element();

        // Newell's vector area, taken about the centroid so that a polygon far
        // from the origin does not lose its area to cancellation.
        let mut newell = DVec3::ZERO;
        for (i, &p) in points.iter().enumerate() {
            let q = points[if i + 1 == count { 0 } else { i + 1 }];
            newell += (p - centroid).cross(q - centroid);
        }
        let twice_area = newell.length();
        // `twice_area / size` bounds the polygon's thickness from below.
        if twice_area <= DEGENERATE_THICKNESS * scale * size {
            return Err(GridError::DegeneratePolygon { polygon: index });
        }
        let normal = newell / twice_area;
        let d = normal.dot(centroid);

        let deviation = points
            .iter()
            .map(|&p| (normal.dot(p) - d).abs())
            .fold(0.0, f64::max);
        if deviation > PLANARITY_TOLERANCE * size + F32_ROUNDING_SLACK * scale {
            return Err(GridError::NonPlanarPolygon {
                polygon: index,
                deviation: (deviation / size) as f32,
            });
        }

        let magnitude = normal.abs();
        let axis = if magnitude.x >= magnitude.y && magnitude.x >= magnitude.z {
            0
        } else if magnitude.y >= magnitude.z {
            1
        } else {
            2
        };
        let kept = [(axis + 1) % 3, (axis + 2) % 3];
        let flat: Vec<DVec2> = points
            .iter()
            .map(|p| DVec2::new(p[kept[0]], p[kept[1]]))
            .collect();
        let mut polygon = Polygon {
            vertices,
            normal,
            d,
            axis,
            kept,
            flat,
            lifted: Vec::new(),
        };
        polygon.lifted = polygon.flat.iter().map(|&q| polygon.lift(q)).collect();
        Ok(polygon)
    }

    /// The vertices as given.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The unit normal (Newell's method; its sign follows the vertex order
    /// by the right-hand rule).
    pub fn normal(&self) -> Vec3 {
        self.normal.as_vec3()
    }

    /// The polygon's box as the grid sees it: its vertices and their
    /// projections onto its plane (the lifted polygon whose edges are tested
    /// against voxels), rounded outwards to f32. Builders pick candidate
    /// voxels from this box.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = DVec3::INFINITY;
        let mut hi = DVec3::NEG_INFINITY;
        for p in self
            .lifted
            .iter()
            .copied()
            .chain(self.vertices.iter().map(|v| v.as_dvec3()))
        {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let down = |x: f64| (x as f32).next_down();
        let up = |x: f64| (x as f32).next_up();
        (
            Vec3::new(down(lo.x), down(lo.y), down(lo.z)),
            Vec3::new(up(hi.x), up(hi.y), up(hi.z)),
        )
    }

    /// Does the polygon touch the closed box `[box_min, box_max]`? The exact
    /// test a builder uses to decide which voxels list the polygon: the
    /// plane touches the box and an edge touches it or the box's section of
    /// the plane lies inside the polygon.
    pub fn overlaps_box(&self, box_min: DVec3, box_max: DVec3) -> bool {
        self.cell_record(box_min, box_max).is_some()
    }

    /// The whole-polygon ray test, every edge included: the ray parameter of
    /// the hit, if any. The grid does not use it — it tests only the edges
    /// crossing the voxel the plane point lies in — but it is the reference
    /// that test is checked against, and a polygon test on its own.
    pub fn intersect(&self, ray: &crate::Ray) -> Option<f32> {
        let hit = self.plane_hit(ray.origin(), ray.direction(), ray.tmin(), ray.tmax())?;
        self.contains(hit.p).then_some(hit.t)
    }

    /// Number of edges (= vertices).
    pub(crate) fn edge_count(&self) -> usize {
        self.vertices.len()
    }

    /// Bytes this polygon occupies, itself and its vertex arrays (for the
    /// grid's memory report).
    pub(crate) fn memory_bytes(&self) -> usize {
        use core::mem::size_of;
        size_of::<Self>()
            + self.vertices.capacity() * size_of::<Vec3>()
            + self.flat.capacity() * size_of::<DVec2>()
            + self.lifted.capacity() * size_of::<DVec3>()
    }

    /// Ray/plane intersection: Some when the direction is not parallel to the
    /// plane and `tmin <= t <= tmax`. `p` is the hit point projected to the
    /// polygon's 2D frame.
    pub(crate) fn plane_hit(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmin: f32,
        tmax: f32,
    ) -> Option<PlaneHit> {
        let origin = origin.as_dvec3();
        let dir = dir.as_dvec3();
        let denom = self.normal.dot(dir);
        if denom == 0.0 {
            return None;
        }
        let t = (self.d - self.normal.dot(origin)) / denom;
        // A NaN t fails the range check. Rounding to f32 cannot leave the interval,
        // since its ends are f32 and rounding is monotone.
        if !(f64::from(tmin)..=f64::from(tmax)).contains(&t) {
            return None;
        }
        let hit = self.project(origin + dir * t);
        Some(PlaneHit {
            t: t as f32,
            p: to_f32(hit),
        })
    }

    /// The cell record for the closed box, or None when the polygon does not
    /// overlap it. The polygon overlaps the box iff the plane touches the box
    /// and (some edge touches the box, or the section's reference point is
    /// inside the polygon).
    ///
    /// The edge list is taken against the box grown by [`EDGE_LIST_MARGIN`],
    /// so [`Polygon::contains_in_cell`] stays exact for hit points rounded a
    /// little outside the voxel. Edges of zero length in the 2D frame are left
    /// out: no segment can cross them.
    pub(crate) fn cell_record(&self, box_min: DVec3, box_max: DVec3) -> Option<CellRecord> {
        if !plane_box_overlap(self.normal, self.d, box_min, box_max) {
            return None;
        }
        let start = self.project(plane_box_section_point(
            self.normal,
            self.d,
            box_min,
            box_max,
        )?);

        let extent = (box_max - box_min).max_element();
        let magnitude = box_min.abs().max(box_max.abs()).max_element();
        let margin = EDGE_LIST_MARGIN * extent + F32_ROUNDING_SLACK * magnitude;
        let (grown_min, grown_max) = (box_min - margin, box_max + margin);

        let mut edges = Vec::new();
        let mut touches = false;
        for i in 0..self.edge_count() {
            let j = self.next(i);
            if self.flat[i] == self.flat[j] {
                continue;
            }
            let (a, b) = (self.lifted[i], self.lifted[j]);
            if segment_box_overlap(a, b, grown_min, grown_max) {
                // `new` checked that the vertex count fits in u32.
                edges.push(i as u32);
                touches = touches || segment_box_overlap(a, b, box_min, box_max);
            }
        }

        let reference = self.choose_reference(start, &edges, box_min, box_max, extent);
        let reference_inside = self.contains(reference);
        // With no edge in the box the whole section is on one side of the
        // boundary, the side R is on.
        if !touches && !reference_inside {
            return None;
        }
        Some(CellRecord {
            reference,
            reference_inside,
            edges,
        })
    }

    /// Inside test of a plane-hit point using only a cell record's edges.
    /// Returns (inside, number of edge tests performed).
    ///
    /// P is inside iff `reference_inside` XOR the segment R→P crosses an odd
    /// number of the listed edges. This equals [`Polygon::contains`] for any P
    /// in the section of the record's voxel (grown by the listing margin).
    pub(crate) fn contains_in_cell(
        &self,
        reference: [f32; 2],
        reference_inside: bool,
        edges: &[u32],
        p: [f32; 2],
    ) -> (bool, u32) {
        let r = to_f64(reference);
        let p = to_f64(p);
        let mut inside = reference_inside;
        let mut tests = 0;
        for &edge in edges {
            tests += 1;
            let ends = self.edge(edge as usize);
            debug_assert!(ends.is_some(), "edge {edge} out of range");
            if ends.is_some_and(|(a, b)| segment_crosses_edge(r, p, a, b)) {
                inside = !inside;
            }
        }
        (inside, tests)
    }

    /// Full crossing-number test over all edges (the reference the cell test
    /// is checked against). Casts a ray from P in the +u direction; a vertex
    /// at P's height counts as above it (P moved up by ε), so a ray through a
    /// vertex is counted once.
    pub(crate) fn contains(&self, p: [f32; 2]) -> bool {
        let p = to_f64(p);
        let mut inside = false;
        for i in 0..self.edge_count() {
            let (a, b) = (self.flat[i], self.flat[self.next(i)]);
            let a_above = a.y > p.y;
            if a_above != (b.y > p.y) {
                // For an upward edge the crossing is right of P iff P is left
                // of the edge; for a downward one, iff P is right of it.
                if (side_of_edge(a, b, p) > 0.0) != a_above {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Index of the vertex after `i`.
    fn next(&self, i: usize) -> usize {
        if i + 1 == self.flat.len() { 0 } else { i + 1 }
    }

    /// Endpoints of edge `i` in the 2D frame.
    fn edge(&self, i: usize) -> Option<(DVec2, DVec2)> {
        let a = *self.flat.get(i)?;
        Some((a, self.flat[self.next(i)]))
    }

    /// A 3D point in the polygon's 2D frame.
    fn project(&self, p: DVec3) -> DVec2 {
        DVec2::new(p[self.kept[0]], p[self.kept[1]])
    }

    /// The point of the plane over a 2D frame point. The dropped axis has
    /// `|normal| >= 1/sqrt(3)`, so this is well conditioned.
    fn lift(&self, q: DVec2) -> DVec3 {
        let [u, v] = self.kept;
        let mut p = DVec3::ZERO;
        p[u] = q.x;
        p[v] = q.y;
        p[self.axis] =
            (self.d - self.normal[u] * q.x - self.normal[v] * q.y) / self.normal[self.axis];
        p
    }

    /// Distance from `q` to the nearest line through a listed edge.
    fn clearance(&self, q: [f32; 2], edges: &[u32]) -> f64 {
        let q = to_f64(q);
        edges
            .iter()
            .filter_map(|&e| self.edge(e as usize))
            .map(|(a, b)| ((b - a).perp_dot(q - a) / (b - a).length()).abs())
            .fold(f64::INFINITY, f64::min)
    }

    /// The reference point R, rounded to f32 as the grid stores it.
    ///
    /// R starts at the section point from `overlap` (the mean of the section
    /// vertices). If, once rounded, it lies within [`REFERENCE_CLEARANCE`] of
    /// a listed edge's line (typical for axis-aligned scenes, where voxel
    /// centres fall on polygon edges), it is moved a fraction
    /// ([`NUDGE_FRACTIONS`]) of the way towards each section vertex in turn;
    /// the first candidate that is clear wins, else the clearest one. Every
    /// candidate is a convex combination of section points, so R stays in the
    /// section.
    fn choose_reference(
        &self,
        start: DVec2,
        edges: &[u32],
        box_min: DVec3,
        box_max: DVec3,
        extent: f64,
    ) -> [f32; 2] {
        let needed = REFERENCE_CLEARANCE * extent;
        let mut best = to_f32(start);
        let mut best_clearance = self.clearance(best, edges);
        if best_clearance >= needed {
            return best;
        }
        let corners = self.section_vertices(box_min, box_max);
        for fraction in NUDGE_FRACTIONS {
            for &corner in &corners {
                let candidate = to_f32(start + (corner - start) * fraction);
                let clearance = self.clearance(candidate, edges);
                if clearance >= needed {
                    return candidate;
                }
                if clearance > best_clearance {
                    best = candidate;
                    best_clearance = clearance;
                }
            }
        }
        best
    }

    /// Vertices of the plane ∩ box section in the 2D frame (unordered, maybe
    /// repeated): box corners on the plane and box edges crossing it.
    fn section_vertices(&self, box_min: DVec3, box_max: DVec3) -> Vec<DVec2> {
        let corner = |m: usize| {
            DVec3::new(
                if m & 1 == 0 { box_min.x } else { box_max.x },
                if m & 2 == 0 { box_min.y } else { box_max.y },
                if m & 4 == 0 { box_min.z } else { box_max.z },
            )
        };
        let height = |p: DVec3| self.normal.dot(p) - self.d;
        let mut out = Vec::new();
        for m in 0..8 {
            let a = corner(m);
            let ha = height(a);
            if ha == 0.0 {
                out.push(self.project(a));
            }
            for bit in [1, 2, 4] {
                if m & bit == 0 {
                    let b = corner(m | bit);
                    let hb = height(b);
                    if (ha < 0.0 && hb > 0.0) || (ha > 0.0 && hb < 0.0) {
                        out.push(self.project(a + (b - a) * (ha / (ha - hb))));
                    }
                }
            }
        }
        out
    }
}

fn to_f64(p: [f32; 2]) -> DVec2 {
    DVec2::new(f64::from(p[0]), f64::from(p[1]))
}

fn to_f32(p: DVec2) -> [f32; 2] {
    [p.x as f32, p.y as f32]
}

/// A value whose sign says on which side of the line a→b the point p lies
/// (positive: left), with p moved by (δ, ε), 0 < δ ≪ ε. Zero only when a = b.
fn side_of_edge(a: DVec2, b: DVec2, p: DVec2) -> f64 {
    let e = b - a;
    let orient = e.x * (p.y - a.y) - e.y * (p.x - a.x);
    if orient != 0.0 {
        orient
    } else if e.x != 0.0 {
        // The ε term: +ε·e.x.
        e.x
    } else {
        // The δ term: −δ·e.y.
        -e.y
    }
}

/// A value whose sign says on which side of the segment r→p the vertex `a`
/// lies (positive: left), with r and p both moved by (δ, ε). Zero only when
/// r = p.
fn side_of_segment(r: DVec2, p: DVec2, a: DVec2) -> f64 {
    let s = p - r;
    let orient = s.x * (a.y - r.y) - s.y * (a.x - r.x);
    if orient != 0.0 {
        orient
    } else if s.x != 0.0 {
        // The ε term: −ε·s.x.
        -s.x
    } else {
        // The δ term: +δ·s.y.
        s.y
    }
}

fn opposite(x: f64, y: f64) -> bool {
    (x > 0.0 && y < 0.0) || (x < 0.0 && y > 0.0)
}

/// Whether the perturbed segment r→p properly crosses the edge a→b. In the
/// perturbed world nothing touches: no vertex is on the segment's line and
/// neither end is on the edge's line, so each crossing is counted once.
fn segment_crosses_edge(r: DVec2, p: DVec2, a: DVec2, b: DVec2) -> bool {
    opposite(side_of_edge(a, b, r), side_of_edge(a, b, p))
        && opposite(side_of_segment(r, p, a), side_of_segment(r, p, b))
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use alloc::vec;
    use core::f64::consts::TAU;
    use proptest::prelude::*;

    // ----- geometry helpers, independent of the code under test -----

    /// An orthonormal in-plane frame for a unit normal.
    fn frame(n: DVec3) -> (DVec3, DVec3) {
        let helper = if n.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
        let e1 = n.cross(helper).normalize();
        (e1, n.cross(e1))
    }

    /// Places a 2D shape in 3D: `origin + scale * (x e1 + y e2)`, turned by `spin`.
    fn embed(shape: &[[f64; 2]], origin: DVec3, normal: DVec3, spin: f64, scale: f64) -> Vec<Vec3> {
        let (e1, e2) = frame(normal);
        let (s, c) = (libm::sin(spin), libm::cos(spin));
        shape
            .iter()
            .map(|&[x, y]| {
                let (x, y) = (c * x - s * y, s * x + c * y);
                (origin + (e1 * x + e2 * y) * scale).as_vec3()
            })
            .collect()
    }

    fn regular(k: usize, phase: f64) -> Vec<[f64; 2]> {
        (0..k)
            .map(|i| {
                let a = phase + TAU * i as f64 / k as f64;
                [libm::cos(a), libm::sin(a)]
            })
            .collect()
    }

    /// Star-shaped about the origin, concave when the radii vary.
    fn star(radii: &[f64]) -> Vec<[f64; 2]> {
        let k = radii.len();
        radii
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                let a = TAU * i as f64 / k as f64;
                [r * libm::cos(a), r * libm::sin(a)]
            })
            .collect()
    }

    /// An L in [-1, 1]² with arms of thickness `t`.
    fn l_shape(t: f64) -> Vec<[f64; 2]> {
        let k = -1.0 + 2.0 * t;
        vec![
            [-1.0, -1.0],
            [1.0, -1.0],
            [1.0, k],
            [k, k],
            [k, 1.0],
            [-1.0, 1.0],
        ]
    }

    /// A comb in [-1, 1]²: a base of height `depth` with `teeth` teeth upwards.
    fn comb(teeth: usize, depth: f64) -> Vec<[f64; 2]> {
        let w = 2.0 / (2 * teeth - 1) as f64;
        let base = -1.0 + depth;
        let mut out = vec![[-1.0, -1.0], [1.0, -1.0]];
        for j in (0..teeth).rev() {
            let left = -1.0 + 2.0 * j as f64 * w;
            out.push([left + w, 1.0]);
            out.push([left, 1.0]);
            if j > 0 {
                out.push([left, base]);
                out.push([left - w, base]);
            }
        }
        out
    }

    /// Even-odd inside test by winding angle (for simple loops the winding
    /// number is 0 or ±1).
    fn winding_inside(loop2: &[DVec2], p: DVec2) -> bool {
        let n = loop2.len();
        let total: f64 = (0..n)
            .map(|i| {
                let (a, b) = (loop2[i] - p, loop2[(i + 1) % n] - p);
                libm::atan2(a.perp_dot(b), a.dot(b))
            })
            .sum();
        (total / TAU).abs() > 0.5
    }

    fn point_segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
        let e = b - a;
        let t = ((p - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        (a + e * t - p).length()
    }

    fn boundary_distance(loop2: &[DVec2], p: DVec2) -> f64 {
        let n = loop2.len();
        (0..n)
            .map(|i| point_segment_distance(p, loop2[i], loop2[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }

    /// The plane ∩ box section as a convex 3D loop: a big square of the plane
    /// clipped by the box's six half-spaces (Sutherland–Hodgman).
    fn clip_section(normal: DVec3, d: f64, bmin: DVec3, bmax: DVec3) -> Vec<DVec3> {
        let (e1, e2) = frame(normal);
        let c = (bmin + bmax) * 0.5;
        let c0 = c - normal * (normal.dot(c) - d);
        let big = 4.0 * (bmax - bmin).length();
        let mut poly = vec![
            c0 + (e1 + e2) * big,
            c0 + (e2 - e1) * big,
            c0 - (e1 + e2) * big,
            c0 + (e1 - e2) * big,
        ];
        for axis in 0..3 {
            for (bound, sign) in [(bmin[axis], 1.0), (bmax[axis], -1.0)] {
                let f = |p: DVec3| sign * (p[axis] - bound);
                let mut out = Vec::new();
                for i in 0..poly.len() {
                    let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
                    let (fa, fb) = (f(a), f(b));
                    if fa >= 0.0 {
                        out.push(a);
                    }
                    if (fa >= 0.0) != (fb >= 0.0) {
                        out.push(a + (b - a) * (fa / (fa - fb)));
                    }
                }
                poly = out;
            }
        }
        poly
    }

    fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
        (b - a).perp_dot(c - a)
    }

    fn segments_meet(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
        orient(a, b, c) * orient(a, b, d) <= 0.0 && orient(c, d, a) * orient(c, d, b) <= 0.0
    }

    fn convex_contains(section: &[DVec2], p: DVec2) -> bool {
        let n = section.len();
        let signs: Vec<f64> = (0..n)
            .map(|i| orient(section[i], section[(i + 1) % n], p))
            .collect();
        signs.iter().all(|&s| s >= 0.0) || signs.iter().all(|&s| s <= 0.0)
    }

    /// Whether a closed polygon and a convex closed region meet (both 2D).
    fn regions_meet(section: &[DVec2], loop2: &[DVec2]) -> bool {
        let (n, m) = (section.len(), loop2.len());
        for i in 0..n {
            for j in 0..m {
                if segments_meet(
                    section[i],
                    section[(i + 1) % n],
                    loop2[j],
                    loop2[(j + 1) % m],
                ) {
                    return true;
                }
            }
        }
        convex_contains(section, loop2[0]) || winding_inside(loop2, section[0])
    }

    fn section_2d(poly: &Polygon, bmin: DVec3, bmax: DVec3) -> Vec<DVec2> {
        clip_section(poly.normal, poly.d, bmin, bmax)
            .into_iter()
            .map(|p| poly.project(p))
            .collect()
    }

    fn unit(v: DVec3) -> DVec3 {
        v.normalize()
    }

    // ----- strategies -----

    fn normal_strategy() -> impl Strategy<Value = DVec3> {
        let special = prop::sample::select(vec![
            DVec3::X,
            -DVec3::X,
            DVec3::Y,
            -DVec3::Y,
            DVec3::Z,
            -DVec3::Z,
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(-1.0, 0.0, 1.0),
            DVec3::new(0.0, -1.0, -1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(-1.0, -1.0, 1.0),
            DVec3::new(-1.0, -1.0, -1.0),
        ])
        .prop_map(unit);
        let random = (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0)
            .prop_filter("normal too short", |&(x, y, z)| {
                x * x + y * y + z * z > 0.01
            })
            .prop_map(|(x, y, z)| unit(DVec3::new(x, y, z)));
        prop_oneof![1 => special, 2 => random]
    }

    fn shape_strategy() -> impl Strategy<Value = Vec<[f64; 2]>> {
        prop_oneof![
            (3usize..12, 0.0..TAU).prop_map(|(k, phase)| regular(k, phase)),
            prop::collection::vec(0.15f64..1.0, 5..16).prop_map(|r| star(&r)),
            (0.1f64..0.9).prop_map(l_shape),
            (2usize..7, 0.1f64..0.8).prop_map(|(t, d)| comb(t, d)),
        ]
    }

    /// (vertices, polygon origin, scale).
    fn polygon_strategy() -> impl Strategy<Value = (Vec<Vec3>, DVec3, f64)> {
        (
            shape_strategy(),
            normal_strategy(),
            (-50.0f64..50.0, -50.0f64..50.0, -50.0f64..50.0),
            0.0..TAU,
            -1.0f64..2.0,
        )
            .prop_map(|(shape, normal, (x, y, z), spin, log_scale)| {
                let origin = DVec3::new(x, y, z);
                let scale = libm::pow(10.0, log_scale);
                (embed(&shape, origin, normal, spin, scale), origin, scale)
            })
    }

    /// A box with half sides `10^log_half` polygon scales, centred `at.0`,
    /// `at.1` scales from the polygon origin in the plane and `at.2` times the
    /// box's own half-thickness along the normal off it (so |at.2| <= 1 means
    /// the plane crosses the box).
    fn box_near(
        poly: &Polygon,
        origin: DVec3,
        scale: f64,
        at: (f64, f64, f64),
        log_half: (f64, f64, f64),
    ) -> (DVec3, DVec3) {
        let (e1, e2) = frame(poly.normal);
        let half = DVec3::new(
            libm::pow(10.0, log_half.0),
            libm::pow(10.0, log_half.1),
            libm::pow(10.0, log_half.2),
        ) * scale;
        let thickness = half.dot(poly.normal.abs());
        let center = origin + (e1 * at.0 + e2 * at.1) * scale + poly.normal * (at.2 * thickness);
        (center - half, center + half)
    }

    fn log_half_strategy() -> impl Strategy<Value = (f64, f64, f64)> {
        (-2.3f64..0.2, -2.3f64..0.2, -2.3f64..0.2)
    }

    /// Points of a convex section by random convex weights (some skewed
    /// towards one vertex so that corners and sides get sampled).
    fn sample_points(section: &[DVec3], weights: &[Vec<f64>]) -> Vec<DVec3> {
        weights
            .iter()
            .map(|w| {
                let mut sum = DVec3::ZERO;
                let mut total = 0.0;
                for (i, &s) in section.iter().enumerate() {
                    let wi = w[i % w.len()];
                    let wi = if w[0] > 0.5 { wi * wi * wi * wi } else { wi };
                    sum += s * wi;
                    total += wi;
                }
                if total > 0.0 { sum / total } else { section[0] }
            })
            .collect()
    }

    fn weights_strategy() -> impl Strategy<Value = Vec<Vec<f64>>> {
        prop::collection::vec(prop::collection::vec(0.0f64..1.0, 7), 24)
    }

    fn in_plane_xy(vertices: &[[f64; 2]]) -> Polygon {
        let v = vertices
            .iter()
            .map(|&[x, y]| Vec3::new(x as f32, y as f32, 0.0))
            .collect();
        Polygon::new(0, v).expect("valid test polygon")
    }

    // ----- properties -----

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// The cell test agrees with the full test (and the full test with a
        /// winding-angle reference) for points of the box section away from
        /// edges; R lies in the section; every edge crossing the section is
        /// listed.
        #[test]
        fn cell_test_agrees_with_full_test(
            (vertices, origin, scale) in polygon_strategy(),
            at in (-1.2f64..1.2, -1.2f64..1.2, -1.0f64..1.0),
            log_half in log_half_strategy(),
            weights in weights_strategy(),
        ) {
            let poly = Polygon::new(0, vertices).expect("generated polygons are valid");
            let (bmin, bmax) = box_near(&poly, origin, scale, at, log_half);
            let Some(record) = poly.cell_record(bmin, bmax) else {
                return Ok(());
            };
            let extent = (bmax - bmin).max_element();

            // R is (up to f32 rounding) in the box.
            let r3 = poly.lift(to_f64(record.reference));
            let slack = 1e-9 * extent + 4.0 * f64::from(f32::EPSILON) * bmin.abs().max(bmax.abs()).max_element();
            prop_assert!((r3 - bmin).min_element() >= -slack && (bmax - r3).min_element() >= -slack,
                "reference {r3:?} outside box {bmin:?}..{bmax:?}");
            prop_assert_eq!(record.reference_inside, poly.contains(record.reference));

            // Every edge that clearly crosses the (slightly shrunk) section is listed.
            let tau = 1e-6 * extent;
            let inner = section_2d(&poly, bmin + tau, bmax - tau);
            if inner.len() >= 3 {
                for e in 0..poly.edge_count() {
                    let (a, b) = poly.edge(e).expect("in range");
                    let n = inner.len();
                    let crosses = (0..n).any(|i| segments_meet(inner[i], inner[(i + 1) % n], a, b))
                        || convex_contains(&inner, a);
                    if crosses {
                        prop_assert!(record.edges.contains(&(e as u32)), "edge {e} crosses the box but is not listed");
                    }
                }
            }

            let section = clip_section(poly.normal, poly.d, bmin, bmax);
            if section.len() < 3 {
                return Ok(());
            }
            let away = 1e-6 * scale;
            for p3 in sample_points(&section, &weights) {
                let p = to_f32(poly.project(p3));
                if boundary_distance(&poly.flat, to_f64(p)) < away {
                    continue;
                }
                let full = poly.contains(p);
                prop_assert_eq!(full, winding_inside(&poly.flat, to_f64(p)), "contains disagrees with winding at {:?}", p);
                let (cell, tests) = poly.contains_in_cell(record.reference, record.reference_inside, &record.edges, p);
                prop_assert_eq!(cell, full, "cell test wrong at {:?}, record {:?}", p, record);
                prop_assert_eq!(tests as usize, record.edges.len());
            }
        }

        /// `cell_record` is None exactly when the polygon misses the box,
        /// judged by clipping the plane with the box and intersecting in 2D;
        /// cases within a hair of touching are not judged.
        #[test]
        fn cell_record_none_iff_no_overlap(
            (vertices, origin, scale) in polygon_strategy(),
            at in (-1.5f64..1.5, -1.5f64..1.5, -1.3f64..1.3),
            log_half in log_half_strategy(),
        ) {
            let poly = Polygon::new(0, vertices).expect("generated polygons are valid");
            let (bmin, bmax) = box_near(&poly, origin, scale, at, log_half);
            let tau = 1e-5 * (bmax - bmin).max_element();
            let inner = section_2d(&poly, bmin + tau, bmax - tau);
            let outer = section_2d(&poly, bmin - tau, bmax + tau);
            let surely = inner.len() >= 3 && regions_meet(&inner, &poly.flat);
            let maybe = !outer.is_empty() && (outer.len() < 3 || regions_meet(&outer, &poly.flat));
            let record = poly.cell_record(bmin, bmax);
            if surely {
                prop_assert!(record.is_some(), "overlapping box {bmin:?}..{bmax:?} got None");
            }
            if !maybe {
                prop_assert!(record.is_none(), "disjoint box {bmin:?}..{bmax:?} got {record:?}");
            }
        }

        /// A box wholly inside a big polygon has no edges and needs no test.
        #[test]
        fn box_inside_needs_no_edge_test(
            normal in normal_strategy(),
            (x, y, z) in (-50.0f64..50.0, -50.0f64..50.0, -50.0f64..50.0),
            spin in 0.0..TAU,
            at in (-0.5f64..0.5, -0.5f64..0.5, -1.2f64..1.2),
            log_half in (-3.0f64..-0.7, -3.0f64..-0.7, -3.0f64..-0.7),
            weights in weights_strategy(),
        ) {
            let origin = DVec3::new(x, y, z);
            let square = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
            let poly = Polygon::new(0, embed(&square, origin, normal, spin, 10.0)).expect("valid");
            let (bmin, bmax) = box_near(&poly, origin, 10.0, at, log_half);
            let section = clip_section(poly.normal, poly.d, bmin, bmax);
            let record = poly.cell_record(bmin, bmax);
            if section.is_empty() {
                prop_assert!(record.is_none());
                return Ok(());
            }
            let record = record.expect("the plane crosses the box inside the polygon");
            prop_assert!(record.edges.is_empty(), "edges {:?}", record.edges);
            prop_assert!(record.reference_inside);
            for p3 in sample_points(&section, &weights) {
                let p = to_f32(poly.project(p3));
                prop_assert_eq!(poly.contains_in_cell(record.reference, true, &record.edges, p), (true, 0));
            }
        }

        /// The plane hit lands on the plane at the right place; intervals are
        /// inclusive and respected.
        #[test]
        fn plane_hit_matches_f64(
            (vertices, origin, scale) in polygon_strategy(),
            from in (-3.0f64..3.0, -3.0f64..3.0, 0.2f64..3.0),
            to in (-1.0f64..1.0, -1.0f64..1.0),
        ) {
            let poly = Polygon::new(0, vertices).expect("valid");
            let (e1, e2) = frame(poly.normal);
            let n = poly.normal;
            let start = origin + (e1 * from.0 + e2 * from.1 + n * from.2) * scale;
            let target = origin + (e1 * to.0 + e2 * to.1) * scale;
            let (o, dir) = (start.as_vec3(), (target - start).as_vec3());
            let (od, dd) = (o.as_dvec3(), dir.as_dvec3());
            let t_ref = (poly.d - n.dot(od)) / n.dot(dd);
            let hit = poly.plane_hit(o, dir, 0.0, f32::INFINITY).expect("ray points at the plane");
            prop_assert!((f64::from(hit.t) - t_ref).abs() <= 1e-6 * t_ref.abs());
            let p_ref = poly.project(od + dd * t_ref);
            let tol = 1e-6 * (p_ref.abs().max_element() + scale);
            prop_assert!((to_f64(hit.p) - p_ref).abs().max_element() <= tol);
            prop_assert!(poly.plane_hit(o, dir, 0.0, hit.t * 0.99).is_none());
            prop_assert!(poly.plane_hit(o, dir, hit.t * 1.01, f32::INFINITY).is_none());
            prop_assert!(poly.plane_hit(o, -dir, 0.0, f32::INFINITY).is_none());
        }
    }

    // ----- fixed cases -----

    /// On integer coordinates every orientation is exact, so the symbolic
    /// perturbation must make the cell test agree with the full test for all
    /// pairs R, P (on vertices, on edges, along edges, R = P) when all edges
    /// are listed; and the full test must equal the even-odd answer at the
    /// really perturbed point P + (δ, ε).
    #[test]
    fn degenerate_positions_are_consistent() {
        let shapes: [&[[f64; 2]]; 4] = [
            &[
                [0.0, 0.0],
                [2.0, 0.0],
                [4.0, 0.0],
                [4.0, 4.0],
                [2.0, 2.0],
                [0.0, 4.0],
            ],
            &[
                [0.0, 0.0],
                [4.0, 0.0],
                [4.0, 1.0],
                [1.0, 1.0],
                [1.0, 4.0],
                [0.0, 4.0],
            ],
            &[
                [0.0, 0.0],
                [1.0, 2.0],
                [2.0, 0.0],
                [3.0, 2.0],
                [4.0, 0.0],
                [4.0, 4.0],
                [2.0, 3.0],
                [0.0, 4.0],
            ],
            &[[2.0, 0.0], [4.0, 2.0], [2.0, 4.0], [0.0, 2.0]],
        ];
        let grid: Vec<[f32; 2]> = (-2..=10)
            .flat_map(|i| (-2..=10).map(move |j| [i as f32 * 0.5, j as f32 * 0.5]))
            .collect();
        for shape in shapes {
            let poly = in_plane_xy(shape);
            let all: Vec<u32> = (0..poly.edge_count() as u32).collect();
            for &p in &grid {
                let moved = to_f64(p) + DVec2::new(1e-9, 1e-6);
                assert_eq!(
                    poly.contains(p),
                    winding_inside(&poly.flat, moved),
                    "{shape:?} at {p:?}"
                );
            }
            for &r in &grid {
                let inside_r = poly.contains(r);
                for &p in &grid {
                    let (cell, tests) = poly.contains_in_cell(r, inside_r, &all, p);
                    assert_eq!(cell, poly.contains(p), "{shape:?}: R {r:?} P {p:?}");
                    assert_eq!(tests as usize, all.len());
                }
            }
        }
    }

    /// The paper's Figure 6 situation on an L: a voxel at the concave corner
    /// lists the two edges there, a voxel in an arm lists none, a voxel in
    /// the notch is not overlapped.
    #[test]
    fn concave_corner_lists_its_edges() {
        let poly = in_plane_xy(&[
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 1.0],
            [1.0, 1.0],
            [1.0, 4.0],
            [0.0, 4.0],
        ]);
        let cell = |x0: f64, y0: f64, x1: f64, y1: f64| {
            poly.cell_record(DVec3::new(x0, y0, -0.5), DVec3::new(x1, y1, 0.5))
        };
        let corner = cell(0.5, 0.5, 1.5, 1.5).expect("overlaps");
        assert_eq!(corner.edges, vec![2, 3]);
        assert_eq!(
            poly.contains_in_cell(
                corner.reference,
                corner.reference_inside,
                &corner.edges,
                [0.7, 1.3]
            ),
            (true, 2)
        );
        assert_eq!(
            poly.contains_in_cell(
                corner.reference,
                corner.reference_inside,
                &corner.edges,
                [1.3, 1.3]
            ),
            (false, 2)
        );
        assert_eq!(
            poly.contains_in_cell(
                corner.reference,
                corner.reference_inside,
                &corner.edges,
                [1.3, 0.7]
            ),
            (true, 2)
        );

        let arm = cell(0.2, 2.0, 0.8, 3.0).expect("inside the arm");
        assert!(arm.edges.is_empty() && arm.reference_inside);
        assert_eq!(
            poly.contains_in_cell(arm.reference, true, &arm.edges, [0.5, 2.5]),
            (true, 0)
        );

        assert_eq!(cell(2.0, 2.0, 3.0, 3.0), None);
        // A plane that misses the box.
        assert_eq!(
            poly.cell_record(DVec3::new(0.5, 0.5, 0.5), DVec3::new(1.5, 1.5, 1.5)),
            None
        );
        // The polygon lying in a face of the box, from either side.
        assert!(
            poly.cell_record(DVec3::new(0.2, 2.0, 0.0), DVec3::new(0.8, 3.0, 1.0))
                .is_some()
        );
        assert!(
            poly.cell_record(DVec3::new(0.2, 2.0, -1.0), DVec3::new(0.8, 3.0, 0.0))
                .is_some()
        );
        // Touching the box only at a corner still counts (closed box).
        assert!(
            poly.cell_record(DVec3::new(4.0, 1.0, -0.5), DVec3::new(5.0, 2.0, 0.5))
                .is_some()
        );
    }

    /// A voxel centred on an edge line moves its reference point off it.
    #[test]
    fn reference_is_nudged_off_edge_lines() {
        let poly = in_plane_xy(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        let (bmin, bmax) = (DVec3::new(0.5, 1.5, -0.5), DVec3::new(1.5, 2.5, 0.5));
        let record = poly.cell_record(bmin, bmax).expect("overlaps");
        assert_eq!(record.edges, vec![2]);
        let [x, y] = record.reference;
        assert!(
            (y - 2.0).abs() > 0.1,
            "reference {:?} still on the edge",
            record.reference
        );
        assert!((0.5..=1.5).contains(&x) && (1.5..=2.5).contains(&y));
        assert_eq!(record.reference_inside, y < 2.0);
        for p in [[1.0, 1.7], [0.6, 1.99], [1.4, 2.01], [1.0, 2.4]] {
            let (inside, tests) =
                poly.contains_in_cell(record.reference, record.reference_inside, &record.edges, p);
            assert_eq!((inside, tests), (p[1] < 2.0, 1), "at {p:?}");
        }
    }

    /// An edge just outside the voxel is still listed, so a hit point
    /// rounded across it is judged right.
    #[test]
    fn edges_near_the_box_are_listed() {
        let poly = in_plane_xy(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]]);
        let (bmin, bmax) = (DVec3::new(1.0, 0.5, -0.5), DVec3::new(1.99999, 1.5, 0.5));
        let record = poly.cell_record(bmin, bmax).expect("overlaps");
        assert_eq!(record.edges, vec![1]);
        assert!(record.reference_inside);
        let beyond = [2.000_005, 1.0];
        assert!(!poly.contains(beyond));
        assert_eq!(
            poly.contains_in_cell(record.reference, true, &record.edges, beyond),
            (false, 1)
        );
        // Far enough away, the edge is not listed and the voxel is wholly inside.
        let record = poly
            .cell_record(bmin, DVec3::new(1.99, 1.5, 0.5))
            .expect("overlaps");
        assert!(record.edges.is_empty() && record.reference_inside);
    }

    #[test]
    fn new_rejects_bad_input() {
        assert_eq!(
            Polygon::new(3, vec![Vec3::ZERO, Vec3::X]),
            Err(GridError::TooFewVertices {
                polygon: 3,
                count: 2
            })
        );
        assert_eq!(
            Polygon::new(3, Vec::new()),
            Err(GridError::TooFewVertices {
                polygon: 3,
                count: 0
            })
        );
        let nan = Polygon::new(5, vec![Vec3::ZERO, Vec3::new(1.0, f32::NAN, 0.0), Vec3::Y]);
        assert!(
            matches!(nan, Err(GridError::NonFiniteVertex { primitive: 5, vertex }) if vertex[0] == 1.0 && vertex[1].is_nan()),
            "{nan:?}"
        );
        assert_eq!(
            Polygon::new(
                6,
                vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, f32::INFINITY, 0.0)]
            ),
            Err(GridError::NonFiniteVertex {
                primitive: 6,
                vertex: [0.0, f32::INFINITY, 0.0]
            })
        );
        for collinear in [
            vec![Vec3::ZERO, Vec3::ONE, Vec3::splat(2.0)],
            vec![Vec3::new(1.0, 2.0, 3.0); 4],
            // Collinear up to f32 rounding, far from the origin.
            (0..4)
                .map(|i| Vec3::new(1000.0, 1000.0, 1000.0) + Vec3::new(0.1, 0.2, 0.3) * i as f32)
                .collect(),
            // A spike that folds back on itself.
            vec![Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0), Vec3::X],
        ] {
            assert_eq!(
                Polygon::new(7, collinear.clone()),
                Err(GridError::DegeneratePolygon { polygon: 7 }),
                "{collinear:?}"
            );
        }
        let bent = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.5), Vec3::Y];
        match Polygon::new(8, bent) {
            Err(GridError::NonPlanarPolygon {
                polygon: 8,
                deviation,
            }) => {
                assert!(deviation > 0.05 && deviation < 0.2, "deviation {deviation}");
            }
            other => panic!("bent quad gave {other:?}"),
        }
        // Bent by 1e-6 of its size: accepted.
        let nearly = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 1e-6), Vec3::Y];
        assert!(Polygon::new(9, nearly).is_ok());
    }

    #[test]
    fn accessors_and_frame() {
        let vertices = vec![
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
        ];
        let poly = Polygon::new(0, vertices.clone()).expect("valid");
        assert_eq!(poly.vertices(), &vertices[..]);
        assert_eq!(poly.edge_count(), 3);
        // Normal of (0,0,1),(0,1,0),(3,0,0) is (-1,-3,-3)/sqrt(19) by the right-hand rule.
        let expected = DVec3::new(-1.0, -3.0, -3.0).normalize();
        assert!((poly.normal().as_dvec3() - expected).length() < 1e-6);
        // |y| and |z| tie: the first largest is dropped.
        assert_eq!((poly.axis, poly.kept), (1, [2, 0]));
        let other = Polygon::new(
            0,
            vec![
                Vec3::ZERO,
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(0.3, 1.0, 0.0),
            ],
        )
        .expect("valid");
        assert_eq!(other.axis, 0);
        assert!(poly.memory_bytes() >= core::mem::size_of::<Polygon>() + 3 * (12 + 16 + 24));
    }

    #[test]
    fn plane_hit_parallel_and_out_of_range() {
        let poly = in_plane_xy(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]);
        assert_eq!(
            poly.plane_hit(Vec3::new(0.2, 0.2, 1.0), Vec3::X, 0.0, f32::INFINITY),
            None
        );
        assert_eq!(
            poly.plane_hit(Vec3::new(0.2, 0.2, 0.0), Vec3::Y, 0.0, f32::INFINITY),
            None
        );
        assert_eq!(
            poly.plane_hit(
                Vec3::new(0.2, 0.3, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
                0.0,
                10.0
            ),
            Some(PlaneHit {
                t: 2.0,
                p: [0.2, 0.3]
            })
        );
        // The interval is closed.
        assert_eq!(
            poly.plane_hit(
                Vec3::new(0.2, 0.3, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
                2.0,
                2.0
            ),
            Some(PlaneHit {
                t: 2.0,
                p: [0.2, 0.3]
            })
        );
        assert_eq!(
            poly.plane_hit(
                Vec3::new(0.2, 0.3, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
                0.0,
                1.5
            ),
            None
        );
        assert_eq!(
            poly.plane_hit(
                Vec3::new(0.2, 0.3, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
                2.5,
                10.0
            ),
            None
        );
        assert_eq!(
            poly.plane_hit(
                Vec3::new(0.2, 0.3, 2.0),
                Vec3::new(0.0, 0.0, -1.0),
                f32::NAN,
                10.0
            ),
            None
        );
        // The hit point is in the plane's 2D frame (x, y for a z-normal).
        let tilted = Polygon::new(
            0,
            vec![
                Vec3::ZERO,
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
            ],
        )
        .expect("valid");
        assert_eq!(
            tilted.plane_hit(Vec3::new(-4.0, 0.25, 0.5), Vec3::X, 0.0, f32::INFINITY),
            Some(PlaneHit {
                t: 4.0,
                p: [0.25, 0.5]
            })
        );
    }
}
