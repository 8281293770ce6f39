//! The frame loop: the image cut into square tiles, traced in parallel with
//! rayon, one [`Scratch`] per worker thread, and put back together.
//!
//! Not from the paper. Invariant: the frame is the same bit for bit whatever
//! the number of threads and the order tiles finish in, because each
//! pixel's value depends only on the pixel and the totals are integer sums.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use glam::Vec3;
use grid_core::{PACKET_RAYS, Scratch};
use rayon::prelude::*;
use scene::Camera;

use crate::frame::{Aov, Frame, Totals, heat_colour, srgb_to_linear, srgb8_to_linear};
use crate::shade::{Options, Sample, Tracer};
use crate::world::Scene;

/// The deepest recursion [`RenderSettings::max_depth`] is allowed to ask
/// for: each bounce is a stack frame, and past a few dozen bounces Whitted
/// rays carry no visible weight anyway.
pub const MAX_DEPTH_LIMIT: u32 = 32;

/// Display grey of the farthest hit in the depth AOV (the nearest is
/// white, a miss black), so the far end stays distinct from the background.
const DEPTH_FAR_GREY: f32 = 0.15;

/// How to render a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// What to show.
    pub aov: Aov,
    /// Bounces after the primary hit (0: no reflection or refraction rays),
    /// at most [`MAX_DEPTH_LIMIT`].
    pub max_depth: u32,
    /// Trace shadow rays.
    pub shadows: bool,
    /// Trace mirror and Fresnel reflection.
    pub reflections: bool,
    /// Trace refraction; when off, transparent materials are drawn opaque.
    pub refraction: bool,
    /// Tile side in pixels (0 is taken as 1); rounded up to a multiple of
    /// `downscale`.
    pub tile: u32,
    /// 1 traces every pixel; k > 1 traces one ray per k × k block (through
    /// the block's centre) and fills the block with it, for quick previews.
    /// 0 is taken as 1.
    pub downscale: u32,
    /// Factor on the shaded radiance before display (1: as computed).
    /// Non-finite or negative values are taken as 1.
    pub exposure: f32,
    /// Trace the camera rays of each 4 × 4 group of pixels (or preview
    /// blocks) as a packet, and the shadow rays from their hits as a packet
    /// per light; the frame is the same bit for bit. Off by default: on
    /// this project's machine packets made frames slower (the bunny at
    /// 1280 × 720, one thread: 600 against 511 ms, fastest of three;
    /// callgrind: +1% on the bunny, +48% on the Cornell box, whose single
    /// rays are cheaper than a packet's set-up; docs/benchmarks.md). The
    /// packet path does not count steps and tests: the heatmap AOVs always
    /// trace single counted rays, and [`Totals::counted_rays`] says how
    /// many were.
    pub packets: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 640,
            height: 480,
            aov: Aov::Shaded,
            max_depth: 5,
            shadows: true,
            reflections: true,
            refraction: true,
            tile: 16,
            downscale: 1,
            exposure: 1.0,
            packets: false,
        }
    }
}

/// A rectangle of pixels, `x0..x1` × `y0..y1`.
#[derive(Debug, Clone, Copy)]
struct Tile {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// What a tile's rays gave.
struct TileOutput {
    tile: Tile,
    /// One per pixel of the tile, row by row.
    samples: Vec<Sample>,
    totals: Totals,
}

/// Renders `scene` through `camera`. Tiles are traced in parallel on the
/// current rayon pool (the global one, or the one this is `install`ed in);
/// `progress(done, total)` is called from the workers as tiles finish, and
/// setting `cancel` makes the render stop at the next row of each tile and
/// return `None`. An empty image (width or height 0) is an empty frame.
pub fn render(
    scene: &Scene,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
    cancel: &AtomicBool,
) -> Option<Frame> {
    let tiles = tiles(settings);
    let options = options(settings, camera);
    // One scratch per worker thread, reused tile after tile: a scratch's
    // mailboxes hold a record per primitive, too much to allocate per tile.
    let scratches: Vec<Mutex<Scratch>> = (0..rayon::current_num_threads().max(1))
        .map(|_| Mutex::new(Scratch::new()))
        .collect();
    let done = AtomicUsize::new(0);
    let outputs: Vec<Option<TileOutput>> = tiles
        .par_iter()
        .map(|&tile| {
            if cancel.load(Ordering::Relaxed) {
                return None;
            }
            let slot = rayon::current_thread_index().unwrap_or(0) % scratches.len();
            let mut scratch = scratches[slot]
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            let mut tracer = Tracer::new(scene, options, &mut scratch);
            let output = render_tile(&mut tracer, camera, settings, tile, cancel)?;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, tiles.len());
            Some(output)
        })
        .collect();
    if cancel.load(Ordering::Relaxed) {
        return None;
    }
    let outputs: Vec<TileOutput> = outputs.into_iter().collect::<Option<_>>()?;
    Some(assemble(settings, outputs))
}

