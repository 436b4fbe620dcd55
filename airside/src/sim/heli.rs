//! The helicopter: a 6-DOF rigid body flown through a pilot-support stabiliser.
//!
//! The stabiliser (like the Helicommand) turns cyclic sticks into roll and pitch angles with a
//! first-order response, the yaw stick into a yaw rate, and collective into thrust through the
//! rotor's lag. A rate loop with limited torque drives the rigid body, so contact torques from
//! the skids act on it as they would. Drag acts on the air-relative velocity, in body axes.
//! Frames: world ENU, body FLU; body rates are in body axes.

use std::collections::VecDeque;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::config::{ContactConfig, GroundEffectConfig, HeliConfig};
use super::ship::LockConfig;
use super::surface::{ContactState, DeckLock, PlatformTruth};
use crate::control::Sticks;
use crate::frames::euler_of;

pub const GRAVITY_MPS2: f64 = 9.81;

/// The ground effect's formula is the flight stack's model of it (its take-off feed-forward
/// uses the same).
pub use flight::control::ground_effect::ground_effect_ratio;

/// The helicopter's rigid-body state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeliState {
    /// Centre of mass, world frame.
    pub pos_in_world_m: Vector3<f64>,
    pub vel_in_world_mps: Vector3<f64>,
    pub acc_in_world_mps2: Vector3<f64>,
    pub world_from_body: UnitQuaternion<f64>,
    /// Angular velocity in body axes.
    pub rate_in_body_radps: Vector3<f64>,
}

impl Default for HeliState {
    fn default() -> Self {
        Self {
            pos_in_world_m: Vector3::zeros(),
            vel_in_world_mps: Vector3::zeros(),
            acc_in_world_mps2: Vector3::zeros(),
            world_from_body: UnitQuaternion::identity(),
            rate_in_body_radps: Vector3::zeros(),
        }
    }
}

impl HeliState {
    /// ZYX Euler angle rates `[roll, pitch, yaw]` from the body rates.
    pub fn euler_rates(&self) -> Vector3<f64> {
        let e = euler_of(&self.world_from_body);
        body_rates_to_euler_rates(e.x, e.y) * self.rate_in_body_radps
    }
}

/// Maps body rates (p, q, r) to ZYX Euler rates.
fn body_rates_to_euler_rates(roll: f64, pitch: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let cp = pitch.cos().max(1e-6);
    let tp = pitch.tan();
    Matrix3::new(1.0, sr * tp, cr * tp, 0.0, cr, -sr, 0.0, sr / cp, cr / cp)
}

/// Maps ZYX Euler rates to body rates.
fn euler_rates_to_body_rates(roll: f64, pitch: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    Matrix3::new(1.0, 0.0, -sp, 0.0, cr, sr * cp, 0.0, -sr, cr * cp)
}

#[derive(Debug, Clone)]
pub(super) struct Helicopter {
    mass_kg: f64,
    inertia: Vector3<f64>,
    rotor_radius_m: f64,
    hub_above_com_m: f64,
    max_thrust_n: f64,
    hover_thrust_n: f64,
    rotor_lag_s: f64,
    max_tilt_rad: f64,
    attitude_tau_s: f64,
    rate_tau_s: f64,
    max_torque: Vector3<f64>,
    max_yaw_rate: f64,
    drag_lin: Vector3<f64>,
    drag_quad: Vector3<f64>,
    rot_drag: Vector3<f64>,
    skids: [Vector3<f64>; 4],
    ge: GroundEffectConfig,
    contact_cfg: ContactConfig,
    /// The deck lock of a ship's helideck, if the platform has one, and where (deck frame) it
    /// gripped the helicopter's centre of mass.
    lock_cfg: Option<LockConfig>,
    lock_anchor_in_deck_m: Option<Vector3<f64>>,
    delay: VecDeque<Sticks>,
    delay_steps: usize,
    state: HeliState,
    /// Thrust out of ground effect after rotor lag.
    thrust_oge_n: f64,
    ge_now: f64,
    contact: ContactState,
    /// `None` until the first step has looked at the skids.
    was_airborne: Option<bool>,
}

