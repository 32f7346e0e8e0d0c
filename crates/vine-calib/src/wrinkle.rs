//! The wrinkle model T = pi r^2 P / 2 - K (docs/MODEL.md section 5) fitted
//! to tendon tension measured against bend angle at several body pressures
//! (the paper's Section V-B and Fig. 8).
//!
//! - With the tendon offset r known (the robot's), the model is one
//!   parameter: T - pi r^2 P / 2 = -K, so K is the mean of
//!   pi r^2 P / 2 - T (ordinary least squares on a constant).
//! - With `fit_r`, T = a P - K is a straight line in P, fitted by least
//!   squares; r = sqrt(2 a / pi), its interval the image of a's interval
//!   (r is monotone in a) and its standard error by the delta method,
//!   se(a) / (pi r). This needs two or more pressures.
//! - The paper's claim that tension does not depend on the bend angle is
//!   tested by adding a slope in angle to the same model: its t statistic,
//!   two-sided p-value and a verdict at the 5 % level.

use serde::Serialize;

use crate::stats::{Estimate, Fit, distinct, linear_rows, t_p_value};
use crate::{FitError, data};
use vine_model::units::number_text;

/// One measurement (SI): body pressure (Pa), bend angle (rad), tendon
/// tension (N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Body pressure P (Pa).
    pub pressure: f64,
    /// Bend angle (rad).
    pub angle: f64,
    /// Tendon tension T (N).
    pub tension: f64,
}

/// The points of a wrinkle table.
pub fn points(t: &data::Table) -> Vec<Point> {
    t.rows.iter().map(|r| Point { pressure: r.values[0], angle: r.values[1], tension: r.values[2] }).collect()
}

/// The test of tension's independence of angle: the slope of tension in
/// angle once the pressure model is accounted for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct AngleTest {
    /// The slope dT/d(angle) (N/rad).
    pub slope: Estimate,
    /// Its t statistic slope / se; `None` when it is unbounded (a slope
    /// with no scatter about it, p = 0).
    pub t: Option<f64>,
    /// Two-sided p-value on `dof` degrees of freedom.
    pub p_value: f64,
    /// Residual degrees of freedom.
    pub dof: usize,
    /// Whether the data are consistent with no dependence (p >= 0.05).
    pub independent: bool,
}

/// A wrinkle fit.
#[derive(Clone, Debug, PartialEq)]
pub struct WrinkleFit {
    /// K (N), robot-file `wrinkle.offset`.
    pub offset: Estimate,
    /// r (m), robot-file `body.tendon_offset`, when fitted.
    pub tendon_offset: Option<Estimate>,
    /// The r the model used (fitted or given).
    pub r: f64,
    /// The least-squares fit: residuals (N, data order), R^2, dof.
    pub fit: Fit,
    /// The angle-independence test (none when every angle is the same).
    pub angle_test: Option<AngleTest>,
    /// The distinct pressures (Pa), ascending.
    pub pressures: Vec<f64>,
    /// Warnings about weakly identified parameters.
    pub warnings: Vec<String>,
}

impl WrinkleFit {
    /// Model tension at pressure `p` (N).
    pub fn tension(&self, p: f64) -> f64 {
        vine_model::statics::wrinkle_tension(self.r, p, self.offset.value)
    }
}

