//! `vine fit` and `vine data synth` as a user runs them: the shipped
//! examples recover the paper's constants within the reported intervals, a
//! fitted robot file passes `vine robot check` and carries the values,
//! figures are written, a tracked shape is compared with a plan, and bad
//! data get one-line errors naming the line and the column.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn vine_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vine")).args(args).current_dir(dir).output().expect("vine runs")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-calib-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = vine_in(dir, args);
    assert!(o.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn json(dir: &Path, args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.extend(["--json", "-"]);
    serde_json::from_str(&ok(dir, &a)).unwrap()
}

/// The parameter `name` of a fit report covers `truth` (SI).
fn covers(report: &Value, name: &str, truth: f64) {
    let p = &report["parameters"][name];
    let (lo, hi) = (p["ci95"][0].as_f64().unwrap(), p["ci95"][1].as_f64().unwrap());
    assert!(lo <= truth && truth <= hi, "{name}: {truth} outside [{lo}, {hi}] ({p})");
    assert!(p["stderr"].as_f64().unwrap() > 0.0, "{name}: {p}");
}

fn example(name: &str) -> String {
    repo().join("examples").join(name).to_string_lossy().into_owned()
}

#[test]
fn shipped_examples_are_what_synth_makes() {
    let dir = scratch("synth");
    for kind in ["wrinkle", "friction", "growth", "shape"] {
        let made = ok(&dir, &["data", "synth", kind, "--seed", "1"]);
        let shipped = std::fs::read_to_string(repo().join("examples").join(format!("{kind}.csv"))).unwrap();
        assert_eq!(made, shipped, "examples/{kind}.csv is not `vine data synth {kind} --seed 1`");
        assert!(made.starts_with("# synthetic"), "{kind}: not labelled synthetic");
        // Another seed gives other data.
        assert_ne!(made, ok(&dir, &["data", "synth", kind, "--seed", "2"]));
    }
}

#[test]
fn examples_recover_the_papers_constants_within_their_intervals() {
    let dir = scratch("recover");
    let w = json(&dir, &["fit", "wrinkle", &example("wrinkle.csv")]);
    covers(&w, "wrinkle.offset", 3.0);
    assert_eq!(w["given"]["body.tendon_offset"].as_f64(), Some(0.016));
    assert_eq!(w["angle_test"]["independent"], Value::Bool(true));
    let w = json(&dir, &["fit", "wrinkle", &example("wrinkle.csv"), "--fit-r"]);
    covers(&w, "wrinkle.offset", 3.0);
    covers(&w, "body.tendon_offset", 0.016);
    let f = json(&dir, &["fit", "friction", &example("friction.csv")]);
    covers(&f, "locking.friction_mu", 0.594);
    covers(&f, "locking.friction_c", 3760.0);
    covers(&f, "locking.curvature_beta", 0.0199);
    let g = json(&dir, &["fit", "growth", &example("growth.csv")]);
    covers(&g, "growth.threshold_pressure", 34_500.0);
    covers(&g, "growth.rate", 2e-6);
    let s = json(&dir, &["fit", "shape", &example("shape.csv")]);
    let segs = s["frames"][0]["segments"].as_array().unwrap();
    assert_eq!(segs.len(), 2, "{s}");
    for (seg, (k, l)) in segs.iter().zip([(2.4, 0.25), (-3.0, 0.3)]) {
        for (field, truth) in [("curvature_per_m", k), ("length_m", l)] {
            let ci = &seg[field]["ci95"];
            let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
            assert!(lo <= truth && truth <= hi, "{field} {truth} outside [{lo}, {hi}]");
        }
    }
}

#[test]
fn write_robot_gives_a_file_robot_check_accepts_with_the_fitted_values() {
    let dir = scratch("robot");
    let out = ok(
        &dir,
        &[
            "fit",
            "wrinkle",
            &example("wrinkle.csv"),
            "--fit-r",
            "--plot",
            "fig8.svg",
            "--residuals",
            "res.png",
            "--write-robot",
            "my.toml",
        ],
    );
    assert!(out.contains("wrinkle.offset (K)") && out.contains("95 % interval"), "{out}");
    let fitted = json(&dir, &["fit", "wrinkle", &example("wrinkle.csv"), "--fit-r"]);
    let check = ok(&dir, &["robot", "check", "my.toml"]);
    assert!(check.contains("ok"), "{check}");
    let text = std::fs::read_to_string(dir.join("my.toml")).unwrap();
    assert!(text.starts_with("# Fitted by `vine fit wrinkle` from "), "{text}");
    assert!(text.lines().next().unwrap().contains("wrinkle.csv"));
    let show: Value = serde_json::from_str(&ok(&dir, &["robot", "show", "my.toml", "--json"])).unwrap();
    let field = |name: &str| {
        show["fields"].as_array().unwrap().iter().find(|f| f["name"] == name).unwrap()["si"].as_f64().unwrap()
    };
    for name in ["wrinkle.offset", "body.tendon_offset"] {
        let want = fitted["parameters"][name]["value"].as_f64().unwrap();
        assert!((field(name) - want).abs() <= 1e-6 * want.abs(), "{name}: {} against {want}", field(name));
    }
    // Friction and growth files too, each from the last written robot.
    ok(
        &dir,
        &[
            "fit",
            "friction",
            &example("friction.csv"),
            "--robot",
            "my.toml",
            "--write-robot",
            "my2.toml",
            "--plot",
            "fig9.png",
        ],
    );
    ok(
        &dir,
        &[
            "fit",
            "growth",
            &example("growth.csv"),
            "--robot",
            "my2.toml",
            "--write-robot",
            "my3.toml",
            "--plot",
            "growth.svg",
        ],
    );
    let show: Value = serde_json::from_str(&ok(&dir, &["robot", "show", "my3.toml", "--json"])).unwrap();
    let field = |name: &str| {
        show["fields"].as_array().unwrap().iter().find(|f| f["name"] == name).unwrap()["si"].as_f64().unwrap()
    };
    assert!((field("wrinkle.offset") - fitted["parameters"]["wrinkle.offset"]["value"].as_f64().unwrap()).abs() < 1e-6);
    assert!((field("locking.friction_mu") - 0.594).abs() < 0.04);
    assert!((field("growth.threshold_pressure") - 34_500.0).abs() < 1000.0);
    for f in ["fig8.svg", "res.png", "fig9.png", "growth.svg"] {
        assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 1000, "{f}");
    }
    // A fit never overwrites its own data.
    let o = vine_in(&dir, &["fit", "growth", &example("growth.csv"), "--plot", &example("growth.csv")]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("input of this run"));
}

