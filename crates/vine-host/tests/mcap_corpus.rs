//! The `mcap_log` fuzz target's check (`vine_host::fuzzing::mcap_log`) over
//! a bounded corpus generated here, deterministically, so that `cargo test`
//! holds the log reader, the CSV export and the replay to their contract
//! without a fuzzer.
//!
//! The corpus: the seed files under `fuzz/seeds/mcap_log/`; logs the
//! recorder writes (finished, killed mid-chunk, killed before any message)
//! and logs made here record by record (unchunked, with time gaps of a day
//! and of 2^64 ns, times going back, bad numbers, a message before its
//! channel, a channel redefined); their truncations at every byte; single
//! bit flips; every length field of every record (top level and inside
//! chunks) and every string length set to extreme values; garbage after a
//! good header; random bytes.
//!
//! Each input is also measured: the peak memory it allocated (a counting
//! allocator; this file has one test, so nothing else allocates meanwhile)
//! must stay under [`MEMORY_BOUND`], which a reader that trusted a length
//! field (the MCAP crate reserves a string's claimed length, up to 4 GiB,
//! before reading it) would exceed at once.
//!
//! Failures are collected, not stopped at: the test ends with one assertion
//! listing each class of failure with a count, the message and the shortest
//! offending input (hex), greedily minimised. `cargo test -p vine-host
//! --test mcap_corpus -- --nocapture` prints the corpus size, the run time
//! and the largest peak.
//!
//! The seed files are written by `write_seeds` (ignored; run it after a
//! change of the log format): `cargo test -p vine-host --test mcap_corpus
//! -- --ignored write_seeds`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::{BTreeMap, HashSet};
use std::panic::{self, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Once;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use vine_host::fuzzing::mcap_log;
use vine_host::log::{Recorder, ShapeKind};
use vine_model::{Arc, Pose};
use vine_protocol::{Actuator, DeviceMsg, DeviceState, Frame, HostMsg, Jog, Reel, Telemetry};

// ---------------------------------------------------------------------------
// Memory: a counting allocator.

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed on to the system allocator unchanged; the
// counters are plain atomics.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's layout is passed on as given.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `alloc` and `dealloc`.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = CURRENT.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                CURRENT.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The most one input may allocate at a time beyond what was allocated
/// before it: 24 MiB (the inputs are at most a few hundred kB; the reader
/// asks the file for 256 KiB at a time and keeps one record).
const MEMORY_BOUND: usize = 24 << 20;

// ---------------------------------------------------------------------------
// Running the checker: panics caught, grouped by class, minimised.

thread_local! {
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        // MCAP_CORPUS_LOUD=1 shows every caught panic with its backtrace.
        let loud = std::env::var_os("MCAP_CORPUS_LOUD").is_some();
        panic::set_hook(Box::new(move |info| {
            if loud || !QUIET.with(Cell::get) {
                default(info);
            }
        }));
    });
}

/// Run the check on `input`: the panic message, if any, and the peak bytes
/// allocated.
fn run_one(input: &[u8]) -> (Option<String>, usize) {
    let base = CURRENT.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    QUIET.with(|q| q.set(true));
    let result = panic::catch_unwind(AssertUnwindSafe(|| mcap_log(input)));
    QUIET.with(|q| q.set(false));
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    let message = result.err().map(|payload| {
        if let Some(s) = payload.downcast_ref::<String>() {
            s.clone()
        } else if let Some(s) = payload.downcast_ref::<&str>() {
            s.to_string()
        } else {
            "panic with a non-string payload".to_string()
        }
    });
    let message = message.or_else(|| (peak > MEMORY_BOUND).then(|| format!("mcap_log: memory: {peak} bytes at peak")));
    (message, peak)
}

fn class_of(message: &str) -> String {
    let head = if message.starts_with("mcap_log: ") {
        message.splitn(3, ": ").take(2).collect::<Vec<_>>().join(": ")
    } else {
        format!("panic: {}", message.chars().take(60).collect::<String>())
    };
    head.chars().map(|c| if c.is_ascii_digit() { 'N' } else { c }).collect()
}

struct Failure {
    count: usize,
    message: String,
    shortest: Vec<u8>,
}

struct Harness {
    seen: HashSet<Vec<u8>>,
    failures: BTreeMap<String, Failure>,
    started: Instant,
    largest_peak: usize,
}

