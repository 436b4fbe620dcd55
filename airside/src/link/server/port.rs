//! A way into the server for stations that are not QUIC connections (the MAVLink endpoint): the
//! same simulation thread, command path, ledger and command authority as a QUIC station, and
//! the same telemetry and events, without the QUIC session around them.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use protocol::msg::{Command, CommandRequest, CommandResult, Event};
use tokio::sync::{broadcast, mpsc};

use super::shared::{
    ConfigReply, FlightConfigChange, FromSim, MavlinkReport, ServerHandle, Shared, ToSim,
};

impl ServerHandle {
    /// Where stations other than QUIC connections (the MAVLink endpoint) come in.
    pub fn port(&self) -> StationPort {
        StationPort { shared: self.shared.clone() }
    }
}

/// Opens stations on a running server ([`ServerHandle::port`]).
#[derive(Clone)]
pub struct StationPort {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for StationPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StationPort")
    }
}

impl StationPort {
    /// Connects `station` as a QUIC station's `hello` would: it counts as connected (for
    /// command authority and the link-loss failsafe) until the [`LocalStation`] is dropped.
    /// Each command's result arrives on `results` as `(station, result)`.
    pub fn connect(
        &self,
        station: u64,
        results: mpsc::UnboundedSender<(u64, CommandResult)>,
    ) -> LocalStation {
        let conn = self.shared.next_conn.fetch_add(1, Ordering::Relaxed);
        let (reply, mut replies) = mpsc::unbounded_channel();
        self.shared.send(ToSim::Hello { conn, station, reply });
        let forward = tokio::spawn(async move {
            while let Some(m) = replies.recv().await {
                if let FromSim::Result(r) = m
                    && results.send((station, r)).is_err()
                {
                    return;
                }
            }
        });
        LocalStation { shared: self.shared.clone(), conn, station, forward }
    }

    /// The telemetry frames every station gets (length-prefixed CBOR, as on the QUIC stream).
    pub fn telemetry(&self) -> broadcast::Receiver<Arc<Vec<u8>>> {
        self.shared.telemetry.subscribe()
    }

    /// The vehicle's events.
    pub fn events(&self) -> broadcast::Receiver<Event> {
        self.shared.events.subscribe()
    }

    /// Has every telemetry sample carry `mavlink` from `report` (the server sets each peer's
    /// `commander` from command authority). Replaces an earlier report.
    pub fn report_mavlink(&self, report: MavlinkReport) {
        if let Ok(mut m) = self.shared.mavlink.lock() {
            *m = Some(report);
        }
    }
}

/// One connected station of a [`StationPort`]. Dropping it disconnects it (a commander's
/// link-loss failsafe then applies).
pub struct LocalStation {
    shared: Arc<Shared>,
    conn: u64,
    station: u64,
    forward: tokio::task::JoinHandle<()>,
}

impl std::fmt::Debug for LocalStation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalStation")
            .field("conn", &self.conn)
            .field("station", &self.station)
            .finish()
    }
}

impl LocalStation {
    pub fn station(&self) -> u64 {
        self.station
    }

    /// Submits a command; its result comes back on the port's results channel. Ids follow
    /// PROTOCOL.md §5.4 (fresh per station, a repeat is answered as a duplicate).
    pub fn command(&self, id: u64, command: Command) {
        self.shared.send(ToSim::Command {
            conn: self.conn,
            station: self.station,
            req: CommandRequest { id, command },
        });
    }
}

impl LocalStation {
    /// Has the vehicle fly `change` from now on, unless another connected station holds
    /// command (a change of how the vehicle flies is a commander's, as a command is, though it
    /// moves nothing and takes no authority). The answer comes on `reply` with `token`.
    pub fn configure(&self, token: u64, change: FlightConfigChange, reply: ConfigReply) {
        self.shared.send(ToSim::Configure {
            station: self.station,
            token,
            change: Box::new(change),
            reply,
        });
    }
}

impl Drop for LocalStation {
    fn drop(&mut self) {
        self.shared.send(ToSim::Gone { conn: self.conn });
        // Results still on the way are of a station that is gone.
        self.forward.abort();
    }
}
