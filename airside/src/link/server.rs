//! The vehicle's QUIC server: the simulated vehicle steps on its own thread in real time × K,
//! and each station connection is a tokio task around a [`ServerSession`]. The two sides meet
//! only through non-blocking channels, so the network never stalls the simulation.
//!
//! - control (station-opened bidirectional stream): hello/welcome, commands, results, events;
//! - telemetry (vehicle-opened unidirectional stream): one frame per sample, 50 Hz wall time;
//! - camera (vehicle-opened unidirectional stream): camera frames at a low rate;
//! - datagrams: heartbeats, and the commander's pilot samples (sticks and switch) at 50 Hz.
//!
//! Commands are checked against command authority and the [`CommandLedger`] (never applied
//! twice), then applied by the [`Adapter`] on the simulation thread. Frames: see
//! `protocol::msg`.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use protocol::codec::{ErrorCode, encode_frame};
use protocol::msg::{
    CameraInfo, Command, CommandRequest, CommandResult, Event, EventKind, FEATURE_PILOT,
    FEATURE_TAKE_OFF, Message, PilotSticks, RejectCode, Welcome,
};
use protocol::session::{
    Authority, Channel, CommandLedger, PilotFilter, PilotVerdict, ServerEvent, ServerSession,
    Timing, Verdict,
};
use tokio::sync::{broadcast, mpsc};
use tokio::time::Instant;

use super::adapter::{Adapter, FailsafePolicy, LandingHooks};
use crate::config::AirsideConfig;
use crate::runtime::Vehicle;

/// The vehicle's camera for `welcome` (`None` without a camera in the loop): the intrinsics the
/// vehicle renders and sees with, the mount of its configuration.
pub fn camera_info(vehicle: &Vehicle, cfg: &AirsideConfig) -> Option<CameraInfo> {
    let c = vehicle.camera_renderer()?.camera();
    let mount = cfg.camera.body_from_camera();
    let (t, q) = (mount.translation.vector, mount.rotation);
    Some(CameraInfo {
        width_px: c.width_px,
        height_px: c.height_px,
        fx_px: c.fx_px,
        fy_px: c.fy_px,
        cx_px: c.cx_px,
        cy_px: c.cy_px,
        camera_in_body_m: [t.x, t.y, t.z],
        body_from_camera_wxyz: [q.w, q.i, q.j, q.k],
    })
}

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
    sim_time_bits: AtomicU64,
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
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    sim: Option<std::thread::JoinHandle<()>>,
    endpoint: quinn::Endpoint,
    pub stats: Arc<Stats>,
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

enum ToSim {
    Hello { conn: u64, station: u64, reply: mpsc::UnboundedSender<FromSim> },
    Command { conn: u64, station: u64, req: CommandRequest },
    Pilot { station: u64, sample: PilotSticks },
    Gone { conn: u64 },
}

enum FromSim {
    Welcome(Welcome),
    Result(CommandResult),
}

struct Shared {
    to_sim: Mutex<std::sync::mpsc::Sender<ToSim>>,
    telemetry: broadcast::Sender<Arc<Vec<u8>>>,
    camera: broadcast::Sender<Arc<Vec<u8>>>,
    events: broadcast::Sender<Event>,
    stats: Arc<Stats>,
    timing: Timing,
    next_conn: AtomicU64,
}

impl Shared {
    fn send(&self, m: ToSim) {
        if let Ok(tx) = self.to_sim.lock() {
            let _ = tx.send(m);
        }
    }
}

