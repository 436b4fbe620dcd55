//! `gcs headless`: connect, take command, optionally take off, fly a sequence of goals (go-tos and a landing) through
//! the protocol, print every telemetry sample, event and command result as one JSON line on
//! stdout, and end when the goal is reached. With `observe` it only watches: it never takes
//! command nor sends a command, and prints telemetry and events until its timeout (for a script
//! that checks what another station, say a MAVLink one, makes the vehicle do).
//!
//! Positions are world ENU metres. The printed lines are the wire messages in JSON
//! (`{"type":"telemetry",...}`, `{"type":"event",...}`, `{"type":"command_result",...}`).

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use protocol::client::{Client, ClientError, ClientOptions, Notice};
use protocol::msg::{Command, EventKind, Message, ModeRequest, ModeWire, Telemetry};

/// One step of the plan.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// Fly to this world position and settle there.
    GoTo([f64; 3]),
    /// Land (set mode landing) and wait until landed.
    Land,
}

/// What ends the run once the goals are done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Until {
    /// When every goal is reached.
    Done,
    /// When the vehicle reports it has landed.
    Landed,
}

/// The plan and how to reach the vehicle.
#[derive(Debug, Clone)]
pub struct HeadlessArgs {
    pub connect: SocketAddr,
    pub auth_dir: PathBuf,
    pub goals: Vec<Goal>,
    /// Sent before the goals: the approximate platform position (world ENU metres) and
    /// heading (radians) a landing starts from.
    pub platform_prior: Option<([f64; 3], f64)>,
    /// Take off to this height (metres above the ground) before the goals; the vehicle must
    /// stand on the ground, motor idle.
    pub takeoff_m: Option<f64>,
    pub until: Until,
    /// Give up after this long (wall time).
    pub timeout: Duration,
    /// A go-to is reached within this distance (metres) and below 0.3 m/s.
    pub tolerance_m: f64,
    /// Print every n-th telemetry sample (1: all; 0: none).
    pub print_every: u64,
    pub station_name: String,
    /// Watch only (no goals, take-off, prior or `until`): never take command, and end at
    /// `timeout`, which is then the run's planned length rather than a failure.
    pub observe: bool,
}

/// How a run ended; [`HeadlessError::exit_code`] gives the process exit status (the convention
/// of [`recorder::exit`]).
#[derive(Debug, thiserror::Error)]
pub enum HeadlessError {
    #[error("{0}")]
    BadArgs(String),
    /// The identity files cannot be read, or the vehicle refuses them.
    #[error("auth: {0}")]
    Auth(String),
    #[error("cannot reach the vehicle: {0}")]
    Unreachable(String),
    #[error("the vehicle rejected `{command}`: {reason}")]
    Rejected { command: String, reason: String },
    /// The landing ended without landing: it gave up, or was aborted.
    #[error("the landing ended without landing: {0}")]
    LandingEnded(String),
    #[error("timed out after {0:?} before the goal was reached")]
    Timeout(Duration),
    #[error("output: {0}")]
    Io(#[from] std::io::Error),
}

impl HeadlessError {
    /// 1 the goal was not reached (a command rejected, a landing that gave up or was aborted,
    /// the timeout), 2 bad arguments or identities, 3 the vehicle unreachable, the link lost or
    /// the output unwritable.
    pub fn exit_code(&self) -> u8 {
        use recorder::exit::Status;
        match self {
            HeadlessError::BadArgs(_) | HeadlessError::Auth(_) => Status::BadInput,
            HeadlessError::Rejected { .. }
            | HeadlessError::LandingEnded(_)
            | HeadlessError::Timeout(_) => Status::NotReached,
            HeadlessError::Unreachable(_) | HeadlessError::Io(_) => Status::Failed,
        }
        .code()
    }
}

/// The highest `--takeoff` accepted here: the vehicle's default `[takeoff] max_height_m` (a
/// vehicle configured lower refuses with `invalid_argument`).
pub const TAKEOFF_MAX_M: f64 = 100.0;
/// The lowest take-off the vehicle flies.
pub const TAKEOFF_MIN_M: f64 = 0.5;

/// Checks a `--takeoff` height.
pub fn check_takeoff(h: f64) -> Result<f64, String> {
    if h.is_finite() && (TAKEOFF_MIN_M..=TAKEOFF_MAX_M).contains(&h) {
        Ok(h)
    } else {
        Err(format!(
            "--takeoff {h}: must be a height in metres within [{TAKEOFF_MIN_M}, {TAKEOFF_MAX_M}]"
        ))
    }
}

/// Parses `x,y,z,heading_deg` (metres, world ENU; degrees counter-clockwise from east) into
/// a position and a heading in radians.
pub fn parse_prior(s: &str) -> Result<([f64; 3], f64), String> {
    let (xyz, h) =
        s.rsplit_once(',').ok_or_else(|| format!("`{s}`: expected x,y,z,heading_deg"))?;
    let p = parse_point(xyz).map_err(|_| format!("`{s}`: expected x,y,z,heading_deg"))?;
    let h: f64 = h.trim().parse().map_err(|_| format!("`{h}` in `{s}` is not a number"))?;
    if !h.is_finite() {
        return Err(format!("`{h}` in `{s}` is not finite"));
    }
    Ok((p, h.to_radians()))
}

/// Parses `x,y,z` (metres, world ENU).
pub fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("`{s}`: expected x,y,z in metres"));
    }
    let mut p = [0.0; 3];
    for (i, t) in parts.iter().enumerate() {
        let v: f64 = t.parse().map_err(|_| format!("`{t}` in `{s}` is not a number"))?;
        if !v.is_finite() {
            return Err(format!("`{t}` in `{s}` is not finite"));
        }
        p[i] = v;
    }
    Ok(p)
}

