//! Sensor fusion: what the controllers fly on.
//!
//! [`Estimator`] is the interface between the measurements and the controllers; the EKF of the
//! paper's equation (1) is the flight estimator. (The simulator offers the truth as a baseline
//! to fly on, `airside::truth`: it is no estimator, and nothing here can see it.)
//!
//! [`ekf::Ekf`] is the flight estimator; `gps`, `compass`, `attitude` and `vision` hold one aiding
//! source each.
//!
//! Frames: positions, velocities and accelerations in the world frame (ENU, metres); Euler angles
//! ZYX `[roll, pitch, yaw]` and their rates in radians; the platform's position in the world frame
//! and its heading about world z. The paper's EKF keeps both positions in the GPS's frame (offset
//! from the world by the GPS bias, which the platform absorbs); with `[ekf] gps_bias_states` the
//! filter estimates the bias and both positions are in the true world frame
//! ([`NavState::gps_bias_m`]). The helicopter relative to the platform means the same in both.

pub mod attitude;
pub mod broadcast;
pub mod compass;
pub mod ekf;
pub mod ekf_config;
pub mod gps;
pub mod process;
pub mod state;
pub mod update;
pub mod vision;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::measure::{AttitudeReading, CompassReading, GpsFix, Timestamped, VisionFix};

/// The estimated platform: where the helicopter should land.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PlatformEstimate {
    pub pos_in_world_m: Vector3<f64>,
    pub heading_rad: f64,
    /// The platform's velocity: zero from an estimator whose model holds the platform still.
    #[serde(default)]
    pub vel_in_world_mps: Vector3<f64>,
    /// The platform's acceleration and heading rate (zero when the model holds it still; not
    /// sent when zero, so the still platform's records are what they were).
    #[serde(default, skip_serializing_if = "is_zero3")]
    pub acc_in_world_mps2: Vector3<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub yaw_rate_radps: f64,
}

fn is_zero3(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| *c == 0.0)
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Counts of what an estimator did with each source's measurements.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceCounts {
    pub fused: u64,
    pub rejected_gate: u64,
    pub rejected_invalid: u64,
    pub rejected_stale: u64,
}

impl SourceCounts {
    /// Nothing arrived.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// Diagnostics an estimator reports with its estimate.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    pub gps: SourceCounts,
    pub compass: SourceCounts,
    pub vision: SourceCounts,
    /// The attitude reference's readings (none when the vehicle has none).
    #[serde(default)]
    pub attitude: SourceCounts,
    /// The platform's broadcast (not sent while none came).
    #[serde(default, skip_serializing_if = "SourceCounts::is_empty")]
    pub broadcast: SourceCounts,
    /// Time of the last fused vision pose, if any.
    pub last_vision_s: Option<f64>,
    /// The last rejection, with its reason, for logs and the station.
    pub last_rejection: Option<String>,
}

/// The estimated state the controllers fly on.
/// (`Default`: at rest at the world's origin, level, facing east, the platform there too.)
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    pub time_s: f64,
    pub pos_in_world_m: Vector3<f64>,
    pub vel_in_world_mps: Vector3<f64>,
    pub acc_in_world_mps2: Vector3<f64>,
    /// `[roll, pitch, yaw]`, ZYX.
    pub euler_rad: Vector3<f64>,
    pub euler_rate_radps: Vector3<f64>,
    pub platform: PlatformEstimate,
    /// Standard deviations of position and of the helicopter relative to the platform.
    pub pos_std_m: Vector3<f64>,
    pub rel_pos_std_m: Vector3<f64>,
    /// The estimated GPS bias (world axes), when the estimator models it (`[ekf]
    /// gps_bias_states`); without it the positions above are in the GPS's biased frame.
    #[serde(default)]
    pub gps_bias_m: Option<Vector3<f64>>,
    pub diagnostics: Diagnostics,
}

impl NavState {
    /// Helicopter position relative to the platform, in world axes.
    pub fn rel_pos_m(&self) -> Vector3<f64> {
        self.pos_in_world_m - self.platform.pos_in_world_m
    }
}

/// The interface between the measurements and the controllers.
///
/// Measurements arrive in delivery order with the time they are valid at; an estimator may
/// compensate the latency. A measurement it cannot use is counted and dropped, never a panic.
pub trait Estimator: Send {
    /// Advances the estimate to `now_s`.
    fn predict_to(&mut self, now_s: f64);
    fn fuse_gps(&mut self, m: &Timestamped<GpsFix>);
    fn fuse_compass(&mut self, m: &Timestamped<CompassReading>);
    fn fuse_vision(&mut self, m: &Timestamped<VisionFix>);
    /// Roll and pitch from an attitude reference; estimators that do not use one ignore it.
    fn fuse_attitude(&mut self, _m: &Timestamped<AttitudeReading>) {}
    /// The platform's own position and velocity from its vehicle; estimators without the
    /// platform's motion ignore it.
    fn fuse_platform_broadcast(&mut self, _m: &Timestamped<broadcast::PlatformBroadcast>) {}
    /// The current estimate.
    fn estimate(&self) -> NavState;
    /// The `[roll, elevate, collective]` sticks the stabiliser gets from `now_s` on: a known
    /// control input for estimators with a model of the helicopter's response.
    fn command(&mut self, _now_s: f64, _sticks: [f64; 3]) {}
    /// Whether the estimate can be flown on (position and heading initialised).
    fn ready(&self) -> bool {
        true
    }
    /// The approximate platform given before the flight: board centre (world), heading about
    /// world z, 1σ of the position in metres. Estimators without a platform state ignore it.
    fn set_platform_prior(
        &mut self,
        _pos_in_world_m: Vector3<f64>,
        _heading_rad: f64,
        _sigma_m: f64,
    ) {
    }
    /// Whether the estimate holds a platform (from a prior or a vision fix) rather than the
    /// placeholder it starts with; a landing needs one. Estimators without a platform state
    /// always know it.
    fn platform_known(&self) -> bool {
        true
    }
}
