//! What the [`Client`](super::Client) handle and its driver task share: the options, the link's
//! status, the notices, the errors, and the requests the handle sends the driver.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::oneshot;

use crate::msg::{CameraFrame, Command, CommandResult, Event, Welcome};
use crate::session::Timing;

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
    Connecting { attempt: u32 },
    /// The vehicle's `welcome` (boxed: it is most of the enum's size, and statuses are copied
    /// about far more often than a link is established).
    Connected(Box<Welcome>),
    /// The last attempt or connection ended; retrying after a backoff.
    Lost { reason: String, code: Option<u32>, auth_refused: bool },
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

/// What the handle asks of the driver.
pub(super) enum Request {
    Command(Command, oneshot::Sender<CommandResult>),
    Pilot([f64; 4], bool),
    Close,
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