#[test]
fn a_tracked_shape_is_compared_with_the_plan_that_made_it() {
    let dir = scratch("plan");
    ok(&dir, &["plan", "--target", "100mm,350mm,60deg", "--json", "plan.json"]);
    let plan: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("plan.json")).unwrap()).unwrap();
    let last = plan["steps"].as_array().unwrap().last().unwrap();
    let arcs: Vec<vine_model::Arc> = last["shape"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let seg = vine_model::Segment::new(
                s["material_length_m"].as_f64().unwrap(),
                vine_model::TendonDisplacement {
                    a: s["tendon_a_m"].as_f64().unwrap(),
                    b: s["tendon_b_m"].as_f64().unwrap(),
                },
            );
            seg.arc(0.016)
        })
        .collect();
    // Markers on the planned body, every 15 mm, noise-free: the plan
    // matches them to well under a millimetre; shifted 5 mm in x, the
    // distance is about 5 mm.
    let markers = vine_calib::shape::synth_markers(&arcs, 0.015, 0.0, 1);
    for (shift, lo, hi) in [(0.0, 0.0, 0.2), (5.0, 4.0, 5.01)] {
        let mut csv = String::from("frame,x_mm,y_mm\n");
        for m in &markers {
            csv.push_str(&format!("0,{:.4},{:.4}\n", m.x * 1e3 + shift, m.y * 1e3));
        }
        std::fs::write(dir.join("markers.csv"), csv).unwrap();
        let r = json(&dir, &["fit", "shape", "markers.csv", "--plan", "plan.json", "--plot", "shape.svg"]);
        let tip = r["frames"][0]["plan"]["tip_error_mm"].as_f64().unwrap();
        assert!((lo..=hi).contains(&tip), "shift {shift}: tip error {tip} mm ({r})");
    }
    let out = ok(&dir, &["fit", "shape", "markers.csv", "--plan", "plan.json"]);
    assert!(out.contains("against the plan: RMS distance"), "{out}");
}

