//! The camera in the loop: the simulated camera's frames through their delay line to the
//! autopilot (whose perception policy decides what the vision reads of them), and the frames
//! kept for those who look (the station, a recording).
//!
//! Frames: the camera's true pose in the world (ENU) at the exposure; images in OpenCV pixels.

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

    /// Camera frames delivered now go to the autopilot (its vision and estimator).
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
        // The autopilot's perception policy decides what of the frame the vision reads; only
        // those pixels are rendered.
        let developing =
            &mut Developing { renderer: rig.sensor.renderer_mut(), frame: &mut frame.value };
        let perceived =
            self.autopilot.camera_frame(frame.valid_at_s, developing).unwrap_or_default();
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
        let delivery = Timestamped {
            valid_at_s: frame.valid_at_s,
            value: CameraDelivery {
                complete: frame.value.is_complete(),
                image: Arc::new(frame.value.into_image()),
                vision: perceived.vision,
                had_prior: perceived.had_prior,
            },
        };
        self.last_camera = Some(delivery.clone());
        self.delivered.camera = Some(delivery);
    }
}
