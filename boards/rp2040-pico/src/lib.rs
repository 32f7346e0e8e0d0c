//! What the board firmware computes without touching the chip, built into
//! the firmware (`src/main.rs`) and tested on the host:
//!
//! - [`calib`]: calibration and limits, and the arithmetic between SI and
//!   counts, ADC codes and PWM steps;
//! - [`map`]: which reel and pressure channel is which on this board;
//! - [`encoder`]: the PIO quadrature program and the rule for reading a
//!   fresh count from its FIFO;
//! - [`params`]: where the persistent parameters live in flash, and the
//!   header that says how many bytes are stored.
//!
//! No embassy, no registers: `cargo test --lib --target <host triple>` in
//! this folder runs the tests (the default target here is the Pico's). The
//! chip glue that uses them is in `src/board.rs`, `src/quadrature.rs` and
//! `src/main.rs`; the emulator (`emulator/`) runs that glue.

#![cfg_attr(not(test), no_std)]
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod calib;
pub mod encoder;
pub mod map;
pub mod params;
