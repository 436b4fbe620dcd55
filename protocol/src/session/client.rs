//! A station's side of the link, sans I/O and kept across reconnects: command ids, results,
//! retries (on a timer and after a reconnect, always with the same id), pilot samples,
//! link-loss detection.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::PROTOCOL_VERSION;
use crate::codec::{ErrorCode, FrameDecoder, LinkError, decode};
use crate::msg::{
    Command, CommandRequest, CommandResult, Event, Heartbeat, Hello, Message, PilotSticks,
    RejectCode, Welcome,
};

use super::liveness::{Liveness, Timing};
use super::transmit::{Transmit, datagram, frame};

/// What a [`ClientSession`] tells the station.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientEvent {
    /// The handshake completed.
    Connected(Welcome),
    /// The final result of a command (from the vehicle, or a local timeout).
    CommandResult(CommandResult),
    Event(Event),
    /// A message from a vehicle-to-station stream: telemetry or a camera frame.
    Data(Message),
    /// The link ended: reconnect and call [`ClientSession::restart`].
    LinkLost(LinkError),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ClientState {
    Handshaking,
    Established,
    Closed,
}

#[derive(Debug, Clone)]
struct Pending {
    request: CommandRequest,
    created: Instant,
    last_sent: Option<Instant>,
}

/// A station's side of the link, kept across reconnects.
#[derive(Debug)]
pub struct ClientSession {
    timing: Timing,
    station_id: u64,
    station_name: String,
    next_id: u64,
    state: ClientState,
    control: FrameDecoder,
    uni: Vec<FrameDecoder>,
    live: Liveness,
    pending: Vec<Pending>,
    transmits: VecDeque<Transmit>,
    events: VecDeque<ClientEvent>,
    welcome: Option<Welcome>,
    /// The last pilot sample's `seq`; kept across reconnects so the vehicle's order check
    /// never sees a number again.
    pilot_seq: u64,
}

/// The most vehicle-to-station unidirectional streams a station reads (telemetry, camera).
pub const MAX_UNI_STREAMS: usize = 2;

impl ClientSession {
    /// A session that starts handshaking now.
    pub fn new(
        now: Instant,
        station_id: u64,
        station_name: impl Into<String>,
        timing: Timing,
    ) -> Self {
        let mut s = Self {
            timing,
            station_id,
            station_name: station_name.into(),
            next_id: 1,
            state: ClientState::Closed,
            control: FrameDecoder::new(),
            uni: Vec::new(),
            live: Liveness::new(now),
            pending: Vec::new(),
            transmits: VecDeque::new(),
            events: VecDeque::new(),
            welcome: None,
            pilot_seq: 0,
        };
        s.restart(now);
        s
    }

    /// Starts over on a new connection; commands still waiting for a result are kept and
    /// resent with their ids once the handshake completes.
    pub fn restart(&mut self, now: Instant) {
        self.state = ClientState::Handshaking;
        self.control = FrameDecoder::new();
        self.uni.clear();
        self.live = Liveness::new(now);
        self.transmits.clear();
        self.welcome = None;
        for p in &mut self.pending {
            p.last_sent = None;
        }
        let hello = Hello {
            version: PROTOCOL_VERSION,
            station_id: self.station_id,
            station_name: self.station_name.clone(),
        };
        self.push(frame(&Message::Hello(hello)));
    }

    pub fn station_id(&self) -> u64 {
        self.station_id
    }

    pub fn is_established(&self) -> bool {
        self.state == ClientState::Established
    }

    pub fn welcome(&self) -> Option<&Welcome> {
        self.welcome.as_ref()
    }

    pub fn rtt(&self) -> Option<Duration> {
        self.live.rtt
    }

    /// Commands sent and not yet answered.
    pub fn pending_commands(&self) -> usize {
        self.pending.len()
    }

