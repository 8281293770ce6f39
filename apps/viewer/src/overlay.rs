//! The paper's Figure 1, live: the voxels one ray steps through (empty ones
//! and ones with objects told apart), how many objects each lists, where
//! the ray hits; the grid's bounds; for small grids every non-empty voxel
//! as a wireframe. Drawn over the image with the current camera, so after
//! picking a ray one orbits to see its path from the side.
//!
//! On a nested grid the path is the walk's own: the sub-voxels of each
//! subdivided top voxel the ray crosses (each drawn as its box, counts per
//! sub-voxel), and whole top voxels where there is no sub-grid; the bounds
//! and the wireframe show the top level only (a wireframe of every
//! sub-voxel would be a solid tangle).
//!
//! Cleary and Wyvill, §II (Figure 1: a ray's path through the voxels, the
//! next-cell calculation stepping from one face-adjacent voxel to the
//! next). Invariants: projection uses the pinhole model of `Camera::ray`,
//! so a point on a pixel's ray lands on that pixel; segments are clipped
//! against a near plane before projecting, so nothing behind the eye is
//! drawn; the path ends at the hit (the walk past it is never travelled).
//!
//! Occlusion: egui paints with no depth test, so every line is split into
//! pieces a few points long and each piece is compared with the depth of
//! the frame on screen ([`DepthMap`], the renderer's primary hit distance
//! per pixel, with the camera it was rendered from): pieces behind the
//! rendered surface are drawn faint and thin, the rest as usual.

use std::ops::ControlFlow;

use eframe::egui::{self, Color32, Painter, Pos2, Rect, Stroke};
use glam::Vec3;
use grid_core::{Grid, GridSpec, Ray, Scratch, VoxelVisit};
use scene::Camera;

/// The most voxels of one path kept: a ray crosses at most about
/// nx + ny + nz voxels, under 3 × 2048 for the largest grids the budget
/// allows, and more lines would not be readable anyway.
pub(crate) const MAX_PATH_VOXELS: usize = 4096;

/// The most non-empty voxels drawn as a wireframe (12 lines each): more
/// would be a solid tangle and slow to draw every frame.
pub(crate) const MAX_WIREFRAME_VOXELS: usize = 4096;

/// Grids up to this many voxels a side get the non-empty voxel wireframe
/// ("small n" in the issue): 32³ voxels can still be told apart on screen.
pub(crate) const MAX_WIREFRAME_RESOLUTION: u32 = 32;

/// Near plane for clipping, as a fraction of the eye-to-target distance:
/// far in front of the eye in floating point, close enough that nothing in
/// view is cut.
const NEAR_FRACTION: f32 = 1e-3;

/// Path voxels with objects get their object count written in them when
/// the path has at most this many such voxels (more labels would overlap).
const MAX_LABELS: usize = 48;

/// Colour of the grid bounds.
const BOUNDS_COLOUR: Color32 = Color32::from_rgb(230, 230, 230);
/// Colour of an empty voxel on the path.
const EMPTY_COLOUR: Color32 = Color32::from_rgb(90, 160, 255);
/// Colour of a voxel with objects on the path.
const FULL_COLOUR: Color32 = Color32::from_rgb(255, 160, 40);
/// Colour of the ray and its hit.
const RAY_COLOUR: Color32 = Color32::from_rgb(255, 60, 60);
/// Colour of the non-empty voxel wireframe.
const WIRE_COLOUR: Color32 = Color32::from_rgba_premultiplied(50, 110, 50, 110);

/// Opacity of a line behind the rendered surface: faint enough to read as
/// "behind", strong enough to follow.
const HIDDEN_OPACITY: f32 = 0.3;

/// Width of a hidden line relative to a visible one.
const HIDDEN_WIDTH: f32 = 0.6;

/// Longest piece of a line classified as a whole, in points: finer than a
/// preview's blocks are at their finest (4 pixels), so a line's hidden part
/// starts within a few points of where the surface covers it.
const PIECE_POINTS: f32 = 4.0;

/// The most pieces one line is split into (a line across a large window).
const MAX_PIECES: usize = 256;

/// How much farther than the rendered surface a point must be to count as
/// hidden, relative to the surface's distance, so that the hit point and
/// lines lying on the surface stay visible: the depth is that of the
/// pixel's centre ray, not of the point's own ray. On a surface at 80° to
/// the view, half a pixel of a 540-pixel, 40° view shifts the depth by
/// tan 80° × 0.0006 ≈ 0.4%; 2% leaves room for previews' larger blocks.
const DEPTH_TOLERANCE: f32 = 0.02;

