//! A log whose writer never finished (killed, or dropped without running
//! its destructor) opens in the default readers of other tools: the `mcap`
//! crate's `MessageStream` and the Python `mcap` package's
//! `make_reader(f).iter_messages()`, with every message of its finished
//! chunks and nothing else.
//!
//! The Python test kills a real process: this test binary run again as a
//! child (`recorder_child`, which does nothing unless
//! `VINE_LOG_CHILD_PATH` names its log) that records in real time until it
//! is sent SIGKILL. It skips, saying so, where `python3` or the `mcap`
//! package is missing (see `py/python.rs`).

#[path = "py/python.rs"]
mod python;

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use vine_host::log::{FLUSH_EVERY, Recorder, TelemetryRecord};
use vine_protocol::{DeviceMsg, DeviceState, Frame, HostMsg, Reel, Telemetry};

const T0: u64 = 1_700_000_000_000_000_000;

fn telemetry(seq: u32) -> Telemetry {
    let reels = (0..5).map(|i| Reel { position_m: 0.01 * i as f32 + seq as f32 * 1e-4, rate_m_s: 0.0 }).collect();
    Telemetry {
        time_us: seq as u64 * 10_000,
        reels,
        main_pressure_pa: 28_000.0 + seq as f32,
        locking_pressure_pa: 0.0,
        state: DeviceState::Running,
        faults: 0,
        last_applied: seq,
        homed: 0b1_1111,
        stats: vine_protocol::Stats::default(),
    }
}

/// Message `k` (from 1) of the test logs: telemetry, every fourth a
/// heartbeat command.
fn write_message(r: &mut Recorder, k: u32) {
    let at = T0 + k as u64 * 10_000_000;
    if k.is_multiple_of(4) {
        r.command(at, &Frame { seq: k, msg: HostMsg::Heartbeat }).unwrap();
    } else {
        r.device(at, &Frame { seq: k, msg: DeviceMsg::Telemetry(telemetry(k)) }).unwrap();
    }
}

