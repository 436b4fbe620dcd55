//! The [`Client`] handle: starts the driver task and talks to it through channels.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::time::Instant;

use crate::msg::{Command, CommandResult, Telemetry, Welcome};
use crate::session::ClientSession;

use super::driver::Driver;
use super::status::{ClientError, ClientOptions, LinkStatus, Notice, Request};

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
                    LinkStatus::Connected(w) => return Ok(Welcome::clone(w)),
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
    /// local `timeout` rejection after the session's command deadline). The command is handed
    /// to the link when the future is first polled: callers that need an order among commands
    /// awaited on different tasks use [`Client::submit`].
    pub async fn command(&self, command: Command) -> Result<CommandResult, ClientError> {
        self.submit(command)?.await
    }

    /// Hands a command to the link now, so commands keep the order of the calls (ids in that
    /// order, and the vehicle applies them in it), and returns the wait for its final result,
    /// which any task may await.
    pub fn submit(
        &self,
        command: Command,
    ) -> Result<
        impl Future<Output = Result<CommandResult, ClientError>> + Send + 'static,
        ClientError,
    > {
        let (tx, rx) = oneshot::channel();
        self.requests.send(Request::Command(command, tx)).map_err(|_| ClientError::Closed)?;
        Ok(async move { rx.await.map_err(|_| ClientError::Closed) })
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
