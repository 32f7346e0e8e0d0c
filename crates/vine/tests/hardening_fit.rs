//! `vine fit` and `vine data synth` against bad and extreme input, as a user
//! runs them: every run ends in a fit or a one-line refusal said once, in
//! bounded memory and time. Each defect of the hardening issue's fit part
//! has its reproducer here.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn workdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vine-hardening-fit-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example(name: &str) -> String {
    repo().join("examples").join(name).to_string_lossy().into_owned()
}

/// Run `program args` in `dir` with stdout and stderr drained as they
/// come; a run still going after `limit` is killed and the test fails (a
/// guard against hangs, not a speed test).
fn run_within(dir: &Path, program: &str, args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(program)
        .current_dir(dir)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?} still running after {limit:?}; stderr: {}", String::from_utf8_lossy(&err.join().unwrap()));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Output { status, stdout: out.join().unwrap(), stderr: err.join().unwrap() }
}

fn vine(dir: &Path, args: &[&str]) -> Output {
    run_within(dir, env!("CARGO_BIN_EXE_vine"), args, Duration::from_secs(120))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(dir: &Path, args: &[&str]) -> Output {
    let o = vine(dir, args);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    o
}

fn json(dir: &Path, args: &[&str]) -> Value {
    let mut a = args.to_vec();
    a.extend(["--json", "-"]);
    serde_json::from_slice(&ok(dir, &a).stdout).unwrap()
}

/// No cause said twice: no piece of the message after a ": " that the
/// message holds again before it.
fn said_once(e: &str) {
    let parts: Vec<&str> = e.trim_end().split(": ").collect();
    for (i, p) in parts.iter().enumerate().skip(1) {
        if p.len() >= 8 {
            assert!(!parts[..i].join(": ").contains(p), "said twice: {e}");
        }
    }
}

/// A clean refusal: exit 1, one line on stderr holding every `want`, said
/// once, no panic, no control character.
fn refused(dir: &Path, args: &[&str], want: &[&str]) -> String {
    let o = vine(dir, args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: exit {:?}, stderr: {e}", o.status.code());
    assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: not one line: {e}");
    assert!(!e.contains("panicked") && !e.contains("internal error"), "{args:?}: {e}");
    assert!(!e.trim_end().chars().any(|c| c.is_control()), "{args:?}: control character in {e:?}");
    for w in want {
        assert!(e.contains(w), "{args:?}: wanted {w:?} in: {e}");
    }
    said_once(&e);
    e
}

/// A file of `rows` rows of `kind` from the models, with a little
/// deterministic scatter, written straight to `path`; its size.
fn big_file(path: &Path, kind: &str, rows: usize) -> u64 {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut noise = vine_model::math::xorshift_unit(7);
    let mut e = move || noise() - 0.5;
    match kind {
        "wrinkle" => {
            writeln!(w, "pressure_kPa,angle_deg,tension_N").unwrap();
            for i in 0..rows {
                let p = [14, 21, 28, 34, 41][i % 5] as f64;
                let t = std::f64::consts::PI * 0.016f64.powi(2) * p * 1e3 / 2.0 - 3.0 + 0.3 * e();
                writeln!(w, "{p},{},{t:.3}", 5 + 5 * (i % 5)).unwrap();
            }
        }
        "friction" => {
            writeln!(w, "pressure_kPa,curvature_per_m,force_per_length_N_per_cm").unwrap();
            for i in 0..rows {
                let p = 6.9 * (i % 6) as f64;
                let k = [0.0, 5.0, 10.0, 15.0, 20.1][(i / 6) % 5];
                let f = std::f64::consts::PI * 0.011 * (0.594 * p * 1e3 + 3760.0) * (1.0 - 0.0199 * k) / 100.0;
                writeln!(w, "{p:.1},{k},{:.4}", f + 0.15 * e()).unwrap();
            }
        }
        _ => {
            writeln!(w, "pressure_kPa,rate_mm_per_s").unwrap();
            for i in 0..rows {
                let p = 20.0 + 2.5 * (i % 17) as f64;
                writeln!(w, "{p},{:.3}", 2.0 * (p - 34.5).max(0.0) + e()).unwrap();
            }
        }
    }
    w.flush().unwrap();
    std::fs::metadata(path).unwrap().len()
}

/// Defect: fits took about 1.5 KB a row (1 M rows, 1.5 GB; a 63 MB file
/// aborted at a 4 GiB cap). Now each kind's fit of 200 000 rows holds at
/// most the text, 160 bytes a row and 1 MiB at its peak (the counting
/// allocator's figure against the estimate the run was checked with), and
/// an estimate over --max-memory is refused before the rows are read.
#[test]
fn large_files_fit_in_bounded_memory_or_are_refused_with_the_estimate() {
    let dir = workdir("memory");
    let rows = 200_000u64;
    for kind in ["wrinkle", "friction", "growth"] {
        let name = format!("{kind}.csv");
        let size = big_file(&dir.join(&name), kind, rows as usize);
        let r = json(&dir, &["fit", kind, &name]);
        assert_eq!(r["rows"].as_u64(), Some(rows), "{kind}");
        let m = &r["memory"];
        let (peak, fit, est) = (
            m["peak_bytes"].as_u64().unwrap(),
            m["estimated_fit_bytes"].as_u64().unwrap(),
            m["estimated_bytes"].as_u64().unwrap(),
        );
        assert!(peak <= fit, "{kind}: peak {peak} B over the estimate {fit} B");
        let bound = size + 160 * rows + (1 << 20);
        assert!(fit <= bound, "{kind}: estimate {fit} B over {bound} B");
        assert!(est >= fit, "{kind}: {m}");
        // Refused before reading the rows, with the estimate and the limit.
        let e = refused(&dir, &["fit", kind, &name, "--max-memory", "5MB"], &[&name, "200000 rows needs about"]);
        assert!(e.contains("the memory limit is 5.00 MB (--max-memory)"), "{e}");
        let e = refused(&dir, &["fit", kind, &name, "--max-memory", "40MB", "--json", "-"], &["--json"]);
        assert!(e.contains("leave out --json"), "{e}");
        // A limit the text alone exceeds: refused from the file's size,
        // before it is read.
        let e = refused(&dir, &["fit", kind, &name, "--max-memory", "2MB"], &["needs at least", "to hold the file"]);
        assert!(e.contains("the memory limit is 2.00 MB"), "{e}");
    }
}

/// Defect: a 63 MB file (under the 64 MiB limit) aborted with `memory
/// allocation failed` at a 4 GiB cap. Under `ulimit -v` of 4 GiB it now
/// fits (or would be refused with one line); it never aborts.
#[test]
fn a_63_mb_file_fits_under_a_4_gib_address_space_limit() {
    let dir = workdir("cap");
    // About 12 bytes a row: 5.2 M rows.
    let size = big_file(&dir.join("big.csv"), "wrinkle", 5_200_000);
    assert!((60 << 20..64 << 20).contains(&size), "{size}");
    let script = format!("ulimit -v 4194304 && exec '{}' fit wrinkle big.csv", env!("CARGO_BIN_EXE_vine"));
    let o = run_within(&dir, "sh", &["-c", &script], Duration::from_secs(300));
    let (out, err) = (stdout(&o), stderr(&o));
    assert!(o.status.success() || o.status.code() == Some(1), "status {:?}: {err}", o.status);
    if o.status.success() {
        assert!(out.contains("wrinkle fit of big.csv (5200000 rows)") && out.contains("wrinkle.offset (K)"), "{out}");
    } else {
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(err.contains("--max-memory"), "{err}");
    }
}

/// Defect: `/dev/zero` as the CSV was read until allocation failed and a
/// FIFO blocked forever. Both, a directory and a socket-free missing file
/// are refused at once, before anything is read, with the cause said once.
#[test]
fn non_regular_inputs_are_refused_before_reading() {
    let dir = workdir("special");
    refused(&dir, &["fit", "growth", "/dev/zero"], &["/dev/zero: is not a regular file"]);
    refused(&dir, &["fit", "shape", "/dev/zero"], &["not a regular file"]);
    let e = refused(&dir, &["fit", "wrinkle", "."], &["is a directory"]);
    assert!(!e.contains("os error 21"), "{e}");
    refused(&dir, &["fit", "friction", "absent.csv"], &["absent.csv: cannot read: No such file or directory"]);
    refused(
        &dir,
        &["fit", "shape", &example("shape.csv"), "--plan", "."],
        &["plan .: is a directory; a plan file is a regular file"],
    );
    if Command::new("mkfifo").arg(dir.join("pipe.csv")).status().is_ok_and(|s| s.success()) {
        // Nobody writes the pipe: a read would block until the guard kills it.
        let o = run_within(&dir, env!("CARGO_BIN_EXE_vine"), &["fit", "growth", "pipe.csv"], Duration::from_secs(20));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("pipe.csv: is not a regular file"), "{e}");
    } else {
        eprintln!("no mkfifo here; the FIFO case skipped");
    }
}

/// Defect: a UTF-8 byte order mark before a leading comment broke the
/// header; negative pressures fitted silently (K = -14.3 N). The BOM is
/// skipped (the fit equals the one without it); every column's rule is
/// refused with line, column, value and what is allowed.
#[test]
fn csv_and_unit_checks() {
    let dir = workdir("csv");
    let text = std::fs::read_to_string(example("wrinkle.csv")).unwrap();
    std::fs::write(dir.join("bom.csv"), format!("\u{feff}{text}")).unwrap();
    let a = json(&dir, &["fit", "wrinkle", "bom.csv"]);
    let b = json(&dir, &["fit", "wrinkle", &example("wrinkle.csv")]);
    assert_eq!(a["parameters"], b["parameters"]);
    assert_eq!(a["synthetic"], Value::Bool(true));
    assert_eq!(a["residuals"][0]["line"], b["residuals"][0]["line"]);

    // The reproducer: the example with every pressure negated.
    let negated: String = text
        .lines()
        .map(|l| if l.starts_with(|c: char| c.is_ascii_digit()) { format!("-{l}\n") } else { format!("{l}\n") })
        .collect();
    std::fs::write(dir.join("neg.csv"), negated).unwrap();
    let first_data = text.lines().position(|l| l.starts_with(|c: char| c.is_ascii_digit())).unwrap() + 1;
    refused(
        &dir,
        &["fit", "wrinkle", "neg.csv"],
        &[
            &format!("neg.csv line {first_data}, column pressure_kPa: \"-14.000000\" is below zero"),
            "allowed: 0 kPa to 10000 kPa (a gauge pressure",
        ],
    );
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "wrinkle",
            "pressure_kPa,angle_deg,tension_N\n14,5,2\n14,10,-0.4\n",
            &["line 3, column tension_N", "\"-0.4\" is below zero", "tendon only pulls"],
        ),
        (
            "wrinkle",
            "pressure_kPa,angle_rad,tension_N\n14,7,2\n",
            &["column angle_rad: \"7\" is not allowed; allowed: -6.28319 rad to 6.28319 rad"],
        ),
        (
            "friction",
            "pressure_psi,curvature_per_m,force_per_length_N_per_cm\n1,0,2\n-1,0,2\n",
            &["line 3, column pressure_psi", "allowed: 0 psi to 1450.38 psi"],
        ),
        (
            "friction",
            "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n1,0,-2\n",
            &["column force_per_length_N_per_cm: \"-2\" is below zero"],
        ),
        (
            "friction",
            "pressure_kPa,curvature_per_m,force_per_length_N_per_cm\n1,2e6,2\n",
            &["column curvature_per_m: \"2e6\" is outside the plausible range"],
        ),
        ("growth", "pressure_kPa,rate_mm_per_s\n40,1\n-40,2\n", &["line 3, column pressure_kPa"]),
        (
            "growth",
            "pressure_kPa,rate_mm_per_s\n40,1\n40,20000\n",
            &["column rate_mm_per_s: \"20000\" is outside the plausible range", "-10000 mm/s to 10000 mm/s"],
        ),
        (
            "shape",
            "frame,x_mm,y_mm\n0,1,10\n0,NaN,20\n",
            &["line 3, column x_mm: \"NaN\" is not finite", "drop its row"],
        ),
        ("shape", "frame,x_mm,y_mm\n0,1,10\n0,N/A,20\n", &["\"N/A\" is not a number"]),
        ("shape", "x_mm,y_mm\n1,10\n#N/A,#N/A\n", &["line 3, column x_mm: \"#N/A\" is not a number"]),
        (
            "shape",
            "frame,x_mm,y_mm\n1,0,10\n1,0,20\n2,0,10\n1,0,30\n",
            &["line 5, column frame: frame 1 after frame 2 (from line 4)", "increasing order"],
        ),
        (
            "shape",
            "frame,x_mm,y_mm\n1e12,0,10\n",
            &["\"1e12\" is not a frame number; allowed: a whole number from 0 to 4294967295"],
        ),
        ("shape", "frame,x_mm,y_mm\n2.5,0,10\n", &["not a frame number"]),
    ];
    for (i, (kind, text, want)) in cases.iter().enumerate() {
        let name = format!("case{i}.csv");
        std::fs::write(dir.join(&name), text).unwrap();
        refused(&dir, &["fit", kind, &name], want);
    }
    // Rates below zero are allowed (a stalled body's scatter; the example
    // has seven), and a rate far below zero is warned of.
    let g = json(&dir, &["fit", "growth", &example("growth.csv")]);
    assert!(g["warnings"].as_array().unwrap().is_empty(), "{g}");
    let mut text = std::fs::read_to_string(example("growth.csv")).unwrap();
    text.push_str("20.000000,-30.0\n");
    std::fs::write(dir.join("retract.csv"), text).unwrap();
    let out = stdout(&ok(&dir, &["fit", "growth", "retract.csv"]));
    assert!(
        out.contains("1 rate lies more than 4 residual standard deviations below zero (the lowest -30 mm/s"),
        "{out}"
    );
}

