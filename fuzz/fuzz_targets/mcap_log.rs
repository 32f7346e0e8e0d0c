//! Fuzz the telemetry log reader (`vine_host::log::LogReader`) with
//! arbitrary bytes, read the ways `vine log` reads a log: info, CSV export
//! and replay on the simulated robot. The checker
//! (`vine_host::fuzzing::mcap_log`) asserts the reader's contract: no
//! panic, one-line bounded errors, at most one message per 31 bytes, CSV
//! numbers finite and short, a replay no longer than the log's span.
//!
//! Run from `fuzz/` (new inputs go to the git-ignored `corpus/mcap_log`, the
//! first directory; `seeds/mcap_log` stays as committed). A record may
//! claim up to 16 MiB, so allow the reader that much (`-rss_limit_mb`,
//! `-malloc_limit_mb` stay at their 2 GB default):
//!
//! ```text
//! mkdir -p corpus/mcap_log
//! cargo +nightly fuzz run mcap_log corpus/mcap_log seeds/mcap_log -- -max_total_time=60 -max_len=65536
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    vine_host::fuzzing::mcap_log(data);
});
