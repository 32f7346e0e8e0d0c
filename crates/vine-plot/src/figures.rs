//! The four figures.

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use vine_model::scene::{Obstacle, Region};
use vine_model::{Point2, Scene};

use crate::cells::{CellRect, merge_runs, occupied_bounds_mm};
use crate::colour::{self, BODY, LOCK, LOCK_CELL, NOLOCK, NOLOCK_CELL, OBSTACLE};
use crate::frame::{
    Bounds, DEFAULT_BOUNDS, DESC_SIZE, DrawResult, FONT, Figure, LABEL_SIZE, MapChart, clip_segment, draw_legend,
    legend_corner, legend_size, map_chart, titled,
};
use crate::{Body, CellGrid, HeadingPoint};

/// Padding of every plot range (fraction of each side).
pub(crate) const PAD: f64 = 0.05;

fn occupied(v: f32) -> Option<()> {
    CellGrid::is_occupied_value(v).then_some(())
}

/// A cell size in mm for labels ("5", "2.5").
fn h_mm(h: f64) -> String {
    format!("{}", (h * 1e6).round() / 1e3)
}

fn rect_bounds<K>(r: &CellRect<K>, h: f64) -> Bounds {
    let ((x0, y0), (x1, y1)) = r.mm(h);
    Bounds { x0, x1, y0, y1 }
}

pub(crate) fn point_bounds(x: f64, y: f64) -> Bounds {
    Bounds { x0: x, x1: x, y0: y, y1: y }
}

pub(crate) fn mm(p: Point2) -> (f64, f64) {
    (p.x * 1000.0, p.y * 1000.0)
}

/// The plotted range of a map chart and its plotting area size in pixels.
pub(crate) fn chart_frame<DB: DrawingBackend>(chart: &MapChart<'_, DB>) -> (Bounds, (u32, u32)) {
    let (x, y) = (chart.x_range(), chart.y_range());
    (Bounds { x0: x.start, x1: x.end, y0: y.start, y1: y.end }, chart.plotting_area().dim_in_pixel())
}

/// Fig. 5(a).
pub(crate) struct Positions<'a> {
    pub title: &'a str,
    pub grid: &'a CellGrid,
}

impl Figure for Positions<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let g = self.grid;
        let area = titled(root, self.title)?;
        let mut b = Bounds::EMPTY;
        if let Some(r) = occupied_bounds_mm(g) {
            b.include_rect(r);
        }
        let mut chart = map_chart(&area, b.padded(PAD, DEFAULT_BOUNDS))?;
        let rects = merge_runs(g, occupied);
        let label = format!("reached: {} cells of {} mm", g.occupied_count(), h_mm(g.h));
        chart
            .draw_series(rects.iter().map(|r| {
                let (a, b) = r.mm(g.h);
                Rectangle::new([a, b], NOLOCK.filled())
            }))?
            .label(label.as_str())
            .legend(|(x, y)| Rectangle::new([(x, y - 7), (x + 14, y + 7)], NOLOCK.filled()));
        let (bounds, px) = chart_frame(&chart);
        let pos = legend_corner(bounds, px, legend_size(&[&label]), rects.iter().map(|r| rect_bounds(r, g.h)));
        draw_legend(&mut chart, pos)
    }
}

/// Fig. 5(b).
pub(crate) struct HeadingSpan<'a> {
    pub title: &'a str,
    pub grid: &'a CellGrid,
}

/// The top of the heading-span scale (deg).
const SPAN_MAX: f64 = 360.0;
/// Width of the colour bar strip (px).
const BAR_STRIP: u32 = 130;

