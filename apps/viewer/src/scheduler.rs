//! Progressive rendering: which passes a view gets (a coarse preview at
//! once, then full resolution), how coarse the preview is, and running the
//! passes of one job until they finish or are cancelled.
//!
//! Not from the paper; the usual interactive ray tracer's refinement (e.g.
//! Bergman et al., "Image rendering by adaptive refinement", SIGGRAPH 1986).
//! Invariants: the last pass of every plan has `downscale` 1, so a job that
//! is not cancelled always ends with exactly the frame `render::render`
//! gives for its settings (and so the frame `gridtrace render` writes); a
//! cancelled job delivers nothing after the cancel flag is seen. The same
//! passes run either whole, in parallel ([`Scheduler::run`], on a thread),
//! or a tile at a time (`Passes`, on a web page's one thread), and give
//! the same frames.

use std::sync::Arc;
#[cfg(not(target_arch = "wasm32"))]
use std::sync::atomic::{AtomicBool, Ordering};

use eframe::egui::ColorImage;
#[cfg(any(target_arch = "wasm32", test))]
use render::IncrementalRender;
#[cfg(not(target_arch = "wasm32"))]
use render::render;
use render::{Aov, Frame, RenderSettings, Scene, Totals, to_srgb8};
use scene::Camera;
use web_time::Instant;

use crate::overlay::DepthMap;

/// The finest preview: one ray per 4 × 4 block, 1/16 of the rays of the
/// full frame, which is quick yet still shows the shapes.
pub(crate) const MIN_COARSE: u32 = 4;

/// The coarsest preview: one ray per 32 × 32 block. Even a large window is
/// then about a thousand rays, so a preview is always quick.
pub(crate) const MAX_COARSE: u32 = 32;

/// How long a preview pass may take, in milliseconds: under two display
/// frames at 60 Hz, so the image follows the mouse while it moves.
pub(crate) const COARSE_BUDGET_MS: f64 = 30.0;

/// Below this many preview blocks across the smaller side the preview would
/// be a handful of squares; then the full pass runs straight away.
const MIN_PREVIEW_BLOCKS: u32 = 8;

/// One view to render: the scene, the camera, and the settings of the full
/// resolution frame (`downscale` is chosen per pass and ignored here).
#[derive(Clone)]
pub(crate) struct RenderJob {
    /// Increases with every job the UI submits; results carry it back.
    pub(crate) generation: u64,
    /// What to trace.
    pub(crate) scene: Arc<Scene>,
    /// From where.
    pub(crate) camera: Camera,
    /// How (full resolution).
    pub(crate) settings: RenderSettings,
}

/// A finished pass.
pub(crate) struct PassResult {
    /// The job's generation.
    pub(crate) generation: u64,
    /// Rays per block side: 1 for the full-resolution, final pass.
    pub(crate) downscale: u32,
    /// The frame's full size in pixels (the image of a preview is smaller).
    pub(crate) size: [u32; 2],
    /// The picture as sRGB, one texel per traced ray: for a preview,
    /// ⌈width / downscale⌉ × ⌈height / downscale⌉ texels.
    pub(crate) image: Arc<ColorImage>,
    /// The paper's §III counts over the pass.
    pub(crate) totals: Totals,
    /// What the pass shows.
    pub(crate) aov: Aov,
    /// The heatmap's top value (0 unless a heatmap view).
    pub(crate) heat_max: u32,
    /// The primary hits' distances with the job's camera, one per texel
    /// of `image`, for hiding the overlay behind the surface.
    pub(crate) depth: Option<Arc<DepthMap>>,
    /// Wall time of the pass, tracing and encoding, in milliseconds.
    pub(crate) ms: f64,
}

/// Chooses the preview's coarseness from how long the last previews took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Scheduler {
    coarse: u32,
}

impl Default for Scheduler {
    fn default() -> Self {
        Scheduler { coarse: 8 }
    }
}

impl Scheduler {
    /// The current preview block side.
    #[cfg(test)]
    pub(crate) fn coarse(&self) -> u32 {
        self.coarse
    }

    /// The passes for a `width` × `height` view, coarsest first; always
    /// ending with 1 (full resolution).
    pub(crate) fn passes(&self, width: u32, height: u32) -> Vec<u32> {
        if width.min(height) / self.coarse < MIN_PREVIEW_BLOCKS {
            vec![1]
        } else {
            vec![self.coarse, 1]
        }
    }

