//! The messages that cross the link, as plain data (no airside types).
//!
//! Frames: positions, velocities and accelerations in the world frame (ENU: x east, y north,
//! z up; metres, m/s, m/s²); Euler angles ZYX as `[roll, pitch, yaw]` in radians; yaw is
//! counter-clockwise from east. Vision poses are the camera in the platform frame (board centre,
//! z up, rotated by the platform heading about world z). Times are vehicle seconds (`_s`, the
//! simulation clock when simulated) unless a name says otherwise. Units are in every name.
//!
//! Every message is one variant of [`Message`], encoded as a CBOR map with a `"type"` key (see
//! `PROTOCOL.md`).

use serde::{Deserialize, Serialize};

/// A 3-vector `[x, y, z]`.
pub type Vec3 = [f64; 3];

/// Every message of the protocol. The `type` key names the variant in snake case. Decoded by
/// [`crate::codec::decode`], which reads each variant's map directly (a derived `Deserialize`
/// of the tagged enum would also take arrays where the protocol has maps).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Message {
    /// Station → vehicle, first frame on the control stream.
    Hello(Hello),
    /// Vehicle → station, the answer to a valid `hello`.
    Welcome(Welcome),
    /// Either way, in datagrams: liveness and round-trip time.
    Heartbeat(Heartbeat),
    /// Station → vehicle on the control stream.
    Command(CommandRequest),
    /// Vehicle → station on the control stream, once per command (again for a retried id).
    CommandResult(CommandResult),
    /// Vehicle → station on the control stream.
    Event(Event),
    /// Vehicle → station on the telemetry stream, 50 Hz of wall time.
    Telemetry(Box<Telemetry>),
    /// Vehicle → station on the camera stream, at a low rate.
    CameraFrame(CameraFrame),
    /// Station → vehicle in datagrams, at the pilot rate (50 Hz): the safety pilot's sticks
    /// and switch. Only the commander's are used; stale ones centre the sticks.
    Pilot(PilotSticks),
}

/// The `type` strings of [`Message`], for telling an unknown type from a malformed message.
pub const MESSAGE_TYPES: &[&str] = &[
    "hello",
    "welcome",
    "heartbeat",
    "command",
    "command_result",
    "event",
    "telemetry",
    "camera_frame",
    "pilot",
];

impl Message {
    /// The `type` string of this message.
    pub fn type_name(&self) -> &'static str {
        match self {
            Message::Hello(_) => "hello",
            Message::Welcome(_) => "welcome",
            Message::Heartbeat(_) => "heartbeat",
            Message::Command(_) => "command",
            Message::CommandResult(_) => "command_result",
            Message::Event(_) => "event",
            Message::Telemetry(_) => "telemetry",
            Message::CameraFrame(_) => "camera_frame",
            Message::Pilot(_) => "pilot",
        }
    }
}

/// The station introduces itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Must equal the vehicle's [`crate::PROTOCOL_VERSION`].
    pub version: u16,
    /// Chosen by the station at random once per process and kept across reconnects: command
    /// ids and command authority belong to it.
    pub station_id: u64,
    /// A human-readable name for logs.
    pub station_name: String,
}

/// The vehicle accepts the station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub version: u16,
    pub vehicle_name: String,
    /// Whether the vehicle is simulated (telemetry then carries the true state).
    pub simulated: bool,
    /// The station that holds command, if any.
    pub commander: Option<u64>,
    /// The highest command id of this station the vehicle remembers having applied, so a
    /// reconnecting station knows where it stands (0: none).
    pub last_command_id: u64,
    /// What this vehicle implements beyond the base protocol ([`FEATURE_PILOT`],
    /// [`FEATURE_TAKE_OFF`]); absent from older vehicles (empty).
    #[serde(default)]
    pub features: Vec<String>,
}

/// A `welcome.features` entry: the vehicle takes `pilot` datagrams.
pub const FEATURE_PILOT: &str = "pilot";
/// A `welcome.features` entry: the vehicle takes the `take_off` command.
pub const FEATURE_TAKE_OFF: &str = "take_off";

