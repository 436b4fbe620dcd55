//! Rerun recordings: one recorder, fed by the messages that cross the link (`protocol::msg`),
//! so the station (`gcs --rerun …`) and the headless commands (`airside land --rrd F`,
//! `airside campaign --rrd DIR`) write the same entities. README has the table of entity paths;
//! [`paths`] holds them.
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
//! the stream, the tracks and the timing.

pub mod feed;
mod layout;
pub mod paths;
pub mod scene;
pub mod sink;

use std::collections::VecDeque;

use protocol::msg::{CameraFrame, Event, Telemetry};
use re_sdk::RecordingStream;
use re_sdk::log::TimeColumn;
use re_sdk_types::archetypes::{
    Image, LineStrips3D, Pinhole, Points2D, Points3D, Scalars, TextLog, Transform3D,
    ViewCoordinates,
};
use re_sdk_types::datatypes::Quaternion;

pub use scene::Scene;
pub use sink::{APP_ID, FLUSH_TIMEOUT, RecordError, Sink};

/// Vehicle time, seconds (a duration timeline).
pub const SIM_TIME: &str = "sim_time";
/// The wall clock (a timestamp timeline).
pub const WALL_TIME: &str = "wall_time";

/// Tracks keep at most this many points each (older ones drop out of the drawn strip).
pub const TRACK_POINTS: usize = 3000;
/// Track points closer in vehicle time than this are merged (one kept).
const TRACK_SPACING_S: f64 = 0.1;
/// Tracks are re-logged whole at most this often (vehicle time): each log replaces the strip.
const TRACK_LOG_PERIOD_S: f64 = 0.5;

/// Telemetry samples kept before they are sent as columns, by default (the station's live view:
/// a tenth of a second at the link's 50 Hz); see [`Recorder::set_telemetry_batch`].
pub const TELEMETRY_BATCH: usize = 5;

/// What one telemetry entity holds per sample.
#[derive(Debug, Clone, Copy)]
enum Kind {
    /// A Transform3D: translation and rotation quaternion (x, y, z, w).
    Pose,
    /// Scalars, this many per sample.
    Scalars(usize),
}

/// The samples of one telemetry entity not sent yet: its times and values, sent as one chunk
/// (`send_columns`) instead of a `log` call each.
#[derive(Debug)]
struct Series {
    path: &'static str,
    kind: Kind,
    sim_s: Vec<f64>,
    /// The wall time of every sample, or of none.
    wall_s: Vec<f64>,
    values: Vec<f64>,
}

impl Series {
    fn new(path: &'static str, kind: Kind) -> Self {
        Self { path, kind, sim_s: Vec::new(), wall_s: Vec::new(), values: Vec::new() }
    }

    fn push(&mut self, rec: &RecordingStream, sim_s: f64, wall_s: Option<f64>, values: &[f64]) {
        // One chunk has a wall time for every row or for none.
        if !self.sim_s.is_empty() && wall_s.is_some() != (self.wall_s.len() == self.sim_s.len()) {
            self.send(rec);
        }
        self.sim_s.push(sim_s);
        self.wall_s.extend(wall_s);
        self.values.extend_from_slice(values);
    }

    fn push_pose(
        &mut self,
        rec: &RecordingStream,
        sim_s: f64,
        wall_s: Option<f64>,
        (t, q): ([f32; 3], Quaternion),
    ) {
        let [x, y, z, w] = q.0;
        let v = [t[0], t[1], t[2], x, y, z, w].map(f64::from);
        self.push(rec, sim_s, wall_s, &v);
    }

    fn send(&mut self, rec: &RecordingStream) {
        let n = self.sim_s.len();
        if n == 0 {
            return;
        }
        let mut times = vec![TimeColumn::new_duration_secs(SIM_TIME, self.sim_s.drain(..))];
        if self.wall_s.len() == n {
            times
                .push(TimeColumn::new_timestamp_secs_since_epoch(WALL_TIME, self.wall_s.drain(..)));
        }
        self.wall_s.clear();
        let values = std::mem::take(&mut self.values);
        let r = match self.kind {
            Kind::Pose => {
                let t = values.chunks_exact(7).map(|v| [v[0] as f32, v[1] as f32, v[2] as f32]);
                let q = values.chunks_exact(7).map(|v| {
                    Quaternion::from_xyzw([v[3] as f32, v[4] as f32, v[5] as f32, v[6] as f32])
                });
                Transform3D::update_fields()
                    .with_many_translation(t)
                    .with_many_quaternion(q)
                    .columns_of_unit_batches()
                    .map_err(re_sdk::RecordingStreamError::from)
                    .and_then(|c| rec.send_columns(self.path, times, c))
            }
            Kind::Scalars(k) => Scalars::update_fields()
                .with_scalars(values)
                .columns(std::iter::repeat_n(k, n))
                .map_err(re_sdk::RecordingStreamError::from)
                .and_then(|c| rec.send_columns(self.path, times, c)),
        };
        ok(r);
    }
}

/// The telemetry entities, sent as columns.
#[derive(Debug)]
struct TelemetryColumns {
    heli: Series,
    platform: Series,
    true_heli: Series,
    true_platform: Series,
    landing: [Series; 4],
    innovation_gps: Series,
    innovation_vision: Series,
    gating: [Series; 3],
    /// Samples since the last send.
    pending: usize,
}

