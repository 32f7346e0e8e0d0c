//! Scene files: obstacles, the robot's base pose and the region of interest,
//! read into a [`vine_model::Scene`] (metres, radians).
//!
//! ```
//! let scene = vine_config::parse_scene(r#"
//! name = "shelf"               # optional; default: the file stem
//!
//! [base]                       # optional; default x = y = 0, heading = 0
//! x = "0 mm"
//! y = "0 mm"
//! heading = "0 deg"            # approach-angle convention: from +y, positive toward +x
//!
//! [[obstacle]]
//! kind = "segment"
//! from = ["-150 mm", "-100 mm"]
//! to = ["-150 mm", "200 mm"]
//!
//! [[obstacle]]
//! kind = "rectangle"           # axis-aligned, filled
//! min = ["100 mm", "200 mm"]
//! max = ["300 mm", "250 mm"]
//!
//! [[obstacle]]
//! kind = "polygon"             # filled, simple; closed: the last point repeats the first
//! points = [["-300 mm", "300 mm"], ["-100 mm", "350 mm"], ["-200 mm", "450 mm"], ["-300 mm", "300 mm"]]
//!
//! [region]                     # optional; default kind = "all" (every tip counts)
//! kind = "box"                 # "all", "box" or "polygon"
//! x_max = "-150 mm"            # any of x_min, x_max, y_min, y_max; a missing bound is unbounded
//! ## kind = "polygon" takes points = [...], closed like an obstacle polygon
//! "#, "shelf.toml").unwrap();
//! assert_eq!(scene.name, "shelf");
//! assert_eq!(scene.obstacles.len(), 3);
//! assert!(matches!(scene.region, vine_model::Region::Box { x_max, .. } if x_max == -0.15));
//! ```
//!
//! Every coordinate is a string with a length unit and every angle a string
//! with an angle unit; a bare number is refused rather than guessed. A point
//! is an array of two coordinates, x then y. Which keys an obstacle takes
//! depends on its `kind`: `from` and `to` for a segment, `min` and `max` for a
//! rectangle, `points` for a polygon. A region takes the bounds for `"box"`,
//! `points` for `"polygon"` and nothing else for `"all"`; box bounds cannot be
//! infinite, leave a bound out instead.
//!
//! Every error is one line naming the file and the field, counting
//! obstacles and points from 0 (`obstacle[2].points[1][0]`): unknown keys and
//! kinds, missing or wrong units, NaN, a point that is not two coordinates, a
//! zero-length segment, an empty rectangle, an empty region box, and a polygon
//! (obstacle or region) that is open, has fewer than 3 distinct vertices,
//! repeats a vertex, has zero area or crosses itself. Whether the base is
//! clear of the obstacles is not checked here.

use std::path::Path;

use toml::{Table, Value};
use vine_model::units::{Dimension, parse_quantity};
use vine_model::{Obstacle, Point2, Pose, Region, Scene};

use crate::{ConfigError, toml_error_line};

const TOP_LEVEL: &[&str] = &["name", "[base]", "[[obstacle]]", "[region]"];
const BASE_KEYS: &[&str] = &["x", "y", "heading"];
const OBSTACLE_KINDS: &[&str] = &["segment", "rectangle", "polygon"];
const REGION_KINDS: &[&str] = &["all", "box", "polygon"];
const BOX_BOUNDS: &[&str] = &["x_min", "x_max", "y_min", "y_max"];
const DEG: f64 = core::f64::consts::PI / 180.0;

/// A scene by built-in name ("free", "wall_gap", "overhead":
/// [`Scene::built_in`]) or file path. A built-in name wins only when no file
/// of that name exists (same rule as [`load_robot`](crate::load_robot)).
pub fn load_scene(spec: &str) -> Result<Scene, ConfigError> {
    let path = Path::new(spec);
    if !path.exists() {
        if let Some(s) = Scene::built_in(spec) {
            return Ok(s);
        }
        if path.extension().is_none() {
            return Err(ConfigError::NoSuchScene { name: spec.to_string(), built_in: Scene::BUILT_IN.join(", ") });
        }
    }
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: spec.to_string(), source })?;
    parse_scene(&text, spec)
}

