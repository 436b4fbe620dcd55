//! Rerun recordings: one recorder, fed by the messages that cross the link (`protocol::msg`)
//! and a scene description (the vehicle's camera, pattern and airframe, as its `welcome` gives
//! them), so the station (`gcs --rerun …`) and the headless commands (`airside land --rrd F`,
//! `airside campaign --rrd DIR`) write the same entities. It knows the vehicle only through the
//! protocol: no simulator, no flight stack. README has the table of entity paths; [`paths`]
//! holds them.
//!
//! Frames: the recording's world is the vehicle's world frame, ENU metres with z up, declared
//! with `ViewCoordinates::RIGHT_HAND_Z_UP` at [`paths::WORLD`]. The helicopter's transform maps
//! its body frame (FLU) into the world; the camera sits under it through the mount
//! (`body_from_camera`, OpenCV axes: x right, y down, z along the optical axis, which is Rerun's
//! default `RDF` for a pinhole), so the image appears in 3D below the helicopter. The platform's
//! transform maps the platform frame (board centre, z up, rotated by the heading about world z)
//! into the world. Image coordinates follow Rerun (the first pixel spans 0..1), so OpenCV pixel
//! centres (integers) are shifted by half a pixel.
//!
//! Timelines: [`SIM_TIME`] is vehicle time (seconds since the vehicle started), [`WALL_TIME`]
//! the wall clock (the vehicle's for telemetry, the recorder's for the rest).
//!
//! The mapping from messages to archetypes is in [`scene`] (pure functions); this module keeps
//! the stream, the tracks and the timing. [`exit`] is the exit-status convention of both
//! binaries and the Ctrl-C handler that finishes the open recordings: here, below both, because
//! the station has it without the simulator.

mod columns;
pub mod exit;
mod layout;
pub mod paths;
pub mod scene;
pub mod sink;
mod stream;
mod track;

use protocol::msg::{CameraFrame, Event, Telemetry};
use re_sdk::RecordingStream;
use re_sdk::log::TimeColumn;
use re_sdk_types::archetypes::{Image, LineStrips3D, Pinhole, Points2D, Points3D, TextLog};

pub use scene::{Scene, Static};
pub use sink::{APP_ID, FLUSH_TIMEOUT, RecordError, Sink};
pub use stream::{SIM_TIME, WALL_TIME};
pub use track::TRACK_POINTS;

use columns::TelemetryColumns;
use stream::ok;
use track::Track;

/// The platform's track keeps a new point only once the estimate moved this far from the last.
const PLATFORM_STILL_M: f64 = 0.01;

/// Tracks are re-logged whole at most this often (vehicle time): each log replaces the strip.
const TRACK_LOG_PERIOD_S: f64 = 0.5;

/// Telemetry samples kept before they are sent as columns, by default (the station's live view:
/// a tenth of a second at the link's 50 Hz); see [`Recorder::set_telemetry_batch`].
pub const TELEMETRY_BATCH: usize = 5;

/// The recorder: a Rerun stream, the scene's static parts, and the tracks it re-logs.
#[derive(Debug)]
pub struct Recorder {
    rec: RecordingStream,
    scene: Scene,
    gps: Track,
    vision: Track,
    estimate: Track,
    reference: Track,
    truth: Track,
    platform: Track,
    broadcast: Track,
    /// The platform's velocity arrow of the latest sample, logged with the tracks.
    platform_velocity: Option<re_sdk_types::archetypes::Arrows3D>,
    last_track_log_s: Option<f64>,
    /// The downscale of the image the current pinhole describes.
    pinhole_downscale: Option<u32>,
    /// Wall time of the latest telemetry, for messages that carry none.
    last_wall_us: Option<u64>,
    /// Telemetry not sent yet, and how many samples to keep before sending.
    columns: TelemetryColumns,
    telemetry_batch: usize,
}

impl Recorder {
    /// Opens a recording on `sink`, named `name`, and logs the static scene and the layout.
    pub fn open(sink: &Sink, name: &str, scene: Scene) -> Result<Self, RecordError> {
        let rec = sink.open(name)?;
        Ok(Self::new(rec, scene))
    }

