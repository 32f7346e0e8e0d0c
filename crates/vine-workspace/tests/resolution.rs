//! The automatic resolution (docs/MODEL.md section 7b): it converges, reports
//! its grids, and its grids are nested, so counts only grow.

use vine_model::scene::{Obstacle, Region};
use vine_model::{Point2, Pose, RobotParams, Scene};
use vine_workspace::resolution::{AutoGrid, converge, refine};
use vine_workspace::{Problem, RunOptions, WorkspaceSpec, run};

fn check(spec: WorkspaceSpec, scene: &str) -> vine_workspace::resolution::Resolution {
    check_robot(&RobotParams::ucsb2021(), spec, &Scene::built_in(scene).unwrap())
}

fn check_robot(robot: &RobotParams, spec: WorkspaceSpec, scene: &Scene) -> vine_workspace::resolution::Resolution {
    let opts = RunOptions::default();
    let (c, used, res) = converge(robot, scene, &spec, &opts, &AutoGrid::default()).unwrap();
    assert!(res.converged, "{res:?}");
    assert!(res.steps.len() >= 2, "one grid cannot show convergence: {res:?}");
    let last = res.last();
    assert!(last.cells_change.unwrap() < 0.005);
    for w in res.steps.windows(2) {
        // Nested grids: the next grid's samples include the previous ones.
        assert_eq!(
            refine(&WorkspaceSpec { nl: w[0].nl, nc: w[0].nc, ..spec.clone() }, robot.max_length).map(|s| (s.nl, s.nc)),
            Some((w[1].nl, w[1].nc))
        );
        assert!(w[1].cells >= w[0].cells && w[1].pose_bins >= w[0].pose_bins, "{res:?}");
        assert!(w[0].cells_change.is_none_or(|c| c >= 0.005), "it went on after converging: {res:?}");
    }
    // The result is the last grid's, as a plain run of that grid gives it.
    assert_eq!((used.nl, used.nc), (last.nl, last.nc));
    let p = Problem::new(robot, scene, &used).unwrap();
    assert_eq!(run(&p, &opts).unwrap().metrics, c.outcome.metrics);
    assert_eq!(c.outcome.metrics.cells, last.cells);
    res
}

#[test]
fn no_lock_converges_from_the_reference_grid() {
    let res = check(WorkspaceSpec { locks: 0, nl: 600, nc: 401, ..Default::default() }, "free");
    // The reference grid undercounts by about 16 %; the map converges by
    // n_L 600, n_c 3201 (18,395 cells at n_L 4800: finer lengths add
    // almost nothing).
    assert_eq!(res.steps[0].cells, 15_903);
    assert_eq!((res.last().nl, res.last().nc), (600, 3201));
    assert_eq!(res.last().cells, 18_381);
}

#[test]
fn no_lock_rule_off_gives_the_bare_counts() {
    let res = check(WorkspaceSpec { locks: 0, nl: 600, nc: 401, self_collision: false, ..Default::default() }, "free");
    assert_eq!(res.steps[0].cells, 15_937);
    assert_eq!(res.last().cells, 18_421);
}

#[test]
fn one_lock_converges() {
    // A short robot and coarse cells converge on coarse grids (the preset
    // needs n_L 240, n_c 321, 3e9 samples: `vine workspace --locks 1`).
    let mut robot = RobotParams::ucsb2021();
    robot.max_length = 0.2;
    let spec = WorkspaceSpec { locks: 1, nl: 15, nc: 11, cell: 0.010, ..Default::default() };
    let free = check_robot(&robot, spec.clone(), &Scene::built_in("free").unwrap());
    assert!(free.steps.len() >= 4, "{free:?}");
    // An overhead bar within this robot's reach.
    let bar = Scene {
        name: "low_bar".into(),
        base: Pose::BASE,
        obstacles: vec![Obstacle::Segment { a: Point2::new(-0.05, 0.10), b: Point2::new(0.05, 0.10) }],
        region: Region::Box { x_min: f64::NEG_INFINITY, x_max: f64::INFINITY, y_min: 0.10, y_max: f64::INFINITY },
    };
    let behind = check_robot(&robot, spec, &bar);
    assert!(behind.last().cells > 50, "{behind:?}");
}

#[test]
fn lengths_refine_only_while_their_step_is_over_half_a_cell() {
    // 0.6 m in 120 steps is 5 mm, the cell: both refine; at 2.5 mm (half
    // the cell) only the fractions do.
    let s = WorkspaceSpec { locks: 1, nl: 120, nc: 81, ..Default::default() };
    let a = refine(&s, 0.6).unwrap();
    assert_eq!((a.nl, a.nc), (240, 161));
    let b = refine(&a, 0.6).unwrap();
    assert_eq!((b.nl, b.nc), (240, 321));
    let coarse = WorkspaceSpec { cell: 0.010, ..a };
    assert_eq!(refine(&coarse, 0.6).map(|s| (s.nl, s.nc)), Some((240, 321)));
    let long = refine(&coarse, 1.3).unwrap();
    assert_eq!((long.nl, long.nc), (480, 321));
}

#[test]
fn a_budget_stops_refinement_and_says_so() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    let spec = WorkspaceSpec { locks: 0, nl: 600, nc: 401, ..Default::default() };
    let rule = AutoGrid { max_samples: 2_000_000, ..Default::default() };
    let (_, used, res) = converge(&robot, &scene, &spec, &RunOptions::default(), &rule).unwrap();
    assert!(!res.converged);
    assert_eq!((used.nl, used.nc), (600, 1601));
    assert!(res.stopped.as_deref().unwrap().contains("budget"), "{res:?}");
    assert!(res.summary().contains("NOT converged"), "{}", res.summary());
}
