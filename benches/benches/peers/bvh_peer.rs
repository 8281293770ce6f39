//! The `bvh` crate (0.13): a binary SAH BVH built with `build_par`,
//! traversed nearest box first with an early exit. Its built-in triangle
//! test culls back faces, which the protocol does not, so it gets obvhs's
//! two-sided `Triangle::intersect` like obvhs's own rows.

use bvh::aabb::{Aabb as BvhAabb, Bounded};
use bvh::bounding_hierarchy::{BHShape, BoundingHierarchy};
use bvh::bvh::Bvh;
use glam::Vec3A;
use grid_core::Ray;
use nalgebra::{Point3, Vector3};
use obvhs::triangle::Triangle;

use crate::contender::Tracer;
use crate::obvhs_peer::obvhs_ray;
use protocol::HitRecord;

/// A triangle as the `bvh` crate wants its shapes.
struct BvhTri {
    tri: Triangle,
    id: u32,
    node: usize,
}

impl Bounded<f32, 3> for BvhTri {
    fn aabb(&self) -> BvhAabb<f32, 3> {
        let p = |v: Vec3A| Point3::new(v.x, v.y, v.z);
        BvhAabb::empty()
            .grow(&p(self.tri.v0))
            .grow(&p(self.tri.v1))
            .grow(&p(self.tri.v2))
    }
}

impl BHShape<f32, 3> for BvhTri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// The `bvh` crate's binary SAH BVH, built in parallel.
pub struct SahBvh {
    bvh: Bvh<f32, 3>,
    shapes: Vec<BvhTri>,
}

impl SahBvh {
    pub fn build(tris: &[Triangle]) -> SahBvh {
        let mut shapes: Vec<BvhTri> = tris
            .iter()
            .enumerate()
            .map(|(i, &tri)| BvhTri {
                tri,
                id: i as u32,
                node: 0,
            })
            .collect();
        let bvh = Bvh::build_par(&mut shapes);
        SahBvh { bvh, shapes }
    }
    /// Nodes and shapes (which hold the triangles).
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.bvh.nodes.as_slice()) + std::mem::size_of_val(&self.shapes[..])
    }
}

fn bvh_ray(ray: &Ray) -> bvh::ray::Ray<f32, 3> {
    let (o, d) = (ray.origin(), ray.direction());
    bvh::ray::Ray::new(Point3::new(o.x, o.y, o.z), Vector3::new(d.x, d.y, d.z))
}

impl Tracer for SahBvh {
    type State = ();
    fn state(&self) {}
    fn closest(&self, ray: &Ray, _: &mut ()) -> HitRecord {
        let query = bvh_ray(ray);
        // `bvh` normalises the direction: its distances are ours times |d|.
        let length = ray.direction().length();
        let mut r = obvhs_ray(ray);
        let mut best = HitRecord::MISS;
        for shape in self.bvh.nearest_traverse_iterator(&query, &self.shapes) {
            // Shapes come nearest box first: once a box starts beyond the
            // best hit, nothing later can beat it.
            if let Some((entry, _)) = query.intersection_slice_for_aabb(&shape.aabb())
                && entry > r.tmax * length
            {
                break;
            }
            let t = shape.tri.intersect(&r);
            if t < r.tmax || (t == r.tmax && best.is_miss() && t.is_finite()) {
                best = HitRecord::hit(shape.id, t);
                r.tmax = t;
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray, _: &mut ()) -> bool {
        let query = bvh_ray(ray);
        let r = obvhs_ray(ray);
        self.bvh
            .traverse_iterator(&query, &self.shapes)
            .any(|s| s.tri.intersect(&r).is_finite())
    }
}