/// Starts serving `vehicle` (inside a tokio runtime). Returns once the socket is bound.
pub fn start<H: LandingHooks>(
    vehicle: Vehicle,
    hooks: H,
    opts: ServeOptions,
) -> Result<ServerHandle, ServeError> {
    if !(opts.speed.is_finite() && opts.speed > 0.0 && opts.speed <= 1000.0) {
        return Err(ServeError::Speed(opts.speed));
    }
    let endpoint = quinn::Endpoint::server(opts.tls.clone(), opts.listen)
        .map_err(|error| ServeError::Bind { addr: opts.listen, error })?;
    let addr =
        endpoint.local_addr().map_err(|error| ServeError::Bind { addr: opts.listen, error })?;
    let (to_sim, from_net) = std::sync::mpsc::channel();
    let stats = Arc::new(Stats::default());
    let shared = Arc::new(Shared {
        to_sim: Mutex::new(to_sim),
        telemetry: broadcast::channel(64).0,
        camera: broadcast::channel(4).0,
        events: broadcast::channel(256).0,
        stats: stats.clone(),
        timing: opts.timing,
        next_conn: AtomicU64::new(1),
    });
    let stop = Arc::new(AtomicBool::new(false));
    let sim = SimLoop {
        vehicle,
        adapter: Adapter::new(hooks),
        opts: opts.clone(),
        inbox: from_net,
        shared: shared.clone(),
        conns: HashMap::new(),
        ledger: CommandLedger::new(opts.ledger_window, opts.ledger_stations),
        authority: Authority::default(),
        pilot: PilotFilter::new(),
        stop: stop.clone(),
    };
    let sim = std::thread::Builder::new()
        .name("airside-sim".into())
        .spawn(move || sim.run())
        .map_err(ServeError::Thread)?;
    let ep = endpoint.clone();
    let max = opts.max_connections;
    tokio::spawn(async move {
        let active = Arc::new(AtomicU64::new(0));
        while let Some(incoming) = ep.accept().await {
            if active.load(Ordering::Relaxed) >= max as u64 {
                incoming.refuse();
                continue;
            }
            let (s, a) = (shared.clone(), active.clone());
            a.fetch_add(1, Ordering::Relaxed);
            tokio::spawn(async move {
                serve_connection(incoming, s).await;
                a.fetch_sub(1, Ordering::Relaxed);
            });
        }
    });
    Ok(ServerHandle { addr, stop, sim: Some(sim), endpoint, stats })
}

struct ConnInfo {
    station: u64,
    reply: mpsc::UnboundedSender<FromSim>,
}

struct SimLoop<H> {
    vehicle: Vehicle,
    adapter: Adapter<H>,
    opts: ServeOptions,
    inbox: std::sync::mpsc::Receiver<ToSim>,
    shared: Arc<Shared>,
    conns: HashMap<u64, ConnInfo>,
    ledger: CommandLedger,
    authority: Authority,
    pilot: PilotFilter,
    stop: Arc<AtomicBool>,
}

fn wall_time_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

impl<H: LandingHooks> SimLoop<H> {
    fn run(mut self) {
        let dt_s = self.vehicle.world().dt_s();
        let start = std::time::Instant::now();
        let mut sim_base_s = self.vehicle.time_s();
        let mut wall_base = start;
        let tel_period = Duration::from_secs_f64(1.0 / self.opts.telemetry_rate_hz.max(0.1));
        let cam_period = Duration::from_secs_f64(1.0 / self.opts.camera_rate_hz.max(0.01));
        let mut next_tel = start;
        let mut next_cam = start;
        // At most this much simulated time per pass, so requests and telemetry keep flowing.
        let max_steps_per_pass = ((0.05 * self.opts.speed) / dt_s).ceil().max(1.0) as u64;
        while !self.stop.load(Ordering::Relaxed) {
            let now = std::time::Instant::now();
            let target_s = sim_base_s + (now - wall_base).as_secs_f64() * self.opts.speed;
            let due = ((target_s - self.vehicle.time_s()) / dt_s).floor().max(0.0) as u64;
            if due > 10 * max_steps_per_pass {
                // Too far behind (slow machine): let simulated time slip instead of racing.
                sim_base_s = self.vehicle.time_s();
                wall_base = now;
            }
            for _ in 0..due.min(max_steps_per_pass) {
                self.vehicle.step();
                self.adapter.after_step(&self.vehicle);
            }
            self.shared.stats.ticks.fetch_add(due.min(max_steps_per_pass), Ordering::Relaxed);
            self.shared
                .stats
                .sim_time_bits
                .store(self.vehicle.time_s().to_bits(), Ordering::Relaxed);

            while let Ok(m) = self.inbox.try_recv() {
                self.on_message(m);
            }

            let now = std::time::Instant::now();
            if now >= next_tel {
                next_tel = (next_tel + tel_period).max(now);
                self.publish_telemetry();
            }
            if now >= next_cam {
                next_cam = (next_cam + cam_period).max(now);
                if let Some(f) = self.adapter.hooks_mut().camera_frame(&self.vehicle)
                    && let Ok(b) = encode_frame(&Message::CameraFrame(f))
                {
                    let _ = self.shared.camera.send(Arc::new(b));
                }
            }
            if due <= max_steps_per_pass {
                std::thread::sleep(Duration::from_micros(500));
            }
        }
    }

