//! Calibration: fit vine's models to a lab's own measurements.
//!
//! - [`wrinkle`]: the wrinkle offset K (and the tendon offset r) of
//!   T = pi r^2 P / 2 - K, with a test of the paper's claim that tension
//!   does not depend on the bend angle;
//! - [`friction`]: mu and C of the locking friction on straight guides, and
//!   the curvature derating g(kappa) (two forms, chosen by AIC);
//! - [`growth`]: the threshold pressure P_g and gain G of the growth law;
//! - [`shape`]: piecewise-constant-curvature segments fitted to tracked
//!   markers, and the comparison of a tracked shape with a prediction;
//! - [`data`]: the CSV files (units in the header) and [`synth`]: sample
//!   data generated from the models with stated noise.
//!
//! Every fit gives estimates with standard errors and 95 % intervals
//! ([`stats::Estimate`]), R^2 and residuals, and refuses data that cannot
//! identify a parameter. Values are SI throughout; the files and the
//! reports use people's units.

pub mod data;
pub mod friction;
#[doc(hidden)]
pub mod fuzzing;
pub mod growth;
pub mod shape;
pub mod stats;
pub mod synth;
pub mod wrinkle;

pub use stats::Estimate;

/// Heap a fit of a file of `kind` holds at most per data row, beyond the
/// file's text (bytes): the row ([`data::ROW_BYTES`]) and what each fit
/// keeps and works with per row at its peak, counted from the code (8
/// bytes a number):
///
/// | kind | per row |
/// |---|---|
/// | wrinkle | row 32, point 24, residuals 8, the angle test's residuals 8, the distinct values' sort 8: 80 |
/// | friction | row 32, point 24, straight index 8 and residual 8, observations 8, the first form's residuals 8, then Levenberg-Marquardt: Jacobian 24, residuals 8 + 8 + 8 (current, trial, prediction): 144 |
/// | growth | row 32, point 16, the start's sort 8 and rows 8, observations 8, Levenberg-Marquardt: Jacobian 16, residuals 24: 112 |
/// | shape | row 32, marker 16: 48 (a frame's fit works in its own few megabytes) |
///
/// A test fits a large file of every kind and checks the peak the
/// allocator measured against this.
pub fn fit_bytes_per_row(kind: data::Kind) -> u64 {
    match kind {
        data::Kind::Wrinkle => 80,
        data::Kind::Friction => 144,
        data::Kind::Growth => 112,
        data::Kind::Shape => 48,
    }
}

/// Why a fit could not be made. Display is one line.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// No more points than parameters: no error estimate is possible.
    #[error("{points} data points cannot fit {parameters} parameters ({names}) with an error estimate; at least {} are needed", parameters + 1)]
    TooFewPoints {
        /// Points given.
        points: usize,
        /// Parameters fitted.
        parameters: usize,
        /// Their names.
        names: String,
    },
    /// The data do not determine a parameter.
    #[error("the data cannot identify {names}: {why}")]
    NotIdentifiable {
        /// The parameters involved.
        names: String,
        /// Why (one clause).
        why: String,
    },
    /// More data than the fit takes.
    #[error("{what}; {allowed}")]
    TooLarge {
        /// What was given.
        what: String,
        /// What is allowed, and what to do.
        allowed: String,
    },
    /// The nonlinear solver did not converge.
    #[error("the fit of {names} did not converge ({why})")]
    NoConvergence {
        /// The parameters fitted.
        names: String,
        /// The solver's reason.
        why: String,
    },
}
