//! Automatic resolution (docs/MODEL.md section 7b): refine the sampling grid
//! until the metrics stop changing.
//!
//! The reference grid makes tools comparable, but at long lengths the tips
//! of neighbouring curvatures land more than a cell apart and the map is
//! striped, so it undercounts. [`converge`] starts at a given grid and
//! doubles (n_c - 1), and n_L while its length step is more than half a
//! cell ([`refine`]; the grids are nested: every sample of a grid is a
//! sample of the next, so the counts can only grow) until `cells` changes
//! by less than [`AutoGrid::tolerance`] (0.5 %) from one grid to the next. It stops early, saying so, when the next grid would take the run
//! past [`AutoGrid::max_samples`] or the spec's limits. Each grid is a whole
//! computation with its own memory check. The result is the last grid's.

use vine_model::{RobotParams, Scene};

use crate::engine::{EngineError, RunOptions};
use crate::{Computed, Problem, WorkspaceSpec, compute};

/// The convergence rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AutoGrid {
    /// Stop when cells change by less than this fraction (0.005).
    pub tolerance: f64,
    /// Most samples all grids together may enumerate.
    pub max_samples: u128,
}

impl Default for AutoGrid {
    fn default() -> Self {
        AutoGrid { tolerance: 0.005, max_samples: DEFAULT_MAX_SAMPLES }
    }
}

/// The default sample budget of a converging run: 1e11 samples, about five
/// minutes of enumeration among obstacles on two cores. No lock converges
/// far below it (n_L 600, n_c 3201 is 1.9e6 samples); one lock in free
/// space converges at n_L 240, n_c 321 (3e9 samples), and `wall_gap` with
/// one lock, the slowest built-in map, at n_L 240, n_c 1281 (7.9e10 samples
/// over its five grids, about 3.5 minutes).
pub const DEFAULT_MAX_SAMPLES: u128 = 100_000_000_000;

/// One grid of a converging run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GridStep {
    /// n_L.
    pub nl: u32,
    /// n_c.
    pub nc: u32,
    /// Samples enumerated.
    pub samples: u64,
    /// Cells reached.
    pub cells: u64,
    /// Pose bins reached.
    pub pose_bins: u64,
    /// Relative change of cells from the previous grid (none for the first).
    pub cells_change: Option<f64>,
    /// Relative change of pose bins from the previous grid.
    pub pose_bins_change: Option<f64>,
}

/// How a converging run ended.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Resolution {
    /// Every grid computed, coarsest first; the result is the last.
    pub steps: Vec<GridStep>,
    /// Whether the last change was under the tolerance.
    pub converged: bool,
    /// The tolerance used.
    pub tolerance: f64,
    /// Why refinement stopped before converging.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
}

impl Resolution {
    /// The last grid.
    pub fn last(&self) -> &GridStep {
        self.steps.last().expect("a converging run computes at least one grid")
    }

    /// One line: the grid used and how it was reached.
    pub fn summary(&self) -> String {
        let last = self.last();
        let change = percent_text;
        let from = if self.steps.len() >= 2 {
            let prev = &self.steps[self.steps.len() - 2];
            format!(" from n_L {}, n_c {}", prev.nl, prev.nc)
        } else {
            String::new()
        };
        let verdict = if self.converged {
            format!(
                "converged: cells changed {}{from} (tolerance {:.2} %)",
                change(last.cells_change),
                self.tolerance * 100.0
            )
        } else {
            format!(
                "NOT converged: cells changed {}{from}, tolerance {:.2} %; {}",
                change(last.cells_change),
                self.tolerance * 100.0,
                self.stopped.as_deref().unwrap_or("stopped")
            )
        };
        format!(
            "automatic grid n_L {}, n_c {} ({verdict}; pose bins changed {})",
            last.nl,
            last.nc,
            change(last.pose_bins_change)
        )
    }
}