/// A failing run: status 1, one line on stderr containing every `want`.
fn fails_with(dir: &Path, args: &[&str], want: &[&str]) {
    let o = vine_in(dir, args);
    assert_eq!(o.status.code(), Some(1), "{args:?} should fail");
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for w in want {
        assert!(e.contains(w), "{args:?}: {w:?} missing in {e}");
    }
}

#[test]
fn bad_data_get_one_line_errors_naming_the_line_and_column() {
    let dir = scratch("bad");
    let cases: &[(&str, &str, &str, &[&str])] = &[
        ("wrinkle", "missing.csv", "pressure_kPa,angle_deg\n28,5\n", &["missing.csv line 1", "no tension column"]),
        (
            "wrinkle",
            "unit.csv",
            "pressure_bar2,angle_deg,tension_N\n",
            &["line 1, column pressure_bar2", "unknown unit", "kPa"],
        ),
        (
            "friction",
            "cell.csv",
            "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n1,0,2\n2,0,abc\n",
            &["line 3, column force_per_length_N_per_cm", "\"abc\" is not a number"],
        ),
        ("growth", "empty.csv", "", &["empty.csv", "is empty"]),
        ("growth", "nan.csv", "pressure_kPa,rate_mm_per_s\n40,NaN\n", &["line 2, column rate_mm_per_s", "not finite"]),
        ("growth", "few.csv", "pressure_kPa,rate_mm_per_s\n40,10\n50,30\n", &["2 data points cannot fit 2 parameters"]),
        (
            "wrinkle",
            "onep.csv",
            "pressure_kPa,angle_deg,tension_N\n28,5,8\n28,10,8.2\n28,15,8.1\n",
            &["cannot identify body.tendon_offset", "one pressure"],
        ),
        (
            "friction",
            "colin.csv",
            "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n10,0,3\n10,0,3.1\n10,5,2\n",
            &["cannot identify locking.friction_mu", "one locking pressure"],
        ),
        ("shape", "shape.csv", "frame,x_mm,y_mm\n0,1,2\n0,x,3\n", &["line 3, column x_mm"]),
    ];
    for (kind, name, text, want) in cases {
        std::fs::write(dir.join(name), text).unwrap();
        let mut args = vec!["fit", kind, name];
        if *name == "onep.csv" {
            args.push("--fit-r");
        }
        fails_with(&dir, &args, want);
    }
    fails_with(&dir, &["fit", "growth", "absent.csv"], &["absent.csv", "cannot read"]);
    fails_with(&dir, &["data", "synth", "tension"], &["\"tension\"", "wrinkle, friction, growth, shape"]);
    fails_with(&dir, &["fit", "shape", "shape.csv", "--segments", "0"], &["--segments", "1 to 8"]);
}

#[test]
fn a_time_series_is_fitted_frame_by_frame() {
    // A body growing: frame 3 is its first segment alone, frame 7 the
    // whole two-segment body; each frame gets its own fit.
    let dir = scratch("frames");
    let arcs = vine_calib::synth::SHAPE_ARCS;
    let mut csv = String::from("x_mm,y_mm,frame\n");
    for (frame, chain) in [(3, &arcs[..1]), (7, &arcs[..])] {
        for m in vine_calib::shape::synth_markers(chain, 0.02, 0.0, 1) {
            csv.push_str(&format!("{:.5},{:.5},{frame}\n", m.x * 1e3, m.y * 1e3));
        }
    }
    std::fs::write(dir.join("frames.csv"), csv).unwrap();
    let r = json(&dir, &["fit", "shape", "frames.csv"]);
    let frames = r["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 2, "{r}");
    assert_eq!(frames[0]["frame"], 3);
    assert_eq!(frames[0]["segments"].as_array().unwrap().len(), 1, "{r}");
    assert_eq!(frames[1]["segments"].as_array().unwrap().len(), 2, "{r}");
    let total: f64 =
        frames[1]["segments"].as_array().unwrap().iter().map(|s| s["length_m"]["value"].as_f64().unwrap()).sum();
    assert!((total - 0.55).abs() < 1e-4, "{total}");
    let out = ok(&dir, &["fit", "shape", "frames.csv"]);
    assert!(out.contains("2 frames") && out.contains("last frame (7)"), "{out}");
}
