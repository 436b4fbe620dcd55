//! The `[ekf]` configuration and its validation.

use serde::Deserialize;

use crate::config::{ConfigError, check};

/// How the filter models the platform's motion (`[ekf] platform_motion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlatformMotion {
    /// The paper's model: the platform stands still (a slow random walk).
    #[default]
    Still,
    /// A vehicle: the platform's velocity, acceleration and heading rate as states, constant
    /// acceleration driven by white jerk (`platform_jerk_psd_*`) and constant heading rate driven
    /// by white heading acceleration (`platform_yaw_accel_psd`), and the broadcast's offset from the
    /// GPS frame (`broadcast_offset_*`); 29 states.
    Moving,
}

/// The `[ekf]` configuration. Noises are standard deviations; angles in degrees (`_deg`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EkfConfig {
    /// Power spectral density of the white jerk, horizontal and vertical, (m/s³)²/Hz: constant
    /// with `input_jerk_noise = false`, else the upper bound of the input-driven PSD.
    pub jerk_psd_horizontal: f64,
    pub jerk_psd_vertical: f64,
    /// Input-driven jerk noise: the PSD follows the commanded motion, `floor + 2 ε² τ j̄²` (at
    /// most `jerk_psd_*`), where `j̄²` is the input model's commanded jerk squared, averaged over
    /// `τ = input_jerk_corr_s`, and `ε` the fraction of it the model misses (a miss of RMS
    /// `ε j̄` correlated over `τ` has the white-equivalent PSD `2 ε² τ j̄²`; `ε` above 1 stands for
    /// a miss correlated longer than `τ`, see `assets/airside.toml`). The floor is the
    /// jerk nobody commanded (gusts). Without sticks (`command` never called) only the floor.
    pub input_jerk_noise: bool,
    pub jerk_psd_floor_horizontal: f64,
    pub jerk_psd_floor_vertical: f64,
    pub input_jerk_fraction_horizontal: f64,
    pub input_jerk_fraction_vertical: f64,
    pub input_jerk_corr_s: f64,
    /// Power spectral density of the white Euler-angle acceleration, roll/pitch and yaw,
    /// (rad/s²)²/Hz.
    pub angular_accel_psd_roll_pitch: f64,
    pub angular_accel_psd_yaw: f64,
    /// Decay time of the Euler rates, and of roll and pitch towards level (0 = no decay).
    pub rate_tau_s: f64,
    pub level_tau_s: f64,
    /// Random walk of the GPS frame, per √s: the helicopter's position and the platform's move
    /// together (a bias drift moves both in the GPS's frame, not the one relative to the other).
    /// With a bias of σ over a correlation time τ this is σ·√(2/τ).
    pub gps_frame_walk_horizontal_m: f64,
    pub gps_frame_walk_vertical_m: f64,
    /// Explicit GPS-bias states (22-state filter) instead of the paper's model, where the platform
    /// absorbs the bias. With them the positions are in the true world frame, the GPS measures
    /// position plus bias, and `gps_frame_walk_*` are not used.
    pub gps_bias_states: bool,
    /// The bias as first-order Gauss-Markov: stationary σ, horizontal and vertical, and its
    /// correlation time (used only with `gps_bias_states`).
    pub gps_bias_sigma_horizontal_m: f64,
    pub gps_bias_sigma_vertical_m: f64,
    pub gps_bias_tau_s: f64,
    /// Random walk of the platform alone (absorbs what the frame walk does not, and the compass
    /// bias in its heading), per √s.
    pub platform_walk_horizontal_m: f64,
    pub platform_walk_vertical_m: f64,
    pub platform_walk_heading_deg: f64,
    /// The platform's motion model (`"still"`, the paper's, or `"moving"`, a vehicle; see
    /// [`PlatformMotion`]). `"moving"` is not offered with `gps_bias_states`.
    pub platform_motion: PlatformMotion,
    /// With `"moving"`: the PSD of the platform's white jerk, horizontal and vertical,
    /// (m/s³)²/Hz, and of its white heading acceleration, (rad/s²)²/Hz.
    pub platform_jerk_psd_horizontal: f64,
    pub platform_jerk_psd_vertical: f64,
    pub platform_yaw_accel_psd: f64,
    /// With `"moving"`: the first 1σ of the platform's velocity, acceleration and heading rate
    /// (before anything has observed them: a prior gives a position only).
    pub init_platform_vel_sigma_mps: f64,
    pub init_platform_acc_sigma_mps2: f64,
    pub init_platform_yaw_rate_sigma_dps: f64,
    /// The same for the vertical velocity and acceleration: a road vehicle's deck rises and
    /// falls by its vibration alone, and a vertical motion left as open as the horizontal one
    /// takes up whatever the helicopter's own height estimate gets wrong (a deck estimated
    /// sinking at metres per second, the landing following it into the road).
    pub init_platform_vertical_vel_sigma_mps: f64,
    pub init_platform_vertical_acc_sigma_mps2: f64,
    /// With `"moving"`: 1σ of the deck's roll and pitch sway (the road's vibration, not a
    /// state), added to every vision fix's rotation noise.
    pub platform_tilt_sigma_deg: f64,
    /// With `"moving"`: 1σ of the deck's heave (the road's vibration, not a state), added with
    /// the sway's swing of the camera's position (its range times the tilt σ) to every vision
    /// fix's translation noise.
    pub platform_heave_sigma_m: f64,
    /// Chi-square gate of the platform's broadcast (its own position and velocity).
    pub broadcast_gate_probability: f64,
    /// With `"moving"`: the broadcast's position minus the platform's in the helicopter's GPS
    /// frame, a first-order Gauss-Markov process per axis: its stationary 1σ, horizontal and
    /// vertical, and its correlation time. Two receivers' bias difference: each receiver's σ
    /// added in quadrature.
    pub broadcast_offset_sigma_horizontal_m: f64,
    pub broadcast_offset_sigma_vertical_m: f64,
    pub broadcast_offset_tau_s: f64,
    /// GPS noise the filter assumes (the receiver reports no accuracy).
    pub gps_noise_horizontal_m: f64,
    pub gps_noise_vertical_m: f64,
    pub gps_noise_velocity_mps: f64,
    /// After GPS has been gated out this long, the position (and the platform with it) is reset
    /// to the GPS: a jump of the satellite set moves the whole GPS frame.
    pub gps_reset_after_s: f64,
    /// After vision fixes have been gated out this long, the platform is placed anew from the
    /// latest fix.
    pub vision_reset_after_s: f64,
    /// After the platform's broadcast has been gated out this long, the platform is placed anew
    /// from the latest broadcast (position less the learnt offset, velocity), its acceleration
    /// zeroed: the filter's own platform has run away.
    pub broadcast_reset_after_s: f64,
    /// A vision fix that fails its gate is tried once more as a manoeuvre the filter did not
    /// model (a gust, a push): the helicopter's position, velocity and acceleration are given the
    /// uncertainty of this white-jerk PSD (m²/s⁵, per axis) acting over `vision_maneuver_window_s`
    /// before the fix. Fused if it then passes the same gate. 0: off (the fix is rejected, and
    /// only `vision_reset_after_s` recovers).
    pub vision_maneuver_jerk_psd: f64,
    pub vision_maneuver_window_s: f64,
    pub compass_noise_deg: f64,
    /// 1σ of the attitude reference's roll and pitch, its unmodelled bias included.
    pub attitude_noise_deg: f64,
    /// Floors under the vision covariance's diagonal: the pose solver's covariance is trusted
    /// only down to these.
    pub vision_noise_floor_m: f64,
    pub vision_noise_floor_deg: f64,
    /// Chi-square innovation gates as probabilities (0.999 rejects one good fix in a thousand).
    pub gps_gate_probability: f64,
    pub compass_gate_probability: f64,
    pub attitude_gate_probability: f64,
    pub vision_gate_probability: f64,
    /// How far back a late measurement can be fused; longer than the largest sensor latency.
    pub history_s: f64,
    /// Initial standard deviations.
    pub init_acc_sigma_mps2: f64,
    pub init_vel_sigma_mps: f64,
    pub init_pos_sigma_m: f64,
    pub init_rate_sigma_dps: f64,
    pub init_roll_pitch_sigma_deg: f64,
    pub init_yaw_sigma_deg: f64,
    /// Platform heading uncertainty of a prior given with `set_platform_prior`.
    pub platform_prior_heading_sigma_deg: f64,
    /// The stabiliser's identified response (the control input, see [`InputState`]): tilt at
    /// full cyclic stick, its attitude time constant (with the servo delay), vertical
    /// acceleration per unit of collective (0 turns the vertical input off) and the rotor lag.
    pub stick_tilt_deg: f64,
    pub attitude_tau_s: f64,
    pub collective_accel_mps2: f64,
    pub rotor_lag_s: f64,
}

