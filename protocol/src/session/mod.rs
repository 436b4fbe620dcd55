//! The link session without I/O, in the manner of quinn-proto: inputs are
//! `handle_*(now, bytes)`, outputs are `poll_transmit()`, `poll_event()` and `poll_timeout()`.
//! The tokio/quinn code (`crate::client`, airside's `link::server`) only moves bytes and timers.
//!
//! - [`ServerSession`] (`server`): the vehicle's side of one connection (handshake,
//!   heartbeats, link-loss detection, commands up to the vehicle, results and events down to
//!   the station).
//! - [`ClientSession`] (`client`): a station's side; command ids, results, retries (on a timer
//!   and after a reconnect, always with the same id), link-loss detection. It survives
//!   reconnects via [`ClientSession::restart`].
//! - `ledger`: the vehicle-wide state beside the sessions: [`CommandLedger`], the vehicle's
//!   bounded memory of applied command ids per station, so a retried command is answered again
//!   but never applied twice; [`Authority`], which station holds command; [`PilotFilter`].
//! - `liveness`: the [`Timing`] and the heartbeat bookkeeping both sides share; `transmit`:
//!   what a session hands its I/O adapter ([`Transmit`] on a [`Channel`]).
//!
//! Time is `std::time::Instant` passed in by the caller; tests drive a virtual clock.

mod client;
mod ledger;
mod liveness;
mod server;
mod transmit;

pub use client::{ClientEvent, ClientSession, MAX_UNI_STREAMS};
pub use ledger::{Authority, AuthorityError, CommandLedger, PilotFilter, PilotVerdict, Verdict};
pub use liveness::Timing;
pub use server::{ServerEvent, ServerSession};
pub use transmit::{Channel, Transmit};

#[cfg(test)]
mod tests;
