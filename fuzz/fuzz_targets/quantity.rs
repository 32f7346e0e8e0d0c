//! Fuzz a quantity (`vine_model::units::parse_quantity`); the first
//! byte selects the dimension (`fuzzing::quantity`).
//! The checker (`vine_config::fuzzing::quantity`) asserts the readers' contract:
//! no panic, a one-line error, finite values.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/quantity`, the
//! first directory; `seeds/quantity` stays as committed):
//!
//! ```text
//! mkdir -p corpus/quantity
//! cargo +nightly fuzz run quantity corpus/quantity seeds/quantity -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        vine_config::fuzzing::quantity(text);
    }
});
