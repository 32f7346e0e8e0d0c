//! The RP2040 board firmware (boards/rp2040-pico, its release ELF) on an
//! emulated chip (rp2040js, through boards/rp2040-pico/emulator/bridge.mjs),
//! driven by the ordinary host commands over its emulated USB serial port on
//! a pseudo-terminal: `vine status`, `vine jog`, and a host session.
//!
//! Needs node, python3, the emulator's npm package (`npm ci` in
//! boards/rp2040-pico/emulator) and the thumbv6m-none-eabi target (the test
//! builds the board's release ELF, a no-op when it is fresh). Where one is
//! missing the test says which and passes without running, unless
//! `VINE_REQUIRE_EMULATOR=1` (as CI sets it), where it fails.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use vine_host::link::{Link, SerialLink};
use vine_host::session::Session;
use vine_protocol::{Actuator, DeviceMsg, DeviceState, FrameDecoder, HostMsg, Jog, MAX_DEVICE_FRAME};

fn board_dir() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).ancestors().nth(2).expect("crates/vine is two below the root");
    root.join("boards/rp2040-pico")
}

/// Say why the test does not run, where it is seen (not captured), or fail
/// where CI requires it to run.
fn skip(why: &str) {
    if std::env::var_os("VINE_REQUIRE_EMULATOR").is_some_and(|v| v == "1") {
        panic!("the emulator test cannot run: {why} (VINE_REQUIRE_EMULATOR=1)");
    }
    let _ = writeln!(
        std::io::stderr(),
        "emulator test SKIPPED: {why}; .ci/run installs what it needs (node, python3, `npm ci` in \
         boards/rp2040-pico/emulator, `rustup target add thumbv6m-none-eabi`)"
    );
}

/// Whether `program args` runs and exits 0.
fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program).args(args).stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// The board's release ELF, built now (a no-op when fresh), or why not.
fn firmware() -> Result<PathBuf, String> {
    if !runs("node", &["-e", "process.exit(Number(process.versions.node.split('.')[0]) >= 18 ? 0 : 1)"]) {
        return Err("no node 18 or later on PATH".into());
    }
    if !runs("python3", &["-c", "import os, select, tty"]) {
        return Err("no python3 on PATH (the emulator's pseudo-terminal helper)".into());
    }
    let board = board_dir();
    let pkg = board.join("emulator/node_modules/rp2040js/package.json");
    let version = std::fs::read_to_string(&pkg).unwrap_or_default();
    if !version.contains("\"version\": \"1.4.1\"") {
        return Err(format!("the npm package rp2040js 1.4.1 is not installed at {}", pkg.display()));
    }
    let sysroot = Command::new("rustc").args(["--print", "sysroot"]).output().map_err(|e| format!("rustc: {e}"))?;
    let sysroot = PathBuf::from(String::from_utf8_lossy(&sysroot.stdout).trim());
    if !sysroot.join("lib/rustlib/thumbv6m-none-eabi").is_dir() {
        return Err("the thumbv6m-none-eabi target is not installed".into());
    }
    // The board's own workspace and target directory, whatever the
    // workspace test run set.
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--quiet"])
        .current_dir(&board)
        .env("CARGO_TARGET_DIR", board.join("target"))
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .output()
        .map_err(|e| format!("cargo: {e}"))?;
    assert!(out.status.success(), "the board firmware does not build: {}", String::from_utf8_lossy(&out.stderr));
    let elf = board.join("target/thumbv6m-none-eabi/release/vine-board-rp2040-pico");
    assert!(elf.is_file(), "no ELF at {} after the build", elf.display());
    Ok(elf)
}

/// One emulated board at a time: the emulator takes a core, and two at once
/// on a 2-core machine run each at a smaller fraction of real time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The emulated board on its pseudo-terminal, stopped when dropped.
struct Board {
    child: Child,
    path: String,
    /// The bridge's stderr, read by a thread.
    log: mpsc::Receiver<String>,
}

