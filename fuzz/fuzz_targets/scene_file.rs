//! Fuzz a scene file (`vine_config::parse_scene`).
//! The checker (`vine_config::fuzzing::scene_file`) asserts the readers' contract:
//! no panic, a one-line error, finite values.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/scene_file`, the
//! first directory; `seeds/scene_file` stays as committed):
//!
//! ```text
//! mkdir -p corpus/scene_file
//! cargo +nightly fuzz run scene_file corpus/scene_file seeds/scene_file -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        vine_config::fuzzing::scene_file(text);
    }
});
