//! The walk itself, for diagnostics and visualisation: every voxel a ray
//! passes through, empty ones included, with its box, span and list length
//! (the paper's Figure 1; for a nested grid, the sub-voxels of each
//! subdivided voxel). Not for speed: a query never calls this.

use core::ops::ControlFlow;

use glam::{DVec3, Vec3};

use crate::fixed::Fixed;
use crate::grid::{GridView, Voxels};
use crate::ray::Ray;
use crate::traverse::{CellSpan, Span, Visit};
use crate::uniform::Uniform;

/// What a voxel of the walk looked like (see [`crate::GridView::walk`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelVisit {
    /// The voxel (i, j, k): a nested grid's top voxel, or for a voxel of
    /// a child grid (which replaces a top voxel whose primitives fill a
    /// small part of it) the voxel of the child's own top level.
    pub voxel: [u32; 3],
    /// In a subdivided voxel of a nested grid, the sub-voxel visited, and
    /// the voxel's sub-resolution; `[0; 3]` and `[1; 3]` otherwise.
    pub sub: [u32; 3],
    /// The sub-resolution of the voxel (`[1; 3]` when not subdivided).
    pub sub_resolution: [u32; 3],
    /// The box of the (sub-)voxel in world space: minimum corner.
    pub min: Vec3,
    /// The box's maximum corner.
    pub max: Vec3,
    /// Ray parameter where the ray enters the voxel.
    pub t_enter: f32,
    /// Ray parameter where it leaves.
    pub t_exit: f32,
    /// Length of the voxel's object list (0 for an empty voxel).
    pub objects: u32,
}

/// The world box of voxel `v` of `spec`, cut into `r` per axis, sub-voxel `s`.
fn voxel_box(spec: &crate::GridSpec, v: [u32; 3], r: [u32; 3], s: [u32; 3]) -> (Vec3, Vec3) {
    let cell = spec.cell_size();
    let idx = |a: usize| f64::from(v[a]) + f64::from(s[a]) / f64::from(r[a]);
    let lo = DVec3::new(idx(0), idx(1), idx(2));
    let size = DVec3::new(
        1.0 / f64::from(r[0]),
        1.0 / f64::from(r[1]),
        1.0 / f64::from(r[2]),
    );
    let min = spec.bounds().min().as_dvec3();
    (
        (min + lo * cell).as_vec3(),
        (min + (lo + size) * cell).as_vec3(),
    )
}

/// [`crate::GridView::walk`]'s visitor over a uniform grid.
struct Diagnostic<'a, F> {
    grid: &'a Uniform<'a>,
    span: Span,
    delta: [Fixed; 3],
    f: F,
}

impl<F: FnMut(&VoxelVisit) -> ControlFlow<()>> Visit for Diagnostic<'_, F> {
    const ALL_VOXELS: bool = true;
    const COUNT: bool = false;

    fn voxel(&mut self, p: usize, occupied: bool, next: [Fixed; 3]) -> ControlFlow<()> {
        let objects = if occupied {
            self.grid.list(p).len() as u32
        } else {
            0
        };
        let cell = CellSpan::new(next, self.delta);
        let spec = self.grid.spec();
        let voxel = spec.voxel_of(p);
        let (min, max) = voxel_box(spec, voxel, [1; 3], [0; 3]);
        (self.f)(&VoxelVisit {
            voxel,
            sub: [0; 3],
            sub_resolution: [1; 3],
            min,
            max,
            t_enter: self.span.t_at(cell.enter()) as f32,
            t_exit: self.span.t_at(cell.exit()) as f32,
            objects,
        })
    }
}

impl GridView<'_> {
    /// Walks the voxels `ray` passes through, in order, empty ones
    /// included (for a nested grid, the sub-voxels of each subdivided
    /// voxel), calling `f` for each until it returns `Break` (the paper's
    /// Figure 1: for diagnostics and visualisation, not for speed).
    pub fn walk(&self, ray: &Ray, mut f: impl FnMut(&VoxelVisit) -> ControlFlow<()>) {
        match self.voxels() {
            Voxels::Uniform(u) => {
                let Some(walk) = u.walk(ray) else {
                    return;
                };
                let mut v = Diagnostic {
                    grid: u,
                    span: walk.span(),
                    delta: walk.delta(),
                    f,
                };
                u.walk_all(walk, &mut v);
            }
            Voxels::Nested(n) => {
                let Some(walk) = n.walk(ray) else {
                    return;
                };
                let span = walk.span();
                n.walk_all(walk, ray, &mut |level, p, sub, cell| {
                    let Some(level) = n.level(level) else {
                        return ControlFlow::Continue(());
                    };
                    let spec = &level.spec;
                    let voxel = spec.voxel_of(p);
                    let (r, s, objects) = match (sub, level.subgrid(p)) {
                        (Some(s), Some(grid)) => (
                            grid.resolution(),
                            grid.cell_of(s - level.tops[p].first as usize),
                            n.list(s).len() as u32,
                        ),
                        _ => ([1; 3], [0; 3], 0),
                    };
                    let (min, max) = voxel_box(spec, voxel, r, s);
                    f(&VoxelVisit {
                        voxel,
                        sub: s,
                        sub_resolution: r,
                        min,
                        max,
                        t_enter: span.t_at(cell.enter()) as f32,
                        t_exit: span.t_at(cell.exit()) as f32,
                        objects,
                    })
                });
            }
        }
    }
}