impl Helicopter {
    pub(super) fn new(
        cfg: &HeliConfig,
        ge: &GroundEffectConfig,
        contact: &ContactConfig,
        lock: Option<&LockConfig>,
        state: HeliState,
        physics_rate_hz: f64,
    ) -> Self {
        let weight = cfg.mass_kg * GRAVITY_MPS2;
        let (l, w, d) = (cfg.skid_half_length_m, cfg.skid_half_width_m, cfg.skid_drop_m);
        let delay_steps = (cfg.actuator_delay_s * physics_rate_hz).round() as usize;
        let mut h = Self {
            mass_kg: cfg.mass_kg,
            inertia: Vector3::from(cfg.inertia_kgm2),
            rotor_radius_m: cfg.rotor_radius_m,
            hub_above_com_m: cfg.rotor_hub_above_com_m,
            max_thrust_n: weight * cfg.max_thrust_over_weight,
            hover_thrust_n: weight,
            rotor_lag_s: cfg.rotor_lag_s,
            max_tilt_rad: cfg.max_tilt_deg.to_radians(),
            attitude_tau_s: cfg.attitude_tau_s,
            rate_tau_s: cfg.rate_tau_s,
            max_torque: Vector3::from(cfg.max_torque_nm),
            max_yaw_rate: cfg.max_yaw_rate_dps.to_radians(),
            drag_lin: Vector3::from(cfg.drag_linear_ns_per_m),
            drag_quad: Vector3::from(cfg.drag_quadratic_ns2_per_m2),
            rot_drag: Vector3::from(cfg.rotational_drag_nms),
            skids: [
                Vector3::new(l, w, -d),
                Vector3::new(l, -w, -d),
                Vector3::new(-l, w, -d),
                Vector3::new(-l, -w, -d),
            ],
            ge: ge.clone(),
            contact_cfg: contact.clone(),
            lock_cfg: lock.cloned(),
            lock_anchor_in_deck_m: None,
            delay: VecDeque::from(vec![Sticks::CENTRED; delay_steps]),
            delay_steps,
            state,
            thrust_oge_n: weight,
            ge_now: 1.0,
            contact: ContactState::default(),
            was_airborne: None,
        };
        h.set_state(state);
        h
    }

    pub(super) fn set_state(&mut self, state: HeliState) {
        self.state = state;
        let lock = if self.lock_cfg.is_some() { DeckLock::Open } else { DeckLock::NotFitted };
        self.contact = ContactState { lock, ..ContactState::default() };
        self.lock_anchor_in_deck_m = None;
        self.was_airborne = None;
    }

    pub(super) fn state(&self) -> &HeliState {
        &self.state
    }

    pub(super) fn contact(&self) -> &ContactState {
        &self.contact
    }

    pub(super) fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    pub(super) fn thrust_n(&self) -> f64 {
        self.thrust_oge_n * self.ge_now
    }

    pub(super) fn ground_effect_now(&self) -> f64 {
        self.ge_now
    }

    pub(super) fn skid_points_in_world(&self) -> [Vector3<f64>; 4] {
        let s = &self.state;
        self.skids.map(|r| s.pos_in_world_m + s.world_from_body * r)
    }

    fn hub_in_world(&self) -> Vector3<f64> {
        self.state.pos_in_world_m
            + self.state.world_from_body * Vector3::new(0.0, 0.0, self.hub_above_com_m)
    }

    pub(super) fn rotor_height_m(&self, platform: &PlatformTruth) -> f64 {
        let hub = self.hub_in_world();
        hub.z - platform.surface_height_m(&hub)
    }

    /// Thrust commanded by the collective: 0 is the nominal hover, +1 the maximum, -1 none.
    fn thrust_command_n(&self, collective: f64) -> f64 {
        if collective >= 0.0 {
            self.hover_thrust_n + collective * (self.max_thrust_n - self.hover_thrust_n)
        } else {
            self.hover_thrust_n * (1.0 + collective)
        }
    }

