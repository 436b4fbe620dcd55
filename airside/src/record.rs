//! Feeding the recorder from a vehicle in the same process (`airside land`, `airside campaign`):
//! the link adapter builds the very messages the station would receive (telemetry at the link's
//! 50 Hz of vehicle time, events, camera frames), and the recorder logs them. Also the viewer
//! layout (blueprint) every recording is opened with.
//!
//! The logging itself (conversion to Rerun's components, about twenty calls per telemetry) runs
//! on a thread of its own: the simulation only builds the messages and hands them over, so on
//! more than one core a recorded landing takes little longer than one without. The camera images
//! are developed there too: the vehicle hands over a copy of each recorded frame as its vision
//! system left it (`Vehicle::set_camera_tap_every`: the exposure and the windows tracking
//! developed), and the recording thread's clone of the camera's renderer develops the rest, the
//! same pixels a whole-frame develop on the simulation's thread gives. The hand-over is a bounded
//! queue: a recorder that falls behind slows the simulation rather than lose data.
//!
//! The recorder itself is the `recorder` crate's, which knows the vehicle only through the
//! protocol; its scene is [`crate::describe::scene`].
//!
//! Frames: as in `recorder`; times are vehicle seconds.

use std::sync::mpsc;
use std::thread::JoinHandle;

use protocol::{Event, Telemetry};
use recorder::Recorder;

use crate::link::adapter::{self, Adapter, Wired};
use crate::runtime::{Vehicle, VehicleEvent};
use crate::sensors::camera::{CameraFrame, Renderer};

/// What the simulation hands to the recording thread, with the wall clock (µs since the epoch).
#[derive(Debug)]
enum Msg {
    Telemetry(Box<Telemetry>),
    Event(Event, Option<u64>),
    /// The camera's renderer, once before the first frame: the recording thread's own copy.
    Renderer(Box<Renderer>),
    /// A tapped frame to develop whole and log, with its number, time and detected corners.
    Frame {
        frame: Box<CameraFrame>,
        seq: u64,
        time_s: f64,
        corners_px: Vec<[f64; 2]>,
        wall: Option<u64>,
    },
}

/// The recording thread's side: the recorder, and the renderer that develops the frames.
struct Worker {
    recorder: Recorder,
    renderer: Option<Box<Renderer>>,
    downscale: u32,
}

impl Worker {
    fn handle(&mut self, m: Msg) {
        match m {
            Msg::Telemetry(t) => self.recorder.log_telemetry(&t),
            Msg::Event(e, wall) => self.recorder.log_event(&e, wall),
            Msg::Renderer(r) => self.renderer = Some(r),
            Msg::Frame { mut frame, seq, time_s, corners_px, wall } => {
                // The feed sends the renderer before the first frame.
                let Some(r) = self.renderer.as_mut() else { return };
                r.develop(&mut frame, None);
                let image = frame.into_image();
                let k = self.downscale;
                let pixels = if k == 1 {
                    (image.width(), image.height(), image.into_raw())
                } else {
                    adapter::downscaled(&image, k)
                };
                let f = adapter::frame_message(seq, time_s, pixels, &corners_px, k);
                self.recorder.log_camera_owned(f, wall);
            }
        }
    }
}

/// Logs a vehicle's telemetry, events and camera frames into a recorder (on its own thread).
#[derive(Debug)]
pub struct VehicleFeed {
    adapter: Adapter<Wired>,
    tx: mpsc::SyncSender<Msg>,
    worker: JoinHandle<Recorder>,
    next_telemetry_s: Option<f64>,
    renderer_sent: bool,
    frames_sent: u64,
}

/// Telemetry samples per chunk: five seconds of vehicle time (the station's live view keeps
/// fewer, for latency; a file has no one waiting).
const TELEMETRY_BATCH: usize = 250;

/// Messages the simulation may be ahead of the recording thread (about two seconds of vehicle
/// time with camera frames).
const QUEUE: usize = 256;

