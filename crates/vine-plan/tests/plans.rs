//! Plans: they hit the target, respect every limit, can be executed by the
//! state machine, and reproduce the paper's claims.

use proptest::prelude::*;
use vine_model::state::check_segment;
use vine_model::{Arc, Pose, RobotParams, RobotState, Scene, Segment, TendonDisplacement, tip_pose};
use vine_plan::{Action, Plan, PlanOptions, PlanRequest, Reason, plan};

fn request(x: f64, y: f64, phi_deg: f64, max_locks: u32) -> PlanRequest {
    PlanRequest {
        target: Pose::new(x, y, phi_deg.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks,
    }
}

fn segments(p: &Plan) -> Vec<Segment> {
    p.segments
        .iter()
        .map(|s| Segment::new(s.material_length_m, TendonDisplacement::new(s.tendon_a_m, s.tendon_b_m)))
        .collect()
}

/// Every check a plan must pass: tip within tolerance (recomputed from the
/// segments alone), limits, and a replay of the steps through the state
/// machine that ends in the same shape.
fn check_plan(robot: &RobotParams, scene: &Scene, req: &PlanRequest, p: &Plan) {
    assert!(p.reachable, "{:?}", p.failure);
    let r = robot.tendon_offset;
    let segs = segments(p);
    assert_eq!(segs.len(), p.locks + 1);
    let arcs: Vec<Arc> = segs.iter().map(|s| s.arc(r)).collect();
    let tip = scene.base.compose(tip_pose(&arcs));
    assert!(tip.position().distance(req.target.position()) <= req.tol_position, "{tip:?}");
    let dphi = vine_model::math::wrap_radians(tip.phi - req.target.phi).abs();
    assert!(dphi <= req.tol_heading + 1e-12, "{tip:?}");
    let total: f64 = segs.iter().map(|s| s.length).sum();
    assert!(total <= robot.max_length * (1.0 + 1e-9));
    for s in &segs {
        check_segment(s, robot.min_side_arc_ratio).unwrap();
    }
    if !scene.obstacles.is_empty() {
        let c = p.clearance_m.expect("a clearance in a scene with obstacles");
        assert!(c >= 0.0, "clearance {c}");
        assert!(scene.chain_clear(&arcs, robot.half_width(), 0.005));
    }
    // Replay: steer sets nothing yet, grow grows at the final tendons, lock
    // locks; the result is the plan's shape.
    let mut state = RobotState::new();
    let mut pending = None;
    for step in &p.steps {
        match step.action {
            Action::Steer => pending = Some(step.segment),
            Action::Grow => {
                let i = pending.take().expect("steer before grow");
                assert_eq!(i, step.segment);
                state.grow_steered(segs[i].length, segs[i].tendons, robot).unwrap();
            }
            Action::Lock => state.lock(robot).unwrap(),
        }
        state.check(robot).unwrap();
        assert!(step.duration_s >= 0.0 && step.duration_s.is_finite());
    }
    assert_eq!(state.locked().len(), p.locks);
    let replayed = scene.base.compose(state.tip(r));
    assert!((replayed.x - tip.x).abs() < 1e-12 && (replayed.y - tip.y).abs() < 1e-12);
    if p.locks > 0 {
        assert!(p.pressures.locking_kpa * 1e3 <= robot.max_locking_pressure + 1e-9);
        assert!(p.pressures.locking_kpa * 1e3 >= robot.min_locking_pressure - 1e-9, "{:?}", p.pressures);
        assert!(p.hold.iter().all(|h| h.margin_n >= 0.0), "{:?}", p.hold);
        let last = p.steps.last().unwrap();
        assert!((last.targets.locking_reel_a_m - 2.0 * state.locked_length()).abs() < 1e-12);
    }
    let main = p.steps.last().unwrap().targets.main_reel_m;
    assert!((main - 2.0 * total).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Round trip: a one-lock configuration's tip, planned for, is reached.
    #[test]
    fn one_lock_round_trip(
        l1 in 0.05f64..0.30, f1 in -0.9f64..0.9, l2 in 0.05f64..0.25, f2 in -0.9f64..0.9,
    ) {
        let robot = RobotParams::ucsb2021();
        let scene = Scene::built_in("free").unwrap();
        let c_max = robot.max_contraction();
        let arcs = [
            Arc::from_contraction(l1, f1 * c_max, robot.tendon_offset),
            Arc::from_contraction(l2, f2 * c_max, robot.tendon_offset),
        ];
        // A body that passes through itself is no configuration to plan for.
        let rule = vine_model::selfcollision::SelfRule::new(&robot).unwrap();
        prop_assume!(!vine_model::selfcollision::chain_self_collides(&rule, &arcs, 0.001));
        let tip = tip_pose(&arcs);
        let req = PlanRequest { target: tip, tol_position: 0.002, tol_heading: 2f64.to_radians(), max_locks: 1 };
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
    }
}

#[test]
fn locks_never_below_the_minimum_locking_pressure() {
    let scene = Scene::built_in("free").unwrap();
    // A long, gently bent first segment: the hold check alone would ask
    // for a few kPa.
    let mut robot = RobotParams::ucsb2021();
    let c_max = robot.max_contraction();
    let arcs = [
        Arc::from_contraction(0.30, 0.1 * c_max, robot.tendon_offset),
        Arc::from_contraction(0.15, -0.8 * c_max, robot.tendon_offset),
    ];
    let req =
        PlanRequest { target: tip_pose(&arcs), tol_position: 0.002, tol_heading: 2f64.to_radians(), max_locks: 1 };
    let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    check_plan(&robot, &scene, &req, &p);
    assert_eq!(p.locks, 1);
    assert_eq!(p.pressures.locking_kpa, 14.0, "the preset's minimum");
    for min_kpa in [20.0, 34.5] {
        robot.min_locking_pressure = min_kpa * 1e3;
        robot.validate().unwrap();
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
        assert_eq!(p.pressures.locking_kpa, min_kpa);
    }
    robot.min_locking_pressure = 35e3;
    assert_eq!(robot.validate().unwrap_err().field, "locking.min_pressure");
}

#[test]
fn through_the_wall_gap_needs_a_lock() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("wall_gap").unwrap();
    for (x, y, phi) in [(-0.30, 0.25, -90.0), (-0.35, 0.25, -90.0), (-0.30, 0.40, -30.0)] {
        let req = request(x, y, phi, 1);
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
        assert_eq!(p.locks, 1);
        let without = plan(&robot, &scene, &request(x, y, phi, 0), &PlanOptions::default()).unwrap();
        assert!(!without.reachable, "({x}, {y}, {phi}) reachable without locking");
        assert!(without.failure.unwrap().nearest.is_some());
    }
}

#[test]
fn behind_the_overhead_obstacle_needs_locks() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("overhead").unwrap();
    for (x, y, phi) in [(-0.15, 0.40, 30.0), (0.15, 0.35, -20.0), (-0.20, 0.30, 60.0)] {
        let req = request(x, y, phi, 1);
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
        let without = plan(&robot, &scene, &request(x, y, phi, 0), &PlanOptions::default()).unwrap();
        assert!(!without.reachable);
        assert!(matches!(without.failure.unwrap().reason, Reason::Blocked { obstacle: 0 } | Reason::HeadingOutOfRange));
    }
    // Straight above the bar, pointing up: one lock is not enough, two are.
    let one = plan(&robot, &scene, &request(0.0, 0.40, 0.0, 1), &PlanOptions::default()).unwrap();
    assert!(!one.reachable);
    let req = request(0.0, 0.40, 0.0, 2);
    let two = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    check_plan(&robot, &scene, &req, &two);
    assert_eq!(two.locks, 2);
}

