//! The extended Kalman filter of the paper's equation (1), with latency compensation, and as an
//! option beyond the paper the same filter with explicit GPS-bias states.
//!
//! [`Ekf<N>`](Ekf) is generic over its state dimension with static nalgebra matrices: `N = 19`
//! ([`PaperEkf`], the default) or `N = 22` ([`BiasEkf`], `[ekf] gps_bias_states = true`).
//! State (world frame ENU, metres, radians), the first 19 in the paper's order:
//!
//! | index  | meaning                                                    |
//! |--------|------------------------------------------------------------|
//! | 0..3   | helicopter acceleration `[ax, ay, az]`, world              |
//! | 3..6   | helicopter velocity, world                                 |
//! | 6..9   | helicopter position (centre of mass), world                |
//! | 9..12  | Euler rates `[roll, pitch, yaw]` (ZYX)                     |
//! | 12..15 | Euler angles `[roll, pitch, yaw]` (ZYX, `world_from_body`) |
//! | 15..18 | platform position `P_X, P_Y, P_Z` (board centre), world    |
//! | 18     | platform heading `P_θ` about world z                       |
//! | 19..22 | GPS bias `[b_x, b_y, b_z]`, world axes (22-state filter)   |
//!
//! Process model: constant acceleration (white jerk) for the translation, constant Euler rate
//! (white angular acceleration) for the attitude, the platform as a slow random walk. The
//! commanded sticks are a known input ([`InputState`]); the white jerk's PSD follows them
//! (`[ekf] input_jerk_noise`): a floor for the motion nobody commanded, plus a share of the
//! commanded jerk the input model misses, bounded by `jerk_psd_*`. A hover is then modelled as
//! the small motion it is, a landing's manoeuvres get the noise they need, and the PSD rises with
//! the command, before the motion it causes. The
//! helicopter's position is kept in the GPS's frame, biased as the GPS is; the platform's position
//! absorbs the GPS bias (the paper: "instead of modelling the GPS bias in the EKF the landing
//! platform's position is changed"), so the helicopter *relative to the platform* is what vision
//! makes precise. The bias drift is a random walk of that frame: helicopter and platform
//! positions get the same, fully correlated process noise (`gps_frame_walk_*`), which leaves the
//! relative position untouched; the platform's own walk is small. Two additions keep an
//! unobserved attitude bounded: the Euler rates and the roll and pitch angles decay towards zero
//! with long time constants (a hovering helicopter is level on average); with vision at 30 Hz the
//! decay is far below the measurement noise.
//!
//! GPS-bias states (22): the bias is a first-order Gauss-Markov process per axis (stationary σ
//! and correlation time `gps_bias_*`), the GPS measures `p + b`, and the helicopter's and the
//! platform's positions are in the true world frame; the GPS-frame walk is not used, the platform
//! is the same nearly static walk. GPS and vision together observe `b + P` (the platform in the
//! GPS's frame) as the paper's filter does; how that splits into bias and platform comes from
//! their priors and from the bias averaging to zero over its correlation time, so the world-frame
//! platform gets better the longer the pattern is watched. Code that depends on the bias branches
//! on [`has_bias`], a constant of the type, so the 19-state filter is the code it was.
//!
//! The process model is linear, so the prediction is exact and cheap: `F` is applied as row and
//! column operations instead of a dense 19×19 product. The measurement models live in one module
//! per source (`gps`, `compass`, `vision`): each keeps *when* to fuse (validity, gate, timeout)
//! apart from *how* (h(x), H, R); this module holds the shared Joseph-form update.
//!
//! Latency: every measurement is fused at the time it is valid at. The filter keeps a short
//! history of snapshots (state and covariance after each `predict_to`) and the measurements it
//! fused since the oldest snapshot; a late measurement rewinds to the last snapshot before its
//! time, is fused there, and the later measurements are replayed up to now.
//!
//! Recovery: a source gated out for longer than its reset time is believed over the filter. GPS
//! resets the position with the platform (a satellite-set jump moves the GPS frame) and, if the
//! velocity disagreed too, velocity and acceleration; with the bias states a position-only reset
//! moves the bias instead (helicopter and platform stay where they are in the world). The compass turns the heading with the
//! platform heading. Vision places the platform anew from the fix. GPS and compass resets are
//! events in the replay log, so late measurements replay across them. Placing the platform (and
//! a prior) clears the history instead, so older measurements then count as stale.
//!
//! Moving platform: the platform block is the only place that assumes a fixed deck. A moving
//! deck extends it (velocity states `P_V` with `P' = P + dt·P_V`, and roll/pitch of the deck
//! entering the vision model's `world_from_platform`); [`idx`] and [`predict`] are the extension
//! points, the rest of the filter works on the index constants.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix3, SMatrix, SVector, Vector3};
use serde::Deserialize;

use super::{
    Diagnostics, Estimator, NavState, PlatformEstimate, SourceCounts, compass, gps, vision,
};
use crate::config::{ConfigError, check};
use crate::frames::wrap_pi;
use crate::measure::{CompassReading, GpsFix, Timestamped, VisionFix};

/// Number of states of the paper's filter (the default).
pub const PAPER_N: usize = 19;
/// Number of states with the explicit GPS bias (`[ekf] gps_bias_states = true`).
pub const BIAS_N: usize = 22;
pub type StateVec<const N: usize = PAPER_N> = SVector<f64, N>;
pub type StateCov<const N: usize = PAPER_N> = SMatrix<f64, N, N>;
/// The paper's filter: the platform absorbs the GPS bias.
pub type PaperEkf = Ekf<PAPER_N>;
/// The filter with explicit GPS-bias states.
pub type BiasEkf = Ekf<BIAS_N>;

/// Whether a filter of dimension `N` carries the GPS-bias states (a constant: the branches on
/// it fold away, the paper's filter pays nothing for the option).
pub const fn has_bias<const N: usize>() -> bool {
    N > idx::BIAS
}

