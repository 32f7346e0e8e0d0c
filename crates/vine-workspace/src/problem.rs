//! A validated workspace problem: robot, scene, spec and what derives from
//! them (the grid, the binning, the cell window, the propagation grid), with
//! every size computed and checked before anything is allocated.

use std::borrow::Cow;

use vine_model::selfcollision::SelfRule;
use vine_model::units::number_text;
use vine_model::{FieldError, Pose, RobotParams, Scene};

use crate::grid::{Binner, SampleGrid};
use crate::kernel::{KernelBins, MAX_KERNEL_BITS};
use crate::poseset::{CellWindow, PoseSet};
use crate::spec::{Method, WorkspaceSpec};

/// Most poses of the intermediate propagation grid.
pub const MAX_DP_KEYS: usize = 1 << 24;

/// Everything an engine needs, checked once.
#[derive(Clone, Debug)]
pub struct Problem<'a> {
    /// The robot.
    pub params: &'a RobotParams,
    /// The scene, without the obstacles no body can come near (farther from
    /// the base than L_max + w); [`Problem::obstacle_index`] maps back.
    pub scene: Cow<'a, Scene>,
    /// The computation.
    pub spec: &'a WorkspaceSpec,
    /// The sampling grid.
    pub grid: SampleGrid,
    /// Metric binning.
    pub binner: Binner,
    /// The cells any counted tip can fall in.
    pub window: CellWindow,
    /// The kernel's constants for `window`.
    pub bins: KernelBins,
    /// Body half-width w (m).
    pub w: f64,
    /// For each obstacle of `scene`, its index in the scene given.
    pub obstacle_index: Vec<usize>,
    /// The self-collision rule, when the spec asks for it.
    pub self_rule: Option<SelfRule>,
    /// The propagation grid (with `Method::Propagate`).
    pub(crate) dp: Option<DpGrid>,
}

/// The intermediate pose grid of propagation: a square of cells around the
/// base (robot frame) covering the reach, times heading bins.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DpGrid {
    /// The kernel's constants for it.
    pub(crate) bins: KernelBins,
    /// Number of poses (cells x bins).
    pub(crate) keys: usize,
    /// Cell size used (m).
    pub(crate) cell: f64,
}

impl<'a> Problem<'a> {
    /// Validate and derive. Refuses (naming the flag, its value, what it
    /// implies and what is allowed) a spec whose cell window or propagation
    /// grid would not fit the kernel's exact integer range; memory is
    /// checked against the threads of a run by [`Problem::check_memory`].
    pub fn new(params: &'a RobotParams, scene: &'a Scene, spec: &'a WorkspaceSpec) -> Result<Self, FieldError> {
        spec.validate()?;
        params.validate()?;
        scene.check_plausible()?;
        let l_max = params.max_length;
        let w = params.half_width();
        let binner = Binner::new(spec.cell, spec.bin_deg);
        let nb = binner.nb as usize;
        let window = window(&binner, scene, l_max);
        let bits = window_bits(window, nb);
        let bins = KernelBins::new(spec.cell, spec.bin_deg, nb, window).ok_or_else(|| {
            blame_grid(
                "h",
                spec.cell,
                "delta",
                spec.bin_deg,
                bits,
                MAX_KERNEL_BITS as u128,
                "(cell, heading bin) pairs over the robot's reach",
            )
        })?;
        let dp = if spec.method == Method::Propagate { Some(DpGrid::new(spec, l_max)?) } else { None };
        let (scene, obstacle_index) = scene.within(l_max + w);
        let self_rule = if spec.self_collision { Some(SelfRule::new(params)?) } else { None };
        Ok(Problem {
            params,
            scene,
            spec,
            grid: SampleGrid::new(params, spec.nl, spec.nc),
            binner,
            window,
            bins,
            w,
            obstacle_index,
            self_rule,
            dp,
        })
    }

    /// An empty pose set over the window.
    pub fn pose_set(&self) -> PoseSet {
        PoseSet::new(self.window, self.binner.nb as usize)
    }

    /// Whether the scene has obstacles (within reach).
    pub fn has_obstacles(&self) -> bool {
        !self.scene.obstacles.is_empty()
    }

