//! Least squares with honest uncertainty: linear fits by SVD, nonlinear fits
//! by Levenberg-Marquardt, and for both the parameter covariance
//! sigma^2 (J^T J)^-1 with sigma^2 = SSR / (n - p), standard errors and
//! Student-t 95 % intervals.
//!
//! Identifiability is checked, not assumed: a design whose columns are
//! (nearly) collinear after scaling each to unit length is refused with the
//! names of the parameters involved, and a fit with no residual degrees of
//! freedom is refused (it would have no error estimate).

use nalgebra::{DMatrix, DVector, Dyn, Owned, U1, VecStorage};
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::FitError;

/// Singular values below this fraction of the largest (columns scaled to
/// unit length) mean the parameters cannot be told apart.
pub const COLLINEAR: f64 = 1e-8;

/// One fitted parameter: estimate, standard error and 95 % interval (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard error.
    pub stderr: f64,
    /// The two-sided 95 % interval, value -/+ t(0.975, dof) stderr.
    pub ci95: [f64; 2],
}

impl Estimate {
    /// An estimate with a Student-t interval on `dof` degrees of freedom.
    pub fn new(value: f64, stderr: f64, dof: usize) -> Self {
        let half = t975(dof) * stderr;
        Estimate { value, stderr, ci95: [value - half, value + half] }
    }

    /// The same estimate scaled by `k` (a unit change; k may be negative).
    pub fn scaled(self, k: f64) -> Self {
        let [a, b] = self.ci95;
        let (lo, hi) = if k >= 0.0 { (a * k, b * k) } else { (b * k, a * k) };
        Estimate { value: self.value * k, stderr: self.stderr * k.abs(), ci95: [lo, hi] }
    }

    /// Whether `truth` lies in the 95 % interval.
    pub fn covers(&self, truth: f64) -> bool {
        self.ci95[0] <= truth && truth <= self.ci95[1]
    }
}

/// The 97.5 % quantile of Student's t on `dof` degrees of freedom
/// (infinite for none).
pub fn t975(dof: usize) -> f64 {
    t_quantile(0.975, dof)
}

/// The `p` quantile of Student's t on `dof` degrees of freedom.
pub fn t_quantile(p: f64, dof: usize) -> f64 {
    if dof == 0 {
        return f64::INFINITY;
    }
    StudentsT::new(0.0, 1.0, dof as f64).map_or(f64::INFINITY, |t| t.inverse_cdf(p))
}

/// Two-sided p-value of a t statistic on `dof` degrees of freedom.
pub fn t_p_value(t: f64, dof: usize) -> f64 {
    if dof == 0 || !t.is_finite() {
        return if t.is_finite() { 1.0 } else { 0.0 };
    }
    StudentsT::new(0.0, 1.0, dof as f64).map_or(1.0, |d| 2.0 * (1.0 - d.cdf(t.abs())))
}

/// A least-squares fit: coefficients, covariance and residuals.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The fitted coefficients, in the order of the design's columns.
    pub coef: Vec<f64>,
    /// Their covariance sigma^2 (J^T J)^-1.
    pub cov: DMatrix<f64>,
    /// Residual variance SSR / dof.
    pub sigma2: f64,
    /// Residual degrees of freedom n - p.
    pub dof: usize,
    /// Residuals, observed minus fitted, in data order.
    pub residuals: Vec<f64>,
    /// Coefficient of determination 1 - SSR / SST (SST about the mean of
    /// the observations).
    pub r_squared: f64,
}

impl Fit {
    /// Coefficient `i` as an estimate.
    pub fn estimate(&self, i: usize) -> Estimate {
        Estimate::new(self.coef[i], self.cov[(i, i)].max(0.0).sqrt(), self.dof)
    }

    /// Root-mean-square residual sqrt(SSR / n).
    pub fn rms(&self) -> f64 {
        rms(&self.residuals)
    }
}

