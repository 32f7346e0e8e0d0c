//! # vine-plot
//!
//! The workspace figures of a shape-locking vine robot (Wang et al., *A
//! Dexterous Tip-extending Robot with Variable-length Shape-locking*), drawn
//! to SVG or PNG:
//!
//! - [`positions`]: the cells a robot reaches (Fig. 5(a));
//! - [`heading_span`]: the span of reachable headings per cell as a heat map
//!   (Fig. 5(b));
//! - [`headings`]: the reached headings of both modes over position as a 3D
//!   scatter (Fig. 5(c));
//! - [`scene_workspace`]: the reached region of both modes over a scene with
//!   its obstacles, region of interest, base and example bodies (Figs. 6, 7);
//! - [`plan`]: a motion plan over its scene: the target pose, the shapes of
//!   the executed steps and the final body with its locked and free segments.
//!
//! The output format comes from the file name: `.svg` or `.png`. Rendering
//! needs no system font and no graphics library: the text is drawn with a
//! bundled DejaVu Sans (see `fonts/LICENSE-DejaVu.txt`).
//!
//! Inputs are in metres and degrees as the model produces them; the axes show
//! millimetres.
//!
//! ```no_run
//! use std::path::Path;
//! use vine_plot::{CellGrid, positions};
//! let mut grid = CellGrid::new(0.005, 0, 0, 40, 40);
//! grid.set(3, 4, 1.0);
//! positions(Path::new("figures/positions.svg"), "Reached positions", &grid)?;
//! # Ok::<(), vine_plot::PlotError>(())
//! ```
#![deny(missing_docs)]

use std::path::Path;

use vine_model::{Point2, Pose, Scene};

pub mod calib;
mod cells;
mod colour;
mod figures;
mod frame;
mod plan;
pub mod study;

/// A map over square position cells (cell `(ix, iy)` covers
/// `[ix*h, (ix+1)*h) x [iy*h, (iy+1)*h)`, metres).
///
/// `values[(ix - ix0) * ny + (iy - iy0)]` is the value of cell `(ix, iy)`; a
/// cell is empty when its value is 0 or NaN. What a value means depends on the
/// figure: any non-empty value marks a reached cell in [`positions`] and
/// [`scene_workspace`]; [`heading_span`] reads it as degrees.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CellGrid {
    /// Cell size (m).
    pub h: f64,
    /// Index of the first column.
    pub ix0: i64,
    /// Index of the first row.
    pub iy0: i64,
    /// Number of columns.
    pub nx: usize,
    /// Number of rows.
    pub ny: usize,
    /// Cell values, column by column: `values[(ix - ix0) * ny + (iy - iy0)]`.
    pub values: Vec<f32>,
}

impl CellGrid {
    /// An empty grid of `nx` x `ny` cells of size `h` (m), first cell
    /// `(ix0, iy0)`.
    pub fn new(h: f64, ix0: i64, iy0: i64, nx: usize, ny: usize) -> Self {
        CellGrid { h, ix0, iy0, nx, ny, values: vec![0.0; nx * ny] }
    }

    /// Whether a cell value counts as occupied (not 0 and not NaN).
    #[inline]
    pub fn is_occupied_value(v: f32) -> bool {
        v != 0.0 && !v.is_nan()
    }

    fn index(&self, ix: i64, iy: i64) -> Option<usize> {
        let cx = usize::try_from(ix.checked_sub(self.ix0)?).ok()?;
        let cy = usize::try_from(iy.checked_sub(self.iy0)?).ok()?;
        (cx < self.nx && cy < self.ny).then(|| cx * self.ny + cy)
    }

    /// The value of cell `(ix, iy)`, or `None` outside the grid.
    pub fn get(&self, ix: i64, iy: i64) -> Option<f32> {
        self.index(ix, iy).and_then(|i| self.values.get(i).copied())
    }

    /// Set the value of cell `(ix, iy)`; returns false (and changes nothing)
    /// outside the grid.
    pub fn set(&mut self, ix: i64, iy: i64, value: f32) -> bool {
        match self.index(ix, iy).and_then(|i| self.values.get_mut(i)) {
            Some(v) => {
                *v = value;
                true
            }
            None => false,
        }
    }

    /// The number of occupied cells.
    pub fn occupied_count(&self) -> usize {
        self.values.iter().filter(|v| Self::is_occupied_value(**v)).count()
    }
}

/// One reached tip pose for the heading scatter: position (m) and heading
/// (deg, in `[-180, 180)`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HeadingPoint {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading from +y, positive toward +x (deg, in `[-180, 180)`).
    pub phi_deg: f64,
}

/// One body shape to draw: its centerline from base to tip (world frame, m),
/// its width, where its locks end, and a legend label. Locking bodies are
/// drawn in the locking colour and non-locking ones in the non-locking
/// colour, in every figure.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Body {
    /// Legend label.
    pub label: String,
    /// Centerline points from base to tip (world frame, m).
    pub points: Vec<Point2>,
    /// Half-width w of the body (m): drawn as a band of width 2 w around
    /// the centreline, so clearance is visible (0 draws the line only).
    pub half_width: f64,
    /// Where each lock ends (world frame, m): marked across the body.
    pub lock_ends: Vec<Point2>,
    /// Whether it is a locking robot's body (its colour).
    pub locking: bool,
}

/// One planned body shape to draw: its segments' centrelines, base first
/// (world frame, m). `locked` says how many of the first segments are locked.
///
/// A segment without points draws nothing; `locked` must not exceed the
/// number of segments.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanShape {
    /// The centreline of each segment from its start to its end, base
    /// segment first (world frame, m).
    pub segments: Vec<Vec<Point2>>,
    /// How many of the first segments are locked (the rest are free).
    pub locked: usize,
}