impl TelemetryColumns {
    fn new() -> Self {
        Self {
            heli: Series::new(paths::HELI, Kind::Pose),
            platform: Series::new(paths::PLATFORM, Kind::Pose),
            true_heli: Series::new(paths::TRUE_HELI, Kind::Pose),
            true_platform: Series::new(paths::TRUE_PLATFORM, Kind::Pose),
            landing: [paths::LANDING_RH, paths::LANDING_D, paths::LANDING_S, paths::LANDING_A]
                .map(|p| Series::new(p, Kind::Scalars(1))),
            innovation_gps: Series::new(paths::INNOVATION_GPS, Kind::Scalars(3)),
            innovation_vision: Series::new(paths::INNOVATION_VISION, Kind::Scalars(3)),
            gating: [paths::GATING_GPS, paths::GATING_COMPASS, paths::GATING_VISION]
                .map(|p| Series::new(p, Kind::Scalars(3))),
            pending: 0,
        }
    }

    fn send(&mut self, rec: &RecordingStream) {
        self.pending = 0;
        for s in [
            &mut self.heli,
            &mut self.platform,
            &mut self.true_heli,
            &mut self.true_platform,
            &mut self.innovation_gps,
            &mut self.innovation_vision,
        ]
        .into_iter()
        .chain(&mut self.landing)
        .chain(&mut self.gating)
        {
            s.send(rec);
        }
    }
}

/// A bounded, decimated track of world positions.
#[derive(Debug, Clone, Default)]
struct Track {
    points: VecDeque<[f32; 3]>,
    last_s: Option<f64>,
    dirty: bool,
}

impl Track {
    fn push(&mut self, time_s: f64, p: [f64; 3]) {
        if self.last_s.is_some_and(|t| time_s - t < TRACK_SPACING_S && time_s >= t) {
            return;
        }
        if !p.iter().all(|x| x.is_finite()) {
            return;
        }
        if self.points.len() == TRACK_POINTS {
            self.points.pop_front();
        }
        self.points.push_back(p.map(|x| x as f32));
        self.last_s = Some(time_s);
        self.dirty = true;
    }
}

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

    fn log_static(&self) {
        let rec = &self.rec;
        ok(rec.log_static(paths::WORLD, &ViewCoordinates::RIGHT_HAND_Z_UP()));
        ok(rec.log_static(paths::HELI_BODY, &scene::helicopter_boxes(&self.scene, false)));
        ok(rec.log_static(paths::TRUE_HELI_BODY, &scene::helicopter_boxes(&self.scene, true)));
        ok(rec.log_static(paths::CAMERA, &scene::isometry(&self.scene.body_from_camera)));
        ok(rec.log_static(paths::PLATFORM_PATTERN, &scene::pattern_boxes(&self.scene.pattern)));
        ok(rec.log_static(paths::TRUE_PLATFORM_BOARD, &scene::board_outline(&self.scene.pattern)));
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

    /// One telemetry sample: poses, tracks, landing step, innovations and gating. The poses,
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
        if let Some(g) = t.gps.last() {
            let r = scene::minus(g.pos_in_world_m, s.pos_in_world_m);
            c.innovation_gps.push(rec, ts, wall_s, &r);
        }
        let vision_world: Vec<[f64; 3]> = t
            .vision
            .iter()
            .map(|v| {
                scene::vision_in_world(
                    v.camera_in_platform_m,
                    v.platform_from_camera_wxyz,
                    s.platform_pos_in_world_m,
                    s.platform_heading_rad,
                    &self.scene.body_from_camera,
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
        for (path, track, color) in [
            (paths::TRACK_GPS, &mut self.gps, scene::GPS_COLOR),
            (paths::TRACK_VISION, &mut self.vision, scene::VISION_COLOR),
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
        if self.pinhole_downscale != Some(f.downscale) {
            self.pinhole_downscale = Some(f.downscale);
            let pinhole: Pinhole = scene::pinhole(&self.scene.camera, f.downscale);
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

/// Logging only fails on serialisation of our own well-formed values; a recording must never
/// stop the flight, so such an error is reported once per kind on stderr and dropped.
fn ok(r: Result<(), re_sdk::RecordingStreamError>) {
    if let Err(e) = r {
        use std::sync::atomic::{AtomicBool, Ordering};
        static REPORTED: AtomicBool = AtomicBool::new(false);
        if !REPORTED.swap(true, Ordering::Relaxed) {
            eprintln!("recording: an entity was not logged: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_decimate_and_stay_bounded() {
        let mut t = Track::default();
        for k in 0..(TRACK_POINTS * 20) {
            t.push(k as f64 * 0.02, [k as f64, 0.0, 1.0]);
        }
        assert_eq!(t.points.len(), TRACK_POINTS);
        // 0.02 s apart, one kept per 0.1 s: every fifth (sixth where rounding falls short).
        let a = t.points[0][0];
        let b = t.points[1][0];
        assert!((5.0..=6.0).contains(&(b - a)), "{a} {b}");
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let mut t = Track::default();
        t.push(0.0, [f64::NAN, 0.0, 0.0]);
        assert!(t.points.is_empty());
    }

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

    /// A tapped frame developed on another renderer (the recording thread's clone) has the
    /// pixels the vehicle's own whole-frame develop gives, and tapping changes nothing else.
    #[test]
    fn a_tapped_frame_develops_into_the_whole_frame() {
        let cfg = crate::config::AirsideConfig::defaults().expect("defaults");
        let mut whole = crate::runtime::Vehicle::new(&cfg, 2);
        whole.set_camera_complete_every(1);
        let mut tapped = crate::runtime::Vehicle::new(&cfg, 2);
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
        let rec = re_sdk::RecordingStreamBuilder::new(APP_ID).memory();
        let (rec, storage) = rec.expect("a memory stream");
        let cfg = crate::config::AirsideConfig::defaults().expect("defaults");
        let scene = Scene::from_config(&cfg).expect("scene");
        let mut feed = feed::VehicleFeed::new(Recorder::new(rec, scene), 1);
        let mut v = crate::runtime::Vehicle::new(&cfg, 2);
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
