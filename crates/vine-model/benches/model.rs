//! Model kernels: forward kinematics of one and three segments, the hold check.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vine_model::statics::hold_check;
use vine_model::{Arc, RobotParams, RobotState, Segment, TendonDisplacement, tip_pose};

fn kinematics(c: &mut Criterion) {
    let r = 0.016;
    let one = [Segment::new(0.3, TendonDisplacement::new(0.0, -0.04))];
    let three = [
        Segment::new(0.2, TendonDisplacement::new(0.0, -0.03)),
        Segment::new(0.15, TendonDisplacement::new(-0.05, 0.0)),
        Segment::new(0.1, TendonDisplacement::new(0.0, -0.02)),
    ];
    let mut g = c.benchmark_group("fk");
    g.bench_function("segment_arc_and_end_point", |b| b.iter(|| black_box(black_box(one[0]).arc(r)).end_point()));
    g.bench_function("one_segment_tip", |b| {
        b.iter(|| {
            let arcs: [Arc; 1] = black_box(one).map(|s| s.arc(r));
            tip_pose(&arcs)
        })
    });
    g.bench_function("three_segment_tip", |b| {
        b.iter(|| {
            let arcs: [Arc; 3] = black_box(three).map(|s| s.arc(r));
            tip_pose(&arcs)
        })
    });
    g.finish();
}

fn statics(c: &mut Criterion) {
    let p = RobotParams::ucsb2021();
    let mut s = RobotState::new();
    s.grow(0.1, &p).unwrap();
    s.steer(TendonDisplacement::new(0.0, -0.02), &p).unwrap();
    s.lock(&p).unwrap();
    s.grow(0.1, &p).unwrap();
    s.steer(TendonDisplacement::new(-0.02, 0.0), &p).unwrap();
    s.lock(&p).unwrap();
    s.grow(0.1, &p).unwrap();
    c.bench_function("hold_check_two_locks", |b| {
        b.iter(|| hold_check(black_box(&p), black_box(&s), black_box(28e3), black_box(25e3)))
    });
}

criterion_group!(benches, kinematics, statics);
criterion_main!(benches);
