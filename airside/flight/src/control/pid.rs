//! An anti-windup PID controller: a plain struct with explicit `dt`, separate limits on the P, I
//! and D contributions and on the output, and `reset()`. The derivative is taken as an input
//! (the measured error rate) so a reference step gives no derivative kick and no noisy
//! differentiation is needed. The integrator stops where the output saturates (conditional
//! integration) and is clamped to its own limit.

use serde::Deserialize;

use crate::config::{ConfigError, check};

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidConfig {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub p_limit: f64,
    pub i_limit: f64,
    pub d_limit: f64,
    pub output_limit: f64,
}

impl PidConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check::non_negative(s, "kp", self.kp)?;
        check::non_negative(s, "ki", self.ki)?;
        check::non_negative(s, "kd", self.kd)?;
        check::positive(s, "p_limit", self.p_limit)?;
        check::non_negative(s, "i_limit", self.i_limit)?;
        check::positive(s, "d_limit", self.d_limit)?;
        check::positive(s, "output_limit", self.output_limit)
    }
}

#[derive(Debug, Clone)]
pub struct Pid {
    cfg: PidConfig,
    integral: f64,
}

impl Pid {
    pub fn new(cfg: PidConfig) -> Self {
        Self { cfg, integral: 0.0 }
    }

    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// Switches to other gains and limits, keeping the integrator (clamped to the new limit):
    /// a gain schedule changes how the loop responds, not the trim it has found.
    pub fn set_config(&mut self, cfg: PidConfig) {
        self.cfg = cfg;
        self.integral = self.integral.clamp(-cfg.i_limit, cfg.i_limit);
    }

    /// Presets the integrator (bumpless hand-over from an open-loop phase such as spool-up).
    pub fn set_integral(&mut self, value: f64) {
        self.integral = value.clamp(-self.cfg.i_limit, self.cfg.i_limit);
    }

    /// The integrator's contribution now.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// One update: `error` and its time derivative `error_rate`, over `dt_s`.
    pub fn update(&mut self, error: f64, error_rate: f64, dt_s: f64) -> f64 {
        let c = &self.cfg;
        if !(error.is_finite() && error_rate.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return (self.integral).clamp(-c.output_limit, c.output_limit);
        }
        let p = (c.kp * error).clamp(-c.p_limit, c.p_limit);
        let d = (c.kd * error_rate).clamp(-c.d_limit, c.d_limit);
        let unsat = p + self.integral + d;
        let pushing_out =
            (unsat > c.output_limit && error > 0.0) || (unsat < -c.output_limit && error < 0.0);
        if !pushing_out {
            self.integral = (self.integral + c.ki * error * dt_s).clamp(-c.i_limit, c.i_limit);
        }
        (p + self.integral + d).clamp(-c.output_limit, c.output_limit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> PidConfig {
        PidConfig {
            kp: 1.0,
            ki: 0.5,
            kd: 0.1,
            p_limit: 2.0,
            i_limit: 0.3,
            d_limit: 1.0,
            output_limit: 1.0,
        }
    }

    #[test]
    fn integrator_is_clamped_and_stops_when_saturated() {
        let mut pid = Pid::new(cfg());
        for _ in 0..10_000 {
            pid.update(10.0, 0.0, 0.01);
        }
        // The output saturates at once, so the integrator never winds up.
        assert!(pid.integral().abs() < 1e-12);
        let mut pid = Pid::new(cfg());
        for _ in 0..10_000 {
            pid.update(0.1, 0.0, 0.01);
        }
        assert!((pid.integral() - 0.3).abs() < 1e-12);
        pid.reset();
        assert!(pid.integral().abs() < 1e-12);
    }

    #[test]
    fn non_finite_input_does_not_poison_state() {
        let mut pid = Pid::new(cfg());
        pid.update(0.2, 0.0, 0.1);
        let i = pid.integral();
        let out = pid.update(f64::NAN, 0.0, 0.1);
        assert!(out.is_finite());
        assert!((pid.integral() - i).abs() < 1e-15);
    }
}
