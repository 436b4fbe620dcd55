//! The ship the platform rides on (`[ship]`): a ship under way in a seaway, whose helideck (the
//! board) moves in six degrees of freedom. The sea is a wave spectrum (JONSWAP or
//! Pierson-Moskowitz, from a sea state 2-5 or its significant height and peak period directly)
//! cut into `components` wave trains with random phases, jittered frequencies and directions
//! spread about the mean, all drawn once from the ship's own random stream; the ship answers each
//! train at its encounter frequency through a second-order response per degree of freedom. The
//! deck's motion is then a pure function of time: the same seed gives the same sea, and the ship
//! never reacts to the helicopter.
//!
//! Frames: world ENU, metres (the mean sea surface is z = 0, the "ground" of the world). Ship
//! axes: x forward along the ship's (mean) heading, y to port (left), z up, origin at the centre
//! of motion on the mean waterline. The deck frame is the platform frame: origin at the board's
//! centre on its top, the world rotated by heading (the ship's plus its yaw), pitch (positive bow
//! down) and roll (positive port side up, i.e. a roll to starboard), ZYX as the body's. Wave
//! directions are the way the waves travel, measured in ship axes from x towards y: 0 following
//! seas, 180 head seas, 90 waves running to port (coming from starboard).
//!
//! # The model
//!
//! - Spectrum: JONSWAP `S(w) ~ w^-5 exp(-5/4 (wp/w)^4) gamma^r` (gamma 3.3, the JONSWAP mean;
//!   1 is Pierson-Moskowitz), sampled in `components` equal bins over 0.6-3 `wp` at one random
//!   frequency inside each bin (no common period: the record never repeats), each train's
//!   amplitude `sqrt(2 S dw)`, all scaled so the surface's variance is exactly `Hs^2 / 16`.
//!   Directions are drawn from a `cos^n` spreading about the mean (n = 2: a short-crested wind
//!   sea, ITTC), so a ship in head seas still rolls a little.
//! - Sea states (`sea_state`): Hs the middle of the WMO code 3700 range (2: 0.1-0.5 m, 3:
//!   0.5-1.25, 4: 1.25-2.5, 5: 2.5-4), Tp the most probable modal period of the open-ocean North
//!   Atlantic table (Lee & Bales 1984, as in NATO STANAG 4194): 2: 0.3 m / 7.5 s, 3: 0.88 m /
//!   7.5 s, 4: 1.88 m / 8.8 s, 5: 3.25 m / 9.7 s.
//! - Encounter: a train of frequency `w` and wavenumber `k = w^2 / g` (deep water) travelling at
//!   `mu` to a ship at speed `U` is met at `we = w - k U cos(mu)` (negative: overtaken by it in
//!   following seas, which the signed response below handles).
//! - Excitation: the hull (a box of `length_m` x `beam_m` x `draught_m`) averages the wave: the
//!   effective elevation for heave is `a sinc(qL) sinc(qB)`, the effective slopes for pitch and
//!   roll the moment averages `k a cos(mu) f(qL) sinc(qB)` and `k a sin(mu) f(qB) sinc(qL)` with
//!   `qL = k L cos(mu) / 2`, `qB = k B sin(mu) / 2`, `f(q) = 3 (sin q - q cos q) / q^3` (the
//!   closed forms of a box-shaped waterplane, in the spirit of Jensen, Mansour & Olsen 2004), all
//!   times `exp(-k T / 2)` for the pressure's decay over the draught. Surge and sway follow the
//!   water's hull-averaged horizontal orbital motion, yaw the turn of its lateral motion along
//!   the hull: none has a restoring force, so they take no resonance (their sizes are small, as
//!   a ship's are).
//! - Response: heave, roll and pitch each a second-order system with static gain 1 (a ship in
//!   very long waves rides them) at its natural period and damping ratio, evaluated at the signed
//!   encounter frequency. The defaults are a frigate-size ship (120 m x 15 m x 4.5 m, helideck
//!   40 m aft, 6 m above the waterline): roll period 10 s and damping 0.07 (a frigate with bilge
//!   keels: 8-14 s, 0.05-0.1), heave and pitch 5.5 s, damping 0.3 (heavily damped by radiation).
//!
//! The deck's heave at the helideck is the ship's heave plus the pitch on its lever arm (aft:
//! pitch bow down lifts it) plus the roll on its height; `README.md` has the measured amplitudes
//! and periods per sea state (`sim/ship/tests.rs` measures them).

