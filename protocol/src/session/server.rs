//! The vehicle's side of one connection, sans I/O: the handshake, heartbeats, link-loss
//! detection, commands up to the vehicle, results and events down to the station.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::PROTOCOL_VERSION;
use crate::codec::{ErrorCode, FrameDecoder, LinkError, decode};
use crate::msg::{
    CommandRequest, CommandResult, Event, Heartbeat, Hello, Message, PilotSticks, Welcome,
};

use super::liveness::{Liveness, Timing};
use super::transmit::{Transmit, datagram, frame};

/// What a [`ServerSession`] tells the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum ServerEvent {
    /// A valid hello: answer with [`ServerSession::welcome`].
    Hello(Hello),
    /// A command from the station: check it against the [`CommandLedger`](super::CommandLedger), apply, answer with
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
