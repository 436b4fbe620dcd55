//! The one place where protocol commands meet [`Vehicle`] methods, where telemetry is built
//! from the vehicle's getters, and where the vehicle's events (its autopilot's, drained by
//! whoever steps it and handed over here) become the protocol's ([`wire_event`]).
//!
//! The landing mode, the platform prior and the vision outputs go through [`LandingHooks`]:
//! [`Wired`] connects them to the vehicle, and test doubles can stand in for it. Everything
//! else is wired to the vehicle directly. The events are the vehicle's only: a hook that stands
//! in for the landing shows in telemetry's mode but makes no `mode_changed`.
//!
//! Frames: world ENU metres, Euler ZYX radians, vision poses as the camera in the platform
//! frame; see `protocol::msg`.

use nalgebra::Vector3;
use protocol::msg::{
    CameraFrame, Command, ControlWire, EstimatorDiagnostics, Event, EventKind, GpsSample,
    LandingStep, ModeRequest, ModeWire, PlatformBroadcastSample, ReferenceWire, RejectCode,
    SourceCountsWire, StateEstimate, Telemetry, TrueState, VisionSample,
};

use crate::control::Sticks;
use crate::control::assisted::GoTo;
use crate::control::landing::Blocker;
use crate::frames::euler_of;
use crate::fusion::{NavState, SourceCounts};
use crate::runtime::{
    Authority, CommandError, Mode, PilotInput, Vehicle, VehicleEvent, VehicleEventKind,
};

/// Why a command was refused: the code the station gets and a reason it can show.
pub type Refusal = (RejectCode, String);

/// The code of a refusal by the vehicle: a bad value is `invalid_argument`, anything else the
/// vehicle's state does not allow now is `wrong_mode`.
pub fn refusal(e: &CommandError) -> Refusal {
    let code = match e {
        CommandError::Invalid(_) => RejectCode::InvalidArgument,
        _ => RejectCode::WrongMode,
    };
    (code, e.to_string())
}

/// What the link needs from the landing mode and the vision system. [`Wired`] connects them to
/// the vehicle; the defaults say "not available" (`unsupported`), for test doubles that replace
/// only a few.
pub trait LandingHooks: Send + 'static {
    /// `set_mode landing`: start a landing from the current platform estimate.
    fn land(&mut self, _v: &mut Vehicle) -> Result<(), Refusal> {
        Err((RejectCode::Unsupported, "this vehicle has no landing mode".into()))
    }
    /// `abort`: stop a landing, climb back and hold.
    fn abort(&mut self, _v: &mut Vehicle) -> Result<(), Refusal> {
        Err((RejectCode::Unsupported, "this vehicle has no landing to abort".into()))
    }
    /// `set_platform_prior`: the approximate platform pose a landing starts from.
    fn set_platform_prior(
        &mut self,
        _v: &mut Vehicle,
        _pos_in_world_m: Vector3<f64>,
        _heading_rad: f64,
    ) -> Result<(), Refusal> {
        Err((RejectCode::Unsupported, "this vehicle takes no platform prior".into()))
    }
    /// Whether a landing is in progress (the link-loss failsafe depends on it).
    fn is_landing(&self, _v: &Vehicle) -> bool {
        false
    }
    /// The landing algorithm's state while landing.
    fn landing_step(&self, _v: &Vehicle) -> Option<LandingStep> {
        None
    }
    /// Whether the vehicle is down and settled after a flight.
    fn landed(&self, v: &Vehicle) -> bool {
        let c = &v.truth().contact;
        c.touchdown_at_s.is_some() && c.settled()
    }
    /// The vision fix delivered on the last tick, if any.
    fn vision_delivered(&self, _v: &Vehicle) -> Option<VisionSample> {
        None
    }
    /// A downscaled camera image with its detected corners (called at the camera-frame rate).
    fn camera_frame(&mut self, _v: &Vehicle) -> Option<CameraFrame> {
        None
    }
}

