//! Calibration figures: x-y plots of measurements with model lines (the
//! paper's Fig. 8, tendon tension against bend angle per body pressure, and
//! Fig. 9, locking friction per length against locking pressure per
//! curvature; residual plots; the growth law with its threshold interval),
//! and a measured body shape against a fitted or planned one.
//!
//! The inputs are plain numbers in the units the axes name, so that this
//! module does not depend on the fitting code: the caller builds an
//! [`XyPlot`] or a [`ShapePlot`] and writes it with [`xy_plot`] or
//! [`shape_plot`]. As every figure of the crate, the output format comes from
//! the file name (`.svg` or `.png`) and the file is written atomically.
//!
//! ```no_run
//! use std::path::Path;
//! use vine_plot::calib::{Line, Series, XyPlot, xy_plot};
//! let (r, k) = (0.025_f64, 1.2);
//! let model = |p_kpa: f64| std::f64::consts::PI * r * r * p_kpa * 1e3 / 2.0 - k;
//! let plot = XyPlot {
//!     title: "Tension force versus bending angle".into(),
//!     x_label: "bend angle (deg)".into(),
//!     y_label: "tendon tension (N)".into(),
//!     series: vec![Series { label: "14 kPa".into(), points: vec![(10.0, 12.1), (45.0, 12.6), (90.0, 12.4)] }],
//!     lines: vec![Line { label: None, points: vec![(0.0, model(14.0)), (90.0, model(14.0))], dashed: true, group: 0 }],
//!     ..XyPlot::default()
//! };
//! xy_plot(&plot, Path::new("figures/fig8.svg"))?;
//! # Ok::<(), vine_plot::PlotError>(())
//! ```

use std::f64::consts::{PI, TAU};
use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use vine_model::{Pose, Region, Scene};

use crate::PlotError;
use crate::colour::{self, BODY, LOCK, NOLOCK};
use crate::figures::{PAD, chart_frame, draw_base, point_bounds, simplify, thick_polyline};
use crate::frame::{
    self, Bounds, DEFAULT_BOUNDS, DESC_SIZE, DrawResult, FONT, Figure, LABEL_SIZE, MapChart, draw_legend,
    legend_corner, legend_size, map_chart, titled,
};

/// The data points of one group (one body pressure, one curvature, ...),
/// drawn as markers of one colour and shape with a legend entry `label`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend label, e.g. "28 kPa" (an empty label has no legend entry).
    pub label: String,
    /// The points `(x, y)` in the units of the axes.
    pub points: Vec<(f64, f64)>,
}

/// A model line: a polyline through `points`, solid or dashed, in the colour
/// of the series of index `group` (`usize::MAX`: black). A group beyond the
/// series takes the colour such a series would have.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Line {
    /// Legend label (none: no legend entry).
    pub label: Option<String>,
    /// The points `(x, y)` in the units of the axes (fewer than two draw
    /// nothing but still count for the plot range).
    pub points: Vec<(f64, f64)>,
    /// Whether the line is dashed.
    pub dashed: bool,
    /// The index of the series whose colour the line takes (`usize::MAX`:
    /// black).
    pub group: usize,
}

/// An x-y plot: markers per series, model lines, shaded x-intervals and an
/// optional y = 0 line, with a title, axis labels and a legend.
///
/// The plot range covers the points of every series and line and the bands,
/// with a margin of 5 %; the y axis starts at 0 when every y is positive
/// (and always includes 0 with `zero_line`). A zero-length range is widened
/// (by 10 % of its value, or to +-1 about 0), an empty plot shows [0, 1] on
/// both axes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct XyPlot {
    /// Title line (empty: none).
    pub title: String,
    /// The x axis label with its unit, e.g. "bend angle (deg)".
    pub x_label: String,
    /// The y axis label with its unit, e.g. "tendon tension (N)".
    pub y_label: String,
    /// The data groups; series `i` takes colour `i` and marker shape `i`
    /// (10 colours and 6 shapes, each cycled).
    pub series: Vec<Series>,
    /// Model lines, drawn below the markers.
    pub lines: Vec<Line>,
    /// Vertical shaded x-intervals `(from, to)` over the whole height (for
    /// example a threshold's 95 % interval); either order.
    pub bands: Vec<(f64, f64)>,
    /// Whether to draw a horizontal line at y = 0 (residual plots).
    pub zero_line: bool,
}