    /// A robot-frame pose in the world frame (the tip as the metrics see it).
    #[inline(always)]
    pub fn world(&self, p: Pose) -> Pose {
        self.scene.base.compose(p)
    }

    /// Values that are allowed but defeat a check, one line each: a sample
    /// spacing so coarse that the reference test can step over a wall, a
    /// base closer than w to an obstacle (nothing is then reachable).
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let spec = self.spec;
        if self.has_obstacles()
            && spec.collision == crate::spec::CollisionMode::Reference
            && spec.spacing > 2.0 * self.w
        {
            out.push(format!(
                "spacing: {} mm puts sample points more than 2 w = {} mm apart, so the reference collision check \
                 can step over a thin obstacle; use --collision exact or a spacing of at most {} mm",
                spec.spacing * 1e3,
                2.0 * self.w * 1e3,
                2.0 * self.w * 1e3
            ));
        }
        let base = self.scene.base.position();
        if let Some((i, d)) = self
            .scene
            .obstacles
            .iter()
            .map(|o| o.distance(base))
            .enumerate()
            .filter(|(_, d)| *d < self.w)
            .min_by(|a, b| a.1.total_cmp(&b.1))
        {
            out.push(format!(
                "the base is {:.1} mm from obstacle {}, closer than the half-width w = {} mm: no body is clear of it, \
                 so nothing is reachable",
                d * 1e3,
                self.obstacle_index[i],
                self.w * 1e3
            ));
        }
        out
    }

    /// The heap a run on `threads` threads will hold at most (bytes), by
    /// part.
    pub fn memory(&self, threads: usize) -> Memory {
        let spec = self.spec;
        let nl1 = crate::kernel::padded(spec.nl as usize + 1) + crate::kernel::LANES;
        let row = (nl1 * 8 * 6) as u128;
        // The arc tables, and (nearest-pose searches) their rows laid out by
        // length: 8 values per arc (`engine::NearRows`).
        let tables = if spec.locks == 0 && spec.method == Method::Enumerate {
            0
        } else {
            row * spec.nc as u128 + spec.nl as u128 * spec.nc as u128 * 64
        };
        let bitset = window_bits(self.window, self.binner.nb as usize) / 8 + 16;
        let per_thread = bitset + row + (nl1 as u128) * 8;
        let mut layers = 0u128;
        if let Some(dp) = &self.dp {
            // One pose map shared by the threads; every layer holds at most
            // one state per pose of the grid: the last two (the one extended
            // and the one built) in full, the one extended also as links,
            // and those before as links. While a layer is decoded, the
            // trig of the layer extended (16 bytes a state), and the offers
            // of a sparse layer (at most one per 16 keys, 16 bytes each,
            // with the radix sort's copy and the workers' spare capacity:
            // 4 bytes a key).
            let keys = dp.keys as u128;
            let (state, link) =
                (std::mem::size_of::<crate::dp::State>() as u128, std::mem::size_of::<crate::dp::Link>() as u128);
            let full = spec.locks.min(2) as u128 * state;
            layers = crate::dp::StateMap::bytes(dp.keys)
                + keys * (full + spec.locks.saturating_sub(1) as u128 * link + 16 + 4);
        }
        Memory { tables, per_thread, threads: threads.max(1), layers, propagation: self.dp.is_some() }
    }

    /// Refuse a run whose memory on `threads` threads would exceed `limit`
    /// bytes, naming the flag that sets the largest part.
    pub fn check_memory(&self, threads: usize, limit: u64) -> Result<Memory, FieldError> {
        let m = self.memory(threads);
        let total = m.total();
        if total <= limit as u128 {
            return Ok(m);
        }
        let spec = self.spec;
        let gb = vine_model::units::bytes_text;
        let what = format!(
            "it needs about {} ({} per thread on {} thread{}{}{}); the memory limit is {} (--max-memory)",
            gb(total),
            gb(m.per_thread),
            m.threads,
            if m.threads == 1 { "" } else { "s" },
            if m.tables > 0 { format!(", {} of arc tables", gb(m.tables)) } else { String::new() },
            if m.layers > 0 { format!(", up to {} of propagation layers", gb(m.layers)) } else { String::new() },
            gb(limit as u128)
        );
        let bitset = window_bits(self.window, self.binner.nb as usize) / 8 * m.threads as u128;
        let (field, value) = if m.tables >= bitset && m.tables >= m.layers {
            ("nl/nc", format!("{}/{}", spec.nl, spec.nc))
        } else if m.layers > bitset {
            ("dp-cell", format!("{} mm", number_text(self.dp.map_or(0.0, |d| d.cell) * 1e3)))
        } else {
            ("h", format!("{} mm (with delta {} deg)", number_text(spec.cell * 1e3), number_text(spec.bin_deg)))
        };
        Err(FieldError::new(field, value, format!("a coarser grid or a higher limit: {what}")))
    }
}

