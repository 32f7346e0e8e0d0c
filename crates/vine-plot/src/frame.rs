//! What every figure shares: the bundled font, the choice of backend from the
//! file name, input checks, plot ranges with an equal aspect ratio, the map
//! chart with its axes, and the legend placement.

use std::error::Error;
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::{Body, CellGrid, HeadingPoint, PlanShape, PlotError};
use vine_model::{Pose, Scene};

/// Figure size in pixels (PNG) or SVG user units.
pub(crate) const SIZE: (u32, u32) = (1000, 900);

/// The font family every text uses (registered from the bundled file).
pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: f64 = 30.0;
pub(crate) const LABEL_SIZE: f64 = 18.0;
pub(crate) const DESC_SIZE: f64 = 21.0;
pub(crate) const LEGEND_SIZE: f64 = 18.0;
/// The optional second line under a title.
pub(crate) const NOTE_SIZE: f64 = 21.0;

const FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Register the bundled font once per process; false if it cannot be read.
fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok())
}

/// A drawing error of any backend.
pub(crate) type DrawError = Box<dyn Error + Send + Sync>;
/// The result of drawing a figure.
pub(crate) type DrawResult = Result<(), DrawError>;

/// A figure, drawn the same way on every backend.
pub(crate) trait Figure {
    /// Draw onto the whole (white) root area.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

enum Format {
    Svg,
    Png,
}

fn path_string(out: &Path) -> String {
    out.display().to_string()
}

/// Draw `figure` to `out` (SVG or PNG by the extension).
pub(crate) fn render<F: Figure>(out: &Path, figure: &F) -> Result<(), PlotError> {
    let path = path_string(out);
    let format = match out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("svg") => Format::Svg,
        Some("png") => Format::Png,
        _ => return Err(PlotError::UnsupportedFormat { path }),
    };
    if !ensure_font() {
        return Err(PlotError::Draw { path, message: "the bundled font could not be loaded".into() });
    }
    // Draw in memory, then write the file atomically: a failed write leaves
    // no truncated figure, and every I/O error is ours, naming the path.
    let draw_err =
        |e: &dyn std::fmt::Display| PlotError::Draw { path: path.clone(), message: one_line(&e.to_string()) };
    let bytes = match format {
        Format::Svg => {
            let mut svg = String::new();
            draw_on(SVGBackend::with_string(&mut svg, SIZE).into_drawing_area(), figure).map_err(|e| draw_err(&e))?;
            svg.into_bytes()
        }
        Format::Png => {
            let mut rgb = vec![0u8; SIZE.0 as usize * SIZE.1 as usize * 3];
            draw_on(BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area(), figure)
                .map_err(|e| draw_err(&e))?;
            let mut png = Vec::new();
            image::ImageEncoder::write_image(
                image::codecs::png::PngEncoder::new(&mut png),
                &rgb,
                SIZE.0,
                SIZE.1,
                image::ColorType::Rgb8,
            )
            .map_err(|e| draw_err(&e))?;
            png
        }
    };
    vine_config::write_atomic(out, &bytes).map_err(|e| {
        let message = match e {
            vine_config::ConfigError::Io { what, error, .. } => format!("{what}: {error}"),
            vine_config::ConfigError::NotAFile { message, .. } => message,
            other => other.to_string(),
        };
        PlotError::Io { path: path.clone(), message }
    })
}

fn draw_on<DB: DrawingBackend, F: Figure>(root: DrawingArea<DB, Shift>, figure: &F) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    figure.draw(&root)?;
    root.present()?;
    Ok(())
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn input_error(out: &Path, message: String) -> PlotError {
    PlotError::Input { path: path_string(out), message }
}

/// A grid must have `nx * ny` values and, unless it has no cells, a finite
/// positive cell size and cells within 1e9 m of the origin.
pub(crate) fn check_grid(out: &Path, name: &str, g: &CellGrid) -> Result<(), PlotError> {
    let cells = g.nx.checked_mul(g.ny);
    if cells != Some(g.values.len()) {
        let expected = cells.map_or_else(|| "more than usize::MAX".to_string(), |c| c.to_string());
        return Err(input_error(
            out,
            format!("{name}: {} values for {} x {} cells (expected {expected})", g.values.len(), g.nx, g.ny),
        ));
    }
    if g.values.is_empty() {
        // No cells: the cell size does not matter (a default grid is fine).
        return Ok(());
    }
    if !(g.h.is_finite() && g.h > 0.0) {
        return Err(input_error(out, format!("{name}: cell size h = {} m must be finite and > 0", g.h)));
    }
    let far = |i0: i64, n: usize| (i0 as f64).abs().max((i0 as f64 + n as f64).abs()) * g.h;
    if far(g.ix0, g.nx) > 1e9 || far(g.iy0, g.ny) > 1e9 {
        return Err(input_error(out, format!("{name}: cells reach beyond 1e9 m")));
    }
    Ok(())
}

