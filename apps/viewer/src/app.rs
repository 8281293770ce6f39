//! The viewer's state and its egui UI: the side panel (scene, grid and
//! render figures; controls), the image with mouse controls and overlays,
//! opening files (argument, dialog, drag and drop), saving PNGs, and the
//! `--screenshot` mode that renders to completion, saves the window and
//! exits.
//!
//! Not from the paper, apart from what it shows: the §III counts per ray
//! and the grid of §II. Invariants: the UI thread never renders or builds
//! (it submits to `worker` and polls); a new view is submitted only when
//! the scene, camera, size or settings differ from the last one submitted;
//! the texture is written only when a finished pass arrives; a failed load
//! leaves the scene shown as it was; while a grid is rebuilt the old one
//! keeps rendering and the side panel shows the build's phase and fraction.
//!
//! The UI is one function, [`ViewerApp::frame_ui`], which eframe calls per
//! frame and egui's test harness (egui_kittest) calls in the tests below,
//! with real pointer, wheel and dropped-file input.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use anyhow::{Context, Result};
use eframe::egui::{
    self, Color32, ColorImage, PointerButton, Pos2, Rect, Sense, TextureHandle, TextureOptions,
    Vec2,
};
use glam::Vec3;
use grid_build::{BuildProgress, Resolution};
use grid_core::Structure;
use render::{Aov, MAX_DEPTH_LIMIT, RenderSettings, Scene, Totals, heat_colour};
use scene::{Camera, CameraArgs, Mesh, SceneStats, StructureChoice};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use crate::camera_panel::camera_section;
use crate::controls::{self, ViewSize, ZOOM_PER_POINT};
use crate::dialog::OpenDialog;
use crate::fly::{self, Fly};
use crate::overlay::{self, DepthMap, OverlayOptions, PickedRay, Projector};
use crate::scheduler::{PassResult, RenderJob};
use crate::view_command::{render_args, shell_line};
use crate::viewpoint::{Viewpoint, shared_viewpoint};
use crate::worker::{
    BuildRequest, BuildWorker, Built, GridAsk, GridInfo, Notify, RenderWorker, Source,
};

/// Largest n the resolution slider offers: 256³ voxels is already far past
/// the cost model's optimum for any scene that loads in a viewer.
const MAX_SLIDER_N: u32 = 256;

/// Default side panel width in points.
const PANEL_WIDTH: f32 = 330.0;

/// Rows of the picked ray's voxel table shown.
const PATH_ROWS: usize = 12;

/// What the app keeps between runs (besides the window, which eframe keeps).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub(crate) struct Persisted {
    /// The last scene file opened successfully.
    pub(crate) last_file: Option<PathBuf>,
    /// The overlay toggles.
    pub(crate) overlays: Option<OverlayOptions>,
    /// Orbit or fly, and the fly speed.
    pub(crate) fly: Option<Fly>,
    /// The viewpoint saved per scene file, where it opens.
    pub(crate) viewpoints: BTreeMap<PathBuf, Viewpoint>,
}

/// The settings the side panel edits, apart from the scene and the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Controls {
    /// What to render (its size is the view's, set per frame).
    pub(crate) settings: RenderSettings,
    /// Grid resolution chosen by the cost model, or `n`.
    pub(crate) auto_resolution: bool,
    /// The paper's n when not automatic.
    pub(crate) n: u32,
    /// Uniform, nested, or the default for the scene's size.
    pub(crate) structure: StructureChoice,
    /// Overlays on the image.
    pub(crate) overlays: OverlayOptions,
    /// A position for the first light instead of the scene's own.
    pub(crate) light: Option<Vec3>,
}

impl Default for Controls {
    fn default() -> Self {
        Controls {
            settings: RenderSettings::default(),
            auto_resolution: true,
            n: 32,
            structure: StructureChoice::Auto,
            overlays: OverlayOptions::default(),
            light: None,
        }
    }
}

impl Controls {
    /// The grid resolution asked for.
    pub(crate) fn resolution(&self) -> Resolution {
        if self.auto_resolution {
            Resolution::Auto
        } else {
            Resolution::Cubic(self.n)
        }
    }

    /// The grid asked for: resolution and structure.
    pub(crate) fn grid(&self) -> GridAsk {
        GridAsk {
            resolution: self.resolution(),
            structure: self.structure,
        }
    }
}

/// How the viewer was started.
#[derive(Debug, Clone, Default)]
pub(crate) struct Startup {
    /// The scene to open; the built-in one if `None`.
    pub(crate) scene: Option<PathBuf>,
    /// The grid resolution to start with.
    pub(crate) resolution: Resolution,
    /// The grid structure to start with (`--structure`).
    pub(crate) structure: StructureChoice,
    /// The view to start with.
    pub(crate) aov: Aov,
    /// Screenshot mode, if asked for.
    pub(crate) screenshot: Option<ScreenshotPlan>,
    /// The camera asked for on the command line (for the first scene).
    pub(crate) camera: CameraArgs,
    /// `--benchmark N`: render N full frames of an orbit, print the frame
    /// rate as JSON on stdout and exit.
    pub(crate) benchmark: Option<u32>,
}

/// `--benchmark`'s progress.
struct Benchmark {
    /// Full frames to time.
    frames: u32,
    /// Full frames timed so far.
    done: u32,
    /// When the first full frame (not timed) was on screen.
    started: Option<Instant>,
    /// The full passes' own render times, summed.
    render_ms: f64,
    /// Whether the report is out (the window takes a frame or two to close).
    reported: bool,
    /// Where main learns how it went.
    outcome: Arc<Mutex<Option<Result<(), String>>>>,
}

/// What `--benchmark` prints on stdout.
#[derive(Debug, Serialize)]
struct BenchmarkReport {
    /// Full frames timed.
    frames: u32,
    /// Wall time from the first full frame on screen to the last.
    seconds: f64,
    /// `frames / seconds`.
    fps: f64,
    /// The rendered image's size in pixels (the window less the panel).
    width: u32,
    /// Height.
    height: u32,
    /// Mean render time of a full pass alone (previews and display
    /// excluded), in milliseconds.
    full_pass_ms: f64,
}

/// `--screenshot`: what to do before saving the window and exiting.
#[derive(Debug, Clone, Default)]
pub(crate) struct ScreenshotPlan {
    /// The PNG to write (the JSON description goes next to it).
    pub(crate) path: PathBuf,
    /// UI frames to wait after the final pass is on screen.
    pub(crate) frames: u32,
    /// Click this image pixel first (render pixels), showing its ray.
    pub(crate) pick: Option<[f32; 2]>,
    /// Then orbit by this drag, in points, to see the ray from the side.
    pub(crate) orbit: Option<[f32; 2]>,
    /// Hide the overlays (for comparing with `gridtrace render`).
    pub(crate) no_overlays: bool,
    /// Give up after this many seconds.
    pub(crate) timeout_s: f64,
}

/// The scene shown.
struct Current {
    source: Source,
    mesh: Arc<Mesh>,
    stats: SceneStats,
    /// The scene with its own lights.
    base: Arc<Scene>,
    /// The scene rendered (lights as the controls say).
    scene: Arc<Scene>,
    grid: GridInfo,
    load_ms: f64,
    /// Changes whenever `scene` does.
    version: u64,
}

/// The image on screen.
struct Shown {
    generation: u64,
    downscale: u32,
    size: [u32; 2],
    heat_max: u32,
    aov: Aov,
}

/// The last full-resolution frame, for the figures and for saving.
struct Final {
    image: Arc<ColorImage>,
    totals: Totals,
    ms: f64,
    generation: u64,
}

/// A build the app is waiting for.
struct Pending {
    id: u64,
    what: String,
    started: Instant,
    grid: GridAsk,
}

/// What went on screen in screenshot mode, written next to the PNG so the
/// test can render the same view with `gridtrace render`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub(crate) struct ScreenshotInfo {
    /// The PNG of the whole window.
    pub(crate) png: String,
    /// Window size in pixels.
    pub(crate) window: [u32; 2],
    /// The rendered image's place in the window: x, y, width, height in
    /// pixels.
    pub(crate) image_rect: [u32; 4],
    /// The scene (`null` for the built-in one).
    pub(crate) scene: Option<String>,
    /// Camera eye.
    pub(crate) eye: [f32; 3],
    /// Camera target.
    pub(crate) target: [f32; 3],
    /// Camera up.
    pub(crate) up: [f32; 3],
    /// Vertical field of view in degrees.
    pub(crate) fov: f32,
    /// The AOV's name.
    pub(crate) aov: String,
    /// Bounces.
    pub(crate) max_depth: u32,
    /// Shadow rays.
    pub(crate) shadows: bool,
    /// Reflections.
    pub(crate) reflections: bool,
    /// Refraction.
    pub(crate) refraction: bool,
    /// The grid resolution used (nx, ny, nz; a nested grid's top level).
    pub(crate) resolution: [u32; 3],
    /// The grid's structure, uniform or nested.
    pub(crate) structure: String,
    /// The arguments of the `gridtrace render` command the panel copies for
    /// this view (writing `view.png`).
    pub(crate) command: Vec<String>,
}

