//! The workers on a web page: the render and build workers of `worker`,
//! with the same methods, for `wasm32-unknown-unknown`, which has no
//! threads. Rendering is done on the page's one thread when the UI polls,
//! in slices: a render traces tiles for at most [`SLICE_MS`] per frame and
//! asks for another frame while work remains, so the page keeps handling
//! input (a camera move replaces the job between two tiles). Grid builds of
//! opened files go to a Web Worker (`build_worker`) where the page can
//! start one.
//!
//! Not from the paper. Invariants: the passes and frames are those the
//! render thread delivers for the same jobs ([`Passes`] runs the
//! scheduler's plan); only the newest job and the newest build request are
//! worked on; a build on the page runs whole within one poll (grid-build's
//! builder cannot be paused), after the frame that submitted it has been
//! drawn, so the page shows "loading" first and no frame sees a part-done
//! build.

use anyhow::Result;
use grid_build::BuildProgress;
use web_time::{Duration, Instant};

use crate::build_worker::WorkerBuilds;
use crate::scheduler::{PassResult, Passes, RenderJob, Scheduler};
use crate::web;
use crate::worker::{BuildRequest, Built, Notify, build};

/// The tracing time per UI frame, in milliseconds: a 60 Hz display frame's
/// worth, so while a pass is traced the page still draws about 30 frames a
/// second (egui's own drawing takes a few milliseconds on a GPU) and
/// follows the mouse, and tracing gets half the time or more.
pub(crate) const SLICE_MS: u64 = 16;

/// The page's render worker.
pub(crate) struct RenderWorker {
    notify: Notify,
    scheduler: Scheduler,
    /// The newest job's passes still to trace.
    job: Option<Passes>,
}

impl RenderWorker {
    /// A worker with nothing to do; `notify` asks for the frames its
    /// slices run in.
    pub(crate) fn start(notify: Notify) -> Result<RenderWorker> {
        Ok(RenderWorker {
            notify,
            scheduler: Scheduler::default(),
            job: None,
        })
    }

    /// Replaces the job in progress with `job`.
    pub(crate) fn submit(&mut self, job: RenderJob) {
        web::view_submitted(job.generation);
        self.job = Some(Passes::new(job, &self.scheduler));
        (self.notify)();
    }

    /// Traces for one slice and returns the passes it finished (at most
    /// one: a finished pass ends the slice, so it is on screen at once).
    pub(crate) fn poll(&mut self) -> Vec<PassResult> {
        let Some(passes) = &mut self.job else {
            return Vec::new();
        };
        let start = Instant::now();
        let budget = Duration::from_millis(SLICE_MS);
        let finished = passes.step(&mut self.scheduler, || start.elapsed() >= budget);
        if passes.is_done() {
            self.job = None;
        } else {
            (self.notify)();
        }
        if let Some(pass) = &finished
            && pass.downscale == 1
        {
            web::full_frame_done(pass.generation);
        }
        finished.into_iter().collect()
    }
}

/// The page's build worker: loads of uploaded files and rebuilds go to a
/// Web Worker ([`WorkerBuilds`]) when the page can start one, so the page
/// keeps drawing while the grid builds; the built-in scene, and everything
/// on a page without workers, is built on the page in one poll.
pub(crate) struct BuildWorker {
    notify: Notify,
    /// The newest request for the page to carry out, with its number.
    queued: Option<(u64, BuildRequest)>,
    next: u64,
    /// The Web Worker, if the page could start one.
    worker: Option<WorkerBuilds>,
}

impl BuildWorker {
    /// A worker with nothing to do; `notify` asks for the frame a build on
    /// the page runs in, or the frame that takes in the worker's answer.
    pub(crate) fn start(notify: Notify) -> Result<BuildWorker> {
        let worker = WorkerBuilds::start(notify.clone());
        web::builder(if worker.is_some() { "worker" } else { "page" });
        Ok(BuildWorker {
            notify,
            queued: None,
            next: 0,
            worker,
        })
    }

    /// Queues `request` in place of any request before; returns its number.
    pub(crate) fn submit(&mut self, request: BuildRequest) -> u64 {
        self.next += 1;
        self.queued = None;
        let mut request = Some(request);
        if let Some(worker) = &mut self.worker {
            match request.take() {
                Some(r) if WorkerBuilds::takes(&r) => request = worker.submit(self.next, r).err(),
                other => {
                    worker.cancel();
                    request = other;
                }
            }
        }
        if let Some(request) = request {
            self.queued = Some((self.next, request));
            (self.notify)();
        }
        self.next
    }

    /// Carries out the request queued for the page, if any, and takes in
    /// what the worker answered; returns the results.
    pub(crate) fn poll(&mut self) -> Vec<(u64, Result<Built, String>)> {
        let mut results = self
            .worker
            .as_mut()
            .map(WorkerBuilds::poll)
            .unwrap_or_default();
        if let Some((id, request)) = self.queued.take() {
            // Nothing can replace the request while it runs, so the build
            // is never stopped.
            let result = match build(request, &|_| std::ops::ControlFlow::Continue(())) {
                Ok(Some(built)) => Ok(built),
                Ok(None) => Err("the grid build stopped".to_string()),
                Err(e) => Err(format!("{e:#}")),
            };
            (self.notify)();
            results.push((id, result));
        }
        for (_, result) in &results {
            web::scene_done(result.as_ref().map(|b| b.source.name()));
        }
        results
    }

    /// The last progress report of request `id`'s grid build in the
    /// worker; `None` on the page, where a build runs whole within one
    /// poll, so there is no frame in which it is part done (the panel shows
    /// a spinner instead).
    pub(crate) fn progress(&self, id: u64) -> Option<BuildProgress> {
        self.worker.as_ref()?.progress(id)
    }

    /// What the panel should say about where grids are built: only on a
    /// page without workers, where a build pauses the page.
    pub(crate) fn notice(&self) -> Option<&'static str> {
        self.worker.is_none().then_some(
            "This browser starts no web worker here: grids are built on the page, which pauses while one builds.",
        )
    }
}
