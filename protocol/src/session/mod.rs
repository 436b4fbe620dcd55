//! The link session without I/O, in the manner of quinn-proto: inputs are
//! `handle_*(now, bytes)`, outputs are `poll_transmit()`, `poll_event()` and `poll_timeout()`.
//! The tokio/quinn code (`crate::client`, airside's `link::server`) only moves bytes and timers.
//!
//! - [`ServerSession`]: the vehicle's side of one connection (handshake, heartbeats, link-loss
//!   detection, commands up to the vehicle, results and events down to the station).
//! - [`ClientSession`]: a station's side; command ids, results, retries (on a timer and after a
//!   reconnect, always with the same id), link-loss detection. It survives reconnects via
//!   [`ClientSession::restart`].
//! - [`CommandLedger`]: the vehicle's bounded memory of applied command ids per station, so a
//!   retried command is answered again but never applied twice.
//! - [`Authority`]: which station holds command.
//!
//! Time is `std::time::Instant` passed in by the caller; tests drive a virtual clock.

use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

use crate::PROTOCOL_VERSION;
use crate::codec::{ErrorCode, FrameDecoder, LinkError, decode, encode, encode_frame};
use crate::msg::{
    Command, CommandRequest, CommandResult, Event, Heartbeat, Hello, Message, PilotSticks,
    RejectCode, Welcome,
};

/// The session's timers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// How often each side sends a heartbeat datagram.
    pub heartbeat_interval: Duration,
    /// Silence from the peer after which the link is lost.
    pub link_timeout: Duration,
    /// Time from the start of a session to the end of the handshake.
    pub handshake_timeout: Duration,
    /// A station resends a command without a result after this long (same id).
    pub command_retry: Duration,
    /// A station gives a command up after this long without a result.
    pub command_deadline: Duration,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            heartbeat_interval: Duration::from_millis(200),
            link_timeout: Duration::from_millis(1500),
            handshake_timeout: Duration::from_secs(5),
            command_retry: Duration::from_secs(2),
            command_deadline: Duration::from_secs(30),
        }
    }
}

/// Where a transmit goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// The control stream (bytes are already framed).
    Control,
    /// One QUIC datagram (one unframed message).
    Datagram,
}

/// Bytes to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transmit {
    pub channel: Channel,
    pub bytes: Vec<u8>,
}

/// Heartbeat bookkeeping common to both sides.
#[derive(Debug)]
struct Liveness {
    started: Instant,
    last_heard: Instant,
    next_heartbeat: Instant,
    seq: u64,
    rtt: Option<Duration>,
}

impl Liveness {
    fn new(now: Instant) -> Self {
        Self { started: now, last_heard: now, next_heartbeat: now, seq: 0, rtt: None }
    }

    fn ms_since_start(&self, now: Instant) -> u64 {
        now.saturating_duration_since(self.started).as_millis() as u64
    }

    /// Handles a heartbeat: returns the echo to send, if one is due.
    fn on_heartbeat(&mut self, now: Instant, hb: &Heartbeat) -> Option<Heartbeat> {
        match (hb.echo_of, hb.echo_sent_ms) {
            (None, _) => Some(Heartbeat {
                seq: 0,
                sent_ms: self.ms_since_start(now),
                echo_of: Some(hb.seq),
                echo_sent_ms: Some(hb.sent_ms),
            }),
            (Some(_), Some(sent_ms)) => {
                let now_ms = self.ms_since_start(now);
                if sent_ms <= now_ms {
                    self.rtt = Some(Duration::from_millis(now_ms - sent_ms));
                }
                None
            }
            (Some(_), None) => None,
        }
    }

    fn heartbeat_due(&mut self, now: Instant, interval: Duration) -> Option<Heartbeat> {
        if now < self.next_heartbeat {
            return None;
        }
        self.next_heartbeat = now + interval;
        self.seq += 1;
        Some(Heartbeat {
            seq: self.seq,
            sent_ms: self.ms_since_start(now),
            echo_of: None,
            echo_sent_ms: None,
        })
    }
}

fn datagram(msg: &Message) -> Result<Transmit, LinkError> {
    Ok(Transmit { channel: Channel::Datagram, bytes: encode(msg)? })
}