    fn stations(&self) -> u32 {
        self.conns.len() as u32
    }

    fn publish_telemetry(&mut self) {
        for e in self.adapter.events(&self.vehicle) {
            let _ = self.shared.events.send(e);
        }
        let t = self.adapter.telemetry(
            &self.vehicle,
            self.authority.commander(),
            self.stations(),
            wall_time_us(),
        );
        match encode_frame(&Message::Telemetry(Box::new(t))) {
            Ok(b) => {
                let _ = self.shared.telemetry.send(Arc::new(b));
                self.shared.stats.telemetry_sent.fetch_add(1, Ordering::Relaxed);
            }
            Err(e) => eprintln!("airside: telemetry not sent: {e}"),
        }
    }

    fn station_connected(&self, station: u64) -> bool {
        self.conns.values().any(|c| c.station == station)
    }

    fn on_message(&mut self, m: ToSim) {
        match m {
            ToSim::Hello { conn, station, reply } => {
                let w = Welcome {
                    version: protocol::PROTOCOL_VERSION,
                    vehicle_name: self.opts.vehicle_name.clone(),
                    simulated: true,
                    commander: self.authority.commander(),
                    last_command_id: self.ledger.highest(station),
                    features: vec![FEATURE_PILOT.into(), FEATURE_TAKE_OFF.into()],
                    camera: self.opts.camera.clone(),
                };
                let _ = reply.send(FromSim::Welcome(w));
                self.conns.insert(conn, ConnInfo { station, reply });
            }
            ToSim::Command { conn, station, req } => {
                let result = self.on_command(station, req);
                if let Some(c) = self.conns.get(&conn) {
                    let _ = c.reply.send(FromSim::Result(result));
                }
            }
            ToSim::Pilot { station, sample } => {
                // Received now: the vehicle times staleness from this moment (vehicle time).
                let counter = match self.pilot.check(station, &sample, &self.authority) {
                    PilotVerdict::Use => {
                        self.adapter.pilot(&mut self.vehicle, sample.sticks, sample.manual);
                        &self.shared.stats.pilot_used
                    }
                    PilotVerdict::OutOfOrder => &self.shared.stats.pilot_out_of_order,
                    PilotVerdict::NotCommander => &self.shared.stats.pilot_not_commander,
                };
                counter.fetch_add(1, Ordering::Relaxed);
            }
            ToSim::Gone { conn } => {
                let Some(info) = self.conns.remove(&conn) else { return };
                if self.authority.commander() == Some(info.station)
                    && !self.station_connected(info.station)
                {
                    let action = self.adapter.failsafe(&mut self.vehicle, self.opts.failsafe);
                    self.shared.stats.failsafes.fetch_add(1, Ordering::Relaxed);
                    let e = self.adapter.make_event(&self.vehicle, EventKind::Failsafe { action });
                    let _ = self.shared.events.send(e);
                }
            }
        }
    }

