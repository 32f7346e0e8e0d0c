//! The `vine` binary as a user runs it: figures, exit codes, one-line errors.

use std::process::{Command, Output};

fn vine(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vine")).args(args).output().expect("vine runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A failing run: non-zero exit, exactly one line on stderr, no panic.
fn fails(args: &[&str]) -> String {
    let o = vine(args);
    assert!(!o.status.success(), "{args:?} should fail");
    let e = stderr(&o);
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    e
}

fn temp_file(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("vine-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn hold_prints_the_discussion_figures() {
    let o = vine(&["hold", "--pressure", "28kPa", "--bend", "15deg", "--span", "2cm"]);
    assert!(o.status.success());
    let s = stdout(&o);
    for want in ["8.26 N", "4.13 N/cm", "13.1 1/m", "20.9 kPa"] {
        assert!(s.contains(want), "missing {want} in\n{s}");
    }
}

#[test]
fn hold_json_carries_full_precision() {
    let o = vine(&[
        "hold",
        "--pressure",
        "28kPa",
        "--bend",
        "15deg",
        "--span",
        "2cm",
        "--locking-pressure",
        "25kPa",
        "--json",
    ]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((v["required_tension_n"].as_f64().unwrap() - 8.2595).abs() < 1e-3);
    assert!((v["min_locking_pressure_kpa"].as_f64().unwrap() - 20.875).abs() < 1e-2);
    assert_eq!(v["holds"], serde_json::Value::Bool(true));
}

#[test]
fn fk_quarter_circle() {
    let robot = temp_file("long.toml", "preset = \"ucsb2021\"\n[body]\nmax_length = \"3 m\"\n");
    let o = vine(&["fk", "--robot", &robot, "--arc", "90deg,1m", "--arc", "0deg,1m", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let pi = std::f64::consts::PI;
    assert!((v["tip"]["x_m"].as_f64().unwrap() - (2.0 / pi + 1.0)).abs() < 1e-12);
    assert!((v["tip"]["y_m"].as_f64().unwrap() - 2.0 / pi).abs() < 1e-12);
    assert!((v["approach_angle_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9);
    let pts = v["body_points"].as_array().unwrap();
    assert!((pts.last().unwrap()["x_m"].as_f64().unwrap() - (2.0 / pi + 1.0)).abs() < 1e-12);
}

#[test]
fn fk_from_tendons_and_file_agree() {
    let file = temp_file(
        "segs.toml",
        "[[segment]]\nlength = \"200 mm\"\ntendon_a = \"0 mm\"\ntendon_b = \"-20 mm\"\n[[segment]]\nlength = \"100 mm\"\ntendon_a = \"-10 mm\"\ntendon_b = \"0 mm\"\n",
    );
    let a = vine(&["fk", "--segment", "200mm,0mm,-20mm", "--segment", "100mm,-10mm,0mm", "--json"]);
    let b = vine(&["fk", "--file", &file, "--json"]);
    assert!(a.status.success() && b.status.success(), "{}", stderr(&b));
    let va: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let vb: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(va["tip"], vb["tip"]);
    // theta = (dA - dB)/2r: 0.02/0.032 - 0.01/0.032 rad.
    let want = (0.01f64 / 0.032).to_degrees();
    assert!((va["approach_angle_deg"].as_f64().unwrap() - want).abs() < 1e-9);
}

#[test]
fn robot_show_and_check() {
    let o = vine(&["robot", "show", "ucsb2021"]);
    assert!(o.status.success());
    assert!(stdout(&o).contains("body.tendon_offset") && stdout(&o).contains("16 mm"));
    let o = vine(&["robot", "show", "ucsb2021", "--toml"]);
    let file = temp_file("full.toml", &stdout(&o));
    let o = vine(&["robot", "check", &file]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_robot_files() {
    let missing = fails(&["robot", "check", "/no/such/robot.toml"]);
    assert!(missing.contains("/no/such/robot.toml: cannot read"), "{missing}");
    let cases = [
        ("malformed.toml", "preset = \"ucsb2021\"\n[body\n", "malformed TOML"),
        ("unknown.toml", "preset = \"ucsb2021\"\n[body]\ncolour = \"red\"\n", "unknown field `body.colour`"),
        (
            "negative.toml",
            "preset = \"ucsb2021\"\n[body]\nmax_length = \"-1 m\"\n",
            "body.max_length: -1000 mm is not allowed",
        ),
        (
            "rho.toml",
            "preset = \"ucsb2021\"\n[body]\nmin_side_arc_ratio = 1.2\n",
            "body.min_side_arc_ratio: 1.2 is not allowed",
        ),
        ("nan.toml", "preset = \"ucsb2021\"\n[wrinkle]\noffset = \"nan N\"\n", "wrinkle.offset"),
        (
            "unit.toml",
            "preset = \"ucsb2021\"\n[growth]\nthreshold_pressure = \"34.5 mm\"\n",
            "is a length but a pressure is needed",
        ),
    ];
    for (name, text, want) in cases {
        let f = temp_file(name, text);
        let e = fails(&["robot", "check", &f]);
        assert!(e.contains(want), "{name}: {e}");
        // The same file is refused wherever a robot is taken.
        fails(&["hold", "--robot", &f, "--pressure", "28kPa", "--bend", "15deg", "--span", "2cm"]);
    }
}

#[test]
fn bad_cli_values() {
    let cases: &[(&[&str], &str)] = &[
        (&["hold", "--pressure", "28", "--bend", "15deg", "--span", "2cm"], "has no unit"),
        (&["hold", "--pressure", "28mm", "--bend", "15deg", "--span", "2cm"], "is a length but a pressure is needed"),
        (&["hold", "--pressure", "NaN kPa", "--bend", "15deg", "--span", "2cm"], "not finite"),
        (&["hold", "--pressure", "-3kPa", "--bend", "15deg", "--span", "2cm"], "negative"),
        (&["hold", "--pressure", "28kPa", "--bend", "15deg", "--span", "0cm"], "not positive"),
        (&["hold", "--pressure", "28kPa", "--bend", "15deg"], "--span"),
        (&["fk", "--segment", "100mm,0mm,-60mm"], "side arc B"),
        (&["fk", "--segment", "100mm,0mm,5mm"], "tendons only shorten"),
        (&["fk", "--segment", "-100mm,0mm,0mm"], "segment length"),
        (&["fk", "--segment", "700mm,0mm,0mm"], "L_max"),
        (&["fk", "--segment", "100mm,0mm"], "L,dA,dB"),
        (&["fk"], "no segments"),
        (&["fk", "--robot", "nosuch", "--segment", "1mm,0mm,0mm"], "not a built-in robot"),
    ];
    for (args, want) in cases {
        let e = fails(args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

#[test]
fn workspace_json_carries_the_counts() {
    let o = vine(&["workspace", "--scene", "free", "--locks", "1", "--nl", "12", "--nc", "9", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "mode",
        "scene",
        "locks",
        "nl",
        "nc",
        "samples",
        "kept",
        "cells",
        "area_m2",
        "pose_bins",
        "mean_heading_span_deg",
        "dexterous_cells",
        "elapsed_s",
        "samples_per_s",
        "peak_bytes",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert_eq!(v["mode"], "lock1");
    assert_eq!(v["samples"], 7290);
    assert!(v["peak_bytes"].as_u64().unwrap() > 0);
    let o = vine(&["workspace", "--locks", "0", "--nl", "12", "--nc", "9", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["mode"], "nolock");
    assert_eq!(v["samples"], 108);
    let o = vine(&["workspace", "--locks", "2", "--nl", "10", "--nc", "5", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["mode"], "lock2");
    assert_eq!(v["method"], "propagate");
}

#[test]
fn workspace_serial_and_parallel_agree_and_plot_is_written() {
    let dir = std::env::temp_dir().join(format!("vine-ws-{}", std::process::id()));
    let plot = dir.join("wall.svg");
    let plot = plot.to_string_lossy();
    let args = ["workspace", "--scene", "wall_gap", "--nl", "20", "--nc", "9", "--json"];
    let a = vine(&args);
    let b = vine(&[&args[..], &["--serial"]].concat());
    let va: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let vb: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    for key in ["samples", "kept", "cells", "pose_bins", "dexterous_cells"] {
        assert_eq!(va[key], vb[key], "{key}");
    }
    let o = vine(&["workspace", "--scene", "wall_gap", "--nl", "20", "--nc", "9", "--plot", &plot, "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(&*plot).unwrap();
    assert!(svg.contains("<svg"));
    assert!(stdout(&o).contains("pose bins"));
}

#[test]
fn bad_workspace_values() {
    let cases: &[(&[&str], &str)] = &[
        (&["workspace", "--nl", "0"], "nl: 0 is not allowed"),
        (&["workspace", "--nc", "1"], "nc: 1 is not allowed"),
        (&["workspace", "--delta", "7deg"], "delta: 7 deg is not allowed"),
        (&["workspace", "--h", "0mm"], "not positive"),
        (&["workspace", "--h", "5"], "has no unit"),
        (&["workspace", "--plot", "x.jpg"], "must end in .svg or .png"),
        (&["workspace", "--scene", "nowhere"], "not a built-in scene"),
        (&["workspace", "--locks", "9"], "locks: 9 is not allowed"),
        (&["workspace", "--nl", "65535", "--nc", "65535"], "nl/nc: 65535/65535 is not allowed"),
    ];
    for (args, want) in cases {
        let e = fails(args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

#[test]
fn bad_scene_files() {
    let cases = [
        ("scene-kind.toml", "[[obstacle]]\nkind = \"circle\"\ncentre = [\"0 mm\", \"0 mm\"]\n", "not an obstacle kind"),
        (
            "scene-open.toml",
            "[[obstacle]]\nkind = \"polygon\"\npoints = [[\"0 mm\", \"0 mm\"], [\"10 mm\", \"0 mm\"], [\"0 mm\", \"10 mm\"]]\n",
            "open polygon",
        ),
        (
            "scene-nan.toml",
            "[[obstacle]]\nkind = \"segment\"\nfrom = [\"NaN mm\", \"0 mm\"]\nto = [\"1 mm\", \"0 mm\"]\n",
            "not finite",
        ),
        ("scene-empty.toml", "[region]\nkind = \"box\"\nx_min = \"10 mm\"\nx_max = \"10 mm\"\n", "empty region"),
        ("scene-unknown.toml", "colour = \"red\"\n", "unknown field `colour`"),
    ];
    for (name, text, want) in cases {
        let f = temp_file(name, text);
        let e = fails(&["scene", "check", &f]);
        assert!(e.contains(want), "{name}: {e}");
        let e = fails(&["workspace", "--scene", &f, "--nl", "4", "--nc", "3"]);
        assert!(e.contains(want), "{name}: {e}");
    }
    let ok = temp_file(
        "scene-fine.toml",
        "[[obstacle]]\nkind = \"rectangle\"\nmin = [\"100 mm\", \"200 mm\"]\nmax = [\"300 mm\", \"250 mm\"]\n",
    );
    let o = vine(&["workspace", "--scene", &ok, "--nl", "12", "--nc", "9", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn demo_writes_figures_and_table() {
    let dir = std::env::temp_dir().join(format!("vine-demo-{}", std::process::id()));
    let out = dir.to_string_lossy();
    let o = vine(&["demo", "--out", &out, "--quiet", "--grid", "reference"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "fig5a_positions_nolock.svg",
        "fig5a_positions_nolock.png",
        "fig5b_heading_span_lock1.svg",
        "fig5b_heading_span_lock1.png",
        "fig5c_headings.svg",
        "fig5c_headings.png",
        "fig6_wall_gap.svg",
        "fig6_wall_gap.png",
        "fig7_overhead.svg",
        "fig7_overhead.png",
        "metrics.md",
        "metrics.json",
    ] {
        let p = dir.join(f);
        assert!(std::fs::metadata(&p).is_ok_and(|m| m.len() > 500), "{f} missing or empty");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let free1 = rows.iter().find(|r| r["scene"] == "free" && r["mode"] == "lock1").unwrap();
    assert_eq!(free1["samples"], 48_420_180);
}

#[test]
fn plan_json_has_the_documented_fields() {
    let o = vine(&["plan", "--scene", "wall_gap", "--target", "-300mm,250mm,-90deg", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["schema"], "vine-plan/1");
    assert_eq!(v["reachable"], true);
    assert!((v["target"]["x_m"].as_f64().unwrap() + 0.3).abs() < 1e-12);
    assert!((v["target"]["phi_deg"].as_f64().unwrap() + 90.0).abs() < 1e-9);
    let segs = v["segments"].as_array().unwrap();
    assert_eq!(segs.len(), v["locks"].as_u64().unwrap() as usize + 1);
    for s in segs {
        for k in ["material_length_m", "tendon_a_m", "tendon_b_m"] {
            assert!(s[k].is_number(), "{k}");
        }
    }
    assert!((v["tip"]["x_m"].as_f64().unwrap() + 0.3).abs() < 0.002);
    assert!(v["clearance_m"].as_f64().unwrap() >= 0.0);
    let steps = v["steps"].as_array().unwrap();
    assert!(steps.iter().any(|s| s["action"] == "lock"));
    for s in steps {
        for k in [
            "tendon_a_m",
            "tendon_b_m",
            "main_reel_m",
            "locking_reel_a_m",
            "locking_reel_b_m",
            "main_pressure_kpa",
            "locking_pressure_kpa",
        ] {
            assert!(s["targets"][k].is_number(), "{k}");
        }
    }
    // Recompute the tip from L, dA, dB alone.
    let r = 0.016;
    let arcs: Vec<vine_model::Arc> = segs
        .iter()
        .map(|s| {
            vine_model::Segment::new(
                s["material_length_m"].as_f64().unwrap(),
                vine_model::TendonDisplacement::new(
                    s["tendon_a_m"].as_f64().unwrap(),
                    s["tendon_b_m"].as_f64().unwrap(),
                ),
            )
            .arc(r)
        })
        .collect();
    let tip = vine_model::tip_pose(&arcs);
    assert!((tip.x + 0.3).abs() < 0.002 && (tip.y - 0.25).abs() < 0.002);
    assert!((tip.phi.to_degrees() + 90.0).abs() < 2.0);
}

#[test]
fn plan_table_and_plot() {
    let dir = std::env::temp_dir().join(format!("vine-plan-{}", std::process::id()));
    let plot = dir.join("plan.svg");
    let plot = plot.to_string_lossy();
    let o = vine(&["plan", "--scene", "overhead", "--target", "-150mm,400mm,30deg", "--plot", &plot]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("1 lock(s)") && s.contains("steps:") && s.contains("grow"), "{s}");
    assert!(std::fs::read_to_string(&*plot).unwrap().contains("<svg"));
}

#[test]
fn unreachable_plan_gives_nearest_pose_and_exit_3() {
    let o = vine(&["plan", "--target", "0mm,700mm,0deg"]);
    assert_eq!(o.status.code(), Some(3));
    let e = stderr(&o);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("too far") || e.contains("600.0 mm long"), "{e}");
    assert!(e.contains("nearest reachable pose"), "{e}");
    let o = vine(&["plan", "--scene", "overhead", "--target", "0mm,400mm,0deg", "--max-locks", "0", "--json"]);
    assert_eq!(o.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["reachable"], false);
    assert_eq!(v["failure"]["reason"]["kind"], "blocked");
    assert!(v["failure"]["nearest"]["distance_m"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_plan_values() {
    let cases: &[(&[&str], &str)] = &[
        (&["plan", "--target", "1mm,2mm"], "X,Y,PHI"),
        (&["plan", "--target", "1,2,3"], "has no unit"),
        (&["plan", "--target", "100mm,200mm,0deg", "--tol", "-1mm,2deg"], "negative"),
        (&["plan", "--target", "100mm,200mm,0deg", "--max-locks", "9"], "max-locks: 9 is not allowed"),
        (&["plan"], "--target"),
        (&["plan", "--target", "100mm,200mm,0deg", "--plot", "p.gif"], "must end in .svg or .png"),
    ];
    for (args, want) in cases {
        let e = fails(args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
}

#[test]
fn exports_hold_the_metrics() {
    let dir = std::env::temp_dir().join(format!("vine-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cells = dir.join("wall_cells.csv");
    let poses = dir.join("poses.csv");
    let o = vine(&[
        "workspace",
        "--scene",
        "wall_gap",
        "--locks",
        "1",
        "--nl",
        "30",
        "--nc",
        "21",
        "--json",
        "--export",
        cells.to_str().unwrap(),
        "--export",
        poses.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = std::fs::read_to_string(&cells).unwrap();
    let p = std::fs::read_to_string(&poses).unwrap();
    let mut lines = c.lines();
    assert_eq!(lines.next(), Some("x_mm,y_mm,heading_bins,heading_min_deg,heading_max_deg"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len() as u64, v["cells"].as_u64().unwrap());
    assert_eq!(rows.iter().map(|r| r[2]).sum::<f64>() as u64, v["pose_bins"].as_u64().unwrap());
    for r in &rows {
        // Every cell is in the region (x < -150 mm), its headings a range.
        assert!(r[0] < -150.0 && r[3] < r[4] && r[3] >= -180.0 && r[4] <= 180.0, "{r:?}");
    }
    assert_eq!(p.lines().count() as u64 - 1, v["pose_bins"].as_u64().unwrap());
    fails(&["workspace", "--export", "map.csv"]);
}

#[test]
fn terminal_arguments_are_checked_before_anything_opens() {
    let e = fails(&["terminal", "--listen", "localhost"]);
    assert!(e.contains("listen \"localhost\": expected IP:PORT, e.g. 127.0.0.1:8080"), "{e}");
    let e = fails(&["terminal", "--listen", "0.0.0.0:0", "--token", "short"]);
    assert!(e.contains("token: 5 characters; expected 16 to 128 of A-Z a-z 0-9 - _"), "{e}");
    let e = fails(&["terminal", "--token", "0123456789abcdef/"]);
    assert!(e.contains("token: 17 characters; expected 16 to 128"), "{e}");
    let e = fails(&["terminal", "--sim-speed", "9"]);
    assert!(e.contains("sim-speed 9: expected more than 0 and at most 4"), "{e}");
    let e = fails(&["terminal", "--device", "serial:/dev/vine-none", "--sim-speed", "2"]);
    assert!(e.contains("only the simulated robot"), "{e}");
    let e = fails(&["terminal", "--device", "usb"]);
    assert!(e.contains("expected `sim` or `serial:PATH[@BAUD]`"), "{e}");
    // A log name that does not exist (an existing one is refused first).
    let log = std::env::temp_dir().join(format!("vine-cli-{}-terminal-unused.mcap", std::process::id()));
    let log = log.to_string_lossy().into_owned();
    let e = fails(&["terminal", "--device", "serial:/dev/vine-none", "--log", &log]);
    assert!(e.contains("serial:/dev/vine-none"), "{e}");
    // A port already taken: said in one line, after the device let go.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let e = fails(&["terminal", "--listen", &addr, "--log", &log]);
    assert!(e.contains(&format!("listen {addr}:")), "{e}");
}