use std::f64::consts::{PI, TAU};

use nalgebra::{Rotation3, Vector2, Vector3};
use rand::Rng;
use serde::Deserialize;

use flight::config::{ConfigError, check};

use super::surface::PlatformTruth;
use crate::rng::SimRng;

const GRAVITY_MPS2: f64 = 9.81;

/// The wave spectrum is sampled from this fraction of the peak frequency ...
const SPECTRUM_LOW: f64 = 0.6;
/// ... to this multiple of it (above, less than 2 % of a Pierson-Moskowitz sea's energy).
const SPECTRUM_HIGH: f64 = 3.0;

/// Sea states 2 to 5: (significant wave height m, modal period s), see the module doc.
const SEA_STATES: [(u8, f64, f64); 4] =
    [(2, 0.3, 7.5), (3, 0.88, 7.5), (4, 1.88, 8.8), (5, 3.25, 9.7)];

/// `[ship]`: the platform on a ship's helideck in a seaway. Off by default; exclusive with
/// `[truck]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShipConfig {
    pub enabled: bool,
    /// The board's centre at time zero (as if the sea were calm), world x/y.
    pub start_m: [f64; 2],
    /// The ship's course, from world x towards world y; it steers a straight course at
    /// `speed_mps`.
    pub heading_deg: f64,
    pub speed_mps: f64,
    /// The board's centre from the ship's centre of motion in ship axes: forward (negative: aft)
    /// and to port.
    pub deck_lever_arm_m: [f64; 2],
    /// The board's top above the mean waterline.
    pub deck_height_m: f64,
    /// The hull the waves are averaged over.
    pub length_m: f64,
    pub beam_m: f64,
    pub draught_m: f64,
    pub waves: WavesConfig,
    pub response: ResponseConfig,
    pub airwake: super::airwake::AirwakeConfig,
    pub lock: LockConfig,
}

/// `[ship.waves]`: the sea.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WavesConfig {
    pub spectrum: SpectrumKind,
    /// JONSWAP's peak enhancement (3.3: the JONSWAP mean).
    pub jonswap_gamma: f64,
    /// 2 to 5 (the WMO code): the significant height and peak period of the module doc's table.
    pub sea_state: u8,
    /// Instead of the sea state's (0: the sea state's).
    pub significant_height_m: f64,
    pub peak_period_s: f64,
    /// The way the waves travel relative to the ship's heading (ship axes, towards port
    /// positive): 0 following seas, 180 head seas.
    pub heading_deg: f64,
    /// Exponent n of the `cos^n` directional spreading (2: a short-crested wind sea; large:
    /// long-crested).
    pub spreading: f64,
    /// Wave trains the spectrum is cut into.
    pub components: usize,
}

/// The `[ship.waves] spectrum` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpectrumKind {
    Jonswap,
    PiersonMoskowitz,
}

/// `[ship.response]`: heave, roll and pitch as second-order systems.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResponseConfig {
    pub heave_period_s: f64,
    pub heave_damping: f64,
    pub roll_period_s: f64,
    pub roll_damping: f64,
    pub pitch_period_s: f64,
    pub pitch_damping: f64,
}

/// `[ship.lock]`: the deck lock (a harpoon and grid). It engages when the skids first touch the
/// board within all three limits and then holds the helicopter down onto the deck; a touchdown
/// outside them is a hard (vertical speed) or failed (sideways speed, deck tilt) landing.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockConfig {
    pub enabled: bool,
    /// Speed onto the deck along its normal, relative to the deck.
    pub max_vertical_mps: f64,
    /// Speed over the deck in its plane (sideways or fore and aft), relative to the deck.
    pub max_sideways_mps: f64,
    /// The deck's tilt from level.
    pub max_tilt_deg: f64,
    /// Once engaged, the force that holds the helicopter down along the deck's normal, in
    /// multiples of its weight.
    pub hold_down_over_weight: f64,
}