    fn on_command(&mut self, station: u64, req: CommandRequest) -> CommandResult {
        match self.ledger.check(station, req.id) {
            Verdict::Duplicate(r) => return r,
            Verdict::Stale => {
                return CommandResult::rejected(
                    req.id,
                    RejectCode::StaleId,
                    "command id older than the remembered window; not applied",
                );
            }
            Verdict::Fresh => {}
        }
        let id = req.id;
        let mut authority_changed = false;
        let result = match &req.command {
            Command::TakeCommand => {
                let holder_connected =
                    self.authority.commander().is_some_and(|h| self.station_connected(h));
                match self.authority.take(station, holder_connected) {
                    Ok(changed) => {
                        authority_changed = changed;
                        CommandResult::accepted(id)
                    }
                    Err(why) => CommandResult::rejected(id, RejectCode::NotCommander, why),
                }
            }
            Command::ReleaseCommand => match self.authority.release(station) {
                Ok(changed) => {
                    authority_changed = changed;
                    CommandResult::accepted(id)
                }
                Err(why) => CommandResult::rejected(id, RejectCode::NotCommander, why),
            },
            c if !self.authority.allows(station) => CommandResult::rejected(
                id,
                RejectCode::NotCommander,
                match self.authority.commander() {
                    Some(h) => format!("station {h:016x} holds command"),
                    None => format!("send take_command before `{c:?}`"),
                },
            ),
            c => match self.adapter.apply(&mut self.vehicle, c) {
                Ok(()) => {
                    if let Ok(mut a) = self.shared.stats.applied.lock() {
                        a.push(Applied {
                            station,
                            id,
                            command: c.clone(),
                            time_s: self.vehicle.time_s(),
                        });
                    }
                    CommandResult::accepted(id)
                }
                Err((code, why)) => CommandResult::rejected(id, code, why),
            },
        };
        self.ledger.record(station, result.clone());
        if authority_changed {
            let e = self.adapter.make_event(
                &self.vehicle,
                EventKind::CommanderChanged { commander: self.authority.commander() },
            );
            let _ = self.shared.events.send(e);
        }
        result
    }
}

/// How long an error close waits for the station to acknowledge the control stream's reset.
const CLOSE_LINGER: Duration = Duration::from_secs(3);

/// Closes with `e` so that the station learns the code (§7). A CONNECTION_CLOSE is sent once,
/// and quinn answers the station's later packets with it again only for three probe timeouts
/// (tens of milliseconds on a short path): when that one packet is lost, the station's next
/// packet would meet a forgotten connection and a stateless reset, and the station would learn
/// no code. So an error first resets the control stream with the same code (RESET_STREAM is
/// resent until acknowledged), and the connection is closed once the station has acknowledged
/// it (or after [`CLOSE_LINGER`]), on a path just shown to work, while the station is still
/// reading.
async fn close_reaching_the_station(
    conn: &quinn::Connection,
    control: Option<&mut quinn::SendStream>,
    e: &protocol::LinkError,
) {
    let code = quinn::VarInt::from_u32(e.code.as_u32());
    if e.code != ErrorCode::NoError
        && let Some(s) = control
        && s.reset(code).is_ok()
    {
        let deadline = Instant::now() + CLOSE_LINGER;
        // A reset stream is forgotten (and `stopped` completes) once the reset is
        // acknowledged; the station may also stop the stream or close the connection itself.
        while Instant::now() < deadline && conn.close_reason().is_none() {
            if tokio::time::timeout(Duration::from_millis(20), s.stopped()).await.is_ok() {
                break;
            }
        }
    }
    conn.close(code, e.reason.as_bytes());
}

enum Input {
    Control(Vec<u8>),
    ControlFinished,
    ControlFailed,
}

fn spawn_writer(
    conn: quinn::Connection,
    mut rx: broadcast::Receiver<Arc<Vec<u8>>>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let Ok(mut s) = conn.open_uni().await else { return };
        loop {
            match rx.recv().await {
                Ok(bytes) => {
                    if s.write_all(&bytes).await.is_err() {
                        return;
                    }
                }
                // A slow station skips samples; the vehicle never waits for it.
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => return,
            }
        }
    })
}

