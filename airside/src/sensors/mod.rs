//! Sensors: one module per sensor behind a common interface ([`Sensor`]): a rate and a sample
//! of the simulated truth. Every measurement carries the time it is valid at; latency is
//! modelled by delivering it later than that ([`DelayLine`]).
//!
//! Frames: GPS position and velocity in the world frame (ENU, metres); the compass reports yaw
//! (counter-clockwise from east, radians); the attitude reference roll and pitch (`ahrs`); the
//! vision pose is the camera in the platform frame;
//! the camera renders an 8-bit grayscale image from its true pose (`camera`).

pub mod ahrs;
pub mod broadcast;
pub mod camera;
pub mod compass;
pub mod contact;
pub mod gps;

pub use flight::measure::{
    AttitudeReading, CompassReading, GpsFix, PlatformBroadcast, Timestamped, VisionFix,
};

use crate::rng::SimRng;
use crate::sim::WorldTruth;

/// One simulated sensor: it knows its rate and how to sample the truth.
pub trait Sensor {
    type Output;
    /// Nominal sample rate.
    fn rate_hz(&self) -> f64;
    /// Samples the truth at `now_s`. The result is valid at `now_s` and is delivered after the
    /// sensor's latency (see [`DelayLine`]).
    fn sample(&mut self, truth: &WorldTruth, now_s: f64, rng: &mut SimRng) -> Self::Output;
}

/// Schedules a sensor at its rate and holds its samples back for the latency.
#[derive(Debug, Clone)]
pub struct DelayLine<T> {
    period_s: f64,
    latency_s: f64,
    next_sample_s: f64,
    pending: std::collections::VecDeque<(f64, Timestamped<T>)>,
}

impl<T: Clone> DelayLine<T> {
    /// `phase_s` offsets the first sample so sensors do not all fire on the same tick.
    pub fn new(rate_hz: f64, latency_s: f64, phase_s: f64) -> Self {
        Self {
            period_s: 1.0 / rate_hz,
            latency_s,
            next_sample_s: phase_s,
            pending: std::collections::VecDeque::new(),
        }
    }

    /// Whether the sensor takes a sample at `now_s`.
    pub fn due(&self, now_s: f64) -> bool {
        now_s + 1e-9 >= self.next_sample_s
    }

    /// Queues a sample taken at `now_s`.
    pub fn push(&mut self, now_s: f64, value: T) {
        self.pending.push_back((now_s + self.latency_s, Timestamped { valid_at_s: now_s, value }));
        // Keep the schedule on its grid even if a tick was late.
        while self.next_sample_s <= now_s + 1e-9 {
            self.next_sample_s += self.period_s;
        }
    }

    /// The next sample whose latency has elapsed by `now_s`.
    pub fn pop_delivered(&mut self, now_s: f64) -> Option<Timestamped<T>> {
        match self.pending.front() {
            Some((deliver_at, _)) if *deliver_at <= now_s + 1e-9 => {
                self.pending.pop_front().map(|(_, m)| m)
            }
            _ => None,
        }
    }
}

/// Steps a sensor through its delay line: samples when due, returns what is delivered now.
pub fn step_sensor<S: Sensor>(
    sensor: &mut S,
    line: &mut DelayLine<S::Output>,
    truth: &WorldTruth,
    now_s: f64,
    rng: &mut SimRng,
) -> Option<Timestamped<S::Output>>
where
    S::Output: Clone,
{
    if line.due(now_s) {
        let v = sensor.sample(truth, now_s, rng);
        line.push(now_s, v);
    }
    line.pop_delivered(now_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_rate_and_latency() {
        let mut line = DelayLine::new(10.0, 0.1, 0.0);
        let mut delivered = Vec::new();
        for k in 0..1000 {
            let now = f64::from(k) * 0.001;
            if line.due(now) {
                line.push(now, k);
            }
            while let Some(m) = line.pop_delivered(now) {
                delivered.push((now, m));
            }
        }
        // 10 Hz over 1 s, the last ones still in flight after 0.9 s.
        assert_eq!(delivered.len(), 9);
        for (at, m) in delivered {
            assert!((at - m.valid_at_s - 0.1).abs() < 1.5e-3);
        }
    }
}