/// Distinct values (exactly equal values merge), ascending.
pub fn distinct(v: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = v.into_iter().collect();
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

/// sqrt(mean(r^2)); 0 for none.
pub fn rms(r: &[f64]) -> f64 {
    if r.is_empty() { 0.0 } else { (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt() }
}

fn r_squared(y: &[f64], residuals: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let sst: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    let ssr: f64 = residuals.iter().map(|r| r * r).sum();
    if sst > 0.0 {
        1.0 - ssr / sst
    } else if ssr == 0.0 {
        1.0
    } else {
        0.0
    }
}

/// The R factor of the QR decomposition of a tall matrix given a row at a
/// time (Householder on blocks of up to [`QR_BLOCK`] rows stacked under the R so
/// far), with the sums of squares of its columns. R^T R is the matrix's
/// J^T J and R has its singular values, so the checks and the covariance
/// below need R only: a fit holds no n x p matrix of its own.
pub struct RowQr {
    width: usize,
    /// The first `width` rows hold R; the rows below, the block being filled.
    block: DMatrix<f64>,
    filled: usize,
    rows: usize,
    sumsq: Vec<f64>,
}

/// Rows a [`RowQr`] takes between two factorisations.
pub const QR_BLOCK: usize = 256;

impl RowQr {
    /// An empty factorisation of a matrix `width` columns wide.
    pub fn new(width: usize) -> Self {
        Self::for_rows(width, QR_BLOCK)
    }

    /// An empty factorisation of a matrix `width` columns wide that will
    /// have about `rows` rows (a block no taller than needed).
    pub fn for_rows(width: usize, rows: usize) -> Self {
        let block = rows.clamp(1, QR_BLOCK);
        RowQr { width, block: DMatrix::zeros(width + block, width), filled: 0, rows: 0, sumsq: vec![0.0; width] }
    }

    /// Add a row (`width` values).
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.width);
        let at = self.width + self.filled;
        for (c, v) in row.iter().enumerate() {
            self.block[(at, c)] = *v;
            self.sumsq[c] += v * v;
        }
        self.filled += 1;
        self.rows += 1;
        if self.width + self.filled == self.block.nrows() {
            self.reduce();
        }
    }

    /// Fold the filled rows into R.
    fn reduce(&mut self) {
        if self.filled == 0 {
            return;
        }
        let w = self.width;
        let rows = w + self.filled;
        let r = self.block.rows(0, rows).clone_owned().qr().r();
        self.block.fill(0.0);
        self.block.view_mut((0, 0), (w, w)).copy_from(&r);
        self.filled = 0;
    }

    /// Rows added.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The Euclidean norm of every column.
    pub fn column_norms(&self) -> Vec<f64> {
        self.sumsq.iter().map(|s| s.sqrt()).collect()
    }

    /// R (`width` x `width`, upper triangular).
    pub fn r(mut self) -> DMatrix<f64> {
        self.reduce();
        let w = self.width;
        self.block.view((0, 0), (w, w)).clone_owned()
    }
}

/// Checks shared by both fits: enough points, and columns that can be told
/// apart. Returns (J^T J)^-1 from the SVD of the column-scaled R of J
/// (n rows, column norms `scale`), which has the singular values of the
/// column-scaled J.
fn inverse_normal(r: &DMatrix<f64>, scale: &[f64], n: usize, names: &[&str]) -> Result<DMatrix<f64>, FitError> {
    let p = r.ncols();
    if n <= p {
        return Err(FitError::TooFewPoints { points: n, parameters: p, names: names.join(", ") });
    }
    if let Some(c) = scale.iter().position(|s| !s.is_finite() || *s <= 0.0) {
        return Err(FitError::NotIdentifiable {
            names: names[c].to_string(),
            why: "the data do not depend on it (its column is zero)".into(),
        });
    }
    let mut scaled = r.clone();
    for (c, s) in scale.iter().enumerate() {
        scaled.column_mut(c).scale_mut(1.0 / s);
    }
    let svd = scaled.svd(false, true);
    let v_t = svd.v_t.as_ref().expect("V^T was asked for");
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin.is_nan() || smin <= COLLINEAR * smax {
        // The right singular vector of the smallest singular value names
        // the parameters that move together.
        let k = svd.singular_values.imin();
        let row = v_t.row(k);
        let involved: Vec<&str> = (0..p).filter(|&c| row[c].abs() > 0.1).map(|c| names[c]).collect();
        return Err(FitError::NotIdentifiable {
            names: involved.join(" and "),
            why: format!(
                "the data cannot tell them apart (columns collinear: condition number {:.1e})",
                smax / smin.max(f64::MIN_POSITIVE)
            ),
        });
    }
    // (J^T J)^-1 with J D^-1 = Q U S V^T (D the column scales):
    // D^-1 V S^-2 V^T D^-1.
    let s_inv2 = DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / (s * s)));
    let d_inv = DMatrix::from_diagonal(&DVector::from_iterator(p, scale.iter().map(|s| 1.0 / s)));
    let inv = &d_inv * (v_t.transpose() * s_inv2 * v_t) * &d_inv;
    Ok(inv)
}