/// A ray picked by clicking a pixel, and what it met.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PickedRay {
    /// The pixel clicked, in render pixels.
    pub(crate) pixel: [f32; 2],
    /// The primary ray through it.
    pub(crate) ray: Ray,
    /// The voxels it stepped through up to its hit (or its exit), in order.
    pub(crate) path: Vec<VoxelVisit>,
    /// Whether `path` was cut at [`MAX_PATH_VOXELS`].
    pub(crate) truncated: bool,
    /// The hit: distance, primitive, point.
    pub(crate) hit: Option<(f32, u32, Vec3)>,
}

impl PickedRay {
    /// Traces `ray` through `grid`: its closest hit and the voxels the walk
    /// steps through until the voxel holding that hit.
    pub(crate) fn trace(grid: &Grid, ray: Ray, pixel: [f32; 2]) -> PickedRay {
        let hit = grid
            .closest_hit(&ray, &mut Scratch::new())
            .map(|h| (h.t, h.primitive, ray.at(h.t)));
        let stop = hit.map_or(f32::INFINITY, |h| h.0);
        let mut path = Vec::new();
        let mut truncated = false;
        grid.walk(&ray, |v| {
            if v.t_enter > stop {
                return ControlFlow::Break(());
            }
            if path.len() == MAX_PATH_VOXELS {
                truncated = true;
                return ControlFlow::Break(());
            }
            path.push(*v);
            ControlFlow::Continue(())
        });
        PickedRay {
            pixel,
            ray,
            path,
            truncated,
            hit,
        }
    }

    /// Voxels on the path that list objects.
    pub(crate) fn full_voxels(&self) -> usize {
        self.path.iter().filter(|v| v.objects > 0).count()
    }

    /// Objects listed in the voxels of the path: what the ray was tested
    /// against, counting an object once per voxel (the ray signature saves
    /// the repeats).
    pub(crate) fn listed_objects(&self) -> u64 {
        self.path.iter().map(|v| u64::from(v.objects)).sum()
    }
}

/// The non-empty voxels of `grid`, found by walking a ray along x through
/// the centre of every row of voxels (so each voxel's object count comes
/// from the grid's own tables), or `None` if the grid is larger than
/// [`MAX_WIREFRAME_RESOLUTION`] a side or has more than
/// [`MAX_WIREFRAME_VOXELS`] non-empty voxels. A nested grid's: its top
/// voxels with a sub-grid, each once (the ray may cross only empty
/// sub-voxels of one; its sub-resolution still tells).
pub(crate) fn occupied_voxels(grid: &Grid) -> Option<Vec<[u32; 3]>> {
    let spec = grid.spec();
    let [nx, ny, nz] = spec.resolution();
    if nx.max(ny).max(nz) > MAX_WIREFRAME_RESOLUTION
        || grid.occupied_voxels() > MAX_WIREFRAME_VOXELS
    {
        return None;
    }
    let (min, max) = (spec.bounds().min(), spec.bounds().max());
    let size = (max - min) / Vec3::new(nx as f32, ny as f32, nz as f32);
    let mut out = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            let y = min.y + (j as f32 + 0.5) * size.y;
            let z = min.z + (k as f32 + 0.5) * size.z;
            let start = Vec3::new(min.x - size.x, y, z);
            let Ok(ray) = Ray::from_origin(start, Vec3::X) else {
                continue;
            };
            grid.walk(&ray, |v| {
                let listed = v.objects > 0 || v.sub_resolution != [1; 3];
                // A top voxel's sub-voxels come one after another.
                if listed && v.voxel[1] == j && v.voxel[2] == k && out.last() != Some(&v.voxel) {
                    out.push(v.voxel);
                }
                ControlFlow::Continue(())
            });
        }
    }
    Some(out)
}

/// How the panel names a visited voxel: (i, j, k), and in a nested grid's
/// subdivided voxel the sub-voxel after a dot.
pub(crate) fn visit_name(v: &VoxelVisit) -> String {
    if v.sub_resolution == [1; 3] {
        format!("{:?}", v.voxel)
    } else {
        format!("{:?}.{:?}", v.voxel, v.sub)
    }
}

/// The corners of voxel `v` of `spec` (min, max), in world space.
pub(crate) fn voxel_box(spec: &GridSpec, v: [u32; 3]) -> (Vec3, Vec3) {
    let (min, max) = (spec.bounds().min(), spec.bounds().max());
    let res = spec.resolution();
    let at = |i: usize, c: u32| {
        let f = c as f32 / res[i] as f32;
        min[i] + (max[i] - min[i]) * f
    };
    (
        Vec3::new(at(0, v[0]), at(1, v[1]), at(2, v[2])),
        Vec3::new(at(0, v[0] + 1), at(1, v[1] + 1), at(2, v[2] + 1)),
    )
}

