//! Workspace kernels: the enumeration on the grids (and smaller
//! ones), one arc screening, the binning kernel, a propagation.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vine_model::collision::ArcScreen;
use vine_model::{Pose, RobotParams, Scene, scene};
use vine_workspace::kernel::{Isa, KernelBins, KernelPose, tip_indices};
use vine_workspace::poseset::CellWindow;
use vine_workspace::{Method, Problem, RunOptions, WorkspaceSpec, dp, run};

fn enumerate(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let mut g = c.benchmark_group("enumerate");
    g.sample_size(10);
    for (scene, locks, nl, nc) in [
        ("free", 0, 600, 401),
        ("free", 1, 120, 81),
        ("wall_gap", 1, 120, 81),
        ("overhead", 1, 120, 81),
        ("free", 1, 60, 41),
    ] {
        let s = Scene::built_in(scene).unwrap();
        let spec = WorkspaceSpec { locks, nl, nc, ..Default::default() };
        let p = Problem::new(&robot, &s, &spec).unwrap();
        for parallel in [true, false] {
            let name = format!("{scene}_k{locks}_nl{nl}_nc{nc}_{}", if parallel { "parallel" } else { "serial" });
            g.bench_function(name, |b| b.iter(|| run(&p, &RunOptions { parallel, ..Default::default() }).unwrap()));
        }
    }
    g.finish();
}

/// The self-collision rule's cost: the one-lock free workspace of the
/// issue with the rule on and off.
fn self_collision(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let s = Scene::built_in("free").unwrap();
    let mut g = c.benchmark_group("self_collision");
    g.sample_size(10);
    for on in [true, false] {
        let spec = WorkspaceSpec { locks: 1, nl: 120, nc: 81, self_collision: on, ..Default::default() };
        let p = Problem::new(&robot, &s, &spec).unwrap();
        let name = format!("free_k1_nl120_nc81_{}", if on { "on" } else { "off" });
        g.bench_function(name, |b| b.iter(|| run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap()));
    }
    g.finish();
}

/// Clutter: the seeded bench scenes of short segments against free space,
/// one lock (the obstacle index is used from 8 obstacles on).
fn clutter(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let mut g = c.benchmark_group("clutter");
    g.sample_size(10);
    let spec = WorkspaceSpec { locks: 1, nl: 60, nc: 41, ..Default::default() };
    let scenes =
        [Scene::built_in("free").unwrap(), scene::clutter(10, 1), scene::clutter(160, 1), scene::clutter(1000, 1)];
    for s in &scenes {
        let p = Problem::new(&robot, s, &spec).unwrap();
        let name = format!("{}_k1_nl60_nc41", s.name);
        g.bench_function(name, |b| b.iter(|| run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap()));
    }
    g.finish();
}

fn pieces(c: &mut Criterion) {
    let scene = Scene::built_in("wall_gap").unwrap();
    let mut screen = ArcScreen::default();
    let mut scratch = Vec::new();
    c.bench_function("arc_screen_reset_wall_gap", |b| {
        b.iter(|| {
            screen.reset(
                &scene,
                black_box(Pose::new(-0.05, 0.1, -0.6)),
                black_box(-4.0),
                0.45,
                0.0225,
                0.005,
                &mut scratch,
            );
            screen.blocked_from()
        })
    });
    let window = CellWindow { ix0: -122, iy0: -122, nx: 245, ny: 245 };
    let k = KernelBins::new(0.005, 5.0, 72, window).expect("bench bins are in range");
    let n = 128;
    let px: Vec<f64> = (0..n).map(|j| 0.001 * j as f64).collect();
    let py: Vec<f64> = (0..n).map(|j| 0.004 * j as f64).collect();
    let th: Vec<f64> = (0..n).map(|j| 0.01 * j as f64).collect();
    let at =
        KernelPose { start: Pose::new(0.02, 0.05, 0.4), s: 0.4f64.sin(), c: 0.4f64.cos(), base: None, region: None };
    let mut out = vec![0i64; n];
    let isa = Isa::detect();
    c.bench_function("tip_indices_128", |b| {
        b.iter(|| {
            tip_indices(isa, &k, black_box(&at), &px, &py, &th, &mut out);
            out[7]
        })
    });
}

fn propagate(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let s = Scene::built_in("free").unwrap();
    let spec = WorkspaceSpec { locks: 2, nl: 40, nc: 21, method: Method::Propagate, ..Default::default() };
    let p = Problem::new(&robot, &s, &spec).unwrap();
    let mut g = c.benchmark_group("propagate");
    g.sample_size(10);
    g.bench_function("free_k2_nl40_nc21", |b| {
        b.iter(|| dp::run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap())
    });
    g.finish();
}

criterion_group!(benches, enumerate, self_collision, clutter, pieces, propagate);
criterion_main!(benches);