    pub(super) fn step(
        &mut self,
        sticks: Sticks,
        wind_mps: Vector3<f64>,
        platform: &PlatformTruth,
        now_s: f64,
        dt: f64,
    ) {
        // Servo delay: what acts now was commanded `delay_steps` ago.
        let sticks = if self.delay_steps == 0 {
            sticks
        } else {
            self.delay.push_back(sticks);
            self.delay.pop_front().unwrap_or(sticks)
        };

        let q = self.state.world_from_body;
        let euler = euler_of(&q);
        let w = self.state.rate_in_body_radps;

        // Stabiliser: attitude targets from cyclic, yaw rate from the yaw stick.
        let roll_target = sticks.roll * self.max_tilt_rad;
        let pitch_target = sticks.elevate * self.max_tilt_rad;
        let euler_rate_cmd = Vector3::new(
            (roll_target - euler.x) / self.attitude_tau_s,
            (pitch_target - euler.y) / self.attitude_tau_s,
            sticks.yaw * self.max_yaw_rate,
        );
        let rate_cmd = euler_rates_to_body_rates(euler.x, euler.y) * euler_rate_cmd;
        let torque_ctrl = (self.inertia.component_mul(&(rate_cmd - w)) / self.rate_tau_s)
            .zip_map(&self.max_torque, |t, m| t.clamp(-m, m));

        // Rotor: first-order lag on thrust, then ground effect from the hub height.
        let t_cmd = self.thrust_command_n(sticks.collective);
        self.thrust_oge_n += (t_cmd - self.thrust_oge_n) * (dt / self.rotor_lag_s).min(1.0);
        self.ge_now = if self.ge.enabled {
            ground_effect_ratio(
                self.rotor_height_m(platform),
                self.rotor_radius_m,
                self.ge.min_height_over_radius,
            )
        } else {
            1.0
        };
        let thrust = self.thrust_oge_n * self.ge_now;

        // Forces in the world frame.
        let air_body = q.inverse() * (self.state.vel_in_world_mps - wind_mps);
        let drag_body = -(self.drag_lin.component_mul(&air_body)
            + self.drag_quad.component_mul(&air_body.component_mul(&air_body.abs())));
        let mut force = q * (Vector3::new(0.0, 0.0, thrust) + drag_body)
            + Vector3::new(0.0, 0.0, -self.mass_kg * GRAVITY_MPS2);
        let mut torque = torque_ctrl - self.rot_drag.component_mul(&w);

        let (f_contact, t_contact) = self.contact_forces(platform, now_s, dt);
        force += f_contact;
        torque += t_contact;

        // Rigid body, semi-implicit Euler.
        let acc = force / self.mass_kg;
        let gyro = w.cross(&self.inertia.component_mul(&w));
        let ang_acc = (torque - gyro).component_div(&self.inertia);
        let s = &mut self.state;
        s.acc_in_world_mps2 = acc;
        s.vel_in_world_mps += acc * dt;
        s.pos_in_world_m += s.vel_in_world_mps * dt;
        s.rate_in_body_radps += ang_acc * dt;
        s.world_from_body *= UnitQuaternion::from_scaled_axis(s.rate_in_body_radps * dt);
    }