/// The hooks wired to the vehicle's landing mode, vision system and camera.
#[derive(Debug, Clone)]
pub struct Wired {
    /// Frames sent so far, and the time of the last one (a frame is sent once).
    frames_sent: u64,
    last_frame_s: Option<f64>,
    /// Camera frames are reduced by this factor (1: full resolution).
    downscale: u32,
}

impl Default for Wired {
    fn default() -> Self {
        Self::with_downscale(CAMERA_DOWNSCALE)
    }
}

impl Wired {
    /// Hooks whose camera frames are reduced by `downscale` (recordings use 1: full size).
    pub fn with_downscale(downscale: u32) -> Self {
        Self { frames_sent: 0, last_frame_s: None, downscale: downscale.max(1) }
    }
}

/// Camera frames cross the link at this fraction of the full resolution.
pub const CAMERA_DOWNSCALE: u32 = 2;

impl LandingHooks for Wired {
    fn land(&mut self, v: &mut Vehicle) -> Result<(), Refusal> {
        v.land().map_err(|e| refusal(&e))
    }
    fn abort(&mut self, v: &mut Vehicle) -> Result<(), Refusal> {
        v.abort().map_err(|e| refusal(&e))
    }
    fn set_platform_prior(
        &mut self,
        v: &mut Vehicle,
        pos_in_world_m: Vector3<f64>,
        heading_rad: f64,
    ) -> Result<(), Refusal> {
        v.set_platform_prior(pos_in_world_m, heading_rad).map_err(|e| refusal(&e))
    }
    fn is_landing(&self, v: &Vehicle) -> bool {
        v.is_landing()
    }
    fn landing_step(&self, v: &Vehicle) -> Option<LandingStep> {
        let st = v.landing_status()?;
        let t = st.next_thresholds;
        let blocked_by: Vec<&str> = st
            .blockers
            .iter()
            .map(|b| match b {
                Blocker::Distance => "distance",
                Blocker::Speed => "speed",
                Blocker::HeightError => "height_error",
                Blocker::TargetNotInView => "target_not_in_view",
            })
            .collect();
        Some(LandingStep {
            rh_m: st.rh_m,
            d_m: st.d_m,
            s_mps: st.s_mps,
            a_m: st.a_m,
            d_max_m: t.map(|r| r.max_distance_m),
            s_max_mps: t.map(|r| r.max_speed_mps),
            a_max_m: t.map(|r| r.max_height_error_m),
            blocked_by: blocked_by.join(","),
        })
    }
    fn landed(&self, v: &Vehicle) -> bool {
        v.is_landed()
    }
    fn vision_delivered(&self, v: &Vehicle) -> Option<VisionSample> {
        let cam = v.delivered().camera.as_ref()?;
        let fix = cam.value.vision.fix?;
        let t = fix.platform_from_camera.translation.vector;
        let q = fix.platform_from_camera.rotation;
        Some(VisionSample {
            valid_at_s: cam.valid_at_s,
            camera_in_platform_m: [t.x, t.y, t.z],
            platform_from_camera_wxyz: [q.w, q.i, q.j, q.k],
            pos_std_m: [0, 1, 2].map(|i| fix.covariance[(i, i)].max(0.0).sqrt()),
            corners: u32::try_from(fix.corners).unwrap_or(u32::MAX),
            reprojection_rms_px: fix.reprojection_rms_px,
        })
    }
    fn camera_frame(&mut self, v: &Vehicle) -> Option<CameraFrame> {
        let cam = v.last_camera()?;
        if self.last_frame_s == Some(cam.valid_at_s) {
            return None;
        }
        self.last_frame_s = Some(cam.valid_at_s);
        self.frames_sent += 1;
        let corners: Vec<[f64; 2]> =
            cam.value.vision.corners_px.iter().map(|p| [p.x, p.y]).collect();
        let (w, h, gray8) = downscaled(&cam.value.image, self.downscale);
        Some(frame_message(
            self.frames_sent,
            cam.valid_at_s,
            (w, h, gray8),
            &corners,
            self.downscale,
        ))
    }
}