/// The distance to the first surface per pixel of a rendered frame, with
/// the camera it was rendered from: what is hidden on screen.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DepthMap {
    /// The camera the frame was rendered from.
    camera: Camera,
    /// The frame's full size in pixels.
    size: [u32; 2],
    /// Pixels per texel side: 1 for a full frame, k for a preview.
    block: u32,
    /// One distance per k × k block, ⌈w/k⌉ × ⌈h/k⌉ row by row; `+inf`
    /// where the ray missed.
    depth: Vec<f32>,
    /// tan(vfov / 2) of `camera`, for projecting.
    tan_half: f32,
}

impl DepthMap {
    /// The depth of a `size` frame rendered with `camera`, from its full
    /// per-pixel distances (`Frame::depth`) whose `block` × `block` blocks
    /// each hold one ray's distance; keeps one value per block. `None` if
    /// `depth` does not have one value per pixel.
    pub(crate) fn from_frame(
        camera: Camera,
        size: [u32; 2],
        block: u32,
        depth: &[f32],
    ) -> Option<DepthMap> {
        let [w, h] = size;
        let block = block.max(1);
        if depth.len() != w as usize * h as usize {
            return None;
        }
        let (bw, bh) = (w.div_ceil(block), h.div_ceil(block));
        let mut texels = Vec::with_capacity(bw as usize * bh as usize);
        for by in 0..bh {
            let row = (by * block) as usize * w as usize;
            for bx in 0..bw {
                texels.push(depth[row + (bx * block) as usize]);
            }
        }
        Some(DepthMap {
            camera,
            size,
            block,
            depth: texels,
            tan_half: (camera.vfov_deg().to_radians() * 0.5).tan(),
        })
    }

    /// The camera the depth was rendered from.
    #[cfg(test)]
    pub(crate) fn camera(&self) -> Camera {
        self.camera
    }

    /// Whether `p` lies behind the first surface on its pixel, seen from
    /// the depth's own camera (more than [`DEPTH_TOLERANCE`] farther). A
    /// point outside the frame or behind the eye is not hidden: nothing
    /// rendered covers it.
    pub(crate) fn hidden(&self, p: Vec3) -> bool {
        let c = &self.camera;
        let rel = p - c.eye();
        let z = rel.dot(c.forward());
        if z <= 0.0 {
            return false;
        }
        let [w, h] = self.size;
        let (wf, hf) = (w as f32, h.max(1) as f32);
        // The inverse of `Camera::ray`'s pixel-to-direction map.
        let sx = rel.dot(c.right()) / (z * self.tan_half * (wf / hf));
        let sy = rel.dot(c.view_up()) / (z * self.tan_half);
        let x = (sx + 1.0) * 0.5 * wf;
        let y = (1.0 - sy) * 0.5 * hf;
        if !(x >= 0.0 && y >= 0.0 && x < wf && y < hf) {
            return false;
        }
        let bw = w.div_ceil(self.block) as usize;
        let (bx, by) = (x as u32 / self.block, y as u32 / self.block);
        let Some(&surface) = self.depth.get(by as usize * bw + bx as usize) else {
            return false;
        };
        rel.length() > surface * (1.0 + DEPTH_TOLERANCE)
    }
}

/// How a line is drawn where it is visible; its hidden parts are drawn
/// fainter and thinner.
pub(crate) fn hidden_stroke(stroke: Stroke) -> Stroke {
    Stroke::new(
        stroke.width * HIDDEN_WIDTH,
        stroke.color.gamma_multiply(HIDDEN_OPACITY),
    )
}

/// World to screen for one camera and one image rectangle.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Projector {
    camera: Camera,
    rect: Rect,
    tan_half: f32,
    near: f32,
}

impl Projector {
    /// Projects with `camera` onto `rect` (the image's place on screen).
    pub(crate) fn new(camera: Camera, rect: Rect) -> Projector {
        Projector {
            camera,
            rect,
            tan_half: (camera.vfov_deg().to_radians() * 0.5).tan(),
            near: camera.distance() * NEAR_FRACTION,
        }
    }

    /// Camera-space coordinates (right, up, forward) of `p`.
    fn view_space(&self, p: Vec3) -> Vec3 {
        let c = &self.camera;
        let rel = p - c.eye();
        Vec3::new(
            rel.dot(c.right()),
            rel.dot(c.view_up()),
            rel.dot(c.forward()),
        )
    }