/// Indices of the state blocks (each names the first of its three entries).
pub mod idx {
    pub const ACC: usize = 0;
    pub const VEL: usize = 3;
    pub const POS: usize = 6;
    pub const RATE: usize = 9;
    pub const EUL: usize = 12;
    pub const ROLL: usize = 12;
    pub const PITCH: usize = 13;
    pub const YAW: usize = 14;
    pub const PLAT: usize = 15;
    pub const PLAT_YAW: usize = 18;
    /// GPS bias `[b_x, b_y, b_z]`, world axes (only in the 22-state filter).
    pub const BIAS: usize = 19;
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
    /// A vision fix that fails its gate is tried once more as a manoeuvre the filter did not
    /// model (a gust, a push): the helicopter's position, velocity and acceleration are given the
    /// uncertainty of this white-jerk PSD (m²/s⁵, per axis) acting over `vision_maneuver_window_s`
    /// before the fix. Fused if it then passes the same gate. 0: off (the fix is rejected, and
    /// only `vision_reset_after_s` recovers).
    pub vision_maneuver_jerk_psd: f64,
    pub vision_maneuver_window_s: f64,
    pub compass_noise_deg: f64,
    /// Floors under the vision covariance's diagonal: the pose solver's covariance is trusted
    /// only down to these.
    pub vision_noise_floor_m: f64,
    pub vision_noise_floor_deg: f64,
    /// Chi-square innovation gates as probabilities (0.999 rejects one good fix in a thousand).
    pub gps_gate_probability: f64,
    pub compass_gate_probability: f64,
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
        check::positive(s, "gps_noise_horizontal_m", self.gps_noise_horizontal_m)?;
        check::positive(s, "gps_noise_vertical_m", self.gps_noise_vertical_m)?;
        check::positive(s, "gps_noise_velocity_mps", self.gps_noise_velocity_mps)?;
        check::in_range(s, "gps_reset_after_s", self.gps_reset_after_s, 0.1, 600.0)?;
        check::in_range(s, "vision_reset_after_s", self.vision_reset_after_s, 0.1, 600.0)?;
        check::in_range(s, "vision_maneuver_jerk_psd", self.vision_maneuver_jerk_psd, 0.0, 1e4)?;
        check::in_range(s, "vision_maneuver_window_s", self.vision_maneuver_window_s, 0.01, 5.0)?;
        check::positive(s, "compass_noise_deg", self.compass_noise_deg)?;
        check::positive(s, "vision_noise_floor_m", self.vision_noise_floor_m)?;
        check::positive(s, "vision_noise_floor_deg", self.vision_noise_floor_deg)?;
        for (k, v) in [
            ("gps_gate_probability", self.gps_gate_probability),
            ("compass_gate_probability", self.compass_gate_probability),
            ("vision_gate_probability", self.vision_gate_probability),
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

/// Why a measurement was not fused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FusionError {
    #[error("{0}: not a finite measurement")]
    NotFinite(&'static str),
    #[error("{0}: {1}")]
    Invalid(&'static str, &'static str),
    #[error("{source_name}: innovation gate, NIS {nis:.1} > {threshold:.1}")]
    Gate { source_name: &'static str, nis: f64, threshold: f64 },
    #[error("{0}: innovation covariance not positive definite")]
    Singular(&'static str),
    #[error(
        "{source_name}: valid at {valid_at_s:.3} s, older than the history (from {oldest_s:.3} s)"
    )]
    Stale { source_name: &'static str, valid_at_s: f64, oldest_s: f64 },
    #[error("{0}: filter not initialised yet")]
    NotInitialised(&'static str),
}

/// State and covariance at a time: the filter as a value.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterState<const N: usize = PAPER_N> {
    pub time_s: f64,
    pub x: StateVec<N>,
    pub p: StateCov<N>,
    /// The commanded sticks and what the stabiliser makes of them (deterministic, outside `x`).
    pub input: InputState,
}

impl<const N: usize> FilterState<N> {
    pub fn new(time_s: f64, x: StateVec<N>, p: StateCov<N>) -> Self {
        Self { time_s, x, p, input: InputState::default() }
    }
}

/// The control input the filter knows: the sticks the computer (or the pilot) gave, held until
/// the next ones, and their identified effect through the stabiliser. The stabiliser steers roll
/// and pitch to `stick × stick_tilt` with a first-order lag, and the tilted thrust accelerates
/// the helicopter; collective changes thrust through the rotor's lag. Only the *changes* of the
/// commanded acceleration and attitude are fed into the state, so constant offsets the model
/// does not know (wind drag, ground effect, trim) stay in the states, where the measurements put
/// them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InputState {
    /// `[roll, elevate, collective]` sticks in `[-1, 1]`.
    pub sticks: [f64; 3],
    /// Roll and pitch the stabiliser is turning the helicopter to (after its lag), radians.
    pub attitude_rad: [f64; 2],
    /// Vertical acceleration the collective asks for (after the rotor's lag), m/s².
    pub climb_mps2: f64,
    /// The commanded acceleration's rate of change squared, per world axis, averaged over
    /// `input_jerk_corr_s`, (m/s³)²: what drives the input-driven jerk noise.
    pub jerk2_mean: [f64; 3],
}

/// A linearised measurement: innovation `y = z - h(x)`, Jacobian `H = ∂h/∂x`, noise `R`.
#[derive(Debug, Clone)]
pub struct Innovation<const M: usize, const N: usize = PAPER_N> {
    pub y: SVector<f64, M>,
    pub h: SMatrix<f64, M, N>,
    pub r: SMatrix<f64, M, M>,
}

/// Process-noise and decay coefficients, derived once from the configuration.
#[derive(Debug, Clone)]
pub struct ProcessModel {
    /// Upper bound of the jerk PSD (the constant PSD without the input-driven noise).
    jerk_psd: [f64; 3],
    input_jerk: bool,
    jerk_floor: [f64; 3],
    /// `2 ε² τ` per axis, seconds: PSD per (m/s³)² of averaged commanded jerk.
    input_jerk_gain_s: [f64; 3],
    input_jerk_corr_s: f64,
    ang_psd: [f64; 3],
    rate_tau_s: f64,
    level_tau_s: f64,
    plat_psd: [f64; 4],
    frame_psd: [f64; 3],
    /// GPS bias as first-order Gauss-Markov (22-state filter only): stationary variance per axis
    /// and correlation time.
    bias_var: [f64; 3],
    bias_tau_s: f64,
    stick_tilt_rad: f64,
    attitude_tau_s: f64,
    collective_accel_mps2: f64,
    rotor_lag_s: f64,
}

impl ProcessModel {
    pub fn new(cfg: &EkfConfig) -> Self {
        let h = cfg.platform_walk_horizontal_m.powi(2);
        Self {
            jerk_psd: [cfg.jerk_psd_horizontal, cfg.jerk_psd_horizontal, cfg.jerk_psd_vertical],
            input_jerk: cfg.input_jerk_noise,
            jerk_floor: [
                cfg.jerk_psd_floor_horizontal,
                cfg.jerk_psd_floor_horizontal,
                cfg.jerk_psd_floor_vertical,
            ],
            input_jerk_gain_s: [
                cfg.input_jerk_fraction_horizontal,
                cfg.input_jerk_fraction_horizontal,
                cfg.input_jerk_fraction_vertical,
            ]
            .map(|e| 2.0 * e * e * cfg.input_jerk_corr_s),
            input_jerk_corr_s: cfg.input_jerk_corr_s,
            ang_psd: [
                cfg.angular_accel_psd_roll_pitch,
                cfg.angular_accel_psd_roll_pitch,
                cfg.angular_accel_psd_yaw,
            ],
            rate_tau_s: cfg.rate_tau_s,
            level_tau_s: cfg.level_tau_s,
            plat_psd: [
                h,
                h,
                cfg.platform_walk_vertical_m.powi(2),
                cfg.platform_walk_heading_deg.to_radians().powi(2),
            ],
            frame_psd: [
                cfg.gps_frame_walk_horizontal_m.powi(2),
                cfg.gps_frame_walk_horizontal_m.powi(2),
                cfg.gps_frame_walk_vertical_m.powi(2),
            ],
            bias_var: [
                cfg.gps_bias_sigma_horizontal_m.powi(2),
                cfg.gps_bias_sigma_horizontal_m.powi(2),
                cfg.gps_bias_sigma_vertical_m.powi(2),
            ],
            bias_tau_s: cfg.gps_bias_tau_s,
            stick_tilt_rad: cfg.stick_tilt_deg.to_radians(),
            attitude_tau_s: cfg.attitude_tau_s,
            collective_accel_mps2: cfg.collective_accel_mps2,
            rotor_lag_s: cfg.rotor_lag_s,
        }
    }

    /// Horizontal acceleration (world) of thrust that holds the weight at this roll and pitch.
    fn tilt_accel(roll: f64, pitch: f64, yaw: f64) -> [f64; 2] {
        const G: f64 = 9.80665;
        let (sr, cr) = roll.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let (sy, cy) = yaw.sin_cos();
        // Body z in the world for ZYX Euler angles; thrust along it balances gravity.
        let zx = cy * cr * sp + sy * sr;
        let zy = sy * cr * sp - cy * sr;
        let zz = (cr * cp).max(0.2);
        [G * zx / zz, G * zy / zz]
    }

    /// Advances the input model over `dt` with the sticks held, and feeds the change of the
    /// commanded attitude and acceleration into the state: `x` moves with what the computer
    /// asked for, the measurements correct what it got.
    fn propagate_input<const N: usize>(&self, s: &mut FilterState<N>, dt: f64) {
        let u = &mut s.input;
        let yaw = s.x[idx::YAW];
        let k_att = (-dt / self.attitude_tau_s).exp();
        let k_rot = (-dt / self.rotor_lag_s).exp();
        let before = u.attitude_rad;
        let acc_before = Self::tilt_accel(before[0], before[1], yaw);
        let rate_before = [
            (u.sticks[0] * self.stick_tilt_rad - before[0]) / self.attitude_tau_s,
            (u.sticks[1] * self.stick_tilt_rad - before[1]) / self.attitude_tau_s,
        ];
        for k in 0..2 {
            let target = u.sticks[k] * self.stick_tilt_rad;
            u.attitude_rad[k] = target + (u.attitude_rad[k] - target) * k_att;
        }
        let climb_before = u.climb_mps2;
        let climb_target = u.sticks[2] * self.collective_accel_mps2;
        u.climb_mps2 = climb_target + (u.climb_mps2 - climb_target) * k_rot;
        let after = u.attitude_rad;
        let acc_after = Self::tilt_accel(after[0], after[1], yaw);
        for k in 0..2 {
            s.x[idx::ACC + k] += acc_after[k] - acc_before[k];
            s.x[idx::EUL + k] += after[k] - before[k];
            let rate_after = (u.sticks[k] * self.stick_tilt_rad - after[k]) / self.attitude_tau_s;
            s.x[idx::RATE + k] += rate_after - rate_before[k];
        }
        s.x[idx::ACC + 2] += u.climb_mps2 - climb_before;
        let d_acc = [
            acc_after[0] - acc_before[0],
            acc_after[1] - acc_before[1],
            u.climb_mps2 - climb_before,
        ];
        self.average_jerk(u, d_acc, dt);
    }

    /// Folds the commanded acceleration's change over `dt` into the averaged commanded jerk
    /// squared (first-order, time constant `input_jerk_corr_s`; while the jerk is constant the
    /// result does not depend on how `dt` is split into steps).
    pub fn average_jerk(&self, u: &mut InputState, d_acc: [f64; 3], dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let k = (-dt / self.input_jerk_corr_s).exp();
        for (m, d) in u.jerk2_mean.iter_mut().zip(d_acc) {
            let j2 = (d / dt).powi(2);
            *m = j2 + (*m - j2) * k;
        }
    }

    /// The white-jerk PSD per world axis for the current input: constant `jerk_psd_*`, or with
    /// the input-driven noise `floor + 2 ε² τ j̄²`, bounded by `jerk_psd_*`.
    pub fn jerk_psd(&self, u: &InputState) -> [f64; 3] {
        if !self.input_jerk {
            return self.jerk_psd;
        }
        [0, 1, 2].map(|i| {
            (self.jerk_floor[i] + self.input_jerk_gain_s[i] * u.jerk2_mean[i]).min(self.jerk_psd[i])
        })
    }

    /// Decay factors over `dt`: Euler rates, and roll/pitch angles.
    fn decays(&self, dt: f64) -> (f64, f64) {
        let d = |tau: f64| if tau > 0.0 { (-dt / tau).exp() } else { 1.0 };
        (d(self.rate_tau_s), d(self.level_tau_s))
    }

    /// The Gauss-Markov bias's decay over `dt`.
    fn bias_decay(&self, dt: f64) -> f64 {
        (-dt / self.bias_tau_s).exp()
    }

    /// The transition matrix over `dt` (dense; for tests and documentation: [`predict`] applies
    /// it without forming it).
    pub fn transition<const N: usize>(&self, dt: f64) -> StateCov<N> {
        let (dw, de) = self.decays(dt);
        let mut f = StateCov::<N>::identity();
        for i in 0..3 {
            f[(idx::VEL + i, idx::ACC + i)] = dt;
            f[(idx::POS + i, idx::VEL + i)] = dt;
            f[(idx::POS + i, idx::ACC + i)] = 0.5 * dt * dt;
            f[(idx::RATE + i, idx::RATE + i)] = dw;
            f[(idx::EUL + i, idx::RATE + i)] = dt;
        }
        f[(idx::ROLL, idx::ROLL)] = de;
        f[(idx::PITCH, idx::PITCH)] = de;
        if has_bias::<N>() {
            let db = self.bias_decay(dt);
            for k in 0..3 {
                f[(idx::BIAS + k, idx::BIAS + k)] = db;
            }
        }
        f
    }

    /// `x' = F x`, with roll and pitch relaxing towards `level` (the commanded attitude) and
    /// the rates towards `level_rate` instead of towards zero.
    fn propagate_state<const N: usize>(
        &self,
        x: &mut StateVec<N>,
        dt: f64,
        level: [f64; 2],
        level_rate: [f64; 2],
    ) {
        let (dw, de) = self.decays(dt);
        for i in 0..3 {
            let (a, v, w) = (x[idx::ACC + i], x[idx::VEL + i], x[idx::RATE + i]);
            x[idx::POS + i] += dt * v + 0.5 * dt * dt * a;
            x[idx::VEL + i] += dt * a;
            let (l, lw) = if i < 2 { (level[i], level_rate[i]) } else { (0.0, 0.0) };
            let e = if i < 2 { l + de * (x[idx::EUL + i] - l) } else { x[idx::EUL + i] };
            // The commanded part of the motion arrives through the input model: only the rate's
            // deviation from it turns the angle here.
            x[idx::EUL + i] = e + dt * (w - lw);
            x[idx::RATE + i] = lw + dw * (w - lw);
        }
        x[idx::YAW] = wrap_pi(x[idx::YAW]);
        if has_bias::<N>() {
            let db = self.bias_decay(dt);
            for k in 0..3 {
                x[idx::BIAS + k] *= db;
            }
        }
    }

    /// `M ← M Fᵀ`: column operations, contiguous in nalgebra's column-major storage.
    fn right_multiply_ft<const N: usize>(&self, m: &mut StateCov<N>, dt: f64) {
        let (dw, de) = self.decays(dt);
        let h = 0.5 * dt * dt;
        for i in 0..3 {
            let (ca, cv, cp) = (idx::ACC + i, idx::VEL + i, idx::POS + i);
            let (cw, ce) = (idx::RATE + i, idx::EUL + i);
            let ke = if i < 2 { de } else { 1.0 };
            for r in 0..N {
                let a = m[(r, ca)];
                let v = m[(r, cv)];
                let w = m[(r, cw)];
                m[(r, cp)] += dt * v + h * a;
                m[(r, cv)] = v + dt * a;
                m[(r, ce)] = ke * m[(r, ce)] + dt * w;
                m[(r, cw)] = dw * w;
            }
        }
        if has_bias::<N>() {
            let db = self.bias_decay(dt);
            for k in 0..3 {
                m.column_mut(idx::BIAS + k).scale_mut(db);
            }
        }
    }

    /// The discrete process noise over `dt` for the white-jerk PSD `jerk_psd` (per world axis),
    /// added in place (only its non-zero blocks).
    fn add_process_noise<const N: usize>(&self, p: &mut StateCov<N>, dt: f64, jerk_psd: [f64; 3]) {
        let dt2 = dt * dt;
        let dt3 = dt2 * dt;
        for (i, q) in jerk_psd.into_iter().enumerate() {
            add_white_jerk(p, i, q, dt);
            // White angular acceleration through [rate, angle].
            let q = self.ang_psd[i];
            let (w, e) = (idx::RATE + i, idx::EUL + i);
            p[(w, w)] += q * dt;
            p[(w, e)] += q * dt2 / 2.0;
            p[(e, w)] += q * dt2 / 2.0;
            p[(e, e)] += q * dt3 / 3.0;
        }
        for (k, q) in self.plat_psd.iter().enumerate() {
            p[(idx::PLAT + k, idx::PLAT + k)] += q * dt;
        }
        if has_bias::<N>() {
            // The bias is its own Gauss-Markov state: the positions are in the true world frame
            // and the GPS frame does not walk them.
            let db2 = self.bias_decay(dt).powi(2);
            for (k, var) in self.bias_var.iter().enumerate() {
                p[(idx::BIAS + k, idx::BIAS + k)] += var * (1.0 - db2);
            }
            return;
        }
        // The GPS frame's walk: fully correlated between helicopter and platform positions, so
        // the helicopter-to-platform position gets none of it.
        for (k, q) in self.frame_psd.iter().enumerate() {
            let (a, b) = (idx::POS + k, idx::PLAT + k);
            p[(a, a)] += q * dt;
            p[(b, b)] += q * dt;
            p[(a, b)] += q * dt;
            p[(b, a)] += q * dt;
        }
    }

    /// The dense process noise over `dt` at rest (no commanded motion; for tests).
    pub fn noise<const N: usize>(&self, dt: f64) -> StateCov<N> {
        let mut q = StateCov::<N>::zeros();
        self.add_process_noise(&mut q, dt, self.jerk_psd(&InputState::default()));
        q
    }
}

/// The covariance white jerk of PSD `q` adds over `dt` to the helicopter's `[acceleration,
/// velocity, position]` along world axis `axis`, added in place.
pub fn add_white_jerk<const N: usize>(p: &mut StateCov<N>, axis: usize, q: f64, dt: f64) {
    let (dt2, dt3) = (dt * dt, dt * dt * dt);
    let (dt4, dt5) = (dt3 * dt, dt3 * dt2);
    let blk = [
        [dt, dt2 / 2.0, dt3 / 6.0],
        [dt2 / 2.0, dt3 / 3.0, dt4 / 8.0],
        [dt3 / 6.0, dt4 / 8.0, dt5 / 20.0],
    ];
    let ix = [idx::ACC + axis, idx::VEL + axis, idx::POS + axis];
    for (r, row) in blk.iter().enumerate() {
        for (c, val) in row.iter().enumerate() {
            p[(ix[r], ix[c])] += q * val;
        }
    }
}

/// Predicts the filter forward by `dt` (no-op for `dt <= 0`): `x ← F x`, `P ← F P Fᵀ + Q`.
pub fn predict<const N: usize>(s: &mut FilterState<N>, model: &ProcessModel, dt: f64) {
    if dt <= 0.0 {
        return;
    }
    let level = s.input.attitude_rad;
    let level_rate = [0, 1]
        .map(|k| (s.input.sticks[k] * model.stick_tilt_rad - level[k]) / model.attitude_tau_s);
    model.propagate_state(&mut s.x, dt, level, level_rate);
    model.propagate_input(s, dt);
    // F P Fᵀ = ((P Fᵀ)ᵀ Fᵀ) for symmetric P: two passes of column operations.
    model.right_multiply_ft(&mut s.p, dt);
    s.p.transpose_mut();
    model.right_multiply_ft(&mut s.p, dt);
    model.add_process_noise(&mut s.p, dt, model.jerk_psd(&s.input));
    symmetrise(&mut s.p);
    s.time_s += dt;
}

/// Predicts the filter to the absolute time `t_s` (no-op if it is not later).
pub fn predict_until<const N: usize>(s: &mut FilterState<N>, model: &ProcessModel, t_s: f64) {
    if t_s > s.time_s {
        predict(s, model, t_s - s.time_s);
        // Exactly t_s, so replayed snapshots land on their original times.
        s.time_s = t_s;
    }
}

/// `M Hᵀ` visiting only the non-zero columns of `H`: a vision Jacobian touches 10 of the 19
/// states, GPS and compass fewer, and the columns of `M` are contiguous.
fn times_ht<const M: usize, const N: usize>(
    m: &StateCov<N>,
    h: &SMatrix<f64, M, N>,
) -> SMatrix<f64, N, M> {
    let mut out = SMatrix::<f64, N, M>::zeros();
    for k in 0..N {
        let mk = m.column(k);
        for i in 0..M {
            let hik = h[(i, k)];
            if hik.abs() > 0.0 {
                out.column_mut(i).axpy(hik, &mk, 1.0);
            }
        }
    }
    out
}

/// Innovation covariance `S = H P Hᵀ + R` and the normalised innovation squared `yᵀ S⁻¹ y`.
pub fn innovation_stats<const M: usize, const N: usize>(
    s: &FilterState<N>,
    inn: &Innovation<M, N>,
    source: &'static str,
) -> Result<(SMatrix<f64, M, M>, f64), FusionError> {
    let pht = times_ht(&s.p, &inn.h);
    let (sm, nis) = stats_from(inn, &pht, source)?;
    Ok((sm, nis))
}

fn stats_from<const M: usize, const N: usize>(
    inn: &Innovation<M, N>,
    pht: &SMatrix<f64, N, M>,
    source: &'static str,
) -> Result<(SMatrix<f64, M, M>, f64), FusionError> {
    let sm = inn.h * pht + inn.r;
    let chol = sm.cholesky().ok_or(FusionError::Singular(source))?;
    let nis = inn.y.dot(&chol.solve(&inn.y));
    if !nis.is_finite() {
        return Err(FusionError::Singular(source));
    }
    Ok((sm, nis))
}

/// The Joseph-form update `P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ`, `x ← x + K y`.
///
/// `I − K H` is never formed: `(I − K H) P = P − K (H P)` and
/// `A (I − K H)ᵀ + K R Kᵀ = A + (K R − A Hᵀ) Kᵀ`, so the cost is two `19 × M × 19` products and
/// two sparse `· Hᵀ`. The result is symmetrised.
pub fn joseph_update<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    sm: &SMatrix<f64, M, M>,
    source: &'static str,
) -> Result<(), FusionError> {
    let pht = times_ht(&s.p, &inn.h);
    joseph_with(s, inn, &pht, sm, source)
}

fn joseph_with<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    pht: &SMatrix<f64, N, M>,
    sm: &SMatrix<f64, M, M>,
    source: &'static str,
) -> Result<(), FusionError> {
    let chol = sm.cholesky().ok_or(FusionError::Singular(source))?;
    // K = P Hᵀ S⁻¹, so Kᵀ = S⁻¹ (P Hᵀ)ᵀ (S symmetric).
    let kt: SMatrix<f64, M, N> = chol.solve(&pht.transpose());
    let k = kt.transpose();
    if !k.iter().all(|v| v.is_finite()) {
        return Err(FusionError::Singular(source));
    }
    let a: StateCov<N> = s.p - k * pht.transpose();
    let aht = times_ht(&a, &inn.h);
    s.p = a + (k * inn.r - aht) * kt;
    symmetrise(&mut s.p);
    s.x += k * inn.y;
    s.x[idx::YAW] = wrap_pi(s.x[idx::YAW]);
    s.x[idx::PLAT_YAW] = wrap_pi(s.x[idx::PLAT_YAW]);
    debug_assert!(covariance_ok(&s.p), "covariance lost symmetry or positivity");
    Ok(())
}

