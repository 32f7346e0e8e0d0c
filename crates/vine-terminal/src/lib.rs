//! The control terminal: a touch web page and a WebSocket API served by the
//! host controller, so any tablet or laptop on the lab network drives the
//! robot with nothing installed (docs/terminal.md).
//!
//! Layers: [`protocol`] (the JSON messages and their checks), [`device`]
//! (the one thread that owns the host session: commands become protocol
//! messages, telemetry becomes views), [`server`] (axum: the page, the
//! token, the roles, the fan-out). The device's own firmware checks every
//! command again; the terminal adds nothing it could bypass.

#[cfg(feature = "server")]
pub mod device;
pub mod protocol;
#[cfg(feature = "server")]
pub mod server;
#[cfg(feature = "server")]
mod terminal;
#[cfg(feature = "server")]
pub use terminal::{Options, TermError, Terminal};
