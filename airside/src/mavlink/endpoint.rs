//! The MAVLink endpoint's task: one UDP socket, the ground stations heard on it, the streams,
//! the commands in flight through the server, the parameters.
//!
//! A ground station is keyed by its (system, component) ids. It connects to the server as a
//! station when its first authenticated frame arrives and disconnects when no authenticated
//! heartbeat of it arrived for the heartbeat timeout: if it held command, the server applies
//! the link-loss failsafe as for a QUIC station. Frames: see [`super::streams`].

use std::collections::{HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::*;
use protocol::codec::FrameDecoder;
use protocol::msg::{
    Command, CommandResult, Event, EventKind, GpsSample, MavlinkPeerWire, MavlinkWire, Message,
    Telemetry, VisionSample, event_text,
};
use tokio::net::UdpSocket;
use tokio::sync::{broadcast, mpsc};

use super::codec::{Sender, decode, split_datagram, statustext_chunks};
use super::commands::{self, Cmd, Context, Plan};
use super::options::{MavlinkAddr, MavlinkError, MavlinkHandle, MavlinkOptions, MavlinkStats};
use super::params::{self, Params};
use super::rates::Schedule;
use super::signing::{Signer, Verdict, Verifier, timestamp_now};
use super::streams::{self, Freshness, Home, StreamContext};
use crate::link::{ConfigReply, FlightConfigChange, LocalStation, StationPort};

/// The vehicle's component: the autopilot.
const COMPONENT: u8 = 1;
/// The first of the station ids MAVLink stations get ("MAVL" in ASCII, then system and
/// component), apart from the QUIC stations' random 64-bit ids.
const STATION_BASE: u64 = 0x4d41_564c_0000_0000;

/// Streams and events go on to a station for this long after its last authenticated frame
/// (longer than the heartbeat timeout: a station whose uplink failed still sees the failsafe).
const AUDIENCE_WINDOW: Duration = Duration::from_secs(30);

/// The station id of a MAVLink ground station.
pub fn station_id(system: u32, component: u8) -> u64 {
    STATION_BASE | (u64::from(system & 0xff) << 8) | u64::from(component)
}

/// Starts the endpoint on a running server (inside a tokio runtime).
pub async fn start(opts: MavlinkOptions, port: StationPort) -> Result<MavlinkHandle, MavlinkError> {
    opts.validate()?;
    let bind: SocketAddr = match opts.addr {
        MavlinkAddr::In(a) => a,
        MavlinkAddr::Out(a) if a.is_ipv4() => {
            "0.0.0.0:0".parse().map_err(|_| MavlinkError::Address(a.to_string()))?
        }
        MavlinkAddr::Out(a) => {
            let _ = a;
            "[::]:0".parse().map_err(|_| MavlinkError::Address(a.to_string()))?
        }
    };
    let socket = UdpSocket::bind(bind).await.map_err(MavlinkError::Bind)?;
    let local_addr = socket.local_addr().map_err(MavlinkError::Bind)?;
    let stats = Arc::new(MavlinkStats::default());
    let board: Arc<Mutex<PeerBoard>> = Arc::default();
    let (s, b) = (stats.clone(), board.clone());
    port.report_mavlink(Arc::new(move || MavlinkWire {
        dropped: s.drops(),
        peers: b.lock().map(|b| b.wire(Instant::now())).unwrap_or_default(),
    }));
    let mut ep = Endpoint::new(opts, port, socket, stats.clone());
    ep.board = board;
    let task = tokio::spawn(ep.run());
    Ok(MavlinkHandle { local_addr, stats, task })
}

/// What the server's telemetry says of each ground station heard (`telemetry.mavlink.peers`),
/// written by the endpoint's task, read on the simulation thread.
#[derive(Debug, Default)]
struct PeerBoard(HashMap<(u32, u8), PeerSeen>);

#[derive(Debug, Clone)]
struct PeerSeen {
    addr: SocketAddr,
    signed: bool,
    connected: bool,
    last_frame: Instant,
    last_heartbeat: Instant,
}

impl PeerBoard {
    /// The stations heard within the audience window, by ids; `commander` is the server's to
    /// set.
    fn wire(&self, now: Instant) -> Vec<MavlinkPeerWire> {
        let mut out: Vec<MavlinkPeerWire> = self
            .0
            .iter()
            .filter(|(_, p)| now.duration_since(p.last_frame) <= AUDIENCE_WINDOW)
            .map(|(&(sys, comp), p)| MavlinkPeerWire {
                system_id: sys,
                component_id: u32::from(comp),
                address: p.addr.to_string(),
                signed: p.signed,
                station_id: station_id(sys, comp),
                commander: false,
                connected: p.connected,
                heartbeat_age_s: now.duration_since(p.last_heartbeat).as_secs_f64(),
            })
            .collect();
        out.sort_by_key(|p| (p.system_id, p.component_id));
        out
    }
}

struct Peer {
    addr: SocketAddr,
    /// The last authenticated frame, and the last authenticated heartbeat.
    last_frame: Instant,
    last_heartbeat: Instant,
    station: Option<LocalStation>,
    /// Command ids of this station (kept across reconnects: the server remembers them).
    next_id: u64,
}

/// A MAVLink command being carried out as protocol commands, one after the other.
struct Pending {
    peer: (u32, u8),
    /// The command to acknowledge (`None`: SET_POSITION_TARGET_GLOBAL_INT, which has no ack).
    ack: Option<MavCmd>,
    rest: VecDeque<Command>,
}

type ResultTx = mpsc::UnboundedSender<(u64, CommandResult)>;

struct Endpoint {
    opts: MavlinkOptions,
    port: StationPort,
    socket: UdpSocket,
    stats: Arc<MavlinkStats>,
    sender: Sender,
    verifier: Verifier,
    peers: HashMap<(u32, u8), Peer>,
    /// By station and command id.
    pending: HashMap<(u64, u64), Pending>,
    results: (ResultTx, mpsc::UnboundedReceiver<(u64, CommandResult)>),
    schedule: Schedule,
    params: Params,
    telemetry: Option<Telemetry>,
    last_gps: Option<GpsSample>,
    last_vision: Option<VisionSample>,
    home: Home,
    fresh: Freshness,
    failsafe: bool,
    statustext_id: u16,
    board: Arc<Mutex<PeerBoard>>,
    /// The vehicle's answers to flight-key changes, and the changes waiting for one, by token.
    configs: (ConfigReply, mpsc::UnboundedReceiver<ConfigAnswer>),
    pending_params: HashMap<u64, PendingParam>,
    next_token: u64,
}

/// The vehicle's answer to a flight-key change: its token, and why not.
type ConfigAnswer = (u64, Result<(), String>);

/// A `PARAM_SET` of a flight key the vehicle has not answered yet.
struct PendingParam {
    to: SocketAddr,
    name: String,
    /// The whole configuration with the new value, validated.
    staged: Box<crate::config::AirsideConfig>,
}

/// Counts one frame into its counter.
fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

impl Endpoint {
    fn new(
        opts: MavlinkOptions,
        port: StationPort,
        socket: UdpSocket,
        stats: Arc<MavlinkStats>,
    ) -> Self {
        let key = opts.key.clone();
        let params = Params::new(&opts.cfg, opts.heartbeat_timeout.as_secs_f32());
        Self {
            sender: Sender::new(opts.system_id, COMPONENT, Signer::new(key.clone(), 0)),
            verifier: Verifier::new(key),
            opts,
            port,
            socket,
            stats,
            peers: HashMap::new(),
            pending: HashMap::new(),
            results: mpsc::unbounded_channel(),
            schedule: Schedule::new(Instant::now()),
            params,
            telemetry: None,
            last_gps: None,
            last_vision: None,
            home: Home::default(),
            fresh: Freshness::default(),
            failsafe: false,
            statustext_id: 0,
            board: Arc::default(),
            configs: mpsc::unbounded_channel(),
            pending_params: HashMap::new(),
            next_token: 0,
        }
    }

    fn heartbeat_timeout(&self) -> Duration {
        let s = self.params.value(params::HEARTBEAT_TIMEOUT).unwrap_or(5.0);
        Duration::from_secs_f32(s.max(0.1))
    }

    async fn run(mut self) {
        let mut telemetry = self.port.telemetry();
        let mut events = self.port.events();
        let mut tick = tokio::time::interval(Duration::from_millis(10));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut buf = vec![0u8; 65_536];
        loop {
            tokio::select! {
                // An error is an ICMP port unreachable from a station that went away, or the
                // like: nothing to do about it.
                r = self.socket.recv_from(&mut buf) => if let Ok((n, from)) = r {
                    let datagram = buf[..n].to_vec();
                    self.on_datagram(&datagram, from);
                },
                t = telemetry.recv() => match t {
                    Ok(frame) => self.on_telemetry_frame(&frame),
                    Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => return,
                },
                e = events.recv() => match e {
                    Ok(e) => self.on_event(&e),
                    Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => return,
                },
                r = self.results.1.recv() => {
                    if let Some((station, result)) = r {
                        self.on_result(station, &result);
                    }
                }
                c = self.configs.1.recv() => {
                    if let Some((token, result)) = c {
                        self.on_config_result(token, result);
                    }
                }
                _ = tick.tick() => self.on_tick(),
            }
        }
    }

    // ---- out ----

    fn send_to(&mut self, msg: &MavMessage, to: SocketAddr) {
        let bytes = self.sender.encode(msg, timestamp_now());
        if self.socket.try_send_to(&bytes, to).is_ok() {
            bump(&self.stats.sent);
        }
    }

    /// Where streams and events go: the `udpout` address, and every station heard lately.
    fn audience(&self) -> Vec<SocketAddr> {
        let now = Instant::now();
        let mut out: Vec<SocketAddr> = Vec::new();
        if let MavlinkAddr::Out(a) = self.opts.addr {
            out.push(a);
        }
        for p in self.peers.values() {
            if now.duration_since(p.last_frame) <= AUDIENCE_WINDOW && !out.contains(&p.addr) {
                out.push(p.addr);
            }
        }
        out
    }

    fn broadcast(&mut self, msg: &MavMessage) {
        for a in self.audience() {
            self.send_to(msg, a);
        }
    }

    fn statustext(&mut self, severity: MavSeverity, text: &str, to: Option<SocketAddr>) {
        let chunked = text.len() > 50;
        if chunked {
            self.statustext_id = self.statustext_id.wrapping_add(1).max(1);
        }
        let id = if chunked { self.statustext_id } else { 0 };
        for msg in statustext_chunks(severity, text, id) {
            match to {
                Some(a) => self.send_to(&msg, a),
                None => self.broadcast(&msg),
            }
        }
    }

    fn context(&self) -> StreamContext {
        StreamContext {
            geo: self.opts.cfg.geo,
            vision_in_loop: self.opts.cfg.sim.camera_in_loop,
            board_size_m: self.opts.cfg.platform.board_size_m,
            dropped: self.stats.dropped(),
            failsafe: self.failsafe,
        }
    }

    /// Message `id` built now, if the vehicle has it.
    fn build(&self, id: u32) -> Option<MavMessage> {
        let ctx = self.context();
        if id == AUTOPILOT_VERSION_DATA::ID {
            return Some(streams::autopilot_version(self.opts.system_id));
        }
        let t = self.telemetry.as_ref()?;
        Some(match id {
            HEARTBEAT_DATA::ID => streams::heartbeat(t, &ctx),
            SYS_STATUS_DATA::ID => streams::sys_status(t, &ctx, &self.fresh),
            ATTITUDE_DATA::ID => streams::attitude(t),
            GLOBAL_POSITION_INT_DATA::ID => streams::global_position(t, &ctx, &self.home),
            LOCAL_POSITION_NED_DATA::ID => streams::local_position(t),
            GPS_RAW_INT_DATA::ID => streams::gps_raw(self.last_gps.as_ref()?, &ctx),
            HOME_POSITION_DATA::ID => streams::home_position(t, &ctx, &self.home)?,
            EXTENDED_SYS_STATE_DATA::ID => streams::extended_sys_state(t),
            ESTIMATOR_STATUS_DATA::ID => streams::estimator_status(t, &self.fresh),
            LANDING_TARGET_DATA::ID => streams::landing_target(self.last_vision.as_ref()?, t, &ctx),
            _ => return None,
        })
    }

    fn on_tick(&mut self) {
        let now = Instant::now();
        for id in self.schedule.due(now) {
            if let Some(m) = self.build(id) {
                self.broadcast(&m);
            }
        }
        // Stations whose heartbeats stopped: gone (the server's failsafe if one commanded).
        let timeout = self.heartbeat_timeout();
        let mut lost = Vec::new();
        for (k, p) in &mut self.peers {
            if p.station.is_some() && now.duration_since(p.last_heartbeat) > timeout {
                p.station = None;
                lost.push(*k);
            }
        }
        if !lost.is_empty()
            && let Ok(mut b) = self.board.lock()
        {
            for k in &lost {
                if let Some(p) = b.0.get_mut(k) {
                    p.connected = false;
                }
            }
        }
        for (sys, comp) in lost {
            eprintln!(
                "airside: mavlink station {sys}/{comp}: no heartbeat for {timeout:?}, disconnected"
            );
        }
    }

    // ---- from the server ----

    fn on_telemetry_frame(&mut self, frame: &[u8]) {
        let mut d = FrameDecoder::new();
        d.push(frame);
        let Ok(Some(Message::Telemetry(t))) = d.next_message() else { return };
        self.home.update(&t);
        self.fresh.update(&t);
        if let Some(g) = t.gps.last() {
            self.last_gps = Some(g.clone());
        }
        let fixes = t.vision.clone();
        self.telemetry = Some(*t);
        // Each vision fix goes out as it comes (a precision landing fuses every one).
        for fix in fixes {
            if let Some(t) = &self.telemetry {
                let m = streams::landing_target(&fix, t, &self.context());
                self.broadcast(&m);
            }
            self.last_vision = Some(fix);
        }
    }

    fn on_event(&mut self, e: &Event) {
        match &e.kind {
            EventKind::Failsafe { .. } => self.failsafe = true,
            EventKind::CommanderChanged { commander: Some(_) } => self.failsafe = false,
            _ => {}
        }
        let (text, level) = event_text(e);
        let severity = if level == protocol::msg::LEVEL_WARN {
            MavSeverity::MAV_SEVERITY_WARNING
        } else {
            MavSeverity::MAV_SEVERITY_INFO
        };
        self.statustext(severity, &text, None);
    }

    fn on_result(&mut self, station: u64, r: &CommandResult) {
        let Some(mut p) = self.pending.remove(&(station, r.id)) else { return };
        if r.is_accepted() && p.rest.is_empty() {
            // A station commands again: the failsafe's emergency is over.
            self.failsafe = false;
        }
        if r.is_accepted()
            && let Some(next) = p.rest.pop_front()
        {
            if let Some(key) = self.submit(p.peer, next) {
                self.pending.insert(key, p);
            }
            return;
        }
        let addr = self.peers.get(&p.peer).map(|x| x.addr);
        if !r.is_accepted()
            && let Some(a) = addr
        {
            self.statustext(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("refused: {}", r.reason),
                Some(a),
            );
        }
        if let (Some(cmd), Some(a)) = (p.ack, addr) {
            self.ack(cmd, commands::mav_result(r), p.peer, a);
        }
    }

    // ---- from the stations ----

    fn on_datagram(&mut self, buf: &[u8], from: SocketAddr) {
        let (frames, junk) = split_datagram(buf);
        if junk.bad_bytes > 0 {
            bump(&self.stats.malformed);
        }
        for _ in 0..junk.unknown_ids {
            bump(&self.stats.unknown_id);
        }
        for raw in frames {
            let sys = raw.system_id();
            let comp = raw.component_id();
            if sys == u32::from(self.opts.system_id) && comp == COMPONENT {
                // Our own frames looped back (a broadcast address): not a station.
                continue;
            }
            let verdict = self.verifier.check(&raw, timestamp_now());
            let counter = match verdict {
                Verdict::Signed => None,
                Verdict::Unsigned => Some(&self.stats.unsigned),
                Verdict::BadSignature => Some(&self.stats.bad_signature),
                Verdict::Replayed => Some(&self.stats.replayed),
            };
            if let Some(c) = counter {
                bump(c);
                // Insecure mode lets unsigned frames through, never forged or replayed ones.
                if !(self.opts.insecure && verdict == Verdict::Unsigned) {
                    continue;
                }
            }
            let Some(msg) = decode(&raw) else {
                bump(&self.stats.malformed);
                continue;
            };
            bump(&self.stats.accepted);
            let signed = verdict == Verdict::Signed;
            self.heard((sys, comp), from, matches!(msg, MavMessage::HEARTBEAT(_)), signed);
            self.on_message((sys, comp), from, msg);
        }
    }

    /// An authenticated frame from a station: it is (still) connected.
    fn heard(&mut self, key: (u32, u8), from: SocketAddr, heartbeat: bool, signed: bool) {
        let now = Instant::now();
        let p = self.peers.entry(key).or_insert_with(|| Peer {
            addr: from,
            last_frame: now,
            last_heartbeat: now,
            station: None,
            next_id: 1,
        });
        p.addr = from;
        p.last_frame = now;
        if heartbeat || p.station.is_none() {
            p.last_heartbeat = now;
        }
        if let Ok(mut b) = self.board.lock() {
            b.0.insert(
                key,
                PeerSeen {
                    addr: from,
                    signed,
                    connected: true,
                    last_frame: now,
                    last_heartbeat: p.last_heartbeat,
                },
            );
        }
        if p.station.is_none() {
            let id = station_id(key.0, key.1);
            p.station = Some(self.port.connect(id, self.results.0.clone()));
            eprintln!(
                "airside: mavlink station {}/{} connected from {from} (station {id:016x})",
                key.0, key.1
            );
        }
    }

    fn for_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.opts.system_id) && (component == 0 || component == COMPONENT)
    }

    #[expect(
        deprecated,
        reason = "MAVProxy and ArduPilot's ground stations still set rates with REQUEST_DATA_STREAM"
    )]
    fn on_message(&mut self, peer: (u32, u8), from: SocketAddr, msg: MavMessage) {
        match msg {
            MavMessage::COMMAND_LONG(c) if self.for_us(c.target_system, c.target_component) => {
                self.on_command(peer, from, &Cmd::from_long(&c));
            }
            MavMessage::COMMAND_INT(c) if self.for_us(c.target_system, c.target_component) => {
                self.on_command(peer, from, &Cmd::from_int(&c));
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let plan = commands::plan_position_target(&m, &self.command_context());
                self.carry_out(peer, from, None, plan);
            }
            MavMessage::PARAM_REQUEST_LIST(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                for i in 0..self.params.len() {
                    self.send_param(i, from);
                }
            }
            MavMessage::PARAM_REQUEST_READ(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                let i = if m.param_index >= 0 {
                    Some(m.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    self.params.find(&params::name_of(&m.param_id[..])).map(|(i, _)| i)
                };
                if let Some(i) = i {
                    self.send_param(i, from);
                }
            }
            MavMessage::PARAM_SET(m) if self.for_us(m.target_system, m.target_component) => {
                let name = params::name_of(&m.param_id[..]);
                self.on_param_set(peer, from, &name, m.param_value);
            }
            MavMessage::REQUEST_DATA_STREAM(m)
                if self.for_us(m.target_system, m.target_component) =>
            {
                self.schedule.set_all(m.start_stop != 0 && m.req_message_rate > 0, Instant::now());
            }
            _ => {}
        }
    }

    /// `PARAM_SET`: the endpoint's own value at once; a flight key validated with the whole
    /// configuration, then handed to the vehicle, and answered when it took it
    /// ([`Self::on_config_result`]). Every refusal is answered with the value in force.
    fn on_param_set(&mut self, peer: (u32, u8), from: SocketAddr, name: &str, value: f32) {
        let flight = self
            .params
            .find(name)
            .is_some_and(|(_, p)| matches!(p.settable, params::Settable::Config(_)));
        if !flight {
            match self.params.set(name, value) {
                Ok((i, _)) => self.send_param(i, from),
                Err(e) => self.param_refused(from, name, &e.to_string(), true),
            }
            return;
        }
        if !self.pending_params.is_empty() {
            // Each change is staged on the configuration in force: one at a time.
            let why = format!("{name}: another parameter change is under way; send it again");
            self.param_refused(from, name, &why, false);
            return;
        }
        let staged = match self.params.stage(&self.opts.cfg, name, value) {
            Ok(s) => s,
            Err(e) => {
                self.param_refused(from, name, &e.to_string(), true);
                return;
            }
        };
        let Some(station) = self.peers.get(&peer).and_then(|p| p.station.as_ref()) else {
            return;
        };
        self.next_token += 1;
        let token = self.next_token;
        let change =
            FlightConfigChange { landing: staged.landing.clone(), takeoff: staged.takeoff.clone() };
        station.configure(token, change, self.configs.0.clone());
        self.pending_params.insert(
            token,
            PendingParam { to: from, name: name.to_string(), staged: Box::new(staged) },
        );
    }

    fn on_config_result(&mut self, token: u64, result: Result<(), String>) {
        let Some(p) = self.pending_params.remove(&token) else { return };
        match result {
            Ok(()) => {
                let old = self.params.value(&p.name);
                self.opts.cfg = *p.staged;
                self.params.refresh(&self.opts.cfg);
                let mode = self.telemetry.as_ref().map(|t| t.mode);
                if let (Some(old), Some(new), Some(mode)) = (old, self.params.value(&p.name), mode)
                    && let Some(note) = params::under_way_note(&p.name, mode, old, new)
                {
                    self.statustext(MavSeverity::MAV_SEVERITY_INFO, &note, Some(p.to));
                }
                if let Some((i, _)) = self.params.find(&p.name) {
                    self.send_param(i, p.to);
                }
            }
            Err(why) => self.param_refused(p.to, &p.name, &format!("{}: {why}", p.name), false),
        }
    }

    /// A refused `PARAM_SET`: a STATUSTEXT saying why (`counted`: for its value), then the value
    /// in force, as the parameter protocol wants.
    fn param_refused(&mut self, to: SocketAddr, name: &str, why: &str, counted: bool) {
        if counted {
            bump(&self.stats.invalid_commands);
        }
        self.statustext(
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("PARAM_SET refused: {why}"),
            Some(to),
        );
        if let Some((i, _)) = self.params.find(name) {
            self.send_param(i, to);
        }
    }

    fn send_param(&mut self, i: usize, to: SocketAddr) {
        let Some(p) = self.params.get(i) else { return };
        let mut id = [0u8; 16];
        id[..p.name.len()].copy_from_slice(p.name.as_bytes());
        let msg = MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_id: id.into(),
            param_value: p.value,
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            param_count: self.params.len() as u16,
            param_index: i as u16,
        });
        self.send_to(&msg, to);
    }

    fn command_context(&self) -> Context<'_> {
        Context {
            geo: &self.opts.cfg.geo,
            telemetry: self.telemetry.as_ref(),
            max_takeoff_m: self.opts.cfg.takeoff.max_height_m,
        }
    }

    fn on_command(&mut self, peer: (u32, u8), from: SocketAddr, c: &Cmd) {
        let plan = commands::plan(c, &self.command_context());
        self.carry_out(peer, from, Some(c.command), plan);
    }

    fn ack(&mut self, command: MavCmd, result: MavResult, peer: (u32, u8), to: SocketAddr) {
        let msg = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: peer.0 as u8,
            target_component: peer.1,
        });
        bump(&self.stats.acks);
        self.send_to(&msg, to);
    }

    fn carry_out(&mut self, peer: (u32, u8), from: SocketAddr, ack: Option<MavCmd>, plan: Plan) {
        let answer = |me: &mut Self, result: MavResult, reason: &str| {
            if !reason.is_empty() {
                me.statustext(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("refused: {reason}"),
                    Some(from),
                );
            }
            if let Some(cmd) = ack {
                me.ack(cmd, result, peer, from);
            }
        };
        match plan {
            Plan::Answer { result, reason, invalid } => {
                if invalid {
                    bump(&self.stats.invalid_commands);
                }
                answer(self, result, &reason);
            }
            Plan::RequestMessage(id) => match self.build(id) {
                Some(m) => {
                    answer(self, MavResult::MAV_RESULT_ACCEPTED, "");
                    self.send_to(&m, from);
                }
                None if self.schedule.knows(id) => {
                    answer(
                        self,
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                        &format!("message {id}: nothing to send yet"),
                    );
                }
                None => answer(
                    self,
                    MavResult::MAV_RESULT_DENIED,
                    &format!("message {id}: not sent by this vehicle"),
                ),
            },
            Plan::SetInterval { id, interval_us } => {
                if self.schedule.set_interval_us(id, interval_us, Instant::now()) {
                    answer(self, MavResult::MAV_RESULT_ACCEPTED, "");
                } else {
                    bump(&self.stats.invalid_commands);
                    answer(
                        self,
                        MavResult::MAV_RESULT_DENIED,
                        &format!("message {id}: not streamed by this vehicle"),
                    );
                }
            }
            Plan::Vehicle(cmds) => {
                // A MAVLink station has no take_command: its commands take command authority
                // under the same rule (granted unless another connected station holds it).
                let mut rest: VecDeque<Command> = cmds.into();
                rest.push_front(Command::TakeCommand);
                let Some(first) = rest.pop_front() else { return };
                if let Some(key) = self.submit(peer, first) {
                    self.pending.insert(key, Pending { peer, ack, rest });
                }
            }
        }
    }

    /// Hands one protocol command to the server for `peer`: the (station, id) its result will
    /// come back with, `None` when the station is not connected.
    fn submit(&mut self, peer: (u32, u8), cmd: Command) -> Option<(u64, u64)> {
        let p = self.peers.get_mut(&peer)?;
        let s = p.station.as_ref()?;
        let id = p.next_id;
        p.next_id += 1;
        s.command(id, cmd);
        Some((s.station(), id))
    }
}