impl EkfConfig {
    /// The broadcast offset's stationary 1σ on world axis `axis` (0, 1 horizontal; 2 vertical).
    pub fn broadcast_offset_sigma(&self, axis: usize) -> f64 {
        if axis < 2 {
            self.broadcast_offset_sigma_horizontal_m
        } else {
            self.broadcast_offset_sigma_vertical_m
        }
    }

    /// The moving platform's first 1σ of velocity and acceleration on world axis `axis` (0, 1
    /// horizontal; 2 vertical).
    pub fn init_platform_motion_sigma(&self, axis: usize) -> (f64, f64) {
        if axis < 2 {
            (self.init_platform_vel_sigma_mps, self.init_platform_acc_sigma_mps2)
        } else {
            (self.init_platform_vertical_vel_sigma_mps, self.init_platform_vertical_acc_sigma_mps2)
        }
    }

    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::positive(s, "jerk_psd_horizontal", self.jerk_psd_horizontal)?;
        check::positive(s, "jerk_psd_vertical", self.jerk_psd_vertical)?;
        check::positive(s, "jerk_psd_floor_horizontal", self.jerk_psd_floor_horizontal)?;
        check::positive(s, "jerk_psd_floor_vertical", self.jerk_psd_floor_vertical)?;
        for (k, floor, max) in [
            ("jerk_psd_floor_horizontal", self.jerk_psd_floor_horizontal, self.jerk_psd_horizontal),
            ("jerk_psd_floor_vertical", self.jerk_psd_floor_vertical, self.jerk_psd_vertical),
        ] {
            check::rule(floor <= max, s, k, floor, "must not exceed jerk_psd_* (the upper bound)")?;
        }
        check::in_range(
            s,
            "input_jerk_fraction_horizontal",
            self.input_jerk_fraction_horizontal,
            0.0,
            10.0,
        )?;
        check::in_range(
            s,
            "input_jerk_fraction_vertical",
            self.input_jerk_fraction_vertical,
            0.0,
            10.0,
        )?;
        check::in_range(s, "input_jerk_corr_s", self.input_jerk_corr_s, 1e-3, 100.0)?;
        check::positive(s, "angular_accel_psd_roll_pitch", self.angular_accel_psd_roll_pitch)?;
        check::positive(s, "angular_accel_psd_yaw", self.angular_accel_psd_yaw)?;
        check::in_range(s, "rate_tau_s", self.rate_tau_s, 0.0, 1e4)?;
        check::in_range(s, "level_tau_s", self.level_tau_s, 0.0, 1e4)?;
        check::non_negative(s, "gps_frame_walk_horizontal_m", self.gps_frame_walk_horizontal_m)?;
        check::non_negative(s, "gps_frame_walk_vertical_m", self.gps_frame_walk_vertical_m)?;
        check::positive(s, "gps_bias_sigma_horizontal_m", self.gps_bias_sigma_horizontal_m)?;
        check::positive(s, "gps_bias_sigma_vertical_m", self.gps_bias_sigma_vertical_m)?;
        check::in_range(s, "gps_bias_tau_s", self.gps_bias_tau_s, 1.0, 1e5)?;
        check::positive(s, "platform_walk_horizontal_m", self.platform_walk_horizontal_m)?;
        check::positive(s, "platform_walk_vertical_m", self.platform_walk_vertical_m)?;
        check::positive(s, "platform_walk_heading_deg", self.platform_walk_heading_deg)?;
        check::rule(
            !(self.platform_motion == PlatformMotion::Moving && self.gps_bias_states),
            s,
            "platform_motion",
            "moving",
            "is not offered together with gps_bias_states = true",
        )?;
        check::in_range(
            s,
            "platform_jerk_psd_horizontal",
            self.platform_jerk_psd_horizontal,
            1e-9,
            1e3,
        )?;
        check::in_range(
            s,
            "platform_jerk_psd_vertical",
            self.platform_jerk_psd_vertical,
            1e-9,
            1e3,
        )?;
        check::in_range(s, "platform_yaw_accel_psd", self.platform_yaw_accel_psd, 1e-12, 10.0)?;
        check::in_range(
            s,
            "init_platform_vel_sigma_mps",
            self.init_platform_vel_sigma_mps,
            1e-3,
            100.0,
        )?;
        check::in_range(
            s,
            "init_platform_acc_sigma_mps2",
            self.init_platform_acc_sigma_mps2,
            1e-3,
            50.0,
        )?;
        check::in_range(
            s,
            "init_platform_vertical_vel_sigma_mps",
            self.init_platform_vertical_vel_sigma_mps,
            1e-3,
            100.0,
        )?;
        check::in_range(
            s,
            "init_platform_vertical_acc_sigma_mps2",
            self.init_platform_vertical_acc_sigma_mps2,
            1e-3,
            50.0,
        )?;
        check::in_range(s, "platform_tilt_sigma_deg", self.platform_tilt_sigma_deg, 0.0, 30.0)?;
        check::in_range(s, "platform_heave_sigma_m", self.platform_heave_sigma_m, 0.0, 1.0)?;
        check::in_range(
            s,
            "init_platform_yaw_rate_sigma_dps",
            self.init_platform_yaw_rate_sigma_dps,
            1e-3,
            180.0,
        )?;
        check::in_range(
            s,
            "broadcast_offset_sigma_horizontal_m",
            self.broadcast_offset_sigma_horizontal_m,
            1e-3,
            1e3,
        )?;
        check::in_range(
            s,
            "broadcast_offset_sigma_vertical_m",
            self.broadcast_offset_sigma_vertical_m,
            1e-3,
            1e3,
        )?;
        check::in_range(s, "broadcast_offset_tau_s", self.broadcast_offset_tau_s, 1.0, 1e6)?;
        check::positive(s, "gps_noise_horizontal_m", self.gps_noise_horizontal_m)?;
        check::positive(s, "gps_noise_vertical_m", self.gps_noise_vertical_m)?;
        check::positive(s, "gps_noise_velocity_mps", self.gps_noise_velocity_mps)?;
        check::in_range(s, "gps_reset_after_s", self.gps_reset_after_s, 0.1, 600.0)?;
        check::in_range(s, "vision_reset_after_s", self.vision_reset_after_s, 0.1, 600.0)?;
        check::in_range(s, "broadcast_reset_after_s", self.broadcast_reset_after_s, 0.1, 600.0)?;
        check::in_range(s, "vision_maneuver_jerk_psd", self.vision_maneuver_jerk_psd, 0.0, 1e4)?;
        check::in_range(s, "vision_maneuver_window_s", self.vision_maneuver_window_s, 0.01, 5.0)?;
        check::positive(s, "compass_noise_deg", self.compass_noise_deg)?;
        check::in_range(s, "attitude_noise_deg", self.attitude_noise_deg, 1e-3, 45.0)?;
        check::positive(s, "vision_noise_floor_m", self.vision_noise_floor_m)?;
        check::positive(s, "vision_noise_floor_deg", self.vision_noise_floor_deg)?;
        for (k, v) in [
            ("gps_gate_probability", self.gps_gate_probability),
            ("compass_gate_probability", self.compass_gate_probability),
            ("attitude_gate_probability", self.attitude_gate_probability),
            ("vision_gate_probability", self.vision_gate_probability),
            ("broadcast_gate_probability", self.broadcast_gate_probability),
        ] {
            check::finite(s, k, v)?;
            check::rule(v > 0.5 && v < 1.0, s, k, v, "must be a probability in (0.5, 1)")?;
        }
        check::in_range(s, "history_s", self.history_s, 0.0, 5.0)?;
        check::positive(s, "init_acc_sigma_mps2", self.init_acc_sigma_mps2)?;
        check::positive(s, "init_vel_sigma_mps", self.init_vel_sigma_mps)?;
        check::positive(s, "init_pos_sigma_m", self.init_pos_sigma_m)?;
        check::positive(s, "init_rate_sigma_dps", self.init_rate_sigma_dps)?;
        check::positive(s, "init_roll_pitch_sigma_deg", self.init_roll_pitch_sigma_deg)?;
        check::positive(s, "init_yaw_sigma_deg", self.init_yaw_sigma_deg)?;
        check::in_range(
            s,
            "platform_prior_heading_sigma_deg",
            self.platform_prior_heading_sigma_deg,
            1e-3,
            90.0,
        )?;
        check::in_range(s, "stick_tilt_deg", self.stick_tilt_deg, 0.0, 60.0)?;
        check::in_range(s, "attitude_tau_s", self.attitude_tau_s, 1e-3, 10.0)?;
        check::in_range(s, "collective_accel_mps2", self.collective_accel_mps2, 0.0, 50.0)?;
        check::in_range(s, "rotor_lag_s", self.rotor_lag_s, 1e-3, 10.0)
    }
}