impl Figure for HeadingSpan<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let g = self.grid;
        let area = titled(root, self.title)?;
        let width = area.dim_in_pixel().0;
        let (main, strip) = area.split_horizontally(width.saturating_sub(BAR_STRIP));
        let mut b = Bounds::EMPTY;
        if let Some(r) = occupied_bounds_mm(g) {
            b.include_rect(r);
        }
        let mut chart = map_chart(&main, b.padded(PAD, DEFAULT_BOUNDS))?;
        let rects = merge_runs(g, |v| CellGrid::is_occupied_value(v).then(|| colour::level(v as f64, SPAN_MAX)));
        chart.draw_series(rects.iter().map(|r| {
            let (a, b) = r.mm(g.h);
            Rectangle::new([a, b], colour::level_colour(r.key).filled())
        }))?;

        // The colour bar, as tall as the plotting area.
        let (_, yr) = chart.plotting_area().get_pixel_range();
        let base = strip.get_base_pixel();
        let (top, bottom) = (yr.start - base.1, yr.end - base.1);
        let (x0, x1) = (14, 42);
        let y_of = |t: f64| (bottom as f64 - t * (bottom - top) as f64).round() as i32;
        let top_level = (colour::LEVELS - 1) as f64;
        for l in 0..colour::LEVELS {
            let lo = ((l as f64 - 0.5) / top_level).max(0.0);
            let hi = ((l as f64 + 0.5) / top_level).min(1.0);
            strip.draw(&Rectangle::new([(x0, y_of(hi)), (x1, y_of(lo))], colour::level_colour(l).filled()))?;
        }
        strip.draw(&Rectangle::new([(x0, top), (x1, bottom)], BLACK.stroke_width(1)))?;
        let tick_style =
            TextStyle::from((FONT, LABEL_SIZE).into_font()).color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        for v in [0.0, 90.0, 180.0, 270.0, 360.0] {
            let y = y_of(v / SPAN_MAX);
            strip.draw(&PathElement::new(vec![(x1, y), (x1 + 6, y)], BLACK.stroke_width(1)))?;
            strip.draw(&Text::new(format!("{v:.0}"), (x1 + 9, y), tick_style.clone()))?;
        }
        let desc_style = TextStyle::from((FONT, DESC_SIZE).into_font().transform(FontTransform::Rotate270))
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        strip.draw(&Text::new("heading span (deg)", (x1 + 64, (top + bottom) / 2), desc_style))?;
        Ok(())
    }
}

/// Fig. 5(c).
pub(crate) struct Headings<'a> {
    pub title: &'a str,
    pub nolock: &'a [HeadingPoint],
    pub lock: &'a [HeadingPoint],
    pub max_points: usize,
}

/// At most `max` points of `points`, evenly strided (the first point always
/// included), in their order.
pub(crate) fn strided(points: &[HeadingPoint], max: usize) -> impl Iterator<Item = &HeadingPoint> + Clone {
    let n = points.len();
    let m = n.min(max);
    (0..m).map(move |i| &points[(i as u128 * n as u128 / m as u128) as usize])
}

/// The legend label of a heading series.
pub(crate) fn series_label(name: &str, n: usize, max: usize) -> String {
    if n > max { format!("{name} ({} of {} poses)", max, n) } else { format!("{name} ({} poses)", n) }
}

