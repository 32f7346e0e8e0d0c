//! The telemetry log's hardening, through the `vine` binary: `vine run
//! --log` never replaces a file, `vine log info|export|replay` refuse what
//! is not a regular MCAP file with one line, replay ends however long the
//! log's gaps, export never overwrites a file or writes through a link,
//! and no number vine writes is non-finite or hundreds of digits long.
//!
//! Crafted logs are made here byte by byte (the MCAP records by hand, not
//! by the writer under test), so a test also holds when the writer is
//! wrong.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn vine() -> &'static str {
    env!("CARGO_BIN_EXE_vine")
}

/// A directory of this test's own files.
fn workdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-hardening-log-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run vine in `dir`; a run still going after `limit` is killed and the
/// test fails (a guard against hangs, not a speed test).
fn vine_within(dir: &Path, args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(vine())
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vine runs");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("{args:?} still running after {limit:?}; stderr: {}", String::from_utf8_lossy(&o.stderr));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn run(dir: &Path, args: &[&str]) -> Output {
    vine_within(dir, args, Duration::from_secs(60))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A clean refusal: exit 1 or 2, one line on stderr holding `want`, no
/// panic, no raw control character, no cause said twice.
fn refused(args: &[&str], o: &Output, want: &str) -> String {
    let e = stderr(o);
    assert!(matches!(o.status.code(), Some(1 | 2)), "{args:?}: exit {:?}, stderr: {e}", o.status.code());
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line: {e}");
    assert!(e.contains(want), "{args:?}: wanted {want:?} in: {e}");
    assert!(!e.contains("panicked"), "{args:?}: {e}");
    assert!(!e.trim_end().chars().any(|c| c.is_control()), "{args:?}: a control character in: {e:?}");
    assert_said_once(&e);
    e
}

/// No piece of a message of three words or more appears twice (as in
/// "X: Is a directory (os error 21): Is a directory (os error 21)").
fn assert_said_once(e: &str) {
    let parts: Vec<&str> = e.trim_end().split(": ").collect();
    for (i, a) in parts.iter().enumerate() {
        for b in &parts[i + 1..] {
            assert!(a.split_whitespace().count() < 3 || a != b, "said twice: {e}");
        }
    }
}

/// A plan and a simulated run's log in `dir` (`plan.json`, `run.mcap`).
fn real_log(dir: &Path) {
    let p = run(dir, &["plan", "-q", "--target", "0mm,60mm,0deg", "--max-locks", "0", "--json", "plan.json"]);
    assert!(p.status.success(), "{}", stderr(&p));
    let r = run(dir, &["run", "plan.json", "--device", "sim", "--log", "run.mcap", "-q"]);
    assert!(r.status.success(), "{}", stderr(&r));
}

// ---------------------------------------------------------------------------
// MCAP by hand (https://mcap.dev/spec): records are an opcode, a u64 length
// and the content; strings a u32 length and UTF-8; all little-endian.

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend((body.len() as u64).to_le_bytes());
    out.extend(body);
}

fn string(b: &mut Vec<u8>, s: &str) {
    b.extend((s.len() as u32).to_le_bytes());
    b.extend(s.as_bytes());
}

/// A complete, unchunked MCAP file of JSON messages: (topic, log time ns,
/// JSON text), channels made in order of first use.
fn crafted(messages: &[(&str, u64, &str)]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    let mut h = Vec::new();
    string(&mut h, "");
    string(&mut h, "hand-made");
    record(&mut out, 0x01, &h);
    let mut s = Vec::new();
    s.extend(1u16.to_le_bytes());
    string(&mut s, "any");
    string(&mut s, "jsonschema");
    s.extend(2u32.to_le_bytes());
    s.extend(b"{}");
    record(&mut out, 0x03, &s);
    let mut topics: Vec<&str> = Vec::new();
    for (seq, (topic, time, json)) in messages.iter().enumerate() {
        let id = match topics.iter().position(|t| t == topic) {
            Some(i) => i as u16 + 1,
            None => {
                topics.push(topic);
                let id = topics.len() as u16;
                let mut c = Vec::new();
                c.extend(id.to_le_bytes());
                c.extend(1u16.to_le_bytes());
                string(&mut c, topic);
                string(&mut c, "json");
                c.extend(0u32.to_le_bytes());
                record(&mut out, 0x04, &c);
                id
            }
        };
        let mut m = Vec::new();
        m.extend(id.to_le_bytes());
        m.extend((seq as u32).to_le_bytes());
        m.extend(time.to_le_bytes());
        m.extend(time.to_le_bytes());
        m.extend(json.as_bytes());
        record(&mut out, 0x05, &m);
    }
    record(&mut out, 0x0F, &0u32.to_le_bytes());
    let mut f = Vec::new();
    f.extend(0u64.to_le_bytes());
    f.extend(0u64.to_le_bytes());
    f.extend(0u32.to_le_bytes());
    record(&mut out, 0x02, &f);
    out.extend(MAGIC);
    out
}

