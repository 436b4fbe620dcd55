//! The extended Kalman filter of the paper's equation (1), with latency compensation, and as an
//! option beyond the paper the same filter with explicit GPS-bias states.
//!
//! [`Ekf<N>`](Ekf) is generic over its state dimension with static nalgebra matrices: `N = 19`
//! ([`PaperEkf`], the default), `N = 22` ([`BiasEkf`], `[ekf] gps_bias_states = true`) or
//! `N = 29` ([`MotionEkf`], `[ekf] platform_motion = "moving"`: the platform on a vehicle).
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
//! | 19..22 | platform velocity, world (29-state filter)                 |
//! | 22..25 | platform acceleration, world (29-state filter)             |
//! | 25     | platform heading rate about world z (29-state filter)      |
//! | 26..29 | broadcast offset from the GPS frame, world (29-state)      |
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
//! decay is far below the measurement noise. An attitude reference (`attitude`, the stabiliser's
//! IMU; not in the paper) observes roll and pitch directly when the vehicle has one.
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
//! per source (`gps`, `compass`, `attitude`, `vision`): each keeps *when* to fuse (validity, gate, timeout)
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
//! moves the bias instead (helicopter and platform stay where they are in the world). The compass
//! turns the heading with the platform heading; the attitude reference sets roll and pitch.
//! Vision places the platform anew from the fix; the moving platform's broadcast places it anew
//! from the broadcast (position less the learnt offset, velocity). GPS, compass and attitude
//! resets are events in the replay log, so late measurements replay across them. Placing the platform (and
//! a prior) clears the history instead, so older measurements then count as stale.
//!
//! Moving platform (29 states, [`has_motion`]): the platform is a constant-acceleration point
//! (white jerk, `platform_jerk_psd_*`) with a constant heading rate (white heading acceleration,
//! `platform_yaw_accel_psd`), so `P' = P + dt·P_V + dt²/2·P_A` and the heading turns; the
//! vision model is unchanged (it sees `p − P` at the fix's own time, which the latency
//! compensation predicts with the platform's motion), GPS observes the helicopter's absolute
//! velocity, and the difference is the platform's velocity. The vehicle's broadcast
//! ([`broadcast`](super::broadcast)) measures `P + O` and `P_V`: its receiver's frame is not the
//! helicopter's GPS frame, and `O`, their offset (the two receivers' bias difference), is a
//! first-order Gauss-Markov state per axis (`broadcast_offset_*`). Vision observes `P` in the
//! GPS frame, so with the pattern in view the filter learns `O`, and with it out of view the
//! broadcast keeps the platform where vision last put it instead of pulling it metres into its
//! own frame (which flew a helicopter "1 m above the deck" into the road). The deck's roll and
//! pitch (road vibration) are not states: the vision noise floor covers them. A prior or a
//! platform placed anew opens the motion states again (their means kept, their σ the initial
//! ones).

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::broadcast::PlatformBroadcast;
use super::{
    Diagnostics, Estimator, NavState, PlatformEstimate, SourceCounts, attitude, broadcast, compass,
    gps, vision,
};
use crate::frames::wrap_pi;
use crate::measure::{AttitudeReading, CompassReading, GpsFix, Timestamped, VisionFix};

pub use super::ekf_config::EkfConfig;
pub use super::process::{ProcessModel, add_white_jerk, predict, predict_until};
pub use super::state::{
    BIAS_N, FilterState, FusionError, Innovation, InputState, MOTION_N, PAPER_N, StateCov,
    StateVec, has_bias, has_motion, idx, reset_state, set_block,
};
pub use super::update::{
    chi2_cdf, chi2_quantile, covariance_ok, gated_update, innovation_stats, joseph_update,
};

/// The paper's filter: the platform absorbs the GPS bias.
pub type PaperEkf = Ekf<PAPER_N>;
/// The filter with explicit GPS-bias states.
pub type BiasEkf = Ekf<BIAS_N>;
/// The filter of a platform on a vehicle: its velocity, acceleration and heading rate, and the
/// offset of the vehicle's broadcast.
pub type MotionEkf = Ekf<MOTION_N>;

