//! The calibration figures render to SVG and PNG from small synthetic data
//! (Fig. 8, Fig. 9, a residual plot, the growth law, a body shape); degenerate
//! data draws, non-finite data is a one-line error naming the value.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use vine_plot::PlotError;
use vine_plot::calib::{Line, Series, ShapePlot, XyPlot, shape_plot, xy_plot};

/// The SVG colour of series 0 (the paper's blue) and of series 1 (orange).
const BLUE: &str = "#1F77B4";
const ORANGE: &str = "#FF7F0E";
/// The colour of the shape figure's markers.
const MARKER: &str = "#B40028";

/// A fresh directory for one test.
fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vine-plot-calib-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read_svg(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.contains("<svg") && text.trim_end().ends_with("</svg>"), "{}: not an SVG", path.display());
    assert!(text.len() > 2_000, "{}: only {} bytes", path.display(), text.len());
    text
}

fn assert_contains(svg: &str, needles: &[&str]) {
    for n in needles {
        assert!(svg.contains(n), "SVG lacks {n:?}");
    }
}

/// A PNG of the figure size that is not one colour; returns its pixels.
fn read_png(path: &Path) -> image::RgbImage {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}: not a PNG", path.display());
    assert!(bytes.len() > 5_000, "{}: only {} bytes", path.display(), bytes.len());
    let img = image::load_from_memory(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8();
    assert_eq!(img.dimensions(), (1000, 900), "{}", path.display());
    let first = *img.get_pixel(0, 0);
    assert!(img.pixels().any(|p| *p != first), "{}: one colour", path.display());
    img
}

/// Whether some pixel is within 10 of `rgb` in every channel.
fn has_colour(img: &image::RgbImage, rgb: [u8; 3]) -> bool {
    img.pixels().any(|p| p.0.iter().zip(rgb).all(|(a, b)| a.abs_diff(b) <= 10))
}

/// Write `dir/name.svg` and `dir/name.png` with `f`; returns the SVG text
/// and the PNG pixels.
fn both(dir: &Path, name: &str, f: impl Fn(&Path) -> Result<(), PlotError>) -> (String, image::RgbImage) {
    let (svg, png) = (dir.join(format!("{name}.svg")), dir.join(format!("{name}.png")));
    f(&svg).unwrap_or_else(|e| panic!("{e}"));
    f(&png).unwrap_or_else(|e| panic!("{e}"));
    (read_svg(&svg), read_png(&png))
}

/// `<tag ...>` elements of the SVG whose attributes contain `attr`.
fn elements<'a>(svg: &'a str, tag: &str, attr: &str) -> Vec<&'a str> {
    let open = format!("<{tag} ");
    svg.match_indices(&open)
        .filter_map(|(i, _)| svg[i..].find('>').map(|j| &svg[i..i + j]))
        .filter(|e| e.contains(attr))
        .collect()
}

/// The contents of the SVG's text elements.
fn texts(svg: &str) -> Vec<&str> {
    svg.split("<text ").skip(1).filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim())).collect()
}

/// The points of a `polyline` or `polygon` element (px).
fn points(element: &str) -> Vec<(f64, f64)> {
    let start = element.find(" points=\"").unwrap_or_else(|| panic!("{element}: no points")) + 9;
    let end = start + element[start..].find('"').unwrap();
    element[start..end]
        .split_whitespace()
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap_or_else(|| panic!("{element}: bad point {p:?}"));
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect()
}

/// An attribute's value as a number.
fn attr(element: &str, name: &str) -> f64 {
    let key = format!(" {name}=\"");
    let start = element.find(&key).unwrap_or_else(|| panic!("{element}: no {name}")) + key.len();
    let end = start + element[start..].find('"').unwrap();
    element[start..end].parse().unwrap_or_else(|e| panic!("{element}: {name}: {e}"))
}