impl ShipConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::all_finite(s, "start_m", &self.start_m)?;
        check::finite(s, "heading_deg", self.heading_deg)?;
        check::in_range(s, "speed_mps", self.speed_mps, 0.0, 15.0)?;
        check::all_finite(s, "deck_lever_arm_m", &self.deck_lever_arm_m)?;
        check::in_range(s, "deck_height_m", self.deck_height_m, 1.0, 30.0)?;
        check::in_range(s, "length_m", self.length_m, 10.0, 400.0)?;
        check::in_range(s, "beam_m", self.beam_m, 2.0, 80.0)?;
        check::in_range(s, "draught_m", self.draught_m, 0.5, 25.0)?;
        let [x, y] = self.deck_lever_arm_m;
        check::rule(
            x.abs() <= 0.5 * self.length_m && y.abs() <= 0.5 * self.beam_m,
            s,
            "deck_lever_arm_m",
            self.deck_lever_arm_m,
            "the deck must lie within the hull's length and beam",
        )?;
        self.waves.validate(&format!("{s}.waves"))?;
        self.response.validate(&format!("{s}.response"))?;
        self.airwake.validate(&format!("{s}.airwake"))?;
        self.lock.validate(&format!("{s}.lock"))
    }
}

impl WavesConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "jonswap_gamma", self.jonswap_gamma, 1.0, 10.0)?;
        check::rule(
            (2..=5).contains(&self.sea_state),
            s,
            "sea_state",
            self.sea_state,
            "a sea state from 2 to 5",
        )?;
        check::rule(
            self.significant_height_m == 0.0 || (0.05..=8.0).contains(&self.significant_height_m),
            s,
            "significant_height_m",
            self.significant_height_m,
            "0 (the sea state's) or from 0.05 to 8 m",
        )?;
        check::rule(
            self.peak_period_s == 0.0 || (3.0..=20.0).contains(&self.peak_period_s),
            s,
            "peak_period_s",
            self.peak_period_s,
            "0 (the sea state's) or from 3 to 20 s",
        )?;
        check::finite(s, "heading_deg", self.heading_deg)?;
        check::in_range(s, "spreading", self.spreading, 1.0, 100.0)?;
        check::rule(
            (10..=1000).contains(&self.components),
            s,
            "components",
            self.components,
            "from 10 to 1000 wave trains",
        )
    }

    /// The significant wave height and peak period flown: the explicit ones, else the sea
    /// state's.
    pub fn hs_tp(&self) -> (f64, f64) {
        let (_, hs, tp) = SEA_STATES
            .iter()
            .copied()
            .find(|(ss, _, _)| *ss == self.sea_state)
            .unwrap_or(SEA_STATES[2]);
        let hs = if self.significant_height_m > 0.0 { self.significant_height_m } else { hs };
        let tp = if self.peak_period_s > 0.0 { self.peak_period_s } else { tp };
        (hs, tp)
    }
}

/// The significant wave height and modal period of a sea state from 2 to 5 (the module doc's
/// table), `None` for another.
pub fn sea_state_figures(sea_state: u8) -> Option<(f64, f64)> {
    SEA_STATES.iter().find(|(ss, _, _)| *ss == sea_state).map(|&(_, hs, tp)| (hs, tp))
}

impl ResponseConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "heave_period_s", self.heave_period_s, 2.0, 30.0)?;
        check::in_range(s, "heave_damping", self.heave_damping, 0.01, 2.0)?;
        check::in_range(s, "roll_period_s", self.roll_period_s, 2.0, 30.0)?;
        check::in_range(s, "roll_damping", self.roll_damping, 0.01, 2.0)?;
        check::in_range(s, "pitch_period_s", self.pitch_period_s, 2.0, 30.0)?;
        check::in_range(s, "pitch_damping", self.pitch_damping, 0.01, 2.0)
    }
}

impl LockConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "max_vertical_mps", self.max_vertical_mps, 0.05, 5.0)?;
        check::in_range(s, "max_sideways_mps", self.max_sideways_mps, 0.05, 5.0)?;
        check::in_range(s, "max_tilt_deg", self.max_tilt_deg, 0.5, 30.0)?;
        check::in_range(s, "hold_down_over_weight", self.hold_down_over_weight, 0.0, 10.0)
    }
}

