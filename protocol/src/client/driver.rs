//! The driver task: connects (with backoff), runs the [`ClientSession`] over one QUIC
//! connection at a time, and hands what arrives to the handle's channels.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::time::Instant;

use crate::VEHICLE_SERVER_NAME;
use crate::codec::{ErrorCode, LinkError};
use crate::msg::{CommandResult, Message, Telemetry};
use crate::session::{Channel, ClientEvent, ClientSession};

use super::status::{ClientOptions, LinkStatus, Notice, Request};

enum Input {
    Control(Vec<u8>),
    ControlFinished,
    Uni(usize, Vec<u8>),
    Datagram(Vec<u8>),
    Lost(quinn::ConnectionError),
    ReadFailed(String),
    /// The vehicle reset the control stream with this application error code: it closes the
    /// connection with the same code once the reset is acknowledged (PROTOCOL.md §7).
    ControlReset(u32),
}

/// The task that owns the QUIC connection and the session.
pub(super) struct Driver {
    pub(super) opts: ClientOptions,
    pub(super) endpoint: quinn::Endpoint,
    pub(super) session: ClientSession,
    pub(super) requests: mpsc::UnboundedReceiver<Request>,
    pub(super) waiting: HashMap<u64, Vec<oneshot::Sender<CommandResult>>>,
    pub(super) telemetry: broadcast::Sender<Arc<Telemetry>>,
    pub(super) latest: watch::Sender<Option<Arc<Telemetry>>>,
    pub(super) notices: broadcast::Sender<Notice>,
    pub(super) status: watch::Sender<LinkStatus>,
}

enum End {
    /// Reconnect after a backoff.
    Retry { reason: String, code: Option<u32>, auth_refused: bool },
    /// The user closed the client.
    Close,
}

/// Whether a connection error is the vehicle refusing our certificate (or us refusing its).
fn is_auth_failure(e: &quinn::ConnectionError) -> bool {
    match e {
        quinn::ConnectionError::TransportError(t) => {
            // TLS alerts arrive as CRYPTO_ERROR codes 0x100..=0x1ff.
            let code = u64::from(t.code);
            (0x100..=0x1ff).contains(&code)
        }
        quinn::ConnectionError::ConnectionClosed(c) => {
            let code = u64::from(c.error_code);
            (0x100..=0x1ff).contains(&code)
        }
        _ => false,
    }
}

impl Driver {
    fn set_status(&self, s: LinkStatus) {
        let _ = self.notices.send(Notice::Status(s.clone()));
        self.status.send_replace(s);
    }

    pub(super) async fn run(mut self) {
        let mut attempt = 1u32;
        let mut backoff = self.opts.backoff_min;
        loop {
            self.set_status(LinkStatus::Connecting { attempt });
            let end = self.connect_and_serve().await;
            match end {
                End::Close => break,
                End::Retry { reason, code, auth_refused } => {
                    let was_up = self.session.welcome().is_some();
                    self.set_status(LinkStatus::Lost { reason, code, auth_refused });
                    if was_up {
                        backoff = self.opts.backoff_min;
                        attempt = 1;
                    } else {
                        attempt = attempt.saturating_add(1);
                    }
                    let sleep = tokio::time::sleep(backoff);
                    tokio::pin!(sleep);
                    // Keep taking requests (queued into the session) while backing off.
                    loop {
                        tokio::select! {
                            _ = &mut sleep => break,
                            r = self.requests.recv() => {
                                if !self.on_request(r) {
                                    self.set_status(LinkStatus::Closed);
                                    self.endpoint.wait_idle().await;
                                    return;
                                }
                                self.deliver_events();
                            }
                        }
                    }
                    // Commands past their deadline fail even while the vehicle is unreachable.
                    self.session.handle_timeout(Instant::now().into_std());
                    self.deliver_events();
                    backoff = (backoff * 2).min(self.opts.backoff_max);
                }
            }
        }
        self.set_status(LinkStatus::Closed);
        self.endpoint.wait_idle().await;
    }

    /// Handles one user request; false when the client must stop.
    fn on_request(&mut self, r: Option<Request>) -> bool {
        match r {
            None | Some(Request::Close) => false,
            Some(Request::Command(c, tx)) => {
                let id = self.session.command(Instant::now().into_std(), c);
                self.waiting.entry(id).or_default().push(tx);
                true
            }
            Some(Request::Pilot(sticks, manual)) => {
                self.session.pilot(Instant::now().into_std(), sticks, manual);
                true
            }
        }
    }