/// Screenshot mode's progress.
struct Screenshot {
    plan: ScreenshotPlan,
    started: Instant,
    picked: bool,
    frames_left: u32,
    requested: bool,
    image: Arc<Mutex<Option<Arc<ColorImage>>>>,
    /// The image rectangle and render size of the last frame drawn.
    rect_px: [u32; 4],
    /// Where main learns how it went.
    outcome: Arc<Mutex<Option<Result<(), String>>>>,
}

/// The viewer.
pub(crate) struct ViewerApp {
    controls: Controls,
    current: Option<Current>,
    camera: Camera,
    view: ViewSize,
    render_size: [u32; 2],
    worker: RenderWorker,
    builder: BuildWorker,
    pending: Option<Pending>,
    generation: u64,
    submitted: Option<(u64, Camera, RenderSettings)>,
    scene_versions: u64,
    texture: Option<TextureHandle>,
    shown: Option<Shown>,
    /// The depth of the image shown, for hiding overlay lines behind it.
    depth: Option<Arc<DepthMap>>,
    last_final: Option<Final>,
    preview_ms: Option<(u32, f64)>,
    picked: Option<PickedRay>,
    error: Option<String>,
    status: Option<String>,
    dialog: OpenDialog,
    save_path: String,
    last_file: Option<PathBuf>,
    screenshot: Option<Screenshot>,
    /// Orbit or fly.
    fly: Fly,
    /// Saved viewpoints per scene file.
    viewpoints: BTreeMap<PathBuf, Viewpoint>,
    /// The command-line camera, until the first scene is in.
    startup_camera: Option<CameraArgs>,
    /// The last command line copied.
    copied: Option<String>,
    benchmark: Option<Benchmark>,
    /// The browser's file picker and dropped files.
    #[cfg(target_arch = "wasm32")]
    uploads: crate::upload::Uploads,
}

impl ViewerApp {
    /// Starts the worker threads and the first load, with the state
    /// remembered from the last run (none in screenshot mode).
    pub(crate) fn new(
        cc: &eframe::CreationContext<'_>,
        startup: Startup,
        outcome: Arc<Mutex<Option<Result<(), String>>>>,
    ) -> Result<ViewerApp> {
        let persisted: Persisted = if startup.screenshot.is_some() || startup.benchmark.is_some() {
            Persisted::default()
        } else {
            cc.storage
                .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
                .unwrap_or_default()
        };
        ViewerApp::with_context(cc.egui_ctx.clone(), persisted, startup, outcome)
    }

    /// [`ViewerApp::new`] without eframe: the workers ask `ctx` for a
    /// repaint when they have something (egui's test harness drives the
    /// app through this and [`ViewerApp::frame_ui`]).
    pub(crate) fn with_context(
        ctx: egui::Context,
        persisted: Persisted,
        startup: Startup,
        outcome: Arc<Mutex<Option<Result<(), String>>>>,
    ) -> Result<ViewerApp> {
        #[cfg(target_arch = "wasm32")]
        let uploads = crate::upload::Uploads::new(&ctx);
        let notify: Notify = Arc::new(move || ctx.request_repaint());
        let worker = RenderWorker::start(notify.clone())?;
        let mut builder = BuildWorker::start(notify)?;
        let mut controls = Controls {
            auto_resolution: startup.resolution == Resolution::Auto,
            structure: startup.structure,
            overlays: persisted.overlays.unwrap_or_default(),
            ..Controls::default()
        };
        controls.settings.aov = startup.aov;
        match startup.resolution {
            Resolution::Cubic(n) => controls.n = n,
            Resolution::PerAxis(r) => controls.n = r.into_iter().max().unwrap_or(32),
            Resolution::Auto => {}
        }
        let source = startup.scene.map_or(Source::BuiltIn, Source::File);
        let what = format!("loading {}", source.name());
        let grid = GridAsk {
            resolution: startup.resolution,
            structure: startup.structure,
        };
        let id = builder.submit(BuildRequest::Load { source, grid });
        let folder = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        let benchmark = startup.benchmark.map(|frames| Benchmark {
            frames: frames.max(1),
            done: 0,
            started: None,
            render_ms: 0.0,
            reported: false,
            outcome: outcome.clone(),
        });
        let screenshot = startup.screenshot.map(|plan| {
            if plan.no_overlays {
                controls.overlays = OverlayOptions {
                    bounds: false,
                    wireframe: false,
                    path: false,
                };
            }
            Screenshot {
                plan,
                started: Instant::now(),
                picked: false,
                frames_left: 0,
                requested: false,
                image: Arc::new(Mutex::new(None)),
                rect_px: [0; 4],
                outcome,
            }
        });
        Ok(ViewerApp {
            controls,
            current: None,
            camera: scene::default_camera(),
            view: ViewSize {
                width: 640.0,
                height: 480.0,
            },
            render_size: [0, 0],
            worker,
            builder,
            pending: Some(Pending {
                id,
                what,
                started: Instant::now(),
                grid,
            }),
            generation: 0,
            submitted: None,
            scene_versions: 0,
            texture: None,
            shown: None,
            depth: None,
            last_final: None,
            preview_ms: None,
            picked: None,
            error: None,
            status: None,
            dialog: OpenDialog::new(folder),
            save_path: "gridtrace-view.png".into(),
            last_file: persisted.last_file,
            screenshot,
            fly: persisted.fly.unwrap_or_default(),
            viewpoints: persisted.viewpoints,
            startup_camera: Some(startup.camera),
            copied: None,
            benchmark,
            #[cfg(target_arch = "wasm32")]
            uploads,
        })
    }

    /// Loads `source` in the background; the scene shown stays until it
    /// is ready (and stays if it fails).
    fn open(&mut self, source: Source) {
        self.error = None;
        self.load(source);
    }

    /// Queues the load of `source`, leaving any error shown.
    fn load(&mut self, source: Source) {
        let what = format!("loading {}", source.name());
        let grid = self.controls.grid();
        let id = self.builder.submit(BuildRequest::Load { source, grid });
        self.pending = Some(Pending {
            id,
            what,
            started: Instant::now(),
            grid,
        });
    }

    /// Starts a rebuild if the grid asked for (resolution and structure)
    /// is neither the one shown nor the one being built.
    fn maybe_rebuild(&mut self) {
        let wanted = self.controls.grid();
        let Some(current) = &self.current else {
            return;
        };
        let building = self.pending.as_ref().map(|p| p.grid);
        if building == Some(wanted) || (building.is_none() && current.grid.asked == wanted) {
            return;
        }
        let id = self.builder.submit(BuildRequest::Rebuild {
            mesh: current.mesh.clone(),
            source: current.source.clone(),
            grid: wanted,
        });
        let structure = wanted.structure.resolve(current.stats.count);
        self.pending = Some(Pending {
            id,
            what: format!(
                "building the {} grid at {}",
                structure.name(),
                wanted.resolution
            ),
            started: Instant::now(),
            grid: wanted,
        });
    }

    /// The scene rendered, from the scene's own one and the light control.
    fn lit(&mut self) {
        let Some(current) = &mut self.current else {
            return;
        };
        let mut lights = current.base.lights().to_vec();
        if let (Some(position), Some(first)) = (self.controls.light, lights.first_mut()) {
            first.position = position;
        }
        current.scene = Arc::new(
            (*current.base)
                .clone()
                .with_lights(lights)
                .with_headlight(current.base.headlight()),
        );
        self.scene_versions += 1;
        current.version = self.scene_versions;
    }

    fn install(&mut self, built: Built) {
        let Built {
            source,
            mesh,
            stats,
            scene,
            grid,
            load_ms,
            rebuild,
        } = built;
        if !rebuild {
            self.camera = self.home(&source, scene.bounds());
            if let Some(given) = self.startup_camera.take() {
                match given.camera(self.camera) {
                    Ok(c) => self.camera = c,
                    Err(e) => self.error = Some(format!("bad camera on the command line: {e}")),
                }
            }
            self.picked = None;
            // The old scene's surfaces hide nothing of the new one's.
            self.depth = None;
            self.controls.light = None;
            if let Source::File(p) = &source {
                self.last_file = Some(p.clone());
            }
            self.status = Some(format!("opened {}", source.name()));
        }
        let load_ms = if rebuild {
            self.current.as_ref().map_or(0.0, |c| c.load_ms)
        } else {
            load_ms
        };
        if let Some(p) = &self.picked {
            // The same ray through the new grid.
            self.picked = Some(PickedRay::trace(scene.grid(), p.ray, p.pixel));
        }
        self.current = Some(Current {
            source,
            mesh,
            stats,
            base: scene.clone(),
            scene,
            grid,
            load_ms,
            version: 0,
        });
        self.lit();
    }

