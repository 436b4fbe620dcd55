//! Assisted mode (paper, Section III): the operator commands go-to positions and the helicopter
//! flies there and holds. A go-to is shaped into a smooth reference (limited acceleration and
//! speed, braking in time to stop on the target) so the low-level PIDs track a feasible path
//! instead of saturating on a step. World frame (ENU).

use nalgebra::Vector3;
use serde::Deserialize;

use super::Reference;
use crate::config::{ConfigError, check};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AssistedConfig {
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    pub max_climb_mps: f64,
    pub max_descent_mps: f64,
    pub max_vertical_accel_mps2: f64,
}

impl AssistedConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::in_range(s, "max_speed_mps", self.max_speed_mps, 0.1, 20.0)?;
        check::in_range(s, "max_accel_mps2", self.max_accel_mps2, 0.1, 10.0)?;
        check::in_range(s, "max_climb_mps", self.max_climb_mps, 0.1, 10.0)?;
        check::in_range(s, "max_descent_mps", self.max_descent_mps, 0.1, 10.0)?;
        check::in_range(s, "max_vertical_accel_mps2", self.max_vertical_accel_mps2, 0.1, 10.0)
    }
}

/// A go-to target: position and heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoTo {
    pub pos_in_world_m: Vector3<f64>,
    pub yaw_rad: f64,
}

/// Shapes a target into a reference that moves toward it at bounded speed and acceleration.
#[derive(Debug, Clone)]
pub struct ReferenceShaper {
    cfg: AssistedConfig,
    pos: Vector3<f64>,
    vel: Vector3<f64>,
}

impl ReferenceShaper {
    pub fn new(cfg: &AssistedConfig, start: Vector3<f64>) -> Self {
        Self { cfg: cfg.clone(), pos: start, vel: Vector3::zeros() }
    }

    /// Restarts the shaped reference from where the helicopter is.
    pub fn reset(&mut self, pos: Vector3<f64>, vel: Vector3<f64>) {
        self.pos = pos;
        self.vel = vel;
    }

    pub fn position(&self) -> Vector3<f64> {
        self.pos
    }

    pub fn velocity(&self) -> Vector3<f64> {
        self.vel
    }

    /// Changes the horizontal speed limit (the rendezvous closes on a moving platform faster
    /// than the landing's steps move over it).
    pub fn set_max_speed(&mut self, max_speed_mps: f64) {
        self.cfg.max_speed_mps = max_speed_mps;
    }

    /// Changes the descent limit (the landing mode's final push descends at its own rate).
    pub fn set_max_descent(&mut self, max_descent_mps: f64) {
        self.cfg.max_descent_mps = max_descent_mps;
    }

    /// Moves the shaped reference one step toward `target`.
    pub fn step(&mut self, target: Vector3<f64>, dt_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let c = &self.cfg;
        // Horizontal: accelerate toward the target, never faster than what still stops on it.
        let d = Vector3::new(target.x - self.pos.x, target.y - self.pos.y, 0.0);
        let dist = d.norm();
        let v_h = Vector3::new(self.vel.x, self.vel.y, 0.0);
        let v_goal = if dist > 1e-9 {
            let stop_speed = (2.0 * c.max_accel_mps2 * dist).sqrt();
            d / dist * stop_speed.min(c.max_speed_mps).min(dist / dt_s)
        } else {
            Vector3::zeros()
        };
        let dv = v_goal - v_h;
        let max_dv = c.max_accel_mps2 * dt_s;
        let v_h = if dv.norm() > max_dv { v_h + dv / dv.norm() * max_dv } else { v_goal };

        // Vertical: the same with its own limits.
        let dz = target.z - self.pos.z;
        let vz_limit = if dz > 0.0 { c.max_climb_mps } else { c.max_descent_mps };
        let vz_goal = dz.signum()
            * (2.0 * c.max_vertical_accel_mps2 * dz.abs())
                .sqrt()
                .min(vz_limit)
                .min(dz.abs() / dt_s);
        let dvz = (vz_goal - self.vel.z)
            .clamp(-c.max_vertical_accel_mps2 * dt_s, c.max_vertical_accel_mps2 * dt_s);
        let vz = self.vel.z + dvz;

        self.vel = Vector3::new(v_h.x, v_h.y, vz);
        self.pos += self.vel * dt_s;
        (self.pos, self.vel)
    }
}

/// Assisted mode: fly to the operator's go-to and hold there.
#[derive(Debug, Clone)]
pub struct Assisted {
    target: GoTo,
    shaper: ReferenceShaper,
}

impl Assisted {
    /// Holds at `hold` from the start.
    pub fn new(cfg: &AssistedConfig, hold: GoTo) -> Self {
        Self { target: hold, shaper: ReferenceShaper::new(cfg, hold.pos_in_world_m) }
    }

    pub fn target(&self) -> GoTo {
        self.target
    }

    /// A new go-to. The shaped reference carries on from where it is.
    pub fn go_to(&mut self, target: GoTo) {
        self.target = target;
    }

    /// Restarts the reference from the helicopter's own position (mode switches, holds).
    pub fn restart_from(&mut self, pos: Vector3<f64>, vel: Vector3<f64>) {
        self.shaper.reset(pos, vel);
    }

    pub fn update(&mut self, dt_s: f64) -> Reference {
        let (pos, vel) = self.shaper.step(self.target.pos_in_world_m, dt_s);
        Reference { pos_in_world_m: pos, vel_in_world_mps: vel, yaw_rad: self.target.yaw_rad }
    }
}
