//! MAVLink commands (`COMMAND_LONG`, `COMMAND_INT`, `SET_POSITION_TARGET_GLOBAL_INT`) as the
//! link's protocol commands, and the link's results as `MAV_RESULT`s. Pure functions: the
//! endpoint submits what they return through the server's command path.
//!
//! Frames: MAVLink gives geodetic positions (degrees, altitudes by its `MAV_FRAME`) and NED
//! headings in degrees; the protocol's commands are world ENU metres and radians.

use mavlink::dialects::common::*;
use nalgebra::Vector3;
use protocol::msg::{Command, CommandResult, ModeRequest, RejectCode, Telemetry};

use super::streams::custom_mode;
use crate::geo::{self, GeoConfig};

/// One command, from either form: `COMMAND_LONG`'s seven floats, or `COMMAND_INT`'s four floats,
/// integer latitude and longitude (degrees × 10⁷) and frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cmd {
    pub command: MavCmd,
    pub params: [f32; 4],
    /// Latitude and longitude in degrees (`None`: not given: NaN or 0 in `COMMAND_LONG`, 0 or
    /// `INT32_MAX` in `COMMAND_INT`).
    pub lat_lon_deg: Option<(f64, f64)>,
    /// Param 7 or `z`.
    pub z: f32,
    /// `None` for `COMMAND_LONG` (its altitudes are above mean sea level, a take-off's above
    /// the ground).
    pub frame: Option<MavFrame>,
}

impl Cmd {
    pub fn from_long(c: &COMMAND_LONG_DATA) -> Self {
        let (x, y) = (c.param5, c.param6);
        let given = x.is_finite() && y.is_finite() && !(x == 0.0 && y == 0.0);
        Self {
            command: c.command,
            params: [c.param1, c.param2, c.param3, c.param4],
            lat_lon_deg: given.then(|| (f64::from(x), f64::from(y))),
            z: c.param7,
            frame: None,
        }
    }

    pub fn from_int(c: &COMMAND_INT_DATA) -> Self {
        let given = |v: i32| v != 0 && v != i32::MAX;
        Self {
            command: c.command,
            params: [c.param1, c.param2, c.param3, c.param4],
            lat_lon_deg: (given(c.x) || given(c.y))
                .then(|| (f64::from(c.x) / 1e7, f64::from(c.y) / 1e7)),
            z: c.z,
            frame: Some(c.frame),
        }
    }
}

/// What a command asks of the endpoint.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// Answer at once (a refusal says why; `invalid` marks bad parameters, which are counted).
    Answer { result: MavResult, reason: String, invalid: bool },
    /// Submit these protocol commands in order (each only after the one before was accepted),
    /// then answer with the last one's result.
    Vehicle(Vec<Command>),
    /// Send message `id` once (`MAV_CMD_REQUEST_MESSAGE`).
    RequestMessage(u32),
    /// `MAV_CMD_SET_MESSAGE_INTERVAL`.
    SetInterval { id: u32, interval_us: i64 },
}

fn refuse(reason: impl Into<String>) -> Plan {
    Plan::Answer { result: MavResult::MAV_RESULT_DENIED, reason: reason.into(), invalid: true }
}

fn unsupported(reason: impl Into<String>) -> Plan {
    Plan::Answer {
        result: MavResult::MAV_RESULT_UNSUPPORTED,
        reason: reason.into(),
        invalid: false,
    }
}

/// What the mapping needs from the vehicle: where it is and the limits of its configuration.
#[derive(Debug, Clone, Copy)]
pub struct Context<'a> {
    pub geo: &'a GeoConfig,
    pub telemetry: Option<&'a Telemetry>,
    /// `[takeoff] max_height_m`.
    pub max_takeoff_m: f64,
}

