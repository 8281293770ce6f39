//! The workers on a web page: the render and build workers of `worker`,
//! with the same methods, for `wasm32-unknown-unknown`, which has no
//! threads. The work is done on the page's one thread when the UI polls,
//! in slices: a render traces tiles for at most [`SLICE_MS`] per frame and
//! asks for another frame while work remains, so the page keeps handling
//! input (a camera move replaces the job between two tiles).
//!
//! Not from the paper. Invariants: the passes and frames are those the
//! render thread delivers for the same jobs ([`Passes`] runs the
//! scheduler's plan); only the newest job and the newest build request are
//! worked on; a build runs whole within one poll (grid-build's builder
//! cannot be paused), after the frame that submitted it has been drawn, so
//! the page shows "loading" first and no frame sees a part-done build.

use anyhow::Result;
use grid_build::BuildProgress;
use web_time::{Duration, Instant};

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

/// The page's build worker.
pub(crate) struct BuildWorker {
    notify: Notify,
    /// The newest request not yet carried out, with its number.
    queued: Option<(u64, BuildRequest)>,
    next: u64,
}

impl BuildWorker {
    /// A worker with nothing to do; `notify` asks for the frame the build
    /// runs in.
    pub(crate) fn start(notify: Notify) -> Result<BuildWorker> {
        Ok(BuildWorker {
            notify,
            queued: None,
            next: 0,
        })
    }

    /// Queues `request` in place of any queued before; returns its number.
    pub(crate) fn submit(&mut self, request: BuildRequest) -> u64 {
        self.next += 1;
        self.queued = Some((self.next, request));
        (self.notify)();
        self.next
    }

    /// Carries out the queued request, if any, and returns its result.
    pub(crate) fn poll(&mut self) -> Vec<(u64, Result<Built, String>)> {
        let Some((id, request)) = self.queued.take() else {
            return Vec::new();
        };
        // Nothing can replace the request while it runs, so the build is
        // never stopped.
        let result = match build(request, &|_| std::ops::ControlFlow::Continue(())) {
            Ok(Some(built)) => Ok(built),
            Ok(None) => Err("the grid build stopped".to_string()),
            Err(e) => Err(format!("{e:#}")),
        };
        web::scene_done(result.as_ref().map(|b| b.source.name()));
        (self.notify)();
        vec![(id, result)]
    }

    /// Always `None`: a build runs whole within one poll, so there is no
    /// frame in which it is part done (the panel shows a spinner instead).
    pub(crate) fn progress(&self, _id: u64) -> Option<BuildProgress> {
        None
    }
}
