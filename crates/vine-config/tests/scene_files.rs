//! Scene files: the documented example, round trips of the built-in scenes,
//! and one-line errors for bad files.

use vine_config::{ConfigError, load_scene, parse_scene, scene_to_toml};
use vine_model::{Obstacle, Point2, Pose, Region, Scene};

const EXAMPLE: &str = r#"
name = "shelf"               # optional; default: the file stem

[base]                       # optional; default x = y = 0, heading = 0
x = "0 mm"
y = "0 mm"
heading = "0 deg"            # approach-angle convention: from +y, positive toward +x

[[obstacle]]
kind = "segment"
from = ["-150 mm", "-100 mm"]
to = ["-150 mm", "200 mm"]

[[obstacle]]
kind = "rectangle"           # axis-aligned, filled
min = ["100 mm", "200 mm"]
max = ["300 mm", "250 mm"]

[[obstacle]]
kind = "polygon"             # filled, simple; closed: the last point repeats the first
points = [["-300 mm", "300 mm"], ["-100 mm", "350 mm"], ["-200 mm", "450 mm"], ["-300 mm", "300 mm"]]

[region]                     # optional; default kind = "all" (every tip counts)
kind = "box"                 # "all", "box" or "polygon"
x_max = "-150 mm"            # any of x_min, x_max, y_min, y_max; a missing bound is unbounded
# kind = "polygon" takes points = [...], closed like an obstacle polygon
"#;

fn err(text: &str) -> String {
    let e = parse_scene(text, "s.toml").unwrap_err().to_string();
    assert!(!e.contains('\n'), "error must be one line: {e}");
    assert!(e.starts_with("s.toml"), "error must name the file: {e}");
    e
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12
}

fn close_points(a: &[Point2], b: &[Point2]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(p, q)| close(p.x, q.x) && close(p.y, q.y))
}

fn assert_scenes_close(a: &Scene, b: &Scene) {
    assert_eq!(a.name, b.name);
    assert!(close(a.base.x, b.base.x) && close(a.base.y, b.base.y) && close(a.base.phi, b.base.phi), "{a:?} {b:?}");
    assert_eq!(a.obstacles.len(), b.obstacles.len());
    for (p, q) in a.obstacles.iter().zip(&b.obstacles) {
        let ok = match (p, q) {
            (Obstacle::Segment { a, b }, Obstacle::Segment { a: c, b: d }) => close_points(&[*a, *b], &[*c, *d]),
            (Obstacle::Rectangle { min, max }, Obstacle::Rectangle { min: c, max: d }) => {
                close_points(&[*min, *max], &[*c, *d])
            }
            (Obstacle::Polygon { vertices: v }, Obstacle::Polygon { vertices: w }) => close_points(v, w),
            _ => false,
        };
        assert!(ok, "{p:?} != {q:?}");
    }
    let ok = match (&a.region, &b.region) {
        (Region::All, Region::All) => true,
        (Region::Box { x_min, x_max, y_min, y_max }, Region::Box { x_min: a, x_max: b, y_min: c, y_max: d }) => {
            close(*x_min, *a) && close(*x_max, *b) && close(*y_min, *c) && close(*y_max, *d)
        }
        (Region::Polygon { vertices: v }, Region::Polygon { vertices: w }) => close_points(v, w),
        _ => false,
    };
    assert!(ok, "{:?} != {:?}", a.region, b.region);
}

#[test]
fn documented_example_parses() {
    let s = parse_scene(EXAMPLE, "shelf.toml").unwrap();
    assert_eq!(s.name, "shelf");
    assert_eq!(s.base, Pose::BASE);
    assert_eq!(s.obstacles.len(), 3);
    assert_eq!(
        s.obstacles[0],
        Obstacle::Segment { a: Point2::new(-0.15, -0.1), b: Point2::new(-0.15, 0.2) },
        "segment in metres"
    );
    let Obstacle::Rectangle { min, max } = s.obstacles[1] else { panic!("{:?}", s.obstacles[1]) };
    assert!(close(min.x, 0.1) && close(min.y, 0.2) && close(max.x, 0.3) && close(max.y, 0.25), "{min:?} {max:?}");
    let Obstacle::Polygon { vertices } = &s.obstacles[2] else { panic!("{:?}", s.obstacles[2]) };
    assert_eq!(vertices.len(), 3, "the closing point is not kept");
    assert_eq!(vertices[0], Point2::new(-0.3, 0.3));
    assert_eq!(vertices[2], Point2::new(-0.2, 0.45));
    assert_eq!(
        s.region,
        Region::Box { x_min: f64::NEG_INFINITY, x_max: -0.15, y_min: f64::NEG_INFINITY, y_max: f64::INFINITY }
    );
}

