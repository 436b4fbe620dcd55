//! What the UI and the network thread hand each other, and the channels they do it on: a leaf
//! that both [`crate::link`] (the network side) and the station's state and panels (the UI side)
//! import, so neither side imports the other.
//!
//! UI → network: [`Outgoing`] commands on an unbounded channel (sending never blocks), and
//! [`PilotOut`] samples, sent on as datagrams at once (never queued behind commands).
//! Network → UI: [`Inbound`] items on a std channel that the UI drains once per frame with
//! `try_recv`. Frames: as in [`protocol::msg`].

use std::sync::Arc;
use std::sync::mpsc as std_mpsc;

use protocol::client::LinkStatus;
use protocol::{CameraFrame, Command, CommandResult, Event, Telemetry};
use tokio::sync::mpsc;

/// One pilot sample for the link: `[roll, elevate, collective, yaw]` and the switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotOut {
    pub sticks: [f64; 4],
    pub manual: bool,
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
    /// Pilot samples, sent on as datagrams at once (never queued behind commands).
    pub pilot: mpsc::UnboundedSender<PilotOut>,
    pub inbox: std_mpsc::Receiver<Inbound>,
}

/// The network's ends, for tests and for [`crate::link::spawn_link`].
#[derive(Debug)]
pub struct NetEnds {
    pub commands: mpsc::UnboundedReceiver<Outgoing>,
    pub pilot: mpsc::UnboundedReceiver<PilotOut>,
    pub inbox: std_mpsc::Sender<Inbound>,
}

/// A pair of connected channel ends.
pub fn channels() -> (LinkHandle, NetEnds) {
    let (ctx, crx) = mpsc::unbounded_channel();
    let (ptx, prx) = mpsc::unbounded_channel();
    let (itx, irx) = std_mpsc::channel();
    (
        LinkHandle { commands: ctx, pilot: ptx, inbox: irx },
        NetEnds { commands: crx, pilot: prx, inbox: itx },
    )
}

/// Something that wakes the UI (egui's `Context::request_repaint` in the app; a no-op in tests).
pub type Waker = Arc<dyn Fn() + Send + Sync>;
