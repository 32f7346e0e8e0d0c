//! Pose-set propagation: an inner approximation of the enumeration,
//! deterministic, with real collision-free configurations behind it.

use vine_model::{RobotParams, Scene};
use vine_workspace::{Method, Problem, RunOptions, WorkspaceSpec, dp, run};

fn spec(locks: u32, nl: u32, nc: u32) -> WorkspaceSpec {
    WorkspaceSpec { locks, nl, nc, method: Method::Propagate, ..Default::default() }
}

#[test]
fn propagation_is_a_subset_of_enumeration() {
    let robot = RobotParams::ucsb2021();
    for name in Scene::BUILT_IN {
        let scene = Scene::built_in(name).unwrap();
        for (locks, nl, nc) in [(1, 20, 9), (2, 10, 7)] {
            let s = spec(locks, nl, nc);
            let p = Problem::new(&robot, &scene, &s).unwrap();
            let opts = RunOptions { parallel: true, ..Default::default() };
            let approx = dp::run(&p, &opts).unwrap().outcome;
            let exact = run(&p, &opts).unwrap();
            for (x, y, b) in approx.poses.iter() {
                assert!(exact.poses.contains(x, y, b), "{name} k={locks}: ({x},{y},{b}) not in the enumeration");
            }
            assert!(approx.metrics.pose_bins <= exact.metrics.pose_bins);
            // Close to it: within 10 % of the pose bins on these coarse grids.
            assert!(
                approx.metrics.pose_bins as f64 >= 0.9 * exact.metrics.pose_bins as f64,
                "{name} k={locks}: {} vs {}",
                approx.metrics.pose_bins,
                exact.metrics.pose_bins
            );
        }
    }
}

#[test]
fn propagation_serial_and_parallel_agree() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("wall_gap").unwrap();
    let s = spec(2, 16, 9);
    let p = Problem::new(&robot, &scene, &s).unwrap();
    let a = dp::run(&p, &RunOptions { parallel: false, ..Default::default() }).unwrap();
    let b = dp::run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap();
    assert_eq!(a.outcome.metrics, b.outcome.metrics);
    assert_eq!(a.outcome.poses, b.outcome.poses);
    assert_eq!(a.layer_sizes, b.layer_sizes);
}

#[test]
fn more_locks_never_lose_poses() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("overhead").unwrap();
    let opts = RunOptions { parallel: true, ..Default::default() };
    let mut prev: Option<vine_workspace::PoseSet> = None;
    for locks in 0..=3 {
        let s = spec(locks, 16, 9);
        let p = Problem::new(&robot, &scene, &s).unwrap();
        let out = dp::run(&p, &opts).unwrap().outcome;
        if let Some(prev) = &prev {
            for (x, y, b) in prev.iter() {
                assert!(out.poses.contains(x, y, b), "k={locks} lost ({x},{y},{b})");
            }
        }
        prev = Some(out.poses);
    }
}

#[test]
fn representative_is_a_real_clear_body() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("overhead").unwrap();
    let s = spec(2, 20, 9);
    let p = Problem::new(&robot, &scene, &s).unwrap();
    let out = dp::run(&p, &RunOptions { parallel: true, representative: true, ..Default::default() }).unwrap();
    let r = out.outcome.representative.expect("something is reachable");
    assert_eq!(r.arcs.len(), 3);
    assert!(scene.chain_clear(&r.arcs, robot.half_width(), s.spacing));
    let tip = vine_model::tip_pose(&r.arcs);
    assert!((tip.x - r.tip.x).abs() < 1e-12 && (tip.y - r.tip.y).abs() < 1e-12);
    assert!(scene.region.contains(tip.position()));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]
    /// Every engine counts what it keeps among what it counts as samples:
    /// `kept <= samples`, whatever the grid, lock count or scene (the
    /// propagation once reported 5350 kept of 5050).
    #[test]
    fn kept_never_exceeds_samples(locks in 0u32..4, nl in 1u32..24, nc in 1u32..8, scene in 0usize..Scene::BUILT_IN.len()) {
        let robot = RobotParams::ucsb2021();
        let scene = Scene::built_in(Scene::BUILT_IN[scene]).unwrap();
        let nc = 2 * nc + 1;
        for method in [Method::Enumerate, Method::Propagate] {
            if method == Method::Enumerate && locks > 2 {
                continue;
            }
            let s = WorkspaceSpec { locks, nl, nc, method, ..Default::default() };
            let p = Problem::new(&robot, &scene, &s).unwrap();
            let opts = RunOptions { parallel: false, ..Default::default() };
            let m = if method == Method::Propagate && locks > 0 { dp::run(&p, &opts).unwrap().outcome.metrics } else { run(&p, &opts).unwrap().metrics };
            proptest::prop_assert!(m.kept <= m.samples, "{method:?} k={locks} nl={nl} nc={nc}: kept {} of {}", m.kept, m.samples);
            proptest::prop_assert!(m.cells <= m.kept);
        }
    }
}

