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
pub mod scene;
pub mod sink;

use std::collections::VecDeque;

use protocol::msg::{CameraFrame, Event, Telemetry};
use re_sdk::RecordingStream;
use re_sdk_types::archetypes::{
    LineStrips3D, Pinhole, Points2D, Points3D, Scalars, TextLog, ViewCoordinates,
};

pub use scene::Scene;
pub use sink::{RecordError, Sink};

/// The Rerun application id of every heliland recording.
pub const APP_ID: &str = "heliland";
/// Vehicle time, seconds (a duration timeline).
pub const SIM_TIME: &str = "sim_time";
/// The wall clock (a timestamp timeline).
pub const WALL_TIME: &str = "wall_time";

/// The entity paths of a recording (the README table lists them with their archetypes).
pub mod paths {
    /// ViewCoordinates (static): ENU, z up.
    pub const WORLD: &str = "world";
    /// Transform3D: the estimated helicopter pose (what the controllers fly on).
    pub const HELI: &str = "world/helicopter";
    /// Boxes3D (static): the helicopter's body, skids and rotor disc in its body frame.
    pub const HELI_BODY: &str = "world/helicopter/body";
    /// Transform3D (static): the camera mount, `body_from_camera`.
    pub const CAMERA: &str = "world/helicopter/camera";
    /// Pinhole + Image: the camera's image at the resolution it was logged at.
    pub const CAMERA_IMAGE: &str = "world/helicopter/camera/image";
    /// Points2D: the pattern corners the vision system found in the image.
    pub const CAMERA_CORNERS: &str = "world/helicopter/camera/image/corners";
    /// Transform3D: the true helicopter pose (simulation only).
    pub const TRUE_HELI: &str = "world/truth/helicopter";
    /// Boxes3D (static): the true helicopter's outline.
    pub const TRUE_HELI_BODY: &str = "world/truth/helicopter/body";
    /// Transform3D: the platform pose the estimator holds.
    pub const PLATFORM: &str = "world/platform";
    /// Boxes3D (static): the dark board and its white rectangles, in the platform frame.
    pub const PLATFORM_PATTERN: &str = "world/platform/pattern";
    /// Transform3D: the true platform pose (simulation only).
    pub const TRUE_PLATFORM: &str = "world/truth/platform";
    /// Boxes3D (static): the true board's outline.
    pub const TRUE_PLATFORM_BOARD: &str = "world/truth/platform/board";
    /// Points3D: GPS fixes.
    pub const TRACK_GPS: &str = "world/tracks/gps";
    /// Points3D: vision fixes (the camera's position in the world, through the estimated
    /// platform pose).
    pub const TRACK_VISION: &str = "world/tracks/vision";
    /// LineStrips3D: the estimated position.
    pub const TRACK_ESTIMATE: &str = "world/tracks/estimate";
    /// LineStrips3D: the reference position the low-level controller is given.
    pub const TRACK_REFERENCE: &str = "world/tracks/reference";
    /// LineStrips3D: the true position (simulation only).
    pub const TRACK_TRUTH: &str = "world/tracks/truth";
    /// Scalars: the landing step's rh, d, s and a (Algorithm 2).
    pub const LANDING_RH: &str = "landing/rh";
    pub const LANDING_D: &str = "landing/d";
    pub const LANDING_S: &str = "landing/s";
    pub const LANDING_A: &str = "landing/a";
    /// Scalars (east, north, up): the latest GPS fix minus the estimate.
    pub const INNOVATION_GPS: &str = "estimator/innovation/gps";
    /// Scalars (east, north, up): the latest vision position minus the estimate.
    pub const INNOVATION_VISION: &str = "estimator/innovation/vision";
    /// Scalars (gate, invalid, stale): rejection counts per source.
    pub const GATING_GPS: &str = "estimator/gating/gps";
    pub const GATING_COMPASS: &str = "estimator/gating/compass";
    pub const GATING_VISION: &str = "estimator/gating/vision";
    /// TextLog: vehicle events (mode, step, target lost/found, touchdown, failsafe, command).
    pub const EVENTS: &str = "events";

