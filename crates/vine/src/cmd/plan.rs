//! `vine plan`: a target pose and a scene to a steer / grow / lock plan.

use anyhow::Result;
use vine_model::{Point2, Pose, Scene, Segment, TendonDisplacement};
use vine_plan::{Action, Plan, PlanOptions, PlanRequest, SegmentOut};

use super::workspace::check_plot_path;
use crate::args::PlanArgs;
use crate::output::{Table, emit, fixed, short};

/// Exit status of an unreachable target (after the message and any JSON).
pub const UNREACHABLE: u8 = 3;

/// The error a caller sees when no plan exists; main maps it to exit 3.
#[derive(Debug)]
pub struct Unreachable(pub String);

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Unreachable {}

pub fn run(a: PlanArgs) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    let (scene, _) = super::load_scene(&a.scene)?;
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    if let Some(p) = a.json.json.as_deref().filter(|p| p.as_os_str() != "-") {
        crate::output::check_output(p)?;
    }
    let [x, y, phi] = a.target;
    let req = PlanRequest {
        target: Pose::new(x, y, phi),
        tol_position: a.tol[0],
        tol_heading: a.tol[1],
        max_locks: a.max_locks,
    };
    let opts = PlanOptions {
        samples: a.samples as usize,
        dp_cell: a.dp_cell,
        dp_bin_deg: a.dp_bin.to_degrees(),
        memory_limit: Some(a.max_memory),
        ..Default::default()
    };
    let bar = crate::progress::Bar::new(!a.quiet);
    let p = vine_plan::plan_observed(&robot, &scene, &req, &opts, Some(&bar))?;
    bar.finish();
    if let (Some(path), true) = (&a.plot, p.reachable) {
        draw(path, &scene, &p, robot.tendon_offset)?;
        eprintln!("wrote {}", path.display());
    }
    emit(&a.json, &p, || table(&p))?;
    match &p.failure {
        Some(f) => Err(Unreachable(f.message.clone()).into()),
        None => Ok(()),
    }
}

fn table(p: &Plan) -> String {
    if !p.reachable {
        // The reason (with the target and the nearest pose) is the one-line
        // error on stderr; stdout stays empty so a script sees no plan.
        return String::new();
    }
    let mm = |v: f64| fixed(v * 1e3, 1);
    let mut s = format!(
        "plan for robot {} in scene {}: target x = {} mm, y = {} mm, approach {} deg\n",
        p.robot,
        p.scene,
        mm(p.target.x_m),
        mm(p.target.y_m),
        fixed(p.target.phi_deg, 1)
    );
    let err = p.tip_error.unwrap_or(vine_plan::TipError { position_m: 0.0, heading_deg: 0.0 });
    s.push_str(&format!(
        "  {} lock(s), {} mm of body, tip error {} mm / {} deg, clearance {}, {} s in all\n",
        p.locks,
        mm(p.segments.iter().map(|g| g.material_length_m).sum::<f64>()),
        fixed(err.position_m * 1e3, 4),
        fixed(err.heading_deg, 4),
        p.clearance_m.map_or("- (no obstacles)".into(), |c| format!("{} mm", fixed(c * 1e3, 1))),
        short(p.total_time_s)
    ));
    s.push_str(&format!(
        "  pressures: hold {} kPa, grow {} kPa, locking {} kPa\n\nsegments, base first:\n",
        short(p.pressures.hold_kpa),
        short(p.pressures.grow_kpa),
        short(p.pressures.locking_kpa)
    ));
    let mut t = Table::new(&["#", "L mm", "dA mm", "dB mm", "bend deg", "kappa 1/m", "hold margin N"]);
    for (i, g) in p.segments.iter().enumerate() {
        let margin = p.hold.iter().find(|h| h.segment == i).map_or("free".into(), |h| fixed(h.margin_n, 2));
        t.row(vec![
            i.to_string(),
            mm(g.material_length_m),
            mm(g.tendon_a_m),
            mm(g.tendon_b_m),
            fixed(g.bend_deg, 1),
            fixed(g.curvature_per_m, 2),
            margin,
        ]);
    }
    s.push_str(&t.render());
    s.push_str("\nsteps:\n");
    let mut st = Table::new(&[
        "#",
        "action",
        "seg",
        "time s",
        "tendon A mm",
        "tendon B mm",
        "main reel mm",
        "lock reels mm",
        "main kPa",
        "lock kPa",
        "what",
    ])
    .left(&[1, 10]);
    for step in &p.steps {
        let g = &step.targets;
        st.row(vec![
            step.index.to_string(),
            match step.action {
                Action::Steer => "steer",
                Action::Grow => "grow",
                Action::Lock => "lock",
            }
            .into(),
            step.segment.to_string(),
            short(step.duration_s),
            mm(g.tendon_a_m),
            mm(g.tendon_b_m),
            mm(g.main_reel_m),
            mm(g.locking_reel_a_m),
            short(g.main_pressure_kpa),
            short(g.locking_pressure_kpa),
            step.note.clone(),
        ]);
    }
    s.push_str(&st.render());
    s
}

/// Centrelines (world) of a shape, one polyline per segment.
fn shape_points(scene: &Scene, shape: &[SegmentOut], r: f64) -> Vec<Vec<Point2>> {
    let mut start = Pose::BASE;
    let mut out = Vec::new();
    for g in shape {
        let seg = Segment::new(g.material_length_m, TendonDisplacement::new(g.tendon_a_m, g.tendon_b_m));
        let arc = seg.arc(r);
        let n = (arc.length / 0.002).ceil().max(1.0) as usize;
        let pts = (0..=n)
            .map(|i| scene.base.transform_point(start.transform_point(arc.point_at(arc.length * i as f64 / n as f64))))
            .collect();
        out.push(pts);
        start = vine_model::kinematics::advance(start, &arc);
    }
    out
}

fn draw(path: &std::path::Path, scene: &Scene, p: &Plan, r: f64) -> Result<()> {
    let steps: Vec<vine_plot::PlanShape> = p
        .steps
        .iter()
        .filter(|s| s.action == Action::Grow)
        .map(|s| vine_plot::PlanShape { segments: shape_points(scene, &s.shape, r), locked: s.segment })
        .collect();
    let last = vine_plot::PlanShape { segments: shape_points(scene, &p.segments, r), locked: p.locks };
    let note = format!(
        "{} lock(s), {} mm of body, clearance {}, {} s",
        p.locks,
        fixed(p.segments.iter().map(|g| g.material_length_m).sum::<f64>() * 1e3, 0),
        p.clearance_m.map_or("-".into(), |c| format!("{} mm", fixed(c * 1e3, 1))),
        short(p.total_time_s)
    );
    let title = format!(
        "plan to ({} mm, {} mm) at {} deg in {}",
        fixed(p.target.x_m * 1e3, 0),
        fixed(p.target.y_m * 1e3, 0),
        fixed(p.target.phi_deg, 0),
        p.scene
    );
    let target = Pose::new(p.target.x_m, p.target.y_m, p.target.phi_deg.to_radians());
    vine_plot::plan(path, &title, Some(&note), scene, target, &steps, &last)?;
    Ok(())
}
