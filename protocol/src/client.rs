//! The station's client: a thin tokio/quinn driver around [`ClientSession`], with reconnect and
//! exponential backoff. Used by the `gcs` station, `gcs headless` and the tests.
//!
//! One task owns the QUIC connection and the session; the [`Client`] handle talks to it through
//! channels, so the caller never blocks the link. Frames: as in [`crate::msg`].

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::time::Instant;

use crate::VEHICLE_SERVER_NAME;
use crate::codec::{ErrorCode, LinkError};
use crate::msg::{CameraFrame, Command, CommandResult, Event, Message, Telemetry, Welcome};
use crate::session::{Channel, ClientEvent, ClientSession, Timing};

/// How to reach the vehicle.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    pub addr: SocketAddr,
    pub tls: quinn::ClientConfig,
    pub station_name: String,
    /// Kept across reconnects; random when `None`.
    pub station_id: Option<u64>,
    pub timing: Timing,
    pub backoff_min: Duration,
    pub backoff_max: Duration,
    /// The time one connection attempt may take.
    pub connect_timeout: Duration,
}

impl ClientOptions {
    pub fn new(addr: SocketAddr, tls: quinn::ClientConfig) -> Self {
        Self {
            addr,
            tls,
            station_name: "station".into(),
            station_id: None,
            timing: Timing::default(),
            backoff_min: Duration::from_millis(100),
            backoff_max: Duration::from_secs(2),
            connect_timeout: Duration::from_secs(3),
        }
    }
}

/// The state of the link as the station sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkStatus {
    /// Trying; `attempt` counts from 1 since the last established link.
    Connecting {
        attempt: u32,
    },
    Connected(Welcome),
    /// The last attempt or connection ended; retrying after a backoff.
    Lost {
        reason: String,
        code: Option<u32>,
        auth_refused: bool,
    },
    /// [`Client::close`] was called.
    Closed,
}

/// What a station hears besides telemetry.
#[derive(Debug, Clone)]
pub enum Notice {
    Event(Event),
    Camera(Arc<CameraFrame>),
    Status(LinkStatus),
}

/// Errors of the client API.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("cannot bind a UDP socket: {0}")]
    Bind(std::io::Error),
    #[error("the client was closed")]
    Closed,
    #[error("timed out after {0:?}")]
    Timeout(Duration),
    #[error("refused by the vehicle at the TLS handshake: {0}")]
    AuthRefused(String),
}

enum Request {
    Command(Command, oneshot::Sender<CommandResult>),
    Pilot([f64; 4], bool),
    Close,
}

/// A station's handle on the link. Cheap to share by reference; dropping it stops the link.
#[derive(Debug)]
pub struct Client {
    requests: mpsc::UnboundedSender<Request>,
    telemetry: broadcast::Sender<Arc<Telemetry>>,
    latest: watch::Receiver<Option<Arc<Telemetry>>>,
    notices: broadcast::Sender<Notice>,
    status: watch::Receiver<LinkStatus>,
    station_id: u64,
    task: tokio::task::JoinHandle<()>,
}

impl std::fmt::Debug for Request {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Request::Command(c, _) => write!(f, "Command({c:?})"),
            Request::Pilot(s, m) => write!(f, "Pilot({s:?}, manual {m})"),
            Request::Close => f.write_str("Close"),
        }
    }
}

fn random_station_id() -> u64 {
    let mut b = [0u8; 8];
    // A random id; a failure of the system RNG falls back to time and pid.
    if ring::rand::SecureRandom::fill(&ring::rand::SystemRandom::new(), &mut b).is_err() {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        return t ^ u64::from(std::process::id()).rotate_left(32);
    }
    u64::from_le_bytes(b)
}

