//! Scenes: obstacles, the base pose and the region of interest
//! (docs/MODEL.md sections 7 and 8), and the point tests the reference collision
//! check uses.
//!
//! Obstacles are closed sets: line segments, axis-aligned rectangles and
//! simple polygons (filled). A body point is clear of an obstacle when its
//! distance to it is at least the body half-width w; a point at exactly w is
//! allowed. Floating point cannot tell "exactly w" from a rounding error
//! away, so the test allows [`DISTANCE_TOLERANCE`] (1 pm) below w: a point
//! exactly at w in exact arithmetic stays allowed.

use alloc::string::{String, ToString};
use alloc::vec::Vec;

use crate::math::{Point2, Pose};

/// Distance below w still counted as "at distance w" (m).
pub const DISTANCE_TOLERANCE: f64 = 1e-12;

/// One obstacle.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Obstacle {
    /// A line segment from `a` to `b` (a wall seen edge-on).
    Segment {
        /// One end (m).
        a: Point2,
        /// The other end (m).
        b: Point2,
    },
    /// A filled axis-aligned rectangle.
    Rectangle {
        /// Lower-left corner (m).
        min: Point2,
        /// Upper-right corner (m).
        max: Point2,
    },
    /// A filled simple polygon (vertices in order, not repeated at the end).
    Polygon {
        /// Vertices (m).
        vertices: Vec<Point2>,
    },
}

/// Squared distance from `p` to the segment `a`-`b`.
#[inline]
pub fn segment_distance_squared(p: Point2, a: Point2, b: Point2) -> f64 {
    let abx = b.x - a.x;
    let aby = b.y - a.y;
    let apx = p.x - a.x;
    let apy = p.y - a.y;
    let len2 = abx * abx + aby * aby;
    let mut t = if len2 > 0.0 { (apx * abx + apy * aby) / len2 } else { 0.0 };
    t = t.clamp(0.0, 1.0);
    let dx = apx - t * abx;
    let dy = apy - t * aby;
    dx * dx + dy * dy
}