/// A measured body shape against fitted or planned ones, in mm, with equal
/// axis scales and the base at the origin.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShapePlot {
    /// Title line (empty: none).
    pub title: String,
    /// Measured marker positions (mm), drawn as dots ("markers").
    pub markers: Vec<(f64, f64)>,
    /// Labelled polylines (mm), e.g. `("fit (2 segments)", ...)`, `("plan",
    /// ...)`; curve `i` takes colour `i` of the series palette.
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
    /// Segment ends on the fit (mm), drawn as black dots ("segment end").
    pub joints: Vec<(f64, f64)>,
}

/// Write an x-y plot (Fig. 8, Fig. 9, residual and growth-law plots) to
/// `path`, SVG or PNG by its extension.
///
/// Markers are drawn per series in its colour and shape with its legend
/// entry; lines in their group's colour, 2 px, dashed when asked, with a
/// legend entry when labelled (after the series'); bands in light grey below
/// everything; the zero line thin and black. The legend goes to the corner
/// of the plotting area that hides the least.
///
/// A non-finite value in a series, line or band is a [`PlotError::Input`]
/// naming it.
pub fn xy_plot(plot: &XyPlot, path: &Path) -> Result<(), PlotError> {
    for (i, s) in plot.series.iter().enumerate() {
        check_points(path, || format!("series {i} ({:?})", s.label), &s.points)?;
    }
    for (i, l) in plot.lines.iter().enumerate() {
        let name = || match &l.label {
            Some(label) => format!("line {i} ({label:?})"),
            None => format!("line {i}"),
        };
        check_points(path, name, &l.points)?;
    }
    if let Some(i) = plot.bands.iter().position(|b| !(b.0.is_finite() && b.1.is_finite())) {
        let (a, b) = plot.bands[i];
        return Err(input_error(path, format!("band {i}: non-finite interval ({a}, {b})")));
    }
    let (x, y) = xy_ranges(plot);
    for (axis, r) in [("x", &x), ("y", &y)] {
        if !((r.end - r.start).is_finite() && r.end > r.start) {
            return Err(input_error(path, format!("the {axis} values span too wide a range to plot")));
        }
    }
    frame::render(path, &XyFigure { plot, x, y })
}

/// Write a body shape figure to `path`, SVG or PNG by its extension: the
/// curves as thick lines in the series colours, the markers as dark red dots
/// on top, the joints as black dots, and the base at the origin as a black
/// triangle pointing along +y (the base heading of the model), with a legend;
/// axes "x (mm)" and "y (mm)" with equal scales (1 mm in x is as long as
/// 1 mm in y). The range covers the origin and everything drawn, padded by
/// 5 %.
///
/// A non-finite coordinate is a [`PlotError::Input`] naming it.
pub fn shape_plot(plot: &ShapePlot, path: &Path) -> Result<(), PlotError> {
    check_points(path, || "markers".to_string(), &plot.markers)?;
    for (i, (label, points)) in plot.curves.iter().enumerate() {
        check_points(path, || format!("curve {i} ({label:?})"), points)?;
    }
    check_points(path, || "joints".to_string(), &plot.joints)?;
    frame::render(path, &ShapeFigure { plot })
}

fn input_error(path: &Path, message: String) -> PlotError {
    PlotError::Input { path: path.display().to_string(), message }
}