impl VehicleFeed {
    /// Logs the camera frames the vehicle taps (`Vehicle::set_camera_tap_every`: the caller
    /// decides which), reduced by `downscale` (1: full resolution).
    pub fn new(mut recorder: Recorder, downscale: u32) -> Self {
        recorder.set_telemetry_batch(TELEMETRY_BATCH);
        let (tx, rx) = mpsc::sync_channel::<Msg>(QUEUE);
        let downscale = downscale.max(1);
        let worker = std::thread::spawn(move || {
            let mut w = Worker { recorder, renderer: None, downscale };
            for m in rx {
                w.handle(m);
            }
            w.recorder
        });
        Self {
            adapter: Adapter::new(Wired::with_downscale(downscale)),
            tx,
            worker,
            next_telemetry_s: None,
            renderer_sent: false,
            frames_sent: 0,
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

    /// Call after every vehicle step with the events drained from it; `wall_us` is the wall
    /// clock, microseconds since the epoch. Takes the vehicle's tapped camera frame, if there is
    /// one.
    pub fn observe(&mut self, v: &mut Vehicle, events: &[VehicleEvent], wall_us: u64) {
        self.adapter.after_step(v, events);
        let t = v.time_s();
        let wall = (wall_us > 0).then_some(wall_us);
        if self.next_telemetry_s.is_none_or(|n| t + 1e-9 >= n) {
            let period = 1.0 / protocol::TELEMETRY_RATE_HZ;
            self.next_telemetry_s =
                Some(self.next_telemetry_s.map_or(t, |n| n.max(t - period)) + period);
            for e in self.adapter.events() {
                self.send(Msg::Event(e, wall));
            }
            let tel = self.adapter.telemetry(v, None, 0, wall_us);
            self.send(Msg::Telemetry(Box::new(tel)));
        }
        if let Some(tapped) = v.take_tapped_frame() {
            if !self.renderer_sent {
                let Some(r) = v.camera_renderer() else { return };
                self.send(Msg::Renderer(Box::new(r.clone())));
                self.renderer_sent = true;
            }
            // The tap is of the frame just delivered: its vision output is the last camera's.
            let corners_px = v
                .last_camera()
                .filter(|c| c.valid_at_s.to_bits() == tapped.valid_at_s.to_bits())
                .map(|c| c.value.vision.corners_px.iter().map(|p| [p.x, p.y]).collect())
                .unwrap_or_default();
            self.frames_sent += 1;
            self.send(Msg::Frame {
                frame: Box::new(tapped.value),
                seq: self.frames_sent,
                time_s: tapped.valid_at_s,
                corners_px,
                wall,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::AirsideConfig;

    /// A tapped frame developed on another renderer (the recording thread's clone) has the
    /// pixels the vehicle's own whole-frame develop gives, and tapping changes nothing else.
    #[test]
    fn a_tapped_frame_develops_into_the_whole_frame() {
        let cfg = AirsideConfig::defaults().expect("defaults");
        let mut whole = Vehicle::new(&cfg, 2);
        whole.set_camera_complete_every(1);
        let mut tapped = Vehicle::new(&cfg, 2);
        tapped.set_camera_complete_every(0);
        tapped.set_camera_tap_every(1);
        let mut renderer = tapped.camera_renderer().expect("a camera").clone();
        let mut frames = 0;
        for _ in 0..600 {
            whole.step();
            tapped.step();
            assert_eq!(whole.truth().heli.pos_in_world_m, tapped.truth().heli.pos_in_world_m);
            if let Some(mut f) = tapped.take_tapped_frame() {
                let w = whole.last_camera().expect("the same frame, developed whole");
                assert_eq!(w.valid_at_s.to_bits(), f.valid_at_s.to_bits());
                assert!(w.value.complete);
                renderer.develop(&mut f.value, None);
                assert!(f.value.is_complete());
                assert!(f.value.image().as_raw() == w.value.image.as_raw(), "pixels differ");
                frames += 1;
            }
        }
        assert!(frames >= 10, "{frames} frames");
    }

    #[test]
    fn a_landing_logs_to_memory_without_errors() {
        let (rec, storage) = recorder::sink::memory("test").expect("a memory stream");
        let cfg = AirsideConfig::defaults().expect("defaults");
        let scene = crate::describe::scene(&cfg).expect("scene");
        let mut feed = VehicleFeed::new(Recorder::new(rec, scene), 1);
        let mut v = Vehicle::new(&cfg, 2);
        v.set_camera_tap_every(1);
        for _ in 0..600 {
            v.step();
            let events = v.drain_events();
            feed.observe(&mut v, &events, 0);
        }
        let mut recorder = feed.into_recorder();
        recorder.flush().expect("flush");
        assert!(!storage.take().is_empty());
    }
}
