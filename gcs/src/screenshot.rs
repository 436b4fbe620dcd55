//! `gcs --screenshot F.png --after S`: the window renders itself to a PNG after S seconds of
//! running and closes (the README's picture, the GUI test). eframe hands the image to a
//! callback on its own schedule, so the state lives behind an atomic both sides share.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::Duration;

use eframe::egui;

/// A screenshot to take: where, and after how many seconds of running.
#[derive(Debug, Clone)]
pub struct ScreenshotPlan {
    pub path: PathBuf,
    pub after: Duration,
}

/// Where the screenshot stands, shared with the callback eframe calls.
const SHOT_IDLE: u8 = 0;
const SHOT_REQUESTED: u8 = 1;
const SHOT_SAVED: u8 = 2;
const SHOT_FAILED: u8 = 3;

/// A planned screenshot (or none) and where it stands. Clones share the state, so the caller
/// of `eframe::run_native` keeps one to ask [`Screenshot::failed`] after the window closed.
#[derive(Debug, Clone, Default)]
pub struct Screenshot {
    plan: Option<ScreenshotPlan>,
    state: Arc<AtomicU8>,
}

impl Screenshot {
    pub fn new(plan: Option<ScreenshotPlan>) -> Self {
        Self { plan, state: Arc::new(AtomicU8::new(SHOT_IDLE)) }
    }

    /// Called once per frame with the time the window has run: asks egui for the image once
    /// it is due, and closes the window once it is written (or failed).
    pub fn step(&self, ctx: &egui::Context, running: Duration) {
        let Some(plan) = &self.plan else { return };
        match self.state.load(Ordering::Acquire) {
            SHOT_IDLE if running >= plan.after => {
                self.state.store(SHOT_REQUESTED, Ordering::Release);
                let (path, state, ctx2) = (plan.path.clone(), self.state.clone(), ctx.clone());
                ctx.request_screenshot(move |image| {
                    let ok = match save_png(&path, &image) {
                        Ok(()) => {
                            eprintln!("gcs: screenshot written to {}", path.display());
                            true
                        }
                        Err(e) => {
                            eprintln!("gcs: screenshot {}: {e}", path.display());
                            false
                        }
                    };
                    state.store(if ok { SHOT_SAVED } else { SHOT_FAILED }, Ordering::Release);
                    ctx2.request_repaint();
                });
            }
            SHOT_IDLE => ctx.request_repaint_after(Duration::from_millis(100)),
            SHOT_SAVED | SHOT_FAILED => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
            _ => ctx.request_repaint(),
        }
    }

    /// Whether a planned screenshot failed (the binary exits non-zero then).
    pub fn failed(&self) -> bool {
        self.state.load(Ordering::Acquire) == SHOT_FAILED
    }
}

/// Writes an egui screenshot as an RGBA PNG.
pub fn save_png(path: &Path, image: &egui::ColorImage) -> Result<(), image::ImageError> {
    let [w, h] = image.size;
    let mut bytes = Vec::with_capacity(w * h * 4);
    for p in &image.pixels {
        bytes.extend_from_slice(&p.to_array());
    }
    image::save_buffer(path, &bytes, w as u32, h as u32, image::ExtendedColorType::Rgba8)
}
