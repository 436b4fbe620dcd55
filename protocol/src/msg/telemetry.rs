//! What the vehicle streams: [`Telemetry`] samples (the estimate, the reference, the
//! measurements fused since the last sample, the landing step, diagnostics, the truth when
//! simulated) and downscaled [`CameraFrame`]s.

use serde::{Deserialize, Serialize};

use super::pose::Vec3;

/// The vehicle's high-level mode as telemetry reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeWire {
    Assisted,
    Landing,
    /// On the ground, motor at idle.
    Idle,
    /// Autonomous take-off in progress.
    TakingOff,
    /// The safety pilot flies (the switch is in manual).
    Manual,
    /// Any other mode a newer vehicle reports (any unknown string decodes to this).
    #[serde(other)]
    Other,
}

/// Who flies the helicopter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlWire {
    /// The flight computer (autonomous: the mode says what it does).
    #[default]
    Computer,
    /// The safety pilot, through the switch.
    Pilot,
    /// Any other value a newer vehicle reports.
    #[serde(other)]
    Other,
}

/// The estimated state the controllers fly on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateEstimate {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub acc_in_world_mps2: Vec3,
    /// `[roll, pitch, yaw]`, ZYX.
    pub euler_rad: Vec3,
    pub euler_rate_radps: Vec3,
    /// Standard deviation of the position (square roots of the covariance diagonal).
    pub pos_std_m: Vec3,
    /// Standard deviation of the helicopter's position relative to the platform.
    pub rel_pos_std_m: Vec3,
    pub platform_pos_in_world_m: Vec3,
    pub platform_heading_rad: f64,
    /// Whether the platform above is an estimate (from a prior or a vision fix) or only the
    /// placeholder the filter starts with (then a landing is refused). Absent from older
    /// vehicles: true.
    #[serde(default = "yes")]
    pub platform_known: bool,
    /// The platform's estimated velocity (a truck's; zero for a still platform). Absent from
    /// older vehicles: a still platform.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform_vel_in_world_mps: Option<Vec3>,
}

impl StateEstimate {
    /// The platform's estimated velocity, zero when the vehicle does not say (a still
    /// platform).
    pub fn platform_velocity(&self) -> Vec3 {
        self.platform_vel_in_world_mps.unwrap_or([0.0; 3])
    }

    /// The helicopter relative to the platform, both as estimated: what a landing on a moving
    /// platform must bring to zero.
    pub fn relative_to_platform(&self) -> RelativeMotion {
        let (p, q) = (self.pos_in_world_m, self.platform_pos_in_world_m);
        let (v, w) = (self.vel_in_world_mps, self.platform_velocity());
        RelativeMotion {
            distance_m: (p[0] - q[0]).hypot(p[1] - q[1]),
            height_m: p[2] - q[2],
            horizontal_speed_mps: (v[0] - w[0]).hypot(v[1] - w[1]),
            vertical_speed_mps: v[2] - w[2],
        }
    }
}

/// The helicopter relative to the platform (world frame differences, so the same in any frame
/// that moves with the platform without turning).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeMotion {
    /// Horizontal distance from the platform's centre.
    pub distance_m: f64,
    /// Height above the platform's centre.
    pub height_m: f64,
    /// Horizontal speed relative to the platform.
    pub horizontal_speed_mps: f64,
    /// Vertical speed relative to the platform (up positive).
    pub vertical_speed_mps: f64,
}

/// What the platform's vehicle (a truck) broadcasts of itself and the helicopter received: its
/// own GPS position and velocity, with their own noise, bias and latency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlatformBroadcastSample {
    /// Vehicle time the broadcast is valid at.
    pub valid_at_s: f64,
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
}

fn yes() -> bool {
    true
}

/// Where the low-level controller is taking the helicopter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceWire {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub yaw_rad: f64,
}

/// A GPS fix delivered to the estimator since the previous telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpsSample {
    pub valid_at_s: f64,
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
}

