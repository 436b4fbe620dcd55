//! Position tracks kept by the station: fixed-capacity ring buffers of timestamped points, and
//! the decimation that keeps drawing and plotting cheap when the buffers are full.
//!
//! Frames: every point is a position in the world frame (ENU: x east, y north, z up; metres),
//! stamped with vehicle time in seconds. Vision poses arrive as the camera in the platform frame
//! and are turned into the helicopter's position in the world frame by [`vision_in_world`],
//! through the camera mount the vehicle announced in its `welcome`, before they are stored, as
//! the paper's Fig. 5 does to compare them with GPS (and as the recordings' vision track is).
//!
//! Sizes: 30 minutes at 50 Hz is 90 000 points per track. A point is 16 bytes (`f32` position,
//! `f64` time would be 32 with padding), so the seven full tracks take about 10 MB.

//!
//! - `ring`: the ring buffer ([`Ring`]);
//! - `track`: one track and its decimation ([`Track`]);
//! - here: the station's set of tracks ([`Tracks`], [`TrackKind`]) fed by telemetry.
//!
//! The one track buffer of the station. The recorder (crate `recorder`) keeps a second, on
//! purpose: a short line strip (points thinned to a fixed spacing in time, a few thousand at
//! most) that it re-logs whole to Rerun as it grows; it never plots, decimates or looks back 30
//! minutes, and this one never re-logs. What they share is the telemetry they are fed from and how a vision
//! pose becomes a world point ([`protocol::msg::platform_to_world`]).

mod ring;
mod track;

pub use ring::Ring;
pub use track::{BLOCK, Track, TrackPoint};

use protocol::{CameraInfo, Telemetry, VisionSample};

/// Thirty minutes of 50 Hz samples.
pub const TRACK_CAPACITY: usize = 30 * 60 * 50;

/// The tracks of Fig. 5 plus the estimate the controllers fly on, and the truth in simulation;
/// the platform's estimated track (it moves when it rides on a truck) and what the platform's
/// vehicle broadcasts of itself, when it does.
#[derive(Debug, Clone)]
pub struct Tracks {
    pub gps: Track,
    /// The camera position from vision, in the world frame.
    pub vision: Track,
    pub estimate: Track,
    pub reference: Track,
    pub truth: Track,
    /// The estimated platform centre, while the vehicle knows a platform.
    pub platform: Track,
    /// The platform's own broadcast positions (telemetry's `platform_broadcast`).
    pub broadcast: Track,
}

/// Which track, for plots and the 3D view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackKind {
    Gps,
    Vision,
    Estimate,
    Reference,
    Truth,
    Platform,
    Broadcast,
}

impl TrackKind {
    pub const ALL: [TrackKind; 7] = [
        TrackKind::Gps,
        TrackKind::Vision,
        TrackKind::Estimate,
        TrackKind::Reference,
        TrackKind::Truth,
        TrackKind::Platform,
        TrackKind::Broadcast,
    ];

    pub fn label(self) -> &'static str {
        match self {
            TrackKind::Gps => "GPS",
            TrackKind::Vision => "vision",
            TrackKind::Estimate => "estimate",
            TrackKind::Reference => "reference",
            TrackKind::Truth => "truth",
            TrackKind::Platform => "platform",
            TrackKind::Broadcast => "platform broadcast",
        }
    }

    /// RGBA colour used for this track everywhere (plots, 3D view), linear 0..1.
    pub fn rgba(self) -> [f32; 4] {
        match self {
            TrackKind::Gps => [0.95, 0.55, 0.10, 1.0],
            TrackKind::Vision => [0.20, 0.80, 0.30, 1.0],
            TrackKind::Estimate => [0.25, 0.55, 1.00, 1.0],
            TrackKind::Reference => [0.90, 0.20, 0.25, 1.0],
            TrackKind::Truth => [0.75, 0.75, 0.75, 0.8],
            TrackKind::Platform => [0.85, 0.35, 0.95, 1.0],
            TrackKind::Broadcast => [0.95, 0.85, 0.25, 1.0],
        }
    }
}

impl Default for Tracks {
    fn default() -> Self {
        Self::with_capacity(TRACK_CAPACITY)
    }
}

