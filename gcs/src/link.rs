//! The station's side of the link, kept off the UI thread: the protocol's async [`Client`] runs
//! on a tokio runtime in a background thread and talks to the UI only through the channels of
//! [`crate::channels`]; the network side asks egui for a repaint after each item it hands over,
//! so the window wakes up when something arrives and sleeps otherwise. Frames: as in
//! [`protocol::msg`].

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use protocol::CommandResult;
use protocol::client::{Client, ClientOptions, Notice};
use tokio::sync::{broadcast, mpsc};

use crate::channels::{Inbound, NetEnds, PILOT_RATE_HZ, PilotFeed, PilotOut, Waker};

/// Where the vehicle is.
#[derive(Debug, Clone)]
pub enum LinkSetup {
    /// A vehicle elsewhere: its address and the auth directory holding `operator.crt`,
    /// `operator.key` and the pinned `vehicle.crt`.
    Remote { addr: SocketAddr, auth_dir: PathBuf },
    /// A simulated vehicle in this process (the code of `airside serve`: the same
    /// `airside::link::start` with the same `VehicleHooks`) on a loopback port, with throw-away
    /// identities made at start. Only in a station built with the `embedded` feature (the
    /// default); without it the link reports a fatal error.
    Embedded { seed: u64, speed: f64 },
}

/// The embedded vehicle's server, stopped when the link ends.
#[cfg(feature = "embedded")]
type EmbeddedServer = airside::link::ServerHandle;
#[cfg(not(feature = "embedded"))]
type EmbeddedServer = std::convert::Infallible;

/// The TLS configuration and address of a remote vehicle.
fn remote_target(
    addr: SocketAddr,
    auth_dir: &Path,
) -> Result<(SocketAddr, quinn::ClientConfig), String> {
    let tls = protocol::tls::client_config_from_dir(auth_dir)
        .map_err(|e| format!("auth directory {}: {e}", auth_dir.display()))?;
    Ok((addr, tls))
}

/// Starts the embedded vehicle on 127.0.0.1 (any free port) and returns its address and the
/// station's TLS configuration pinned to it. Must run inside a tokio runtime.
#[cfg(feature = "embedded")]
fn start_embedded(
    seed: u64,
    speed: f64,
) -> Result<(EmbeddedServer, SocketAddr, quinn::ClientConfig), String> {
    use airside::config::AirsideConfig;
    use airside::link::{ServeOptions, VehicleHooks};
    use airside::runtime::Vehicle;
    use protocol::tls;
    let cfg =
        AirsideConfig::defaults().map_err(|e| format!("simulated vehicle configuration: {e}"))?;
    let vehicle_id =
        tls::generate_identity(protocol::VEHICLE_SERVER_NAME).map_err(|e| e.to_string())?;
    let operator = tls::generate_identity("heliland-operator").map_err(|e| e.to_string())?;
    let pin = tls::fingerprint(&vehicle_id.cert);
    let server_tls =
        tls::server_config(vehicle_id, vec![operator.cert.clone()]).map_err(|e| e.to_string())?;
    let client_tls = tls::client_config(operator, pin).map_err(|e| e.to_string())?;
    let mut opts = ServeOptions::new(SocketAddr::from(([127, 0, 0, 1], 0)), server_tls);
    opts.speed = speed;
    opts.vehicle_name = "embedded-sim".into();
    let vehicle = Vehicle::new(&cfg, seed);
    airside::link::server::describe_vehicle(&mut opts, &vehicle, &cfg);
    let server = airside::link::start(vehicle, VehicleHooks::default(), opts)
        .map_err(|e| format!("simulated vehicle: {e}"))?;
    let addr = server.local_addr();
    Ok((server, addr, client_tls))
}

#[cfg(feature = "embedded")]
async fn stop_embedded(s: EmbeddedServer) {
    s.shutdown().await;
}