/// A height above the ground (world z) from an altitude in `frame`.
#[expect(
    deprecated,
    reason = "ground stations still send the `_INT` frames COMMAND_INT once needed"
)]
fn world_z(z: f32, frame: Option<MavFrame>, geo: &GeoConfig) -> Result<f64, Plan> {
    let z = f64::from(z);
    match frame {
        None | Some(MavFrame::MAV_FRAME_GLOBAL) | Some(MavFrame::MAV_FRAME_GLOBAL_INT) => {
            Ok(z - geo.origin_alt_m)
        }
        // Home is on the ground (world z = 0).
        Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)
        | Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) => Ok(z),
        Some(f) => Err(Plan::Answer {
            result: MavResult::MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME,
            reason: format!("frame {f:?}: this vehicle takes global frames (AMSL or relative)"),
            invalid: true,
        }),
    }
}

fn lat_lon_ok(lat: f64, lon: f64) -> bool {
    lat.is_finite() && lon.is_finite() && lat.abs() <= 90.0 && lon.abs() <= 180.0
}

/// The go-to of a reposition: a point (absent parts: where the helicopter is) and a heading.
fn go_to(
    lat_lon: Option<(f64, f64)>,
    z: f32,
    frame: Option<MavFrame>,
    yaw_deg: Option<f32>,
    ctx: &Context<'_>,
) -> Plan {
    let here = ctx.telemetry.map(|t| t.state.pos_in_world_m);
    let (x, y) = match (lat_lon, here) {
        (Some((lat, lon)), _) if lat_lon_ok(lat, lon) => {
            let p = ctx.geo.to_world(lat, lon, 0.0);
            (p.x, p.y)
        }
        (Some((lat, lon)), _) => {
            return refuse(format!("latitude {lat}, longitude {lon}: out of range"));
        }
        (None, Some(h)) => (h[0], h[1]),
        (None, None) => return temporarily("no estimate yet"),
    };
    let z = if z.is_nan() {
        match here {
            Some(h) => h[2],
            None => return temporarily("no estimate yet"),
        }
    } else {
        match world_z(z, frame, ctx.geo) {
            Ok(z) => z,
            Err(p) => return p,
        }
    };
    let yaw_rad = match yaw_deg {
        Some(d) if d.is_finite() => Some(geo::yaw_ned_to_enu(f64::from(d).to_radians())),
        Some(d) if !d.is_nan() => return refuse(format!("yaw {d}: not a heading")),
        _ => None,
    };
    Plan::Vehicle(vec![Command::GoTo { pos_in_world_m: [x, y, z], yaw_rad }])
}

fn temporarily(reason: &str) -> Plan {
    Plan::Answer {
        result: MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        reason: reason.into(),
        invalid: false,
    }
}

