//! `vine hold`: the Discussion's calculator.

use anyhow::Result;
use serde::Serialize;
use vine_model::statics::span_hold;

use crate::args::HoldArgs;
use crate::output::{emit, sig3};

#[derive(Serialize)]
struct HoldReport {
    robot: String,
    main_pressure_kpa: f64,
    bend_deg: f64,
    span_m: f64,
    locking_pressure_kpa: Option<f64>,
    wrinkle_tension_n: f64,
    required_tension_n: f64,
    tension_per_length_n_per_cm: f64,
    span_curvature_per_m: f64,
    available_friction_n: Option<f64>,
    margin_n: Option<f64>,
    holds: Option<bool>,
    min_locking_pressure_kpa: Option<f64>,
    max_locking_pressure_kpa: f64,
}

pub fn run(a: HoldArgs) -> Result<()> {
    let (robot, _) = super::load_robot(&a.robot)?;
    // The span is the inner side arc of a locked segment; the tightest the
    // tendons make it is (1 - rho) L over rho L at bend (1 - rho) L / 2r.
    let rho = robot.min_side_arc_ratio;
    let max_kappa = (1.0 - rho) / (2.0 * robot.tendon_offset * rho);
    let kappa = a.bend.abs() / a.span;
    if kappa > max_kappa * (1.0 + 1e-9) {
        anyhow::bail!(
            "bend: {} deg over a {} mm span is not allowed; allowed: a span curvature of at most {} 1/m for robot {} \
             ((1 - rho) / (2 r rho), the tendon fully shortened); this is {} 1/m",
            sig3(a.bend.to_degrees()),
            sig3(a.span * 1e3),
            sig3(max_kappa),
            robot.name,
            sig3(kappa)
        );
    }
    let h = span_hold(&robot, a.pressure, a.bend, a.span, a.locking_pressure);
    let report = HoldReport {
        robot: robot.name.clone(),
        main_pressure_kpa: a.pressure / 1e3,
        bend_deg: a.bend.to_degrees(),
        span_m: a.span,
        locking_pressure_kpa: a.locking_pressure.map(|p| p / 1e3),
        wrinkle_tension_n: h.wrinkle_tension,
        required_tension_n: h.required_tension,
        tension_per_length_n_per_cm: h.tension_per_length / 100.0,
        span_curvature_per_m: h.curvature,
        available_friction_n: h.available_friction,
        margin_n: h.margin,
        holds: h.holds(),
        min_locking_pressure_kpa: h.min_locking_pressure.map(|p| p / 1e3),
        max_locking_pressure_kpa: robot.max_locking_pressure / 1e3,
    };
    emit(&a.json, &report, || {
        let mut s = format!(
            "hold check: {} deg bend over a {} mm span at {} kPa main pressure (robot {})\n",
            sig3(report.bend_deg),
            sig3(a.span * 1e3),
            sig3(report.main_pressure_kpa),
            report.robot
        );
        let mut line = |k: &str, v: String| s.push_str(&format!("  {k:<24} {v}\n"));
        line("wrinkle tension T_w", format!("{} N", sig3(h.wrinkle_tension)));
        line("required tension", format!("{} N", sig3(h.required_tension)));
        line("tension per length", format!("{} N/cm", sig3(report.tension_per_length_n_per_cm)));
        line("span curvature", format!("{} 1/m", sig3(h.curvature)));
        match report.min_locking_pressure_kpa {
            Some(p) => {
                let note = if p > report.max_locking_pressure_kpa {
                    format!(" (above the robot's {} kPa limit)", sig3(report.max_locking_pressure_kpa))
                } else {
                    String::new()
                };
                line("min locking pressure", format!("{} kPa{note}", sig3(p)))
            }
            None => line("min locking pressure", "none holds (no contact left at this curvature)".into()),
        }
        if let (Some(pl), Some(f), Some(m)) = (report.locking_pressure_kpa, h.available_friction, h.margin) {
            line("at locking pressure", format!("{} kPa", sig3(pl)));
            line("available friction", format!("{} N", sig3(f)));
            line("margin", format!("{} N ({})", sig3(m), if m >= 0.0 { "holds" } else { "slips" }));
        }
        s
    })
}
