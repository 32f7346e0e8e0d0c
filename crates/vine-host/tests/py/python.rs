//! The Python `mcap` package's default reader (`make_reader(f).iter_messages()`,
//! run by `read_log.py` beside this file), for the tests that check a log
//! opens in it. Where `python3` or the package is missing the tests skip,
//! saying so, unless `VINE_REQUIRE_PYTHON_MCAP=1` (as CI sets), where they
//! fail.

use std::path::{Path, PathBuf};
use std::process::Command;

/// One message as the Python reader gives it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PyMessage {
    pub topic: String,
    pub sequence: u32,
    pub log_time: u64,
    pub data: String,
}

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/read_log.py")
}

/// Why the Python reader cannot run here, if it cannot. Panics instead
/// when `VINE_REQUIRE_PYTHON_MCAP=1`.
pub fn missing() -> Option<String> {
    let why = match Command::new("python3").args(["-c", "import mcap.reader"]).output() {
        Err(e) => format!("python3 does not run ({e})"),
        Ok(o) if !o.status.success() => {
            "the Python mcap package is not installed (python3 -m pip install mcap)".to_string()
        }
        Ok(_) => return None,
    };
    if std::env::var("VINE_REQUIRE_PYTHON_MCAP").is_ok_and(|v| v == "1") {
        panic!("VINE_REQUIRE_PYTHON_MCAP=1 but {why}");
    }
    Some(why)
}

/// Say that `test` was skipped and why (on the standard error itself, which
/// the test harness does not capture).
pub fn skip(test: &str, why: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "skipped {test}: {why}");
}

/// Each file read by the Python reader: its messages, or the error it
/// raised (and how many messages came before).
pub fn read(paths: &[&Path]) -> Vec<Result<Vec<PyMessage>, String>> {
    let o = Command::new("python3").arg(script()).args(paths).output().expect("python3 runs");
    assert!(o.status.success(), "read_log.py failed: {}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).expect("UTF-8 from read_log.py");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), paths.len(), "read_log.py printed {text}");
    lines
        .iter()
        .map(|line| {
            let v: serde_json::Value = serde_json::from_str(line).expect("JSON from read_log.py");
            if let Some(e) = v.get("error") {
                return Err(format!("{} after {} messages", e.as_str().unwrap_or("?"), v["before"]));
            }
            Ok(v["messages"]
                .as_array()
                .expect("messages")
                .iter()
                .map(|m| PyMessage {
                    topic: m[0].as_str().expect("topic").to_string(),
                    sequence: m[1].as_u64().expect("sequence") as u32,
                    log_time: m[2].as_u64().expect("log time"),
                    data: m[3].as_str().expect("data").to_string(),
                })
                .collect())
        })
        .collect()
}
