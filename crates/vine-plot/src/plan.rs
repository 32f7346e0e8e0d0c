//! The motion plan figure: the shapes a plan passes through and its final
//! body over the scene, with the target pose.

use plotters::coord::Shift;
use plotters::prelude::*;
use vine_model::math::wrap_degrees;
use vine_model::{Point2, Pose, Scene};

use crate::PlanShape;
use crate::colour::{PLAN_FREE, PLAN_LOCKED, PLAN_STEP, PLAN_TARGET};
use crate::figures::{
    PAD, chart_frame, draw_base, draw_obstacles, draw_region, include_obstacles_near, mm, point_bounds, simplify,
    thick_polyline,
};
use crate::frame::{
    Bounds, DEFAULT_BOUNDS, DrawResult, Figure, draw_legend, legend_corner, legend_size, map_chart, titled_with_note,
};

/// Length of the arrow showing the target heading (mm).
pub(crate) const ARROW_MM: f64 = 40.0;
/// The smallest width and height of the plot range (mm).
const MIN_SPAN_MM: f64 = 100.0;
/// Line widths (px): intermediate shapes, the final body and its halo.
const STEP_WIDTH: u32 = 2;
const BODY_WIDTH: u32 = 5;
const HALO_WIDTH: u32 = 9;
/// Radii (px) of the target circle and of the joint dots.
const TARGET_RADIUS: i32 = 8;
/// Line width (px) of the target circle and arrow, and the circle's number of
/// vertices.
const TARGET_WIDTH: u32 = 3;
const RING_POINTS: usize = 32;
const JOINT_RADIUS: i32 = 5;
/// The shortest arrow on screen (px): 40 mm on a range over about 2 m.
const MIN_ARROW_PX: f64 = 40.0;
/// Arrow head length and half width (px).
const HEAD_LEN_PX: f64 = 16.0;
const HEAD_HALF_PX: f64 = 7.0;

/// A motion plan over its scene.
pub(crate) struct Plan<'a> {
    pub title: &'a str,
    pub note: Option<&'a str>,
    pub scene: &'a Scene,
    pub target: Pose,
    pub steps: &'a [PlanShape],
    pub last: &'a PlanShape,
}

/// The target heading as a unit direction: angle from +y, positive toward
/// +x.
fn heading_dir(phi: f64) -> (f64, f64) {
    let (s, c) = phi.sin_cos();
    (s, c)
}

/// The end of the target arrow (mm): `ARROW_MM` from the target along its
/// heading.
pub(crate) fn arrow_end(target: Pose) -> (f64, f64) {
    let (dx, dy) = heading_dir(target.phi);
    let (x, y) = mm(target.position());
    (x + ARROW_MM * dx, y + ARROW_MM * dy)
}

/// The legend label of the target: its heading in whole degrees in
/// `[-180, 180)`.
pub(crate) fn target_label(target: Pose) -> String {
    let deg = format!("{:.0}", wrap_degrees(target.phi.to_degrees()));
    let deg = if deg == "-0" { "0".to_string() } else { deg };
    format!("target (heading {deg}\u{b0})")
}

/// `b` grown about its centre so that each side is at least `min` long.
pub(crate) fn at_least(b: Bounds, min: f64) -> Bounds {
    let grow = |lo: f64, hi: f64| {
        let half = ((hi - lo) / 2.0).max(min / 2.0);
        let c = (lo + hi) / 2.0;
        (c - half, c + half)
    };
    let (x0, x1) = grow(b.x0, b.x1);
    let (y0, y1) = grow(b.y0, b.y1);
    Bounds { x0, x1, y0, y1 }
}

/// The label of the intermediate shapes.
pub(crate) fn steps_label(n: usize) -> String {
    if n == 1 { "intermediate shape (1 step)".to_string() } else { format!("intermediate shapes ({n} steps)") }
}

fn shape_points(shape: &PlanShape) -> impl Iterator<Item = &Point2> {
    shape.segments.iter().flatten()
}