#[test]
fn propagation_memory_does_not_grow_with_threads() {
    // One pose map for every thread: only the per-thread pose bitsets and
    // scratch scale with threads, and the map is far larger than those.
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    let s = spec(2, 40, 21);
    let p = Problem::new(&robot, &scene, &s).unwrap();
    let (one, eight) = (p.memory(1), p.memory(8));
    assert!(one.propagation);
    assert_eq!(eight.total() - one.total(), 7 * one.per_thread);
    assert_eq!(eight.layers, one.layers);
    assert!(one.per_thread < one.layers / 8, "{one:?}");
}

#[test]
fn nearest_only_keeps_exactly_the_full_runs_witnesses() {
    use vine_model::Pose;
    let robot = RobotParams::ucsb2021();
    // k = 2 and 3 (the last layer extended only from the states of the one
    // before that could beat the shorter shapes' witnesses), and the
    // refusal targets of the planner.
    let cases = [(2, 15, 11, 16), (3, 10, 7, 16), (2, 24, 15, 32)];
    let targets = [
        Pose::new(0.7, 0.0, 0.0),
        Pose::new(-0.1, 0.35, 1.2),
        Pose::new(0.05, -0.1, 3.0),
        Pose::new(-0.4, -0.3, 90f64.to_radians()),
        Pose::new(0.0, 0.4, 180f64.to_radians()),
    ];
    for name in Scene::BUILT_IN {
        let scene = Scene { region: vine_model::Region::All, ..Scene::built_in(name).unwrap() };
        for (locks, nl, nc, keep) in cases {
            let s = spec(locks, nl, nc);
            let p = Problem::new(&robot, &scene, &s).unwrap();
            for target in targets {
                let full = RunOptions {
                    parallel: true,
                    representative: true,
                    target: Some(target),
                    witnesses: keep,
                    ..Default::default()
                };
                let a = dp::run(&p, &full).unwrap();
                let b = dp::run(&p, &RunOptions { nearest_only: true, ..full }).unwrap();
                let at = format!("{name} k {locks} {nl} x {nc} {target:?}");
                assert_eq!(a.outcome.witnesses.len(), keep, "{at}");
                assert_eq!(a.outcome.witnesses, b.outcome.witnesses, "{at}");
                if target.x > 0.6 {
                    // Beyond the reach: most states are skipped, and the
                    // last layer grows from fewer states.
                    let (ka, kb) = (a.outcome.metrics.kept, b.outcome.metrics.kept);
                    assert!(kb * 2 < ka, "{at}: {kb} of {ka}");
                    let (la, lb) = (a.layer_sizes[locks as usize], b.layer_sizes[locks as usize]);
                    assert!(lb < la, "{at}: last layer {lb} of {la}");
                }
            }
        }
    }
}

#[test]
fn nearest_only_enumeration_keeps_exactly_the_full_runs_witnesses() {
    use vine_model::Pose;
    use vine_workspace::{Method, WorkspaceSpec};
    let robot = RobotParams::ucsb2021();
    for name in Scene::BUILT_IN {
        let scene = Scene { region: vine_model::Region::All, ..Scene::built_in(name).unwrap() };
        // No lock (rows built on the fly), one lock with the mirror pairs
        // (odd n_c) and without (even n_c).
        for (locks, nl, nc) in [(0, 40, 31), (1, 16, 11), (1, 14, 10)] {
            let s = WorkspaceSpec { locks, nl, nc, method: Method::Enumerate, ..Default::default() };
            let p = Problem::new(&robot, &scene, &s).unwrap();
            for target in [Pose::new(0.7, 0.0, 0.0), Pose::new(-0.1, 0.35, 1.2), Pose::new(0.05, -0.1, 3.0)] {
                let full = RunOptions {
                    parallel: true,
                    representative: true,
                    target: Some(target),
                    witnesses: 16,
                    ..Default::default()
                };
                let a = vine_workspace::compute(&p, &full).unwrap().outcome;
                let b = vine_workspace::compute(&p, &RunOptions { nearest_only: true, ..full }).unwrap().outcome;
                assert_eq!(a.witnesses.len(), 16, "{name} {locks} {target:?}");
                assert_eq!(a.witnesses, b.witnesses, "{name} {locks} {target:?}");
            }
        }
    }
}

#[test]
fn six_locks_on_the_default_grid_fit_in_a_gibibyte() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    let s = WorkspaceSpec { locks: 6, method: Method::Propagate, ..Default::default() };
    let p = Problem::new(&robot, &scene, &s).unwrap();
    let m = p.memory(2);
    // Links of 8 bytes for every layer, full states for the last two.
    assert_eq!(std::mem::size_of::<vine_workspace::dp::Link>(), 8);
    assert!(m.total() < 1 << 30, "{m:?}: {} bytes", m.total());
    // The same on any thread count but for the per-thread bitsets.
    assert_eq!(p.memory(8).layers, m.layers);
}