/// The degrees of freedom, in the order of [`ShipMotion`]'s arrays.
pub const SURGE: usize = 0;
pub const SWAY: usize = 1;
pub const HEAVE: usize = 2;
pub const ROLL: usize = 3;
pub const PITCH: usize = 4;
pub const YAW: usize = 5;

/// The ship's motion about its mean course at one instant: surge, sway, heave (metres, ship
/// axes, heave up), roll, pitch, yaw (radians), their rates and accelerations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipMotion {
    pub pos: [f64; 6],
    pub vel: [f64; 6],
    pub acc: [f64; 6],
}

/// One wave train as the ship meets it: encounter frequency (signed), phase, and per degree of
/// freedom the response's cosine and sine coefficients.
#[derive(Debug, Clone, Copy)]
struct Train {
    omega_e: f64,
    phase: f64,
    /// The sea surface's amplitude at the centre of motion (its cosine coefficient).
    amp_m: f64,
    coef: [[f64; 2]; 6],
}

/// The ship: its course, its deck, and the sea it meets, ready to evaluate at any time.
#[derive(Debug, Clone)]
pub struct Ship {
    origin0_xy: Vector2<f64>,
    heading_rad: f64,
    speed_mps: f64,
    /// The board's centre in ship axes from the centre of motion.
    lever_m: Vector3<f64>,
    trains: Vec<Train>,
    hs_m: f64,
    tp_s: f64,
}

/// `sin(q) / q`, 1 at 0.
fn sinc(q: f64) -> f64 {
    if q.abs() < 1e-4 { 1.0 - q * q / 6.0 } else { q.sin() / q }
}

/// The moment average of a sinusoid over a length: `3 (sin q - q cos q) / q^3`, 1 at 0.
fn moment_avg(q: f64) -> f64 {
    if q.abs() < 1e-2 { 1.0 - q * q / 10.0 } else { 3.0 * (q.sin() - q * q.cos()) / (q * q * q) }
}

/// A second-order system's response (complex: re, im) with static gain 1 at the signed
/// frequency `omega` (negative frequencies give the conjugate, as a train met from behind must).
fn second_order(omega: f64, period_s: f64, damping: f64) -> (f64, f64) {
    let r = omega * period_s / TAU;
    let (re, im) = (1.0 - r * r, 2.0 * damping * r);
    let d = re * re + im * im;
    (re / d, -im / d)
}

/// JONSWAP's (or, with gamma 1, Pierson-Moskowitz's) spectral shape at `w`, unnormalised.
fn spectrum_shape(w: f64, wp: f64, gamma: f64) -> f64 {
    let sigma = if w <= wp { 0.07 } else { 0.09 };
    let r = (-(w - wp).powi(2) / (2.0 * sigma * sigma * wp * wp)).exp();
    w.powi(-5) * (-1.25 * (wp / w).powi(4)).exp() * gamma.powf(r)
}