    /// Takes in what the threads finished.
    fn poll(&mut self, ctx: &egui::Context) {
        for (id, result) in self.builder.poll() {
            if self.pending.as_ref().is_none_or(|p| p.id != id) {
                continue;
            }
            self.pending = None;
            match result {
                Ok(built) => self.install(built),
                Err(e) => {
                    self.error = Some(e);
                    if self.current.is_none() {
                        // Nothing to keep showing (a bad file on the
                        // command line): show the built-in scene under
                        // the error instead of an empty window.
                        self.load(Source::BuiltIn);
                    }
                }
            }
        }
        for pass in self.worker.poll() {
            self.show(ctx, pass);
        }
    }

    /// Uploads a finished pass: the only texture write there is.
    fn show(&mut self, ctx: &egui::Context, pass: PassResult) {
        if self
            .shown
            .as_ref()
            .is_some_and(|s| s.generation > pass.generation)
        {
            return;
        }
        let image = egui::ImageData::Color(pass.image.clone());
        // Nearest filtering: a preview's texels are its blocks, and the full
        // frame is drawn one texel per pixel. No mipmaps.
        let options = TextureOptions::NEAREST;
        match &mut self.texture {
            Some(t) => t.set(image, options),
            None => self.texture = Some(ctx.load_texture("render", image, options)),
        }
        if pass.downscale == 1 {
            self.last_final = Some(Final {
                image: pass.image,
                totals: pass.totals,
                ms: pass.ms,
                generation: pass.generation,
            });
        } else {
            self.preview_ms = Some((pass.downscale, pass.ms));
        }
        self.depth = pass.depth;
        self.shown = Some(Shown {
            generation: pass.generation,
            downscale: pass.downscale,
            size: pass.size,
            heat_max: pass.heat_max,
            aov: pass.aov,
        });
    }

    /// Submits the view if anything about it changed.
    fn submit_if_changed(&mut self) {
        let Some(current) = &self.current else {
            return;
        };
        let [w, h] = self.render_size;
        if w == 0 || h == 0 {
            return;
        }
        let settings = RenderSettings {
            width: w,
            height: h,
            downscale: 1,
            ..self.controls.settings
        };
        let key = (current.version, self.camera, settings);
        if self.submitted == Some(key) {
            return;
        }
        self.generation += 1;
        self.submitted = Some(key);
        self.worker.submit(RenderJob {
            generation: self.generation,
            scene: current.scene.clone(),
            camera: self.camera,
            settings,
        });
    }

    fn handle_dropped_files(&mut self, ctx: &egui::Context) {
        // A browser gives dropped and picked files as names and bytes, read
        // asynchronously, not as paths.
        #[cfg(target_arch = "wasm32")]
        match self.uploads.poll(ctx) {
            Some(Ok(upload)) => self.open(Source::Upload(Arc::new(upload))),
            Some(Err(e)) => self.error = Some(e),
            None => {}
        }
        #[cfg(not(target_arch = "wasm32"))]
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(file) = dropped.first() {
            let path = file.path().to_path_buf();
            if path.as_os_str().is_empty() {
                self.error = Some("the dropped file has no path".into());
            } else {
                self.open(Source::File(path));
            }
        }
    }