impl Figure for Headings<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let area = titled(root, self.title)?;
        let mut b = Bounds::EMPTY;
        for p in self.nolock.iter().chain(self.lock) {
            b.include(p.x * 1000.0, p.y * 1000.0);
        }
        let b = b.padded(PAD, DEFAULT_BOUNDS);
        let mut chart = ChartBuilder::on(&area).margin(10).build_cartesian_3d(b.x0..b.x1, -180.0..180.0, b.y0..b.y1)?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.55;
            pb.pitch = 0.3;
            pb.scale = 0.8;
            pb.into_matrix()
        });
        let (sx, sy) = (b.x1 - b.x0, b.y1 - b.y0);
        let fx = move |v: &f64| crate::frame::mm_label(*v, sx);
        let fz = move |v: &f64| crate::frame::mm_label(*v, sy);
        let fphi = |v: &f64| format!("{v:.0}");
        chart
            .configure_axes()
            .label_style((FONT, 15.0))
            .bold_grid_style(colour::GRID_LINE)
            .light_grid_style(TRANSPARENT)
            .max_light_lines(0)
            .x_labels(6)
            .y_labels(9)
            .z_labels(6)
            .x_formatter(&fx)
            .y_formatter(&fphi)
            .z_formatter(&fz)
            .draw()?;

        // Axis names beyond the tick labels: each horizontal axis is labelled
        // along its bottom edge lowest on screen, offset perpendicular to the
        // edge away from the floor's centre; phi left of the leftmost
        // vertical edge.
        let coord = chart.as_coord_spec();
        let px = |x: f64, phi: f64, y: f64| coord.translate(&(x, phi, y));
        let centre = px((b.x0 + b.x1) / 2.0, -180.0, (b.y0 + b.y1) / 2.0);
        let beside = |p: (i32, i32), q: (i32, i32), d: f64| {
            let mid = ((p.0 + q.0) as f64 / 2.0, (p.1 + q.1) as f64 / 2.0);
            let (ex, ey) = ((q.0 - p.0) as f64, (q.1 - p.1) as f64);
            let n = ex.hypot(ey).max(1.0);
            let (mut nx, mut ny) = (-ey / n, ex / n);
            if nx * (mid.0 - centre.0 as f64) + ny * (mid.1 - centre.1 as f64) < 0.0 {
                (nx, ny) = (-nx, -ny);
            }
            ((mid.0 + d * nx).round() as i32, (mid.1 + d * ny).round() as i32)
        };
        let lower = |a: [(i32, i32); 2], b: [(i32, i32); 2]| if b[0].1 + b[1].1 > a[0].1 + a[1].1 { b } else { a };
        let x_edge =
            lower([px(b.x0, -180.0, b.y0), px(b.x1, -180.0, b.y0)], [px(b.x0, -180.0, b.y1), px(b.x1, -180.0, b.y1)]);
        let y_edge =
            lower([px(b.x0, -180.0, b.y0), px(b.x0, -180.0, b.y1)], [px(b.x1, -180.0, b.y0), px(b.x1, -180.0, b.y1)]);
        let phi_mid = [(b.x0, b.y0), (b.x0, b.y1), (b.x1, b.y0), (b.x1, b.y1)]
            .into_iter()
            .map(|(x, y)| px(x, 0.0, y))
            .min_by_key(|p| p.0)
            .unwrap_or(centre);
        let desc =
            TextStyle::from((FONT, DESC_SIZE).into_font()).color(&BLACK).pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new("x (mm)", beside(x_edge[0], x_edge[1], 58.0), desc.clone()))?;
        root.draw(&Text::new("y (mm)", beside(y_edge[0], y_edge[1], 58.0), desc.clone()))?;
        let rotated = TextStyle::from((FONT, DESC_SIZE).into_font().transform(FontTransform::Rotate270))
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new("heading \u{3c6} (deg)", (phi_mid.0 - 68, phi_mid.1), rotated))?;

        let nolock_label = series_label("non-locking", self.nolock.len(), self.max_points);
        let lock_label = series_label("locking", self.lock.len(), self.max_points);
        // Both sets stay visible: the locking cloud first, the thin
        // non-locking sheet on top, both translucent so neither hides the
        // other (where a set is dense it darkens). Colours as in every figure: locking orange, non-locking
        // blue.
        for (points, c, alpha, label) in
            [(self.lock, LOCK, 0.45, &lock_label), (self.nolock, NOLOCK, 0.55, &nolock_label)]
        {
            chart
                .draw_series(
                    strided(points, self.max_points)
                        .map(|p| Circle::new((p.x * 1000.0, p.phi_deg, p.y * 1000.0), 1, c.mix(alpha).filled())),
                )?
                .label(label.as_str())
                .legend(move |(x, y)| Circle::new((x + 7, y), 5, c.filled()));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)
    }
}

/// Figs. 6 and 7.
pub(crate) struct SceneWorkspace<'a> {
    pub title: &'a str,
    pub scene: &'a Scene,
    pub nolock: &'a CellGrid,
    pub lock: &'a CellGrid,
    pub bodies: &'a [Body],
}

/// The finite parts of the region boundary inside `r` (mm).
pub(crate) fn region_edges(region: &Region, r: &Bounds) -> Vec<((f64, f64), (f64, f64))> {
    // Infinite ends become points well outside the plot before clipping.
    let big = 10.0 * ((r.x1 - r.x0) + (r.y1 - r.y0));
    let cx = |v: f64| (v * 1000.0).clamp(r.x0 - big, r.x1 + big);
    let cy = |v: f64| (v * 1000.0).clamp(r.y0 - big, r.y1 + big);
    let mut edges = Vec::new();
    match region {
        Region::All => {}
        Region::Box { x_min, x_max, y_min, y_max } => {
            for x in [*x_min, *x_max].into_iter().filter(|v| v.is_finite()) {
                edges.push(((cx(x), cy(*y_min)), (cx(x), cy(*y_max))));
            }
            for y in [*y_min, *y_max].into_iter().filter(|v| v.is_finite()) {
                edges.push(((cx(*x_min), cy(y)), (cx(*x_max), cy(y))));
            }
        }
        Region::Polygon { vertices } => {
            let n = vertices.len();
            for i in 0..n {
                let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                edges.push(((cx(a.x), cy(a.y)), (cx(b.x), cy(b.y))));
            }
        }
    }
    edges.into_iter().filter_map(|(a, b)| clip_segment(a, b, r)).filter(|(a, b)| a != b).collect()
}