    /// Queues a command and returns its id. It is sent now if connected, else on connection.
    pub fn command(&mut self, now: Instant, command: Command) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.pending.push(Pending {
            request: CommandRequest { id, command },
            created: now,
            last_sent: None,
        });
        if self.is_established() {
            self.send_due_commands(now);
        }
        id
    }

    /// Sends one pilot sample (`[roll, elevate, collective, yaw]` and the switch) as a
    /// datagram; returns its `seq`. Not connected: nothing is queued (a late stick value is
    /// worse than none), `None`.
    pub fn pilot(&mut self, now: Instant, sticks: [f64; 4], manual: bool) -> Option<u64> {
        if !self.is_established() {
            return None;
        }
        self.pilot_seq += 1;
        let p = PilotSticks {
            seq: self.pilot_seq,
            sticks,
            manual,
            sent_ms: self.live.ms_since_start(now),
        };
        self.push(datagram(&Message::Pilot(p)));
        Some(self.pilot_seq)
    }

    fn send_due_commands(&mut self, now: Instant) {
        let retry = self.timing.command_retry;
        let mut out = Vec::new();
        for p in &mut self.pending {
            let due = p.last_sent.is_none_or(|t| now >= t + retry);
            if due {
                p.last_sent = Some(now);
                out.push(frame(&Message::Command(p.request.clone())));
            }
        }
        for t in out {
            self.push(t);
        }
    }

    /// Bytes received on the control stream.
    pub fn handle_control(&mut self, now: Instant, bytes: &[u8]) {
        if self.state == ClientState::Closed {
            return;
        }
        self.control.push(bytes);
        loop {
            match self.control.next_message() {
                Ok(Some(m)) => self.on_control_message(now, m),
                Ok(None) => break,
                Err(e) => {
                    self.fail(e);
                    break;
                }
            }
            if self.state == ClientState::Closed {
                break;
            }
        }
    }

    /// The vehicle finished the control stream.
    pub fn handle_control_finished(&mut self, _now: Instant) {
        if self.state == ClientState::Closed {
            return;
        }
        let e = match self.control.finish() {
            Err(e) => e,
            Ok(()) => LinkError::new(ErrorCode::NoError, "vehicle closed the control stream"),
        };
        self.fail(e);
    }

    /// Bytes on the `index`-th unidirectional stream the vehicle opened.
    pub fn handle_uni(&mut self, now: Instant, index: usize, bytes: &[u8]) {
        if self.state == ClientState::Closed {
            return;
        }
        if index >= MAX_UNI_STREAMS {
            self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                "too many streams from the vehicle",
            ));
            return;
        }
        while self.uni.len() <= index {
            self.uni.push(FrameDecoder::new());
        }
        self.uni[index].push(bytes);
        loop {
            let next = self.uni[index].next_message();
            match next {
                Ok(Some(m @ (Message::Telemetry(_) | Message::CameraFrame(_)))) => {
                    self.live.last_heard = now;
                    self.events.push_back(ClientEvent::Data(m));
                }
                Ok(Some(other)) => {
                    self.fail(LinkError::new(
                        ErrorCode::ProtocolViolation,
                        format!("`{}` on a data stream", other.type_name()),
                    ));
                    break;
                }
                Ok(None) => break,
                Err(e) => {
                    self.fail(e);
                    break;
                }
            }
        }
    }

    /// One datagram received.
    pub fn handle_datagram(&mut self, now: Instant, bytes: &[u8]) {
        if self.state == ClientState::Closed {
            return;
        }
        match decode(bytes) {
            Ok(Message::Heartbeat(hb)) => self.on_heartbeat(now, &hb),
            Ok(other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("`{}` is not allowed in a datagram", other.type_name()),
            )),
            Err(e) => self.fail(e),
        }
    }

    /// The connection was lost under the session (the transport says so).
    pub fn handle_connection_lost(&mut self, _now: Instant, e: LinkError) {
        self.fail(e);
    }

    fn on_heartbeat(&mut self, now: Instant, hb: &Heartbeat) {
        self.live.last_heard = now;
        if let Some(echo) = self.live.on_heartbeat(now, hb) {
            self.push(datagram(&Message::Heartbeat(echo)));
        }
    }

    fn on_control_message(&mut self, now: Instant, msg: Message) {
        self.live.last_heard = now;
        match (self.state, msg) {
            (_, Message::Heartbeat(hb)) => self.on_heartbeat(now, &hb),
            (ClientState::Handshaking, Message::Welcome(w)) => {
                if w.version != PROTOCOL_VERSION {
                    self.fail(LinkError::new(
                        ErrorCode::UnsupportedVersion,
                        format!("vehicle speaks version {}", w.version),
                    ));
                    return;
                }
                self.state = ClientState::Established;
                // Ids at or below what the vehicle remembers were already used: never reuse one.
                self.next_id = self.next_id.max(w.last_command_id + 1);
                self.welcome = Some(w.clone());
                self.events.push_back(ClientEvent::Connected(w));
                self.send_due_commands(now);
            }
            (ClientState::Handshaking, other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("`{}` before `welcome`", other.type_name()),
            )),
            (_, Message::CommandResult(r)) => {
                if let Some(i) = self.pending.iter().position(|p| p.request.id == r.id) {
                    self.pending.remove(i);
                    self.events.push_back(ClientEvent::CommandResult(r));
                }
                // A result for an id no longer pending answers a retry: already reported.
            }
            (_, Message::Event(e)) => self.events.push_back(ClientEvent::Event(e)),
            (_, other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("`{}` on the control stream from the vehicle", other.type_name()),
            )),
        }
    }

    /// Advances the timers.
    pub fn handle_timeout(&mut self, now: Instant) {
        // Commands past their deadline fail locally, connected or not.
        let deadline = self.timing.command_deadline;
        let mut expired = Vec::new();
        self.pending.retain(|p| {
            let keep = now < p.created + deadline;
            if !keep {
                expired.push(p.request.id);
            }
            keep
        });
        for id in expired {
            self.events.push_back(ClientEvent::CommandResult(CommandResult::rejected(
                id,
                RejectCode::Timeout,
                format!("no result within {deadline:?}"),
            )));
        }
        match self.state {
            ClientState::Closed => {}
            ClientState::Handshaking => {
                if now >= self.live.started + self.timing.handshake_timeout {
                    self.fail(LinkError::new(ErrorCode::HandshakeTimeout, "no welcome in time"));
                }
            }
            ClientState::Established => {
                if now >= self.live.last_heard + self.timing.link_timeout {
                    self.fail(LinkError::new(
                        ErrorCode::LinkTimeout,
                        format!(
                            "nothing heard for {:?}",
                            now.saturating_duration_since(self.live.last_heard)
                        ),
                    ));
                    return;
                }
                if let Some(hb) = self.live.heartbeat_due(now, self.timing.heartbeat_interval) {
                    self.push(datagram(&Message::Heartbeat(hb)));
                }
                self.send_due_commands(now);
            }
        }
    }

    /// When [`Self::handle_timeout`] should next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        let mut t: Option<Instant> =
            self.pending.iter().map(|p| p.created + self.timing.command_deadline).min();
        let mut add = |x: Instant| t = Some(t.map_or(x, |t| t.min(x)));
        match self.state {
            ClientState::Closed => {}
            ClientState::Handshaking => add(self.live.started + self.timing.handshake_timeout),
            ClientState::Established => {
                add(self.live.last_heard + self.timing.link_timeout);
                add(self.live.next_heartbeat);
                for p in &self.pending {
                    if let Some(s) = p.last_sent {
                        add(s + self.timing.command_retry);
                    }
                }
            }
        }
        t
    }

    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transmits.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<ClientEvent> {
        self.events.pop_front()
    }

    fn push(&mut self, t: Result<Transmit, LinkError>) {
        match t {
            Ok(t) => self.transmits.push_back(t),
            Err(e) => self.fail(e),
        }
    }

    fn fail(&mut self, e: LinkError) {
        if self.state == ClientState::Closed {
            return;
        }
        self.state = ClientState::Closed;
        self.transmits.clear();
        self.events.push_back(ClientEvent::LinkLost(e));
    }
}
