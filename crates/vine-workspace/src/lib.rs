//! # vine-workspace
//!
//! Reachable tip positions and approach angles of a shape-locking vine
//! robot, with and without lock events, in free space and around obstacles:
//! docs/MODEL.md section 7's reference sampling and metrics, computed exactly and
//! fast.
//!
//! ```
//! use vine_model::{RobotParams, Scene};
//! use vine_workspace::{Problem, RunOptions, WorkspaceSpec, run};
//!
//! let robot = RobotParams::ucsb2021();
//! let scene = Scene::built_in("free").unwrap();
//! let spec = WorkspaceSpec { locks: 1, nl: 12, nc: 9, ..Default::default() };
//! let problem = Problem::new(&robot, &scene, &spec)?;
//! let out = run(&problem, &RunOptions::default())?;
//! assert_eq!(out.metrics.samples, 7_290);
//! assert_eq!(out.metrics, vine_workspace::reference::reference_metrics(&problem));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod dp;
pub mod engine;
pub mod grid;
pub mod kernel;
mod pages;
pub mod poseset;
pub mod problem;
pub mod reference;
pub mod resolution;
pub mod spec;
mod witness;

pub use engine::{DEFAULT_MEMORY_LIMIT, EngineError, Outcome, Progress, Representative, RunOptions, run};

/// A run by the spec's method, with what the method reports.
#[derive(Clone, Debug)]
pub struct Computed {
    /// Metrics, pose set, representative.
    pub outcome: Outcome,
    /// States per propagation layer (empty for enumeration).
    pub layer_sizes: Vec<usize>,
    /// The sample count of docs/MODEL.md's full grid for this spec.
    pub grid_samples: u128,
}

/// Run `p` by its spec's method: enumeration (exact) or propagation.
pub fn compute(p: &Problem, opts: &RunOptions) -> Result<Computed, EngineError> {
    let grid_samples = p.spec.samples();
    match p.spec.method {
        Method::Enumerate => Ok(Computed { outcome: run(p, opts)?, layer_sizes: Vec::new(), grid_samples }),
        Method::Propagate => {
            let r = dp::run(p, opts)?;
            Ok(Computed { outcome: r.outcome, layer_sizes: r.layer_sizes, grid_samples })
        }
    }
}
pub use poseset::{CellWindow, Metrics, PoseSet};
pub use problem::{Memory, Problem};
pub use spec::{CollisionMode, Method, WorkspaceSpec};
