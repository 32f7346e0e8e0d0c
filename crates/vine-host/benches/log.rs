//! The telemetry log's write cost and size per second of a run: one
//! second of what `vine run` records (100 telemetry frames, 40 heartbeats,
//! 10 measured shapes of a 0.3 m body, an event), then the chunk finished,
//! as the recorder does once a second.
//!
//! `cargo bench -p vine-host --bench log` prints the time per second of a
//! run and, once, the log's size per second (finished, and killed: the
//! file a killed run leaves).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use vine_host::log::{Recorder, ShapeKind};
use vine_model::{Arc, Pose};
use vine_protocol::{DeviceMsg, DeviceState, Frame, HostMsg, Reel, Telemetry};

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

fn telemetry(seq: u32) -> Frame<DeviceMsg> {
    let reels =
        (0..5).map(|i| Reel { position_m: 0.1 + 0.01 * i as f32 + seq as f32 * 1e-5, rate_m_s: 0.002 }).collect();
    Frame {
        seq,
        msg: DeviceMsg::Telemetry(Telemetry {
            time_us: seq as u64 * 10_000,
            reels,
            main_pressure_pa: 27_950.0 + seq as f32 % 7.0,
            locking_pressure_pa: 0.0,
            state: DeviceState::Running,
            faults: 0,
            last_applied: 3,
            homed: 0b1_1111,
            stats: vine_protocol::Stats::default(),
        }),
    }
}

/// Second `s` of a run.
fn one_second(r: &mut Recorder, s: u64) {
    let start = T0 + s * 1000 * MS;
    let body = [Arc::new(0.4, 0.1), Arc::new(-0.2, 0.2)];
    for i in 0..100u64 {
        let at = start + i * 10 * MS;
        let seq = (s * 100 + i) as u32;
        r.device(at, &telemetry(seq)).unwrap();
        if i % 5 == 0 {
            r.command(at + MS, &Frame { seq, msg: HostMsg::Heartbeat }).unwrap();
            r.command(at + 3 * MS, &Frame { seq: seq + 1, msg: HostMsg::Heartbeat }).unwrap();
        }
        if i % 10 == 0 {
            r.shape(at + 2 * MS, ShapeKind::Measured, Pose::BASE, &body, 0.023).unwrap();
        }
    }
    r.event(start + 999 * MS, "step 1 of 3: grow").unwrap();
    r.flush().unwrap();
}

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-log-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Bytes per second of a 60 s log, finished and killed.
fn sizes(d: &std::path::Path) {
    let seconds = 60;
    let done = d.join("size.mcap");
    let mut r = Recorder::create(&done).unwrap();
    for s in 0..seconds {
        one_second(&mut r, s);
    }
    r.finish().unwrap();
    let finished = std::fs::metadata(&done).unwrap().len();
    let killed = d.join("killed.mcap");
    let mut r = Recorder::create(&killed).unwrap();
    for s in 0..seconds {
        one_second(&mut r, s);
    }
    let partial = r.partial_path().to_path_buf();
    std::mem::forget(r);
    let cut = std::fs::metadata(&partial).unwrap().len();
    eprintln!(
        "log size: {} bytes per second of a run ({finished} bytes for {seconds} s finished, {cut} bytes killed after {seconds} s)",
        finished / seconds
    );
}

fn bench(c: &mut Criterion) {
    let d = dir();
    sizes(&d);
    // A log per sample, removed after it, so the files stay small.
    let path = d.join("bench.mcap");
    c.bench_function("log/one second of a run (151 messages, one chunk)", |b| {
        b.iter_custom(|seconds| {
            let mut r = Recorder::create_with(&path, true).unwrap();
            let start = Instant::now();
            for s in 0..seconds {
                one_second(black_box(&mut r), s);
            }
            let took = start.elapsed();
            r.finish().unwrap();
            took
        })
    });
    let _ = std::fs::remove_dir_all(&d);
}

criterion_group!(benches, bench);
criterion_main!(benches);
