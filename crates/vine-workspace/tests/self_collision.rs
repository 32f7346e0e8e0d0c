//! Self-collision (docs/MODEL.md section 7a): the engines against the plain rule,
//! the known answer, and the counts without the rule (vine before 2026-12-16) with it off.

use vine_model::kinematics::advance;
use vine_model::selfcollision::{SelfRule, chain_self_collides};
use vine_model::{RobotParams, Scene};
use vine_workspace::reference::reference_metrics;
use vine_workspace::{Method, Problem, RunOptions, WorkspaceSpec, dp, run};

fn spec(locks: u32, nl: u32, nc: u32, self_collision: bool) -> WorkspaceSpec {
    WorkspaceSpec { locks, nl, nc, self_collision, ..Default::default() }
}

#[test]
fn known_answer_free_no_lock() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    for (on, kept, cells, bins) in [(true, 2192, 1904, 2028), (false, 2460, 1974, 2164)] {
        let s = spec(0, 60, 41, on);
        let p = Problem::new(&robot, &scene, &s).unwrap();
        let slow = reference_metrics(&p);
        assert_eq!(
            (slow.samples, slow.kept, slow.cells, slow.pose_bins),
            (2460, kept, cells, bins),
            "reference, on={on}"
        );
        let fast = run(&p, &RunOptions { parallel: true, ..Default::default() }).unwrap().metrics;
        assert_eq!(fast, slow, "fast engine, on={on}");
    }
}

#[test]
fn fast_engine_equals_the_plain_loop() {
    let robot = RobotParams::ucsb2021();
    for name in Scene::BUILT_IN {
        let scene = Scene::built_in(name).unwrap();
        for (locks, nl, nc) in [(0, 40, 21), (1, 16, 9), (1, 13, 11), (1, 12, 8), (2, 6, 5)] {
            let s = spec(locks, nl, nc, true);
            let p = Problem::new(&robot, &scene, &s).unwrap();
            let slow = reference_metrics(&p);
            for parallel in [false, true] {
                let fast = run(&p, &RunOptions { parallel, ..Default::default() }).unwrap();
                assert_eq!(fast.metrics, slow, "{name} k={locks} nl={nl} nc={nc} parallel={parallel}");
            }
        }
    }
}

#[test]
fn the_rule_bites_at_one_lock() {
    // The rule must drop samples at one lock too (coils through the first
    // segment), or the cross-segment test is not being exercised.
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    let on = reference_metrics(&Problem::new(&robot, &scene, &spec(1, 16, 9, true)).unwrap());
    let off = reference_metrics(&Problem::new(&robot, &scene, &spec(1, 16, 9, false)).unwrap());
    assert!(on.kept < off.kept, "{} vs {}", on.kept, off.kept);
}

#[test]
fn kept_representatives_and_propagated_bodies_do_not_self_collide() {
    let robot = RobotParams::ucsb2021();
    let rule = SelfRule::new(&robot).unwrap();
    for name in Scene::BUILT_IN {
        let scene = Scene::built_in(name).unwrap();
        for (locks, method) in [(1, Method::Enumerate), (2, Method::Propagate), (3, Method::Propagate)] {
            let s = WorkspaceSpec { locks, nl: 24, nc: 13, method, ..Default::default() };
            let p = Problem::new(&robot, &scene, &s).unwrap();
            let opts = RunOptions { parallel: true, representative: true, witnesses: 64, ..Default::default() };
            let out =
                if method == Method::Propagate { dp::run(&p, &opts).unwrap().outcome } else { run(&p, &opts).unwrap() };
            assert!(!out.witnesses.is_empty(), "{name} k={locks}: no witnesses");
            for wtn in &out.witnesses {
                assert!(!chain_self_collides(&rule, &wtn.arcs, s.spacing), "{name} k={locks}: {:?}", wtn.arcs);
                // The reported tip is the tip of the reported arcs (one lock
                // reports mirror images of screened bodies by their own arcs).
                let tip = wtn.arcs.iter().fold(scene.base, advance);
                let err = tip.position().distance(wtn.tip.position()) + (tip.phi - wtn.tip.phi).abs();
                assert!(err < 1e-9, "{name} k={locks}: tip {:?} of {:?}, reported {:?}", tip, wtn.arcs, wtn.tip);
            }
        }
    }
}

#[test]
fn wide_robots_are_refused() {
    let mut robot = RobotParams::ucsb2021();
    robot.half_width = Some(0.05);
    let scene = Scene::built_in("free").unwrap();
    let e = Problem::new(&robot, &scene, &spec(0, 10, 5, true)).err().unwrap();
    assert_eq!(e.field, "body.half_width");
}