/// Parse scene-file text; `origin` names it in errors (and gives the default
/// name, its file stem).
pub fn parse_scene(text: &str, origin: &str) -> Result<Scene, ConfigError> {
    let table: Table = text.parse().map_err(|e| ConfigError::Toml(toml_error_line(origin, text, &e)))?;
    let r = Reader { origin };
    for key in table.keys() {
        if !["name", "base", "obstacle", "region"].contains(&key.as_str()) {
            return Err(ConfigError::UnknownField {
                origin: origin.into(),
                field: key.clone(),
                allowed: TOP_LEVEL.join(", "),
            });
        }
    }
    let name = match table.get("name") {
        Some(Value::String(n)) => n.clone(),
        Some(v) => return Err(r.wrong_type("name", v, "a string")),
        None => Path::new(origin).file_stem().map_or_else(|| origin.to_string(), |s| s.to_string_lossy().into()),
    };
    let base = match table.get("base") {
        None => Pose::BASE,
        Some(Value::Table(t)) => r.base(t)?,
        Some(v) => return Err(r.wrong_type("base", v, "a table ([base])")),
    };
    let obstacles = match table.get("obstacle") {
        None => Vec::new(),
        Some(Value::Array(list)) => {
            let mut out = Vec::with_capacity(list.len());
            for (i, item) in list.iter().enumerate() {
                let field = format!("obstacle[{i}]");
                let Value::Table(t) = item else {
                    return Err(r.wrong_type(&field, item, "a table ([[obstacle]])"));
                };
                out.push(r.obstacle(&field, t)?);
            }
            out
        }
        Some(v) => return Err(r.wrong_type("obstacle", v, "an array of tables: write [[obstacle]]")),
    };
    let region = match table.get("region") {
        None => Region::All,
        Some(Value::Table(t)) => r.region(t)?,
        Some(v) => return Err(r.wrong_type("region", v, "a table ([region])")),
    };
    Ok(Scene { name, base, obstacles, region })
}

/// Reads values of one file, naming it in errors.
struct Reader<'a> {
    origin: &'a str,
}