/// An image reduced by `k` (1: as it is) with a box filter (each pixel the mean of a k x k
/// block): width, height, pixels.
pub fn downscaled(img: &image::GrayImage, k: u32) -> (u32, u32, Vec<u8>) {
    let k = k.max(1);
    let (w, h) = (img.width() / k, img.height() / k);
    let mut gray8 = Vec::with_capacity((w * h) as usize);
    if k == 1 {
        gray8.extend_from_slice(img.as_raw());
    }
    for y in (0..h).filter(|_| k > 1) {
        for x in 0..w {
            let mut sum = 0u32;
            for dy in 0..k {
                for dx in 0..k {
                    sum += u32::from(img.get_pixel(x * k + dx, y * k + dy)[0]);
                }
            }
            gray8.push((sum / (k * k)) as u8);
        }
    }
    (w, h, gray8)
}

/// The wire message of a camera image (`pixels`: width, height and pixels, already reduced by
/// `downscale`), with the detected corners in full-resolution OpenCV pixels.
pub fn frame_message(
    seq: u64,
    time_s: f64,
    pixels: (u32, u32, Vec<u8>),
    corners_px: &[[f64; 2]],
    downscale: u32,
) -> CameraFrame {
    let (width_px, height_px, gray8) = pixels;
    let k = downscale.max(1);
    let s = f64::from(k);
    CameraFrame {
        seq,
        time_s,
        width_px,
        height_px,
        gray8,
        downscale: k,
        corners_px: corners_px.iter().map(|p| [p[0] / s, p[1] / s]).collect(),
    }
}

/// The hooks `airside serve` and the tests use.
pub type VehicleHooks = Wired;

/// What the vehicle does when the commanding station's link is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AssistedFailsafe {
    /// Hold the current position (default).
    Hold,
    /// Carry on to the current go-to target.
    Continue,
}

/// What a landing does when the commanding station's link is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandingFailsafe {
    /// Carry on landing (default).
    Continue,
    /// Abort the landing.
    Abort,
}

/// The link-loss failsafe policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FailsafePolicy {
    pub assisted: AssistedFailsafe,
    pub landing: LandingFailsafe,
}

impl Default for FailsafePolicy {
    fn default() -> Self {
        Self { assisted: AssistedFailsafe::Hold, landing: LandingFailsafe::Continue }
    }
}

/// The most measurements of one kind a telemetry sample carries.
pub const MAX_SAMPLES_PER_TELEMETRY: usize = 64;

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn counts(c: &SourceCounts) -> SourceCountsWire {
    SourceCountsWire {
        fused: c.fused,
        rejected_gate: c.rejected_gate,
        rejected_invalid: c.rejected_invalid,
        rejected_stale: c.rejected_stale,
    }
}

/// The protocol's name of a mode.
pub fn wire_mode(mode: Mode) -> ModeWire {
    match mode {
        Mode::Assisted => ModeWire::Assisted,
        Mode::Landing => ModeWire::Landing,
        Mode::Idle => ModeWire::Idle,
        Mode::TakingOff => ModeWire::TakingOff,
        Mode::Manual => ModeWire::Manual,
    }
}

/// The protocol's event for a vehicle event (the one conversion; time and `seq` go around it).
/// `None` for what the link says otherwise: the switch in telemetry's `control` and the mode
/// change it causes, the take-off's climb in the mode.
pub fn wire_event(e: &VehicleEventKind) -> Option<EventKind> {
    Some(match e {
        VehicleEventKind::ModeChanged { from, to, reason } => EventKind::ModeChanged {
            from: wire_mode(*from),
            to: wire_mode(*to),
            reason: reason.clone(),
        },
        VehicleEventKind::StepChanged { from_rh_m, to_rh_m } => {
            EventKind::StepChanged { from_rh_m: *from_rh_m, to_rh_m: *to_rh_m }
        }
        VehicleEventKind::TargetFound => EventKind::TargetFound,
        VehicleEventKind::TargetLost => EventKind::TargetLost,
        VehicleEventKind::Touchdown { vz_mps, on_platform } => {
            EventKind::Touchdown { vz_mps: *vz_mps, on_platform: *on_platform }
        }
        VehicleEventKind::AuthorityChanged { .. } | VehicleEventKind::TookOff => return None,
    })
}