/// The safety pilot's transmitter, one sample: stick values and the autonomous/manual switch,
/// as an RC receiver would give them. Sent as a datagram (unreliable: a lost sample is better
/// replaced by the next than resent late).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PilotSticks {
    /// Per station, increasing by one per sample; the vehicle drops a sample whose `seq` is not
    /// above the last one it used from that station (reordered datagrams).
    pub seq: u64,
    /// `[roll, elevate, collective, yaw]`, each in [-1, 1] (clamped by the vehicle; NaN is
    /// centre). Roll > 0 banks right, elevate > 0 pitches nose down (forward), collective 0 is
    /// hover thrust, yaw > 0 turns left.
    pub sticks: [f64; 4],
    /// The switch: true gives the pilot control at once, false gives it back to the computer.
    pub manual: bool,
    /// The sender's session clock, milliseconds (for logs and latency; the vehicle judges
    /// staleness by its own receipt time).
    pub sent_ms: u64,
}

/// Liveness. The receiver of a heartbeat with `echo_of: None` answers at once with a heartbeat
/// whose `echo_of` is the received `seq` and `echo_sent_ms` the received `sent_ms`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub seq: u64,
    /// The sender's session clock, milliseconds since the session started.
    pub sent_ms: u64,
    pub echo_of: Option<u64>,
    pub echo_sent_ms: Option<u64>,
}

/// A command with its id. Ids are per station, start at 1 and increase by one per new
/// command; a retry repeats the id and is never applied twice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandRequest {
    pub id: u64,
    #[serde(deserialize_with = "tagged_map")]
    pub command: Command,
}

/// A tagged union (command, event kind) read only from a CBOR map with a `kind` key: serde's
/// derive would also take an array whose first element is the tag (`["hold"]`), which the
/// protocol does not allow (§3).
fn tagged_map<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    use serde::de::Error;
    let v = ciborium::Value::deserialize(d)?;
    if !v.is_map() {
        return Err(D::Error::custom("a tagged union must be a CBOR map with a text `kind`"));
    }
    v.deserialized().map_err(D::Error::custom)
}

/// The high-level mode a station may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeRequest {
    Assisted,
    Landing,
    /// A mode string this side does not know (read, not refused; the vehicle answers
    /// `unsupported`). Never sent.
    #[serde(other)]
    Unknown,
}

/// What a station can ask of the vehicle. The `kind` key names the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Command {
    /// Switch the high-level controller's mode (`landing` starts a landing).
    SetMode { mode: ModeRequest },
    /// Assisted mode: fly to a point and hold there. `yaw_rad: null` keeps the heading.
    GoTo { pos_in_world_m: Vec3, yaw_rad: Option<f64> },
    /// Hold the current estimated position and heading (assisted mode).
    Hold,
    /// Abort a landing: climb back and hold (the vehicle decides how).
    Abort,
    /// The approximate platform position and heading that a landing starts from.
    SetPlatformPrior { pos_in_world_m: Vec3, heading_rad: f64 },
    /// Ask for command authority (granted when no connected station holds it).
    TakeCommand,
    /// Give command authority up.
    ReleaseCommand,
    /// Autonomous take-off from the ground to `height_m` above it (spool-up, climb, settle,
    /// then an assisted hold). Only from the ground with the motor idle.
    TakeOff { height_m: f64 },
    /// A `kind` this side does not know (a newer station's command): read, not refused as
    /// malformed; the vehicle answers `unsupported`. Never sent.
    #[serde(other)]
    Unknown,
}

/// The ranges of the commands' numbers (PROTOCOL.md §4.4); a value outside is rejected
/// `invalid_argument`.
pub mod limits {
    /// `|x|` and `|y|` of a position (world ENU), metres.
    pub const MAX_HORIZONTAL_M: f64 = 10_000.0;
    /// `z` of a position, metres.
    pub const MIN_Z_M: f64 = -10.0;
    pub const MAX_Z_M: f64 = 1_000.0;
    /// `|yaw_rad|` and `|heading_rad|`: any heading, written either way round.
    pub const MAX_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI;
    /// `take_off.height_m` (a vehicle may allow less above: its `[takeoff] max_height_m`).
    pub const MIN_TAKEOFF_M: f64 = 0.5;
    pub const MAX_TAKEOFF_M: f64 = 100.0;
}

