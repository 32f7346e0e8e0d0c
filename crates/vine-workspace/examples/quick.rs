//! Time one workspace case: `cargo run --release --example quick -- SCENE K NL NC [REPS]`.
use std::time::Instant;
use vine_model::{RobotParams, Scene};
use vine_workspace::{Problem, RunOptions, WorkspaceSpec, run};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = Scene::built_in(&args[1]).expect("scene");
    let locks: u32 = args[2].parse().unwrap();
    let nl: u32 = args[3].parse().unwrap();
    let nc: u32 = args[4].parse().unwrap();
    let reps: usize = args.get(5).map_or(5, |s| s.parse().unwrap());
    let robot = RobotParams::ucsb2021();
    let spec = WorkspaceSpec { locks, nl, nc, ..Default::default() };
    let p = Problem::new(&robot, &scene, &spec).unwrap();
    for parallel in [false, true] {
        let mut best = f64::INFINITY;
        let mut m = None;
        for _ in 0..reps {
            let t = Instant::now();
            let out = run(&p, &RunOptions { parallel, ..Default::default() }).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            m = Some(out.metrics);
        }
        let m = m.unwrap();
        println!(
            "{} k={locks} parallel={parallel}: min {:.4} s, {:.3e} samples/s, kept {} cells {} pose_bins {}",
            args[1],
            best,
            m.samples as f64 / best,
            m.kept,
            m.cells,
            m.pose_bins
        );
    }
}
