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
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use protocol::msg::CameraInfo;
use protocol::session::{Authority, CommandLedger, PilotFilter};
use tokio::sync::broadcast;

use crate::config::AirsideConfig;
use crate::link::adapter::{Adapter, LandingHooks};
use crate::runtime::Vehicle;

mod conn;
mod port;
mod shared;
mod sim_loop;

use conn::serve_connection;
pub use port::{LocalStation, StationPort};
use shared::*;
pub use shared::{
    Applied, Closed, ConfigReply, FlightConfigChange, MavlinkReport, ServeError, ServeOptions,
    ServerHandle, Stats,
};
use sim_loop::SimLoop;

/// The vehicle's camera for `welcome` (`None` without a camera in the loop): the intrinsics the
/// vehicle renders and sees with, the mount of its configuration.
pub fn camera_info(vehicle: &Vehicle, cfg: &AirsideConfig) -> Option<CameraInfo> {
    crate::describe::vehicle(vehicle, cfg).camera
}

/// Has `welcome` describe `vehicle`: its camera, the pattern it looks for, its airframe
/// ([`crate::describe::vehicle`]).
pub fn describe_vehicle(opts: &mut ServeOptions, vehicle: &Vehicle, cfg: &AirsideConfig) {
    let d = crate::describe::vehicle(vehicle, cfg);
    opts.camera = d.camera;
    opts.platform = d.platform;
    opts.airframe = d.airframe;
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
        mavlink: Mutex::new(None),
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
    let handle_shared = shared.clone();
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
    Ok(ServerHandle { addr, stop, sim: Some(sim), endpoint, stats, shared: handle_shared })
}