    fn view_to_screen(&self, v: Vec3) -> Pos2 {
        let (w, h) = (self.rect.width(), self.rect.height().max(1.0));
        let x = v.x / (v.z * self.tan_half * (w / h));
        let y = v.y / (v.z * self.tan_half);
        Pos2::new(
            self.rect.min.x + (x + 1.0) * 0.5 * w,
            self.rect.min.y + (1.0 - y) * 0.5 * h,
        )
    }

    /// Where `p` is on screen, if in front of the near plane.
    pub(crate) fn point(&self, p: Vec3) -> Option<Pos2> {
        let v = self.view_space(p);
        (v.z > self.near).then(|| self.view_to_screen(v))
    }

    /// The segment `a`–`b` on screen, clipped to the near plane.
    pub(crate) fn segment(&self, a: Vec3, b: Vec3) -> Option<[Pos2; 2]> {
        let (mut va, mut vb) = (self.view_space(a), self.view_space(b));
        if va.z <= self.near && vb.z <= self.near {
            return None;
        }
        if va.z < self.near {
            va = va + (vb - va) * ((self.near - va.z) / (vb.z - va.z));
        } else if vb.z < self.near {
            vb = vb + (va - vb) * ((self.near - vb.z) / (va.z - vb.z));
        }
        Some([self.view_to_screen(va), self.view_to_screen(vb)])
    }

    /// The part of `a`–`b` in front of the near plane, as the fractions of
    /// the way from `a` where it starts and ends; `None` if all behind.
    fn in_front(&self, a: Vec3, b: Vec3) -> Option<(f32, f32)> {
        let (za, zb) = (self.view_space(a).z, self.view_space(b).z);
        if za <= self.near && zb <= self.near {
            return None;
        }
        let cross = |z0: f32, z1: f32| (self.near - z0) / (z1 - z0);
        Some(if za < self.near {
            (cross(za, zb), 1.0)
        } else if zb < self.near {
            (0.0, cross(za, zb))
        } else {
            (0.0, 1.0)
        })
    }

    /// The segment `a`–`b` on screen in pieces, each with whether it is
    /// hidden behind the surface of `depth` (never, without a depth): runs
    /// of pieces a few points long, classified by their midpoints, with
    /// neighbours of the same class merged.
    pub(crate) fn pieces(
        &self,
        a: Vec3,
        b: Vec3,
        depth: Option<&DepthMap>,
    ) -> Vec<([Pos2; 2], bool)> {
        let Some((s0, s1)) = self.in_front(a, b) else {
            return Vec::new();
        };
        let at = |s: f32| a + (b - a) * s;
        let Some(depth) = depth else {
            return self
                .segment(at(s0), at(s1))
                .map(|s| vec![(s, false)])
                .unwrap_or_default();
        };
        let Some(ends) = self.segment(at(s0), at(s1)) else {
            return Vec::new();
        };
        let length = (ends[1] - ends[0]).length();
        let n = ((length / PIECE_POINTS).ceil() as usize).clamp(1, MAX_PIECES);
        let mut runs: Vec<(f32, f32, bool)> = Vec::new();
        for i in 0..n {
            let (u0, u1) = (i as f32 / n as f32, (i + 1) as f32 / n as f32);
            let (t0, t1) = (s0 + (s1 - s0) * u0, s0 + (s1 - s0) * u1);
            let hidden = depth.hidden(at((t0 + t1) * 0.5));
            match runs.last_mut() {
                Some(run) if run.2 == hidden => run.1 = t1,
                _ => runs.push((t0, t1, hidden)),
            }
        }
        runs.into_iter()
            .filter_map(|(t0, t1, hidden)| self.segment(at(t0), at(t1)).map(|s| (s, hidden)))
            .collect()
    }

    /// Draws `a`–`b`, its parts hidden behind `depth`'s surface with
    /// [`hidden_stroke`].
    pub(crate) fn draw_line(
        &self,
        painter: &Painter,
        a: Vec3,
        b: Vec3,
        depth: Option<&DepthMap>,
        stroke: Stroke,
    ) {
        for (s, hidden) in self.pieces(a, b, depth) {
            let stroke = if hidden {
                hidden_stroke(stroke)
            } else {
                stroke
            };
            painter.line_segment(s, stroke);
        }
    }