impl Figure for Plan<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let scene = self.scene;
        let area = titled_with_note(root, self.title, self.note)?;

        // The range: obstacles, base, target and arrow, every shape.
        let mut b = Bounds::EMPTY;
        let (bx, by) = mm(scene.base.position());
        b.include(bx, by);
        let (tx, ty) = mm(self.target.position());
        let (ax, ay) = arrow_end(self.target);
        b.include(tx, ty);
        b.include(ax, ay);
        for p in self.steps.iter().chain(std::iter::once(self.last)).flat_map(shape_points) {
            let (x, y) = mm(*p);
            b.include(x, y);
        }
        include_obstacles_near(&mut b, scene);
        let mut chart = map_chart(&area, at_least(b.padded(PAD, DEFAULT_BOUNDS), MIN_SPAN_MM))?;
        let (bounds, px) = chart_frame(&chart);
        // Plot units (mm) per pixel.
        let (ux, uy) = ((bounds.x1 - bounds.x0) / px.0.max(1) as f64, (bounds.y1 - bounds.y0) / px.1.max(1) as f64);
        let tolerance = 0.3 * ux;
        let mut ink: Vec<Bounds> = Vec::new();
        let mut labels: Vec<String> = Vec::new();

        draw_region(&mut chart, scene, &bounds, &mut labels)?;
        draw_obstacles(&mut chart, scene, &bounds, &mut ink, &mut labels)?;

        // The intermediate shapes, thin and light, below everything else.
        let simplified = |seg: &Vec<Point2>| simplify(&seg.iter().map(|p| mm(*p)).collect::<Vec<_>>(), tolerance);
        let step_style = PLAN_STEP.stroke_width(STEP_WIDTH);
        let mut drawn_steps = 0;
        for step in self.steps {
            let lines: Vec<Vec<(f64, f64)>> = step.segments.iter().map(simplified).collect();
            ink.extend(lines.iter().flatten().map(|&(x, y)| point_bounds(x, y)));
            chart.draw_series(lines.into_iter().filter(|l| l.len() >= 2).map(|l| PathElement::new(l, step_style)))?;
            if shape_points(step).next().is_some() {
                drawn_steps += 1;
            }
        }
        if drawn_steps > 0 {
            let label = steps_label(self.steps.len());
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], step_style));
            labels.push(label);
        }

        // The final body: a white halo under all of it, then each segment in
        // its colour, then the joints.
        let last = self.last;
        let lines: Vec<Vec<(f64, f64)>> = last.segments.iter().map(simplified).collect();
        ink.extend(lines.iter().flatten().map(|&(x, y)| point_bounds(x, y)));
        for l in &lines {
            thick_polyline(&mut chart, l, WHITE.into(), HALO_WIDTH)?;
        }
        for (i, l) in lines.iter().enumerate() {
            let c = if i < last.locked { PLAN_LOCKED } else { PLAN_FREE };
            thick_polyline(&mut chart, l, c.into(), BODY_WIDTH)?;
        }
        let locked = last.locked.min(lines.len());
        let has_points = |range: std::ops::Range<usize>| lines[range].iter().any(|l| !l.is_empty());
        for (name, c, present) in [
            ("locked segment", PLAN_LOCKED, has_points(0..locked)),
            ("free segment", PLAN_FREE, has_points(locked..lines.len())),
        ] {
            if present {
                chart
                    .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())?
                    .label(name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(BODY_WIDTH)));
                labels.push(name.into());
            }
        }
        let joints: Vec<(f64, f64)> =
            lines.iter().take(lines.len().saturating_sub(1)).filter_map(|l| l.last().copied()).collect();
        chart.draw_series(joints.iter().map(|&p| Circle::new(p, JOINT_RADIUS + 2, WHITE.filled())))?;
        chart.draw_series(joints.iter().map(|&p| Circle::new(p, JOINT_RADIUS, BLACK.filled())))?;

        // The target: a circle and an arrow along its heading.
        let (dx, dy) = heading_dir(self.target.phi);
        // At least `MIN_ARROW_PX` long on screen, so that a large range
        // still shows it beyond the circle.
        let arrow = ARROW_MM.max(MIN_ARROW_PX * ux);
        let (ax, ay) = (tx + arrow * dx, ty + arrow * dy);
        let target_style = PLAN_TARGET.stroke_width(TARGET_WIDTH);
        // The head in pixels, drawn in plot units: back along the arrow and
        // to either side (a pixel is `ux` mm wide and `uy` mm tall).
        let head =
            |along: f64, side: f64| (ax - along * dx * ux + side * dy * ux, ay - along * dy * uy - side * dx * uy);
        // The shaft from the circle to the head (none when they overlap).
        let r = TARGET_RADIUS as f64;
        let shaft = [(tx + r * dx * ux, ty + r * dy * uy), head(HEAD_LEN_PX * 0.6, 0.0)];
        // The circle as a closed polyline: a bitmap draws a stroked circle
        // with gaps.
        let ring: Vec<(f64, f64)> = (0..=RING_POINTS)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / RING_POINTS as f64;
                (tx + r * a.cos() * ux, ty + r * a.sin() * uy)
            })
            .collect();
        thick_polyline(&mut chart, &ring, PLAN_TARGET.into(), TARGET_WIDTH)?;
        chart.draw_series(std::iter::once(PathElement::new(shaft.to_vec(), target_style)))?;
        let label = target_label(self.target);
        chart
            .draw_series(std::iter::once(Polygon::new(
                vec![(ax, ay), head(HEAD_LEN_PX, HEAD_HALF_PX), head(HEAD_LEN_PX, -HEAD_HALF_PX)],
                PLAN_TARGET.filled(),
            )))?
            .label(label.as_str())
            .legend(move |(x, y)| {
                let ring = (0..=16).map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 16.0;
                    ((5.0 + 5.0 * a.cos()).round() as i32, (5.0 * a.sin()).round() as i32)
                });
                EmptyElement::at((x, y))
                    + PathElement::new(ring.collect::<Vec<_>>(), PLAN_TARGET.stroke_width(2))
                    + PathElement::new(vec![(10, 0), (14, 0)], PLAN_TARGET.stroke_width(2))
                    + Polygon::new(vec![(21, 0), (13, -5), (13, 5)], PLAN_TARGET.filled())
            });
        labels.push(label);
        ink.push(Bounds { x0: tx.min(ax), x1: tx.max(ax), y0: ty.min(ay), y1: ty.max(ay) });

        draw_base(&mut chart, scene, &bounds, &mut ink, &mut labels)?;

        let label_refs: Vec<&str> = labels.iter().map(String::as_str).collect();
        let pos = legend_corner(bounds, px, legend_size(&label_refs), ink.into_iter());
        draw_legend(&mut chart, pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrow_follows_the_heading_convention() {
        let (x, y) = arrow_end(Pose::new(0.0, 0.35, 0.0));
        assert!(x.abs() < 1e-9 && (y - 390.0).abs() < 1e-9);
        let (x, y) = arrow_end(Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((x - 40.0).abs() < 1e-9 && y.abs() < 1e-9);
    }

    #[test]
    fn target_labels_are_whole_wrapped_degrees() {
        assert_eq!(target_label(Pose::new(0.0, 0.0, 0.0)), "target (heading 0\u{b0})");
        assert_eq!(target_label(Pose::new(0.0, 0.0, -1e-4)), "target (heading 0\u{b0})");
        assert_eq!(target_label(Pose::new(0.0, 0.0, 3.0 * std::f64::consts::PI / 2.0)), "target (heading -90\u{b0})");
    }

    #[test]
    fn small_ranges_grow_to_the_minimum() {
        let b = at_least(Bounds { x0: 0.0, x1: 10.0, y0: -300.0, y1: 300.0 }, 100.0);
        assert_eq!((b.x0, b.x1, b.y0, b.y1), (-45.0, 55.0, -300.0, 300.0));
        assert_eq!(steps_label(1), "intermediate shape (1 step)");
        assert_eq!(steps_label(3), "intermediate shapes (3 steps)");
    }
}
