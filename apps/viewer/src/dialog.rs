//! The "Open scene" dialog: a small file browser drawn with egui itself
//! (folders and `.obj` files of one folder, a path field), so opening a
//! file needs no desktop portal or GTK, works the same under Xvfb, and can
//! be driven by egui's test harness.
//!
//! Not from the paper. Invariant: the dialog never touches the scene; it
//! only answers with a path, which the app loads in the background.

use std::path::{Path, PathBuf};

use eframe::egui;

/// An entry of the folder shown.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Entry {
    name: String,
    is_dir: bool,
}

/// The dialog's state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct OpenDialog {
    /// Whether it is shown.
    pub(crate) open: bool,
    folder: PathBuf,
    path_text: String,
    entries: Vec<Entry>,
    error: Option<String>,
}

impl OpenDialog {
    /// A closed dialog that will start in `folder`.
    pub(crate) fn new(folder: PathBuf) -> OpenDialog {
        OpenDialog {
            open: false,
            folder,
            path_text: String::new(),
            entries: Vec::new(),
            error: None,
        }
    }

    /// Shows the dialog, starting in the folder of `near` if given.
    // A web page opens files with the browser's picker instead.
    #[cfg(not(target_arch = "wasm32"))]
    pub(crate) fn show_at(&mut self, near: Option<&Path>) {
        if let Some(dir) = near.and_then(Path::parent).filter(|d| d.is_dir()) {
            self.folder = dir.to_path_buf();
        }
        self.open = true;
        self.refresh();
    }

    /// The folder shown.
    pub(crate) fn folder(&self) -> &Path {
        &self.folder
    }

    /// Reads the folder again.
    fn refresh(&mut self) {
        self.entries.clear();
        self.error = None;
        match std::fs::read_dir(&self.folder) {
            Ok(read) => {
                for entry in read.flatten() {
                    let name = entry.file_name().to_string_lossy().into_owned();
                    let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
                    let is_obj = Path::new(&name)
                        .extension()
                        .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
                    if (is_dir || is_obj) && !name.starts_with('.') {
                        self.entries.push(Entry { name, is_dir });
                    }
                }
                self.entries
                    .sort_by(|a, b| b.is_dir.cmp(&a.is_dir).then(a.name.cmp(&b.name)));
            }
            Err(e) => self.error = Some(format!("{}: {e}", self.folder.display())),
        }
    }

    fn enter(&mut self, folder: PathBuf) {
        self.folder = folder;
        self.refresh();
    }

    /// Draws the dialog (if open); returns the file chosen, if one was.
    pub(crate) fn ui(&mut self, ctx: &egui::Context) -> Option<PathBuf> {
        if !self.open {
            return None;
        }
        let mut chosen = None;
        let mut open = true;
        egui::Window::new("Open scene")
            .open(&mut open)
            .default_size([420.0, 360.0])
            .collapsible(false)
            .show(ctx, |ui| chosen = self.contents(ui));
        if !open || chosen.is_some() {
            self.open = false;
        }
        chosen
    }

    /// The dialog's widgets.
    pub(crate) fn contents(&mut self, ui: &mut egui::Ui) -> Option<PathBuf> {
        let mut chosen = None;
        ui.horizontal(|ui| {
            if ui.button("Up").clicked()
                && let Some(parent) = self.folder.parent()
            {
                let parent = parent.to_path_buf();
                self.enter(parent);
            }
            ui.label(self.folder().display().to_string());
        });
        if let Some(e) = &self.error {
            ui.colored_label(ui.visuals().error_fg_color, e);
        }
        ui.separator();
        let mut go = None;
        egui::ScrollArea::vertical()
            .max_height(240.0)
            .auto_shrink([false, true])
            .show(ui, |ui| {
                for e in &self.entries {
                    let label = if e.is_dir {
                        format!("{}/", e.name)
                    } else {
                        e.name.clone()
                    };
                    if ui.selectable_label(false, label).clicked() {
                        go = Some(e.clone());
                    }
                }
                if self.entries.is_empty() {
                    ui.weak("no folders or .obj files here");
                }
            });
        if let Some(e) = go {
            let path = self.folder.join(&e.name);
            if e.is_dir {
                self.enter(path);
            } else {
                chosen = Some(path);
            }
        }
        ui.separator();
        ui.horizontal(|ui| {
            let label = ui.label("Path:");
            let field = ui
                .text_edit_singleline(&mut self.path_text)
                .labelled_by(label.id);
            let enter = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            if (ui.button("Open").clicked() || enter) && !self.path_text.trim().is_empty() {
                let typed = PathBuf::from(self.path_text.trim());
                let path = if typed.is_absolute() {
                    typed
                } else {
                    self.folder.join(typed)
                };
                if path.is_dir() {
                    self.enter(path);
                } else {
                    chosen = Some(path);
                }
            }
        });
        chosen
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    #[test]
    fn browsing_and_choosing_a_file() {
        let root = std::env::temp_dir().join(format!("viewer-dialog-{}", std::process::id()));
        let sub = root.join("models");
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("teapot.obj"), "").unwrap();
        std::fs::write(sub.join("notes.txt"), "").unwrap();
        let mut dialog = OpenDialog::new(root.clone());
        dialog.show_at(None);
        let mut harness = Harness::new_ui_state(
            |ui, state: &mut (OpenDialog, Option<PathBuf>)| {
                if let Some(p) = state.0.contents(ui) {
                    state.1 = Some(p);
                }
            },
            (dialog, None),
        );
        harness.get_by_label("models/").click();
        harness.run();
        assert_eq!(harness.state().0.folder(), sub.as_path());
        // Only .obj files and folders are listed.
        assert!(harness.query_by_label("notes.txt").is_none());
        harness.get_by_label("teapot.obj").click();
        harness.run();
        assert_eq!(
            harness.state().1.as_deref(),
            Some(sub.join("teapot.obj").as_path())
        );
        harness.get_by_label("Up").click();
        harness.run();
        assert_eq!(harness.state().0.folder(), root.as_path());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