    /// The 12 edges of the box `min`..`max`, as pairs of corners.
    pub(crate) fn box_edges(min: Vec3, max: Vec3) -> impl Iterator<Item = (Vec3, Vec3)> {
        let corner = move |k: usize| {
            Vec3::new(
                if k & 1 == 0 { min.x } else { max.x },
                if k & 2 == 0 { min.y } else { max.y },
                if k & 4 == 0 { min.z } else { max.z },
            )
        };
        (0..8).flat_map(move |k| {
            [1, 2, 4]
                .into_iter()
                .filter(move |bit| k & bit == 0)
                .map(move |bit| (corner(k), corner(k | bit)))
        })
    }

    /// Draws the 12 edges of the box `min`..`max`, hidden parts faint.
    pub(crate) fn draw_box(
        &self,
        painter: &Painter,
        min: Vec3,
        max: Vec3,
        depth: Option<&DepthMap>,
        stroke: Stroke,
    ) {
        for (a, b) in Projector::box_edges(min, max) {
            self.draw_line(painter, a, b, depth, stroke);
        }
    }
}

/// What to draw over the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub(crate) struct OverlayOptions {
    /// The grid's bounding box.
    pub(crate) bounds: bool,
    /// The non-empty voxels (small grids only).
    pub(crate) wireframe: bool,
    /// The picked ray's path.
    pub(crate) path: bool,
}

impl Default for OverlayOptions {
    fn default() -> Self {
        // The wireframe of every non-empty voxel hides the picture even at
        // n = 10, so it is there to be switched on.
        OverlayOptions {
            bounds: true,
            wireframe: false,
            path: true,
        }
    }
}

/// Draws the overlays for `grid` seen through `projector`'s camera; parts
/// hidden behind the surface of `depth` (the frame on screen) are faint.
pub(crate) fn draw(
    painter: &Painter,
    projector: &Projector,
    spec: &GridSpec,
    occupied: Option<&[[u32; 3]]>,
    picked: Option<&PickedRay>,
    depth: Option<&DepthMap>,
    options: OverlayOptions,
) {
    if options.wireframe
        && let Some(voxels) = occupied
    {
        for &v in voxels {
            let (a, b) = voxel_box(spec, v);
            projector.draw_box(painter, a, b, depth, Stroke::new(1.0, WIRE_COLOUR));
        }
    }
    if options.bounds {
        let b = spec.bounds();
        projector.draw_box(
            painter,
            b.min(),
            b.max(),
            depth,
            Stroke::new(1.5, BOUNDS_COLOUR),
        );
    }
    let Some(picked) = picked.filter(|_| options.path) else {
        return;
    };
    let hidden = |p: Vec3| depth.is_some_and(|d| d.hidden(p));
    let labels = picked.full_voxels() <= MAX_LABELS;
    for v in &picked.path {
        // The visit's own box: a voxel, or a nested grid's sub-voxel.
        let (a, b) = (v.min, v.max);
        if v.objects == 0 {
            projector.draw_box(painter, a, b, depth, Stroke::new(1.0, EMPTY_COLOUR));
        } else {
            projector.draw_box(painter, a, b, depth, Stroke::new(2.0, FULL_COLOUR));
            let centre = (a + b) * 0.5;
            if labels && let Some(p) = projector.point(centre) {
                let colour = if hidden(centre) {
                    FULL_COLOUR.gamma_multiply(HIDDEN_OPACITY)
                } else {
                    FULL_COLOUR
                };
                painter.text(
                    p,
                    egui::Align2::CENTER_CENTER,
                    v.objects.to_string(),
                    egui::FontId::monospace(12.0),
                    colour,
                );
            }
        }
    }
    // The walk stopped at the hit: the path ends there.
    let ray = &picked.ray;
    let end = match (picked.hit, picked.path.last()) {
        (Some((t, _, _)), _) => ray.at(t),
        (None, Some(last)) => ray.at(last.t_exit),
        (None, None) => ray.at(projector.camera.distance() * 2.0),
    };
    projector.draw_line(
        painter,
        ray.origin(),
        end,
        depth,
        Stroke::new(2.0, RAY_COLOUR),
    );
    if let Some((_, _, point)) = picked.hit
        && let Some(p) = projector.point(point)
    {
        let stroke = if hidden(point) {
            hidden_stroke(Stroke::new(2.0, RAY_COLOUR))
        } else {
            Stroke::new(2.0, RAY_COLOUR)
        };
        painter.circle_stroke(p, 6.0, stroke);
        painter.circle_filled(p, 2.5, stroke.color);
    }
}

