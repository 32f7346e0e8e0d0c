//! Time one workspace case:
//! `cargo run --release --example quick -- SCENE K NL NC [REPS] [dp DP_CELL_MM DP_BIN_DEG]`.
//! SCENE is a built-in name or `clutterN` (the seeded bench scene of N
//! segments); `VINE_H_MM` sets the cell size and `VINE_SELF=off` turns
//! self-collision off.
use std::time::Instant;
use vine_model::{RobotParams, Scene};
use vine_workspace::{Method, Problem, RunOptions, WorkspaceSpec, dp, run};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scene = match args[1].strip_prefix("clutter") {
        Some(n) => vine_model::scene::clutter(n.parse().unwrap(), 1),
        None => Scene::built_in(&args[1]).expect("scene"),
    };
    let locks: u32 = args[2].parse().unwrap();
    let nl: u32 = args[3].parse().unwrap();
    let nc: u32 = args[4].parse().unwrap();
    let reps: usize = args.get(5).map_or(5, |s| s.parse().unwrap());
    let robot = RobotParams::ucsb2021();
    let mut spec = WorkspaceSpec { locks, nl, nc, ..Default::default() };
    if let Ok(h) = std::env::var("VINE_H_MM") {
        spec.cell = h.parse::<f64>().unwrap() * 1e-3;
    }
    spec.self_collision = std::env::var("VINE_SELF").map_or(true, |v| v != "off");
    let use_dp = args.get(6).is_some_and(|s| s == "dp");
    if use_dp {
        spec.method = Method::Propagate;
        spec.dp_cell = Some(args[7].parse::<f64>().unwrap() * 1e-3);
        spec.dp_bin_deg = args[8].parse().unwrap();
    }
    let p = Problem::new(&robot, &scene, &spec).unwrap();
    for parallel in [false, true] {
        let mut best = f64::INFINITY;
        let mut m = None;
        for _ in 0..reps {
            let t = Instant::now();
            let opts = RunOptions { parallel, ..Default::default() };
            let out = if use_dp {
                let r = dp::run(&p, &opts).unwrap();
                if parallel {
                    eprintln!("layers {:?} evaluated {}", r.layer_sizes, r.evaluated);
                }
                r.outcome
            } else {
                run(&p, &opts).unwrap()
            };
            best = best.min(t.elapsed().as_secs_f64());
            m = Some(out.metrics);
        }
        let m = m.unwrap();
        println!(
            "{} k={locks} parallel={parallel}: min {:.4} s, {:.3e} samples/s, kept {} cells {} pose_bins {} dexterous {}",
            args[1],
            best,
            m.samples as f64 / best,
            m.kept,
            m.cells,
            m.pose_bins,
            m.dexterous_cells
        );
    }
}