/// Every point must be finite; the error names the first that is not.
fn check_points(path: &Path, name: impl FnOnce() -> String, points: &[(f64, f64)]) -> Result<(), PlotError> {
    match points.iter().position(|p| !(p.0.is_finite() && p.1.is_finite())) {
        Some(i) => {
            let (x, y) = points[i];
            Err(input_error(path, format!("{}, point {i}: non-finite value ({x}, {y})", name())))
        }
        None => Ok(()),
    }
}

/// The series palette: the paper's blue and orange, then the rest of the
/// usual ten-colour cycle.
const PALETTE: [RGBColor; 10] = [
    NOLOCK,
    LOCK,
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of group `group` (`usize::MAX`: black).
pub(crate) fn group_colour(group: usize) -> RGBColor {
    if group == usize::MAX { BLACK } else { PALETTE[group % PALETTE.len()] }
}

/// Shaded bands (light grey, translucent so the grid shows through).
const BAND: RGBColor = RGBColor(170, 170, 170);
const BAND_ALPHA: f64 = 0.35;
/// Marker size (px, about the radius).
const MARKER_R: f64 = 6.0;
/// Model line width (px) and dash pattern (px on, px off).
const LINE_WIDTH: u32 = 2;
const DASH: (i32, i32) = (10, 7);
/// Chart margins and label areas (px), as in the map figures.
const MARGIN: u32 = 18;
const X_LABEL_AREA: u32 = 60;
const Y_LABEL_AREA: u32 = 80;
/// Shape figure: measured markers, joints, curves.
const SHAPE_MARKER: RGBColor = BODY[4];
const SHAPE_MARKER_R: i32 = 5;
const JOINT_R: i32 = 5;
const CURVE_WIDTH: u32 = 3;

/// The outline of marker shape `group` (circle, square, triangle up,
/// diamond, triangle down, pentagon, cycled) in pixels about its centre.
fn marker_shape(group: usize) -> Vec<(i32, i32)> {
    let poly = |n: usize, r: f64, rot: f64| -> Vec<(i32, i32)> {
        (0..n)
            .map(|i| {
                let a = rot + TAU * i as f64 / n as f64;
                ((r * a.sin()).round() as i32, (-r * a.cos()).round() as i32)
            })
            .collect()
    };
    let r = MARKER_R;
    match group % 6 {
        0 => poly(16, r, 0.0),
        1 => poly(4, r * 1.15, PI / 4.0),
        2 => poly(3, r * 1.3, 0.0),
        3 => poly(4, r * 1.25, 0.0),
        4 => poly(3, r * 1.3, PI),
        _ => poly(5, r * 1.1, 0.0),
    }
}

/// `lo..hi` widened when it has no length (by 10 % of its value, or to +-1
/// about 0) and padded by `PAD` of its length on each side (not below when
/// `keep_lo`); an empty range (`lo > hi`) is `0..1`.
fn axis_range(lo: f64, hi: f64, keep_lo: bool) -> Range<f64> {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return 0.0..1.0;
    }
    let (mut lo, mut hi, mut keep_lo) = (lo, hi, keep_lo);
    let scale = lo.abs().max(hi.abs());
    if hi - lo <= 1e-9 * scale || hi - lo < 1e-100 {
        let half = if scale > 1e-100 { 0.1 * scale } else { 1.0 };
        (lo, hi, keep_lo) = (lo - half, hi + half, false);
    }
    let m = PAD * (hi - lo);
    (if keep_lo { lo } else { lo - m })..(hi + m)
}