#[test]
fn defaults() {
    let s = parse_scene("", "dir/empty.toml").unwrap();
    assert_eq!(s, Scene { name: "empty".into(), base: Pose::BASE, obstacles: vec![], region: Region::All });
    let s = parse_scene("[base]\nx = \"1 cm\"\nheading = \"90 deg\"\n[region]\nkind = \"all\"\n", "b.toml").unwrap();
    assert_eq!(s.base.x, 0.01);
    assert_eq!(s.base.y, 0.0);
    assert!(close(s.base.phi, core::f64::consts::FRAC_PI_2));
    assert_eq!(s.region, Region::All);
}

#[test]
fn built_in_scenes_round_trip() {
    for name in Scene::BUILT_IN {
        let s = Scene::built_in(name).unwrap();
        let text = scene_to_toml(&s);
        let back = parse_scene(&text, "round.toml").unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_scenes_close(&s, &back);
    }
}

#[test]
fn written_scenes_round_trip() {
    let mut s = parse_scene(EXAMPLE, "shelf.toml").unwrap();
    s.base = Pose::new(0.0123456789, -0.5, -0.3);
    let back = parse_scene(&scene_to_toml(&s), "x.toml").unwrap();
    assert_scenes_close(&s, &back);
    s.region =
        Region::Polygon { vertices: vec![Point2::new(0.0, 0.0), Point2::new(0.1, 0.0), Point2::new(0.0, 1.0 / 3.0)] };
    s.obstacles.push(Obstacle::Segment { a: Point2::new(0.1 + 0.2, 1e-7), b: Point2::new(2.0 / 3.0, 12.5) });
    let text = scene_to_toml(&s);
    assert!(text.contains("\"-150 mm\""), "{text}");
    let back = parse_scene(&text, "x.toml").unwrap();
    assert_scenes_close(&s, &back);
}

#[test]
fn load_by_name_or_path() {
    assert_eq!(load_scene("wall_gap").unwrap().0, Scene::built_in("wall_gap").unwrap());
    let dir = std::env::temp_dir().join(format!("vine-config-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("shelf.toml");
    std::fs::write(&path, EXAMPLE).unwrap();
    let (s, _) = load_scene(path.to_str().unwrap()).unwrap();
    assert_eq!(s.obstacles.len(), 3);
    let path = dir.join("nameless.toml");
    std::fs::write(&path, "[[obstacle]]\nkind = \"segment\"\nfrom = [\"0 m\", \"1 m\"]\nto = [\"1 m\", \"1 m\"]\n")
        .unwrap();
    assert_eq!(load_scene(path.to_str().unwrap()).unwrap().0.name, "nameless");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_file_and_unknown_name() {
    let e = load_scene("no/such.toml").unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }), "{e}");
    assert!(e.to_string().starts_with("no/such.toml: cannot read"), "{e}");
    let e = load_scene("wall_gapp").unwrap_err();
    assert!(matches!(e, ConfigError::NotBuiltIn { .. }), "{e}");
    let e = e.to_string();
    assert!(e.contains("wall_gapp") && e.contains("free, wall_gap, overhead"), "{e}");
}

#[test]
fn malformed_toml_gives_line_and_column() {
    let e = err("name = \"x\"\n[[obstacle]\nkind = \"segment\"\n");
    assert!(e.starts_with("s.toml:2:") && e.contains("malformed TOML"), "{e}");
}

const SEG: &str = "[[obstacle]]\nkind = \"segment\"\nfrom = [\"0 mm\", \"0 mm\"]\nto = [\"0 mm\", \"10 mm\"]\n";

#[test]
fn unknown_keys_at_every_level() {
    let e = err("colour = \"green\"\n");
    assert!(e.contains("unknown field `colour`") && e.contains("[[obstacle]]") && e.contains("[region]"), "{e}");
    let e = err("[base]\nphi = \"0 deg\"\n");
    assert!(e.contains("unknown field `base.phi`") && e.contains("heading"), "{e}");
    let e = err(&format!(
        "{SEG}[[obstacle]]\nkind = \"rectangle\"\nmin = [\"0 mm\", \"0 mm\"]\nmax = [\"1 mm\", \"1 mm\"]\nto = [\"0 mm\", \"1 mm\"]\n"
    ));
    assert!(e.contains("unknown field `obstacle[1].to`") && e.contains("min, max") && e.contains("rectangle"), "{e}");
    let e = err(&format!("{SEG}radius = \"5 mm\"\n"));
    assert!(e.contains("unknown field `obstacle[0].radius`") && e.contains("from, to"), "{e}");
    let e = err("[region]\nkind = \"box\"\nx_maximum = \"1 mm\"\n");
    assert!(e.contains("unknown field `region.x_maximum`") && e.contains("x_min, x_max, y_min, y_max"), "{e}");
    let e = err("[region]\nkind = \"all\"\nx_max = \"1 mm\"\n");
    assert!(e.contains("unknown field `region.x_max`"), "{e}");
}