/// Whether `p` is inside the polygon (even-odd rule; boundary points may go
/// either way, which does not matter here because the boundary is at
/// distance 0).
pub fn polygon_contains(vertices: &[Point2], p: Point2) -> bool {
    let mut inside = false;
    let n = vertices.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (vi, vj) = (vertices[i], vertices[j]);
        if (vi.y > p.y) != (vj.y > p.y) {
            let x = vj.x + (p.y - vj.y) * (vi.x - vj.x) / (vi.y - vj.y);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

impl Obstacle {
    /// Squared distance from `p` to the obstacle (0 inside a filled one).
    pub fn distance_squared(&self, p: Point2) -> f64 {
        match self {
            Obstacle::Segment { a, b } => segment_distance_squared(p, *a, *b),
            Obstacle::Rectangle { min, max } => {
                let dx = (min.x - p.x).max(p.x - max.x).max(0.0);
                let dy = (min.y - p.y).max(p.y - max.y).max(0.0);
                dx * dx + dy * dy
            }
            Obstacle::Polygon { vertices } => {
                if polygon_contains(vertices, p) {
                    return 0.0;
                }
                let n = vertices.len();
                (0..n)
                    .map(|i| segment_distance_squared(p, vertices[i], vertices[(i + 1) % n]))
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// Distance from `p` (m).
    pub fn distance(&self, p: Point2) -> f64 {
        libm::sqrt(self.distance_squared(p))
    }

    /// The boundary as segments (a segment obstacle is its own boundary).
    pub fn edges(&self) -> Vec<(Point2, Point2)> {
        let mut out = Vec::new();
        self.for_each_edge(|a, b| out.push((a, b)));
        out
    }

    /// Call `f` with each boundary segment, without allocating.
    #[inline]
    pub fn for_each_edge(&self, mut f: impl FnMut(Point2, Point2)) {
        match self {
            Obstacle::Segment { a, b } => f(*a, *b),
            Obstacle::Rectangle { min, max } => {
                let c = [*min, Point2::new(max.x, min.y), *max, Point2::new(min.x, max.y)];
                for i in 0..4 {
                    f(c[i], c[(i + 1) % 4]);
                }
            }
            Obstacle::Polygon { vertices } => {
                let n = vertices.len();
                for i in 0..n {
                    f(vertices[i], vertices[(i + 1) % n]);
                }
            }
        }
    }

    /// Whether the obstacle has an inside (rectangles and polygons).
    pub fn is_filled(&self) -> bool {
        !matches!(self, Obstacle::Segment { .. })
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Point2, Point2) {
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        self.for_each_edge(|a, b| {
            lo = Point2::new(lo.x.min(a.x).min(b.x), lo.y.min(a.y).min(b.y));
            hi = Point2::new(hi.x.max(a.x).max(b.x), hi.y.max(a.y).max(b.y));
        });
        (lo, hi)
    }
}

/// Which tip positions count (docs/MODEL.md section 7). Tests are strict: a tip
/// on the boundary does not count.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
pub enum Region {
    /// Every tip counts.
    All,
    /// x_min < x < x_max and y_min < y < y_max; infinite bounds allowed.
    Box {
        /// Lower x bound (m), may be -inf.
        x_min: f64,
        /// Upper x bound (m), may be +inf.
        x_max: f64,
        /// Lower y bound (m), may be -inf.
        y_min: f64,
        /// Upper y bound (m), may be +inf.
        y_max: f64,
    },
    /// Strictly inside a simple polygon.
    Polygon {
        /// Vertices (m).
        vertices: Vec<Point2>,
    },
}

impl Region {
    /// Whether a tip at `p` counts.
    #[inline]
    pub fn contains(&self, p: Point2) -> bool {
        match self {
            Region::All => true,
            Region::Box { x_min, x_max, y_min, y_max } => p.x > *x_min && p.x < *x_max && p.y > *y_min && p.y < *y_max,
            Region::Polygon { vertices } => {
                polygon_contains(vertices, p)
                    && (0..vertices.len())
                        .all(|i| segment_distance_squared(p, vertices[i], vertices[(i + 1) % vertices.len()]) > 0.0)
            }
        }
    }

    /// Axis-aligned bounds (infinite where unbounded).
    pub fn bounds(&self) -> (Point2, Point2) {
        match self {
            Region::All => {
                (Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY), Point2::new(f64::INFINITY, f64::INFINITY))
            }
            Region::Box { x_min, x_max, y_min, y_max } => (Point2::new(*x_min, *y_min), Point2::new(*x_max, *y_max)),
            Region::Polygon { vertices } => vertices.iter().fold(
                (Point2::new(f64::INFINITY, f64::INFINITY), Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY)),
                |(lo, hi), v| (Point2::new(lo.x.min(v.x), lo.y.min(v.y)), Point2::new(hi.x.max(v.x), hi.y.max(v.y))),
            ),
        }
    }

    /// How far `p` is inside the region (m): the distance to the nearest
    /// boundary for a box or polygon, negative outside; infinite for `All`.
    /// Figures use it to pick a body shape "deep in the region".
    pub fn depth(&self, p: Point2) -> f64 {
        match self {
            Region::All => f64::INFINITY,
            Region::Box { x_min, x_max, y_min, y_max } => {
                (p.x - x_min).min(x_max - p.x).min(p.y - y_min).min(y_max - p.y)
            }
            Region::Polygon { vertices } => {
                let n = vertices.len();
                let d = (0..n)
                    .map(|i| segment_distance_squared(p, vertices[i], vertices[(i + 1) % n]))
                    .fold(f64::INFINITY, f64::min);
                let d = libm::sqrt(d);
                if polygon_contains(vertices, p) { d } else { -d }
            }
        }
    }
}

/// A scene: obstacles in the base frame's parent ("world") frame, the robot's
/// base pose in it, and the region of interest.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Scene {
    /// A name for reports.
    pub name: String,
    /// The robot's base pose in the world frame.
    pub base: Pose,
    /// Obstacles (world frame).
    pub obstacles: Vec<Obstacle>,
    /// Which tip poses count (world frame).
    pub region: Region,
}

impl Scene {
    /// Names of the built-in scenes.
    pub const BUILT_IN: &'static [&'static str] = &["free", "wall_gap", "overhead"];

    /// A built-in scene by name (docs/MODEL.md section 8).
    pub fn built_in(name: &str) -> Option<Scene> {
        let seg = |ax, ay, bx, by| Obstacle::Segment { a: Point2::new(ax, ay), b: Point2::new(bx, by) };
        let inf = f64::INFINITY;
        let (obstacles, region) = match name {
            "free" => (Vec::new(), Region::All),
            "wall_gap" => (
                alloc::vec![seg(-0.15, -2.0, -0.15, 0.20), seg(-0.15, 0.30, -0.15, 2.0)],
                Region::Box { x_min: -inf, x_max: -0.15, y_min: -inf, y_max: inf },
            ),
            "overhead" => (
                alloc::vec![seg(-0.10, 0.25, 0.10, 0.25)],
                Region::Box { x_min: -inf, x_max: inf, y_min: 0.25, y_max: inf },
            ),
            _ => return None,
        };
        Some(Scene { name: name.to_string(), base: Pose::BASE, obstacles, region })
    }

    /// Check that every number of the scene is finite and within 1 km of
    /// the origin (the plausible range of a length; region box bounds may
    /// also be infinite) and the base heading within ten turns: what a
    /// scene file can hold, and what the engines' integer arithmetic
    /// assumes. The error names the field as a scene file does
    /// (`obstacle[2].to`, `base.heading`).
    pub fn check_plausible(&self) -> Result<(), crate::FieldError> {
        use crate::units::Dimension;
        use alloc::format;
        let (max_len, max_len_text) = Dimension::Length.max_magnitude();
        let (max_ang, max_ang_text) = Dimension::Angle.max_magnitude();
        let coord = |field: &dyn Fn() -> String, v: f64| {
            if v.is_finite() && v.abs() <= max_len {
                Ok(())
            } else {
                Err(crate::FieldError::new(
                    field(),
                    format!("{} mm", v * 1e3),
                    format!("a finite coordinate within {max_len_text} of the origin"),
                ))
            }
        };
        coord(&|| "base.x".into(), self.base.x)?;
        coord(&|| "base.y".into(), self.base.y)?;
        if !(self.base.phi.is_finite() && self.base.phi.abs() <= max_ang) {
            return Err(crate::FieldError::new(
                "base.heading",
                format!("{} deg", self.base.phi.to_degrees()),
                format!("a finite heading within {max_ang_text}"),
            ));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let mut bad = None;
            o.for_each_edge(|a, b| {
                for p in [a, b] {
                    for v in [p.x, p.y] {
                        if bad.is_none() && !(v.is_finite() && v.abs() <= max_len) {
                            bad = Some(v);
                        }
                    }
                }
            });
            if let Some(v) = bad {
                coord(&|| format!("obstacle[{i}]"), v)?;
            }
        }
        let bound_ok = |v: f64| v.is_infinite() || v.abs() <= max_len;
        match &self.region {
            Region::All => {}
            Region::Box { x_min, x_max, y_min, y_max } => {
                for (k, v) in [("x_min", x_min), ("x_max", x_max), ("y_min", y_min), ("y_max", y_max)] {
                    if v.is_nan() || !bound_ok(*v) {
                        coord(&|| format!("region.{k}"), *v)?;
                    }
                }
            }
            Region::Polygon { vertices } => {
                for (i, p) in vertices.iter().enumerate() {
                    coord(&|| format!("region.points[{i}]"), p.x)?;
                    coord(&|| format!("region.points[{i}]"), p.y)?;
                }
            }
        }
        Ok(())
    }

    /// The scene without the obstacles farther than `reach` from the base
    /// (no body of that reach can touch them), with the index in `self` of
    /// each obstacle kept; `self` itself when none is dropped.
    pub fn within(&self, reach: f64) -> (alloc::borrow::Cow<'_, Scene>, Vec<usize>) {
        use alloc::borrow::Cow;
        let base = self.base.position();
        let r = reach * (1.0 + 1e-9) + 1e-9;
        let keep: Vec<usize> =
            (0..self.obstacles.len()).filter(|&i| self.obstacles[i].distance_squared(base) < r * r).collect();
        if keep.len() == self.obstacles.len() {
            return (Cow::Borrowed(self), keep);
        }
        let culled = Scene {
            name: self.name.clone(),
            base: self.base,
            obstacles: keep.iter().map(|&i| self.obstacles[i].clone()).collect(),
            region: self.region.clone(),
        };
        (Cow::Owned(culled), keep)
    }

    /// Whether a world point is at distance >= w from every obstacle.
    #[inline]
    pub fn point_clear(&self, p: Point2, w: f64) -> bool {
        let lim = clearance_limit(w);
        self.obstacles.iter().all(|o| o.distance_squared(p) >= lim)
    }

    /// Distance from a world point to the nearest obstacle (m; infinite
    /// when there is none).
    pub fn distance(&self, p: Point2) -> f64 {
        libm::sqrt(self.obstacles.iter().map(|o| o.distance_squared(p)).fold(f64::INFINITY, f64::min))
    }

    /// The reference collision test of a chain of arcs (robot frame): every
    /// sample point of every segment (docs/MODEL.md section 7) clear by w.
    pub fn chain_clear(&self, arcs: &[crate::Arc], w: f64, spacing: f64) -> bool {
        if self.obstacles.is_empty() {
            return true;
        }
        crate::kinematics::body_sample_points(arcs, spacing).all(|p| self.point_clear(self.base.transform_point(p), w))
    }
}

/// The squared-distance threshold of a clear point: (w - 1 pm)^2, or 0.
#[inline]
pub fn clearance_limit(w: f64) -> f64 {
    let d = (w - DISTANCE_TOLERANCE).max(0.0);
    d * d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_obstacle_index_lists_every_obstacle_that_can_be_near() {
        let mut rnd = crate::math::xorshift_unit(0x1234_5678_9abc_def1);
        let mut obstacles = Vec::new();
        for i in 0..300 {
            let (cx, cy) = (2.0 * rnd() - 1.0, 2.0 * rnd() - 1.0);
            obstacles.push(match i % 3 {
                0 => Obstacle::Segment { a: Point2::new(cx, cy), b: Point2::new(cx + 0.1 * rnd(), cy - 0.1 * rnd()) },
                1 => Obstacle::Rectangle { min: Point2::new(cx, cy), max: Point2::new(cx + 0.05, cy + 0.3 * rnd()) },
                _ => Obstacle::Segment { a: Point2::new(-3.0, cy), b: Point2::new(3.0, cy) }, // long: listed widely
            });
        }
        let pad = 0.0225;
        let ix = ObstacleIndex::new(&obstacles, pad, 0.045);
        let bbox_dist = |o: &Obstacle, p: Point2| {
            let (lo, hi) = o.bounds();
            let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
            let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
            libm::sqrt(dx * dx + dy * dy)
        };
        let mut out = Vec::new();
        let mut seen = NearQuery::default();
        for _ in 0..2000 {
            let p = Point2::new(3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5);
            let mut listed = Vec::new();
            ix.near_point(p, |i| {
                listed.push(i);
                true
            });
            for (i, o) in obstacles.iter().enumerate() {
                if bbox_dist(o, p) <= pad {
                    assert!(listed.contains(&(i as u32)), "point {p:?} misses obstacle {i}");
                }
            }
            let r = 0.4 * rnd();
            ix.near_disk(p, r, &mut out, &mut seen);
            let mut sorted = out.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), out.len(), "each once");
            for (i, o) in obstacles.iter().enumerate() {
                if bbox_dist(o, p) <= r {
                    assert!(sorted.binary_search(&(i as u32)).is_ok(), "disk {p:?} {r} misses obstacle {i}");
                }
            }
        }
        // A query continued disk by disk lists what one query of all the
        // disks lists, each obstacle once over all the calls.
        for _ in 0..300 {
            let centres: Vec<Point2> =
                (0..1 + (rnd() * 12.0) as usize).map(|_| Point2::new(3.0 * rnd() - 1.5, 3.0 * rnd() - 1.5)).collect();
            let r = 0.1 * rnd();
            ix.near_disks(centres.iter().copied(), r, &mut out, &mut seen);
            let mut whole = out.clone();
            let split = (rnd() * centres.len() as f64) as usize;
            ix.near_disks(centres[..split].iter().copied(), r, &mut out, &mut seen);
            for c in &centres[split..] {
                ix.near_disks_more(core::iter::once(*c), r, &mut out, &mut seen);
            }
            let mut parts = out.clone();
            whole.sort_unstable();
            parts.sort_unstable();
            let n = parts.len();
            parts.dedup();
            assert_eq!(parts.len(), n, "each once");
            assert_eq!(parts, whole, "split at {split} of {}", centres.len());
        }
        // An early stop is reported.
        let p = match &obstacles[0] {
            Obstacle::Segment { a, .. } => *a,
            _ => unreachable!(),
        };
        assert!(!ix.near_point(p, |_| false));
    }

    #[test]
    fn distances() {
        let s = Obstacle::Segment { a: Point2::new(0.0, 0.0), b: Point2::new(1.0, 0.0) };
        assert_eq!(s.distance(Point2::new(0.5, 2.0)), 2.0);
        assert_eq!(s.distance(Point2::new(-3.0, 4.0)), 5.0);
        let r = Obstacle::Rectangle { min: Point2::new(0.0, 0.0), max: Point2::new(1.0, 1.0) };
        assert_eq!(r.distance(Point2::new(0.5, 0.5)), 0.0);
        assert_eq!(r.distance(Point2::new(4.0, 5.0)), 5.0);
        let tri = Obstacle::Polygon {
            vertices: alloc::vec![Point2::new(0.0, 0.0), Point2::new(2.0, 0.0), Point2::new(0.0, 2.0)],
        };
        assert_eq!(tri.distance(Point2::new(0.2, 0.2)), 0.0);
        assert!((tri.distance(Point2::new(2.0, 2.0)) - 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn exactly_w_is_allowed() {
        let scene = Scene::built_in("overhead").unwrap();
        // Straight up x = 0: y = 0.25 - 0.0225 is exactly w below the bar.
        assert!(scene.point_clear(Point2::new(0.0, 0.25 - 0.0225), 0.0225));
        assert!(!scene.point_clear(Point2::new(0.0, 0.25 - 0.0224), 0.0225));
    }

    #[test]
    fn regions_are_strict() {
        let s = Scene::built_in("wall_gap").unwrap();
        assert!(!s.region.contains(Point2::new(-0.15, 0.25)));
        assert!(s.region.contains(Point2::new(-0.1500001, 0.25)));
        assert!(s.region.depth(Point2::new(-0.2, 0.0)) > 0.049);
    }
}

/// The clutter benchmark scene: `n` segments 20 mm long, their centres
/// uniform over x in [-0.6, 0.6] m and y in [-0.3, 0.6] m but none within
/// 0.12 m of the base, at uniform angles, drawn by a xorshift generator
/// from `seed`: the same scene on every machine. No region.
pub fn clutter(n: usize, seed: u64) -> Scene {
    let mut rnd = crate::math::xorshift_unit(seed | 1);
    let mut obstacles = Vec::with_capacity(n);
    while obstacles.len() < n {
        let (cx, cy) = (1.2 * rnd() - 0.6, 0.9 * rnd() - 0.3);
        if cx * cx + cy * cy < 0.12 * 0.12 {
            continue;
        }
        let (s, c) = crate::math::sin_cos(core::f64::consts::PI * rnd());
        let (dx, dy) = (0.01 * c, 0.01 * s);
        obstacles.push(Obstacle::Segment { a: Point2::new(cx - dx, cy - dy), b: Point2::new(cx + dx, cy + dy) });
    }
    Scene { name: alloc::format!("clutter{n}"), base: Pose::BASE, obstacles, region: Region::All }
}

/// Scratch of the queries of an [`ObstacleIndex`]: a stamp per obstacle;
/// the obstacles the current query has listed carry its tag.
#[derive(Clone, Debug, Default)]
pub struct NearQuery {
    stamps: Vec<u32>,
    tag: u32,
}

/// A uniform grid over the obstacles' bounding boxes, so that the loops
/// asking "which obstacles can be near here" look at a few instead of all.
///
/// Every obstacle is listed in each cell that its bounding box, grown by
/// `pad`, overlaps, in ascending obstacle order; one whose grown box covers
/// more than [`ObstacleIndex::MAX_CELLS_PER_OBSTACLE`] cells is listed in
/// every answer instead. The grid has at most [`ObstacleIndex::MAX_CELLS`]
/// cells and at most [`ObstacleIndex::MAX_ENTRIES`] listings (the cell
/// grows until both fit, counted before anything is allocated), so it
/// holds at most a few tens of MB whatever the scene.
#[derive(Clone, Debug, Default)]
pub struct ObstacleIndex {
    lo: Point2,
    inv: f64,
    nx: usize,
    ny: usize,
    pad: f64,
    /// Cell c's obstacles are `ids[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    ids: Vec<u32>,
    /// Obstacles in every answer (too large to list per cell).
    always: Vec<u32>,
    /// How many obstacles it indexes.
    obstacles: usize,
    /// Each obstacle's bounding box ([`Obstacle::bounds`]), unpadded.
    boxes: Vec<(Point2, Point2)>,
}

impl ObstacleIndex {
    /// Most cells of a grid.
    pub const MAX_CELLS: usize = 1 << 16;
    /// Most cells one obstacle is listed in.
    pub const MAX_CELLS_PER_OBSTACLE: usize = 1024;
    /// Most listings in all cells together.
    pub const MAX_ENTRIES: usize = 1 << 22;

    /// Index `obstacles` for queries of points within `pad` (m) and of
    /// disks, with cells of about `cell` (m).
    pub fn new(obstacles: &[Obstacle], pad: f64, cell: f64) -> Self {
        let boxes: Vec<(Point2, Point2)> = obstacles
            .iter()
            .map(|o| {
                let (lo, hi) = o.bounds();
                (Point2::new(lo.x - pad, lo.y - pad), Point2::new(hi.x + pad, hi.y + pad))
            })
            .collect();
        let mut index = ObstacleIndex {
            pad,
            obstacles: obstacles.len(),
            boxes: obstacles.iter().map(Obstacle::bounds).collect(),
            ..Default::default()
        };
        let finite =
            |(lo, hi): &(Point2, Point2)| lo.x.is_finite() && lo.y.is_finite() && hi.x.is_finite() && hi.y.is_finite();
        let (lo, hi) = boxes.iter().filter(|b| finite(b)).fold(
            (Point2::new(f64::INFINITY, f64::INFINITY), Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY)),
            |(lo, hi), (a, b)| (Point2::new(lo.x.min(a.x), lo.y.min(a.y)), Point2::new(hi.x.max(b.x), hi.y.max(b.y))),
        );
        let usable = lo.x <= hi.x && lo.y <= hi.y && cell > 0.0;
        if !usable {
            index.always = (0..obstacles.len() as u32).collect();
            return index;
        }
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        let mut cell = cell.max(libm::sqrt(w * h / Self::MAX_CELLS as f64)).max(w / 4096.0).max(h / 4096.0).max(1e-9);
        loop {
            let nx = ((w / cell) as usize + 1).max(1);
            let ny = ((h / cell) as usize + 1).max(1);
            (index.lo, index.inv, index.nx, index.ny) = (lo, 1.0 / cell, nx, ny);
            // Count the listings before allocating them.
            let entries: usize = boxes
                .iter()
                .filter(|b| finite(b))
                .filter_map(|b| index.cells(b.0, b.1))
                .map(|(x0, x1, y0, y1)| (x1 - x0 + 1) * (y1 - y0 + 1))
                .filter(|&n| n <= Self::MAX_CELLS_PER_OBSTACLE)
                .sum();
            if (entries <= Self::MAX_ENTRIES && nx * ny <= Self::MAX_CELLS) || nx * ny == 1 {
                break;
            }
            cell *= 2.0;
        }
        let (nx, ny) = (index.nx, index.ny);
        let mut lists: Vec<Vec<u32>> = alloc::vec![Vec::new(); nx * ny];
        for (i, b) in boxes.iter().enumerate() {
            let range = finite(b).then(|| index.cells(b.0, b.1)).flatten();
            match range {
                Some((x0, x1, y0, y1)) if (x1 - x0 + 1) * (y1 - y0 + 1) <= Self::MAX_CELLS_PER_OBSTACLE => {
                    for y in y0..=y1 {
                        for x in x0..=x1 {
                            lists[y * nx + x].push(i as u32);
                        }
                    }
                }
                Some(_) | None => index.always.push(i as u32),
            }
        }
        index.starts.push(0);
        for l in &lists {
            index.ids.extend_from_slice(l);
            index.starts.push(index.ids.len() as u32);
        }
        index
    }

    /// The cells a box overlaps, clipped to the grid (`None` if it misses).
    fn cells(&self, lo: Point2, hi: Point2) -> Option<(usize, usize, usize, usize)> {
        // Truncation is floor for c >= 0, and the tests below give the
        // same answers on c as on floor(c) (n is an integer; NaN passes
        // neither, as floor keeps it NaN).
        let f = |v: f64, o: f64, n: usize| -> Option<usize> {
            let c = (v - o) * self.inv;
            if c < 0.0 {
                Some(0)
            } else if c >= n as f64 {
                None
            } else {
                Some(c as usize)
            }
        };
        let g = |v: f64, o: f64, n: usize| -> Option<usize> {
            let c = (v - o) * self.inv;
            if c < 0.0 {
                None
            } else if c >= n as f64 {
                Some(n - 1)
            } else {
                Some(c as usize)
            }
        };
        if !(lo.x <= hi.x && lo.y <= hi.y) || self.nx == 0 {
            return None;
        }
        Some((
            f(lo.x, self.lo.x, self.nx)?,
            g(hi.x, self.lo.x, self.nx)?,
            f(lo.y, self.lo.y, self.ny)?,
            g(hi.y, self.lo.y, self.ny)?,
        ))
    }

    /// Calls `f` with every obstacle whose bounding box is within `pad` of
    /// `p` (and maybe some farther), each once.
    #[inline]
    pub fn near_point(&self, p: Point2, mut f: impl FnMut(u32) -> bool) -> bool {
        for &i in &self.always {
            if !f(i) {
                return false;
            }
        }
        // The point's cell (two truncations; NaN and points off the grid
        // fall outside it).
        let (fx, fy) = ((p.x - self.lo.x) * self.inv, (p.y - self.lo.y) * self.inv);
        if fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64 {
            let c = fy as usize * self.nx + fx as usize;
            for &i in &self.ids[self.starts[c] as usize..self.starts[c + 1] as usize] {
                if !f(i) {
                    return false;
                }
            }
        }
        true
    }

    /// The obstacles whose bounding box is within `r` of `c` (and maybe some
    /// farther), each once, into `out` (in no particular order). `query` is
    /// the caller's scratch ([`NearQuery`]).
    pub fn near_disk(&self, c: Point2, r: f64, out: &mut Vec<u32>, query: &mut NearQuery) {
        self.near_disks(core::iter::once(c), r, out, query);
    }

    /// [`ObstacleIndex::near_disk`] for several disks of radius `r` at once:
    /// the obstacles near any of the `centres`, each once.
    pub fn near_disks(
        &self,
        centres: impl IntoIterator<Item = Point2>,
        r: f64,
        out: &mut Vec<u32>,
        query: &mut NearQuery,
    ) {
        out.clear();
        out.extend_from_slice(&self.always);
        if query.stamps.len() != self.obstacles || query.tag == u32::MAX {
            query.stamps.clear();
            query.stamps.resize(self.obstacles, 0);
            query.tag = 0;
        }
        query.tag += 1;
        self.near_disks_more(centres, r, out, query);
    }

    /// Go on with the query [`ObstacleIndex::near_disks`] last made with
    /// `query`: append to `out` the obstacles near any of `centres` that it
    /// (or a call of this since) has not listed yet, each once. On a fresh
    /// `query` it is that first call.
    pub fn near_disks_more(
        &self,
        centres: impl IntoIterator<Item = Point2>,
        r: f64,
        out: &mut Vec<u32>,
        query: &mut NearQuery,
    ) {
        if query.stamps.len() != self.obstacles || query.tag == 0 {
            // Nothing listed yet with this scratch.
            self.near_disks(centres, r, out, query);
            return;
        }
        let q = r.max(0.0);
        let (stamps, tag) = (&mut query.stamps, query.tag);
        let mut visit = |row: usize, x0: usize, x1: usize| {
            for &i in &self.ids[self.starts[row + x0] as usize..self.starts[row + x1 + 1] as usize] {
                let s = &mut stamps[i as usize];
                if *s != tag {
                    *s = tag;
                    out.push(i);
                }
            }
        };
        // Disks along an arc overlap their neighbours: the cells the last
        // one covered are not listed again (the stamps would drop their
        // obstacles anyway).
        let mut last: Option<(usize, usize, usize, usize)> = None;
        for c in centres {
            let Some(cells) = self.cells(Point2::new(c.x - q, c.y - q), Point2::new(c.x + q, c.y + q)) else {
                continue;
            };
            let (x0, x1, y0, y1) = cells;
            for y in y0..=y1 {
                let row = y * self.nx;
                match last {
                    Some((a0, a1, b0, b1)) if (b0..=b1).contains(&y) && a0 <= x1 && x0 <= a1 => {
                        if x0 < a0 {
                            visit(row, x0, a0 - 1);
                        }
                        if a1 < x1 {
                            visit(row, a1 + 1, x1);
                        }
                    }
                    _ => visit(row, x0, x1),
                }
            }
            last = Some(cells);
        }
    }

    /// About how many listings [`ObstacleIndex::near_disk`] would look at
    /// for a disk of radius `r`: the mean listings per cell times the cells
    /// of the disk's square (its cost, without looking).
    #[inline]
    pub fn listings_near(&self, r: f64) -> f64 {
        let side = 2.0 * r.max(0.0) * self.inv + 1.0;
        self.ids.len() as f64 / (self.nx * self.ny) as f64 * side * side
    }

    /// The side of a cell (m).
    #[inline]
    pub fn cell(&self) -> f64 {
        1.0 / self.inv
    }

    /// Obstacle `i`'s bounding box, as [`Obstacle::bounds`] gives it.
    #[inline]
    pub fn bounds(&self, i: u32) -> (Point2, Point2) {
        self.boxes[i as usize]
    }

    /// The padding it was built for (m).
    pub fn pad(&self) -> f64 {
        self.pad
    }
}