/// (J^T J)^-1 of an n x p matrix through [`RowQr`].
fn inverse_normal_of(j: &DMatrix<f64>, names: &[&str]) -> Result<DMatrix<f64>, FitError> {
    let (n, p) = j.shape();
    let mut qr = RowQr::for_rows(p, n);
    let mut row = vec![0.0; p];
    for i in 0..n {
        for (c, v) in row.iter_mut().enumerate() {
            *v = j[(i, c)];
        }
        qr.push(&row);
    }
    let scale = qr.column_norms();
    inverse_normal(&qr.r(), &scale, n, names)
}

fn finish(coef: Vec<f64>, n: usize, p: usize, inv: DMatrix<f64>, y: &[f64], residuals: Vec<f64>) -> Fit {
    let dof = n - p;
    let ssr: f64 = residuals.iter().map(|r| r * r).sum();
    let sigma2 = ssr / dof as f64;
    Fit { coef, cov: inv * sigma2, sigma2, dof, r_squared: r_squared(y, &residuals), residuals }
}

/// Ordinary least squares y ~ X b. `names` label the columns in errors.
pub fn linear(x: &DMatrix<f64>, y: &[f64], names: &[&str]) -> Result<Fit, FitError> {
    assert_eq!(x.nrows(), y.len(), "one observation per design row");
    linear_rows(x.nrows(), x.ncols(), names, |i, row| {
        for (c, v) in row.iter_mut().enumerate() {
            *v = x[(i, c)];
        }
        y[i]
    })
}

/// Ordinary least squares of `n` observations on `p` columns, the design
/// given by rows: `row(i, x)` fills row i of the design into `x` and
/// returns observation i. The rows are asked for twice (the
/// factorisation, then the residuals); nothing of size n is held but the
/// residuals.
pub fn linear_rows(
    n: usize,
    p: usize,
    names: &[&str],
    row: impl Fn(usize, &mut [f64]) -> f64,
) -> Result<Fit, FitError> {
    assert_eq!(p, names.len(), "one name per column");
    if n <= p {
        return Err(FitError::TooFewPoints { points: n, parameters: p, names: names.join(", ") });
    }
    // [X | y], so R's last column holds Q^T y.
    let mut qr = RowQr::for_rows(p + 1, n);
    let mut x = vec![0.0; p + 1];
    let mut y_sum = 0.0;
    for i in 0..n {
        let y = row(i, &mut x[..p]);
        x[p] = y;
        y_sum += y;
        qr.push(&x);
    }
    let scale = qr.column_norms();
    let r_aug = qr.r();
    let r = r_aug.view((0, 0), (p, p)).clone_owned();
    let inv = inverse_normal(&r, &scale[..p], n, names)?;
    // X^T y = R^T (Q^T y).
    let qty = r_aug.view((0, p), (p, 1)).clone_owned();
    let b = &inv * (r.transpose() * qty);
    let coef: Vec<f64> = b.iter().copied().collect();
    let mean = y_sum / n as f64;
    let mut residuals = Vec::with_capacity(n);
    let mut sst = 0.0;
    for i in 0..n {
        let y = row(i, &mut x[..p]);
        let fitted: f64 = x[..p].iter().zip(&coef).map(|(a, b)| a * b).sum();
        residuals.push(y - fitted);
        sst += (y - mean) * (y - mean);
    }
    let dof = n - p;
    let ssr: f64 = residuals.iter().map(|r| r * r).sum();
    let sigma2 = ssr / dof as f64;
    let r_squared = if sst > 0.0 {
        1.0 - ssr / sst
    } else if ssr == 0.0 {
        1.0
    } else {
        0.0
    };
    Ok(Fit { coef, cov: inv * sigma2, sigma2, dof, residuals, r_squared })
}