    /// A recorder on an existing stream; logs the static scene.
    pub fn new(rec: RecordingStream, scene: Scene) -> Self {
        let r = Self {
            rec,
            scene,
            gps: Track::default(),
            vision: Track::default(),
            estimate: Track::default(),
            reference: Track::default(),
            truth: Track::default(),
            platform: Track::default(),
            broadcast: Track::default(),
            platform_velocity: None,
            last_track_log_s: None,
            pinhole_downscale: None,
            last_wall_us: None,
            columns: TelemetryColumns::new(),
            telemetry_batch: TELEMETRY_BATCH,
        };
        r.log_static();
        r
    }

    /// The stream (for flushing from a signal handler: take a weak clone).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The scene the static entities were drawn from.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Draws the static entities anew from `scene` (the station on connecting to a vehicle:
    /// its `welcome` describes it); nothing is logged when the scene is the one drawn already.
    pub fn set_scene(&mut self, scene: Scene) {
        if scene == self.scene {
            return;
        }
        self.scene = scene;
        // The pinhole is the camera's: the next image logs the new one.
        self.pinhole_downscale = None;
        self.log_static();
    }

    fn log_static(&self) {
        let rec = &self.rec;
        for (path, entity) in self.scene.static_entities() {
            ok(match &entity {
                Static::View(v) => rec.log_static(path, v),
                Static::Boxes(b) => rec.log_static(path, b),
                Static::Transform(t) => rec.log_static(path, t),
            });
        }
    }

    fn set_time(&mut self, sim_s: f64, wall_us: Option<u64>) {
        self.rec.set_duration_secs(SIM_TIME, sim_s);
        if let Some(w) = wall_us.or(self.last_wall_us) {
            self.rec.set_timestamp_secs_since_epoch(WALL_TIME, w as f64 * 1e-6);
        }
    }

    /// Sends telemetry in chunks of `n` samples (at least 1): fewer, larger chunks cost less to
    /// log and write; a viewer sees each sample up to `n - 1` samples late. A flush or finish
    /// sends what is kept.
    pub fn set_telemetry_batch(&mut self, n: usize) {
        self.telemetry_batch = n.max(1);
    }

    /// One telemetry sample: poses, tracks (the platform's and its broadcast's too), the
    /// platform's velocity (logged with the tracks), landing step, the motion relative to the
    /// platform, innovations and gating. The poses,
    /// landing step, innovations and gating are kept and sent as columns, a chunk per entity
    /// every [`Self::set_telemetry_batch`] samples.
    pub fn log_telemetry(&mut self, t: &Telemetry) {
        let wall = (t.wall_time_us > 0).then_some(t.wall_time_us);
        self.last_wall_us = wall.or(self.last_wall_us);
        self.set_time(t.time_s, wall);
        let wall_s = self.last_wall_us.map(|w| w as f64 * 1e-6);
        let (rec, c, ts) = (&self.rec, &mut self.columns, t.time_s);
        let s = &t.state;
        c.heli.push_pose(rec, ts, wall_s, scene::pose_parts(s.pos_in_world_m, s.euler_rad));
        c.platform.push_pose(
            rec,
            ts,
            wall_s,
            scene::platform_pose_parts(s.platform_pos_in_world_m, s.platform_heading_rad),
        );
        if let Some(tr) = &t.truth {
            c.true_heli.push_pose(
                rec,
                ts,
                wall_s,
                scene::pose_parts(tr.pos_in_world_m, tr.euler_rad),
            );
            c.true_platform.push_pose(
                rec,
                ts,
                wall_s,
                scene::platform_pose_parts(tr.platform_pos_in_world_m, tr.platform_heading_rad),
            );
            self.truth.push(t.time_s, tr.pos_in_world_m);
        }
        if let Some(l) = &t.landing {
            for (series, v) in c.landing.iter_mut().zip([l.rh_m, l.d_m, l.s_mps, l.a_m]) {
                series.push(rec, ts, wall_s, &[v]);
            }
        }
        if let Some((position, speed)) = scene::relative_to_platform(s) {
            c.relative[0].push(rec, ts, wall_s, &position);
            c.relative[1].push(rec, ts, wall_s, &speed);
        }
        if let Some(g) = t.gps.last() {
            let r = scene::minus(g.pos_in_world_m, s.pos_in_world_m);
            c.innovation_gps.push(rec, ts, wall_s, &r);
        }
        let vision_world: Vec<[f64; 3]> = t
            .vision
            .iter()
            .map(|v| {
                self.scene.vision_in_world(
                    v.camera_in_platform_m,
                    v.platform_from_camera_wxyz,
                    s.platform_pos_in_world_m,
                    s.platform_heading_rad,
                )
            })
            .collect();
        if let Some(v) = vision_world.last() {
            c.innovation_vision.push(rec, ts, wall_s, &scene::minus(*v, s.pos_in_world_m));
        }
        let d = &t.diagnostics;
        for (series, counts) in c.gating.iter_mut().zip([&d.gps, &d.compass, &d.vision]) {
            series.push(rec, ts, wall_s, &scene::rejections(counts));
        }
        c.pending += 1;
        if c.pending >= self.telemetry_batch {
            c.send(rec);
        }

        for g in &t.gps {
            self.gps.push(g.valid_at_s, g.pos_in_world_m);
        }
        for (v, p) in t.vision.iter().zip(&vision_world) {
            self.vision.push(v.valid_at_s, *p);
        }
        self.estimate.push(t.time_s, s.pos_in_world_m);
        self.reference.push(t.time_s, t.reference.pos_in_world_m);
        // A still platform's estimate barely moves: a point that did not move is not kept, so
        // its strip is not re-logged for nothing.
        let p = s.platform_pos_in_world_m;
        let moved = self.platform.points.back().is_none_or(|b| {
            (0..3).map(|i| (f64::from(b[i]) - p[i]).powi(2)).sum::<f64>() > PLATFORM_STILL_M.powi(2)
        });
        if s.platform_known && moved {
            self.platform.push(t.time_s, p);
        }
        for b in &t.platform_broadcast {
            self.broadcast.push(b.valid_at_s, b.pos_in_world_m);
        }
        if let Some(a) = scene::platform_velocity_arrow(s) {
            self.platform_velocity = Some(a);
        }
        let due = self
            .last_track_log_s
            .is_none_or(|l| t.time_s - l >= TRACK_LOG_PERIOD_S || t.time_s < l || t.landed);
        if due {
            self.last_track_log_s = Some(t.time_s);
            self.log_tracks();
        }
    }

