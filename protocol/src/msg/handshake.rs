//! The handshake (`hello`, `welcome` and its feature names), the heartbeats, and the pilot's
//! datagrams.

use serde::{Deserialize, Serialize};

use super::pose::{Vec3, Wxyz};

/// The station introduces itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Must equal the vehicle's [`crate::PROTOCOL_VERSION`].
    pub version: u16,
    /// Chosen by the station at random once per process and kept across reconnects: command
    /// ids and command authority belong to it.
    pub station_id: u64,
    /// A human-readable name for logs.
    pub station_name: String,
}

/// The vehicle accepts the station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub version: u16,
    pub vehicle_name: String,
    /// Whether the vehicle is simulated (telemetry then carries the true state).
    pub simulated: bool,
    /// The station that holds command, if any.
    pub commander: Option<u64>,
    /// The highest command id of this station the vehicle remembers having applied, so a
    /// reconnecting station knows where it stands (0: none).
    pub last_command_id: u64,
    /// What this vehicle implements beyond the base protocol ([`FEATURE_PILOT`],
    /// [`FEATURE_TAKE_OFF`]); absent from older vehicles (empty).
    #[serde(default)]
    pub features: Vec<String>,
    /// The vehicle's camera, so a station draws its field of view where it is; absent from
    /// older vehicles and from vehicles without a camera (not written when `None`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraInfo>,
    /// The platform pattern the vehicle looks for, so a station draws the board it lands on;
    /// absent from older vehicles (not written when `None`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform: Option<PlatformInfo>,
    /// The helicopter's size, so a station draws it to scale; absent from older vehicles (not
    /// written when `None`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub airframe: Option<AirframeInfo>,
}

/// A vehicle's camera as a pinhole (full-resolution image, OpenCV axes: x right, y down, z
/// along the optical axis; pixel centres at integer coordinates) and its mount on the body
/// (FLU): `p_body = camera_in_body_m + rotate(body_from_camera_wxyz, p_camera)`. Lens distortion
/// is the vehicle's own business: what a station draws needs only the pinhole.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// The camera's optical centre in the body frame, metres.
    pub camera_in_body_m: Vec3,
    /// The mount's rotation, `[w, x, y, z]`.
    pub body_from_camera_wxyz: Wxyz,
}

impl CameraInfo {
    /// The helicopter's position in the world from one vision pose taken with this camera
    /// ([`super::pose::body_in_world_from_vision`]).
    pub fn body_in_world_from_vision(
        &self,
        camera_in_platform_m: Vec3,
        platform_from_camera_wxyz: Wxyz,
        platform_pos_in_world_m: Vec3,
        platform_heading_rad: f64,
    ) -> Vec3 {
        super::pose::body_in_world_from_vision(
            camera_in_platform_m,
            platform_from_camera_wxyz,
            platform_pos_in_world_m,
            platform_heading_rad,
            self.camera_in_body_m,
            self.body_from_camera_wxyz,
        )
    }

    /// The horizontal field of view, radians.
    pub fn hfov_rad(&self) -> f64 {
        2.0 * (f64::from(self.width_px) / (2.0 * self.fx_px)).atan()
    }
}

/// The platform's pattern in the platform frame (origin at the board centre, x/y on the board,
/// z up; the heading turns it about world z): a dark board and the white rectangles on it,
/// axis-aligned, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlatformInfo {
    /// The board's size along platform x and y.
    pub board_size_m: [f64; 2],
    pub rectangles: Vec<RectangleInfo>,
}

/// One white rectangle of the pattern: its centre and size along platform x and y, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RectangleInfo {
    pub center_m: [f64; 2],
    pub size_m: [f64; 2],
}

/// The helicopter's size in its body frame (FLU, origin at the centre of mass), metres: what
/// a station needs to draw it, not a model to fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AirframeInfo {
    /// Half the skids' length (along x) and half the distance between them (along y).
    pub skid_half_length_m: f64,
    pub skid_half_width_m: f64,
    /// How far the skids are below the centre of mass.
    pub skid_drop_m: f64,
    pub rotor_radius_m: f64,
    /// How far the rotor hub is above the centre of mass.
    pub rotor_hub_above_com_m: f64,
}

/// A `welcome.features` entry: the vehicle takes `pilot` datagrams.
pub const FEATURE_PILOT: &str = "pilot";
/// A `welcome.features` entry: the vehicle takes the `take_off` command.
pub const FEATURE_TAKE_OFF: &str = "take_off";

/// The safety pilot's transmitter, one sample: stick values and the autonomous/manual switch,
/// as an RC receiver would give them. Sent as a datagram (unreliable: a lost sample is better
/// replaced by the next than resent late).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PilotSticks {
    /// Per station, increasing by one per sample; the vehicle drops a sample whose `seq` is not
    /// above the last one it used from that station (reordered datagrams).
    pub seq: u64,
    /// `[roll, elevate, collective, yaw]`, each in [-1, 1] (clamped by the vehicle; NaN is
    /// centre). Roll > 0 banks right, elevate > 0 pitches nose down (forward), collective 0 is
    /// hover thrust, yaw > 0 turns left.
    pub sticks: [f64; 4],
    /// The switch: true gives the pilot control at once, false gives it back to the computer.
    pub manual: bool,
    /// The sender's session clock, milliseconds (for logs and latency; the vehicle judges
    /// staleness by its own receipt time).
    pub sent_ms: u64,
}

/// Liveness. The receiver of a heartbeat with `echo_of: None` answers at once with a heartbeat
/// whose `echo_of` is the received `seq` and `echo_sent_ms` the received `sent_ms`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub seq: u64,
    /// The sender's session clock, milliseconds since the session started.
    pub sent_ms: u64,
    pub echo_of: Option<u64>,
    pub echo_sent_ms: Option<u64>,
}