    /// Takes note that a preview at the current coarseness took `ms`:
    /// twice as coarse if it was over budget, half as coarse if it was well
    /// under (a quarter of the budget, so that halving — four times the
    /// rays — still fits), within [`MIN_COARSE`]..=[`MAX_COARSE`].
    pub(crate) fn record_preview(&mut self, ms: f64) {
        if ms > COARSE_BUDGET_MS {
            self.coarse = (self.coarse * 2).min(MAX_COARSE);
        } else if ms < COARSE_BUDGET_MS / 4.0 {
            self.coarse = (self.coarse / 2).max(MIN_COARSE);
        }
    }

    /// Runs `job`'s passes in order, handing each finished one to
    /// `deliver`. Returns whether the final, full-resolution pass was
    /// delivered; `false` as soon as `cancel` is seen set, before or
    /// during a pass (nothing more is delivered then).
    #[cfg(not(target_arch = "wasm32"))]
    pub(crate) fn run(
        &mut self,
        job: &RenderJob,
        cancel: &AtomicBool,
        mut deliver: impl FnMut(PassResult),
    ) -> bool {
        let (width, height) = (job.settings.width, job.settings.height);
        for downscale in self.passes(width, height) {
            if cancel.load(Ordering::Relaxed) {
                return false;
            }
            let settings = RenderSettings {
                downscale,
                ..job.settings
            };
            let start = Instant::now();
            let Some(frame) = render(&job.scene, &job.camera, &settings, &|_, _| {}, cancel) else {
                return false;
            };
            let pass = self.finish_pass(job, downscale, &frame, elapsed_ms(start));
            if cancel.load(Ordering::Relaxed) {
                return false;
            }
            deliver(pass);
        }
        true
    }

    /// The delivered form of a traced pass: the image as texels, the depth
    /// for the overlay, and its time (`traced_ms` plus the encoding's),
    /// which also steers the next preview's coarseness.
    fn finish_pass(
        &mut self,
        job: &RenderJob,
        downscale: u32,
        frame: &Frame,
        traced_ms: f64,
    ) -> PassResult {
        let start = Instant::now();
        let (width, height) = (job.settings.width, job.settings.height);
        let rgb = to_srgb8(frame);
        let image = if downscale == 1 {
            ColorImage::from_rgb([width as usize, height as usize], &rgb)
        } else {
            decimate(&rgb, width, height, downscale)
        };
        let depth = DepthMap::from_frame(job.camera, [width, height], downscale, &frame.depth)
            .map(Arc::new);
        let ms = traced_ms + elapsed_ms(start);
        if downscale > 1 {
            self.record_preview(ms);
        }
        PassResult {
            generation: job.generation,
            downscale,
            size: [width, height],
            image: Arc::new(image),
            totals: frame.totals,
            aov: frame.aov,
            heat_max: frame.heat_max,
            depth,
            ms,
        }
    }
}