impl Reader<'_> {
    fn wrong_type(&self, field: &str, v: &Value, expected: &str) -> ConfigError {
        ConfigError::WrongType {
            origin: self.origin.into(),
            field: field.into(),
            value: one_line(v),
            expected: expected.into(),
        }
    }

    fn invalid(&self, field: &str, message: String) -> ConfigError {
        ConfigError::Invalid { origin: self.origin.into(), field: field.into(), message }
    }

    fn unknown_keys(&self, prefix: &str, t: &Table, allowed: &[&str], note: &str) -> Result<(), ConfigError> {
        match t.keys().find(|k| !allowed.contains(&k.as_str())) {
            Some(k) => Err(ConfigError::UnknownField {
                origin: self.origin.into(),
                field: format!("{prefix}.{k}"),
                allowed: format!("{}{note}", allowed.join(", ")),
            }),
            None => Ok(()),
        }
    }

    /// A quantity of dimension `dim`: a string with a unit.
    fn quantity(&self, field: &str, v: &Value, dim: Dimension) -> Result<f64, ConfigError> {
        let unit_err = |source| ConfigError::Unit { origin: self.origin.into(), field: field.into(), source };
        match v {
            Value::String(s) => parse_quantity(s, dim).map_err(unit_err),
            Value::Float(x) if !x.is_finite() => parse_quantity(&x.to_string(), dim).map_err(unit_err),
            Value::Float(_) | Value::Integer(_) => {
                let example = if dim == Dimension::Angle { "deg" } else { "mm" };
                Err(self.invalid(
                    field,
                    format!(
                        "{v} has no unit; write a string with a unit, e.g. \"{v} {example}\" ({} takes {})",
                        dim.name(),
                        dim.accepted()
                    ),
                ))
            }
            _ => Err(self.wrong_type(
                field,
                v,
                &format!("a string with a unit ({} takes {})", dim.name(), dim.accepted()),
            )),
        }
    }

    /// A point: an array of exactly two length strings.
    fn point(&self, field: &str, v: &Value) -> Result<Point2, ConfigError> {
        match v {
            Value::Array(xy) if xy.len() == 2 => Ok(Point2::new(
                self.quantity(&format!("{field}[0]"), &xy[0], Dimension::Length)?,
                self.quantity(&format!("{field}[1]"), &xy[1], Dimension::Length)?,
            )),
            _ => Err(self.wrong_type(
                field,
                v,
                "a point: an array of two lengths, x then y, e.g. [\"0 mm\", \"100 mm\"]",
            )),
        }
    }

    fn required<'t>(&self, t: &'t Table, prefix: &str, key: &str, hint: &str) -> Result<&'t Value, ConfigError> {
        t.get(key).ok_or_else(|| ConfigError::MissingField {
            origin: self.origin.into(),
            field: format!("{prefix}.{key}"),
            hint: hint.into(),
        })
    }

    /// The `kind` of an obstacle or region, checked against `kinds`.
    fn kind<'t>(&self, t: &'t Table, prefix: &str, what: &str, kinds: &[&str]) -> Result<&'t str, ConfigError> {
        let field = format!("{prefix}.kind");
        let v = self.required(t, prefix, "kind", &format!("{what} kind: one of {}", kinds.join(", ")))?;
        let Value::String(kind) = v else {
            return Err(self.wrong_type(&field, v, &format!("a string, one of {}", kinds.join(", "))));
        };
        if !kinds.contains(&kind.as_str()) {
            return Err(self.invalid(&field, format!("\"{kind}\" is not {what} kind; allowed: {}", kinds.join(", "))));
        }
        Ok(kind)
    }

    fn base(&self, t: &Table) -> Result<Pose, ConfigError> {
        self.unknown_keys("base", t, BASE_KEYS, "")?;
        let get = |k: &str, dim| t.get(k).map_or(Ok(0.0), |v| self.quantity(&format!("base.{k}"), v, dim));
        Ok(Pose::new(get("x", Dimension::Length)?, get("y", Dimension::Length)?, get("heading", Dimension::Angle)?))
    }

    fn obstacle(&self, prefix: &str, t: &Table) -> Result<Obstacle, ConfigError> {
        let kind = self.kind(t, prefix, "an obstacle", OBSTACLE_KINDS)?;
        let keys: &[&str] = match kind {
            "segment" => &["kind", "from", "to"],
            "rectangle" => &["kind", "min", "max"],
            _ => &["kind", "points"],
        };
        self.unknown_keys(prefix, t, keys, &format!(" (for kind = \"{kind}\")"))?;
        let point = |key: &str, hint: &str| -> Result<Point2, ConfigError> {
            self.point(&format!("{prefix}.{key}"), self.required(t, prefix, key, hint)?)
        };
        match kind {
            "segment" => {
                let a = point("from", "a segment needs from and to")?;
                let b = point("to", "a segment needs from and to")?;
                if a == b {
                    return Err(self.invalid(
                        &format!("{prefix}.to"),
                        format!("zero-length segment: `to` equals `from` ({}); the ends must differ", show_point(a)),
                    ));
                }
                Ok(Obstacle::Segment { a, b })
            }
            "rectangle" => {
                let min = point("min", "a rectangle needs min and max corners")?;
                let max = point("max", "a rectangle needs min and max corners")?;
                if !(min.x < max.x && min.y < max.y) {
                    return Err(self.invalid(
                        &format!("{prefix}.max"),
                        format!(
                            "empty rectangle: max ({}) must be greater than min ({}) in both x and y",
                            show_point(max),
                            show_point(min)
                        ),
                    ));
                }
                Ok(Obstacle::Rectangle { min, max })
            }
            _ => {
                let field = format!("{prefix}.points");
                let v =
                    self.required(t, prefix, "points", "a polygon needs points, closed: the last repeats the first")?;
                Ok(Obstacle::Polygon { vertices: self.polygon(&field, v, "polygon")? })
            }
        }
    }

    fn region(&self, t: &Table) -> Result<Region, ConfigError> {
        let kind = self.kind(t, "region", "a region", REGION_KINDS)?;
        let keys: &[&str] = match kind {
            "all" => &["kind"],
            "box" => &["kind", "x_min", "x_max", "y_min", "y_max"],
            _ => &["kind", "points"],
        };
        self.unknown_keys("region", t, keys, &format!(" (for kind = \"{kind}\")"))?;
        match kind {
            "all" => Ok(Region::All),
            "box" => {
                let mut b = [f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY];
                for (k, slot) in BOX_BOUNDS.iter().zip(b.iter_mut()) {
                    if let Some(v) = t.get(*k) {
                        *slot = self.quantity(&format!("region.{k}"), v, Dimension::Length)?;
                    }
                }
                let [x_min, x_max, y_min, y_max] = b;
                for (axis, lo, hi) in [("x", x_min, x_max), ("y", y_min, y_max)] {
                    if lo >= hi {
                        return Err(self.invalid(
                            &format!("region.{axis}_min"),
                            format!(
                                "empty region: {axis}_min ({}) must be less than {axis}_max ({})",
                                show(lo, "mm", 1e-3, Dimension::Length),
                                show(hi, "mm", 1e-3, Dimension::Length)
                            ),
                        ));
                    }
                }
                Ok(Region::Box { x_min, x_max, y_min, y_max })
            }
            _ => {
                let v = self.required(
                    t,
                    "region",
                    "points",
                    "a polygon region needs points, closed: the last repeats the first",
                )?;
                Ok(Region::Polygon { vertices: self.polygon("region.points", v, "region polygon")? })
            }
        }
    }

    /// A closed simple polygon; returns the vertices without the closing
    /// repeat. `what` names it in messages.
    fn polygon(&self, field: &str, v: &Value, what: &str) -> Result<Vec<Point2>, ConfigError> {
        let Value::Array(list) = v else {
            return Err(self.wrong_type(field, v, "an array of points, e.g. [[\"0 mm\", \"0 mm\"], ...]"));
        };
        let points = list
            .iter()
            .enumerate()
            .map(|(i, p)| self.point(&format!("{field}[{i}]"), p))
            .collect::<Result<Vec<_>, _>>()?;
        let invalid = |message: String| self.invalid(field, message);
        let (Some(first), Some(last)) = (points.first(), points.last()) else {
            return Err(invalid(format!(
                "{what} has no points; give at least 3 distinct vertices and repeat the first point to close it"
            )));
        };
        if first != last {
            return Err(invalid(format!(
                "open {what}: the last point ({}) differs from the first ({}); repeat the first point to close it",
                show_point(*last),
                show_point(*first)
            )));
        }
        let vertices = points[..points.len() - 1].to_vec();
        let mut distinct: Vec<Point2> = Vec::new();
        for p in &vertices {
            if !distinct.contains(p) {
                distinct.push(*p);
            }
        }
        if distinct.len() < 3 {
            return Err(invalid(format!(
                "{what} has {} distinct vertices; at least 3 are needed (plus the first repeated at the end)",
                distinct.len()
            )));
        }
        for j in 1..vertices.len() {
            if let Some(i) = vertices[..j].iter().position(|p| *p == vertices[j]) {
                return Err(invalid(format!(
                    "{what} is not simple: points[{j}] repeats points[{i}] ({}); only the last point repeats the first",
                    show_point(vertices[j])
                )));
            }
        }
        let empty = if what.starts_with("region") { "empty region: " } else { "" };
        if collinear(&vertices) {
            return Err(invalid(format!("{empty}{what} has zero area (its vertices are collinear)")));
        }
        if let Some((i, j)) = self_intersection(&vertices) {
            // Edge k runs from points[k] to points[k + 1] (the last one to the closing repeat).
            return Err(invalid(format!(
                "self-intersecting {what}: edge points[{i}]-points[{}] meets edge points[{j}]-points[{}]; a polygon must be simple",
                i + 1,
                j + 1
            )));
        }
        if zero_area(&vertices) {
            return Err(invalid(format!("{empty}{what} has zero area")));
        }
        Ok(vertices)
    }
}