/// Fig. 8: tension against bend angle at three body pressures with the
/// model `T = pi r^2 P / 2 - K` as a dashed line per pressure.
fn fig8(dashed: bool) -> XyPlot {
    let (r, k) = (0.02, 1.5);
    let model = |p_kpa: f64| PI * r * r * p_kpa * 1e3 / 2.0 - k;
    let pressures = [14.0, 28.0, 41.0];
    XyPlot {
        title: "Tension force versus bending angle".into(),
        x_label: "bend angle (deg)".into(),
        y_label: "tendon tension (N)".into(),
        series: pressures
            .iter()
            .map(|&p| Series {
                label: format!("{p:.0} kPa"),
                points: (0..7).map(|i| (15.0 * i as f64, model(p) + 0.4 * ((i as f64) * 1.3).sin())).collect(),
            })
            .collect(),
        lines: pressures
            .iter()
            .enumerate()
            .map(|(g, &p)| Line {
                label: (g == 0).then(|| "model".to_string()),
                points: vec![(0.0, model(p)), (90.0, model(p))],
                dashed,
                group: g,
            })
            .collect(),
        ..XyPlot::default()
    }
}

#[test]
fn fig8_tension_plot_renders_with_labels_and_dashed_model() {
    let dir = test_dir("fig8");
    let plot = fig8(true);
    let (svg, png) = both(&dir, "fig8", |p| xy_plot(&plot, p));
    assert_contains(
        &svg,
        &[
            "Tension force versus bending angle",
            "bend angle (deg)",
            "tendon tension (N)",
            "14 kPa",
            "28 kPa",
            "41 kPa",
            "model",
        ],
    );
    // plotters draws a dashed line as one short polyline per dash: a dashed
    // line across the plot is many polylines of its colour.
    let blue_dashes = elements(&svg, "polyline", &format!("stroke=\"{BLUE}\"")).len();
    let orange_dashes = elements(&svg, "polyline", &format!("stroke=\"{ORANGE}\"")).len();
    assert!(blue_dashes > 20 && orange_dashes > 20, "{blue_dashes} blue and {orange_dashes} orange dashes");
    // Markers: a filled shape per point in the series colour (plus the legend's).
    assert_eq!(elements(&svg, "polygon", &format!("fill=\"{BLUE}\"")).len(), 7 + 1);
    assert!(has_colour(&png, [31, 119, 180]) && has_colour(&png, [255, 127, 14]), "series colours in the PNG");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn solid_lines_are_single_polylines() {
    let dir = test_dir("solid");
    let plot = fig8(false);
    let (svg, _) = both(&dir, "fig8-solid", |p| xy_plot(&plot, p));
    // One line plus its legend stroke for blue, one line for orange.
    assert_eq!(elements(&svg, "polyline", &format!("stroke=\"{BLUE}\"")).len(), 2);
    assert_eq!(elements(&svg, "polyline", &format!("stroke=\"{ORANGE}\"")).len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fig9_friction_plot_renders_curvatures_and_models() {
    let dir = test_dir("fig9");
    let curvatures = [0.0, 6.7, 13.4, 20.1];
    let mu = |p: f64, k: f64| 0.004 * p * (1.0 + 0.03 * k);
    let pressures = [10.0, 20.0, 30.0, 40.0, 50.0];
    let plot = XyPlot {
        title: "Locking body friction".into(),
        x_label: "locking pressure (kPa)".into(),
        y_label: "force per length (N/cm)".into(),
        series: curvatures
            .iter()
            .map(|&k| Series {
                label: format!("kappa = {k} 1/m"),
                points: pressures.iter().map(|&p| (p, mu(p, k) * (1.0 + 0.02 * (p * 0.7).sin()))).collect(),
            })
            .collect(),
        lines: std::iter::once(Line {
            label: Some("model (kappa = 0 1/m)".into()),
            points: (0..=50).map(|p| (p as f64, mu(p as f64, 0.0))).collect(),
            dashed: false,
            group: usize::MAX,
        })
        .chain(curvatures.iter().enumerate().skip(1).map(|(g, &k)| Line {
            label: None,
            points: (0..=50).map(|p| (p as f64, mu(p as f64, k))).collect(),
            dashed: true,
            group: g,
        }))
        .collect(),
        ..XyPlot::default()
    };
    let (svg, png) = both(&dir, "fig9", |p| xy_plot(&plot, p));
    assert_contains(
        &svg,
        &[
            "Locking body friction",
            "locking pressure (kPa)",
            "force per length (N/cm)",
            "kappa = 0 1/m",
            "kappa = 20.1 1/m",
            "model (kappa = 0 1/m)",
        ],
    );
    // The kappa = 0 model is one black polyline of 51 points (plus its legend).
    let black: Vec<&str> =
        elements(&svg, "polyline", "stroke=\"#000000\"").into_iter().filter(|e| points(e).len() == 51).collect();
    assert_eq!(black.len(), 1, "the kappa = 0 model");
    // The curved models are dashed (the orange one is series 1's).
    assert!(elements(&svg, "polyline", &format!("stroke=\"{ORANGE}\"")).len() > 20);
    // Four marker shapes: the last series draws diamonds (4 vertices).
    let red: Vec<&str> = elements(&svg, "polygon", "fill=\"#D62728\"");
    assert_eq!(red.len(), pressures.len() + 1);
    assert!(red.iter().all(|e| points(e).len() == 4));
    assert!(has_colour(&png, [214, 39, 40]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn residual_plot_draws_a_zero_line() {
    let dir = test_dir("residual");
    let mut plot = XyPlot {
        title: "Tension residuals".into(),
        x_label: "fitted tension (N)".into(),
        y_label: "residual (N)".into(),
        series: vec![Series {
            label: "28 kPa".into(),
            points: (0..10).map(|i| (10.0 + i as f64, 0.3 * (i as f64).sin())).collect(),
        }],
        ..XyPlot::default()
    };
    let without = dir.join("without.svg");
    xy_plot(&plot, &without).unwrap();
    plot.zero_line = true;
    let (svg, _) = both(&dir, "residual", |p| xy_plot(&plot, p));
    assert_contains(&svg, &["Tension residuals", "fitted tension (N)", "residual (N)", "28 kPa"]);
    let zero = |svg: &str| {
        elements(svg, "polyline", "stroke=\"#000000\"")
            .into_iter()
            .map(points)
            // Horizontal lines across the plot (the x axis and the zero line;
            // not the tick marks).
            .filter(|p| p.len() == 2 && p[0].1 == p[1].1 && (p[1].0 - p[0].0).abs() > 500.0)
            .map(|p| p[0].1)
            .collect::<Vec<f64>>()
    };
    let (with, without) = (zero(&svg), zero(&read_svg(&without)));
    assert_eq!(with.len(), without.len() + 1, "one more horizontal black line: {with:?} vs {without:?}");
    // The zero line lies inside the plot, above the x axis.
    let axis = without.iter().copied().fold(0.0, f64::max);
    assert!(with.iter().any(|&y| y < axis - 50.0), "{with:?}: no line above the axis at {axis}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn growth_plot_shades_the_threshold_interval() {
    let dir = test_dir("growth");
    let hinge = |p: f64| 0.8 * (p - 9.0).max(0.0);
    let mut plot = XyPlot {
        title: "Growth rate versus pressure".into(),
        x_label: "body pressure (kPa)".into(),
        y_label: "growth rate (mm/s)".into(),
        series: vec![Series {
            label: "measured".into(),
            points: [6.0, 8.0, 10.0, 12.0, 14.0, 16.0].iter().map(|&p| (p, hinge(p) + 0.1)).collect(),
        }],
        lines: vec![Line {
            label: Some("model".into()),
            points: vec![(5.0, 0.0), (9.0, 0.0), (17.0, hinge(17.0))],
            dashed: false,
            group: usize::MAX,
        }],
        bands: vec![(8.4, 9.7)],
        zero_line: false,
    };
    let (svg, png) = both(&dir, "growth", |p| xy_plot(&plot, p));
    assert_contains(&svg, &["Growth rate versus pressure", "body pressure (kPa)", "growth rate (mm/s)", "measured"]);
    // Whole-number ticks are written without decimals.
    let texts = texts(&svg);
    assert!(texts.contains(&"12") && texts.contains(&"6") && !texts.contains(&"12.0"), "ticks {texts:?}");
    let bands = elements(&svg, "rect", "fill=\"#AAAAAA\"");
    assert_eq!(bands.len(), 1);
    // The band is as wide as 1.3 kPa of the 5..17 kPa axis (with its 5 % margins).
    let plot_w = elements(&svg, "rect", "").into_iter().map(|e| attr(e, "width")).fold(0.0, f64::max);
    let (w, h) = (attr(bands[0], "width"), attr(bands[0], "height"));
    assert!(w > 0.0 && w < 0.2 * plot_w && h > 500.0, "band {w} x {h}");
    // Light grey shows in the PNG.
    assert!(png.pixels().any(|p| p.0.iter().all(|&c| (210..=235).contains(&c))));
    plot.bands.clear();
    let none = dir.join("none.svg");
    xy_plot(&plot, &none).unwrap();
    assert!(elements(&read_svg(&none), "rect", "fill=\"#AAAAAA\"").is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shape_plot_renders_with_equal_scales() {
    let dir = test_dir("shape");
    // Markers at (0, 0), (100, 0) and (0, 100) mm; a curve far to the right
    // makes the data much wider than tall.
    let plot = ShapePlot {
        title: "Tracked shape and fit".into(),
        markers: vec![(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)],
        curves: vec![
            ("fit (2 segments)".into(), (0..=40).map(|i| (10.0 * i as f64, 30.0 * (i as f64 / 10.0).sin())).collect()),
            ("plan".into(), vec![(0.0, 0.0), (200.0, 20.0), (400.0, 40.0)]),
        ],
        joints: vec![(200.0, 30.0 * 2.0f64.sin())],
    };
    let (svg, png) = both(&dir, "shape", |p| shape_plot(&plot, p));
    assert_contains(
        &svg,
        &["Tracked shape and fit", "x (mm)", "y (mm)", "fit (2 segments)", "plan", "markers", "segment end", "base"],
    );
    // The marker dots (and the legend's): find (0,0) as the one with a dot
    // level with it to the right (100, 0) and one straight above (0, 100).
    let dots: Vec<(f64, f64)> = elements(&svg, "circle", &format!("fill=\"{MARKER}\""))
        .into_iter()
        .map(|e| (attr(e, "cx"), attr(e, "cy")))
        .collect();
    assert_eq!(dots.len(), 4, "three markers and the legend's");
    let mut found = None;
    for a in &dots {
        let right = dots.iter().find(|b| (b.1 - a.1).abs() <= 1.0 && b.0 - a.0 > 20.0);
        let above = dots.iter().find(|c| (c.0 - a.0).abs() <= 1.0 && a.1 - c.1 > 20.0);
        if let (Some(b), Some(c)) = (right, above) {
            found = Some((b.0 - a.0, a.1 - c.1));
        }
    }
    let (dx, dy) = found.expect("markers at (0,0), (100,0), (0,100)");
    assert!((dx - dy).abs() <= 2.0, "100 mm is {dx} px in x but {dy} px in y");
    assert!(dx > 60.0, "100 mm is only {dx} px");
    assert!(has_colour(&png, [180, 0, 40]) && has_colour(&png, [31, 119, 180]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn degenerate_inputs_draw() {
    let dir = test_dir("degenerate");
    let one = |x: f64, y: f64| vec![Series { label: "one".into(), points: vec![(x, y)] }];
    let cases = [
        ("one-point", XyPlot { series: one(3.0, 2.0), ..XyPlot::default() }),
        ("one-zero", XyPlot { series: one(0.0, 0.0), zero_line: true, ..XyPlot::default() }),
        ("one-negative", XyPlot { series: one(-5.0, -1e-3), ..XyPlot::default() }),
        (
            "equal",
            XyPlot {
                series: vec![Series { label: "eq".into(), points: vec![(7.0, 4.0); 5] }],
                lines: vec![Line { points: vec![(7.0, 4.0), (7.0, 4.0)], dashed: true, ..Line::default() }],
                bands: vec![(7.0, 7.0)],
                ..XyPlot::default()
            },
        ),
        (
            "lines-only",
            XyPlot {
                lines: vec![Line { points: vec![(1.0, 1.0)], group: 99, ..Line::default() }],
                ..XyPlot::default()
            },
        ),
        ("empty", XyPlot::default()),
        ("empty-series", XyPlot { series: vec![Series::default()], zero_line: true, ..XyPlot::default() }),
        ("tiny", XyPlot { series: one(1e-7, 3e-7), ..XyPlot::default() }),
    ];
    for (name, plot) in &cases {
        for ext in ["svg", "png"] {
            let path = dir.join(format!("{name}.{ext}"));
            xy_plot(plot, &path).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(std::fs::metadata(&path).unwrap().len() > 1_000, "{}", path.display());
        }
    }
    let shapes = [
        ("shape-empty", ShapePlot::default()),
        ("shape-one", ShapePlot { markers: vec![(50.0, 50.0)], ..ShapePlot::default() }),
        (
            "shape-origin",
            ShapePlot {
                markers: vec![(0.0, 0.0); 3],
                curves: vec![("c".into(), vec![(0.0, 0.0)]), ("".into(), Vec::new())],
                joints: vec![(0.0, 0.0)],
                ..ShapePlot::default()
            },
        ),
    ];
    for (name, plot) in &shapes {
        for ext in ["svg", "png"] {
            let path = dir.join(format!("{name}.{ext}"));
            shape_plot(plot, &path).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(std::fs::metadata(&path).unwrap().len() > 1_000, "{}", path.display());
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The error must be an input error naming the path and each fragment, on
/// one line, and no file may be written.
fn assert_input_error(result: Result<(), PlotError>, path: &Path, fragments: &[&str]) {
    let e = result.expect_err("non-finite data must be an error");
    assert!(matches!(e, PlotError::Input { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(!msg.contains('\n'), "{msg:?} is not one line");
    assert!(msg.contains(&path.display().to_string()), "{msg:?} does not name the path");
    for f in fragments {
        assert!(msg.contains(f), "{msg:?} does not say {f:?}");
    }
    assert!(!path.exists(), "{} written", path.display());
}

#[test]
fn non_finite_values_are_errors() {
    let dir = test_dir("nan");
    let path = dir.join("bad.svg");
    let good = || fig8(true);

    let mut p = good();
    p.series[1].points[2].1 = f64::NAN;
    assert_input_error(xy_plot(&p, &path), &path, &["series 1", "28 kPa", "point 2", "NaN"]);
    let mut p = good();
    p.lines[0].points[1].0 = f64::INFINITY;
    assert_input_error(xy_plot(&p, &path), &path, &["line 0", "model", "point 1", "inf"]);
    let mut p = good();
    p.bands.push((1.0, f64::NAN));
    assert_input_error(xy_plot(&p, &path), &path, &["band 0", "NaN"]);
    let p =
        XyPlot { series: vec![Series { label: "n".into(), points: vec![(f64::NAN, f64::NAN)] }], ..XyPlot::default() };
    assert_input_error(xy_plot(&p, &dir.join("bad.png")), &dir.join("bad.png"), &["series 0", "point 0"]);
    // Finite values too far apart for a range.
    let p = XyPlot {
        series: vec![Series { label: "w".into(), points: vec![(0.0, -1e308), (1.0, 1e308)] }],
        ..XyPlot::default()
    };
    assert_input_error(xy_plot(&p, &path), &path, &["y values"]);

    let shape = ShapePlot { markers: vec![(0.0, 0.0), (1.0, f64::NAN)], ..ShapePlot::default() };
    assert_input_error(shape_plot(&shape, &path), &path, &["markers", "point 1"]);
    let shape = ShapePlot { curves: vec![("fit".into(), vec![(f64::NEG_INFINITY, 0.0)])], ..ShapePlot::default() };
    assert_input_error(shape_plot(&shape, &path), &path, &["curve 0", "fit", "-inf"]);
    let shape = ShapePlot { joints: vec![(f64::NAN, 0.0)], ..ShapePlot::default() };
    assert_input_error(shape_plot(&shape, &path), &path, &["joints", "point 0"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn other_extensions_are_unsupported() {
    let dir = test_dir("ext");
    let path = dir.join("fig8.pdf");
    let e = xy_plot(&fig8(true), &path).unwrap_err();
    assert!(matches!(e, PlotError::UnsupportedFormat { .. }), "{e:?}");
    let e = shape_plot(&ShapePlot::default(), &path).unwrap_err();
    assert!(matches!(e, PlotError::UnsupportedFormat { .. }), "{e:?}");
    assert!(!path.exists());
}
