//! Fuzz the control terminal's WebSocket message reader
//! (`vine_terminal::protocol::parse`): no panic, a one-line error that says
//! nothing was done, or a message whose numbers are finite and in range
//! (`vine_terminal::protocol::fuzz_check`).
//!
//! Run from `fuzz/`:
//!
//! ```text
//! mkdir -p corpus/terminal_message
//! cargo +nightly fuzz run terminal_message corpus/terminal_message -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        vine_terminal::protocol::fuzz_check(text);
    }
});
