//! The threads behind the window: one renders (the progressive passes of
//! the newest view, on the rayon pool), one loads scenes and builds grids.
//! The UI thread only submits requests and polls results, so it never
//! waits for either. On the web (no threads) `slices` provides the same two
//! workers, doing the work in slices when the UI polls; the requests,
//! results and [`build`] here are shared by both.
//!
//! Not from the paper. Invariants: submitting a render job sets the cancel
//! flag of the job before it, so work in flight stops at its next tile row;
//! the render thread always works on the newest job it has been sent; a
//! build result carries the request number it answers, so the UI can drop
//! answers to requests it has since replaced; a grid build whose request
//! has been replaced stops at the builder's next progress report (a chunk
//! of primitives) and answers nothing.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Result, anyhow};
use grid_build::{Resolution, ResolutionChoice};
use render::Scene;
use scene::{
    GridOptions, LoadOptions, Mesh, MeshGrid, SceneStats, StructureChoice, default_scene, load_obj,
};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use crate::overlay::occupied_voxels;
#[cfg(target_arch = "wasm32")]
pub(crate) use crate::slices::{BuildWorker, RenderWorker};

// The threads' own needs; the web has no threads.
#[cfg(not(target_arch = "wasm32"))]
use {
    crate::scheduler::{PassResult, RenderJob, Scheduler},
    anyhow::Context,
    grid_build::BuildProgress,
    std::ops::ControlFlow,
    std::sync::atomic::{AtomicBool, AtomicU64, Ordering},
    std::sync::mpsc::{Receiver, Sender, channel},
    std::sync::{Mutex, PoisonError},
    std::thread::JoinHandle,
};

/// Called from a worker when it has something for the UI (a repaint
/// request, in the app).
pub(crate) type Notify = Arc<dyn Fn() + Send + Sync>;

/// The render thread.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) struct RenderWorker {
    jobs: Option<Sender<(RenderJob, Arc<AtomicBool>)>>,
    results: Receiver<PassResult>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

#[cfg(not(target_arch = "wasm32"))]
impl RenderWorker {
    /// Starts the thread; `notify` is called after each finished pass.
    pub(crate) fn start(notify: Notify) -> Result<RenderWorker> {
        let (job_tx, job_rx) = channel::<(RenderJob, Arc<AtomicBool>)>();
        let (result_tx, results) = channel();
        let thread = std::thread::Builder::new()
            .name("render".into())
            .spawn(move || {
                let mut scheduler = Scheduler::default();
                while let Ok(mut next) = job_rx.recv() {
                    // Only the newest view matters; older ones were
                    // cancelled when it was submitted.
                    while let Ok(newer) = job_rx.try_recv() {
                        next = newer;
                    }
                    let (job, cancel) = next;
                    scheduler.run(&job, &cancel, |pass| {
                        if result_tx.send(pass).is_ok() {
                            notify();
                        }
                    });
                }
            })
            .context("starting the render thread")?;
        Ok(RenderWorker {
            jobs: Some(job_tx),
            results,
            cancel: Arc::new(AtomicBool::new(false)),
            thread: Some(thread),
        })
    }

    /// Cancels the job in flight and queues `job`.
    pub(crate) fn submit(&mut self, job: RenderJob) {
        self.cancel.store(true, Ordering::Relaxed);
        self.cancel = Arc::new(AtomicBool::new(false));
        if let Some(jobs) = &self.jobs {
            // A send fails only if the thread has died, which `poll` then
            // shows as no more results; nothing to do here.
            let _ = jobs.send((job, self.cancel.clone()));
        }
    }