impl Tracks {
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            gps: Track::new(capacity),
            vision: Track::new(capacity),
            estimate: Track::new(capacity),
            reference: Track::new(capacity),
            truth: Track::new(capacity),
            platform: Track::new(capacity),
            broadcast: Track::new(capacity),
        }
    }

    pub fn get(&self, kind: TrackKind) -> &Track {
        match kind {
            TrackKind::Gps => &self.gps,
            TrackKind::Vision => &self.vision,
            TrackKind::Estimate => &self.estimate,
            TrackKind::Reference => &self.reference,
            TrackKind::Truth => &self.truth,
            TrackKind::Platform => &self.platform,
            TrackKind::Broadcast => &self.broadcast,
        }
    }

    /// Records one telemetry sample: the estimate, reference and truth at the sample's time, and
    /// every GPS fix and vision pose it carries at their own validity times. `camera`: the
    /// vehicle's, from its `welcome`, for where a vision pose puts the helicopter.
    pub fn ingest(&mut self, t: &Telemetry, camera: Option<&CameraInfo>) {
        self.estimate.push(t.time_s, t.state.pos_in_world_m);
        self.reference.push(t.time_s, t.reference.pos_in_world_m);
        if let Some(truth) = &t.truth {
            self.truth.push(t.time_s, truth.pos_in_world_m);
        }
        // The filter's placeholder before a prior or a fix is no platform.
        if t.state.platform_known {
            self.platform.push(t.time_s, t.state.platform_pos_in_world_m);
        }
        for b in &t.platform_broadcast {
            self.broadcast.push(b.valid_at_s, b.pos_in_world_m);
        }
        for g in &t.gps {
            self.gps.push(g.valid_at_s, g.pos_in_world_m);
        }
        for v in &t.vision {
            let (platform, heading) =
                (t.state.platform_pos_in_world_m, t.state.platform_heading_rad);
            let p = vision_in_world(v, platform, heading, camera);
            self.vision.push(v.valid_at_s, p);
        }
    }

    /// The newest time of any track.
    pub fn latest_time_s(&self) -> Option<f64> {
        TrackKind::ALL.iter().filter_map(|k| self.get(*k).last().map(|p| p.time_s)).reduce(f64::max)
    }

    pub fn total_points(&self) -> usize {
        TrackKind::ALL.iter().map(|k| self.get(*k).len()).sum()
    }
}

/// The helicopter's position in the world frame from a vision pose, through the platform pose
/// the estimator holds (`world_from_platform = translate(platform_pos) * rot_z(heading)`) and
/// the camera's mount. Without the mount (a vehicle that does not announce its camera) the
/// camera's own position, a few centimetres off.
pub fn vision_in_world(
    v: &VisionSample,
    platform_pos_in_world_m: [f64; 3],
    heading_rad: f64,
    camera: Option<&CameraInfo>,
) -> [f64; 3] {
    match camera {
        Some(c) => c.body_in_world_from_vision(
            v.camera_in_platform_m,
            v.platform_from_camera_wxyz,
            platform_pos_in_world_m,
            heading_rad,
        ),
        None => protocol::msg::platform_to_world(
            v.camera_in_platform_m,
            platform_pos_in_world_m,
            heading_rad,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vision_goes_through_platform_heading() {
        let v = VisionSample {
            valid_at_s: 0.0,
            camera_in_platform_m: [1.0, 0.0, 3.0],
            platform_from_camera_wxyz: [1.0, 0.0, 0.0, 0.0],
            pos_std_m: [0.0; 3],
            corners: 0,
            reprojection_rms_px: 0.0,
        };
        let p = vision_in_world(&v, [10.0, 5.0, 0.5], std::f64::consts::FRAC_PI_2, None);
        assert!(
            (p[0] - 10.0).abs() < 1e-9 && (p[1] - 6.0).abs() < 1e-9 && (p[2] - 3.5).abs() < 1e-9
        );
    }

    /// With the vehicle's mount, the station's vision point is the recordings' (the
    /// recorder's `Scene::vision_in_world`) and the vehicle's own (its configured mount, on
    /// nalgebra): one fact, the same number on every side.
    #[test]
    #[cfg(feature = "embedded")]
    fn vision_through_the_mount_is_the_recordings_point() {
        let mut cfg = airside::config::AirsideConfig::defaults().unwrap();
        cfg.sim.camera_in_loop = true;
        cfg.camera.mount_position_m = [0.12, -0.05, -0.21];
        cfg.camera.mount_rpy_deg = [3.0, -2.0, 10.0];
        let vehicle = airside::runtime::Vehicle::new(&cfg, 1);
        let info = airside::link::server::camera_info(&vehicle, &cfg).expect("a camera");
        let q = nalgebra::UnitQuaternion::from_euler_angles(3.1, 0.1, -0.4);
        let v = VisionSample {
            valid_at_s: 0.0,
            camera_in_platform_m: [0.4, -0.3, 2.5],
            platform_from_camera_wxyz: [q.w, q.i, q.j, q.k],
            pos_std_m: [0.0; 3],
            corners: 0,
            reprojection_rms_px: 0.0,
        };
        let (platform, heading) = ([10.0, 5.0, 0.5], 0.7);
        let ours = vision_in_world(&v, platform, heading, Some(&info));
        let scene = recorder::Scene { camera: Some(info.clone()), ..Default::default() };
        let recorded = scene.vision_in_world(
            v.camera_in_platform_m,
            v.platform_from_camera_wxyz,
            platform,
            heading,
        );
        let world_from_body = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(platform)),
            nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), heading),
        ) * nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(v.camera_in_platform_m)),
            q,
        ) * cfg.camera.body_from_camera().inverse();
        let t = world_from_body.translation.vector;
        for theirs in [recorded, [t.x, t.y, t.z]] {
            assert!(
                ours.iter().zip(&theirs).all(|(a, b)| (a - b).abs() < 1e-9),
                "{ours:?} {theirs:?}"
            );
        }
    }
}