/// Plans one command. Ranges are checked here where MAVLink's form has them (NaN where NaN has
/// no meaning, a take-off above `[takeoff] max_height_m`), and again by the vehicle.
#[expect(
    deprecated,
    reason = "MAVProxy still asks with REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION"
)]
pub fn plan(c: &Cmd, ctx: &Context<'_>) -> Plan {
    let [p1, p2, _p3, p4] = c.params;
    match c.command {
        MavCmd::MAV_CMD_NAV_TAKEOFF => {
            let h = match world_z(
                c.z,
                c.frame.or(Some(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT)),
                ctx.geo,
            ) {
                Ok(h) => h,
                Err(p) => return p,
            };
            if !(h.is_finite() && (0.5..=ctx.max_takeoff_m).contains(&h)) {
                return refuse(format!(
                    "take-off height {h} m: must be within [0.5, {}] m ([takeoff] max_height_m)",
                    ctx.max_takeoff_m
                ));
            }
            Plan::Vehicle(vec![Command::TakeOff { height_m: h }])
        }
        MavCmd::MAV_CMD_NAV_LAND => {
            let land = Command::SetMode { mode: ModeRequest::Landing };
            match c.lat_lon_deg {
                None => Plan::Vehicle(vec![land]),
                Some((lat, lon)) if lat_lon_ok(lat, lon) => {
                    let p = ctx.geo.to_world(lat, lon, 0.0);
                    // MAVLink gives no platform heading: keep the estimate's.
                    let heading_rad = ctx.telemetry.map_or(0.0, |t| t.state.platform_heading_rad);
                    let z = ctx.telemetry.map_or(0.0, |t| t.state.platform_pos_in_world_m[2]);
                    Plan::Vehicle(vec![
                        Command::SetPlatformPrior { pos_in_world_m: [p.x, p.y, z], heading_rad },
                        land,
                    ])
                }
                Some((lat, lon)) => {
                    refuse(format!("latitude {lat}, longitude {lon}: out of range"))
                }
            }
        }
        MavCmd::MAV_CMD_DO_REPOSITION => go_to(c.lat_lon_deg, c.z, c.frame, Some(p4), ctx),
        MavCmd::MAV_CMD_DO_SET_MODE => {
            if !p1.is_finite() || !p2.is_finite() {
                return refuse("DO_SET_MODE: base and custom mode must be numbers");
            }
            if (p1 as u32) & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as u32 == 0 {
                return refuse("DO_SET_MODE: this vehicle's modes are custom modes (MAVLINK.md)");
            }
            match p2 as u32 {
                custom_mode::ASSISTED => {
                    Plan::Vehicle(vec![Command::SetMode { mode: ModeRequest::Assisted }])
                }
                custom_mode::LANDING => {
                    Plan::Vehicle(vec![Command::SetMode { mode: ModeRequest::Landing }])
                }
                custom_mode::TAKING_OFF => {
                    refuse("take off with MAV_CMD_NAV_TAKEOFF (it needs a height)")
                }
                custom_mode::IDLE => refuse("idle is reached by landing"),
                custom_mode::MANUAL => {
                    refuse("only the safety pilot's switch gives manual control")
                }
                m => refuse(format!("custom mode {m}: unknown (MAVLINK.md lists the modes)")),
            }
        }
        MavCmd::MAV_CMD_NAV_LOITER_UNLIM => Plan::Vehicle(vec![Command::Hold]),
        MavCmd::MAV_CMD_DO_PAUSE_CONTINUE if p1 == 0.0 => Plan::Vehicle(vec![Command::Hold]),
        MavCmd::MAV_CMD_DO_PAUSE_CONTINUE => {
            unsupported("nothing to continue: send the go-to again")
        }
        MavCmd::MAV_CMD_DO_GO_AROUND => Plan::Vehicle(vec![Command::Abort]),
        MavCmd::MAV_CMD_REQUEST_MESSAGE => {
            if !((0.0..=16_777_215.0).contains(&p1)) {
                return refuse("REQUEST_MESSAGE: param 1 is a message id");
            }
            Plan::RequestMessage(p1 as u32)
        }
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
            Plan::RequestMessage(AUTOPILOT_VERSION_DATA_ID)
        }
        MavCmd::MAV_CMD_GET_HOME_POSITION => Plan::RequestMessage(HOME_POSITION_DATA_ID),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
            if !((0.0..=16_777_215.0).contains(&p1) && p2.is_finite() && p2 >= -1.0) {
                return refuse("SET_MESSAGE_INTERVAL: a message id and an interval (µs, -1 or 0)");
            }
            Plan::SetInterval { id: p1 as u32, interval_us: p2 as i64 }
        }
        other => unsupported(format!("{other:?} is not supported by this vehicle")),
    }
}

const AUTOPILOT_VERSION_DATA_ID: u32 = <AUTOPILOT_VERSION_DATA as mavlink::MessageData>::ID;
const HOME_POSITION_DATA_ID: u32 = <HOME_POSITION_DATA as mavlink::MessageData>::ID;

