//! The fuzz target's check (`vine_protocol::fuzzing::frame_decoder`) over a
//! bounded corpus generated here, deterministically, so that `cargo test`
//! holds the stream decoder to its contract without a fuzzer.
//!
//! The corpus: the seed files under `fuzz/seeds/frame_decoder/`; valid
//! frames of both directions (canonical and largest instances, every
//! variant) alone and as streams; their truncations at every byte, with and
//! without a delimiter; every single-bit flip; every byte deleted, zeroed,
//! set to 0xFF or duplicated; stacked random edits; frames behind garbage;
//! over-long runs; and fixed-seed pseudo-random streams of several byte
//! distributions (uniform, zero-heavy, COBS-code-heavy, pieces of frames).
//!
//! Failures are collected, not stopped at: the test ends with one assertion
//! listing each distinct panic message with a count and the shortest
//! offending input in hex. `cargo test -p vine-protocol --test fuzz_corpus
//! -- --nocapture` also prints the corpus size and run time.
//!
//! The seed files are written by `write_seeds` (ignored; run it after a
//! change of the wire format): `cargo test -p vine-protocol --test
//! fuzz_corpus -- --ignored write_seeds`.

mod common;

use std::cell::Cell;
use std::collections::{BTreeMap, HashSet};
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Once;
use std::time::Instant;

use common::*;
use vine_protocol::fuzzing::frame_decoder;
use vine_protocol::*;

fn seed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/frame_decoder")
}

/// A fixed-seed xorshift64*.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn byte(&mut self) -> u8 {
        (self.next() >> 32) as u8
    }
}

/// Every valid frame the corpus starts from, encoded.
fn valid_frames() -> Vec<Vec<u8>> {
    host_all().iter().map(encoded).chain(device_all().iter().map(encoded)).collect()
}

/// The seed files: name and bytes.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let host: Vec<u8> = std::iter::once(0).chain(host_canonical().iter().flat_map(encoded)).collect();
    let device: Vec<u8> = std::iter::once(0).chain(device_canonical().iter().flat_map(encoded)).collect();
    let telemetry = encoded(&device_max()[1]);
    let set_targets = encoded(&host_max()[2]);
    let mut truncated = telemetry[..telemetry.len() / 2].to_vec();
    truncated.push(0);
    truncated.extend(&set_targets[..set_targets.len() / 2]);
    let mut rng = Rng(0x5EED);
    let garbage: Vec<u8> = (0..200).map(|_| rng.byte()).collect();
    let mut garbage_then_frame = garbage.clone();
    garbage_then_frame.push(0);
    garbage_then_frame.extend(&set_targets);
    let mut overlong = vec![0x42; 300];
    overlong.push(0);
    overlong.extend(&telemetry);
    let mut bitflip = set_targets.clone();
    bitflip[10] ^= 0x04;
    bitflip.extend(&set_targets);
    vec![
        ("valid_host_stream.bin", host),
        ("valid_device_stream.bin", device),
        ("valid_device_telemetry_9_reels.bin", telemetry),
        ("valid_host_set_targets.bin", set_targets),
        ("truncated.bin", truncated),
        ("garbage.bin", garbage),
        ("garbage_then_frame.bin", garbage_then_frame),
        ("overlong_then_frame.bin", overlong),
        ("bitflip_then_frame.bin", bitflip),
    ]
}