impl Client {
    /// Starts the link task (inside a tokio runtime). Returns at once; watch [`Client::status`]
    /// or call [`Client::wait_connected`].
    pub fn start(opts: ClientOptions) -> Result<Client, ClientError> {
        let bind: SocketAddr = if opts.addr.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        };
        let endpoint = quinn::Endpoint::client(bind).map_err(ClientError::Bind)?;
        let station_id = opts.station_id.unwrap_or_else(random_station_id);
        let (req_tx, req_rx) = mpsc::unbounded_channel();
        let (tel_tx, _) = broadcast::channel(256);
        let (latest_tx, latest_rx) = watch::channel(None);
        let (notice_tx, _) = broadcast::channel(256);
        let (status_tx, status_rx) = watch::channel(LinkStatus::Connecting { attempt: 1 });
        let driver = Driver {
            session: ClientSession::new(
                Instant::now().into_std(),
                station_id,
                opts.station_name.clone(),
                opts.timing,
            ),
            opts,
            endpoint,
            requests: req_rx,
            waiting: HashMap::new(),
            telemetry: tel_tx.clone(),
            latest: latest_tx,
            notices: notice_tx.clone(),
            status: status_tx,
        };
        let task = tokio::spawn(driver.run());
        Ok(Client {
            requests: req_tx,
            telemetry: tel_tx,
            latest: latest_rx,
            notices: notice_tx,
            status: status_rx,
            station_id,
            task,
        })
    }

    pub fn station_id(&self) -> u64 {
        self.station_id
    }

    pub fn status(&self) -> LinkStatus {
        self.status.borrow().clone()
    }

    /// A receiver of link status changes.
    pub fn watch_status(&self) -> watch::Receiver<LinkStatus> {
        self.status.clone()
    }

    /// Waits for an established link. An authentication refusal ends the wait at once.
    pub async fn wait_connected(&self, timeout: Duration) -> Result<Welcome, ClientError> {
        let mut rx = self.status.clone();
        let wait = async {
            loop {
                match &*rx.borrow_and_update() {
                    LinkStatus::Connected(w) => return Ok(w.clone()),
                    LinkStatus::Lost { reason, auth_refused: true, .. } => {
                        return Err(ClientError::AuthRefused(reason.clone()));
                    }
                    LinkStatus::Closed => return Err(ClientError::Closed),
                    _ => {}
                }
                if rx.changed().await.is_err() {
                    return Err(ClientError::Closed);
                }
            }
        };
        tokio::time::timeout(timeout, wait).await.map_err(|_| ClientError::Timeout(timeout))?
    }

    /// Sends a command and waits for its final result (through reconnects if need be; a
    /// local `timeout` rejection after the session's command deadline).
    pub async fn command(&self, command: Command) -> Result<CommandResult, ClientError> {
        let (tx, rx) = oneshot::channel();
        self.requests.send(Request::Command(command, tx)).map_err(|_| ClientError::Closed)?;
        rx.await.map_err(|_| ClientError::Closed)
    }

    /// Sends one pilot sample now (a datagram: `[roll, elevate, collective, yaw]` in [-1, 1]
    /// and the manual switch). Call it at the pilot rate; while the link is down samples are
    /// dropped, never queued.
    pub fn pilot(&self, sticks: [f64; 4], manual: bool) -> Result<(), ClientError> {
        self.requests.send(Request::Pilot(sticks, manual)).map_err(|_| ClientError::Closed)
    }

    /// Every telemetry sample from now on (a slow reader skips samples, never stalls the link).
    pub fn subscribe_telemetry(&self) -> broadcast::Receiver<Arc<Telemetry>> {
        self.telemetry.subscribe()
    }

    /// The latest telemetry sample.
    pub fn latest_telemetry(&self) -> Option<Arc<Telemetry>> {
        self.latest.borrow().clone()
    }

    /// A receiver that wakes on every new telemetry sample.
    pub fn watch_telemetry(&self) -> watch::Receiver<Option<Arc<Telemetry>>> {
        self.latest.clone()
    }

    /// Events, camera frames and status changes from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<Notice> {
        self.notices.subscribe()
    }

    /// Closes the link (orderly, code `no_error`) and stops the task.
    pub async fn close(mut self) {
        let _ = self.requests.send(Request::Close);
        let _ = tokio::time::timeout(Duration::from_secs(2), &mut self.task).await;
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.requests.send(Request::Close);
    }
}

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

struct Driver {
    opts: ClientOptions,
    endpoint: quinn::Endpoint,
    session: ClientSession,
    requests: mpsc::UnboundedReceiver<Request>,
    waiting: HashMap<u64, Vec<oneshot::Sender<CommandResult>>>,
    telemetry: broadcast::Sender<Arc<Telemetry>>,
    latest: watch::Sender<Option<Arc<Telemetry>>>,
    notices: broadcast::Sender<Notice>,
    status: watch::Sender<LinkStatus>,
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

    async fn run(mut self) {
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
                ClientEvent::Connected(w) => self.set_status(LinkStatus::Connected(w)),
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