/// What the recorder writes for message `k`: topic, sequence, log time,
/// content.
fn expected(k: u32) -> (String, u32, u64, String) {
    let at = T0 + k as u64 * 10_000_000;
    let (topic, data) = if k.is_multiple_of(4) {
        ("/vine/command", serde_json::json!({"seq": k, "msg": HostMsg::Heartbeat}).to_string())
    } else {
        ("/vine/telemetry", serde_json::to_string(&TelemetryRecord::of(k, &telemetry(k))).unwrap())
    };
    (topic.to_string(), k, at, data)
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-killed-log-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The messages of the file's finished chunks, counted by walking its
/// records: top-level chunks up to the first record that is not whole or
/// not a chunk, message index, padding or the header.
fn messages_in_whole_chunks(file: &[u8]) -> u32 {
    let u64_at = |at: usize| file.get(at..at + 8).map(|b| u64::from_le_bytes(b.try_into().unwrap()));
    let mut at = 8;
    let mut n = 0;
    while let Some(len) = u64_at(at + 1) {
        let body = at + 9;
        let Some(end) = body.checked_add(len as usize).filter(|&e| e <= file.len()) else { break };
        match file[at] {
            0x06 => {
                // start, end, uncompressed size, CRC, compression (empty), records.
                let records = body + 8 + 8 + 8 + 4 + 4 + 8;
                let mut r = records;
                while r + 9 <= end {
                    let l = u64_at(r + 1).unwrap() as usize;
                    if file[r] == 0x05 {
                        n += 1;
                    }
                    r += 9 + l;
                }
            }
            0x01 | 0x07 | 0xF6 => {}
            _ => break,
        }
        at = end;
    }
    n
}

/// The mcap crate's default reader (no options: it checks the end magic)
/// over `file`: every message, and it must end without an error.
fn mcap_crate_read(file: &[u8]) -> Vec<(String, u32, u64, String)> {
    mcap::MessageStream::new(file)
        .expect("the mcap crate opens the log")
        .map(|m| {
            let m = m.unwrap_or_else(|e| panic!("the mcap crate's default reader: {e}"));
            (m.channel.topic.clone(), m.sequence, m.log_time, String::from_utf8(m.data.into_owned()).unwrap())
        })
        .collect()
}

/// Defect: a log whose writer stopped before `finish` ended in an open
/// chunk whose length was still the writer's placeholder (and had no
/// footer), so the `mcap` crate's default reader failed on it.
#[test]
fn a_log_never_finished_reads_in_the_mcap_crates_default_reader() {
    let dir = temp_dir("forgotten");
    let path = dir.join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    let partial = r.partial_path().to_path_buf();
    let chunks = 5;
    let mut k = 0;
    for c in 0..chunks {
        for _ in 0..20 + c * 13 {
            k += 1;
            write_message(&mut r, k);
        }
        r.flush().unwrap();
    }
    let flushed = k;
    // The open chunk, which the writer never finished.
    for _ in 0..17 {
        k += 1;
        write_message(&mut r, k);
    }
    std::mem::forget(r);
    assert!(!path.exists());
    let file = std::fs::read(&partial).unwrap();
    let want: Vec<_> = (1..=flushed).map(expected).collect();
    assert_eq!(mcap_crate_read(&file), want);
    // Without a summary: the crate's summary reader finds none.
    assert!(mcap::Summary::read(&file).unwrap().is_none());
    assert_eq!(messages_in_whole_chunks(&file), flushed);
    // vine reads the same, and says the log was cut short.
    let i = vine_host::log::info_of(vine_host::log::open(&partial).unwrap()).unwrap();
    assert!(!i.complete && !i.data_whole && i.cut.is_none(), "{i:?}");
    assert_eq!(i.messages, flushed as u64);
    // The Python reader too, where it is installed.
    if python::missing().is_none() {
        let py = python::read(&[&partial]).pop().unwrap().unwrap();
        let got: Vec<_> = py.into_iter().map(|m| (m.topic, m.sequence, m.log_time, m.data)).collect();
        assert_eq!(got, want, "the Python reader");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The child: records messages in real time (at least 10 ms apart, so
/// that at most 100 fit in a [`FLUSH_EVERY`]), printing each one's number
/// once written, until it is killed.
#[test]
#[ignore = "the child process of a_killed_recorders_log_reads_in_the_python_default_reader"]
fn recorder_child() {
    let Some(path) = std::env::var_os("VINE_LOG_CHILD_PATH") else {
        eprintln!("recorder_child runs only as the child of the killed-log test");
        return;
    };
    let mut r = Recorder::create(Path::new(&path)).unwrap();
    let mut out = std::io::stdout();
    // Bounded: 10 minutes at most, far past the parent's kill.
    for k in 1..=60_000 {
        write_message(&mut r, k);
        writeln!(out, "{k}").unwrap();
        out.flush().unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Defect: the Python `mcap` package's default reader found no message in
/// a killed host's log (no footer at the end, and the open chunk's length
/// a placeholder). Now it reads every message of the finished chunks, and
/// the kill loses at most what came in the last [`FLUSH_EVERY`].
#[test]
fn a_killed_recorders_log_reads_in_the_python_default_reader() {
    let test = "a_killed_recorders_log_reads_in_the_python_default_reader";
    if let Some(why) = python::missing() {
        return python::skip(test, &why);
    }
    let dir = temp_dir("sigkill");
    let log = dir.join("run.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["recorder_child", "--exact", "--ignored", "--nocapture", "--test-threads", "1"])
        .env("VINE_LOG_CHILD_PATH", &log)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    // The harness's own lines come first; count the child's numbers.
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut written = 0u32;
    while written < 350 {
        assert!(Instant::now() < deadline, "the child wrote only {written} messages in 120 s");
        let Some(Ok(line)) = lines.next() else { panic!("the child stopped after {written} messages") };
        if let Ok(k) = line.trim().parse::<u32>() {
            written = k;
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let partial = dir.join("run.mcap.partial");
    assert!(!log.exists(), "a killed log under its final name");
    let file = std::fs::read(&partial).unwrap();
    let whole = messages_in_whole_chunks(&file);
    eprintln!("killed after {written} messages were written; {whole} in the finished chunks");
    let py = python::read(&[&partial]).pop().unwrap();
    let py = py.unwrap_or_else(|e| panic!("the Python reader raised {e}"));
    let got: Vec<_> = py.into_iter().map(|m| (m.topic, m.sequence, m.log_time, m.data)).collect();
    let want: Vec<_> = (1..=whole).map(expected).collect();
    assert_eq!(got, want, "the Python reader: the messages of the finished chunks");
    // At most the last second lost: messages come at least 10 ms apart.
    let per_flush = (FLUSH_EVERY.as_millis() / 10) as u32;
    assert!(whole + per_flush >= written, "{whole} messages read of {written} written");
    assert_eq!(mcap_crate_read(&file), want, "the mcap crate");
    std::fs::remove_dir_all(&dir).ok();
}