fn symmetrise<const N: usize>(p: &mut StateCov<N>) {
    for c in 0..N {
        for r in (c + 1)..N {
            let m = 0.5 * (p[(r, c)] + p[(c, r)]);
            p[(r, c)] = m;
            p[(c, r)] = m;
        }
    }
}

/// Symmetric with a positive, finite diagonal (the cheap necessary conditions of positive
/// definiteness, checked in debug builds and by tests).
pub fn covariance_ok<const N: usize>(p: &StateCov<N>) -> bool {
    (0..N).all(|i| p[(i, i)].is_finite() && p[(i, i)] > 0.0)
        && (0..N).all(|c| {
            (0..c).all(|r| (p[(r, c)] - p[(c, r)]).abs() <= 1e-9 * (1.0 + p[(r, c)].abs()))
        })
}

/// Runs the gate and the update: the shared tail of every source's fusion.
pub fn gated_update<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    gate: f64,
    source: &'static str,
) -> Result<f64, FusionError> {
    if !(inn.y.iter().all(|v| v.is_finite()) && inn.h.iter().all(|v| v.is_finite())) {
        return Err(FusionError::NotFinite(source));
    }
    let pht = times_ht(&s.p, &inn.h);
    let (sm, nis) = stats_from(inn, &pht, source)?;
    if nis > gate {
        return Err(FusionError::Gate { source_name: source, nis, threshold: gate });
    }
    joseph_with(s, inn, &pht, &sm, source)?;
    Ok(nis)
}