/// A frame traced a tile at a time on the calling thread, for a caller
/// that must hand control back between tiles (a web page has one thread,
/// and a frame traced in one go would freeze it). The finished frame is
/// the one [`render`] gives for the same scene, camera and settings, bit
/// for bit: the tiles are the same and each pixel depends only on itself.
///
/// ```
/// # use glam::Vec3;
/// # use scene::{Camera, GridOptions, LoadOptions, MeshGrid, default_camera, default_scene};
/// use render::{IncrementalRender, RenderSettings, Scene};
/// let mesh = default_scene(&LoadOptions::TRIANGLES)?;
/// let grid = MeshGrid::build(&mesh, "cornell", &GridOptions::default())?;
/// let scene = Scene::from_mesh_grid(grid, mesh)?;
/// let settings = RenderSettings { width: 32, height: 24, ..RenderSettings::default() };
/// let mut frame = IncrementalRender::new(default_camera(), settings);
/// while frame.trace_tile(&scene) {
///     // Back to the event loop here when time is up.
/// }
/// let done = frame.finish().ok_or("every tile was traced")?;
/// assert_eq!(done.totals.primary_rays, 32 * 24);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct IncrementalRender {
    camera: Camera,
    settings: RenderSettings,
    tiles: Vec<Tile>,
    outputs: Vec<TileOutput>,
    scratch: Scratch,
}

impl IncrementalRender {
    /// A frame of `settings` through `camera`, no tile traced yet.
    pub fn new(camera: Camera, settings: RenderSettings) -> IncrementalRender {
        let tiles = tiles(&settings);
        IncrementalRender {
            camera,
            settings,
            outputs: Vec::with_capacity(tiles.len()),
            tiles,
            scratch: Scratch::new(),
        }
    }

    /// Traces the next tile of `scene` (the same scene at every call);
    /// returns whether tiles remain.
    pub fn trace_tile(&mut self, scene: &Scene) -> bool {
        if let Some(&tile) = self.tiles.get(self.outputs.len()) {
            let mut tracer = Tracer::new(
                scene,
                options(&self.settings, &self.camera),
                &mut self.scratch,
            );
            let never = AtomicBool::new(false);
            if let Some(output) =
                render_tile(&mut tracer, &self.camera, &self.settings, tile, &never)
            {
                self.outputs.push(output);
            }
        }
        !self.is_done()
    }

    /// Whether every tile has been traced.
    pub fn is_done(&self) -> bool {
        self.outputs.len() == self.tiles.len()
    }

    /// The fraction of tiles traced, in [0, 1].
    pub fn fraction(&self) -> f32 {
        if self.tiles.is_empty() {
            1.0
        } else {
            self.outputs.len() as f32 / self.tiles.len() as f32
        }
    }

    /// The frame, once [`IncrementalRender::is_done`]; `None` before.
    pub fn finish(self) -> Option<Frame> {
        self.is_done()
            .then(|| assemble(&self.settings, self.outputs))
    }
}

/// The frame's tiles, row by row: squares of `settings.tile` pixels
/// rounded up to whole preview blocks, cut at the right and bottom edges.
fn tiles(settings: &RenderSettings) -> Vec<Tile> {
    let (width, height) = (settings.width, settings.height);
    let block = settings.downscale.max(1);
    let side = settings.tile.max(1).div_ceil(block) * block;
    (0..height)
        .step_by(side as usize)
        .flat_map(|y0| {
            (0..width).step_by(side as usize).map(move |x0| Tile {
                x0,
                y0,
                x1: (x0 + side).min(width),
                y1: (y0 + side).min(height),
            })
        })
        .collect()
}

/// The shader's options from the settings (the depth limit clamped) and the
/// camera's eye (where the headlight is).
fn options(settings: &RenderSettings, camera: &Camera) -> Options {
    Options {
        shadows: settings.shadows,
        reflections: settings.reflections,
        refraction: settings.refraction,
        max_depth: settings.max_depth.min(MAX_DEPTH_LIMIT),
        eye: camera.eye(),
    }
}

/// Side, in blocks, of the square groups of blocks whose camera rays go
/// through the grid as one packet: [`PACKET_RAYS`] rays.
const PACKET_SIDE: u32 = 4;
const _: () = assert!((PACKET_SIDE * PACKET_SIDE) as usize == PACKET_RAYS);

