//! What the simulation thread and the connection tasks hand each other: the messages both
//! ways, the state they share, and the statistics a caller reads.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use protocol::codec::ErrorCode;
use protocol::msg::{
    AirframeInfo, CameraInfo, Command, CommandRequest, CommandResult, Event, MavlinkWire,
    PilotSticks, PlatformInfo, Welcome,
};
use protocol::session::Timing;
use tokio::sync::{broadcast, mpsc};

use crate::link::adapter::FailsafePolicy;

/// How to serve.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub listen: SocketAddr,
    /// Simulated seconds per wall second.
    pub speed: f64,
    pub tls: quinn::ServerConfig,
    pub failsafe: FailsafePolicy,
    pub timing: Timing,
    pub vehicle_name: String,
    pub telemetry_rate_hz: f64,
    pub camera_rate_hz: f64,
    /// Command ids remembered per station, and stations remembered.
    pub ledger_window: usize,
    pub ledger_stations: usize,
    /// Connections served at once; more are refused at the QUIC level.
    pub max_connections: usize,
    /// The camera `welcome` describes ([`camera_info`]); `None` sends none.
    pub camera: Option<CameraInfo>,
    /// The platform pattern and the airframe `welcome` describes ([`super::describe_vehicle`]);
    /// `None` sends none.
    pub platform: Option<PlatformInfo>,
    pub airframe: Option<AirframeInfo>,
}

impl ServeOptions {
    pub fn new(listen: SocketAddr, tls: quinn::ServerConfig) -> Self {
        Self {
            listen,
            speed: 1.0,
            tls,
            failsafe: FailsafePolicy::default(),
            timing: Timing::default(),
            vehicle_name: "heliland-sim".into(),
            telemetry_rate_hz: protocol::TELEMETRY_RATE_HZ,
            camera_rate_hz: 2.0,
            ledger_window: 1024,
            ledger_stations: 64,
            max_connections: 64,
            camera: None,
            platform: None,
            airframe: None,
        }
    }
}

/// Errors starting the server.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("cannot listen on {addr}: {error}")]
    Bind { addr: SocketAddr, error: std::io::Error },
    #[error("--speed {0}: must be a number in (0, 1000]")]
    Speed(f64),
    #[error("cannot start the simulation thread: {0}")]
    Thread(std::io::Error),
}

/// A command the server applied (for tests and logs).
#[derive(Debug, Clone, PartialEq)]
pub struct Applied {
    pub station: u64,
    pub id: u64,
    pub command: Command,
    pub time_s: f64,
}

/// A connection the server closed, with its code.
#[derive(Debug, Clone, PartialEq)]
pub struct Closed {
    pub conn: u64,
    pub code: ErrorCode,
    pub reason: String,
}

/// What the server did, for tests, benchmarks and logs.
#[derive(Debug, Default)]
pub struct Stats {
    pub applied: Mutex<Vec<Applied>>,
    pub closed: Mutex<Vec<Closed>>,
    pub failsafes: AtomicU64,
    pub ticks: AtomicU64,
    pub telemetry_sent: AtomicU64,
    /// Bits of the simulation time (f64).
    pub(super) sim_time_bits: AtomicU64,
    pub refused_handshakes: AtomicU64,
    /// Pilot samples handed to the vehicle, dropped as out of order, dropped as not from the
    /// commander.
    pub pilot_used: AtomicU64,
    pub pilot_out_of_order: AtomicU64,
    pub pilot_not_commander: AtomicU64,
}

impl Stats {
    pub fn sim_time_s(&self) -> f64 {
        f64::from_bits(self.sim_time_bits.load(Ordering::Relaxed))
    }
    pub fn applied(&self) -> Vec<Applied> {
        self.applied.lock().map(|a| a.clone()).unwrap_or_default()
    }
    pub fn closed(&self) -> Vec<Closed> {
        self.closed.lock().map(|a| a.clone()).unwrap_or_default()
    }
}

/// A running server. Dropping it does not stop it: call [`ServerHandle::shutdown`].
#[derive(Debug)]
pub struct ServerHandle {
    pub(super) addr: SocketAddr,
    pub(super) stop: Arc<AtomicBool>,
    pub(super) sim: Option<std::thread::JoinHandle<()>>,
    pub(super) endpoint: quinn::Endpoint,
    pub stats: Arc<Stats>,
    pub(super) shared: Arc<Shared>,
}

impl ServerHandle {
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops the simulation and closes every connection with code `shutdown`.
    pub async fn shutdown(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.endpoint
            .close(quinn::VarInt::from_u32(ErrorCode::Shutdown.as_u32()), b"vehicle shutting down");
        if let Some(t) = self.sim.take() {
            let _ = tokio::task::spawn_blocking(move || t.join()).await;
        }
        self.endpoint.wait_idle().await;
    }

    /// Waits until the simulation thread ends (it only ends on shutdown).
    pub fn is_running(&self) -> bool {
        self.sim.as_ref().is_some_and(|t| !t.is_finished())
    }
}

/// A landing and take-off configuration for the vehicle to fly from now on (MAVLink's
/// `PARAM_SET` of a flight key), validated by the sender as the TOML configuration is.
#[derive(Debug, Clone)]
pub struct FlightConfigChange {
    pub landing: flight::control::landing::LandingConfig,
    pub takeoff: flight::control::takeoff::TakeoffConfig,
}

/// The vehicle's answer to a [`FlightConfigChange`]: its token, and why not.
pub type ConfigReply = mpsc::UnboundedSender<(u64, Result<(), String>)>;

pub(super) enum ToSim {
    Hello { conn: u64, station: u64, reply: mpsc::UnboundedSender<FromSim> },
    Command { conn: u64, station: u64, req: CommandRequest },
    Pilot { station: u64, sample: PilotSticks },
    Gone { conn: u64 },
    Configure { station: u64, token: u64, change: Box<FlightConfigChange>, reply: ConfigReply },
}

pub(super) enum FromSim {
    /// Boxed: it is most of the enum's size, and sent once per connection.
    Welcome(Box<Welcome>),
    Result(CommandResult),
}

/// What a station port's owner (the MAVLink endpoint) reports for telemetry's `mavlink`, asked
/// for at each sample on the simulation thread; it must not block.
pub type MavlinkReport = Arc<dyn Fn() -> MavlinkWire + Send + Sync>;

pub(super) struct Shared {
    pub(super) to_sim: Mutex<std::sync::mpsc::Sender<ToSim>>,
    pub(super) telemetry: broadcast::Sender<Arc<Vec<u8>>>,
    pub(super) camera: broadcast::Sender<Arc<Vec<u8>>>,
    pub(super) events: broadcast::Sender<Event>,
    pub(super) stats: Arc<Stats>,
    pub(super) timing: Timing,
    pub(super) next_conn: AtomicU64,
    /// Set by [`super::StationPort::report_mavlink`]: telemetry carries `mavlink` from then on.
    pub(super) mavlink: Mutex<Option<MavlinkReport>>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Shared")
    }
}

impl Shared {
    /// The MAVLink endpoint's report now, if one is attached.
    pub(super) fn mavlink_report(&self) -> Option<MavlinkWire> {
        let f = self.mavlink.lock().ok()?.clone()?;
        Some(f())
    }

    pub(super) fn send(&self, m: ToSim) {
        if let Ok(tx) = self.to_sim.lock() {
            let _ = tx.send(m);
        }
    }
}