impl Board {
    fn start(elf: &Path) -> Board {
        let mut child = Command::new("node")
            .arg(board_dir().join("emulator/bridge.mjs"))
            .arg(elf)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("node runs the bridge");
        let (tx, log) = mpsc::channel();
        let mut stderr = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            let _ = tx.send(s);
        });
        let (ptx, prx) = mpsc::channel();
        let stdout = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = ptx.send(line);
        });
        // Boot and USB enumeration take about 20 ms of device time; the
        // bound only guards against a hang.
        let line = prx.recv_timeout(Duration::from_secs(60)).unwrap_or_default();
        let mut board = Board { child, path: line.trim().to_string(), log };
        if !board.path.starts_with("/dev/") {
            let log = board.stop();
            panic!("the bridge printed {line:?} instead of a terminal: {log}");
        }
        board
    }

    fn device(&self) -> String {
        format!("serial:{}", self.path)
    }

    /// Stop the bridge (SIGTERM: a process started in the background may
    /// have SIGINT ignored) and return what it wrote on stderr.
    fn stop(&mut self) -> String {
        // SAFETY: kill with a valid pid and signal number has no memory
        // preconditions; the child is ours and not yet reaped.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let _ = self.child.wait();
        self.log.recv_timeout(Duration::from_secs(10)).unwrap_or_default()
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `vine ARGS`, killed if it has not ended within a minute (a guard
/// against a hang, not a speed limit).
fn vine(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_vine"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vine runs");
    let pid = child.id();
    let (done, wait) = mpsc::channel::<()>();
    let guard = std::thread::spawn(move || {
        if wait.recv_timeout(Duration::from_secs(60)).is_err() {
            // SAFETY: as in Board::stop; the child is reaped by the caller.
            unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        }
    });
    let mut out = String::new();
    let mut err = String::new();
    child.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    let _ = done.send(());
    guard.join().unwrap();
    Output { status, stdout: out.into_bytes(), stderr: err.into_bytes() }
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// The reels as the telemetry names them (vine_protocol::Layout).
const REEL_NAMES: [&str; 5] = ["tendon-a", "tendon-b", "main", "locking-a", "locking-b"];

/// The reel positions (mm) after `reels (mm): ` in a line of `out`
/// (`name value`, `(unhomed)` after an unhomed one), checking the names.
fn reels(out: &str) -> Vec<f64> {
    let line = out.lines().find(|l| l.contains("reels (mm): ")).unwrap_or_else(|| panic!("no reels in {out:?}"));
    let list = line.split("reels (mm): ").nth(1).unwrap().split(';').next().unwrap();
    let items: Vec<&str> = list.split(", ").collect();
    assert_eq!(items.len(), REEL_NAMES.len(), "{line}");
    items
        .iter()
        .zip(REEL_NAMES)
        .map(|(item, name)| {
            let mut words = item.split(' ');
            assert_eq!(words.next(), Some(name), "{line}");
            words.next().and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("reel {item:?} in {line:?}"))
        })
        .collect()
}

/// The numbers of `vine status`'s control step line: longest and mean step
/// (us), late steps, bad and dropped frames.
fn control_step(out: &str) -> [u64; 5] {
    let line = out.lines().find(|l| l.starts_with("control step: ")).unwrap_or_else(|| panic!("{out}"));
    let shape = "control step: N us longest, N us mean (last telemetry period); N late steps; N bad and N dropped \
                 frames since the device started";
    let mut numbers = Vec::new();
    let words: Vec<String> = line
        .split(' ')
        .map(|w| {
            if let Ok(n) = w.parse::<u64>() {
                numbers.push(n);
                "N".to_string()
            } else {
                w.to_string()
            }
        })
        .collect();
    assert_eq!(words.join(" "), shape, "{line}");
    numbers.try_into().unwrap()
}

/// The bridge's JSON summary, from its stderr.
fn summary(log: &str) -> serde_json::Value {
    let line = log.lines().find_map(|l| l.strip_prefix("vine-emulator: summary ")).unwrap_or_else(|| {
        panic!("no summary from the bridge: {log}");
    });
    serde_json::from_str(line).unwrap()
}

/// What the limits line of `vine status` says for the board's compiled-in
/// hard limits (boards/rp2040-pico/src/calib.rs, HARD_LIMITS).
const BOARD_LIMITS: &str = "limits in force: 2 tendons, 2 locking bodies; main pressure <= 61.5 kPa, locking <= 34.5 kPa, \
    growth threshold 34.5 kPa; main reel 0..1200 mm at <= 104.0 mm/s, tendons >= -300.0 mm at <= 40.0 mm/s, side arcs >= \
    0.5 x length";

#[test]
fn vine_status_and_jog_drive_the_board_firmware_on_an_emulated_rp2040() {
    let elf = match firmware() {
        Ok(elf) => elf,
        Err(why) => return skip(&why),
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut board = Board::start(&elf);
    let dev = board.device();

    let o = vine(&["status", "--device", &dev]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "vine status failed: {err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 5, "{out}");
    assert_eq!(lines[0], concat!("firmware: vine-pico ", "0.1.0"), "{out}");
    assert_eq!(lines[1], BOARD_LIMITS, "{out}");
    // A board starts unhomed: its encoders count from power-up.
    assert!(lines[2].starts_with("state: Idle; faults: none; NOT HOMED: "), "{out}");
    assert_eq!(reels(&out), [0.0; 5], "{out}");
    assert_eq!(lines[3].matches(" (unhomed)").count(), 5, "{out}");
    assert!(lines[3].ends_with("; main pressure 0.0 kPa, locking 0.0 kPa"), "{out}");
    // The board times its steps and counts its link's troubles (none here).
    let [longest, mean, _late, bad, dropped] = control_step(&out);
    assert!(longest >= mean && mean > 0, "{out}");
    assert_eq!((bad, dropped), (0, 0), "{out}");

    let o = vine(&["jog", "main", "5mm", "--device", &dev]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "vine jog failed: {err}");
    // The main reel moved, the others did not. The host waits until the
    // device holds the target (up to the jog at its rate and a second of
    // its own time; the emulated chip runs at a fraction of real time, see
    // boards/rp2040-pico/emulator), then ends the session, which stops
    // the reel where it is. (The core calls a reel held when its set point
    // is within 1 mm of the target and the reel within 1 mm of the set
    // point, so a reel that lags its set point is "held" up to 2 mm short:
    // here the main reel was reported held at 3.7 mm of 5 mm.)
    assert!(out.starts_with("jogged main by 5mm"), "{out}");
    let r = reels(&out);
    assert_eq!((r[0], r[1], r[3], r[4]), (0.0, 0.0, 0.0, 0.0), "{out}");
    assert!(r[2] > 0.5 && r[2] <= 5.5, "main reel at {} mm after the jog: {out}", r[2]);
    let jogged = r[2];

    // Past the device's 100 ms watchdog: the goodbye left it idle, no
    // fault latched, the reel where the jog left it.
    std::thread::sleep(Duration::from_millis(500));
    let o = vine(&["status", "--device", &dev]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "vine status failed: {err}");
    assert!(out.contains("\nstate: Idle; faults: none; "), "{out}");
    let r = reels(&out);
    assert!((r[2] - jogged).abs() <= 1.0, "main reel at {} mm, the jog left it at {jogged} mm: {out}", r[2]);
    assert_eq!((r[0], r[1], r[3], r[4]), (0.0, 0.0, 0.0, 0.0), "{out}");
    let [longest, mean, _late, bad, dropped] = control_step(&out);
    assert!(longest >= mean && mean > 0, "{out}");
    assert_eq!((bad, dropped), (0, 0), "{out}");

    let log = board.stop();
    let s = summary(&log);
    // The PWM slices as src/calib.rs sets them up: the five motors at
    // 20 kHz (top 6249), the regulators' set points at 30.5 kHz (4096
    // steps).
    let pwm = s["pwm"].as_array().unwrap();
    let slices: Vec<(u64, u64)> =
        pwm.iter().map(|p| (p["slice"].as_u64().unwrap(), p["top"].as_u64().unwrap())).collect();
    assert_eq!(slices, [(0, 6249), (1, 6249), (2, 4095), (5, 6249), (6, 6249), (7, 6249)], "{log}");
    for p in pwm {
        let hz = p["hz"].as_f64().unwrap();
        let want = if p["top"] == 4095 { 125e6 / 4096.0 } else { 20e3 };
        assert!((hz - want).abs() < 1.0, "slice {p}: {hz} Hz, expected {want} Hz");
    }
    let _ =
        writeln!(std::io::stderr(), "emulator: {}", log.lines().find(|l| l.contains(" of wall time")).unwrap_or(""));
}

#[test]
fn a_host_session_moves_a_reel_both_ways_and_sets_a_pressure_on_the_emulated_board() {
    let elf = match firmware() {
        Ok(elf) => elf,
        Err(why) => return skip(&why),
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut board = Board::start(&elf);
    let link = SerialLink::open(&board.path, 115_200).unwrap();
    let mut s = Session::new(link, None);
    let hello = s.hello().unwrap();
    assert_eq!(String::from_utf8_lossy(&hello.firmware), "vine-pico 0.1.0");
    s.configure(hello.limits).unwrap();
    // The main reel pays out 15 mm (an unhomed reel jogs at most 20 mm),
    // tendon A 3 mm the other way (its count falls: the PIO decodes the
    // edges the other way; the side-arc limit allows -3.75 mm at 15 mm of
    // payout), the main pressure rises to 10 kPa (the regulator's PWM, the
    // rig's regulator and transducer, the ADC).
    s.command(HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.015 })).unwrap();
    s.command(HostMsg::Jog(Jog { actuator: Actuator::Tendon(0), delta: -0.003 })).unwrap();
    s.command(HostMsg::Jog(Jog { actuator: Actuator::MainPressure, delta: 10_000.0 })).unwrap();
    // Until the device holds (both set points reached), for at most 10 s of
    // the host's time.
    let mut waited = Duration::ZERO;
    while s.telemetry().is_none_or(|t| t.state != DeviceState::Holding) && waited < Duration::from_secs(10) {
        s.poll(Duration::from_millis(50)).unwrap();
        waited += Duration::from_millis(50);
    }
    s.check_healthy().unwrap();
    let t = s.telemetry().unwrap().clone();
    assert_eq!(t.state, DeviceState::Holding, "{t:?}");
    // Within the core's tolerances (1 mm, 500 Pa).
    assert!((t.reels[0].position_m + 0.003).abs() <= 1e-3, "{t:?}");
    assert!((t.reels[2].position_m - 0.015).abs() <= 1e-3, "{t:?}");
    assert!([1, 3, 4].iter().all(|&i| t.reels[i].position_m == 0.0), "{t:?}");
    assert!((t.main_pressure_pa - 10_000.0).abs() <= 500.0, "{t:?}");
    assert!(t.locking_pressure_pa.abs() <= 500.0, "{t:?}");
    // The step times the board noted, and no frame lost either way.
    assert!(t.stats.step_max_us >= t.stats.step_mean_us && t.stats.step_mean_us > 0, "{:?}", t.stats);
    assert_eq!((t.stats.bad_frames, t.stats.dropped_frames), (0, 0), "{:?}", t.stats);
    s.goodbye().unwrap();
    drop(s);
    let log = board.stop();
    let _ =
        writeln!(std::io::stderr(), "emulator: {}", log.lines().find(|l| l.contains(" of wall time")).unwrap_or(""));
}

#[test]
fn every_frame_the_board_sends_arrives_whole() {
    // The board queues each encoded frame on its 2 KiB transmit pipe; a
    // frame that straddled the pipe's end lost its tail (the pipe takes
    // only the bytes up to its end in one write), so about every 2 KiB of
    // output a frame and the one after it failed their CRC at the host.
    let elf = match firmware() {
        Ok(elf) => elf,
        Err(why) => return skip(&why),
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut board = Board::start(&elf);
    let mut link = SerialLink::open(&board.path, 115_200).unwrap();
    let mut decoder = FrameDecoder::<MAX_DEVICE_FRAME>::new();
    let (mut telemetry, mut bytes, mut errors) = (0u32, 0usize, Vec::new());
    let mut buf = [0u8; 4096];
    // 200 telemetry frames (2 s of device time, about 13 KiB: six times
    // round the pipe); the bound guards against a hang.
    while telemetry < 200 && link.now() < Duration::from_secs(60) {
        let n = link.recv(&mut buf, Duration::from_millis(50)).unwrap();
        bytes += n;
        for f in decoder.push::<DeviceMsg>(&buf[..n]) {
            match f {
                Ok(f) => telemetry += u32::from(matches!(f.msg, DeviceMsg::Telemetry(_))),
                Err(e) => errors.push(e),
            }
        }
    }
    drop(link);
    let log = board.stop();
    assert_eq!(telemetry, 200, "{log}");
    assert!(errors.is_empty(), "{} frames did not decode in {bytes} bytes: {errors:?}", errors.len());
}