/// Why a figure could not be written. Every message is one line and names the
/// output path.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output file name ends in neither `.svg` nor `.png`.
    #[error("{path}: unsupported output format; the file name must end in .svg or .png")]
    UnsupportedFormat {
        /// The output path.
        path: String,
    },
    /// The data cannot be drawn (for example a grid whose value count is not
    /// `nx * ny`).
    #[error("{path}: {message}")]
    Input {
        /// The output path.
        path: String,
        /// What is wrong with the data.
        message: String,
    },
    /// The output directory could not be created.
    #[error("{path}: {message}")]
    Io {
        /// The output path.
        path: String,
        /// The I/O error.
        message: String,
    },
    /// Drawing or writing the figure failed.
    #[error("{path}: {message}")]
    Draw {
        /// The output path.
        path: String,
        /// The drawing or encoding error.
        message: String,
    },
}

impl PlotError {
    /// The output path the error is about.
    pub fn path(&self) -> &str {
        match self {
            PlotError::UnsupportedFormat { path }
            | PlotError::Input { path, .. }
            | PlotError::Io { path, .. }
            | PlotError::Draw { path, .. } => path,
        }
    }
}

/// Fig. 5(a): the cells a non-locking robot reaches, as filled squares of one
/// colour, axes in mm (equal aspect), with a title and a legend.
pub fn positions(out: &Path, title: &str, grid: &CellGrid) -> Result<(), PlotError> {
    frame::check_grid(out, "grid", grid)?;
    frame::render(out, &figures::Positions { title, grid })
}

/// Fig. 5(b): the heading span per cell (degrees, the grid's values) as a
/// heat map with a colour bar from 0 to 360 deg labelled "heading span
/// (deg)", axes in mm (equal aspect), with a title.
pub fn heading_span(out: &Path, title: &str, grid: &CellGrid) -> Result<(), PlotError> {
    frame::check_grid(out, "grid", grid)?;
    frame::render(out, &figures::HeadingSpan { title, grid })
}

/// Fig. 5(c): the headings of both modes over position as a 3D scatter
/// (x mm, y mm, phi deg), non-locking in blue and locking in orange, with a
/// legend.
///
/// A series with more than `max_points` points is drawn as an evenly strided
/// subset of `max_points` points (deterministic: the same input draws the
/// same points), and its legend entry says so, e.g. "locking (20000 of
/// 1234567 poses)".
pub fn headings(
    out: &Path,
    title: &str,
    nolock: &[HeadingPoint],
    lock: &[HeadingPoint],
    max_points: usize,
) -> Result<(), PlotError> {
    frame::check_headings(out, "nolock", nolock)?;
    frame::check_headings(out, "lock", lock)?;
    frame::render(out, &figures::Headings { title, nolock, lock, max_points })
}

/// Figs. 6 and 7: the reached region of both modes over a scene.
///
/// Draws the locking-mode cells (light orange) with the non-locking cells on
/// top (blue), the obstacles (segments as thick black lines, rectangles and
/// polygons filled dark grey with a black outline), the finite sides of the
/// region of interest as a dashed line, the base as a small triangle pointing
/// along the base heading, and each body as a polyline with its label (the
/// first in blue, the second in orange, further ones in other colours), with
/// a legend. The axes are in mm with an equal aspect ratio; the plot range is
/// the union of the occupied cells, the obstacles, the bodies and the base,
/// padded by 5 %.
pub fn scene_workspace(
    out: &Path,
    title: &str,
    scene: &Scene,
    nolock: &CellGrid,
    lock: &CellGrid,
    bodies: &[Body],
) -> Result<(), PlotError> {
    frame::check_grid(out, "nolock", nolock)?;
    frame::check_grid(out, "lock", lock)?;
    frame::check_scene(out, scene, bodies)?;
    frame::render(out, &figures::SceneWorkspace { title, scene, nolock, lock, bodies })
}

/// A motion plan over its scene.
///
/// Draws the obstacles and the finite sides of the region of interest (dashed)
/// as [`scene_workspace`] does, the base marker, the target as a small circle
/// with an arrow of 40 mm (at least 40 px on screen) along its heading (the
/// approach direction `(sin phi, cos phi)`: the angle from +y, positive
/// toward +x), the shapes of the executed `steps` as thin light-grey centrelines (drawn first), and the
/// final shape `last` on top: its locked segments thick in dark orange
/// ("locked segment"), the free ones thick in blue ("free segment"), with
/// small dots at the joints between segments, and a legend. `note`, when
/// given, is a smaller second line under the title. The axes are in mm with
/// an equal aspect ratio; the plot range is the union of the obstacles, the
/// base, the target and its arrow and every shape, padded by 5 % and at least
/// 100 mm on each side.
///
/// A shape or segment without points draws nothing; a non-finite coordinate
/// (of the target, a shape or the scene) or more locked segments than
/// segments is a [`PlotError::Input`] naming the path.
pub fn plan(
    out: &Path,
    title: &str,
    note: Option<&str>,
    scene: &Scene,
    target: Pose,
    steps: &[PlanShape],
    last: &PlanShape,
) -> Result<(), PlotError> {
    frame::check_scene(out, scene, &[])?;
    frame::check_pose(out, "target", target)?;
    for (i, step) in steps.iter().enumerate() {
        frame::check_plan_shape(out, &format!("steps[{i}]"), step)?;
    }
    frame::check_plan_shape(out, "last", last)?;
    frame::render(out, &plan::Plan { title, note, scene, target, steps, last })
}
