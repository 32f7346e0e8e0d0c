//! Locking friction fitted to slip-force measurements (the paper's Section
//! V-C and Fig. 9): force per locking-body length
//!
//! ```text
//! f = pi d_l (mu P_l + C) g(kappa)
//! ```
//!
//! (docs/MODEL.md section 5, F_f over the contact length), with d_l the
//! locking body's diameter.
//!
//! - **Straight guides** (curvature exactly 0, where g = 1): f / (pi d_l) =
//!   mu P_l + C is a straight line in P_l, fitted by least squares, as the
//!   paper fitted its straight data. These are the reported mu and C.
//! - **Curvature**: g(kappa) has two forms, fitted jointly with mu and C to
//!   every row by Levenberg-Marquardt (so beta's interval carries mu's and
//!   C's uncertainty):
//!   - `linear`, g = max(0, 1 - beta |kappa|): vine's model, the one a robot
//!     file's `locking.curvature_beta` sets;
//!   - `exponential`, g = exp(-beta |kappa|): the same slope at kappa = 0,
//!     flattening on tight curves (contact never vanishes).
//!
//!   The form with the lower AIC (n ln(SSR / n) + 2 p; both have 3
//!   parameters, so this is the lower SSR) is the one the data prefer. A
//!   robot file can only hold the linear form's beta, so that is what is
//!   written; the report says when the data prefer the other.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::stats::{Estimate, Fit, Model, distinct, linear_rows, nonlinear};
use crate::{FitError, data};
use vine_model::units::number_text;

/// One measurement (SI): locking pressure (Pa), guide curvature (1/m),
/// slip force per body length (N/m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Locking pressure P_l (Pa).
    pub pressure: f64,
    /// Guide curvature kappa (1/m).
    pub curvature: f64,
    /// Slip force per length (N/m).
    pub force_per_length: f64,
}

/// The points of a friction table.
pub fn points(t: &data::Table) -> Vec<Point> {
    t.rows
        .iter()
        .map(|r| Point { pressure: r.values[0], curvature: r.values[1], force_per_length: r.values[2] })
        .collect()
}

/// A form of the curvature derating g(kappa).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Form {
    /// g = max(0, 1 - beta |kappa|), vine's model.
    Linear,
    /// g = exp(-beta |kappa|).
    Exponential,
}

impl Form {
    /// Both forms, vine's first.
    pub const ALL: [Form; 2] = [Form::Linear, Form::Exponential];

    /// g(kappa) for `beta` (m).
    pub fn g(self, beta: f64, kappa: f64) -> f64 {
        match self {
            Form::Linear => vine_model::statics::curvature_factor(beta, kappa),
            Form::Exponential => (-beta * kappa.abs()).exp(),
        }
    }

    /// dg / dbeta.
    fn dg(self, beta: f64, kappa: f64) -> f64 {
        let k = kappa.abs();
        match self {
            Form::Linear => {
                if 1.0 - beta * k > 0.0 {
                    -k
                } else {
                    0.0
                }
            }
            Form::Exponential => -k * (-beta * k).exp(),
        }
    }

    /// The form's name.
    pub fn name(self) -> &'static str {
        match self {
            Form::Linear => "linear",
            Form::Exponential => "exponential",
        }
    }
}

/// The joint fit of one form to every row.
#[derive(Clone, Debug, PartialEq)]
pub struct CurvatureFit {
    /// The form.
    pub form: Form,
    /// beta (m).
    pub beta: Estimate,
    /// mu of the joint fit.
    pub mu: Estimate,
    /// C of the joint fit (Pa).
    pub c: Estimate,
    /// The fit: residuals (N/m, data order), R^2.
    pub fit: Fit,
    /// AIC = n ln(SSR / n) + 2 p.
    pub aic: f64,
}

/// A friction fit.
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionFit {
    /// mu from the straight rows, robot-file `locking.friction_mu`.
    pub mu: Estimate,
    /// C from the straight rows (Pa), robot-file `locking.friction_c`.
    pub c: Estimate,
    /// The straight-line fit: residuals (N/m, straight rows in order).
    pub straight: Fit,
    /// Indices (into the points) of the straight rows.
    pub straight_rows: Vec<usize>,
    /// The curvature forms fitted (none without curved rows), vine's
    /// linear form first.
    pub curvature: Vec<CurvatureFit>,
    /// The form the data prefer (lower AIC), if any was fitted.
    pub preferred: Option<Form>,
    /// The locking body's diameter used (m).
    pub body_diameter: f64,
    /// Distinct curvatures (1/m), ascending.
    pub curvatures: Vec<f64>,
    /// Warnings.
    pub warnings: Vec<String>,
}

