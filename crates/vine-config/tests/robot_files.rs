//! Bad robot files give one-line errors naming field, value and range.

use vine_config::{ConfigError, load_robot, parse_robot};

fn err(text: &str) -> String {
    let e = parse_robot(text, "r.toml").unwrap_err().to_string();
    assert!(!e.contains('\n'), "error must be one line: {e}");
    e
}

#[test]
fn preset_loads_by_name() {
    let (p, source) = load_robot("ucsb2021").unwrap();
    assert_eq!(p.name, "ucsb2021");
    assert_eq!(source, vine_config::Source::BuiltIn("ucsb2021".into()));
}

#[test]
fn missing_file() {
    let e = load_robot("no/such/robot.toml").unwrap_err();
    assert!(matches!(e, ConfigError::Io { .. }), "{e}");
    assert!(e.to_string().starts_with("no/such/robot.toml: cannot read"), "{e}");
    let e = load_robot("ucsb2022").unwrap_err().to_string();
    assert!(e.contains("not a built-in robot") && e.contains("ucsb2021") && e.contains("./ucsb2022"), "{e}");
    // An I/O error says its cause once.
    let e = load_robot("no/such/robot.toml").unwrap_err().to_string();
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
}

#[test]
fn malformed_toml_gives_line_and_column() {
    let e = err("preset = \"ucsb2021\"\n[body\ndiameter = \"2 mm\"\n");
    assert!(e.starts_with("r.toml:2:"), "{e}");
    assert!(e.contains("malformed TOML"), "{e}");
}

