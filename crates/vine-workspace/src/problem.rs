//! A validated workspace problem: robot, scene, spec and what derives from
//! them (the grid, the binning, the cell window).

use vine_model::{Pose, RobotParams, Scene};

use crate::grid::{Binner, SampleGrid};
use crate::poseset::{CellWindow, PoseSet};
use crate::spec::{SpecError, WorkspaceSpec};

/// Everything an engine needs, checked once.
#[derive(Clone, Debug)]
pub struct Problem<'a> {
    /// The robot.
    pub params: &'a RobotParams,
    /// The scene.
    pub scene: &'a Scene,
    /// The computation.
    pub spec: &'a WorkspaceSpec,
    /// The sampling grid.
    pub grid: SampleGrid,
    /// Metric binning.
    pub binner: Binner,
    /// The cells any counted tip can fall in.
    pub window: CellWindow,
    /// Body half-width w (m).
    pub w: f64,
}

impl<'a> Problem<'a> {
    /// Validate and derive.
    pub fn new(params: &'a RobotParams, scene: &'a Scene, spec: &'a WorkspaceSpec) -> Result<Self, SpecError> {
        spec.validate()?;
        let grid = SampleGrid::new(params, spec.nl, spec.nc);
        let binner = Binner::new(spec.cell, spec.bin_deg);
        let window = window(&binner, scene, params.max_length);
        if (window.nx as u128) * (window.ny as u128) * (binner.nb as u128) > 1 << 34 {
            return Err(SpecError {
                field: "h",
                value: format!("{} mm", spec.cell * 1e3),
                allowed: "a cell size giving at most 2^34 (cell, bin) pairs over the reach of the robot".into(),
            });
        }
        // Arc tables: six f64 per (length step, fraction), rows padded.
        let table_bytes = (spec.nc as u128) * (spec.nl as u128 + 17) * 48;
        if table_bytes > 1 << 31 {
            return Err(SpecError {
                field: "nl/nc",
                value: format!("{}/{}", spec.nl, spec.nc),
                allowed: "n_c x n_L up to about 44 million (2 GiB of arc tables)".into(),
            });
        }
        Ok(Problem { params, scene, spec, grid, binner, window, w: params.half_width() })
    }

    /// An empty pose set over the window.
    pub fn pose_set(&self) -> PoseSet {
        PoseSet::new(self.window, self.binner.nb as usize)
    }

    /// Whether the scene has obstacles.
    pub fn has_obstacles(&self) -> bool {
        !self.scene.obstacles.is_empty()
    }

    /// A robot-frame pose in the world frame (the tip as the metrics see it).
    #[inline(always)]
    pub fn world(&self, p: Pose) -> Pose {
        self.scene.base.compose(p)
    }
}

/// The cells a tip can reach (within L_max of the base) that lie in the
/// region's bounds, with a one-cell margin.
fn window(b: &Binner, scene: &Scene, l_max: f64) -> CellWindow {
    let (rlo, rhi) = scene.region.bounds();
    let base = scene.base;
    let lo_x = (base.x - l_max).max(rlo.x);
    let hi_x = (base.x + l_max).min(rhi.x);
    let lo_y = (base.y - l_max).max(rlo.y);
    let hi_y = (base.y + l_max).min(rhi.y);
    if !(lo_x <= hi_x && lo_y <= hi_y) {
        return CellWindow { ix0: 0, iy0: 0, nx: 0, ny: 0 };
    }
    let (ix0, ix1) = (b.cell(lo_x) - 1, b.cell(hi_x) + 1);
    let (iy0, iy1) = (b.cell(lo_y) - 1, b.cell(hi_y) + 1);
    CellWindow { ix0, iy0, nx: (ix1 - ix0 + 1) as usize, ny: (iy1 - iy0 + 1) as usize }
}