/// A vision pose delivered to the estimator since the previous telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisionSample {
    pub valid_at_s: f64,
    /// The camera's position in the platform frame.
    pub camera_in_platform_m: Vec3,
    /// The rotation platform_from_camera as a unit quaternion `[w, x, y, z]`.
    pub platform_from_camera_wxyz: [f64; 4],
    /// Standard deviation of the translation (square roots of the covariance diagonal).
    pub pos_std_m: Vec3,
    pub corners: u32,
    pub reprojection_rms_px: f64,
}

/// The landing algorithm's state (paper, Algorithm 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingStep {
    /// Reference height above the platform.
    pub rh_m: f64,
    /// Horizontal distance between the helicopter and the platform.
    pub d_m: f64,
    /// Helicopter speed.
    pub s_mps: f64,
    /// Actual height above the platform minus `rh_m`, absolute.
    pub a_m: f64,
    /// The thresholds of the current step, `null` after the last step.
    pub d_max_m: Option<f64>,
    pub s_max_mps: Option<f64>,
    pub a_max_m: Option<f64>,
    /// Why the step cannot advance now (empty when it can or has ended).
    pub blocked_by: String,
}

/// Counts of what the estimator did with one source's measurements.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceCountsWire {
    pub fused: u64,
    pub rejected_gate: u64,
    pub rejected_invalid: u64,
    pub rejected_stale: u64,
}

/// The estimator's diagnostics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorDiagnostics {
    pub gps: SourceCountsWire,
    pub compass: SourceCountsWire,
    pub vision: SourceCountsWire,
    pub last_vision_s: Option<f64>,
    pub last_rejection: Option<String>,
}

/// The simulated truth, present only when the vehicle is simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueState {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub euler_rad: Vec3,
    pub platform_pos_in_world_m: Vec3,
    pub platform_heading_rad: f64,
    pub wind_in_world_mps: Vec3,
    pub points_in_contact: u8,
    pub on_platform: bool,
    pub touchdown_at_s: Option<f64>,
}

/// One telemetry sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Increases by one per sample of this vehicle process.
    pub seq: u64,
    /// Vehicle time of the sample.
    pub time_s: f64,
    /// The vehicle's wall clock when the sample was encoded, microseconds since the Unix
    /// epoch (for latency measurements only).
    pub wall_time_us: u64,
    pub mode: ModeWire,
    pub state: StateEstimate,
    pub reference: ReferenceWire,
    /// The landing state when landing, else `null`.
    pub landing: Option<LandingStep>,
    /// Whether the vehicle considers itself landed (on the ground, settled).
    pub landed: bool,
    /// GPS fixes delivered since the previous sample (may be empty; at most 64).
    pub gps: Vec<GpsSample>,
    /// Vision poses delivered since the previous sample (may be empty; at most 64).
    pub vision: Vec<VisionSample>,
    pub diagnostics: EstimatorDiagnostics,
    pub truth: Option<TrueState>,
    /// The station that holds command, if any.
    pub commander: Option<u64>,
    /// Stations connected now.
    pub stations: u32,
    /// Who flies now: the computer or the safety pilot (absent from older vehicles: computer).
    #[serde(default)]
    pub control: ControlWire,
    /// Vehicle seconds since the last pilot sample the vehicle used (`null`: none yet). Above
    /// the vehicle's `stale_after_s` the pilot's sticks count as centred.
    #[serde(default)]
    pub pilot_age_s: Option<f64>,
    /// The vehicle's MAVLink endpoint: what it dropped and the ground stations it hears.
    /// Absent when the vehicle runs none (and from older vehicles).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mavlink: Option<MavlinkWire>,
    /// The platform's own broadcasts received since the previous sample (at most 64); absent
    /// (empty) when the platform broadcasts nothing, and from older vehicles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub platform_broadcast: Vec<PlatformBroadcastSample>,
}

/// The MAVLink endpoint's side of the link (MAVLINK.md): its drop counts since the vehicle
/// started and the MAVLink ground stations heard lately.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MavlinkWire {
    pub dropped: MavlinkDropsWire,
    /// The ground stations heard within the last 30 s, by system and component id.
    #[serde(default)]
    pub peers: Vec<MavlinkPeerWire>,
}

