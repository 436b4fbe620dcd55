//! The camera's image as the vehicle last sent it (downscaled grayscale) with the corners the
//! vision system detected drawn over it.
//!
//! Frames: corners are in the sent image's pixels, `[u, v]` with u right and v down (OpenCV
//! image axes), so they scale with the displayed image.

use eframe::egui::{self, Color32, Stroke};

use crate::station::Station;

#[derive(Default)]
pub struct CameraPanel {
    texture: Option<egui::TextureHandle>,
    /// The frame the texture holds (re-uploaded only when a new frame arrives).
    shown_seq: Option<u64>,
}

impl std::fmt::Debug for CameraPanel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CameraPanel").field("shown_seq", &self.shown_seq).finish()
    }
}

impl CameraPanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, station: &Station) {
        let Some(frame) = &station.camera else {
            ui.label("no camera image yet");
            return;
        };
        let (w, h) = (frame.width_px as usize, frame.height_px as usize);
        if w == 0 || h == 0 || frame.gray8.len() != w * h {
            ui.label(format!(
                "camera frame {} is malformed ({}×{}, {} bytes)",
                frame.seq,
                w,
                h,
                frame.gray8.len()
            ));
            return;
        }
        if self.shown_seq != Some(frame.seq) || self.texture.is_none() {
            let image = egui::ColorImage::from_gray([w, h], &frame.gray8);
            match &mut self.texture {
                Some(t) => t.set(image, egui::TextureOptions::LINEAR),
                None => {
                    self.texture =
                        Some(ui.ctx().load_texture("camera", image, egui::TextureOptions::LINEAR));
                }
            }
            self.shown_seq = Some(frame.seq);
        }
        ui.label(format!(
            "t = {:.1} s · {}×{} (÷{}) · {} corners",
            frame.time_s,
            w,
            h,
            frame.downscale,
            frame.corners_px.len()
        ));
        let Some(texture) = &self.texture else { return };
        let avail = ui.available_size();
        let scale = (avail.x / w as f32).min(avail.y.max(60.0) / h as f32).max(0.05);
        let size = egui::vec2(w as f32 * scale, h as f32 * scale);
        let resp = ui.add(egui::Image::new((texture.id(), size)));
        let painter = ui.painter_at(resp.rect);
        for c in &frame.corners_px {
            // Pixel centres: a corner at [u, v] sits at (u + 0.5, v + 0.5) of the pixel grid.
            let p = resp.rect.min
                + egui::vec2((c[0] as f32 + 0.5) * scale, (c[1] as f32 + 0.5) * scale);
            painter.circle_stroke(p, 3.0, Stroke::new(1.5, Color32::from_rgb(255, 60, 60)));
        }
    }
}