    fn handle_keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (frame, reset, toggle) = ctx.input(|i| {
            (
                i.key_pressed(egui::Key::F),
                i.key_pressed(egui::Key::R),
                i.key_pressed(egui::Key::V),
            )
        });
        if toggle {
            self.fly.on = !self.fly.on;
        }
        let Some(current) = &self.current else {
            return;
        };
        let bounds = current.scene.bounds();
        if frame {
            self.camera = controls::frame_all(&self.camera, bounds, self.view);
        }
        if reset {
            let source = current.source.clone();
            self.camera = self.home(&source, bounds);
        }
        if self.fly.on {
            let (motion, dt, fast) =
                ctx.input(|i| (fly::keys_motion(i), i.stable_dt, i.modifiers.shift));
            if motion != Vec3::ZERO {
                let boost = if fast { fly::FAST_FACTOR } else { 1.0 };
                let step = self.fly.speed(bounds) * boost * dt.clamp(0.0, fly::MAX_STEP_S);
                fly::fly(&mut self.camera, motion, step);
                // Keep moving while the key is held, without waiting for
                // other input.
                ctx.request_repaint();
            }
        }
    }

    /// Where `source` opens (and R returns to): its saved viewpoint, else
    /// its shared ray sets' camera if inside its box, else the framing view
    /// (the classic one for the built-in scene).
    fn home(&self, source: &Source, bounds: grid_core::Aabb) -> Camera {
        if let Source::File(path) = source {
            if let Some(c) = self.viewpoints.get(path).and_then(Viewpoint::camera) {
                return c;
            }
            if let Some(c) = shared_viewpoint(path, bounds) {
                return c;
            }
        }
        controls::home(*source == Source::BuiltIn, bounds, self.view)
    }

    /// The `gridtrace render` arguments for the view shown, writing
    /// `output`.
    fn view_args(&self, output: &str) -> Option<Vec<String>> {
        let current = self.current.as_ref()?;
        let scene = current.source.command_path();
        let [width, height] = self.render_size;
        let settings = RenderSettings {
            width,
            height,
            ..self.controls.settings
        };
        let grid = current.scene.grid();
        Some(render_args(
            scene.as_deref(),
            &self.camera,
            &settings,
            grid.structure(),
            grid.spec().resolution(),
            output,
        ))
    }

    /// The camera section of the panel, and what its buttons do.
    fn camera_ui(&mut self, ui: &mut egui::Ui) {
        let Some(current) = &self.current else {
            return;
        };
        let speed = self.fly.speed(current.scene.bounds());
        // Viewpoints are saved per file on disk (not for the built-in
        // scene or a browser's upload).
        let file = if let Source::File(p) = &current.source {
            Some(p.clone())
        } else {
            None
        };
        let saved = file
            .as_ref()
            .is_some_and(|f| self.viewpoints.contains_key(f));
        let line = self
            .view_args("view.png")
            .map(|a| shell_line(&a))
            .unwrap_or_default();
        let clicks = camera_section(ui, &mut self.fly, &self.camera, speed, saved, &line);
        if clicks.copy {
            ui.ctx().copy_text(line.clone());
            self.status = Some(format!("copied: {line}"));
            self.copied = Some(line);
        }
        match file {
            Some(f) if clicks.save => {
                self.viewpoints.insert(f, Viewpoint::of(&self.camera));
                self.status = Some("viewpoint saved: the scene opens here".into());
            }
            Some(f) if clicks.forget => {
                self.viewpoints.remove(&f);
            }
            None if clicks.save => {
                self.status = Some("the built-in scene always opens at its classic view".into());
            }
            _ => {}
        }
    }

    /// Saves the last full-resolution frame as a PNG.
    fn save_png(&mut self) {
        let path = PathBuf::from(self.save_path.trim());
        let result = match &self.last_final {
            Some(f) => save_color_image(&f.image, &path),
            None => Err(anyhow::anyhow!("no finished image to save yet")),
        };
        match result {
            Ok(()) => self.status = Some(format!("saved {}", path.display())),
            Err(e) => self.error = Some(format!("{e:#}")),
        }
    }

    /// The image area: texture, mouse controls, overlays.
    fn image_ui(&mut self, ui: &mut egui::Ui) {
        let ppp = ui.ctx().pixels_per_point();
        let avail = ui.available_rect_before_wrap();
        // Whole physical pixels, so the full frame lands one texel per pixel.
        let min_px = (avail.min.to_vec2() * ppp).round();
        let size_px = ((avail.max.to_vec2() * ppp).floor() - min_px).max(Vec2::splat(1.0));
        let rect = Rect::from_min_size((min_px / ppp).to_pos2(), size_px / ppp);
        self.render_size = [size_px.x as u32, size_px.y as u32];
        self.view = ViewSize {
            width: rect.width(),
            height: rect.height(),
        };
        if let Some(s) = &mut self.screenshot {
            s.rect_px = [
                min_px.x as u32,
                min_px.y as u32,
                size_px.x as u32,
                size_px.y as u32,
            ];
        }
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_rgb(5, 6, 9));
        if let (Some(texture), Some(shown)) = (&self.texture, &self.shown) {
            // A preview texel covers k × k pixels; the last row and column
            // of blocks may stick out of the image.
            let k = shown.downscale as f32;
            let [tw, th] = texture.size();
            let uv = Rect::from_min_max(
                Pos2::ZERO,
                Pos2::new(
                    (shown.size[0] as f32 / (tw as f32 * k)).min(1.0),
                    (shown.size[1] as f32 / (th as f32 * k)).min(1.0),
                ),
            );
            painter.image(texture.id(), rect, uv, Color32::WHITE);
        }
        self.camera_input(ui, &response, rect, ppp);
        if let Some(current) = &self.current {
            let projector = Projector::new(self.camera, rect);
            overlay::draw(
                &painter,
                &projector,
                current.scene.grid().spec(),
                current.grid.occupied.as_deref(),
                self.picked.as_ref(),
                self.depth.as_deref(),
                self.controls.overlays,
            );
        }
        if self.current.is_none() && self.pending.is_some() {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "loading…",
                egui::FontId::proportional(20.0),
                Color32::LIGHT_GRAY,
            );
        }
    }

    fn camera_input(&mut self, ui: &egui::Ui, response: &egui::Response, rect: Rect, ppp: f32) {
        let shift = ui.input(|i| i.modifiers.shift);
        let delta = response.drag_delta();
        // Two fingers on a touch screen pan (a pinch zooms, through
        // `zoom_delta` below); the first finger's drag is then no orbit.
        let touch = ui.input(|i| i.multi_touch());
        if let Some(t) = touch.filter(|_| response.hovered() || response.dragged()) {
            let d = t.translation_delta;
            controls::pan(&mut self.camera, self.view, d.x, d.y);
        } else if self.fly.on && response.dragged_by(PointerButton::Primary) {
            // Mouse look while the button is held; Shift flies faster.
            fly::look(&mut self.camera, delta.x, delta.y);
        } else if response.dragged_by(PointerButton::Primary) && !shift {
            controls::orbit(&mut self.camera, delta.x, delta.y);
        } else if response.dragged_by(PointerButton::Secondary)
            || response.dragged_by(PointerButton::Middle)
            || (response.dragged_by(PointerButton::Primary) && shift)
        {
            controls::pan(&mut self.camera, self.view, delta.x, delta.y);
        }
        if let Some(pos) = response.hover_pos() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            if self.fly.on {
                // The wheel sets the speed in fly mode.
                self.fly.scroll(scroll);
                return self.click(response, rect, ppp);
            }
            let factor = ZOOM_PER_POINT.powf(scroll) * zoom;
            if factor != 1.0 {
                let cursor = [pos.x - rect.min.x, pos.y - rect.min.y];
                controls::zoom_towards(&mut self.camera, self.view, cursor, factor);
            }
        }
        self.click(response, rect, ppp);
    }

    /// A click on the image picks its pixel's ray.
    fn click(&mut self, response: &egui::Response, rect: Rect, ppp: f32) {
        if response.clicked_by(PointerButton::Primary)
            && let Some(pos) = response.interact_pointer_pos()
        {
            let pixel = [(pos.x - rect.min.x) * ppp, (pos.y - rect.min.y) * ppp];
            self.pick(pixel);
        }
    }

    /// Picks the ray through `pixel` (render pixels).
    fn pick(&mut self, pixel: [f32; 2]) {
        let Some(current) = &self.current else {
            return;
        };
        let [w, h] = self.render_size;
        let ray = self.camera.ray(pixel[0], pixel[1], w, h);
        self.picked = Some(PickedRay::trace(current.scene.grid(), ray, pixel));
        self.controls.overlays.path = true;
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("gridtrace viewer");
        if let Some(notice) = self.builder.notice() {
            ui.weak(notice);
        }
        if let Some(e) = &self.error {
            ui.colored_label(ui.visuals().error_fg_color, e);
            if ui.small_button("dismiss").clicked() {
                self.error = None;
            }
        }
        if let Some(p) = &self.pending {
            let elapsed = p.started.elapsed().as_secs_f64();
            match self.builder.progress(p.id) {
                // The grid build reports its phase and fraction; the old
                // grid keeps rendering meanwhile.
                // Truncated (in full on hover): a long path would otherwise
                // widen the panel for good (it keeps the widest content).
                Some(progress) => {
                    ui.add(egui::Label::new(format!("{} … {elapsed:.1} s", p.what)).truncate());
                    ui.add(progress_bar(&progress));
                }
                // Reading the file (or waiting for the build thread): no
                // fraction to show yet.
                None => {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.add(egui::Label::new(format!("{} … {elapsed:.1} s", p.what)).truncate());
                    });
                }
            }
            // Keep the elapsed time moving.
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(100));
        }
        self.file_section(ui);
        if let Some(current) = &self.current {
            scene_section(ui, current);
            grid_section(ui, current);
        }
        self.render_section(ui);
        self.camera_ui(ui);
        ui.separator();
        let before = self.controls;
        let heat_max = self
            .shown
            .as_ref()
            .filter(|s| s.aov.is_heatmap())
            .map(|s| s.heat_max);
        controls_ui(ui, &mut self.controls, heat_max);
        self.light_ui(ui);
        if self.controls.light != before.light {
            self.lit();
        }
        self.ray_section(ui);
        ui.separator();
        ui.collapsing("Mouse and keys", |ui| {
            ui.label("Left drag: orbit · right/middle or shift+left drag: pan");
            ui.label("Wheel: zoom towards the cursor · F: frame all · R: reset view");
            ui.label("V: fly mode · WASD/arrows: move · Q/E or Ctrl/Space: down/up");
            ui.label("Fly: left drag looks around · wheel: speed · Shift: faster");
            ui.label("Touch: one finger orbits, two pan, a pinch zooms");
            ui.label("Click: show that pixel's ray through the grid, then orbit to see it");
            ui.label("Drop an .obj file on the window to open it");
        });
    }

    fn file_section(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            if ui.button("Open…").clicked() {
                #[cfg(target_arch = "wasm32")]
                self.uploads.pick();
                #[cfg(not(target_arch = "wasm32"))]
                self.dialog.show_at(self.last_file.clone().as_deref());
            }
            if ui.button("Built-in scene").clicked() {
                self.open(Source::BuiltIn);
            }
            if let Some(last) = self.last_file.clone()
                && ui
                    .button("Reopen last")
                    .on_hover_text(last.display().to_string())
                    .clicked()
            {
                self.open(Source::File(last));
            }
        });
        ui.horizontal(|ui| {
            let label = ui.label("PNG");
            ui.add(egui::TextEdit::singleline(&mut self.save_path).desired_width(150.0))
                .labelled_by(label.id);
            if ui
                .add_enabled(self.last_final.is_some(), egui::Button::new("Save PNG"))
                .clicked()
            {
                self.save_png();
            }
        });
        if let Some(s) = &self.status {
            ui.weak(s);
        }
    }

    fn render_section(&self, ui: &mut egui::Ui) {
        egui::CollapsingHeader::new("Render")
            .default_open(true)
            .show(ui, |ui| {
                let [w, h] = self.render_size;
                ui.label(format!("{w} × {h} pixels"));
                match &self.last_final {
                    Some(f) => {
                        let t = f.totals;
                        let per = |x: u64| x as f64 / t.counted_rays.max(1) as f64;
                        let current = f.generation == self.generation;
                        ui.label(format!(
                            "frame time {:.1} ms ({:.1} fps){}",
                            f.ms,
                            1e3 / f.ms.max(1e-9),
                            if current { "" } else { " (refining…)" }
                        ));
                        ui.label(format!(
                            "{:.2} Mrays/s ({} rays, {} primary)",
                            t.rays as f64 / f.ms.max(1e-9) / 1e3,
                            t.rays,
                            t.primary_rays
                        ));
                        if t.counted_rays > 0 {
                            ui.label(format!(
                                "per primary ray: {:.2} voxels stepped, {:.2} intersection tests",
                                per(t.voxels_stepped),
                                per(t.intersection_tests)
                            ));
                        } else {
                            ui.weak("steps and tests per ray: counted in the heatmap views");
                        }
                    }
                    None => {
                        ui.weak("rendering…");
                    }
                }
                if let Some((k, ms)) = self.preview_ms {
                    ui.weak(format!("preview: 1 ray per {k}×{k} pixels, {ms:.1} ms"));
                }
            });
    }

    fn light_ui(&mut self, ui: &mut egui::Ui) {
        let Some(current) = &self.current else {
            return;
        };
        let Some(own) = current.base.lights().first().map(|l| l.position) else {
            ui.weak("no lights");
            return;
        };
        let bounds = current.scene.bounds();
        let speed = bounds.extent().max_element() / 200.0;
        let mut moved = self.controls.light.is_some();
        ui.horizontal(|ui| {
            ui.checkbox(&mut moved, "Move light");
            if moved {
                let mut p = self.controls.light.unwrap_or(own);
                for c in 0..3 {
                    ui.add(egui::DragValue::new(&mut p[c]).speed(speed).max_decimals(3));
                }
                self.controls.light = Some(p);
            } else {
                self.controls.light = None;
            }
        });
    }

    fn ray_section(&mut self, ui: &mut egui::Ui) {
        let Some(picked) = &self.picked else {
            ui.weak("Click the image to see a ray's path through the grid.");
            return;
        };
        let mut clear = false;
        let nested = self
            .current
            .as_ref()
            .is_some_and(|c| c.scene.grid().structure() == Structure::Nested);
        egui::CollapsingHeader::new("Picked ray (Figure 1)")
            .default_open(true)
            .show(ui, |ui| {
                ui.label(format!(
                    "pixel ({:.0}, {:.0})",
                    picked.pixel[0], picked.pixel[1]
                ));
                match picked.hit {
                    Some((t, primitive, p)) => ui.label(format!(
                        "hit {} at t = {t:.4}, ({:.3}, {:.3}, {:.3})",
                        self.current
                            .as_ref()
                            .map_or(format!("primitive {primitive}"), |c| hit_name(
                                &c.scene, primitive
                            )),
                        p.x,
                        p.y,
                        p.z
                    )),
                    None => ui.label("misses the scene"),
                };
                ui.label(format!(
                    "{} voxels stepped{}, {} with objects, {} objects listed",
                    picked.path.len(),
                    if picked.truncated { " (cut)" } else { "" },
                    picked.full_voxels(),
                    picked.listed_objects()
                ));
                if nested {
                    ui.weak(
                        "nested grid: the path is the walk's sub-voxels (voxel.sub); \
                         the voxels overlay shows the top level",
                    );
                }
                egui::Grid::new("path").striped(true).show(ui, |ui| {
                    ui.strong("voxel");
                    ui.strong("objects");
                    ui.strong("t in");
                    ui.end_row();
                    for v in picked.path.iter().take(PATH_ROWS) {
                        ui.monospace(overlay::visit_name(v));
                        ui.monospace(v.objects.to_string());
                        ui.monospace(format!("{:.3}", v.t_enter));
                        ui.end_row();
                    }
                });
                if picked.path.len() > PATH_ROWS {
                    ui.weak(format!("… {} more", picked.path.len() - PATH_ROWS));
                }
                for (colour, meaning) in overlay::LEGEND {
                    ui.horizontal(|ui| {
                        let (r, _) = ui.allocate_exact_size(Vec2::new(14.0, 10.0), Sense::hover());
                        ui.painter().rect_filled(r, 2.0, colour);
                        ui.label(meaning);
                    });
                }
                clear = ui.button("Clear ray").clicked();
            });
        if clear {
            self.picked = None;
        }
    }

    /// Screenshot mode: once the final frame is on screen, waits the
    /// frames asked for, takes the window's image, saves it and closes.
    fn screenshot_step(&mut self, ctx: &egui::Context) {
        let finished = self.pending.is_none()
            && self.current.is_some()
            && self.submitted.is_some()
            && self
                .shown
                .as_ref()
                .is_some_and(|s| s.generation == self.generation && s.downscale == 1);
        let Some(s) = &mut self.screenshot else {
            return;
        };
        ctx.request_repaint();
        if s.started.elapsed().as_secs_f64() > s.plan.timeout_s {
            let message = format!("screenshot: gave up after {} s", s.plan.timeout_s);
            finish(ctx, &s.outcome, Err(message));
            return;
        }
        let taken = s
            .image
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take();
        if let Some(image) = taken {
            let result = self.write_screenshot(&image).map_err(|e| format!("{e:#}"));
            if let Some(s) = &self.screenshot {
                finish(ctx, &s.outcome, result);
            }
            return;
        }
        if !finished || s.requested {
            return;
        }
        if !s.picked {
            s.picked = true;
            let (pick, orbit) = (s.plan.pick, s.plan.orbit);
            s.frames_left = s.plan.frames;
            if let Some(pixel) = pick {
                self.pick(pixel);
            }
            if let Some([dx, dy]) = orbit {
                controls::orbit(&mut self.camera, dx, dy);
            }
            return;
        }
        if s.frames_left > 0 {
            s.frames_left -= 1;
            return;
        }
        s.requested = true;
        let slot = s.image.clone();
        let repaint = ctx.clone();
        ctx.request_screenshot(move |image| {
            *slot.lock().unwrap_or_else(PoisonError::into_inner) = Some(image);
            repaint.request_repaint();
        });
    }

    fn write_screenshot(&self, image: &ColorImage) -> Result<()> {
        let Some(s) = &self.screenshot else {
            return Ok(());
        };
        save_color_image(image, &s.plan.path)?;
        let c = &self.camera;
        let settings = self.controls.settings;
        let info = ScreenshotInfo {
            png: s.plan.path.display().to_string(),
            window: [image.size[0] as u32, image.size[1] as u32],
            image_rect: s.rect_px,
            scene: self.current.as_ref().and_then(|c| match &c.source {
                Source::File(p) => Some(p.display().to_string()),
                _ => None,
            }),
            eye: c.eye().to_array(),
            target: c.target().to_array(),
            up: c.up().to_array(),
            fov: c.vfov_deg(),
            aov: settings.aov.name().to_string(),
            max_depth: settings.max_depth,
            shadows: settings.shadows,
            reflections: settings.reflections,
            refraction: settings.refraction,
            resolution: self
                .current
                .as_ref()
                .map_or([0; 3], |c| c.scene.grid().spec().resolution()),
            structure: self
                .current
                .as_ref()
                .map_or("", |c| c.scene.grid().structure().name())
                .to_owned(),
            command: self.view_args("view.png").unwrap_or_default(),
        };
        let json_path = s.plan.path.with_extension("json");
        let json = serde_json::to_string_pretty(&info).context("describing the screenshot")?;
        std::fs::write(&json_path, json)
            .with_context(|| format!("writing {}", json_path.display()))?;
        Ok(())
    }
}