async fn serve_connection(incoming: quinn::Incoming, shared: Arc<Shared>) {
    let conn = match incoming.await {
        Ok(c) => c,
        Err(e) => {
            shared.stats.refused_handshakes.fetch_add(1, Ordering::Relaxed);
            eprintln!("airside: refused a connection at the handshake: {e}");
            return;
        }
    };
    let id = shared.next_conn.fetch_add(1, Ordering::Relaxed);
    let mut session = ServerSession::new(Instant::now().into_std(), shared.timing);
    let (reply_tx, mut replies) = mpsc::unbounded_channel();
    let (in_tx, mut inputs) = mpsc::unbounded_channel();
    let mut control: Option<quinn::SendStream> = None;
    let mut events = shared.events.subscribe();
    let mut writers: Vec<tokio::task::JoinHandle<()>> = Vec::new();
    let mut said_hello = false;
    let mut reader: Option<tokio::task::JoinHandle<()>> = None;

    loop {
        // Outputs first.
        let mut write_failed = false;
        while let Some(t) = session.poll_transmit() {
            match (t.channel, control.as_mut()) {
                (Channel::Control, Some(s)) => {
                    if s.write_all(&t.bytes).await.is_err() {
                        write_failed = true;
                        break;
                    }
                }
                (Channel::Control, None) => {}
                (Channel::Datagram, _) => {
                    let _ = conn.send_datagram(bytes::Bytes::from(t.bytes));
                }
            }
        }
        if write_failed {
            break;
        }
        let mut closed = None;
        while let Some(ev) = session.poll_event() {
            match ev {
                ServerEvent::Hello(h) => {
                    said_hello = true;
                    shared.send(ToSim::Hello {
                        conn: id,
                        station: h.station_id,
                        reply: reply_tx.clone(),
                    });
                }
                ServerEvent::Command(req) => {
                    if let Some(station) = session.station_id() {
                        shared.send(ToSim::Command { conn: id, station, req });
                    }
                }
                ServerEvent::Pilot(sample) => {
                    if let Some(station) = session.station_id() {
                        shared.send(ToSim::Pilot { station, sample });
                    }
                }
                ServerEvent::Closed(e) => closed = Some(e),
            }
        }
        if let Some(e) = closed {
            // Nothing the station sends is handled any more.
            if let Some(r) = reader.take() {
                r.abort();
            }
            for w in writers.drain(..) {
                w.abort();
            }
            close_reaching_the_station(&conn, control.as_mut(), &e).await;
            if let Ok(mut c) = shared.stats.closed.lock() {
                c.push(Closed { conn: id, code: e.code, reason: e.reason.clone() });
            }
            if e.code != ErrorCode::NoError {
                eprintln!("airside: closed connection {id}: {e}");
            }
            break;
        }
        let deadline = session.poll_timeout().map(Instant::from_std);
        let timer = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            s = conn.accept_bi(), if control.is_none() => match s {
                Ok((send, mut recv)) => {
                    control = Some(send);
                    let tx = in_tx.clone();
                    reader = Some(tokio::spawn(async move {
                        let mut buf = vec![0u8; 64 * 1024];
                        loop {
                            match recv.read(&mut buf).await {
                                Ok(Some(n)) => {
                                    if tx.send(Input::Control(buf[..n].to_vec())).is_err() {
                                        return;
                                    }
                                }
                                Ok(None) => {
                                    let _ = tx.send(Input::ControlFinished);
                                    return;
                                }
                                Err(_) => {
                                    let _ = tx.send(Input::ControlFailed);
                                    return;
                                }
                            }
                        }
                    }));
                }
                Err(_) => break,
            },
            i = inputs.recv() => {
                let now = Instant::now().into_std();
                match i {
                    Some(Input::Control(b)) => session.handle_control(now, &b),
                    Some(Input::ControlFinished) => session.handle_control_finished(now),
                    Some(Input::ControlFailed) | None => break,
                }
            }
            d = conn.read_datagram() => match d {
                Ok(b) => session.handle_datagram(Instant::now().into_std(), &b),
                Err(_) => break,
            },
            r = replies.recv() => match r {
                Some(FromSim::Welcome(w)) => {
                    session.welcome(Instant::now().into_std(), w);
                    writers.push(spawn_writer(conn.clone(), shared.telemetry.subscribe()));
                    writers.push(spawn_writer(conn.clone(), shared.camera.subscribe()));
                }
                Some(FromSim::Result(r)) => session.send_result(r),
                None => break,
            },
            e = events.recv() => match e {
                Ok(e) => session.send_event(e),
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => break,
            },
            _ = timer => session.handle_timeout(Instant::now().into_std()),
        }
    }
    for w in writers {
        w.abort();
    }
    if let Some(r) = reader {
        r.abort();
    }
    if said_hello {
        shared.send(ToSim::Gone { conn: id });
    }
}