struct Printer<W: Write> {
    out: W,
    every: u64,
    seen: u64,
}

/// The JSON line printed instead of a message that cannot be written as JSON: `{"type":
/// "error", "reason": ...}`, escaped whatever the reason holds.
pub fn error_line(reason: &str) -> String {
    serde_json::json!({ "type": "error", "reason": reason }).to_string()
}

impl<W: Write> Printer<W> {
    fn line(&mut self, m: &Message) -> Result<(), HeadlessError> {
        match serde_json::to_string(m) {
            Ok(s) => writeln!(self.out, "{s}")?,
            Err(e) => writeln!(self.out, "{}", error_line(&e.to_string()))?,
        }
        Ok(())
    }

    fn telemetry(&mut self, t: &Arc<Telemetry>) -> Result<(), HeadlessError> {
        self.seen += 1;
        if self.every > 0 && self.seen.is_multiple_of(self.every) {
            self.line(&Message::Telemetry(Box::new((**t).clone())))?;
        }
        Ok(())
    }
}

/// Gives command authority back at the end of a successful run, so the vehicle does not see
/// its commander vanish (which would trigger the link-loss failsafe).
async fn release<W: Write>(client: &Client, p: &mut Printer<W>) -> Result<(), HeadlessError> {
    match client.command(Command::ReleaseCommand).await {
        Ok(r) => p.line(&Message::CommandResult(r)),
        Err(e) => Err(HeadlessError::Unreachable(e.to_string())),
    }
}

fn reached(t: &Telemetry, p: &[f64; 3], tol: f64) -> bool {
    let s = &t.state;
    let d = (0..3).map(|i| (s.pos_in_world_m[i] - p[i]).powi(2)).sum::<f64>().sqrt();
    let v = s.vel_in_world_mps.iter().map(|x| x * x).sum::<f64>().sqrt();
    d <= tol && v < 0.3
}

