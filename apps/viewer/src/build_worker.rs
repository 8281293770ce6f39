//! The grid build of a web page in a Web Worker, both ends of it: the page
//! starts a dedicated worker (`web/build-worker.js`) that instantiates the
//! page's own WebAssembly module from the compiled `WebAssembly.Module` the
//! page posts it (so nothing is downloaded or compiled twice), and sends it
//! each load or rebuild; the worker parses the OBJ and builds the grid with
//! [`worker::build`](crate::worker::build), the desktop build thread's
//! function, and answers with the result as bytes ([`BuiltBytes`]: the
//! grid's own bytes, the mesh's, the figures as JSON), transferred, not
//! copied. The page reads them back through the same checked readers as
//! any bytes ([`Built::from_bytes`]), so a worker's answer is an input
//! like a file. Meanwhile the page's one thread keeps drawing and
//! rendering the scene shown.
//!
//! Not from the paper. Invariants: at most one request is in the worker;
//! a newer request terminates the worker building an older one and starts
//! a fresh one (a build cannot be interrupted from outside, and its answer
//! would be dropped anyway), so only the newest request is ever answered;
//! a worker that fails (an error event, or a trap in the module) answers
//! its request with an error and is replaced at the next request.
//!
//! Messages, page to worker: first `{module}`; then `{id, resolution,
//! structure, names, files}` (a load: file names and contents, the contents'
//! buffers transferred) or `{id, resolution, structure, name, mesh}` (a
//! rebuild of the mesh shown, as `Mesh::to_bytes`). Worker to page:
//! `{id, progress: [phase, phase_done, done, attempt]}` while the grid
//! builds, then `{id, grid, mesh, report}` or `{id, error}` (and `crashed`
//! when the worker itself failed).

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use grid_build::{BuildPhase, BuildProgress, Resolution};
use js_sys::{Array, Object, Reflect, Uint8Array};
use scene::{Mesh, StructureChoice};
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

use crate::upload::Upload;
use crate::web;
use crate::worker::{BuildRequest, Built, BuiltBytes, GridAsk, Notify, Source, build};

/// The worker's script, next to `index.html`.
const SCRIPT: &str = "./build-worker.js";

/// The build phases in the order of their number in a progress message.
const PHASES: [BuildPhase; 7] = [
    BuildPhase::Counting,
    BuildPhase::Filling,
    BuildPhase::Sorting,
    BuildPhase::Lists,
    BuildPhase::Subdividing,
    BuildPhase::Tables,
    BuildPhase::Done,
];

/// A progress message is sent when the build has done this much more of
/// its whole (or changed phase): enough for the panel's bar, few enough
/// messages that the page does not spend its frames reading them.
const PROGRESS_STEP: f32 = 0.01;

/// What the worker said.
enum Reply {
    Progress(u64, BuildProgress),
    Built(u64, BuiltBytes),
    Failed(u64, String, bool),
}

/// The request in the worker: what its answer is the answer to.
struct InFlight {
    id: u64,
    source: Source,
    asked: GridAsk,
    rebuild: bool,
}

/// A started worker and its message handlers.
struct Started {
    worker: web_sys::Worker,
    // Kept alive as long as the worker can call them.
    _on_message: Closure<dyn FnMut(web_sys::MessageEvent)>,
    _on_error: Closure<dyn FnMut(web_sys::ErrorEvent)>,
}

impl Drop for Started {
    fn drop(&mut self) {
        self.worker.set_onmessage(None);
        self.worker.set_onerror(None);
        self.worker.terminate();
    }
}

/// The page's end: the worker, the request in it, what it answered.
pub(crate) struct WorkerBuilds {
    started: Option<Started>,
    inbox: Rc<RefCell<Vec<Reply>>>,
    notify: Notify,
    in_flight: Option<InFlight>,
    progress: Option<(u64, BuildProgress)>,
}

impl WorkerBuilds {
    /// Starts the worker; `None` if this page cannot (no `Worker`, or no
    /// module workers), so that the caller builds on the page instead.
    pub(crate) fn start(notify: Notify) -> Option<WorkerBuilds> {
        let mut builds = WorkerBuilds {
            started: None,
            inbox: Rc::default(),
            notify,
            in_flight: None,
            progress: None,
        };
        builds.started = Some(builds.spawn().ok()?);
        Some(builds)
    }

    fn spawn(&self) -> Result<Started, JsValue> {
        let options = web_sys::WorkerOptions::new();
        options.set_type(web_sys::WorkerType::Module);
        let worker = web_sys::Worker::new_with_options(SCRIPT, &options)?;
        let (inbox, notify) = (self.inbox.clone(), self.notify.clone());
        let on_message = Closure::<dyn FnMut(_)>::new(move |event: web_sys::MessageEvent| {
            if let Some(reply) = read_reply(&event.data()) {
                inbox.borrow_mut().push(reply);
                notify();
            }
        });
        let (inbox, notify) = (self.inbox.clone(), self.notify.clone());
        let on_error = Closure::<dyn FnMut(_)>::new(move |event: web_sys::ErrorEvent| {
            let message = format!("the build worker failed: {}", event.message());
            // No id: it is about whatever the worker was doing.
            inbox
                .borrow_mut()
                .push(Reply::Failed(u64::MAX, message, true));
            notify();
        });
        worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
        let first = Object::new();
        Reflect::set(&first, &"module".into(), &wasm_bindgen::module())?;
        worker.post_message(&first)?;
        Ok(Started {
            worker,
            _on_message: on_message,
            _on_error: on_error,
        })
    }

