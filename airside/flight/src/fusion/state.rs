//! The filter's state as a value: the state layout (`idx`), the state and covariance at a time
//! (`FilterState`), the known control input (`InputState`), a linearised measurement
//! (`Innovation`) and why one was not fused (`FusionError`). The core every part of the filter
//! builds on; it imports none of them.
//!
//! Frames: world ENU, metres, radians, as the state table of `ekf` says.

use nalgebra::{Matrix3, SMatrix, SVector};

/// Number of states of the paper's filter (the default).
pub const PAPER_N: usize = 19;
/// Number of states with the explicit GPS bias (`[ekf] gps_bias_states = true`).
pub const BIAS_N: usize = 22;
/// Number of states with the moving platform (`[ekf] platform_motion = "moving"`): the paper's
/// 19, the platform's velocity, acceleration and heading rate, and the offset of the vehicle's
/// broadcast from the helicopter's GPS frame.
pub const MOTION_N: usize = 29;
pub type StateVec<const N: usize = PAPER_N> = SVector<f64, N>;
pub type StateCov<const N: usize = PAPER_N> = SMatrix<f64, N, N>;

/// Whether a filter of dimension `N` carries the GPS-bias states (a constant: the branches on
/// it fold away, the paper's filter pays nothing for the option).
pub const fn has_bias<const N: usize>() -> bool {
    N == BIAS_N
}

/// Whether a filter of dimension `N` carries the platform's motion states (a constant, as
/// [`has_bias`]: the still filters are the code they were).
pub const fn has_motion<const N: usize>() -> bool {
    N == MOTION_N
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
    /// Platform velocity, world axes (only in the moving-platform filter, `MOTION_N`).
    pub const PLAT_VEL: usize = 19;
    /// Platform acceleration, world axes (moving-platform filter).
    pub const PLAT_ACC: usize = 22;
    /// Platform heading rate about world z (moving-platform filter).
    pub const PLAT_YAW_RATE: usize = 25;
    /// The vehicle's broadcast position minus the platform's in the helicopter's GPS frame,
    /// world axes (moving-platform filter): the two receivers' bias difference, slowly drifting.
    pub const BCAST_OFFSET: usize = 26;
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

/// Columns of a Jacobian block: a helper for the measurement modules.
pub fn set_block<const M: usize, const N: usize>(
    h: &mut SMatrix<f64, M, N>,
    row: usize,
    col: usize,
    blk: &Matrix3<f64>,
) {
    h.fixed_view_mut::<3, 3>(row, col).copy_from(blk);
}

/// Sets one state and its variance, clearing its correlations.
pub fn reset_state<const N: usize>(s: &mut FilterState<N>, i: usize, value: f64, var: f64) {
    for j in 0..N {
        s.p[(i, j)] = 0.0;
        s.p[(j, i)] = 0.0;
    }
    s.x[i] = value;
    s.p[(i, i)] = var;
}
