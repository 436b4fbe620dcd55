//! What the UI and the network thread hand each other, and the channels they do it on: a leaf
//! that both [`crate::link`] (the network side) and the station's state and panels (the UI side)
//! import, so neither side imports the other.
//!
//! UI → network: [`Outgoing`] commands on an unbounded channel (sending never blocks), and the
//! pilot's latest [`PilotOut`] on a watch channel ([`PilotLink`]): the network side sends it as
//! a datagram at [`PILOT_RATE_HZ`] on its own timer, whatever the UI does, so a window that
//! stops repainting (hidden, busy, minimised) keeps the sticks where the pilot holds them
//! instead of letting the vehicle centre them as stale.
//! Network → UI: [`Inbound`] items on a std channel that the UI drains once per frame with
//! `try_recv`. Frames: as in [`protocol::msg`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc as std_mpsc;

use protocol::client::LinkStatus;
use protocol::{CameraFrame, Command, CommandResult, Event, Telemetry};
use tokio::sync::{mpsc, watch};

/// One pilot sample for the link: `[roll, elevate, collective, yaw]` and the switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotOut {
    pub sticks: [f64; 4],
    pub manual: bool,
}

/// Pilot samples per second while the pilot link is on.
pub const PILOT_RATE_HZ: f64 = 50.0;

/// The UI's end of the pilot channel: the sample the network side sends on its next tick
/// (`None`: the pilot link is off, nothing is sent), and how many it has sent.
#[derive(Debug, Clone)]
pub struct PilotLink {
    latest: watch::Sender<Option<PilotOut>>,
    sent: Arc<AtomicU64>,
}

impl PilotLink {
    /// Sets what is sent from the next tick on (`None` stops sending).
    pub fn set(&self, sample: Option<PilotOut>) {
        self.latest.send_if_modified(|s| {
            let changed = *s != sample;
            *s = sample;
            changed
        });
    }

    /// Samples the network side has handed to the link so far.
    pub fn sent(&self) -> u64 {
        self.sent.load(Ordering::Relaxed)
    }
}

/// The network's end of the pilot channel.
#[derive(Debug)]
pub struct PilotFeed {
    pub latest: watch::Receiver<Option<PilotOut>>,
    pub sent: Arc<AtomicU64>,
}

/// A command the UI wants sent; `ticket` is the UI's own number for it (the protocol's command
/// id is assigned by the session, which the client does not hand back).
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub ticket: u64,
    pub command: Command,
}

/// What the network side tells the UI.
#[derive(Debug, Clone)]
pub enum Inbound {
    /// The station's id on the link (once, at start).
    StationId(u64),
    Status(LinkStatus),
    Telemetry(Arc<Telemetry>),
    Event(Event),
    Camera(Arc<CameraFrame>),
    CommandResult {
        ticket: u64,
        result: CommandResult,
    },
    /// The link could not be set up at all (bad auth directory, no socket); nothing retries.
    Fatal(String),
}

/// The UI's ends of the channels.
#[derive(Debug)]
pub struct LinkHandle {
    pub commands: mpsc::UnboundedSender<Outgoing>,
    /// The pilot's latest sample, paced onto the link by the network side.
    pub pilot: PilotLink,
    pub inbox: std_mpsc::Receiver<Inbound>,
}

/// The network's ends, for tests and for [`crate::link::spawn_link`].
#[derive(Debug)]
pub struct NetEnds {
    pub commands: mpsc::UnboundedReceiver<Outgoing>,
    pub pilot: PilotFeed,
    pub inbox: std_mpsc::Sender<Inbound>,
}

/// A pair of connected channel ends.
pub fn channels() -> (LinkHandle, NetEnds) {
    let (ctx, crx) = mpsc::unbounded_channel();
    let (ptx, prx) = watch::channel(None);
    let sent = Arc::new(AtomicU64::new(0));
    let (itx, irx) = std_mpsc::channel();
    (
        LinkHandle {
            commands: ctx,
            pilot: PilotLink { latest: ptx, sent: sent.clone() },
            inbox: irx,
        },
        NetEnds { commands: crx, pilot: PilotFeed { latest: prx, sent }, inbox: itx },
    )
}

/// Something that wakes the UI (egui's `Context::request_repaint` in the app; a no-op in tests).
pub type Waker = Arc<dyn Fn() + Send + Sync>;
