//! Fuzz a measurement file and its fit (`vine_calib::data::parse`, then the
//! kind's fit). The first byte picks the kind (wrinkle, friction, growth,
//! shape) and, for wrinkle, whether r is fitted. The checker
//! (`vine_calib::fuzzing::measurement`) asserts the contract: no panic, a
//! one-line error without control characters, finite values each within
//! what its column allows, row lines increasing, frames increasing, no
//! more rows than `row_bound` counted. The seeds cover a byte order mark
//! with CRLF line ends, frames, other units with guides bent both ways,
//! and angles in radians with r fitted.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored
//! `corpus/measurement_file`; `seeds/measurement_file` stays as committed):
//!
//! ```text
//! mkdir -p corpus/measurement_file
//! cargo +nightly fuzz run measurement_file corpus/measurement_file seeds/measurement_file -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Some((selector, rest)) = data.split_first()
        && let Ok(text) = std::str::from_utf8(rest)
    {
        vine_calib::fuzzing::measurement(*selector, text);
    }
});
