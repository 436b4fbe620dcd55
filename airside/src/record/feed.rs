//! Feeding a recorder from a vehicle in the same process (`airside land`, `airside campaign`):
//! the link adapter builds the very messages the station would receive (telemetry at the link's
//! 50 Hz of vehicle time, events, camera frames), and the recorder logs them. Also the viewer
//! layout (blueprint) every recording is opened with.
//!
//! The logging itself (conversion to Rerun's components, about twenty calls per telemetry) runs
//! on a thread of its own: the simulation only builds the messages and hands them over, so on
//! more than one core a recorded landing takes little longer than one without. The hand-over is
//! a bounded queue: a recorder that falls behind slows the simulation rather than lose data.
//!
//! Frames: as in [`super`]; times are vehicle seconds.

use std::sync::mpsc;
use std::thread::JoinHandle;

use protocol::{CameraFrame, Event, Telemetry};
use re_sdk::blueprint::{
    Blueprint, Horizontal, Spatial2DView, Spatial3DView, Tabs, TextLogView, TimeSeriesView,
    Vertical,
};

use super::{Recorder, paths};
use crate::link::adapter::{Adapter, LandingHooks, Wired};
use crate::runtime::Vehicle;

/// What the simulation hands to the recording thread, with the wall clock (µs since the epoch).
#[derive(Debug)]
enum Msg {
    Telemetry(Box<Telemetry>),
    Event(Event, Option<u64>),
    Camera(Box<CameraFrame>, Option<u64>),
}

/// Logs a vehicle's telemetry, events and camera frames into a recorder (on its own thread).
#[derive(Debug)]
pub struct VehicleFeed {
    adapter: Adapter<Wired>,
    tx: mpsc::SyncSender<Msg>,
    worker: JoinHandle<Recorder>,
    next_telemetry_s: Option<f64>,
    camera_every: u64,
    frames_seen: u64,
    last_frame_s: Option<f64>,
}

/// Messages the simulation may be ahead of the recording thread (about two seconds of vehicle
/// time with camera frames).
const QUEUE: usize = 256;

impl VehicleFeed {
    /// Logs camera frames reduced by `downscale` (1: full resolution), one in `camera_every`.
    pub fn new(recorder: Recorder, downscale: u32, camera_every: u64) -> Self {
        let (tx, rx) = mpsc::sync_channel::<Msg>(QUEUE);
        let worker = std::thread::spawn(move || {
            let mut recorder = recorder;
            for m in rx {
                match m {
                    Msg::Telemetry(t) => recorder.log_telemetry(&t),
                    Msg::Event(e, wall) => recorder.log_event(&e, wall),
                    Msg::Camera(f, wall) => recorder.log_camera(&f, wall),
                }
            }
            recorder
        });
        Self {
            adapter: Adapter::new(Wired::with_downscale(downscale)),
            tx,
            worker,
            next_telemetry_s: None,
            camera_every: camera_every.max(1),
            frames_seen: 0,
            last_frame_s: None,
        }
    }

    /// Waits until everything handed over is logged and gives the recorder back.
    pub fn into_recorder(self) -> Recorder {
        drop(self.tx);
        match self.worker.join() {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    }

    fn send(&self, m: Msg) {
        // The thread ends only when the feed is done with it, or by a panic that
        // `into_recorder` passes on: a failed send has nothing left to tell.
        let _ = self.tx.send(m);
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
                self.send(Msg::Event(e, wall));
            }
            let tel = self.adapter.telemetry(v, None, 0, wall_us);
            self.send(Msg::Telemetry(Box::new(tel)));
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
                self.send(Msg::Camera(Box::new(f), wall));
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
