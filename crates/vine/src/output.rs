//! Output: readable tables by default, JSON on request, files written
//! atomically.
//!
//! - Everything printed goes through [`write_out`]. When the reader of
//!   stdout goes away (`vine ... | head`) vine stops at once with status
//!   141, as a program killed by SIGPIPE does, without a message; any other
//!   write error is a one-line error and status 1. (A stdout closed before
//!   vine starts is refused in `main`.)
//! - Every file written goes through [`write_file`]: refused if it is one
//!   of this run's input files (`--json scene.toml` would overwrite the
//!   scene), then written atomically (`vine_config::write_atomic`).
//! - Every report is checked for non-finite numbers before it is printed
//!   ([`crate::finite`]).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Exit status when stdout's reader has gone (128 + SIGPIPE).
pub const STDOUT_CLOSED: i32 = 141;

/// Write to stdout; a closed pipe ends the process with status 141.
pub fn write_out(args: std::fmt::Arguments) {
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|_| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(STDOUT_CLOSED);
        }
        eprintln!("error: cannot write to stdout: {e}");
        std::process::exit(1);
    }
}

/// The files this run read.
static INPUTS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Remember `path` as an input of this run.
pub fn note_input(path: &Path) {
    INPUTS.lock().unwrap_or_else(|e| e.into_inner()).push(path.to_path_buf());
}

/// Refuse to write `path` when it is one of this run's inputs.
pub fn check_output(path: &Path) -> anyhow::Result<()> {
    let inputs = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(input) = inputs.iter().find(|i| vine_config::files::same_file(i, path)) {
        anyhow::bail!(
            "{}: is an input of this run ({}); refusing to overwrite it, give another output file",
            path.display(),
            input.display()
        );
    }
    Ok(())
}

/// Write `bytes` to `path`: checked against the inputs, then atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    check_output(path)?;
    Ok(vine_config::write_atomic(path, bytes)?)
}

/// `print!` through [`write_out`].
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::output::write_out(format_args!($($t)*)) };
}

/// `println!` through [`write_out`].
#[macro_export]
macro_rules! outln {
    () => { $crate::output::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::output::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

use anyhow::Result;
use serde::Serialize;

use crate::args::JsonArg;

/// Print `value` as JSON and/or the table `table()` renders, as `--json` asks.
pub fn emit<T: Serialize>(json: &JsonArg, value: &T, table: impl FnOnce() -> String) -> Result<()> {
    crate::finite::check(value).map_err(|at| anyhow::anyhow!("internal error: a non-finite number at {at}"))?;
    match json.json.as_deref() {
        Some(p) if p.as_os_str() == "-" => {
            let text = serde_json::to_string_pretty(value)?;
            write_out(format_args!("{text}\n"));
        }
        Some(path) => {
            write_json(path, value)?;
            write_out(format_args!("{}", table()));
        }
        None => write_out(format_args!("{}", table())),
    }
    Ok(())
}

/// Write `value` as pretty JSON to `path` ([`write_file`]: atomically,
/// never over an input), after the finite-number check.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    crate::finite::check(value).map_err(|at| anyhow::anyhow!("internal error: a non-finite number at {at}"))?;
    let text = serde_json::to_string_pretty(value)? + "\n";
    write_file(path, text.as_bytes())
}

/// A plain text table with right-aligned columns.
pub struct Table {
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
    left: Vec<usize>,
}

impl Table {
    /// A table with these column headers.
    pub fn new(headers: &[&str]) -> Self {
        Table { headers: headers.iter().map(|h| h.to_string()).collect(), rows: Vec::new(), left: Vec::new() }
    }

    /// Left-align these columns (text); the rest are right-aligned (numbers).
    pub fn left(mut self, columns: &[usize]) -> Self {
        self.left = columns.to_vec();
        self
    }

    /// Append a row.
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// Render with two-space indentation.
    pub fn render(&self) -> String {
        let n = self.headers.len();
        let mut width: Vec<usize> = self.headers.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                width[i] = width[i].max(c.chars().count());
            }
        }
        let line = |cells: &[String]| {
            let parts: Vec<String> = cells
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    if self.left.contains(&i) {
                        format!("{c:<w$}", w = width[i])
                    } else {
                        format!("{c:>w$}", w = width[i])
                    }
                })
                .collect();
            format!("  {}\n", parts.join("  ").trim_end())
        };
        let mut out = line(&self.headers);
        for r in &self.rows {
            out.push_str(&line(r));
        }
        out
    }
}

/// A value with 3 significant figures (engineering presentation);
/// scientific below 1e-4 and from 1e9 on, so no value prints hundreds of
/// digits.
pub fn sig3(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < 1e-4 || v.abs() >= 1e9 {
        return format!("{v:.2e}");
    }
    let digits = 2 - v.abs().log10().floor() as i32;
    if digits > 0 { format!("{v:.*}", digits as usize) } else { format!("{}", v.round()) }
}

/// A short number: 3 significant figures without trailing zeros
/// ("5", "2.5", "0.0412"), scientific from a million ("6.24e8") and below
/// 1e-4 ("5e-5"), so that it is short at every magnitude.
pub fn short(v: f64) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-4) {
        let s = format!("{v:.2e}");
        return s.replace(".00e", "e").replace("0e", "e");
    }
    let s = sig3(v);
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// Fixed decimals.
pub fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    // Avoid "-0.0".
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_figures() {
        assert_eq!(sig3(8.2594), "8.26");
        assert_eq!(sig3(13.0899), "13.1");
        assert_eq!(sig3(20883.0), "20883");
        assert_eq!(sig3(0.0412), "0.0412");
        assert_eq!(fixed(-0.00001, 2), "0.00");
        assert_eq!(short(5.0), "5");
        assert_eq!(short(2.5), "2.5");
        assert_eq!(short(623_691_518.0), "6.24e8");
        assert_eq!(short(1e9), "1e9");
        assert_eq!(sig3(1e-300), "1.00e-300");
        assert_eq!(sig3(-2.5e300), "-2.50e300");
        assert_eq!(sig3(0.000123), "0.000123");
        for v in [1e-300, -1e-300, 1e300, 5e-5, 0.1234, 12345.0, 0.0, -2.5e-7] {
            let s = short(v);
            assert!(s.len() <= 10, "{v}: {s}");
            assert!((s.parse::<f64>().unwrap() - v).abs() <= 0.01 * v.abs(), "{v}: {s}");
        }
        assert_eq!(short(5e-5), "5e-5");
    }
}
