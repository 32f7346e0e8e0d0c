//! Scene polygon validation: a 200 000-vertex circle read by `parse_scene`
//! (TOML, units, repeats, self-intersection), beside the TOML parse alone.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

/// A scene whose one obstacle is a regular `n`-gon of radius 1 m, closed.
fn circle_scene(n: usize) -> String {
    let mut s = String::from("[[obstacle]]\nkind = \"polygon\"\npoints = [\n");
    for k in 0..=n {
        let t = core::f64::consts::TAU * (k % n) as f64 / n as f64;
        s.push_str(&format!("[\"{} mm\", \"{} mm\"],\n", 1000.0 * t.cos(), 1000.0 * t.sin()));
    }
    s.push_str("]\n");
    s
}

fn polygon(c: &mut Criterion) {
    let text = circle_scene(200_000);
    let mut g = c.benchmark_group("polygon");
    g.sample_size(10);
    g.bench_function("parse_scene_circle_200k", |b| {
        b.iter(|| vine_config::parse_scene(black_box(&text), "circle.toml").expect("a simple polygon"))
    });
    g.bench_function("toml_only_circle_200k", |b| b.iter(|| black_box(&text).parse::<toml::Table>().expect("TOML")));
    g.finish();
}

criterion_group!(benches, polygon);
criterion_main!(benches);