impl Ship {
    /// The ship from its configuration; the sea's trains (frequency, phase, direction) are
    /// drawn from `rng` (the ship's own stream) here and never again.
    pub fn new(cfg: &ShipConfig, rng: &mut SimRng) -> Self {
        let w = &cfg.waves;
        let (hs, tp) = w.hs_tp();
        let wp = TAU / tp;
        let gamma = match w.spectrum {
            SpectrumKind::Jonswap => w.jonswap_gamma,
            SpectrumKind::PiersonMoskowitz => 1.0,
        };
        let n = w.components;
        let (lo, hi) = (SPECTRUM_LOW * wp, SPECTRUM_HIGH * wp);
        let dw = (hi - lo) / n as f64;
        let mean_dir = w.heading_deg.to_radians();
        // Frequency, phase and direction of each train; amplitudes scaled after.
        let mut raw: Vec<(f64, f64, f64, f64)> = Vec::with_capacity(n);
        for i in 0..n {
            let u: f64 = rng.random();
            let omega = lo + (i as f64 + u) * dw;
            let phase = rng.random_range(0.0..TAU);
            let dir = mean_dir + spread_draw(rng, w.spreading);
            raw.push((omega, phase, dir, (2.0 * spectrum_shape(omega, wp, gamma) * dw).sqrt()));
        }
        // The surface's variance is exactly Hs^2 / 16 (sum of a^2 / 2).
        let var: f64 = raw.iter().map(|r| 0.5 * r.3 * r.3).sum();
        let scale = if var > 0.0 { 0.25 * hs / var.sqrt() } else { 0.0 };
        let r = &cfg.response;
        let (len, beam, draught) = (cfg.length_m, cfg.beam_m, cfg.draught_m);
        let trains = raw
            .into_iter()
            .map(|(omega, phase, mu, a0)| {
                let a = a0 * scale;
                let k = omega * omega / GRAVITY_MPS2;
                let (smu, cmu) = mu.sin_cos();
                let omega_e = omega - k * cfg.speed_mps * cmu;
                let (q_l, q_b) = (0.5 * k * len * cmu, 0.5 * k * beam * smu);
                let smith = (-0.5 * k * draught).exp();
                // Excitations as complex amplitudes E (the motion is Re(E e^{i theta})): the
                // surface at the centre is a cos(theta), its slope along x is a k cos(mu)
                // sin(theta), i.e. Re(-i a k cos(mu) e^{i theta}).
                let heave_e = (a * sinc(q_l) * sinc(q_b) * smith, 0.0);
                // Bow down is positive pitch: a surface rising ahead (positive slope) pitches
                // the bow up.
                let pitch_e = (0.0, a * k * cmu * moment_avg(q_l) * sinc(q_b) * smith);
                // Port side up is positive roll: a surface rising to port rolls it so.
                let roll_e = (0.0, -a * k * smu * moment_avg(q_b) * sinc(q_l) * smith);
                // The water's horizontal orbital displacement along the wave's travel is
                // a sin(theta) at the surface: Re(-i a e^{i theta}).
                let orbital = a * sinc(q_l) * sinc(q_b) * smith;
                let surge_e = (0.0, -orbital * cmu);
                let sway_e = (0.0, -orbital * smu);
                // The turn of the lateral displacement along the hull: its x-derivative moment
                // averaged, -a sin(mu) k cos(mu) f(qL) cos(theta).
                let yaw_e = (-a * smu * k * cmu * moment_avg(q_l) * sinc(q_b) * smith, 0.0);
                let mul =
                    |e: (f64, f64), h: (f64, f64)| (e.0 * h.0 - e.1 * h.1, e.0 * h.1 + e.1 * h.0);
                let heave = mul(heave_e, second_order(omega_e, r.heave_period_s, r.heave_damping));
                let roll = mul(roll_e, second_order(omega_e, r.roll_period_s, r.roll_damping));
                let pitch = mul(pitch_e, second_order(omega_e, r.pitch_period_s, r.pitch_damping));
                // Re(R e^{i theta}) = Re(R) cos(theta) - Im(R) sin(theta).
                let c = |z: (f64, f64)| [z.0, -z.1];
                let mut coef = [[0.0; 2]; 6];
                coef[SURGE] = c(surge_e);
                coef[SWAY] = c(sway_e);
                coef[HEAVE] = c(heave);
                coef[ROLL] = c(roll);
                coef[PITCH] = c(pitch);
                coef[YAW] = c(yaw_e);
                Train { omega_e, phase, amp_m: a, coef }
            })
            .collect();
        let heading_rad = cfg.heading_deg.to_radians();
        let [lx, ly] = cfg.deck_lever_arm_m;
        let lever_m = Vector3::new(lx, ly, cfg.deck_height_m);
        let origin0_xy = Vector2::from(cfg.start_m)
            - crate::frames::rot_z(heading_rad).transform_vector(&lever_m).xy();
        Self {
            origin0_xy,
            heading_rad,
            speed_mps: cfg.speed_mps,
            lever_m,
            trains,
            hs_m: hs,
            tp_s: tp,
        }
    }

    /// The significant wave height and peak period of the sea.
    pub fn sea(&self) -> (f64, f64) {
        (self.hs_m, self.tp_s)
    }

    /// The ship's mean velocity (its course and speed), world frame.
    pub fn course_velocity_mps(&self) -> Vector3<f64> {
        let (s, c) = self.heading_rad.sin_cos();
        Vector3::new(c, s, 0.0) * self.speed_mps
    }