/// The heap of a run, by part (bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Memory {
    /// Arc tables, shared by all threads.
    pub tables: u128,
    /// Each thread's pose bitset and scratch.
    pub per_thread: u128,
    /// Threads.
    pub threads: usize,
    /// Propagation: the pose map shared by the threads and the layers (an
    /// upper bound: one state per grid pose per layer).
    pub layers: u128,
    /// Whether the run propagates.
    pub propagation: bool,
}

impl Memory {
    /// The whole.
    pub fn total(&self) -> u128 {
        self.tables + self.per_thread * self.threads as u128 + self.layers
    }
}

/// Bits of a window with `nb` heading bins (exact).
fn window_bits(w: CellWindow, nb: usize) -> u128 {
    w.nx as u128 * w.ny as u128 * nb as u128
}

/// The error of a grid too fine: blame the bin width when the cell alone
/// (at 5 deg bins) would fit, else the cell size.
fn blame_grid(
    cell_flag: &str,
    cell: f64,
    bin_flag: &str,
    bin_deg: f64,
    count: u128,
    limit: u128,
    what: &str,
) -> FieldError {
    let at_5deg = count as f64 * bin_deg / 5.0;
    let detail = format!("at most {limit} {what}; this gives {count}");
    if bin_deg < 5.0 && at_5deg < limit as f64 {
        FieldError::new(bin_flag, format!("{bin_deg} deg"), format!("a wider bin: {detail}"))
    } else {
        FieldError::new(cell_flag, format!("{} mm", number_text(cell * 1e3)), format!("a larger cell: {detail}"))
    }
}

impl DpGrid {
    fn new(spec: &WorkspaceSpec, l_max: f64) -> Result<Self, FieldError> {
        let cell = spec.dp_cell_for(l_max);
        let b = Binner::new(cell, spec.dp_bin_deg);
        let nb = b.nb as usize;
        // Cells over [-l, l] with a one-cell margin, computed in f64 first so
        // that a tiny cell cannot overflow the integer arithmetic.
        let span = 2.0 * l_max / cell + 3.0;
        let too_many = |count: u128| {
            blame_grid("dp-cell", cell, "dp-bin", spec.dp_bin_deg, count, MAX_DP_KEYS as u128, "intermediate poses")
        };
        // NaN-safe: a NaN span is refused too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(span * span * nb as f64 <= MAX_DP_KEYS as f64 * 2.0) {
            return Err(too_many((span * span * nb as f64).min(1e38) as u128));
        }
        let (ix0, ix1) = (b.cell(-l_max) - 1, b.cell(l_max) + 1);
        let n = (ix1 - ix0 + 1) as usize;
        let keys = n as u128 * n as u128 * nb as u128;
        if keys > MAX_DP_KEYS as u128 {
            return Err(too_many(keys));
        }
        let window = CellWindow { ix0, iy0: ix0, nx: n, ny: n };
        let bins = KernelBins::new(cell, spec.dp_bin_deg, nb, window).ok_or_else(|| too_many(keys))?;
        Ok(DpGrid { bins, keys: keys as usize, cell })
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
    // Coordinates are within 1.1 km and cells at least 1 um (validated), so
    // the indices are below 2^31 and the differences cannot overflow.
    let (ix0, ix1) = (b.cell(lo_x) - 1, b.cell(hi_x) + 1);
    let (iy0, iy1) = (b.cell(lo_y) - 1, b.cell(hi_y) + 1);
    CellWindow { ix0, iy0, nx: (ix1 - ix0 + 1) as usize, ny: (iy1 - iy0 + 1) as usize }
}