fn frame(msg: &Message) -> Result<Transmit, LinkError> {
    Ok(Transmit { channel: Channel::Control, bytes: encode_frame(msg)? })
}

// ------------------------------------------------------------------------------------------
// Vehicle side

/// What a [`ServerSession`] tells the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum ServerEvent {
    /// A valid hello: answer with [`ServerSession::welcome`].
    Hello(Hello),
    /// A command from the station: check it against the [`CommandLedger`], apply, answer with
    /// [`ServerSession::send_result`].
    Command(CommandRequest),
    /// A pilot sample (datagram) from the station: the vehicle checks who sent it and its
    /// order, then hands it to the vehicle with the time it was received.
    Pilot(PilotSticks),
    /// The session ended: close the connection with this code (no_error for an orderly end).
    Closed(LinkError),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ServerState {
    AwaitHello,
    WelcomePending,
    Established,
    Closed,
}

/// The vehicle's side of one connection.
#[derive(Debug)]
pub struct ServerSession {
    timing: Timing,
    state: ServerState,
    station_id: Option<u64>,
    decoder: FrameDecoder,
    live: Liveness,
    transmits: VecDeque<Transmit>,
    events: VecDeque<ServerEvent>,
    close: Option<LinkError>,
}

impl ServerSession {
    pub fn new(now: Instant, timing: Timing) -> Self {
        Self {
            timing,
            state: ServerState::AwaitHello,
            station_id: None,
            decoder: FrameDecoder::new(),
            live: Liveness::new(now),
            transmits: VecDeque::new(),
            events: VecDeque::new(),
            close: None,
        }
    }

    /// The station's id once it said hello.
    pub fn station_id(&self) -> Option<u64> {
        self.station_id
    }

    pub fn is_established(&self) -> bool {
        self.state == ServerState::Established
    }

    pub fn is_closed(&self) -> bool {
        self.state == ServerState::Closed
    }

    /// Why the session closed, once it has.
    pub fn close_reason(&self) -> Option<&LinkError> {
        self.close.as_ref()
    }

    /// The last measured round-trip time.
    pub fn rtt(&self) -> Option<Duration> {
        self.live.rtt
    }

    /// Bytes received on the control stream.
    pub fn handle_control(&mut self, now: Instant, bytes: &[u8]) {
        if self.is_closed() {
            return;
        }
        self.decoder.push(bytes);
        loop {
            match self.decoder.next_message() {
                Ok(Some(msg)) => self.on_control_message(now, msg),
                Ok(None) => break,
                Err(e) => {
                    self.fail(e);
                    break;
                }
            }
            if self.is_closed() {
                break;
            }
        }
    }

    /// The station finished (closed) its control stream.
    pub fn handle_control_finished(&mut self, _now: Instant) {
        if self.is_closed() {
            return;
        }
        match self.decoder.finish() {
            Err(e) => self.fail(e),
            Ok(()) => {
                self.fail(LinkError::new(ErrorCode::NoError, "station closed its control stream"))
            }
        }
    }