/// Records how screenshot mode ended and closes the window.
fn finish(
    ctx: &egui::Context,
    outcome: &Mutex<Option<Result<(), String>>>,
    result: Result<(), String>,
) {
    *outcome.lock().unwrap_or_else(PoisonError::into_inner) = Some(result);
    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
}

/// Writes an egui image as an RGB PNG.
pub(crate) fn save_color_image(image: &ColorImage, path: &Path) -> Result<()> {
    let rgb: Vec<u8> = image
        .pixels
        .iter()
        .flat_map(|p| [p.r(), p.g(), p.b()])
        .collect();
    image::save_buffer(
        path,
        &rgb,
        image.size[0] as u32,
        image.size[1] as u32,
        image::ColorType::Rgb8,
    )
    .with_context(|| format!("writing {}", path.display()))
}

fn scene_section(ui: &mut egui::Ui, current: &Current) {
    egui::CollapsingHeader::new("Scene")
        .default_open(true)
        .show(ui, |ui| {
            let s = &current.stats;
            ui.label(current.source.name());
            ui.label(format!(
                "N = {} primitives ({} in the file)",
                s.count, s.total
            ));
            ui.label(format!("α = {:.4e} (mean area)", s.mean_area));
            ui.label(format!(
                "χ = {:.4e} (mean circumference)",
                s.mean_circumference
            ));
            let b = current.scene.bounds();
            ui.label(format!(
                "bounds ({:.3}, {:.3}, {:.3}) – ({:.3}, {:.3}, {:.3})",
                b.min().x,
                b.min().y,
                b.min().z,
                b.max().x,
                b.max().y,
                b.max().z
            ));
            let headlight = if current.scene.headlight() == Vec3::ZERO {
                ""
            } else {
                " and the headlight"
            };
            ui.label(format!(
                "{} materials, {} lights{headlight}, loaded in {:.1} ms",
                current.mesh.materials().len(),
                current.scene.lights().len(),
                current.load_ms
            ));
        });
}

fn grid_section(ui: &mut egui::Ui, current: &Current) {
    egui::CollapsingHeader::new("Grid")
        .default_open(true)
        .show(ui, |ui| {
            let grid = current.scene.grid();
            let [nx, ny, nz] = grid.spec().resolution();
            let info = &current.grid;
            let structure = grid.structure();
            let why = match info.asked.structure {
                StructureChoice::Auto => format!(
                    "auto: the default for {} primitives",
                    current.stats.count
                ),
                asked => format!("asked {asked}"),
            };
            ui.label(format!("{} grid ({why})", structure.name()));
            let level = match structure {
                Structure::Uniform => "",
                Structure::Nested => "top level ",
            };
            ui.label(format!(
                "{level}{nx} × {ny} × {nz} = {} voxels (asked {}, model n = {:.1})",
                grid.spec().voxel_count(),
                info.asked.resolution,
                info.predicted.n
            ));
            match structure {
                Structure::Uniform => ui.label(format!(
                    "{} non-empty voxels, {} references (predicted {:.0})",
                    grid.occupied_voxels(),
                    grid.references(),
                    info.predicted.references
                )),
                Structure::Nested => ui.label(format!(
                    "{} top voxels cut into {} sub-voxels, {} of them listing objects; {} references",
                    grid.occupied_voxels(),
                    grid.sub_voxels(),
                    grid.listed_voxels(),
                    grid.references(),
                )),
            };
            let m = grid.memory_bytes();
            ui.label(format!(
                "memory {}: bit table {}, hash {}, references {}, objects {}",
                bytes(m.total()),
                bytes(m.bit_table),
                bytes(m.voxel_table),
                bytes(m.references),
                bytes(m.objects)
            ));
            ui.label(format!(
                "built in {:.1} ms; model predicts {:.0} ns per ray",
                info.build_ms, info.predicted.ns_per_ray
            ));
            for note in &info.notes {
                ui.weak(note);
            }
        });
}