/// Whether all vertices lie on one line, up to the rounding of the test.
fn collinear(v: &[Point2]) -> bool {
    let o = v[0];
    let far = v.iter().fold(o, |f, p| if p.distance(o) > f.distance(o) { *p } else { f });
    let (dx, dy) = (far.x - o.x, far.y - o.y);
    v.iter().all(|q| {
        let (qx, qy) = (q.x - o.x, q.y - o.y);
        (dx * qy - dy * qx).abs() <= 8.0 * f64::EPSILON * ((dx * qy).abs() + (dy * qx).abs())
    })
}

/// Whether the polygon's area is zero, up to the rounding of its computation.
fn zero_area(v: &[Point2]) -> bool {
    let o = v[0];
    let (mut sum, mut bound) = (0.0_f64, 0.0_f64);
    for i in 0..v.len() {
        let (p, q) = (v[i], v[(i + 1) % v.len()]);
        let (px, py, qx, qy) = (p.x - o.x, p.y - o.y, q.x - o.x, q.y - o.y);
        sum += px * qy - qx * py;
        bound += (px * qy).abs() + (qx * py).abs();
    }
    sum.abs() <= 4.0 * v.len() as f64 * f64::EPSILON * bound
}

/// Orientation of `c` relative to the line `a`-`b`: 1 left, -1 right, 0 on it.
fn orient(a: Point2, b: Point2, c: Point2) -> i8 {
    let d = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if d > 0.0 {
        1
    } else if d < 0.0 {
        -1
    } else {
        0
    }
}

