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
use vine_model::error::Quoted;
use vine_model::units::{Dimension, parse_quantity};
use vine_model::{Obstacle, Point2, Pose, Region, Scene};

use crate::files::{SCENE_FILE_LIMIT, Source, read_text};
use crate::polygon::{collinear, distinct_count, first_repeat, self_intersection, zero_area};
use crate::{ConfigError, toml_error_line};

const TOP_LEVEL: &[&str] = &["name", "[base]", "[[obstacle]]", "[region]"];
const BASE_KEYS: &[&str] = &["x", "y", "heading"];
const OBSTACLE_KINDS: &[&str] = &["segment", "rectangle", "polygon"];
const REGION_KINDS: &[&str] = &["all", "box", "polygon"];
const BOX_BOUNDS: &[&str] = &["x_min", "x_max", "y_min", "y_max"];
const DEG: f64 = core::f64::consts::PI / 180.0;

/// A scene by built-in name ("free", "wall_gap", "overhead":
/// [`Scene::built_in`]) or file path ([`Source::of`] decides which, as for
/// [`load_robot`](crate::load_robot)), with where it came from.
pub fn load_scene(spec: &str) -> Result<(Scene, Source), ConfigError> {
    let source = Source::of(spec);
    let scene = match &source {
        Source::BuiltIn(name) => Scene::built_in(name).ok_or_else(|| ConfigError::NotBuiltIn {
            kind: "scene",
            name: name.clone(),
            built_in: format!("built-in scenes: {}", Scene::BUILT_IN.join(", ")),
        })?,
        Source::File(path) => parse_scene(&read_text(path, SCENE_FILE_LIMIT, "scene")?, spec)?,
    };
    Ok((scene, source))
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
    crate::check_name(origin, &name)?;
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
    // A base inside (or on) an obstacle is no robot that can exist.
    if let Some(i) = obstacles.iter().position(|o| o.distance_squared(base.position()) == 0.0) {
        return Err(r.invalid(
            "base",
            format!(
                "the base ({}) is inside or on obstacle[{i}]; the robot's base must be outside every obstacle",
                show_point(base.position())
            ),
        ));
    }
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
        let unit_err = |error| ConfigError::Unit { origin: self.origin.into(), field: field.into(), error };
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
            return Err(
                self.invalid(&field, format!("{} is not {what} kind; allowed: {}", Quoted(kind), kinds.join(", ")))
            );
        }
        Ok(kind)
    }

    /// The base pose; its heading is wrapped into [-180 deg, 180 deg).
    fn base(&self, t: &Table) -> Result<Pose, ConfigError> {
        self.unknown_keys("base", t, BASE_KEYS, "")?;
        let get = |k: &str, dim| t.get(k).map_or(Ok(0.0), |v| self.quantity(&format!("base.{k}"), v, dim));
        let heading = vine_model::math::wrap_radians(get("heading", Dimension::Angle)?);
        Ok(Pose::new(get("x", Dimension::Length)?, get("y", Dimension::Length)?, heading))
    }

    fn obstacle(&self, prefix: &str, t: &Table) -> Result<Obstacle, ConfigError> {
        let kind = self.kind(t, prefix, "an obstacle", OBSTACLE_KINDS)?;
        let keys: &[&str] = match kind {
            "segment" => &["kind", "from", "to"],
            "rectangle" => &["kind", "min", "max"],
            _ => &["kind", "points"],
        };
        self.unknown_keys(prefix, t, keys, &format!(" (for kind = {})", Quoted(kind)))?;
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
        self.unknown_keys("region", t, keys, &format!(" (for kind = {})", Quoted(kind)))?;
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
        let repeat = first_repeat(&vertices);
        // Without a repeat every vertex is distinct: count only otherwise.
        let distinct = if repeat.is_some() { distinct_count(&vertices) } else { vertices.len() };
        if distinct < 3 {
            return Err(invalid(format!(
                "{what} has {distinct} distinct vertices; at least 3 are needed (plus the first repeated at the end)"
            )));
        }
        if let Some((i, j)) = repeat {
            return Err(invalid(format!(
                "{what} is not simple: points[{j}] repeats points[{i}] ({}); only the last point repeats the first",
                show_point(vertices[j])
            )));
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
}
