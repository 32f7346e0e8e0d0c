//! The motion plan figure renders to SVG and PNG from a small synthetic plan;
//! bad data is a one-line error naming the path.

use std::path::{Path, PathBuf};

use vine_model::{Point2, Pose, Scene};
use vine_plot::{PlanShape, PlotError};

/// A fresh directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vine-plot-plan-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn check_svg(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg"), "{}: not an SVG", path.display());
    text
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}: not a PNG", path.display());
    assert!(bytes.len() > 5_000, "{}: only {} bytes", path.display(), bytes.len());
}

/// Points of the cubic Bezier curve `c` for t in `[0, t_end]` (m).
fn bezier(c: [(f64, f64); 4], t_end: f64) -> Vec<Point2> {
    (0..=40)
        .map(|i| {
            let t = t_end * i as f64 / 40.0;
            let u = 1.0 - t;
            let w = [u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t];
            let x = c.iter().zip(w).map(|(p, w)| p.0 * w).sum();
            let y = c.iter().zip(w).map(|(p, w)| p.1 * w).sum();
            Point2::new(x, y)
        })
        .collect()
}

/// The first segment: from the base up and to the left of the overhead bar.
const SEG0: [(f64, f64); 4] = [(0.0, 0.0), (0.0, 0.08), (-0.14, 0.10), (-0.14, 0.22)];
/// The second: over the bar (x in -0.1 .. 0.1 at y = 0.25) to the target
/// (0, 0.35), arriving along +y.
const SEG1: [(f64, f64); 4] = [(-0.14, 0.22), (-0.14, 0.31), (0.0, 0.26), (0.0, 0.35)];

/// A plan round the bar to the left: three executed steps (grow straight,
/// bend left, lock and grow straight on) and the final shape (first segment
/// locked, second steered over the bar).
fn overhead_plan() -> (Vec<PlanShape>, PlanShape) {
    let straight = |x: f64, y0: f64, y1: f64| bezier([(x, y0), (x, y0), (x, y1), (x, y1)], 1.0);
    let steps = vec![
        PlanShape { segments: vec![straight(0.0, 0.0, 0.12)], locked: 0 },
        PlanShape { segments: vec![bezier(SEG0, 1.0)], locked: 0 },
        PlanShape { segments: vec![bezier(SEG0, 1.0), straight(-0.14, 0.22, 0.33)], locked: 1 },
    ];
    let last = PlanShape { segments: vec![bezier(SEG0, 1.0), bezier(SEG1, 1.0)], locked: 1 };
    (steps, last)
}

fn length_mm(shape: &PlanShape) -> f64 {
    shape.segments.iter().flat_map(|s| s.windows(2)).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum::<f64>()
        * 1000.0
}

#[test]
fn plan_renders_both_formats() {
    let dir = test_dir("overhead");
    let scene = Scene::built_in("overhead").unwrap();
    let target = Pose::new(0.0, 0.35, 0.0);
    let (steps, last) = overhead_plan();
    let clearance = last.segments.iter().flatten().map(|p| scene.distance(*p)).fold(f64::INFINITY, f64::min);
    assert!(clearance > 0.02, "the synthetic body clears the bar ({clearance} m)");
    let title = "Plan: round the overhead bar";
    let note = format!("1 lock, {:.0} mm of body, clearance {:.0} mm", length_mm(&last), clearance * 1000.0);
    let svg_path = dir.join("plan.svg");
    let png_path = dir.join("plan.png");
    for p in [&svg_path, &png_path] {
        vine_plot::plan(p, title, Some(&note), &scene, target, &steps, &last).unwrap();
        assert!(p.exists(), "{}", p.display());
    }
    check_png(&png_path);
    let svg = check_svg(&svg_path);
    assert!(svg.contains(title), "title missing");
    assert!(svg.contains(&note), "note {note:?} missing");
    for label in [
        "locked segment",
        "free segment",
        "intermediate shapes (3 steps)",
        "target (heading 0\u{b0})",
        "obstacle",
        "region of interest",
        "base",
        "x (mm)",
        "y (mm)",
    ] {
        assert!(svg.contains(label), "legend or axis text {label:?} missing");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_shapes_still_draw_a_figure() {
    let dir = test_dir("empty");
    let scene = Scene::built_in("overhead").unwrap();
    let target = Pose::new(0.0, 0.35, 0.0);
    for (name, steps, last) in [
        ("nothing.svg", Vec::new(), PlanShape::default()),
        ("nothing.png", Vec::new(), PlanShape::default()),
        (
            "empty-segments.svg",
            vec![PlanShape::default()],
            PlanShape { segments: vec![Vec::new(), Vec::new()], locked: 1 },
        ),
    ] {
        let out = dir.join(name);
        vine_plot::plan(&out, "Nothing planned", None, &scene, target, &steps, &last).unwrap();
        if name.ends_with(".png") {
            check_png(&out);
        } else {
            let svg = check_svg(&out);
            assert!(svg.contains("Nothing planned") && svg.contains("target"));
            assert!(!svg.contains("locked segment") && !svg.contains("free segment"), "{name}");
            assert!(!svg.contains("intermediate"), "{name}");
        }
    }
    // No obstacles, no region and a target at the base: a small default range.
    let free = Scene::built_in("free").unwrap();
    let out = dir.join("free.svg");
    vine_plot::plan(&out, "Free", Some("  "), &free, Pose::BASE, &[], &PlanShape::default()).unwrap();
    assert!(!check_svg(&out).contains("region of interest"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_plans_are_errors_naming_the_path() {
    let dir = test_dir("bad");
    let scene = Scene::built_in("overhead").unwrap();
    let (steps, last) = overhead_plan();
    let out = dir.join("plan.png");
    let path = out.display().to_string();

    let err = vine_plot::plan(&out, "t", None, &scene, Pose::new(f64::NAN, 0.35, 0.0), &steps, &last).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, PlotError::Input { .. }), "{msg}");
    assert!(msg.contains(&path) && msg.contains("target") && !msg.contains('\n'), "{msg}");
    assert_eq!(err.path(), path);

    let mut bad = last.clone();
    bad.segments[1][3] = Point2::new(0.1, f64::INFINITY);
    let msg = vine_plot::plan(&out, "t", None, &scene, Pose::BASE, &steps, &bad).unwrap_err().to_string();
    assert!(msg.contains(&path) && msg.contains("last") && msg.contains("segment 1, point 3"), "{msg}");

    let mut bad_steps = steps.clone();
    bad_steps[2].locked = 3;
    let msg = vine_plot::plan(&out, "t", None, &scene, Pose::BASE, &bad_steps, &last).unwrap_err().to_string();
    assert!(msg.contains(&path) && msg.contains("steps[2]") && msg.contains("3 locked segments"), "{msg}");

    let err = vine_plot::plan(&dir.join("plan.jpg"), "t", None, &scene, Pose::BASE, &steps, &last).unwrap_err();
    assert!(matches!(err, PlotError::UnsupportedFormat { .. }) && err.to_string().contains("plan.jpg"));
    assert!(!out.exists());
}