/// Whether `c`, collinear with `a`-`b`, lies within its bounding box.
fn on_segment(a: Point2, b: Point2, c: Point2) -> bool {
    c.x >= a.x.min(b.x) && c.x <= a.x.max(b.x) && c.y >= a.y.min(b.y) && c.y <= a.y.max(b.y)
}

/// Whether the closed segments `a`-`b` and `c`-`d` share a point.
fn segments_meet(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let (o1, o2, o3, o4) = (orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b));
    (o1 != o2 && o3 != o4)
        || (o1 == 0 && on_segment(a, b, c))
        || (o2 == 0 && on_segment(a, b, d))
        || (o3 == 0 && on_segment(c, d, a))
        || (o4 == 0 && on_segment(c, d, b))
}

/// The first pair of edges (by start index) that makes the polygon not
/// simple: non-adjacent edges that meet, or adjacent edges that fold back
/// over each other.
fn self_intersection(v: &[Point2]) -> Option<(usize, usize)> {
    let n = v.len();
    let edge = |i: usize| (v[i], v[(i + 1) % n]);
    for i in 0..n {
        let (a, b) = edge(i);
        // Adjacent edge i+1 starts at b: it folds back if it runs along a-b.
        let c = v[(i + 2) % n];
        if orient(a, b, c) == 0 && (a.x - b.x) * (c.x - b.x) + (a.y - b.y) * (c.y - b.y) > 0.0 {
            return Some((i, (i + 1) % n));
        }
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through the closing vertex
            }
            let (c, d) = edge(j);
            if segments_meet(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
}

/// A TOML value on one line, for messages.
fn one_line(v: &Value) -> String {
    v.to_string().replace('\n', " ")
}

/// `si` in `unit` (SI per unit `factor`), with the fewest decimals (up to 9)
/// that read back to `si` within rounding.
fn show(si: f64, unit: &str, factor: f64, dim: Dimension) -> String {
    if si == 0.0 {
        return format!("0 {unit}");
    }
    let v = si / factor;
    for prec in 0..=9 {
        let mut s = format!("{v:.prec$}");
        if s.contains('.') {
            s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        }
        let text = format!("{s} {unit}");
        if parse_quantity(&text, dim).is_ok_and(|back| (back - si).abs() <= 2.0 * f64::EPSILON * si.abs()) {
            return text;
        }
    }
    format!("{v} {unit}")
}

fn mm(si: f64) -> String {
    show(si, "mm", 1e-3, Dimension::Length)
}

fn show_point(p: Point2) -> String {
    format!("{}, {}", mm(p.x), mm(p.y))
}

fn toml_point(p: Point2) -> String {
    format!("[\"{}\", \"{}\"]", mm(p.x), mm(p.y))
}

fn toml_polygon(vertices: &[Point2]) -> String {
    let closed: Vec<String> = vertices.iter().chain(vertices.first()).map(|p| toml_point(*p)).collect();
    format!("[{}]", closed.join(", "))
}

/// A complete scene file for `scene` (people's units: mm, deg), which
/// [`parse_scene`] reads back to an equal scene (up to floating-point rounding
/// of the mm conversion). Infinite box bounds are written by leaving the key
/// out; polygons are written closed. The scene is written as it is, not
/// checked: a scene that breaks the file rules gives a file that
/// [`parse_scene`] refuses.
pub fn scene_to_toml(scene: &Scene) -> String {
    let mut out = format!("# vine scene file\nname = {}\n", Value::String(scene.name.clone()));
    let b = scene.base;
    out.push_str(&format!(
        "\n[base]\nx = \"{}\"\ny = \"{}\"\nheading = \"{}\"  # from +y, positive toward +x\n",
        mm(b.x),
        mm(b.y),
        show(b.phi, "deg", DEG, Dimension::Angle)
    ));
    for o in &scene.obstacles {
        out.push_str("\n[[obstacle]]\n");
        match o {
            Obstacle::Segment { a, b } => {
                out.push_str(&format!("kind = \"segment\"\nfrom = {}\nto = {}\n", toml_point(*a), toml_point(*b)))
            }
            Obstacle::Rectangle { min, max } => {
                out.push_str(&format!("kind = \"rectangle\"\nmin = {}\nmax = {}\n", toml_point(*min), toml_point(*max)))
            }
            Obstacle::Polygon { vertices } => {
                out.push_str(&format!("kind = \"polygon\"\npoints = {}\n", toml_polygon(vertices)))
            }
        }
    }
    out.push_str("\n[region]\n");
    match &scene.region {
        Region::All => out.push_str("kind = \"all\"  # every tip counts\n"),
        Region::Box { x_min, x_max, y_min, y_max } => {
            out.push_str("kind = \"box\"  # a missing bound is unbounded\n");
            for (k, v) in BOX_BOUNDS.iter().zip([x_min, x_max, y_min, y_max]) {
                if v.is_finite() {
                    out.push_str(&format!("{k} = \"{}\"\n", mm(*v)));
                }
            }
        }
        Region::Polygon { vertices } => {
            out.push_str(&format!("kind = \"polygon\"\npoints = {}\n", toml_polygon(vertices)))
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shows_round_values_plainly() {
        assert_eq!(mm(-0.15), "-150 mm");
        assert_eq!(mm(0.3), "300 mm");
        assert_eq!(mm(0.0001234), "0.1234 mm");
        assert_eq!(show(core::f64::consts::FRAC_PI_2, "deg", DEG, Dimension::Angle), "90 deg");
    }

    #[test]
    fn simple_polygons() {
        let p = |x, y| Point2::new(x, y);
        let square = [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)];
        assert_eq!(self_intersection(&square), None);
        let bowtie = [p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0), p(0.0, 1.0)];
        assert_eq!(self_intersection(&bowtie), Some((0, 2)));
        // A vertex touching a non-adjacent edge.
        let touch = [p(0.0, 0.0), p(2.0, 0.0), p(2.0, 2.0), p(1.0, 0.0), p(0.0, 2.0)];
        assert!(self_intersection(&touch).is_some());
        // Folding back along the previous edge.
        let fold = [p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)];
        assert!(self_intersection(&fold).is_some());
        assert!(zero_area(&[p(0.1, 0.1), p(0.2, 0.2), p(0.3, 0.3)]));
        assert!(collinear(&[p(0.1, 0.1), p(0.2, 0.2), p(0.3, 0.3)]));
        assert!(collinear(&[p(0.01, 0.03), p(0.02, 0.06), p(0.07, 0.21)]));
        assert!(!zero_area(&square));
        assert!(!collinear(&square));
        assert!(!collinear(&bowtie) && zero_area(&bowtie));
    }
}