impl FrictionFit {
    /// The linear form's fit (vine's model), if curved rows were fitted.
    pub fn linear(&self) -> Option<&CurvatureFit> {
        self.curvature.iter().find(|c| c.form == Form::Linear)
    }

    /// Straight-guide model force per length at `p` (N/m).
    pub fn straight_model(&self, p: f64) -> f64 {
        core::f64::consts::PI * self.body_diameter * (self.mu.value * p + self.c.value)
    }
}

struct Joint<'a> {
    pts: &'a [Point],
    y: &'a [f64],
    form: Form,
    d: f64,
}

/// Parameters [mu, C in kPa, beta in cm]: comparable magnitudes for the
/// solver. Observations in N/cm.
impl Model for Joint<'_> {
    fn names(&self) -> Vec<&'static str> {
        vec!["locking.friction_mu", "locking.friction_c", "locking.curvature_beta"]
    }
    fn observed(&self) -> &[f64] {
        self.y
    }
    fn predict(&self, p: &[f64]) -> Vec<f64> {
        let (mu, c, beta) = (p[0], p[1] * 1e3, p[2] * 1e-2);
        self.pts
            .iter()
            .map(|q| core::f64::consts::PI * self.d * (mu * q.pressure + c) * self.form.g(beta, q.curvature) / 100.0)
            .collect()
    }
    fn jacobian(&self, p: &[f64]) -> DMatrix<f64> {
        let (mu, c, beta) = (p[0], p[1] * 1e3, p[2] * 1e-2);
        let k = core::f64::consts::PI * self.d / 100.0;
        DMatrix::from_fn(self.pts.len(), 3, |i, col| {
            let q = &self.pts[i];
            let g = self.form.g(beta, q.curvature);
            match col {
                0 => k * q.pressure * g,
                1 => k * 1e3 * g,
                _ => k * (mu * q.pressure + c) * self.form.dg(beta, q.curvature) * 1e-2,
            }
        })
    }
}