    /// One datagram received.
    pub fn handle_datagram(&mut self, now: Instant, bytes: &[u8]) {
        if self.is_closed() {
            return;
        }
        match decode(bytes) {
            Ok(Message::Heartbeat(hb)) => self.on_heartbeat(now, &hb),
            Ok(Message::Pilot(p)) => {
                self.live.last_heard = now;
                // A datagram may overtake the welcome: before it, the sample is dropped (the
                // next one follows within 20 ms), not a violation.
                if self.state == ServerState::Established {
                    self.events.push_back(ServerEvent::Pilot(p));
                }
            }
            Ok(other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("`{}` is not allowed in a datagram", other.type_name()),
            )),
            Err(e) => self.fail(e),
        }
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
            (_, Message::Pilot(_)) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                "`pilot` travels in datagrams, not on the control stream",
            )),
            (ServerState::AwaitHello, Message::Hello(h)) => {
                if h.version != PROTOCOL_VERSION {
                    self.fail(LinkError::new(
                        ErrorCode::UnsupportedVersion,
                        format!(
                            "station speaks version {}, vehicle speaks {PROTOCOL_VERSION}",
                            h.version
                        ),
                    ));
                    return;
                }
                self.state = ServerState::WelcomePending;
                self.station_id = Some(h.station_id);
                self.events.push_back(ServerEvent::Hello(h));
            }
            (_, Message::Heartbeat(hb)) => self.on_heartbeat(now, &hb),
            (ServerState::AwaitHello, other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("`{}` before `hello`", other.type_name()),
            )),
            (_, Message::Hello(_)) => {
                self.fail(LinkError::new(ErrorCode::ProtocolViolation, "a second `hello`"))
            }
            (ServerState::Established | ServerState::WelcomePending, Message::Command(c)) => {
                self.events.push_back(ServerEvent::Command(c));
            }
            (_, other) => self.fail(LinkError::new(
                ErrorCode::ProtocolViolation,
                format!("a station may not send `{}`", other.type_name()),
            )),
        }
    }

    /// Accepts the station that said hello.
    pub fn welcome(&mut self, _now: Instant, welcome: Welcome) {
        if self.state != ServerState::WelcomePending {
            return;
        }
        self.state = ServerState::Established;
        self.push(frame(&Message::Welcome(welcome)));
    }

    /// Refuses the station (for example: too many stations); closes the session.
    pub fn refuse(&mut self, code: ErrorCode, reason: impl Into<String>) {
        self.fail(LinkError::new(code, reason));
    }

    /// Answers a command.
    pub fn send_result(&mut self, result: CommandResult) {
        if matches!(self.state, ServerState::Established) {
            self.push(frame(&Message::CommandResult(result)));
        }
    }

    /// Sends an event.
    pub fn send_event(&mut self, event: Event) {
        if matches!(self.state, ServerState::Established) {
            self.push(frame(&Message::Event(event)));
        }
    }

    /// Closes the session from the vehicle's side.
    pub fn close(&mut self, code: ErrorCode, reason: impl Into<String>) {
        self.fail(LinkError::new(code, reason));
    }

    /// Advances the timers.
    pub fn handle_timeout(&mut self, now: Instant) {
        if self.is_closed() {
            return;
        }
        if self.state != ServerState::Established
            && now >= self.live.started + self.timing.handshake_timeout
        {
            self.fail(LinkError::new(ErrorCode::HandshakeTimeout, "no hello in time"));
            return;
        }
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
        if self.state == ServerState::Established
            && let Some(hb) = self.live.heartbeat_due(now, self.timing.heartbeat_interval)
        {
            self.push(datagram(&Message::Heartbeat(hb)));
        }
    }

    /// When [`Self::handle_timeout`] should next be called.
    pub fn poll_timeout(&self) -> Option<Instant> {
        if self.is_closed() {
            return None;
        }
        let mut t = self.live.last_heard + self.timing.link_timeout;
        if self.state == ServerState::Established {
            t = t.min(self.live.next_heartbeat);
        } else {
            t = t.min(self.live.started + self.timing.handshake_timeout);
        }
        Some(t)
    }

    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.transmits.pop_front()
    }

    pub fn poll_event(&mut self) -> Option<ServerEvent> {
        self.events.pop_front()
    }

    fn push(&mut self, t: Result<Transmit, LinkError>) {
        match t {
            Ok(t) => self.transmits.push_back(t),
            Err(e) => self.fail(e),
        }
    }

    fn fail(&mut self, e: LinkError) {
        if self.is_closed() {
            return;
        }
        self.state = ServerState::Closed;
        self.transmits.clear();
        self.events.push_back(ServerEvent::Closed(e.clone()));
        self.close = Some(e);
    }
}

// ------------------------------------------------------------------------------------------
// Station side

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

// ------------------------------------------------------------------------------------------
// Vehicle-wide state

/// What the ledger says about a command id.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Never seen: apply it, then [`CommandLedger::record`] the result.
    Fresh,
    /// Seen: send this result again (marked duplicate), do not apply.
    Duplicate(CommandResult),
    /// Older than the remembered window: refuse, it may have been applied.
    Stale,
}

#[derive(Debug, Default)]
struct StationLedger {
    results: VecDeque<CommandResult>,
    /// Every id at or below this has been forgotten (or never used).
    floor: u64,
    highest: u64,
    last_used: u64,
}

/// The vehicle's bounded memory of command ids, per station.
#[derive(Debug)]
pub struct CommandLedger {
    window: usize,
    max_stations: usize,
    stations: HashMap<u64, StationLedger>,
    clock: u64,
}