    /// The sea surface's height at the ship's centre of motion (as it moves) at `t_s`.
    pub fn sea_surface_m(&self, t_s: f64) -> f64 {
        self.trains.iter().map(|w| w.amp_m * (w.omega_e * t_s + w.phase).cos()).sum()
    }

    /// The ship's motion about its mean course at `t_s`.
    pub fn motion_at(&self, t_s: f64) -> ShipMotion {
        let mut m = ShipMotion { pos: [0.0; 6], vel: [0.0; 6], acc: [0.0; 6] };
        for w in &self.trains {
            let (s, c) = (w.omega_e * t_s + w.phase).sin_cos();
            let we = w.omega_e;
            for d in 0..6 {
                let [cc, ss] = w.coef[d];
                let x = cc * c + ss * s;
                m.pos[d] += x;
                m.vel[d] += we * (ss * c - cc * s);
                m.acc[d] -= we * we * x;
            }
        }
        m
    }

    /// The deck as it truly is at `t_s`, carrying a board of `size_m`.
    pub fn platform_at(&self, t_s: f64, size_m: Vector2<f64>) -> PlatformTruth {
        let m = self.motion_at(t_s);
        let (sh, ch) = self.heading_rad.sin_cos();
        let fwd = Vector3::new(ch, sh, 0.0);
        let left = Vector3::new(-sh, ch, 0.0);
        let origin = Vector3::new(self.origin0_xy.x, self.origin0_xy.y, 0.0)
            + fwd * (self.speed_mps * t_s + m.pos[SURGE])
            + left * m.pos[SWAY]
            + Vector3::z() * m.pos[HEAVE];
        let origin_vel = fwd * (self.speed_mps + m.vel[SURGE])
            + left * m.vel[SWAY]
            + Vector3::z() * m.vel[HEAVE];
        let origin_acc = fwd * m.acc[SURGE] + left * m.acc[SWAY] + Vector3::z() * m.acc[HEAVE];
        let (roll, pitch, yaw) = (m.pos[ROLL], m.pos[PITCH], self.heading_rad + m.pos[YAW]);
        let (dr, dp, dy) = (m.vel[ROLL], m.vel[PITCH], m.vel[YAW]);
        let (ddr, ddp, ddy) = (m.acc[ROLL], m.acc[PITCH], m.acc[YAW]);
        // ZYX: the angular velocity is the yaw rate about world z, the pitch rate about the
        // once-yawed y axis and the roll rate about the yawed-and-pitched x axis.
        let (sy, cy) = yaw.sin_cos();
        let (sp, cp) = pitch.sin_cos();
        let z = Vector3::z();
        let a2 = Vector3::new(-sy, cy, 0.0);
        let a1 = Vector3::new(cy * cp, sy * cp, -sp);
        let rate = z * dy + a2 * dp + a1 * dr;
        // The axes turn: da2/dt = (yaw rate z) x a2, da1/dt = (yaw rate z + pitch rate a2) x a1.
        let ang_acc = z * ddy
            + a2 * ddp
            + z.cross(&a2) * (dy * dp)
            + a1 * ddr
            + (z * dy + a2 * dp).cross(&a1) * dr;
        let world_from_ship = Rotation3::from_euler_angles(roll, pitch, yaw);
        let arm = world_from_ship * self.lever_m;
        PlatformTruth {
            pos_in_world_m: origin + arm,
            heading_rad: yaw,
            size_m,
            roll_rad: roll,
            pitch_rad: pitch,
            vel_in_world_mps: origin_vel + rate.cross(&arm),
            acc_in_world_mps2: origin_acc + ang_acc.cross(&arm) + rate.cross(&rate.cross(&arm)),
            rate_in_world_radps: rate,
        }
    }
}

/// A direction offset drawn from the `cos^n` spreading on (-90, 90) degrees (rejection: the
/// draws are the stream's, so the same seed gives the same directions).
fn spread_draw(rng: &mut SimRng, n: f64) -> f64 {
    loop {
        let d = rng.random_range(-0.5 * PI..0.5 * PI);
        let u: f64 = rng.random();
        if u <= d.cos().powf(n) {
            return d;
        }
    }
}

#[cfg(test)]
mod tests;
