//! Every figure renders to SVG and PNG from small synthetic data; bad output
//! names and bad data are one-line errors naming the path.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use vine_model::{Point2, Scene};
use vine_plot::{Body, CellGrid, HeadingPoint, PlotError};

/// A fresh directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vine-plot-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn check_svg(path: &Path, title: &str) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg"), "{}: not an SVG", path.display());
    assert!(text.contains(title), "{}: title {title:?} missing", path.display());
    text
}

fn check_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}: not a PNG", path.display());
    assert!(bytes.len() > 5_000, "{}: only {} bytes", path.display(), bytes.len());
}

/// Render to `dir/name.svg` and `dir/name.png` and check both.
fn both(dir: &Path, name: &str, title: &str, f: impl Fn(&Path) -> Result<(), PlotError>) -> String {
    let svg = dir.join(format!("{name}.svg"));
    let png = dir.join(format!("{name}.png"));
    f(&svg).unwrap();
    f(&png).unwrap();
    check_png(&png);
    check_svg(&svg, title)
}

/// The cells of a quarter annulus (radii 200 to 400 mm, x and y > 0), value
/// `value(x, y)` (m).
fn quarter_annulus(value: impl Fn(f64, f64) -> f32) -> CellGrid {
    let h = 0.005;
    let mut g = CellGrid::new(h, -4, -4, 90, 90);
    for ix in -4..86 {
        for iy in -4..86 {
            let (x, y) = ((ix as f64 + 0.5) * h, (iy as f64 + 0.5) * h);
            let r = x.hypot(y);
            if x > 0.0 && y > 0.0 && (0.2..0.4).contains(&r) {
                assert!(g.set(ix, iy, value(x, y)));
            }
        }
    }
    g
}

/// An arc from the origin heading +y: curvature `k` (1/m), length `s` (m).
fn arc(k: f64, s: f64) -> Vec<Point2> {
    (0..=60)
        .map(|i| {
            let t = s * i as f64 / 60.0;
            if k == 0.0 { Point2::new(0.0, t) } else { Point2::new((1.0 - (k * t).cos()) / k, (k * t).sin() / k) }
        })
        .collect()
}