/// A nonlinear least-squares model: residuals observed - model(p) and
/// their Jacobian with respect to the parameters (n x p; the derivative of
/// the *model*, so of -residual).
pub trait Model {
    /// Parameter names, for messages.
    fn names(&self) -> Vec<&'static str>;
    /// Observations.
    fn observed(&self) -> &[f64];
    /// Model values at `p`.
    fn predict(&self, p: &[f64]) -> Vec<f64>;
    /// d predict / d p (n x p).
    fn jacobian(&self, p: &[f64]) -> DMatrix<f64>;
}

struct Problem<'a, M: Model> {
    model: &'a M,
    p: DVector<f64>,
}

impl<M: Model> levenberg_marquardt::LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, M> {
    type ResidualStorage = VecStorage<f64, Dyn, U1>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let pred = self.model.predict(self.p.as_slice());
        let r: Vec<f64> = self.model.observed().iter().zip(&pred).map(|(y, m)| m - y).collect();
        r.iter().all(|v| v.is_finite()).then(|| DVector::from_vec(r))
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let j = self.model.jacobian(self.p.as_slice());
        j.iter().all(|v| v.is_finite()).then_some(j)
    }
}

/// When Levenberg-Marquardt stops (MINPACK's tests): the relative step
/// `xtol`, the relative reduction of the sum of squares `ftol`, the cosine
/// between the residuals and the Jacobian's columns `gtol`, and at most
/// `patience * (p + 1)` evaluations of the residuals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    /// Relative step.
    pub xtol: f64,
    /// Relative reduction of the sum of squares.
    pub ftol: f64,
    /// Orthogonality of the residuals to the Jacobian.
    pub gtol: f64,
    /// Evaluations allowed per parameter (plus one).
    pub patience: usize,
}

impl Stop {
    /// The model fits' tests: tight (a fit ends at the solution to rounding).
    pub const TIGHT: Stop = Stop { xtol: 1e-12, ftol: 1e-14, gtol: 1e-14, patience: 100 };
}

/// Fit `model` from the start `p0` by Levenberg-Marquardt, then the
/// covariance from the Jacobian at the solution.
pub fn nonlinear<M: Model>(model: &M, p0: &[f64]) -> Result<Fit, FitError> {
    nonlinear_with(model, p0, Stop::TIGHT)
}

/// [`nonlinear`] with the stopping tests `stop`: a run that ends on
/// `stop.patience` is a [`FitError::NoConvergence`].
pub fn nonlinear_with<M: Model>(model: &M, p0: &[f64], stop: Stop) -> Result<Fit, FitError> {
    let s = solve(model, p0, stop)?;
    if !s.converged {
        return Err(FitError::NoConvergence { names: model.names().join(", "), why: s.why });
    }
    fit_at(model, s.p)
}

/// Where a Levenberg-Marquardt run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// The best parameters it reached.
    pub p: Vec<f64>,
    /// Their sum of squared residuals.
    pub ssr: f64,
    /// Whether it met a convergence test (else it ran out of evaluations).
    pub converged: bool,
    /// Residual evaluations spent.
    pub evaluations: usize,
    /// The solver's reason for stopping.
    pub why: String,
}