fn check_position(what: &str, p: &Vec3) -> Result<(), String> {
    use limits::*;
    let ok = p.iter().all(|v| v.is_finite())
        && p[0].abs() <= MAX_HORIZONTAL_M
        && p[1].abs() <= MAX_HORIZONTAL_M
        && (MIN_Z_M..=MAX_Z_M).contains(&p[2]);
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{what} {p:?}: must be finite with |x|, |y| <= {MAX_HORIZONTAL_M} m and \
             {MIN_Z_M} <= z <= {MAX_Z_M} m"
        ))
    }
}

fn check_angle(what: &str, a: f64) -> Result<(), String> {
    let max = limits::MAX_ANGLE_RAD;
    if a.is_finite() && a.abs() <= max {
        Ok(())
    } else {
        Err(format!("{what} {a}: must be finite within [-{max:.6}, {max:.6}] rad (±2π)"))
    }
}

impl Command {
    /// Whether this command needs command authority.
    pub fn needs_authority(&self) -> bool {
        !matches!(self, Command::TakeCommand | Command::ReleaseCommand)
    }

    /// Checks every number against [`limits`]; the error names the field and the value.
    pub fn check_ranges(&self) -> Result<(), String> {
        match self {
            Command::GoTo { pos_in_world_m, yaw_rad } => {
                check_position("go_to pos_in_world_m", pos_in_world_m)?;
                yaw_rad.map_or(Ok(()), |y| check_angle("go_to yaw_rad", y))
            }
            Command::SetPlatformPrior { pos_in_world_m, heading_rad } => {
                check_position("set_platform_prior pos_in_world_m", pos_in_world_m)?;
                check_angle("set_platform_prior heading_rad", *heading_rad)
            }
            Command::TakeOff { height_m } => {
                let (lo, hi) = (limits::MIN_TAKEOFF_M, limits::MAX_TAKEOFF_M);
                if height_m.is_finite() && (lo..=hi).contains(height_m) {
                    Ok(())
                } else {
                    Err(format!("take_off height_m {height_m}: must be within [{lo}, {hi}] m"))
                }
            }
            Command::SetMode { .. }
            | Command::Hold
            | Command::Abort
            | Command::TakeCommand
            | Command::ReleaseCommand
            | Command::Unknown => Ok(()),
        }
    }
}

/// How a command ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Accepted,
    Rejected,
    /// An outcome string this side does not know: read as not accepted. Never sent.
    #[serde(other)]
    Unknown,
}

/// Why a command was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectCode {
    /// Another station holds command authority, or this one does not.
    NotCommander,
    /// An argument is out of range or not finite.
    InvalidArgument,
    /// The command makes no sense in the current mode or step.
    WrongMode,
    /// The vehicle does not implement this command (yet).
    Unsupported,
    /// The id is older than the vehicle's remembered window: it may have been applied already.
    StaleId,
    /// The station gave up waiting (client side only, never sent by the vehicle).
    Timeout,
    /// A code this side does not know (a newer vehicle's): read as a rejection for a reason
    /// given in `reason`. Never sent.
    #[serde(other)]
    Unknown,
}

/// The vehicle's answer to one command id.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandResult {
    pub id: u64,
    pub outcome: Outcome,
    pub code: Option<RejectCode>,
    /// Human-readable reason, empty when accepted.
    pub reason: String,
    /// True when this answers a repeated id: the command was not applied again.
    pub duplicate: bool,
}

impl CommandResult {
    pub fn accepted(id: u64) -> Self {
        Self { id, outcome: Outcome::Accepted, code: None, reason: String::new(), duplicate: false }
    }
    pub fn rejected(id: u64, code: RejectCode, reason: impl Into<String>) -> Self {
        Self {
            id,
            outcome: Outcome::Rejected,
            code: Some(code),
            reason: reason.into(),
            duplicate: false,
        }
    }
    pub fn is_accepted(&self) -> bool {
        self.outcome == Outcome::Accepted
    }
}

