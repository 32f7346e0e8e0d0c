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
//!   a command at most once (see `msg` for the rule, [`SeqGuard`] for it
//!   as code).
//! - [`PROTOCOL_VERSION`] and [`SCHEMA_HASH`] are exchanged by the
//!   handshake, so a host and a firmware built from different message
//!   definitions refuse each other.
//! - [`frame`]: how a [`Frame`] travels on a byte stream.
//! - [`layout`]: the reels' order and names; [`params`]: the device
//!   parameters (calibration, tuning, limit ceilings) by stable id.
//!
//! # Framing
//!
//! A frame is serialised with postcard, followed by the CRC-32C of those
//! bytes (4 bytes, little-endian), and the whole is COBS-encoded, so it
//! contains no `0x00`; a `0x00` ([`DELIMITER`]) ends it:
//!
//! ```text
//! COBS( postcard(Frame<T>) ++ crc32c_le ) ++ 0x00
//! ```
//!
//! [`encode`] writes one frame into a caller's buffer ([`MAX_FRAME`] bytes
//! hold any frame; [`MAX_HOST_FRAME`] and [`MAX_DEVICE_FRAME`] one
//! direction's). [`FrameDecoder`] takes the received bytes in whatever chunks
//! the line delivers and yields each frame or a [`FrameError`]: `Cobs` (not
//! COBS), `Crc` (corrupted or cut short), `Decode` (CRC good, but not a
//! message of the expected type), `Overflow` (more bytes than its buffer
//! before a delimiter, reported once and discarded up to the delimiter).
//!
//! **Resynchronisation**: after any error the decoder starts afresh at the
//! next delimiter, so a corrupted frame costs only itself, and garbage costs
//! nothing once a delimiter follows it. A sender that cannot know what the
//! line carried before (a host opening the port, a device after reset) sends
//! a lone `0x00` first; consecutive delimiters are empty frames and are
//! skipped.
//!
//! **At most once**: the framing only delivers frames, possibly with some
//! lost; a host repeats a frame it got no `Ack` for with the same sequence
//! number, and the device's [`SeqGuard`] refuses what it has applied
//! already: a frame is applied only if its number is above the last applied
//! since the session's `Hello`, and a `Hello` starts a new session.
//!
//! ```
//! use vine_protocol::{Frame, FrameDecoder, HostMsg, MAX_HOST_FRAME, SeqGuard, encode};
//! use vine_protocol::{PROTOCOL_VERSION, SCHEMA_HASH};
//!
//! // Host: a Hello and a Stop, sent as one burst after a lone delimiter.
//! let mut wire = [0u8; 1 + 2 * MAX_HOST_FRAME];
//! let mut n = 1;
//! let hello = HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 };
//! for frame in [Frame { seq: 1, msg: hello }, Frame { seq: 2, msg: HostMsg::Stop }] {
//!     n += encode(&frame, &mut wire[n..]).unwrap().len();
//! }
//!
//! // Device: decode, then apply what the guard admits.
//! let mut decoder = FrameDecoder::<MAX_HOST_FRAME>::new();
//! let mut guard = SeqGuard::new();
//! let mut applied = 0;
//! for frame in decoder.push::<HostMsg>(&wire[..n]) {
//!     let frame = frame.unwrap();
//!     if guard.check(&frame).is_ok() {
//!         applied += 1;
//!         guard.record(&frame).unwrap();
//!     }
//! }
//! assert_eq!((applied, guard.last_applied()), (2, Some(2)));
//! ```

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod frame;
#[doc(hidden)]
pub mod fuzzing;
pub mod layout;
pub mod msg;
pub mod params;
pub mod seq;

pub use frame::{
    CRC_LEN, DELIMITER, FrameDecoder, FrameError, Frames, MAX_DEVICE_FRAME, MAX_DEVICE_MSG, MAX_FRAME, MAX_HOST_FRAME,
    MAX_HOST_MSG, decode, encode,
};
pub use layout::Layout;
pub use msg::*;
pub use seq::{Admit, Refuse, SeqGuard};
