//! End to end in-process: the planner's plan, executed by the host over a
//! lockstep link to the simulated device (the firmware core driving the
//! plant); the plant's final body must match the plan's prediction.

use std::sync::atomic::AtomicBool;

use vine_host::link::SimLink;
use vine_host::plan_file::PlanFile;
use vine_host::run::{Tolerance, run_plan};
use vine_host::session::Session;
use vine_model::{Pose, RobotParams, Scene, tip_pose};
use vine_plan::{PlanOptions, PlanRequest, plan};
use vine_sim::SimDevice;

fn planned(scene: &str, x: f64, y: f64, phi_deg: f64, locks: u32) -> (PlanFile, Scene) {
    let robot = RobotParams::ucsb2021();
    let scene = Scene::built_in(scene).unwrap();
    let req = PlanRequest {
        target: Pose::new(x, y, phi_deg.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: locks,
    };
    let p = plan(&robot, &scene, &req, &PlanOptions::default()).unwrap();
    assert!(p.reachable, "{:?}", p.failure);
    let json = serde_json::to_string(&p).unwrap();
    (PlanFile::parse(&json, "test plan").unwrap(), scene)
}

fn execute(file: &PlanFile, scene: &Scene) -> (vine_host::run::RunReport, Pose) {
    let robot = RobotParams::ucsb2021();
    let link = SimLink::new(SimDevice::new(&robot).unwrap());
    let mut session = Session::new(link, None);
    let stop = AtomicBool::new(false);
    let report = run_plan(&mut session, file, &robot, scene.base, &Tolerance::default(), &stop, &mut |_| {})
        .unwrap_or_else(|e| panic!("run failed: {e}"));
    let plant = session.link().device().plant();
    let tip = scene.base.compose(tip_pose(&plant.arcs()));
    (report, tip)
}

/// Execute `file` and require the simulated tip within 5 mm of the plan's.
fn ends_at_the_plan(file: &PlanFile, scene: &Scene) {
    let (report, tip) = execute(file, scene);
    let want = report.planned_tip;
    let err = tip.position().distance(want.position());
    eprintln!(
        "tip error {:.3} mm, heading {:.3} deg, {} telemetry frames, {:.1} s device time",
        err * 1e3,
        (tip.phi - want.phi).to_degrees(),
        report.telemetry_frames,
        report.seconds
    );
    assert!(err < 0.005, "the simulated tip ends {:.2} mm from the plan's ({tip:?} against {want:?})", err * 1e3);
}

#[test]
fn a_free_space_plan_runs_on_the_simulated_robot() {
    // The tip of one arc of 0.6 rad over 300 mm: a plan without a lock.
    let t = tip_pose(&[vine_model::Arc::new(0.6, 0.3)]);
    let (file, scene) = planned("free", t.x, t.y, t.phi.to_degrees(), 0);
    ends_at_the_plan(&file, &scene);
}

#[test]
fn a_locking_plan_runs_in_the_overhead_scene() {
    let (file, scene) = planned("overhead", 0.151, 0.272, 45.0, 1);
    assert!(file.locks >= 1);
    ends_at_the_plan(&file, &scene);
}
