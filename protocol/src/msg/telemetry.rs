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