/// The platform's broadcast (a truck's own GPS position and velocity) delivered to the vehicle
/// on the last step, for telemetry's `platform_broadcast`; `None` on a step without one or in a
/// world without a broadcasting truck.
fn platform_broadcast_delivered(v: &Vehicle) -> Option<PlatformBroadcastSample> {
    v.delivered().broadcast.as_ref().map(|m| PlatformBroadcastSample {
        valid_at_s: m.valid_at_s,
        pos_in_world_m: v3(&m.value.pos_in_world_m),
        vel_in_world_mps: v3(&m.value.vel_in_world_mps),
    })
}

/// The link's view of the vehicle: builds telemetry and events, applies commands.
#[derive(Debug)]
pub struct Adapter<H> {
    hooks: H,
    gps: Vec<GpsSample>,
    vision: Vec<VisionSample>,
    /// The platform's broadcasts received since the last sample.
    broadcast: Vec<PlatformBroadcastSample>,
    telemetry_seq: u64,
    event_seq: u64,
    /// The vehicle's events handed over and not sent yet, with their times.
    pending: Vec<(f64, EventKind)>,
}

impl<H: LandingHooks> Adapter<H> {
    pub fn new(hooks: H) -> Self {
        Self {
            hooks,
            gps: Vec::new(),
            vision: Vec::new(),
            broadcast: Vec::new(),
            telemetry_seq: 0,
            event_seq: 0,
            pending: Vec::new(),
        }
    }

    pub fn hooks(&self) -> &H {
        &self.hooks
    }

    pub fn hooks_mut(&mut self) -> &mut H {
        &mut self.hooks
    }

    /// Call after every [`Vehicle::step`] with the events drained from it: collects the
    /// measurements for the tracks and the events to send.
    pub fn after_step(&mut self, v: &Vehicle, events: &[VehicleEvent]) {
        self.queue_events(events);
        if let Some(m) = &v.delivered().gps
            && self.gps.len() < MAX_SAMPLES_PER_TELEMETRY
        {
            self.gps.push(GpsSample {
                valid_at_s: m.valid_at_s,
                pos_in_world_m: v3(&m.value.pos_in_world_m),
                vel_in_world_mps: v3(&m.value.vel_in_world_mps),
            });
        }
        if let Some(m) = self.hooks.vision_delivered(v)
            && self.vision.len() < MAX_SAMPLES_PER_TELEMETRY
        {
            self.vision.push(m);
        }
        if let Some(b) = platform_broadcast_delivered(v)
            && self.broadcast.len() < MAX_SAMPLES_PER_TELEMETRY
        {
            self.broadcast.push(b);
        }
    }

    pub fn mode(&self, v: &Vehicle) -> ModeWire {
        if self.hooks.is_landing(v) {
            return ModeWire::Landing;
        }
        wire_mode(v.mode())
    }

    /// Who flies now, as telemetry reports it.
    pub fn control(&self, v: &Vehicle) -> ControlWire {
        match v.authority() {
            Authority::Autonomous => ControlWire::Computer,
            Authority::Manual => ControlWire::Pilot,
        }
    }

    /// A pilot sample the server let through (the commander's, in order), received now.
    pub fn pilot(&mut self, v: &mut Vehicle, sticks: [f64; 4], manual: bool) {
        let [roll, elevate, collective, yaw] = sticks;
        v.pilot_input(PilotInput { sticks: Sticks { roll, elevate, collective, yaw }, manual });
    }