/// The x and y ranges of an x-y plot.
fn xy_ranges(plot: &XyPlot) -> (Range<f64>, Range<f64>) {
    let mut b = Bounds::EMPTY;
    for &(x, y) in plot.series.iter().flat_map(|s| &s.points).chain(plot.lines.iter().flat_map(|l| &l.points)) {
        b.include(x, y);
    }
    let (mut x0, mut x1) = (b.x0, b.x1);
    for &(a, c) in &plot.bands {
        x0 = x0.min(a.min(c));
        x1 = x1.max(a.max(c));
    }
    let (mut y0, mut y1) = (b.y0, b.y1);
    let has_y = y0 <= y1;
    // The paper's plots start at 0 when every value is positive.
    let positive = has_y && y0 > 0.0;
    if plot.zero_line || positive {
        y0 = if has_y { y0.min(0.0) } else { 0.0 };
        y1 = if has_y { y1.max(0.0) } else { 0.0 };
    }
    (axis_range(x0, x1, false), axis_range(y0, y1, positive))
}

/// The number of decimals that writes every tick plotters puts on `range`
/// for `n` labels exactly (0 to 12).
fn tick_digits(range: &Range<f64>, n: usize) -> usize {
    let ticks = RangedCoordf64::from(range.clone()).key_points(n);
    // The tick spacing (a single tick: the span).
    let step = ticks.windows(2).map(|w| (w[1] - w[0]).abs()).fold(range.end - range.start, f64::min);
    (0..=12)
        .find(|&d| {
            let s = 10f64.powi(d as i32);
            ticks.iter().all(|t| ((t * s).round() - t * s).abs() <= 1e-6 * step * s)
        })
        .unwrap_or(12)
}

/// A tick label with `digits` decimals (no "-0").
fn value_label(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A legend entry of a line: a 20 px stroke, dashed or solid.
fn line_legend<DB: DrawingBackend>(
    anno: &mut plotters::chart::SeriesAnno<'_, DB>,
    label: &str,
    style: ShapeStyle,
    dashed: bool,
) {
    anno.label(label);
    if dashed {
        anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 20, y)], 6, 4, style));
    } else {
        anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
}

/// The bounding box of each segment of a polyline (a single point: itself).
fn segment_bounds(points: &[(f64, f64)]) -> impl Iterator<Item = Bounds> + '_ {
    let single = (points.len() == 1).then(|| point_bounds(points[0].0, points[0].1));
    points
        .windows(2)
        .map(|w| Bounds {
            x0: w[0].0.min(w[1].0),
            x1: w[0].0.max(w[1].0),
            y0: w[0].1.min(w[1].1),
            y1: w[0].1.max(w[1].1),
        })
        .chain(single)
}

struct XyFigure<'a> {
    plot: &'a XyPlot,
    x: Range<f64>,
    y: Range<f64>,
}