/// `SET_POSITION_TARGET_GLOBAL_INT` as a go-to: only a position (with or without a yaw) is
/// followed; velocity, acceleration and rate targets are not.
pub fn plan_position_target(m: &SET_POSITION_TARGET_GLOBAL_INT_DATA, ctx: &Context<'_>) -> Plan {
    use mavlink::dialects::common::PositionTargetTypemask as T;
    let pos_ignored = T::POSITION_TARGET_TYPEMASK_X_IGNORE
        | T::POSITION_TARGET_TYPEMASK_Y_IGNORE
        | T::POSITION_TARGET_TYPEMASK_Z_IGNORE;
    if m.type_mask.intersects(pos_ignored) {
        return unsupported("SET_POSITION_TARGET_GLOBAL_INT: only position targets are flown");
    }
    let yaw =
        (!m.type_mask.contains(T::POSITION_TARGET_TYPEMASK_YAW_IGNORE)).then(|| m.yaw.to_degrees());
    go_to(
        Some((f64::from(m.lat_int) / 1e7, f64::from(m.lon_int) / 1e7)),
        m.alt,
        Some(m.coordinate_frame),
        yaw,
        ctx,
    )
}

/// The link's result as a `MAV_RESULT`.
pub fn mav_result(r: &CommandResult) -> MavResult {
    if r.is_accepted() {
        return MavResult::MAV_RESULT_ACCEPTED;
    }
    match r.code {
        Some(RejectCode::InvalidArgument) => MavResult::MAV_RESULT_DENIED,
        // Another station holds command, or the vehicle's state does not allow it now: it may
        // work later.
        Some(RejectCode::WrongMode) | Some(RejectCode::NotCommander) => {
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        }
        Some(RejectCode::Unsupported) => MavResult::MAV_RESULT_UNSUPPORTED,
        _ => MavResult::MAV_RESULT_FAILED,
    }
}

