//! The station's panels. Each is a type with a `ui` method, as in egui's demo library; they
//! read the [`crate::station::Station`] and never touch the network (commands go out through a
//! channel).

pub mod camera;
pub mod commands;
pub mod landing;
pub mod link;
pub mod pilot;
pub mod plots;
pub mod telemetry;

use eframe::egui::Color32;

/// An sRGB colour from the linear-ish RGBA the tracks use.
pub fn color_of(rgba: [f32; 4]) -> Color32 {
    let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color32::from_rgba_unmultiplied(c(rgba[0]), c(rgba[1]), c(rgba[2]), c(rgba[3]))
}

pub const OK: Color32 = Color32::from_rgb(90, 200, 110);
pub const BAD: Color32 = Color32::from_rgb(235, 80, 70);
pub const WARN: Color32 = Color32::from_rgb(240, 180, 60);