/// Heading points must be finite.
pub(crate) fn check_headings(out: &Path, name: &str, points: &[HeadingPoint]) -> Result<(), PlotError> {
    match points.iter().position(|p| !(p.x.is_finite() && p.y.is_finite() && p.phi_deg.is_finite())) {
        Some(i) => {
            let p = points[i];
            Err(input_error(out, format!("{name}[{i}]: non-finite pose ({}, {}, {} deg)", p.x, p.y, p.phi_deg)))
        }
        None => Ok(()),
    }
}

/// Obstacles, the base and body points must be finite (the region may be
/// unbounded).
pub(crate) fn check_scene(out: &Path, scene: &Scene, bodies: &[Body]) -> Result<(), PlotError> {
    let b = scene.base;
    if !(b.x.is_finite() && b.y.is_finite() && b.phi.is_finite()) {
        return Err(input_error(out, format!("scene {}: non-finite base pose", scene.name)));
    }
    for (i, o) in scene.obstacles.iter().enumerate() {
        if o.edges().iter().any(|(a, b)| !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite())) {
            return Err(input_error(out, format!("scene {}: obstacle {i} has a non-finite vertex", scene.name)));
        }
    }
    for body in bodies {
        if body.points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(input_error(out, format!("body \"{}\": non-finite point", body.label)));
        }
    }
    Ok(())
}

/// A target pose must be finite.
pub(crate) fn check_pose(out: &Path, name: &str, p: Pose) -> Result<(), PlotError> {
    if p.x.is_finite() && p.y.is_finite() && p.phi.is_finite() {
        return Ok(());
    }
    Err(input_error(out, format!("{name}: non-finite pose ({} m, {} m, {} rad)", p.x, p.y, p.phi)))
}

/// A plan shape must have finite points and lock no more segments than it
/// has (a shape or segment without points is fine).
pub(crate) fn check_plan_shape(out: &Path, name: &str, shape: &PlanShape) -> Result<(), PlotError> {
    if shape.locked > shape.segments.len() {
        return Err(input_error(
            out,
            format!("{name}: {} locked segments but only {} segments", shape.locked, shape.segments.len()),
        ));
    }
    for (i, seg) in shape.segments.iter().enumerate() {
        if let Some(j) = seg.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
            let p = seg[j];
            return Err(input_error(
                out,
                format!("{name}: segment {i}, point {j}: non-finite point ({}, {})", p.x, p.y),
            ));
        }
    }
    Ok(())
}

/// An axis-aligned range in plot units (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Bounds {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl Bounds {
    /// Nothing yet.
    pub const EMPTY: Bounds =
        Bounds { x0: f64::INFINITY, x1: f64::NEG_INFINITY, y0: f64::INFINITY, y1: f64::NEG_INFINITY };

    pub fn is_empty(&self) -> bool {
        !(self.x0 <= self.x1 && self.y0 <= self.y1)
    }

    pub fn include(&mut self, x: f64, y: f64) {
        self.x0 = self.x0.min(x);
        self.x1 = self.x1.max(x);
        self.y0 = self.y0.min(y);
        self.y1 = self.y1.max(y);
    }

    pub fn include_rect(&mut self, (a, b): ((f64, f64), (f64, f64))) {
        self.include(a.0, a.1);
        self.include(b.0, b.1);
    }

    /// Padded by `frac` of each side's length; an empty range becomes
    /// `default`, a zero-length side gets a width of 10 % of the other side
    /// (or 10 mm).
    pub fn padded(self, frac: f64, default: Bounds) -> Bounds {
        if self.is_empty() {
            return default;
        }
        let (mut dx, mut dy) = (self.x1 - self.x0, self.y1 - self.y0);
        let fallback = dx.max(dy).max(100.0) * 0.1;
        if dx <= 0.0 {
            dx = fallback;
        }
        if dy <= 0.0 {
            dy = fallback;
        }
        let (cx, cy) = ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0);
        let (hx, hy) = (dx * (0.5 + frac), dy * (0.5 + frac));
        Bounds { x0: cx - hx, x1: cx + hx, y0: cy - hy, y1: cy + hy }
    }

    /// Grown on one axis (about the centre) so that the range has the aspect
    /// ratio of a `w` x `h` pixel area: one unit in x is as long as one unit
    /// in y on screen.
    pub fn fit_aspect(self, w: u32, h: u32) -> Bounds {
        let (w, h) = (w.max(1) as f64, h.max(1) as f64);
        let (dx, dy) = (self.x1 - self.x0, self.y1 - self.y0);
        let per_px = (dx / w).max(dy / h);
        let (hx, hy) = (per_px * w / 2.0, per_px * h / 2.0);
        let (cx, cy) = ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0);
        Bounds { x0: cx - hx, x1: cx + hx, y0: cy - hy, y1: cy + hy }
    }

    fn x(&self) -> Range<f64> {
        self.x0..self.x1
    }

    fn y(&self) -> Range<f64> {
        self.y0..self.y1
    }

    /// Area of the overlap with another rectangle.
    pub fn overlap(&self, o: &Bounds) -> f64 {
        let w = (self.x1.min(o.x1) - self.x0.max(o.x0)).max(0.0);
        let h = (self.y1.min(o.y1) - self.y0.max(o.y0)).max(0.0);
        w * h
    }
}

