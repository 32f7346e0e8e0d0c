//! The serial protocol between the vine host and the robot's
//! microcontroller, shared by the firmware and the host (`no_std`, no
//! allocator).
//!
//! Everything on the wire is SI (m, m/s, Pa, s) in `f32`: the
//! microcontroller has no double-precision hardware, and `f32` keeps a
//! position to well under a micrometre over a metre of reel.
//!
//! - [`msg`]: what the host says ([`HostMsg`]) and what the device says
//!   ([`DeviceMsg`]). Actuators are lists (tendons, locking bodies), so a
//!   robot with three tendons needs no protocol change.
//! - Every frame carries a sequence number ([`Frame`]); the device applies
//!   a command at most once (see `msg` for the rule).
//! - [`PROTOCOL_VERSION`] and [`SCHEMA_HASH`] are exchanged by the
//!   handshake, so a host and a firmware built from different message
//!   definitions refuse each other.

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod msg;

pub use msg::*;