impl CommandLedger {
    /// Remembers the last `window` results of each of at most `max_stations` stations.
    pub fn new(window: usize, max_stations: usize) -> Self {
        Self {
            window: window.max(1),
            max_stations: max_stations.max(1),
            stations: HashMap::new(),
            clock: 0,
        }
    }

    pub fn check(&self, station: u64, id: u64) -> Verdict {
        let Some(s) = self.stations.get(&station) else {
            return if id == 0 { Verdict::Stale } else { Verdict::Fresh };
        };
        if let Some(r) = s.results.iter().find(|r| r.id == id) {
            let mut r = r.clone();
            r.duplicate = true;
            return Verdict::Duplicate(r);
        }
        if id <= s.floor { Verdict::Stale } else { Verdict::Fresh }
    }

    /// Records the result of a command that was just applied (or refused).
    pub fn record(&mut self, station: u64, result: CommandResult) {
        self.clock += 1;
        if !self.stations.contains_key(&station)
            && self.stations.len() >= self.max_stations
            && let Some((&oldest, _)) = self.stations.iter().min_by_key(|(_, s)| s.last_used)
        {
            self.stations.remove(&oldest);
        }
        let s = self.stations.entry(station).or_default();
        s.last_used = self.clock;
        s.highest = s.highest.max(result.id);
        s.results.push_back(result);
        while s.results.len() > self.window {
            if let Some(old) = s.results.pop_front() {
                s.floor = s.floor.max(old.id);
            }
        }
    }

    /// The highest id recorded for a station (0: none).
    pub fn highest(&self, station: u64) -> u64 {
        self.stations.get(&station).map_or(0, |s| s.highest)
    }
}

/// Which station holds command. One at a time; handed over explicitly.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Authority {
    commander: Option<u64>,
}

impl Authority {
    pub fn commander(&self) -> Option<u64> {
        self.commander
    }

    /// `take_command` from `station`. Granted when nobody holds command, the station already
    /// does, or the holder is not connected (`holder_connected` false). Returns whether the
    /// commander changed.
    pub fn take(&mut self, station: u64, holder_connected: bool) -> Result<bool, String> {
        match self.commander {
            Some(h) if h == station => Ok(false),
            Some(h) if holder_connected => Err(format!("station {h:016x} holds command")),
            _ => {
                self.commander = Some(station);
                Ok(true)
            }
        }
    }

    /// `release_command` from `station`. Returns whether the commander changed.
    pub fn release(&mut self, station: u64) -> Result<bool, String> {
        match self.commander {
            Some(h) if h == station => {
                self.commander = None;
                Ok(true)
            }
            Some(h) => Err(format!("station {h:016x} holds command, not this one")),
            None => Ok(false),
        }
    }

    /// Whether `station` may send commands that need authority.
    pub fn allows(&self, station: u64) -> bool {
        self.commander == Some(station)
    }
}

/// What [`PilotFilter`] says about a pilot sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PilotVerdict {
    /// Use it: hand it to the vehicle with the time it was received.
    Use,
    /// Its `seq` is not above the last one used from this station (a reordered or repeated
    /// datagram): dropped.
    OutOfOrder,
    /// The station does not hold command: only the commander flies.
    NotCommander,
}

/// The vehicle's gate for pilot samples: only the commander's, and only in `seq` order.
/// Staleness is the vehicle's own rule (receipt time, `[pilot] stale_after_s`).
#[derive(Debug, Default)]
pub struct PilotFilter {
    last_seq: HashMap<u64, u64>,
    /// Counts since start, for diagnostics.
    pub used: u64,
    pub out_of_order: u64,
    pub not_commander: u64,
}

impl PilotFilter {
    pub fn new() -> Self {
        Self::default()
    }

    /// Judges one sample from `station` against the current command authority.
    pub fn check(&mut self, station: u64, p: &PilotSticks, authority: &Authority) -> PilotVerdict {
        if !authority.allows(station) {
            self.not_commander += 1;
            return PilotVerdict::NotCommander;
        }
        let last = self.last_seq.entry(station).or_insert(0);
        if p.seq <= *last {
            self.out_of_order += 1;
            return PilotVerdict::OutOfOrder;
        }
        *last = p.seq;
        self.used += 1;
        PilotVerdict::Use
    }
}

#[cfg(test)]
mod tests;