/// The vehicle's high-level mode as telemetry reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeWire {
    Assisted,
    Landing,
    /// On the ground, motor at idle.
    Idle,
    /// Autonomous take-off in progress.
    TakingOff,
    /// The safety pilot flies (the switch is in manual).
    Manual,
    /// Any other mode a newer vehicle reports (any unknown string decodes to this).
    #[serde(other)]
    Other,
}

/// Who flies the helicopter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlWire {
    /// The flight computer (autonomous: the mode says what it does).
    #[default]
    Computer,
    /// The safety pilot, through the switch.
    Pilot,
    /// Any other value a newer vehicle reports.
    #[serde(other)]
    Other,
}

/// Something that happened on the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Increases by one per event of this vehicle process.
    pub seq: u64,
    pub time_s: f64,
    #[serde(deserialize_with = "tagged_map")]
    pub kind: EventKind,
}

/// The kinds of [`Event`]. The `kind` key names the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    ModeChanged {
        from: ModeWire,
        to: ModeWire,
        /// Why, when it was not a command: a landing's end (`landed`, `gave up: …`,
        /// `aborted: …`), the pilot's switch. Empty otherwise; absent from older vehicles.
        #[serde(default)]
        reason: String,
    },
    /// The landing step (reference height above the platform) changed.
    StepChanged {
        from_rh_m: f64,
        to_rh_m: f64,
    },
    /// The vision system stopped seeing the platform.
    TargetLost,
    /// The vision system sees the platform (again).
    TargetFound,
    Touchdown {
        vz_mps: f64,
        on_platform: bool,
    },
    /// The commanding station's link was lost; `action` is what the vehicle does about it.
    Failsafe {
        action: String,
    },
    /// Command authority changed hands (`null`: nobody).
    CommanderChanged {
        commander: Option<u64>,
    },
    /// A kind this side does not know (a newer vehicle's event): read and ignored, not refused
    /// as malformed. Never sent.
    #[serde(other)]
    Unknown,
}

/// The estimated state the controllers fly on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateEstimate {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub acc_in_world_mps2: Vec3,
    /// `[roll, pitch, yaw]`, ZYX.
    pub euler_rad: Vec3,
    pub euler_rate_radps: Vec3,
    /// Standard deviation of the position (square roots of the covariance diagonal).
    pub pos_std_m: Vec3,
    /// Standard deviation of the helicopter's position relative to the platform.
    pub rel_pos_std_m: Vec3,
    pub platform_pos_in_world_m: Vec3,
    pub platform_heading_rad: f64,
    /// Whether the platform above is an estimate (from a prior or a vision fix) or only the
    /// placeholder the filter starts with (then a landing is refused). Absent from older
    /// vehicles: true.
    #[serde(default = "yes")]
    pub platform_known: bool,
}

fn yes() -> bool {
    true
}

/// Where the low-level controller is taking the helicopter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceWire {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub yaw_rad: f64,
}

/// A GPS fix delivered to the estimator since the previous telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpsSample {
    pub valid_at_s: f64,
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
}

/// A vision pose delivered to the estimator since the previous telemetry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisionSample {
    pub valid_at_s: f64,
    /// The camera's position in the platform frame.
    pub camera_in_platform_m: Vec3,
    /// The rotation platform_from_camera as a unit quaternion `[w, x, y, z]`.
    pub platform_from_camera_wxyz: [f64; 4],
    /// Standard deviation of the translation (square roots of the covariance diagonal).
    pub pos_std_m: Vec3,
    pub corners: u32,
    pub reprojection_rms_px: f64,
}

/// The landing algorithm's state (paper, Algorithm 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LandingStep {
    /// Reference height above the platform.
    pub rh_m: f64,
    /// Horizontal distance between the helicopter and the platform.
    pub d_m: f64,
    /// Helicopter speed.
    pub s_mps: f64,
    /// Actual height above the platform minus `rh_m`, absolute.
    pub a_m: f64,
    /// The thresholds of the current step, `null` after the last step.
    pub d_max_m: Option<f64>,
    pub s_max_mps: Option<f64>,
    pub a_max_m: Option<f64>,
    /// Why the step cannot advance now (empty when it can or has ended).
    pub blocked_by: String,
}