    fn log_tracks(&mut self) {
        let rec = &self.rec;
        if let Some(a) = self.platform_velocity.take() {
            ok(rec.log(paths::PLATFORM_VELOCITY, &a));
        }
        for (path, track, color) in [
            (paths::TRACK_GPS, &mut self.gps, scene::GPS_COLOR),
            (paths::TRACK_VISION, &mut self.vision, scene::VISION_COLOR),
            (paths::TRACK_PLATFORM_BROADCAST, &mut self.broadcast, scene::BROADCAST_COLOR),
        ] {
            if std::mem::take(&mut track.dirty) {
                let pts = track.points.iter().copied();
                ok(rec.log(
                    path,
                    &Points3D::new(pts).with_colors([color]).with_radii([scene::POINT_RADIUS_M]),
                ));
            }
        }
        for (path, track, color) in [
            (paths::TRACK_ESTIMATE, &mut self.estimate, scene::ESTIMATE_COLOR),
            (paths::TRACK_REFERENCE, &mut self.reference, scene::REFERENCE_COLOR),
            (paths::TRACK_TRUTH, &mut self.truth, scene::TRUTH_COLOR),
            (paths::TRACK_PLATFORM, &mut self.platform, scene::PLATFORM_COLOR),
        ] {
            if std::mem::take(&mut track.dirty) {
                let strip: Vec<[f32; 3]> = track.points.iter().copied().collect();
                ok(rec.log(
                    path,
                    &LineStrips3D::new([strip])
                        .with_colors([color])
                        .with_radii([scene::LINE_RADIUS_M]),
                ));
            }
        }
    }

    /// One camera frame (any downscale) with its detected corners.
    pub fn log_camera(&mut self, f: &CameraFrame, wall_us: Option<u64>) {
        let Some(image) = scene::image(f) else { return };
        self.log_image(f, image, wall_us);
    }

    /// [`Self::log_camera`] of a frame given away: its pixels are not copied.
    pub fn log_camera_owned(&mut self, mut f: CameraFrame, wall_us: Option<u64>) {
        let gray8 = std::mem::take(&mut f.gray8);
        let Some(image) = scene::image_of(gray8, f.width_px, f.height_px) else { return };
        self.log_image(&f, image, wall_us);
    }