/// The bar of a grid build: the whole build's fraction, labelled with the
/// phase running and how far it has got.
pub(crate) fn progress_bar(p: &BuildProgress) -> egui::ProgressBar {
    let attempt = if p.attempt > 1 {
        format!(" (attempt {})", p.attempt)
    } else {
        String::new()
    };
    egui::ProgressBar::new(p.done).text(format!(
        "{:.0}% · {} {:.0}%{attempt}",
        p.done * 100.0,
        p.phase.name(),
        p.phase_done * 100.0
    ))
}

/// A byte count with a binary unit.
fn bytes(b: usize) -> String {
    const UNITS: [&str; 4] = ["B", "KiB", "MiB", "GiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

/// What the structure choices mean (the panel's tooltip).
fn structure_help() -> String {
    format!(
        "auto: nested for scenes of {} primitives and more, uniform below (as gridtrace \
         --structure auto) · uniform: the paper's grid · nested: a coarse top level whose \
         voxels are cut into sub-grids of their own; n is the top level's",
        scene::NESTED_FROM_PRIMITIVES
    )
}

/// The render and grid controls: resolution, structure, view mode (with the heatmap
/// legend when `heat_max` is given), ray options and overlays.
pub(crate) fn controls_ui(ui: &mut egui::Ui, c: &mut Controls, heat_max: Option<u32>) {
    ui.horizontal(|ui| {
        ui.label("Grid");
        ui.radio_value(&mut c.auto_resolution, true, "auto");
        ui.radio_value(&mut c.auto_resolution, false, "n");
    });
    if !c.auto_resolution {
        // The rebuild starts when the slider is let go (see `App::ui`).
        ui.add(
            egui::Slider::new(&mut c.n, 1..=MAX_SLIDER_N)
                .logarithmic(true)
                .text("n"),
        );
    }
    ui.horizontal(|ui| {
        ui.label("Structure").on_hover_text(structure_help());
        for choice in [
            StructureChoice::Auto,
            StructureChoice::Uniform,
            StructureChoice::Nested,
        ] {
            ui.radio_value(&mut c.structure, choice, choice.name());
        }
    });
    egui::ComboBox::from_label("View")
        .selected_text(c.settings.aov.name())
        .show_ui(ui, |ui| {
            for aov in Aov::ALL {
                ui.selectable_value(&mut c.settings.aov, aov, aov.name());
            }
        });
    if let Some(max) = heat_max {
        legend(ui, max, c.settings.aov);
    }
    ui.checkbox(&mut c.settings.shadows, "Shadows");
    ui.checkbox(&mut c.settings.reflections, "Reflections");
    ui.checkbox(&mut c.settings.refraction, "Refraction");
    ui.add(egui::Slider::new(&mut c.settings.max_depth, 0..=MAX_DEPTH_LIMIT).text("depth limit"));
    ui.add(
        egui::Slider::new(&mut c.settings.exposure, 0.1..=8.0)
            .logarithmic(true)
            .text("exposure"),
    );
    ui.horizontal(|ui| {
        ui.label("Show");
        ui.checkbox(&mut c.overlays.bounds, "bounds");
        ui.checkbox(&mut c.overlays.wireframe, "voxels");
        ui.checkbox(&mut c.overlays.path, "ray");
    });
}

/// The heatmap's colour ramp from 0 to `max`.
fn legend(ui: &mut egui::Ui, max: u32, aov: Aov) {
    /// Slices of the drawn ramp: smooth to the eye at panel width.
    const SLICES: usize = 64;
    let what = match aov {
        Aov::Tests => "intersection tests",
        _ => "voxels stepped",
    };
    ui.label(format!("{what} per pixel"));
    let (rect, _) = ui.allocate_exact_size(
        Vec2::new(ui.available_width().min(260.0), 14.0),
        Sense::hover(),
    );
    let w = rect.width() / SLICES as f32;
    for i in 0..SLICES {
        let [r, g, b] = heat_colour((i as f32 + 0.5) / SLICES as f32);
        let slice = Rect::from_min_size(
            Pos2::new(rect.min.x + i as f32 * w, rect.min.y),
            Vec2::new(w + 0.5, rect.height()),
        );
        ui.painter()
            .rect_filled(slice, 0.0, Color32::from_rgb(r, g, b));
    }
    ui.horizontal(|ui| {
        ui.label("0");
        ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
            ui.label(max.to_string());
        });
    });
}

impl ViewerApp {
    /// One frame of the whole window: takes in the workers' results and
    /// dropped files, draws the side panel and the image (handling the
    /// mouse and keys), and submits what changed.
    pub(crate) fn frame_ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.poll(&ctx);
        self.handle_dropped_files(&ctx);
        if let Some(path) = self.dialog.ui(&ctx) {
            self.open(Source::File(path));
        }
        self.handle_keys(&ctx);
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(PANEL_WIDTH)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::CentralPanel::no_frame().show(ui, |ui| self.image_ui(ui));
        // Rebuild only once the slider is let go: a drag across it would
        // otherwise queue a build per step.
        if !ctx.input(|i| i.pointer.any_down()) {
            self.maybe_rebuild();
        }
        self.submit_if_changed();
        self.screenshot_step(&ctx);
        self.benchmark_step(&ctx);
    }

    /// `--benchmark`: each time the full frame of the view is on screen,
    /// orbits by 1/N of a turn; after N full frames (the first, before any
    /// move, is not timed) prints the rate and closes.
    fn benchmark_step(&mut self, ctx: &egui::Context) {
        let finished = self.pending.is_none()
            && self.submitted.is_some()
            && self
                .shown
                .as_ref()
                .is_some_and(|s| s.generation == self.generation && s.downscale == 1);
        let Some(b) = self.benchmark.as_mut().filter(|b| !b.reported) else {
            return;
        };
        ctx.request_repaint();
        if !finished {
            return;
        }
        match b.started {
            None => b.started = Some(Instant::now()),
            Some(start) => {
                b.done += 1;
                b.render_ms += self.last_final.as_ref().map_or(0.0, |f| f.ms);
                if b.done >= b.frames {
                    let seconds = start.elapsed().as_secs_f64();
                    let [width, height] = self.render_size;
                    let report = BenchmarkReport {
                        frames: b.done,
                        seconds,
                        fps: f64::from(b.done) / seconds.max(1e-9),
                        width,
                        height,
                        full_pass_ms: b.render_ms / f64::from(b.done),
                    };
                    let result = serde_json::to_string(&report)
                        .map(|json| println!("{json}"))
                        .map_err(|e| e.to_string());
                    b.reported = true;
                    finish(ctx, &b.outcome, result);
                    return;
                }
            }
        }
        let turn = std::f32::consts::TAU / b.frames as f32;
        controls::orbit(
            &mut self.camera,
            turn / controls::ORBIT_RADIANS_PER_POINT,
            0.0,
        );
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.screenshot.is_some() || self.benchmark.is_some() {
            return;
        }
        let persisted = Persisted {
            last_file: self.last_file.clone(),
            overlays: Some(self.controls.overlays),
            fly: Some(self.fly),
            viewpoints: self.viewpoints.clone(),
        };
        eframe::set_value(storage, eframe::APP_KEY, &persisted);
    }
}