    /// Whether the worker does `request` (a load of uploaded files, or a
    /// rebuild); other requests (the built-in scene) are the page's.
    pub(crate) fn takes(request: &BuildRequest) -> bool {
        matches!(
            request,
            BuildRequest::Load {
                source: Source::Upload(_),
                ..
            } | BuildRequest::Rebuild { .. }
        )
    }

    /// Sends `request` as number `id`, ending the build of any request
    /// before it. Gives the request back if no worker can be started.
    pub(crate) fn submit(&mut self, id: u64, request: BuildRequest) -> Result<(), BuildRequest> {
        self.cancel();
        if self.started.is_none() {
            match self.spawn() {
                Ok(started) => self.started = Some(started),
                Err(_) => return Err(request),
            }
        }
        let Some(started) = &self.started else {
            return Err(request);
        };
        let (message, transfer, in_flight) = request_message(id, &request);
        if started
            .worker
            .post_message_with_transfer(&message, &transfer)
            .is_err()
        {
            return Err(request);
        }
        web::building(Some(id));
        self.in_flight = Some(in_flight);
        Ok(())
    }

    /// Stops the build in the worker, if any: the worker is terminated and
    /// a fresh one started.
    pub(crate) fn cancel(&mut self) {
        if self.in_flight.take().is_some() {
            self.started = self.spawn().ok();
            self.inbox.borrow_mut().clear();
            web::building(None);
        }
    }

    /// The answers since the last call (at most one: the request in
    /// flight's), read and checked.
    pub(crate) fn poll(&mut self) -> Vec<(u64, Result<Built, String>)> {
        let replies = std::mem::take(&mut *self.inbox.borrow_mut());
        let mut done = Vec::new();
        for reply in replies {
            let current = self.in_flight.as_ref().map(|f| f.id);
            match reply {
                Reply::Progress(id, p) if Some(id) == current => self.progress = Some((id, p)),
                Reply::Built(id, bytes) if Some(id) == current => {
                    let Some(f) = self.in_flight.take() else {
                        continue;
                    };
                    let start = web_time::Instant::now();
                    let built = Built::from_bytes(&bytes, f.source, f.asked, f.rebuild)
                        .map_err(|e| format!("{e:#}"));
                    web::answer_read(start.elapsed().as_secs_f64() * 1e3);
                    done.push((id, built));
                }
                Reply::Failed(id, message, crashed) if id == u64::MAX || Some(id) == current => {
                    if crashed {
                        // Replaced at the next request.
                        self.started = None;
                    }
                    if let Some(f) = self.in_flight.take() {
                        done.push((f.id, Err(message)));
                    }
                }
                // An answer to a request since replaced.
                _ => {}
            }
        }
        if !done.is_empty() {
            web::building(None);
            (self.notify)();
        }
        done
    }

    /// The last progress report of request `id`'s grid build.
    pub(crate) fn progress(&self, id: u64) -> Option<BuildProgress> {
        self.progress
            .filter(|(for_id, _)| *for_id == id)
            .map(|(_, p)| p)
    }
}

/// The message for `request`, the buffers it transfers, and what the
/// answer will answer.
fn request_message(id: u64, request: &BuildRequest) -> (Object, Array, InFlight) {
    let message = Object::new();
    let transfer = Array::new();
    let set = |key: &str, value: &JsValue| {
        // Setting a property of a fresh plain object cannot fail.
        let _ = Reflect::set(&message, &key.into(), value);
    };
    let bytes = |b: &[u8]| {
        let array = Uint8Array::from(b);
        transfer.push(&array.buffer());
        array
    };
    set("id", &(id as f64).into());
    let (source, asked, rebuild) = match request {
        BuildRequest::Load { source, grid } => {
            let (names, files) = (Array::new(), Array::new());
            if let Source::Upload(upload) = source {
                for (name, contents) in upload.files() {
                    names.push(&name.into());
                    files.push(&bytes(contents));
                }
            }
            set("names", &names);
            set("files", &files);
            (source, grid, false)
        }
        BuildRequest::Rebuild { mesh, source, grid } => {
            set("name", &source.name().into());
            set("mesh", &bytes(&mesh.to_bytes()));
            (source, grid, true)
        }
    };
    set("resolution", &asked.resolution.to_string().into());
    set("structure", &asked.structure.to_string().into());
    let in_flight = InFlight {
        id,
        source: source.clone(),
        asked: *asked,
        rebuild,
    };
    (message, transfer, in_flight)
}