/// Defect: errors said their cause twice; numbers in messages and reports
/// ran to 300 digits for 1e-300. Every line of a fit's report is short.
#[test]
fn numbers_are_short_and_finite() {
    let dir = workdir("numbers");
    std::fs::write(dir.join("tiny.csv"), "pressure_kPa,angle_deg,tension_N\n0,1,1e-300\n0,2,2e-300\n0,3,3e-300\n")
        .unwrap();
    let o = ok(&dir, &["fit", "wrinkle", "tiny.csv"]);
    let out = stdout(&o);
    for line in out.lines() {
        assert!(line.len() < 250, "long line: {line}");
        assert!(!line.contains("0000000000"), "a long number: {line}");
    }
    assert!(out.contains("-2e-300 N"), "{out}");
    // An exact angle dependence: t is unbounded, said so, and the JSON
    // (which holds finite numbers only) has null there.
    let r = json(&dir, &["fit", "wrinkle", "tiny.csv"]);
    assert!(r["angle_test"]["t"].is_null(), "{r}");
    assert_eq!(r["angle_test"]["independent"], Value::Bool(false));
    assert!(out.contains("t = unbounded (no scatter)"), "{out}");
    // A shape count that fails has a null BIC, not a non-finite number.
    std::fs::write(dir.join("few.csv"), "x_mm,y_mm\n0,10\n0.2,20\n0,30\n0.1,40\n0,50\n").unwrap();
    let r = json(&dir, &["fit", "shape", "few.csv", "--max-segments", "2"]);
    assert!(r["frames"][0]["criterion_bic"].as_array().unwrap().iter().all(|c| c[1].is_null() || c[1].is_f64()));
    let e = refused(&dir, &["data", "synth", "t\u{1b}[31mension"], &["is not one of wrinkle, friction, growth, shape"]);
    assert!(e.contains("\\u{1b}"), "{e}");
}