/// A measurement the filter has fused, kept for replay.
#[derive(Debug, Clone)]
enum Event {
    GpsPos(Vector3<f64>),
    GpsVel(Vector3<f64>),
    Compass(CompassReading),
    Attitude(AttitudeReading),
    Vision(Box<VisionFix>),
    Broadcast(Box<PlatformBroadcast>),
    /// The GPS frame jumped: helicopter and platform positions move together onto this GPS
    /// position, or with the bias states the bias takes the shift (unless the velocity disagreed
    /// too); the shift is taken at the event's own time, so a replay reproduces it.
    ResetToGps {
        fix: GpsFix,
        velocity_too: bool,
    },
    /// The compass disagreed for too long: the heading and the platform heading turn together.
    ResetToCompass(CompassReading),
    /// The attitude reference disagreed for too long: roll and pitch are taken from it.
    ResetToAttitude(AttitudeReading),
    /// New `[roll, elevate, collective]` sticks from this time on.
    Input([f64; 3]),
}

/// Which source a counted decision belongs to.
#[derive(Debug, Clone, Copy)]
enum Source {
    Gps,
    Compass,
    Attitude,
    Vision,
    Broadcast,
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
    gps_gated: GateWatch,
    compass_gated: GateWatch,
    attitude_gated: GateWatch,
    vision_gated: GateWatch,
    broadcast_gated: GateWatch,
    /// Whether the velocity was among the gated-out parts of the current run.
    gps_vel_gated: bool,
    diagnostics: Diagnostics,
}

/// Chi-square thresholds per source, from the configured probabilities.
#[derive(Debug, Clone, Copy)]
pub struct Gates {
    pub gps: f64,
    pub compass: f64,
    pub attitude: f64,
    pub vision: f64,
    pub broadcast: f64,
}

impl<const N: usize> Ekf<N> {
    /// A filter waiting for its first GPS fix (position) and compass reading (heading).
    /// `body_from_camera` is the camera mounting: `p_body = body_from_camera * p_camera`.
    pub fn new(cfg: &EkfConfig, body_from_camera: Isometry3<f64>) -> Self {
        let gates = Gates {
            gps: chi2_quantile(gps::DIM, cfg.gps_gate_probability),
            compass: chi2_quantile(compass::DIM, cfg.compass_gate_probability),
            attitude: chi2_quantile(attitude::DIM, cfg.attitude_gate_probability),
            vision: chi2_quantile(vision::DIM, cfg.vision_gate_probability),
            broadcast: chi2_quantile(broadcast::DIM, cfg.broadcast_gate_probability),
        };
        // Only the three models exist: 19 states (paper), 22 (with the GPS bias) and 29 (with the
        // platform's motion).
        const {
            assert!(N == PAPER_N || N == BIAS_N || N == MOTION_N, "the EKF has 19, 22 or 29 states")
        };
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
        if has_motion::<N>() {
            for k in 0..3 {
                let (v, a) = cfg.init_platform_motion_sigma(k);
                sig(idx::PLAT_VEL + k, 1, v, &mut p);
                sig(idx::PLAT_ACC + k, 1, a, &mut p);
            }
            sig(idx::PLAT_YAW_RATE, 1, cfg.init_platform_yaw_rate_sigma_dps.to_radians(), &mut p);
            for k in 0..3 {
                sig(idx::BCAST_OFFSET + k, 1, cfg.broadcast_offset_sigma(k), &mut p);
            }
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
            gps_gated: GateWatch::default(),
            compass_gated: GateWatch::default(),
            attitude_gated: GateWatch::default(),
            vision_gated: GateWatch::default(),
            broadcast_gated: GateWatch::default(),
            gps_vel_gated: false,
            diagnostics: Diagnostics::default(),
        }
    }