/// Runs the plan; `Ok(())` when the goal is reached.
pub async fn run<W: Write>(a: &HeadlessArgs, out: W) -> Result<(), HeadlessError> {
    if let Some(h) = a.takeoff_m {
        check_takeoff(h).map_err(HeadlessError::BadArgs)?;
    }
    if a.observe
        && (!a.goals.is_empty()
            || a.takeoff_m.is_some()
            || a.platform_prior.is_some()
            || a.until != Until::Done)
    {
        return Err(HeadlessError::BadArgs(
            "--observe only watches: no --takeoff, --goto, --land, --platform-prior or --until"
                .into(),
        ));
    }
    if !a.observe && a.goals.is_empty() && a.until == Until::Done && a.takeoff_m.is_none() {
        return Err(HeadlessError::BadArgs(
            "nothing to do: give --takeoff, --goto, --land or --until landed".into(),
        ));
    }
    if !(a.tolerance_m.is_finite() && a.tolerance_m > 0.0) {
        return Err(HeadlessError::BadArgs(format!(
            "--tolerance {}: must be positive",
            a.tolerance_m
        )));
    }
    let tls = protocol::tls::client_config_from_dir(&a.auth_dir)
        .map_err(|e| HeadlessError::Auth(format!("{}: {e}", a.auth_dir.display())))?;
    let mut opts = ClientOptions::new(a.connect, tls);
    opts.station_name = a.station_name.clone();
    let client = Client::start(opts).map_err(|e| HeadlessError::Unreachable(e.to_string()))?;
    let deadline = tokio::time::Instant::now() + a.timeout;
    let result = if a.observe {
        // A watch ends at its deadline, by itself: only a link never made is a failure.
        Ok(watch(&client, a, out, deadline).await)
    } else {
        tokio::time::timeout_at(deadline, drive(&client, a, out)).await
    };
    let connected = matches!(client.status(), protocol::client::LinkStatus::Connected(_));
    client.close().await;
    match result {
        Ok(r) => r,
        // Never connected in all that time: the vehicle is unreachable, not slow.
        Err(_) if !connected => Err(HeadlessError::Unreachable(format!(
            "no connection to {} within --timeout {:?}",
            a.connect, a.timeout
        ))),
        Err(_) => Err(HeadlessError::Timeout(a.timeout)),
    }
}

async fn connected(client: &Client, a: &HeadlessArgs, wait: Duration) -> Result<(), HeadlessError> {
    match client.wait_connected(wait).await {
        Ok(_) => Ok(()),
        Err(ClientError::AuthRefused(why)) => Err(HeadlessError::Auth(format!(
            "the vehicle refused the operator identity in {} (or its certificate does not match the pinned vehicle.crt): {why}",
            a.auth_dir.display()
        ))),
        Err(e) => Err(HeadlessError::Unreachable(e.to_string())),
    }
}

/// `observe`: prints what the vehicle sends until `deadline`; `Ok` then, once connected. A link
/// lost meanwhile is retried by the client (the samples resume), as a watcher would want.
async fn watch<W: Write>(
    client: &Client,
    a: &HeadlessArgs,
    out: W,
    deadline: tokio::time::Instant,
) -> Result<(), HeadlessError> {
    let mut p = Printer { out, every: a.print_every, seen: 0 };
    let mut notices = client.subscribe();
    let mut tel = client.subscribe_telemetry();
    let wait = deadline.saturating_duration_since(tokio::time::Instant::now());
    connected(client, a, wait.min(Duration::from_secs(15))).await?;
    let printing = async {
        loop {
            let t = next_telemetry(&mut tel, &mut notices, &mut p).await?;
            p.telemetry(&t)?;
        }
    };
    tokio::time::timeout_at(deadline, printing).await.unwrap_or(Ok(()))
}

/// The next telemetry sample (skipping over a lag), printing the vehicle's events that arrive
/// before it.
async fn next_telemetry<W: Write>(
    tel: &mut tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
    notices: &mut tokio::sync::broadcast::Receiver<Notice>,
    p: &mut Printer<W>,
) -> Result<Arc<Telemetry>, HeadlessError> {
    loop {
        tokio::select! {
            t = tel.recv() => match t {
                Ok(t) => return Ok(t),
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => {
                    return Err(HeadlessError::Unreachable("the client stopped".into()));
                }
            },
            n = notices.recv() => {
                if let Ok(Notice::Event(e)) = n {
                    p.line(&Message::Event(e))?;
                }
            }
        }
    }
}

