//! # viewer
//!
//! The interactive gridtrace viewer (eframe/egui, glow backend): opens a
//! scene (argument, dialog or drag and drop), renders it progressively on
//! worker threads with the `render` crate that `gridtrace render` uses,
//! and shows the paper's Figure 1 live — the voxels a picked ray steps
//! through. `--screenshot out.png` renders to completion, saves the
//! window and exits (for CI under Xvfb).
//!
//! | module | what |
//! |---|---|
//! | `cli` | the command line |
//! | `app` | the state and the egui UI |
//! | `controls` | mouse and keys to camera moves (orbit) |
//! | `fly` | fly mode: keys move, a drag looks around |
//! | `viewpoint` | where a scene opens: saved, shared `meta.json`, framed |
//! | `camera_panel` | the panel's camera section |
//! | `view_command` | the `gridtrace render` command for the view |
//! | `scheduler` | progressive passes: preview, then full resolution |
//! | `worker` | the render thread and the load/build thread |
//! | `slices` | the same two workers on a web page, without threads |
//! | `build_worker` | the web page's grid builds in a Web Worker (web) |
//! | `upload` | the browser's file picker and dropped files (web) |
//! | `web` | the page's entry point and what it tells its test (web) |
//! | `overlay` | the ray's voxel path, grid bounds, voxel wireframe |
//! | `dialog` | the in-window "Open scene" file browser |

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod app;
#[cfg(target_arch = "wasm32")]
mod build_worker;
mod camera_panel;
#[cfg(not(target_arch = "wasm32"))]
mod cli;
mod controls;
mod dialog;
mod fly;
mod overlay;
mod scheduler;
#[cfg(target_arch = "wasm32")]
mod slices;
#[cfg(target_arch = "wasm32")]
mod upload;
mod view_command;
mod viewpoint;
#[cfg(target_arch = "wasm32")]
mod web;
mod worker;

#[cfg(not(target_arch = "wasm32"))]
use {
    crate::app::{ScreenshotPlan, Startup, ViewerApp},
    crate::cli::Args,
    anyhow::{Result, anyhow},
    clap::Parser,
    eframe::egui,
    std::sync::{Arc, Mutex, PoisonError},
};

/// The name eframe keeps the window size and settings under.
#[cfg(not(target_arch = "wasm32"))]
const APP_NAME: &str = "gridtrace-viewer";

/// On a web page: wasm-bindgen calls this when the module is loaded. In
/// the build worker, which loads the same module, there is no page to
/// start: the worker's script calls `build_in_worker` instead.
#[cfg(target_arch = "wasm32")]
fn main() {
    if !build_worker::in_worker() {
        web::start();
    }
}

#[cfg(not(target_arch = "wasm32"))]
fn main() -> Result<()> {
    let args = Args::parse();
    let screenshot = args.screenshot.clone().map(|path| ScreenshotPlan {
        path,
        frames: args.frames,
        pick: args.pick,
        orbit: args.orbit,
        no_overlays: args.no_overlays,
        timeout_s: args.timeout,
    });
    let mut viewport = egui::ViewportBuilder::default()
        .with_title("gridtrace viewer")
        .with_drag_and_drop(true);
    if let Some(size) = args.window_size() {
        viewport = viewport.with_inner_size(size);
    } else {
        viewport = viewport.with_inner_size(Args::default_window());
    }
    let mut options = eframe::NativeOptions {
        viewport,
        renderer: eframe::Renderer::Glow,
        // The image is 8-bit sRGB already; dithering would only add noise
        // to it (and make screenshots differ from `gridtrace render`).
        dithering: false,
        ..eframe::NativeOptions::default()
    };
    if screenshot.is_some() || args.window.is_some() || args.benchmark.is_some() {
        // A size given on the command line wins over the remembered one, and
        // screenshot runs leave the user's remembered state alone.
        options.persist_window = false;
    }
    // Screenshot and benchmark runs start from nothing remembered and leave
    // nothing behind: a state file of their own, removed at the end (a
    // shared one passed state, such as a widened panel, from run to run).
    let scratch_state = (screenshot.is_some() || args.benchmark.is_some()).then(|| {
        std::env::temp_dir().join(format!(
            "gridtrace-viewer-screenshot-{}",
            std::process::id()
        ))
    });
    options.persistence_path.clone_from(&scratch_state);
    let startup = Startup {
        camera: args.camera(),
        benchmark: args.benchmark,
        scene: args.scene,
        resolution: args.resolution,
        structure: args.structure,
        aov: args.aov,
        screenshot,
    };
    let outcome = Arc::new(Mutex::new(None));
    let shared = outcome.clone();
    let ran = eframe::run_native(
        APP_NAME,
        options,
        Box::new(move |cc| {
            let app = ViewerApp::new(cc, startup, shared)?;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow!("the window failed: {e}"));
    if let Some(file) = scratch_state {
        // Nothing else uses it; a failure to remove it changes no result.
        let _ = std::fs::remove_file(file);
    }
    ran?;
    let result = outcome
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .take();
    match result {
        Some(Err(e)) => Err(anyhow!(e)),
        _ => Ok(()),
    }
}