/// Defect: `vine fit shape` had no bound: 0.23 s a frame, one frame of
/// 200 000 markers ran past 60 s. A frame over 10 000 markers is refused at
/// once; a file estimated to take long is announced with the estimate.
#[test]
fn shape_work_is_bounded_and_announced() {
    let dir = workdir("shape");
    let mut text = String::from("x_mm,y_mm\n");
    for i in 1..=200_000 {
        let s = 0.55 * i as f64 / 200_000.0;
        text.push_str(&format!("{:.4},{:.4}\n", (1.0 - (2.0 * s).cos()) / 2.0 * 1e3, (2.0 * s).sin() / 2.0 * 1e3));
    }
    std::fs::write(dir.join("dense.csv"), text).unwrap();
    let start = Instant::now();
    refused(
        &dir,
        &["fit", "shape", "dense.csv"],
        &["dense.csv frame 0 (from line 2): 200000 markers; a shape fit takes at most 10000 markers a frame"],
    );
    assert!(start.elapsed() < Duration::from_secs(60), "the refusal came only after {:?}", start.elapsed());

    // 1200 frames of the example's 28 markers: about 10.5 s of estimated
    // work on one core, announced on stderr before the first fit; every
    // frame fitted.
    let example_text = std::fs::read_to_string(example("shape.csv")).unwrap();
    let markers: Vec<&str> = example_text.lines().filter(|l| l.starts_with(|c: char| c.is_ascii_digit())).collect();
    let mut text = String::from("frame,x_mm,y_mm\n");
    for f in 0..1200 {
        for m in &markers {
            text.push_str(&format!("{f},{}\n", m.split_once(',').unwrap().1));
        }
    }
    std::fs::write(dir.join("frames.csv"), text).unwrap();
    let o = ok(&dir, &["fit", "shape", "frames.csv", "--json", "-"]);
    let e = stderr(&o);
    assert!(e.contains("warning: frames.csv: 1200 frames, 33600 markers: about") && e.contains("s on one core"), "{e}");
    let r: Value = serde_json::from_slice(&o.stdout).unwrap();
    let frames = r["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 1200);
    assert!(frames.iter().all(|f| f["segments"].as_array().unwrap().len() == 2), "{}", frames[0]);
    let m = &r["memory"];
    assert!(m["peak_bytes"].as_u64().unwrap() <= m["estimated_fit_bytes"].as_u64().unwrap(), "{m}");
}
