//! obvhs 0.4 in every configuration that could be its fastest: a BVH2
//! (PLOC build, reinsertion, leaf collapse to up to 8 primitives) or its
//! compressed wide BVH8 (CWBVH, up to 3 per leaf), built with one of its six
//! `BvhBuildParams` presets, and traced with one of its two CPU triangle
//! tests: `triangle::Triangle::intersect` (three vertices) or
//! `rt_triangle::RtTriangle::intersect` (a vertex, two edges and the
//! normal, precomputed). Both tests are the same two-sided Möller–Trumbore
//! arithmetic in a different layout.
//!
//! Triangles are stored in the order the structure's leaves reference them
//! (duplicated where a preset's spatial pre-splits reference one triangle
//! from several leaves), as obvhs's `cornell_box_cwbvh` example
//! recommends, so a leaf's triangles are contiguous.

use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::Vec3A;
use grid_core::Ray;
use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::RayHit;
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;

use crate::contender::{Tracer, timed_build};
use protocol::HitRecord;

/// obvhs's two CPU tree layouts.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Layout {
    Bvh2,
    CwBvh,
}

/// obvhs's build presets, fastest build first.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Preset {
    Fastest,
    VeryFast,
    Fast,
    Medium,
    Slow,
    VerySlow,
}

const PRESETS: [Preset; 6] = [
    Preset::Fastest,
    Preset::VeryFast,
    Preset::Fast,
    Preset::Medium,
    Preset::Slow,
    Preset::VerySlow,
];

impl Preset {
    fn params(self) -> BvhBuildParams {
        match self {
            Preset::Fastest => BvhBuildParams::fastest_build(),
            Preset::VeryFast => BvhBuildParams::very_fast_build(),
            Preset::Fast => BvhBuildParams::fast_build(),
            Preset::Medium => BvhBuildParams::medium_build(),
            Preset::Slow => BvhBuildParams::slow_build(),
            Preset::VerySlow => BvhBuildParams::very_slow_build(),
        }
    }
    fn name(self) -> &'static str {
        match self {
            Preset::Fastest => "fastest_build",
            Preset::VeryFast => "very_fast_build",
            Preset::Fast => "fast_build",
            Preset::Medium => "medium_build",
            Preset::Slow => "slow_build",
            Preset::VerySlow => "very_slow_build",
        }
    }
}

/// obvhs's two CPU triangle tests.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Test {
    Triangle,
    RtTriangle,
}

/// One configuration of obvhs.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub struct Config {
    pub layout: Layout,
    pub preset: Preset,
    pub test: Test,
}

impl Config {
    /// The row's name in the report: layout, preset, triangle test.
    pub fn name(&self) -> String {
        let layout = match self.layout {
            Layout::Bvh2 => "BVH2",
            Layout::CwBvh => "CWBVH",
        };
        let test = match self.test {
            Test::Triangle => "Triangle",
            Test::RtTriangle => "RtTriangle",
        };
        format!("obvhs {layout} {} {test}", self.preset.name())
    }
}

const fn config(layout: Layout, preset: Preset, test: Test) -> Config {
    Config {
        layout,
        preset,
        test,
    }
}

/// The configurations the bench runs by default: every one that was the
/// fastest obvhs configuration on at least one of the 24 ray sets of the
/// shared scenes in the sweep recorded in `docs/benchmarks.md`
/// (`--obvhs-sweep`, 512² pixels, built with `-C target-cpu=native`). Many
/// of those wins were within that run's noise; keeping every winner only
/// makes the strongest obvhs row stronger.
pub const KEPT: [Config; 11] = [
    config(Layout::Bvh2, Preset::VerySlow, Test::RtTriangle),
    config(Layout::Bvh2, Preset::VerySlow, Test::Triangle),
    config(Layout::Bvh2, Preset::Slow, Test::RtTriangle),
    config(Layout::Bvh2, Preset::Fast, Test::RtTriangle),
    config(Layout::Bvh2, Preset::VeryFast, Test::RtTriangle),
    config(Layout::CwBvh, Preset::VerySlow, Test::RtTriangle),
    config(Layout::CwBvh, Preset::VerySlow, Test::Triangle),
    config(Layout::CwBvh, Preset::Slow, Test::RtTriangle),
    config(Layout::CwBvh, Preset::Medium, Test::RtTriangle),
    config(Layout::CwBvh, Preset::Fast, Test::Triangle),
    config(Layout::CwBvh, Preset::VeryFast, Test::RtTriangle),
];

/// Every configuration: both layouts, all six presets, both tests.
pub fn sweep() -> Vec<Config> {
    let mut all = Vec::new();
    for layout in [Layout::Bvh2, Layout::CwBvh] {
        for preset in PRESETS {
            for test in [Test::Triangle, Test::RtTriangle] {
                all.push(config(layout, preset, test));
            }
        }
    }
    all
}

/// A built obvhs tree, whichever layout.
pub enum Tree {
    Bvh2(Arc<Bvh2>),
    CwBvh(Arc<CwBvh>),
}

