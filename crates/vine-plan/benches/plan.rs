//! Planner: one-lock plans in free space and among ten obstacle segments.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use vine_model::{Pose, RobotParams, Scene};
use vine_plan::{PlanOptions, PlanRequest, clutter_scene, plan};

fn request(x: f64, y: f64, phi_deg: f64) -> PlanRequest {
    PlanRequest {
        target: Pose::new(x, y, phi_deg.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: 1,
    }
}

fn planner(c: &mut Criterion) {
    let robot = RobotParams::ucsb2021();
    let free = Scene::built_in("free").unwrap();
    let clutter = clutter_scene();
    let opts = PlanOptions::default();
    let req = request(0.15, 0.30, 60.0);
    assert!(plan(&robot, &free, &req, &opts).unwrap().reachable);
    assert!(plan(&robot, &clutter, &req, &opts).unwrap().reachable);
    c.bench_function("plan_one_lock_free", |b| b.iter(|| plan(&robot, &free, black_box(&req), &opts).unwrap()));
    c.bench_function("plan_one_lock_clutter10", |b| b.iter(|| plan(&robot, &clutter, black_box(&req), &opts).unwrap()));
    let wall = Scene::built_in("wall_gap").unwrap();
    let behind = request(-0.35, 0.25, -90.0);
    c.bench_function("plan_one_lock_wall_gap", |b| b.iter(|| plan(&robot, &wall, black_box(&behind), &opts).unwrap()));
}

criterion_group!(benches, planner);
criterion_main!(benches);
