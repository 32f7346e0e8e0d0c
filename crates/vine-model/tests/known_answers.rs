//! The known answers of docs/MODEL.md, sections 3 and 5.

use core::f64::consts::{FRAC_PI_2, PI};
use vine_model::statics::{span_hold, wrinkle_tension};
use vine_model::{Arc, RobotParams, Segment, TendonDisplacement, tip_pose};

#[test]
fn quarter_circle_reaches_two_over_pi() {
    let tip = tip_pose(&[Arc::new(FRAC_PI_2, 1.0)]);
    assert!((tip.x - 2.0 / PI).abs() < 1e-15);
    assert!((tip.y - 2.0 / PI).abs() < 1e-15);
    assert!((tip.phi.to_degrees() - 90.0).abs() < 1e-12);
}

#[test]
fn straight_metre_after_quarter_circle_moves_tip_plus_x() {
    let a = tip_pose(&[Arc::new(FRAC_PI_2, 1.0)]);
    let b = tip_pose(&[Arc::new(FRAC_PI_2, 1.0), Arc::new(0.0, 1.0)]);
    assert!((b.x - a.x - 1.0).abs() < 1e-15);
    assert!((b.y - a.y).abs() < 1e-15);
}

#[test]
fn quarter_circle_from_tendons() {
    // theta = (dA - dB)/(2r) = pi/2 with dB = -pi r; ell = L + dB/2 = 1 m.
    let r = 0.016;
    let db = -PI * r;
    let seg = Segment::new(1.0 - db / 2.0, TendonDisplacement::new(0.0, db));
    let arc = seg.arc(r);
    assert!((arc.bend - FRAC_PI_2).abs() < 1e-15);
    assert!((arc.length - 1.0).abs() < 1e-15);
    assert!((arc.curvature() - FRAC_PI_2).abs() < 1e-14);
}

#[test]
fn max_curvature_is_one_over_three_r() {
    let p = RobotParams::ucsb2021();
    assert!((p.max_curvature() - 1.0 / (3.0 * p.tendon_offset)).abs() < 1e-12);
    assert!((p.max_curvature() - 20.8).abs() < 0.05);
    // A segment at the limit has that curvature.
    let l = 0.1;
    let seg = Segment::new(l, TendonDisplacement::new(0.0, -(1.0 - p.min_side_arc_ratio) * l));
    assert!((seg.curvature(p.tendon_offset) - p.max_curvature()).abs() < 1e-12);
}

#[test]
fn wrinkle_tension_at_28_kpa() {
    let t = wrinkle_tension(0.016, 28e3, 3.0);
    assert!((t - 8.26).abs() < 0.005, "{t}");
}

#[test]
fn discussion_hold_example() {
    // 15 deg over a 2 cm span at 28 kPa: ~8 N, ~4 N/cm, 13.1 1/m, ~20.9 kPa.
    let h = span_hold(&RobotParams::ucsb2021(), 28e3, 15f64.to_radians(), 0.02, None);
    assert!((h.required_tension - 8.26).abs() < 0.01);
    assert!((h.tension_per_length / 100.0 - 4.13).abs() < 0.01);
    assert!((h.curvature - 13.1).abs() < 0.05);
    let pl = h.min_locking_pressure.unwrap() / 1e3;
    assert!((pl - 20.9).abs() < 0.05, "{pl}");
}