/// A relative change as "0.35 %" ("-" for none).
pub fn percent_text(change: Option<f64>) -> String {
    change.map_or("-".to_string(), |c| format!("{:.2} %", c * 100.0))
}

fn relative(new: u64, old: u64) -> f64 {
    if old == 0 { if new == 0 { 0.0 } else { 1.0 } } else { (new as f64 - old as f64).abs() / old as f64 }
}

/// The next grid for a robot of length `max_length` (m): n_c - 1 doubled,
/// and n_L doubled while its length step `max_length / n_L` is more than
/// half the cell (nested either way: doubling is exact, so every length and
/// fraction of a grid is again one of the next).
///
/// Why the two differ: growing a segment by one length step moves the tip
/// by at most that step (an arc is no shorter than its chord), so at half a
/// cell neighbouring lengths leave no gap a cell wide; neighbouring
/// curvatures at long lengths land far more than a cell apart (the tip
/// moves about L^2 / 2 per unit of curvature), which is what leaves the
/// reference grid's stripes. Finer lengths would cost samples and change
/// little.
pub fn refine(spec: &WorkspaceSpec, max_length: f64) -> Option<WorkspaceSpec> {
    let nl = if max_length / spec.nl as f64 > spec.cell / 2.0 { spec.nl.checked_mul(2)? } else { spec.nl };
    let nc = spec.nc.checked_sub(1)?.checked_mul(2)?.checked_add(1)?;
    Some(WorkspaceSpec { nl, nc, ..spec.clone() })
}

/// Compute `spec` (its n_L, n_c the first grid) and refine until the cells
/// converge or the budget is spent; the result is the last grid's, with
/// the history.
pub fn converge(
    robot: &RobotParams,
    scene: &Scene,
    spec: &WorkspaceSpec,
    opts: &RunOptions,
    rule: &AutoGrid,
) -> Result<(Computed, WorkspaceSpec, Resolution), EngineError> {
    let mut current = spec.clone();
    let mut steps: Vec<GridStep> = Vec::new();
    let mut spent: u128 = 0;
    let mut stopped = None;
    let mut best: Option<Computed> = None;
    loop {
        let samples = current.samples();
        if !steps.is_empty() && spent + samples > rule.max_samples {
            stopped = Some(format!(
                "the next grid (n_L {}, n_c {}, {samples} samples) would pass the budget of {} samples",
                current.nl, current.nc, rule.max_samples
            ));
            break;
        }
        // A grid past the spec's or the memory's limits ends the refinement;
        // the first grid's error is the user's.
        let computed =
            match Problem::new(robot, scene, &current).map_err(EngineError::Field).and_then(|p| compute(&p, opts)) {
                Ok(c) => c,
                Err(EngineError::Field(e)) if !steps.is_empty() => {
                    stopped = Some(format!("the next grid is refused: {e}"));
                    break;
                }
                Err(e) => return Err(e),
            };
        spent += samples;
        let m = computed.outcome.metrics;
        let prev = steps.last().copied();
        let step = GridStep {
            nl: current.nl,
            nc: current.nc,
            samples: m.samples,
            cells: m.cells,
            pose_bins: m.pose_bins,
            cells_change: prev.map(|p| relative(m.cells, p.cells)),
            pose_bins_change: prev.map(|p| relative(m.pose_bins, p.pose_bins)),
        };
        steps.push(step);
        best = Some(computed);
        if step.cells_change.is_some_and(|c| c < rule.tolerance) {
            break;
        }
        match refine(&current, robot.max_length) {
            Some(next) => current = next,
            None => {
                stopped = Some("the grid cannot be refined further".into());
                break;
            }
        }
    }
    let converged = stopped.is_none();
    let last = *steps.last().expect("at least one grid");
    let used = WorkspaceSpec { nl: last.nl, nc: last.nc, ..spec.clone() };
    let computed = best.expect("at least one grid");
    Ok((computed, used, Resolution { steps, converged, tolerance: rule.tolerance, stopped }))
}