    pub fn is_landing(&self, v: &Vehicle) -> bool {
        self.hooks.is_landing(v)
    }

    /// One telemetry sample; empties the collected measurements.
    pub fn telemetry(
        &mut self,
        v: &Vehicle,
        commander: Option<u64>,
        stations: u32,
        wall_time_us: u64,
    ) -> Telemetry {
        let nav: NavState = v.estimate();
        let truth = v.truth();
        let r = v.reference();
        let d = &nav.diagnostics;
        self.telemetry_seq += 1;
        Telemetry {
            seq: self.telemetry_seq,
            time_s: v.time_s(),
            wall_time_us,
            mode: self.mode(v),
            state: StateEstimate {
                pos_in_world_m: v3(&nav.pos_in_world_m),
                vel_in_world_mps: v3(&nav.vel_in_world_mps),
                acc_in_world_mps2: v3(&nav.acc_in_world_mps2),
                euler_rad: v3(&nav.euler_rad),
                euler_rate_radps: v3(&nav.euler_rate_radps),
                pos_std_m: v3(&nav.pos_std_m),
                rel_pos_std_m: v3(&nav.rel_pos_std_m),
                platform_pos_in_world_m: v3(&nav.platform.pos_in_world_m),
                platform_heading_rad: nav.platform.heading_rad,
                platform_known: v.platform_known(),
                platform_vel_in_world_mps: Some(v3(&nav.platform.vel_in_world_mps)),
            },
            reference: ReferenceWire {
                pos_in_world_m: v3(&r.pos_in_world_m),
                vel_in_world_mps: v3(&r.vel_in_world_mps),
                yaw_rad: r.yaw_rad,
            },
            // The state while landing (§4.7): not the last landing's after it ended.
            landing: if self.hooks.is_landing(v) { self.hooks.landing_step(v) } else { None },
            landed: self.hooks.landed(v),
            gps: std::mem::take(&mut self.gps),
            vision: std::mem::take(&mut self.vision),
            diagnostics: EstimatorDiagnostics {
                gps: counts(&d.gps),
                compass: counts(&d.compass),
                vision: counts(&d.vision),
                last_vision_s: d.last_vision_s,
                last_rejection: d.last_rejection.clone(),
            },
            truth: Some(TrueState {
                pos_in_world_m: v3(&truth.heli.pos_in_world_m),
                vel_in_world_mps: v3(&truth.heli.vel_in_world_mps),
                euler_rad: v3(&euler_of(&truth.heli.world_from_body)),
                platform_pos_in_world_m: v3(&truth.platform.pos_in_world_m),
                platform_heading_rad: truth.platform.heading_rad,
                wind_in_world_mps: v3(&truth.wind_mps),
                points_in_contact: truth.contact.points_in_contact,
                on_platform: truth.contact.on_platform,
                touchdown_at_s: truth.contact.touchdown_at_s,
            }),
            commander,
            stations,
            control: self.control(v),
            pilot_age_s: v.pilot_age_s(),
            // The server's, from the MAVLink endpoint when one runs.
            mavlink: None,
            platform_broadcast: std::mem::take(&mut self.broadcast),
        }
    }

    fn event(&mut self, time_s: f64, kind: EventKind) -> Event {
        self.event_seq += 1;
        Event { seq: self.event_seq, time_s, kind }
    }

    /// An event not derived from the vehicle's state (failsafe, authority).
    pub fn make_event(&mut self, v: &Vehicle, kind: EventKind) -> Event {
        self.event(v.time_s(), kind)
    }

    /// Hands over events drained from the vehicle (after a step, or after commands between
    /// steps); [`Self::events`] sends them.
    pub fn queue_events(&mut self, events: &[VehicleEvent]) {
        self.pending.extend(events.iter().filter_map(|e| Some((e.time_s, wire_event(&e.kind)?))));
    }

