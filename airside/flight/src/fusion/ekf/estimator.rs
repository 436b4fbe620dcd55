//! The EKF as the flight stack's [`Estimator`]: measurements in delivery order, each fused at
//! the time it is valid at (late ones through the replay), and the estimate out.

use nalgebra::Vector3;

use super::*;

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

    fn fuse_attitude(&mut self, m: &Timestamped<AttitudeReading>) {
        let r = if finite_time(m.valid_at_s) {
            self.fuse_attitude_at(m.valid_at_s, &m.value)
        } else {
            Err(FusionError::NotFinite(attitude::NAME))
        };
        self.count(Source::Attitude, &r);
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

    fn fuse_platform_broadcast(&mut self, m: &Timestamped<PlatformBroadcast>) {
        let r = if finite_time(m.valid_at_s) {
            self.fuse_broadcast_at(m.valid_at_s, &m.value)
        } else {
            Err(FusionError::NotFinite(broadcast::NAME))
        };
        self.count(Source::Broadcast, &r);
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
            platform: if has_motion::<N>() {
                PlatformEstimate {
                    pos_in_world_m: v3(idx::PLAT),
                    heading_rad: s.x[idx::PLAT_YAW],
                    vel_in_world_mps: v3(idx::PLAT_VEL),
                    acc_in_world_mps2: v3(idx::PLAT_ACC),
                    yaw_rate_radps: s.x[idx::PLAT_YAW_RATE],
                }
            } else {
                PlatformEstimate {
                    pos_in_world_m: v3(idx::PLAT),
                    heading_rad: s.x[idx::PLAT_YAW],
                    // The still model's platform is a slow random walk: no motion states.
                    ..PlatformEstimate::default()
                }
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