fn hex(b: &[u8]) -> String {
    let shown: String = b.iter().take(256).map(|x| format!("{x:02x}")).collect();
    if b.len() > 256 { format!("{shown}... ({} bytes)", b.len()) } else { shown }
}

impl Harness {
    fn new() -> Self {
        install_quiet_hook();
        Harness { seen: HashSet::new(), failures: BTreeMap::new(), started: Instant::now(), largest_peak: 0 }
    }

    fn run(&mut self, input: &[u8]) {
        if !self.seen.insert(input.to_vec()) {
            return;
        }
        let (message, peak) = run_one(input);
        self.largest_peak = self.largest_peak.max(peak);
        if let Some(message) = message {
            let f = self.failures.entry(class_of(&message)).or_insert_with(|| Failure {
                count: 0,
                message: message.clone(),
                shortest: input.to_vec(),
            });
            f.count += 1;
            if input.len() < f.shortest.len() {
                f.shortest = input.to_vec();
                f.message = message;
            }
        }
    }

    /// Greedy minimisation: drop chunks of bytes, halving, while the input
    /// fails the same way.
    fn minimise(&self, input: &[u8], class: &str) -> Vec<u8> {
        let fails = |b: &[u8]| run_one(b).0.is_some_and(|m| class_of(&m) == class);
        let mut best = input.to_vec();
        let mut budget = 2000usize;
        let mut chunk = best.len().div_ceil(2).max(1);
        loop {
            let mut start = 0;
            while start < best.len() && budget > 0 {
                let end = (start + chunk).min(best.len());
                let candidate: Vec<u8> = best[..start].iter().chain(&best[end..]).copied().collect();
                budget -= 1;
                if fails(&candidate) {
                    best = candidate;
                } else {
                    start += chunk;
                }
            }
            if chunk == 1 || budget == 0 {
                return best;
            }
            chunk = chunk.div_ceil(2);
        }
    }

    fn finish(self) -> Result<(), String> {
        println!(
            "mcap_log: {} inputs in {:.1} s, largest peak {} kB",
            self.seen.len(),
            self.started.elapsed().as_secs_f64(),
            self.largest_peak / 1000
        );
        if self.failures.is_empty() {
            return Ok(());
        }
        let mut report = String::new();
        for (class, f) in &self.failures {
            let small = self.minimise(&f.shortest, class);
            report.push_str(&format!(
                "\n[{class}] x{}\n  message: {}\n  shortest: {}\n  minimised: {}\n",
                f.count,
                f.message,
                hex(&f.shortest),
                hex(&small)
            ));
        }
        Err(report)
    }
}

// ---------------------------------------------------------------------------
// Inputs.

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
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-mcap-corpus-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn telemetry(seq: u32, main_pa: f32) -> Frame<DeviceMsg> {
    let mut reels = heapless::Vec::new();
    for i in 0..5 {
        reels.push(Reel { position_m: i as f32 * 0.01 + seq as f32 * 1e-4, rate_m_s: 0.001 }).unwrap();
    }
    Frame {
        seq,
        msg: DeviceMsg::Telemetry(Telemetry {
            time_us: seq as u64 * 10_000,
            reels,
            main_pressure_pa: main_pa,
            locking_pressure_pa: 0.0,
            state: DeviceState::Running,
            faults: 0,
            last_applied: seq,
            homed: 0b1_1111,
            stats: vine_protocol::Stats::default(),
        }),
    }
}