#[test]
fn one_position_from_several_headings() {
    // The paper's Fig. 1: one target approached from several orientations.
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    for phi in [0.0, 30.0, 60.0, 90.0] {
        let req = request(0.10, 0.35, phi, 1);
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
    }
}

#[test]
fn unreachable_targets_say_why_and_what_is_near() {
    let robot = RobotParams::ucsb2021();
    let free = Scene::built_in("free").unwrap();
    let far = plan(&robot, &free, &request(0.0, 0.70, 0.0, 2), &PlanOptions::default()).unwrap();
    let f = far.failure.unwrap();
    assert!(matches!(f.reason, Reason::TooFar { .. }));
    let n = f.nearest.unwrap();
    assert!((n.distance_m - 0.10).abs() < 0.01, "{n:?}");
    assert!(f.message.contains("nearest reachable pose"), "{}", f.message);
    // The shape that reaches the nearest pose comes with it: its tip is
    // that pose.
    let arcs: Vec<Arc> = f.nearest_segments.iter().map(|s| s.arc(robot.tendon_offset)).collect();
    let tip = free.base.compose(tip_pose(&arcs));
    assert!(!arcs.is_empty() && arcs.iter().map(|a| a.length).sum::<f64>() > 0.5, "{arcs:?}");
    assert!((tip.x - n.pose.x_m).hypot(tip.y - n.pose.y_m) < 1e-6, "{tip:?} vs {n:?}");
    assert!((tip.phi.to_degrees() - n.pose.phi_deg).abs() < 1e-6, "{tip:?} vs {n:?}");
    // Close to the base pointing backwards: no shape within the limits.
    let back = plan(&robot, &free, &request(0.0, 0.05, 180.0, 1), &PlanOptions::default()).unwrap();
    assert!(matches!(back.failure.unwrap().reason, Reason::HeadingOutOfRange));
}

#[test]
fn lock_pitch_puts_locks_on_guide_segments() {
    let mut robot = RobotParams::ucsb2021();
    robot.lock_pitch = Some(0.04);
    let scene = Scene::built_in("free").unwrap();
    let req = request(0.15, 0.30, 60.0, 1);
    let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    check_plan(&robot, &scene, &req, &p);
    let l1 = p.segments[0].material_length_m;
    assert!((l1 / 0.04 - (l1 / 0.04).round()).abs() < 1e-6, "{l1}");
}