impl Figure for XyFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let plot = self.plot;
        let area = titled(root, &plot.title)?;
        let mut chart: MapChart<'_, DB> = ChartBuilder::on(&area)
            .margin(MARGIN)
            .margin_right(MARGIN + 12)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA)
            .build_cartesian_2d(self.x.clone(), self.y.clone())?;
        let (w, h) = chart.plotting_area().dim_in_pixel();
        let (nx, ny) = (((w / 90) as usize).max(2), ((h / 70) as usize).max(2));
        let (dx, dy) = (tick_digits(&self.x, nx), tick_digits(&self.y, ny));
        let fx = move |v: &f64| value_label(*v, dx);
        let fy = move |v: &f64| value_label(*v, dy);
        chart
            .configure_mesh()
            .x_desc(plot.x_label.as_str())
            .y_desc(plot.y_label.as_str())
            .x_labels(nx)
            .y_labels(ny)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, LABEL_SIZE))
            .axis_desc_style((FONT, DESC_SIZE))
            .bold_line_style(colour::GRID_LINE)
            .light_line_style(TRANSPARENT)
            .draw()?;
        let (bounds, px) = chart_frame(&chart);
        let mut ink: Vec<Bounds> = Vec::new();
        let mut labels: Vec<String> = Vec::new();

        // Bands over the whole height, below everything.
        chart.draw_series(plot.bands.iter().map(|&(a, b)| {
            Rectangle::new([(a.min(b), bounds.y0), (a.max(b), bounds.y1)], BAND.mix(BAND_ALPHA).filled())
        }))?;
        if plot.zero_line {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(bounds.x0, 0.0), (bounds.x1, 0.0)],
                BLACK.stroke_width(1),
            )))?;
            ink.push(Bounds { x0: bounds.x0, x1: bounds.x1, y0: 0.0, y1: 0.0 });
        }

        // Model lines (their legend entries come after the series').
        for line in &plot.lines {
            let style = group_colour(line.group).stroke_width(LINE_WIDTH);
            if line.points.len() >= 2 {
                if line.dashed {
                    let pts = line.points.clone();
                    chart.draw_series(std::iter::once(DashedPathElement::new(pts, DASH.0, DASH.1, style)))?;
                } else {
                    chart.draw_series(std::iter::once(PathElement::new(line.points.clone(), style)))?;
                }
            }
            ink.extend(segment_bounds(&line.points));
        }

        // Markers, one colour and shape per series.
        for (i, s) in plot.series.iter().enumerate() {
            let c = group_colour(i);
            let shape = marker_shape(i);
            let anno = chart
                .draw_series(s.points.iter().map(|&p| EmptyElement::at(p) + Polygon::new(shape.clone(), c.filled())))?;
            ink.extend(s.points.iter().map(|&(x, y)| point_bounds(x, y)));
            if !s.label.is_empty() {
                anno.label(s.label.as_str())
                    .legend(move |(x, y)| EmptyElement::at((x + 10, y)) + Polygon::new(shape.clone(), c.filled()));
                labels.push(s.label.clone());
            }
        }
        for line in &plot.lines {
            if let Some(label) = line.label.as_deref().filter(|l| !l.is_empty()) {
                let style = group_colour(line.group).stroke_width(LINE_WIDTH);
                let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
                line_legend(anno, label, style, line.dashed);
                labels.push(label.to_string());
            }
        }

        if labels.is_empty() {
            return Ok(());
        }
        let label_refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let pos = legend_corner(bounds, px, legend_size(&label_refs), ink.into_iter());
        draw_legend(&mut chart, pos)
    }
}

struct ShapeFigure<'a> {
    plot: &'a ShapePlot,
}

