//! A rig as a lab engineer drives it, every command its own process on one
//! pseudo-terminal device (`vine sim-device --pty`, the firmware core on
//! the simulated plant in real time): sessions that end cleanly one after
//! another, a plan that will not run from where the robot is, the e-stop
//! of a device a running host holds, homing, and parameters that survive a
//! restart.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn vine() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_vine"))
}

/// A running `vine sim-device --pty`, stopped (SIGINT) when dropped.
struct Device {
    child: Child,
    path: String,
}

impl Device {
    fn start(extra: &[&str]) -> Device {
        let mut child = Command::new(vine())
            .args(["sim-device", "--pty", "--speed", "1"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let path = line.trim().to_string();
        assert!(path.starts_with("/dev/"), "sim-device printed {line:?}");
        Device { child, path }
    }

    fn device(&self) -> String {
        format!("serial:{}", self.path)
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: kill with a valid pid and signal number has no memory
        // preconditions; the child is ours and not yet reaped.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        let _ = self.child.wait();
    }
}

fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-rig-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn vine_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(vine()).args(args).current_dir(dir).stdin(Stdio::null()).output().unwrap()
}

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = vine_in(dir, args);
    assert!(o.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(dir: &Path, args: &[&str]) -> String {
    let o = vine_in(dir, args);
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
    e
}

/// A plan of one short grow straight up (about 5 s of real time).
fn short_plan(dir: &Path) {
    ok(dir, &["plan", "-q", "--target", "0mm,60mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
}

/// Before the goodbye, the second command of a pair was refused: every
/// command armed the watchdog and left it to latch.
#[test]
fn commands_one_after_another_each_end_their_session() {
    let dir = workdir("sessions");
    short_plan(&dir);
    let dev = Device::start(&[]);
    let d = dev.device();
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("faults: none") && s.contains("every reel homed"), "{s}");
    let j = ok(&dir, &["jog", "main", "1mm", "--device", &d]);
    assert!(j.contains("jogged main by 1mm"), "{j}");
    // 200 ms: past the watchdog, had the jog left it armed.
    std::thread::sleep(Duration::from_millis(200));
    let r = ok(&dir, &["run", "plan.json", "--device", &d, "--log", "run.mcap", "-q"]);
    assert!(r.contains("ran 2 steps"), "{r}");
    std::thread::sleep(Duration::from_millis(200));
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("faults: none") && s.contains("state: Idle"), "{s}");
    ok(&dir, &["estop", "--clear", "--device", &d]);
    std::thread::sleep(Duration::from_millis(200));
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("faults: none"), "{s}");
}

/// A plan run a second time drove the reels from wherever they were.
#[test]
fn a_plan_does_not_start_from_where_the_robot_happens_to_be() {
    let dir = workdir("start");
    short_plan(&dir);
    let dev = Device::start(&[]);
    let d = dev.device();
    ok(&dir, &["run", "plan.json", "--device", &d, "--log", "first.mcap", "-q"]);
    let before = ok(&dir, &["status", "--device", &d]);
    let e = fails(&dir, &["run", "plan.json", "--device", &d, "--log", "second.mcap", "-q"]);
    assert!(
        e.contains("the main reel is at") && e.contains("the plan starts at 0.0 mm") && e.contains("--from-here"),
        "{e}"
    );
    // Nothing moved.
    let after = ok(&dir, &["status", "--device", &d]);
    let reels = |s: &str| s.lines().find(|l| l.starts_with("reels")).map(str::to_string);
    assert_eq!(reels(&before), reels(&after));
}

/// `vine estop` could not reach a device that `vine run` held.
#[test]
fn vine_estop_reaches_a_device_a_run_holds() {
    let dir = workdir("estop");
    ok(&dir, &["plan", "-q", "--target", "0mm,300mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
    let dev = Device::start(&[]);
    let d = dev.device();
    let mut run = Command::new(vine())
        .args(["run", "plan.json", "--device", &d, "--log", "run.mcap", "-q"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let out = ok(&dir, &["estop", "--device", &d]);
    assert!(out.contains("sent by the host holding"), "{out}");
    let start = Instant::now();
    while run.try_wait().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(10), "the run went on after the e-stop");
        std::thread::sleep(Duration::from_millis(20));
    }
    let o = run.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("emergency stop asked by `vine estop`"), "{e}");
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("state: EStopped"), "{s}");
}

/// Encoder counts start at 0 at every boot: nothing but small jogs moves
/// before the reels are homed.
#[test]
fn an_unhomed_device_refuses_a_plan_until_it_is_homed() {
    let dir = workdir("home");
    short_plan(&dir);
    let dev = Device::start(&["--unhomed"]);
    let d = dev.device();
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("NOT HOMED") && s.contains("main 0.00 (unhomed)"), "{s}");
    let e = fails(&dir, &["run", "plan.json", "--device", &d, "--log", "a.mcap", "-q"]);
    assert!(e.contains("have no position reference") && e.contains("vine home"), "{e}");
    let e = fails(&dir, &["jog", "main", "30mm", "--device", &d]);
    assert!(e.contains("Unhomed"), "{e}");
    ok(&dir, &["jog", "main", "-5mm", "--device", &d]);
    let e = fails(&dir, &["home", "all", "--here", "--device", &d]);
    assert!(e.contains("--yes"), "{e}");
    // The tendons seek their home switches (slack), the main and locking
    // reels their hard stops (wound in; the main reel's jog above pushed it
    // against its stop already, so its seek stalls there at once).
    for (reel, toward) in [("tendon-a", "positive"), ("tendon-b", "positive"), ("main", "negative")] {
        let h = ok(&dir, &["home", reel, "--seek", toward, "--device", &d]);
        assert!(h.contains(&format!("homed {reel} at its stop as 0 mm")), "{h}");
    }
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("NOT HOMED") && s.contains("locking-a 0.00 (unhomed)") && s.contains("main 0.00,"), "{s}");
    let h = ok(&dir, &["home", "locking-a", "--here", "--yes", "--device", &d]);
    assert!(h.contains("homed locking-a here as 0 mm"), "{h}");
    ok(&dir, &["home", "locking-b", "--seek", "negative", "--device", &d]);
    let s = ok(&dir, &["status", "--device", &d]);
    assert!(s.contains("every reel homed"), "{s}");
    ok(&dir, &["run", "plan.json", "--device", &d, "--log", "b.mcap", "-q"]);
}

