//! The station's picture of the vehicle and the link, fed by [`Inbound`] items from the network
//! side: the latest telemetry, the tracks, the landing-step history, events, the camera image,
//! link statistics and alerts. Pure state: time comes in as `now_s`, seconds on the station's
//! monotonic clock, so tests drive it without a wall clock.
//!
//! Frames: as in [`protocol::msg`] (world ENU metres, Euler ZYX radians).

use std::collections::VecDeque;
use std::sync::Arc;

use protocol::client::LinkStatus;
use protocol::{CameraFrame, Event, EventKind, Telemetry, Welcome};

use crate::channels::Inbound;
use crate::tracks::Tracks;

/// How many events and steps the station keeps for display.
const EVENT_LOG: usize = 200;
/// An alert stays on screen this long (a link-loss alert: as long as the loss, see
/// [`Station::expire_alerts`]).
pub const ALERT_SECONDS: f64 = 8.0;
/// Telemetry older than this (station clock) counts as silence.
pub const SILENCE_S: f64 = 1.0;

/// A change of the landing step, from the vehicle's event.
#[derive(Debug, Clone, PartialEq)]
pub struct StepChange {
    pub time_s: f64,
    pub from_rh_m: f64,
    pub to_rh_m: f64,
}

/// Where the helicopter touched down relative to the platform centre, as in the paper's Fig. 8
/// (platform frame, metres): from the truth in simulation, else from the estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Touchdown {
    pub time_s: f64,
    pub offset_in_platform_m: [f64; 2],
    pub vz_mps: f64,
    pub on_platform: bool,
}

/// What kind of alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlertKind {
    LinkLost,
    Reconnected,
    Vehicle,
}

/// A non-modal notice shown for [`ALERT_SECONDS`], or for as long as the link is lost.
#[derive(Debug, Clone, PartialEq)]
pub struct Alert {
    pub kind: AlertKind,
    pub text: String,
    pub since_s: f64,
}

/// The link as the station sees it, for the link panel.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkView {
    Starting,
    Connecting { attempt: u32, last_error: Option<String>, auth_refused: bool },
    Connected,
    Lost { reason: String, auth_refused: bool },
    Closed,
    Fatal(String),
}

/// Counts for the loss figure: telemetry sequence numbers received and skipped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LossCounter {
    pub received: u64,
    pub missed: u64,
    last_seq: Option<u64>,
}

impl LossCounter {
    fn on_seq(&mut self, seq: u64) {
        match self.last_seq {
            // A smaller number means the vehicle restarted: count afresh from it.
            Some(last) if seq > last => self.missed += seq - last - 1,
            _ => {}
        }
        self.received += 1;
        self.last_seq = Some(seq);
    }

    /// The fraction of samples lost so far, 0..1.
    pub fn fraction(&self) -> f64 {
        let total = self.received + self.missed;
        if total == 0 { 0.0 } else { self.missed as f64 / total as f64 }
    }
}

/// Everything the panels read.
#[derive(Debug, Default)]
pub struct Station {
    pub tracks: Tracks,
    pub latest: Option<Arc<Telemetry>>,
    pub welcome: Option<Welcome>,
    pub station_id: Option<u64>,
    pub link: LinkViewState,
    pub loss: LossCounter,
    /// Station time of the last telemetry.
    pub last_heard_s: Option<f64>,
    /// Telemetry age from its vehicle wall-clock stamp to its arrival, microseconds (one-way,
    /// meaningful when both clocks agree, as with the embedded vehicle).
    pub latency_us: Option<i64>,
    pub steps: VecDeque<StepChange>,
    pub events: VecDeque<(f64, String)>,
    pub touchdowns: Vec<Touchdown>,
    pub camera: Option<Arc<CameraFrame>>,
    pub alerts: Vec<Alert>,
    /// The last command's round trip (press to the vehicle's result), seconds: the link's
    /// round trip plus the vehicle's handling.
    pub command_round_trip_s: Option<f64>,
    /// The commander as last reported by telemetry or an event.
    pub commander: Option<u64>,
    /// Station time the link was lost at, while it is (cleared when it is back).
    pub link_lost_since_s: Option<f64>,
}

/// The link view plus what it takes to tell a reconnection from a first connection.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkViewState {
    pub view: LinkView,
    pub ever_connected: bool,
    pub connections: u32,
}

impl Default for LinkViewState {
    fn default() -> Self {
        Self { view: LinkView::Starting, ever_connected: false, connections: 0 }
    }
}

/// The wall clock in microseconds since the Unix epoch (0 if the clock is before it).
pub fn wall_clock_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX))
}

impl Station {
    /// Applies one item from the network side at station time `now_s`; `wall_us` is the
    /// station's wall clock for the latency figure.
    pub fn ingest(&mut self, item: Inbound, now_s: f64, wall_us: u64) {
        match item {
            Inbound::StationId(id) => self.station_id = Some(id),
            Inbound::Status(s) => self.on_status(s, now_s),
            Inbound::Telemetry(t) => self.on_telemetry(t, now_s, wall_us),
            Inbound::Event(e) => self.on_event(e, now_s),
            Inbound::Camera(f) => self.camera = Some(f),
            // Command results belong to the command panel; the app routes them there.
            Inbound::CommandResult { .. } => {}
            Inbound::Fatal(why) => self.link.view = LinkView::Fatal(why),
        }
    }

    fn alert(&mut self, kind: AlertKind, text: String, now_s: f64) {
        self.alerts.push(Alert { kind, text, since_s: now_s });
    }