/// Traces one tile: one primary ray per `downscale` × `downscale` block,
/// in packets of [`PACKET_SIDE`]² blocks when the settings ask for packets
/// and the AOV does not need counts. `None` if cancelled.
fn render_tile(
    tracer: &mut Tracer<'_>,
    camera: &Camera,
    settings: &RenderSettings,
    tile: Tile,
    cancel: &AtomicBool,
) -> Option<TileOutput> {
    let (w, h) = (settings.width, settings.height);
    let block = settings.downscale.max(1);
    let tile_width = (tile.x1 - tile.x0) as usize;
    let blank = Sample {
        colour: Vec3::ZERO,
        depth: f32::INFINITY,
        steps: 0,
        tests: 0,
    };
    let mut samples = vec![blank; tile_width * (tile.y1 - tile.y0) as usize];
    let mut totals = Totals::default();
    let packets = settings.packets && !settings.aov.is_heatmap();
    // Without packets a group is one block.
    let group = if packets { PACKET_SIDE * block } else { block };
    let mut blocks = [(0, 0, 0, 0); PACKET_RAYS];
    let mut rays = [camera.ray(tile.x0 as f32, tile.y0 as f32, w, h); PACKET_RAYS];
    let mut traced = [blank; PACKET_RAYS];
    for gy in (tile.y0..tile.y1).step_by(group as usize) {
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        for gx in (tile.x0..tile.x1).step_by(group as usize) {
            // The group's blocks (cut at the tile's edges) and their rays.
            let mut n = 0;
            for by in (gy..(gy + group).min(tile.y1)).step_by(block as usize) {
                let bh = block.min(tile.y1 - by);
                for bx in (gx..(gx + group).min(tile.x1)).step_by(block as usize) {
                    let bw = block.min(tile.x1 - bx);
                    let x = bx as f32 + bw as f32 * 0.5;
                    let y = by as f32 + bh as f32 * 0.5;
                    blocks[n] = (bx, by, bw, bh);
                    rays[n] = camera.ray(x, y, w, h);
                    n += 1;
                }
            }
            if packets {
                tracer.primaries(&rays[..n], settings.aov, &mut traced[..n]);
            } else {
                traced[0] = tracer.primary(&rays[0], settings.aov);
                totals.counted_rays += 1;
            }
            for (&(bx, by, bw, bh), sample) in blocks.iter().zip(&traced).take(n) {
                totals.primary_rays += 1;
                totals.voxels_stepped += u64::from(sample.steps);
                totals.intersection_tests += u64::from(sample.tests);
                for row in by..by + bh {
                    let start = (row - tile.y0) as usize * tile_width + (bx - tile.x0) as usize;
                    samples[start..start + bw as usize].fill(*sample);
                }
            }
        }
    }
    totals.rays = tracer.rays;
    Some(TileOutput {
        tile,
        samples,
        totals,
    })
}

/// The frame from its tiles, with the AOV's colours.
fn assemble(settings: &RenderSettings, outputs: Vec<TileOutput>) -> Frame {
    let (width, height) = (settings.width, settings.height);
    let n = width as usize * height as usize;
    let exposure = if settings.exposure.is_finite() && settings.exposure >= 0.0 {
        settings.exposure
    } else {
        1.0
    };
    let scale = if settings.aov == Aov::Shaded {
        exposure
    } else {
        1.0
    };
    let mut frame = Frame {
        width,
        height,
        aov: settings.aov,
        rgb: vec![[0.0; 3]; n],
        depth: vec![f32::INFINITY; n],
        steps: vec![0; n],
        tests: vec![0; n],
        heat_max: 0,
        totals: Totals::default(),
    };
    for out in outputs {
        let t = out.tile;
        let tile_width = (t.x1 - t.x0) as usize;
        for (row, samples) in (t.y0..t.y1).zip(out.samples.chunks_exact(tile_width)) {
            let start = row as usize * width as usize + t.x0 as usize;
            for (i, s) in (start..start + tile_width).zip(samples) {
                frame.rgb[i] = (s.colour * scale).to_array();
                frame.depth[i] = s.depth;
                frame.steps[i] = s.steps;
                frame.tests[i] = s.tests;
            }
        }
        frame.totals.rays += out.totals.rays;
        frame.totals.primary_rays += out.totals.primary_rays;
        frame.totals.voxels_stepped += out.totals.voxels_stepped;
        frame.totals.intersection_tests += out.totals.intersection_tests;
        frame.totals.counted_rays += out.totals.counted_rays;
    }
    match settings.aov {
        Aov::Shaded | Aov::Normal => {}
        Aov::Depth => colour_depth(&mut frame),
        Aov::Steps | Aov::Tests => colour_heat(&mut frame),
    }
    frame
}

/// Greys for the depth AOV: nearest hit white, farthest [`DEPTH_FAR_GREY`],
/// misses black.
fn colour_depth(frame: &mut Frame) {
    let (near, far) = frame
        .depth
        .iter()
        .filter(|d| d.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
    let range = far - near;
    for (rgb, &d) in frame.rgb.iter_mut().zip(&frame.depth) {
        let grey = if !d.is_finite() {
            0.0
        } else if range > 0.0 {
            1.0 - (1.0 - DEPTH_FAR_GREY) * (d - near) / range
        } else {
            1.0
        };
        *rgb = [srgb_to_linear(grey); 3];
    }
}

/// The heatmap of the AOV's counter, scaled to the frame's maximum.
fn colour_heat(frame: &mut Frame) {
    let counts = if frame.aov == Aov::Steps {
        &frame.steps
    } else {
        &frame.tests
    };
    let max = counts.iter().copied().max().unwrap_or(0);
    frame.heat_max = max;
    for (rgb, &c) in frame.rgb.iter_mut().zip(counts) {
        let t = if max == 0 { 0.0 } else { c as f32 / max as f32 };
        *rgb = heat_colour(t).map(srgb8_to_linear);
    }
}
