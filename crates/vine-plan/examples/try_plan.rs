//! `cargo run --release -p vine-plan --example try_plan -- SCENE X_MM Y_MM PHI_DEG MAX_LOCKS`
use std::time::Instant;
use vine_model::{Pose, RobotParams, Scene};
use vine_plan::{PlanOptions, PlanRequest, plan};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Scene::built_in(&a[1]).unwrap();
    let x: f64 = a[2].parse().unwrap();
    let y: f64 = a[3].parse().unwrap();
    let phi: f64 = a[4].parse().unwrap();
    let k: u32 = a[5].parse().unwrap();
    let robot = RobotParams::ucsb2021();
    let req = PlanRequest {
        target: Pose::new(x * 1e-3, y * 1e-3, phi.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: k,
    };
    let t = Instant::now();
    let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    let dt = t.elapsed();
    println!(
        "{:?} reachable={} locks={} clearance={:?} time={:.1}s search={:?}",
        dt, p.reachable, p.locks, p.clearance_m, p.total_time_s, p.search
    );
    for s in &p.segments {
        println!(
            "  seg L={:.1}mm dA={:.1} dB={:.1} bend={:.1}deg",
            s.material_length_m * 1e3,
            s.tendon_a_m * 1e3,
            s.tendon_b_m * 1e3,
            s.bend_deg
        );
    }
    if let Some(f) = &p.failure {
        println!("  {}", f.message);
    }
    for h in &p.hold {
        println!("  hold {:?}", h);
    }
}