    fn on_status(&mut self, s: LinkStatus, now_s: f64) {
        let was_connected = self.link.view == LinkView::Connected;
        let new = match s {
            LinkStatus::Connecting { attempt } => {
                let (last_error, auth_refused) = match &self.link.view {
                    LinkView::Lost { reason, auth_refused } => {
                        (Some(reason.clone()), *auth_refused)
                    }
                    LinkView::Connecting { last_error, auth_refused, .. } => {
                        (last_error.clone(), *auth_refused)
                    }
                    _ => (None, false),
                };
                LinkView::Connecting { attempt, last_error, auth_refused }
            }
            LinkStatus::Connected(w) => {
                // The loss is over: its alert gives way to the reconnection's.
                self.link_lost_since_s = None;
                self.alerts.retain(|a| a.kind != AlertKind::LinkLost);
                if self.link.ever_connected {
                    self.alert(
                        AlertKind::Reconnected,
                        format!("link re-established with {}", w.vehicle_name),
                        now_s,
                    );
                }
                self.link.ever_connected = true;
                self.link.connections += 1;
                self.commander = w.commander;
                self.welcome = Some(*w);
                LinkView::Connected
            }
            LinkStatus::Lost { reason, auth_refused, .. } => {
                if was_connected {
                    self.alert(AlertKind::LinkLost, format!("link lost: {reason}"), now_s);
                    self.link_lost_since_s = Some(now_s);
                }
                LinkView::Lost { reason, auth_refused }
            }
            LinkStatus::Closed => LinkView::Closed,
        };
        self.link.view = new;
    }

    fn on_telemetry(&mut self, t: Arc<Telemetry>, now_s: f64, wall_us: u64) {
        self.loss.on_seq(t.seq);
        self.last_heard_s = Some(now_s);
        self.latency_us = Some(wall_us as i64 - t.wall_time_us as i64);
        self.tracks.ingest(&t, self.welcome.as_ref().and_then(|w| w.camera.as_ref()));
        self.commander = t.commander;
        self.latest = Some(t);
    }

    fn log(&mut self, time_s: f64, text: String) {
        if self.events.len() == EVENT_LOG {
            self.events.pop_front();
        }
        self.events.push_back((time_s, text));
    }

    fn on_event(&mut self, e: Event, now_s: f64) {
        // The same words as the recordings' event log: the protocol's one table.
        let (text, level) = protocol::msg::event_text(&e);
        match &e.kind {
            EventKind::StepChanged { from_rh_m, to_rh_m } => {
                if self.steps.len() == EVENT_LOG {
                    self.steps.pop_front();
                }
                self.steps.push_back(StepChange {
                    time_s: e.time_s,
                    from_rh_m: *from_rh_m,
                    to_rh_m: *to_rh_m,
                });
            }
            EventKind::Touchdown { vz_mps, on_platform } => {
                // The truth in simulation; on a real vehicle the estimate relative to the
                // estimated platform (what the landing itself steered by).
                let pose = self.latest.as_ref().map(|t| match &t.truth {
                    Some(tr) => {
                        (tr.pos_in_world_m, tr.platform_pos_in_world_m, tr.platform_heading_rad)
                    }
                    None => (
                        t.state.pos_in_world_m,
                        t.state.platform_pos_in_world_m,
                        t.state.platform_heading_rad,
                    ),
                });
                if let Some((heli, platform, heading)) = pose {
                    let [x, y, _] = protocol::msg::world_to_platform(heli, platform, heading);
                    self.touchdowns.push(Touchdown {
                        time_s: e.time_s,
                        offset_in_platform_m: [x, y],
                        vz_mps: *vz_mps,
                        on_platform: *on_platform,
                    });
                }
            }
            EventKind::Failsafe { .. } => self.alert(AlertKind::Vehicle, text.clone(), now_s),
            // A landing that gave up or was aborted: the operator must see why.
            EventKind::ModeChanged { .. } if level == protocol::msg::LEVEL_WARN => {
                self.alert(AlertKind::Vehicle, text.clone(), now_s)
            }
            EventKind::CommanderChanged { commander } => self.commander = *commander,
            _ => {}
        }
        self.log(e.time_s, text);
    }

    /// Drops alerts older than [`ALERT_SECONDS`]; a link-loss alert stays while the link is
    /// down (QGroundControl's users asked for exactly this).
    pub fn expire_alerts(&mut self, now_s: f64) {
        let lost = self.link_lost_since_s.is_some();
        self.alerts.retain(|a| {
            (a.kind == AlertKind::LinkLost && lost) || now_s - a.since_s < ALERT_SECONDS
        });
    }

    /// How long the link has been lost, while it is.
    pub fn link_lost_for_s(&self, now_s: f64) -> Option<f64> {
        self.link_lost_since_s.map(|t| (now_s - t).max(0.0))
    }

    /// Seconds since telemetry was last heard.
    pub fn silence_s(&self, now_s: f64) -> Option<f64> {
        self.last_heard_s.map(|t| (now_s - t).max(0.0))
    }

    /// Whether this station holds command.
    pub fn holds_command(&self) -> bool {
        self.station_id.is_some() && self.commander == self.station_id
    }

    /// The latest GPS fix minus the latest vision position in the world frame: the GPS bias
    /// the estimator moves the platform by (paper, Fig. 5). `None` until both exist.
    pub fn gps_minus_vision_m(&self) -> Option<[f64; 3]> {
        let g = self.tracks.gps.last()?;
        let v = self.tracks.vision.last()?;
        // Only compare fixes close in time: an old vision pose says nothing about the bias now.
        if (g.time_s - v.time_s).abs() > 1.0 {
            return None;
        }
        let d: [f64; 3] =
            std::array::from_fn(|i| f64::from(g.pos_in_world_m[i] - v.pos_in_world_m[i]));
        Some(d)
    }
}
