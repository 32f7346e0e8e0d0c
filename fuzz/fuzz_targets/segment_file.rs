//! Fuzz a segment file (`vine_config::parse_segments`, r = 16 mm).
//! The checker (`vine_config::fuzzing::segment_file`) asserts the readers' contract:
//! no panic, a one-line error, finite values.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/segment_file`, the
//! first directory; `seeds/segment_file` stays as committed):
//!
//! ```text
//! mkdir -p corpus/segment_file
//! cargo +nightly fuzz run segment_file corpus/segment_file seeds/segment_file -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        vine_config::fuzzing::segment_file(text);
    }
});