/// Builds the tree of `layout` with `preset` on each pool (timed as
/// [`timed_build`] does): the part of a build the triangle test does not
/// change, shared by both tests' rows.
pub fn build_tree(
    tris: &[Triangle],
    layout: Layout,
    preset: Preset,
    pools: &[rayon::ThreadPool],
    repeats: usize,
) -> (Tree, Vec<f64>) {
    let params = preset.params();
    match layout {
        Layout::Bvh2 => {
            let (b, ms) = timed_build(pools, repeats, || {
                build_bvh2_from_tris(tris, params, &mut Duration::default())
            });
            (Tree::Bvh2(Arc::new(b)), ms)
        }
        Layout::CwBvh => {
            let (b, ms) = timed_build(pools, repeats, || {
                build_cwbvh_from_tris(tris, params, &mut Duration::default())
            });
            (Tree::CwBvh(Arc::new(b)), ms)
        }
    }
}

/// A triangle test obvhs traces with.
pub trait ObvhsTriangle: Copy + Send + Sync {
    fn from_triangle(t: &Triangle) -> Self;
    fn hit(&self, ray: &obvhs::ray::Ray) -> f32;
}

impl ObvhsTriangle for Triangle {
    fn from_triangle(t: &Triangle) -> Self {
        *t
    }
    #[inline(always)]
    fn hit(&self, ray: &obvhs::ray::Ray) -> f32 {
        self.intersect(ray)
    }
}

impl ObvhsTriangle for RtTriangle {
    fn from_triangle(t: &Triangle) -> Self {
        RtTriangle::from(t)
    }
    #[inline(always)]
    fn hit(&self, ray: &obvhs::ray::Ray) -> f32 {
        self.intersect(ray)
    }
}

/// A tree obvhs traces.
pub trait ObvhsTree: Send + Sync {
    fn primitive_indices(&self) -> &[u32];
    fn node_bytes(&self) -> usize;
    fn closest(
        &self,
        ray: obvhs::ray::Ray,
        hit: &mut RayHit,
        test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool;
    fn missed(
        &self,
        ray: obvhs::ray::Ray,
        test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool;
}

/// Both layouts answer the same calls with the same signatures.
macro_rules! obvhs_tree {
    ($tree:ty) => {
        impl ObvhsTree for $tree {
            fn primitive_indices(&self) -> &[u32] {
                &self.primitive_indices
            }
            fn node_bytes(&self) -> usize {
                std::mem::size_of_val(self.nodes.as_slice())
            }
            #[inline(always)]
            fn closest(
                &self,
                ray: obvhs::ray::Ray,
                hit: &mut RayHit,
                test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
            ) -> bool {
                self.ray_traverse(ray, hit, test)
            }
            #[inline(always)]
            fn missed(
                &self,
                ray: obvhs::ray::Ray,
                test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
            ) -> bool {
                self.ray_traverse_miss(ray, test)
            }
        }
    };
}

obvhs_tree!(Bvh2);
obvhs_tree!(CwBvh);

/// One obvhs configuration, ready to trace.
pub struct Obvhs<B, T> {
    tree: Arc<B>,
    /// The triangles in leaf order.
    tris: Vec<T>,
}

impl<B: ObvhsTree, T: ObvhsTriangle> Obvhs<B, T> {
    /// The tracer of `tree` with its triangles in leaf order, and the ms
    /// that reordering took (part of this configuration's build).
    pub fn new(tree: Arc<B>, tris: &[Triangle]) -> (Self, f64) {
        let start = Instant::now();
        let ordered = tree
            .primitive_indices()
            .iter()
            .map(|&i| T::from_triangle(&tris[i as usize]))
            .collect();
        let ms = start.elapsed().as_secs_f64() * 1e3;
        (
            Obvhs {
                tree,
                tris: ordered,
            },
            ms,
        )
    }

    /// Nodes, primitive indices and triangles.
    pub fn bytes(&self) -> usize {
        self.tree.node_bytes()
            + std::mem::size_of_val(self.tree.primitive_indices())
            + std::mem::size_of_val(self.tris.as_slice())
    }
}

/// A bench ray as obvhs's.
pub fn obvhs_ray(ray: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(
        Vec3A::from(ray.origin()),
        Vec3A::from(ray.direction()),
        ray.tmin(),
        ray.tmax(),
    )
}

impl<B: ObvhsTree, T: ObvhsTriangle> Tracer for Obvhs<B, T> {
    type State = ();
    fn state(&self) {}
    fn closest(&self, ray: &Ray, _: &mut ()) -> HitRecord {
        let mut hit = RayHit::none();
        if self
            .tree
            .closest(obvhs_ray(ray), &mut hit, |r, id| self.tris[id].hit(r))
        {
            HitRecord::hit(
                self.tree.primitive_indices()[hit.primitive_id as usize],
                hit.t,
            )
        } else {
            HitRecord::MISS
        }
    }
    fn occluded(&self, ray: &Ray, _: &mut ()) -> bool {
        !self
            .tree
            .missed(obvhs_ray(ray), |r, id| self.tris[id].hit(r))
    }
}