/// Fit K (and r when `fit_r`) to `points`; `r` is the tendon offset to use
/// when it is not fitted (m).
pub fn fit(points: &[Point], r: f64, fit_r: bool) -> Result<WrinkleFit, FitError> {
    let n = points.len();
    let pressures = distinct(points.iter().map(|p| p.pressure));
    let mut warnings = Vec::new();
    let half_area = |r: f64| core::f64::consts::PI * r * r / 2.0;
    let (offset, tendon_offset, r_used, fit) = if fit_r {
        if pressures.len() < 2 {
            return Err(FitError::NotIdentifiable {
                names: "body.tendon_offset (r)".into(),
                why: format!(
                    "every row is at one pressure ({} kPa); fitting r needs two or more pressures",
                    number_text(pressures[0] / 1e3)
                ),
            });
        }
        let f = linear_rows(n, 2, &["body.tendon_offset (r)", "wrinkle.offset (K)"], |i, x| {
            x[0] = points[i].pressure;
            x[1] = -1.0;
            points[i].tension
        })?;
        let a = f.estimate(0);
        if a.value <= 0.0 {
            return Err(FitError::NotIdentifiable {
                names: "body.tendon_offset (r)".into(),
                why: "tension does not grow with pressure in these data (fitted slope <= 0)".into(),
            });
        }
        let r = (a.value / half_area(1.0)).sqrt();
        let r_of = |a: f64| if a > 0.0 { (a / half_area(1.0)).sqrt() } else { 0.0 };
        let r_est = Estimate {
            value: r,
            stderr: a.stderr / (core::f64::consts::PI * r),
            ci95: [r_of(a.ci95[0]), r_of(a.ci95[1])],
        };
        if a.ci95[0] <= 0.0 {
            warnings.push("the interval of r reaches 0: the pressures span too little to pin r down".into());
        }
        (f.estimate(1), Some(r_est), r, f)
    } else {
        let f = linear_rows(n, 1, &["wrinkle.offset (K)"], |i, x| {
            x[0] = -1.0;
            points[i].tension - half_area(r) * points[i].pressure
        })?;
        (f.estimate(0), None, r, f)
    };
    // R^2 against the tension itself (the fit above may be on a shifted
    // response), so it says how much of the tension's spread the model
    // explains.
    let mean = points.iter().map(|p| p.tension).sum::<f64>() / n as f64;
    let sst: f64 = points.iter().map(|p| (p.tension - mean) * (p.tension - mean)).sum();
    let ssr: f64 = fit.residuals.iter().map(|e| e * e).sum();
    let fit = Fit { r_squared: if sst > 0.0 { 1.0 - ssr / sst } else { fit.r_squared }, ..fit };

    let angles = distinct(points.iter().map(|p| p.angle));
    let angle_test = if angles.len() < 2 {
        warnings.push("every row is at one bend angle: independence of angle cannot be tested".into());
        None
    } else {
        let names: &[&str] = if fit_r { &["r", "K", "angle slope"] } else { &["K", "angle slope"] };
        let test = if fit_r {
            linear_rows(n, 3, names, |i, x| {
                x.copy_from_slice(&[points[i].pressure, -1.0, points[i].angle]);
                points[i].tension
            })
        } else {
            linear_rows(n, 2, names, |i, x| {
                x.copy_from_slice(&[-1.0, points[i].angle]);
                points[i].tension - half_area(r) * points[i].pressure
            })
        };
        match test {
            Ok(f) => {
                let slope = f.estimate(names.len() - 1);
                let t = if slope.stderr > 0.0 {
                    slope.value / slope.stderr
                } else if slope.value == 0.0 {
                    0.0
                } else {
                    f64::INFINITY.copysign(slope.value)
                };
                let p_value = t_p_value(t, f.dof);
                let t = t.is_finite().then_some(t);
                Some(AngleTest { slope, t, p_value, dof: f.dof, independent: p_value >= 0.05 })
            }
            Err(e) => {
                warnings.push(format!("the angle test could not be made: {e}"));
                None
            }
        }
    };
    if fit_r && pressures.len() == 2 {
        warnings.push("only two pressures: the straight-line model in pressure cannot be checked".into());
    }
    if n < 3 * (1 + fit_r as usize) {
        warnings.push(format!("only {n} points: the intervals rest on few degrees of freedom"));
    }
    Ok(WrinkleFit { offset, tendon_offset, r: r_used, fit, angle_test, pressures, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(p_kpa: f64, deg: f64, t: f64) -> Point {
        Point { pressure: p_kpa * 1e3, angle: deg.to_radians(), tension: t }
    }

    /// r = 16 mm, K = 3 N: the model's known answer at 28 kPa is 8.26 N
    /// (docs/MODEL.md section 5); noise-free data give K exactly.
    #[test]
    fn noise_free_data_give_k_exactly() {
        let r = 0.016;
        let pts: Vec<Point> = [14.0, 28.0, 41.0]
            .iter()
            .flat_map(|p| [5.0, 15.0, 25.0].map(|a| pt(*p, a, vine_model::statics::wrinkle_tension(r, p * 1e3, 3.0))))
            .collect();
        let f = fit(&pts, r, false).unwrap();
        assert!((f.offset.value - 3.0).abs() < 1e-12, "{:?}", f.offset);
        assert!(f.offset.stderr < 1e-12);
        let g = fit(&pts, 0.02, true).unwrap();
        assert!((g.tendon_offset.unwrap().value - r).abs() < 1e-12);
        assert!((g.offset.value - 3.0).abs() < 1e-9);
        assert!((f.tension(28e3) - 8.26).abs() < 0.01);
    }

    /// With r known, K is the mean of pi r^2 P / 2 - T: by hand for three
    /// points at one pressure, pi 0.016^2 28000 / 2 = 11.2594 N, tensions
    /// 8, 8.5, 9 give K = 11.2594 - 8.5, s = 0.5, se = 0.5 / sqrt(3).
    #[test]
    fn hand_computed_mean() {
        let pts = [pt(28.0, 5.0, 8.0), pt(28.0, 10.0, 8.5), pt(28.0, 15.0, 9.0)];
        let f = fit(&pts, 0.016, false).unwrap();
        let a = core::f64::consts::PI * 0.016f64.powi(2) * 28_000.0 / 2.0;
        assert!((f.offset.value - (a - 8.5)).abs() < 1e-12);
        assert!((f.offset.stderr - 0.5 / 3f64.sqrt()).abs() < 1e-12);
        // t(0.975, 2) = 4.302653.
        assert!((f.offset.ci95[1] - f.offset.value - 4.302653 * 0.5 / 3f64.sqrt()).abs() < 1e-5);
        // Tension rises 1 N over 10 deg: the angle test sees it.
        let test = f.angle_test.unwrap();
        assert!((test.slope.value - 0.1 / 1f64.to_radians()).abs() < 1e-9);
        assert_eq!(test.dof, 1);
    }

    #[test]
    fn one_pressure_cannot_fit_r() {
        let pts = [pt(28.0, 5.0, 8.0), pt(28.0, 10.0, 8.5), pt(28.0, 15.0, 9.0)];
        let e = fit(&pts, 0.016, true).unwrap_err().to_string();
        assert!(e.contains("body.tendon_offset") && e.contains("one pressure"), "{e}");
    }
}
