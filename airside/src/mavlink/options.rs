//! What the MAVLink endpoint is given (`--mavlink` and its options), what it counts, and the
//! handle of a running one.

use std::net::{SocketAddr, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use protocol::msg::MavlinkDropsWire;

use super::signing::SecretKey;
use crate::config::AirsideConfig;

/// Where the endpoint talks: `udpin:HOST:PORT` listens there and answers whoever is heard;
/// `udpout:HOST:PORT` sends to a ground station listening there (QGroundControl's 14550).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MavlinkAddr {
    In(SocketAddr),
    Out(SocketAddr),
}

/// Errors of `--mavlink` and of starting the endpoint.
#[derive(Debug, thiserror::Error)]
pub enum MavlinkError {
    #[error("--mavlink {0}: expected udpin:HOST:PORT or udpout:HOST:PORT")]
    Address(String),
    #[error(
        "--mavlink-insecure on {0}: unsigned commands are allowed only on a loopback address \
         (127.0.0.0/8, ::1)"
    )]
    InsecureNotLoopback(SocketAddr),
    #[error("--mavlink-sysid {0}: must be within 1..=255")]
    SystemId(u8),
    #[error("cannot bind the MAVLink socket: {0}")]
    Bind(std::io::Error),
}

impl std::str::FromStr for MavlinkAddr {
    type Err = MavlinkError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || MavlinkError::Address(s.to_string());
        let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
        let addr = rest.to_socket_addrs().map_err(|_| bad())?.next().ok_or_else(bad)?;
        match kind {
            "udpin" => Ok(Self::In(addr)),
            "udpout" => Ok(Self::Out(addr)),
            _ => Err(bad()),
        }
    }
}

impl MavlinkAddr {
    pub fn addr(&self) -> SocketAddr {
        match self {
            Self::In(a) | Self::Out(a) => *a,
        }
    }
}

/// How the endpoint runs.
#[derive(Debug, Clone)]
pub struct MavlinkOptions {
    pub addr: MavlinkAddr,
    /// The vehicle's system id (component 1, the autopilot).
    pub system_id: u8,
    pub key: SecretKey,
    /// Obey unsigned frames too (never wrongly signed or replayed ones); only on loopback.
    pub insecure: bool,
    /// A commanding station is lost when no heartbeat of it arrived for this long (wall time).
    pub heartbeat_timeout: Duration,
    pub cfg: AirsideConfig,
}

impl MavlinkOptions {
    /// Checks the options that can be wrong before anything starts.
    pub fn validate(&self) -> Result<(), MavlinkError> {
        if self.system_id == 0 {
            return Err(MavlinkError::SystemId(self.system_id));
        }
        let a = self.addr.addr();
        if self.insecure && !a.ip().is_loopback() {
            return Err(MavlinkError::InsecureNotLoopback(a));
        }
        Ok(())
    }
}

/// The default heartbeat timeout: ArduPilot's `FS_GCS_TIMEOUT` (5 s); QGroundControl and
/// MAVProxy send a heartbeat a second.
pub const DEFAULT_HEARTBEAT_TIMEOUT: Duration = Duration::from_secs(5);

/// What the endpoint counted, for SYS_STATUS, logs and tests.
#[derive(Debug, Default)]
pub struct MavlinkStats {
    /// Frames accepted (signed with the key, or unsigned in insecure mode).
    pub accepted: AtomicU64,
    /// Frames dropped: unsigned, signed with another key (or altered), replayed.
    pub unsigned: AtomicU64,
    pub bad_signature: AtomicU64,
    pub replayed: AtomicU64,
    /// Datagrams with bytes that were not MAVLink 2 (bad CRC, MAVLink 1, noise), frames of an
    /// unknown message id, and frames the dialect could not decode.
    pub malformed: AtomicU64,
    pub unknown_id: AtomicU64,
    /// Commands refused for their parameters (NaN, out of range, bad frame).
    pub invalid_commands: AtomicU64,
    /// COMMAND_ACKs sent.
    pub acks: AtomicU64,
    /// Messages sent.
    pub sent: AtomicU64,
}

impl MavlinkStats {
    fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }

    /// Unsigned, wrongly signed, replayed, malformed (with unknown ids).
    pub fn dropped(&self) -> [u64; 4] {
        [
            Self::get(&self.unsigned),
            Self::get(&self.bad_signature),
            Self::get(&self.replayed),
            Self::get(&self.malformed) + Self::get(&self.unknown_id),
        ]
    }

    /// The counts as telemetry's `mavlink.dropped` carries them.
    pub fn drops(&self) -> MavlinkDropsWire {
        MavlinkDropsWire {
            unsigned: Self::get(&self.unsigned),
            wrongly_signed: Self::get(&self.bad_signature),
            replayed: Self::get(&self.replayed),
            malformed: Self::get(&self.malformed),
            unknown_id: Self::get(&self.unknown_id),
            refused: Self::get(&self.invalid_commands),
        }
    }

    /// One line for the log.
    pub fn summary(&self) -> String {
        format!(
            "mavlink: {} frames accepted; dropped {} unsigned, {} wrongly signed, {} replayed, {} \
             malformed, {} of unknown ids; {} commands refused for their parameters; {} acks, {} \
             messages sent",
            Self::get(&self.accepted),
            Self::get(&self.unsigned),
            Self::get(&self.bad_signature),
            Self::get(&self.replayed),
            Self::get(&self.malformed),
            Self::get(&self.unknown_id),
            Self::get(&self.invalid_commands),
            Self::get(&self.acks),
            Self::get(&self.sent),
        )
    }
}

/// A running endpoint.
#[derive(Debug)]
pub struct MavlinkHandle {
    pub local_addr: SocketAddr,
    pub stats: Arc<MavlinkStats>,
    pub(super) task: tokio::task::JoinHandle<()>,
}

impl MavlinkHandle {
    /// Stops the endpoint (its stations disconnect).
    pub async fn shutdown(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_insecure_is_loopback_only() {
        let a: MavlinkAddr = "udpin:127.0.0.1:14550".parse().unwrap();
        assert_eq!(a, MavlinkAddr::In("127.0.0.1:14550".parse().unwrap()));
        let b: MavlinkAddr = "udpout:127.0.0.1:14551".parse().unwrap();
        assert!(matches!(b, MavlinkAddr::Out(_)));
        for bad in ["127.0.0.1:14550", "tcp:127.0.0.1:5760", "udpin:nohost", "udpin:"] {
            assert!(bad.parse::<MavlinkAddr>().is_err(), "{bad}");
        }
        let mut o = MavlinkOptions {
            addr: "udpin:0.0.0.0:14550".parse().unwrap(),
            system_id: 1,
            key: SecretKey::from_bytes([1; 32]),
            insecure: true,
            heartbeat_timeout: DEFAULT_HEARTBEAT_TIMEOUT,
            cfg: AirsideConfig::defaults().unwrap(),
        };
        assert!(matches!(o.validate(), Err(MavlinkError::InsecureNotLoopback(_))));
        o.addr = a;
        assert!(o.validate().is_ok());
        o.system_id = 0;
        assert!(o.validate().is_err());
    }
}
