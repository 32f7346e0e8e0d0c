//! A plan is checked whole before anything moves: against the robot's
//! limits as it is read, and against the limits in force on the device
//! (its hard limits tightened by the robot's) after the handshake. A plan
//! that cannot run is refused with its step, field, value and limit, and
//! the device is never sent a target.

use std::sync::atomic::AtomicBool;

use vine_host::link::SimLink;
use vine_host::plan_file::{PlanFile, PlanFileError};
use vine_host::run::{Tolerance, limits_of, run_plan};
use vine_host::session::{HostError, Session};
use vine_model::{Pose, RobotParams, Scene};
use vine_protocol::DeviceState;
use vine_sim::SimDevice;

fn plan_json() -> serde_json::Value {
    let robot = RobotParams::ucsb2021();
    let req = vine_plan::PlanRequest {
        target: Pose::new(0.1, 0.35, 60f64.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: 1,
    };
    let p =
        vine_plan::plan(&robot, &Scene::built_in("free").unwrap(), &req, &vine_plan::PlanOptions::default()).unwrap();
    assert!(p.reachable);
    serde_json::to_value(&p).unwrap()
}

fn parse(v: &serde_json::Value) -> Result<PlanFile, PlanFileError> {
    PlanFile::parse(&v.to_string(), "p.json")
}

fn refused(v: &serde_json::Value) -> String {
    let e = match parse(v) {
        Err(e) => e,
        Ok(p) => p.check(&limits_of(&RobotParams::ucsb2021())).expect_err("refused"),
    };
    let e = e.to_string();
    assert_eq!(e.lines().count(), 1, "{e}");
    e
}

fn edit(f: impl Fn(&mut serde_json::Value)) -> serde_json::Value {
    let mut v = plan_json();
    f(&mut v);
    v
}

#[test]
fn a_good_plan_passes_both_checks() {
    let p = parse(&plan_json()).unwrap();
    p.check(&limits_of(&RobotParams::ucsb2021())).unwrap();
}

#[test]
fn durations_that_are_not_a_time_are_refused() {
    for bad in [-10.0, 1e19, 1e308, 86_400.5] {
        let e = refused(&edit(|v| v["steps"][1]["duration_s"] = bad.into()));
        assert!(e.contains("step 2 (grow): duration_s is") && e.contains("allowed 0 to 86400 s"), "{e}");
    }
    // A day is allowed.
    parse(&edit(|v| v["steps"][1]["duration_s"] = 86_400.0.into())).unwrap();
}

#[test]
fn unknown_actions_and_numbering_are_refused() {
    let e = refused(&edit(|v| v["steps"][0]["action"] = "explode".into()));
    assert!(e.contains("step 1 (explode): action is \"explode\"; allowed \"steer\", \"grow\" or \"lock\""), "{e}");
    let e = refused(&edit(|v| v["steps"][0]["index"] = u64::MAX.into()));
    assert!(e.contains("the step at position 1: index is 18446744073709551615"), "{e}");
    let e = refused(&edit(|v| v["steps"][2]["index"] = 1.into()));
    assert!(e.contains("position 3: index is 1; allowed 2"), "{e}");
    let e = refused(&edit(|v| v["steps"] = serde_json::json!([])));
    assert!(e.contains("has no steps"), "{e}");
}

#[test]
fn set_points_outside_the_limits_are_refused_not_clamped() {
    // A locking reel of -5 m was clamped to 0 and sent.
    let last = plan_json()["steps"].as_array().unwrap().len() - 1;
    let e = refused(&edit(|v| v["steps"][last]["targets"]["locking_reel_a_m"] = (-5.0).into()));
    assert!(e.contains("targets.locking_reel_a_m is -5000 mm; allowed 0 to 1200 mm"), "{e}");
    let e = refused(&edit(|v| v["steps"][0]["targets"]["main_pressure_kpa"] = 1e300.into()));
    assert!(e.contains("step 1 (steer): targets.main_pressure_kpa is 1e300 kPa; allowed 0 to"), "{e}");
    let e = refused(&edit(|v| v["steps"][0]["targets"]["main_reel_m"] = 1e308.into()));
    assert!(e.contains("targets.main_reel_m is 1e308 m; allowed 0 to"), "{e}");
    let e = refused(&edit(|v| v["steps"][0]["targets"]["tendon_a_m"] = 0.01.into()));
    assert!(e.contains("targets.tendon_a_m is 10 mm") && e.contains("travel"), "{e}");
    let e = refused(&edit(|v| v["pressures"]["grow_kpa"] = 300.0.into()));
    assert!(e.contains("step 2 (grow): pressures.grow_kpa is 300 kPa") && e.contains("cap"), "{e}");
    // A steer step at the grow pressure: over the threshold without growth.
    let e = refused(&edit(|v| v["steps"][0]["targets"]["main_pressure_kpa"] = 40.0.into()));
    assert!(e.contains("growth threshold"), "{e}");
    let e = refused(&edit(|v| v["steps"][1]["shape"][0]["tendon_b_m"] = 0.002.into()));
    assert!(e.contains("step 2 (grow): shape[0].tendon_b_m is 2 mm; allowed 0 mm or less"), "{e}");
    // A negative zero payout is sent as 0: the planner writes -0.0.
    let p = parse(&edit(|v| v["steps"][0]["targets"]["locking_reel_a_m"] = (-0.0).into())).unwrap();
    assert_eq!(p.steps[0].protocol_targets().locking_reels_m[0].to_bits(), 0);
}

/// A device whose hard limits are tighter than the robot's: the run is
/// refused after the handshake, before any target is sent.
#[test]
fn the_device_limits_refuse_a_plan_before_anything_moves() {
    let robot = RobotParams::ucsb2021();
    let p = parse(&plan_json()).unwrap();
    let small = RobotParams { max_length: 0.2, ..robot.clone() };
    let device = SimDevice::new(&small).unwrap();
    let mut session = Session::new(SimLink::new(device), None);
    let stop = AtomicBool::new(false);
    let e = run_plan(&mut session, &p, &robot, Pose::BASE, &Tolerance::default(), &stop, &mut |_| {}).unwrap_err();
    assert!(matches!(e, HostError::Plan(_)), "{e}");
    let text = e.to_string();
    assert!(text.contains("targets.main_reel_m") && text.contains("allowed 0 to 400 mm"), "{text}");
    let fw = session.link().device().firmware();
    assert!(!fw.configured(), "configured before the check");
    assert_eq!(fw.state(), DeviceState::Idle);
    assert!(fw.setpoints().iter().all(|&x| x == 0.0), "{:?}", fw.setpoints());
}
