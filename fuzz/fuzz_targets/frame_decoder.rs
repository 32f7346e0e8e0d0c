//! Fuzz the serial protocol's stream decoder (`vine_protocol::FrameDecoder`)
//! with arbitrary bytes, as host messages and as device messages.
//! The checker (`vine_protocol::fuzzing::frame_decoder`) asserts the
//! decoder's contract: no panic, exactly one result per delimited run (or
//! one `Overflow` per over-long run), agreement with the one-shot decode and
//! with chunked feeding, frames that round trip, and resynchronisation after
//! any input.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/frame_decoder`,
//! the first directory; `seeds/frame_decoder` stays as committed):
//!
//! ```text
//! mkdir -p corpus/frame_decoder
//! cargo +nightly fuzz run frame_decoder corpus/frame_decoder seeds/frame_decoder -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    vine_protocol::fuzzing::frame_decoder(data);
});