#[test]
fn kinds() {
    let e = err("[[obstacle]]\nkind = \"circle\"\ncentre = [\"0 mm\", \"0 mm\"]\n");
    assert!(e.contains("`obstacle[0].kind`") && e.contains("\"circle\" is not an obstacle kind"), "{e}");
    assert!(e.contains("segment, rectangle, polygon"), "{e}");
    let e = err("[[obstacle]]\nfrom = [\"0 mm\", \"0 mm\"]\n");
    assert!(e.contains("missing field `obstacle[0].kind`") && e.contains("segment, rectangle, polygon"), "{e}");
    let e = err("[region]\nkind = \"disc\"\n");
    assert!(e.contains("`region.kind`") && e.contains("not a region kind") && e.contains("all, box, polygon"), "{e}");
    let e = err("[region]\nx_max = \"1 mm\"\n");
    assert!(e.contains("missing field `region.kind`"), "{e}");
    let e = err("[obstacle]\nkind = \"segment\"\n");
    assert!(e.contains("`obstacle`") && e.contains("[[obstacle]]"), "{e}");
}

#[test]
fn units_and_numbers() {
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [\"-150\", \"0 mm\"]\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("`obstacle[0].from[0]`") && e.contains("has no unit"), "{e}");
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [-150, \"0 mm\"]\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("`obstacle[0].from[0]`") && e.contains("has no unit") && e.contains("\"-150 mm\""), "{e}");
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [\"0 mm\", \"28 kPa\"]\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("`obstacle[0].from[1]`") && e.contains("is a pressure but a length is needed"), "{e}");
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [\"0 mm\", \"NaN mm\"]\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("`obstacle[0].from[1]`") && e.contains("not finite"), "{e}");
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [\"0 mm\", nan]\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("`obstacle[0].from[1]`") && e.contains("not finite"), "{e}");
    let e = err("[base]\nheading = \"10 mm\"\n");
    assert!(e.contains("`base.heading`") && e.contains("a length but an angle is needed"), "{e}");
    let e = err("[base]\nheading = 10\n");
    assert!(e.contains("`base.heading`") && e.contains("has no unit") && e.contains("\"10 deg\""), "{e}");
    let e = err("[region]\nkind = \"box\"\ny_min = \"1e999 m\"\n");
    assert!(e.contains("`region.y_min`") && e.contains("not finite"), "{e}");
}

#[test]
fn points_are_two_lengths() {
    for bad in ["[\"0 mm\"]", "[\"0 mm\", \"1 mm\", \"2 mm\"]", "\"0 mm, 1 mm\"", "[]"] {
        let e = err(&format!("[[obstacle]]\nkind = \"segment\"\nfrom = {bad}\nto = [\"0 mm\", \"10 mm\"]\n"));
        assert!(e.contains("`obstacle[0].from`") && e.contains("an array of two lengths"), "{e}");
    }
    let e = err("[[obstacle]]\nkind = \"segment\"\nto = [\"0 mm\", \"10 mm\"]\n");
    assert!(e.contains("missing field `obstacle[0].from`"), "{e}");
}

#[test]
fn degenerate_segments_and_rectangles() {
    let e = err("[[obstacle]]\nkind = \"segment\"\nfrom = [\"1 cm\", \"0 mm\"]\nto = [\"10 mm\", \"0 m\"]\n");
    assert!(e.contains("`obstacle[0].to`") && e.contains("zero-length segment"), "{e}");
    for (min, max) in
        [("[\"0 mm\", \"0 mm\"]", "[\"0 mm\", \"1 mm\"]"), ("[\"0 mm\", \"5 mm\"]", "[\"1 mm\", \"1 mm\"]")]
    {
        let e = err(&format!("[[obstacle]]\nkind = \"rectangle\"\nmin = {min}\nmax = {max}\n"));
        assert!(e.contains("`obstacle[0].max`") && e.contains("empty rectangle"), "{e}");
    }
}

fn polygon(points: &str) -> String {
    format!("{SEG}[[obstacle]]\nkind = \"polygon\"\npoints = {points}\n")
}

#[test]
fn bad_polygons() {
    let e = err(&polygon("[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"10 mm\"]]"));
    assert!(e.contains("`obstacle[1].points`") && e.contains("open polygon"), "{e}");
    assert!(e.contains("repeat the first point to close it"), "{e}");
    let e = err(&polygon("[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"0 mm\"]]"));
    assert!(e.contains("`obstacle[1].points`") && e.contains("2 distinct vertices") && e.contains("at least 3"), "{e}");
    let e = err(&polygon("[]"));
    assert!(e.contains("`obstacle[1].points`") && e.contains("no points"), "{e}");
    let e =
        err(&polygon("[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"10 mm\"], [\"30 mm\", \"30 mm\"], [\"0 mm\", \"0 mm\"]]"));
    assert!(e.contains("`obstacle[1].points`") && e.contains("zero area"), "{e}");
    // A bow tie: edge 0-1 crosses edge 2-3.
    let e = err(&polygon(
        "[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"10 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"10 mm\"], [\"0 mm\", \"0 mm\"]]",
    ));
    assert!(e.contains("`obstacle[1].points`") && e.contains("self-intersecting polygon"), "{e}");
    assert!(e.contains("points[0]-points[1]") && e.contains("points[2]-points[3]"), "{e}");
    let e = err(&polygon(
        "[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"0 mm\"], [\"5 mm\", \"5 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"10 mm\"], [\"0 mm\", \"0 mm\"]]",
    ));
    assert!(e.contains("`obstacle[1].points`") && e.contains("points[3] repeats points[1]"), "{e}");
    let e = err(&polygon(
        "[[\"0 mm\", \"0 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"10 m\", \"1 mm\"], [\"0 mm\", \"0 mm\"]]",
    ));
    assert!(e.contains("`obstacle[1].points[2]`") && e.contains("two lengths"), "{e}");
}

#[test]
fn empty_regions() {
    let e = err("[region]\nkind = \"box\"\nx_min = \"10 mm\"\nx_max = \"1 cm\"\n");
    assert!(e.contains("`region.x_min`") && e.contains("empty region"), "{e}");
    let e = err("[region]\nkind = \"box\"\ny_min = \"10 mm\"\ny_max = \"-1 cm\"\n");
    assert!(e.contains("`region.y_min`") && e.contains("empty region"), "{e}");
    let e = err(
        "[region]\nkind = \"polygon\"\npoints = [[\"0 mm\", \"0 mm\"], [\"1 mm\", \"1 mm\"], [\"2 mm\", \"2 mm\"], [\"0 mm\", \"0 mm\"]]\n",
    );
    assert!(e.contains("`region.points`") && e.contains("empty region") && e.contains("zero area"), "{e}");
    let e = err(
        "[region]\nkind = \"polygon\"\npoints = [[\"0 mm\", \"0 mm\"], [\"1 mm\", \"1 mm\"], [\"2 mm\", \"0 mm\"]]\n",
    );
    assert!(e.contains("`region.points`") && e.contains("open region polygon"), "{e}");
    let e = err("[region]\nkind = \"polygon\"\n");
    assert!(e.contains("missing field `region.points`"), "{e}");
    let s = parse_scene("[region]\nkind = \"polygon\"\npoints = [[\"0 mm\", \"0 mm\"], [\"1 mm\", \"1 mm\"], [\"2 mm\", \"0 mm\"], [\"0 mm\", \"0 mm\"]]\n", "r.toml").unwrap();
    let Region::Polygon { vertices } = s.region else { panic!() };
    assert_eq!(vertices.len(), 3);
    let s = parse_scene("[region]\nkind = \"box\"\n", "r.toml").unwrap();
    assert!(s.region.contains(Point2::new(1e9, -1e9)));
}

#[test]
fn base_heading_is_wrapped_and_bounded() {
    let s = parse_scene("[base]\nheading = \"370 deg\"\n", "s.toml").unwrap();
    assert!((s.base.phi.to_degrees() - 10.0).abs() < 1e-9, "{}", s.base.phi.to_degrees());
    let s = parse_scene("[base]\nheading = \"180 deg\"\n", "s.toml").unwrap();
    assert!((s.base.phi.to_degrees() + 180.0).abs() < 1e-9);
    let e = err("[base]\nheading = \"1e23 deg\"\n");
    assert!(e.contains("base.heading") && e.contains("plausible range"), "{e}");
    let e = err("[base]\nx = \"1e20 m\"\n");
    assert!(e.contains("base.x") && e.contains("1 km"), "{e}");
}

#[test]
fn base_inside_an_obstacle_is_refused() {
    let e = err("[[obstacle]]\nkind = \"rectangle\"\nmin = [\"-10 mm\", \"-10 mm\"]\nmax = [\"10 mm\", \"10 mm\"]\n");
    assert!(e.contains("`base`") && e.contains("inside or on obstacle[0]"), "{e}");
}

/// Scene names follow the robot's rule: no control characters, at most 64.
#[test]
fn scene_names_are_labels() {
    let e = vine_config::parse_scene("name = \"a\\u001B[2J\"\n", "s.toml").unwrap_err().to_string();
    assert!(e.contains("s.toml") && e.contains("name") && e.contains("control character"), "{e}");
    assert!(!e.chars().any(char::is_control), "{e:?}");
    let e = vine_config::parse_scene(&format!("name = \"{}\"\n", "y".repeat(65)), "s.toml").unwrap_err().to_string();
    assert!(e.contains("65 characters"), "{e}");
}