/// A reply from the worker, or `None` if the message is none.
fn read_reply(data: &JsValue) -> Option<Reply> {
    let get = |key: &str| {
        Reflect::get(data, &key.into())
            .ok()
            .filter(|v| !v.is_undefined())
    };
    let id = get("id")?.as_f64()? as u64;
    if let Some(error) = get("error") {
        let crashed = get("crashed").is_some_and(|c| c.is_truthy());
        return Some(Reply::Failed(id, error.as_string()?, crashed));
    }
    if let Some(progress) = get("progress") {
        let values: Vec<f64> = Array::from(&progress)
            .iter()
            .filter_map(|v| v.as_f64())
            .collect();
        let &[phase, phase_done, done, attempt] = values.as_slice() else {
            return None;
        };
        let progress = BuildProgress {
            phase: *PHASES.get(phase as usize)?,
            phase_done: phase_done as f32,
            done: done as f32,
            attempt: attempt as u32,
        };
        return Some(Reply::Progress(id, progress));
    }
    let bytes = |key: &str| get(key).map(|v| Uint8Array::new(&v).to_vec());
    Some(Reply::Built(
        id,
        BuiltBytes {
            grid: bytes("grid")?,
            mesh: bytes("mesh")?,
            report: get("report")?.as_string()?,
        },
    ))
}

/// The worker's end: carries out one request message from the page and
/// posts the answer (called by `build-worker.js` for each message after
/// the first).
#[wasm_bindgen]
pub fn build_in_worker(data: JsValue) {
    let get = |key: &str| {
        Reflect::get(&data, &key.into())
            .ok()
            .filter(|v| !v.is_undefined())
    };
    let id = get("id").and_then(|v| v.as_f64()).unwrap_or(-1.0);
    let answer = Object::new();
    let transfer = Array::new();
    let set = |key: &str, value: &JsValue| {
        let _ = Reflect::set(&answer, &key.into(), value);
    };
    set("id", &id.into());
    match worker_build(id, &get) {
        Ok(bytes) => {
            for (key, b) in [("grid", &bytes.grid), ("mesh", &bytes.mesh)] {
                let array = Uint8Array::from(b.as_slice());
                transfer.push(&array.buffer());
                set(key, &array);
            }
            set("report", &bytes.report.into());
        }
        Err(message) => set("error", &message.into()),
    }
    post(&answer, &transfer);
}

/// The request of a message, carried out.
fn worker_build(id: f64, get: &dyn Fn(&str) -> Option<JsValue>) -> Result<BuiltBytes, String> {
    let text = |key: &str| get(key).and_then(|v| v.as_string());
    let resolution: Resolution = text("resolution").ok_or("no resolution")?.parse()?;
    let structure: StructureChoice = text("structure").ok_or("no structure")?.parse()?;
    let grid = GridAsk {
        resolution,
        structure,
    };
    let request = if let Some(mesh) = get("mesh") {
        let mesh = Mesh::from_bytes(&Uint8Array::new(&mesh).to_vec()).map_err(|e| e.to_string())?;
        BuildRequest::Rebuild {
            mesh: Arc::new(mesh),
            // Only its name is used here, for messages.
            source: Source::File(PathBuf::from(text("name").unwrap_or_default())),
            grid,
        }
    } else {
        let names = Array::from(&get("names").ok_or("no file names")?);
        let files = Array::from(&get("files").ok_or("no files")?);
        let files = names
            .iter()
            .zip(files.iter())
            .map(|(name, bytes)| {
                let name = name.as_string().unwrap_or_default();
                (name, Uint8Array::new(&bytes).to_vec())
            })
            .collect();
        BuildRequest::Load {
            source: Source::Upload(Arc::new(Upload::new(files))),
            grid,
        }
    };
    // The last whole-build fraction sent, in hundredths, and its phase.
    let last = AtomicU32::new(u32::MAX);
    let observer = |p: BuildProgress| {
        let phase = PHASES.iter().position(|&q| q == p.phase).unwrap_or(0) as u32;
        let step = (p.done / PROGRESS_STEP) as u32 | phase << 24;
        if last.swap(step, Ordering::Relaxed) != step {
            let values = Array::of4(
                &phase.into(),
                &p.phase_done.into(),
                &p.done.into(),
                &p.attempt.into(),
            );
            let message = Object::new();
            let _ = Reflect::set(&message, &"id".into(), &id.into());
            let _ = Reflect::set(&message, &"progress".into(), &values);
            post(&message, &Array::new());
        }
        std::ops::ControlFlow::Continue(())
    };
    match build(request, &observer) {
        Ok(Some(built)) => Ok(built.to_bytes()),
        // The observer never stops the build; the page terminates the
        // worker instead.
        Ok(None) => Err("the grid build stopped".to_string()),
        Err(e) => Err(format!("{e:#}")),
    }
}

/// Posts `message` from the worker to the page, transferring `transfer`.
fn post(message: &JsValue, transfer: &Array) {
    let scope: web_sys::DedicatedWorkerGlobalScope = js_sys::global().unchecked_into();
    // A worker's page is there as long as the worker is.
    let _ = scope.post_message_with_transfer(message, transfer);
}

/// Whether the module runs in a worker rather than on the page.
pub(crate) fn in_worker() -> bool {
    web_sys::window().is_none()
}