/// The base marker: a triangle pointing along the base heading, `size` mm
/// long.
pub(crate) fn base_triangle(scene: &Scene, size: f64) -> Vec<(f64, f64)> {
    let s = size / 1000.0;
    [(0.0, 0.6 * s), (-0.4 * s, -0.4 * s), (0.4 * s, -0.4 * s)]
        .into_iter()
        .map(|(x, y)| mm(scene.base.transform_point(Point2::new(x, y))))
        .collect()
}

/// `points` with the points dropped that lie within `tolerance` of the line
/// through their kept neighbours (Ramer-Douglas-Peucker): a body sampled
/// every millimetre draws as a few dozen segments.
pub(crate) fn simplify(points: &[(f64, f64)], tolerance: f64) -> Vec<(f64, f64)> {
    if points.len() < 3 {
        return points.to_vec();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((i, j)) = stack.pop() {
        let (a, b) = (points[i], points[j]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = dx.hypot(dy);
        let dist = |p: (f64, f64)| {
            if len > 0.0 { ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / len } else { (p.0 - a.0).hypot(p.1 - a.1) }
        };
        let far = (i + 1..j).map(|k| (k, dist(points[k]))).fold((i, 0.0), |m, c| if c.1 > m.1 { c } else { m });
        if far.1 > tolerance {
            keep[far.0] = true;
            stack.push((i, far.0));
            stack.push((far.0, j));
        }
    }
    points.iter().zip(keep).filter_map(|(p, k)| k.then_some(*p)).collect()
}

/// A thick polyline drawn as separate segments with round joints. (A bitmap
/// rasterises a thick multi-point path as one polygon, which leaves thin
/// spots where the outline overlaps itself; single segments stay clean.)
pub(crate) fn thick_polyline<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    pts: &[(f64, f64)],
    colour: RGBAColor,
    width: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let style = ShapeStyle { color: colour, filled: false, stroke_width: width };
    chart.draw_series(pts.windows(2).map(|w| PathElement::new(vec![w[0], w[1]], style)))?;
    let r = (width / 2) as i32;
    if r > 0 {
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, r, colour.filled())))?;
    }
    Ok(())
}

/// The finite sides of the scene's region of interest inside `bounds` as a
/// dashed black line, with the legend entry "region of interest" (none when
/// no side shows).
pub(crate) fn draw_region<'a, DB: DrawingBackend + 'a>(
    chart: &mut MapChart<'a, DB>,
    scene: &Scene,
    bounds: &Bounds,
    labels: &mut Vec<String>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let dashed = BLACK.stroke_width(2);
    let edges = region_edges(&scene.region, bounds);
    if !edges.is_empty() {
        let label = "region of interest";
        chart
            .draw_series(edges.iter().map(|&(a, b)| DashedPathElement::new(vec![a, b], 10, 7, dashed)))?
            .label(label)
            .legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 20, y)], 6, 4, dashed));
        labels.push(label.into());
    }
    Ok(())
}

/// Grow `b` (mm) by the parts of the scene's obstacles within a quarter of
/// its size around it: obstacles count only near what the figure shows (a
/// 4 m wall must not shrink a 0.5 m workspace to a corner); they are drawn
/// clipped to the frame.
pub(crate) fn include_obstacles_near(b: &mut Bounds, scene: &Scene) {
    let content = b.padded(0.25, DEFAULT_BOUNDS);
    for o in &scene.obstacles {
        let (lo, hi) = o.bounds();
        let (lo, hi) = (mm(lo), mm(hi));
        let clipped = ((lo.0.max(content.x0), lo.1.max(content.y0)), (hi.0.min(content.x1), hi.1.min(content.y1)));
        if clipped.0.0 <= clipped.1.0 && clipped.0.1 <= clipped.1.1 {
            b.include_rect(clipped);
        }
    }
}