    /// The approximate platform the landing mode is given before the flight: board centre in the
    /// world frame, heading about world z, and how far off the position may be (1σ, metres, in
    /// the world; the 19-state filter adds the GPS bias's σ, since its platform is in the GPS's
    /// frame).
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
        // The paper's filter keeps the platform in the GPS's biased frame: a prior given in the
        // world frame is off there by the bias too, and saying less made the first fixes fail
        // their gate (NIS 35 against 24) when the bias was large, until the pattern was lost.
        let frame_var = |k: usize| {
            if has_bias::<N>() {
                0.0
            } else if k < 2 {
                self.cfg.gps_bias_sigma_horizontal_m.powi(2)
            } else {
                self.cfg.gps_bias_sigma_vertical_m.powi(2)
            }
        };
        let apply = |s: &mut FilterState<N>| {
            for k in 0..4 {
                let i = idx::PLAT + k;
                for j in 0..N {
                    s.p[(i, j)] = 0.0;
                    s.p[(j, i)] = 0.0;
                }
                s.x[i] = if k < 3 { pos_in_world_m[k] } else { wrap_pi(heading_rad) };
                s.p[(i, i)] = if k < 3 { sigma_m * sigma_m + frame_var(k) } else { hs * hs };
            }
        };
        apply(&mut self.state);
        open_platform_motion(&mut self.state, &self.cfg);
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
            Source::Attitude => &mut self.diagnostics.attitude,
            Source::Vision => &mut self.diagnostics.vision,
            Source::Broadcast => &mut self.diagnostics.broadcast,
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
            Event::Attitude(m) => attitude::fuse(s, m, cfg, gates.attitude).map(|_| ()),
            Event::ResetToAttitude(m) => {
                attitude::reset(s, m, cfg);
                Ok(())
            }
            Event::Vision(m) => vision::fuse(s, m, body_from_camera, cfg, gates.vision).map(|_| ()),
            Event::Broadcast(m) => broadcast::fuse(s, m, cfg, gates.broadcast).map(|_| ()),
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
                    reset_state(s, idx::VEL + k, fix.vel_in_world_mps[k], vv);
                    reset_state(s, idx::ACC + k, 0.0, cfg.init_acc_sigma_mps2.powi(2));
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
                reset_state(s, idx::RATE + 2, 0.0, vr);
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
        }
        let Some(since) = self.gps_gated.due(gated, t, self.cfg.gps_reset_after_s) else {
            return rp.and(rv);
        };
        // The GPS has disagreed for too long: either its frame moved (a satellite-set jump) or
        // the filter lost the helicopter's motion. Reset to the GPS: the position moves with the
        // platform (keeping what vision measured), the velocity and acceleration start afresh.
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
            open_platform_motion(&mut self.state, &self.cfg);
            vision::initialise_platform(&mut self.state, fix, &self.body_from_camera, &self.cfg)?;
            self.platform_known = true;
            self.history.clear();
            self.events.clear();
            return Ok(());
        }
        let r = self.insert(t, Event::Vision(Box::new(*fix)), vision::NAME);
        let gated = matches!(r, Err(FusionError::Gate { .. }));
        let Some(since) = self.vision_gated.due(gated, t, self.cfg.vision_reset_after_s) else {
            return r;
        };
        // The pattern has been in view and disagreeing for too long: the platform estimate (a
        // prior given metres off with too small a sigma, or a drift) is wrong. Place it anew from
        // this fix, as if it were unknown.
        open_platform_motion(&mut self.state, &self.cfg);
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
        let gated = matches!(r, Err(FusionError::Gate { .. }));
        let Some(since) = self.compass_gated.due(gated, t, self.cfg.gps_reset_after_s) else {
            return r;
        };
        self.insert(t, Event::ResetToCompass(*m), compass::NAME)?;
        self.diagnostics.last_rejection = Some(format!(
            "compass: heading reset to the compass after {:.1} s gated out",
            t - since
        ));
        Ok(())
    }
}

impl<const N: usize> Ekf<N> {
    fn fuse_attitude_at(&mut self, t: f64, m: &AttitudeReading) -> Result<(), FusionError> {
        attitude::check(m)?;
        if !self.is_ready() {
            return Err(FusionError::NotInitialised(attitude::NAME));
        }
        let r = self.insert(t, Event::Attitude(*m), attitude::NAME);
        let gated = matches!(r, Err(FusionError::Gate { .. }));
        let Some(since) = self.attitude_gated.due(gated, t, self.cfg.gps_reset_after_s) else {
            return r;
        };
        self.insert(t, Event::ResetToAttitude(*m), attitude::NAME)?;
        self.diagnostics.last_rejection = Some(format!(
            "attitude: roll and pitch reset to the reference after {:.1} s gated out",
            t - since
        ));
        Ok(())
    }
}