#[cfg(not(feature = "embedded"))]
async fn stop_embedded(s: EmbeddedServer) {
    match s {}
}

/// Without the `embedded` feature there is no simulated vehicle to start.
#[cfg(not(feature = "embedded"))]
fn start_embedded(
    _seed: u64,
    _speed: f64,
) -> Result<(EmbeddedServer, SocketAddr, quinn::ClientConfig), String> {
    Err("this station was built without the embedded vehicle (feature `embedded`)".into())
}

/// Starts the link in a background thread with its own tokio runtime and returns at once
/// (with the embedded vehicle too, for [`LinkSetup::Embedded`]). Every status change,
/// telemetry sample, event, camera frame and command result is forwarded to `inbox`, each
/// followed by a call to `wake`. Ends when the UI drops its command sender.
pub fn spawn_link(
    setup: LinkSetup,
    station_name: String,
    ends: NetEnds,
    wake: Waker,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new().name("gcs-link".into()).spawn(move || {
        let (inbox, wake_fatal) = (ends.inbox.clone(), wake.clone());
        let fatal = move |why: String| {
            let _ = inbox.send(Inbound::Fatal(why));
            wake_fatal();
        };
        let rt = match tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .thread_name("gcs-link-rt")
            .build()
        {
            Ok(rt) => rt,
            Err(e) => return fatal(format!("cannot start the network runtime: {e}")),
        };
        rt.block_on(async move {
            let (server, addr, tls) = match setup {
                LinkSetup::Remote { addr, auth_dir } => match remote_target(addr, &auth_dir) {
                    Ok((a, t)) => (None, a, t),
                    Err(e) => return fatal(e),
                },
                LinkSetup::Embedded { seed, speed } => match start_embedded(seed, speed) {
                    Ok((s, a, t)) => (Some(s), a, t),
                    Err(e) => return fatal(e),
                },
            };
            run_client(Target { addr, tls, station_name }, ends, wake).await;
            if let Some(s) = server {
                stop_embedded(s).await;
            }
        });
    })
}

/// Where to connect and with which TLS configuration.
#[derive(Debug, Clone)]
pub struct Target {
    pub addr: SocketAddr,
    pub tls: quinn::ClientConfig,
    pub station_name: String,
}

/// The network task: forwards the client's output to the UI and the UI's commands to the client.
pub async fn run_client(target: Target, mut ends: NetEnds, wake: Waker) {
    let mut opts = ClientOptions::new(target.addr, target.tls);
    opts.station_name = target.station_name;
    let client = match Client::start(opts) {
        Ok(c) => Arc::new(c),
        Err(e) => {
            let _ = ends.inbox.send(Inbound::Fatal(format!("cannot start the link: {e}")));
            wake();
            return;
        }
    };
    let inbox = ends.inbox.clone();
    let send = move |item: Inbound| -> bool {
        let ok = inbox.send(item).is_ok();
        wake();
        ok
    };
    send(Inbound::StationId(client.station_id()));
    send(Inbound::Status(client.status()));
    let mut telemetry = client.subscribe_telemetry();
    let mut notices = client.subscribe();
    let (results_tx, mut results) = mpsc::unbounded_channel::<(u64, CommandResult)>();
    // The pilot's samples go out on their own timer, not on the UI's frames (see
    // `crate::channels`); the task holds a handle on the client until it is stopped below.
    let pacer = {
        let client = client.clone();
        tokio::spawn(pace_pilot(ends.pilot, move |p| client.pilot(p.sticks, p.manual).is_ok()))
    };
    loop {
        tokio::select! {
            out = ends.commands.recv() => {
                let Some(out) = out else { break };
                // Handed to the link here, in the UI's order (a platform prior before the Land
                // that needs it); each result is awaited on its own task, so a slow answer never
                // holds the next command back.
                let wait = client.submit(out.command);
                let tx = results_tx.clone();
                tokio::spawn(async move {
                    let result = match wait {
                        Ok(wait) => wait.await,
                        Err(e) => Err(e),
                    };
                    let result = result.unwrap_or_else(|e| {
                        CommandResult::rejected(0, protocol::RejectCode::Timeout, format!("not sent: {e}"))
                    });
                    let _ = tx.send((out.ticket, result));
                });
            }
            r = results.recv() => {
                if let Some((ticket, result)) = r
                    && !send(Inbound::CommandResult { ticket, result })
                {
                    break;
                }
            }
            t = telemetry.recv() => match t {
                Ok(t) => if !send(Inbound::Telemetry(t)) { break },
                // A lagging UI skips samples; the tracks show a gap, the link is unaffected.
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => break,
            },
            n = notices.recv() => match n {
                Ok(Notice::Status(s)) => if !send(Inbound::Status(s)) { break },
                Ok(Notice::Event(e)) => if !send(Inbound::Event(e)) { break },
                Ok(Notice::Camera(f)) => if !send(Inbound::Camera(f)) { break },
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => break,
            },
        }
    }
    pacer.abort();
    let _ = pacer.await;
    if let Ok(c) = Arc::try_unwrap(client) {
        c.close().await;
    }
}