#[test]
fn positions_renders_both_formats() {
    let dir = test_dir("positions");
    let grid = quarter_annulus(|_, _| 1.0);
    let title = "Reached positions (quarter annulus)";
    let svg = both(&dir, "positions", title, |p| vine_plot::positions(p, title, &grid));
    assert!(svg.contains("x (mm)") && svg.contains("y (mm)"));
    assert!(svg.contains(&format!("{} cells", grid.occupied_count())), "legend names the cell count");
    // Merged runs: far fewer rectangles than cells.
    let rects = svg.matches("<rect").count();
    assert!(rects < grid.occupied_count() / 4, "{rects} rectangles for {} cells", grid.occupied_count());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn heading_span_renders_both_formats() {
    let dir = test_dir("heading-span");
    let grid = quarter_annulus(|x, _| (x / 0.4 * 360.0) as f32);
    let title = "Heading span rising with x";
    let svg = both(&dir, "span", title, |p| vine_plot::heading_span(p, title, &grid));
    assert!(svg.contains("heading span (deg)"));
    for tick in ["0", "90", "180", "270", "360"] {
        assert!(
            svg.contains(&format!(">\n{tick}\n</text>")) || svg.contains(&format!(">{tick}</text>")),
            "tick {tick}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn headings_renders_both_formats_and_says_when_subsampled() {
    let dir = test_dir("headings");
    let layer = |n: usize, spread: f64| -> Vec<HeadingPoint> {
        (0..n)
            .map(|i| {
                let a = PI / 2.0 * (i % 97) as f64 / 96.0;
                let r = 0.2 + 0.2 * (i / 97) as f64 / (n / 97).max(1) as f64;
                let (x, y) = (r * a.cos(), r * a.sin());
                let phi = vine_model::math::wrap_degrees(x / 0.4 * 150.0 + spread * ((i % 7) as f64 - 3.0));
                HeadingPoint { x, y, phi_deg: phi }
            })
            .collect()
    };
    let (nolock, lock) = (layer(300, 0.0), layer(2000, 10.0));
    let title = "Headings over position";
    let svg = both(&dir, "headings", title, |p| vine_plot::headings(p, title, &nolock, &lock, 500));
    assert!(svg.contains("locking (500 of 2000 poses)"), "subsampling is stated");
    assert!(svg.contains("non-locking (300 poses)"));
    assert_eq!(svg.matches("<circle").count(), 300 + 500 + 2, "points plus two legend markers");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scene_workspace_renders_built_in_scenes() {
    let dir = test_dir("scenes");
    for (name, k) in [("wall_gap", -6.0), ("overhead", 2.0)] {
        let scene = Scene::built_in(name).unwrap();
        let lock = quarter_annulus(|_, _| 1.0);
        let mut nolock = CellGrid::new(0.005, -60, 20, 40, 40);
        for ix in -55..-30 {
            for iy in 40..50 {
                nolock.set(ix, iy, 1.0);
            }
        }
        let bodies = vec![
            Body { label: "non-locking body".into(), points: arc(k, 0.4), half_width: 0.0225, ..Default::default() },
            Body {
                label: "locking body".into(),
                points: arc(-k / 2.0, 0.5),
                half_width: 0.0225,
                locking: true,
                lock_ends: vec![vine_model::Point2::new(0.0, 0.2)],
            },
        ];
        let title = format!("Scene {name}");
        let svg = both(&dir, name, &title, |p| vine_plot::scene_workspace(p, &title, &scene, &nolock, &lock, &bodies));
        for label in
            ["non-locking body", "locking body", "obstacle", "region of interest", "base", "lock end", "45 mm wide"]
        {
            assert!(svg.contains(label), "{name}: legend entry {label:?}");
        }
        // The frame follows what was reached, not the 4 m wall.
        assert!(!svg.contains(">-2000<") && !svg.contains(">1500<"), "{name}: framed to the whole wall");
    }
    // No obstacles, no region, no cells, no bodies: still a figure.
    let free = Scene::built_in("free").unwrap();
    let empty = CellGrid::default();
    let svg = both(&dir, "empty", "Nothing at all", |p| {
        vine_plot::scene_workspace(p, "Nothing at all", &free, &empty, &empty, &[])
    });
    assert!(!svg.contains("region of interest"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_directories_are_created() {
    let dir = test_dir("nested");
    let out = dir.join("a").join("b").join("positions.svg");
    vine_plot::positions(&out, "Nested", &quarter_annulus(|_, _| 1.0)).unwrap();
    check_svg(&out, "Nested");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_extension_is_an_error_naming_the_path() {
    let dir = test_dir("bad-extension");
    let grid = quarter_annulus(|_, _| 1.0);
    for file in ["figure.jpg", "figure"] {
        let out = dir.join(file);
        let err = vine_plot::positions(&out, "t", &grid).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, PlotError::UnsupportedFormat { .. }), "{msg}");
        assert!(msg.contains(&out.display().to_string()), "{msg}");
        assert!(msg.contains(".svg") && msg.contains(".png"), "{msg}");
        assert!(!msg.contains('\n'));
        assert_eq!(err.path(), out.display().to_string());
        assert!(!out.exists());
    }
    let err = vine_plot::headings(&dir.join("h.jpg"), "t", &[], &[], 10).unwrap_err();
    assert!(err.to_string().contains("h.jpg"));
}

#[test]
fn inconsistent_grid_is_an_error_naming_the_path() {
    let dir = test_dir("bad-grid");
    let out = dir.join("span.png");
    let mut grid = CellGrid::new(0.005, 0, 0, 10, 10);
    grid.values.pop();
    let msg = vine_plot::heading_span(&out, "t", &grid).unwrap_err().to_string();
    assert!(msg.contains(&out.display().to_string()) && msg.contains("99 values"), "{msg}");
    let grid = CellGrid { h: 0.0, ..CellGrid::new(0.005, 0, 0, 2, 2) };
    let msg = vine_plot::positions(&out, "t", &grid).unwrap_err().to_string();
    assert!(msg.contains("cell size"), "{msg}");
    assert!(!out.exists());
}
