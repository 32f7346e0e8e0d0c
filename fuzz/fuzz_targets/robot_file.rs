//! Fuzz a robot file (`vine_config::parse_robot`).
//! The checker (`vine_config::fuzzing::robot_file`) asserts the readers' contract:
//! no panic, a one-line error, finite values.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/robot_file`, the
//! first directory; `seeds/robot_file` stays as committed):
//!
//! ```text
//! mkdir -p corpus/robot_file
//! cargo +nightly fuzz run robot_file corpus/robot_file seeds/robot_file -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        vine_config::fuzzing::robot_file(text);
    }
});