/// What a hit's primitive is in the file: a triangle by its protocol
/// number, or a face traced whole as a polygon (the grid reports the mesh's
/// numbers, [`scene::Mesh::primitive`]).
fn hit_name(scene: &Scene, primitive: u32) -> String {
    match scene.mesh().primitive(primitive) {
        Some(scene::MeshPrimitive::Triangle(t)) => format!("triangle {t}"),
        Some(scene::MeshPrimitive::Face(f)) => format!("face {f}"),
        None => format!("primitive {primitive}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use grid_build::BuildPhase;
    use std::time::Duration;

    /// The picked-ray panel names the file's triangle or face.
    #[test]
    fn hit_names_are_the_mesh_numbers() {
        let mesh = scene::default_scene(&scene::LoadOptions::POLYGONS).unwrap();
        let triangles = mesh.triangle_count() as u32;
        let built =
            scene::MeshGrid::build(&mesh, "cornell", &scene::GridOptions::default()).unwrap();
        let scene = Scene::from_mesh_grid(built, mesh).unwrap();
        assert_eq!(hit_name(&scene, 5), "triangle 5");
        assert_eq!(hit_name(&scene, triangles + 2), "face 2");
        assert_eq!(
            hit_name(&scene, u32::MAX),
            format!("primitive {}", u32::MAX)
        );
    }

    /// Long enough for a load and a render on a loaded machine; only
    /// reached if the app is broken.
    const PATIENCE: Duration = Duration::from_secs(120);

    /// The harness window: room for the side panel and a 570-point image.
    const WINDOW: Vec2 = Vec2::new(900.0, 540.0);

    /// A point surely on the image (the central panel): the side panel
    /// takes the left [`PANEL_WIDTH`] points.
    const ON_IMAGE: Pos2 = Pos2::new(700.0, 270.0);

    /// A tetrahedron: four triangles.
    const TETRAHEDRON: &str =
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

    /// A file dropped on the window, as winit hands it to egui.
    #[derive(Debug)]
    struct DroppedPath(PathBuf);

    impl egui::DroppedFile for DroppedPath {
        fn path(&self) -> &Path {
            &self.0
        }

        fn bytes(&self) -> Result<Vec<u8>, String> {
            std::fs::read(&self.0).map_err(|e| e.to_string())
        }
    }

    /// The whole app in egui's test harness, started on the built-in
    /// scene with a small grid (quick to build).
    fn app_harness() -> Harness<'static, ViewerApp> {
        let startup = Startup {
            resolution: Resolution::Cubic(8),
            ..Startup::default()
        };
        let app = ViewerApp::with_context(
            egui::Context::default(),
            Persisted::default(),
            startup,
            Arc::new(Mutex::new(None)),
        )
        .unwrap();
        let mut harness = Harness::builder()
            .with_size(WINDOW)
            .build_ui_state(|ui, app: &mut ViewerApp| app.frame_ui(ui), app);
        wait_until(&mut harness, "the built-in scene", |a| {
            a.pending.is_none()
                && a.current
                    .as_ref()
                    .is_some_and(|c| c.source == Source::BuiltIn)
        });
        harness
    }

    /// Runs frames until `done` holds (the workers answer on their own
    /// threads), failing after [`PATIENCE`].
    fn wait_until(
        harness: &mut Harness<'_, ViewerApp>,
        what: &str,
        done: impl Fn(&ViewerApp) -> bool,
    ) {
        let start = Instant::now();
        loop {
            harness.step();
            if done(harness.state()) {
                return;
            }
            assert!(start.elapsed() < PATIENCE, "gave up waiting for {what}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// A left drag from [`ON_IMAGE`] in `steps` moves of `step` points.
    fn drag_right(h: &mut Harness<'static, ViewerApp>, step: Vec2, steps: u32) {
        h.hover_at(ON_IMAGE);
        h.drag_at(ON_IMAGE);
        for i in 1..=steps {
            h.hover_at(ON_IMAGE + step * i as f32);
        }
        h.drop_at(ON_IMAGE + step * steps as f32);
        h.step();
    }

    /// The angle between `a` and `b` seen along `up` (their parts
    /// perpendicular to it).
    fn turned_about_up(up: Vec3, a: Vec3, b: Vec3) -> f32 {
        let flat = |v: Vec3| (v - up * v.dot(up)).normalize();
        flat(a).dot(flat(b)).clamp(-1.0, 1.0).acos()
    }

    /// A drag of `steps` moves of `step` points turned the view by `turned`
    /// at `rate` radians per point: by the drag's length, all but what egui
    /// takes to tell a drag from a click (at most one step).
    fn assert_turn(turned: f32, step: f32, steps: u32, rate: f32) {
        let dragged = step * steps as f32;
        assert!(
            turned <= dragged * rate + 1e-4 && turned >= (dragged - step) * rate - 1e-4,
            "turned {turned} rad for a {dragged}-point drag"
        );
    }

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("viewer-app-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_dropped_file_opens_and_a_bad_one_keeps_the_scene() {
        let dir = scratch_dir("drop");
        let good = dir.join("tetrahedron.obj");
        std::fs::write(&good, TETRAHEDRON).unwrap();
        let bad = dir.join("bad.obj");
        std::fs::write(&bad, "v 0 0 0\nf 1 2 3 oops\n").unwrap();
        let mut h = app_harness();

        h.input_mut()
            .dropped_files
            .push(Arc::new(DroppedPath(good.clone())));
        wait_until(&mut h, "the dropped file", |a| {
            a.pending.is_none()
                && a.current
                    .as_ref()
                    .is_some_and(|c| c.source == Source::File(good.clone()))
        });
        let current = h.state().current.as_ref().unwrap();
        assert_eq!(current.stats.count, 4);
        assert!(h.state().error.is_none());
        assert_eq!(h.state().last_file.as_ref(), Some(&good));
        h.step();
        assert!(h.query_by_label_contains("opened").is_some());

        h.input_mut()
            .dropped_files
            .push(Arc::new(DroppedPath(bad.clone())));
        h.step();
        assert!(h.state().pending.is_some(), "the bad file is being loaded");
        wait_until(&mut h, "the bad file's error", |a| {
            a.pending.is_none() && a.error.is_some()
        });
        let app = h.state();
        let error = app.error.clone().unwrap();
        assert!(error.contains(&bad.display().to_string()), "{error}");
        // The scene shown is still the good one.
        let current = app.current.as_ref().unwrap();
        assert_eq!(current.source, Source::File(good.clone()));
        assert_eq!(current.stats.count, 4);
        assert_eq!(app.last_file.as_ref(), Some(&good));
        // And the error is in the window.
        h.step();
        assert!(h.query_by_label_contains(&error).is_some());
    }

    #[test]
    fn a_long_path_does_not_widen_the_panel() {
        // A path with no space to wrap at, longer than the panel is wide.
        let dir = scratch_dir(&"deep".repeat(30));
        let file = dir.join("tetrahedron.obj");
        std::fs::write(&file, TETRAHEDRON).unwrap();
        let mut h = app_harness();
        h.input_mut()
            .dropped_files
            .push(Arc::new(DroppedPath(file.clone())));
        wait_until(&mut h, "the file", |a| {
            a.pending.is_none()
                && a.current
                    .as_ref()
                    .is_some_and(|c| c.source == Source::File(file.clone()))
        });
        h.step();
        // The status line "opened PATH" wraps at the panel's edge, so it
        // shows the panel's width (before the fix, the loading line had
        // widened the panel to 880 of the window's 900 points).
        let edge = h.get_by_label_contains("opened").rect().max.x;
        assert!(edge <= PANEL_WIDTH, "the panel grew to {edge} points");
    }

    #[test]
    fn a_left_drag_orbits_and_the_wheel_zooms() {
        let mut h = app_harness();
        let before = h.state().camera;
        let (step, steps) = (Vec2::new(10.0, 0.0), 10);
        drag_right(&mut h, step, steps);
        let after = h.state().camera;
        assert_eq!(after.target(), before.target());
        assert!((after.distance() - before.distance()).abs() < 1e-4 * before.distance());
        // Dragging right turns the eye to the left about up, by the drag's
        // length in points (all but what egui takes to tell a drag from a
        // click, at most one step).
        assert!((after.eye() - before.eye()).dot(before.right()) < 0.0);
        let turned = turned_about_up(
            before.up(),
            before.eye() - before.target(),
            after.eye() - after.target(),
        );
        assert_turn(turned, step.x, steps, controls::ORBIT_RADIANS_PER_POINT);
        assert!(h.state().picked.is_none(), "a drag is not a click");

        // One wheel notch up, above the image's centre.
        let before = h.state().camera;
        let cursor = ON_IMAGE - Vec2::new(0.0, 100.0);
        h.hover_at(cursor);
        let notch = 50.0;
        h.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Point,
            delta: Vec2::new(0.0, notch),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Wheel,
            modifiers: egui::Modifiers::NONE,
        });
        // egui spreads a wheel step over a few frames (smooth scrolling).
        for _ in 0..40 {
            h.step();
        }
        let after = h.state().camera;
        let expected = 1.0 / ZOOM_PER_POINT.powf(notch);
        let ratio = after.distance() / before.distance();
        assert!(
            (ratio - expected).abs() < 1e-3,
            "distance × {ratio}, expected × {expected}"
        );
        assert!((after.forward() - before.forward()).length() < 1e-5);
        // Towards the cursor: the view slid up, to where the cursor is.
        assert!((after.target() - before.target()).dot(before.view_up()) > 0.0);
    }

    #[test]
    fn a_rebuild_shows_its_progress() {
        let mut h = Harness::new_ui_state(
            |ui, p: &mut BuildProgress| {
                ui.add(progress_bar(p));
            },
            BuildProgress {
                phase: BuildPhase::Sorting,
                phase_done: 0.0,
                done: 0.76,
                attempt: 2,
            },
        );
        h.run();
        assert!(
            h.query_by_label("76% · sorting references 0% (attempt 2)")
                .is_some()
        );
        // In the app: a new n is built in the background; the old grid is
        // shown until the new one is in.
        let mut h = app_harness();
        h.state_mut().controls.n = 12;
        h.step();
        assert!(h.state().pending.is_some());
        let shown = h
            .state()
            .current
            .as_ref()
            .unwrap()
            .scene
            .grid()
            .spec()
            .resolution();
        assert_eq!(shown, [8, 8, 8]);
        wait_until(&mut h, "the rebuilt grid", |a| a.pending.is_none());
        let current = h.state().current.as_ref().unwrap();
        assert_eq!(current.scene.grid().spec().resolution(), [12, 12, 12]);
        assert_eq!(current.grid.asked, GridAsk::at(Resolution::Cubic(12)));
    }

    #[test]
    fn the_structure_control_rebuilds_and_the_panel_names_it() {
        let mut h = app_harness();
        // The built-in scene is small: auto gives it the uniform grid.
        let grid = |h: &Harness<'static, ViewerApp>| {
            h.state().current.as_ref().unwrap().scene.grid().structure()
        };
        assert_eq!(grid(&h), Structure::Uniform);
        assert!(
            h.query_by_label_contains("uniform grid (auto: the default for")
                .is_some()
        );
        h.get_by_label("nested").scroll_to_me();
        for _ in 0..20 {
            h.step();
        }
        h.get_by_label("nested").click();
        h.step();
        assert_eq!(h.state().controls.structure, StructureChoice::Nested);
        wait_until(&mut h, "the nested grid", |a| {
            a.pending.is_none()
                && a.current
                    .as_ref()
                    .is_some_and(|c| c.scene.grid().structure() == Structure::Nested)
        });
        // The resolution asked stays (now the top level's).
        let current = h.state().current.as_ref().unwrap();
        assert_eq!(current.scene.grid().spec().resolution(), [8, 8, 8]);
        h.step();
        assert!(h.query_by_label("nested grid (asked nested)").is_some());
        assert!(h.query_by_label_contains("top level 8 × 8 × 8").is_some());
        // And the command the panel copies asks for it.
        let command = h.state().view_args("v.png").unwrap();
        let at = command.iter().position(|a| a == "--structure").unwrap();
        assert_eq!(command[at + 1], "nested");
    }

    #[test]
    fn clicking_the_controls_changes_the_settings() {
        let mut harness = Harness::new_ui_state(
            |ui, c: &mut Controls| controls_ui(ui, c, Some(17)),
            Controls::default(),
        );
        harness.get_by_label("Shadows").click();
        harness.get_by_label("Refraction").click();
        harness.run();
        let c = *harness.state();
        assert!(!c.settings.shadows && c.settings.reflections && !c.settings.refraction);
        // The view mode menu.
        harness.get_by_label("View").click();
        harness.run();
        harness.get_by_label("tests").click();
        harness.run();
        assert_eq!(harness.state().settings.aov, Aov::Tests);
        // Switching to a fixed n shows the slider; the legend shows its top.
        harness.get_by_label("n").click();
        harness.run();
        assert_eq!(harness.state().resolution(), Resolution::Cubic(32));
        assert!(harness.query_by_label("17").is_some());
        harness.get_by_label("bounds").click();
        harness.run();
        assert!(!harness.state().overlays.bounds);
    }

    /// Presses V, as a user switching to fly mode.
    fn fly_on(h: &mut Harness<'static, ViewerApp>) {
        assert!(!h.state().fly.on, "the app starts in orbit mode");
        h.key_press(egui::Key::V);
        h.step();
        assert!(h.state().fly.on, "V switches fly mode on");
    }

    #[test]
    fn holding_w_flies_forward_by_speed_times_time() {
        let mut h = app_harness();
        // In orbit mode W does nothing.
        let before = h.state().camera;
        h.key_down(egui::Key::W);
        h.step();
        h.key_up(egui::Key::W);
        h.step();
        assert_eq!(h.state().camera, before);

        fly_on(&mut h);
        let before = h.state().camera;
        let bounds = h.state().current.as_ref().unwrap().scene.bounds();
        let speed = h.state().fly.speed(bounds);
        // The harness steps 0.25 s per frame; a frame moves at most
        // MAX_STEP_S. W is down in the frame of its press and the four
        // after it, not in the frame of its release.
        h.key_down(egui::Key::W);
        h.step();
        for _ in 0..4 {
            h.step();
        }
        h.key_up(egui::Key::W);
        h.step();
        h.step();
        let after = h.state().camera;
        let expected = speed * 5.0 * fly::MAX_STEP_S;
        let moved = after.eye() - before.eye();
        assert!(
            (moved - before.forward() * expected).length() < 1e-4 * expected.max(1.0),
            "moved {moved:?}, expected {expected} along {:?}",
            before.forward()
        );
        assert!((after.forward() - before.forward()).length() < 1e-5);
        // Shift flies faster; Q goes down along up.
        // As winit reports it: Shift goes down, Q is pressed and released
        // with Shift held, Shift goes up; the harness runs a frame per event,
        // so Q is down in one frame, with Shift. (egui_kittest's
        // key_down_modifiers/key_up_modifiers release Shift again in the
        // frames of the press and of the release, which is no user's hand.)
        let before = after;
        let shift = egui::Modifiers::SHIFT;
        let q = |pressed| egui::Event::Key {
            key: egui::Key::Q,
            physical_key: None,
            pressed,
            repeat: false,
            modifiers: shift,
        };
        h.event(egui::Event::ModifiersChanged(shift));
        h.event(q(true));
        h.event(q(false));
        h.event(egui::Event::ModifiersChanged(egui::Modifiers::NONE));
        h.step();
        h.step();
        let moved = h.state().camera.eye() - before.eye();
        let fast = speed * fly::FAST_FACTOR * fly::MAX_STEP_S;
        assert!((moved - before.up() * -fast).length() < 1e-4, "{moved:?}");
    }

    #[test]
    fn a_drag_in_fly_mode_looks_around_the_eye() {
        let mut h = app_harness();
        fly_on(&mut h);
        let before = h.state().camera;
        let (step, steps) = (Vec2::new(10.0, 0.0), 10);
        drag_right(&mut h, step, steps);
        let after = h.state().camera;
        assert_eq!(after.eye(), before.eye(), "mouse look keeps the eye");
        assert!(
            after.forward().dot(before.right()) > 0.0,
            "right looks right"
        );
        let turned = turned_about_up(before.up(), before.forward(), after.forward());
        assert_turn(turned, step.x, steps, fly::LOOK_RADIANS_PER_POINT);
        // The wheel sets the speed instead of zooming.
        let exponent = h.state().fly.speed_exponent;
        h.hover_at(ON_IMAGE);
        h.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Point,
            delta: Vec2::new(0.0, fly::WHEEL_POINTS_PER_DOUBLING),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Wheel,
            modifiers: egui::Modifiers::NONE,
        });
        for _ in 0..40 {
            h.step();
        }
        assert_eq!(h.state().camera.eye(), after.eye());
        let doubled = h.state().fly.speed_exponent - exponent;
        assert!((doubled - 1.0).abs() < 1e-3, "{doubled}");
    }

    #[test]
    fn the_fly_toggle_and_the_settings_round_trip() {
        let mut h = app_harness();
        h.get_by_label(crate::camera_panel::FLY_LABEL).click();
        h.step();
        assert!(h.state().fly.on);
        h.get_by_label("Orbit").click();
        h.step();
        assert!(!h.state().fly.on);
        fly_on(&mut h);
        h.key_press(egui::Key::V);
        h.step();
        assert!(!h.state().fly.on, "V switches it off again");

        // What is kept between runs reads back, and a file of an older
        // version (without the fly settings and viewpoints) still reads.
        let mut viewpoints = BTreeMap::new();
        viewpoints.insert(
            PathBuf::from("room.obj"),
            Viewpoint::of(&scene::default_camera()),
        );
        let kept = Persisted {
            last_file: Some(PathBuf::from("room.obj")),
            overlays: None,
            fly: Some(Fly {
                on: true,
                speed_exponent: -1.5,
            }),
            viewpoints,
        };
        let json = serde_json::to_string(&kept).unwrap();
        let back: Persisted = serde_json::from_str(&json).unwrap();
        assert_eq!(back.fly, kept.fly);
        assert_eq!(back.viewpoints, kept.viewpoints);
        let old: Persisted = serde_json::from_str(r#"{"last_file": "a.obj"}"#).unwrap();
        assert!(old.fly.is_none() && old.viewpoints.is_empty());
    }

    #[test]
    fn the_panel_copies_the_render_command_of_the_view() {
        let mut h = app_harness();
        h.step();
        // The panel scrolls: in the harness's 540-point window the camera
        // section starts below the fold, so scroll to the button first, as
        // a user would.
        let window = Rect::from_min_size(Pos2::ZERO, WINDOW);
        h.get_by_label("Copy command").scroll_to_me();
        // egui animates the scroll over a few frames.
        for _ in 0..20 {
            h.step();
        }
        let button = h.get_by_label("Copy command").rect();
        assert!(window.contains_rect(button), "{button:?} is in the window");
        h.get_by_label("Copy command").click();
        h.step();
        let app = h.state();
        let line = app.copied.clone().expect("copied");
        let c = &app.camera;
        let eye = format!("--eye {},{},{}", c.eye().x, c.eye().y, c.eye().z);
        assert!(line.starts_with("gridtrace render --width "), "{line}");
        assert!(line.contains(&eye), "{line}");
        assert!(line.contains("--resolution 8,8,8"), "{line}");
        let [w, h_px] = app.render_size;
        assert!(
            line.contains(&format!("--width {w} --height {h_px}")),
            "{line}"
        );
        let copied = h
            .output()
            .platform_output
            .commands
            .iter()
            .any(|c| matches!(c, egui::OutputCommand::CopyText(t) if *t == line));
        assert!(copied, "the line went to the clipboard");
    }

    #[test]
    fn byte_counts_read_well() {
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(2048), "2.0 KiB");
        assert_eq!(bytes(5 << 30), "5.0 GiB");
    }
}
