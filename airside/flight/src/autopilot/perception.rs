//! The perception policy: when the vision reads a delivered frame and from which prior. While
//! the target is in view (`[landing] target_timeout_s`, the landing's own test) every frame is
//! read, tracked from the estimate taken back to the exposure and searched around the board if
//! tracking fails; otherwise the whole-image search runs when `[vision]` says it is due
//! (throttled while frames keep failing) and other frames are not read at all. A fix goes to
//! the estimator at the exposure time.
//!
//! Frames: the prior and the fix are the camera in the platform frame (OpenCV camera axes);
//! the estimate is world ENU.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::*;
use crate::measure::VisionFix;
use crate::vision::Method;

/// The prior pose for the vision system (camera in the platform frame) from the estimate.
/// The estimate is `age_s` newer than the frame: the prior is taken back along the estimated
/// motion to when the frame was exposed (at 2 m/s and 30 °/s the 40 ms of camera latency are
/// 10 px at 5 m, more than tracking's corner walk forgives).
pub(super) fn vision_prior(
    nav: &NavState,
    body_from_camera: &Isometry3<f64>,
    age_s: f64,
) -> Isometry3<f64> {
    let world_from_platform = Isometry3::from_parts(
        Translation3::from(nav.platform.pos_in_world_m),
        UnitQuaternion::from_euler_angles(0.0, 0.0, nav.platform.heading_rad),
    );
    let e = nav.euler_rad - nav.euler_rate_radps * age_s;
    let pos = nav.pos_in_world_m - nav.vel_in_world_mps * age_s
        + nav.acc_in_world_mps2 * (0.5 * age_s * age_s);
    let world_from_body = Isometry3::from_parts(
        Translation3::from(pos),
        UnitQuaternion::from_euler_angles(e.x, e.y, e.z),
    );
    world_from_platform.inverse() * world_from_body * body_from_camera
}

impl Autopilot {
    pub(super) fn perceive(
        &mut self,
        valid_at_s: f64,
        frame: &mut impl FrameSource,
    ) -> Option<Perceived> {
        let p = self.perception.as_mut()?;
        // Track from the estimate while the target was seen lately; otherwise search the image.
        let nav = self.nav.estimate();
        let recent = self.landing_cfg.target_in_view(nav.diagnostics.last_vision_s, valid_at_s);
        let age_s = (nav.time_s - valid_at_s).max(0.0);
        let prior = recent.then(|| vision_prior(&nav, &p.body_from_camera, age_s));
        // A frame the vision system cannot read is dropped; the vehicle flies on.
        // With a prior (a fix within the target timeout) every frame is read, and searched around
        // the board if tracking fails. The whole-image search is throttled while frames keep
        // failing; without a prior the frame is read only when it is due.
        let search_whole = self.vision_cfg.search_now(p.failed, p.since_search);
        let read = prior.is_some() || search_whole;
        let output = if read {
            let out =
                p.vision.process_frame(frame, prior.as_ref(), search_whole).unwrap_or_default();
            if out.diagnostics.method == Some(Method::Search) {
                p.since_search = 0;
            } else {
                p.since_search += 1;
            }
            out
        } else {
            p.since_search += 1;
            VisionOutput::default()
        };
        p.failed = if output.fix.is_some() { 0 } else { p.failed.saturating_add(1) };
        if let Some(fix) = output.fix {
            self.nav.fuse_vision(&Timestamped::<VisionFix> { valid_at_s, value: fix });
        }
        Some(Perceived { vision: output, had_prior: prior.is_some() })
    }
}
