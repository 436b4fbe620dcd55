//! The camera in the loop: the simulated camera's frames through their delay line into the
//! vision system, the vision's prior taken from the estimate back to the exposure, and the
//! frames kept for those who look (the station, a recording).
//!
//! Frames: the camera pose in the platform frame (OpenCV camera axes); world ENU.

use super::*;

impl Vehicle {
    /// The last camera frame and what the vision system made of it.
    pub fn last_camera(&self) -> Option<&Timestamped<CameraDelivery>> {
        self.last_camera.as_ref()
    }

    /// Why the camera is not in the loop although `[sim] camera_in_loop` asked for it.
    pub fn camera_error(&self) -> Option<&str> {
        self.camera_error.as_deref()
    }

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
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, nav.platform.heading_rad),
        );
        let e = nav.euler_rad - nav.euler_rate_radps * age_s;
        let pos = nav.pos_in_world_m - nav.vel_in_world_mps * age_s
            + nav.acc_in_world_mps2 * (0.5 * age_s * age_s);
        let world_from_body = Isometry3::from_parts(
            Translation3::from(pos),
            nalgebra::UnitQuaternion::from_euler_angles(e.x, e.y, e.z),
        );
        world_from_platform.inverse() * world_from_body * body_from_camera
    }

    /// Which delivered frames are developed whole, for those who look at the images: every
    /// `n`-th from the first (1, the default: all), or with 0 only the pixels the vision system
    /// reads (tracking reads a window around the pattern), which is what headless runs need.
    pub fn set_camera_complete_every(&mut self, n: u64) {
        self.camera_complete_every = n;
    }

    /// Keeps a copy of every `n`-th delivered frame from the first (0, the default: none) as the
    /// vision system left it: its exposure and the windows it developed. [`Self::take_tapped_frame`]
    /// hands it out, and a clone of [`Self::camera_renderer`] develops the rest of it on another
    /// thread into exactly the pixels of a whole-frame develop here (a recording), so the
    /// simulation's thread pays only for the copy.
    pub fn set_camera_tap_every(&mut self, n: u64) {
        self.camera_tap_every = n;
        if n == 0 {
            self.tapped_frame = None;
        }
    }

    /// The latest tapped frame (see [`Self::set_camera_tap_every`]) not taken yet; an untaken one
    /// is replaced by the next.
    pub fn take_tapped_frame(&mut self) -> Option<Timestamped<CameraFrame>> {
        self.tapped_frame.take()
    }

    /// The camera's renderer (`None` without a camera in the loop): what develops its frames.
    pub fn camera_renderer(&self) -> Option<&Renderer> {
        self.camera.as_ref().map(|rig| rig.sensor.renderer())
    }

    /// Camera frames delivered now go through the vision system; fixes go to the estimator.
    pub(super) fn step_camera(&mut self, now: f64) {
        self.delivered.camera = None;
        let Some(rig) = self.camera.as_mut() else { return };
        let truth = self.world.truth();
        let Some(mut frame) = step_sensor(&mut rig.sensor, &mut rig.line, truth, now, &mut rig.rng)
        else {
            return;
        };
        // The last frame's buffer is drawn into again once nobody holds it.
        if let Some(old) = self.last_camera.take()
            && let Ok(img) = Arc::try_unwrap(old.value.image)
        {
            rig.sensor.recycle(img);
        }
        // Track from the estimate while the target was seen lately; otherwise search the image.
        let nav = self.estimator.estimate();
        let recent =
            self.landing_cfg.target_in_view(nav.diagnostics.last_vision_s, frame.valid_at_s);
        let age_s = (nav.time_s - frame.valid_at_s).max(0.0);
        let prior = recent.then(|| Self::vision_prior(&nav, &rig.body_from_camera, age_s));
        // A frame the vision system cannot read is dropped; the vehicle flies on.
        // With a prior (a fix within the target timeout) every frame is read, and searched around
        // the board if tracking fails. The whole-image search is throttled while frames keep
        // failing; without a prior the frame is read only when it is due.
        let search_whole = self.vision_cfg.search_now(rig.failed, rig.since_search);
        let read = prior.is_some() || search_whole;
        let output = if read {
            let out = rig
                .vision
                .process_frame(
                    &mut Developing {
                        renderer: rig.sensor.renderer_mut(),
                        frame: &mut frame.value,
                    },
                    prior.as_ref(),
                    search_whole,
                )
                .unwrap_or_default();
            if out.diagnostics.method == Some(Method::Search) {
                rig.since_search = 0;
            } else {
                rig.since_search += 1;
            }
            out
        } else {
            rig.since_search += 1;
            VisionOutput::default()
        };
        rig.failed = if output.fix.is_some() { 0 } else { rig.failed.saturating_add(1) };
        self.frames_delivered += 1;
        let every = self.camera_complete_every;
        if every > 0 && (self.frames_delivered - 1).is_multiple_of(every) {
            rig.sensor.renderer_mut().develop(&mut frame.value, None);
        }
        let tap = self.camera_tap_every;
        if tap > 0 && (self.frames_delivered - 1).is_multiple_of(tap) {
            self.tapped_frame =
                Some(Timestamped { valid_at_s: frame.valid_at_s, value: frame.value.clone() });
        }
        if let Some(fix) = output.fix {
            self.estimator.fuse_vision(&Timestamped::<VisionFix> {
                valid_at_s: frame.valid_at_s,
                value: fix,
            });
        }
        let delivery = Timestamped {
            valid_at_s: frame.valid_at_s,
            value: CameraDelivery {
                complete: frame.value.is_complete(),
                image: Arc::new(frame.value.into_image()),
                vision: output,
                had_prior: prior.is_some(),
            },
        };
        self.last_camera = Some(delivery.clone());
        self.delivered.camera = Some(delivery);
    }
}
