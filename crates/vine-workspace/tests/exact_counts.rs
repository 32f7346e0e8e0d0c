//! The fast engine against the slow loop written straight from docs/MODEL.md:
//! identical metrics on small grids, serial and parallel alike.

use vine_model::scene::{Obstacle, Region};
use vine_model::{Point2, Pose, RobotParams, Scene};
use vine_workspace::reference::reference_metrics;
use vine_workspace::{Problem, RunOptions, WorkspaceSpec, run};

fn check(scene: &Scene, locks: u32, nl: u32, nc: u32) {
    let robot = RobotParams::ucsb2021();
    let spec = WorkspaceSpec { locks, nl, nc, ..Default::default() };
    let p = Problem::new(&robot, scene, &spec).unwrap();
    let slow = reference_metrics(&p);
    let serial = run(&p, &RunOptions { parallel: false, ..Default::default() }).unwrap();
    let parallel = run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap();
    assert_eq!(serial.metrics, slow, "{} k={locks} nl={nl} nc={nc}: serial vs reference", scene.name);
    assert_eq!(parallel.metrics, slow, "{} k={locks} nl={nl} nc={nc}: parallel vs reference", scene.name);
    assert_eq!(serial.poses, parallel.poses);
    // With representative tracking on, counts do not change.
    let rep = run(&p, &RunOptions { parallel: true, representative: true, ..Default::default() }).unwrap();
    assert_eq!(rep.metrics, slow);
    if slow.kept > 0 {
        let r = rep.representative.expect("a representative");
        assert_eq!(r.arcs.len(), locks as usize + 1);
        assert!(scene.chain_clear(&r.arcs, robot.half_width(), spec.spacing));
    }
}

#[test]
fn free_space_k0_k1() {
    let s = Scene::built_in("free").unwrap();
    for (nl, nc) in [(1, 2), (5, 3), (12, 9), (11, 8)] {
        check(&s, 0, nl, nc);
        check(&s, 1, nl, nc);
    }
}

#[test]
fn wall_gap_k0_k1() {
    let s = Scene::built_in("wall_gap").unwrap();
    for (nl, nc) in [(12, 9), (10, 7), (12, 5)] {
        check(&s, 0, nl, nc);
        check(&s, 1, nl, nc);
    }
}

#[test]
fn overhead_k0_k1() {
    let s = Scene::built_in("overhead").unwrap();
    for (nl, nc) in [(12, 9), (9, 9), (12, 6)] {
        check(&s, 0, nl, nc);
        check(&s, 1, nl, nc);
    }
}

#[test]
fn two_locks_small() {
    for name in ["free", "wall_gap", "overhead"] {
        check(&Scene::built_in(name).unwrap(), 2, 6, 5);
    }
}

#[test]
fn moved_base_and_filled_obstacles() {
    let scene = Scene {
        name: "shelf".into(),
        base: Pose::new(0.05, -0.02, 0.2),
        obstacles: vec![
            Obstacle::Rectangle { min: Point2::new(0.1, 0.2), max: Point2::new(0.3, 0.25) },
            Obstacle::Polygon {
                vertices: vec![Point2::new(-0.3, 0.3), Point2::new(-0.1, 0.35), Point2::new(-0.2, 0.45)],
            },
        ],
        region: Region::Polygon {
            vertices: vec![
                Point2::new(-0.6, 0.2),
                Point2::new(0.6, 0.2),
                Point2::new(0.6, 0.7),
                Point2::new(-0.6, 0.7),
            ],
        },
    };
    check(&scene, 0, 12, 9);
    check(&scene, 1, 12, 9);
}

/// The seeded clutter bench scene: enough obstacles for the obstacle index.
fn clutter(n: usize, seed: u64) -> Scene {
    vine_model::scene::clutter(n, seed)
}

#[test]
fn clutter_through_the_obstacle_index() {
    // Past the index threshold: screens, point tests and sampled verdicts
    // go through the grid of obstacles and must not change a count.
    for (n, seed) in [(12, 7), (60, 11), (400, 5)] {
        let scene = clutter(n, seed);
        check(&scene, 0, 60, 41);
        check(&scene, 1, 14, 9);
    }
    let mut with_region = clutter(40, 3);
    with_region.region = Region::Box { x_min: -0.3, x_max: 0.3, y_min: 0.2, y_max: 0.6 };
    check(&with_region, 1, 12, 9);
}