fn telemetry_json(seq: u32, reels: &str, main_kpa: &str) -> String {
    format!(
        r#"{{"seq":{seq},"device_time_s":0.01,"state":"Holding","faults":0,"last_applied":1,"reel_position_mm":{reels},"reel_rate_mm_s":[0,0,0,0,0],"main_pressure_kpa":{main_kpa},"locking_pressure_kpa":0}}"#
    )
}

const T0: u64 = 1_700_000_000_000_000_000;

// ---------------------------------------------------------------------------
// 1. The writer never replaces or truncates a file.

#[test]
fn run_log_never_replaces_an_existing_file() {
    let dir = workdir("exists");
    real_log(&dir);
    let plan = std::fs::read(dir.join("plan.json")).unwrap();
    let log = std::fs::read(dir.join("run.mcap")).unwrap();
    // The plan named as the log, and an existing log: refused, both intact
    // (the existing log with the way to replace it).
    for target in ["plan.json", "run.mcap"] {
        let args = ["run", "plan.json", "--device", "sim", "--log", target, "-q"];
        let o = run(&dir, &args);
        let e = refused(&args, &o, target);
        assert!(target == "plan.json" || e.contains("--force"), "the refusal says how to replace it: {e}");
    }
    assert_eq!(std::fs::read(dir.join("plan.json")).unwrap(), plan, "the plan was overwritten");
    assert_eq!(std::fs::read(dir.join("run.mcap")).unwrap(), log, "the log was overwritten");
    // Nothing left beside them (no temporary log).
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["plan.json", "run.mcap"]);
    // A finished run's log is under its name, and no temporary file is left.
    let o = run(&dir, &["run", "plan.json", "--device", "sim", "--log", "second.mcap", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("second.mcap").is_file());
    assert!(!dir.join("second.mcap.partial").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// 2. Replay ends, whatever the gaps.

#[test]
fn replay_of_a_log_with_huge_gaps_ends_and_says_what_it_skipped() {
    let dir = workdir("gap");
    let beat = r#"{"seq":1,"msg":"Heartbeat"}"#;
    let t = telemetry_json(2, "[0,0,0,0,0]", "0");
    for (name, gap) in [("forever.mcap", u64::MAX - T0), ("day.mcap", 86_400_000_000_000u64)] {
        let later = T0 + gap;
        std::fs::write(
            dir.join(name),
            crafted(&[
                ("/vine/command", T0, beat),
                ("/vine/telemetry", T0 + 1_000_000, &t),
                ("/vine/command", later, beat),
            ]),
        )
        .unwrap();
        let o = vine_within(&dir, &["log", "replay", name], Duration::from_secs(30));
        let out = stdout(&o);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        assert!(out.contains("replayed 2 commands"), "{name}: {out}");
        assert!(out.contains("1 gap"), "{name}: the shortened gap is not reported: {out}");
    }
    // Info states the span in a short number however long it is.
    let o = run(&dir, &["log", "info", "forever.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).lines().all(|l| l.len() < 120), "{}", stdout(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// 3. Export never overwrites without --force, never writes through a link.

#[test]
fn export_refuses_to_overwrite_and_never_writes_through_a_link() {
    let dir = workdir("export");
    real_log(&dir);
    std::fs::create_dir_all(dir.join("csv")).unwrap();
    std::fs::write(dir.join("csv/events.csv"), "mine\n").unwrap();
    let args = ["log", "export", "run.mcap", "--csv", "csv"];
    let o = run(&dir, &args);
    let e = refused(&args, &o, "events.csv");
    assert!(e.contains("--force"), "{e}");
    assert_eq!(std::fs::read_to_string(dir.join("csv/events.csv")).unwrap(), "mine\n");
    // Nothing else was written either.
    assert!(!dir.join("csv/telemetry.csv").exists() && !dir.join("csv/commands.csv").exists());
    // --force replaces the regular file.
    let o = run(&dir, &["log", "export", "run.mcap", "--csv", "csv", "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(dir.join("csv/events.csv")).unwrap().starts_with("time_s,text\n"));
    // A link in the folder to a file outside it: refused, even with --force,
    // and the file outside is untouched.
    #[cfg(unix)]
    {
        std::fs::write(dir.join("outside.txt"), "precious\n").unwrap();
        std::fs::create_dir_all(dir.join("linked")).unwrap();
        std::os::unix::fs::symlink(dir.join("outside.txt"), dir.join("linked/telemetry.csv")).unwrap();
        for force in [false, true] {
            let mut args = vec!["log", "export", "run.mcap", "--csv", "linked"];
            if force {
                args.push("--force");
            }
            let o = run(&dir, &args);
            refused(&args, &o, "telemetry.csv");
            assert_eq!(std::fs::read_to_string(dir.join("outside.txt")).unwrap(), "precious\n");
            assert!(std::fs::symlink_metadata(dir.join("linked/telemetry.csv")).unwrap().file_type().is_symlink());
        }
    }
    // No temporary file is left in the folder.
    let names: Vec<String> = std::fs::read_dir(dir.join("csv"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".csv"))
        .collect();
    assert!(names.is_empty(), "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// 4. What is not MCAP is refused.

#[test]
fn a_file_that_is_not_mcap_is_refused_by_every_log_command() {
    let dir = workdir("notmcap");
    real_log(&dir);
    std::fs::write(dir.join("empty.mcap"), b"").unwrap();
    let mut noise = Vec::new();
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    for _ in 0..4096 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        noise.push(x as u8);
    }
    std::fs::write(dir.join("noise.mcap"), &noise).unwrap();
    // The magic and then no header record.
    let mut headless = MAGIC.to_vec();
    headless.extend(&noise[..64]);
    std::fs::write(dir.join("headless.mcap"), &headless).unwrap();
    for (name, what) in
        [("empty.mcap", "empty"), ("noise.mcap", "MCAP"), ("plan.json", "MCAP"), ("headless.mcap", "header")]
    {
        for cmd in [vec!["log", "info", name], vec!["log", "export", name, "--csv", "out"], vec!["log", "replay", name]]
        {
            let o = run(&dir, &cmd);
            let e = refused(&cmd, &o, name);
            assert!(e.contains("not an MCAP log") && e.contains(what), "{cmd:?}: {e}");
        }
    }
    assert!(!dir.join("out").exists(), "export made its folder for a file it refused");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// 5. Regular files only.

#[cfg(unix)]
#[test]
fn a_fifo_a_device_and_a_directory_are_refused_at_once() {
    let dir = workdir("fifo");
    let made = Command::new("mkfifo").arg(dir.join("pipe.mcap")).status();
    let fifo = made.is_ok_and(|s| s.success());
    let mut cases = vec![("/dev/zero".to_string(), "not a regular file"), (".".to_string(), "is a directory")];
    if fifo {
        cases.push(("pipe.mcap".to_string(), "not a regular file"));
    }
    for (path, want) in &cases {
        for cmd in [vec!["log", "info", path], vec!["log", "export", path, "--csv", "out"], vec!["log", "replay", path]]
        {
            let o = vine_within(&dir, &cmd, Duration::from_secs(10));
            refused(&cmd, &o, want);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// 6. Every number written is finite and short.

#[test]
fn bad_numbers_in_a_crafted_log_are_counted_not_written() {
    let dir = workdir("numbers");
    let beat = r#"{"seq":1,"msg":"Heartbeat"}"#;
    let good = telemetry_json(2, "[0,0,0,0,0]", "0");
    let nulls = telemetry_json(3, r#"[null,"x",0,0,0]"#, "0");
    let huge = telemetry_json(4, "[1e300,0,0,0,1e-300]", "1e300");
    let text = r#"{"text":"done"}"#;
    let log = crafted(&[
        ("/vine/command", T0, beat),
        ("/vine/telemetry", T0 + 10_000_000, &good),
        ("/vine/telemetry", T0 + 20_000_000, &nulls),
        ("/vine/telemetry", T0 + 30_000_000, &huge),
        ("/vine/event", T0 + 40_000_000, text),
    ]);
    std::fs::write(dir.join("bad.mcap"), log).unwrap();
    let o = run(&dir, &["log", "export", "bad.mcap", "--csv", "csv"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(e.lines().count(), 1, "one warning line: {e}");
    assert!(e.contains("1 telemetry record"), "the bad record is counted: {e}");
    let csv = std::fs::read_to_string(dir.join("csv/telemetry.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "the header, the good and the huge record: {csv}");
    for bad in ["NaN", "inf", "null"] {
        assert!(!csv.contains(bad), "{bad} in the CSV: {csv}");
    }
    assert!(longest_digit_run(&csv) <= 20, "{csv}");
    // Replay compares the huge record and says so in a short number.
    let o = run(&dir, &["log", "replay", "bad.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(longest_digit_run(&out) <= 20 && !out.contains("NaN") && !out.contains("inf"), "{out}");
    assert!(out.contains("1e300"), "{out}");
    assert!(stderr(&o).contains("1 telemetry record"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

fn longest_digit_run(s: &str) -> usize {
    s.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0)
}

// ---------------------------------------------------------------------------
// 7. Errors: one line, said once, user text escaped and bounded.

#[test]
fn errors_name_the_file_escaped_and_say_their_cause_once() {
    let dir = workdir("errors");
    let weird = format!("a\u{1b}[31mb{}.mcap", "x".repeat(300));
    for cmd in [vec!["log", "info", weird.as_str()], vec!["log", "replay", weird.as_str()]] {
        let o = run(&dir, &cmd);
        let e = refused(&cmd, &o, "a\\u{1b}[31mb");
        assert!(e.len() < 300, "the name is not cut short: {e}");
    }
    // A cut-short log that is not vine's own: its error is one line too.
    let mut cut = crafted(&[("/vine/command", T0, r#"{"seq":1,"msg":"Heartbeat"}"#)]);
    cut.truncate(cut.len() - 30);
    std::fs::write(dir.join("cut.mcap"), &cut).unwrap();
    let o = run(&dir, &["log", "info", "cut.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("cut short") && stdout(&o).contains("/vine/command: 1 message"), "{}", stdout(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