async fn drive<W: Write>(client: &Client, a: &HeadlessArgs, out: W) -> Result<(), HeadlessError> {
    let mut p = Printer { out, every: a.print_every, seen: 0 };
    let mut notices = client.subscribe();
    let mut tel = client.subscribe_telemetry();
    connected(client, a, Duration::from_secs(15)).await?;
    let send = |c: Command| async move {
        let name = format!("{c:?}");
        match client.command(c).await {
            Ok(r) if r.is_accepted() => Ok(r),
            Ok(r) => Err(HeadlessError::Rejected {
                command: name,
                reason: format!("{:?}: {}", r.code, r.reason),
            }),
            Err(e) => Err(HeadlessError::Unreachable(e.to_string())),
        }
    };
    let r = send(Command::TakeCommand).await?;
    p.line(&Message::CommandResult(r))?;
    if let Some((pos_in_world_m, heading_rad)) = a.platform_prior {
        let r = send(Command::SetPlatformPrior { pos_in_world_m, heading_rad }).await?;
        p.line(&Message::CommandResult(r))?;
    }

    if let Some(height_m) = a.takeoff_m {
        let r = send(Command::TakeOff { height_m }).await?;
        p.line(&Message::CommandResult(r))?;
        // The take-off ends in an assisted hold at the height: wait for it.
        loop {
            let t = next_telemetry(&mut tel, &mut notices, &mut p).await?;
            p.telemetry(&t)?;
            if t.mode == ModeWire::Assisted {
                break;
            }
        }
    }

    let mut goals = a.goals.iter().peekable();
    let mut current: Option<Goal> = None;
    // Whether the landing of the current goal has been seen under way (telemetry).
    let mut landing_seen = false;
    loop {
        if current.is_none() {
            match goals.next() {
                Some(g) => {
                    let cmd = match g {
                        Goal::GoTo(pt) => Command::GoTo { pos_in_world_m: *pt, yaw_rad: None },
                        Goal::Land => Command::SetMode { mode: ModeRequest::Landing },
                    };
                    let r = send(cmd).await?;
                    p.line(&Message::CommandResult(r))?;
                    current = Some(g.clone());
                }
                None => {
                    if a.until == Until::Done {
                        // Only a take-off (or nothing): done once it is.
                        release(client, &mut p).await?;
                        return Ok(());
                    }
                    // `--until landed` without a landing of our own: wait for one.
                    current = Some(Goal::Land);
                }
            }
        }
        tokio::select! {
            t = tel.recv() => match t {
                Ok(t) => {
                    p.telemetry(&t)?;
                    if matches!(current, Some(Goal::Land)) {
                        landing_seen |= t.mode == ModeWire::Landing;
                        // Neither landing nor landed any more: it gave up or was aborted. The
                        // event with the reason travels apart from the telemetry and may come
                        // a moment later: wait a little for it (an older vehicle sends none).
                        if landing_seen && t.mode != ModeWire::Landing && !t.landed {
                            let mut why = format!("the vehicle is in mode {:?}", t.mode);
                            let until = tokio::time::Instant::now() + Duration::from_secs(1);
                            while let Ok(Ok(n)) = tokio::time::timeout_at(until, notices.recv()).await {
                                if let Notice::Event(e) = n {
                                    let reason = match &e.kind {
                                        EventKind::ModeChanged {
                                            from: ModeWire::Landing, reason, ..
                                        } if !reason.is_empty() => Some(reason.clone()),
                                        _ => None,
                                    };
                                    p.line(&Message::Event(e))?;
                                    if let Some(r) = reason {
                                        why = r;
                                        break;
                                    }
                                }
                            }
                            return Err(HeadlessError::LandingEnded(why));
                        }
                    }
                    let done = match &current {
                        Some(Goal::GoTo(pt)) => reached(&t, pt, a.tolerance_m),
                        Some(Goal::Land) => t.landed,
                        None => false,
                    };
                    if done {
                        if goals.peek().is_none() && matches!(current, Some(Goal::Land)) {
                            release(client, &mut p).await?;
                            return Ok(());
                        }
                        current = None;
                        landing_seen = false;
                    }
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => {
                    return Err(HeadlessError::Unreachable("the client stopped".into()));
                }
            },
            n = notices.recv() => {
                if let Ok(Notice::Event(e)) = n {
                    if let EventKind::ModeChanged { from: ModeWire::Landing, to, reason } = &e.kind
                        && *to != ModeWire::Idle
                        && matches!(current, Some(Goal::Land))
                    {
                        // Ends the run at once, with the vehicle's reason.
                        let why = if reason.is_empty() { format!("now {to:?}") } else { reason.clone() };
                        p.line(&Message::Event(e))?;
                        return Err(HeadlessError::LandingEnded(why));
                    }
                    p.line(&Message::Event(e))?;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quotes, backslashes, newlines and control characters in an error stay inside one valid
    /// JSON line.
    #[test]
    fn an_error_line_is_valid_json_whatever_the_reason_holds() {
        let reason = "bad \"key\" at C:\\dir\nnext line\t\u{1}\u{7f} ünïcödé {}";
        let line = error_line(reason);
        assert!(!line.contains('\n'), "{line}");
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["type"], "error");
        assert_eq!(v["reason"], reason);
    }
}
