//! The firmware core on the host with the tests' plant: one control step
//! while moving (2 tendons, the main reel, 2 locking reels, both pressure
//! channels, telemetry every tenth step), one step at rest, and one
//! `SetTargets` through `handle`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::{Duration, Instant};
use vine_protocol::{Frame, HostMsg};

/// A session moving toward far targets with a live host.
fn moving() -> Rigged {
    let mut r = Rigged::new();
    r.session();
    r.send(HostMsg::SetTargets(targets([-0.1, 0.0], 1.0, [0.3, 0.3], 41_000.0, 20_000.0, true)));
    r
}

fn step(c: &mut Criterion) {
    let mut g = c.benchmark_group("firmware");
    g.bench_function("step_running_2t_2l", |b| {
        b.iter_custom(|iters| {
            let mut r = moving();
            let mut total = Duration::ZERO;
            let mut done = 0;
            while done < iters {
                // 50 timed steps (50 ms), then an untimed heartbeat and,
                // every 10 s, a fresh robot so it never settles.
                let n = (iters - done).min(50);
                let start = Instant::now();
                for _ in 0..n {
                    black_box(r.fw.step(&mut r.hw, r.clock.us));
                    r.clock.us += 1000;
                    r.hw.advance(1e-3);
                }
                total += start.elapsed();
                done += n;
                r.send(HostMsg::Heartbeat);
                if r.clock.us > 10_000_000 {
                    r = moving();
                }
            }
            total
        })
    });
    g.bench_function("step_idle", |b| {
        let mut r = Rigged::new();
        b.iter(|| {
            black_box(r.fw.step(&mut r.hw, r.clock.us));
            r.clock.us += 1000;
        })
    });
    g.bench_function("handle_set_targets", |b| {
        let mut r = moving();
        let t = targets([-0.05, 0.0], 0.5, [0.1, 0.1], 30_000.0, 20_000.0, false);
        let mut seq = 100u32;
        b.iter(|| {
            seq += 1;
            black_box(r.fw.handle(Frame { seq, msg: HostMsg::SetTargets(t.clone()) }, r.clock.us))
        })
    });
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
