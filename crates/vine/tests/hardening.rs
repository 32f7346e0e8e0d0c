//! Bad, extreme and hostile input through the `vine` binary: every run ends
//! in a correct answer or a one-line refusal with a non-zero exit; nothing
//! panics, crashes, runs away or prints a non-finite number. Each reproducer
//! of the hardening issue is a case here, at the CLI level where it was seen.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn vine_in(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vine")).current_dir(dir).args(args).output().expect("vine runs")
}

fn vine(args: &[&str]) -> Output {
    vine_in(&scratch(), args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A directory of this test process's own files.
fn scratch() -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-hardening-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn file(name: &str, text: &str) -> String {
    let p = scratch().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// A clean refusal: exit 1 (bad input) or 2 (bad flag), exactly one line on
/// stderr, nothing that looks like a crash or an internal error.
fn assert_refused(args: &[&str], o: &Output) -> String {
    let e = stderr(o);
    let code = o.status.code();
    assert!(matches!(code, Some(1 | 2)), "{args:?}: exit {code:?} (signal?), stderr:\n{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line:\n{e}");
    for bad in ["panicked", "internal error", "RUST_BACKTRACE", "overflow"] {
        assert!(!e.contains(bad), "{args:?}: {e}");
    }
    e
}

fn refused(args: &[&str], want: &str) -> String {
    let o = vine(args);
    let e = assert_refused(args, &o);
    assert!(e.contains(want), "{args:?}: wanted {want:?} in: {e}");
    e
}

/// Every number in a JSON document is finite (serde_json cannot hold
/// NaN; vine's own check turns a non-finite number into an error, so a
/// `null` where a number belongs is the other way it could slip out).
fn assert_finite_json(args: &[&str], o: &Output) {
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{args:?}: {e}"));
    fn walk(v: &serde_json::Value, at: &str, args: &[&str]) {
        match v {
            serde_json::Value::Number(n) => assert!(n.as_f64().is_some_and(f64::is_finite), "{args:?}: {at}"),
            serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| walk(x, &format!("{at}[{i}]"), args)),
            serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| walk(x, &format!("{at}.{k}"), args)),
            _ => {}
        }
    }
    walk(&v, "", args);
}

/// Run `args` (which print JSON on stdout): a success whose numbers are
/// all finite, or a clean refusal.
fn finite_or_refused(args: &[&str]) {
    let o = vine(args);
    if o.status.success() {
        assert_finite_json(args, &o);
    } else {
        assert_refused(args, &o);
    }
}

// ---------------------------------------------------------------------------
// Crashes and memory.

#[test]
fn huge_heading_in_a_scene_is_refused_not_a_crash() {
    let s = file("heading.toml", "[base]\nheading = \"1e23 deg\"\n");
    for locks in ["0", "2"] {
        refused(&["workspace", "--locks", locks, "--nl", "8", "--nc", "5", "--scene", &s], "base.heading");
    }
    refused(&["plan", "--scene", &s, "--target=-300mm,250mm,-90deg"], "base.heading");
    // A heading within range is wrapped, not refused: 3600 deg is 0 deg.
    let s = file("turns.toml", "[base]\nheading = \"3600 deg\"\n");
    let o = vine(&["scene", "show", &s]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn tiny_tendon_offset_is_refused() {
    let r = file("tiny.toml", "preset = \"ucsb2021\"\n[body]\ntendon_offset = \"1e-20 mm\"\n");
    for locks in ["0", "2"] {
        refused(&["workspace", "--locks", locks, "--nl", "8", "--nc", "5", "--robot", &r], "body.tendon_offset");
    }
    refused(&["plan", "--robot", &r, "--target=-300mm,250mm,-90deg"], "body.tendon_offset");
}

#[test]
fn fk_steps_are_bounded() {
    for step in ["1e-300mm", "1e-9mm", "1e-6mm"] {
        refused(&["fk", "--arc", "90deg,300mm", "--step", step], "--step");
    }
    // 1 um over 300 mm is 300 000 points: refused by the point estimate.
    refused(&["fk", "--arc", "90deg,300mm", "--step", "1um"], "step");
    let o = vine(&["fk", "--arc", "90deg,300mm", "--step", "0.01mm", "--json", "-"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_finite_json(&["fk"], &o);
}

#[test]
fn sample_counts_and_lengths_are_bounded() {
    refused(&["plan", "--samples", "4294967295", "--target=-300mm,250mm,-90deg"], "--samples");
    let r = file("long.toml", "preset = \"ucsb2021\"\n[body]\nmax_length = \"1e308 m\"\n");
    refused(&["robot", "check", &r], "body.max_length");
    let r = file("km.toml", "preset = \"ucsb2021\"\n[body]\nmax_length = \"101 m\"\n");
    refused(&["robot", "check", &r], "body.max_length");
}

#[test]
fn devices_and_directories_are_not_read() {
    #[cfg(unix)]
    {
        refused(&["robot", "check", "/dev/zero"], "not a regular file");
        refused(&["scene", "check", "/dev/zero"], "not a regular file");
        refused(&["fk", "--file", "/dev/zero"], "not a regular file");
    }
    let dir = scratch().to_string_lossy().into_owned() + "/";
    refused(&["robot", "check", &dir], "directory");
    // A file over the size limit is refused before it is read.
    let big = file("big.toml", &"#".repeat(2 << 20));
    refused(&["robot", "check", &big], "may be at most 1048576 bytes");
}

#[test]
fn memory_is_estimated_for_all_threads_together() {
    let o = Command::new(env!("CARGO_BIN_EXE_vine"))
        .args(["workspace", "--locks", "1", "--h", "0.08mm"])
        .env("RAYON_NUM_THREADS", "8")
        .output()
        .unwrap();
    let e = assert_refused(&["workspace", "--h", "0.08mm"], &o);
    assert!(e.contains("h: 0.08 mm") && e.contains("8 threads") && e.contains("--max-memory"), "{e}");
    // The same grid fits in a higher limit's estimate, and --max-memory is
    // checked for plausibility itself.
    refused(&["workspace", "--max-memory", "12kB"], "--max-memory");
    refused(&["workspace", "--max-memory", "lots"], "--max-memory");
}

// ---------------------------------------------------------------------------
// Silently wrong and internal errors.

#[test]
fn propagation_keeps_at_most_its_samples() {
    for args in [
        &["workspace", "--locks", "1", "--nl", "20", "--nc", "5", "--method", "propagate", "--json", "-"][..],
        &["workspace", "--locks", "2", "--nl", "30", "--nc", "9", "--json", "-"][..],
    ] {
        let o = vine(args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let (kept, samples) = (v["kept"].as_u64().unwrap(), v["samples"].as_u64().unwrap());
        assert!(kept <= samples, "{args:?}: kept {kept} of {samples}");
    }
}

#[test]
fn tiny_grids_are_refused_not_empty() {
    refused(&["workspace", "--dp-cell", "1e-20mm", "--locks", "2"], "--dp-cell");
    refused(&["workspace", "--h", "1e-20mm"], "--h");
    // Within the plausible range but over the pose-key limit: names dp-cell.
    refused(&["workspace", "--dp-cell", "0.01mm", "--locks", "2"], "dp-cell");
}

#[test]
fn errors_blame_the_flag_that_was_given() {
    let e = refused(&["workspace", "--delta", "1e-300deg"], "delta");
    assert!(!e.starts_with("error: h:"), "{e}");
    let e = refused(&["workspace", "--dp-bin", "1deg", "--locks", "2"], "dp-bin");
    assert!(!e.contains("dp-cell"), "{e}");
    // A 3 m robot plans on a grid sized to it (no dp-cell error).
    let r = file("three.toml", "preset = \"ucsb2021\"\n[body]\nmax_length = \"3 m\"\n");
    let o = vine(&["plan", "--robot", &r, "--target=-300mm,2400mm,0deg", "--max-locks", "1", "--json", "-"]);
    assert!(o.status.success() || o.status.code() == Some(3), "{}", stderr(&o));
    assert!(!stderr(&o).contains("dp-cell"), "{}", stderr(&o));
}

#[test]
fn tolerance_is_honoured() {
    let o = vine(&["plan", "--target=0mm,600.5mm,0deg", "--tol", "5mm,2deg", "--json", "-"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["reachable"].as_bool().unwrap());
    assert!(v["tip_error"]["position_m"].as_f64().unwrap() <= 0.005, "{v}");
    let o = vine(&["plan", "--target=0mm,300mm,0deg", "--tol", "0mm,0deg"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Beyond the length by more than the tolerance: refused, exit 3, one
    // line, nothing on stdout.
    let o = vine(&["plan", "--target=0mm,700mm,0deg"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    let e = stderr(&o);
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("nearest reachable pose"), "{e}");
}

#[test]
fn far_bases_are_refused() {
    let s = file("farbase.toml", "[base]\nx = \"1e20 m\"\n");
    refused(&["workspace", "--scene", &s], "base.x");
    // Within 1 km the base works like any other (the grid follows it).
    let s = file("offset.toml", "[base]\nx = \"900 m\"\ny = \"-900 m\"\n");
    let o = vine(&["workspace", "--scene", &s, "--locks", "1", "--nl", "10", "--nc", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn hold_never_prints_a_non_finite_number() {
    refused(&["hold", "--pressure", "1e308kPa", "--bend", "15deg", "--span", "2cm"], "--pressure");
    refused(&["hold", "--pressure", "28kPa", "--bend", "15deg", "--span", "1e308m"], "--span");
    let r = file("mu.toml", "preset = \"ucsb2021\"\n[locking]\nfriction_mu = 1e308\n");
    refused(&["hold", "--robot", &r, "--pressure", "28kPa", "--bend", "15deg", "--span", "2cm"], "friction_mu");
    finite_or_refused(&["hold", "--pressure", "10MPa", "--bend", "3600deg", "--span", "1um", "--json", "-"]);
}

#[test]
fn impossible_robots_and_scenes_are_refused_and_weak_checks_warned() {
    let r = file("offset50.toml", "preset = \"ucsb2021\"\n[body]\ntendon_offset = \"50 mm\"\n");
    refused(&["robot", "check", &r], "body.tendon_offset");
    let s = file(
        "inside.toml",
        "[[obstacle]]\nkind = \"rectangle\"\nmin = [\"-10 mm\", \"-10 mm\"]\nmax = [\"10 mm\", \"10 mm\"]\n",
    );
    refused(&["scene", "check", &s], "base");
    let o = vine(&["workspace", "--spacing", "10m", "--scene", "wall_gap", "--locks", "1", "--nl", "10", "--nc", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: spacing"), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------
// Messages and files.

#[test]
fn errors_are_said_once() {
    let r = file("zero.toml", "preset = \"ucsb2021\"\n[body]\nmax_length = \"0 mm\"\n");
    let e = refused(&["robot", "check", &r], "body.max_length");
    assert_eq!(e.matches("is not allowed").count(), 1, "{e}");
    let s = file("unit.toml", "[base]\nx = \"3 kPa\"\n");
    let e = refused(&["scene", "check", &s], "base.x");
    assert_eq!(e.matches("is a pressure").count(), 1, "{e}");
    let e = refused(&["robot", "check", "/nonexistent/robot.toml"], "/nonexistent/robot.toml");
    assert_eq!(e.matches("/nonexistent/robot.toml").count(), 1, "{e}");
    // User text with control characters stays on one line.
    let s = file("nl.toml", "[base]\nx = \"5 m\\u0001m\"\n");
    refused(&["scene", "check", &s], "\"5 m\\u{1}m\" has an unknown unit");
}

#[test]
fn output_files_are_atomic_and_never_an_input() {
    let s = file("mine.toml", "name = \"mine\"\n");
    let before = std::fs::read(&s).unwrap();
    refused(&["workspace", "--scene", &s, "--nl", "6", "--nc", "3", "--json", &s], "input");
    assert_eq!(std::fs::read(&s).unwrap(), before, "the scene was overwritten");
    // A PNG that cannot be written (its directory would be inside a
    // regular file): the path and the OS's reason, not a debug dump.
    let unwritable = format!("{s}/w.png");
    let e = refused(&["workspace", "--nl", "6", "--nc", "3", "--plot", &unwritable], &unwritable);
    assert!(!e.contains("Os {") && !e.contains("ImageError"), "{e}");
    // Written files are complete, and no temporary file is left behind.
    let out = scratch().join("w.json");
    let o = vine(&["workspace", "--nl", "6", "--nc", "3", "--json", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice::<serde_json::Value>(&std::fs::read(&out).unwrap()).unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(scratch())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[cfg(unix)]
#[test]
fn a_file_size_limit_leaves_no_truncated_output() {
    // `ulimit -f 1` (512-byte blocks): a JSON of a few kB cannot be written.
    let out = scratch().join("limited.json");
    let _ = std::fs::remove_file(&out);
    let cmd = format!(
        "ulimit -f 1; exec '{}' workspace --nl 10 --nc 5 --json '{}'",
        env!("CARGO_BIN_EXE_vine"),
        out.display()
    );
    let o = Command::new("sh").arg("-c").arg(&cmd).output().unwrap();
    assert_refused(&["workspace", "--json", "(ulimit -f 1)"], &o);
    assert!(!out.exists(), "a truncated {} was left behind", out.display());
}

#[cfg(unix)]
#[test]
fn closed_stdout_and_broken_pipes_are_errors() {
    // stdout closed: an error exit, not 0, for a command that would succeed
    // (the runtime reopens a closed fd 1 on /dev/null before main).
    for cmd in ["robot show ucsb2021", "hold --pressure 28kPa --bend 15deg --span 2cm"] {
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!("exec '{}' {cmd} >&-", env!("CARGO_BIN_EXE_vine")))
            .output()
            .unwrap();
        let e = assert_refused(&[cmd, ">&-"], &o);
        assert_eq!(o.status.code(), Some(1), "{cmd}: {e}");
        assert!(e.contains("stdout is closed"), "{cmd}: {e}");
    }
    // Redirected to /dev/null is not closed.
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("exec '{}' robot show ucsb2021 >/dev/null", env!("CARGO_BIN_EXE_vine")))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // A reader that goes away: the conventional 141 (128 + SIGPIPE), quietly.
    let mut child = Command::new(env!("CARGO_BIN_EXE_vine"))
        .args(["fk", "--arc", "90deg,300mm", "--step", "0.01mm"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(matches!(o.status.code(), Some(0 | 141)), "{:?} {}", o.status, stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn built_in_names_are_never_shadowed_by_files() {
    let dir = scratch().join("shadow");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("free"), "name = \"not free\"\n[[obstacle]]\nkind = \"segment\"\nfrom = [\"1 mm\", \"9 mm\"]\nto = [\"2 mm\", \"9 mm\"]\n").unwrap();
    std::fs::write(dir.join("ucsb2021"), "preset = \"ucsb2021\"\nname = \"impostor\"\n").unwrap();
    let o = vine_in(&dir, &["scene", "show", "free"]);
    assert!(o.status.success() && stdout(&o).contains("built-in"), "{}", stdout(&o));
    assert!(!stdout(&o).contains("not free"));
    let o = vine_in(&dir, &["robot", "show", "ucsb2021"]);
    assert!(o.status.success() && !stdout(&o).contains("impostor"), "{}", stdout(&o));
    // The file is used when named as a path, and the report says so.
    let o = vine_in(&dir, &["robot", "show", "./ucsb2021"]);
    assert!(o.status.success() && stdout(&o).contains("impostor"), "{}", stdout(&o));
    let o = vine_in(&dir, &["robot", "check", "nosuch"]);
    assert!(assert_refused(&["robot", "check", "nosuch"], &o).contains("not a built-in robot"));
}

#[test]
fn operation_speeds_are_robot_fields_and_assumptions_are_marked() {
    let r = file(
        "speeds.toml",
        "preset = \"ucsb2021\"\n[operation]\ntendon_speed = \"5 mm/s\"\nlocking_speed = \"8 mm/s\"\n",
    );
    let o = vine(&["robot", "check", &r]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = vine(&["robot", "show", &r]);
    let s = stdout(&o);
    assert!(s.contains("ASSUMPTION"), "{s}");
    assert!(s.contains("operation.tendon_speed") && s.contains("operation.locking_speed"), "{s}");
}

#[test]
fn demo_titles_name_the_robot_used() {
    let r = file("demo-robot.toml", "preset = \"ucsb2021\"\nname = \"labbot\"\n[body]\ndiameter = \"30 mm\"\n");
    let out = scratch().join("demo-out");
    let o = vine(&["demo", "--robot", &r, "--out", out.to_str().unwrap(), "--quiet", "--grid", "reference"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = std::fs::read_to_string(out.join("metrics.md")).unwrap();
    assert!(md.contains("labbot") && !md.contains("ucsb2021"), "{md}");
}

// ---------------------------------------------------------------------------
// Extreme magnitudes through every CLI quantity.

const EXTREMES: &[&str] =
    &["1e-300", "-1e-300", "1e-20", "1e-9", "0", "-0", "1e23", "1e308", "-1e308", "NaN", "inf", "-inf"];

/// Run `template` with `{}` replaced by each extreme value followed by
/// `unit`; each run is a one-line refusal or a success with finite JSON.
fn sweep(template: &[&str], unit: &str) {
    for v in EXTREMES {
        let value = format!("{v}{unit}");
        let args: Vec<String> = template.iter().map(|a| a.replace("{}", &value)).collect();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = vine(&args);
        if o.status.success() {
            if args.contains(&"-") {
                assert_finite_json(&args, &o);
            }
        } else if o.status.code() == Some(3) {
            // An unreachable plan: one line, a reason.
            let e = stderr(&o);
            assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
            assert!(e.contains("unreachable"), "{args:?}: {e}");
        } else {
            assert_refused(&args, &o);
        }
    }
}

#[test]
fn extreme_hold_quantities() {
    let base = ["hold", "--pressure", "28kPa", "--bend", "15deg", "--span", "2cm", "--locking-pressure", "20kPa"];
    for (i, unit) in [(2, "kPa"), (4, "deg"), (6, "mm"), (8, "kPa")] {
        let mut t: Vec<&str> = base.to_vec();
        t[i] = "{}";
        t.extend(["--json", "-"]);
        sweep(&t, unit);
    }
}

#[test]
fn extreme_fk_quantities() {
    sweep(&["fk", "--arc", "{},300mm", "--json", "-"], "deg");
    sweep(&["fk", "--arc", "90deg,{}", "--json", "-"], "mm");
    sweep(&["fk", "--segment", "{},0mm,-10mm", "--json", "-"], "mm");
    sweep(&["fk", "--segment", "200mm,{},-10mm", "--json", "-"], "mm");
    sweep(&["fk", "--arc", "90deg,300mm", "--step", "{}", "--json", "-"], "mm");
}

#[test]
fn extreme_workspace_quantities() {
    for flag in ["--h", "--spacing", "--dp-cell"] {
        sweep(&["workspace", "--locks", "2", "--nl", "8", "--nc", "5", flag, "{}", "--json", "-"], "mm");
    }
    for flag in ["--delta", "--dp-bin"] {
        sweep(&["workspace", "--locks", "2", "--nl", "8", "--nc", "5", flag, "{}", "--json", "-"], "deg");
    }
}

#[test]
fn extreme_plan_quantities() {
    sweep(&["plan", "--target={},250mm,-90deg", "--max-locks", "1", "--json", "-"], "mm");
    sweep(&["plan", "--target=-300mm,{},-90deg", "--max-locks", "1", "--json", "-"], "mm");
    sweep(&["plan", "--target=-300mm,250mm,{}", "--max-locks", "1", "--json", "-"], "deg");
    sweep(&["plan", "--target=-300mm,250mm,-90deg", "--tol", "{},2deg", "--max-locks", "1", "--json", "-"], "mm");
    sweep(&["plan", "--target=-300mm,250mm,-90deg", "--tol", "2mm,{}", "--max-locks", "1", "--json", "-"], "deg");
}

#[test]
fn extreme_robot_and_scene_fields() {
    let fields = [
        ("[body]\ndiameter", "mm"),
        ("[body]\ntendon_offset", "mm"),
        ("[body]\nmax_length", "mm"),
        ("[locking]\nlock_pitch", "mm"),
        ("[growth]\nthreshold_pressure", "kPa"),
        ("[wrinkle]\noffset", "N"),
    ];
    for (i, (field, unit)) in fields.iter().enumerate() {
        for v in EXTREMES {
            let r = file(&format!("x{i}.toml"), &format!("preset = \"ucsb2021\"\n{field} = \"{v} {unit}\"\n"));
            let args = ["workspace", "--robot", &r, "--locks", "1", "--nl", "8", "--nc", "5", "--json", "-"];
            finite_or_refused(&args);
        }
    }
    for key in ["x", "y", "heading"] {
        let unit = if key == "heading" { "deg" } else { "mm" };
        for v in EXTREMES {
            let s = file(&format!("b{key}.toml"), &format!("[base]\n{key} = \"{v} {unit}\"\n"));
            let args = ["workspace", "--scene", &s, "--locks", "2", "--nl", "8", "--nc", "5", "--json", "-"];
            finite_or_refused(&args);
        }
    }
}
