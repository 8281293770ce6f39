//! Opening files on a web page: the browser's file picker and files
//! dropped on the page. A browser gives names and contents but no paths,
//! and reads contents only asynchronously, so the reads run as futures
//! that leave their result in an inbox the app empties each frame.
//!
//! Not from the paper. Invariants: files picked or dropped together are one
//! [`Upload`] (an OBJ with its MTL files), loaded by the scene crate's
//! `load_obj_bundle`; a picked selection larger than [`MAX_UPLOAD_BYTES`]
//! is refused before it is read, a dropped one once the file that passes
//! the limit is read (egui reads dropped files whole); the picker is one hidden `<input>` element
//! (id [`PICKER_ID`]), made once.

use std::cell::RefCell;
use std::rc::Rc;

use eframe::egui;
use wasm_bindgen::JsCast;
use wasm_bindgen::closure::Closure;
use wasm_bindgen_futures::JsFuture;

/// The most a page reads for one scene: the 4 GiB a wasm32 memory can hold
/// must also fit the mesh and its grid, which take several times the text.
pub(crate) const MAX_UPLOAD_BYTES: u64 = 512 << 20;

/// The id of the hidden file input the "Open…" button clicks (a test
/// hands it files directly).
pub(crate) const PICKER_ID: &str = "gridtrace-open";

/// Files read from the browser: names (no folders) and contents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Upload {
    files: Vec<(String, Vec<u8>)>,
}

impl Upload {
    /// Files as names and contents (the build worker's, sent by the page).
    pub(crate) fn new(files: Vec<(String, Vec<u8>)>) -> Upload {
        Upload { files }
    }

    /// The files, as `scene::load_obj_bundle` takes them.
    pub(crate) fn files(&self) -> Vec<(&str, &[u8])> {
        self.files
            .iter()
            .map(|(name, bytes)| (name.as_str(), bytes.as_slice()))
            .collect()
    }

    /// The names, joined, for the panel.
    pub(crate) fn name(&self) -> String {
        let names: Vec<&str> = self.files.iter().map(|(name, _)| name.as_str()).collect();
        names.join(" + ")
    }
}

/// What a read gave: the files, or why they could not be read.
type Inbox = Rc<RefCell<Option<Result<Upload, String>>>>;

/// The picker and the reads in flight.
pub(crate) struct Uploads {
    inbox: Inbox,
    picker: Option<web_sys::HtmlInputElement>,
}

impl Uploads {
    /// Makes the hidden file input; `ctx` is asked to repaint when a read
    /// finishes. Without a document (not on a page) there is no picker,
    /// and dropped files still open.
    pub(crate) fn new(ctx: &egui::Context) -> Uploads {
        let inbox: Inbox = Rc::default();
        let picker = make_picker(inbox.clone(), ctx.clone());
        Uploads { inbox, picker }
    }

    /// Opens the browser's file picker.
    pub(crate) fn pick(&self) {
        if let Some(picker) = &self.picker {
            picker.click();
        }
    }

    /// Starts reading the files dropped on the page this frame, and returns
    /// a read that has finished, if any.
    pub(crate) fn poll(&mut self, ctx: &egui::Context) -> Option<Result<Upload, String>> {
        let dropped = ctx.input(|i| i.raw.dropped_files.clone());
        if !dropped.is_empty() {
            let inbox = self.inbox.clone();
            let ctx = ctx.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let result = read_dropped(&dropped).await;
                *inbox.borrow_mut() = Some(result);
                ctx.request_repaint();
            });
        }
        self.inbox.borrow_mut().take()
    }
}

/// Reads dropped files.
async fn read_dropped(dropped: &[egui::DroppedFileHandle]) -> Result<Upload, String> {
    let mut files = Vec::with_capacity(dropped.len());
    for file in dropped {
        let name = file.path().display().to_string();
        let bytes = file
            .bytes_async()
            .await
            .map_err(|e| format!("cannot read {name}: {e}"))?;
        files.push((name, bytes));
        check_size(&files)?;
    }
    Ok(Upload { files })
}

/// The hidden `<input type="file">`, which puts what the user picks in
/// `inbox`.
fn make_picker(inbox: Inbox, ctx: egui::Context) -> Option<web_sys::HtmlInputElement> {
    let document = web_sys::window()?.document()?;
    let input: web_sys::HtmlInputElement =
        document.create_element("input").ok()?.dyn_into().ok()?;
    input.set_type("file");
    input.set_multiple(true);
    input.set_id(PICKER_ID);
    input.set_accept(".obj,.mtl");
    input.style().set_property("display", "none").ok()?;
    let target = input.clone();
    let on_change = Closure::<dyn FnMut()>::new(move || {
        let Some(list) = target.files() else {
            return;
        };
        let picked: Vec<web_sys::File> = (0..list.length()).filter_map(|i| list.get(i)).collect();
        // Picking the same files again must fire `change` again.
        target.set_value("");
        let inbox = inbox.clone();
        let ctx = ctx.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let result = read_picked(&picked).await;
            *inbox.borrow_mut() = Some(result);
            ctx.request_repaint();
        });
    });
    input.set_onchange(Some(on_change.as_ref().unchecked_ref()));
    // The input lives as long as the page; so does its handler.
    on_change.forget();
    document.body()?.append_child(&input).ok()?;
    Some(input)
}

/// Reads picked files, refusing a selection over [`MAX_UPLOAD_BYTES`]
/// before reading any of it.
async fn read_picked(picked: &[web_sys::File]) -> Result<Upload, String> {
    let total: f64 = picked.iter().map(|f| f.size()).sum();
    if total > MAX_UPLOAD_BYTES as f64 {
        return Err(too_large(total as u64));
    }
    let mut files = Vec::with_capacity(picked.len());
    for file in picked {
        let name = file.name();
        let buffer = JsFuture::from(file.array_buffer())
            .await
            .map_err(|e| format!("cannot read {name}: {e:?}"))?;
        files.push((name, js_sys::Uint8Array::new(&buffer).to_vec()));
    }
    Ok(Upload { files })
}

/// An error if `files` hold more than [`MAX_UPLOAD_BYTES`].
fn check_size(files: &[(String, Vec<u8>)]) -> Result<(), String> {
    let total: u64 = files.iter().map(|(_, b)| b.len() as u64).sum();
    if total > MAX_UPLOAD_BYTES {
        return Err(too_large(total));
    }
    Ok(())
}

/// The message for a selection of `total` bytes, too many.
fn too_large(total: u64) -> String {
    format!(
        "the files hold {} MiB, more than the {} MiB a page loads",
        total >> 20,
        MAX_UPLOAD_BYTES >> 20
    )
}
