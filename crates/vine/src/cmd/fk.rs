//! `vine fk`: segments to tip pose, approach angle and body points.

use anyhow::{Result, bail};
use serde::Serialize;
use vine_model::kinematics::{body_pose, chain_length};
use vine_model::{Arc, RobotState, Segment, TendonDisplacement, tip_pose};
use vine_plan::{PoseOut, SegmentOut};

use crate::args::FkArgs;
use crate::output::{Table, emit, fixed};

#[derive(Serialize)]
struct BodyPoint {
    s_m: f64,
    x_m: f64,
    y_m: f64,
    phi_deg: f64,
}

#[derive(Serialize)]
struct FkReport {
    robot: String,
    segments: Vec<SegmentOut>,
    tip: PoseOut,
    approach_angle_deg: f64,
    body_length_m: f64,
    body_points: Vec<BodyPoint>,
}

/// Most body points `vine fk` lists.
const MAX_BODY_POINTS: f64 = 100_000.0;

pub fn run(a: FkArgs) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    let r = robot.tendon_offset;
    let segments: Vec<Segment> = if let Some(path) = &a.file {
        crate::output::note_input(path);
        vine_config::load_segments(path, r)?
    } else if !a.arcs.is_empty() {
        a.arcs.iter().map(|[t, l]| Segment::from_arc(Arc::new(*t, *l), r)).collect()
    } else {
        a.segments.iter().map(|[l, da, db]| Segment::new(*l, TendonDisplacement::new(*da, *db))).collect()
    };
    if segments.is_empty() {
        bail!("no segments: give --segment L,dA,dB (repeatable), --arc BEND,LENGTH or --file FILE");
    }
    // Check the shape is one this robot can hold: every segment possible and
    // the total within L_max.
    let (free, locked) = segments.split_last().expect("non-empty");
    if let Err(e) = RobotState::from_segments(locked.to_vec(), *free, &robot) {
        let which = segments
            .iter()
            .position(|s| vine_model::state::check_segment(s, robot.min_side_arc_ratio).is_err())
            .map(|i| format!("segment {i}: "))
            .unwrap_or_default();
        bail!("{which}{e} (robot {})", robot.name);
    }
    let arcs: Vec<Arc> = segments.iter().map(|s| s.arc(r)).collect();
    let tip = tip_pose(&arcs);
    let total = chain_length(&arcs);
    // Estimate the list before allocating it.
    let count = (total / a.step).ceil().max(1.0);
    if count > MAX_BODY_POINTS {
        bail!(
            "step: {} mm is not allowed; allowed: a step giving at most {} body points ({} mm or more for this {} mm body; this one gives {:.3e})",
            a.step * 1e3,
            MAX_BODY_POINTS,
            fixed(total / MAX_BODY_POINTS * 1e3, 4),
            fixed(total * 1e3, 1),
            count
        );
    }
    let n = count as usize;
    let body_points = (0..=n)
        .map(|i| {
            let s = (a.step * i as f64).min(total);
            let p = body_pose(&arcs, s).expect("non-empty chain");
            BodyPoint { s_m: s, x_m: p.x, y_m: p.y, phi_deg: p.phi.to_degrees() }
        })
        .collect();
    let report = FkReport {
        robot: robot.name.clone(),
        segments: segments.iter().map(|s| SegmentOut::of(s, r)).collect(),
        tip: tip.into(),
        approach_angle_deg: tip.phi.to_degrees(),
        body_length_m: total,
        body_points,
    };
    emit(&a.json, &report, || {
        let mut t = Table::new(&["#", "L mm", "dA mm", "dB mm", "bend deg", "ell mm", "kappa 1/m"]);
        for (i, s) in report.segments.iter().enumerate() {
            t.row(vec![
                i.to_string(),
                fixed(s.material_length_m * 1e3, 2),
                fixed(s.tendon_a_m * 1e3, 2),
                fixed(s.tendon_b_m * 1e3, 2),
                fixed(s.bend_deg, 2),
                fixed(s.neutral_length_m * 1e3, 2),
                fixed(s.curvature_per_m, 3),
            ]);
        }
        let mut b = Table::new(&["s mm", "x mm", "y mm", "phi deg"]);
        for p in &report.body_points {
            b.row(vec![fixed(p.s_m * 1e3, 1), fixed(p.x_m * 1e3, 2), fixed(p.y_m * 1e3, 2), fixed(p.phi_deg, 2)]);
        }
        format!(
            "robot {} (r = {} mm), {} segment(s), base first:\n{}\ntip: x = {} mm, y = {} mm, approach angle = {} deg\n\nbody points every {} mm:\n{}",
            report.robot,
            fixed(r * 1e3, 2),
            report.segments.len(),
            t.render(),
            fixed(tip.x * 1e3, 3),
            fixed(tip.y * 1e3, 3),
            fixed(report.approach_angle_deg, 3),
            fixed(a.step * 1e3, 1),
            b.render()
        )
    })
}