    /// Spring-damper normal force and regularised Coulomb friction at each skid point, both in
    /// the frame of the surface touched (the deck's, moving and tilted, over the board; the
    /// still ground elsewhere); also updates touchdown detection.
    fn contact_forces(
        &mut self,
        platform: &PlatformTruth,
        now_s: f64,
        dt: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.contact_cfg;
        let q = self.state.world_from_body;
        let w = self.state.rate_in_body_radps;
        let mut force = Vector3::zeros();
        let mut torque_body = Vector3::zeros();
        let mut touching = 0u8;
        let mut on_platform = false;
        for r_body in &self.skids {
            let r_world = q * r_body;
            let p = self.state.pos_in_world_m + r_world;
            let over_board = platform.covers(&p);
            let (depth, n, v_surface) = if over_board {
                (platform.depth_below_deck_m(&p), platform.normal(), platform.velocity_at(&p))
            } else {
                (-p.z, Vector3::z(), Vector3::zeros())
            };
            if depth <= 0.0 {
                continue;
            }
            touching += 1;
            on_platform |= over_board;
            let v = self.state.vel_in_world_mps + q * w.cross(r_body) - v_surface;
            let vn = n.dot(&v);
            let normal = (c.stiffness_n_per_m * depth - c.damping_ns_per_m * vn).max(0.0);
            let slip = v - n * vn;
            let slip_speed = slip.norm();
            let friction = -slip * (c.friction_mu * normal / slip_speed.max(c.friction_slip_mps));
            let f = friction + n * normal;
            force += f;
            torque_body += r_body.cross(&(q.inverse() * f));
        }

        // The centre of mass's velocity relative to the surface under it (the deck's when over
        // the board), split along and across the surface's normal.
        let com = self.state.pos_in_world_m;
        let (n, v_rel, w_surface) = if platform.covers(&com) {
            (
                platform.normal(),
                self.state.vel_in_world_mps - platform.velocity_at(&com),
                q.inverse() * platform.rate_in_world_radps,
            )
        } else {
            (Vector3::z(), self.state.vel_in_world_mps, Vector3::zeros())
        };
        let vz = n.dot(&v_rel);
        // Starting on the surface is not a touchdown.
        let was_airborne = *self.was_airborne.get_or_insert(touching == 0);
        if touching > 0 && was_airborne {
            self.contact.touchdowns += 1;
            // The first touchdown is the one a landing is judged by; a bounce does not overwrite it.
            if self.contact.touchdown_at_s.is_none() {
                self.contact.touchdown_at_s = Some(now_s);
                self.contact.touchdown_vz_mps = vz;
                self.contact.touchdown_horizontal_mps = (v_rel - n * vz).norm();
                self.contact.touchdown_deck_tilt_rad = n.z.clamp(-1.0, 1.0).acos();
            }
            // The lock judges the first touch of the board, once.
            if let Some(lock) = &self.lock_cfg
                && self.contact.lock == DeckLock::Open
                && on_platform
            {
                self.contact.lock = judge_lock(
                    lock,
                    -vz,
                    (v_rel - n * vz).norm(),
                    platform.normal().z.clamp(-1.0, 1.0).acos(),
                );
                if self.contact.lock == DeckLock::Locked {
                    self.lock_anchor_in_deck_m = Some(platform.to_deck(&com));
                }
            }
            self.was_airborne = Some(false);
        }
        if touching == 0 {
            self.was_airborne = Some(true);
            self.contact.airborne_for_s += dt;
            // Long enough in the air to be a new flight: the next touchdown is a new landing.
            if self.contact.airborne_for_s > 2.0 {
                self.contact.touchdown_at_s = None;
            }
        } else {
            self.contact.airborne_for_s = 0.0;
        }
        self.contact.points_in_contact = touching;
        self.contact.on_platform = on_platform;
        let still = v_rel.norm() < 0.05 && (w - w_surface).norm() < 0.1;
        self.contact.settled_for_s =
            if touching == 4 && still { self.contact.settled_for_s + dt } else { 0.0 };
        // An engaged lock holds the helicopter down onto the deck (at the centre of mass, where
        // a harpoon under the fuselage pulls): with the skids' friction it moves with the deck.
        // The harpoon sits in the grid: in the deck's plane a stiff spring-damper holds the
        // centre of mass where it gripped (the skids' regularised friction alone lets a rolling
        // deck creep out from under it).
        if let (Some(lock), Some(anchor)) = (&self.lock_cfg, self.lock_anchor_in_deck_m) {
            let n = platform.normal();
            force -= n * (lock.hold_down_over_weight * self.mass_kg * GRAVITY_MPS2);
            let off = com - (platform.pos_in_world_m + platform.world_from_deck() * anchor);
            let slip = self.state.vel_in_world_mps - platform.velocity_at(&com);
            let in_plane = |v: Vector3<f64>| v - n * n.dot(&v);
            let k = LOCK_GRIP_RATE_RADPS * LOCK_GRIP_RATE_RADPS * self.mass_kg;
            let c = 2.0 * LOCK_GRIP_RATE_RADPS * self.mass_kg;
            force -= in_plane(off) * k + in_plane(slip) * c;
        }
        (force, torque_body)
    }
}

/// The natural frequency of the lock's grip in the deck's plane (critically damped): stiff
/// beside the helicopter's own motions, slow beside the physics step (1 kHz: 20 steps a radian).
const LOCK_GRIP_RATE_RADPS: f64 = 50.0;

/// The lock's verdict on a touchdown: the speed onto the deck (along its normal, positive
/// down) and over it, both relative to the deck, and the deck's tilt from level. A touchdown
/// too fast onto the deck is hard whatever else; then the speed over it, then the tilt.
pub(super) fn judge_lock(
    lock: &LockConfig,
    down_mps: f64,
    sideways_mps: f64,
    deck_tilt_rad: f64,
) -> DeckLock {
    if down_mps > lock.max_vertical_mps {
        DeckLock::HardVerticalSpeed
    } else if sideways_mps > lock.max_sideways_mps {
        DeckLock::FailedSidewaysSpeed
    } else if deck_tilt_rad > lock.max_tilt_deg.to_radians() {
        DeckLock::FailedDeckTilt
    } else {
        DeckLock::Locked
    }
}