/// Logs the recorder writes: finished (with three chunks), killed after
/// one flushed chunk, killed before any message.
fn recorder_logs() -> Vec<Vec<u8>> {
    let dir = scratch("rec");
    let t0 = 1_700_000_000_000_000_000u64;
    let ms = 1_000_000u64;
    let write = |r: &mut Recorder, flushes: bool| {
        let cmds = [
            HostMsg::Hello { version: 1, schema: 7, session: 3 },
            HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.01 }),
            HostMsg::Heartbeat,
            HostMsg::Stop,
        ];
        for (i, c) in cmds.iter().enumerate() {
            r.command(t0 + i as u64 * 20 * ms, &Frame { seq: i as u32 + 1, msg: c.clone() }).unwrap();
            for k in 0..2 {
                let seq = (i * 2 + k) as u32;
                r.device(t0 + (i as u64 * 20 + k as u64 * 10 + 5) * ms, &telemetry(seq, 28_000.0)).unwrap();
            }
            r.device(
                t0 + (i as u64 * 20 + 7) * ms,
                &Frame { seq: 100 + i as u32, msg: DeviceMsg::Ack { seq: i as u32 + 1 } },
            )
            .unwrap();
            if flushes && i % 2 == 1 {
                r.flush().unwrap();
            }
        }
        r.shape(t0 + 90 * ms, ShapeKind::Measured, Pose::BASE, &[Arc::new(2.0, 0.05)], 0.02).unwrap();
        r.event(t0 + 95 * ms, "step 1 of 1: grow, \"quoted\"\nand a second line").unwrap();
    };
    let mut out = Vec::new();
    let done = dir.join("done.mcap");
    let mut r = Recorder::create(&done).unwrap();
    write(&mut r, true);
    r.finish().unwrap();
    out.push(std::fs::read(&done).unwrap());
    let killed = dir.join("killed.mcap");
    let mut r = Recorder::create(&killed).unwrap();
    write(&mut r, true);
    r.device(t0 + 200 * ms, &telemetry(50, 1.0)).unwrap();
    let partial = r.partial_path().to_path_buf();
    std::mem::forget(r);
    out.push(std::fs::read(&partial).unwrap());
    let early = dir.join("early.mcap");
    let r = Recorder::create(&early).unwrap();
    let partial = r.partial_path().to_path_buf();
    std::mem::forget(r);
    out.push(std::fs::read(&partial).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
    out
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend((body.len() as u64).to_le_bytes());
    out.extend(body);
}

fn string(b: &mut Vec<u8>, s: &str) {
    b.extend((s.len() as u32).to_le_bytes());
    b.extend(s.as_bytes());
}

fn channel(id: u16, topic: &str) -> Vec<u8> {
    let mut c = Vec::new();
    c.extend(id.to_le_bytes());
    c.extend(1u16.to_le_bytes());
    string(&mut c, topic);
    string(&mut c, "json");
    c.extend(0u32.to_le_bytes());
    c
}

fn message(id: u16, time: u64, json: &str) -> Vec<u8> {
    let mut m = Vec::new();
    m.extend(id.to_le_bytes());
    m.extend(0u32.to_le_bytes());
    m.extend(time.to_le_bytes());
    m.extend(time.to_le_bytes());
    m.extend(json.as_bytes());
    m
}

/// An unchunked log made record by record: `channels` first (id, topic),
/// then `messages` (channel id, time, JSON); `end` adds the data end,
/// footer and end magic.
fn hand_made(channels: &[(u16, &str)], messages: &[(u16, u64, &str)], end: bool) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    let mut h = Vec::new();
    string(&mut h, "");
    string(&mut h, "hand-made");
    record(&mut out, 0x01, &h);
    let mut s = Vec::new();
    s.extend(1u16.to_le_bytes());
    string(&mut s, "any");
    string(&mut s, "jsonschema");
    s.extend(2u32.to_le_bytes());
    s.extend(b"{}");
    record(&mut out, 0x03, &s);
    for (id, topic) in channels {
        record(&mut out, 0x04, &channel(*id, topic));
    }
    for (id, time, json) in messages {
        record(&mut out, 0x05, &message(*id, *time, json));
    }
    if end {
        record(&mut out, 0x0F, &0u32.to_le_bytes());
        let mut f = Vec::new();
        f.extend(0u64.to_le_bytes());
        f.extend(0u64.to_le_bytes());
        f.extend(0u32.to_le_bytes());
        record(&mut out, 0x02, &f);
        out.extend(MAGIC);
    }
    out
}

fn telemetry_json(reels: &str, main: &str) -> String {
    format!(
        r#"{{"seq":1,"device_time_s":0.01,"state":"Holding","faults":0,"last_applied":1,"reel_position_mm":{reels},"reel_rate_mm_s":[0,0,0,0,0],"main_pressure_kpa":{main},"locking_pressure_kpa":0}}"#
    )
}