/// The scene's obstacles: segments as thick black lines, rectangles and
/// polygons filled dark grey with a black outline, with one legend entry
/// "obstacle" (styled as the first obstacle). Their bounding boxes go to
/// `ink`.
pub(crate) fn draw_obstacles<'a, DB: DrawingBackend + 'a>(
    chart: &mut MapChart<'a, DB>,
    scene: &Scene,
    frame: &Bounds,
    ink: &mut Vec<Bounds>,
    labels: &mut Vec<String>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let wall = BLACK.stroke_width(5);
    let outline = BLACK.stroke_width(2);
    for (i, o) in scene.obstacles.iter().enumerate() {
        let (lo, hi) = o.bounds();
        let seen = Bounds {
            x0: (lo.x * 1000.0).max(frame.x0),
            x1: (hi.x * 1000.0).min(frame.x1),
            y0: (lo.y * 1000.0).max(frame.y0),
            y1: (hi.y * 1000.0).min(frame.y1),
        };
        if seen.x0 <= seen.x1 && seen.y0 <= seen.y1 {
            ink.push(seen);
        }
        let anno = match o {
            Obstacle::Segment { a, b } => {
                let (a, b) = clip_segment(mm(*a), mm(*b), frame).unwrap_or((mm(*a), mm(*a)));
                chart.draw_series(std::iter::once(PathElement::new(vec![a, b], wall)))?
            }
            Obstacle::Rectangle { .. } => {
                let r = [(seen.x0, seen.y0), (seen.x1, seen.y1)];
                chart.draw_series(std::iter::once(Rectangle::new(r, OBSTACLE.filled())))?;
                chart.draw_series(std::iter::once(Rectangle::new(r, outline)))?
            }
            Obstacle::Polygon { vertices } => {
                let pts: Vec<(f64, f64)> = vertices.iter().map(|v| mm(*v)).collect();
                chart.draw_series(std::iter::once(Polygon::new(pts.clone(), OBSTACLE.filled())))?;
                let edges = pts.iter().zip(pts.iter().cycle().skip(1));
                chart.draw_series(edges.map(|(a, b)| PathElement::new(vec![*a, *b], outline)))?
            }
        };
        if i == 0 {
            anno.label("obstacle");
            if o.is_filled() {
                anno.legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + Rectangle::new([(0, -7), (20, 7)], OBSTACLE.filled())
                        + Rectangle::new([(0, -7), (20, 7)], outline)
                });
            } else {
                anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], wall));
            }
            labels.push("obstacle".into());
        }
    }
    Ok(())
}

/// The base marker (a black triangle 2.5 % of the longer side of `bounds`
/// long) with the legend entry "base"; its position goes to `ink`.
pub(crate) fn draw_base<'a, DB: DrawingBackend + 'a>(
    chart: &mut MapChart<'a, DB>,
    scene: &Scene,
    bounds: &Bounds,
    ink: &mut Vec<Bounds>,
    labels: &mut Vec<String>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let size = 0.025 * (bounds.x1 - bounds.x0).max(bounds.y1 - bounds.y0);
    let tri = base_triangle(scene, size);
    let (bx, by) = mm(scene.base.position());
    ink.push(point_bounds(bx, by));
    chart
        .draw_series(std::iter::once(Polygon::new(tri, BLACK.filled())))?
        .label("base")
        .legend(|(x, y)| Polygon::new(vec![(x + 10, y - 8), (x + 3, y + 7), (x + 17, y + 7)], BLACK.filled()));
    labels.push("base".into());
    Ok(())
}