    fn log_image(&mut self, f: &CameraFrame, image: Image, wall_us: Option<u64>) {
        self.set_time(f.time_s, wall_us);
        if self.pinhole_downscale != Some(f.downscale)
            && let Some(camera) = &self.scene.camera
        {
            self.pinhole_downscale = Some(f.downscale);
            let pinhole: Pinhole = scene::pinhole(camera, f.downscale);
            ok(self.rec.log(paths::CAMERA_IMAGE, &pinhole));
        }
        // An image is a chunk of its own: the batcher would only copy it into a bigger one.
        let mut times = vec![TimeColumn::new_duration_secs(SIM_TIME, [f.time_s])];
        if let Some(w) = wall_us.or(self.last_wall_us) {
            times.push(TimeColumn::new_timestamp_secs_since_epoch(WALL_TIME, [w as f64 * 1e-6]));
        }
        ok(image
            .columns_of_unit_batches()
            .map_err(re_sdk::RecordingStreamError::from)
            .and_then(|c| self.rec.send_columns(paths::CAMERA_IMAGE, times, c)));
        let corners = scene::corners(f);
        ok(self.rec.log(
            paths::CAMERA_CORNERS,
            &Points2D::new(corners).with_colors([scene::CORNER_COLOR]).with_radii([2.0f32]),
        ));
    }

    /// One vehicle event as a text log line.
    pub fn log_event(&mut self, e: &Event, wall_us: Option<u64>) {
        self.set_time(e.time_s, wall_us);
        let (text, level) = scene::event_text(e);
        ok(self.rec.log(paths::EVENTS, &TextLog::new(text).with_level(level)));
    }

    /// A line of the recorder's own (a run's outcome, say) in the event log.
    pub fn log_note(&mut self, time_s: f64, text: &str) {
        self.set_time(time_s, None);
        ok(self.rec.log(paths::EVENTS, &TextLog::new(text).with_level("INFO")));
    }

    /// Sends the telemetry kept and waits (at most [`FLUSH_TIMEOUT`]) until everything logged
    /// so far has reached the sink.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.columns.send(&self.rec);
        self.rec.flush_with_timeout(FLUSH_TIMEOUT).map_err(|e| RecordError::Flush(e.to_string()))
    }

    /// Flushes and closes the recording: a file gets its footer and is complete.
    pub fn finish(mut self) -> Result<(), RecordError> {
        let r = self.flush();
        self.rec.finalize_deferred_sinks();
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_path_is_under_a_documented_root() {
        for p in paths::ALL {
            assert!(
                p.starts_with("world")
                    || p.starts_with("landing/")
                    || p.starts_with("estimator/")
                    || *p == "events",
                "{p}"
            );
        }
    }

    /// A scene set anew is drawn anew (the station's on connecting), the same one is not.
    #[test]
    fn the_recorder_takes_the_scene_of_the_vehicle() {
        let (rec, storage) = sink::memory("test").expect("a memory stream");
        let mut r = Recorder::new(rec, Scene::default());
        let scene = Scene::from_welcome(&protocol::fixtures::welcome_full());
        r.set_scene(scene.clone());
        assert_eq!(r.scene(), &scene);
        r.flush().expect("flush");
        assert!(!storage.take().is_empty());
        r.set_scene(scene);
        r.flush().expect("flush");
        assert!(storage.take().is_empty(), "the same scene logs nothing");
    }

    #[test]
    fn telemetry_events_and_frames_log_without_errors() {
        let (rec, storage) = sink::memory("test").expect("a memory stream");
        let mut r = Recorder::new(rec, Scene::from_welcome(&protocol::fixtures::welcome_full()));
        r.set_telemetry_batch(3);
        for k in 0..10 {
            let mut t = protocol::fixtures::telemetry_full();
            t.time_s = 0.02 * f64::from(k);
            r.log_telemetry(&t);
        }
        let e = Event { seq: 1, time_s: 0.1, kind: protocol::EventKind::TargetLost };
        r.log_event(&e, None);
        let f = CameraFrame {
            seq: 1,
            time_s: 0.1,
            width_px: 2,
            height_px: 1,
            gray8: vec![0, 255],
            downscale: 2,
            corners_px: vec![[0.5, 0.25]],
        };
        r.log_camera(&f, Some(1));
        r.log_note(0.2, "done");
        r.finish().expect("finish");
        assert!(!storage.take().is_empty());
    }
}