/// Counts of what the estimator did with one source's measurements.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceCountsWire {
    pub fused: u64,
    pub rejected_gate: u64,
    pub rejected_invalid: u64,
    pub rejected_stale: u64,
}

/// The estimator's diagnostics.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorDiagnostics {
    pub gps: SourceCountsWire,
    pub compass: SourceCountsWire,
    pub vision: SourceCountsWire,
    pub last_vision_s: Option<f64>,
    pub last_rejection: Option<String>,
}

/// The simulated truth, present only when the vehicle is simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueState {
    pub pos_in_world_m: Vec3,
    pub vel_in_world_mps: Vec3,
    pub euler_rad: Vec3,
    pub platform_pos_in_world_m: Vec3,
    pub platform_heading_rad: f64,
    pub wind_in_world_mps: Vec3,
    pub points_in_contact: u8,
    pub on_platform: bool,
    pub touchdown_at_s: Option<f64>,
}

/// One telemetry sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Increases by one per sample of this vehicle process.
    pub seq: u64,
    /// Vehicle time of the sample.
    pub time_s: f64,
    /// The vehicle's wall clock when the sample was encoded, microseconds since the Unix
    /// epoch (for latency measurements only).
    pub wall_time_us: u64,
    pub mode: ModeWire,
    pub state: StateEstimate,
    pub reference: ReferenceWire,
    /// The landing state when landing, else `null`.
    pub landing: Option<LandingStep>,
    /// Whether the vehicle considers itself landed (on the ground, settled).
    pub landed: bool,
    /// GPS fixes delivered since the previous sample (may be empty; at most 64).
    pub gps: Vec<GpsSample>,
    /// Vision poses delivered since the previous sample (may be empty; at most 64).
    pub vision: Vec<VisionSample>,
    pub diagnostics: EstimatorDiagnostics,
    pub truth: Option<TrueState>,
    /// The station that holds command, if any.
    pub commander: Option<u64>,
    /// Stations connected now.
    pub stations: u32,
    /// Who flies now: the computer or the safety pilot (absent from older vehicles: computer).
    #[serde(default)]
    pub control: ControlWire,
    /// Vehicle seconds since the last pilot sample the vehicle used (`null`: none yet). Above
    /// the vehicle's `stale_after_s` the pilot's sticks count as centred.
    #[serde(default)]
    pub pilot_age_s: Option<f64>,
}

/// A downscaled camera image with the corners the vision system found in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    pub seq: u64,
    pub time_s: f64,
    pub width_px: u32,
    pub height_px: u32,
    /// Row-major 8-bit grayscale, `width_px * height_px` bytes (a CBOR byte string).
    #[serde(with = "serde_bytes")]
    pub gray8: Vec<u8>,
    /// The factor the full image was reduced by.
    pub downscale: u32,
    /// Detected corners in this image's pixels `[u, v]` (x right, y down).
    pub corners_px: Vec<[f64; 2]>,
}

/// A filled-in telemetry sample for this crate's tests.
#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    pub fn telemetry() -> Telemetry {
        let v = [1.0, 2.0, 3.0];
        Telemetry {
            seq: 1,
            time_s: 0.5,
            wall_time_us: 0,
            mode: ModeWire::Assisted,
            state: StateEstimate {
                pos_in_world_m: v,
                vel_in_world_mps: v,
                acc_in_world_mps2: v,
                euler_rad: v,
                euler_rate_radps: v,
                pos_std_m: v,
                rel_pos_std_m: v,
                platform_pos_in_world_m: v,
                platform_heading_rad: 0.5,
                platform_known: true,
            },
            reference: ReferenceWire { pos_in_world_m: v, vel_in_world_mps: v, yaw_rad: 0.0 },
            landing: None,
            landed: false,
            gps: Vec::new(),
            vision: Vec::new(),
            diagnostics: EstimatorDiagnostics::default(),
            truth: None,
            commander: None,
            stations: 1,
            control: ControlWire::Computer,
            pilot_age_s: None,
        }
    }
}