/// Fit mu and C to the straight rows and each curvature form to all rows;
/// `body_diameter` is the locking body's diameter d_l (m).
pub fn fit(points: &[Point], body_diameter: f64) -> Result<FrictionFit, FitError> {
    let area = core::f64::consts::PI * body_diameter;
    let straight: Vec<usize> = (0..points.len()).filter(|&i| points[i].curvature == 0.0).collect();
    let mut warnings = Vec::new();
    let curvatures = distinct(points.iter().map(|p| p.curvature.abs()));
    if straight.is_empty() {
        return Err(FitError::NotIdentifiable {
            names: "locking.friction_mu and locking.friction_c".into(),
            why: "no row is on a straight guide (curvature 0); mu and C are fitted there".into(),
        });
    }
    let sp = distinct(straight.iter().map(|&i| points[i].pressure));
    if sp.len() < 2 {
        return Err(FitError::NotIdentifiable {
            names: "locking.friction_mu and locking.friction_c".into(),
            why: format!(
                "every straight-guide row is at one locking pressure ({} kPa); two or more are needed",
                number_text(sp[0] / 1e3)
            ),
        });
    }
    let mut straight_fit = linear_rows(straight.len(), 2, &["locking.friction_mu", "locking.friction_c"], |i, x| {
        let p = &points[straight[i]];
        x[0] = p.pressure;
        x[1] = 1.0;
        p.force_per_length / area
    })?;
    let mu = straight_fit.estimate(0);
    let c = straight_fit.estimate(1);
    // Back to N/m for residuals.
    straight_fit.residuals.iter_mut().for_each(|r| *r *= area);
    if sp.len() == 2 {
        warnings.push("only two straight-guide pressures: the straight-line model cannot be checked".into());
    }

    let mut curvature = Vec::new();
    if curvatures.len() < 2 {
        warnings.push("no curved-guide rows: the curvature derating beta is not fitted".into());
    } else {
        let y: Vec<f64> = points.iter().map(|p| p.force_per_length / 100.0).collect();
        for form in Form::ALL {
            // Start: mu and C from the straight fit; beta from the mean
            // loss on curved rows (g ~ 1 - beta kappa near 0).
            let mut num = 0.0;
            let mut den = 0.0;
            for p in points.iter().filter(|p| p.curvature != 0.0) {
                let s = area * (mu.value * p.pressure + c.value);
                if s > 0.0 {
                    num += (1.0 - p.force_per_length / s) * p.curvature.abs();
                    den += p.curvature * p.curvature;
                }
            }
            let beta0 =
                if den > 0.0 { (num / den).clamp(0.0, 0.9 / curvatures.last().copied().unwrap_or(1.0)) } else { 0.0 };
            let model = Joint { pts: points, y: &y, form, d: body_diameter };
            match nonlinear(&model, &[mu.value, c.value / 1e3, beta0 * 1e2]) {
                Ok(mut fit) => {
                    let n = points.len() as f64;
                    let ssr: f64 = fit.residuals.iter().map(|r| r * r).sum();
                    let aic = n * (ssr.max(f64::MIN_POSITIVE) / n).ln() + 2.0 * 3.0;
                    let (mu, c, beta) = (fit.estimate(0), fit.estimate(1).scaled(1e3), fit.estimate(2).scaled(1e-2));
                    // Back to N/m.
                    fit.residuals.iter_mut().for_each(|r| *r *= 100.0);
                    curvature.push(CurvatureFit { form, beta, mu, c, fit, aic });
                }
                Err(e) => warnings.push(format!("the {} form could not be fitted: {e}", form.name())),
            }
        }
    }
    let preferred = curvature.iter().min_by(|a, b| a.aic.total_cmp(&b.aic)).map(|c| c.form);
    if preferred == Some(Form::Exponential) {
        warnings.push(
            "the data prefer the exponential derating; the robot file holds the linear form's beta, vine's model"
                .into(),
        );
    }
    Ok(FrictionFit {
        mu,
        c,
        straight: straight_fit,
        straight_rows: straight,
        curvature,
        preferred,
        body_diameter,
        curvatures,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(p: f64, k: f64, beta: f64) -> f64 {
        core::f64::consts::PI * 0.011 * (0.594 * p + 3760.0) * Form::Linear.g(beta, k)
    }

    #[test]
    fn noise_free_data_give_the_paper_values() {
        let pts: Vec<Point> = [0.0, 5.0, 10.0, 20.1]
            .iter()
            .flat_map(|k| {
                [0.0, 10e3, 20e3, 34.5e3].map(|p| Point {
                    pressure: p,
                    curvature: *k,
                    force_per_length: model(p, *k, 0.0199),
                })
            })
            .collect();
        let f = fit(&pts, 0.011).unwrap();
        assert!((f.mu.value - 0.594).abs() < 1e-10, "{:?}", f.mu);
        assert!((f.c.value - 3760.0).abs() < 1e-6, "{:?}", f.c);
        let lin = f.linear().unwrap();
        assert!((lin.beta.value - 0.0199).abs() < 1e-9, "{:?}", lin.beta);
        assert_eq!(f.preferred, Some(Form::Linear));
    }

    /// Two straight points: the line through them, by hand.
    /// f/(pi d) at 0 kPa = C, at 10 kPa = 10000 mu + C.
    #[test]
    fn hand_computed_line_through_straight_points() {
        let a = core::f64::consts::PI * 0.011;
        let pts = [
            Point { pressure: 0.0, curvature: 0.0, force_per_length: a * 4000.0 },
            Point { pressure: 10e3, curvature: 0.0, force_per_length: a * 10000.0 },
            Point { pressure: 20e3, curvature: 0.0, force_per_length: a * 15000.0 },
        ];
        // Least squares through (0, 4000), (1e4, 1e4), (2e4, 1.5e4):
        // slope = Sxy / Sxx = (1e4 * 5500 ... ) by hand: xbar 1e4, ybar
        // 9666.67; Sxy = (-1e4)(-5666.67) + 0 + (1e4)(5333.33) = 1.1e8,
        // Sxx = 2e8, so mu = 0.55 and C = 9666.67 - 5500 = 4166.67.
        let f = fit(&pts, 0.011).unwrap();
        assert!((f.mu.value - 0.55).abs() < 1e-12);
        assert!((f.c.value - 4166.666666666667).abs() < 1e-8);
    }

    #[test]
    fn one_straight_pressure_is_refused() {
        let pts = [
            Point { pressure: 10e3, curvature: 0.0, force_per_length: 300.0 },
            Point { pressure: 10e3, curvature: 0.0, force_per_length: 310.0 },
            Point { pressure: 10e3, curvature: 5.0, force_per_length: 280.0 },
        ];
        let e = fit(&pts, 0.011).unwrap_err().to_string();
        assert!(e.contains("one locking pressure"), "{e}");
    }
}
