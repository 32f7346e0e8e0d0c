//! Fuzz the plan document reader (`vine_host::plan_file::PlanFile`) with
//! arbitrary bytes: parsed, then checked against the `ucsb2021` robot's
//! limits, as `vine run` does before anything moves. The checker
//! (`vine_host::fuzzing::plan_file`) asserts no panic, one-line bounded
//! errors, and finite set points within the limits for every plan passed.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/plan_file`):
//!
//! ```text
//! mkdir -p corpus/plan_file
//! cargo +nightly fuzz run plan_file corpus/plan_file seeds/plan_file -- -max_total_time=60
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    vine_host::fuzzing::plan_file(data);
});