    /// The protocol events of the vehicle events handed over since the last call, in order,
    /// each at the time it happened.
    pub fn events(&mut self) -> Vec<Event> {
        let pending = std::mem::take(&mut self.pending);
        pending.into_iter().map(|(t, kind)| self.event(t, kind)).collect()
    }

    /// Applies one command (authority and dedupe are checked by the caller).
    pub fn apply(&mut self, v: &mut Vehicle, cmd: &Command) -> Result<(), Refusal> {
        // Every number in its range first (PROTOCOL.md §4.4), whatever the mode.
        cmd.check_ranges().map_err(|e| (RejectCode::InvalidArgument, e.to_string()))?;
        // The switch wins over every command that would move the helicopter, whatever the
        // hooks say.
        let moves = !matches!(
            cmd,
            Command::SetPlatformPrior { .. }
                | Command::TakeCommand
                | Command::ReleaseCommand
                | Command::Unknown
        );
        if moves && v.authority() == Authority::Manual {
            return Err((RejectCode::WrongMode, CommandError::ManualControl.to_string()));
        }
        match cmd {
            Command::SetMode { mode: ModeRequest::Assisted } | Command::Hold => {
                v.hold().map_err(|e| refusal(&e))
            }
            Command::SetMode { mode: ModeRequest::Landing } => self.hooks.land(v),
            Command::SetMode { mode: ModeRequest::Unknown } => Err((
                RejectCode::Unsupported,
                "set_mode: this vehicle knows the modes `assisted` and `landing`".into(),
            )),
            Command::GoTo { pos_in_world_m: p, yaw_rad } => {
                let yaw = yaw_rad.unwrap_or_else(|| v.target().yaw_rad);
                v.go_to(GoTo { pos_in_world_m: Vector3::new(p[0], p[1], p[2]), yaw_rad: yaw })
                    .map_err(|e| refusal(&e))
            }
            Command::Abort => self.hooks.abort(v),
            Command::SetPlatformPrior { pos_in_world_m: p, heading_rad } => {
                self.hooks.set_platform_prior(v, Vector3::new(p[0], p[1], p[2]), *heading_rad)
            }
            Command::TakeOff { height_m } => v.take_off(*height_m).map_err(|e| refusal(&e)),
            Command::TakeCommand | Command::ReleaseCommand => {
                Err((RejectCode::Unsupported, "authority is handled by the server".into()))
            }
            Command::Unknown => {
                Err((RejectCode::Unsupported, "a command kind this vehicle does not know".into()))
            }
        }
    }

    /// The failsafe's hold of the current estimated position and heading. On the ground or
    /// with the pilot in control there is nothing to hold, and nothing to do about it.
    pub fn hold(&mut self, v: &mut Vehicle) {
        v.hold().ok();
    }

    /// The commanding station's link is lost: act on the policy; returns what was done.
    ///
    /// With the pilot in control the link carried the switch too: nobody can fly the sticks
    /// any more, so the computer takes over and holds where the helicopter is.
    pub fn failsafe(&mut self, v: &mut Vehicle, policy: FailsafePolicy) -> String {
        if v.authority() == Authority::Manual {
            v.pilot_input(PilotInput { sticks: Sticks::CENTRED, manual: false });
            return "pilot link lost: the computer holds position".into();
        }
        if self.hooks.is_landing(v) {
            match policy.landing {
                LandingFailsafe::Continue => "landing continues".into(),
                LandingFailsafe::Abort => match self.hooks.abort(v) {
                    Ok(()) => "landing aborted".into(),
                    Err((_, e)) => {
                        self.hold(v);
                        format!("abort failed ({e}); holding position")
                    }
                },
            }
        } else {
            match policy.assisted {
                AssistedFailsafe::Hold => {
                    self.hold(v);
                    "holding position".into()
                }
                AssistedFailsafe::Continue => "continuing to the go-to target".into(),
            }
        }
    }
}

#[cfg(test)]
mod tests;