impl Figure for ShapeFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let plot = self.plot;
        let area = titled(root, &plot.title)?;
        let mut b = Bounds::EMPTY;
        b.include(0.0, 0.0);
        for &(x, y) in plot.markers.iter().chain(plot.curves.iter().flat_map(|c| &c.1)).chain(&plot.joints) {
            b.include(x, y);
        }
        let mut chart = map_chart(&area, b.padded(PAD, DEFAULT_BOUNDS))?;
        let (bounds, px) = chart_frame(&chart);
        let tolerance = 0.3 * (bounds.x1 - bounds.x0) / px.0.max(1) as f64;
        let mut ink: Vec<Bounds> = Vec::new();
        let mut labels: Vec<String> = Vec::new();

        for (i, (label, points)) in plot.curves.iter().enumerate() {
            let c = group_colour(i);
            let pts = simplify(points, tolerance);
            thick_polyline(&mut chart, &pts, c.into(), CURVE_WIDTH)?;
            ink.extend(segment_bounds(&pts));
            if !label.is_empty() {
                let style = c.stroke_width(CURVE_WIDTH);
                let anno = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?;
                line_legend(anno, label, style, false);
                labels.push(label.clone());
            }
        }
        if !plot.joints.is_empty() {
            chart.draw_series(plot.joints.iter().map(|&p| Circle::new(p, JOINT_R + 2, WHITE.filled())))?;
            chart
                .draw_series(plot.joints.iter().map(|&p| Circle::new(p, JOINT_R, BLACK.filled())))?
                .label("segment end")
                .legend(|(x, y)| Circle::new((x + 10, y), JOINT_R, BLACK.filled()));
            ink.extend(plot.joints.iter().map(|&(x, y)| point_bounds(x, y)));
            labels.push("segment end".into());
        }
        if !plot.markers.is_empty() {
            chart
                .draw_series(plot.markers.iter().map(|&p| Circle::new(p, SHAPE_MARKER_R, SHAPE_MARKER.filled())))?
                .label("markers")
                .legend(|(x, y)| Circle::new((x + 10, y), SHAPE_MARKER_R, SHAPE_MARKER.filled()));
            ink.extend(plot.markers.iter().map(|&(x, y)| point_bounds(x, y)));
            labels.push("markers".into());
        }
        let base = Scene { name: "shape".into(), base: Pose::BASE, obstacles: Vec::new(), region: Region::All };
        draw_base(&mut chart, &base, &bounds, &mut ink, &mut labels)?;

        let label_refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let pos = legend_corner(bounds, px, legend_size(&label_refs), ink.into_iter());
        draw_legend(&mut chart, pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(r: Range<f64>, lo: f64, hi: f64) -> bool {
        (r.start - lo).abs() < 1e-9 && (r.end - hi).abs() < 1e-9
    }

    #[test]
    fn ranges_pad_widen_and_start_at_zero() {
        assert!(close(axis_range(0.0, 10.0, false), -0.5, 10.5));
        assert!(close(axis_range(0.0, 10.0, true), 0.0, 10.5));
        // One value: widened by 10 % of it, then padded.
        assert!(close(axis_range(5.0, 5.0, false), 4.45, 5.55));
        assert!(close(axis_range(0.0, 0.0, true), -1.1, 1.1));
        assert!(close(axis_range(f64::INFINITY, f64::NEG_INFINITY, false), 0.0, 1.0));

        let plot = XyPlot {
            series: vec![Series { label: "a".into(), points: vec![(1.0, 2.0), (3.0, 4.0)] }],
            bands: vec![(6.0, 5.0)],
            ..XyPlot::default()
        };
        let (x, y) = xy_ranges(&plot);
        assert!(close(x, 0.75, 6.25));
        assert!(close(y, 0.0, 4.2));
        // Negative values keep their own range; a zero line adds 0.
        let mut plot = XyPlot {
            series: vec![Series { label: "r".into(), points: vec![(0.0, -2.0), (1.0, -1.0)] }],
            ..XyPlot::default()
        };
        assert!(close(xy_ranges(&plot).1, -2.05, -0.95));
        plot.zero_line = true;
        assert!(close(xy_ranges(&plot).1, -2.1, 0.1));
        let (x, y) = xy_ranges(&XyPlot::default());
        assert!(close(x, 0.0, 1.0) && close(y, 0.0, 1.0));
    }

    #[test]
    fn tick_labels_have_the_digits_of_the_ticks() {
        assert_eq!(tick_digits(&(-4.5..94.5), 9), 0);
        assert_eq!(tick_digits(&(4.4..17.6), 9), 0);
        assert_eq!(tick_digits(&(0.0..0.33), 10), 2);
        assert_eq!(tick_digits(&(-0.033..0.033), 10), 2);
        assert_eq!(tick_digits(&(1.0e-7..3.2e-7), 5), 8);
        assert_eq!(value_label(30.0, 0), "30");
        assert_eq!(value_label(0.25, 2), "0.25");
        assert_eq!(value_label(-0.0001, 2), "0.00");
        assert_eq!(value_label(-2.5, 1), "-2.5");
    }

    #[test]
    fn colours_and_markers() {
        assert_eq!(group_colour(0), NOLOCK);
        assert_eq!(group_colour(1), LOCK);
        assert_eq!(group_colour(10), NOLOCK);
        assert_eq!(group_colour(usize::MAX), BLACK);
        for g in 0..6 {
            assert!(marker_shape(g).len() >= 3);
            assert_ne!(marker_shape(g), marker_shape(g + 1));
        }
    }
}