/// The legend entries for the overlay, (colour, meaning).
pub(crate) const LEGEND: [(Color32, &str); 5] = [
    (EMPTY_COLOUR, "empty voxel on the path"),
    (FULL_COLOUR, "voxel with objects (count shown)"),
    (RAY_COLOUR, "the ray and its hit"),
    (BOUNDS_COLOUR, "grid bounds"),
    (
        Color32::from_rgba_premultiplied(77, 77, 77, 77),
        "faint: behind the rendered surface",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;
    use grid_build::{BuildOptions, build_grid};
    use grid_core::{Aabb, Layout, Structure};

    fn camera() -> Camera {
        Camera::new(
            Vec3::new(1.0, 2.0, 5.0),
            Vec3::new(0.0, 0.5, 0.0),
            Vec3::Y,
            50.0,
        )
        .unwrap()
    }

    #[test]
    fn a_point_on_a_pixels_ray_projects_onto_the_pixel() {
        let c = camera();
        let rect = Rect::from_min_size(Pos2::new(100.0, 20.0), egui::vec2(320.0, 200.0));
        let p = Projector::new(c, rect);
        for (x, y) in [(0.5, 0.5), (160.0, 100.0), (319.5, 7.25)] {
            let ray = c.ray(x, y, 320, 200);
            for t in [0.5, 3.0, 40.0] {
                let s = p.point(ray.at(t)).unwrap();
                assert!(
                    (s.x - 100.0 - x).abs() < 1e-2 && (s.y - 20.0 - y).abs() < 1e-2,
                    "{s:?}"
                );
            }
        }
        // Behind the eye: not drawn; a segment from behind is clipped.
        assert!(p.point(c.eye() - c.forward()).is_none());
        let s = p.segment(c.eye() - c.forward(), c.target()).unwrap();
        assert!(s.iter().all(|q| q.x.is_finite() && q.y.is_finite()));
        assert!((s[1] - p.point(c.target()).unwrap()).length() < 1e-3);
        let behind = c.eye() - c.forward() * 2.0 + c.view_up() * 0.1;
        assert!(p.segment(c.eye() - c.forward(), behind).is_none());
    }

    /// Three triangles in a 4×4×4 grid over the unit cube: one in voxel
    /// (0, 0, 0), two filling the plane z = 0.6 (voxel layer k = 2).
    fn grid() -> Grid {
        let triangles = vec![
            [
                Vec3::new(0.05, 0.05, 0.1),
                Vec3::new(0.2, 0.05, 0.1),
                Vec3::new(0.05, 0.2, 0.1),
            ],
            [
                Vec3::new(0.0, 0.0, 0.6),
                Vec3::new(1.0, 0.0, 0.6),
                Vec3::new(1.0, 1.0, 0.6),
            ],
            [
                Vec3::new(0.0, 0.0, 0.6),
                Vec3::new(1.0, 1.0, 0.6),
                Vec3::new(0.0, 1.0, 0.6),
            ],
        ];
        let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), 4).unwrap();
        build_grid(
            triangles,
            vec![],
            spec,
            &BuildOptions {
                layout: Layout::Hashed,
                ..BuildOptions::default()
            },
        )
        .unwrap()
    }

    #[test]
    fn path_stops_at_the_hit_voxel_and_tells_empty_from_full() {
        let g = grid();
        // Down the z axis through the column of voxels (3, 1, k), which
        // only the triangle below the plane's diagonal reaches.
        let ray = Ray::from_origin(Vec3::new(0.85, 0.3, -1.0), Vec3::Z).unwrap();
        let picked = PickedRay::trace(&g, ray, [0.0, 0.0]);
        let (t, primitive, point) = picked.hit.unwrap();
        assert_eq!(primitive, 1);
        assert!((t - 1.6).abs() < 1e-5 && (point.z - 0.6).abs() < 1e-5);
        let voxels: Vec<[u32; 3]> = picked.path.iter().map(|v| v.voxel).collect();
        assert_eq!(voxels, vec![[3, 1, 0], [3, 1, 1], [3, 1, 2]]);
        let objects: Vec<u32> = picked.path.iter().map(|v| v.objects).collect();
        assert_eq!(objects, vec![0, 0, 1]);
        assert_eq!(picked.full_voxels(), 1);
        assert_eq!(picked.listed_objects(), 1);
        // A miss walks the whole grid.
        let miss = Ray::from_origin(Vec3::new(0.9, 0.9, -1.0), -Vec3::Z).unwrap();
        assert!(PickedRay::trace(&g, miss, [0.0, 0.0]).path.is_empty());
    }

    #[test]
    fn occupied_voxels_are_those_with_lists() {
        let g = grid();
        let mut got = occupied_voxels(&g).unwrap();
        got.sort();
        assert_eq!(got.len(), g.occupied_voxels());
        assert!(got.contains(&[0, 0, 0]));
        // The plane z = 0.6 fills layer k = 2: all 16 voxels.
        assert_eq!(got.iter().filter(|v| v[2] == 2).count(), 16);
        let (a, b) = voxel_box(g.spec(), [1, 2, 3]);
        assert!((a - Vec3::new(0.25, 0.5, 0.75)).length() < 1e-6);
        assert!((b - Vec3::new(0.5, 0.75, 1.0)).length() < 1e-6, "{b}");
    }

    /// A nested grid over the unit cube, 4 top voxels a side: a cluster of
    /// 2000 small triangles about (0.6, 0.6, 0.6), which the cost model
    /// cuts, and one large triangle at z = 0.1 (most top voxels it crosses
    /// list only it).
    fn nested_grid() -> Grid {
        let mut rng = protocol::SplitMix64::new(12345);
        let mut triangles: Vec<[Vec3; 3]> = (0..2000)
            .map(|_| {
                let c = rng.point_in(Vec3::splat(0.5), Vec3::splat(0.7));
                let mut corner = || c + rng.point_in(Vec3::splat(-0.005), Vec3::splat(0.005));
                [c, corner(), corner()]
            })
            .collect();
        triangles.push([
            Vec3::new(0.0, 0.0, 0.1),
            Vec3::new(1.0, 0.0, 0.1),
            Vec3::new(0.0, 1.0, 0.1),
        ]);
        let spec = GridSpec::uniform(Aabb::new(Vec3::ZERO, Vec3::ONE).unwrap(), 4).unwrap();
        let options = BuildOptions {
            structure: Structure::Nested,
            ..BuildOptions::default()
        };
        build_grid(triangles, vec![], spec, &options).unwrap()
    }

    #[test]
    fn on_a_nested_grid_the_path_is_the_sub_voxels_and_the_wireframe_the_top_level() {
        let g = nested_grid();
        assert_eq!(g.structure(), Structure::Nested);
        assert!(g.sub_voxels() > g.occupied_voxels(), "something is cut");
        // The wireframe: each top voxel with a sub-grid, once.
        let mut top = occupied_voxels(&g).unwrap();
        top.sort();
        let listed = top.len();
        top.dedup();
        assert_eq!(top.len(), listed, "no top voxel twice");
        assert_eq!(top.len(), g.occupied_voxels());
        // A ray into the cluster walks sub-voxels, each inside its top
        // voxel, and stops in the one holding the hit.
        let aim = g
            .triangles()
            .iter()
            .map(|t| (t[0] + t[1] + t[2]) / 3.0)
            .find(|c| c.z > 0.4)
            .unwrap();
        let ray = Ray::from_origin(Vec3::new(aim.x, aim.y, -1.0), Vec3::Z).unwrap();
        let picked = PickedRay::trace(&g, ray, [0.0, 0.0]);
        let (_, _, point) = picked.hit.unwrap();
        let cut: Vec<&VoxelVisit> = picked
            .path
            .iter()
            .filter(|v| v.sub_resolution != [1; 3])
            .collect();
        assert!(cut.len() > 1, "{:?}", picked.path);
        assert!(visit_name(cut[0]).contains("]."), "{}", visit_name(cut[0]));
        for v in &picked.path {
            let (a, b) = voxel_box(g.spec(), v.voxel);
            let eps = Vec3::splat(1e-5);
            assert!(
                v.min.cmpge(a - eps).all() && v.max.cmple(b + eps).all(),
                "{v:?}"
            );
        }
        let last = picked.path.last().unwrap();
        let eps = Vec3::splat(1e-4);
        assert!(
            point.cmpge(last.min - eps).all() && point.cmple(last.max + eps).all(),
            "{point} outside {last:?}"
        );
        assert!(last.objects > 0);
    }

    /// The depth of `grid` seen by `camera` at `w` × `h`, traced here
    /// independently of the renderer: the closest hit's distance per pixel
    /// centre.
    fn traced_depth(grid: &Grid, camera: Camera, w: u32, h: u32) -> DepthMap {
        let mut scratch = Scratch::new();
        let mut depth = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let ray = camera.ray(x as f32 + 0.5, y as f32 + 0.5, w, h);
                let t = grid
                    .closest_hit(&ray, &mut scratch)
                    .map_or(f32::INFINITY, |h| h.t);
                depth.push(t);
            }
        }
        DepthMap::from_frame(camera, [w, h], 1, &depth).unwrap()
    }

    /// Whether every piece of every edge of the box is hidden (`Some(true)`),
    /// none is (`Some(false)`), or it is mixed (`None`).
    fn box_class(p: &Projector, depth: &DepthMap, min: Vec3, max: Vec3) -> Option<bool> {
        let pieces: Vec<bool> = Projector::box_edges(min, max)
            .flat_map(|(a, b)| p.pieces(a, b, Some(depth)))
            .map(|(_, hidden)| hidden)
            .collect();
        assert!(!pieces.is_empty());
        if pieces.iter().all(|&h| h) {
            Some(true)
        } else if pieces.iter().all(|&h| !h) {
            Some(false)
        } else {
            None
        }
    }

    /// Looking up the z axis at the test grid's plane z = 0.6 from below.
    fn looking_up_z() -> Camera {
        Camera::new(
            Vec3::new(0.5, 0.5, -2.0),
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::Y,
            40.0,
        )
        .unwrap()
    }

    #[test]
    fn boxes_behind_the_hit_surface_are_hidden() {
        let g = grid();
        let c = looking_up_z();
        let (w, h) = (96, 72);
        let depth = traced_depth(&g, c, w, h);
        let rect = Rect::from_min_size(Pos2::ZERO, egui::vec2(w as f32, h as f32));
        let p = Projector::new(c, rect);
        // The picked ray's hit voxel, (2, 1, 2), straddles the plane: its
        // near face is seen, its far face is behind the plane.
        let ray = Ray::from_origin(Vec3::new(0.6, 0.3, -1.0), Vec3::Z).unwrap();
        let picked = PickedRay::trace(&g, ray, [0.0, 0.0]);
        let hit = picked.hit.unwrap().2;
        assert!(!depth.hidden(hit), "the hit point is on the surface");
        let (a, b) = voxel_box(g.spec(), picked.path.last().unwrap().voxel);
        assert_eq!(box_class(&p, &depth, a, b), None);
        // The voxel right behind the hit (beyond the plane): hidden.
        let (a, b) = voxel_box(g.spec(), [2, 1, 3]);
        assert_eq!(box_class(&p, &depth, a, b), Some(true));
        // The voxels the ray stepped through before it: in front.
        for v in &picked.path[..picked.path.len() - 1] {
            let (a, b) = voxel_box(g.spec(), v.voxel);
            assert_eq!(box_class(&p, &depth, a, b), Some(false), "{:?}", v.voxel);
        }
        // The ray's own path up to the hit is in front of the surface.
        assert!(
            p.pieces(ray.origin(), hit, Some(&depth))
                .iter()
                .all(|(_, hidden)| !hidden)
        );
        // Past the hit, the line would be hidden.
        assert!(
            p.pieces(hit + Vec3::Z * 0.05, hit + Vec3::Z * 0.3, Some(&depth))
                .iter()
                .all(|(_, hidden)| *hidden)
        );
        // Without a depth nothing is hidden.
        assert!(
            Projector::box_edges(a, b)
                .flat_map(|(a, b)| p.pieces(a, b, None))
                .all(|(_, hidden)| !hidden)
        );
    }

    #[test]
    fn a_preview_depth_hides_by_its_blocks() {
        let g = grid();
        let c = looking_up_z();
        let (w, h, k) = (96u32, 72u32, 8u32);
        // A preview frame: each k × k block holds its centre ray's depth.
        let full = traced_depth(&g, c, w, h);
        let mut blocks = vec![0.0; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let (cx, cy) = ((x / k) * k + k / 2, (y / k) * k + k / 2);
                blocks[(y * w + x) as usize] =
                    full.depth[(cy.min(h - 1) * w + cx.min(w - 1)) as usize];
            }
        }
        let preview = DepthMap::from_frame(c, [w, h], k, &blocks).unwrap();
        assert_eq!(preview.depth.len(), 12 * 9);
        // Behind the plane and in front of it, the same answers as the
        // full depth away from the plane's edges.
        for z in [0.2, 0.4, 0.8, 0.95] {
            let q = Vec3::new(0.45, 0.55, z);
            assert_eq!(preview.hidden(q), z > 0.6, "{z}");
            assert_eq!(full.hidden(q), z > 0.6, "{z}");
        }
        // Outside the frame or behind the eye: never hidden.
        assert!(!full.hidden(c.eye() - c.forward()));
        assert!(!full.hidden(Vec3::new(40.0, 0.5, 0.9)));
        assert!(DepthMap::from_frame(c, [w, h], 1, &blocks[1..]).is_none());
    }
}