    fn deliver_events(&mut self) -> Option<LinkError> {
        let mut lost = None;
        while let Some(ev) = self.session.poll_event() {
            match ev {
                ClientEvent::Connected(w) => self.set_status(LinkStatus::Connected(Box::new(w))),
                ClientEvent::CommandResult(r) => {
                    for tx in self.waiting.remove(&r.id).unwrap_or_default() {
                        let _ = tx.send(r.clone());
                    }
                }
                ClientEvent::Event(e) => {
                    let _ = self.notices.send(Notice::Event(e));
                }
                ClientEvent::Data(Message::Telemetry(t)) => {
                    let t: Arc<Telemetry> = Arc::from(t);
                    // The latest first: a subscriber woken by the broadcast sees it there.
                    self.latest.send_replace(Some(t.clone()));
                    let _ = self.telemetry.send(t);
                }
                ClientEvent::Data(Message::CameraFrame(f)) => {
                    let _ = self.notices.send(Notice::Camera(Arc::new(f)));
                }
                ClientEvent::Data(_) => {}
                ClientEvent::LinkLost(e) => lost = Some(e),
            }
        }
        lost
    }

    async fn connect_and_serve(&mut self) -> End {
        let connecting = match self.endpoint.connect_with(
            self.opts.tls.clone(),
            self.opts.addr,
            VEHICLE_SERVER_NAME,
        ) {
            Ok(c) => c,
            Err(e) => {
                return End::Retry {
                    reason: format!("connect: {e}"),
                    code: None,
                    auth_refused: false,
                };
            }
        };
        let conn = match tokio::time::timeout(self.opts.connect_timeout, connecting).await {
            Err(_) => {
                return End::Retry {
                    reason: "connection attempt timed out".into(),
                    code: None,
                    auth_refused: false,
                };
            }
            Ok(Err(e)) => {
                let auth = is_auth_failure(&e);
                return End::Retry {
                    reason: format!("handshake: {e}"),
                    code: None,
                    auth_refused: auth,
                };
            }
            Ok(Ok(c)) => c,
        };
        let (mut send, recv) = match conn.open_bi().await {
            Ok(s) => s,
            Err(e) => {
                let auth = is_auth_failure(&e);
                return End::Retry {
                    reason: format!("open control stream: {e}"),
                    code: None,
                    auth_refused: auth,
                };
            }
        };
        self.session.restart(Instant::now().into_std());
        let (in_tx, mut inputs) = mpsc::unbounded_channel();
        let readers = spawn_readers(conn.clone(), recv, in_tx);

        let end = loop {
            // Send what the session has to send.
            let mut write_failed = None;
            while let Some(t) = self.session.poll_transmit() {
                match t.channel {
                    Channel::Control => {
                        if let Err(e) = send.write_all(&t.bytes).await {
                            write_failed = Some(format!("control stream: {e}"));
                            break;
                        }
                    }
                    Channel::Datagram => {
                        let _ = conn.send_datagram(bytes::Bytes::from(t.bytes));
                    }
                }
            }
            if let Some(reason) = write_failed {
                let code = conn.close_reason().and_then(|r| app_code(&r));
                break End::Retry { reason, code, auth_refused: false };
            }
            if let Some(e) = self.deliver_events() {
                if e.code != ErrorCode::LinkTimeout || conn.close_reason().is_none() {
                    conn.close(quinn::VarInt::from_u32(e.code.as_u32()), e.reason.as_bytes());
                }
                break End::Retry {
                    reason: e.to_string(),
                    code: Some(e.code.as_u32()),
                    auth_refused: false,
                };
            }
            let deadline = self.session.poll_timeout().map(Instant::from_std);
            let timer = async {
                match deadline {
                    Some(d) => tokio::time::sleep_until(d).await,
                    None => std::future::pending::<()>().await,
                }
            };
            tokio::select! {
                r = self.requests.recv() => {
                    if !self.on_request(r) {
                        let _ = send.finish();
                        conn.close(quinn::VarInt::from_u32(0), b"station closed");
                        break End::Close;
                    }
                }
                i = inputs.recv() => {
                    let now = Instant::now().into_std();
                    match i {
                        Some(Input::Control(b)) => self.session.handle_control(now, &b),
                        Some(Input::ControlFinished) => self.session.handle_control_finished(now),
                        Some(Input::Uni(k, b)) => self.session.handle_uni(now, k, &b),
                        Some(Input::Datagram(b)) => self.session.handle_datagram(now, &b),
                        Some(Input::ReadFailed(why)) => {
                            let code = conn.close_reason().and_then(|r| app_code(&r));
                            break End::Retry { reason: why, code, auth_refused: false };
                        }
                        Some(Input::ControlReset(code)) => {
                            // The close with its reason follows the reset: wait for it briefly,
                            // the code is known either way.
                            let closed = tokio::time::timeout(Duration::from_secs(1), conn.closed()).await;
                            let reason = match &closed {
                                Ok(e) => format!("connection lost: {e}"),
                                Err(_) => format!(
                                    "the vehicle reset the control stream with code {code} ({})",
                                    ErrorCode::from_u32(code).map_or("unknown", ErrorCode::name)
                                ),
                            };
                            let code = closed.ok().and_then(|e| app_code(&e)).or(Some(code));
                            break End::Retry { reason, code, auth_refused: false };
                        }
                        Some(Input::Lost(e)) => {
                            let auth = is_auth_failure(&e);
                            break End::Retry { reason: format!("connection lost: {e}"), code: app_code(&e), auth_refused: auth };
                        }
                        None => break End::Retry { reason: "readers ended".into(), code: None, auth_refused: false },
                    }
                }
                _ = timer => self.session.handle_timeout(Instant::now().into_std()),
            }
        };
        for r in readers {
            r.abort();
        }
        if let End::Retry { reason, .. } = &end {
            self.session.handle_connection_lost(
                Instant::now().into_std(),
                LinkError::new(ErrorCode::NoError, reason.clone()),
            );
            // Drop the LinkLost event the line above queued: the driver already knows.
            let _ = self.deliver_events();
        }
        end
    }
}

