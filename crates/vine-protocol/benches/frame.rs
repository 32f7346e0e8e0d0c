//! Framing: encode and decode (COBS, CRC-32C, postcard) of the longest
//! frame, a telemetry frame with every reel (9), and of a SetTargets frame.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use heapless::Vec;
use std::hint::black_box;
use vine_protocol::{
    DeviceMsg, DeviceState, Frame, FrameDecoder, HostMsg, MAX_DEVICE_FRAME, MAX_FRAME, MAX_HOST_FRAME, MAX_REELS, Reel,
    Stats, Targets, Telemetry, encode,
};

fn telemetry() -> Frame<DeviceMsg> {
    let reels: Vec<Reel, MAX_REELS> =
        (0..MAX_REELS).map(|i| Reel { position_m: 0.01 * i as f32 - 0.03, rate_m_s: 0.001 * i as f32 }).collect();
    Frame {
        seq: 123_456,
        msg: DeviceMsg::Telemetry(Telemetry {
            time_us: 987_654_321,
            reels,
            main_pressure_pa: 27_950.0,
            locking_pressure_pa: 24_980.0,
            state: DeviceState::Running,
            faults: 0,
            last_applied: 4_321,
            homed: 0b1_1111,
            stats: Stats { step_max_us: 412, step_mean_us: 180, late_steps: 2, bad_frames: 1, dropped_frames: 0 },
        }),
    }
}

fn set_targets() -> Frame<HostMsg> {
    Frame {
        seq: 4_322,
        msg: HostMsg::SetTargets(Targets {
            tendons_m: Vec::from_slice(&[0.0, -0.02]).unwrap(),
            main_reel_m: 0.25,
            locking_reels_m: Vec::from_slice(&[0.1, 0.1]).unwrap(),
            main_pressure_pa: 28_000.0,
            locking_pressure_pa: 25_000.0,
            grow: true,
        }),
    }
}

fn bench_pair<T, const N: usize>(c: &mut Criterion, name: &str, frame: &Frame<T>)
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let mut buf = [0u8; MAX_FRAME];
    let wire = encode(frame, &mut buf).unwrap().to_vec();
    let mut g = c.benchmark_group(format!("frame/{name}"));
    g.throughput(Throughput::Bytes(wire.len() as u64));
    g.bench_function(format!("encode_{}B", wire.len()), |b| {
        let mut out = [0u8; MAX_FRAME];
        b.iter(|| encode(black_box(frame), &mut out).unwrap().len())
    });
    g.bench_function(format!("decode_{}B", wire.len()), |b| {
        let mut decoder = FrameDecoder::<N>::new();
        b.iter(|| {
            let mut it = decoder.push::<T>(black_box(&wire));
            let frame = it.next().unwrap().unwrap();
            black_box(frame.seq)
        })
    });
    g.finish();
}

fn frames(c: &mut Criterion) {
    bench_pair::<DeviceMsg, MAX_DEVICE_FRAME>(c, "telemetry_9_reels", &telemetry());
    bench_pair::<HostMsg, MAX_HOST_FRAME>(c, "set_targets", &set_targets());
}

criterion_group!(benches, frames);
criterion_main!(benches);
