use std::path::PathBuf;

use vine_model::{Arc, Pose};
use vine_protocol::{DeviceMsg, DeviceState, Frame, HostMsg, Reel, Telemetry};

use super::*;

fn telemetry(seq: u32) -> Frame<DeviceMsg> {
    let mut reels = heapless::Vec::new();
    for i in 0..5 {
        reels.push(Reel { position_m: i as f32 * 0.01, rate_m_s: 0.0 }).unwrap();
    }
    Frame {
        seq,
        msg: DeviceMsg::Telemetry(Telemetry {
            time_us: seq as u64 * 10_000,
            reels,
            main_pressure_pa: 28_000.0,
            locking_pressure_pa: 0.0,
            state: DeviceState::Holding,
            faults: 0,
            last_applied: 3,
            homed: 0b1_1111,
            stats: vine_protocol::Stats::default(),
        }),
    }
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-log-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn partial(p: &std::path::Path) -> PathBuf {
    PathBuf::from(format!("{}{PARTIAL_SUFFIX}", p.display()))
}

#[test]
fn a_log_reads_back_every_message_and_its_info() {
    let dir = temp_dir("read");
    let path = dir.join("a.mcap");
    let mut r = Recorder::create(&path).unwrap();
    assert_eq!(r.partial_path(), partial(&path));
    r.command(1, &Frame { seq: 1, msg: HostMsg::Heartbeat }).unwrap();
    for s in 0..10 {
        r.device(10 + s as u64, &telemetry(s)).unwrap();
    }
    r.device(30, &Frame { seq: 11, msg: DeviceMsg::Ack { seq: 1 } }).unwrap();
    r.shape(40, ShapeKind::Measured, Pose::BASE, &[Arc::new(0.5, 0.2)], 0.023).unwrap();
    r.event(50, "done").unwrap();
    // Until it is finished the log is only under its temporary name.
    assert!(!path.exists() && partial(&path).is_file());
    r.finish().unwrap();
    assert!(path.is_file() && !partial(&path).exists());
    let bytes = std::fs::read(&path).unwrap();
    let i = info(&bytes).unwrap();
    assert!(i.complete);
    assert_eq!(i.topics["/vine/telemetry"], 10);
    assert_eq!(i.topics["/vine/command"], 1);
    assert_eq!(i.topics["/vine/device"], 1);
    assert_eq!(i.topics["/vine/shape/measured"], 1);
    assert_eq!(i.span_ns, Some((1, 50)));
    assert_eq!(i.messages, 14);
    let (msgs, complete) = read_log(&bytes).unwrap();
    assert!(complete);
    let t = msgs.iter().find(|m| m.topic == "/vine/telemetry").unwrap();
    assert_eq!(t.json["main_pressure_kpa"], 28.0);
    let shape = msgs.iter().find(|m| m.topic == "/vine/shape/measured").unwrap();
    let pts = shape.json["entities"][0]["lines"][0]["points"].as_array().unwrap();
    // 0.2 m at 200 points per metre: 41 points; the last is the tip.
    assert_eq!(pts.len(), 41);
    let tip = vine_model::tip_pose(&[Arc::new(0.5, 0.2)]);
    assert!((pts[40]["x"].as_f64().unwrap() - tip.x).abs() < 1e-12);
    // The file reader agrees with the in-memory one.
    assert_eq!(info_of(open(&path).unwrap()).unwrap(), i);
    // Every vine record decodes back to what was written.
    let mut reader = open(&path).unwrap();
    let mut telemetry_seen = 0;
    while let Some(m) = reader.next().unwrap() {
        match decode(m.topic, m.data) {
            VineRecord::Telemetry(rec) => {
                let DeviceMsg::Telemetry(t) = telemetry(rec.seq).msg else { unreachable!() };
                // serde_json's parse may differ from the written number by
                // an ulp (it does not round-trip exactly without a feature).
                let want = TelemetryRecord::of(rec.seq, &t);
                let close = |a: &[f64], b: &[f64]| {
                    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * x.abs().max(1.0))
                };
                assert!(close(&rec.reel_position_mm, &want.reel_position_mm), "{rec:?}");
                assert!(close(
                    &[rec.device_time_s, rec.main_pressure_kpa],
                    &[want.device_time_s, want.main_pressure_kpa]
                ));
                assert_eq!((rec.state.as_str(), rec.last_applied, rec.faults), ("Holding", 3, 0));
                telemetry_seen += 1;
            }
            VineRecord::Command { seq, msg } => assert_eq!((seq, msg), (1, HostMsg::Heartbeat)),
            VineRecord::Event(text) => assert_eq!(text, "done"),
            VineRecord::Other => assert!(m.topic.starts_with("/vine/shape") || m.topic == "/vine/device"),
            VineRecord::Bad(topic) => panic!("a bad record on {topic}"),
        }
    }
    assert_eq!(telemetry_seen, 10);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_log_cut_short_reads_up_to_its_last_flushed_chunk() {
    let dir = temp_dir("cut");
    let path = dir.join("b.mcap");
    let mut r = Recorder::create(&path).unwrap();
    for s in 0..5 {
        r.device(s as u64, &telemetry(s)).unwrap();
    }
    r.flush().unwrap();
    for s in 5..8 {
        r.device(s as u64, &telemetry(s)).unwrap();
    }
    // Killed: the writer is dropped without finishing (no summary, and
    // the last chunk never written) and the file never renamed.
    std::mem::forget(r);
    assert!(!path.exists(), "a killed log appeared under its name");
    let i = info_of(open(&partial(&path)).unwrap()).unwrap();
    assert!(!i.complete);
    assert_eq!(i.topics["/vine/telemetry"], 5);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_killed_before_its_first_message_leaves_a_readable_empty_log() {
    let dir = temp_dir("early");
    let path = dir.join("c.mcap");
    let r = Recorder::create(&path).unwrap();
    std::mem::forget(r);
    let i = info_of(open(&partial(&path)).unwrap()).unwrap();
    assert!(!i.complete && i.messages == 0 && i.cut.is_none(), "{i:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Defect 1: an existing file was truncated by `File::create`.
#[test]
fn an_existing_file_is_never_truncated() {
    let dir = temp_dir("exists");
    let path = dir.join("run.mcap");
    std::fs::write(&path, "the plan").unwrap();
    let e = Recorder::create(&path).err().unwrap().to_string();
    assert!(e.contains("run.mcap exists") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"the plan");
    assert!(!partial(&path).exists());
    // A leftover temporary log (a killed run's) is refused too.
    std::fs::remove_file(&path).unwrap();
    std::fs::write(partial(&path), "a killed run's log").unwrap();
    let e = Recorder::create(&path).err().unwrap().to_string();
    assert!(e.contains("run.mcap.partial exists") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(partial(&path)).unwrap(), b"a killed run's log");
    // Allowed to replace: the old file stays whole until the new one is
    // finished.
    std::fs::remove_file(partial(&path)).unwrap();
    std::fs::write(&path, "the old log").unwrap();
    let mut r = Recorder::create_with(&path, true).unwrap();
    r.event(1, "new").unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"the old log");
    r.finish().unwrap();
    let (msgs, complete) = read_log(&std::fs::read(&path).unwrap()).unwrap();
    assert!(complete && msgs.len() == 1 && msgs[0].json["text"] == "new");
    assert!(!partial(&path).exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn links_folders_and_devices_are_never_written_even_when_replacing() {
    let dir = temp_dir("kinds");
    // A folder.
    std::fs::create_dir_all(dir.join("folder.mcap")).unwrap();
    for overwrite in [false, true] {
        let e = Recorder::create_with(&dir.join("folder.mcap"), overwrite).err().unwrap().to_string();
        assert!(e.contains("is a directory"), "{e}");
    }
    #[cfg(unix)]
    {
        // A link to a file outside, and a device.
        std::fs::write(dir.join("outside"), "precious").unwrap();
        std::os::unix::fs::symlink(dir.join("outside"), dir.join("link.mcap")).unwrap();
        for overwrite in [false, true] {
            let e = Recorder::create_with(&dir.join("link.mcap"), overwrite).err().unwrap().to_string();
            assert!(e.contains("symbolic link"), "{e}");
            let e = Recorder::create_with(std::path::Path::new("/dev/null"), overwrite).err().unwrap().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        // A link where the temporary log goes.
        std::os::unix::fs::symlink(dir.join("outside"), dir.join("x.mcap.partial")).unwrap();
        let e = Recorder::create_with(&dir.join("x.mcap"), true).err().unwrap().to_string();
        assert!(e.contains("x.mcap.partial exists and is not a regular file"), "{e}");
        assert_eq!(std::fs::read(dir.join("outside")).unwrap(), b"precious");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_file_taken_meanwhile_is_not_replaced_and_the_log_is_kept() {
    let dir = temp_dir("race");
    let path = dir.join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    r.event(1, "mine").unwrap();
    std::fs::write(&path, "someone else's").unwrap();
    let e = r.finish().err().unwrap().to_string();
    assert!(e.contains("appeared") && e.contains("kept as") && e.contains("run.mcap.partial"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"someone else's");
    let (msgs, complete) = read_log(&std::fs::read(partial(&path)).unwrap()).unwrap();
    assert!(complete && msgs.len() == 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_dropped_recorder_finishes_its_log() {
    let dir = temp_dir("drop");
    let path = dir.join("d.mcap");
    {
        let mut r = Recorder::create(&path).unwrap();
        r.event(1, "then an error").unwrap();
    }
    let (msgs, complete) = read_log(&std::fs::read(&path).unwrap()).unwrap();
    assert!(complete && msgs.len() == 1);
    assert!(!partial(&path).exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_replay_clock_shortens_gaps_and_ignores_steps_back() {
    let mut c = replay::ReplayClock::default();
    let s = 1_000_000_000u64;
    assert_eq!(c.at(5 * s), 0);
    assert_eq!(c.at(5 * s + 10), 10);
    // A step back: no time.
    assert_eq!(c.at(4 * s), 10);
    // Three seconds: one.
    assert_eq!(c.at(7 * s), 10 + s);
    assert_eq!(c.at(u64::MAX), 10 + 2 * s);
    assert_eq!(c.gaps, 2);
    assert_eq!(c.removed_ns, (2 * s) as u128 + (u64::MAX - 7 * s - s) as u128);
}

#[test]
fn bad_records_read_as_one_phrase() {
    let mut b = BadRecords::default();
    assert_eq!(b.to_string(), "no records");
    b.telemetry = 1;
    assert_eq!(b.to_string(), "1 telemetry record");
    b.commands = 2;
    b.events = 1;
    assert_eq!(b.to_string(), "1 telemetry record, 2 commands and 1 event");
    assert_eq!(b.total(), 4);
}

#[test]
fn vine_records_decode_only_when_sound() {
    assert!(matches!(decode(COMMAND_TOPIC, br#"{"seq":1,"msg":"Heartbeat"}"#), VineRecord::Command { seq: 1, .. }));
    // A delta beyond f32 reads as an infinity: bad.
    let jog = br#"{"seq":1,"msg":{"Jog":{"actuator":"Main","delta":1e300}}}"#;
    assert_eq!(decode(COMMAND_TOPIC, jog), VineRecord::Bad(COMMAND_TOPIC));
    assert_eq!(decode(COMMAND_TOPIC, br#"{"seq":4294967296,"msg":"Stop"}"#), VineRecord::Bad(COMMAND_TOPIC));
    let t = |reels: &str, state: &str| {
        format!(
            r#"{{"seq":1,"device_time_s":0,"state":"{state}","faults":0,"last_applied":0,"reel_position_mm":{reels},"reel_rate_mm_s":[],"main_pressure_kpa":1,"locking_pressure_kpa":0}}"#
        )
    };
    assert!(matches!(decode(TELEMETRY_TOPIC, t("[1,2]", "Idle").as_bytes()), VineRecord::Telemetry(_)));
    for bad in [
        t("[null]", "Idle"),
        t(r#"["x"]"#, "Idle"),
        t("[1e400]", "Idle"),
        t("[1,2]", "Exploded"),
        t(&format!("[{}]", ["0"; 10].join(",")), "Idle"),
    ] {
        assert_eq!(decode(TELEMETRY_TOPIC, bad.as_bytes()), VineRecord::Bad(TELEMETRY_TOPIC), "{bad}");
    }
    assert_eq!(decode(EVENT_TOPIC, br#"{"text":"ok"}"#), VineRecord::Event("ok".into()));
    assert_eq!(decode(EVENT_TOPIC, br#"{"text":1}"#), VineRecord::Bad(EVENT_TOPIC));
    let long = format!(r#"{{"text":"{}"}}"#, "x".repeat(DECODE_LIMIT));
    assert_eq!(decode(EVENT_TOPIC, long.as_bytes()), VineRecord::Bad(EVENT_TOPIC));
    assert_eq!(decode("/vine/shape/measured", b"not json"), VineRecord::Other);
}

#[test]
fn the_chunk_crc_is_ieee_crc32() {
    // The standard check value, and every length's tail handling against a
    // bitwise computation.
    assert_eq!(reader::crc32(b"123456789"), 0xCBF4_3926);
    let bitwise = |data: &[u8]| {
        let mut c = !0u32;
        for &b in data {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    };
    let data: Vec<u8> = (0..40u32).map(|i| (i * 37 + 11) as u8).collect();
    for n in 0..data.len() {
        assert_eq!(reader::crc32(&data[..n]), bitwise(&data[..n]), "length {n}");
    }
}

// ---------------------------------------------------------------------------
// A log whose writer stops at any moment reads in the default readers.

#[path = "../../tests/py/python.rs"]
mod python;

use std::cell::RefCell;
use std::io;
use std::rc::Rc;

use super::tail::{self, PAGE, Storage, TAIL_LEN};
use super::writer::Stream;

/// One write the log made to its file.
#[derive(Clone, Debug)]
enum Op {
    Write(u64, Vec<u8>),
    SetLen(u64),
}

/// A file that records its writes (failing the write numbered `fail_at`,
/// as a full disk would).
#[derive(Default)]
struct Ops {
    ops: Rc<RefCell<Vec<Op>>>,
    writes: usize,
    fail_at: Option<usize>,
}

impl Storage for Ops {
    fn write_at(&mut self, at: u64, data: &[u8]) -> io::Result<()> {
        self.writes += 1;
        if self.fail_at == Some(self.writes) {
            return Err(io::Error::other("no space left"));
        }
        self.ops.borrow_mut().push(Op::Write(at, data.to_vec()));
        Ok(())
    }

    fn set_len(&mut self, len: u64) -> io::Result<()> {
        self.ops.borrow_mut().push(Op::SetLen(len));
        Ok(())
    }
}

/// `file` after `op`, of which only the first `cut` bytes landed.
fn apply(file: &mut Vec<u8>, op: &Op, cut: usize) {
    match op {
        Op::Write(at, data) => {
            let (at, data) = (*at as usize, &data[..cut]);
            if file.len() < at + data.len() {
                file.resize(at + data.len(), 0);
            }
            file[at..at + data.len()].copy_from_slice(data);
        }
        Op::SetLen(len) => file.resize(*len as usize, 0),
    }
}

/// `op` whole.
fn apply_all(file: &mut Vec<u8>, op: &Op) {
    apply(file, op, if let Op::Write(_, d) = op { d.len() } else { 0 });
}

/// Message `k`'s content in the test logs.
fn content(k: u32) -> String {
    if k.is_multiple_of(5) {
        format!(r#"{{"msg":"Heartbeat","seq":{k}}}"#)
    } else {
        format!(r#"{{"seq":{k},"pad":"{}"}}"#, "x".repeat(k as usize * 37 % 160))
    }
}

/// Message `k` of the test logs (telemetry, or every fifth a command).
fn message(stream: &mut Stream<Ops>, k: u32) {
    let c = stream.channels;
    let channel = if k.is_multiple_of(5) { c.command } else { c.telemetry };
    stream.message(channel, 1_000 + k as u64, content(k).as_bytes()).unwrap();
}

/// The writes a log made, and after each how many messages a reader must
/// find.
struct Run {
    ops: Vec<Op>,
    visible: Vec<u32>,
}

/// A log of `chunks` chunks of varied sizes (their records ending at every
/// kind of place in a page) and then a message never flushed, finished if
/// `finish`, its storage failing at write `fail_at`.
fn stream_log(chunks: u32, finish: bool, fail_at: Option<usize>) -> Run {
    let ops = Rc::new(RefCell::new(Vec::new()));
    let storage = Ops { ops: ops.clone(), writes: 0, fail_at };
    let mut visible: Vec<u32> = Vec::new();
    // Until the write that shows them, the messages of the last append.
    let upto = |visible: &mut Vec<u32>, shown: u32| {
        let n = ops.borrow().len();
        let before = visible.last().copied().unwrap_or(0);
        visible.resize(n, before);
        if let Some(last) = visible.last_mut() {
            *last = shown;
        }
    };
    let Ok(mut stream) = Stream::start(storage) else {
        let ops = ops.borrow().clone();
        return Run { visible: vec![0; ops.len()], ops };
    };
    upto(&mut visible, 0);
    let mut k = 0;
    let mut done = 0;
    for c in 0..chunks {
        for _ in 0..=(c * 7 % 5) {
            k += 1;
            message(&mut stream, k);
        }
        if stream.flush().is_err() {
            upto(&mut visible, done);
            let ops = ops.borrow().clone();
            return Run { ops, visible };
        }
        done = k;
        upto(&mut visible, done);
    }
    k += 1;
    message(&mut stream, k);
    if finish {
        let finished = stream.finish().is_ok();
        upto(&mut visible, done);
        if finished {
            // The last write shows every message; the cut after it keeps them.
            let n = visible.len();
            visible[n - 2] = k;
            visible[n - 1] = k;
        }
    }
    let ops = ops.borrow().clone();
    Run { ops, visible }
}

/// Messages as the tests compare them: sequence, log time, content.
type Messages = Vec<(u32, u64, String)>;

/// What a reader must find: messages 1 to `n`, as [`message`] wrote them.
fn expected(n: u32) -> Messages {
    (1..=n).map(|k| (k, 1_000 + k as u64, content(k))).collect()
}

/// The messages of `file` by vine's reader (and whether it is complete).
fn vine_read(file: &[u8]) -> Result<(Messages, bool), String> {
    let mut r = LogReader::new(std::io::Cursor::new(file), "t.mcap").map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    while let Some(m) = r.next().map_err(|e| e.to_string())? {
        out.push((m.sequence, m.log_time, String::from_utf8_lossy(m.data).into_owned()));
    }
    if r.cut().is_some() {
        return Err(format!("cut: {:?}", r.cut()));
    }
    Ok((out, r.complete()))
}

/// The messages of `file` by the `mcap` crate's default reader, which
/// must end without an error.
fn mcap_read(file: &[u8]) -> Result<Messages, String> {
    mcap::MessageStream::new(file)
        .map_err(|e| e.to_string())?
        .map(|m| {
            m.map(|m| (m.sequence, m.log_time, String::from_utf8_lossy(&m.data).into_owned()))
                .map_err(|e| e.to_string())
        })
        .collect()
}

/// Every file a writer could leave: killed after any write, or during
/// one, where a write lands cut at a page boundary (how Linux stops a
/// write when its process is killed) or, for the records inside the
/// padding, anywhere (every byte near their ends, every 13th between).
fn every_state(ops: &[Op], visible: &[u32], mut check: impl FnMut(&[u8], u32, &str)) {
    let mut file = Vec::new();
    for (i, op) in ops.iter().enumerate() {
        let before = if i == 0 { None } else { Some(visible[i - 1]) };
        if let Op::Write(at, data) = op {
            let small = data.len() <= TAIL_LEN;
            if small {
                assert_eq!(
                    at / PAGE,
                    (at + data.len() as u64 - 1) / PAGE,
                    "write {i} ({} bytes at {at}) crosses a page",
                    data.len()
                );
            }
            let cuts: Vec<usize> = if small || i == 0 {
                (1..data.len()).filter(|c| (at + *c as u64).is_multiple_of(PAGE)).collect()
            } else {
                let n = data.len();
                (1..n)
                    .filter(|&c| c < 40 || c + 40 > n || c.is_multiple_of(13) || (at + c as u64).is_multiple_of(PAGE))
                    .collect()
            };
            for cut in cuts {
                let mut torn = file.clone();
                apply(&mut torn, op, cut);
                if let Some(n) = before {
                    check(&torn, n, &format!("write {i} cut after {cut} of {} bytes", data.len()));
                }
            }
        }
        apply_all(&mut file, op);
        check(&file, visible[i], &format!("after write {i}"));
    }
}

#[test]
fn a_log_stopped_at_any_write_reads_its_finished_chunks_in_vine_and_the_mcap_crate() {
    for finish in [false, true] {
        let Run { ops, visible } = stream_log(80, finish, None);
        assert!(ops.len() > 300, "{} writes", ops.len());
        // Some chunks needed padding to keep the next tail inside a page
        // (it then starts a page).
        let padded = ops
            .iter()
            .filter(|o| matches!(o, Op::Write(at, d) if d.len() == TAIL_LEN && at.is_multiple_of(PAGE)))
            .count();
        assert!(padded >= 2, "{padded} tails moved to a page's start");
        let last = ops.len() - 1;
        let mut states = 0;
        every_state(&ops, &visible, |file, n, when| {
            states += 1;
            let want = expected(n);
            let (got, complete) = vine_read(file).unwrap_or_else(|e| panic!("{when}: vine: {e}"));
            assert_eq!(got, want, "{when}: vine's reader");
            assert_eq!(complete, finish && when == format!("after write {last}"), "{when}");
            let got = mcap_read(file).unwrap_or_else(|e| panic!("{when}: the mcap crate: {e}"));
            assert_eq!(got, want, "{when}: the mcap crate's default reader");
        });
        assert!(states > 5_000, "{states} states");
    }
}

#[test]
fn a_log_stopped_at_any_write_reads_its_finished_chunks_in_python() {
    if let Some(why) = python::missing() {
        return python::skip("a_log_stopped_at_any_write_reads_its_finished_chunks_in_python", &why);
    }
    let dir = temp_dir("py-states");
    let Run { ops, visible } = stream_log(12, true, None);
    // Every write complete, and each bulk write cut in its middle.
    let mut files = Vec::new();
    let mut file = Vec::new();
    for (i, op) in ops.iter().enumerate() {
        if let Op::Write(_, data) = op
            && i > 0
            && data.len() > TAIL_LEN
        {
            let mut torn = file.clone();
            apply(&mut torn, op, data.len() / 2);
            files.push((torn, visible[i - 1]));
        }
        apply_all(&mut file, op);
        files.push((file.clone(), visible[i]));
    }
    let paths: Vec<PathBuf> = (0..files.len()).map(|i| dir.join(format!("{i}.mcap"))).collect();
    for ((bytes, _), p) in files.iter().zip(&paths) {
        std::fs::write(p, bytes).unwrap();
    }
    let refs: Vec<&std::path::Path> = paths.iter().map(|p| p.as_path()).collect();
    for (((_, n), p), read) in files.iter().zip(&paths).zip(python::read(&refs)) {
        let got = read.unwrap_or_else(|e| panic!("{}: the Python reader raised {e}", p.display()));
        let got: Vec<_> = got.into_iter().map(|m| (m.sequence, m.log_time, m.data)).collect();
        assert_eq!(got, expected(*n), "{}", p.display());
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A full disk at any write leaves what was finished before it readable.
#[test]
fn a_failed_write_leaves_the_finished_chunks_readable() {
    let all = stream_log(8, true, None);
    let writes = all.ops.iter().filter(|o| matches!(o, Op::Write(..))).count();
    for fail_at in 2..=writes {
        let Run { ops, visible } = stream_log(8, true, Some(fail_at));
        let mut file = Vec::new();
        for op in &ops {
            apply_all(&mut file, op);
        }
        let want = expected(*visible.last().unwrap());
        let (got, _) = vine_read(&file).unwrap_or_else(|e| panic!("failing write {fail_at}: {e}"));
        assert_eq!(got, want, "failing write {fail_at}");
        assert_eq!(mcap_read(&file).unwrap(), want, "failing write {fail_at}");
    }
}

#[test]
fn the_tail_is_a_footer_and_padding_keeps_it_inside_a_page() {
    let t = tail::TAIL;
    assert_eq!(&t[TAIL_LEN - 8..], mcap::MAGIC);
    assert_eq!(t[TAIL_LEN - 37], 0x02, "a footer before the magic");
    for end in (0..3 * PAGE).step_by(7) {
        for len in [0usize, 1, 60, TAIL_LEN, 100, 5000] {
            let p = tail::padding(end, len);
            assert!(p == 0 || p >= 9, "a padding record is at least its header");
            assert!(len + p >= TAIL_LEN && tail::fits(end + (len + p) as u64), "end {end} len {len} pad {p}");
            assert!(p < 9 + 2 * TAIL_LEN, "end {end} len {len} pad {p}");
        }
    }
}