/// The application error code a connection was closed with, if any.
pub fn app_code(e: &quinn::ConnectionError) -> Option<u32> {
    match e {
        quinn::ConnectionError::ApplicationClosed(c) => u32::try_from(u64::from(c.error_code)).ok(),
        _ => None,
    }
}

fn spawn_readers(
    conn: quinn::Connection,
    mut control: quinn::RecvStream,
    tx: mpsc::UnboundedSender<Input>,
) -> Vec<tokio::task::JoinHandle<()>> {
    let mut tasks = Vec::new();
    let t = tx.clone();
    tasks.push(tokio::spawn(async move {
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            match control.read(&mut buf).await {
                Ok(Some(n)) => {
                    if t.send(Input::Control(buf[..n].to_vec())).is_err() {
                        return;
                    }
                }
                Ok(None) => {
                    let _ = t.send(Input::ControlFinished);
                    return;
                }
                Err(quinn::ReadError::Reset(code)) => {
                    let code = u32::try_from(u64::from(code)).unwrap_or(u32::MAX);
                    let _ = t.send(Input::ControlReset(code));
                    return;
                }
                Err(e) => {
                    let _ = t.send(Input::ReadFailed(format!("control stream: {e}")));
                    return;
                }
            }
        }
    }));
    let (c, t) = (conn.clone(), tx.clone());
    tasks.push(tokio::spawn(async move {
        loop {
            match c.read_datagram().await {
                Ok(d) => {
                    if t.send(Input::Datagram(d.to_vec())).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = t.send(Input::Lost(e));
                    return;
                }
            }
        }
    }));
    let (c, t) = (conn, tx);
    tasks.push(tokio::spawn(async move {
        let mut index = 0usize;
        let mut readers = Vec::new();
        while let Ok(mut s) = c.accept_uni().await {
            let t2 = t.clone();
            let k = index;
            index += 1;
            readers.push(tokio::spawn(async move {
                let mut buf = vec![0u8; 64 * 1024];
                loop {
                    match s.read(&mut buf).await {
                        Ok(Some(n)) => {
                            if t2.send(Input::Uni(k, buf[..n].to_vec())).is_err() {
                                return;
                            }
                        }
                        Ok(None) | Err(_) => return,
                    }
                }
            }));
        }
        for r in readers {
            r.abort();
        }
    }));
    tasks
}
