//! The web page's entry point, and what the page tells its test: eframe
//! started on the page's canvas (id [`CANVAS_ID`]), and data attributes on
//! that canvas saying how far the viewer has got, so that a headless
//! browser can wait for the first full frame and check what was loaded
//! without reading pixels for it.
//!
//! Not from the paper. The attributes: `data-submitted`, the generation of
//! the newest view submitted for rendering; `data-final`, the generation of
//! the last full-resolution frame delivered (equal to `data-submitted` when
//! the view on screen is finished); `data-first-frame-ms`, when the first
//! full frame was delivered, in milliseconds since the page began loading
//! (`performance.now()`); `data-scene`, the scene last opened;
//! `data-error`, the last load error (removed when a scene opens);
//! `data-builder`, where grids of opened files are built (`worker`, or
//! `page` where no Web Worker could be started); `data-building`, the
//! number of the request the build worker is working on (absent when it
//! is idle); `data-answer-ms`, how long the page took to read and check
//! the worker's last answer.

use std::cell::Cell;

use wasm_bindgen::JsCast;

use crate::app::{Startup, ViewerApp};

/// The id of the canvas in `index.html` the viewer draws on.
pub(crate) const CANVAS_ID: &str = "gridtrace";

thread_local! {
    /// Whether a full-resolution frame has been delivered yet.
    static FIRST_DONE: Cell<bool> = const { Cell::new(false) };
}

/// Starts the viewer on the page's canvas. Failures are shown in the
/// page's `#status` element (there is no console for a user to read).
pub(crate) fn start() {
    wasm_bindgen_futures::spawn_local(async {
        if let Err(message) = run().await {
            show_status(&format!("The viewer could not start: {message}"));
        }
    });
}

async fn run() -> Result<(), String> {
    let canvas = canvas().ok_or_else(|| format!("the page has no canvas #{CANVAS_ID}"))?;
    let options = eframe::WebOptions {
        // The image is 8-bit sRGB already; as on the desktop, no dithering.
        dithering: false,
        ..eframe::WebOptions::default()
    };
    // There is no window to close, so screenshot mode's outcome is unused.
    let outcome = std::sync::Arc::default();
    eframe::WebRunner::new()
        .start(
            canvas,
            options,
            Box::new(move |cc| {
                let app = ViewerApp::new(cc, Startup::default(), outcome)?;
                Ok(Box::new(app))
            }),
        )
        .await
        .map_err(|e| format!("{e:?}"))?;
    // The page's "loading" line goes once eframe runs.
    show_status("");
    Ok(())
}

/// Records that the view of `generation` was submitted, for the test.
pub(crate) fn view_submitted(generation: u64) {
    set_attribute("data-submitted", &generation.to_string());
}

/// Records a full-resolution frame of `generation` delivered, for the test.
pub(crate) fn full_frame_done(generation: u64) {
    if !FIRST_DONE.with(|f| f.replace(true))
        && let Some(now) = web_sys::window()
            .and_then(|w| w.performance())
            .map(|p| p.now())
    {
        set_attribute("data-first-frame-ms", &format!("{now:.0}"));
    }
    set_attribute("data-final", &generation.to_string());
}

/// Records the outcome of a scene load, for the test.
pub(crate) fn scene_done(outcome: Result<String, &String>) {
    match outcome {
        Ok(name) => {
            set_attribute("data-scene", &name);
            if let Some(canvas) = canvas() {
                let _ = canvas.remove_attribute("data-error");
            }
        }
        Err(message) => set_attribute("data-error", message),
    }
}

/// Records how long the page took to read and check the build worker's
/// last answer, in milliseconds, for the test.
pub(crate) fn answer_read(ms: f64) {
    set_attribute("data-answer-ms", &format!("{ms:.0}"));
}

/// Records where grids of opened files are built, for the test.
pub(crate) fn builder(place: &str) {
    set_attribute("data-builder", place);
}

/// Records the request the build worker is working on, if any, for the
/// test.
pub(crate) fn building(id: Option<u64>) {
    match id {
        Some(id) => set_attribute("data-building", &id.to_string()),
        None => {
            if let Some(canvas) = canvas() {
                let _ = canvas.remove_attribute("data-building");
            }
        }
    }
}

fn canvas() -> Option<web_sys::HtmlCanvasElement> {
    web_sys::window()?
        .document()?
        .get_element_by_id(CANVAS_ID)?
        .dyn_into()
        .ok()
}

fn set_attribute(name: &str, value: &str) {
    if let Some(canvas) = canvas() {
        // Only the test reads these; a page without them still works.
        let _ = canvas.set_attribute(name, value);
    }
}

/// Replaces the text of the page's `#status` element.
fn show_status(text: &str) {
    if let Some(status) = web_sys::window()
        .and_then(|w| w.document())
        .and_then(|d| d.get_element_by_id("status"))
    {
        status.set_text_content(Some(text));
    }
}