impl<const N: usize> Ekf<N> {
    fn fuse_broadcast_at(&mut self, t: f64, m: &PlatformBroadcast) -> Result<(), FusionError> {
        broadcast::check(m)?;
        if !has_motion::<N>() {
            return Err(FusionError::Invalid(
                broadcast::NAME,
                "the filter models no platform motion",
            ));
        }
        if !self.is_ready() {
            return Err(FusionError::NotInitialised(broadcast::NAME));
        }
        if !self.platform_known {
            // The first broadcast places the platform as a prior would, its velocity too.
            self.place_platform_from_broadcast(m);
            return Ok(());
        }
        let r = self.insert(t, Event::Broadcast(Box::new(*m)), broadcast::NAME);
        let gated = matches!(r, Err(FusionError::Gate { .. }));
        let Some(since) = self.broadcast_gated.due(gated, t, self.cfg.broadcast_reset_after_s)
        else {
            return r;
        };
        // The vehicle's own receiver has disagreed for too long: the filter's platform has run
        // off (no vision, a manoeuvre the jerk could not follow). Believe the broadcast.
        self.place_platform_from_broadcast(m);
        self.diagnostics.last_rejection =
            Some(format!("broadcast: platform placed anew after {:.1} s gated out", t - since));
        Ok(())
    }

    /// Places the platform from a broadcast as a prior would: its position less the offset
    /// learnt so far (none at first), its velocity, no acceleration, the heading wide until
    /// vision sees the board.
    fn place_platform_from_broadcast(&mut self, m: &PlatformBroadcast) {
        let offset = Vector3::from_fn(|k, _| self.state.x[idx::BCAST_OFFSET + k]);
        let (sigma, heading) = (m.pos_sigma_m.max(), self.state.x[idx::PLAT_YAW]);
        self.set_platform_prior(m.pos_in_world_m - offset, heading, sigma);
        let heading = self.state.x[idx::PLAT_YAW];
        reset_state(&mut self.state, idx::PLAT_YAW, heading, 1.0);
        for k in 0..3 {
            let v = m.vel_in_world_mps[k];
            reset_state(&mut self.state, idx::PLAT_VEL + k, v, m.vel_sigma_mps[k].powi(2));
            let a = self.cfg.init_platform_motion_sigma(k).1;
            reset_state(&mut self.state, idx::PLAT_ACC + k, 0.0, a * a);
        }
    }
}

/// How long a source has been gated out, to reset the filter to it after its reset time.
#[derive(Debug, Clone, Copy, Default)]
struct GateWatch {
    since_s: Option<f64>,
}

impl GateWatch {
    /// Given whether the source's measurement at `t` was gated out: the time it has been gated
    /// out since, once that is `after_s` or longer (the watch then starts over); `None` while it
    /// is not, and whenever a measurement passes (which clears the watch).
    fn due(&mut self, gated: bool, t: f64, after_s: f64) -> Option<f64> {
        if !gated {
            self.since_s = None;
            return None;
        }
        let since = *self.since_s.get_or_insert(t);
        if t - since < after_s {
            return None;
        }
        self.since_s = None;
        Some(since)
    }
}

/// Opens the moving platform's motion states and the broadcast's offset (means kept, the initial
/// σ, no correlations): what a prior or a platform placed anew does to them. Nothing in the still
/// filters.
fn open_platform_motion<const N: usize>(s: &mut FilterState<N>, cfg: &EkfConfig) {
    if !has_motion::<N>() {
        return;
    }
    for k in 0..3 {
        let (v, a) = cfg.init_platform_motion_sigma(k);
        reset_state(s, idx::PLAT_VEL + k, s.x[idx::PLAT_VEL + k], v * v);
        reset_state(s, idx::PLAT_ACC + k, s.x[idx::PLAT_ACC + k], a * a);
    }
    let w = cfg.init_platform_yaw_rate_sigma_dps.to_radians().powi(2);
    reset_state(s, idx::PLAT_YAW_RATE, s.x[idx::PLAT_YAW_RATE], w);
    // The offset was learnt against the platform as it was: open it too, to learn it anew
    // against the platform as now placed.
    for k in 0..3 {
        let o = idx::BCAST_OFFSET + k;
        reset_state(s, o, s.x[o], cfg.broadcast_offset_sigma(k).powi(2));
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

mod estimator;
#[cfg(test)]
mod motion_tests;
#[cfg(test)]
mod tests;
