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
