//! The walk itself, for diagnostics and visualisation: every voxel a ray
//! passes through, empty ones included, with its span and list length (the
//! paper's Figure 1). Not for speed: a query never calls this.

use core::ops::ControlFlow;

use crate::fixed::Fixed;
use crate::grid::{Grid, Structure};
use crate::ray::Ray;
use crate::traverse::{CellSpan, Span, Visit};
use crate::uniform::Uniform;

/// What a voxel of the walk looked like (see [`Grid::walk`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VoxelVisit {
    /// The voxel (i, j, k).
    pub voxel: [u32; 3],
    /// Ray parameter where the ray enters the voxel.
    pub t_enter: f32,
    /// Ray parameter where it leaves.
    pub t_exit: f32,
    /// Length of the voxel's object list (0 for an empty voxel).
    pub objects: u32,
}

/// [`Grid::walk`]'s visitor over a uniform grid.
struct Diagnostic<'a, F> {
    grid: &'a Uniform,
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
        let cell = CellSpan {
            next,
            delta: self.delta,
        };
        (self.f)(&VoxelVisit {
            voxel: self.grid.spec().voxel_of(p),
            t_enter: self.span.t_at(cell.enter()) as f32,
            t_exit: self.span.t_at(cell.exit()) as f32,
            objects,
        })
    }
}

impl Grid {
    /// Walks the voxels `ray` passes through, in order, empty ones
    /// included, calling `f` for each until it returns `Break` (the paper's
    /// Figure 1: for diagnostics and visualisation, not for speed).
    pub fn walk(&self, ray: &Ray, f: impl FnMut(&VoxelVisit) -> ControlFlow<()>) {
        match self.structure() {
            Structure::Uniform(u) => {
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
        }
    }
}