/// Milliseconds since `start`.
fn elapsed_ms(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// One job's passes traced a tile at a time, for a caller that must return
/// to its event loop between slices of work (the web page). Its passes and
/// frames are those [`Scheduler::run`] delivers for the job; a pass's time
/// is the sum of its slices, so the preview's coarseness adapts as on a
/// thread.
#[cfg(any(target_arch = "wasm32", test))]
pub(crate) struct Passes {
    job: RenderJob,
    /// Block sides still to trace, the one in progress first.
    plan: std::vec::IntoIter<u32>,
    /// The pass in progress: its block side, its frame so far and the
    /// milliseconds spent tracing it.
    current: Option<(u32, IncrementalRender, f64)>,
}

#[cfg(any(target_arch = "wasm32", test))]
impl Passes {
    /// `job`'s passes as `scheduler` plans them now, none traced yet.
    pub(crate) fn new(job: RenderJob, scheduler: &Scheduler) -> Passes {
        let plan = scheduler.passes(job.settings.width, job.settings.height);
        Passes {
            job,
            plan: plan.into_iter(),
            current: None,
        }
    }

    /// Whether every pass has been delivered.
    pub(crate) fn is_done(&self) -> bool {
        self.current.is_none() && self.plan.len() == 0
    }

    /// Traces tiles until a pass is finished, which it returns, or until
    /// `out_of_time()` says to stop (asked after each tile, so a slice is
    /// at least one tile).
    pub(crate) fn step(
        &mut self,
        scheduler: &mut Scheduler,
        out_of_time: impl Fn() -> bool,
    ) -> Option<PassResult> {
        loop {
            if self.current.is_none() {
                let downscale = self.plan.next()?;
                let settings = RenderSettings {
                    downscale,
                    ..self.job.settings
                };
                let frame = IncrementalRender::new(self.job.camera, settings);
                self.current = Some((downscale, frame, 0.0));
            }
            let (_, frame, ms) = self.current.as_mut()?;
            let start = Instant::now();
            let more = frame.trace_tile(&self.job.scene);
            *ms += elapsed_ms(start);
            if !more {
                let (downscale, frame, ms) = self.current.take()?;
                let frame = frame.finish()?;
                return Some(scheduler.finish_pass(&self.job, downscale, &frame, ms));
            }
            if out_of_time() {
                return None;
            }
        }
    }
}

/// One texel per `k` × `k` block of a preview frame (whose blocks are
/// filled with their ray's colour, blocks starting at multiples of `k`), so
/// a preview uploads 1/k² of the full frame's bytes.
pub(crate) fn decimate(rgb: &[u8], width: u32, height: u32, k: u32) -> ColorImage {
    let (bw, bh) = (width.div_ceil(k), height.div_ceil(k));
    let mut out = Vec::with_capacity((bw * bh * 3) as usize);
    for by in 0..bh {
        let row = (by * k) as usize * width as usize;
        for bx in 0..bw {
            let i = (row + (bx * k) as usize) * 3;
            out.extend_from_slice(&rgb[i..i + 3]);
        }
    }
    ColorImage::from_rgb([bw as usize, bh as usize], &out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scene::{GridOptions, LoadOptions, MeshGrid, default_camera, default_scene};

    fn cornell() -> Arc<Scene> {
        let mesh = default_scene(&LoadOptions::TRIANGLES).unwrap();
        let grid = MeshGrid::build(&mesh, "cornell", &GridOptions::default()).unwrap();
        Arc::new(Scene::from_mesh_grid(grid, mesh).unwrap())
    }

    fn job(scene: Arc<Scene>, aov: Aov) -> RenderJob {
        RenderJob {
            generation: 7,
            scene,
            camera: default_camera(),
            settings: RenderSettings {
                width: 96,
                height: 72,
                aov,
                ..RenderSettings::default()
            },
        }
    }

    #[test]
    fn plans_end_at_full_resolution() {
        let s = Scheduler::default();
        assert_eq!(s.passes(640, 480), vec![8, 1]);
        // Too small for a useful preview.
        assert_eq!(s.passes(60, 480), vec![1]);
        assert_eq!(s.passes(0, 0), vec![1]);
    }

    #[test]
    fn preview_coarseness_follows_its_cost_within_limits() {
        let mut s = Scheduler::default();
        s.record_preview(COARSE_BUDGET_MS * 2.0);
        assert_eq!(s.coarse(), 16);
        for _ in 0..10 {
            s.record_preview(1e9);
        }
        assert_eq!(s.coarse(), MAX_COARSE);
        s.record_preview(COARSE_BUDGET_MS / 2.0);
        assert_eq!(s.coarse(), MAX_COARSE, "within budget: unchanged");
        for _ in 0..10 {
            s.record_preview(0.0);
        }
        assert_eq!(s.coarse(), MIN_COARSE);
    }

    #[test]
    fn final_pass_equals_a_direct_render() {
        let scene = cornell();
        for aov in [Aov::Shaded, Aov::Steps] {
            let job = job(scene.clone(), aov);
            let mut delivered = Vec::new();
            let done = Scheduler::default().run(&job, &AtomicBool::new(false), |r| {
                delivered.push(r);
            });
            assert!(done);
            assert_eq!(
                delivered.iter().map(|r| r.downscale).collect::<Vec<_>>(),
                vec![8, 1]
            );
            assert!(delivered.iter().all(|r| r.generation == 7));
            let preview = &delivered[0];
            assert_eq!(preview.image.size, [12, 9]);
            assert_eq!(preview.totals.primary_rays, 12 * 9);
            // The reference: what `gridtrace render` calls, with the same
            // camera and settings.
            let reference = render(
                &scene,
                &job.camera,
                &job.settings,
                &|_, _| {},
                &AtomicBool::new(false),
            )
            .unwrap();
            let last = &delivered[1];
            assert_eq!(last.size, [96, 72]);
            assert_eq!(last.totals, reference.totals);
            assert_eq!(last.heat_max, reference.heat_max);
            let expected = ColorImage::from_rgb([96, 72], &to_srgb8(&reference));
            assert_eq!(*last.image, expected);
            // The depth for the overlay: the frame's, with the job's camera.
            let depth = DepthMap::from_frame(job.camera, [96, 72], 1, &reference.depth);
            assert_eq!(last.depth.as_deref(), depth.as_ref());
            assert_eq!(preview.depth.as_ref().map(|d| d.camera()), Some(job.camera));
        }
    }

    /// The web page's way, a tile per slice, delivers the frames the
    /// thread's way does, in the same order, and adapts the preview the same.
    #[test]
    fn passes_in_slices_equal_the_whole_run() {
        let scene = cornell();
        for aov in [Aov::Shaded, Aov::Tests] {
            let job = job(scene.clone(), aov);
            let mut whole = Vec::new();
            let mut threaded = Scheduler::default();
            assert!(threaded.run(&job, &AtomicBool::new(false), |r| whole.push(r)));
            let mut sliced = Scheduler::default();
            let mut passes = Passes::new(job.clone(), &sliced);
            let mut delivered = Vec::new();
            let mut slices = 0;
            while !passes.is_done() {
                slices += 1;
                // A budget of one tile per slice: the most slices there are.
                delivered.extend(passes.step(&mut sliced, || true));
                assert!(slices < 1000, "the passes never finish");
            }
            // 96 × 72 in 16-pixel tiles is 6 × 5 tiles at full resolution;
            // the 8-pixel preview's tiles are 16 pixels too.
            assert_eq!(slices, 2 * 30);
            assert_eq!(delivered.len(), whole.len());
            for (a, b) in delivered.iter().zip(&whole) {
                assert_eq!(
                    (a.generation, a.downscale, a.size, a.totals, a.heat_max),
                    (b.generation, b.downscale, b.size, b.totals, b.heat_max)
                );
                assert_eq!(*a.image, *b.image);
                assert_eq!(a.depth, b.depth);
            }
            assert!(passes.step(&mut sliced, || false).is_none());
        }
    }

    #[test]
    fn preview_texels_are_the_block_rays() {
        let scene = cornell();
        let job = job(scene.clone(), Aov::Normal);
        let settings = RenderSettings {
            downscale: 8,
            ..job.settings
        };
        let frame = render(
            &scene,
            &job.camera,
            &settings,
            &|_, _| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        let rgb = to_srgb8(&frame);
        let small = decimate(&rgb, 96, 72, 8);
        for (by, bx) in [(0, 0), (3, 5), (8, 11)] {
            let i = ((by * 8) * 96 + bx * 8) * 3;
            let p = small.pixels[by * 12 + bx];
            assert_eq!([p.r(), p.g(), p.b()], [rgb[i], rgb[i + 1], rgb[i + 2]]);
        }
        // A size that is not a multiple of the block: partial edge blocks.
        assert_eq!(decimate(&vec![0; 10 * 7 * 3], 10, 7, 4).size, [3, 2]);
    }

    #[test]
    fn cancelling_stops_delivery() {
        let scene = cornell();
        let job = job(scene, Aov::Shaded);
        // Cancelled before it starts: nothing.
        let mut count = 0;
        let cancel = AtomicBool::new(true);
        assert!(!Scheduler::default().run(&job, &cancel, |_| count += 1));
        assert_eq!(count, 0);
        // Cancelled after the preview (as a camera move during the full
        // pass does): the preview only, and the job reports it did not end.
        let cancel = AtomicBool::new(false);
        let mut seen = Vec::new();
        let done = Scheduler::default().run(&job, &cancel, |r| {
            seen.push(r.downscale);
            cancel.store(true, Ordering::Relaxed);
        });
        assert!(!done);
        assert_eq!(seen, vec![8]);
    }
}