/// Hand-made logs: gaps, times going back, bad numbers, odd channels.
fn hand_made_logs() -> Vec<Vec<u8>> {
    let ch = [(1, "/vine/command"), (2, "/vine/telemetry"), (3, "/vine/event"), (4, "/other")];
    let beat = r#"{"seq":1,"msg":"Heartbeat"}"#;
    let jog = r#"{"seq":2,"msg":{"Jog":{"actuator":"Main","delta":0.005}}}"#;
    let huge_jog = r#"{"seq":3,"msg":{"Jog":{"actuator":"Main","delta":1e300}}}"#;
    let good = telemetry_json("[0,0,0,0,0]", "28");
    let nulls = telemetry_json(r#"[null,"x",0,0,0]"#, "0");
    let huge = telemetry_json("[1e300,1e-300,0,0,0]", "1e300");
    let out_of_range = telemetry_json("[1e400,0,0,0,0]", "0");
    let t0 = 1_700_000_000_000_000_000u64;
    let s = 1_000_000_000u64;
    let mut logs = vec![
        hand_made(&ch, &[(1, t0, beat), (2, t0 + s / 100, &good), (1, u64::MAX, beat)], true),
        hand_made(&ch, &[(1, 0, beat), (2, u64::MAX, &good), (1, 0, beat), (2, u64::MAX, &good)], true),
        hand_made(&ch, &[(1, t0, beat), (2, t0 + 86_400 * s, &good), (1, t0 + 2 * 86_400 * s, jog)], true),
        hand_made(&ch, &[(1, t0 + 3 * s, beat), (2, t0 + 2 * s, &good), (1, t0 + s, jog), (2, t0, &good)], true),
        hand_made(
            &ch,
            &[
                (1, t0, beat),
                (2, t0 + s / 100, &nulls),
                (2, t0 + s / 50, &huge),
                (2, t0 + s / 40, &out_of_range),
                (1, t0 + s / 30, huge_jog),
                (3, t0 + s / 20, r#"{"text":"NaN, \u001b[31m and a\nline"}"#),
                (3, t0 + s / 10, r#"{"text":1e999}"#),
                (4, t0 + s / 5, "not json at all"),
            ],
            true,
        ),
        // A message on a channel never defined, then the same id defined.
        hand_made(&[(2, "/vine/telemetry")], &[(9, 0, beat), (2, 1, &good)], true),
        // One id, two topics.
        hand_made(&[(1, "/vine/command"), (1, "/vine/event")], &[(1, 0, beat)], true),
        // A topic over the limit.
        hand_made(&[(1, &"t".repeat(2000))], &[(1, 0, beat)], true),
        // No end.
        hand_made(&ch, &[(1, t0, beat), (2, t0 + s, &good)], false),
        // Many messages a second apart (each gap replayed as it is).
        hand_made(&ch, &(0..200).map(|i| (1, t0 + i * s, beat)).collect::<Vec<_>>(), true),
    ];
    // Chunks made by hand: unchecked (CRC 0), and compressed.
    for compression in ["", "lz4"] {
        let mut inner = Vec::new();
        record(&mut inner, 0x04, &channel(1, "/vine/command"));
        record(&mut inner, 0x05, &message(1, t0, beat));
        record(&mut inner, 0x05, &message(1, t0 + s, jog));
        let mut c = Vec::new();
        c.extend(t0.to_le_bytes());
        c.extend((t0 + s).to_le_bytes());
        c.extend((inner.len() as u64).to_le_bytes());
        c.extend(0u32.to_le_bytes());
        string(&mut c, compression);
        c.extend((inner.len() as u64).to_le_bytes());
        c.extend(&inner);
        let mut log = hand_made(&[], &[], false);
        record(&mut log, 0x06, &c);
        logs.push(log.clone());
        let mut done = log;
        record(&mut done, 0x0F, &0u32.to_le_bytes());
        let mut f = Vec::new();
        f.extend([0u8; 20]);
        record(&mut done, 0x02, &f);
        done.extend(MAGIC);
        logs.push(done);
    }
    // Garbage after a good header.
    let mut rng = Rng(0x5EED_1234);
    for n in [1usize, 9, 31, 300] {
        let mut g = hand_made(&[], &[], false);
        g.extend((0..n).map(|_| rng.next() as u8));
        logs.push(g);
    }
    logs
}

/// Where every record's length field is (top level and inside uncompressed
/// chunks), and the string length fields of headers and channels: (offset,
/// width in bytes).
fn length_fields(log: &[u8]) -> Vec<(usize, usize)> {
    let mut fields = Vec::new();
    let u64_at = |at: usize| log.get(at..at + 8).map(|b| u64::from_le_bytes(b.try_into().unwrap()));
    let u32_at = |at: usize| log.get(at..at + 4).map(|b| u32::from_le_bytes(b.try_into().unwrap()) as usize);
    let walk = |start: usize, end: usize, fields: &mut Vec<(usize, usize)>, nested: &mut Vec<(usize, usize)>| {
        let mut at = start;
        while at + 9 <= end {
            let op = log[at];
            let Some(len) = u64_at(at + 1) else { break };
            fields.push((at + 1, 8));
            let body = at + 9;
            match op {
                0x01 => fields.push((body, 4)),
                0x04 => fields.push((body + 4, 4)),
                0x06 => {
                    // start, end, uncompressed size, crc, compression, records.
                    let comp = body + 28;
                    fields.push((body + 16, 8));
                    fields.push((comp, 4));
                    if let Some(n) = u32_at(comp) {
                        let records_len = comp + 4 + n;
                        fields.push((records_len, 8));
                        if let Some(r) = u64_at(records_len) {
                            let from = records_len + 8;
                            nested.push((from, from.saturating_add(r as usize).min(end)));
                        }
                    }
                }
                _ => {}
            }
            let Some(next) = body.checked_add(len as usize) else { break };
            at = next;
        }
    };
    let mut nested = Vec::new();
    walk(8, log.len(), &mut fields, &mut nested);
    for (a, b) in nested.clone() {
        walk(a, b, &mut fields, &mut Vec::new());
    }
    fields
}

fn seed_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/mcap_log")
}

fn seeds() -> Vec<Vec<u8>> {
    let mut s = recorder_logs();
    s.extend(hand_made_logs());
    s
}

#[test]
fn the_mcap_reader_keeps_its_contract_on_a_generated_corpus() {
    let mut h = Harness::new();
    let mut rng = Rng(0xC0FF_EE00_D15E_A5E5);
    let mut corpus = seeds();
    if let Ok(dir) = std::fs::read_dir(seed_dir()) {
        for e in dir.flatten() {
            corpus.push(std::fs::read(e.path()).unwrap());
        }
    }
    // Not MCAP at all.
    h.run(b"");
    h.run(b"{\"schema\": \"vine-plan/1\"}\n");
    h.run(MAGIC);
    for n in [1usize, 7, 100, 5000] {
        let noise: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
        h.run(&noise);
    }
    for seed in &corpus {
        h.run(seed);
        // Truncation at every byte.
        for n in 0..seed.len() {
            h.run(&seed[..n]);
        }
        // Single bit flips.
        for _ in 0..400 {
            let mut m = seed.clone();
            let i = rng.below(m.len());
            m[i] ^= 1 << rng.below(8);
            h.run(&m);
        }
        // Extreme length fields.
        for (at, width) in length_fields(seed) {
            let old = if width == 8 {
                u64::from_le_bytes(seed[at..at + 8].try_into().unwrap())
            } else {
                u32::from_le_bytes(seed[at..at + 4].try_into().unwrap()) as u64
            };
            let limit = vine_host::log::RECORD_LIMIT as u64;
            for v in [
                0,
                1,
                old.wrapping_sub(1),
                old.wrapping_add(1),
                limit - 1,
                limit + 1,
                u32::MAX as u64,
                1 << 62,
                u64::MAX,
            ] {
                let mut m = seed.clone();
                if width == 8 {
                    m[at..at + 8].copy_from_slice(&v.to_le_bytes());
                } else {
                    m[at..at + 4].copy_from_slice(&(v as u32).to_le_bytes());
                }
                h.run(&m);
            }
        }
        // Stacked random edits.
        for _ in 0..100 {
            let mut m = seed.clone();
            for _ in 0..1 + rng.below(6) {
                let i = rng.below(m.len());
                match rng.below(3) {
                    0 => m[i] = rng.next() as u8,
                    1 => {
                        m.remove(i);
                    }
                    _ => m.insert(i, rng.next() as u8),
                }
                if m.is_empty() {
                    break;
                }
            }
            h.run(&m);
        }
    }
    if let Err(report) = h.finish() {
        panic!("the MCAP reader broke its contract:{report}");
    }
}

/// Write the seed files of the `mcap_log` fuzz target.
#[test]
#[ignore]
fn write_seeds() {
    let dir = seed_dir();
    std::fs::create_dir_all(&dir).unwrap();
    // `recorder_killed*.mcap` are kept as they are: logs of the writer
    // before its unfinished tail (an open chunk at the end), which vine
    // still reads.
    let names = ["recorder_finished", "recorder_unfinished", "recorder_unfinished_early"];
    for (name, log) in names.iter().zip(recorder_logs()) {
        std::fs::write(dir.join(format!("{name}.mcap")), log).unwrap();
    }
    for (i, log) in hand_made_logs().iter().enumerate().take(5) {
        std::fs::write(dir.join(format!("hand_made_{i}.mcap")), log).unwrap();
    }
}
