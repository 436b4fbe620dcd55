//! What the autopilot flies on: its own estimator fed the measurements (the EKF), or a
//! navigation solution handed in whole from outside (an INS; in the simulation, the truth as a
//! baseline, `[sim] estimator = "truth"`). Either is an [`Estimator`] to the controllers; only the
//! external one takes whole [`NavState`]s, and the estimator has no way to receive them.
//! A leaf below the autopilot (it imports nothing of it).
//!
//! Frames: as the estimate's (world ENU, Euler ZYX).

use crate::fusion::ekf::{BiasEkf, EkfConfig, MotionEkf, PaperEkf};
use crate::fusion::ekf_config::PlatformMotion;
use crate::fusion::{Diagnostics, Estimator, NavState};
use crate::measure::{CompassReading, GpsFix, Timestamped, VisionFix};

/// What the autopilot flies on.
pub enum NavSource {
    /// The flight estimator, fed the measurements.
    Filter(Box<dyn Estimator>),
    /// A navigation solution from outside, handed in each tick ([`ExternalNav::set`]).
    External(Box<ExternalNav>),
}

impl std::fmt::Debug for NavSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Filter(_) => "NavSource::Filter",
            Self::External(_) => "NavSource::External",
        })
    }
}

impl NavSource {
    /// The EKF of `[ekf]`: the state dimension is a type parameter, `platform_motion` and
    /// `gps_bias_states` pick it
    /// here. `body_from_camera` is the camera's mount (the vision fixes are the camera's pose).
    pub fn ekf(cfg: &EkfConfig, body_from_camera: nalgebra::Isometry3<f64>) -> Self {
        if cfg.platform_motion == PlatformMotion::Moving {
            Self::Filter(Box::new(MotionEkf::new(cfg, body_from_camera)))
        } else if cfg.gps_bias_states {
            Self::Filter(Box::new(BiasEkf::new(cfg, body_from_camera)))
        } else {
            Self::Filter(Box::new(PaperEkf::new(cfg, body_from_camera)))
        }
    }

    /// A source handed whole navigation states, starting from `initial`.
    pub fn external(initial: NavState) -> Self {
        Self::External(Box::new(ExternalNav::new(initial)))
    }
}

impl std::ops::Deref for NavSource {
    type Target = dyn Estimator;
    fn deref(&self) -> &Self::Target {
        match self {
            Self::Filter(e) => e.as_ref(),
            Self::External(x) => x.as_ref(),
        }
    }
}

impl std::ops::DerefMut for NavSource {
    fn deref_mut(&mut self) -> &mut Self::Target {
        match self {
            Self::Filter(e) => e.as_mut(),
            Self::External(x) => x.as_mut(),
        }
    }
}

/// A navigation solution from outside as an [`Estimator`]: the last state handed in is the
/// estimate. The measurements are only counted (and the vision fixes' time kept, which says
/// whether the target is in view).
#[derive(Debug, Clone)]
pub struct ExternalNav {
    state: NavState,
    diagnostics: Diagnostics,
}

impl ExternalNav {
    pub fn new(initial: NavState) -> Self {
        Self { state: initial, diagnostics: Diagnostics::default() }
    }

    /// The state of this tick, the estimate from now on.
    pub fn set(&mut self, nav: NavState) {
        self.state = nav;
    }
}

impl Estimator for ExternalNav {
    fn predict_to(&mut self, _now_s: f64) {}
    fn fuse_gps(&mut self, _m: &Timestamped<GpsFix>) {
        self.diagnostics.gps.fused += 1;
    }
    fn fuse_compass(&mut self, _m: &Timestamped<CompassReading>) {
        self.diagnostics.compass.fused += 1;
    }
    fn fuse_vision(&mut self, m: &Timestamped<VisionFix>) {
        self.diagnostics.vision.fused += 1;
        self.diagnostics.last_vision_s = Some(m.valid_at_s);
    }
    fn estimate(&self) -> NavState {
        let mut s = self.state.clone();
        s.diagnostics = self.diagnostics.clone();
        s
    }
}
