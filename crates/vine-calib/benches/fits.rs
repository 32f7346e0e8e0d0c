//! The calibration fits on the synthetic example data (`vine data synth
//! KIND --seed 1`), beside reading the same CSV text (the baseline every fit
//! pays anyway). `vine bench fit` prints the same comparison.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vine_calib::data::{Kind, parse};
use vine_calib::{friction, growth, shape, synth, wrinkle};
use vine_model::{Point2, RobotParams};

fn fits(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let w = synth::wrinkle(&robot, 1).csv();
    let f = synth::friction(&robot, 1).csv();
    let g = synth::growth(&robot, 1).csv();
    let s = synth::shape(1).csv();
    let mut group = c.benchmark_group("calib");
    group.bench_function("read wrinkle csv (baseline)", |b| {
        b.iter(|| parse(black_box(&w), "w.csv", Kind::Wrinkle).unwrap())
    });
    let wt = wrinkle::points(&parse(&w, "w.csv", Kind::Wrinkle).unwrap());
    group.bench_function("wrinkle K", |b| b.iter(|| wrinkle::fit(black_box(&wt), 0.016, false).unwrap()));
    group.bench_function("wrinkle K and r", |b| b.iter(|| wrinkle::fit(black_box(&wt), 0.016, true).unwrap()));
    let ft = friction::points(&parse(&f, "f.csv", Kind::Friction).unwrap());
    group.bench_function("friction mu, C, beta (two forms)", |b| {
        b.iter(|| friction::fit(black_box(&ft), 0.011).unwrap())
    });
    let gt = growth::points(&parse(&g, "g.csv", Kind::Growth).unwrap());
    group.bench_function("growth P_g and G", |b| b.iter(|| growth::fit(black_box(&gt)).unwrap()));
    let st = parse(&s, "s.csv", Kind::Shape).unwrap();
    let markers: Vec<Point2> = st.rows.iter().map(|r| Point2 { x: r.values[1], y: r.values[2] }).collect();
    // 100 000 rows: the example's rows repeated (the fits stream their
    // rows; these show what a large file costs beyond reading it).
    let many = |text: &str, kind: Kind| {
        let t = parse(text, "x.csv", kind).unwrap();
        let reps = 100_000 / t.rows.len() + 1;
        let mut rows = t.rows.repeat(reps);
        rows.truncate(100_000);
        rows
    };
    let w_many: Vec<wrinkle::Point> = many(&w, Kind::Wrinkle)
        .iter()
        .map(|r| wrinkle::Point { pressure: r.values[0], angle: r.values[1], tension: r.values[2] })
        .collect();
    let f_many: Vec<friction::Point> = many(&f, Kind::Friction)
        .iter()
        .map(|r| friction::Point { pressure: r.values[0], curvature: r.values[1], force_per_length: r.values[2] })
        .collect();
    group.sample_size(10);
    group.bench_function("wrinkle K, 100 000 rows", |b| {
        b.iter(|| wrinkle::fit(black_box(&w_many), 0.016, false).unwrap())
    });
    group.bench_function("friction, 100 000 rows", |b| b.iter(|| friction::fit(black_box(&f_many), 0.011).unwrap()));
    group.bench_function("shape, 2 segments", |b| {
        b.iter(|| shape::fit_shape(black_box(&markers), shape::Segments::Count(2)).unwrap())
    });
    group.bench_function("shape, auto 1 to 4", |b| {
        b.iter(|| shape::fit_shape(black_box(&markers), shape::Segments::Auto { max: 4 }).unwrap())
    });
    group.finish();
}

criterion_group!(benches, fits);
criterion_main!(benches);