impl Figure for SceneWorkspace<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let scene = self.scene;
        let area = titled(root, self.title)?;

        let mut b = Bounds::EMPTY;
        for g in [self.nolock, self.lock] {
            if let Some(r) = occupied_bounds_mm(g) {
                b.include_rect(r);
            }
        }
        for body in self.bodies {
            for p in &body.points {
                let (x, y) = mm(*p);
                let w = body.half_width * 1000.0;
                b.include_rect(((x - w, y - w), (x + w, y + w)));
            }
        }
        let (bx, by) = mm(scene.base.position());
        b.include(bx, by);
        include_obstacles_near(&mut b, scene);
        let mut chart = map_chart(&area, b.padded(PAD, DEFAULT_BOUNDS))?;
        let (bounds, px) = chart_frame(&chart);
        let mut ink: Vec<Bounds> = Vec::new();
        let mut labels: Vec<String> = Vec::new();

        // Reached cells: locking below, non-locking on top.
        for (g, c, name) in [(self.lock, LOCK_CELL, "locking"), (self.nolock, NOLOCK_CELL, "non-locking")] {
            if g.occupied_count() == 0 {
                // A figure of one mode: no legend entry for the other.
                continue;
            }
            let rects = merge_runs(g, occupied);
            let label = format!("{name} reach ({} cells)", g.occupied_count());
            chart
                .draw_series(rects.iter().map(|r| {
                    let (a, b) = r.mm(g.h);
                    Rectangle::new([a, b], c.filled())
                }))?
                .label(label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 7), (x + 20, y + 7)], c.filled()));
            ink.extend(rects.iter().map(|r| rect_bounds(r, g.h)));
            labels.push(label);
        }

        draw_region(&mut chart, scene, &bounds, &mut labels)?;
        draw_obstacles(&mut chart, scene, &bounds, &mut ink, &mut labels)?;

        draw_bodies(&mut chart, self.bodies, &bounds, px, &mut ink, &mut labels)?;

        draw_base(&mut chart, scene, &bounds, &mut ink, &mut labels)?;

        let label_refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let pos = legend_corner(bounds, px, legend_size(&label_refs), ink.into_iter());
        draw_legend(&mut chart, pos)
    }
}

/// Bodies: each as a translucent band of its width (so its clearance shows),
/// its centreline over a white halo, a dot at the tip, and a black bar
/// across the body where each lock ends (one legend entry "lock end").
/// Locking bodies take the locking colour, others the non-locking colour.
pub(crate) fn draw_bodies<'a, DB: DrawingBackend + 'a>(
    chart: &mut MapChart<'a, DB>,
    bodies: &[Body],
    bounds: &Bounds,
    px: (u32, u32),
    ink: &mut Vec<Bounds>,
    labels: &mut Vec<String>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let tolerance = 0.3 * (bounds.x1 - bounds.x0) / px.0.max(1) as f64;
    let mut lock_legend = false;
    for body in bodies {
        let c = if body.locking { BODY[1] } else { BODY[0] };
        let pts = simplify(&body.points.iter().map(|p| mm(*p)).collect::<Vec<_>>(), tolerance);
        ink.extend(pts.iter().map(|&(x, y)| point_bounds(x, y)));
        let w = body.half_width * 1000.0;
        if w > 0.0 && pts.len() >= 2 {
            let band = band_polygon(&pts, w);
            chart.draw_series(std::iter::once(Polygon::new(band.clone(), c.mix(0.22).filled())))?;
            let mut outline = band;
            outline.push(outline[0]);
            chart.draw_series(std::iter::once(PathElement::new(outline, c.mix(0.6).stroke_width(1))))?;
        }
        thick_polyline(chart, &pts, WHITE.into(), 7)?;
        thick_polyline(chart, &pts, c.into(), 3)?;
        let label = if w > 0.0 { format!("{} ({:.0} mm wide)", body.label, 2.0 * w) } else { body.label.clone() };
        chart.draw_series(pts.last().map(|&tip| Circle::new(tip, 5, c.filled())))?.label(label.as_str()).legend(
            move |(x, y)| {
                EmptyElement::at((x, y))
                    + Rectangle::new([(0, -6), (20, 6)], c.mix(0.22).filled())
                    + PathElement::new(vec![(0, 0), (20, 0)], c.stroke_width(3))
                    + Circle::new((20, 0), 4, c.filled())
            },
        );
        labels.push(label);
        // Lock ends: a bar across the body, 2 w + 6 mm long.
        let raw: Vec<(f64, f64)> = body.points.iter().map(|p| mm(*p)).collect();
        let bars: Vec<Vec<(f64, f64)>> = body
            .lock_ends
            .iter()
            .filter_map(|e| {
                let e = mm(*e);
                let n = normal_at(&raw, e)?;
                let half = w.max(5.0) + 3.0;
                Some(vec![(e.0 - n.0 * half, e.1 - n.1 * half), (e.0 + n.0 * half, e.1 + n.1 * half)])
            })
            .collect();
        if !bars.is_empty() {
            let style = BLACK.stroke_width(4);
            let anno = chart.draw_series(bars.into_iter().map(|b| PathElement::new(b, style)))?;
            if !lock_legend {
                anno.label("lock end")
                    .legend(move |(x, y)| PathElement::new(vec![(x + 10, y - 7), (x + 10, y + 7)], style));
                labels.push("lock end".into());
                lock_legend = true;
            }
        }
    }
    Ok(())
}