/// World ENU of a NED vector (for tests and callers that have one).
pub fn ned(v: [f64; 3]) -> Vector3<f64> {
    geo::ned_to_enu(&Vector3::new(v[0], v[1], v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::fixtures;

    fn geo() -> GeoConfig {
        GeoConfig { origin_lat_deg: 47.0, origin_lon_deg: 8.0, origin_alt_m: 400.0 }
    }

    fn long(command: MavCmd, p: [f32; 7]) -> Cmd {
        Cmd::from_long(&COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    fn with<T>(f: impl FnOnce(&Context<'_>) -> T) -> T {
        let g = geo();
        let mut t = fixtures::telemetry_minimal();
        t.state.pos_in_world_m = [1.0, 2.0, 5.0];
        t.state.platform_heading_rad = 0.5;
        f(&Context { geo: &g, telemetry: Some(&t), max_takeoff_m: 20.0 })
    }

    #[test]
    fn take_off_takes_param_7_and_refuses_nan_and_too_high() {
        let nan = f32::NAN;
        with(|c| {
            let p =
                plan(&long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, nan, nan, nan, 5.0]), c);
            assert_eq!(p, Plan::Vehicle(vec![Command::TakeOff { height_m: 5.0 }]));
            for h in [nan, 25.0, 0.1, f32::INFINITY] {
                let p =
                    plan(&long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, h]), c);
                assert!(
                    matches!(
                        p,
                        Plan::Answer { result: MavResult::MAV_RESULT_DENIED, invalid: true, .. }
                    ),
                    "{h}: {p:?}"
                );
            }
        });
    }

    #[test]
    fn land_with_a_position_gives_the_platform_prior_first() {
        with(|c| {
            let g = geo().to_geodetic(&Vector3::new(12.0, 6.0, 0.0));
            let p = plan(
                &long(
                    MavCmd::MAV_CMD_NAV_LAND,
                    [0.0, 0.0, 0.0, 0.0, g.lat_deg as f32, g.lon_deg as f32, 0.0],
                ),
                c,
            );
            let Plan::Vehicle(cmds) = p else { panic!("{p:?}") };
            let Command::SetPlatformPrior { pos_in_world_m: q, heading_rad } = cmds[0] else {
                panic!()
            };
            // f32 degrees: a few decimetres.
            assert!((q[0] - 12.0).abs() < 1.0 && (q[1] - 6.0).abs() < 1.0, "{q:?}");
            assert!((heading_rad - 0.5).abs() < 1e-12);
            assert_eq!(cmds[1], Command::SetMode { mode: ModeRequest::Landing });
            let p = plan(&long(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]), c);
            assert_eq!(p, Plan::Vehicle(vec![Command::SetMode { mode: ModeRequest::Landing }]));
        });
    }

    #[test]
    fn reposition_in_the_int_form_is_exact_and_keeps_what_is_not_given() {
        with(|c| {
            let g = geo().to_geodetic(&Vector3::new(30.0, -40.0, 0.0));
            let cmd = Cmd::from_int(&COMMAND_INT_DATA {
                param1: -1.0,
                param2: 0.0,
                param3: 0.0,
                param4: 90.0,
                x: (g.lat_deg * 1e7).round() as i32,
                y: (g.lon_deg * 1e7).round() as i32,
                z: 8.0,
                command: MavCmd::MAV_CMD_DO_REPOSITION,
                target_system: 1,
                target_component: 1,
                frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
                current: 0,
                autocontinue: 0,
            });
            let Plan::Vehicle(v) = plan(&cmd, c) else { panic!() };
            let Command::GoTo { pos_in_world_m: p, yaw_rad } = v[0] else { panic!() };
            assert!(
                (p[0] - 30.0).abs() < 0.02
                    && (p[1] + 40.0).abs() < 0.02
                    && (p[2] - 8.0).abs() < 1e-9,
                "{p:?}"
            );
            // Heading 90° (east) is world yaw 0.
            assert!(yaw_rad.unwrap().abs() < 1e-9);
            let nan = f32::NAN;
            let Plan::Vehicle(v) = plan(
                &long(MavCmd::MAV_CMD_DO_REPOSITION, [-1.0, 0.0, 0.0, nan, nan, nan, 410.0]),
                c,
            ) else {
                panic!()
            };
            assert_eq!(v[0], Command::GoTo { pos_in_world_m: [1.0, 2.0, 10.0], yaw_rad: None });
        });
    }

    #[test]
    fn modes_hold_abort_and_the_unsupported() {
        with(|c| {
            let custom = f32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
            let p =
                plan(&long(MavCmd::MAV_CMD_DO_SET_MODE, [custom, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]), c);
            assert_eq!(p, Plan::Vehicle(vec![Command::SetMode { mode: ModeRequest::Landing }]));
            let p =
                plan(&long(MavCmd::MAV_CMD_DO_SET_MODE, [custom, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]), c);
            assert!(matches!(p, Plan::Answer { result: MavResult::MAV_RESULT_DENIED, .. }));
            assert_eq!(
                plan(&long(MavCmd::MAV_CMD_NAV_LOITER_UNLIM, [0.0; 7]), c),
                Plan::Vehicle(vec![Command::Hold])
            );
            assert_eq!(
                plan(&long(MavCmd::MAV_CMD_DO_GO_AROUND, [0.0; 7]), c),
                Plan::Vehicle(vec![Command::Abort])
            );
            let p = plan(&long(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, [1.0; 7]), c);
            assert!(matches!(
                p,
                Plan::Answer { result: MavResult::MAV_RESULT_UNSUPPORTED, invalid: false, .. }
            ));
            let p = plan(&long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [f32::NAN; 7]), c);
            assert!(matches!(p, Plan::Answer { invalid: true, .. }));
            assert_eq!(
                plan(&long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [33.0; 7]), c),
                Plan::RequestMessage(33)
            );
        });
    }

    #[test]
    fn results_map_to_mav_results() {
        assert_eq!(mav_result(&CommandResult::accepted(1)), MavResult::MAV_RESULT_ACCEPTED);
        let r = |c| mav_result(&CommandResult::rejected(1, c, "x"));
        assert_eq!(r(RejectCode::InvalidArgument), MavResult::MAV_RESULT_DENIED);
        assert_eq!(r(RejectCode::WrongMode), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        assert_eq!(r(RejectCode::NotCommander), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        assert_eq!(r(RejectCode::Unsupported), MavResult::MAV_RESULT_UNSUPPORTED);
    }
}
