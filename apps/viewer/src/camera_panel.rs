//! The side panel's camera section: orbit or fly (and the fly speed), the
//! current camera in `gridtrace render`'s terms, the button that copies the
//! command rendering this view headless, and saving the viewpoint the
//! scene opens at next time.
//!
//! Not from the paper. Draws and reports clicks only; the app acts on them.

use eframe::egui;
use scene::Camera;

use crate::fly::Fly;

/// What was clicked in the camera section.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct CameraClicks {
    /// "Copy command".
    pub(crate) copy: bool,
    /// "Save viewpoint".
    pub(crate) save: bool,
    /// "Forget viewpoint".
    pub(crate) forget: bool,
}

/// The label of the fly toggle (its key is V).
pub(crate) const FLY_LABEL: &str = "Fly (V)";

/// The camera section: `fly` is edited in place; `speed` is the fly speed
/// in scene units per second; `saved` whether this scene has a saved
/// viewpoint; `command` the `gridtrace render` line for the view.
pub(crate) fn camera_section(
    ui: &mut egui::Ui,
    fly: &mut Fly,
    camera: &Camera,
    speed: f32,
    saved: bool,
    command: &str,
) -> CameraClicks {
    let mut clicks = CameraClicks::default();
    egui::CollapsingHeader::new("Camera")
        .default_open(true)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.radio_value(&mut fly.on, false, "Orbit");
                ui.radio_value(&mut fly.on, true, FLY_LABEL);
            });
            if fly.on {
                ui.horizontal(|ui| {
                    ui.label(format!("speed {speed:.3} units/s"));
                    if ui.small_button("−").clicked() {
                        fly.scroll(-crate::fly::WHEEL_POINTS_PER_DOUBLING);
                    }
                    if ui.small_button("+").clicked() {
                        fly.scroll(crate::fly::WHEEL_POINTS_PER_DOUBLING);
                    }
                });
            }
            let v = |p: glam::Vec3| format!("{:.4}, {:.4}, {:.4}", p.x, p.y, p.z);
            egui::Grid::new("camera").show(ui, |ui| {
                for (name, value) in [
                    ("eye", v(camera.eye())),
                    ("target", v(camera.target())),
                    ("up", v(camera.up())),
                    ("fov", format!("{:.2}°", camera.vfov_deg())),
                ] {
                    ui.label(name);
                    ui.monospace(value);
                    ui.end_row();
                }
            });
            ui.horizontal(|ui| {
                clicks.copy = ui.button("Copy command").on_hover_text(command).clicked();
                clicks.save = ui
                    .button("Save viewpoint")
                    .on_hover_text("open this scene here next time (R comes back here)")
                    .clicked();
                if saved {
                    clicks.forget = ui.small_button("Forget viewpoint").clicked();
                }
            });
        });
    clicks
}