/// The unit normal (left of the direction of travel) of polyline `pts` at
/// point `i`, from its neighbours.
fn normal(pts: &[(f64, f64)], i: usize) -> Option<(f64, f64)> {
    let (a, b) = (pts[i.saturating_sub(1)], pts[(i + 1).min(pts.len() - 1)]);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let n = (dx * dx + dy * dy).sqrt();
    (n > 0.0).then(|| (-dy / n, dx / n))
}

/// The unit normal of polyline `pts` at its point nearest `e`.
fn normal_at(pts: &[(f64, f64)], e: (f64, f64)) -> Option<(f64, f64)> {
    let d = |p: (f64, f64)| (p.0 - e.0).powi(2) + (p.1 - e.1).powi(2);
    let i = (0..pts.len()).min_by(|&a, &b| d(pts[a]).total_cmp(&d(pts[b])))?;
    normal(pts, i)
}

/// The outline of a band of half-width `w` around polyline `pts`: the left
/// offset forward, then the right offset back (a point whose neighbours
/// coincide is offset by nothing).
fn band_polygon(pts: &[(f64, f64)], w: f64) -> Vec<(f64, f64)> {
    let offset = |i: usize, side: f64| {
        let (nx, ny) = normal(pts, i).unwrap_or((0.0, 0.0));
        (pts[i].0 + side * w * nx, pts[i].1 + side * w * ny)
    };
    (0..pts.len()).map(|i| offset(i, 1.0)).chain((0..pts.len()).rev().map(|i| offset(i, -1.0))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(n: usize) -> Vec<HeadingPoint> {
        (0..n).map(|i| HeadingPoint { x: i as f64, y: 0.0, phi_deg: 0.0 }).collect()
    }

    #[test]
    fn strided_subset_is_even_and_deterministic() {
        let p = pts(10);
        let xs: Vec<f64> = strided(&p, 4).map(|p| p.x).collect();
        assert_eq!(xs, vec![0.0, 2.0, 5.0, 7.0]);
        assert_eq!(strided(&p, 100).count(), 10);
        assert_eq!(strided(&p, 0).count(), 0);
        assert_eq!(strided(&[], 5).count(), 0);
        let big = pts(1_234_567);
        let a: Vec<f64> = strided(&big, 20_000).map(|p| p.x).collect();
        let b: Vec<f64> = strided(&big, 20_000).map(|p| p.x).collect();
        assert_eq!(a.len(), 20_000);
        assert_eq!(a, b);
        assert!(a.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn labels_say_when_subsampled() {
        assert_eq!(series_label("locking", 1_234_567, 20_000), "locking (20000 of 1234567 poses)");
        assert_eq!(series_label("non-locking", 12, 20_000), "non-locking (12 poses)");
    }

    #[test]
    fn simplify_keeps_corners_and_ends() {
        let line: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, 0.0)).collect();
        assert_eq!(simplify(&line, 0.1), vec![(0.0, 0.0), (100.0, 0.0)]);
        let mut corner = line.clone();
        corner.extend((1..=50).map(|i| (100.0, i as f64)));
        assert_eq!(simplify(&corner, 0.1), vec![(0.0, 0.0), (100.0, 0.0), (100.0, 50.0)]);
        assert_eq!(simplify(&[(1.0, 2.0)], 0.1), vec![(1.0, 2.0)]);
    }

    #[test]
    fn wall_gap_region_is_one_vertical_line() {
        let scene = Scene::built_in("wall_gap").unwrap();
        let r = Bounds { x0: -300.0, x1: 300.0, y0: -100.0, y1: 800.0 };
        let e = region_edges(&scene.region, &r);
        assert_eq!(e.len(), 1);
        let ((x0, y0), (x1, y1)) = e[0];
        assert!((x0 + 150.0).abs() < 1e-9 && (x1 + 150.0).abs() < 1e-9);
        assert!((y0 + 100.0).abs() < 1e-6 && (y1 - 800.0).abs() < 1e-6);
        assert!(region_edges(&Region::All, &r).is_empty());
    }
}