    /// The passes finished since the last call, oldest first.
    pub(crate) fn poll(&self) -> Vec<PassResult> {
        self.results.try_iter().collect()
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Drop for RenderWorker {
    fn drop(&mut self) {
        self.cancel.store(true, Ordering::Relaxed);
        // Closing the channel ends the thread's loop.
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Where a scene comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Source {
    /// The built-in Cornell box.
    BuiltIn,
    /// An OBJ file.
    File(PathBuf),
    /// Files handed over in memory by a browser (picked or dropped): an OBJ
    /// and the MTL files it names.
    #[cfg(target_arch = "wasm32")]
    Upload(Arc<crate::upload::Upload>),
}

impl Source {
    /// The scene argument of a `gridtrace render` command for it: the
    /// file's path; an upload's OBJ by its name (a browser gives no
    /// folder, the user knows where the file is); none for the built-in
    /// scene.
    pub(crate) fn command_path(&self) -> Option<PathBuf> {
        match self {
            Source::BuiltIn => None,
            Source::File(p) => Some(p.clone()),
            #[cfg(target_arch = "wasm32")]
            Source::Upload(upload) => {
                scene::bundle_obj(&upload.files()).map(|(name, _)| PathBuf::from(name))
            }
        }
    }

    /// The name shown for it.
    pub(crate) fn name(&self) -> String {
        match self {
            Source::BuiltIn => scene::DEFAULT_SCENE_NAME.to_string(),
            Source::File(p) => p.display().to_string(),
            #[cfg(target_arch = "wasm32")]
            Source::Upload(upload) => upload.name(),
        }
    }
}

/// The grid asked for, as the command line or the panel give it: its
/// resolution (a nested grid's top level) and its structure (`auto`: the
/// default for the scene's primitive count, [`scene::default_structure`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct GridAsk {
    /// `auto`, n or nx,ny,nz.
    pub(crate) resolution: Resolution,
    /// Uniform, nested or auto.
    pub(crate) structure: StructureChoice,
}

#[cfg(test)]
impl GridAsk {
    /// At `resolution`, the structure by default (the tests' usual ask).
    pub(crate) fn at(resolution: Resolution) -> GridAsk {
        GridAsk {
            resolution,
            structure: StructureChoice::Auto,
        }
    }
}

/// What the build thread is asked to do.
pub(crate) enum BuildRequest {
    /// Load a scene and build its grid.
    Load {
        /// Which scene.
        source: Source,
        /// Which grid.
        grid: GridAsk,
    },
    /// Build another grid for the mesh already loaded.
    Rebuild {
        /// The mesh.
        mesh: Arc<Mesh>,
        /// Its source (for messages and the result).
        source: Source,
        /// The new grid.
        grid: GridAsk,
    },
}

/// What the cost model predicted for the grid it chose (of its
/// `ResolutionChoice`, what the side panel shows).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Predicted {
    /// The model's n for the grid (voxels per side of the unit box).
    pub(crate) n: f64,
    /// References, from (5a).
    pub(crate) references: f64,
    /// Nanoseconds per ray, from (10), without t₀.
    pub(crate) ns_per_ray: f64,
}

impl From<&ResolutionChoice> for Predicted {
    fn from(choice: &ResolutionChoice) -> Predicted {
        Predicted {
            n: choice.n,
            references: choice.predicted_references,
            ns_per_ray: choice.predicted_ns_per_ray,
        }
    }
}

/// A grid and what is known about it, for the side panel.
pub(crate) struct GridInfo {
    /// The grid asked for.
    pub(crate) asked: GridAsk,
    /// What the cost model predicted for the grid it chose.
    pub(crate) predicted: Predicted,
    /// Notes of the build (reduced resolutions and the like).
    pub(crate) notes: Vec<String>,
    /// Wall time of the build, in milliseconds.
    pub(crate) build_ms: f64,
    /// The non-empty voxels, for the wireframe; `None` if there are too
    /// many to draw.
    pub(crate) occupied: Option<Vec<[u32; 3]>>,
}

/// A loaded scene with its grid, ready to render.
pub(crate) struct Built {
    /// Where it came from.
    pub(crate) source: Source,
    /// The mesh (shared with later rebuilds).
    pub(crate) mesh: Arc<Mesh>,
    /// N, α, χ and the bounds.
    pub(crate) stats: SceneStats,
    /// The traceable scene with its default lights.
    pub(crate) scene: Arc<Scene>,
    /// About the grid.
    pub(crate) grid: GridInfo,
    /// Wall time of loading the file, in milliseconds (0 for a rebuild).
    pub(crate) load_ms: f64,
    /// Whether this was a rebuild of the mesh already shown.
    pub(crate) rebuild: bool,
}

/// A [`Built`] as bytes, the form in which the web page's build worker
/// hands it to the page: the grid as `Grid::to_bytes` writes it, the mesh
/// as `Mesh::to_bytes` does, and the build's figures as JSON. The request
/// it answers (the source, the grid asked for) the page knows already.
#[cfg(any(test, target_arch = "wasm32"))]
pub(crate) struct BuiltBytes {
    /// The grid's bytes.
    pub(crate) grid: Vec<u8>,
    /// The mesh's bytes.
    pub(crate) mesh: Vec<u8>,
    /// The figures of the build, as JSON.
    pub(crate) report: String,
}

/// The figures of a build that are not in the grid or the mesh.
#[cfg(any(test, target_arch = "wasm32"))]
#[derive(Serialize, Deserialize)]
struct Report {
    predicted: Predicted,
    notes: Vec<String>,
    build_ms: f64,
    load_ms: f64,
}

#[cfg(any(test, target_arch = "wasm32"))]
impl Built {
    /// The bytes [`Built::from_bytes`] reads.
    pub(crate) fn to_bytes(&self) -> BuiltBytes {
        let report = Report {
            predicted: self.grid.predicted,
            notes: self.grid.notes.clone(),
            build_ms: self.grid.build_ms,
            load_ms: self.load_ms,
        };
        BuiltBytes {
            grid: self.scene.grid().to_bytes(),
            mesh: self.mesh.to_bytes(),
            // A struct of numbers and strings always serialises.
            report: serde_json::to_string(&report).unwrap_or_default(),
        }
    }

    /// The scene of `bytes`, the answer to a request for `source` with the
    /// grid `asked` (a `rebuild` of the mesh shown, or not). The bytes are
    /// checked as any input is: each by its own reader, then the grid
    /// against the mesh (`render::Scene::new`), so bytes that do not
    /// belong together are an error, not a wrong picture.
    pub(crate) fn from_bytes(
        bytes: &BuiltBytes,
        source: Source,
        asked: GridAsk,
        rebuild: bool,
    ) -> Result<Built> {
        let name = source.name();
        let grid = grid_core::Grid::from_bytes(&bytes.grid)
            .map_err(|e| anyhow!("{name}: the grid from the build worker: {e}"))?;
        let mesh = Arc::new(Mesh::from_bytes(&bytes.mesh).map_err(|e| anyhow!("{name}: {e}"))?);
        let report: Report = serde_json::from_str(&bytes.report)
            .map_err(|e| anyhow!("{name}: the build worker's figures: {e}"))?;
        let scene = Scene::new(grid, mesh.clone()).map_err(|e| anyhow!("{name}: {e}"))?;
        let occupied = occupied_voxels(scene.grid());
        Ok(Built {
            source,
            stats: mesh.stats(),
            mesh,
            scene: Arc::new(scene),
            grid: GridInfo {
                asked,
                predicted: report.predicted,
                notes: report.notes,
                build_ms: report.build_ms,
                occupied,
            },
            load_ms: report.load_ms,
            rebuild,
        })
    }
}

/// The newest build request's number and how far its grid build has got,
/// shared by the build thread (which writes) and the UI (which reads).
#[cfg(not(target_arch = "wasm32"))]
#[derive(Default)]
pub(crate) struct BuildStatus {
    /// The number of the newest request submitted; a build for an older
    /// one stops.
    latest: AtomicU64,
    /// The last progress report, with the number of the request it is for.
    progress: Mutex<Option<(u64, BuildProgress)>>,
}

#[cfg(not(target_arch = "wasm32"))]
impl BuildStatus {
    /// Whether request `id` has been replaced by a newer one.
    pub(crate) fn superseded(&self, id: u64) -> bool {
        self.latest.load(Ordering::Relaxed) != id
    }

    /// Records a progress report for request `id`.
    fn record(&self, id: u64, progress: BuildProgress) {
        *self.progress.lock().unwrap_or_else(PoisonError::into_inner) = Some((id, progress));
    }

    /// The last progress report for request `id`, if its grid build has
    /// reported yet.
    pub(crate) fn progress(&self, id: u64) -> Option<BuildProgress> {
        match *self.progress.lock().unwrap_or_else(PoisonError::into_inner) {
            Some((for_id, p)) if for_id == id => Some(p),
            _ => None,
        }
    }
}

/// The build thread.
#[cfg(not(target_arch = "wasm32"))]
pub(crate) struct BuildWorker {
    requests: Option<Sender<(u64, BuildRequest)>>,
    results: Receiver<(u64, Result<Built, String>)>,
    status: Arc<BuildStatus>,
    next: u64,
    thread: Option<JoinHandle<()>>,
}

#[cfg(not(target_arch = "wasm32"))]
impl BuildWorker {
    /// Starts the thread; `notify` is called after each result and each
    /// progress report.
    pub(crate) fn start(notify: Notify) -> Result<BuildWorker> {
        let (request_tx, request_rx) = channel::<(u64, BuildRequest)>();
        let (result_tx, results) = channel();
        let status = Arc::new(BuildStatus::default());
        let shared = status.clone();
        let thread = std::thread::Builder::new()
            .name("build".into())
            .spawn(move || {
                while let Ok(mut next) = request_rx.recv() {
                    // Requests that were replaced while a build ran need not
                    // be built at all.
                    while let Ok(newer) = request_rx.try_recv() {
                        next = newer;
                    }
                    let (id, request) = next;
                    let observer = |p: BuildProgress| {
                        if shared.superseded(id) {
                            return ControlFlow::Break(());
                        }
                        shared.record(id, p);
                        notify();
                        ControlFlow::Continue(())
                    };
                    let result = match build(request, &observer) {
                        // Stopped for a newer request, which is queued.
                        Ok(None) => continue,
                        Ok(Some(built)) => Ok(built),
                        Err(e) => Err(format!("{e:#}")),
                    };
                    if result_tx.send((id, result)).is_ok() {
                        notify();
                    }
                }
            })
            .context("starting the build thread")?;
        Ok(BuildWorker {
            requests: Some(request_tx),
            results,
            status,
            next: 0,
            thread: Some(thread),
        })
    }

    /// Queues `request`, stopping the build of any request before it;
    /// returns its number.
    pub(crate) fn submit(&mut self, request: BuildRequest) -> u64 {
        self.next += 1;
        self.status.latest.store(self.next, Ordering::Relaxed);
        if let Some(requests) = &self.requests {
            let _ = requests.send((self.next, request));
        }
        self.next
    }

    /// Results since the last call, with their request numbers.
    pub(crate) fn poll(&self) -> Vec<(u64, Result<Built, String>)> {
        self.results.try_iter().collect()
    }

    /// The last progress report of request `id`'s grid build.
    pub(crate) fn progress(&self, id: u64) -> Option<BuildProgress> {
        self.status.progress(id)
    }

    /// What the panel should say about where grids are built: nothing
    /// here, where they have a thread of their own (the web page's
    /// worker says something when it has no Web Worker).
    pub(crate) fn notice(&self) -> Option<&'static str> {
        None
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Drop for BuildWorker {
    fn drop(&mut self) {
        // No request has this number: a build in progress stops at its next
        // report (a file being read still finishes).
        self.status.latest.store(u64::MAX, Ordering::Relaxed);
        self.requests = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Carries out one request, telling `observer` how the grid build goes.
/// `Ok(None)` if the observer stopped the build.
pub(crate) fn build(
    request: BuildRequest,
    observer: grid_build::BuildObserver<'_>,
) -> Result<Option<Built>> {
    let (source, asked, mesh, load_ms, rebuild) = match request {
        BuildRequest::Load { source, grid } => {
            let start = Instant::now();
            let mesh = match &source {
                Source::BuiltIn => default_scene(&LoadOptions::TRIANGLES)?,
                Source::File(path) => load_obj(path, &LoadOptions::TRIANGLES)?,
                #[cfg(target_arch = "wasm32")]
                Source::Upload(upload) => {
                    scene::load_obj_bundle(&upload.files(), &LoadOptions::TRIANGLES)?
                }
            };
            let ms = start.elapsed().as_secs_f64() * 1e3;
            (source, grid, Arc::new(mesh), ms, false)
        }
        BuildRequest::Rebuild { mesh, source, grid } => (source, grid, mesh, 0.0, true),
    };
    let name = source.name();
    let start = Instant::now();
    let options = GridOptions {
        resolution: asked.resolution,
        structure: asked.structure.resolve(mesh.stats().count),
        ..GridOptions::default()
    };
    // The error names the scene and says the grid could not be built.
    let built = match MeshGrid::build_with_progress(&mesh, &name, &options, observer) {
        Ok(built) => built,
        Err(scene::SceneError::Cancelled { .. }) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    let build_ms = start.elapsed().as_secs_f64() * 1e3;
    let predicted = Predicted::from(&built.choice);
    let notes = built.notes.clone();
    let scene = Scene::from_mesh_grid(built, mesh.clone()).map_err(|e| anyhow!("{name}: {e}"))?;
    let occupied = occupied_voxels(scene.grid());
    Ok(Some(Built {
        source,
        stats: mesh.stats(),
        mesh,
        scene: Arc::new(scene),
        grid: GridInfo {
            asked,
            predicted,
            notes,
            build_ms,
            occupied,
        },
        load_ms,
        rebuild,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use grid_core::Structure;
    use render::RenderSettings;
    use scene::default_camera;
    use std::sync::mpsc;
    use std::time::Duration;

    /// Long enough for a tiny render on a loaded machine; only reached if
    /// the worker is broken.
    const PATIENCE: Duration = Duration::from_secs(120);

    #[test]
    fn bad_files_are_errors_not_panics() {
        let dir = std::env::temp_dir().join(format!("viewer-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.obj");
        std::fs::write(&bad, "v 0 0 0\nf 1 2 3 oops\n").unwrap();
        for path in [bad, dir.join("missing.obj")] {
            let request = BuildRequest::Load {
                source: Source::File(path.clone()),
                grid: GridAsk::at(Resolution::Auto),
            };
            let message = build(request, &|_| ControlFlow::Continue(()))
                .err()
                .map(|e| format!("{e:#}"))
                .unwrap();
            assert!(message.contains(&path.display().to_string()), "{message}");
        }
    }

    #[test]
    fn the_structure_asked_for_is_built() {
        let mesh = Arc::new(default_scene(&LoadOptions::TRIANGLES).unwrap());
        // The built-in scene is small: auto gives it the uniform grid.
        assert!(mesh.stats().count < scene::NESTED_FROM_PRIMITIVES);
        for (structure, expected) in [
            (StructureChoice::Auto, Structure::Uniform),
            (StructureChoice::Uniform, Structure::Uniform),
            (StructureChoice::Nested, Structure::Nested),
        ] {
            let grid = GridAsk {
                resolution: Resolution::Cubic(4),
                structure,
            };
            let request = BuildRequest::Rebuild {
                mesh: mesh.clone(),
                source: Source::BuiltIn,
                grid,
            };
            let built = build(request, &|_| ControlFlow::Continue(()))
                .unwrap()
                .unwrap();
            assert_eq!(built.scene.grid().structure(), expected, "{structure}");
            assert_eq!(built.grid.asked, grid);
            assert_eq!(built.scene.grid().spec().resolution(), [4, 4, 4]);
        }
    }

    #[test]
    fn a_build_crosses_as_bytes_and_bad_bytes_are_errors() {
        let request = BuildRequest::Load {
            source: Source::BuiltIn,
            grid: GridAsk::at(Resolution::Cubic(6)),
        };
        let built = build(request, &|_| ControlFlow::Continue(()))
            .unwrap()
            .unwrap();
        let bytes = built.to_bytes();
        let asked = built.grid.asked;
        let back = Built::from_bytes(&bytes, Source::BuiltIn, asked, false).unwrap();
        assert_eq!(back.scene.grid().to_bytes(), bytes.grid);
        assert_eq!(back.mesh.to_bytes(), bytes.mesh);
        assert_eq!(back.grid.predicted, built.grid.predicted);
        assert_eq!(back.grid.notes, built.grid.notes);
        assert_eq!(back.grid.occupied, built.grid.occupied);
        assert_eq!(back.stats.count, built.stats.count);
        assert_eq!(back.scene.lights(), built.scene.lights());
        // Each part is checked; a grid of another mesh is refused too.
        let other = Mesh::from_triangles(vec![glam::Vec3::ZERO; 3], vec![[0, 1, 2]]).unwrap();
        for broken in [
            BuiltBytes {
                grid: bytes.grid[1..].to_vec(),
                ..built.to_bytes()
            },
            BuiltBytes {
                mesh: bytes.mesh[1..].to_vec(),
                ..built.to_bytes()
            },
            BuiltBytes {
                mesh: other.to_bytes(),
                ..built.to_bytes()
            },
            BuiltBytes {
                report: "{".into(),
                ..built.to_bytes()
            },
        ] {
            assert!(Built::from_bytes(&broken, Source::BuiltIn, asked, false).is_err());
        }
    }

    #[test]
    fn the_newest_job_is_rendered_to_the_end() {
        let built = build(
            BuildRequest::Load {
                source: Source::BuiltIn,
                grid: GridAsk::at(Resolution::Cubic(8)),
            },
            &|_| ControlFlow::Continue(()),
        )
        .unwrap()
        .unwrap();
        assert_eq!(built.scene.grid().spec().resolution(), [8, 8, 8]);
        assert!(built.grid.occupied.as_ref().is_some_and(|o| !o.is_empty()));
        let (tx, rx) = mpsc::channel();
        let tx = std::sync::Mutex::new(tx);
        let notify: Notify = Arc::new(move || {
            let _ = tx.lock().map(|t| t.send(()));
        });
        let mut worker = RenderWorker::start(notify).unwrap();
        let settings = RenderSettings {
            width: 64,
            height: 64,
            ..RenderSettings::default()
        };
        for generation in 1..=3 {
            worker.submit(RenderJob {
                generation,
                scene: built.scene.clone(),
                camera: default_camera(),
                settings,
            });
        }
        let mut results = Vec::new();
        while !results
            .iter()
            .any(|r: &PassResult| r.generation == 3 && r.downscale == 1)
        {
            rx.recv_timeout(PATIENCE).unwrap();
            results.extend(worker.poll());
        }
        // Earlier jobs may have delivered a pass before being replaced, but
        // never after a later job's.
        let generations: Vec<u64> = results.iter().map(|r| r.generation).collect();
        assert!(
            generations.windows(2).all(|w| w[0] <= w[1]),
            "{generations:?}"
        );
        assert_eq!(results.last().map(|r| r.image.size), Some([64, 64]));
    }

    #[test]
    fn a_build_reports_to_the_end_and_a_superseded_one_stops() {
        let mesh = Arc::new(default_scene(&LoadOptions::TRIANGLES).unwrap());
        let rebuild = |n| BuildRequest::Rebuild {
            mesh: mesh.clone(),
            source: Source::BuiltIn,
            grid: GridAsk::at(Resolution::Cubic(n)),
        };
        // An observer that says stop: no grid.
        assert!(
            build(rebuild(16), &|_| ControlFlow::Break(()))
                .unwrap()
                .is_none()
        );
        // Request numbers: only the newest is not superseded.
        let status = BuildStatus::default();
        status.latest.store(2, Ordering::Relaxed);
        assert!(status.superseded(1) && !status.superseded(2));

        // Through the thread: the newest request is answered, and its last
        // report says done.
        let (tx, rx) = mpsc::channel();
        let tx = std::sync::Mutex::new(tx);
        let notify: Notify = Arc::new(move || {
            let _ = tx.lock().map(|t| t.send(()));
        });
        let mut worker = BuildWorker::start(notify).unwrap();
        let first = worker.submit(rebuild(64));
        let second = worker.submit(rebuild(12));
        let mut answered = Vec::new();
        let built = loop {
            rx.recv_timeout(PATIENCE).unwrap();
            let mut done = None;
            for (id, result) in worker.poll() {
                answered.push(id);
                if id == second {
                    done = Some(result.unwrap());
                }
            }
            if let Some(built) = done {
                break built;
            }
        };
        // The first build was either stopped or finished before the second
        // was submitted; never answered after it.
        assert!(answered.iter().all(|&id| id == first || id == second));
        assert_eq!(answered.last(), Some(&second));
        assert_eq!(built.scene.grid().spec().resolution(), [12, 12, 12]);
        let last = worker.progress(second).unwrap();
        assert_eq!((last.phase, last.done), (grid_build::BuildPhase::Done, 1.0));
        assert!(worker.progress(first).is_none());
    }
}
