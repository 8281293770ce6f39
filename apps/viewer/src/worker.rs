//! The threads behind the window: one renders (the progressive passes of
//! the newest view, on the rayon pool), one loads scenes and builds grids.
//! The UI thread only submits requests and polls results, so it never
//! waits for either.
//!
//! Not from the paper. Invariants: submitting a render job sets the cancel
//! flag of the job before it, so work in flight stops at its next tile row;
//! the render thread always works on the newest job it has been sent; a
//! build result carries the request number it answers, so the UI can drop
//! answers to requests it has since replaced.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use render::Scene;
use scene::{
    GridOptions, LoadOptions, Mesh, MeshGrid, Resolution, ResolutionChoice, SceneStats,
    default_scene, load_obj,
};

use crate::overlay::occupied_voxels;
use crate::scheduler::{PassResult, RenderJob, Scheduler};

/// Called from a worker when it has something for the UI (a repaint
/// request, in the app).
pub(crate) type Notify = Arc<dyn Fn() + Send + Sync>;

/// The render thread.
pub(crate) struct RenderWorker {
    jobs: Option<Sender<(RenderJob, Arc<AtomicBool>)>>,
    results: Receiver<PassResult>,
    cancel: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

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
}

impl Source {
    /// The name shown for it.
    pub(crate) fn name(&self) -> String {
        match self {
            Source::BuiltIn => scene::DEFAULT_SCENE_NAME.to_string(),
            Source::File(p) => p.display().to_string(),
        }
    }
}

/// What the build thread is asked to do.
pub(crate) enum BuildRequest {
    /// Load a scene and build its grid.
    Load {
        /// Which scene.
        source: Source,
        /// At what resolution.
        resolution: Resolution,
    },
    /// Build another grid for the mesh already loaded.
    Rebuild {
        /// The mesh.
        mesh: Arc<Mesh>,
        /// Its source (for messages and the result).
        source: Source,
        /// The new resolution.
        resolution: Resolution,
    },
}

/// A grid and what is known about it, for the side panel.
pub(crate) struct GridInfo {
    /// The resolution asked for.
    pub(crate) asked: Resolution,
    /// What the cost model chose and predicted.
    pub(crate) choice: ResolutionChoice,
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

/// The build thread.
pub(crate) struct BuildWorker {
    requests: Option<Sender<(u64, BuildRequest)>>,
    results: Receiver<(u64, Result<Built, String>)>,
    next: u64,
    thread: Option<JoinHandle<()>>,
}

impl BuildWorker {
    /// Starts the thread; `notify` is called after each result.
    pub(crate) fn start(notify: Notify) -> Result<BuildWorker> {
        let (request_tx, request_rx) = channel::<(u64, BuildRequest)>();
        let (result_tx, results) = channel();
        let thread = std::thread::Builder::new()
            .name("build".into())
            .spawn(move || {
                while let Ok(mut next) = request_rx.recv() {
                    // A grid build cannot be interrupted, but requests that
                    // were replaced while it ran need not be built at all.
                    while let Ok(newer) = request_rx.try_recv() {
                        next = newer;
                    }
                    let (id, request) = next;
                    let result = build(request).map_err(|e| format!("{e:#}"));
                    if result_tx.send((id, result)).is_ok() {
                        notify();
                    }
                }
            })
            .context("starting the build thread")?;
        Ok(BuildWorker {
            requests: Some(request_tx),
            results,
            next: 0,
            thread: Some(thread),
        })
    }

    /// Queues `request`; returns its number.
    pub(crate) fn submit(&mut self, request: BuildRequest) -> u64 {
        self.next += 1;
        if let Some(requests) = &self.requests {
            let _ = requests.send((self.next, request));
        }
        self.next
    }

    /// Results since the last call, with their request numbers.
    pub(crate) fn poll(&self) -> Vec<(u64, Result<Built, String>)> {
        self.results.try_iter().collect()
    }
}

impl Drop for BuildWorker {
    fn drop(&mut self) {
        self.requests = None;
        if let Some(thread) = self.thread.take() {
            // A build in progress finishes first; it cannot be interrupted.
            let _ = thread.join();
        }
    }
}

/// Carries out one request.
pub(crate) fn build(request: BuildRequest) -> Result<Built> {
    let (source, resolution, mesh, load_ms, rebuild) = match request {
        BuildRequest::Load { source, resolution } => {
            let start = Instant::now();
            let mesh = match &source {
                Source::BuiltIn => default_scene(&LoadOptions::TRIANGLES)?,
                Source::File(path) => load_obj(path, &LoadOptions::TRIANGLES)?,
            };
            let ms = start.elapsed().as_secs_f64() * 1e3;
            (source, resolution, Arc::new(mesh), ms, false)
        }
        BuildRequest::Rebuild {
            mesh,
            source,
            resolution,
        } => (source, resolution, mesh, 0.0, true),
    };
    let name = source.name();
    let start = Instant::now();
    let options = GridOptions {
        resolution,
        ..GridOptions::default()
    };
    let built = MeshGrid::build(&mesh, &name, &options)
        .with_context(|| format!("building the grid for {name}"))?;
    let build_ms = start.elapsed().as_secs_f64() * 1e3;
    let choice = built.choice;
    let notes = built.notes.clone();
    let scene = Scene::from_mesh_grid(built, mesh.clone()).map_err(|e| anyhow!("{name}: {e}"))?;
    let occupied = occupied_voxels(scene.grid());
    Ok(Built {
        source,
        stats: mesh.stats(),
        mesh,
        scene: Arc::new(scene),
        grid: GridInfo {
            asked: resolution,
            choice,
            notes,
            build_ms,
            occupied,
        },
        load_ms,
        rebuild,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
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
                resolution: Resolution::Auto,
            };
            let message = build(request).err().map(|e| format!("{e:#}")).unwrap();
            assert!(message.contains(&path.display().to_string()), "{message}");
        }
    }

    #[test]
    fn the_newest_job_is_rendered_to_the_end() {
        let built = build(BuildRequest::Load {
            source: Source::BuiltIn,
            resolution: Resolution::Cubic(8),
        })
        .unwrap();
        assert_eq!(built.grid.choice.spec.resolution(), [8, 8, 8]);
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
}