/// Parameters set and saved survive the device's restart (its file); the
/// hard limits stay the ceiling.
#[test]
fn parameters_are_set_saved_and_loaded_at_the_next_start() {
    let dir = workdir("params");
    let file = dir.join("device.params");
    let file = file.to_str().unwrap();
    {
        let dev = Device::start(&["--params", file]);
        let d = dev.device();
        let show = ok(&dir, &["device", "config", "show", "--device", &d]);
        assert!(show.contains("main.kp") && show.contains("pressure_tracking_error"), "{show}");
        ok(&dir, &["device", "config", "set", "main.kp", "150", "--device", &d]);
        ok(&dir, &["device", "config", "set", "pressure_tracking_time", "3s", "--device", &d]);
        let e = fails(&dir, &["device", "config", "set", "limit.main_pressure_max", "999kPa", "--device", &d]);
        assert!(e.contains("BadParam"), "a hard limit loosened: {e}");
        let e = fails(&dir, &["device", "config", "set", "main.nothing", "1", "--device", &d]);
        assert!(e.contains("not one of this device's"), "{e}");
        ok(&dir, &["device", "config", "save", "--device", &d]);
    }
    let dev = Device::start(&["--params", file]);
    let show = ok(&dir, &["device", "config", "show", "--device", &dev.device(), "--json", "-"]);
    let v: serde_json::Value = serde_json::from_str(&show).unwrap();
    let get = |name: &str| v["params"].as_array().unwrap().iter().find(|p| p["name"] == name).unwrap()["value"].clone();
    assert_eq!(get("main.kp"), 150.0);
    assert_eq!(get("pressure_tracking_time"), 3.0);
}
