//! The vehicle's end of the link to the station: the [`adapter`] between protocol commands and
//! the [`crate::runtime::Vehicle`], and the QUIC [`server`] that serves it (see
//! `protocol/PROTOCOL.md` for the wire format).

pub mod adapter;
pub mod server;

pub use adapter::{
    Adapter, AssistedFailsafe, FailsafePolicy, LandingFailsafe, LandingHooks, Refusal,
    VehicleHooks, refusal,
};
pub use server::{
    ConfigReply, FlightConfigChange, LocalStation, MavlinkReport, ServeOptions, ServerHandle,
    StationPort, Stats, start,
};