#[test]
fn bad_requests_are_errors() {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in("free").unwrap();
    let mut req = request(0.1, 0.2, 0.0, 1);
    req.target.x = f64::NAN;
    assert!(plan(&robot, &scene, &req, &PlanOptions::default()).is_err());
    let mut req = request(0.1, 0.2, 0.0, 9);
    req.tol_position = 0.001;
    assert!(plan(&robot, &scene, &req, &PlanOptions::default()).unwrap_err().to_string().contains("max-locks"));
}

/// A newcomer's lab robot: the preset with a 30 mm body, 15 mm tendon
/// offset, `max_length` long, locks on a 40 mm guide pitch.
fn lab_robot(max_length: f64) -> RobotParams {
    let mut r = RobotParams::ucsb2021();
    r.name = "lab".into();
    r.body_diameter = 0.030;
    r.tendon_offset = 0.015;
    r.max_length = max_length;
    r.lock_pitch = Some(0.04);
    r.validate().unwrap();
    r
}

/// A shelf: a board at y 450..475 mm from x -600 to 50 mm, a box on it, a
/// wall at x = -600 mm; tips count on top of the board.
fn shelf() -> Scene {
    use vine_model::{Obstacle, Point2, Region};
    Scene {
        name: "shelf".into(),
        base: Pose::BASE,
        obstacles: vec![
            Obstacle::Rectangle { min: Point2::new(-0.600, 0.450), max: Point2::new(0.050, 0.475) },
            Obstacle::Rectangle { min: Point2::new(-0.400, 0.475), max: Point2::new(-0.300, 0.575) },
            Obstacle::Segment { a: Point2::new(-0.600, -0.100), b: Point2::new(-0.600, 0.900) },
        ],
        region: Region::Box { x_min: -0.600, x_max: 0.050, y_min: 0.475, y_max: f64::INFINITY },
    }
}

#[test]
fn long_robots_plan_onto_the_shelf() {
    let scene = shelf();
    for (max_length, x, y) in [(1.2, -0.150, 0.520), (1.19, -0.151, 0.5205)] {
        let robot = lab_robot(max_length);
        let req = request(x, y, -90.0, 2);
        let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
        check_plan(&robot, &scene, &req, &p);
        assert!(p.locks >= 1, "over the board needs a lock");
        // Every lock ends on a guide segment of the 40 mm pitch.
        let mut locked = 0.0;
        for s in &p.segments[..p.locks] {
            locked += s.material_length_m;
            assert!((locked / 0.04 - (locked / 0.04).round()).abs() < 1e-6, "locked length {locked}");
        }
        // Clear of the shelf by the half-width at every point of the body.
        let arcs: Vec<Arc> = segments(&p).iter().map(|s| s.arc(robot.tendon_offset)).collect();
        assert!(scene.chain_clear(&arcs, robot.half_width(), 0.001));
    }
}

/// No plan's body passes through itself (docs/MODEL.md section 7a), and targets
/// near or behind the base that a self-free shape reaches are still planned
/// (the grid: x -150..150 mm, y -150..40 mm, eight approach angles).
#[test]
fn no_plan_self_collides() {
    use vine_model::selfcollision::{SelfRule, chain_self_collides};
    let robot = RobotParams::ucsb2021();
    let rule = SelfRule::new(&robot).unwrap();
    let scene = Scene::built_in("free").unwrap();
    let mut planned = 0;
    let mut tried = 0;
    for xi in 0..5 {
        for yi in 0..5 {
            for a in 0..8 {
                let (x, y) = (-0.150 + 0.075 * xi as f64, -0.150 + 0.0475 * yi as f64);
                if x.hypot(y) < 0.03 {
                    continue;
                }
                tried += 1;
                let req = request(x, y, -180.0 + 45.0 * a as f64, 2);
                let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
                if !p.reachable {
                    continue;
                }
                planned += 1;
                check_plan(&robot, &scene, &req, &p);
                let arcs: Vec<Arc> = segments(&p).iter().map(|s| s.arc(robot.tendon_offset)).collect();
                assert!(
                    !chain_self_collides(&rule, &arcs, 0.001),
                    "({x}, {y}, {}): {arcs:?}",
                    -180.0 + 45.0 * a as f64
                );
            }
        }
    }
    // Most of these are reachable by a body that does not cross itself.
    assert!(planned * 2 > tried, "planned {planned} of {tried}");
    // The example: behind the base, pointing back.
    let req = request(-0.08, 0.0, -90.0, 2);
    let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    check_plan(&robot, &scene, &req, &p);
    let arcs: Vec<Arc> = segments(&p).iter().map(|s| s.arc(robot.tendon_offset)).collect();
    assert!(!chain_self_collides(&rule, &arcs, 0.001));
}