    /// Every documented path that carries data in a simulated landing's recording.
    pub const ALL: &[&str] = &[
        WORLD,
        HELI,
        HELI_BODY,
        CAMERA,
        CAMERA_IMAGE,
        CAMERA_CORNERS,
        TRUE_HELI,
        TRUE_HELI_BODY,
        PLATFORM,
        PLATFORM_PATTERN,
        TRUE_PLATFORM,
        TRUE_PLATFORM_BOARD,
        TRACK_GPS,
        TRACK_VISION,
        TRACK_ESTIMATE,
        TRACK_REFERENCE,
        TRACK_TRUTH,
        LANDING_RH,
        LANDING_D,
        LANDING_S,
        LANDING_A,
        INNOVATION_GPS,
        INNOVATION_VISION,
        GATING_GPS,
        GATING_COMPASS,
        GATING_VISION,
        EVENTS,
    ];
}

/// How long a flush may wait for a slow viewer before giving up.
pub const FLUSH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// Tracks keep at most this many points each (older ones drop out of the drawn strip).
pub const TRACK_POINTS: usize = 3000;
/// Track points closer in vehicle time than this are merged (one kept).
const TRACK_SPACING_S: f64 = 0.1;
/// Tracks are re-logged whole at most this often (vehicle time): each log replaces the strip.
const TRACK_LOG_PERIOD_S: f64 = 0.5;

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

    /// One telemetry sample: poses, tracks, landing step, innovations and gating.
    pub fn log_telemetry(&mut self, t: &Telemetry) {
        let wall = (t.wall_time_us > 0).then_some(t.wall_time_us);
        self.last_wall_us = wall.or(self.last_wall_us);
        self.set_time(t.time_s, wall);
        let rec = &self.rec;
        let s = &t.state;
        ok(rec.log(paths::HELI, &scene::pose(s.pos_in_world_m, s.euler_rad)));
        ok(rec.log(
            paths::PLATFORM,
            &scene::platform_pose(s.platform_pos_in_world_m, s.platform_heading_rad),
        ));
        if let Some(tr) = &t.truth {
            ok(rec.log(paths::TRUE_HELI, &scene::pose(tr.pos_in_world_m, tr.euler_rad)));
            ok(rec.log(
                paths::TRUE_PLATFORM,
                &scene::platform_pose(tr.platform_pos_in_world_m, tr.platform_heading_rad),
            ));
            self.truth.push(t.time_s, tr.pos_in_world_m);
        }
        if let Some(l) = &t.landing {
            ok(rec.log(paths::LANDING_RH, &Scalars::single(l.rh_m)));
            ok(rec.log(paths::LANDING_D, &Scalars::single(l.d_m)));
            ok(rec.log(paths::LANDING_S, &Scalars::single(l.s_mps)));
            ok(rec.log(paths::LANDING_A, &Scalars::single(l.a_m)));
        }
        if let Some(g) = t.gps.last() {
            let r = scene::minus(g.pos_in_world_m, s.pos_in_world_m);
            ok(rec.log(paths::INNOVATION_GPS, &Scalars::new(r)));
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
            ok(rec
                .log(paths::INNOVATION_VISION, &Scalars::new(scene::minus(*v, s.pos_in_world_m))));
        }
        let d = &t.diagnostics;
        ok(rec.log(paths::GATING_GPS, &Scalars::new(scene::rejections(&d.gps))));
        ok(rec.log(paths::GATING_COMPASS, &Scalars::new(scene::rejections(&d.compass))));
        ok(rec.log(paths::GATING_VISION, &Scalars::new(scene::rejections(&d.vision))));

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
        self.set_time(f.time_s, wall_us);
        if self.pinhole_downscale != Some(f.downscale) {
            self.pinhole_downscale = Some(f.downscale);
            let pinhole: Pinhole = scene::pinhole(&self.scene.camera, f.downscale);
            ok(self.rec.log(paths::CAMERA_IMAGE, &pinhole));
        }
        ok(self.rec.log(paths::CAMERA_IMAGE, &image));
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

    /// Waits (at most [`FLUSH_TIMEOUT`]) until everything logged so far has reached the sink.
    pub fn flush(&self) -> Result<(), RecordError> {
        self.rec.flush_with_timeout(FLUSH_TIMEOUT).map_err(|e| RecordError::Flush(e.to_string()))
    }

    /// Flushes and closes the recording: a file gets its footer and is complete.
    pub fn finish(self) -> Result<(), RecordError> {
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
            feed.observe(&mut v, 0);
        }
        feed.into_recorder().flush().expect("flush");
        assert!(!storage.take().is_empty());
    }
}