/// Write the seed files (after a change of the wire format).
#[test]
#[ignore]
fn write_seeds() {
    let dir = seed_dir();
    std::fs::create_dir_all(&dir).unwrap();
    for (name, bytes) in seeds() {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
}

/// The committed seeds are the ones `seeds()` makes, and the valid ones
/// decode without an error.
#[test]
fn seed_files_are_current() {
    for (name, bytes) in seeds() {
        let path = seed_dir().join(name);
        let on_disk = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(on_disk, bytes, "{name} is stale: run the ignored `write_seeds` test");
        if name.starts_with("valid_host") {
            let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
            let results: Vec<_> = d.push::<HostMsg>(&bytes).collect();
            assert!(!results.is_empty() && results.iter().all(Result::is_ok), "{name}: {results:?}");
        } else if name.starts_with("valid_device") {
            let mut d = FrameDecoder::<MAX_DEVICE_FRAME>::new();
            let results: Vec<_> = d.push::<DeviceMsg>(&bytes).collect();
            assert!(!results.is_empty() && results.iter().all(Result::is_ok), "{name}: {results:?}");
        }
    }
}

/// The generated corpus (seed files included).
fn corpus() -> Vec<Vec<u8>> {
    let mut out: Vec<Vec<u8>> = Vec::new();
    if let Ok(dir) = std::fs::read_dir(seed_dir()) {
        for entry in dir.flatten() {
            if let Ok(bytes) = std::fs::read(entry.path()) {
                out.push(bytes);
            }
        }
    }
    let valid = valid_frames();
    let mut rng = Rng(0x00C0_FFEE_1234_5678);

    // Every frame, and mutations of each.
    for f in &valid {
        out.push(f.clone());
        for cut in 0..f.len() {
            out.push(f[..cut].to_vec());
            let mut c = f[..cut].to_vec();
            c.push(0);
            c.extend(f);
            out.push(c);
        }
        for i in 0..f.len() {
            for bit in 0..8 {
                let mut c = f.clone();
                c[i] ^= 1 << bit;
                out.push(c);
            }
            for v in [0x00, 0xFF] {
                let mut c = f.clone();
                c[i] = v;
                out.push(c);
            }
            let mut c = f.clone();
            c.remove(i);
            out.push(c);
            let mut c = f.clone();
            c.insert(i, f[i]);
            out.push(c);
        }
        for _ in 0..20 {
            let mut c = f.clone();
            for _ in 0..1 + rng.below(6) {
                let i = rng.below(c.len());
                match rng.below(4) {
                    0 => c[i] = rng.byte(),
                    1 => c.insert(i, rng.byte()),
                    2 if c.len() > 1 => {
                        c.remove(i);
                    }
                    _ => c[i] ^= 1 << rng.below(8),
                }
            }
            out.push(c);
        }
    }

    // Streams: frames of both directions, garbage between, over-long runs.
    for _ in 0..400 {
        let mut c = Vec::new();
        for _ in 0..1 + rng.below(8) {
            match rng.below(5) {
                0 => c.extend((0..rng.below(40)).map(|_| rng.byte())),
                1 => c.push(0),
                2 => c.extend(std::iter::repeat_n(1 + rng.byte() % 255, MAX_FRAME + rng.below(200))),
                _ => c.extend(&valid[rng.below(valid.len())]),
            }
        }
        out.push(c);
    }

    // Pseudo-random streams of several distributions.
    for k in 0..2000 {
        let len = rng.below(600);
        let c: Vec<u8> = (0..len)
            .map(|_| match k % 4 {
                0 => rng.byte(),
                1 if rng.below(8) == 0 => 0,
                1 => rng.byte(),
                2 => [0, 1, 2, 3, 4, 5, 0xFE, 0xFF][rng.below(8)],
                _ => {
                    let f = &valid[rng.below(valid.len())];
                    f[rng.below(f.len())]
                }
            })
            .collect();
        out.push(c);
    }
    out
}

thread_local! {
    /// Whether panics on this thread are expected (caught and reported).
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

/// Keep the default panic hook for other threads' real failures, silence
/// it for the checker panics this thread catches and collects.
fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                default(info);
            }
        }));
    });
}

#[test]
fn generated_corpus_holds_the_contract() {
    let started = Instant::now();
    install_quiet_hook();
    let mut seen = HashSet::new();
    let mut failures: BTreeMap<String, (usize, Vec<u8>)> = BTreeMap::new();
    for input in corpus() {
        if !seen.insert(input.clone()) {
            continue;
        }
        QUIET.with(|q| q.set(true));
        let result = panic::catch_unwind(AssertUnwindSafe(|| frame_decoder(&input)));
        QUIET.with(|q| q.set(false));
        if let Err(payload) = result {
            let message = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic with a non-string payload".to_string());
            let entry = failures.entry(message).or_insert((0, input.clone()));
            entry.0 += 1;
            if input.len() < entry.1.len() {
                entry.1 = input;
            }
        }
    }
    println!("frame_decoder: {} distinct inputs in {:.2?}", seen.len(), started.elapsed());
    assert!(seen.len() > 5000, "corpus too small: {}", seen.len());
    let report: Vec<String> =
        failures.iter().map(|(m, (n, input))| format!("{n} x {m}\n  shortest input: {}", hex(input))).collect();
    assert!(failures.is_empty(), "the decoder broke its contract:\n{}", report.join("\n"));
}