/// One MAVLink ground station as the vehicle's endpoint hears it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MavlinkPeerWire {
    pub system_id: u32,
    pub component_id: u32,
    /// Where its frames come from (`IP:port`).
    pub address: String,
    /// Whether its last frame obeyed was signed with the key (false: unsigned, let through by
    /// `--mavlink-insecure`).
    pub signed: bool,
    /// The station id it has under command authority (compare `telemetry.commander`).
    pub station_id: u64,
    /// Whether it holds command now (else it observes).
    pub commander: bool,
    /// Connected: an authenticated heartbeat arrived within the heartbeat timeout.
    pub connected: bool,
    /// Wall seconds since its last authenticated heartbeat.
    pub heartbeat_age_s: f64,
}

/// Frames and commands the MAVLink endpoint refused, counted since the vehicle started.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MavlinkDropsWire {
    /// Frames without a signature (while signing is required).
    pub unsigned: u64,
    /// Frames signed with another key, or altered on the way.
    pub wrongly_signed: u64,
    /// Frames signed with the key but not newer than their stream's last one.
    pub replayed: u64,
    /// Bytes that were not a MAVLink 2 frame with a good CRC, and payloads that do not decode.
    pub malformed: u64,
    /// Frames of a message id the common dialect does not have.
    pub unknown_id: u64,
    /// Commands and parameter changes refused for their values (NaN, out of range, bad frame).
    pub refused: u64,
}

/// A downscaled camera image with the corners the vision system found in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    pub seq: u64,
    pub time_s: f64,
    pub width_px: u32,
    pub height_px: u32,
    /// Row-major 8-bit grayscale, `width_px * height_px` bytes (a CBOR byte string).
    #[serde(with = "serde_bytes")]
    pub gray8: Vec<u8>,
    /// The factor the full image was reduced by.
    pub downscale: u32,
    /// Detected corners in this image's pixels `[u, v]` (x right, y down).
    pub corners_px: Vec<[f64; 2]>,
}

#[cfg(test)]
mod tests {
    #[test]
    fn motion_relative_to_a_moving_platform() {
        let mut s = crate::fixtures::state();
        s.pos_in_world_m = [15.0, 10.0, 3.0];
        s.vel_in_world_mps = [6.0, 1.0, -0.5];
        s.platform_pos_in_world_m = [12.0, 6.0, 1.5];
        // Absent: a still platform, the helicopter's own speed.
        let still = s.relative_to_platform();
        assert!((still.horizontal_speed_mps - 37f64.sqrt()).abs() < 1e-12);
        s.platform_vel_in_world_mps = Some([5.0, 1.0, 0.0]);
        let r = s.relative_to_platform();
        assert!((r.distance_m - 5.0).abs() < 1e-12, "{r:?}");
        assert!((r.height_m - 1.5).abs() < 1e-12);
        assert!((r.horizontal_speed_mps - 1.0).abs() < 1e-12);
        assert!((r.vertical_speed_mps + 0.5).abs() < 1e-12);
    }

    /// An older vehicle's telemetry (no platform velocity, no broadcast, no MAVLink) decodes,
    /// and a new one's keys stay out of the encoding when empty.
    #[test]
    fn the_new_keys_are_optional() {
        let t = crate::fixtures::telemetry_minimal();
        let bytes =
            crate::codec::encode(&crate::msg::Message::Telemetry(Box::new(t.clone()))).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        for key in ["platform_vel_in_world_mps", "platform_broadcast", "mavlink"] {
            assert!(!text.contains(key), "{key} encoded while empty");
        }
        let back = crate::codec::decode(&bytes).unwrap();
        let crate::msg::Message::Telemetry(back) = back else { panic!("{back:?}") };
        assert_eq!(back.state.platform_velocity().map(f64::to_bits), [0f64.to_bits(); 3]);
        assert!(back.platform_broadcast.is_empty() && back.mavlink.is_none());
        let full = crate::fixtures::telemetry_full();
        let bytes =
            crate::codec::encode(&crate::msg::Message::Telemetry(Box::new(full.clone()))).unwrap();
        assert_eq!(
            crate::codec::decode(&bytes).unwrap(),
            crate::msg::Message::Telemetry(Box::new(full))
        );
    }
}
