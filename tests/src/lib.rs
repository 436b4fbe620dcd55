//! Shared helpers for the workspace-level end-to-end tests in `tests/tests/`.

/// Path of the built `airside` binary when run under `cargo test` in this workspace.
pub fn workspace_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub mod link {
    //! Helpers for the link tests: a served simulated vehicle on loopback, stations, raw QUIC
    //! connections for sending bad bytes, and a UDP relay that can cut the link.

    use std::net::SocketAddr;
    use std::path::PathBuf;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    use airside::config::AirsideConfig;
    use airside::link::{self, ServeOptions, ServerHandle, VehicleHooks};
    use airside::runtime::Vehicle;
    use protocol::client::{Client, ClientOptions};

    /// A fresh auth directory under the system temp dir.
    pub fn temp_auth_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("heliland-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Serves a simulated vehicle on 127.0.0.1 (an ephemeral port) at `speed`.
    pub fn serve(tag: &str, speed: f64, seed: u64) -> anyhow::Result<(ServerHandle, PathBuf)> {
        serve_with(tag, speed, seed, VehicleHooks::default())
    }

    /// [`serve`] with other landing hooks.
    pub fn serve_with<H: link::LandingHooks>(
        tag: &str,
        speed: f64,
        seed: u64,
        hooks: H,
    ) -> anyhow::Result<(ServerHandle, PathBuf)> {
        // The link tests exercise the link, not the vision system or the EKF: no rendered
        // frames, so the simulation keeps its speed-up on two loaded cores, and the truth to fly
        // on, so a go-to ends where it was sent (not a GPS bias away).
        serve_config(tag, speed, seed, hooks, |c| {
            c.sim.camera_in_loop = false;
            c.sim.estimator = airside::sim::EstimatorKind::Truth;
        })
    }

    /// The full stack (camera and vision in the loop), for whole landings over the link.
    pub fn serve_full_stack(
        tag: &str,
        speed: f64,
        seed: u64,
    ) -> anyhow::Result<(ServerHandle, PathBuf)> {
        serve_config(tag, speed, seed, VehicleHooks::default(), |_| {})
    }

    /// [`serve`] with the configuration adjusted first (the default hooks).
    pub fn serve_adjusted(
        tag: &str,
        speed: f64,
        seed: u64,
        adjust: impl FnOnce(&mut AirsideConfig),
    ) -> anyhow::Result<(ServerHandle, PathBuf)> {
        serve_config(tag, speed, seed, VehicleHooks::default(), adjust)
    }

    fn serve_config<H: link::LandingHooks>(
        tag: &str,
        speed: f64,
        seed: u64,
        hooks: H,
        adjust: impl FnOnce(&mut AirsideConfig),
    ) -> anyhow::Result<(ServerHandle, PathBuf)> {
        let dir = temp_auth_dir(tag);
        protocol::tls::ensure_auth_dir(&dir)?;
        let tls = protocol::tls::server_config_from_dir(&dir)?;
        let mut opts = ServeOptions::new(SocketAddr::from(([127, 0, 0, 1], 0)), tls);
        opts.speed = speed;
        let mut cfg = AirsideConfig::defaults()?;
        adjust(&mut cfg);
        let server = link::start(Vehicle::new(&cfg, seed), hooks, opts)?;
        Ok((server, dir))
    }

    /// Waits up to `within` for a telemetry sample of `c` that satisfies `f`; `None` on timeout.
    pub async fn telemetry_until(
        c: &Client,
        within: Duration,
        f: impl Fn(&protocol::msg::Telemetry) -> bool,
    ) -> Option<Arc<protocol::msg::Telemetry>> {
        let mut rx = c.subscribe_telemetry();
        tokio::time::timeout(within, async {
            loop {
                match rx.recv().await {
                    Ok(t) if f(&t) => return Some(t),
                    Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => return None,
                }
            }
        })
        .await
        .ok()
        .flatten()
    }

    /// The landing error as the paper measured it: horizontal distance from the helicopter's
    /// centre to the platform's centre, from the simulated truth in telemetry.
    pub fn landing_error_m(truth: &protocol::msg::TrueState) -> f64 {
        let (p, q) = (truth.pos_in_world_m, truth.platform_pos_in_world_m);
        (p[0] - q[0]).hypot(p[1] - q[1])
    }

    /// A station with the operator identity of `dir`.
    pub fn station(addr: SocketAddr, dir: &std::path::Path, name: &str) -> anyhow::Result<Client> {
        let tls = protocol::tls::client_config_from_dir(dir)?;
        let mut o = ClientOptions::new(addr, tls);
        o.station_name = name.into();
        Ok(Client::start(o)?)
    }

    /// A raw QUIC connection with the operator identity (for sending bad bytes).
    pub async fn raw_connect(
        addr: SocketAddr,
        dir: &std::path::Path,
    ) -> anyhow::Result<(quinn::Endpoint, quinn::Connection)> {
        let tls = protocol::tls::client_config_from_dir(dir)?;
        let ep = quinn::Endpoint::client(SocketAddr::from(([127, 0, 0, 1], 0)))?;
        let conn = ep.connect_with(tls, addr, protocol::VEHICLE_SERVER_NAME)?.await?;
        Ok((ep, conn))
    }

    /// The application close code of a connection, waiting at most `within`.
    pub async fn close_code(conn: &quinn::Connection, within: Duration) -> Option<u32> {
        let e = tokio::time::timeout(within, conn.closed()).await.ok()?;
        protocol::client::app_code(&e)
    }

    /// A UDP relay between one station and the vehicle; each direction can be cut.
    #[derive(Debug, Clone)]
    pub struct Relay {
        pub addr: SocketAddr,
        pub up: Arc<AtomicBool>,
        pub down: Arc<AtomicBool>,
    }

    impl Relay {
        pub async fn start(target: SocketAddr) -> anyhow::Result<Relay> {
            let front = Arc::new(tokio::net::UdpSocket::bind("127.0.0.1:0").await?);
            let back = Arc::new(tokio::net::UdpSocket::bind("127.0.0.1:0").await?);
            back.connect(target).await?;
            let addr = front.local_addr()?;
            let up = Arc::new(AtomicBool::new(true));
            let down = Arc::new(AtomicBool::new(true));
            let peer: Arc<std::sync::Mutex<Option<SocketAddr>>> = Arc::default();
            {
                let (front, back, up, peer) =
                    (front.clone(), back.clone(), up.clone(), peer.clone());
                tokio::spawn(async move {
                    let mut buf = vec![0u8; 65536];
                    while let Ok((n, from)) = front.recv_from(&mut buf).await {
                        if let Ok(mut p) = peer.lock() {
                            *p = Some(from);
                        }
                        if up.load(Ordering::Relaxed) {
                            let _ = back.send(&buf[..n]).await;
                        }
                    }
                });
            }
            {
                let (front, back, down) = (front, back, down.clone());
                tokio::spawn(async move {
                    let mut buf = vec![0u8; 65536];
                    while let Ok(n) = back.recv(&mut buf).await {
                        let to = peer.lock().ok().and_then(|p| *p);
                        if let (true, Some(to)) = (down.load(Ordering::Relaxed), to) {
                            let _ = front.send_to(&buf[..n], to).await;
                        }
                    }
                });
            }
            Ok(Relay { addr, up, down })
        }
    }
}
