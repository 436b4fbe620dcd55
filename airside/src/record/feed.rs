//! Feeding a recorder from a vehicle in the same process (`airside land`, `airside campaign`):
//! the link adapter builds the very messages the station would receive (telemetry at the link's
//! 50 Hz of vehicle time, events, camera frames), and the recorder logs them. Also the viewer
//! layout (blueprint) every recording is opened with.
//!
//! Frames: as in [`super`]; times are vehicle seconds.

use re_sdk::blueprint::{
    Blueprint, Horizontal, Spatial2DView, Spatial3DView, Tabs, TextLogView, TimeSeriesView,
    Vertical,
};

use super::{Recorder, paths};
use crate::link::adapter::{Adapter, LandingHooks, Wired};
use crate::runtime::Vehicle;

/// Logs a vehicle's telemetry, events and camera frames into a recorder.
#[derive(Debug)]
pub struct VehicleFeed {
    adapter: Adapter<Wired>,
    recorder: Recorder,
    next_telemetry_s: Option<f64>,
    camera_every: u64,
    frames_seen: u64,
    last_frame_s: Option<f64>,
}

impl VehicleFeed {
    /// Logs camera frames reduced by `downscale` (1: full resolution), one in `camera_every`.
    pub fn new(recorder: Recorder, downscale: u32, camera_every: u64) -> Self {
        Self {
            adapter: Adapter::new(Wired::with_downscale(downscale)),
            recorder,
            next_telemetry_s: None,
            camera_every: camera_every.max(1),
            frames_seen: 0,
            last_frame_s: None,
        }
    }

    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    pub fn recorder_mut(&mut self) -> &mut Recorder {
        &mut self.recorder
    }

    pub fn into_recorder(self) -> Recorder {
        self.recorder
    }

    /// Call after every vehicle step; `wall_us` is the wall clock, microseconds since the epoch.
    pub fn observe(&mut self, v: &Vehicle, wall_us: u64) {
        self.adapter.after_step(v);
        let t = v.time_s();
        let wall = (wall_us > 0).then_some(wall_us);
        if self.next_telemetry_s.is_none_or(|n| t + 1e-9 >= n) {
            let period = 1.0 / protocol::TELEMETRY_RATE_HZ;
            self.next_telemetry_s =
                Some(self.next_telemetry_s.map_or(t, |n| n.max(t - period)) + period);
            for e in self.adapter.events(v) {
                self.recorder.log_event(&e, wall);
            }
            let tel = self.adapter.telemetry(v, None, 0, wall_us);
            self.recorder.log_telemetry(&tel);
        }
        if let Some(c) = v.last_camera()
            && self.last_frame_s != Some(c.valid_at_s)
        {
            self.last_frame_s = Some(c.valid_at_s);
            self.frames_seen += 1;
            if c.value.complete
                && (self.frames_seen - 1).is_multiple_of(self.camera_every)
                && let Some(f) = self.adapter.hooks_mut().camera_frame(v)
            {
                self.recorder.log_camera(&f, wall);
            }
        }
    }
}

/// The layout a recording opens with: the 3D scene with the camera image and the event log
/// beside it, the landing step, innovations and gating below.
pub fn blueprint() -> Blueprint {
    let scene = Spatial3DView::new("scene").with_origin(paths::WORLD);
    let camera = Spatial2DView::new("camera").with_origin(paths::CAMERA_IMAGE);
    let events = TextLogView::new("events").with_origin(paths::EVENTS);
    let landing = TimeSeriesView::new("landing step (rh, d, s, a)").with_origin("landing");
    let innovation =
        TimeSeriesView::new("innovations (E, N, U)").with_origin("estimator/innovation");
    let gating =
        TimeSeriesView::new("rejections (gate, invalid, stale)").with_origin("estimator/gating");
    Blueprint::new(
        Vertical::new([
            Horizontal::new([
                scene.into(),
                Vertical::new([camera.into(), events.into()]).with_row_shares([0.6, 0.4]).into(),
            ])
            .with_column_shares([0.62, 0.38])
            .into(),
            Tabs::new([landing.into(), innovation.into(), gating.into()]).into(),
        ])
        .with_row_shares([0.65, 0.35]),
    )
}
