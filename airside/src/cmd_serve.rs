//! `airside serve`: the simulated vehicle in real time × K, serving the QUIC link.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use airside::config::AirsideConfig;
use airside::exit::Failure;
use airside::link::{
    self, AssistedFailsafe, FailsafePolicy, LandingFailsafe, ServeOptions, VehicleHooks,
};
use airside::runtime::Vehicle;
use anyhow::Context;
use clap::{Args, ValueEnum};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum AssistedArg {
    Hold,
    Continue,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LandingArg {
    Continue,
    Abort,
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// UDP address to listen on.
    #[arg(long, default_value = "127.0.0.1:4433")]
    listen: SocketAddr,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Directory of the vehicle and operator identities (created on first start).
    #[arg(long, default_value = "heliland-auth")]
    auth_dir: PathBuf,
    /// Configuration overlaying the defaults of assets/airside.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seed of the simulated world.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// On loss of the commanding station's link in assisted mode.
    #[arg(long, value_enum, default_value = "hold")]
    failsafe_assisted: AssistedArg,
    /// On loss of the commanding station's link during a landing.
    #[arg(long, value_enum, default_value = "continue")]
    failsafe_landing: LandingArg,
    /// Stop after this many wall seconds (default: run until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Start standing on the ground below `[initial] position_m`, motor idle, for a station's
    /// take-off (`gcs headless --takeoff H`); by default the vehicle starts hovering there.
    #[arg(long)]
    on_ground: bool,
    /// Also speak MAVLink 2 on UDP (MAVLINK.md): `udpin:HOST:PORT` listens there,
    /// `udpout:HOST:PORT` sends to a ground station listening there. Off unless given.
    #[arg(long, value_name = "ADDR")]
    mavlink: Option<airside::mavlink::MavlinkAddr>,
    /// The vehicle's MAVLink system id.
    #[arg(long, default_value_t = 1, requires = "mavlink")]
    mavlink_sysid: u8,
    /// Obey unsigned MAVLink frames too (only on a loopback address). By default a frame is
    /// obeyed only when signed with the key in `AUTH_DIR/mavlink.key`.
    #[arg(long, requires = "mavlink")]
    mavlink_insecure: bool,
}

pub fn run(a: &ServeArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.speed.is_finite() && a.speed > 0.0 && a.speed <= 1000.0,
        "--speed {}: must be a number in (0, 1000]",
        a.speed
    );
    if let Some(d) = a.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration {d}: must be a positive number of seconds"
        );
    }
    let mut cfg = AirsideConfig::load(a.config.as_deref()).context("loading the configuration")?;
    if a.on_ground {
        // The skids on the ground: the centre of mass their drop above it, at rest.
        cfg.initial.position_m[2] = cfg.heli.skid_drop_m;
        cfg.initial.velocity_mps = [0.0; 3];
    }
    let created = protocol::tls::ensure_auth_dir(&a.auth_dir)
        .with_context(|| format!("preparing the auth directory {}", a.auth_dir.display()))?;
    if created {
        println!("created vehicle and operator identities in {}", a.auth_dir.display());
    }
    let vehicle_id = protocol::tls::vehicle_identity(&a.auth_dir)?;
    println!("vehicle certificate SHA-256: {}", protocol::tls::fingerprint_hex(&vehicle_id.cert));
    let tls = protocol::tls::server_config_from_dir(&a.auth_dir)?;
    let mavlink = match a.mavlink {
        Some(addr) => {
            let (key, created) = airside::mavlink::load_or_create_key(&a.auth_dir)?;
            if created {
                println!(
                    "created the MAVLink signing key {} and its passphrase {} (for the ground \
                     stations: MAVLINK.md)",
                    a.auth_dir.join(airside::mavlink::KEY_FILE).display(),
                    a.auth_dir.join(airside::mavlink::PASSPHRASE_FILE).display()
                );
            }
            let o = airside::mavlink::MavlinkOptions {
                addr,
                system_id: a.mavlink_sysid,
                key,
                insecure: a.mavlink_insecure,
                heartbeat_timeout: airside::mavlink::DEFAULT_HEARTBEAT_TIMEOUT,
                cfg: cfg.clone(),
            };
            o.validate()?;
            Some(o)
        }
        None => None,
    };
    let mut opts = ServeOptions::new(a.listen, tls);
    opts.speed = a.speed;
    opts.failsafe = FailsafePolicy {
        assisted: match a.failsafe_assisted {
            AssistedArg::Hold => AssistedFailsafe::Hold,
            AssistedArg::Continue => AssistedFailsafe::Continue,
        },
        landing: match a.failsafe_landing {
            LandingArg::Continue => LandingFailsafe::Continue,
            LandingArg::Abort => LandingFailsafe::Abort,
        },
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    // Ctrl-C stops the server in order: every station gets the `shutdown` close at once.
    airside::exit::stop_gracefully_on_interrupt();
    rt.block_on(async {
        let vehicle = Vehicle::new(&cfg, a.seed);
        let mut opts = opts;
        link::server::describe_vehicle(&mut opts, &vehicle, &cfg);
        let server = link::start(vehicle, VehicleHooks::default(), opts)
            .map_err(|e| Failure::io(e.to_string()))?;
        println!("listening on {} (speed x{})", server.local_addr(), a.speed);
        let mavlink = match mavlink {
            Some(o) => {
                let (addr, insecure) = (o.addr, o.insecure);
                let h = airside::mavlink::start(o, server.port())
                    .await
                    .map_err(|e| Failure::io(e.to_string()))?;
                println!(
                    "mavlink on {} ({addr:?}), {}",
                    h.local_addr,
                    if insecure {
                        "unsigned commands allowed (loopback)"
                    } else {
                        "signed commands only"
                    }
                );
                Some(h)
            }
            None => None,
        };
        let end = a.duration.map(|d| tokio::time::Instant::now() + Duration::from_secs_f64(d));
        while !airside::exit::interrupted() && end.is_none_or(|t| tokio::time::Instant::now() < t) {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        if let Some(h) = mavlink {
            println!("{}", h.stats.summary());
            h.shutdown().await;
        }
        server.shutdown().await;
        if airside::exit::interrupted() {
            return Err(Failure::interrupted().into());
        }
        anyhow::Ok(())
    })
}