/// The range used when a figure has no data at all (mm).
pub(crate) const DEFAULT_BOUNDS: Bounds = Bounds { x0: -100.0, x1: 100.0, y0: -100.0, y1: 100.0 };

/// A 2D chart over mm.
pub(crate) type MapChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const MARGIN: u32 = 18;
const X_LABEL_AREA: u32 = 60;
const Y_LABEL_AREA: u32 = 80;

/// Tick labels in mm: integers unless the span is short.
pub(crate) fn mm_label(v: f64, span: f64) -> String {
    let digits = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    };
    let s = format!("{v:.digits$}");
    // No "-0".
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A chart over `bounds` (mm), grown to an equal aspect ratio, with its axes,
/// tick labels in mm and a light grid drawn.
pub(crate) fn map_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    bounds: Bounds,
) -> Result<MapChart<'a, DB>, DrawError>
where
    DB::ErrorType: 'static,
{
    let build = |b: Bounds| {
        ChartBuilder::on(area)
            .margin(MARGIN)
            .margin_right(MARGIN + 12)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(b.x(), b.y())
    };
    // Building a chart without a caption draws nothing: the first one only
    // measures the plotting area.
    let (w, h) = build(DEFAULT_BOUNDS)?.plotting_area().dim_in_pixel();
    let bounds = bounds.fit_aspect(w, h);
    let mut chart = build(bounds)?;
    let (sx, sy) = (bounds.x1 - bounds.x0, bounds.y1 - bounds.y0);
    let fx = move |v: &f64| mm_label(*v, sx);
    let fy = move |v: &f64| mm_label(*v, sy);
    chart
        .configure_mesh()
        .x_desc("x (mm)")
        .y_desc("y (mm)")
        .x_labels(((w / 90) as usize).max(2))
        .y_labels(((h / 70) as usize).max(2))
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style((FONT, LABEL_SIZE))
        .axis_desc_style((FONT, DESC_SIZE))
        .bold_line_style(crate::colour::GRID_LINE)
        .light_line_style(TRANSPARENT)
        .draw()?;
    Ok(chart)
}

/// The area below a title line.
pub(crate) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, DrawError>
where
    DB::ErrorType: 'static,
{
    if title.trim().is_empty() {
        return Ok(root.margin(10, 0, 0, 0));
    }
    Ok(root.margin(12, 0, 0, 0).titled(title, (FONT, TITLE_SIZE))?)
}

/// The area below a title line and, when `note` has text, a smaller grey
/// line under it (its whitespace collapsed to single spaces).
pub(crate) fn titled_with_note<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    note: Option<&str>,
) -> Result<DrawingArea<DB, Shift>, DrawError>
where
    DB::ErrorType: 'static,
{
    let area = titled(root, title)?;
    match note.map(one_line).filter(|n| !n.is_empty()) {
        None => Ok(area),
        Some(note) => {
            let style = TextStyle::from((FONT, NOTE_SIZE).into_font()).color(&crate::colour::NOTE);
            Ok(area.titled(&note, style)?.margin(4, 0, 0, 0))
        }
    }
}

