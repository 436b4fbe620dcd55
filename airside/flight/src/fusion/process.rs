//! The process model: constant acceleration (white jerk) for the translation, constant Euler rate
//! (white angular acceleration) for the attitude, the platform as a slow random walk, the
//! commanded sticks as a known input, and the prediction (`F` applied as row and column
//! operations). Linear, so the prediction is exact. In the moving-platform filter (`MOTION_N`,
//! `[ekf] platform_motion = "moving"`) the platform is a constant-acceleration point driven by
//! white jerk, with a constant heading rate driven by white heading acceleration, the same
//! models as the helicopter's translation and attitude; its small walk stays on top; and the
//! broadcast's offset from the GPS frame is a first-order Gauss-Markov state per axis.
//!
//! Frames: world ENU, metres, radians.

use super::ekf_config::EkfConfig;
use super::state::*;
use super::update::symmetrise;
use crate::frames::wrap_pi;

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
    /// The moving platform's white-jerk PSD per world axis and white heading-acceleration PSD
    /// (used only by the `MOTION_N` filter).
    plat_jerk_psd: [f64; 3],
    plat_yaw_accel_psd: f64,
    /// The broadcast offset's stationary variance per axis and correlation time (`MOTION_N`).
    offset_var: [f64; 3],
    offset_tau_s: f64,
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
            plat_jerk_psd: [
                cfg.platform_jerk_psd_horizontal,
                cfg.platform_jerk_psd_horizontal,
                cfg.platform_jerk_psd_vertical,
            ],
            plat_yaw_accel_psd: cfg.platform_yaw_accel_psd,
            offset_var: [0, 1, 2].map(|k| cfg.broadcast_offset_sigma(k).powi(2)),
            offset_tau_s: cfg.broadcast_offset_tau_s,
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

    /// The Gauss-Markov broadcast offset's decay over `dt`.
    fn offset_decay(&self, dt: f64) -> f64 {
        (-dt / self.offset_tau_s).exp()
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
        if has_motion::<N>() {
            for k in 0..3 {
                f[(idx::PLAT + k, idx::PLAT_VEL + k)] = dt;
                f[(idx::PLAT + k, idx::PLAT_ACC + k)] = 0.5 * dt * dt;
                f[(idx::PLAT_VEL + k, idx::PLAT_ACC + k)] = dt;
            }
            f[(idx::PLAT_YAW, idx::PLAT_YAW_RATE)] = dt;
            let d = self.offset_decay(dt);
            for k in 0..3 {
                f[(idx::BCAST_OFFSET + k, idx::BCAST_OFFSET + k)] = d;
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
        if has_motion::<N>() {
            for k in 0..3 {
                let (v, a) = (x[idx::PLAT_VEL + k], x[idx::PLAT_ACC + k]);
                x[idx::PLAT + k] += dt * v + 0.5 * dt * dt * a;
                x[idx::PLAT_VEL + k] += dt * a;
            }
            x[idx::PLAT_YAW] = wrap_pi(x[idx::PLAT_YAW] + dt * x[idx::PLAT_YAW_RATE]);
            let d = self.offset_decay(dt);
            for k in 0..3 {
                x[idx::BCAST_OFFSET + k] *= d;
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
        if has_motion::<N>() {
            for k in 0..3 {
                let (cp, cv, ca) = (idx::PLAT + k, idx::PLAT_VEL + k, idx::PLAT_ACC + k);
                for r in 0..N {
                    let a = m[(r, ca)];
                    let v = m[(r, cv)];
                    m[(r, cp)] += dt * v + h * a;
                    m[(r, cv)] = v + dt * a;
                }
            }
            for r in 0..N {
                let w = m[(r, idx::PLAT_YAW_RATE)];
                m[(r, idx::PLAT_YAW)] += dt * w;
            }
            let d = self.offset_decay(dt);
            for k in 0..3 {
                m.column_mut(idx::BCAST_OFFSET + k).scale_mut(d);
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
        if has_motion::<N>() {
            for (k, q) in self.plat_jerk_psd.into_iter().enumerate() {
                let ix = [idx::PLAT_ACC + k, idx::PLAT_VEL + k, idx::PLAT + k];
                add_white_jerk_at(p, ix, q, dt);
            }
            let q = self.plat_yaw_accel_psd;
            let (w, e) = (idx::PLAT_YAW_RATE, idx::PLAT_YAW);
            p[(w, w)] += q * dt;
            p[(w, e)] += q * dt2 / 2.0;
            p[(e, w)] += q * dt2 / 2.0;
            p[(e, e)] += q * dt3 / 3.0;
            let d2 = self.offset_decay(dt).powi(2);
            for (k, var) in self.offset_var.iter().enumerate() {
                p[(idx::BCAST_OFFSET + k, idx::BCAST_OFFSET + k)] += var * (1.0 - d2);
            }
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
    add_white_jerk_at(p, [idx::ACC + axis, idx::VEL + axis, idx::POS + axis], q, dt);
}

/// The moving platform's horizontal manoeuvre: white jerk of PSD `q` over `dt` on each horizontal
/// axis of its acceleration, velocity and position. Never the vertical: a road vehicle does not
/// climb or sink, and an opened vertical motion took the helicopter's own height error as a deck
/// sinking at m/s.
pub fn add_platform_manoeuvre<const N: usize>(p: &mut StateCov<N>, q: f64, dt: f64) {
    for axis in 0..2 {
        add_white_jerk_at(p, [idx::PLAT_ACC + axis, idx::PLAT_VEL + axis, idx::PLAT + axis], q, dt);
    }
}

/// The covariance white jerk of PSD `q` adds over `dt` to the `[acceleration, velocity,
/// position]` states at `ix` (one axis of the helicopter or of the moving platform).
pub fn add_white_jerk_at<const N: usize>(p: &mut StateCov<N>, ix: [usize; 3], q: f64, dt: f64) {
    let (dt2, dt3) = (dt * dt, dt * dt * dt);
    let (dt4, dt5) = (dt3 * dt, dt3 * dt2);
    let blk = [
        [dt, dt2 / 2.0, dt3 / 6.0],
        [dt2 / 2.0, dt3 / 3.0, dt4 / 8.0],
        [dt3 / 6.0, dt4 / 8.0, dt5 / 20.0],
    ];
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