/// Sends the pilot's latest sample through `send` every 1 / [`PILOT_RATE_HZ`] seconds while
/// there is one (the pilot link is on), counting what `send` accepted in `feed.sent`. Runs
/// until the UI's end of the channel is dropped. A late tick is skipped, not made up in a
/// burst: the vehicle wants the newest sticks, not many old ones.
pub async fn pace_pilot(mut feed: PilotFeed, mut send: impl FnMut(PilotOut) -> bool) {
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(1.0 / PILOT_RATE_HZ));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = tick.tick() => {
                let sample = *feed.latest.borrow_and_update();
                if let Some(p) = sample
                    && send(p)
                {
                    feed.sent.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            }
            // Only a dropped sender ends this; a new sample is picked up at the next tick.
            changed = feed.latest.changed() => if changed.is_err() { return },
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};
    use std::time::Duration;

    use super::*;
    use crate::channels::channels;

    /// The pacing runs on the network side's clock: one sample set once and never touched
    /// again (a UI that stopped repainting) keeps going out at the pilot rate, unchanged.
    #[test]
    fn pilot_samples_keep_their_pace_without_the_ui() {
        let (handle, ends) = channels();
        let got = Arc::new(Mutex::new(Vec::new()));
        let sink = got.clone();
        let rt = tokio::runtime::Builder::new_current_thread().enable_time().build().unwrap();
        let held = PilotOut { sticks: [0.3, -0.2, 0.1, 0.0], manual: true };
        let sent = rt.block_on(async move {
            let pacer = tokio::spawn(pace_pilot(ends.pilot, move |p| {
                sink.lock().unwrap().push(p);
                true
            }));
            tokio::time::sleep(Duration::from_millis(100)).await;
            assert_eq!(handle.pilot.sent(), 0, "nothing is sent while the pilot link is off");
            handle.pilot.set(Some(held));
            tokio::time::sleep(Duration::from_millis(400)).await;
            let sent = handle.pilot.sent();
            // Dropping the UI's end stops the pacer.
            drop(handle);
            tokio::time::timeout(Duration::from_secs(1), pacer).await.unwrap().unwrap();
            sent
        });
        let got = got.lock().unwrap();
        // The count was read before the UI's end was dropped: one more tick may have gone out
        // before the pacer saw the drop.
        let n = got.len() as u64;
        assert!(n == sent || n == sent + 1, "{n} received, {sent} counted as sent");
        // 400 ms at 50 Hz is 20 samples; a loaded test machine may skip a few ticks.
        assert!((12..=22).contains(&got.len()), "{} samples in 400 ms", got.len());
        assert!(got.iter().all(|p| *p == held), "the held sticks, not centred ones");
    }
}
