//! The device stack as a user runs it, over a real pseudo-terminal: `vine
//! sim-device --pty` in one process, `vine run ... --device serial:PATH` in
//! another (the README's two-terminal commands), and a host killed mid-run.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn vine() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_vine"))
}

/// A running `vine sim-device --pty`, stopped (SIGINT) when dropped.
struct SimDevice {
    child: Child,
    path: String,
}

impl SimDevice {
    fn start() -> Self {
        let mut child = Command::new(vine())
            .args(["sim-device", "--pty", "--speed", "1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let path = line.trim().to_string();
        assert!(path.starts_with("/dev/"), "sim-device printed {line:?}");
        SimDevice { child, path }
    }

    fn device(&self) -> String {
        format!("serial:{}", self.path)
    }
}

impl SimDevice {
    /// Stop it and read the simulated body's final tip (x mm, y mm, phi
    /// deg) from its last line.
    fn stop(mut self) -> (f64, f64, f64) {
        // SAFETY: kill with a valid pid and signal number has no memory
        // preconditions; the child is ours and not yet reaped (wait below).
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        let mut err = String::new();
        std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut err).unwrap();
        let _ = self.child.wait();
        let num = |key: &str| -> f64 {
            err.rsplit(key)
                .next()
                .and_then(|r| r.split_whitespace().next())
                .and_then(|v| v.parse().ok())
                .unwrap_or(f64::NAN)
        };
        (num("x = "), num("y = "), num("phi = "))
    }
}

impl Drop for SimDevice {
    fn drop(&mut self) {
        // SAFETY: kill with a valid pid and signal number has no memory
        // preconditions; the child is ours and not yet reaped.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGINT) };
        let _ = self.child.wait();
    }
}

fn run(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(vine()).args(args).current_dir(dir).output().unwrap()
}

fn workdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-device-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_plan_runs_over_a_pseudo_terminal_and_its_log_reads_back() {
    let dir = workdir("run");
    // A short plan: grow 60 mm straight up (about 5 s in real time).
    let p = run(&dir, &["plan", "-q", "--target", "0mm,60mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let dev = SimDevice::start();
    let o = run(&dir, &["run", "plan.json", "--device", &dev.device(), "--log", "run.mcap"]);
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "vine run failed: {err}");
    assert!(err.contains("step 2/2") && err.contains("reached in"), "no progress shown: {err}");
    assert!(out.contains("ran 2 steps"), "{out}");
    // The final tip, as the telemetry implies it, within 2 mm of the plan's
    // (0, 60 mm).
    let y: f64 = out.split("y = ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!((y - 60.0).abs() < 2.0, "{out}");
    // The simulated body itself: within 2 mm of the plan's tip.
    let (sx, sy, _) = dev.stop();
    assert!(sx.abs() < 2.0 && (sy - 60.0).abs() < 2.0, "simulated tip {sx} mm, {sy} mm");
    let info = run(&dir, &["log", "info", "run.mcap"]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success() && text.contains("complete"), "{text}");
    for topic in ["/vine/telemetry", "/vine/command", "/vine/shape/measured", "/vine/shape/predicted"] {
        assert!(text.contains(topic), "{topic} missing: {text}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_host_killed_mid_run_leaves_the_device_holding_and_a_readable_log() {
    let dir = workdir("kill");
    // A plan of about 25 s; the host is killed after 3 s of it.
    let p = run(&dir, &["plan", "-q", "--target", "0mm,300mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let dev = SimDevice::start();
    let mut host = Command::new(vine())
        .args(["run", "plan.json", "--device", &dev.device(), "--log", "killed.mcap", "-q"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    host.kill().unwrap(); // SIGKILL: no chance to clean up
    host.wait().unwrap();
    let killed = Instant::now();
    // The watchdog's 100 ms, and some.
    std::thread::sleep(Duration::from_millis(300));
    // The log was never finished, so it is still under its temporary name
    // (no file under the log's own name), and reads up to the last second
    // before the kill.
    assert!(!dir.join("killed.mcap").exists(), "a killed run's log under its final name");
    let info = run(&dir, &["log", "info", "killed.mcap.partial"]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
    assert!(text.contains("cut short"), "{text}");
    let telemetry: u64 = text
        .lines()
        .find(|l| l.contains("/vine/telemetry"))
        .and_then(|l| l.split(": ").nth(1))
        .and_then(|l| l.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    // 100 Hz telemetry: at least 1.5 s of the 3 s run is in the log.
    assert!(telemetry >= 150, "{text}");
    // The device latched its watchdog: a new host finds it holding.
    let elapsed = killed.elapsed();
    let s = run(&dir, &["status", "--device", &dev.device()]);
    let status = String::from_utf8_lossy(&s.stdout);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    assert!(status.contains("state: Fault") && status.contains("watchdog"), "{status} ({elapsed:?} after the kill)");
    // Cleared, it is idle again.
    let c = run(&dir, &["estop", "--clear", "--device", &dev.device()]);
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_stops_the_robot_before_vine_run_exits() {
    let dir = workdir("interrupt");
    let p = run(&dir, &["plan", "-q", "--target", "0mm,300mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let dev = SimDevice::start();
    let host = Command::new(vine())
        .args(["run", "plan.json", "--device", &dev.device(), "--log", "stopped.mcap", "-q"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: kill with a valid pid and signal number has no memory
    // preconditions; the child is ours and not yet reaped.
    unsafe { libc::kill(host.id() as libc::pid_t, libc::SIGINT) };
    let o = host.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "vine run ignored Ctrl-C");
    assert!(err.contains("stopped by the user"), "{err}");
    // The log was closed properly, and its last commands are the stop and
    // then the session's end (a goodbye, so the device is not left to latch
    // its watchdog).
    let info = run(&dir, &["log", "info", "stopped.mcap"]);
    assert!(String::from_utf8_lossy(&info.stdout).contains("complete"));
    let e = run(&dir, &["log", "export", "stopped.mcap", "--csv", "csv"]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let commands = std::fs::read_to_string(dir.join("csv/commands.csv")).unwrap();
    let sent: Vec<&str> = commands.lines().filter(|l| !l.contains("Heartbeat")).collect();
    let tail = &sent[sent.len().saturating_sub(2)..];
    assert!(tail.len() == 2 && tail[0].contains("Stop") && tail[1].contains("Goodbye"), "the last commands: {tail:?}");
    // The device holds, unlatched: a new host finds no fault.
    std::thread::sleep(Duration::from_millis(300));
    let s = run(&dir, &["status", "--device", &dev.device()]);
    let status = String::from_utf8_lossy(&s.stdout);
    assert!(status.contains("faults: none"), "{status}");
    drop(dev);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_locking_plan_in_the_overhead_scene_runs_over_a_pseudo_terminal() {
    let dir = workdir("overhead");
    let p = run(
        &dir,
        &[
            "plan",
            "-q",
            "--scene",
            "overhead",
            "--target",
            "151mm,272mm,45deg",
            "--max-locks",
            "1",
            "--json",
            "plan.json",
        ],
    );
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    // Real time, as the firmware is built for: faster than real time, the
    // device's 100 ms watchdog shrinks in wall time (33 ms at 3x) below the
    // host's 40 ms resend of a waiting command, and a loaded machine
    // latched a watchdog fault mid-plan. The plan's 36 s of device time
    // take 36 s.
    let dev = SimDevice::start();
    let o = run(&dir, &["run", "plan.json", "--device", &dev.device(), "--log", "run.mcap", "-q"]);
    assert!(o.status.success(), "vine run failed: {}", String::from_utf8_lossy(&o.stderr));
    let (x, y, phi) = dev.stop();
    // The simulated body itself (not the host's estimate) ends within 5 mm
    // and 1 deg of the plan's tip (151 mm, 272 mm, 45 deg).
    let err = ((x - 151.0).powi(2) + (y - 272.0).powi(2)).sqrt();
    assert!(err < 5.0 && (phi - 45.0).abs() < 1.0, "simulated tip {x} mm, {y} mm, {phi} deg");
    let _ = std::fs::remove_dir_all(&dir);
}
