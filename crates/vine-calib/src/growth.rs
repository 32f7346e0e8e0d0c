//! The growth law v = G (P - P_g) for P > P_g, else 0 (docs/MODEL.md
//! section 6; Blumenschein et al., 2017), fitted to growth rate measured
//! against body pressure.
//!
//! The model is a hinge: flat at zero below the threshold P_g, a line of
//! slope G above it. Both are fitted together by Levenberg-Marquardt
//! (parameters in mm/s/kPa and kPa, so the solver sees comparable
//! magnitudes), started from a straight line through the rows above the
//! median rate. The threshold's interval is the Wald interval from the
//! fit's covariance, which assumes the threshold lies among the pressures
//! measured: rows on both sides of it are needed for a trustworthy
//! interval, and the fit warns when there are none below it.

use nalgebra::DMatrix;

use crate::stats::{Estimate, Fit, Model, distinct, linear_rows, nonlinear};
use crate::{FitError, data};
use vine_model::units::number_text;

/// One measurement (SI): body pressure (Pa), growth rate (m/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Body pressure P (Pa).
    pub pressure: f64,
    /// Growth rate v (m/s).
    pub rate: f64,
}

/// The points of a growth table.
pub fn points(t: &data::Table) -> Vec<Point> {
    t.rows.iter().map(|r| Point { pressure: r.values[0], rate: r.values[1] }).collect()
}

/// A growth fit.
#[derive(Clone, Debug, PartialEq)]
pub struct GrowthFit {
    /// P_g (Pa), robot-file `growth.threshold_pressure`.
    pub threshold: Estimate,
    /// G (m/s per Pa), robot-file `growth.rate`.
    pub gain: Estimate,
    /// The fit: residuals (m/s, data order), R^2.
    pub fit: Fit,
    /// Warnings.
    pub warnings: Vec<String>,
}

impl GrowthFit {
    /// Model rate at `p` (m/s).
    pub fn rate(&self, p: f64) -> f64 {
        self.gain.value * (p - self.threshold.value).max(0.0)
    }
}

struct Hinge<'a> {
    pts: &'a [Point],
    y: Vec<f64>,
}

/// Parameters [G in mm/s/kPa, P_g in kPa]; observations in mm/s.
impl Model for Hinge<'_> {
    fn names(&self) -> Vec<&'static str> {
        vec!["growth.rate (G)", "growth.threshold_pressure (P_g)"]
    }
    fn observed(&self) -> &[f64] {
        &self.y
    }
    fn predict(&self, p: &[f64]) -> Vec<f64> {
        self.pts.iter().map(|q| p[0] * (q.pressure / 1e3 - p[1]).max(0.0)).collect()
    }
    fn jacobian(&self, p: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(self.pts.len(), 2, |i, c| {
            let above = self.pts[i].pressure / 1e3 - p[1];
            match (c, above > 0.0) {
                (0, true) => above,
                (1, true) => -p[0],
                _ => 0.0,
            }
        })
    }
}

/// Fit P_g and G to `points`.
pub fn fit(points: &[Point]) -> Result<GrowthFit, FitError> {
    let pressures = distinct(points.iter().map(|p| p.pressure));
    if pressures.len() < 2 {
        return Err(FitError::NotIdentifiable {
            names: "growth.threshold_pressure and growth.rate".into(),
            why: format!(
                "every row is at one pressure ({} kPa); the law needs two or more pressures above the threshold",
                number_text(pressures.first().copied().unwrap_or(0.0) / 1e3)
            ),
        });
    }
    // Start: a line through the rows at or above the median rate.
    let mut rates: Vec<f64> = points.iter().map(|p| p.rate).collect();
    rates.sort_by(f64::total_cmp);
    let median = rates[rates.len() / 2];
    drop(rates);
    let upper: Vec<&Point> = points.iter().filter(|p| p.rate >= median && p.rate > 0.0).collect();
    let (g0, pg0) = if distinct(upper.iter().map(|p| p.pressure)).len() >= 2 && upper.len() >= 3 {
        let line = linear_rows(upper.len(), 2, &["slope", "intercept"], |i, x| {
            x[0] = upper[i].pressure / 1e3;
            x[1] = 1.0;
            upper[i].rate * 1e3
        });
        match line {
            Ok(f) if f.coef[0] > 0.0 => (f.coef[0], -f.coef[1] / f.coef[0]),
            _ => (1.0, pressures[0] / 1e3),
        }
    } else {
        (1.0, pressures[0] / 1e3)
    };
    let hinge = Hinge { pts: points, y: points.iter().map(|p| p.rate * 1e3).collect() };
    let f = nonlinear(&hinge, &[g0, pg0])?;
    if f.coef[0] <= 0.0 {
        return Err(FitError::NotIdentifiable {
            names: "growth.rate (G)".into(),
            why: "the rate does not rise with pressure in these data (fitted G <= 0)".into(),
        });
    }
    let above = points.iter().filter(|p| p.pressure / 1e3 > f.coef[1]).count();
    if above < 2 {
        return Err(FitError::NotIdentifiable {
            names: "growth.rate (G)".into(),
            why: format!(
                "only {above} row{} above the fitted threshold; the slope needs two or more",
                if above == 1 { " is" } else { "s are" }
            ),
        });
    }
    let mut warnings = Vec::new();
    if !points.iter().any(|p| p.pressure / 1e3 < f.coef[1]) {
        warnings.push(
            "no row is below the fitted threshold: P_g is extrapolated from the line above it, and its interval assumes the law holds down to it".into(),
        );
    }
    // Rates far below zero are not the scatter of a stalled body.
    let sd = f.sigma2.sqrt() * 1e-3;
    let low: Vec<&Point> = points.iter().filter(|p| p.rate < -4.0 * sd).collect();
    if let Some(lowest) = low.iter().min_by(|a, b| a.rate.total_cmp(&b.rate)) {
        warnings.push(format!(
            "{} rate{} more than 4 residual standard deviations below zero (the lowest {} mm/s at {} kPa): the growth law has no retraction (was the tail wound back?)",
            low.len(),
            if low.len() == 1 { " lies" } else { "s lie" },
            number_text(lowest.rate * 1e3),
            number_text(lowest.pressure / 1e3)
        ));
    }
    let (gain, threshold) = (f.estimate(0).scaled(1e-6), f.estimate(1).scaled(1e3));
    let mut fit = f;
    fit.residuals.iter_mut().for_each(|r| *r *= 1e-3);
    Ok(GrowthFit { gain, threshold, fit, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_free_hinge_is_exact() {
        // G = 2 mm/s/kPa, P_g = 34.5 kPa.
        let pts: Vec<Point> = (0..17)
            .map(|i| {
                let p = 20e3 + 2.5e3 * i as f64;
                Point { pressure: p, rate: 2e-6 * (p - 34.5e3).max(0.0) }
            })
            .collect();
        let f = fit(&pts).unwrap();
        assert!((f.threshold.value - 34_500.0).abs() < 1e-6, "{:?}", f.threshold);
        assert!((f.gain.value - 2e-6).abs() < 1e-15, "{:?}", f.gain);
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
    }

    #[test]
    fn one_pressure_is_refused() {
        let pts = [Point { pressure: 40e3, rate: 0.01 }, Point { pressure: 40e3, rate: 0.011 }];
        let e = fit(&pts).unwrap_err().to_string();
        assert!(e.contains("one pressure") && e.contains("(40 kPa)"), "{e}");
    }
}
