//! The paper's qualitative workspace results (Sec. V-A, Figs. 5-7) as
//! assertions on the reference mode. The one-lock grid is coarser than the
//! non-locking one, so the comparisons favour the non-locking robot.

use vine_model::{RobotParams, Scene};
use vine_workspace::{Metrics, Problem, RunOptions, WorkspaceSpec, run};

fn metrics(scene: &str, locks: u32, nl: u32, nc: u32) -> Metrics {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in(scene).unwrap();
    let spec = WorkspaceSpec { locks, nl, nc, ..Default::default() };
    let p = Problem::new(&robot, &scene, &spec).unwrap();
    run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap().metrics
}

#[test]
fn free_space_locking_reaches_more_cells_and_many_more_headings() {
    let nolock = metrics("free", 0, 600, 401);
    let lock = metrics("free", 1, 60, 41);
    assert!(lock.cells > nolock.cells, "{lock:?} vs {nolock:?}");
    assert!(lock.pose_bins >= 10 * nolock.pose_bins, "{lock:?} vs {nolock:?}");
    // A non-locking robot reaches about one heading per cell (Fig. 5(b)'s
    // "plane"): at most 1.5 bins of 5 deg on average, and no dexterous cell.
    assert!(nolock.mean_heading_span_deg <= 7.5, "{nolock:?}");
    assert_eq!(nolock.dexterous_cells, 0);
    assert!(lock.dexterous_cells > lock.cells / 2, "{lock:?}");
}

#[test]
fn locking_reaches_more_of_the_region_through_the_wall_gap() {
    let nolock = metrics("wall_gap", 0, 600, 401);
    let lock = metrics("wall_gap", 1, 60, 41);
    assert!(nolock.cells > 0, "the gap is passable without locking too");
    assert!(lock.cells > nolock.cells, "{lock:?} vs {nolock:?}");
    assert!(lock.pose_bins > nolock.pose_bins);
}

#[test]
fn locking_reaches_more_of_the_region_behind_the_overhead_obstacle() {
    let nolock = metrics("overhead", 0, 600, 401);
    let lock = metrics("overhead", 1, 60, 41);
    assert!(lock.cells > nolock.cells, "{lock:?} vs {nolock:?}");
    assert!(lock.pose_bins > nolock.pose_bins);
}

#[test]
fn obstacles_only_remove_and_exact_collision_is_stricter() {
    use vine_workspace::CollisionMode;
    let robot = RobotParams::ucsb2021();
    let spec = WorkspaceSpec { locks: 1, nl: 30, nc: 21, ..Default::default() };
    let exact_spec = WorkspaceSpec { collision: CollisionMode::Exact, ..spec.clone() };
    for name in ["wall_gap", "overhead"] {
        let scene = Scene::built_in(name).unwrap();
        let free_region = Scene { obstacles: Vec::new(), ..scene.clone() };
        let opts = RunOptions { parallel: true, ..Default::default() };
        let with = run(&Problem::new(&robot, &scene, &spec).unwrap(), &opts).unwrap();
        let without = run(&Problem::new(&robot, &free_region, &spec).unwrap(), &opts).unwrap();
        let exact = run(&Problem::new(&robot, &scene, &exact_spec).unwrap(), &opts).unwrap();
        assert!(with.metrics.kept < without.metrics.kept);
        assert!(exact.metrics.kept <= with.metrics.kept, "{name}: exact keeps a sample the sampled test drops");
        for (x, y, b) in exact.poses.iter() {
            assert!(with.poses.contains(x, y, b));
        }
        for (x, y, b) in with.poses.iter() {
            assert!(without.poses.contains(x, y, b));
        }
    }
}