/// Minimise `model`'s sum of squares from `p0` by Levenberg-Marquardt
/// under `stop`. A run that ends on its evaluations is a [`Solution`] that
/// has not converged (its parameters the best reached); a numerical failure
/// (residuals or Jacobian not finite) is a [`FitError::NoConvergence`].
pub fn solve<M: Model>(model: &M, p0: &[f64], stop: Stop) -> Result<Solution, FitError> {
    use levenberg_marquardt::TerminationReason;
    let names = model.names();
    let n = model.observed().len();
    if n <= p0.len() {
        return Err(FitError::TooFewPoints { points: n, parameters: p0.len(), names: names.join(", ") });
    }
    let problem = Problem { model, p: DVector::from_column_slice(p0) };
    let (solved, report) = levenberg_marquardt::LevenbergMarquardt::new()
        .with_xtol(stop.xtol)
        .with_ftol(stop.ftol)
        .with_gtol(stop.gtol)
        .with_patience(stop.patience)
        .minimize(problem);
    let converged = report.termination.was_successful();
    let why = format!("{:?}", report.termination);
    if !converged && report.termination != TerminationReason::LostPatience {
        return Err(FitError::NoConvergence { names: names.join(", "), why });
    }
    Ok(Solution {
        p: solved.p.iter().copied().collect(),
        ssr: 2.0 * report.objective_function,
        converged,
        evaluations: report.number_of_evaluations,
        why,
    })
}

