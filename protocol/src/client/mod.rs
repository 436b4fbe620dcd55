//! The station's client: a thin tokio/quinn driver around [`ClientSession`], with reconnect and
//! exponential backoff. Used by the `gcs` station, `gcs headless` and the tests.
//!
//! One task owns the QUIC connection and the session; the [`Client`] handle talks to it through
//! channels, so the caller never blocks the link. Frames: as in [`crate::msg`].
//!
//! - `handle`: the [`Client`] the station holds;
//! - `driver`: the task behind it (connect, backoff, the session over one connection);
//! - `status`: what the two share ([`ClientOptions`], [`LinkStatus`], [`Notice`],
//!   [`ClientError`]).

mod driver;
mod handle;
mod status;

pub use driver::app_code;
pub use handle::Client;
pub use status::{ClientError, ClientOptions, LinkStatus, Notice};
