//! Bad input to `vine run`, `vine jog` and `vine terminal`, through the
//! binary: a plan that cannot run is refused before anything opens or
//! moves, outputs never overwrite inputs, readers never block on a FIFO.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-hardening-device-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn vine_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vine")).current_dir(dir).args(args).output().expect("vine runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit 1 or 2 with one line on stderr that holds `want`.
fn refused(o: &Output, want: &str) -> String {
    let e = stderr(o);
    assert!(matches!(o.status.code(), Some(1 | 2)), "exit {:?}: {e}", o.status);
    assert_eq!(e.trim_end().lines().count(), 1, "not one line: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(e.contains(want), "wanted {want:?} in {e}");
    e
}

/// A one-lock plan in free space, made by `vine plan`.
fn plan(dir: &Path) -> serde_json::Value {
    let o = vine_in(dir, &["plan", "--target", "100mm,350mm,60deg", "--json", "plan.json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&std::fs::read(dir.join("plan.json")).unwrap()).unwrap()
}

#[test]
fn plans_that_cannot_run_are_refused_before_anything_opens() {
    let dir = scratch("plans");
    let good = plan(&dir);
    let last = good["steps"].as_array().unwrap().len() - 1;
    type Edit = fn(&mut serde_json::Value, usize);
    let cases: [(&str, Edit, &str); 7] = [
        (
            "neg",
            |v, _| v["steps"][1]["duration_s"] = (-10.0).into(),
            "step 2 (grow): duration_s is -10 s; allowed 0 to 86400 s",
        ),
        ("big", |v, _| v["steps"][1]["duration_s"] = 1e19.into(), "duration_s is 1e19 s"),
        ("max", |v, _| v["steps"][1]["duration_s"] = 1e308.into(), "duration_s is 1e308 s"),
        ("explode", |v, _| v["steps"][0]["action"] = "explode".into(), "action is \"explode\""),
        (
            "reel",
            |v, l| v["steps"][l]["targets"]["locking_reel_a_m"] = (-5.0).into(),
            "locking_reel_a_m is -5000 mm; allowed 0 to 1200 mm",
        ),
        ("index", |v, _| v["steps"][0]["index"] = u64::MAX.into(), "index is 18446744073709551615"),
        ("robot", |v, _| v["robot"] = "other\u{1b}[31m".into(), "made for robot \"other\\u{1b}[31m\""),
    ];
    for (name, edit, want) in cases {
        let mut v = good.clone();
        edit(&mut v, last);
        let file = format!("{name}.json");
        std::fs::write(dir.join(&file), v.to_string()).unwrap();
        let log = format!("{name}.mcap");
        let o = vine_in(&dir, &["run", &file, "--device", "sim", "--log", &log]);
        let e = refused(&o, want);
        assert!(!e.chars().any(|c| c.is_control() && c != '\n'), "{e:?}");
        assert!(!dir.join(&log).exists(), "{name}: a log was made for a plan that cannot run");
    }
    // Another robot's plan runs when asked for (within this robot's limits).
    let mut v = good.clone();
    v["robot"] = "lab".into();
    std::fs::write(dir.join("lab.json"), v.to_string()).unwrap();
    let o = vine_in(&dir, &["run", "lab.json", "--device", "sim", "--log", "lab.mcap", "--other-robot", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_log_never_overwrites_an_input() {
    let dir = scratch("inputs");
    plan(&dir);
    let before = std::fs::read(dir.join("plan.json")).unwrap();
    let o = vine_in(&dir, &["run", "plan.json", "--device", "sim", "--log", "plan.json"]);
    refused(&o, "is an input of this run");
    assert_eq!(std::fs::read(dir.join("plan.json")).unwrap(), before, "the plan was overwritten");
    let o = vine_in(&dir, &["robot", "show", "ucsb2021", "--toml"]);
    std::fs::write(dir.join("rb.toml"), &o.stdout).unwrap();
    let robot = std::fs::read(dir.join("rb.toml")).unwrap();
    let o = vine_in(&dir, &["run", "plan.json", "--device", "sim", "--robot", "rb.toml", "--log", "rb.toml"]);
    refused(&o, "is an input of this run");
    let o = vine_in(
        &dir,
        &["terminal", "--device", "sim", "--robot", "rb.toml", "--log", "rb.toml", "--listen", "127.0.0.1:0"],
    );
    refused(&o, "is an input of this run");
    assert_eq!(std::fs::read(dir.join("rb.toml")).unwrap(), robot, "the robot file was overwritten");
}

#[cfg(unix)]
#[test]
fn a_fifo_is_refused_not_waited_on() {
    let dir = scratch("fifo");
    let fifo = dir.join("plan.json");
    if !Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        eprintln!("skipped: no mkfifo here");
        return;
    }
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_vine"))
        .current_dir(&dir)
        .args(["run", "plan.json", "--device", "sim", "--log", "r.mcap"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A guard against a hang, not a timing: a blocked reader is killed.
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            panic!("vine run blocked on a FIFO");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = child.wait_with_output().unwrap();
    refused(&o, "not a regular file");
}

#[test]
fn a_jog_too_small_to_move_is_refused() {
    let dir = scratch("jog");
    for (delta, want) in
        [("1e-300mm", "1e-300 mm is too small"), ("0mm", "0 mm is too small"), ("1e-9kPa", "too small")]
    {
        let act = if delta.ends_with("kPa") { "main-pressure" } else { "main" };
        let o = vine_in(&dir, &["jog", act, delta, "--device", "sim"]);
        refused(&o, want);
    }
    let o = vine_in(&dir, &["jog", "main\u{7}", "1mm", "--device", "sim"]);
    let e = refused(&o, "actuator \"main\\u{7}\"");
    assert!(!e.contains('\u{7}'));
}

/// User text in a device or listen address is echoed escaped and cut short.
#[test]
fn long_or_escaping_addresses_are_echoed_bounded() {
    let dir = scratch("echo");
    let long = format!("serial:{}@9", "x".repeat(100_000));
    let o = vine_in(&dir, &["status", "--device", &long]);
    let e = refused(&o, "baud");
    assert!(e.len() < 400, "{} bytes echoed", e.len());
    let o = vine_in(&dir, &["status", "--device", "usb\u{1b}[2J"]);
    let e = refused(&o, "device \"usb\\u{1b}[2J\"");
    assert!(!e.contains('\u{1b}'));
    let o = vine_in(&dir, &["terminal", "--device", "sim", "--listen", &"9".repeat(100_000)]);
    let e = refused(&o, "listen");
    assert!(e.len() < 400, "{} bytes echoed", e.len());
}

/// `--force` replaces an existing log with the new run's, complete; the
/// default name of a run never collides with an earlier run's log.
#[test]
fn force_replaces_a_log_and_default_names_never_collide() {
    let dir = scratch("force");
    plan(&dir);
    std::fs::write(dir.join("old.mcap"), b"an earlier log").unwrap();
    let o = vine_in(&dir, &["run", "plan.json", "--device", "sim", "--log", "old.mcap", "--force", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = vine_in(&dir, &["log", "info", "old.mcap"]);
    assert!(info.status.success() && String::from_utf8_lossy(&info.stdout).contains("complete"), "{}", stderr(&info));
    // Two runs in the same second without --log: two logs.
    for _ in 0..2 {
        let o = vine_in(&dir, &["run", "plan.json", "--device", "sim", "-q"]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let logs = std::fs::read_dir(dir.join("runs")).unwrap().count();
    assert_eq!(logs, 2, "two runs, two logs");
}