/// The fit at parameters `p` (a solution): residuals and the covariance
/// sigma^2 (J^T J)^-1 from the Jacobian there.
pub fn fit_at<M: Model>(model: &M, p: Vec<f64>) -> Result<Fit, FitError> {
    let names = model.names();
    let n = model.observed().len();
    let inv = inverse_normal_of(&model.jacobian(&p), &names)?;
    let y = model.observed();
    let residuals: Vec<f64> = y.iter().zip(model.predict(&p)).map(|(y, m)| y - m).collect();
    let k = p.len();
    Ok(finish(p, n, k, inv, y, residuals))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_quantiles_match_tables() {
        // Standard table values.
        assert!((t975(1) - 12.706).abs() < 1e-3);
        assert!((t975(10) - 2.228).abs() < 1e-3);
        assert!((t975(1000) - 1.962).abs() < 1e-3);
        assert!(t975(0).is_infinite());
        assert!((t_p_value(2.228, 10) - 0.05).abs() < 1e-3);
    }

    /// y = 1 + 2x on x = 0, 1, 2, 3 with residuals +-0.1 worked by hand:
    /// y = [1.1, 2.9, 5.1, 6.9]; xbar 1.5, ybar 4, Sxx 5, Sxy 9.8, so
    /// slope 1.96, intercept 1.06; residuals [0.04, -0.12, 0.12, -0.04],
    /// SSR 0.032, sigma^2 0.016, se(slope) = sqrt(0.016 / 5).
    #[test]
    fn hand_computed_line() {
        let x = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let f = linear(&x, &[1.1, 2.9, 5.1, 6.9], &["a", "b"]).unwrap();
        assert!((f.coef[0] - 1.06).abs() < 1e-12, "{:?}", f.coef);
        assert!((f.coef[1] - 1.96).abs() < 1e-12);
        assert!((f.sigma2 - 0.016).abs() < 1e-12);
        assert!((f.estimate(1).stderr - (0.016f64 / 5.0).sqrt()).abs() < 1e-12);
        // se(intercept)^2 = sigma^2 (1/n + xbar^2 / Sxx).
        assert!((f.estimate(0).stderr - (0.016f64 * (0.25 + 2.25 / 5.0)).sqrt()).abs() < 1e-12);
        assert_eq!(f.dof, 2);
    }

    /// The row-by-row factorisation against the whole design at once
    /// (SVD of the column-scaled n x p matrix, as the fits did before they
    /// streamed rows): the same coefficients, covariance, residuals and
    /// R^2 to rounding, over several blocks of rows and badly scaled
    /// columns; and the same refusal of collinear columns.
    #[test]
    fn rows_by_blocks_agree_with_the_whole_design() {
        let mut rng = crate::synth::Noise::new(3);
        for (n, p) in [(3, 2), (257, 3), (1000, 3), (5 * QR_BLOCK + 7, 4)] {
            let x = DMatrix::from_fn(n, p, |i, c| match c {
                0 => 1.0,
                1 => 1e4 * (i as f64).sin(),
                2 => 1e-3 * rng.gauss(),
                _ => (i % 7) as f64,
            });
            let y: Vec<f64> = (0..n).map(|i| 2.0 + x[(i, 1)] * 3e-4 - x.row(i).sum() * 0.1 + rng.gauss()).collect();
            let f = linear(&x, &y, &["a", "b", "c", "d"][..p]).unwrap();
            // The whole design: scaled, SVD, (X^T X)^-1 X^T y.
            let scale: Vec<f64> = (0..p).map(|c| x.column(c).norm()).collect();
            let mut xs = x.clone();
            for (c, s) in scale.iter().enumerate() {
                xs.column_mut(c).scale_mut(1.0 / s);
            }
            let svd = xs.svd(true, true);
            let b_scaled = svd.solve(&DVector::from_column_slice(&y), 0.0).unwrap();
            let v_t = svd.v_t.as_ref().unwrap();
            let s_inv2 = DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / (s * s)));
            let d_inv = DMatrix::from_diagonal(&DVector::from_iterator(p, scale.iter().map(|s| 1.0 / s)));
            let inv = &d_inv * (v_t.transpose() * s_inv2 * v_t) * &d_inv;
            for (c, s) in scale.iter().enumerate() {
                let b = b_scaled[c] / s;
                assert!((f.coef[c] - b).abs() <= 1e-9 * b.abs().max(1e-9), "n {n} coef {c}: {} vs {b}", f.coef[c]);
                for d in 0..p {
                    let want = inv[(c, d)] * f.sigma2;
                    let tol = 1e-8 * (inv[(c, c)] * inv[(d, d)]).sqrt() * f.sigma2;
                    assert!((f.cov[(c, d)] - want).abs() <= tol, "n {n} cov {c},{d}");
                }
            }
            let fitted = &x * DVector::from_iterator(p, f.coef.iter().copied());
            for i in 0..n {
                assert!((f.residuals[i] - (y[i] - fitted[i])).abs() < 1e-9);
            }
            assert!((f.r_squared - r_squared(&y, &f.residuals)).abs() < 1e-12);
        }
        let x = DMatrix::from_fn(600, 3, |i, c| [1.0, i as f64, 2.0 * i as f64 - 5.0][c]);
        let y: Vec<f64> = (0..600).map(|i| i as f64).collect();
        let e = linear(&x, &y, &["u", "v", "w"]).unwrap_err().to_string();
        assert!(e.contains("cannot tell them apart"), "{e}");
    }

    #[test]
    fn collinear_columns_are_named() {
        let x = DMatrix::from_row_slice(3, 2, &[1.0, 2.0, 2.0, 4.0, 3.0, 6.0]);
        let e = linear(&x, &[1.0, 2.0, 3.0], &["mu", "C"]).unwrap_err();
        assert!(e.to_string().contains("mu and C"), "{e}");
    }

    #[test]
    fn too_few_points_is_refused() {
        let x = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 1.0, 1.0]);
        assert!(matches!(linear(&x, &[1.0, 2.0], &["a", "b"]), Err(FitError::TooFewPoints { .. })));
    }

    struct Exp {
        x: Vec<f64>,
        y: Vec<f64>,
    }
    impl Model for Exp {
        fn names(&self) -> Vec<&'static str> {
            vec!["a", "k"]
        }
        fn observed(&self) -> &[f64] {
            &self.y
        }
        fn predict(&self, p: &[f64]) -> Vec<f64> {
            self.x.iter().map(|x| p[0] * (-p[1] * x).exp()).collect()
        }
        fn jacobian(&self, p: &[f64]) -> DMatrix<f64> {
            DMatrix::from_fn(self.x.len(), 2, |i, c| {
                let e = (-p[1] * self.x[i]).exp();
                if c == 0 { e } else { -p[0] * self.x[i] * e }
            })
        }
    }

    #[test]
    fn nonlinear_recovers_noise_free_parameters() {
        let x: Vec<f64> = (0..10).map(|i| i as f64 * 0.3).collect();
        let y = x.iter().map(|x| 2.5 * (-0.7 * x).exp()).collect();
        let f = nonlinear(&Exp { x, y }, &[1.0, 0.1]).unwrap();
        assert!((f.coef[0] - 2.5).abs() < 1e-9 && (f.coef[1] - 0.7).abs() < 1e-9, "{:?}", f.coef);
    }
}