/// The legend corner of the plotting area that hides the least of what is
/// drawn: `ink` are the drawn shapes' bounding boxes (plot units), the
/// legend is about `legend_px` (w, h) pixels.
pub(crate) fn legend_corner(
    bounds: Bounds,
    plot_px: (u32, u32),
    legend_px: (f64, f64),
    ink: impl Iterator<Item = Bounds>,
) -> SeriesLabelPosition {
    let (ux, uy) =
        ((bounds.x1 - bounds.x0) / plot_px.0.max(1) as f64, (bounds.y1 - bounds.y0) / plot_px.1.max(1) as f64);
    let (w, h) = ((legend_px.0 + 20.0) * ux, (legend_px.1 + 20.0) * uy);
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            Bounds { x0: bounds.x1 - w, x1: bounds.x1, y0: bounds.y1 - h, y1: bounds.y1 },
        ),
        (SeriesLabelPosition::UpperLeft, Bounds { x0: bounds.x0, x1: bounds.x0 + w, y0: bounds.y1 - h, y1: bounds.y1 }),
        (
            SeriesLabelPosition::LowerRight,
            Bounds { x0: bounds.x1 - w, x1: bounds.x1, y0: bounds.y0, y1: bounds.y0 + h },
        ),
        (SeriesLabelPosition::LowerLeft, Bounds { x0: bounds.x0, x1: bounds.x0 + w, y0: bounds.y0, y1: bounds.y0 + h }),
    ];
    let mut score = [0.0f64; 4];
    for b in ink {
        // Lines and points have no area: count them as a few pixels wide.
        let b = Bounds { x0: b.x0 - 2.0 * ux, x1: b.x1 + 2.0 * ux, y0: b.y0 - 2.0 * uy, y1: b.y1 + 2.0 * uy };
        for (s, (_, c)) in score.iter_mut().zip(&corners) {
            *s += c.overlap(&b);
        }
    }
    let best = (0..4).fold(0, |best, i| if score[i] < score[best] { i } else { best });
    corners[best].0.clone()
}

/// Rough pixel size of a legend with these labels.
pub(crate) fn legend_size(labels: &[&str]) -> (f64, f64) {
    let chars = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64;
    (chars * LEGEND_SIZE * 0.55 + 50.0, labels.len() as f64 * (LEGEND_SIZE + 8.0) + 14.0)
}

/// Draw the legend at `pos`.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(pos)
        .margin(12)
        .legend_area_size(28)
        .label_font((FONT, LEGEND_SIZE))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Clip the segment a-b to `b` (Liang-Barsky); `None` when it misses.
pub(crate) fn clip_segment(a: (f64, f64), b: (f64, f64), r: &Bounds) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - r.x0), (dx, r.x1 - a.0), (-dy, a.1 - r.y0), (dy, r.y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aspect_fit_grows_one_side() {
        let b = Bounds { x0: 0.0, x1: 100.0, y0: 0.0, y1: 100.0 }.fit_aspect(200, 100);
        assert_eq!((b.x0, b.x1, b.y0, b.y1), (-50.0, 150.0, 0.0, 100.0));
    }

    #[test]
    fn padding_and_degenerate_ranges() {
        let b = Bounds { x0: 0.0, x1: 100.0, y0: 10.0, y1: 10.0 }.padded(0.05, DEFAULT_BOUNDS);
        assert!((b.x0 + 5.0).abs() < 1e-12 && (b.x1 - 105.0).abs() < 1e-12);
        assert!(b.y1 > b.y0);
        assert_eq!(Bounds::EMPTY.padded(0.05, DEFAULT_BOUNDS), DEFAULT_BOUNDS);
    }

    #[test]
    fn clipping() {
        let r = Bounds { x0: 0.0, x1: 10.0, y0: 0.0, y1: 10.0 };
        let ((x0, y0), (x1, y1)) = clip_segment((5.0, -1e9), (5.0, 1e9), &r).unwrap();
        assert!(x0 == 5.0 && x1 == 5.0 && y0.abs() < 1e-6 && (y1 - 10.0).abs() < 1e-6);
        assert_eq!(clip_segment((-5.0, 0.0), (-5.0, 10.0), &r), None);
        assert_eq!(clip_segment((1.0, 1.0), (2.0, 2.0), &r), Some(((1.0, 1.0), (2.0, 2.0))));
    }

    #[test]
    fn mm_labels() {
        assert_eq!(mm_label(-0.0, 500.0), "0");
        assert_eq!(mm_label(-0.2, 500.0), "0");
        assert_eq!(mm_label(-250.0, 500.0), "-250");
        assert_eq!(mm_label(2.5, 10.0), "2.5");
    }
}