#[test]
fn unknown_fields_are_errors() {
    let e = err("preset = \"ucsb2021\"\n[body]\ndiamter = \"23 mm\"\n");
    assert!(e.contains("unknown field `body.diamter`") && e.contains("diameter"), "{e}");
    let e = err("preset = \"ucsb2021\"\ncolour = \"green\"\n");
    assert!(e.contains("unknown field `colour`") && e.contains("[body]"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[bodyy]\n");
    assert!(e.contains("unknown field `bodyy`"), "{e}");
}

#[test]
fn negative_length() {
    let e = err("preset = \"ucsb2021\"\n[body]\ntendon_offset = \"-16 mm\"\n");
    assert_eq!(e, "r.toml: body.tendon_offset: -16 mm is not allowed; allowed: from 0.1 mm to 1000 mm");
}

#[test]
fn rho_outside_unit_interval() {
    for v in ["0", "1", "1.5", "-0.2"] {
        let e = err(&format!("preset = \"ucsb2021\"\n[body]\nmin_side_arc_ratio = {v}\n"));
        assert!(e.contains("body.min_side_arc_ratio") && e.contains("from 0.01 to 0.99"), "{e}");
    }
}

#[test]
fn nan_is_refused() {
    let e = err("preset = \"ucsb2021\"\n[body]\nmin_side_arc_ratio = nan\n");
    assert!(e.contains("body.min_side_arc_ratio") && e.contains("not finite"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[body]\ndiameter = \"NaN mm\"\n");
    assert!(e.contains("body.diameter") && e.contains("not finite"), "{e}");
}

#[test]
fn unit_that_does_not_fit() {
    let e = err("preset = \"ucsb2021\"\n[body]\ndiameter = \"23 kPa\"\n");
    assert!(e.contains("body.diameter") && e.contains("is a pressure but a length is needed"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[body]\ndiameter = 23\n");
    assert!(e.contains("body.diameter") && e.contains("a string with a unit"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[locking]\nfriction_c = \"0.376 N/cm\"\n");
    assert!(e.contains("locking.friction_c") && e.contains("a force per length but a pressure"), "{e}");
}

#[test]
fn missing_field_without_preset() {
    let e = err("name = \"mine\"\n[body]\ndiameter = \"23 mm\"\n");
    assert!(e.contains("missing field `body.tendon_offset`"), "{e}");
}

#[test]
fn cross_field_limits() {
    let e = err("preset = \"ucsb2021\"\n[operation]\nhold_pressure = \"40 kPa\"\n");
    assert!(
        e.contains("operation.hold_pressure: 40 kPa") && e.contains("below growth.threshold_pressure (34.5 kPa)"),
        "{e}"
    );
}

#[test]
fn derived_half_width_follows_diameter() {
    let p = parse_robot("preset = \"ucsb2021\"\n[body]\ndiameter = \"30 mm\"\n", "r.toml").unwrap();
    assert!((p.half_width() - 0.026).abs() < 1e-15);
    let p = parse_robot("preset = \"ucsb2021\"\n[body]\nhalf_width = \"20 mm\"\n", "r.toml").unwrap();
    assert!((p.half_width() - 0.020).abs() < 1e-15);
}

#[test]
fn range_errors_are_said_once() {
    let e = err("preset = \"ucsb2021\"\n[body]\nmax_length = \"0 m\"\n");
    assert_eq!(e.matches("body.max_length").count(), 1, "{e}");
    assert_eq!(e, "r.toml: body.max_length: 0 mm is not allowed; allowed: from 1 mm to 100000 mm");
}

#[test]
fn implausible_and_impossible_values() {
    let e = err("preset = \"ucsb2021\"\n[body]\nmax_length = \"1e308 m\"\n");
    assert!(e.contains("body.max_length") && e.contains("plausible range"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[body]\ntendon_offset = \"1e-20 mm\"\n");
    assert!(e.contains("body.tendon_offset") && e.contains("from 0.1 mm"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[body]\ntendon_offset = \"50 mm\"\n");
    assert!(e.contains("body.tendon_offset: 50 mm") && e.contains("half-width w = 22.5 mm"), "{e}");
    let e = err("preset = \"ucsb2021\"\n[locking]\nfriction_mu = 1e308\n");
    assert!(e.contains("locking.friction_mu"), "{e}");
}

#[test]
fn operation_speeds_are_fields() {
    let p = parse_robot(
        "preset = \"ucsb2021\"\n[operation]\ntendon_speed = \"5 mm/s\"\nlocking_speed = \"2 mm/s\"\n",
        "r.toml",
    )
    .unwrap();
    assert_eq!(p.tendon_speed, 0.005);
    assert_eq!(p.locking_speed, 0.002);
}

#[test]
fn a_file_named_like_a_preset_does_not_shadow_it() {
    let dir = std::env::temp_dir().join(format!("vine-shadow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("ucsb2021");
    std::fs::write(&f, "preset = \"ucsb2021\"\nname = \"impostor\"\n").unwrap();
    let (p, _) = load_robot("ucsb2021").unwrap();
    assert_eq!(p.name, "ucsb2021");
    let (p, source) = load_robot(f.to_str().unwrap()).unwrap();
    assert_eq!(p.name, "impostor");
    assert!(matches!(source, vine_config::Source::File(_)));
}

/// A name is a label every report prints: control characters (an escape
/// sequence would reach the terminal of whoever prints it) and names over
/// 64 characters are refused, and the refusal echoes them escaped and cut.
#[test]
fn names_are_labels() {
    for (name, why) in
        [("red\u{1b}[31m", "control character"), ("bell\u{7}", "control character"), ("", "0 characters")]
    {
        let text = format!("preset = \"ucsb2021\"\nname = {}\n", toml_string(name));
        let e = err(&text);
        assert!(e.contains("name") && e.contains(why) && e.contains("allowed 1 to 64 characters"), "{e}");
        assert!(!e.chars().any(char::is_control), "{e:?}");
    }
    let long = "x".repeat(100_000);
    let e = err(&format!("preset = \"ucsb2021\"\nname = \"{long}\"\n"));
    assert!(e.contains("100000 characters") && e.len() < 300, "{} bytes", e.len());
    // Quotes and backslashes are fine, and survive a round trip.
    let p = parse_robot("preset = \"ucsb2021\"\nname = 'lab \"B\" \\ 2'\n", "r.toml").unwrap();
    let back = parse_robot(&vine_config::robot_to_toml(&p), "back.toml").unwrap();
    assert_eq!(back.name, "lab \"B\" \\ 2");
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        if c.is_control() { out.push_str(&format!("\\u{:04X}", c as u32)) } else { out.push(c) }
    }
    out.push('"');
    out
}