/// The chi-square quantile: the `p` point of the distribution with `k` degrees of freedom.
pub fn chi2_quantile(k: usize, p: f64) -> f64 {
    let kf = k as f64;
    let (mut lo, mut hi) = (0.0, kf + 40.0 * (2.0 * kf).sqrt() + 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_cdf(k, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The chi-square distribution function: the regularised lower gamma `P(k/2, x/2)` by its
/// series, which converges for every `x` and is fast for the small `k` of measurements.
pub fn chi2_cdf(k: usize, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let a = k as f64 / 2.0;
    let z = x / 2.0;
    // ln Γ(a + 1) for half-integer a, by recursion from Γ(1) = 1 or Γ(3/2) = √π / 2.
    let mut ln_gamma =
        if k.is_multiple_of(2) { 0.0 } else { (std::f64::consts::PI.sqrt() / 2.0).ln() };
    let mut b = if k.is_multiple_of(2) { 1.0 } else { 1.5 };
    while b < a + 1.0 - 1e-9 {
        ln_gamma += b.ln();
        b += 1.0;
    }
    let mut term = 1.0;
    let mut sum = 1.0;
    for n in 1..5000 {
        term *= z / (a + n as f64);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    (a * z.ln() - z - ln_gamma + sum.ln()).exp().min(1.0)
}

/// A measurement the filter has fused, kept for replay.
#[derive(Debug, Clone)]
enum Event {
    GpsPos(Vector3<f64>),
    GpsVel(Vector3<f64>),
    Compass(CompassReading),
    Vision(Box<VisionFix>),
    /// The GPS frame jumped: helicopter and platform positions move together onto this GPS
    /// position, or with the bias states the bias takes the shift (unless the velocity disagreed
    /// too); the shift is taken at the event's own time, so a replay reproduces it.
    ResetToGps {
        fix: GpsFix,
        velocity_too: bool,
    },
    /// The compass disagreed for too long: the heading and the platform heading turn together.
    ResetToCompass(CompassReading),
    /// New `[roll, elevate, collective]` sticks from this time on.
    Input([f64; 3]),
}

/// Which source a counted decision belongs to.
#[derive(Debug, Clone, Copy)]
enum Source {
    Gps,
    Compass,
    Vision,
}

/// The flight estimator: the EKF with latency compensation, 19 states (the paper's model) or 22
/// (with the GPS bias).
#[derive(Debug, Clone)]
pub struct Ekf<const N: usize = PAPER_N> {
    cfg: EkfConfig,
    model: ProcessModel,
    body_from_camera: Isometry3<f64>,
    gates: Gates,
    state: FilterState<N>,
    /// Snapshots after each `predict_to`, oldest first.
    history: VecDeque<FilterState<N>>,
    /// Fused measurements newer than the oldest snapshot, in time order.
    events: VecDeque<(f64, Event)>,
    pos_ready: bool,
    yaw_ready: bool,
    platform_known: bool,
    /// Start of the current run of gated-out GPS fixes.
    gps_gated_since_s: Option<f64>,
    compass_gated_since_s: Option<f64>,
    vision_gated_since_s: Option<f64>,
    /// Whether the velocity was among the gated-out parts of the current run.
    gps_vel_gated: bool,
    diagnostics: Diagnostics,
}

/// Chi-square thresholds per source, from the configured probabilities.
#[derive(Debug, Clone, Copy)]
pub struct Gates {
    pub gps: f64,
    pub compass: f64,
    pub vision: f64,
}

impl<const N: usize> Ekf<N> {
    /// A filter waiting for its first GPS fix (position) and compass reading (heading).
    /// `body_from_camera` is the camera mounting: `p_body = body_from_camera * p_camera`.
    pub fn new(cfg: &EkfConfig, body_from_camera: Isometry3<f64>) -> Self {
        let gates = Gates {
            gps: chi2_quantile(gps::DIM, cfg.gps_gate_probability),
            compass: chi2_quantile(compass::DIM, cfg.compass_gate_probability),
            vision: chi2_quantile(vision::DIM, cfg.vision_gate_probability),
        };
        // Only the two models exist: 19 states (paper) and 22 (with the GPS bias).
        const { assert!(N == PAPER_N || N == BIAS_N, "the EKF has 19 or 22 states") };
        let mut p = StateCov::<N>::zeros();
        let sig = |i: usize, n: usize, s: f64, p: &mut StateCov<N>| {
            for k in i..i + n {
                p[(k, k)] = s * s;
            }
        };
        sig(idx::ACC, 3, cfg.init_acc_sigma_mps2, &mut p);
        sig(idx::VEL, 3, cfg.init_vel_sigma_mps, &mut p);
        sig(idx::POS, 3, cfg.init_pos_sigma_m, &mut p);
        sig(idx::RATE, 3, cfg.init_rate_sigma_dps.to_radians(), &mut p);
        sig(idx::ROLL, 2, cfg.init_roll_pitch_sigma_deg.to_radians(), &mut p);
        sig(idx::YAW, 1, cfg.init_yaw_sigma_deg.to_radians(), &mut p);
        // An unknown platform: wide, until a prior or the first vision fix places it.
        sig(idx::PLAT, 3, 1e3, &mut p);
        sig(idx::PLAT_YAW, 1, std::f64::consts::PI, &mut p);
        if has_bias::<N>() {
            // The bias's stationary distribution: a receiver switched on long ago.
            sig(idx::BIAS, 2, cfg.gps_bias_sigma_horizontal_m, &mut p);
            sig(idx::BIAS + 2, 1, cfg.gps_bias_sigma_vertical_m, &mut p);
        }
        Self {
            model: ProcessModel::new(cfg),
            cfg: cfg.clone(),
            body_from_camera,
            gates,
            state: FilterState::new(0.0, StateVec::zeros(), p),
            history: VecDeque::new(),
            events: VecDeque::new(),
            pos_ready: false,
            yaw_ready: false,
            platform_known: false,
            gps_gated_since_s: None,
            compass_gated_since_s: None,
            vision_gated_since_s: None,
            gps_vel_gated: false,
            diagnostics: Diagnostics::default(),
        }
    }

    /// The approximate platform the landing mode is given before the flight: board centre in the
    /// world frame, heading about world z, and how far off the position may be (1σ, metres).
    pub fn set_platform_prior(
        &mut self,
        pos_in_world_m: Vector3<f64>,
        heading_rad: f64,
        sigma_m: f64,
    ) {
        let sigma_m = if sigma_m.is_finite() && sigma_m > 0.0 { sigma_m } else { 1e3 };
        if !(pos_in_world_m.iter().all(|v| v.is_finite()) && heading_rad.is_finite()) {
            return;
        }
        let hs = self.cfg.platform_prior_heading_sigma_deg.to_radians();
        let apply = |s: &mut FilterState<N>| {
            for k in 0..4 {
                let i = idx::PLAT + k;
                for j in 0..N {
                    s.p[(i, j)] = 0.0;
                    s.p[(j, i)] = 0.0;
                }
                s.x[i] = if k < 3 { pos_in_world_m[k] } else { wrap_pi(heading_rad) };
                s.p[(i, i)] = if k < 3 { sigma_m * sigma_m } else { hs * hs };
            }
        };
        apply(&mut self.state);
        // A prior replaces what came before: the history cannot be replayed across it.
        self.history.clear();
        self.events.clear();
        self.platform_known = true;
    }

    pub fn state(&self) -> &FilterState<N> {
        &self.state
    }

    pub fn gates(&self) -> Gates {
        self.gates
    }

    /// Whether position and heading have been initialised.
    pub fn is_ready(&self) -> bool {
        self.pos_ready && self.yaw_ready
    }

    /// The white-jerk PSD the prediction uses now, per world axis (see `input_jerk_noise`).
    pub fn jerk_psd(&self) -> [f64; 3] {
        self.model.jerk_psd(&self.state.input)
    }

    /// Covariance of the helicopter relative to the platform (world axes).
    pub fn rel_pos_cov(&self) -> Matrix3<f64> {
        rel_pos_cov(&self.state.p)
    }

    fn count(&mut self, src: Source, res: &Result<(), FusionError>) {
        let c: &mut SourceCounts = match src {
            Source::Gps => &mut self.diagnostics.gps,
            Source::Compass => &mut self.diagnostics.compass,
            Source::Vision => &mut self.diagnostics.vision,
        };
        match res {
            Ok(()) => c.fused += 1,
            Err(e) => {
                match e {
                    FusionError::Gate { .. } => c.rejected_gate += 1,
                    FusionError::Stale { .. } => c.rejected_stale += 1,
                    _ => c.rejected_invalid += 1,
                }
                self.diagnostics.last_rejection = Some(e.to_string());
            }
        }
    }

    /// Fuses one event into `s` at its time (the *how*, with the gate).
    fn apply(
        s: &mut FilterState<N>,
        ev: &Event,
        gates: &Gates,
        cfg: &EkfConfig,
        body_from_camera: &Isometry3<f64>,
    ) -> Result<(), FusionError> {
        match ev {
            Event::GpsPos(z) => gps::fuse_pos(s, z, cfg, gates.gps).map(|_| ()),
            Event::GpsVel(z) => gps::fuse_vel(s, z, cfg, gates.gps).map(|_| ()),
            Event::Compass(m) => compass::fuse(s, m, cfg, gates.compass).map(|_| ()),
            Event::Vision(m) => vision::fuse(s, m, body_from_camera, cfg, gates.vision).map(|_| ()),
            Event::ResetToGps { fix, velocity_too } => {
                let z = fix.pos_in_world_m;
                let d = z - gps::predicted_pos(&s.x);
                if has_bias::<N>() && !velocity_too {
                    // A jump of the position alone is the satellite set changing: it is the
                    // bias that moved, not the helicopter or the platform (the world frame).
                    for k in 0..3 {
                        s.x[idx::BIAS + k] += d[k];
                    }
                    return Ok(());
                }
                // Paper model: the GPS frame moved, helicopter and platform with it. With the bias
                // states, a disagreeing velocity too means the filter lost the helicopter's motion:
                // it moves to the GPS with the platform (keeping what vision measured).
                for k in 0..3 {
                    s.x[idx::POS + k] += d[k];
                    s.x[idx::PLAT + k] += d[k];
                }
                if !velocity_too {
                    return Ok(());
                }
                let vv = cfg.gps_noise_velocity_mps.powi(2).max(cfg.init_vel_sigma_mps.powi(2));
                for k in 0..3 {
                    gps::reset_state(s, idx::VEL + k, fix.vel_in_world_mps[k], vv);
                    gps::reset_state(s, idx::ACC + k, 0.0, cfg.init_acc_sigma_mps2.powi(2));
                }
                Ok(())
            }
            Event::Input(sticks) => {
                // The commanded Euler rate steps with the sticks (the attitude does not): the
                // rate states take the step, so what they carry beyond it stays a deviation.
                let gain = cfg.stick_tilt_deg.to_radians() / cfg.attitude_tau_s;
                for (k, (new, old)) in sticks.iter().zip(s.input.sticks).take(2).enumerate() {
                    s.x[idx::RATE + k] += gain * (new - old);
                }
                s.input.sticks = *sticks;
                Ok(())
            }
            Event::ResetToCompass(m) => {
                let d = wrap_pi(m.yaw_rad - s.x[idx::YAW]);
                s.x[idx::YAW] = wrap_pi(s.x[idx::YAW] + d);
                s.x[idx::PLAT_YAW] = wrap_pi(s.x[idx::PLAT_YAW] + d);
                let vr = cfg.init_rate_sigma_dps.to_radians().powi(2);
                gps::reset_state(s, idx::RATE + 2, 0.0, vr);
                Ok(())
            }
        }
    }

    /// Fuses `ev`, valid at `t`, at its own time: directly when it is not older than the filter,
    /// otherwise by rewinding to the last snapshot before it and replaying what came after.
    fn insert(&mut self, t: f64, ev: Event, source: &'static str) -> Result<(), FusionError> {
        // Directly on top of the present when it is later than every snapshot: a snapshot holds
        // the events at or before its time, so one taken at exactly `t` must be rebuilt instead.
        let after_snapshots = self.history.back().is_none_or(|h| h.time_s < t);
        if t > self.state.time_s || (t >= self.state.time_s && after_snapshots) {
            predict_until(&mut self.state, &self.model, t);
            let r =
                Self::apply(&mut self.state, &ev, &self.gates, &self.cfg, &self.body_from_camera);
            if r.is_ok() {
                self.events.push_back((t, ev));
            }
            return r;
        }
        // The last snapshot strictly before t (one at t is rebuilt by the replay, with the event).
        let Some(i) = self.history.iter().rposition(|h| h.time_s < t) else {
            let oldest_s = self.history.front().map_or(self.state.time_s, |h| h.time_s);
            return Err(FusionError::Stale { source_name: source, valid_at_s: t, oldest_s });
        };
        let now_state = self.state.clone();
        let t_snap = self.history[i].time_s;
        let later: Vec<FilterState<N>> = self.history.drain(i + 1..).collect();
        let mut s = self.history[i].clone();
        // Replay starts with the first event the snapshot does not include; the new event goes
        // in after every event at or before its time.
        let mut k =
            self.events.iter().position(|(te, _)| *te > t_snap).unwrap_or(self.events.len());
        let j = self.events.iter().position(|(te, _)| *te > t).unwrap_or(self.events.len());
        self.events.insert(j, (t, ev));
        let mut snaps = later.iter().map(|h| h.time_s).peekable();
        loop {
            let te = self.events.get(k).map(|(te, _)| *te);
            let ts = snaps.peek().copied();
            let event_next = match (te, ts) {
                (Some(te), Some(ts)) => te <= ts, // a snapshot includes the events at its time
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => break,
            };
            if event_next {
                let (te, ev) = &self.events[k];
                predict_until(&mut s, &self.model, *te);
                let r = Self::apply(&mut s, ev, &self.gates, &self.cfg, &self.body_from_camera);
                if k == j
                    && let Err(e) = r
                {
                    // Rejected: nothing changes, put the present back as it was.
                    self.events.remove(j);
                    self.history.truncate(i + 1);
                    self.history.extend(later);
                    self.state = now_state;
                    return Err(e);
                }
                // A replayed measurement that no longer passes its gate is simply not applied.
                k += 1;
            } else {
                if let Some(ts) = snaps.next() {
                    predict_until(&mut s, &self.model, ts);
                }
                self.history.push_back(s.clone());
            }
        }
        predict_until(&mut s, &self.model, now_state.time_s);
        self.state = s;
        Ok(())
    }

    fn fuse_gps_at(&mut self, t: f64, fix: &GpsFix) -> Result<(), FusionError> {
        gps::check(fix)?;
        if !self.pos_ready {
            gps::initialise(&mut self.state, fix, &self.cfg);
            self.pos_ready = true;
            self.history.clear();
            self.events.clear();
            return Ok(());
        }
        if !self.yaw_ready {
            return Err(FusionError::NotInitialised(gps::NAME));
        }
        let rv = self.insert(t, Event::GpsVel(fix.vel_in_world_mps), gps::NAME);
        let rp = self.insert(t, Event::GpsPos(fix.pos_in_world_m), gps::NAME);
        let vel_gated = matches!(rv, Err(FusionError::Gate { .. }));
        self.gps_vel_gated |= vel_gated;
        let gated = vel_gated || matches!(rp, Err(FusionError::Gate { .. }));
        if !gated {
            self.gps_vel_gated = false;
            self.gps_gated_since_s = None;
            return rp.and(rv);
        }
        let since = *self.gps_gated_since_s.get_or_insert(t);
        if t - since < self.cfg.gps_reset_after_s {
            return rp.and(rv);
        }
        // The GPS has disagreed for too long: either its frame moved (a satellite-set jump) or
        // the filter lost the helicopter's motion. Reset to the GPS: the position moves with the
        // platform (keeping what vision measured), the velocity and acceleration start afresh.
        self.gps_gated_since_s = None;
        let velocity_too = std::mem::take(&mut self.gps_vel_gated);
        self.insert(t, Event::ResetToGps { fix: *fix, velocity_too }, gps::NAME)?;
        let what = match (has_bias::<N>(), velocity_too) {
            (true, false) => "bias",
            (_, true) => "position, platform, velocity",
            (false, false) => "position and platform",
        };
        self.diagnostics.last_rejection =
            Some(format!("gps: {what} reset to the GPS after {:.1} s gated out", t - since));
        Ok(())
    }

    fn fuse_vision_at(&mut self, t: f64, fix: &VisionFix) -> Result<(), FusionError> {
        vision::check(fix)?;
        if !self.is_ready() {
            return Err(FusionError::NotInitialised(vision::NAME));
        }
        if !self.platform_known {
            // No prior: the first fix places the platform (at the filter's time; its latency is
            // small next to the platform's first uncertainty).
            vision::initialise_platform(&mut self.state, fix, &self.body_from_camera, &self.cfg)?;
            self.platform_known = true;
            self.history.clear();
            self.events.clear();
            return Ok(());
        }
        let r = self.insert(t, Event::Vision(Box::new(*fix)), vision::NAME);
        if !matches!(r, Err(FusionError::Gate { .. })) {
            self.vision_gated_since_s = None;
            return r;
        }
        let since = *self.vision_gated_since_s.get_or_insert(t);
        if t - since < self.cfg.vision_reset_after_s {
            return r;
        }
        // The pattern has been in view and disagreeing for too long: the platform estimate (a
        // prior given metres off with too small a sigma, or a drift) is wrong. Place it anew from
        // this fix, as if it were unknown.
        self.vision_gated_since_s = None;
        vision::initialise_platform(&mut self.state, fix, &self.body_from_camera, &self.cfg)?;
        self.history.clear();
        self.events.clear();
        self.diagnostics.last_rejection =
            Some(format!("vision: platform placed anew after {:.1} s gated out", t - since));
        Ok(())
    }

    fn fuse_compass_at(&mut self, t: f64, m: &CompassReading) -> Result<(), FusionError> {
        compass::check(m)?;
        if !self.yaw_ready {
            compass::initialise(&mut self.state, m, &self.cfg);
            self.yaw_ready = true;
            self.history.clear();
            self.events.clear();
            return Ok(());
        }
        let r = self.insert(t, Event::Compass(*m), compass::NAME);
        if !matches!(r, Err(FusionError::Gate { .. })) {
            self.compass_gated_since_s = None;
            return r;
        }
        let since = *self.compass_gated_since_s.get_or_insert(t);
        if t - since < self.cfg.gps_reset_after_s {
            return r;
        }
        self.compass_gated_since_s = None;
        self.insert(t, Event::ResetToCompass(*m), compass::NAME)?;
        self.diagnostics.last_rejection = Some(format!(
            "compass: heading reset to the compass after {:.1} s gated out",
            t - since
        ));
        Ok(())
    }
}

/// Covariance of `p − P` (helicopter relative to platform) from the full covariance.
pub fn rel_pos_cov<const N: usize>(p: &StateCov<N>) -> Matrix3<f64> {
    let a = p.fixed_view::<3, 3>(idx::POS, idx::POS);
    let b = p.fixed_view::<3, 3>(idx::POS, idx::PLAT);
    let c = p.fixed_view::<3, 3>(idx::PLAT, idx::PLAT);
    a - b - b.transpose() + c
}

fn finite_time(t: f64) -> bool {
    t.is_finite()
}

impl<const N: usize> Estimator for Ekf<N> {
    fn predict_to(&mut self, now_s: f64) {
        if !finite_time(now_s) || now_s <= self.state.time_s {
            return;
        }
        predict_until(&mut self.state, &self.model, now_s);
        self.history.push_back(self.state.clone());
        // Keep one snapshot at or before now − history, so a measurement that old still fits.
        let horizon = now_s - self.cfg.history_s;
        while self.history.len() > 1 && self.history[1].time_s < horizon {
            self.history.pop_front();
        }
        if let Some(oldest) = self.history.front().map(|h| h.time_s) {
            while self.events.front().is_some_and(|(t, _)| *t <= oldest) {
                self.events.pop_front();
            }
        }
    }

    fn fuse_gps(&mut self, m: &Timestamped<GpsFix>) {
        let r = if finite_time(m.valid_at_s) {
            self.fuse_gps_at(m.valid_at_s, &m.value)
        } else {
            Err(FusionError::NotFinite(gps::NAME))
        };
        self.count(Source::Gps, &r);
    }

    fn fuse_compass(&mut self, m: &Timestamped<CompassReading>) {
        let r = if finite_time(m.valid_at_s) {
            self.fuse_compass_at(m.valid_at_s, &m.value)
        } else {
            Err(FusionError::NotFinite(compass::NAME))
        };
        self.count(Source::Compass, &r);
    }

    fn fuse_vision(&mut self, m: &Timestamped<VisionFix>) {
        let r = if finite_time(m.valid_at_s) {
            self.fuse_vision_at(m.valid_at_s, &m.value)
        } else {
            Err(FusionError::NotFinite(vision::NAME))
        };
        if r.is_ok() {
            let last = self.diagnostics.last_vision_s.unwrap_or(f64::NEG_INFINITY);
            self.diagnostics.last_vision_s = Some(last.max(m.valid_at_s));
        }
        self.count(Source::Vision, &r);
    }

    fn estimate(&self) -> NavState {
        let s = &self.state;
        let v3 = |i: usize| Vector3::new(s.x[i], s.x[i + 1], s.x[i + 2]);
        let sd3 = |i: usize| {
            Vector3::new(s.p[(i, i)].sqrt(), s.p[(i + 1, i + 1)].sqrt(), s.p[(i + 2, i + 2)].sqrt())
        };
        let rel = rel_pos_cov(&s.p);
        NavState {
            time_s: s.time_s,
            pos_in_world_m: v3(idx::POS),
            vel_in_world_mps: v3(idx::VEL),
            acc_in_world_mps2: v3(idx::ACC),
            euler_rad: v3(idx::EUL),
            euler_rate_radps: v3(idx::RATE),
            platform: PlatformEstimate {
                pos_in_world_m: v3(idx::PLAT),
                heading_rad: s.x[idx::PLAT_YAW],
            },
            pos_std_m: sd3(idx::POS),
            rel_pos_std_m: Vector3::new(
                rel[(0, 0)].max(0.0).sqrt(),
                rel[(1, 1)].max(0.0).sqrt(),
                rel[(2, 2)].max(0.0).sqrt(),
            ),
            gps_bias_m: has_bias::<N>().then(|| v3(idx::BIAS)),
            diagnostics: self.diagnostics.clone(),
        }
    }

    fn command(&mut self, now_s: f64, sticks: [f64; 3]) {
        if !finite_time(now_s) || !sticks.iter().all(|v| v.is_finite()) {
            return;
        }
        if !self.is_ready() {
            self.state.input.sticks = sticks.map(|v| v.clamp(-1.0, 1.0));
            return;
        }
        // An event like a measurement, so a replay across this time applies it in order.
        let _ = self.insert(now_s, Event::Input(sticks.map(|v| v.clamp(-1.0, 1.0))), "input");
    }

    fn ready(&self) -> bool {
        self.is_ready()
    }

    fn set_platform_prior(&mut self, pos_in_world_m: Vector3<f64>, heading_rad: f64, sigma_m: f64) {
        Ekf::set_platform_prior(self, pos_in_world_m, heading_rad, sigma_m);
    }

    fn platform_known(&self) -> bool {
        self.platform_known
    }
}

/// Columns of a Jacobian block: a helper for the measurement modules.
pub(crate) fn set_block<const M: usize, const N: usize>(
    h: &mut SMatrix<f64, M, N>,
    row: usize,
    col: usize,
    blk: &Matrix3<f64>,
) {
    h.fixed_view_mut::<3, 3>(row, col).copy_from(blk);
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn test_cfg() -> EkfConfig {
        crate::testkit::default_section("ekf")
    }

    fn jerk_cfg() -> EkfConfig {
        EkfConfig {
            input_jerk_noise: true,
            jerk_psd_horizontal: 2.0,
            jerk_psd_vertical: 2.0,
            jerk_psd_floor_horizontal: 3e-4,
            jerk_psd_floor_vertical: 1e-6,
            input_jerk_fraction_horizontal: 0.6,
            input_jerk_fraction_vertical: 1.0,
            input_jerk_corr_s: 0.3,
            ..test_cfg()
        }
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
    fn input_driven_jerk_psd_is_the_floor_at_rest_and_follows_the_commanded_jerk() {
        let cfg = jerk_cfg();
        let m = ProcessModel::new(&cfg);
        let mut u = InputState::default();
        assert_eq!(m.jerk_psd(&u), [3e-4, 3e-4, 1e-6]);
        // A steady commanded jerk of 0.5 m/s³ east, 0.1 north, 0.2 up, for 3 s (10 τ).
        let dt = 0.01;
        for _ in 0..300 {
            m.average_jerk(&mut u, [0.5 * dt, 0.1 * dt, 0.2 * dt], dt);
        }
        let want = [0.25, 0.01, 0.04];
        for (k, w) in want.iter().enumerate() {
            assert!((u.jerk2_mean[k] - w).abs() < 1e-4 * w, "{k}: {:?}", u.jerk2_mean);
        }
        let q = m.jerk_psd(&u);
        // floor + 2 ε² τ j̄²
        let expect = [3e-4 + 0.216 * 0.25, 3e-4 + 0.216 * 0.01, 1e-6 + 0.6 * 0.04];
        for k in 0..3 {
            assert!((q[k] - expect[k]).abs() < 1e-4 * expect[k], "{q:?} {expect:?}");
        }
        // Bounded by jerk_psd_*.
        for _ in 0..300 {
            m.average_jerk(&mut u, [10.0 * dt, 0.0, 10.0 * dt], dt);
        }
        let q = m.jerk_psd(&u);
        assert_eq!([q[0], q[2]], [2.0, 2.0]);
        // And released over τ once the sticks hold still: e^-10 of the peak after 3 s.
        let peak = u.jerk2_mean[0];
        for _ in 0..300 {
            m.average_jerk(&mut u, [0.0; 3], dt);
        }
        assert!((u.jerk2_mean[0] / peak - (-10.0f64).exp()).abs() < 1e-9);
        assert_eq!(m.jerk_psd(&InputState::default()), [3e-4, 3e-4, 1e-6]);
        // Off: the constant PSD whatever the input.
        let off = ProcessModel::new(&EkfConfig { input_jerk_noise: false, ..cfg });
        assert_eq!(off.jerk_psd(&u), [2.0, 2.0, 2.0]);
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
    fn the_commanded_jerk_average_does_not_depend_on_how_the_step_is_split() {
        let m = ProcessModel::new(&jerk_cfg());
        let (mut a, mut b) = (InputState::default(), InputState::default());
        a.jerk2_mean = [0.3, 0.0, 1.0];
        b.jerk2_mean = a.jerk2_mean;
        let j = [0.7, -0.2, 1.5];
        m.average_jerk(&mut a, j.map(|v| v * 0.03), 0.03);
        for dt in [0.004, 0.011, 0.015] {
            m.average_jerk(&mut b, j.map(|v| v * dt), dt);
        }
        for k in 0..3 {
            assert!((a.jerk2_mean[k] - b.jerk2_mean[k]).abs() < 1e-12, "{a:?} {b:?}");
        }
        // dt <= 0 changes nothing.
        let before = b;
        m.average_jerk(&mut b, [1.0; 3], 0.0);
        assert_eq!(b, before);
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact: the floor and the bound are returned as they are
    fn a_stick_step_raises_the_acceleration_uncertainty_and_rest_does_not() {
        let cfg = jerk_cfg();
        let m = ProcessModel::new(&cfg);
        let p0 = StateCov::<PAPER_N>::identity() * 1e-4;
        let mut rest = FilterState::new(0.0, StateVec::zeros(), p0);
        let mut step = rest.clone();
        // Elevate (pitch: world x at zero yaw) and collective.
        step.input.sticks = [0.0, 0.3, 0.2];
        for _ in 0..20 {
            predict(&mut rest, &m, 0.01);
            predict(&mut step, &m, 0.01);
        }
        for k in [0, 2] {
            let (r, s) =
                (rest.p[(idx::ACC + k, idx::ACC + k)], step.p[(idx::ACC + k, idx::ACC + k)]);
            assert!(s > r + 1e-3, "axis {k}: {s} vs {r}");
        }
        assert!(step.input.jerk2_mean[0] > 1.0 && rest.input.jerk2_mean == [0.0; 3]);
    }

    #[test]
    fn jerk_floor_above_the_bound_is_rejected() {
        let cfg = EkfConfig { jerk_psd_floor_vertical: 3.0, ..jerk_cfg() };
        assert!(cfg.validate("ekf").is_err());
        let cfg = EkfConfig { input_jerk_corr_s: 0.0, ..jerk_cfg() };
        assert!(cfg.validate("ekf").is_err());
        assert!(jerk_cfg().validate("ekf").is_ok());
    }

    fn random_cov<const N: usize>(seed: u64) -> StateCov<N> {
        let mut rng = crate::testkit::TestRng::new(seed);
        let a = StateCov::<N>::from_fn(|_, _| 2.0 * rng.uniform() - 1.0);
        a * a.transpose() + StateCov::<N>::identity() * 0.1
    }

    fn structured_predict_matches<const N: usize>() {
        let cfg = test_cfg();
        let m = ProcessModel::new(&cfg);
        let p0 = random_cov::<N>(3);
        let x0 = StateVec::<N>::from_fn(|i, _| 0.1 * i as f64);
        let mut s = FilterState::new(1.0, x0, p0);
        let dt = 0.013;
        predict(&mut s, &m, dt);
        let f = m.transition::<N>(dt);
        let p_dense = f * p0 * f.transpose() + m.noise::<N>(dt);
        let x_dense = f * x0;
        assert!((s.p - p_dense).norm() < 1e-12 * p_dense.norm(), "N {N}");
        assert!((s.x - x_dense).norm() < 1e-12, "N {N}");
        assert!((s.time_s - 1.013).abs() < 1e-15);
    }

    #[test]
    fn structured_predict_matches_dense() {
        structured_predict_matches::<PAPER_N>();
        structured_predict_matches::<BIAS_N>();
    }

    /// The bias is Gauss-Markov: over a long prediction its variance tends to the configured
    /// stationary one, and the helicopter-to-platform covariance gets none of it.
    #[test]
    fn bias_states_are_gauss_markov() {
        let cfg = test_cfg();
        let m = ProcessModel::new(&cfg);
        let mut s = FilterState::new(0.0, StateVec::<BIAS_N>::zeros(), StateCov::identity() * 1e-4);
        s.x[idx::BIAS] = 1.0;
        // 20 correlation times in 1 s steps.
        for _ in 0..(20.0 * cfg.gps_bias_tau_s) as usize {
            predict(&mut s, &m, 1.0);
        }
        let want = cfg.gps_bias_sigma_horizontal_m.powi(2);
        assert!((s.p[(idx::BIAS, idx::BIAS)] - want).abs() < 1e-6 * want);
        let wz = cfg.gps_bias_sigma_vertical_m.powi(2);
        assert!((s.p[(idx::BIAS + 2, idx::BIAS + 2)] - wz).abs() < 1e-6 * wz);
        assert!(s.x[idx::BIAS].abs() < 1e-6, "the bias decays to zero mean");
        // Without the frame walk, helicopter and platform positions are not correlated by it.
        assert!(s.p[(idx::POS, idx::PLAT)].abs() < 1e-12);
        assert!(covariance_ok(&s.p));
    }

    fn joseph_update_matches<const N: usize>() {
        let p0 = random_cov::<N>(5);
        let mut h = SMatrix::<f64, 3, N>::zeros();
        h[(0, 6)] = 1.0;
        h[(1, 7)] = 1.0;
        h[(2, 12)] = 0.5;
        h[(2, 16)] = -0.3;
        if has_bias::<N>() {
            h[(0, idx::BIAS)] = 1.0;
            h[(2, idx::BIAS + 2)] = 0.7;
        }
        let r = SMatrix::<f64, 3, 3>::from_diagonal(&Vector3::new(0.2, 0.3, 0.1));
        let y = Vector3::new(0.1, -0.2, 0.05);
        let inn = Innovation { y, h, r };
        let mut s = FilterState::new(0.0, StateVec::<N>::zeros(), p0);
        let (sm, _) = innovation_stats(&s, &inn, "t").unwrap();
        joseph_update(&mut s, &inn, &sm, "t").unwrap();
        let k = p0 * h.transpose() * sm.try_inverse().unwrap();
        let ikh = StateCov::<N>::identity() - k * h;
        let p_ref = ikh * p0 * ikh.transpose() + k * r * k.transpose();
        assert!((s.p - p_ref).norm() < 1e-10 * p_ref.norm(), "N {N}");
        assert!((s.x - k * y).norm() < 1e-12, "N {N}");
        assert!(covariance_ok(&s.p));
    }

    #[test]
    fn joseph_update_matches_textbook() {
        joseph_update_matches::<PAPER_N>();
        joseph_update_matches::<BIAS_N>();
    }

    #[test]
    fn bias_config_is_validated() {
        let mut cfg = test_cfg();
        cfg.gps_bias_tau_s = 0.0;
        let e = cfg.validate("ekf").unwrap_err().to_string();
        assert!(e.contains("ekf.gps_bias_tau_s"), "{e}");
        let mut cfg = test_cfg();
        cfg.gps_bias_sigma_horizontal_m = -1.0;
        let e = cfg.validate("ekf").unwrap_err().to_string();
        assert!(e.contains("gps_bias_sigma_horizontal_m"), "{e}");
    }

    #[test]
    fn chi2_quantiles_match_tables() {
        // Standard table values.
        for (k, p, q) in [
            (1, 0.95, 3.841),
            (3, 0.95, 7.815),
            (3, 0.999, 16.266),
            (6, 0.999, 22.458),
            (2, 0.99, 9.210),
            (60, 0.975, 83.298),
            (60, 0.025, 40.482),
        ] {
            let got = chi2_quantile(k, p);
            assert!((got - q).abs() < 2e-3, "k {k} p {p}: {got} vs {q}");
        }
    }
}
